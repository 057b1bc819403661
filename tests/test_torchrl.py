"""TorchRL over the package's envs: PettingZoo (default groups, one group), GymEnv, vector env.

Each route must pass ``torchrl.envs.utils.check_env_specs`` (the rollout's data matches the
specs inferred from the first reset, which needs flat infos with the same keys at every step and
no info key named ``reward``), and the infos TorchRL reads must be the env's own (same values
as a direct run). Skipped without torchrl (``pip install -e .[torchrl]``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

torchrl = pytest.importorskip("torchrl")
torch = pytest.importorskip("torch")

from torchrl.envs import GymEnv, GymWrapper, PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import MarlGroupMapType, check_env_specs  # noqa: E402

import auv_envs  # noqa: E402, F401  (registers the envs)
from auv_envs import formation_v0  # noqa: E402

SINGLE = "auv_envs/PipelineFollowing-v0"
#: kinematic action [speed, yaw rate] for 1 m/s straight ahead (speed maps [-1, 1] to [0, 2.5])
CRUISE = (2 * 1.0 / 2.5 - 1.0, 0.0)
#: on its lane over a straight pipeline: the camera images the pipe, coverage > 0 at the end
ON_LANE = dict(pipeline="straight", episode_length_s=3.0, randomize_start=False)


def _const_policy(key, action: np.ndarray):
    """A TorchRL policy writing ``action`` (the full action spec's shape) at ``key``."""
    a = torch.as_tensor(action, dtype=torch.float32)

    def policy(td):
        td.set(key, a.clone())
        return td

    return policy


# --------------------------------------------------------------------------- PettingZoo
def test_pettingzoo_default_groups_check_env_specs():
    env = PettingZooWrapper(env=formation_v0.parallel_env(episode_length_s=2.0))
    assert env.group_map == {"leader": ["leader_0"], "follower": ["follower_1", "follower_2"]}
    check_env_specs(env)
    info = env.observation_spec["follower", "info"]
    keys = set(info.keys())
    assert "reward" not in keys and "reward_term_cross_track" in keys
    assert {"leader_agent", "coverage_all", "formation_error"} <= keys
    assert set(env.observation_spec["leader", "info"].keys()) == keys  # the same for every agent


def test_pettingzoo_one_group_infos_equal_a_direct_run():
    """All agents in one group: TorchRL stacks their info specs, so every agent needs the same
    keys; the values it records (float32) are those of the env run directly, the episode's
    coverage included on its last step."""
    kw = dict(ON_LANE, n_followers=2)
    env = PettingZooWrapper(
        env=formation_v0.parallel_env(**kw), group_map=MarlGroupMapType.ALL_IN_ONE_GROUP
    )
    check_env_specs(env)
    direct = formation_v0.parallel_env(**kw)
    names = direct.possible_agents
    assert env.group_map == {"agents": names}
    action = np.tile(np.array([*CRUISE, 1.0], dtype=np.float32), (len(names), 1))
    td = env.rollout(100, policy=_const_policy(("agents", "action"), action))
    info_tr = td["next", "agents", "info"]
    direct.reset(seed=0)  # the paper's start has no randomness: any seed
    T = td.batch_size[0]
    assert T == 30 and bool(td["next", "agents", "truncated"][-1].all())
    for t in range(T):
        _, _, _, _, infos = direct.step({a: action[i] for i, a in enumerate(names)})
        for key in ("cross_track_error", "formation_error", "reward_term_progress", "lost"):
            got = info_tr[key][t].numpy()
            want = np.array([infos[a][key] for a in names], dtype=np.float32)
            assert np.allclose(got, want, rtol=1e-5, atol=1e-6), (t, key)
    last = info_tr[-1]
    assert torch.all(last["coverage_inspected_m"] > 0.0)  # the episode's coverage, every agent
    assert torch.all(info_tr["coverage_inspected_m"][:-1] == 0.0)  # 0 before the last step
    assert names[int(last["leader_agent"][0])] == "leader_0"


# --------------------------------------------------------------------------- Gymnasium
def test_gymenv_single_id_with_infos_and_frame_skip():
    """``GymEnv(id)``: TorchRL passes ``frameskip`` and drops it on Python's own wording; its
    default info reader needs NumPy scalars (a ``dtype``), flat and present at every step."""
    env = GymEnv(SINGLE, episode_length_s=2.0, frame_skip=2)
    env.auto_register_info_dict()
    check_env_specs(env)
    keys = set(env.observation_spec.keys())
    assert {"cross_track_error", "reward_term_cross_track", "coverage_all", "lost"} <= keys
    assert env.observation_spec["lost"].dtype == torch.bool
    td = env.rollout(50)
    assert td.batch_size[0] == 10  # 20 env steps of 0.1 s, two per TorchRL step


@pytest.mark.parametrize("mode", ["same_step", "disabled"])
def test_gymwrapper_over_the_native_vector_env(mode):
    """The native vector env in SAME_STEP (TorchRL reads ``final_info`` for the ended sub-envs)
    or DISABLED mode: specs hold, and the step that ends an episode carries its final infos
    (coverage > 0 on the lane), not the reset infos (coverage 0)."""
    venv = gym.make_vec(
        SINGLE, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode=mode, **ON_LANE
    )
    env = GymWrapper(venv)
    if mode == "disabled":  # TorchRL registers no info reader for DISABLED itself
        env.auto_register_info_dict()
    check_env_specs(env)
    action = np.tile(np.array(CRUISE, dtype=np.float32), (2, 1))
    td = env.rollout(45, policy=_const_policy(("action",), action), break_when_any_done=False)
    done = td["next", "done"][..., 0]
    assert done.sum(dim=1).tolist() == [1, 1] and bool(done[:, 29].all())  # 30-step episodes
    cov = td["next", "coverage_inspected_m"]
    assert bool((cov[:, 29] > 0.0).all()) and bool((cov[:, :29] == 0.0).all())
    # the next observation of the ending step continues the episode (not the reset state)
    s = td["next", "along_track_error"]
    assert torch.allclose(s[:, 29], s[:, 28], atol=0.1)
    assert "reward" in td["next"].keys() and td["next", "reward"].shape == (2, 45, 1)


# --------------------------------------------------------------------------- BenchMARL
def test_benchmarl_task_groups_and_bad_options():
    pytest.importorskip("benchmarl")
    from auv_envs.integrations.benchmarl import formation_task

    task = formation_task(groups="one_group", episode_length_s=2.0)
    env = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    check_env_specs(env)
    assert task.group_map(env) == {"agents": ["leader_0", "follower_1", "follower_2"]}
    assert task.max_steps(env) == 20 and "state" in task.state_spec(env).keys()
    with pytest.raises(ValueError, match="groups"):
        formation_task(groups="per_agent")
    with pytest.raises(TypeError, match="unexpected keyword argument 'episode_length'"):
        formation_task(episode_length=2.0)
    with pytest.raises(ValueError, match="continuous"):
        task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")
    # only the infos asked for (TorchRL's per-value copies are much of its step time)
    keys = ("formation_error", "leader_agent")
    few = formation_task(info_keys=keys, episode_length_s=2.0)
    env = few.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    check_env_specs(env)
    assert set(few.info_spec(env)["follower", "info"].keys()) == set(keys)
    assert few.max_steps(env) == 20
    with pytest.raises(ValueError, match="accepted: .*reward_term_slot"):
        formation_task(info_keys=("reward",))


def test_benchmarl_mappo_trains_one_iteration(tmp_path):
    """One MAPPO iteration (100 frames, a leader policy and a shared follower policy, a
    centralised critic on the global state): it runs and changes the policies' weights."""
    pytest.importorskip("benchmarl")
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from auv_envs.integrations.benchmarl import formation_task

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = 100
    cfg.on_policy_collected_frames_per_batch = 100
    cfg.on_policy_n_envs_per_worker = 1
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 50
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.checkpoint_interval = 0
    cfg.save_folder = str(tmp_path)
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    exp = Experiment(
        task=formation_task(episode_length_s=2.0),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
    )
    assert exp.group_map == {"leader": ["leader_0"], "follower": ["follower_1", "follower_2"]}
    before = [p.detach().clone() for p in exp.policy.parameters()]
    exp.run()
    assert exp.total_frames == 100 and exp.n_iters_performed == 1
    after = list(exp.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(after, before, strict=True))


# --------------------------------------------------------------------------- make_torchrl_env
@pytest.mark.parametrize("mode", ["disabled", "same_step"])
def test_make_torchrl_env_float32_and_infos(mode):
    from auv_envs.integrations.torchrl_env import make_torchrl_env

    env = make_torchrl_env(SINGLE, num_envs=3, autoreset_mode=mode, max_cycles=20)
    assert env.batch_size == torch.Size([3])
    assert env.observation_spec["observation"].dtype == torch.float32
    check_env_specs(env)
    td = env.rollout(45, break_when_any_done=False)  # two episode ends per sub-env
    assert td["observation"].dtype == torch.float32
    assert td["next", "done"].sum().item() == 6
    assert "cross_track_error" in td.keys()
    # a float32 torch network takes the observations as they are (no DoubleToFloat)
    net = torch.nn.Linear(td["observation"].shape[-1], 2)
    assert net(td["observation"]).shape == (3, 45, 2)


def test_make_torchrl_env_float64_without_infos():
    from auv_envs.integrations.torchrl_env import make_torchrl_env

    env = make_torchrl_env(
        "auv_envs/FormationFollower-v0", num_envs=2, obs_dtype="float64", infos=False
    )
    assert env.observation_spec["observation"].dtype == torch.float64
    assert list(env.observation_spec.keys()) == ["observation"]
