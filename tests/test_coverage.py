"""Inspection coverage: camera footprints against hand geometry, the per-metre record, gaps,
batching, resets, and the renderer's shading.

Hand computation used throughout (straight pipeline, vehicle flying parallel to it): a camera at
height h above the pipeline and horizontal distance d from it, its axis tilted t below the
horizontal towards the pipe (t = 90 deg: looking down), sees the pipeline point a metres along
the pipe from abeam at r = (a, d, h) (along, towards the pipe, down). With the axis
(0, cos t, sin t) the point is inside the cone of full angle F when
d cos t + h sin t >= cos(F/2) sqrt(a^2 + d^2 + h^2), and within range R when
a^2 + d^2 + h^2 <= R^2; so the imaged stretch is |a| <= a_max with
a_max^2 = min(((d cos t + h sin t) / cos(F/2))^2, R^2) - d^2 - h^2 (nothing when negative).
For the camera looking down (d = 0, t = 90 deg) this is the strip a_max = h tan(F/2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.geometry import PathBank
from auv_envs.core.pipelines import SEABED_DEPTH_M, arc, s_curve, straight
from auv_envs.core.simulator import Simulator
from auv_envs.tasks.coverage import (
    HAVE_NUMBA,
    CameraConfig,
    CoverageTracker,
    mountings_from_offsets,
)

FOV = math.radians(60.0)
RANGE = 10.0
TILT = math.radians(45.0)
ALT = 5.0  # the paper's altitude above the pipeline (m)
OFFSETS = np.array([0.0, -7.0, 7.0])  # leader, right follower, left follower (m, + left)
L0 = np.array([0.0, 5.0, 5.0])  # along-track offsets behind the leader (m)
BACKENDS = ["numpy", "numba"] if HAVE_NUMBA else ["numpy"]


def half_length(d: float, h: float, tilt: float, fov: float = FOV, rng: float = RANGE) -> float:
    """Hand footprint: half the imaged stretch along a straight pipe (module docstring); NaN
    when the camera images nothing."""
    dot = d * math.cos(tilt) + h * math.sin(tilt)
    if dot <= 0.0:
        return math.nan
    a2 = min((dot / math.cos(fov / 2)) ** 2, rng**2) - d * d - h * h
    return math.sqrt(a2) if a2 >= 0.0 else math.nan


def formation_positions(pipe, sigma, offsets, heading_offset=0.0, extra_lateral=None):
    """Vehicles exactly on their slots over a straight ``pipe``: (positions (V, 3), headings
    (V,), sigma (V,)); ``extra_lateral`` (V,) moves vehicles further out (m, away from the
    pipe on their own side)."""
    sigma = np.asarray(sigma, dtype=float)
    pt = pipe.evaluate(sigma)
    d = np.asarray(offsets, dtype=float).copy()
    if extra_lateral is not None:
        d = d + np.sign(d) * np.asarray(extra_lateral, dtype=float)
    x = pt.x - d * np.sin(pt.psi)
    y = pt.y + d * np.cos(pt.psi)
    q = np.stack([x, y, pt.z - ALT], axis=-1)
    return q, pt.psi + heading_offset, sigma


def fly(tracker, pipe, leader_sigmas, offsets=OFFSETS, env=None, **kwargs):
    """Step a one-env tracker along ``leader_sigmas`` with the formation on its slots."""
    hits = []
    for s0 in leader_sigmas:
        q, psi, s = formation_positions(pipe, s0 - L0[: len(offsets)], offsets, **kwargs)
        hits.append(tracker.update(q[None], psi[None], s[None]))
    return np.concatenate(hits)


def hand_fractions(first_bin, last_bin, intervals):
    """(at_least_1, at_least_2, all) over bins first..last (centres k + 0.5) imaged by the
    union intervals [lo, hi] of each camera (None: that camera images nothing)."""
    c = np.arange(first_bin, last_bin + 1) + 0.5
    per = np.array(
        [np.zeros_like(c, bool) if iv is None else (c >= iv[0]) & (c <= iv[1]) for iv in intervals]
    )
    n = per.sum(axis=0)
    return (n >= 1).mean(), (n >= 2).mean(), (n == len(intervals)).mean()


# ---------------------------------------------------------------------- configuration
def test_defaults_image_the_paper_formation() -> None:
    a_leader = half_length(0.0, ALT, math.pi / 2)
    a_follower = half_length(7.0, ALT, TILT)
    assert a_leader == pytest.approx(ALT * math.tan(FOV / 2))  # the footprint 2 h tan(F/2)
    assert 4.0 < a_follower < 5.0  # cone-limited: sqrt(96 - 74) = 4.69 m
    cam = CameraConfig()
    assert cam.fov_rad == pytest.approx(FOV) and cam.range_m == RANGE
    assert cam.side_tilt_rad == pytest.approx(TILT)
    assert mountings_from_offsets(OFFSETS) == ("down", "left", "right")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"fov_rad": 0.0}, "camera.fov_rad"),
        ({"fov_rad": 3.2}, "camera.fov_rad"),
        ({"fov_rad": "1.0"}, "camera.fov_rad"),
        ({"range_m": -1.0}, "camera.range_m"),
        ({"range_m": math.inf}, "camera.range_m"),
        ({"side_tilt_rad": 2.0}, "camera.side_tilt_rad"),
        ({"mounting": ("down", "up")}, r"camera.mounting\[1\]"),
        ({"mounting": "down"}, "camera.mounting"),
    ],
)
def test_camera_config_rejects_bad_values(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        CameraConfig(**kwargs)


def test_tracker_rejects_bad_input() -> None:
    pipe = straight(50.0)
    with pytest.raises(ValueError, match="camera.mounting has 2 entries"):
        CoverageTracker([pipe], OFFSETS, camera=CameraConfig(mounting=("down", "left")))
    with pytest.raises(ValueError, match="bin_width_m"):
        CoverageTracker([pipe], OFFSETS, bin_width_m=0.0)
    with pytest.raises(ValueError, match="bin_width_m = 80"):
        CoverageTracker([pipe], OFFSETS, bin_width_m=80.0)
    with pytest.raises(ValueError, match="search_margin_m"):
        CoverageTracker([pipe], OFFSETS, search_margin_m=-1.0)
    with pytest.raises(ValueError, match="num_envs"):
        CoverageTracker([pipe], OFFSETS, num_envs=0)
    with pytest.raises(ValueError, match="backend"):
        CoverageTracker([pipe], OFFSETS, backend="gpu")
    tr = CoverageTracker([pipe], OFFSETS, num_envs=2)
    q, psi, s = formation_positions(pipe, 20.0 - L0, OFFSETS)
    with pytest.raises(ValueError, match="positions_m must have shape"):
        tr.update(q[None], psi[None].repeat(2, 0), s[None].repeat(2, 0))
    with pytest.raises(ValueError, match="pipeline_index"):
        tr.update(q[None].repeat(2, 0), psi[None].repeat(2, 0), s[None].repeat(2, 0), [0, 1])
    bad = s[None].repeat(2, 0)
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="sigma_m must be finite"):
        tr.update(q[None].repeat(2, 0), psi[None].repeat(2, 0), bad)
    with pytest.raises(ValueError, match="mask must have shape"):
        tr.reset(np.ones(3, bool))


# ---------------------------------------------------------------------- footprint geometry
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("heading", [0.0, 0.7])
def test_one_snapshot_images_the_hand_footprint(backend: str, heading: float) -> None:
    pipe = straight(100.0, heading_rad=heading)
    tr = CoverageTracker([pipe], OFFSETS, backend=backend)
    q, psi, s = formation_positions(pipe, 50.3 - L0, OFFSETS)
    hits = tr.update(q[None], psi[None], s[None])
    centres = np.arange(tr.n_bins) + 0.5
    for v, (d, tilt) in enumerate([(0.0, math.pi / 2), (7.0, TILT), (7.0, TILT)]):
        a = half_length(d, ALT, tilt)
        expected = np.abs(centres - s[v]) <= a
        np.testing.assert_array_equal(tr.seen[0, :, v], expected, err_msg=f"vehicle {v}")
        assert hits[0, v] == expected.sum() > 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_side_camera_tilt_and_direction(backend: str) -> None:
    """The pipe abeam of a follower lies 35.5 deg below its horizon: a horizontal 60-deg camera
    misses it, an 80-deg one sees it, and a follower flying backwards looks away from it."""
    pipe = straight(100.0)
    q, psi, s = formation_positions(pipe, 50.0 - L0, OFFSETS)
    centres = np.arange(100) + 0.5
    cases = [
        (CameraConfig(side_tilt_rad=0.0), psi, None),
        (CameraConfig(side_tilt_rad=0.0, fov_rad=math.radians(80.0)), psi, math.radians(80.0)),
        (CameraConfig(), psi + math.pi, None),
    ]
    for camera, headings, fov in cases:
        tr = CoverageTracker([pipe], OFFSETS, camera=camera, backend=backend)
        hits = tr.update(q[None], headings[None], s[None])
        for v in (1, 2):
            if fov is None:
                assert hits[0, v] == 0
                continue
            a = half_length(7.0, ALT, 0.0, fov=fov)
            np.testing.assert_array_equal(tr.seen[0, :, v], np.abs(centres - s[v]) <= a)
            assert hits[0, v] > 0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "camera", [CameraConfig(), CameraConfig(range_m=8.7), CameraConfig(fov_rad=math.radians(40))]
)
def test_formation_on_slots_reaches_the_footprint_coverage(backend, camera) -> None:
    """Hand: each camera images the union of its footprints, [sigma_start - a, sigma_end + a];
    the inspected stretch is the bins whose centre the leader's target passed, 20..120 m."""
    pipe = straight(200.0)
    tr = CoverageTracker([pipe], OFFSETS, camera=camera, backend=backend)
    leader = np.arange(200, 1201) * 0.1  # 20.0 .. 120.0 m in 0.1 m steps
    fly(tr, pipe, leader)
    intervals = []
    for v, (d, tilt) in enumerate([(0.0, math.pi / 2), (7.0, TILT), (7.0, TILT)]):
        a = half_length(d, ALT, tilt, camera.fov_rad, camera.range_m)
        assert 2 * a > 0.1  # footprints overlap from step to step: the union is an interval
        intervals.append((leader[0] - L0[v] - a, leader[-1] - L0[v] + a))
    want = hand_fractions(20, 119, intervals)
    got = tr.summary()
    np.testing.assert_allclose([got["at_least_1"][0], got["at_least_2"][0], got["all"][0]], want)
    assert got["inspected_m"][0] == 100.0
    assert got["longest_gap_m"][0] == 0.0
    if camera.range_m == 8.7:  # range-limited followers (sqrt(8.7^2 - 74) = 1.3 m) fall short
        assert want[2] < 1.0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("drift_m", [-3.0, 1.0, 3.0, 20.0])
def test_drifting_off_the_lane_loses_coverage(backend: str, drift_m: float) -> None:
    """Follower 1 flies drift_m further out than its lane (negative: closer to the pipe)."""
    pipe = straight(200.0)
    tr = CoverageTracker([pipe], OFFSETS, backend=backend)
    leader = np.arange(200, 1201) * 0.1
    hits = fly(tr, pipe, leader, extra_lateral=np.array([0.0, drift_m, 0.0]))
    a_drift = half_length(7.0 + drift_m, ALT, TILT)
    intervals = []
    for v, a in enumerate(
        [half_length(0.0, ALT, math.pi / 2), a_drift, half_length(7.0, ALT, TILT)]
    ):
        iv = None if math.isnan(a) else (leader[0] - L0[v] - a, leader[-1] - L0[v] + a)
        intervals.append(iv)
    want = hand_fractions(20, 119, intervals)
    got = tr.summary()
    np.testing.assert_allclose([got["at_least_1"][0], got["at_least_2"][0], got["all"][0]], want)
    if drift_m >= 3.0:  # 10 m out, 11.2 m from the pipe: beyond the range limit
        assert math.isnan(a_drift) and not hits[:, 1].any() and got["all"][0] == 0.0
        assert got["at_least_1"][0] == 1.0 and got["at_least_2"][0] == 1.0


def test_vehicle_20_m_off_its_lane_images_nothing() -> None:
    pipe = straight(200.0)
    for v in range(3):
        tr = CoverageTracker([pipe], OFFSETS)
        extra = np.zeros(3)
        extra[v] = 20.0
        if v == 0:  # the leader has no side: move it 20 m to the left
            q, psi, s = formation_positions(pipe, 50.0 - L0, OFFSETS)
            q[0, 1] += 20.0
            hits = tr.update(q[None], psi[None], s[None])
        else:
            hits = fly(tr, pipe, [50.0, 60.0, 70.0], extra_lateral=extra)
        assert not hits[:, v].any() and not tr.seen[0, :, v].any()
        assert hits[:, [u for u in range(3) if u != v]].all()


# ---------------------------------------------------------------------- gaps
@pytest.mark.parametrize("bin_width", [1.0, 0.5])
def test_gap_is_measured_exactly(bin_width: float) -> None:
    """One AUV (looking down) flies 10..60 m, 20 m off the lane over [30, 40) and [50, 57):
    the footprint a = 5 tan 30 = 2.887 m leaves the bin centres in (29.9 + a, 40 - a) and in
    (49.9 + a, 57 - a) unseen: (32.79, 37.11) and (52.79, 54.11) m."""
    pipe = straight(100.0)
    tr = CoverageTracker([pipe], [0.0], bin_width_m=bin_width)
    sigmas = np.arange(100, 601) * 0.1
    off = ((sigmas >= 30.0) & (sigmas < 40.0)) | ((sigmas >= 50.0) & (sigmas < 57.0))
    for s0, o in zip(sigmas, off, strict=True):
        q, psi, s = formation_positions(pipe, [s0], [0.0])
        q[0, 1] += 20.0 * o
        tr.update(q[None], psi[None], s[None])
    a = half_length(0.0, ALT, math.pi / 2)
    on = sigmas[~off]
    centres = (np.arange(tr.n_bins) + 0.5) * bin_width
    inspected = (centres >= 10.0) & (centres <= 60.0)
    gaps = []
    for lo, hi in ((29.9 + a, 40.0 - a), (49.9 + a, 57.0 - a)):
        gaps.append(np.count_nonzero((centres > lo) & (centres < hi)) * bin_width)
    assert gaps == [4.0, 1.0]  # by hand: centres 33.5..36.5 and 53.5 (0.5 m: 53.25, 53.75)
    got = tr.summary()
    assert got["longest_gap_m"][0] == max(gaps)
    assert got["inspected_m"][0] == inspected.sum() * bin_width
    assert got["at_least_1"][0] == pytest.approx(1.0 - sum(gaps) / (inspected.sum() * bin_width))
    assert on.min() == 10.0  # the whole inspected stretch starts and ends seen
    assert got["at_least_2"][0] == 0.0 and got["all"][0] == got["at_least_1"][0]  # one vehicle


def test_leader_index_sets_the_inspected_stretch() -> None:
    """Env 1 measures the stretch on follower 1's target, l0 = 5 m behind the leader's."""
    pipe = straight(200.0)
    tr = CoverageTracker([pipe], OFFSETS, num_envs=2)
    for s0 in np.arange(200, 1201) * 0.1:
        q, psi, s = formation_positions(pipe, s0 - L0, OFFSETS)
        tr.update(q[None].repeat(2, 0), psi[None].repeat(2, 0), s[None].repeat(2, 0),
                  leader_index=np.array([0, 1]))  # fmt: skip
    first, last = tr.inspected_range()
    np.testing.assert_array_equal(first, [20, 15])  # centres from 20.5 m / 15.5 m
    np.testing.assert_array_equal(last, [119, 114])
    with pytest.raises(ValueError, match="leader_index"):
        tr.update(q[None].repeat(2, 0), psi[None].repeat(2, 0), s[None].repeat(2, 0),
                  leader_index=np.array([0, 3]))  # fmt: skip


def test_nothing_inspected_yet() -> None:
    tr = CoverageTracker([straight(50.0)], OFFSETS, num_envs=2)
    got = tr.summary()
    assert np.isnan(got["all"]).all() and (got["inspected_m"] == 0).all()
    assert (got["longest_gap_m"] == 0).all()


# ---------------------------------------------------------------------- batching and resets
def _random_flight(bank, pidx, steps, seed):
    """Vehicles near their slots with along-track, lateral and heading noise, on the pipelines
    ``pidx`` (E,) of ``bank``: lists of (q (E, V, 3), psi (E, V), sigma (E, V))."""
    rng = np.random.default_rng(seed)
    E = len(pidx)
    out = []
    lead = 15.0 + rng.uniform(0, 5, E)
    for _ in range(steps):
        lead = lead + 0.4
        sigma = lead[:, None] - L0[None, :] + rng.normal(0, 0.3, (E, 3))
        pt = bank.lookup(np.broadcast_to(pidx[:, None], sigma.shape), sigma)
        d = OFFSETS + rng.normal(0, 1.5, (E, 3))
        along = rng.normal(0, 1.0, (E, 3))
        x = pt.x - d * np.sin(pt.psi) + along * np.cos(pt.psi)
        y = pt.y + d * np.cos(pt.psi) + along * np.sin(pt.psi)
        q = np.stack([x, y, pt.z - ALT + rng.normal(0, 0.5, (E, 3))], axis=-1)
        out.append((q, pt.psi + rng.normal(0, 0.2, (E, 3)), sigma))
    return out


@pytest.fixture(scope="module")
def bank() -> PathBank:
    return PathBank([straight(150.0), arc(60.0), s_curve(60.0)])


@pytest.mark.parametrize("backend", BACKENDS)
def test_batch_equals_single_envs(bank: PathBank, backend: str) -> None:
    pidx = np.array([2, 0, 1, 2])
    flight = _random_flight(bank, pidx, 250, seed=3)
    batch = CoverageTracker(bank, OFFSETS, num_envs=4, backend=backend)
    singles = [CoverageTracker(bank, OFFSETS, backend=backend) for _ in pidx]
    for q, psi, s in flight:
        hb = batch.update(q, psi, s, pidx)
        for e, tr in enumerate(singles):
            he = tr.update(q[e : e + 1], psi[e : e + 1], s[e : e + 1], pidx[e : e + 1])
            np.testing.assert_array_equal(he[0], hb[e])
    got = batch.summary()
    assert got["inspected_m"].min() > 90.0 and np.nanmin(got["at_least_1"]) > 0.5
    for e, tr in enumerate(singles):
        np.testing.assert_array_equal(tr.seen[0], batch.seen[e])
        np.testing.assert_array_equal(tr.counts(0), batch.counts(e))
        one = tr.summary()
        for key, value in got.items():
            assert value[e] == one[key][0], key
    masked = batch.summary(np.array([False, True, False, True]))
    assert np.isnan(masked["all"][[0, 2]]).all()
    np.testing.assert_array_equal(masked["all"][[1, 3]], got["all"][[1, 3]])


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
def test_numba_kernel_matches_numpy(bank: PathBank) -> None:
    pidx = np.array([0, 1, 2, 1, 0])
    trs = [CoverageTracker(bank, OFFSETS, num_envs=5, backend=b) for b in ("numpy", "numba")]
    for q, psi, s in _random_flight(bank, pidx, 200, seed=7):
        h = [tr.update(q, psi, s, pidx) for tr in trs]
        np.testing.assert_array_equal(h[0], h[1])
    np.testing.assert_array_equal(trs[0].seen, trs[1].seen)
    assert trs[0].seen.sum() > 1000


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
def test_numba_summary_matches_numpy(bank: PathBank) -> None:
    """The compiled summary (one pass over the ended envs' inspected bins) gives the NumPy
    reference's values bit for bit, for every env, masks and envs with nothing inspected."""
    pidx = np.array([0, 1, 2, 1, 0, 2])
    trs = [CoverageTracker(bank, OFFSETS, num_envs=6, backend=b) for b in ("numpy", "numba")]
    masks = [None, np.array([True, False, True, False, False, True]), np.zeros(6, bool)]
    for i, (q, psi, s) in enumerate(_random_flight(bank, pidx, 120, seed=13)):
        if i == 40:  # env 3 restarts: a short record beside long ones
            for tr in trs:
                tr.reset(np.arange(6) == 3)
        for tr in trs:
            tr.update(q, psi, s, pidx)
        if i % 30 == 0 or i == 119:
            for m in masks:
                ref, got = trs[0].summary(m), trs[1].summary(m)
                for key in ref:
                    np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    assert np.nanmin(trs[1].summary()["longest_gap_m"]) >= 0.0
    for tr in trs:
        tr.reset(np.arange(6) == 1)  # nothing inspected: NaN fractions, 0 m
    ref, got = trs[0].summary(), trs[1].summary()
    assert np.isnan(got["all"][1]) and got["inspected_m"][1] == 0.0
    for key in ref:
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)


def test_search_window_misses_nothing_on_curves(bank: PathBank) -> None:
    """The tested bins (range + 2 m around the abeam arc length) hold everything a brute-force
    search (a 60 m margin) finds, along-track errors of ~1 m and curves of 60 m radius."""
    pidx = np.array([1, 2, 1])
    trs = [CoverageTracker(bank, OFFSETS, num_envs=3, search_margin_m=m) for m in (2.0, 60.0)]
    for q, psi, s in _random_flight(bank, pidx, 200, seed=11):
        for tr in trs:
            tr.update(q, psi, s, pidx)
    np.testing.assert_array_equal(trs[0].seen, trs[1].seen)


def test_reset_clears_only_the_masked_envs(bank: PathBank) -> None:
    pidx = np.array([0, 1, 2])
    tr = CoverageTracker(bank, OFFSETS, num_envs=3)
    for q, psi, s in _random_flight(bank, pidx, 100, seed=5):
        tr.update(q, psi, s, pidx)
    before = tr.seen.copy()
    kept = tr.summary()
    tr.reset(np.array([True, False, True]))
    assert not tr.seen[[0, 2]].any()
    np.testing.assert_array_equal(tr.seen[1], before[1])
    after = tr.summary()
    assert np.isnan(after["all"][[0, 2]]).all() and (after["inspected_m"][[0, 2]] == 0).all()
    assert after["all"][1] == kept["all"][1]
    tr.reset()
    assert not tr.seen.any()


def test_update_twice_on_the_same_state_changes_nothing(bank: PathBank) -> None:
    pidx = np.array([1])
    tr = CoverageTracker(bank, OFFSETS)
    for q, psi, s in _random_flight(bank, pidx, 30, seed=2):
        tr.update(q, psi, s, pidx)
    seen, summary = tr.seen.copy(), tr.summary()
    tr.update(q, psi, s, pidx)
    np.testing.assert_array_equal(tr.seen, seen)
    assert tr.summary()["all"][0] == summary["all"][0]


def test_simulator_slots_image_with_every_camera() -> None:
    """The paper's formation (default offsets and altitudes) spawned in its slots."""
    config = SimConfig(pipeline="paper", start=StartConfig(positions_m=None, arc_length_m=40.0))
    sim = Simulator(config, num_envs=2)
    sim.reset(seeds=np.array([0, 1]))
    o = sim.observables()
    tr = CoverageTracker(sim.pipeline_bank, sim.lateral_offsets, num_envs=2)
    hits = tr.update(o.target_xyz, sim.state[..., 3], o.sigma, sim.pipeline_index, o.s_e)
    assert tr.mounting == ("down", "left", "right")
    assert (hits > 0).all()
    assert np.allclose(o.target_xyz[..., 2], SEABED_DEPTH_M - ALT)


# ---------------------------------------------------------------------- rendering
def test_renderer_shades_the_imaged_bins() -> None:
    from auv_envs.render import TopViewRenderer

    pipe = np.stack([np.linspace(0.0, 100.0, 201), np.zeros(201)], axis=1)
    r = TopViewRenderer(pipe, [pipe], ["leader"], 320, 240, trail_length=0, show_coverage=True)
    pos, psi = np.array([[50.0, 30.0, 5.0]]), np.zeros(1)
    plain = r.render(pos, psi)
    counts = np.zeros(100, dtype=int)
    counts[10:40] = 1
    shaded = r.render(pos, psi, coverage=counts)
    changed = np.nonzero(np.any(plain != shaded, axis=2))
    cols = changed[1]
    lo, hi = r.world_to_pixel(np.array([[10.0, 0.0], [40.0, 0.0]]))[:, 0]
    assert cols.size > 50 and cols.min() >= lo - 3 and cols.max() <= hi + 3
    px = shaded[changed].astype(int)
    assert (px[:, 1] > px[:, 0]).mean() > 0.9  # green
    assert np.array_equal(r.render(pos, psi), plain)  # no coverage: back to the plain pipe
    with pytest.raises(ValueError, match="coverage must be a 1-D"):
        r.render(pos, psi, coverage=-counts)
    r.close()
    r2 = TopViewRenderer(pipe, [pipe], ["leader"], 320, 240)
    with pytest.raises(ValueError, match="show_coverage=True"):
        r2.render(pos, psi, coverage=counts)
    r2.close()
