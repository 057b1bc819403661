"""No reset starts two vehicles within the collision distance.

Start noise that would is redrawn from the env's own stream (then shrunk), so a start stays a
function of the seed and the backends agree; a configuration that is too close without any
noise is refused at construction, naming the options."""

from __future__ import annotations

import numpy as np
import pytest

from auv_envs.core import simulator as simulator_module
from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.kernels import HAVE_NUMBA
from auv_envs.core.simulator import Simulator
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions

BACKENDS = ["numpy", "numba"] if HAVE_NUMBA else ["numpy"]
N = 400
#: the slots drawn anywhere along the paper pipeline with 5 m of noise: without the redraw
#: about 3 % of these resets start two vehicles closer than 2 m (the lanes 7 m apart)
RANDOM_START = dict(start={"positions_m": None}, start_arc_length_m="random",
                    position_noise_m=5.0, heading_noise_rad=0.5)  # fmt: skip
#: a tight fleet (lanes 3 m apart, no along-track offsets): about one reset in five redraws
TIGHT = dict(RANDOM_START, lateral_offsets_m=[0.0, -3.0, 3.0], along_track_offsets_m=0.0)


def _task(backend="numpy", n=N, **kw):
    return FormationTask(FormationOptions.from_kwargs(backend=backend, **kw), num_envs=n)


def _separation(pos: np.ndarray) -> np.ndarray:
    """(n,) least 3-D distance between two vehicles of each row of ``pos`` (n, V, 3)."""
    d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
    d[:, np.eye(pos.shape[1], dtype=bool)] = np.inf
    return d.min(axis=(1, 2))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kw", [RANDOM_START, TIGHT, dict(RANDOM_START, n_followers=6)],
                         ids=["paper", "tight", "six"])  # fmt: skip
def test_seeded_resets_never_start_within_collision_distance(backend, kw):
    task = _task(backend, **kw)
    for first in (0, 10_000):  # two batches of seeds, and the second reset of each env
        _, infos = task.reset(seeds=first + np.arange(N))
        assert not infos["collision"].any()
        assert infos["min_separation_m"].min() >= task.collision_distance_m
        assert _separation(task.sim.state[..., :3]).min() >= 2.0


def test_redraw_is_needed_and_only_touches_rows_that_were_too_close():
    """The configuration does start vehicles too close without the redraw (the rows that
    redraw have more draws on their stream), and the rows that did not are as before."""
    task = _task(**TIGHT)
    task.reset(seeds=np.arange(N))
    plain = FormationTask(FormationOptions.from_kwargs(**TIGHT), num_envs=N)
    plain.sim.min_start_separation_m = 0.0  # the unchecked start, same stream
    plain.reset(seeds=np.arange(N))
    too_close = _separation(plain.sim.state[..., :3]) < 2.0
    assert too_close.sum() > N // 20
    redrawn = task.sim.rng.counters > plain.sim.rng.counters
    np.testing.assert_array_equal(redrawn, too_close)
    np.testing.assert_array_equal(task.sim.state[~too_close], plain.sim.state[~too_close])
    assert not np.array_equal(task.sim.state[too_close, :, :2], plain.sim.state[too_close, :, :2])


def test_same_seed_same_start_and_batch_equals_single_envs():
    a, b = _task(**TIGHT), _task(**TIGHT)
    seeds = np.arange(N) * 7 + 3
    a.reset(seeds=seeds)
    b.reset(seeds=seeds)
    np.testing.assert_array_equal(a.sim.state, b.sim.state)
    np.testing.assert_array_equal(a.sim.rng.counters, b.sim.rng.counters)
    single = _task(n=1, **TIGHT)
    for e in np.flatnonzero(a.sim.rng.counters > a.sim.rng.counters.min())[:5]:  # redrawn
        single.reset(seeds=seeds[e : e + 1])
        np.testing.assert_array_equal(single.sim.state[0], a.sim.state[e])


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("redraws", [simulator_module.START_REDRAWS, 0])
def test_backends_give_the_same_starts(monkeypatch, redraws):
    """Bit for bit, through the redraws and (with none allowed) through the shrinking."""
    monkeypatch.setattr(simulator_module, "START_REDRAWS", redraws)
    ref, fast = _task("numpy", **TIGHT), _task("numba", **TIGHT)
    mask = np.zeros(N, dtype=bool)
    mask[::3] = True
    for t in (ref, fast):
        t.reset(seeds=np.arange(N))
        t.reset_rows(5000 + np.arange(mask.sum()), mask)  # the vector envs' auto-reset
    np.testing.assert_array_equal(ref.sim.state, fast.sim.state)
    np.testing.assert_array_equal(ref.sim.rng.counters, fast.sim.rng.counters)
    assert _separation(fast.sim.state[..., :3]).min() >= 2.0


def test_shrinking_fallback_keeps_the_drawn_direction(monkeypatch):
    """With no redraws allowed, a row too close keeps its first noise scaled by 1/2^k."""
    monkeypatch.setattr(simulator_module, "START_REDRAWS", 0)
    task, plain = _task(**TIGHT), _task(**TIGHT)
    plain.sim.min_start_separation_m = 0.0
    task.reset(seeds=np.arange(N))
    plain.reset(seeds=np.arange(N))
    assert _separation(task.sim.state[..., :3]).min() >= 2.0
    np.testing.assert_array_equal(task.sim.rng.counters, plain.sim.rng.counters)  # no draws
    moved = np.flatnonzero(np.any(task.sim.state[..., :2] != plain.sim.state[..., :2], (1, 2)))
    assert moved.size > 0
    base = FormationTask(
        FormationOptions.from_kwargs(**dict(TIGHT, position_noise_m=0.0)), num_envs=N
    )
    base.reset(seeds=np.arange(N))
    for e in moved[:10]:
        shrunk = task.sim.state[e, :, :2] - base.sim.state[e, :, :2]
        first = plain.sim.state[e, :, :2] - base.sim.state[e, :, :2]
        ratio = np.abs(shrunk).sum() / np.abs(first).sum()
        assert any(np.isclose(ratio, 0.5**k) for k in range(1, 9)) or ratio == 0.0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    ("kw", "names"),
    [
        (dict(start={"positions_m": ((0.0, 0.0, 5.0), (1.5, 0.0, 5.0), (0.0, 30.0, 5.0))}),
         ["start.positions_m[0]", "start.positions_m[1]", "collision_distance_m"]),
        (dict(start={"positions_m": None}, lateral_offsets_m=[0.0, -1.0, 7.0],
              along_track_offsets_m=0.0),
         ["lateral_offsets_m", "[0] and [1]", "collision_distance_m"]),
        (dict(start={"positions_m": None}, start_arc_length_m="random",
              lateral_offsets_m=[0.0, 0.0, 7.0], along_track_offsets_m=[0.0, 1.0, 0.0]),
         ["arc_length_range_m", "along_track_offsets_m", "collision_distance_m"]),
        (dict(start={"positions_m": None}, lateral_offsets_m=[0.0, -7.0, 7.0],
              along_track_offsets_m=[0.0, 5.0, 5.0], collision_distance_m=9.0,
              near_miss_distance_m=10.0),
         ["vehicles 0 and 1", "collision_distance_m (9.0 m)"]),
    ],
    ids=["positions", "slots", "random-arc", "large-distance"],
)  # fmt: skip
def test_refuses_starts_too_close_without_noise(backend, kw, names):
    with pytest.raises(ValueError) as err:
        _task(backend, n=1, **kw)
    for name in names:
        assert name in str(err.value)


def test_simulator_alone_checks_only_when_asked():
    close = SimConfig(
        pipeline="straight",
        lateral_offsets_m=(0.0, 1.0),
        altitudes_m=(5.0, 5.0),
        along_track_offsets_m=(0.0, 0.0),
        start=StartConfig(positions_m=None),
    )
    Simulator(close, 2).reset()  # no minimum separation: the simulator starts them as given
    with pytest.raises(ValueError, match="min_start_separation_m"):
        Simulator(close, 2, min_start_separation_m=2.0)
    with pytest.raises(ValueError, match="min_start_separation_m must be in"):
        Simulator(close, 2, min_start_separation_m=-1.0)


def test_start_still_too_close_without_noise_raises_at_reset(monkeypatch):
    """Past the construction check (e.g. a point between its samples), a start that no noise
    can fix raises rather than starting in a collision."""
    monkeypatch.setattr(Simulator, "_check_start_separation", lambda self: None)
    # lanes 1 m apart, at most 1 m of noise between two vehicles on each axis: never 2 m
    task = _task(n=4, start={"positions_m": None}, lateral_offsets_m=[0.0, -1.0, 7.0],
                 along_track_offsets_m=0.0, position_noise_m=0.25)  # fmt: skip
    with pytest.raises(ValueError, match="collision_distance_m"):
        task.reset(seeds=np.arange(4))


def test_slots_too_close_are_refused_with_fixed_start_positions():
    """The paper's fixed start positions are far apart, but slots 1 m apart would fly the fleet
    into a collision: refused, naming the offsets; a scalar leader failure after the episode's
    end (it would never happen) is refused, naming episode_length_s."""
    from auv_envs import formation_v0

    with pytest.raises(ValueError, match="formation slots.*lateral_offsets_m"):
        formation_v0.parallel_env(lateral_offsets_m=(0.0, -1.0, 7.0), along_track_offsets_m=0.0)
    with pytest.raises(ValueError, match=r"leader_failure_time must be in \[0.0, 300.0\]"):
        formation_v0.parallel_env(leader_failure_time=301.0)
