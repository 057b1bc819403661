"""Integral line-of-sight steering (agents/ilos.py): the law's signs and equilibrium, convergence
on straight and curved pipes, the cross current the paper's law cannot remove, the formation,
the integral state's resets, the env kinds, bad gains."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401
from agents import AnalyticPolicy, ILOSGains, ILOSPolicy
from agents.ilos import ilos_yaw_rate_command
from auv_envs import formation_v0
from auv_envs.control import PathFollowingGains

G = PathFollowingGains()
#: a straight pipeline heads east (0 rad): a current flowing north crosses it, to the left
NORTH = math.pi / 2


def fly(policy_cls, steps_s: float = 200.0, **options) -> dict[str, np.ndarray]:
    """One PipelineFollowing-v0 episode; per-step |y_e|, psi_e and the ILOS integral."""
    env = gym.make("auv_envs/PipelineFollowing-v0", episode_length_s=steps_s, **options)
    policy = policy_cls(env)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    rec: dict[str, list] = {"y_e": [], "psi_e": []}
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(policy.act(obs))
        rec["y_e"].append(info["cross_track_error"])
        rec["psi_e"].append(info["heading_error"])
        done = term or trunc
    assert not term, "the episode ended early (vehicle lost)"
    return {k: np.asarray(v) for k, v in rec.items()}


def last(x: np.ndarray, seconds: float, dt_s: float = 0.1) -> np.ndarray:
    return x[-int(round(seconds / dt_s)) :]


# ------------------------------------------------------------------ the law
def test_law_steers_towards_the_path_and_integrates_the_error() -> None:
    """Left of a straight path (y_e > 0), heading along it: turn right (r < 0) and grow the
    integral; mirrored on the right; on the path with no integral: no command."""
    g = ILOSGains()
    zero = np.zeros(3)
    y_e = np.array([1.0, -1.0, 0.0])
    r, rate = ilos_yaw_rate_command(zero, y_e, zero, np.ones(3), zero, np.ones(3), zero, g, G)
    assert r[0] < 0.0 < r[1] and r[2] == 0.0
    assert rate[0] > 0.0 > rate[1] and rate[2] == 0.0
    # the integral's rate is Delta y_e / (Delta^2 + z^2): at most |y_e| / Delta, falling far out
    far = ilos_yaw_rate_command(0.0, 50.0, 0.0, 1.0, 0.0, 1.0, 0.0, g, G)[1]
    assert far < 1.0 / 50.0 * g.lookahead_m * 1.01


def test_law_holds_the_los_course_with_the_turn_rate_as_feed_forward() -> None:
    """At the LOS course (psi_e = chi_d) on a curve, with the vehicle on the path, r equals the
    path's turn rate c_c s' (chi_d' = 0 there)."""
    g = ILOSGains()
    c, s_dot = 0.02, 1.0
    r, _ = ilos_yaw_rate_command(0.0, 0.0, 0.0, 1.0, c, s_dot, 0.0, g, G)
    assert r == pytest.approx(c * s_dot, rel=1e-12)


@pytest.mark.parametrize(
    ("name", "value"),
    [("lookahead_m", 0.0), ("integral_gain_mps", -1.0), ("heading_gain", math.nan),
     ("max_crab_rad", math.pi / 2)],
)  # fmt: skip
def test_bad_gains_name_the_parameter(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"ILOSGains.{name}"):
        ILOSGains(**{name: value})


# ------------------------------------------------------------------ flying
@pytest.mark.parametrize("pipeline", ["straight", "s_curve"])
def test_converges_on_straight_and_curved_pipes(pipeline: str) -> None:
    """From the default start noise the cross-track and heading errors settle to mm / mrad."""
    rec = fly(ILOSPolicy, 150.0, pipeline=pipeline, position_noise_m=5.0, heading_noise_rad=0.5)
    assert np.abs(rec["y_e"][:20]).max() > 0.05  # it did start off the path
    assert np.abs(last(rec["y_e"], 30.0)).max() < 5e-3
    assert np.abs(last(rec["psi_e"], 30.0)).max() < 5e-3


@pytest.mark.parametrize("vehicle_model", ["kinematic", "dynamic"])
def test_cross_current_removed_where_the_papers_law_keeps_an_offset(vehicle_model: str) -> None:
    """A constant 0.3 m/s current across a straight pipe: the paper's law settles ~0.25 m to
    the side; ILOS drives y_e to zero and crabs by asin(0.3 / v_t) into the current."""
    opts = dict(pipeline="straight", vehicle_model=vehicle_model,
                current={"speed_mps": 0.3, "direction_rad": NORTH})  # fmt: skip
    paper = fly(AnalyticPolicy, 150.0, **opts)
    ilos = fly(ILOSPolicy, 150.0, **opts)
    paper_ye = np.abs(last(paper["y_e"], 50.0)).mean()
    ilos_ye = np.abs(last(ilos["y_e"], 50.0)).mean()
    assert paper_ye > 0.1
    assert ilos_ye < 1e-3 * paper_ye
    # course through the water: v_t sin(psi_e) + 0.3 = 0 at 1 m/s (the mission speed)
    crab = -last(ilos["psi_e"], 20.0).mean()
    assert crab == pytest.approx(math.asin(0.3 / 1.0), rel=2e-2)


def test_curved_pipe_in_a_current_far_below_the_papers_law() -> None:
    """S-curve in a constant 0.3 m/s current flowing north: the current's cross-track share
    turns with the path, so ILOS keeps a small error, still several times below the paper's."""
    opts = dict(pipeline="s_curve", current={"speed_mps": 0.3, "direction_rad": NORTH})
    paper = np.abs(last(fly(AnalyticPolicy, 200.0, **opts)["y_e"], 50.0)).mean()
    ilos = np.abs(last(fly(ILOSPolicy, 200.0, **opts)["y_e"], 50.0)).mean()
    assert ilos < paper / 4.0


def test_formation_flies_with_ilos_and_keeps_the_slots() -> None:
    """The paper's mission (300 s) with every vehicle on ILOS: over the last 50 s (the final
    50 m-radius turn) path errors below 1 mm and |Delta s| below 2 cm, as with the feed-forward
    analytic law (6.7e-3 m); the leader broadcasts (its gate open), the followers do not."""
    env = formation_v0.parallel_env()
    policy = ILOSPolicy(env)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    names = env.possible_agents
    ye, ds, bits = [], [], []
    while env.agents:
        acts = policy.act(obs)
        obs, _, terms, _, infos = env.step(acts)
        assert not any(terms.values())
        ye.append([infos[a]["cross_track_error"] for a in names])
        ds.append([infos[a]["formation_error"] for a in names[1:]])
        bits.append([infos[a]["bits_sent"] for a in names])
    ye, ds, bits = np.abs(ye), np.abs(ds), np.asarray(bits)
    assert ye[-500:].max() < 1e-3
    assert ds[-500:].max() < 0.02
    assert bits[:, 0].sum() > 0 and bits[:, 1:].sum() == 0
    assert policy.integral_state.shape == (1, 3)


def test_reset_clears_the_integral_of_the_selected_envs_only() -> None:
    from auv_envs.tasks import PipelineFollowingOptions, PipelineFollowingTask

    current = {"speed_mps": 0.3, "direction_rad": NORTH}
    opts = PipelineFollowingOptions.from_kwargs(pipeline="straight", current=current)
    task = PipelineFollowingTask(opts, num_envs=3)
    policy = ILOSPolicy(task)
    obs, _ = task.reset(seeds=[0, 1, 2])
    for _ in range(50):
        obs, *_ = task.step(policy.act(obs))
    before = policy.integral_state
    assert np.all(before[:, 0] != 0.0)
    policy.reset(envs=np.array([False, True, False]))
    after = policy.integral_state
    assert after[1, 0] == 0.0 and after[0, 0] == before[0, 0] and after[2, 0] == before[2, 0]
    policy.reset()
    assert policy.integral_state is None
    policy.act(obs)
    with pytest.raises(ValueError, match="call reset"):
        policy.act(obs[:2])  # a different batch without a reset


def test_vector_env_batch_matches_single_envs() -> None:
    """One call for a Gymnasium vector env gives each env the single env's action."""
    venv = gym.make_vec("auv_envs/PipelineFollowing-v0", num_envs=2,
                        vectorization_mode="vector_entry_point", pipeline="s_curve")  # fmt: skip
    vpol = ILOSPolicy(venv)
    obs, _ = venv.reset(seed=[3, 4])
    for _ in range(30):
        obs, *_ = venv.step(vpol.act(obs))
    for k, seed in enumerate([3, 4]):
        env = gym.make("auv_envs/PipelineFollowing-v0", pipeline="s_curve")
        pol = ILOSPolicy(env)
        o, _ = env.reset(seed=seed)
        for _ in range(30):
            o, *_ = env.step(pol.act(o))
        np.testing.assert_allclose(o, obs[k], rtol=0, atol=1e-12)
