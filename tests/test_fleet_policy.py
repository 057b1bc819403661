"""One residual follower policy for fleets of any size (train/configs/ppo_formation_residual_fleet
.yaml, ``observed_senders="leader"``): trained a few hundred steps, it loads on and flies fleets of
2, 4 and 6 followers with the same observation shape, each follower the tuned analytic law plus
the bounded correction; a model of the default layout does not fit another fleet size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from auv_envs import formation_v0
from auv_envs.core import state as st

pytest.importorskip("stable_baselines3")

from agents import AnalyticCore  # noqa: E402
from agents.residual import ResidualSpec, compose  # noqa: E402
from agents.trained import TrainedPolicy, policy_options_of  # noqa: E402
from baselines.env_factory import make_eval_task, make_task  # noqa: E402
from train import train_sb3  # noqa: E402
from train.config import CONFIG_DIR, load_config, resolve_config  # noqa: E402

CONFIG = CONFIG_DIR / "ppo_formation_residual_fleet.yaml"
TINY = [
    "--total-timesteps", "384", "--num-envs", "1", "--no-progress-bar",
    "--set", "algo.hyperparameters.n_steps=64", "--set", "algo.hyperparameters.batch_size=64",
    "--set", "algo.hyperparameters.n_epochs=1", "--set", "algo.policy_kwargs.net_arch=[8]",
    "--set", "env.options.episode_length_s=4.0", "--set", "tensorboard=false",
    "--set", "checkpoint_every_steps=0", "--set", "eval.episodes=1",
    "--set", "eval.every_steps=384", "--set", "eval.options={episode_length_s: 3.0}",
]  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fleet") / "run"
    assert train_sb3.main(["--config", str(CONFIG), "--out", str(out), *TINY]) == 0
    return out


def test_config_trains_a_fixed_size_observation(run):
    cfg = resolve_config(load_config(CONFIG))
    opts = cfg["env"]["options"]
    assert cfg["env"]["kind"] == "formation_residual" and opts["observed_senders"] == "leader"
    assert opts["n_followers"] == 6  # every lane of the 2- and 4-follower fleets
    result = json.loads((run / "eval.json").read_text())
    assert result["policies"]["trained"]["mean_abs_delta_s_m"] is not None
    assert policy_options_of(run)["observed_senders"] == "leader"


def test_training_starts_keep_the_vehicles_apart():
    """The config's start draw (slots anywhere along a pipeline of the bank, start noise) never
    puts two vehicles within the collision distance at reset."""
    cfg = resolve_config(load_config(CONFIG))
    task = make_eval_task("formation_residual", 64, cfg["env"]["options"])
    task.reset(seeds=np.arange(64))
    xy = task.sim.state[..., [st.X, st.Y]]
    gap = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)
    gap[:, np.arange(7), np.arange(7)] = np.inf
    assert gap.min() > task.collision_distance_m


@pytest.mark.parametrize("n_followers", [2, 4, 6])
def test_one_policy_flies_fleets_of_2_4_and_6(run, n_followers):
    env = formation_v0.parallel_env(n_followers=n_followers, episode_length_s=2.0,
                                    **policy_options_of(run))  # fmt: skip
    policy = TrainedPolicy.load(run, env)
    followers = [n for n in env.possible_agents if n.startswith("follower")]
    assert len(followers) == n_followers
    assert policy.model.observation_space.shape == env.observation_space(followers[-1]).shape
    spec = ResidualSpec.from_mapping(policy.config["env"]["options"]["residual"])
    task = env.task
    core = AnalyticCore(task.options, task.layout, task.action_map, spec.variant,
                        **spec.gains_for(task))  # fmt: skip
    obs, _ = env.reset(seed=1)
    policy.reset(seed=1)
    steps = 0
    while env.agents:
        acts = policy.act(obs)
        own = np.stack([obs[n] for n in followers])
        who = np.arange(1, n_followers + 1)
        expected = compose(core.act(own[None], who)[0], policy.predict(own), spec.scale)
        np.testing.assert_allclose(np.stack([acts[n] for n in followers]), expected)
        obs, *_ = env.step(acts)
        steps += 1
    assert steps == 20


def test_batched_task_of_a_benchmark_fleet_scenario(run):
    """As the benchmark flies it: a 4-follower scenario's task with the model's options."""
    task = make_task("formation", 2, {"n_followers": 4, "max_cycles": 5, **policy_options_of(run)})
    policy = TrainedPolicy.load(run, task)
    obs, _ = task.reset(seeds=[0, 1])
    acts = policy.act(obs)
    assert acts.shape == (2, 5, task.act_dim) and np.all(np.abs(acts) <= 1.0)


def test_default_layout_model_does_not_fit_another_fleet():
    """The shipped residual follower (default layout, 2 followers) against a 4-follower fleet:
    the shared part has grown, and the error says so."""
    env = formation_v0.parallel_env(n_followers=4, **policy_options_of("ppo_formation_residual"))
    with pytest.raises(ValueError, match="fleet size"):
        TrainedPolicy.load("ppo_formation_residual", env)


LEAD_CONFIG = CONFIG_DIR / "ppo_formation_residual_mix_lead.yaml"
LEAD_TINY = [
    "--total-timesteps", "500", "--no-progress-bar",
    "--set", "algo.hyperparameters.n_steps=16", "--set", "algo.hyperparameters.batch_size=64",
    "--set", "algo.hyperparameters.n_epochs=1", "--set", "algo.policy_kwargs.net_arch=[8]",
    "--set", "tensorboard=false", "--set", "checkpoint_every_steps=0",
    "--set", "eval.episodes=1", "--set", "eval.every_steps=100000",
    "--set", "eval.options={episode_length_s: 3.0}",
]  # fmt: skip


def test_lead_config_flies_any_fleet_through_a_leader_failure(tmp_path):
    """The mix config with the coordinated vehicle's block (observed_senders: lead): trained a
    few hundred steps, its model loads on fleets of 2, 4 and 6 followers (one observation
    shape) and flies a leader failure, each follower the tuned law plus its correction."""
    cfg = resolve_config(load_config(LEAD_CONFIG))
    assert cfg["env"]["options"]["observed_senders"] == "lead"
    out = tmp_path / "run"
    assert train_sb3.main(["--config", str(LEAD_CONFIG), "--out", str(out), *LEAD_TINY]) == 0
    assert policy_options_of(out)["observed_senders"] == "lead"
    shapes = set()
    for n in (2, 4, 6):
        env = formation_v0.parallel_env(
            n_followers=n, episode_length_s=4.0, leader_failure_time=0.5,
            leader_timeout_s=1.0, **policy_options_of(out),
        )  # fmt: skip
        policy = TrainedPolicy.load(out, env)
        shapes.add(policy.model.observation_space.shape)
        obs, _ = env.reset(seed=2)
        policy.reset(seed=2)
        while env.agents:
            obs, *_ = env.step(policy.act(obs))
        assert env.task.leader[0] == 1  # follower 1 took the lead
    assert len(shapes) == 1
