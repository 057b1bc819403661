"""train/configs/ppo_leader_gate_rate.yaml: the learned gate on the rate message trains a few
hundred steps (tiny budget) and its model predicts as the followers do."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents.trained import TrainedPolicy  # noqa: E402
from baselines.env_factory import make_eval_task  # noqa: E402
from train import train_sb3  # noqa: E402
from train.config import resolve_config  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "train/configs/ppo_leader_gate_rate.yaml"


def test_rate_gate_config_trains_and_its_model_predicts_with_the_rate(tmp_path):
    raw = yaml.safe_load(CONFIG.read_text())
    cfg = resolve_config(raw)
    assert cfg["env"]["options"]["message_mode"] == "arc_length_rate"
    assert cfg["env"]["options"]["channel"] == "nanomodem"
    assert cfg["max_wall_time_s"] <= 300.0
    raw["env"]["options"]["episode_length_s"] = 6.0
    raw["algo"]["hyperparameters"].update(n_steps=64, batch_size=64, n_epochs=1)
    raw.update(tensorboard=False, checkpoint_every_steps=0)
    raw["eval"].update(episodes=1, every_steps=0, test_episodes=1,
                       options={"episode_length_s": 4.0})  # fmt: skip
    path = tmp_path / "rate.yaml"
    path.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    rc = train_sb3.main(["--config", str(path), "--out", str(out), "--total-timesteps", "256",
                         "--num-envs", "2", "--no-progress-bar"])  # fmt: skip
    assert rc == 0 and (out / "model.zip").is_file()
    task = make_eval_task("leader_gate", 1, {**raw["env"]["options"], "episode_length_s": 4.0})
    policy = TrainedPolicy.load(out, task)
    assert policy.kind == "leader_gate"
    assert policy.core._source is not None  # the sent rate enters the gate's prediction
    obs, _ = task.reset(seeds=[5])
    policy.reset()
    for _ in range(20):
        obs, *_ = task.step(policy.act(obs))
    assert np.isfinite(policy.core._state["last_extra"]).all()
    assert policy.core._state["last_extra"].max() > 0.0  # the leader's rate, sent at t = 0
