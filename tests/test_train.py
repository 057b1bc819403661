"""train.train_sb3 end to end (tiny budgets), its config checks, and agents.TrainedPolicy."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import auv_envs  # noqa: F401
from auv_envs import formation_v0

pytest.importorskip("stable_baselines3")

from agents.trained import TrainedPolicy  # noqa: E402
from train import train_sb3  # noqa: E402
from train.config import resolve_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY_ALGO = {
    "name": "PPO",
    "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "policy_kwargs": {"net_arch": [8], "activation_fn": "tanh"},
}
SHORT = {"episode_length_s": 4.0}


def tiny_config(kind: str, **env_extra) -> dict:
    return {
        "env": {"kind": kind, "options": dict(SHORT), **env_extra},
        "algo": TINY_ALGO,
        "normalize_reward": True,
        "eval": {"episodes": 2, "every_steps": 256, "options": {"episode_length_s": 3.0}},
    }


def train_tiny(tmp: Path, name: str, cfg: dict) -> Path:
    cfg_path = tmp / f"{name}.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    out = tmp / name
    rc = train_sb3.main(
        ["--config", str(cfg_path), "--out", str(out), "--total-timesteps", "512",
         "--num-envs", "4", "--no-progress-bar"]
    )  # fmt: skip
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("runs")
    return {
        "pipeline": train_tiny(tmp, "pipeline", tiny_config("pipeline")),
        "formation_shared": train_tiny(
            tmp, "shared", tiny_config("formation_shared", leader_variant="feedforward")
        ),
        "formation_follower": train_tiny(tmp, "follower", tiny_config("formation_follower")),
    }


@pytest.mark.parametrize("kind", ["pipeline", "formation_shared", "formation_follower"])
def test_train_writes_its_outputs(runs, kind):
    out = runs[kind]
    for name in ("model.zip", "config.yaml", "eval.json", "train_log.csv", "learning_curve.png"):
        assert (out / name).is_file(), name
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["total_timesteps"] == 512 and cfg["num_envs"] == 4 and cfg["device"] == "cpu"
    assert cfg["env"]["kind"] == kind
    result = json.loads((out / "eval.json").read_text())
    assert set(result["policies"]) == {"trained", "analytic_paper", "analytic_feedforward"}
    assert result["timesteps"] >= 512 and result["seeds"] == [10000, 10001]
    for m in result["policies"].values():
        assert np.isfinite(m["mean_return"]) and m["mean_abs_y_e_m"] >= 0
        if kind != "pipeline":
            assert m["mean_abs_delta_s_m"] is not None and m["mean_abs_delta_s_m"] >= 0
        else:
            assert m["mean_abs_delta_s_m"] is None
    rows = (out / "train_log.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,episode,env,return,length")
    assert len(rows) > 1  # 4 s episodes: several finished within 512 steps
    assert len((out / "eval_log.csv").read_text().splitlines()) >= 2


def test_trained_policy_on_gym_envs(runs):
    env = gym.make("auv_envs/PipelineFollowing-v0", **SHORT)
    policy = TrainedPolicy.load(runs["pipeline"], env)
    obs, _ = env.reset(seed=3)
    policy.reset(seed=3)
    a = policy.act(obs)
    assert a.shape == env.action_space.shape and np.isfinite(a).all()
    assert env.action_space.contains(a.astype(np.float32))
    assert np.array_equal(a, policy.act(obs))  # deterministic
    batch = policy.act(np.stack([obs, obs, obs]))
    assert batch.shape == (3, 2) and np.allclose(batch[0], a)
    for _ in range(5):
        obs, *_ = env.step(policy.act(obs))
    from auv_envs.vector import make_sb3_vec_env

    venv = make_sb3_vec_env(3, **SHORT)
    acts = TrainedPolicy.load(runs["pipeline"] / "model.zip", venv).act(venv.reset())
    assert acts.shape == (3, 2) and np.abs(acts).max() <= 1.0


def test_trained_policy_on_pettingzoo_formation(runs):
    env = formation_v0.parallel_env(**SHORT)
    policy = TrainedPolicy.load(runs["formation_shared"], env)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    steps = 0
    while env.agents and steps < 20:
        acts = policy.act(obs)
        assert isinstance(acts, dict) and set(acts) == set(obs)
        for agent, a in acts.items():
            assert np.isfinite(a).all()
            assert env.action_space(agent).contains(a.astype(np.float32))
        obs, *_ = env.step(acts)
        steps += 1
    # the leader is the analytic controller (feedforward, per the run's config)
    from agents import AnalyticPolicy

    obs, _ = env.reset(seed=0)
    ref = AnalyticPolicy(env, variant="feedforward").act({"leader_0": obs["leader_0"]})
    assert np.allclose(policy.act(obs)["leader_0"], ref["leader_0"])
    # AEC: one agent at a time
    aec = formation_v0.env(**SHORT)
    pol = TrainedPolicy.load(runs["formation_shared"], aec)
    aec.reset(seed=1)
    agent = aec.agent_selection
    out = pol.act({agent: aec.observe(agent)})
    assert list(out) == [agent]


def test_follower_model_drives_its_learner_only(runs):
    """A formation_follower model flies follower_1; the others fly the analytic law of its
    reference_variant (feedforward by default), as in training."""
    from agents import AnalyticPolicy

    env = formation_v0.parallel_env(**SHORT)
    policy = TrainedPolicy.load(runs["formation_follower"], env)
    obs, _ = env.reset(seed=2)
    acts = policy.act(obs)
    ref = AnalyticPolicy(env, variant="feedforward").act(obs)
    assert np.allclose(acts["leader_0"], ref["leader_0"])
    assert np.allclose(acts["follower_2"], ref["follower_2"])
    mine = policy.predict(obs["follower_1"])
    assert np.array_equal(acts["follower_1"], mine)
    gym_env = gym.make("auv_envs/FormationFollower-v0", **SHORT)
    o, _ = gym_env.reset(seed=2)
    assert TrainedPolicy.load(runs["formation_follower"], gym_env).act(o).shape == (3,)


def test_trained_policy_on_a_batched_task(runs):
    from train.envs import make_eval_task

    task = make_eval_task("formation", 3, SHORT)
    policy = TrainedPolicy.load(runs["formation_shared"], task)
    obs, _ = task.reset(seeds=np.arange(3))
    a = policy.act(obs)
    assert a.shape == (3, task.n_agents, task.act_dim) and np.isfinite(a).all()


def test_mismatched_env_raises_a_clear_error(runs):
    with pytest.raises(ValueError, match="drives one vehicle"):
        TrainedPolicy.load(runs["pipeline"], formation_v0.parallel_env(**SHORT))
    dyn = gym.make("auv_envs/PipelineFollowing-v0", vehicle_model="dynamic", **SHORT)
    with pytest.raises(ValueError, match="action space mismatch"):
        TrainedPolicy.load(runs["pipeline"], dyn)
    with pytest.raises(ValueError, match="observation space mismatch"):
        TrainedPolicy.load(runs["formation_shared"], gym.make("auv_envs/PipelineFollowing-v0"))
    lost = gym.make("auv_envs/PipelineFollowing-v0", lost_distance_m=20.0)
    with pytest.raises(ValueError, match=r"s_e.*y_e"):
        TrainedPolicy.load(runs["pipeline"], lost)


def test_missing_run_files(tmp_path, runs):
    with pytest.raises(FileNotFoundError, match="no trained model"):
        TrainedPolicy.load(tmp_path, gym.make("auv_envs/PipelineFollowing-v0"))
    (tmp_path / "model.zip").write_bytes((runs["pipeline"] / "model.zip").read_bytes())
    with pytest.raises(FileNotFoundError, match="config.yaml"):
        TrainedPolicy.load(tmp_path, gym.make("auv_envs/PipelineFollowing-v0"))


@pytest.mark.parametrize(
    "change, words",
    [
        ({"learning_rat": 1}, ["learning_rat"]),
        (
            {"env": {"kind": "pipeline", "options": {"episode_len": 3}}},
            ["env.options", "episode_len"],
        ),
        ({"env": {"kind": "swimming"}}, ["env.kind", "swimming"]),
        (
            {"algo": {"name": "PPO", "hyperparameters": {"n_stepz": 3}}},
            ["hyperparameters", "n_stepz"],
        ),
        ({"algo": {"name": "PPO", "policy_kwargs": {"net": [3]}}}, ["policy_kwargs", "net"]),
        ({"algo": {"name": "DQN"}}, ["algo.name", "DQN"]),
        ({"eval": {"episods": 3}}, ["eval", "episods"]),
        ({"env": {"kind": "pipeline", "leader_variant": "paper"}}, ["leader_variant"]),
    ],
)
def test_bad_config_keys_are_named(change, words):
    cfg = {**tiny_config("pipeline"), **change}
    with pytest.raises(ValueError) as e:
        resolve_config(cfg)
    for w in words:
        assert w in str(e.value)


def test_bad_config_file_exits_with_a_message(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**tiny_config("pipeline"), "algo": {"name": "PPO", "gama": 1}}))
    assert train_sb3.main(["--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "gama" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_shipped_configs_resolve():
    from train.config import CONFIG_DIR, load_config

    names = {p.name for p in CONFIG_DIR.glob("*.yaml")}
    assert {"ppo_pipeline.yaml", "sac_pipeline.yaml", "ppo_formation_follower.yaml",
            "ppo_formation_shared.yaml"} <= names  # fmt: skip
    for name in sorted(names):
        cfg = load_config(CONFIG_DIR / name)
        assert cfg["device"] == "cpu"


def test_help_and_lazy_imports():
    proc = subprocess.run(
        [sys.executable, "-m", "train.train_sb3", "--help"],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for option in ("--config", "--out", "--total-timesteps", "--seed", "--num-envs", "--device"):
        assert option in proc.stdout
    code = (
        "import sys, agents, agents.trained, train.train_sb3; "
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules; "
        "assert agents.TrainedPolicy is agents.trained.TrainedPolicy"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
