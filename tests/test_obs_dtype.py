"""``obs_dtype="float32"``: every env (single Gymnasium env, PettingZoo parallel env, native vector
envs, the formation vector env) gives float32 observation spaces and observations, equal to the
float64 ones cast; float64 stays the default; anything else is refused naming ``obs_dtype``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401  (registers the envs)
from auv_envs import formation_v0
from auv_envs.envs._common import check_obs_dtype

SHORT = {"max_cycles": 30}
GYM_IDS = ("auv_envs/PipelineFollowing-v0", "auv_envs/FormationFollower-v0")


@pytest.mark.parametrize("value", ["float32", np.float32, np.dtype("float32")])
def test_accepted_spellings(value):
    assert check_obs_dtype(value) == np.float32
    assert check_obs_dtype("float64") == np.float64


@pytest.mark.parametrize("bad", ["float16", "int32", "f32", None, True, 3, object])
def test_other_dtypes_are_refused(bad):
    with pytest.raises(ValueError, match=r"obs_dtype must be one of \['float64', 'float32'\]"):
        check_obs_dtype(bad)


@pytest.mark.parametrize(
    "make",
    [
        lambda: gym.make(GYM_IDS[0], obs_dtype="float16"),
        lambda: formation_v0.parallel_env(obs_dtype="int8"),
        lambda: formation_v0.vector_env(2, obs_dtype="half"),
        lambda: gym.make_vec(
            GYM_IDS[0], num_envs=2, vectorization_mode="vector_entry_point", obs_dtype="float16"
        ),  # fmt: skip
    ],
)
def test_envs_refuse_other_dtypes(make):
    with pytest.raises(ValueError, match="obs_dtype"):
        make()


@pytest.mark.parametrize("env_id", GYM_IDS)
def test_single_env(env_id):
    envs = {d: gym.make(env_id, obs_dtype=d, **SHORT) for d in ("float64", "float32")}
    default = gym.make(env_id, **SHORT)
    assert default.observation_space.dtype == np.float64
    assert envs["float32"].observation_space.dtype == np.float32
    obs = {d: e.reset(seed=3)[0] for d, e in envs.items()}
    rng = np.random.default_rng(0)
    for _ in range(40):
        assert obs["float32"].dtype == np.float32 and obs["float64"].dtype == np.float64
        assert envs["float32"].observation_space.contains(obs["float32"])
        np.testing.assert_array_equal(obs["float32"], obs["float64"].astype(np.float32))
        a = rng.uniform(-1, 1, envs["float64"].action_space.shape)
        out = {d: e.step(a) for d, e in envs.items()}
        obs = {d: o[0] for d, o in out.items()}
        if out["float64"][2] or out["float64"][3]:
            obs = {d: e.reset(seed=4)[0] for d, e in envs.items()}


def test_parallel_env():
    envs = {d: formation_v0.parallel_env(obs_dtype=d, **SHORT) for d in ("float64", "float32")}
    e32 = envs["float32"]
    assert formation_v0.parallel_env(**SHORT).observation_space("leader_0").dtype == np.float64
    assert all(e32.observation_space(a).dtype == np.float32 for a in e32.possible_agents)
    assert e32.state_space.dtype == np.float32
    obs = {d: e.reset(seed=1)[0] for d, e in envs.items()}
    rng = np.random.default_rng(1)
    while e32.agents:
        for a in e32.possible_agents:
            assert obs["float32"][a].dtype == np.float32
            assert e32.observation_space(a).contains(obs["float32"][a])
            np.testing.assert_array_equal(obs["float32"][a], obs["float64"][a].astype(np.float32))
        state = e32.state()
        assert state.dtype == np.float32
        np.testing.assert_array_equal(state, envs["float64"].state().astype(np.float32))
        acts = {a: rng.uniform(-1, 1, e32.action_space(a).shape) for a in e32.agents}
        obs = {d: e.step(acts)[0] for d, e in envs.items()}


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("env_id", GYM_IDS)
def test_native_vector_env(env_id, mode):
    kw = dict(num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode, **SHORT)
    envs = {d: gym.make_vec(env_id, obs_dtype=d, **kw) for d in ("float64", "float32")}
    v32 = envs["float32"]
    assert v32.single_observation_space.dtype == np.float32
    assert v32.observation_space.dtype == np.float32
    assert envs["float64"].observation_space.dtype == np.float64
    obs = {d: e.reset(seed=7)[0] for d, e in envs.items()}
    rng = np.random.default_rng(2)
    for _ in range(35):  # past the end of the 30-step episodes: the autoreset rows too
        assert obs["float32"].dtype == np.float32 and v32.observation_space.contains(obs["float32"])
        np.testing.assert_array_equal(obs["float32"], obs["float64"].astype(np.float32))
        a = rng.uniform(-1, 1, v32.action_space.shape)
        out = {d: e.step(a) for d, e in envs.items()}
        obs = {d: o[0] for d, o in out.items()}
        final = out["float32"][4].get("final_obs")
        if final is not None:
            for i in np.flatnonzero(out["float32"][4]["_final_obs"]):
                assert final[i].dtype == np.float32


def test_formation_vector_env():
    envs = {d: formation_v0.vector_env(2, obs_dtype=d, **SHORT) for d in ("float64", "float32")}
    v32 = envs["float32"]
    for space in (v32.single_observation_space, v32.observation_space, v32.state_space):
        assert space.dtype == np.float32
    assert formation_v0.vector_env(2, **SHORT).observation_space.dtype == np.float64
    obs = {d: e.reset(seed=5)[0] for d, e in envs.items()}
    rng = np.random.default_rng(3)
    for _ in range(35):
        assert obs["float32"].dtype == np.float32
        np.testing.assert_array_equal(obs["float32"], obs["float64"].astype(np.float32))
        assert v32.state().dtype == np.float32
        a = rng.uniform(-1, 1, v32.action_space.shape)
        out = {d: e.step(a) for d, e in envs.items()}
        obs = {d: o[0] for d, o in out.items()}
        assert out["float32"][4]["final_obs"].dtype == np.float32


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"autoreset_mode": "next_step"}, ["autoreset_mode", "disabled", "same_step", "next_step"]),
        ({"env_id": "auv_envs/Formation-v0"}, ["env_id", "PipelineFollowing-v0"]),
        ({"obs_dtype": "float16"}, ["obs_dtype"]),
    ],
)
def test_make_torchrl_env_refuses_before_importing_torchrl(kwargs, words):
    from auv_envs.integrations.torchrl_env import make_torchrl_env

    with pytest.raises(ValueError) as e:
        make_torchrl_env(**kwargs)
    for w in words:
        assert w in str(e.value)
