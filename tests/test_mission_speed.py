"""The reference controllers' speed limit follows the mission (auv_envs.core.mission): the
leader flies its mission speed and the fleet settles above the paper's 1 m/s, a mission the
vehicles cannot fly with the outer follower's headroom is refused, the default is unchanged."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from auv_envs import formation_v0
from auv_envs.control import PathFollowingGains
from auv_envs.core.mission import controller_speed_limit, fleet_speed_demand

SCHEDULE = [[0, 1.0], [60, 0.3], [120, 1.4], [200, 0.0]]


def _fly(policy_cls, steps: int | None = None, **kw):
    """(per step: max follower |Delta s| (m), leader speed (m/s)) of one episode, dt 0.5 s."""
    env = formation_v0.parallel_env(dt_s=0.5, episode_length_s=300, **kw)
    pol = policy_cls(env, variant="feedforward")
    obs, _ = env.reset(seed=0)
    pol.reset(seed=0)
    ds, v = [], []
    while env.agents and (steps is None or len(ds) < steps):
        obs, _, _, _, info = env.step(pol.act(obs))
        ds.append(max(abs(info[a]["formation_error"]) for a in env.possible_agents[1:]))
        v.append(info[env.possible_agents[0]]["speed"])
    env.close()
    return np.array(ds), np.array(v), pol.core.controller.path_gains


def test_default_mission_keeps_the_papers_limit():
    env = formation_v0.parallel_env()
    for cls in (agents.AnalyticPolicy, agents.ILOSPolicy):
        g = cls(env).core.controller.path_gains
        assert g == PathFollowingGains(k1=0.5)  # v_max = 1.5 m/s, bit for bit
    # the paper's pipeline (c_max 0.02 1/m), |d| 7 m, 1 m/s: 1.25 x 1.14 = 1.425 < 1.5
    assert controller_speed_limit(1.0, (0.0, -7.0, 7.0), 0.02, 2.5) == 1.5
    assert fleet_speed_demand(2.0, (0.0, 7.0), 0.02) == pytest.approx(2.28)


@pytest.mark.parametrize("cls", [agents.AnalyticPolicy, agents.ILOSPolicy])
@pytest.mark.parametrize("speed", [1.5, 2.0])
def test_fast_mission_settles(cls, speed):
    ds, v, g = _fly(cls, leader_speed_mps=speed)
    assert g.v_max > 1.5
    assert len(ds) > 200  # the episode ends with the pipeline (> 100 s)
    last = slice(-101, -1)  # the last 50 s before the final step (the pipeline's end)
    assert ds[last].max() < 0.1, ds[last].max()
    assert np.abs(v[last] - speed).max() < 0.02, v[last]


def test_mission_without_headroom_is_refused():
    with pytest.raises(ValueError, match=r"leader_speed_mps \(2 m/s\) must be <= 1.99"):
        formation_v0.parallel_env(leader_speed_mps=2.0, vehicle_model="dynamic", dt_s=0.5)
    with pytest.raises(ValueError, match="speed_schedule's highest speed"):
        formation_v0.parallel_env(leader_speed_mps=1.6, speed_schedule=[[0, 1.6], [60, 2.4]])


def test_single_auv_flies_its_mission_speed():
    """A single AUV needs no headroom beyond its top speed: it flies 2.4 of 2.5 m/s."""
    import gymnasium

    import auv_envs  # noqa: F401  (registers the envs)

    env = gymnasium.make("auv_envs/PipelineFollowing-v0", leader_speed_mps=2.4, dt_s=0.5)
    pol = agents.AnalyticPolicy(env)
    assert pol.core.controller.path_gains.v_max == 2.5
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        obs, _, term, trunc, info = env.step(pol.act(obs))
        assert not (term or trunc)
    assert abs(info["speed"] - 2.4) < 0.02


def test_schedule_peak_is_flown_and_settles():
    """The 1.4 m/s segment (120-200 s): the leader flies it and |Delta s| settles at the
    steady offset of the followers' nominal-speed law (they do not know the profile), 1.5 m/s
    left the outer follower short on the bends."""
    ds, v, g = _fly(agents.AnalyticPolicy, steps=400, speed_schedule=SCHEDULE)
    assert g.v_max == pytest.approx(1.25 * 1.14 * 1.4)
    seg = slice(320, 400)  # 160-200 s
    assert np.abs(v[seg] - 1.4).max() < 0.02
    assert np.ptp(ds[seg]) < 0.1, np.ptp(ds[seg])
    assert ds[seg].max() < 1.0


@pytest.mark.parametrize("cls", [agents.ILOSPolicy, agents.LapierrePolicy])
def test_other_reference_laws_fly_the_mission_profile(cls):
    """ILOS and Lapierre share the analytic law's coordination: their leader flies the speed
    schedule too (it flew the constant 1 m/s), the formation holds in the 1.4 m/s segment
    (Lapierre's law, evaluated once per step, trails by up to 1.3 m there), and their core is
    built with the mission's speed source."""
    ds, v, _ = _fly(cls, steps=400, speed_schedule=SCHEDULE)
    seg = slice(320, 400)  # 160-200 s
    assert np.abs(v[seg] - 1.4).max() < 0.05, v[seg]
    assert ds[seg].max() < 1.5
    env = formation_v0.parallel_env(speed_schedule=SCHEDULE)
    assert cls(env).core.leader_speed_source is not None
