"""train.pretrain: behaviour cloning (and DAgger) from the analytic law onto SB3's PPO policy,
the ``pretrain:`` config section, and a training run that starts from the cloned law."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from train.config import resolve_config  # noqa: E402
from train.pretrain import PretrainSpec, discounted_returns, pretrain  # noqa: E402

OPTIONS = {"episode_length_s": 40.0, "fine_error_scale_m": 0.5}


def _model(seed: int = 3, num_envs: int = 6):
    import torch
    from stable_baselines3 import PPO

    from baselines.env_factory import make_train_env

    torch.set_num_threads(1)
    venv = make_train_env("pipeline", num_envs, OPTIONS, seed=seed, normalize_reward=True)
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": [64, 64]}, seed=seed, device="cpu")
    return model, venv


def test_cloning_brings_the_policy_close_to_the_expert_on_held_out_episodes():
    """3000 expert transitions, the episodes of 2 of 6 sub-envs held out: the cloned policy's
    mean action is within a tenth of the expert actions' variance (what predicting their mean
    leaves) and of the untrained policy's error, on observations it never saw; its log-std is
    the configured one."""
    model, venv = _model()
    spec = PretrainSpec(steps=3000, epochs=30, batch_size=256, holdout_envs=2, log_std=-1.5)
    r = pretrain(model, venv, spec, seed=3)
    assert r["expert_transitions"] == 3000 and r["heldout_transitions"] == 1000
    assert r["heldout_mse_after"] < 0.1 * r["heldout_mse_constant"]
    assert r["heldout_mse_after"] < 0.1 * r["heldout_mse_before"]
    assert np.allclose(model.policy.log_std.detach().numpy(), -1.5)
    assert r["rounds"][0]["train_mse"][-1] < r["rounds"][0]["train_mse"][0]


def test_dagger_adds_the_learners_states_labelled_by_the_expert():
    model, venv = _model(seed=4)
    spec = PretrainSpec(steps=1200, epochs=10, batch_size=256, holdout_envs=2, dagger_rounds=2,
                        dagger_steps=600, value=False)  # fmt: skip
    r = pretrain(model, venv, spec, seed=4)
    assert [x["transitions"] for x in r["rounds"]] == [800, 1400, 2000]
    for x in r["rounds"]:
        assert x["heldout_mse"] < 0.5 * r["heldout_mse_constant"]


def test_discounted_returns_restart_after_a_done():
    r = np.ones((4, 2), dtype=np.float32)
    d = np.zeros((4, 2), dtype=bool)
    d[1, 0] = True
    g = discounted_returns(r, d, 0.5)
    np.testing.assert_allclose(g[:, 0], [1.5, 1.0, 1.5, 1.0])
    np.testing.assert_allclose(g[:, 1], [1.875, 1.75, 1.5, 1.0])


BASE = {
    "env": {"kind": "pipeline", "options": {}},
    "algo": {"name": "PPO"},
    "num_envs": 4,
}


@pytest.mark.parametrize(
    "change, words",
    [
        ({"pretrain": {"stepz": 10}}, ["stepz", "pretrain"]),
        ({"pretrain": {"gains": "best"}}, ["pretrain.gains", "tuned"]),
        ({"pretrain": {"steps": 0}}, ["pretrain.steps"]),
        ({"pretrain": {"log_std": 3.0}}, ["pretrain.log_std"]),
        ({"pretrain": {"value": "yes"}}, ["pretrain.value"]),
        ({"pretrain": {"holdout_envs": 4}}, ["holdout_envs", "num_envs"]),
        ({"pretrain": [1]}, ["pretrain", "mapping"]),
        ({"pretrain": {}, "algo": {"name": "SAC"}}, ["PPO"]),
        ({"pretrain": {}, "normalize_observation": True}, ["normalize_observation"]),
        ({"pretrain": {}, "env": {"kind": "formation_shared", "options": {}}}, ["env.kind"]),
        ({"max_wall_time_s": 0}, ["max_wall_time_s"]),
    ],
)
def test_bad_pretrain_settings_are_named(change, words):
    with pytest.raises(ValueError) as err:
        resolve_config({**BASE, **change})
    for w in words:
        assert w in str(err.value)


def test_pretrain_defaults_are_filled():
    cfg = resolve_config({**BASE, "pretrain": {"steps": 5000}})
    assert cfg["pretrain"] == {**PretrainSpec().as_dict(), "steps": 5000}
    assert (
        "pretrain" not in resolve_config(BASE) and resolve_config(BASE)["max_wall_time_s"] is None
    )


def test_a_run_with_pretrain_trains_and_reports_the_warm_start(tmp_path):
    """A few hundred PPO steps after cloning; pretrain.json and eval.json say what cloning did;
    max_wall_time_s stops a long budget early."""
    import yaml

    from train import train_sb3

    cfg = {
        **BASE,
        "env": {"kind": "pipeline", "options": {"episode_length_s": 5.0}},
        "algo": {
            "name": "PPO",
            "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
        },  # fmt: skip
        "pretrain": {"steps": 400, "epochs": 2, "holdout_envs": 1},
        "tensorboard": False,
        "checkpoint_every_steps": 0,
        "eval": {"episodes": 1, "test_episodes": 1},
    }
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    argv = ["--config", str(path), "--out", str(tmp_path / "run"), "--total-timesteps", "256",
            "--no-progress-bar"]  # fmt: skip
    assert train_sb3.main(argv) == 0
    warm = json.loads((tmp_path / "run" / "pretrain.json").read_text())
    assert warm["expert_transitions"] == 400
    best = json.loads((tmp_path / "run" / "best.json").read_text())
    # the cloned policy was the first best model: PPO's replaced it only if better on validation
    if best["timesteps"] == 0:
        assert best["validation"] == warm["validation"]
    else:
        assert best["value"] <= warm["validation"]["mean_abs_y_e_m"]
    result = json.loads((tmp_path / "run" / "eval.json").read_text())
    assert result["training"]["pretrain"]["heldout_mse_after"] == warm["heldout_mse_after"]
    assert result["timesteps"] == 256 and not result["training"]["stopped_by_wall_time"]
    argv = ["--config", str(path), "--out", str(tmp_path / "long"), "--total-timesteps",
            "100000000", "--set", "max_wall_time_s=1", "--no-progress-bar"]  # fmt: skip
    assert train_sb3.main(argv) == 0
    result = json.loads((tmp_path / "long" / "eval.json").read_text())
    assert result["training"]["stopped_by_wall_time"] and result["timesteps"] < 100000000
