"""The training distribution's per-episode draws: random-curvature pipeline banks, the start arc
length along the whole pipeline, random current means. Each is drawn at reset from the env's
stream: deterministic under the seed, a batch equal to single envs, the compiled and the NumPy
draws and steps alike; bad values raise at construction naming the option."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_envs.core import random as rnd
from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.current import CurrentConfig, OceanCurrent
from auv_envs.core.pipelines import NAMED_PIPELINES, make_pipeline
from auv_envs.core.random import BatchedRandom
from auv_envs.core.random_pipelines import RADIUS_MARGIN, RandomPipelineSpec
from auv_envs.core.simulator import Simulator
from auv_envs.core.world import START_END_MARGIN_M
from auv_envs.tasks import kernels as tk
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions
from auv_envs.tasks.pipeline_following import PipelineFollowingTask

RANDOM_CURRENT = {"mean_speed_range_mps": [0.0, 0.4], "mean_direction_range_rad": [0, 6.2832]}


# ---------------------------------------------------------------------- random pipelines
def test_random_bank_is_deterministic_bounded_and_new():
    spec = RandomPipelineSpec(count=6, length_m=300.0, max_curvature_1pm=0.025, seed=4)
    a, b = spec.build(0.05), spec.build(0.05)
    other = RandomPipelineSpec(count=6, length_m=300.0, max_curvature_1pm=0.025, seed=5)
    assert len(a) == 6
    for p, q, r in zip(a, b, other.build(0.05), strict=True):
        np.testing.assert_array_equal(p.x, q.x)
        np.testing.assert_array_equal(p.curvature, q.curvature)
        assert not np.array_equal(p.y, r.y)
        assert p.length == pytest.approx(300.0, abs=0.1)
        assert np.abs(p.curvature).max() <= 0.025 + 1e-12
        assert np.abs(np.diff(p.curvature)).max() <= 2 * 0.025 / 10.0 * 0.05 * 1.01  # clothoids
        assert p.z.min() > 0.0
    assert len({round(float(p.psi[0]), 6) for p in a}) == 6  # headings differ
    assert sum(np.abs(p.curvature).max() > 0.01 for p in a) >= 3  # they do bend
    for name in NAMED_PIPELINES:  # none of them is a named pipeline (the held-out meander too)
        named = make_pipeline(name)
        assert all(p.x.shape != named.x.shape or not np.allclose(p.y, named.y) for p in a)


def test_pipelines_are_drawn_per_episode_deterministically():
    opts = PipelineFollowingOptions.from_kwargs(pipeline={"kind": "random_curvature", "count": 8})
    assert len(opts.sim.pipelines) == 8
    t1, t2 = PipelineFollowingTask(opts, 64), PipelineFollowingTask(opts, 64)
    t1.reset(seeds=np.arange(64))
    t2.reset(seeds=np.arange(64))
    np.testing.assert_array_equal(t1.sim.pipeline_index, t2.sim.pipeline_index)
    assert len(np.unique(t1.sim.pipeline_index)) == 8
    single = PipelineFollowingTask(opts, 1)
    single.reset(seeds=np.array([17]))
    assert single.sim.pipeline_index[0] == t1.sim.pipeline_index[17]
    np.testing.assert_array_equal(single.sim.state[0], t1.sim.state[17])


def test_a_bank_mixes_with_named_pipelines_and_a_bank_of_one_is_the_pipeline():
    opts = FormationOptions.from_kwargs(
        pipelines=["s_curve", {"kind": "random_curvature", "count": 3}]
    )
    assert len(opts.sim.pipelines) == 4
    one = FormationOptions.from_kwargs(pipeline={"kind": "random_curvature", "count": 1})
    assert one.sim.pipelines is None and one.sim.pipeline.length == pytest.approx(400, abs=0.1)
    assert SimConfig(pipeline="random_curvature").pipelines is not None  # the defaults: 16


@pytest.mark.parametrize(
    ("spec", "kw", "match"),
    [
        ({"max_curvature_1pm": 0.04}, {"n_followers": 6}, "max_curvature_1pm"),  # R 25 < 2 x 21
        ({"count": 0}, {}, "count"),
        ({"count": 2.5}, {}, "count"),
        ({"length_m": 50.0}, {}, "length_m"),
        ({"max_curvature_1pm": 0.0}, {}, "max_curvature_1pm"),
        ({"segment_length_m": [10.0, 50.0]}, {}, "segment_length_m"),
        ({"segment_length_m": [80.0, 40.0]}, {}, "segment_length_m"),
        ({"segment_length_m": 30.0}, {}, "segment_length_m"),
        ({"straight_fraction": 1.5}, {}, "straight_fraction"),
        ({"seed": -1}, {}, "seed"),
        ({"curvature": 0.01}, {}, "unknown pipeline keys"),
    ],
)
def test_bad_random_pipelines_raise_naming_the_option(spec, kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        FormationOptions.from_kwargs(pipeline={"kind": "random_curvature", **spec}, **kw)


def test_radius_margin_is_the_offsets_times_two():
    widest = 14.0  # four followers: +-7, +-14 m
    ok = {"kind": "random_curvature", "max_curvature_1pm": 1.0 / (RADIUS_MARGIN * widest)}
    FormationOptions.from_kwargs(pipeline=ok, n_followers=4)
    tight = {**ok, "max_curvature_1pm": 1.01 / (RADIUS_MARGIN * widest)}
    with pytest.raises(ValueError, match="lateral_offsets_m up to 14.0 m"):
        FormationOptions.from_kwargs(pipeline=tight, n_followers=4)


# ---------------------------------------------------------------------- start arc length
def test_random_start_arc_length_covers_the_pipeline():
    opts = FormationOptions.from_kwargs(
        pipelines=["paper", "s_curve", "straight"], start_arc_length_m="random",
        randomize_start=False,
    )  # fmt: skip
    task = FormationTask(opts, 256)
    task.reset(seeds=np.arange(256))
    sim = task.sim
    lengths = sim.pipeline_bank.lengths[sim.pipeline_index]
    s_lead = sim.observables().sigma[:, 0]
    assert (s_lead >= 5.0 - 1e-6).all() and (s_lead <= lengths - START_END_MARGIN_M + 1e-6).all()
    frac = (s_lead - 5.0) / (lengths - START_END_MARGIN_M - 5.0)
    assert frac.min() < 0.05 and frac.max() > 0.95  # the whole range
    np.testing.assert_allclose(task.last_delta_s, 0.0, atol=1e-6)  # in their slots
    z = sim.state[..., 2]
    assert (z > 0).all() and (z < 10.0).all()  # in the water column


def test_start_arc_length_range_and_fixed_value():
    opts = PipelineFollowingOptions.from_kwargs(start_arc_length_m=[50.0, 60.0])
    assert opts.sim.start.arc_length_range_m == (50.0, 60.0)
    task = PipelineFollowingTask(opts, 32)
    task.reset(seeds=np.arange(32))
    s = task.sim.observables().sigma[:, 0]
    assert s.min() > 40.0 and s.max() < 70.0 and s.std() > 1.0  # noise of +-5 m on top
    fixed = PipelineFollowingOptions.from_kwargs(sim=opts.sim, start_arc_length_m=30.0)
    assert fixed.sim.start.arc_length_range_m is None and fixed.sim.start.arc_length_m == 30.0


def test_a_start_near_the_end_ends_cleanly():
    opts = PipelineFollowingOptions.from_kwargs(
        pipeline="straight", start_arc_length_m=[390.0, 395.0], randomize_start=False
    )
    task = PipelineFollowingTask(opts, 4)
    task.reset(seeds=np.arange(4))
    a = np.zeros((4, 1, task.act_dim))
    a[..., 0] = 0.0  # cruise at mid speed
    for _ in range(200):
        _, _, term, trunc, infos = task.step(a)
        assert not infos["lost"].any() and not infos["grounded"].any()
        if term.all():
            break
    assert term.all() and not trunc.any()


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"start_arc_length_m": "random"}, "positions_m"),  # the paper's fixed start
        ({"start_arc_length_m": 50.0}, "would ignore"),  # a number is ignored there too
        ({"start": {"arc_length_m": 50.0}}, "would ignore"),
        ({"start_arc_length_m": None}, r"number >= 0 \(m\), \[lo, hi\] \(m\) or 'random'"),
        ({"start_arc_length_m": "foo"}, r"'random' or \[lo, hi\]"),  # the value before the start
        ({"pipeline": "s_curve", "start_arc_length_m": "anywhere"}, "arc_length_range_m"),
        ({"pipeline": "s_curve", "start_arc_length_m": [20.0, 10.0]}, "arc_length_range_m"),
        ({"pipeline": "s_curve", "start_arc_length_m": [-1.0, 10.0]}, "arc_length_range_m"),
        ({"pipeline": "s_curve", "start_arc_length_m": [1.0, 2.0, 3.0]}, "arc_length_range_m"),
        ({"pipeline": "s_curve", "start_arc_length_m": [0.0, "x"]}, "arc_length_range_m"),
    ],
)
def test_bad_start_arc_lengths_raise(kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        FormationOptions.from_kwargs(**kw)


def test_a_fixed_start_arc_length_moves_the_slot_start():
    near = FormationOptions.from_kwargs(start_arc_length_m=30.0, start={"positions_m": None})
    far = FormationOptions.from_kwargs(start_arc_length_m=60.0, start={"positions_m": None})
    assert (near.sim.start.arc_length_m, far.sim.start.arc_length_m) == (30.0, 60.0)
    assert near.sim.start.positions_m is None and far.sim.start.arc_length_range_m is None


def test_start_ranges_beyond_a_pipeline_raise_at_construction():
    opts = FormationOptions.from_kwargs(pipelines=["straight", "arc"], start_arc_length_m=[0, 300])
    with pytest.raises(ValueError, match="shortest pipeline"):
        FormationTask(opts)
    short = [[0.0, 0.0], [40.0, 0.0]]
    opts = PipelineFollowingOptions.from_kwargs(pipeline=short, start_arc_length_m="random")
    with pytest.raises(ValueError, match="'random' needs pipelines longer"):
        PipelineFollowingTask(opts)


# ---------------------------------------------------------------------- random currents
def test_current_means_are_drawn_per_episode():
    cfg = CurrentConfig(**RANDOM_CURRENT)
    assert cfg.randomized and cfg.enabled and cfg.top_mean_speed_mps == 0.4
    cur = OceanCurrent(cfg, 2000)
    cur.reset(None, BatchedRandom(2000).view(None))
    assert cur.speed.min() >= 0.0 and cur.speed.max() <= 0.4
    assert cur.speed.min() < 0.01 and cur.speed.max() > 0.39
    d = np.mod(cur.direction, 2 * math.pi)
    assert np.histogram(d, bins=8, range=(0, 2 * math.pi))[0].min() > 150  # every direction
    v = cur.velocity().copy()
    cur.step(0.1, BatchedRandom(2000).view(None))
    np.testing.assert_array_equal(cur.velocity(), v)  # zero std: constant over the episode


def test_gauss_markov_current_runs_about_the_drawn_mean():
    cfg = CurrentConfig(
        mean_speed_range_mps=[0.1, 0.3], speed_std_mps=0.01, time_constant_s=2.0,
        mean_direction_range_rad=[0.0, 1.0], direction_std_rad=0.01,
    )  # fmt: skip
    rng = BatchedRandom(50)
    cur = OceanCurrent(cfg, 50)
    cur.reset(None, rng.view(None))
    assert np.ptp(cur.mean_speed) > 0.1
    speeds = []
    for _ in range(600):
        cur.step(0.1, rng.view(None))
        speeds.append(cur.speed.copy())
    np.testing.assert_allclose(np.mean(speeds[100:], axis=0), cur.mean_speed, atol=0.01)
    assert np.std(speeds[100:], axis=0).mean() > 0.003  # it varies


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"mean_speed_range_mps": [0.0, 1.5]}, "mean_speed_range_mps"),  # above max_speed_mps
        ({"mean_speed_range_mps": [0.3, 0.1]}, "mean_speed_range_mps"),
        ({"mean_speed_range_mps": 0.3}, "mean_speed_range_mps"),
        ({"mean_speed_range_mps": [0.0, 0.3], "mean_speed_mps": 0.2}, "not both"),
        ({"mean_direction_range_rad": [0.0, 6.2834]}, "mean_direction_range_rad"),
        ({"mean_direction_range_rad": [1.0, "a"]}, "mean_direction_range_rad"),
    ],
)
def test_bad_current_ranges_raise(spec, match):
    with pytest.raises((TypeError, ValueError), match=match):
        CurrentConfig(**spec)


def test_a_current_range_the_fleet_cannot_hold_raises():
    with pytest.raises(ValueError, match=r"mean_speed_range_mps\[1\]"):
        FormationOptions.from_kwargs(current={"mean_speed_range_mps": [0.0, 0.5]})
    # at a mission speed of 1.25 m/s the bound is 0.5 m/s
    FormationOptions.from_kwargs(
        current={"mean_speed_range_mps": [0.0, 0.5]}, leader_speed_mps=1.25
    )
    with pytest.raises(ValueError, match="speed_std_mps"):
        PipelineFollowingOptions.from_kwargs(
            current={"mean_speed_range_mps": [0.0, 0.35], "speed_std_mps": 0.05}
        )


# ---------------------------------------------------------------------- the draws together
ALL = {
    "pipeline": {"kind": "random_curvature", "count": 5},
    "start_arc_length_m": "random",
    "current": {**RANDOM_CURRENT, "speed_std_mps": 0.0},
}


@pytest.mark.parametrize("kind", ["single", "formation"])
def test_compiled_and_numpy_draws_are_the_same(monkeypatch, kind):
    """The resets' masked draws: compiled (``random._uniform_rows``) and NumPy alike, and the
    task's per-row reset (vector envs' auto-reset) as the full reset's rows."""

    def make():
        if kind == "single":
            return PipelineFollowingTask(PipelineFollowingOptions.from_kwargs(**ALL), 6)
        return FormationTask(FormationOptions.from_kwargs(**ALL), 6)

    a = make()
    a.reset(seeds=np.arange(6))
    with monkeypatch.context() as m:
        m.setattr(rnd, "_uniform_rows", None)
        m.setattr(rnd, "_uniform_all", None)
        b = make()
        b.reset(seeds=np.arange(6))
    np.testing.assert_array_equal(a.sim.state, b.sim.state)
    np.testing.assert_array_equal(a.sim.current.velocity(), b.sim.current.velocity())
    np.testing.assert_array_equal(a.sim.pipeline_index, b.sim.pipeline_index)
    mask = np.array([False, True, False, True, True, False])
    obs, _ = a.reset_rows(np.array([101, 103, 104]), mask)
    full = make()
    full.reset(seeds=np.array([0, 101, 2, 103, 104, 5]))
    np.testing.assert_array_equal(a.sim.state, full.sim.state)
    np.testing.assert_array_equal(obs, full.layout.build(full.sim)[mask])


@pytest.mark.parametrize("kind", ["single", "formation"])
def test_batch_equals_single_envs(kind):
    cls, opt = (
        (PipelineFollowingTask, PipelineFollowingOptions)
        if kind == "single"
        else (FormationTask, FormationOptions)
    )
    opts = opt.from_kwargs(**ALL)
    batch = cls(opts, 4)
    batch.reset(seeds=np.arange(10, 14))
    for i in range(4):
        one = cls(opts, 1)
        one.reset(seeds=np.array([10 + i]))
        np.testing.assert_array_equal(one.sim.state[0], batch.sim.state[i])
        np.testing.assert_array_equal(
            one.sim.current.velocity()[0], batch.sim.current.velocity()[i]
        )


@pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize(
    ("kind", "kw"),
    [
        ("single", ALL),
        ("formation", {**ALL, "follower_transmit": False}),
        (
            "formation",
            {
                **ALL,
                "current": {
                    **RANDOM_CURRENT,
                    "mean_speed_range_mps": [0.1, 0.3],
                    "speed_std_mps": 0.02,
                    "direction_std_rad": 0.2,
                },
            },
        ),  # fmt: skip
    ],
)
def test_fused_step_and_numpy_backend_agree(kind, kw):
    """Whole episodes with auto-resets: fused and stage-by-stage steps bit for bit, and the NumPy
    backend alike (the same draws, the same episodes)."""
    from conftest import assert_same
    from test_fused_step import _run

    fused, ft = _run(kind, 4, 120, True, **kw)
    ref, rt = _run(kind, 4, 120, False, **kw)
    npy, nt = _run(kind, 4, 120, False, backend="numpy", **kw)
    assert sum(bool(s[2].any() or s[3].any()) for s in ref) > 0, "no episode ended"
    for k, (x, y) in enumerate(zip(fused, ref, strict=True)):
        for i, (u, w) in enumerate(zip(x, y, strict=True)):
            assert_same(u, w, f"step {k} item {i}")
    for k, (x, y) in enumerate(zip(ref, npy, strict=True)):
        np.testing.assert_allclose(x[0], y[0], rtol=1e-7, atol=1e-7, err_msg=f"obs {k}")
        np.testing.assert_array_equal(x[2], y[2], err_msg=f"terminated {k}")
    np.testing.assert_array_equal(rt.sim.pipeline_index, nt.sim.pipeline_index)
    np.testing.assert_allclose(rt.sim.current.velocity(), nt.sim.current.velocity(), atol=1e-12)


def test_defaults_draw_nothing_new():
    """Without the options a reset draws as before: two uniforms per env on a fixed start."""
    sim = Simulator(SimConfig(start=StartConfig(positions_m=None)), 3)
    sim.reset(seeds=np.arange(3))
    np.testing.assert_array_equal(sim.rng.counters, 1)  # the start noise only
    sim = Simulator(
        SimConfig(start=StartConfig(positions_m=None, arc_length_range_m=(20.0, 40.0))), 3
    )
    sim.reset(seeds=np.arange(3))
    np.testing.assert_array_equal(sim.rng.counters, 2)  # ... and the start arc length


def test_random_start_keeps_a_vehicle_ahead_on_the_pipeline():
    opts = FormationOptions.from_kwargs(
        pipeline="straight", along_track_offsets_m=[0.0, 5.0, -30.0], start_arc_length_m="random"
    )
    task = FormationTask(opts, 64)
    task.reset(seeds=np.arange(64))
    s = task.sim.observables().sigma
    assert s[:, 2].max() <= 400.0 - START_END_MARGIN_M + 1e-6 + 3.0  # +-3 m of start noise
    with pytest.raises(ValueError, match="foremost"):
        FormationTask(
            FormationOptions.from_kwargs(
                pipeline="straight", along_track_offsets_m=[0.0, 5.0, -30.0],
                start_arc_length_m=[0.0, 380.0],
            )
        )  # fmt: skip
