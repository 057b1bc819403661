"""Every accepted option gives a physical episode; every rejected one names itself.

The world's boundaries (surface, seabed), separation between vehicles, strict option types,
seeds, ``max_cycles`` and the speed bounds of starts and missions.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import max_cycles_test

import auv_envs  # noqa: F401  (registers the envs)
from auv_envs import formation_v0
from auv_envs.core import state as st
from auv_envs.core.config import SimConfig
from auv_envs.core.geometry import table_from_waypoints
from auv_envs.core.validation import OptionTypeError, check_finite
from auv_envs.envs._common import check_seed

SINGLE = "auv_envs/PipelineFollowing-v0"


def make_single(**kw):
    return gym.make(SINGLE, **kw).unwrapped


# ------------------------------------------------------------------------- option types
@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(dt_s="0.1"), "dt_s"),
        (dict(leader_speed_mps="1"), "leader_speed_mps"),
        (dict(virtual_target_gain="0.5"), "virtual_target_gain"),
        (dict(dt_s=True), "dt_s"),
        (dict(dt_s=[0.1]), "dt_s"),
        (dict(episode_length_s="100"), "episode_length_s"),
        (dict(lost_distance_m=None), "lost_distance_m"),
        (dict(altitudes_m="5"), "altitudes_m"),
        (dict(start_speed_mps="0.5"), "speed_mps"),
        (dict(current={"mean_speed_mps": "0.2"}), "mean_speed_mps"),
        (dict(reward_weights={"cross_track": "1"}), "cross_track"),
        (dict(terminate_on_grounding="no"), "terminate_on_grounding"),
        (dict(sim="x"), "sim"),
        (dict(vehicle_model=1), "vehicle_model"),
        (dict(curvature_preview_m="5"), "curvature_preview_m"),
    ],
)
def test_single_env_rejects_wrong_types_by_name(kw, name):
    with pytest.raises((TypeError, ValueError), match=name):
        make_single(**kw)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(dt_s="0.1"), "dt_s"),
        (dict(channel={"loss_probability": "0.2"}), "loss_probability"),
        (dict(channel={"bandwidth_bps": True}), "bandwidth_bps"),
        (dict(n_followers=2.0), "n_followers"),
        (dict(lateral_offsets_m=(0, "-7", 7)), "lateral_offsets_m"),
        (dict(collision_distance_m="2"), "collision_distance_m"),
        (dict(max_cycles=4.5), "max_cycles"),
        (dict(max_cycles=0), "max_cycles"),
        (dict(max_cycles=10, episode_length_s=1.0), "max_cycles"),
        (dict(transmit_gate=1), "transmit_gate"),
        (dict(sim="x"), "sim"),
    ],
)
def test_formation_rejects_wrong_types_by_name(kw, name):
    with pytest.raises((TypeError, ValueError), match=name):
        formation_v0.parallel_env(**kw)


def test_wrong_type_errors_are_type_and_value_errors():
    with pytest.raises(TypeError):
        check_finite("x", "1.0")
    with pytest.raises(ValueError):
        check_finite("x", "1.0")
    assert check_finite("x", np.float32(0.5)) == 0.5
    assert check_finite("x", np.array(2)) == 2.0
    with pytest.raises(OptionTypeError, match="x"):
        check_finite("x", np.bool_(True))


def test_coerce_fields_stores_floats():
    cfg = SimConfig(dt_s=1, leader_speed_mps=np.float32(1.0))
    assert type(cfg.dt_s) is float and type(cfg.leader_speed_mps) is float
    with pytest.raises(OptionTypeError, match="dt_s"):
        SimConfig(dt_s=np.bool_(True))
    with pytest.raises(ValueError, match="backend"):
        SimConfig(backend=None)


# ------------------------------------------------------------------------- seeds
@pytest.mark.parametrize("seed", [0, 2**62 - 1, 2**62, 2**63, 2**64, 10**30])
def test_any_non_negative_integer_seed(seed):
    env = make_single()
    o1, _ = env.reset(seed=seed)
    o2, _ = env.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    assert 0 <= check_seed(seed) < 2**62


def test_large_seeds_give_distinct_streams():
    assert len({check_seed(s) for s in (2**62, 2**63, 2**64, 10**30)}) == 4
    assert check_seed(12345) == 12345  # small seeds keep their streams


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_seed_message(seed):
    with pytest.raises(ValueError, match="integer >= 0"):
        make_single().reset(seed=seed)


# ------------------------------------------------------------------------- surface, seabed
@pytest.mark.parametrize("alt", [-5.0, 0.0])
def test_altitude_into_the_seabed_is_rejected(alt):
    with pytest.raises(ValueError, match="altitudes_m"):
        make_single(altitudes_m=alt)


def test_altitude_above_the_surface_is_rejected():
    # the built-in pipelines lie 10 m deep: 20 m above them is 10 m above the surface
    with pytest.raises(ValueError, match=r"altitudes_m\[0\].*surface"):
        make_single(altitudes_m=20.0)
    with pytest.raises(ValueError, match=r"altitudes_m\[2\].*surface"):
        formation_v0.parallel_env(altitudes_m=(5.0, 5.0, 12.0))


@pytest.mark.parametrize("depth, what", [(-30.0, "surface"), (50.0, "seabed")])
def test_start_outside_the_water_column_is_rejected(depth, what):
    pos = ((30.0, -30.0, 5.0), (20.0, -30.0, depth), (40.0, -30.0, 0.0))
    with pytest.raises(ValueError, match=rf"positions_m\[1\].*{what}"):
        formation_v0.parallel_env(start={"positions_m": pos})


def test_waypoint_above_the_surface_is_rejected():
    with pytest.raises(ValueError, match=r"waypoints\[1\].*depth"):
        make_single(pipeline=[[0, 0, 10], [100, 0, -5], [200, 0, 10]])


DIVE = np.array([[0, 0, 30], [40, 0, 30], [60, 0, 6], [300, 0, 6]], dtype=float)


def test_waypoint_depth_has_no_overshoot():
    table = table_from_waypoints(DIVE, 0.05)
    assert table.z.min() >= 6.0 - 1e-12 and table.z.max() <= 30.0 + 1e-12
    # monotone between waypoints of monotone depth
    assert np.all(np.diff(table.z) <= 1e-12)
    # the old spline overshot to -244.6 m: between the 30 m and 6 m waypoints the profile must be
    # a smooth descent, not a wiggle
    assert np.all(np.diff(table.z[table.s > 70.0]) >= -1e-12)


def test_dive_waypoints_episode_stays_in_the_water():
    env = make_single(pipeline=DIVE, altitudes_m=5.0, randomize_start=False)
    env.reset(seed=0)
    depths = []
    for _ in range(600):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        depths.append(env.task.sim.state[0, 0, st.Z])
        if term or trunc:
            break
    assert min(depths) >= 0.0


RAMP = np.array([[0, 0, 40], [60, 0, 40], [75, 0, 8], [300, 0, 8]], dtype=float)


def _run_ramp(**kw):
    """Fly the analytic law over a seabed that rises 32 m within 15 m of track."""
    from agents import AnalyticPolicy

    env = make_single(pipeline=RAMP, altitudes_m=4.0, randomize_start=False, **kw)
    policy = AnalyticPolicy(env)
    obs, info = env.reset(seed=1)
    grounded_steps, terminated = 0, False
    for _ in range(1500):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        grounded_steps += info["grounded"]
        z = env.task.sim.state[0, 0, st.Z]
        if info["grounded"]:
            assert info["altitude_m"] <= 0.0
            assert reward < -50.0  # the failure term
        else:
            assert info["altitude_m"] > 0.0
        assert z >= 0.0
        if terminated or truncated:
            break
    return grounded_steps, terminated


def test_grounding_is_reported_and_terminates():
    steps, terminated = _run_ramp()
    assert steps == 1 and terminated
    steps, terminated = _run_ramp(terminate_on_grounding=False)
    assert steps > 1


# ------------------------------------------------------------------------- separation
def _positions(env):
    return env.task.sim.state[0, :, : st.Z + 1]


def test_min_separation_and_collision():
    """follower_1 starts 2.5 m right of the leader (a start inside the 2 m collision distance is
    refused) and turns into it: the separation infos at the start, then the collision of the
    two (not of follower_2) ends the episode for every agent."""
    env = formation_v0.parallel_env(
        pipeline="straight",
        lateral_offsets_m=(0.0, -2.5, 7.0),
        along_track_offsets_m=(0.0, 0.0, 5.0),
        altitudes_m=5.0,
    )
    obs, infos = env.reset(seed=0)
    q = _positions(env)
    d = np.linalg.norm(q[:, None] - q[None], axis=-1) + np.diag([np.inf] * 3)
    for i, a in enumerate(env.possible_agents):
        assert infos[a]["min_separation_m"] == pytest.approx(d[i].min())
    assert not any(infos[a]["collision"] for a in env.agents)
    assert -1.0 < infos["leader_0"]["reward_term_separation"] < 0.0  # a near miss, 2.5 m
    assert infos["follower_2"]["reward_term_separation"] == 0.0
    for _ in range(100):
        actions = {a: np.zeros(env.action_space(a).shape, dtype=np.float32) for a in env.agents}
        actions["follower_1"][1] = 1.0  # full yaw rate to port, into the leader's track
        _, _, term, _, infos = env.step(actions)
        if any(term.values()):
            break
    assert all(term.values())
    assert infos["leader_0"]["collision"] and infos["follower_1"]["collision"]
    assert not infos["follower_2"]["collision"]
    assert infos["leader_0"]["reward_term_separation"] == -1.0
    assert infos["follower_1"]["min_separation_m"] < 2.0


def test_near_miss_penalty_grows_as_vehicles_close_in():
    kw = dict(pipeline="straight", along_track_offsets_m=(0.0, 0.0, 0.0), altitudes_m=5.0)
    terms = []
    for d in (6.0, 4.0, 3.0, 2.5):
        env = formation_v0.parallel_env(lateral_offsets_m=(0.0, -d, 9.0), **kw)
        _, infos = env.reset(seed=0)
        terms.append(infos["follower_1"]["reward_term_separation"])
    assert terms[0] == 0.0
    assert terms[1] > terms[2] > terms[3] > -1.0


def test_paper_scenario_keeps_its_distance():
    from agents import AnalyticPolicy

    env = formation_v0.parallel_env()
    policy = AnalyticPolicy(env)
    obs, infos = env.reset(seed=0)
    closest = np.inf
    while env.agents:
        obs, _, term, trunc, infos = env.step(policy.act(obs))
        closest = min(closest, min(i["min_separation_m"] for i in infos.values()))
        assert not any(i["collision"] or i["grounded"] for i in infos.values())
    assert closest > 5.0


# ------------------------------------------------------------------------- max_cycles
def test_pettingzoo_max_cycles():
    max_cycles_test(formation_v0)
    env = formation_v0.parallel_env(max_cycles=7, dt_s=0.5)
    assert env.options.max_steps == 7 and env.options.episode_length_s == 3.5
    env = make_single(max_cycles=12)
    assert env.task.max_steps == 12


# ------------------------------------------------------------------------- speeds
def test_speeds_beyond_the_vehicle_are_rejected():
    with pytest.raises(ValueError, match="top speed"):
        make_single(start_speed_mps=5.0)
    with pytest.raises(ValueError, match="top speed"):
        make_single(start_speed_mps=2.4, speed_noise_mps=0.3)
    with pytest.raises(ValueError, match=r"leader_speed_mps.*\(0.0, 2.5\]"):
        formation_v0.parallel_env(leader_speed_mps=3.0)
    make_single(start_speed_mps=2.0, speed_noise_mps=0.5)  # reaches exactly the top speed


# ------------------------------------------------------------------------- fleet sizes
def test_scalar_altitude_for_any_fleet():
    env = formation_v0.parallel_env(
        n_followers=4, lateral_offsets_m=(0, -7, 7, -14, 14), altitudes_m=4.0
    )
    assert env.options.sim.altitudes_m == (4.0,) * 5
    env = formation_v0.parallel_env(n_followers=4)
    assert env.options.sim.lateral_offsets_m == (0.0, -7.0, 7.0, -14.0, 14.0)
    assert len(env.options.sim.along_track_offsets_m) == 5
    obs, infos = env.reset(seed=0)
    assert len(obs) == 5


# ------------------------------------------------------------------------- review findings
def test_start_dict_merges_over_the_default_start():
    env = make_single(start={"speed_mps": 0.5})
    assert env.options.sim.start.positions_m is None
    assert env.options.sim.start.position_noise_m == 5.0  # the single env's default noise


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(start_arc_length_m=1e6), "arc_length_m"),
        (dict(pipeline=[[0, 0, 10], [0, 0, 50], [100, 0, 10]]), "share x, y"),
        (dict(pipeline=np.zeros((0, 2))), "waypoints"),
        (dict(pipeline=[[0, 0], [1e12, 0]]), "at most"),
        (dict(pipeline=[["a", "b"], ["c", "d"]]), "pipeline"),
        (dict(pipeline=None), "pipeline"),
        (dict(pipeline=5), "pipeline"),
        (dict(dt_s="0.1"), r"\(0.0, 2.0\]"),
        (dict(reward_weights={"progress": 1e308}), "progress"),
    ],
)
def test_review_findings_single(kw, name):
    with pytest.raises((TypeError, ValueError), match=name):
        make_single(**kw)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(along_track_offsets_m=[0, 1e6, 1e6]), r"along_track_offsets_m\[1\]"),
        (dict(lateral_offsets_m=[[0], [1], [2]]), "lateral_offsets_m"),
        (dict(dt_s=-1, max_cycles=5), r"\(0.0, 2.0\]"),
    ],
)
def test_review_findings_formation(kw, name):
    with pytest.raises((TypeError, ValueError), match=name):
        formation_v0.parallel_env(**kw)
