"""The ``current_aware`` path follower: integral current estimate with crab-angle compensation
(docs/method.md, section 8). Its law against the paper's, its Lyapunov function, the cross-track
error in a constant current (straight pipeline and the paper's mission), no current, resets of
the estimate, anti-windup from a far start, batching."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401
from agents import AnalyticPolicy
from auv_envs import formation_v0
from auv_envs.control import (
    CurrentAwareGains,
    PathFollowingGains,
    approach_angle,
    current_aware_yaw_rate_command,
    integrate_current_estimate,
    yaw_rate_command,
)
from auv_envs.control.fleet_controller import FleetController, FleetInputs
from auv_envs.core import pipelines
from auv_envs.core.vehicles import KinematicModel

G = PathFollowingGains()
CA = CurrentAwareGains()
#: the paper mission's first leg heads -45 deg: a current toward +45 deg crosses it (to the left)
CROSS_FIRST_LEG_RAD = math.pi / 4


def cross_current(direction_rad: float, speed_mps: float = 0.3) -> dict:
    return {"mean_speed_mps": speed_mps, "mean_direction_rad": direction_rad, "max_speed_mps": 1.0}


def run_formation(path_variant: str, **options) -> dict[str, np.ndarray]:
    """One formation_v0 episode under the feed-forward policy; records every agent's errors and
    (current_aware) the estimates after each step."""
    env = formation_v0.parallel_env(**options)
    policy = AnalyticPolicy(env, variant="feedforward", path_variant=path_variant)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    names = env.possible_agents
    rec = {"t": [], "y_e": [], "estimate": []}
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs))
        rec["t"].append(env.unwrapped.task.sim.time_s[0])
        rec["y_e"].append([infos[a]["cross_track_error"] for a in names])
        c = policy.current_estimate
        rec["estimate"].append(np.zeros((len(names), 2)) if c is None else c[0])
    return {k: np.asarray(v) for k, v in rec.items()}


def steady_abs_y_e(rec: dict[str, np.ndarray], window_s: float = 50.0) -> np.ndarray:
    """max |y_e| per agent over the episode's last ``window_s``."""
    sel = rec["t"] > rec["t"][-1] - window_s + 1e-9
    return np.abs(rec["y_e"][sel]).max(axis=0)


# ------------------------------------------------------------------ the law itself
def test_law_equals_the_papers_without_estimate_on_abeam_targets() -> None:
    """C_hat = 0 and C_hat' ~ 0 (gamma tiny), the target abeam and staying abeam (s_e = 0 and
    s_e' = c_c s' y_e = 0: on a straight, or on the path on a curve): the paper's command."""
    ca = CurrentAwareGains(gamma=1e-200)
    rng = np.random.default_rng(0)
    n = 4000
    y_e = rng.uniform(-5.0, 5.0, n)
    curv = rng.uniform(-0.03, 0.03, n)
    on_curve = np.arange(n) % 2 == 0
    y_e[on_curve], curv[~on_curve] = 0.0, 0.0
    psi_e = rng.uniform(-math.pi, math.pi, n)
    v_t = rng.uniform(0.3, 1.5, n)
    s_dot = rng.uniform(0.0, 1.5, n)
    s_e = np.zeros(n)
    ref = yaw_rate_command(s_e, y_e, psi_e, v_t, curv, s_dot, G)
    r, _ = current_aware_yaw_rate_command(
        s_e, y_e, psi_e, v_t, curv, s_dot, rng.uniform(-4, 4, n), np.zeros((n, 2)), G, ca
    )
    np.testing.assert_allclose(r, ref, rtol=0.0, atol=1e-12)
    assert np.any(np.abs(ref) < G.r_max)  # not every command saturated


def test_estimate_is_frozen_outside_the_zone_and_while_the_yaw_rate_saturates() -> None:
    y_e = np.array([0.1, -0.1, CA.integration_zone_m + 0.1, 0.5])
    psi_e = np.array([-0.08, 0.08, 0.0, 2.5])  # the last: far off the course, r saturates
    v_t = np.ones(4)
    z = np.zeros(4)
    r, rate = current_aware_yaw_rate_command(z, y_e, psi_e, v_t, z, v_t, z, np.zeros((4, 2)), G, CA)
    # path along +x: N = +y; N.C_hat grows with y_e (the current pushes the vehicle left)
    assert rate[0, 1] > 0.0 and rate[1, 1] < 0.0 and np.all(np.abs(r[:2]) < G.r_max)
    assert np.all(rate[2:] == 0.0)
    assert abs(r[3]) == G.r_max
    # the projection keeps |C_hat| <= max_current_mps
    big = integrate_current_estimate(np.array([[0.9, 0.0]]), np.array([[10.0, 10.0]]), 0.1, CA)
    assert np.hypot(*big[0]) == pytest.approx(CA.max_current_mps)


def _closed_loop_on_a_straight_path(current: np.ndarray, T_s: float, dt: float = 0.002):
    """The kinematic closed loop (constant speed 1 m/s, r as commanded) of one vehicle on the
    path y = 0 (psi_F = 0), explicit Euler steps of the true kinematics with the current."""
    v = 1.0
    x, y, psi, s = 0.0, 1.2, 0.6, 0.0
    c_hat = np.zeros(2)
    g = PathFollowingGains(r_max=100.0)  # the Lyapunov argument holds where r is not clipped
    ca = CurrentAwareGains(integration_zone_m=100.0, integration_heading_rad=math.pi)
    out = []
    for _ in range(int(T_s / dt)):
        s_e, y_e, psi_e = x - s, y, psi
        s_dot = g.k1 * s_e + v * math.cos(psi_e)
        args = [np.array([a]) for a in (s_e, y_e, psi_e, v, 0.0, s_dot, 0.0)]
        r, rate = current_aware_yaw_rate_command(*args, c_hat[None], g, ca)
        q = math.sin(approach_angle(np.array([y_e]), np.array([v]), g)[0][0]) - c_hat[1] / v
        e = psi_e - math.asin(q)
        out.append((y_e, e, c_hat.copy()))
        x += dt * (v * math.cos(psi) + current[0])
        y += dt * (v * math.sin(psi) + current[1])
        psi += dt * float(r[0])
        s += dt * s_dot
        c_hat = c_hat + dt * rate[0]
    return out, g, ca


def test_lyapunov_v2_never_increases_in_a_constant_current() -> None:
    """V2 = (y_e^2 + (psi_e - delta_c)^2 + (V_perp - N.C_hat)^2 / gamma) / 2 decreases along the
    closed loop (to the integration's O(dt^2) per step); y_e and the estimate converge."""
    current = np.array([0.15, 0.3])  # along and across the path
    out, g, ca = _closed_loop_on_a_straight_path(current, 120.0)
    v2 = np.array([0.5 * (y * y + e * e + (current[1] - c[1]) ** 2 / ca.gamma) for y, e, c in out])
    assert np.all(np.diff(v2) <= 1e-7)
    assert v2[-1] < 1e-3 * v2[0]
    assert abs(out[-1][0]) < 1e-3
    assert out[-1][2][1] == pytest.approx(current[1], abs=1e-3)


def test_fleet_controller_needs_the_path_angle_and_the_estimate() -> None:
    table = pipelines.straight()
    ctl = FleetController(table, [0.0], [0.0], 1.0, KinematicModel(), current_aware=CA)
    one = np.zeros((1, 1))
    inp = FleetInputs(one, one, one, one + 1.0, one, one, np.zeros(1))
    with pytest.raises(ValueError, match="path_angle"):
        ctl.commands(inp)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"gamma": 0.0}, "gamma"), ({"max_current_mps": 4.0}, "max_current_mps"),
     ({"integration_zone_m": -1.0}, "integration_zone_m"),
     ({"integration_heading_rad": 0.0}, "integration_heading_rad"),
     ({"max_course_rad": 1.6}, "max_course_rad"),
     ({"coordination_zone_m": 0.0}, "coordination_zone_m"),
     ({"current_margin": 1.5}, "current_margin"),
     ({"approach_speed_fraction": -1.0}, "approach_speed_fraction"),
     ({"turn_speed_mps": 0.0}, "turn_speed_mps")],
)  # fmt: skip
def test_bad_gains_name_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"CurrentAwareGains.{name}"):
        CurrentAwareGains(**kwargs)


def fleet_speeds(y_e: float, psi_e: float, estimate: tuple, delta_s: float) -> np.ndarray:
    """Speed commands (m/s) of a leader + one follower (lane 7 m left, 5 m behind) on a
    straight pipeline: both with cross-track error ``y_e``, course error ``psi_e``, estimate
    ``estimate`` (m/s); the follower ``delta_s`` (m) behind its slot."""
    table = pipelines.make_pipeline("straight", 0.5)
    ctl = FleetController(table, [0.0, 7.0], [0.0, 5.0], 1.0, KinematicModel(), G,
                          current_aware=CA)  # fmt: skip
    one = np.ones((1, 2))
    inp = FleetInputs(0.0 * one, y_e * one, psi_e * one, one, 0.0 * one,
                      np.array([[50.0, 45.0 - delta_s]]), np.array([50.0]))  # fmt: skip
    inp.path_angle = 0.0 * one
    inp.current_estimate = np.broadcast_to(np.asarray(estimate, float), (1, 2, 2)).copy()
    return ctl.kinematic_commands(inp)[0][0, :, 0]


def test_speed_law_on_the_lane_is_the_coordination_law() -> None:
    """On the lane, with an estimate below current_margin x v_min, the speeds are the
    feed-forward law's bit for bit; a follower ahead of its slot slows to v_min."""
    table = pipelines.make_pipeline("straight", 0.5)
    ctl = FleetController(table, [0.0, 7.0], [0.0, 5.0], 1.0, KinematicModel(), G)
    for ds in (-20.0, -0.3, 0.0, 0.7, 20.0):
        v = fleet_speeds(0.5, 0.1, (0.1, 0.0), ds)
        one = np.ones((1, 2))
        inp = FleetInputs(0.0 * one, 0.5 * one, 0.1 * one, one, 0.0 * one,
                          np.array([[50.0, 45.0 - ds]]), np.array([50.0]))  # fmt: skip
        assert np.array_equal(v, ctl.kinematic_commands(inp)[0][0, :, 0])
    assert fleet_speeds(0.5, 0.1, (0.1, 0.0), -20.0)[1] == G.v_min


def test_speed_law_holds_against_the_current_off_the_lane() -> None:
    """A follower ahead of its slot is not slowed below |C_hat| / current_margin on its lane;
    30 m off its lane it does not chase its slot but approaches at 1.5 x the mission speed;
    heading backwards 3 m off its lane it slows to turn_speed_mps for the turn-around."""
    v = fleet_speeds(0.5, 0.1, (0.0, 0.4), -20.0)
    assert v[1] == pytest.approx(0.4 / CA.current_margin)
    # in a formation the leader approaches at the followers' speed too
    far = fleet_speeds(30.0, -0.8, (0.0, 0.0), -20.0)
    assert far == pytest.approx([1.5, 1.5])
    assert fleet_speeds(30.0, -0.8, (0.0, 0.0), 20.0) == pytest.approx([1.5, 1.5])
    turn = fleet_speeds(3.0, 2.5, (0.0, 0.0), -20.0)
    assert turn == pytest.approx([CA.turn_speed_mps] * 2)
    # a single vehicle flies the mission speed whatever its errors, as in the paper's law
    table = pipelines.make_pipeline("straight", 0.5)
    ctl = FleetController(table, [0.0], [0.0], 1.0, KinematicModel(), G, current_aware=CA)
    for y_e, psi_e, c in ((30.0, -0.8, 0.0), (3.0, 2.5, 0.0), (0.5, 0.1, 0.9)):
        one = np.ones((1, 1))
        inp = FleetInputs(0.0 * one, y_e * one, psi_e * one, one, 0.0 * one, 50.0 * one,
                          np.array([50.0]))  # fmt: skip
        inp.path_angle, inp.current_estimate = 0.0 * one, np.array([[[0.0, c]]])
        assert ctl.kinematic_commands(inp)[0][0, 0, 0] == 1.0


def test_policy_rejects_an_unknown_path_variant() -> None:
    env = formation_v0.parallel_env()
    with pytest.raises(ValueError, match="path_variant"):
        AnalyticPolicy(env, path_variant="crab")


# ------------------------------------------------------------------ through the environment
def test_constant_cross_current_on_a_straight_pipeline() -> None:
    """0.3 m/s perpendicular to the pipeline: the paper's law settles about 0.25 m off every
    lane, the current-aware law on it."""
    opts = dict(pipeline="straight", episode_length_s=150.0, current=cross_current(math.pi / 2))
    plain = steady_abs_y_e(run_formation("paper", **opts))
    aware_rec = run_formation("current_aware", **opts)
    aware = steady_abs_y_e(aware_rec)
    print(f"straight pipe, last 50 s max|y_e|: paper {plain}, current_aware {aware}")
    assert np.all(plain > 0.1)  # the plain law has a real offset to remove
    assert np.all(aware * 3.0 < plain)
    np.testing.assert_allclose(aware_rec["estimate"][-1], [[0.0, 0.3]] * 3, atol=0.01)


def test_constant_cross_current_on_the_papers_mission() -> None:
    """The paper's scenario with 0.3 m/s across its first leg: over the last 50 s (the final
    220 deg turn, where the current turns through the path frame) every vehicle's |y_e| is at
    least 3x smaller with the current-aware law."""
    opts = dict(current=cross_current(CROSS_FIRST_LEG_RAD))
    plain = steady_abs_y_e(run_formation("paper", **opts))
    aware = steady_abs_y_e(run_formation("current_aware", **opts))
    print(f"paper mission, last 50 s max|y_e|: paper {plain}, current_aware {aware}, "
          f"ratio {plain / aware}")  # fmt: skip
    assert np.all(plain > 0.1)
    assert np.all(aware * 3.0 < plain)


def test_without_current_the_paper_results_hold() -> None:
    """No current: the estimate reacts to the transient only (the paths differ by up to a few
    tenths of a metre in the first 20 s, with smaller peaks than the paper's law), and decays;
    the errors of the last 50 s stay tiny, far below the paper reproduction's 0.05 m."""
    plain = run_formation("paper")
    aware = run_formation("current_aware")
    assert steady_abs_y_e(aware).max() < 1e-4
    assert np.abs(aware["estimate"][-1]).max() < 1e-3
    assert np.abs(aware["y_e"]).max() <= np.abs(plain["y_e"]).max()
    late = aware["t"] > 100.0
    assert np.abs(aware["y_e"][late] - plain["y_e"][late]).max() < 1e-3


def test_default_policy_is_unchanged_and_stateless() -> None:
    """Without path_variant the policy is the paper's law (no estimate, bit-identical actions)."""
    env = formation_v0.parallel_env(current=cross_current(CROSS_FIRST_LEG_RAD))
    a, b = AnalyticPolicy(env, variant="feedforward"), AnalyticPolicy(env, "feedforward", "paper")
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        act = a.act(obs)
        other = b.act(obs)
        assert all(np.array_equal(act[k], other[k]) for k in act)
        obs, *_ = env.step(act)
    assert a.current_estimate is None and a.path_variant == "paper"


def test_reset_clears_the_estimate() -> None:
    env = formation_v0.parallel_env(current=cross_current(CROSS_FIRST_LEG_RAD))
    policy = AnalyticPolicy(env, path_variant="current_aware")
    obs, _ = env.reset(seed=0)
    first = policy.act(obs)
    for _ in range(300):
        obs, *_ = env.step(policy.act(obs))
    assert np.abs(policy.current_estimate).max() > 0.05
    policy.reset(seed=0)
    assert policy.current_estimate is None
    obs, _ = env.reset(seed=0)
    again = policy.act(obs)  # a fresh episode from a fresh estimate: the same first action
    assert all(np.array_equal(first[k], again[k]) for k in first)


def test_reset_of_selected_envs_in_a_batch() -> None:
    """One estimate per env and agent; ``reset(envs=mask)`` clears the masked envs only."""
    env = formation_v0.vector_env(3, current=cross_current(CROSS_FIRST_LEG_RAD))
    policy = AnalyticPolicy(env, path_variant="current_aware")
    obs, _ = env.reset(seed=0)
    for _ in range(300):
        obs, *_ = env.step(policy.act(obs))
    before = policy.current_estimate
    assert before.shape == (3, 3, 2) and np.all(np.abs(before).max(axis=(1, 2)) > 0.05)
    policy.reset(envs=np.array([False, True, False]))
    after = policy.current_estimate
    assert np.all(after[1] == 0.0)
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])


def test_batched_vector_env_matches_single_envs() -> None:
    """Each env of a Gymnasium vector env keeps its own estimate: a batch of 3 reproduces 3
    single envs with the same seeds bit for bit (dynamic model, random starts, 0.3 m/s)."""
    opts = dict(vehicle_model="dynamic", episode_length_s=40.0, current=cross_current(1.0))
    envs = gym.make_vec("auv_envs/PipelineFollowing-v0", num_envs=3,
                        vectorization_mode="vector_entry_point", **opts)  # fmt: skip
    policy = AnalyticPolicy(envs, path_variant="current_aware")
    obs, _ = envs.reset(seed=[5, 6, 7])
    batch = []
    for _ in range(200):
        obs, *_ = envs.step(policy.act(obs))
        batch.append(obs)
    for i, seed in enumerate((5, 6, 7)):
        env = gym.make("auv_envs/PipelineFollowing-v0", **opts)
        single = AnalyticPolicy(env, path_variant="current_aware")
        o, _ = env.reset(seed=seed)
        for k in range(200):
            o, *_ = env.step(single.act(o))
            np.testing.assert_array_equal(o, batch[k][i])


#: every vehicle 30-40 m off its lane, heading away (baselines/configs/paper_far_start.yaml)
FAR_START = {
    "positions_m": [[-21.2132034, -21.2132034, 2.0], [-33.2340187, -33.2340187, 2.0],
                    [29.6984848, 29.6984848, 2.0]],
    "headings_rad": [-2.356194490192345, -2.356194490192345, 0.7853981633974483],
    "speed_mps": 0.1,
}  # fmt: skip


def test_no_windup_from_a_far_start() -> None:
    """30-40 m off the lanes in a 0.3 m/s current: the estimate does not move while a vehicle is
    outside the integration zone, never exceeds its clamp, and ends at the true current."""
    current = cross_current(CROSS_FIRST_LEG_RAD)
    rec = run_formation("current_aware", start=FAR_START, episode_length_s=400.0, current=current)
    far = np.abs(rec["y_e"][:-1]) > CA.integration_zone_m  # the observation the policy acted on
    step = np.abs(np.diff(rec["estimate"], axis=0)).max(axis=-1)
    assert far[:100].all()  # they do start far away
    assert np.all(step[far] == 0.0)
    assert np.hypot(*rec["estimate"].T).max() <= CA.max_current_mps + 1e-12
    truth = 0.3 * np.array([math.cos(CROSS_FIRST_LEG_RAD), math.sin(CROSS_FIRST_LEG_RAD)])
    np.testing.assert_allclose(rec["estimate"][-1], np.tile(truth, (3, 1)), atol=0.03)
    assert steady_abs_y_e(rec).max() < 0.02
