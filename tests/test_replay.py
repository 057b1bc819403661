"""``baselines.record_episode --policy NAME_OR_RUN`` and ``baselines.enjoy``: the benchmark's
policies (hand-designed, shipped, a run folder) flown on the env they fly in the benchmark."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from baselines import enjoy, record_episode, replay
from baselines.cli import run_main

HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None
HAVE_PIL = importlib.util.find_spec("PIL") is not None
needs_sb3 = pytest.mark.skipif(not HAVE_SB3, reason="stable_baselines3 not installed")


def test_the_benchmark_names_resolve():
    names = replay.baseline_names()
    for name in ("analytic_paper", "analytic_feedforward", "ilos", "lapierre", "analytic_event"):
        assert name in names
        assert replay.resolve_policy(name).name == name
    with pytest.raises(ValueError, match="not a policy name.*ilos.*shipped models: .*ppo"):
        replay.resolve_policy("robot")


@pytest.mark.parametrize(
    "name, kind",
    [
        ("analytic_feedforward", "formation"),
        ("ilos", "pipeline"),
        ("lapierre", "formation"),
        ("analytic_event", "formation"),
    ],  # fmt: skip
)
def test_hand_designed_policies_fly(name, kind, capsys):
    argv = ["--policy", name, "--render", "none", "--seconds", "2"]
    if name in ("ilos",):
        argv += ["--env", kind]
    assert run_main(enjoy.main, argv) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{name}: 1 episode(s) of 2 s") and "episode 0 (seed 0): 20 steps" in out
    assert ("mean |Delta s|" in out) == (kind == "formation")


def test_lapierre_flies_the_underactuated_vehicle():
    spec = replay.resolve_policy("lapierre")
    env = replay.make_env("pipeline", spec, None, 2.0)
    assert env.unwrapped.options.sim.actuation == "underactuated"
    assert env.unwrapped.options.sim.vehicle_model == "dynamic"


@needs_sb3
def test_shipped_model_flies_its_env_with_its_observation_options():
    from agents import TrainedPolicy
    from agents.trained import observation_options_of

    spec = replay.resolve_policy("ppo_pipeline")
    assert spec.trained and spec.env == "pipeline"
    assert replay.env_kind_of(spec, None) == "pipeline"
    with pytest.raises(ValueError, match="flies the pipeline env"):
        replay.env_kind_of(spec, "formation")
    env = replay.make_env("pipeline", spec, None, 5.0)
    stats = replay.fly_episode(env, spec.make(env), seed=3)
    # the same episode flown by hand, as docs/training.md does
    import gymnasium as gym

    ref = gym.make("auv_envs/PipelineFollowing-v0", episode_length_s=5.0,
                   **observation_options_of("ppo_pipeline"))  # fmt: skip
    policy = TrainedPolicy.load("ppo_pipeline", ref)
    obs, _ = ref.reset(seed=3)
    policy.reset(seed=3)
    total, y = 0.0, []
    while True:
        obs, r, term, trunc, info = ref.step(policy.act(obs))
        total += r
        y.append(abs(info["cross_track_error"]))
        if term or trunc:
            break
    assert stats["steps"] == len(y) == 50
    assert stats["return"] == pytest.approx(total, rel=1e-12)
    assert stats["mean_abs_y_e_m"] == pytest.approx(np.mean(y), rel=1e-12)


@needs_sb3
def test_a_run_folder_is_a_policy(capsys):
    from agents.trained import PRETRAINED_DIR

    folder = PRETRAINED_DIR / "ppo_formation_residual"  # a run folder's layout
    argv = ["--policy", str(folder), "--render", "rgb_array", "--seconds", "1", "--episodes", "2"]
    assert run_main(enjoy.main, argv) == 0
    out = capsys.readouterr().out
    assert "episode 1 (seed 1): 10 steps" in out and "11 frames" in out
    assert "mean |Delta s|" in out


@pytest.mark.skipif(not (HAVE_SB3 and HAVE_PIL), reason="needs stable_baselines3 and Pillow")
def test_record_a_shipped_model(tmp_path):
    from PIL import Image

    out = tmp_path / "sub" / "ppo.gif"
    argv = ["--policy", "ppo_pipeline", "--seconds", "3", "--every", "10", "--out", str(out)]
    assert run_main(record_episode.main, argv) == 0
    with Image.open(out) as im:
        assert im.n_frames == 4  # the reset, steps 10, 20, 30 (the last ends the episode)


@pytest.mark.skipif(not HAVE_PIL, reason="needs Pillow")
def test_record_default_is_the_analytic_formation(tmp_path):
    from PIL import Image

    out = tmp_path / "a.gif"
    assert run_main(record_episode.main, ["--seconds", "2", "--every", "5", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 5 and im.size == (640, 480)  # the reset, steps 5, 10, 15, 20


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--policy", "robot"], ["--policy 'robot'", "analytic_feedforward", "shipped models"]),
        (["--episodes", "0"], ["--episodes", ">= 1"]),
        (["--seconds", "0"], ["--seconds", "> 0"]),
        (["--render", "window"], ["--render", "human"]),
    ],
)
def test_enjoy_user_errors(argv, words, capsys):
    assert run_main(enjoy.main, argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err


def test_an_empty_policy_name_is_refused():
    """``--policy ''`` is neither the default nor the current folder as a run."""
    from baselines import replay

    with pytest.raises(ValueError, match="--policy must name a policy"):
        replay.resolve_policy("")
