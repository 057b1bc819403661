"""formation_v0 (PettingZoo): API tests, registry, determinism, spaces, pickling, bad input."""

from __future__ import annotations

import pickle

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import auv_envs  # noqa: F401
from auv_envs import formation_v0
from auv_envs.tasks import FormationOptions, FormationTask

SHORT = dict(episode_length_s=10.0)


def test_parallel_api():
    parallel_api_test(formation_v0.parallel_env(**SHORT), num_cycles=200)


def test_aec_api():
    api_test(formation_v0.env(**SHORT), num_cycles=200)


def test_seed_tests():
    parallel_seed_test(lambda: formation_v0.parallel_env(**SHORT), num_cycles=50)
    seed_test(lambda: formation_v0.env(**SHORT), num_cycles=50)


def test_render_test():
    render_test(
        lambda render_mode=None: formation_v0.env(render_mode=render_mode, episode_length_s=2.0)
    )


def test_registry_and_defaults():
    par = pettingzoo.make("parallel", "auv_envs/Formation-v0")
    aec = pettingzoo.make("aec", "auv_envs/Formation-v0")
    assert isinstance(par, pettingzoo.ParallelEnv) and isinstance(aec, pettingzoo.AECEnv)
    assert par.possible_agents == ["leader_0", "follower_1", "follower_2"]
    o = par.options
    assert o.max_steps == 3000 and o.sim.dt_s == 0.1 and o.sim.pipeline == "paper"
    assert o.sim.channel.bandwidth_bps == pytest.approx(400.0)
    assert o.sim.channel.message_bits == 32 and o.sim.channel.quantization == "float32"


def test_spaces_identity_and_state():
    env = formation_v0.parallel_env()
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
    env.reset(seed=0)
    s = env.state()
    assert env.state_space.contains(s)
    with pytest.raises(ValueError):
        env.observation_space("follower_9")


def _episode(env, seed, n, rng_seed=0):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    rows = [np.concatenate(list(obs.values()))]
    for _ in range(n):
        acts = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        rows.append(np.concatenate(list(obs.values()) + [list(rew.values()), env.state()]))
        if not env.agents:
            break
    return np.concatenate(rows)


def test_whole_episode_bitwise_determinism_and_seed_dependence():
    kw = dict(
        episode_length_s=30.0,
        position_noise_m=2.0,
        heading_noise_rad=0.2,
        channel=dict(loss_model="bernoulli", loss_probability=0.3, bandwidth_bps=400.0),
    )
    a = _episode(formation_v0.parallel_env(**kw), 5, 300)
    b = _episode(formation_v0.parallel_env(**kw), 5, 300)
    c = _episode(formation_v0.parallel_env(**kw), 6, 300)
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)
    # the paper's scenario has no randomness: a seeded reset after None continues deterministically
    e1, e2 = formation_v0.parallel_env(**kw), formation_v0.parallel_env(**kw)
    e1.reset(seed=9), e2.reset(seed=9)
    assert np.array_equal(e1.reset()[0]["leader_0"], e2.reset()[0]["leader_0"])


def test_batch_equals_single_envs():
    opts = FormationOptions.from_kwargs(
        episode_length_s=5.0,
        position_noise_m=1.0,
        channel=dict(loss_model="bernoulli", loss_probability=0.5),
    )
    task = FormationTask(opts, num_envs=2)
    obs_b, _ = task.reset(seeds=np.array([3, 4]))
    rng = np.random.default_rng(1)
    acts = rng.uniform(-1, 1, (30, 2, 3, task.act_dim))
    out_b = [obs_b]
    for k in range(30):
        out_b.append(task.step(acts[k])[0])
    for e, seed in enumerate((3, 4)):
        env = formation_v0.parallel_env(options=opts)
        obs, _ = env.reset(seed=seed)
        assert np.array_equal(np.stack(list(obs.values())), out_b[0][e])
        for k in range(30):
            obs = env.step({a: acts[k, e, i] for i, a in enumerate(env.possible_agents)})[0]
            assert np.array_equal(np.stack(list(obs.values())), out_b[k + 1][e])


def test_infos_and_pickle():
    env = formation_v0.parallel_env(**SHORT)
    env.reset(seed=0)
    acts = {a: np.zeros(3, dtype=np.float32) for a in env.agents}
    _, rew, _, _, infos = env.step(acts)
    base = (
        "cross_track_error",
        "along_track_error",
        "heading_error",
        "depth_error",
        "speed",
        "bits_sent",
        "reward_term_formation",
        "coverage_all",
        "leader_agent",
    )
    for a in env.possible_agents:
        assert all(k in infos[a] for k in base)
        # the same keys for every agent (0 where a quantity does not apply: the leader)
        assert set(infos[a]) == set(infos["leader_0"])
        assert a.startswith("follower") or infos[a]["formation_error"] == 0.0
        # flat NumPy numbers, no key "reward"; the leader's name from its index
        assert all(isinstance(v, (np.number, np.bool_)) for v in infos[a].values())
        assert "reward" not in infos[a]
        assert env.possible_agents[infos[a]["leader_agent"]] == "leader_0"
        w = env.options.reward_weights
        terms = {k[len("reward_term_") :]: v for k, v in infos[a].items() if "reward_term_" in k}
        assert set(terms) == set(env.task.term_names)
        total = sum(getattr(w, k) * v for k, v in terms.items())
        assert np.isclose(total, rew[a])
    clone = pickle.loads(pickle.dumps(env))
    o1, o2 = clone.step(acts)[0], env.step(acts)[0]
    assert all(np.array_equal(o1[a], o2[a]) for a in o1)


def test_bad_actions():
    env = formation_v0.parallel_env(**SHORT)
    env.reset(seed=0)
    good = {a: np.zeros(3) for a in env.agents}
    with pytest.raises(ValueError, match="unknown"):
        env.step(dict(good, intruder=np.zeros(3)))
    with pytest.raises(ValueError, match="missing"):
        env.step({a: good[a] for a in env.agents[:2]})
    with pytest.raises(ValueError, match="shape"):
        env.step(dict(good, follower_1=np.zeros(2)))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(dict(good, follower_2=np.array([0.0, np.nan, 0.0])))
    with pytest.raises(TypeError):
        env.step([np.zeros(3)] * 3)
    # not real numbers: a clear error naming the agent, not NumPy's silent cast
    for bad in (np.zeros(3, complex), np.full(3, "0.5"), "fast", [0.0, None, 0.0], {"x": 1}):
        with pytest.raises(ValueError, match="action of 'leader_0' must be numeric"):
            env.step(dict(good, leader_0=bad))


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(channel=dict(bandwidth_bps=0.0)), ValueError, "bandwidth_bps"),
        (dict(channel=dict(bandwidth_bps=-5.0)), ValueError, "bandwidth_bps"),
        (dict(n_followers=3, lateral_offsets_m=(0, -7, 7)), ValueError, "n_followers"),
        (dict(lateral_offsets_m=(0.0, -7.0)), ValueError, "one entry per vehicle"),
        (dict(message_mode="telepathy"), ValueError, "message_mode"),
        (dict(broadcast_period_s=0.25), ValueError, "multiple of dt_s"),
        (dict(transmit_gate="yes"), TypeError, "transmit_gate"),
        (dict(typo_option=1), TypeError, "typo_option"),
        (dict(reward_weights={"bitz": 1.0}), ValueError, "bitz"),
    ],
)
def test_bad_options(kwargs, err, match):
    with pytest.raises(err, match=match):
        formation_v0.parallel_env(**kwargs)


def test_variants_of_the_action_space():
    assert formation_v0.parallel_env(transmit_gate=False).action_space("leader_0").shape == (2,)
    env = formation_v0.parallel_env(message_mode="learned", vehicle_model="dynamic")
    assert env.action_space("follower_1").shape == (5,)
    one = formation_v0.parallel_env(n_followers=1)
    assert one.possible_agents == ["leader_0", "follower_1"]
    assert one.observation_space("leader_0").shape == (21 + 3 + 2,)


def test_step_after_end_and_rgb_frames():
    env = formation_v0.parallel_env(render_mode="rgb_array", episode_length_s=0.3)
    env.reset(seed=0)
    assert env._renderer is None
    for _ in range(3):
        env.step({a: np.zeros(3) for a in env.agents})
    assert env.agents == []
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3
    with pytest.raises(RuntimeError):
        env.step({})
    env.close()
