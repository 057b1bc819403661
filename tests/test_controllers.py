"""The paper's analytic controllers: the regularised heading law, the Lyapunov decrease of the
path-following loop, convergence where a closest-point projection fails, the speed bounds and
the residual of the paper's speed-adaptation law on a curve (and its removal by feed-forward)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_controller, run_closed_loop

from auv_envs.control import (
    CoordinationGains,
    PathFollowingGains,
    approach_angle,
    coordination_error,
    follower_desired_speed,
    lyapunov_v1,
    sin_difference_quotient,
    speed_command,
    yaw_rate_command,
)
from auv_envs.core import pipelines
from auv_envs.core import state as st
from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.simulator import Simulator
from auv_envs.core.vehicles import KinematicModel, KinematicParams


# ------------------------------------------------------------------ sin-difference quotient
def test_sin_difference_quotient_matches_the_quotient_away_from_the_diagonal() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(-np.pi, np.pi, 5000)
    b = rng.uniform(-np.pi, np.pi, 5000)
    keep = np.abs(a - b) > 1e-3
    a, b = a[keep], b[keep]
    ref = (np.sin(a) - np.sin(b)) / (a - b)
    # The reference itself loses ~eps / |a - b| <= 2e-13 to cancellation.
    np.testing.assert_allclose(sin_difference_quotient(a, b), ref, rtol=1e-9, atol=1e-12)


def test_sin_difference_quotient_is_regular_on_the_diagonal() -> None:
    a = np.array([0.0, 0.3, -1.2, np.pi / 2, 3.0])
    with np.errstate(all="raise"):  # any division by zero / invalid op would raise here
        q = sin_difference_quotient(a, a.copy())
        near = sin_difference_quotient(a + 1e-12, a)
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(q, np.cos(a), atol=1e-15)  # the limit is d sin / da = cos a
    np.testing.assert_allclose(near, np.cos(a), atol=1e-11)  # and it is continuous there


def test_yaw_rate_command_is_finite_when_psi_e_equals_delta() -> None:
    g = PathFollowingGains(r_max=100.0)
    y_e = np.array([-3.0, -0.5, 0.0, 0.7, 12.0])
    v_t = np.full(5, 1.2)
    delta, ddelta = approach_angle(y_e, v_t, g)
    psi_e = delta.copy()  # exactly on the diagonal
    s_e, c, s_dot = np.full(5, 0.4), np.full(5, 0.02), np.full(5, 1.1)
    with np.errstate(all="raise"):
        r = yaw_rate_command(s_e, y_e, psi_e, v_t, c, s_dot, g)
    assert np.all(np.isfinite(r))
    # On the diagonal sigma = cos(delta) and the k2 term vanishes:
    # r = delta' - y_e v_t cos(delta) + c s'.
    y_dot = -c * s_dot * s_e + v_t * np.sin(psi_e)
    expected = ddelta * y_dot - y_e * v_t * np.cos(delta) + c * s_dot
    np.testing.assert_allclose(r, expected, rtol=1e-12, atol=1e-14)


def test_approach_angle_shape_and_derivative() -> None:
    g = PathFollowingGains()
    y = np.linspace(-20.0, 20.0, 401)
    delta, ddelta = approach_angle(y, np.ones_like(y), g)
    assert np.all(np.abs(delta) <= g.theta_a)
    assert np.all(delta * y <= 0.0)  # steers back toward the path: y_e sin(delta) <= 0
    h = 1e-6
    fd = (approach_angle(y + h, np.ones_like(y), g)[0] - approach_angle(y - h, 1.0, g)[0]) / (2 * h)
    np.testing.assert_allclose(ddelta, fd, atol=1e-8)  # central difference error ~ h^2
    back, _ = approach_angle(y, -np.ones_like(y), g)
    np.testing.assert_allclose(back, -delta)  # sign(v_t) flips it


# ----------------------------------------------------------------- one vehicle, closed loop
def _single_vehicle(position, heading: float, dt: float, wide: bool = True) -> tuple:
    cfg = SimConfig(
        pipeline=pipelines.circle(30.0, turns=3),
        lateral_offsets_m=(0.0,),
        along_track_offsets_m=(0.0,),
        dt_s=dt,
        start=StartConfig(positions_m=(position,), headings_rad=heading, speed_mps=1.0),
    )
    sim = Simulator(cfg)
    if wide:  # widen the yaw-rate saturation so that the Lyapunov argument applies throughout
        sim.model = KinematicModel(KinematicParams(max_yaw_rate_rad_s=10.0))
    sim.reset(seeds=np.array([0]))
    g = PathFollowingGains(r_max=10.0) if wide else PathFollowingGains()
    return sim, make_controller(sim, path_gains=g), g


@pytest.mark.parametrize(
    "position, heading",
    [((0.0, -10.0, 5.0), -1.0), ((5.0, -8.0, 5.0), 1.2)],
    ids=["10m-out-heading-away", "8m-out-steep"],
)
def test_lyapunov_v1_never_increases(position, heading: float) -> None:
    dt = 0.01
    sim, ctrl, g = _single_vehicle(position, heading, dt)
    v1, r_cmd = [], []

    def record(sim, inp, cmd, _ds):
        delta, _ = approach_angle(inp.y_e, inp.v_t, g)
        v1.append(float(lyapunov_v1(inp.s_e, inp.y_e, inp.psi_e, delta)[0, 0]))
        r_cmd.append(float(cmd[0, 0, 1]))

    run_closed_loop(sim, ctrl, int(30.0 / dt), record)
    v1 = np.array(v1)
    # The yaw rate never saturated, so V1' = -k1 s_e^2 + y_e v_t sin(delta) - k2(...)^2 <= 0
    # holds in continuous time; the zero-order hold of r over dt = 0.01 s perturbs the step by
    # O(dt^2): allow a 1e-6 relative increase per step (plus a round-off floor).
    assert np.max(np.abs(r_cmd)) < g.r_max
    assert np.all(np.diff(v1) <= 1e-6 * v1[:-1] + 1e-18)
    assert v1[0] > 30.0  # started far from the path...
    assert v1[-1] < 1e-6 * v1[0]  # ...and V1 really decreased to (nearly) zero
    assert sim.state[0, 0, st.S] < sim.path_lengths()[0, 0]  # never clamped at the end


@pytest.mark.parametrize("wide", [True, False], ids=["wide-yaw-limits", "default-gains"])
def test_cross_track_error_converges_from_beyond_the_radius_of_curvature(wide: bool) -> None:
    # 45 m outside a 30 m circle: y_e = -45 m, |y_e| > 1/c_c. The virtual-target law
    # s' = k1 s_e + v_t cos(psi_e) has no 1/(1 - c_c y_e) singularity.
    sim, ctrl, _ = _single_vehicle((0.0, -45.0, 5.0), 0.0, dt=0.1, wide=wide)
    y0 = sim.observables().y_e[0, 0]
    assert y0 == pytest.approx(-45.0, abs=1e-6)
    run_closed_loop(sim, ctrl, 2000)  # 200 s, about 1.1 laps: shorter than the 3-lap path
    o = sim.observables()
    assert abs(o.y_e[0, 0]) < 0.05
    assert abs(o.s_e[0, 0]) < 0.05
    assert sim.state[0, 0, st.S] < sim.path_lengths()[0, 0]


# ---------------------------------------------------------------------------- speed bounds
def test_speed_command_stays_within_bounds_in_the_paper_transient() -> None:
    sim = Simulator(SimConfig())
    sim.reset(seeds=np.array([0]))
    ctrl = make_controller(sim, "paper")
    g = ctrl.path_gains
    cmds = []
    run_closed_loop(sim, ctrl, 600, lambda s, i, c, d: cmds.append(c[..., 0].copy()))
    v = np.array(cmds)
    assert np.all(v >= g.v_min) and np.all(v <= g.v_max)
    # Not vacuous: the followers start 7 m off their slots, so (2/pi) k_v atan(7) ~ 2.7 m/s
    # of adaptation pushes one follower into the upper bound.
    assert np.isclose(v[..., 1:].max(), g.v_max) or np.isclose(v[..., 1:].min(), g.v_min)


def test_follower_speed_law_saturates_and_zeroes_its_derivative() -> None:
    g, coord = PathFollowingGains(), CoordinationGains(variant="paper")
    ds = np.array([-1e3, -5.0, -0.01, 0.0, 0.01, 5.0, 1e3])
    v, v_dot = follower_desired_speed(ds, np.zeros(7), np.full(7, 7.0), 1.0, np.ones(7), coord, g)
    assert np.all((v >= g.v_min) & (v <= g.v_max))
    sat = (v == g.v_min) | (v == g.v_max)
    assert sat[0] and sat[-1] and not sat[3]
    np.testing.assert_array_equal(v_dot[sat], 0.0)
    assert v[3] == pytest.approx(1.0)  # no error, no curvature: the leader's speed
    cmd = speed_command(np.array([1.0, 1.0, 1.4]), np.array([-50.0, 50.0, 0.0]), g)
    np.testing.assert_allclose(cmd, [g.v_min, g.v_max, 1.4])  # 1.4 m/s: inside the bounds


def test_coordination_error_is_zero_in_the_formation_slot() -> None:
    base = pipelines.paper()
    s1 = np.linspace(10.0, 350.0, 50)
    for d, l0 in ((7.0, 5.0), (-7.0, 5.0), (0.0, 0.0)):
        sigma = s1 - l0
        slot = sigma - d * (base.evaluate(sigma).psi - base.psi[0])  # the slot on its own path
        err, c1 = coordination_error(base, s1, slot, d, l0)
        np.testing.assert_allclose(err, 0.0, atol=1e-12)
        np.testing.assert_allclose(c1, base.evaluate(sigma).curvature)
        err, _ = coordination_error(base, s1, slot - 0.3, d, l0)  # 0.3 m behind the slot
        np.testing.assert_allclose(err, 0.3, atol=1e-12)


# ------------------------------------------------------------- speed law on a constant curve
@pytest.mark.parametrize("d", [7.0, -7.0])
@pytest.mark.parametrize("variant", ["paper", "feedforward"])
def test_follower_steady_delta_s_on_an_arc(variant: str, d: float) -> None:
    radius, v1, k_v = 50.0, 1.0, CoordinationGains().k_v
    cfg = SimConfig(
        pipeline=pipelines.circle(radius, turns=1),
        lateral_offsets_m=(0.0, d),
        along_track_offsets_m=(0.0, 5.0),
        leader_speed_mps=v1,
        start=StartConfig(positions_m=None, arc_length_m=20.0, speed_mps=v1),
    )
    sim = Simulator(cfg)
    sim.reset(seeds=np.array([0]))
    ctrl = make_controller(sim, variant)
    hist = []
    run_closed_loop(sim, ctrl, 1500, lambda s, i, c, ds: hist.append(ds[0, 1]))  # 150 s
    tail = np.array(hist[-200:])
    assert np.ptp(tail) < 1e-6  # steady
    assert sim.state[0, 0, st.S] < sim.path_lengths()[0, 0]
    if variant == "paper":
        # Steady state of Delta s' = (1 - d c) v1 - v_n with v_n = v1 + (2/pi) k_v atan(Delta s):
        # (2/pi) k_v atan(Delta s) = -d c v1  =>  Delta s = tan(-pi d c v1 / (2 k_v)),
        # ~ -pi d c v1 / (2 k_v) = -/+0.0733 m. The closed loop reaches it to the path-following
        # error (~1e-10 m here); 1e-5 m is the budget, and within 1 % of the first-order form.
        exact = np.tan(-np.pi * d * v1 / (radius * 2.0 * k_v))
        assert tail[-1] == pytest.approx(exact, abs=1e-5)
        assert tail[-1] == pytest.approx(-np.pi * d * v1 / (2.0 * k_v * radius), rel=0.01)
    else:
        assert abs(tail[-1]) < 1e-6  # the (1 - d c) feed-forward removes the residual
