"""Residual policies (agents.residual, env kinds pipeline_residual / formation_residual) and
loading shipped models by name (agents.TrainedPolicy.load("NAME", env))."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import auv_envs  # noqa: F401
from auv_envs import formation_v0
from auv_envs.core import state as st

pytest.importorskip("stable_baselines3")

from agents import AnalyticCore, AnalyticPolicy  # noqa: E402
from agents import shipped as shipped_mod  # noqa: E402
from agents import trained as trained_mod  # noqa: E402
from agents.residual import ResidualSpec, compose  # noqa: E402
from agents.trained import TrainedPolicy, observation_options_of, pretrained_names  # noqa: E402
from baselines.env_factory import make_eval_task, make_train_env  # noqa: E402
from train import train_sb3  # noqa: E402
from train.config import CONFIG_DIR, load_config, resolve_config  # noqa: E402

CURRENT = {"speed_mps": 0.3, "direction_rad": 1.2}
TINY = [
    "--total-timesteps", "256", "--num-envs", "2", "--no-progress-bar",
    "--set", "algo.hyperparameters.n_steps=32", "--set", "algo.hyperparameters.batch_size=32",
    "--set", "algo.hyperparameters.n_epochs=1", "--set", "algo.policy_kwargs.net_arch=[8]",
    "--set", "env.options.episode_length_s=4.0", "--set", "tensorboard=false",
    "--set", "checkpoint_every_steps=256", "--set", "eval.episodes=1",
    "--set", "eval.options={episode_length_s: 3.0}",
]  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The two shipped residual configs, trained for 256 steps each."""
    tmp = tmp_path_factory.mktemp("residual_runs")
    out = {}
    for kind, name in (("pipeline_residual", "ppo_pipeline_residual.yaml"),
                       ("formation_residual", "ppo_formation_residual.yaml")):  # fmt: skip
        run = tmp / kind
        argv = ["--config", str(CONFIG_DIR / name), "--out", str(run), *TINY]
        assert train_sb3.main(argv) == 0
        out[kind] = run
    return out


# ------------------------------------------------------------------ the composition
def test_compose_bounds_the_correction():
    a = np.array([0.9, -0.5, 0.0])
    np.testing.assert_array_equal(compose(a, np.zeros(3), 0.2), a)
    out = compose(a, np.array([1.0, -3.0, 0.5]), 0.2)  # learned clipped to [-1, 1] first
    np.testing.assert_allclose(out, [1.0, -0.7, 0.1])
    assert np.abs(compose(a, np.full(3, 5.0), 0.2) - a).max() <= 0.2 + 1e-12


@pytest.mark.parametrize(
    "raw, words",
    [
        ({"scale": 0.0}, ["residual.scale", "(0, 2.0]"]),
        ({"scale": 3}, ["residual.scale"]),
        ({"variant": "fast"}, ["residual.variant", "feedforward"]),
        ({"path_variant": "x"}, ["residual.path_variant", "current_aware"]),
        ({"scal": 0.1}, ["unknown key", "scal", "scale"]),
        ({"path_gains": {"k1": 1.0}}, ["residual.path_gains", "k1", "virtual_target_gain"]),
        ({"path_gains": {"k2": -1.0}}, ["k2"]),
        ({"path_gains": [1.0]}, ["residual.path_gains", "mapping"]),
        ({"k_v": 0}, ["residual.k_v"]),
    ],
)
def test_bad_residual_spec_is_named(raw, words):
    with pytest.raises(ValueError) as e:
        ResidualSpec.from_mapping(raw)
    for w in words:
        assert w in str(e.value)


def _opts(kind: str, path_variant: str) -> dict:
    opts = {"episode_length_s": 2.0, "current": CURRENT}
    opts["residual"] = {"scale": 0.2, "variant": "feedforward", "path_variant": path_variant}
    # starts near the lanes: the current estimates integrate (frozen while the command saturates)
    opts.update(position_noise_m=0.5, heading_noise_rad=0.05)
    if kind == "formation_residual":
        opts["pipeline"] = "paper"
    return opts


@pytest.mark.parametrize("kind", ["pipeline_residual", "formation_residual"])
def test_zero_correction_vec_env_is_the_analytic_law_across_auto_resets(kind):
    """A zero correction flies exactly the analytic law, also after SB3's auto-resets (the
    current_aware estimates of the finished episodes are cleared with the dones)."""
    opts = _opts(kind, "current_aware")
    res = make_train_env(kind, 3, opts, seed=5)
    base_opts = {k: v for k, v in opts.items() if k != "residual"}
    ref = make_train_env("pipeline" if kind == "pipeline_residual" else "formation_shared", 3,
                         base_opts, seed=5)  # fmt: skip
    inner = ref.venv if hasattr(ref, "venv") else ref
    agents = getattr(inner, "learned_agents", np.array([0]))
    task = inner.vector_env.task if hasattr(inner, "vector_env") else inner.task
    core = AnalyticCore(task.options, task.layout, task.action_map, "feedforward",
                        path_variant="current_aware")  # fmt: skip
    g = len(agents)
    obs_r, obs_a = res.reset(), ref.reset()
    n_resets, used = 0, 0.0
    for _ in range(int(task.max_steps) * 2 + 3):
        a_ref = core.act(obs_a.reshape(-1, g, obs_a.shape[-1]), agents).reshape(res.num_envs, -1)
        obs_r, rew_r, done_r, _ = res.step(np.zeros((res.num_envs, res.action_space.shape[0])))
        np.testing.assert_array_equal(res.last_actions, a_ref)
        obs_a, rew_a, done_a, _ = ref.step(a_ref)
        np.testing.assert_array_equal(obs_r, obs_a)
        np.testing.assert_array_equal(rew_r, rew_a)
        if done_a.any():
            used = max(used, np.abs(core.current_estimate).max())  # what a reset clears
            core.reset(envs=done_a.reshape(-1, g).any(axis=1))
            n_resets += 1
    assert n_resets >= 2  # the episodes ended and restarted within the loop
    assert used > 1e-3  # the estimates were in use when the episodes ended


def _zero_model(venv):
    """A PPO model whose deterministic action is exactly 0 (its action head zeroed)."""
    import torch
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [4]})
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    return model


@pytest.mark.parametrize(
    "kind, path_variant",
    [("pipeline_residual", "current_aware"), ("formation_residual", "paper")],
)
def test_zero_correction_trained_policy_equals_analytic(kind, path_variant):
    opts = _opts(kind, path_variant)
    cfg = resolve_config({"env": {"kind": kind, "options": opts, "leader_variant": "feedforward"}
                          if kind == "formation_residual" else {"kind": kind, "options": opts},
                          "algo": {"name": "PPO"}})  # fmt: skip
    model = _zero_model(make_train_env(kind, 1, opts, seed=0))
    task_r, task_a = make_eval_task(kind, 2, opts), make_eval_task(kind, 2, opts)
    pol = TrainedPolicy(model, task_r, cfg)
    ref = AnalyticPolicy(task_a, variant="feedforward", path_variant=path_variant)
    seeds = [3, 4]
    obs_r, _ = task_r.reset(seeds=seeds)
    obs_a, _ = task_a.reset(seeds=seeds)
    pol.reset(seed=3)
    ref.reset(seed=3)
    for _ in range(10):
        a_r, a_a = pol.act(obs_r), ref.act(obs_a)
        np.testing.assert_array_equal(a_r, a_a)
        obs_r, *_ = task_r.step(a_r)
        obs_a, *_ = task_a.step(a_a)
    # a non-zero correction changes the actions, by at most the scale
    with __import__("torch").no_grad():
        model.policy.action_net.bias.fill_(1.0)
    diff = np.abs(pol.act(obs_r) - ref.act(obs_a))
    assert 0 < diff.max() <= 0.2 + 1e-9


# ------------------------------------------------------------------ tiny training, load, evaluate
def _episode_single(policy, env, seed: int) -> int:
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    steps, done = 0, False
    while not done:
        a = policy.act(obs)
        assert env.action_space.contains(a.astype(np.float32))
        obs, _, term, trunc, _ = env.step(a)
        done, steps = term or trunc, steps + 1
    return steps


def test_pipeline_residual_trains_loads_and_flies_analytic_plus_correction(runs):
    run = runs["pipeline_residual"]
    result = json.loads((run / "eval.json").read_text())
    assert result["kind"] == "pipeline_residual" and result["timesteps"] >= 256
    assert np.isfinite(result["policies"]["trained"]["mean_abs_y_e_m"])
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["env"]["options"]["residual"]["path_variant"] == "current_aware"
    plain = gym.make("auv_envs/PipelineFollowing-v0", episode_length_s=3.0)
    with pytest.raises(ValueError, match="fine_error_scale_m"):  # the config's features
        TrainedPolicy.load(run, plain)
    obs_opts = observation_options_of(run)
    assert obs_opts == {"fine_error_scale_m": 0.5}
    env = gym.make("auv_envs/PipelineFollowing-v0", episode_length_s=3.0, **obs_opts)
    policy = TrainedPolicy.load(run, env)
    assert policy.residual is not None and policy.residual.spec.scale == 0.2
    assert _episode_single(policy, env, seed=1) == 30  # 3 s at dt 0.1 s
    # the action is the current-aware analytic law plus scale x the model's (deterministic)
    obs, _ = env.reset(seed=2)
    policy.reset(seed=2)
    ref = AnalyticPolicy(env, variant="feedforward", path_variant="current_aware")
    for _ in range(4):
        a = policy.act(obs)
        expected = compose(ref.act(obs), policy.predict(obs), 0.2)
        np.testing.assert_array_equal(a, expected)
        obs, *_ = env.step(a)


def test_formation_residual_trains_loads_and_flies(runs):
    run = runs["formation_residual"]
    result = json.loads((run / "eval.json").read_text())
    assert result["kind"] == "formation_residual"
    assert result["policies"]["trained"]["mean_abs_delta_s_m"] is not None
    env = formation_v0.parallel_env(episode_length_s=3.0, pipeline="paper",
                                    **observation_options_of(run))  # fmt: skip
    policy = TrainedPolicy.load(run, env)
    assert policy.residual is not None
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    ref = AnalyticPolicy(env, variant="feedforward")  # residual.variant; leader: paper law
    steps = 0
    while env.agents:
        acts = policy.act(obs)
        if steps < 3:
            analytic = ref.act(obs)
            for n in ("follower_1", "follower_2"):
                learned = policy.predict(np.asarray(obs[n])[None])[0]
                np.testing.assert_allclose(acts[n], compose(analytic[n], learned, 0.2))
            np.testing.assert_array_equal(acts["leader_0"], analytic["leader_0"])
        obs, *_ = env.step(acts)
        steps += 1
    assert steps == 30


# ------------------------------------------------------------------ load by name
def test_unknown_name_lists_the_shipped_models():
    with pytest.raises(FileNotFoundError) as e:
        TrainedPolicy.load("no_such_model_xyz", gym.make("auv_envs/PipelineFollowing-v0"))
    msg = str(e.value)
    assert "no_such_model_xyz" in msg and "train.train_sb3" in msg
    names = pretrained_names()
    assert ("no model is shipped yet" in msg) if not names else all(n in msg for n in names)


def test_registry_entries_have_folders():
    registry = yaml.safe_load((trained_mod.PRETRAINED_DIR / "registry.yaml").read_text()) or {}
    assert set(registry) - set(trained_mod.withdrawn_models()) <= set(pretrained_names())
    for name in pretrained_names():
        folder = trained_mod.PRETRAINED_DIR / name
        assert trained_mod.shipped_model_file(folder).stat().st_size <= 5 * 2**20
        for f in ("config.yaml", "eval.json", "seed"):
            assert (folder / f).is_file(), f"{name}/{f}"


def test_load_by_name_and_by_path(runs, tmp_path, monkeypatch):
    shipped = tmp_path / "pretrained"
    shutil.copytree(runs["pipeline_residual"], shipped / "tiny_residual")
    monkeypatch.setattr(shipped_mod, "PRETRAINED_DIR", shipped)
    env = gym.make("auv_envs/PipelineFollowing-v0", episode_length_s=3.0,
                   **observation_options_of("tiny_residual"))  # fmt: skip
    by_name = TrainedPolicy.load("tiny_residual", env)
    by_path = TrainedPolicy.load(str(runs["pipeline_residual"] / "model.zip"), env)
    obs, _ = env.reset(seed=4)
    np.testing.assert_array_equal(by_name.act(obs), by_path.act(obs))
    with pytest.raises(FileNotFoundError, match="shipped models: tiny_residual"):
        TrainedPolicy.load("other", env)
    assert pretrained_names() == ["tiny_residual"]


def test_residual_configs_resolve():
    for name, kind in (("ppo_pipeline_residual.yaml", "pipeline_residual"),
                       ("ppo_formation_residual.yaml", "formation_residual")):  # fmt: skip
        cfg = load_config(CONFIG_DIR / name)
        assert cfg["env"]["kind"] == kind
        assert ResidualSpec.from_mapping(cfg["env"]["options"]["residual"]).scale == 0.2


def test_robust_follower_config_rides_on_the_shipped_tuned_gains():
    """ppo_formation_residual_robust.yaml corrects the tuned analytic law: its residual gains
    are baselines/configs/tuned/analytic.yaml's, and its training env draws a different current
    and start arc length in every episode (the randomisation is on)."""
    from baselines.config_files import load_yaml
    from baselines.tune import TUNED_DIR

    cfg = load_config(CONFIG_DIR / "ppo_formation_residual_robust.yaml")
    assert cfg["env"]["kind"] == "formation_residual" and cfg["max_wall_time_s"] <= 300
    spec = ResidualSpec.from_mapping(cfg["env"]["options"]["residual"])
    gains = dict(load_yaml(TUNED_DIR / "analytic.yaml")["gains"])
    assert spec.k_v == gains.pop("k_v")
    assert dict(spec.path_gains) == gains
    task = make_eval_task("formation_residual", 4, cfg["env"]["options"])
    task.reset(seeds=[1, 2, 3, 4])
    leader_s = task.sim.state[:, 0, st.S]  # the leader's start arc length (m), per episode
    current = np.asarray(task.sim.current.velocity())[:, :2]  # (E, 2) m/s
    assert len(set(np.round(leader_s, 6))) == 4 and leader_s.max() > 50.0
    assert len({tuple(np.round(c, 6)) for c in current}) == 4
    assert np.all(np.hypot(current[:, 0], current[:, 1]) <= 0.4)


@pytest.mark.parametrize("vehicle_model", ["kinematic", "dynamic"])
def test_zero_correction_on_the_tuned_law_is_the_tuned_baseline(vehicle_model):
    """``residual.path_gains`` (and ``k_v``) set to the shipped tuned gains: a zero correction
    flies exactly the tuned analytic baseline of baselines.tune (k1 and v_max as it sets them),
    on both vehicle models (the dynamic one through its inner loop, forces and moment)."""
    from baselines.config_files import load_yaml
    from baselines.tune import TUNED_DIR, _with_k1, load_tuned

    gains = dict(load_yaml(TUNED_DIR / "analytic.yaml")["gains"])
    k_v = gains.pop("k_v")
    kind = "pipeline_residual"
    opts = {**_opts(kind, "current_aware"), "vehicle_model": vehicle_model}
    opts["residual"] = {**opts["residual"], "path_gains": gains, "k_v": k_v}
    cfg = resolve_config({"env": {"kind": kind, "options": opts}, "algo": {"name": "PPO"}})
    model = _zero_model(make_train_env(kind, 1, opts, seed=0))
    task_r, task_a = make_eval_task(kind, 2, opts), make_eval_task(kind, 2, opts)
    pol = TrainedPolicy(model, task_r, cfg)
    kw = load_tuned("analytic")
    kw["path_gains"] = _with_k1(kw["path_gains"], task_a)
    ref = AnalyticPolicy(task_a, variant="feedforward", path_variant="current_aware", **kw)
    paper = AnalyticPolicy(make_eval_task(kind, 2, opts), variant="feedforward",
                           path_variant="current_aware")  # fmt: skip
    obs_r, _ = task_r.reset(seeds=[3, 4])
    obs_a, _ = task_a.reset(seeds=[3, 4])
    differs = False
    for _ in range(10):
        a_r, a_a = pol.act(obs_r), ref.act(obs_a)
        np.testing.assert_array_equal(a_r, a_a)
        differs |= not np.array_equal(a_a, paper.act(obs_a))
        obs_r, *_ = task_r.step(a_r)
        obs_a, *_ = task_a.step(a_a)
    assert differs  # the tuned gains are not the paper's
