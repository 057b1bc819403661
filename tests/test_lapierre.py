"""Issue 16: Lapierre and Jouvencel's path follower on the underactuated (rudder-steered) REMUS,
beside ILOS, and the paper's law's limit cycle on that vehicle explained (agents/lapierre.py)."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from test_underactuated import _steady_turn  # the same held-rudder turn

import auv_envs  # noqa: F401  (registers the envs)
from agents import AnalyticPolicy, ILOSGains, ILOSPolicy, LapierreGains, LapierrePolicy
from agents.lapierre import (
    LapierreCore,
    full_rudder_curvature,
    lapierre_course_rate,
    lapierre_lyapunov,
)
from auv_envs.control import PathFollowingGains
from auv_envs.core.vehicles import UnderactuatedModel

#: 10 m left of the paper pipeline's start, heading east (45 deg off the first leg), at 1 m/s
OFFSET_START = {"positions_m": ((0.0, 10.0, 5.0),), "headings_rad": 0.0, "speed_mps": 1.0}
#: the paper's leader start (the benchmark's pipeline_underactuated)
PAPER_START = {"positions_m": ((30.0, -30.0, 5.0),), "headings_rad": 0.0, "speed_mps": 0.1}


def _env(start: dict, actuation: str = "underactuated", vehicle_model: str = "dynamic"):
    return gym.make(
        "auv_envs/PipelineFollowing-v0",
        vehicle_model=vehicle_model,
        actuation=actuation,
        pipeline="paper",
        episode_length_s=300.0,
        randomize_start=False,
        start=start,
    )


def _episode(make_policy, start: dict = OFFSET_START) -> dict:
    """One 300 s episode: |y_e| per step, V of the Lapierre gains, actions, lost/terminated."""
    env = _env(start)
    policy = make_policy(env)
    obs, _ = env.reset(seed=0)
    y_e, actions, lyap, lost = [], [], [], False
    gains = LapierreGains.underactuated()
    while True:
        inp = policy.core._inputs(np.asarray(obs)[None, None], None)[0]
        lyap.append(float(lapierre_lyapunov(inp.s_e[0, 0], inp.y_e[0, 0], inp.psi_e[0, 0],
                                            inp.v_t[0, 0], gains)))  # fmt: skip
        action = policy.act(obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        y_e.append(info["cross_track_error"])
        lost |= bool(info["lost"])
        if terminated or truncated:
            break
    return {
        "y_e": np.abs(np.array(y_e)),
        "actions": np.array(actions),
        "V": np.array(lyap),
        "lost": lost,
        "terminated": terminated,
        "policy": policy,
    }


def _last_third(y: np.ndarray) -> np.ndarray:
    return y[2 * len(y) // 3 :]


@pytest.fixture(scope="module")
def offset_run() -> dict:
    return _episode(LapierrePolicy)


def test_full_rudder_curvature_is_the_turning_circle() -> None:
    """1 / 8.25 m: the 16.5 m full-rudder turning diameter of tests/test_underactuated.py, at
    any speed (every term of a steady turn scales with u^2)."""
    model = UnderactuatedModel()
    kappa = full_rudder_curvature(model)
    assert 2.0 / kappa == pytest.approx(16.5, abs=0.1)
    assert full_rudder_curvature(model, 1.5) == pytest.approx(kappa, rel=1e-9)


def test_converges_from_a_10_m_offset_within_the_rudder(offset_run: dict) -> None:
    run = offset_run
    assert run["policy"].gains == LapierreGains.underactuated()
    assert not run["lost"] and not run["terminated"]
    assert run["y_e"][0] > 5.0  # it really started off the path
    assert np.max(_last_third(run["y_e"])) < 0.1
    assert np.max(run["y_e"][-500:]) < 1e-3  # the last 50 s, on the final 50 m arc
    rudder = run["actions"][:, 1]  # normalised: +-1 is +-13.6 deg
    assert np.all(np.abs(rudder) <= 1.0)
    # the rudder is at its stop only in the first turn toward the path (the authority share)
    assert np.mean(np.abs(rudder) >= 0.999) < 0.05
    assert not np.any(np.abs(rudder[1000:]) >= 0.999)


def test_converges_from_the_paper_start_at_0_1_m_per_s() -> None:
    run = _episode(LapierrePolicy, PAPER_START)
    assert not run["lost"] and not run["terminated"]
    assert np.max(_last_third(run["y_e"])) < 0.01


def test_lyapunov_function_decreases_after_the_transient(offset_run: dict) -> None:
    """``V = (s_e^2 + y_e^2) / 2 + (psi_e - delta)^2 / (2 gamma)`` falls by 7 orders of
    magnitude; after the first turn toward the path (30 s, where the course rate is saturated)
    it never rises more than 1e-4 m^2 above its running minimum (the rises are at the
    clothoids, where the law neglects ``c_c'`` and the autopilot's ``r_d'`` lag)."""
    V = offset_run["V"]
    assert V[0] > 50.0 and V[-1] < 1e-6
    after = V[300:]
    rise = after - np.minimum.accumulate(after)
    assert np.max(rise) < 1e-4
    # in the saturated transient V rises: that is what the saturation costs
    assert np.max(np.diff(V[:300])) > 0.0


def test_the_paper_gains_limit_cycle_on_this_vehicle_even_saturated() -> None:
    """C's finding and its cause: the paper's law through the rudder autopilot keeps a >2 m
    limit cycle, and so do the paper's gains through this policy's authority saturation and
    sideslip compensation: the guidance's bandwidth is the cause, not a missing clip."""
    paper = _episode(lambda env: AnalyticPolicy(env, variant="feedforward"))
    assert np.max(_last_third(paper["y_e"])) > 2.0
    saturated = _episode(lambda env: LapierrePolicy(env, gains=LapierreGains(curvature_share=0.8)))
    assert np.max(_last_third(saturated["y_e"])) > 2.0


def test_course_rate_asked_1_m_off_the_path_against_the_rudder_authority() -> None:
    """On the approach course (``psi_e = delta``) 1 m off a straight at 1 m/s: the paper's gains
    ask for 0.63 rad/s, five times the 0.12 rad/s the rudder holds; the underactuated gains
    for 0.025 rad/s."""
    authority = full_rudder_curvature(UnderactuatedModel()) * 1.0
    assert authority == pytest.approx(0.121, abs=0.001)

    def asked(gains: LapierreGains) -> float:
        g = PathFollowingGains(theta_a=gains.theta_a, k_delta=gains.k_delta)
        delta = -g.theta_a * math.tanh(g.k_delta * 1.0)
        return abs(float(lapierre_course_rate(0.0, 1.0, delta, 1.0, 0.0, 1.0, gains, 10.0)))

    assert asked(LapierreGains()) == pytest.approx(0.63, abs=0.01)
    assert asked(LapierreGains()) > 4.0 * authority
    assert asked(LapierreGains.underactuated()) == pytest.approx(0.025, abs=0.002)


def test_the_course_rate_is_saturated_to_the_rudder_authority() -> None:
    env = _env(PAPER_START)
    policy = LapierrePolicy(env)
    core = policy.core
    v_t = np.array([0.1, 1.0, 2.0])
    bound = core._max_rate(v_t)
    np.testing.assert_allclose(bound, 0.8 * core.max_curvature * v_t)
    rate = lapierre_course_rate(0.0, 30.0, 0.0, v_t, 0.0, v_t, policy.gains, bound)
    np.testing.assert_allclose(np.abs(rate), bound)  # 30 m off: saturated at every speed


def test_sideslip_rate_is_zero_in_a_steady_turn_and_compensated() -> None:
    """``beta'`` from the model with the rudder that holds the yaw rate: zero in a steady
    turn (the state of a held rudder), and the compensation pays: without it the last third
    of the offset episode is worse (0.017 m against 0.006 m)."""
    env = _env(PAPER_START)
    core = LapierrePolicy(env).core
    model = core.controller.model
    u, v, r = _steady_turn(model, 1.0, 0.5 * model.params.max_rudder_rad)
    beta_dot = core._sideslip_rate(np.array([[u, v, r]]), np.array([1.0]))
    assert abs(v) > 1e-3 and abs(beta_dot[0]) < 1e-6
    # a transient: yaw rate without the sideslip of a steady turn
    assert abs(core._sideslip_rate(np.array([[1.0, 0.0, 0.1]]), np.array([1.0]))[0]) > 0.01

    class NoSideslip(LapierreCore):
        def _sideslip_rate(self, body, v_cmd):
            return np.zeros(body.shape[0])

    def without(env):
        policy = LapierrePolicy(env)
        inner = env.unwrapped.task
        policy.core = NoSideslip(inner.options, inner.layout, inner.action_map, "feedforward")
        return policy

    y_with = np.max(_last_third(_episode(LapierrePolicy)["y_e"]))
    y_without = np.max(_last_third(_episode(without)["y_e"]))
    assert y_with < 0.5 * y_without


def test_paper_gains_on_the_kinematic_vehicle_are_the_papers_law() -> None:
    """With the default LapierreGains (gamma = 1, no authority clip) and no sideslip, the law
    is the paper's (AnalyticPolicy, same speed law) to round-off, along a whole episode."""
    env = _env(PAPER_START, actuation="full", vehicle_model="kinematic")
    lap, ref = LapierrePolicy(env), AnalyticPolicy(env, variant="feedforward")
    assert lap.gains == LapierreGains()
    obs, _ = env.reset(seed=0)
    for _ in range(600):
        a_ref = ref.act(obs)
        np.testing.assert_allclose(lap.act(obs), a_ref, rtol=0.0, atol=1e-12)
        obs, *_ = env.step(a_ref)


def test_fully_actuated_defaults_unchanged() -> None:
    env = _env(PAPER_START, actuation="full")
    assert LapierrePolicy(env).gains == LapierreGains()
    assert LapierrePolicy(env).core.max_curvature is None
    assert ILOSPolicy(env).gains == ILOSGains()
    assert AnalyticPolicy(env).core.controller.path_gains == PathFollowingGains()
    assert LapierreGains() == LapierreGains(0.8, 1.0, 0.1, 1.0, None)
    under = LapierreGains.underactuated()
    assert under == dataclasses.replace(
        LapierreGains(), k_delta=0.2, k2=0.5, gamma=0.05, curvature_share=0.8
    )


@pytest.mark.parametrize(
    ("field", "value"),
    [("theta_a", 0.0), ("theta_a", 2.0), ("k_delta", 0.0), ("k2", -1.0), ("gamma", 0.0),
     ("curvature_share", 0.0), ("curvature_share", 1.5), ("gamma", math.nan)],
)  # fmt: skip
def test_bad_gains_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"LapierreGains.{field}"):
        LapierreGains(**{field: value})


def test_gains_of_another_law_are_refused() -> None:
    with pytest.raises(TypeError, match="LapierreGains"):
        LapierrePolicy(_env(PAPER_START), gains=ILOSGains())


def test_benchmark_flies_lapierre_on_the_underactuated_scenario_only() -> None:
    from baselines import benchmark
    from baselines.config_files import CONFIG_DIR, load_yaml

    specs = {s.name: s for s in benchmark.policy_specs({"variants": [], "runs": []})}
    lap, ilos = specs["lapierre"], specs["ilos"]
    under = {"env": "pipeline", "options": {"vehicle_model": "dynamic",
                                            "actuation": "underactuated"}}  # fmt: skip
    full = {"env": "pipeline", "options": {"pipeline": "paper"}}
    assert lap.flies(under) and not lap.flies(full)
    assert ilos.flies(under) and ilos.flies(full)
    scenarios = load_yaml(CONFIG_DIR / "benchmark.yaml")["scenarios"]
    assert [sc["name"] for sc in scenarios if lap.flies(sc)] == ["pipeline_underactuated"]


def test_formation_of_underactuated_vehicles_with_the_paper_coordination() -> None:
    """The paper's mission (300 s) with three rudder-steered vehicles on this law and the
    paper's (feed-forward) coordination on top: no collision, path errors below 1 mm and
    |Delta s| below 2 cm over the last 50 s (the paper's law through the autopilot collides)."""
    from auv_envs import formation_v0

    env = formation_v0.parallel_env(vehicle_model="dynamic", actuation="underactuated")
    policy = LapierrePolicy(env)
    obs, _ = env.reset(seed=0)
    names = env.possible_agents
    ye, ds, collided = [], [], False
    while env.agents:
        obs, _, terms, _, infos = env.step(policy.act(obs))
        assert not any(terms.values())
        ye.append([infos[a]["cross_track_error"] for a in names])
        ds.append([infos[a]["formation_error"] for a in names[1:]])
        collided |= any(bool(infos[a]["collision"]) for a in names)
    ye, ds = np.abs(ye), np.abs(ds)
    assert len(ye) == 3000 and not collided
    assert ye[-500:].max() < 1e-3 and ds[-500:].max() < 0.02


def test_a_batch_acts_as_its_single_envs() -> None:
    """Rows of a batched task get the actions the policy gives each row alone (bit for bit)."""
    from auv_envs.tasks import PipelineFollowingOptions, PipelineFollowingTask

    opts = PipelineFollowingOptions.from_kwargs(
        vehicle_model="dynamic", actuation="underactuated", pipeline="paper"
    )
    task = PipelineFollowingTask(opts, num_envs=3)
    policy = LapierrePolicy(task)
    obs, _ = task.reset(seeds=[0, 1, 2])
    for _ in range(30):
        acts = policy.act(obs)
        for i in range(3):
            np.testing.assert_array_equal(policy.act(obs[i : i + 1]), acts[i : i + 1])
        obs, *_ = task.step(acts)
    assert np.all(np.isfinite(acts)) and np.all(np.abs(acts) <= 1.0)


def test_the_course_rate_is_continuous_where_psi_e_wraps() -> None:
    """Heading nearly backwards 10 m off the path (``psi_e - delta`` beyond pi): the command
    for ``psi_e = pi - eps`` and ``-pi + eps`` (one direction, 2 eps apart) agree."""
    gains = LapierreGains.underactuated()
    eps = 1e-6
    rate = [float(lapierre_course_rate(0.0, 10.0, p, 1.0, 0.0, 1.0, gains, 10.0))
            for p in (math.pi - eps, -math.pi + eps)]  # fmt: skip
    assert rate[0] == pytest.approx(rate[1], abs=1e-5)
