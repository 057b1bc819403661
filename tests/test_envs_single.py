"""PipelineFollowing-v0 and FormationFollower-v0 (Gymnasium): API checkers, options, RNG, errors."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import auv_envs  # noqa: F401  (registers the envs)
from auv_envs.tasks import PipelineFollowingOptions, PipelineFollowingTask

SINGLE = "auv_envs/PipelineFollowing-v0"
FOLLOWER = "auv_envs/FormationFollower-v0"


@pytest.mark.parametrize("model", ["kinematic", "dynamic"])
def test_checkers_single(model):
    env = gym.make(SINGLE, vehicle_model=model, episode_length_s=20.0)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.action_space.shape == ((2,) if model == "kinematic" else (3,))
    assert env.observation_space.shape == (21,)


def test_checkers_formation_follower():
    env = gym.make(FOLLOWER, episode_length_s=10.0)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.action_space.shape == (3,)  # speed, yaw rate, gate


def _rollout(env, seed, n, action_seed=0):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(np.append(obs, [r, info["cross_track_error"]]))
        if term or trunc:
            obs, _ = env.reset()
    return np.concatenate(out)


def test_same_seed_same_trajectory_bitwise_and_seeds_differ():
    kw = dict(episode_length_s=30.0)
    a = _rollout(gym.make(SINGLE, **kw), 7, 300)
    b = _rollout(gym.make(SINGLE, **kw), 7, 300)
    c = _rollout(gym.make(SINGLE, **kw), 8, 300)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:21], c[:21])  # randomised start


def test_reset_without_seed_continues_deterministically():
    e1, e2 = gym.make(SINGLE), gym.make(SINGLE)
    o1 = [e1.reset(seed=3)[0], e1.reset()[0], e1.reset()[0]]
    o2 = [e2.reset(seed=3)[0], e2.reset()[0], e2.reset()[0]]
    assert all(np.array_equal(x, y) for x, y in zip(o1, o2, strict=True))
    assert not np.array_equal(o1[1], o1[2])


def test_single_env_equals_batched_task():
    opts = PipelineFollowingOptions.from_kwargs(episode_length_s=5.0)
    task = PipelineFollowingTask(opts, num_envs=3)
    obs_b, _ = task.reset(seeds=np.array([11, 12, 13]))
    env = gym.make(SINGLE, episode_length_s=5.0).unwrapped
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (20, 3, 1, 2))
    singles = []
    for e, seed in enumerate((11, 12, 13)):
        obs, _ = env.reset(seed=seed)
        traj = [obs]
        for k in range(20):
            traj.append(env.step(acts[k, e, 0])[0])
        singles.append(np.stack(traj))
    batch = [obs_b[:, 0]]
    for k in range(20):
        batch.append(task.step(acts[k])[0][:, 0])
    batch = np.stack(batch, axis=1)
    for e in range(3):
        assert np.array_equal(batch[e], singles[e])


def test_kwargs_map_onto_options():
    env = gym.make(
        SINGLE,
        pipeline=np.array([[0, 0], [50, 10], [100, 0], [150, 20]]),
        vehicle_model="dynamic",
        dt_s=0.05,
        episode_length_s=10.0,
        current={"mean_speed_mps": 0.2},
        position_noise_m=1.0,
        reward_weights={"cross_track": 2.0},
        altitudes_m=3.0,
    ).unwrapped
    o = env.options
    assert o.sim.vehicle_model == "dynamic" and o.sim.dt_s == 0.05 and o.max_steps == 200
    assert o.sim.current.mean_speed_mps == 0.2 and o.sim.start.position_noise_m == 1.0
    assert o.reward_weights.cross_track == 2.0 and o.sim.altitudes_m == (3.0,)
    assert gym.make(SINGLE, pipeline="random").unwrapped.options.sim.pipelines is not None
    assert (
        gym.make(SINGLE, randomize_start=False).unwrapped.options.sim.start.heading_noise_rad == 0
    )


@pytest.mark.parametrize(
    "kwargs, err",
    [
        (dict(bogus=1), TypeError),
        (dict(n_followers=2), TypeError),
        (dict(reward_weights={"formation": 1.0}), ValueError),
        (dict(reward_weights={"cross_track": -1.0}), ValueError),
        (dict(vehicle_model="boat"), ValueError),
        (dict(pipeline="nowhere"), ValueError),
        (dict(episode_length_s=0.0), ValueError),
        (dict(render_mode="ansi"), ValueError),
        (dict(current={"speed": 1.0}), TypeError),
    ],
)
def test_bad_options(kwargs, err):
    with pytest.raises(err):
        gym.make(SINGLE, **kwargs)


def test_bad_actions_and_clipping():
    env = gym.make(SINGLE).unwrapped
    env.reset(seed=0)
    for bad in (np.zeros(3), np.zeros((1, 2)), np.array([np.nan, 0.0]), np.array([0, np.inf])):
        with pytest.raises(ValueError):
            env.step(bad)
    for bad in (np.zeros(2, complex), np.array(["0.5", "0.1"]), [0.1, [0.2, 0.3]], [None, 0.0]):
        with pytest.raises(ValueError, match="action must be numeric"):
            env.step(bad)
    env.reset(seed=0)
    o1 = env.step(np.array([5.0, -7.0]))[0]
    env.reset(seed=0)
    o2 = env.step(np.array([1.0, -1.0]))[0]
    assert np.array_equal(o1, o2)


def test_info_keys_reward_sum_and_pickle():
    env = gym.make(SINGLE, episode_length_s=5.0).unwrapped
    env.reset(seed=1)
    obs, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
    for k in (
        "cross_track_error",
        "along_track_error",
        "heading_error",
        "depth_error",
        "speed",
        "bits_sent",
        "reward_term_cross_track",
        "coverage_at_least_1",
    ):
        assert k in info
    # flat: one NumPy number per key (TorchRL's info reader needs a dtype), no key "reward"
    assert all(isinstance(v, (np.floating, np.bool_)) for v in info.values())
    assert "reward" not in info and "formation_error" not in info
    w = env.options.reward_weights
    terms = {k.removeprefix("reward_term_"): v for k, v in info.items() if "reward_term_" in k}
    assert set(terms) == set(env.task.term_names)
    assert np.isclose(r, sum(getattr(w, k) * v for k, v in terms.items()))
    assert env.observation_space.contains(obs)
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.3, -0.2])
    assert np.array_equal(clone.step(a)[0], env.step(a)[0])


def test_truncation_and_lost_termination():
    env = gym.make(SINGLE, episode_length_s=1.0, randomize_start=False).unwrapped
    env.reset(seed=0)
    for _ in range(10):
        _, _, term, trunc, _ = env.step(np.zeros(2))
    assert trunc and not term
    env = gym.make(SINGLE, lost_distance_m=2.0, randomize_start=False).unwrapped
    env.reset(seed=0)
    for _ in range(300):  # full speed, hard turn: leaves the pipeline
        _, _, term, trunc, info = env.step(np.array([1.0, 1.0]))
        if term:
            break
    assert term and info["lost"] and info["distance_to_target"] > 2.0


def test_rgb_render_lazy():
    env = gym.make(SINGLE, render_mode="rgb_array", episode_length_s=2.0).unwrapped
    env.reset(seed=0)
    assert env._renderer is None
    env.step(np.zeros(2))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    pickle.dumps(env)
    env.close()
    off = gym.make(SINGLE).unwrapped
    off.reset(seed=0)
    off.step(np.zeros(2))
    assert off.render() is None and off._renderer is None
