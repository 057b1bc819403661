"""train.train_mappo (MAPPO with TorchRL on the batched formation) and agents.mappo_policy."""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pytest
import yaml

from auv_envs import formation_v0
from train import train_mappo as tm

TINY_OPTIONS = {"episode_length_s": 2.0, "pipeline": "straight"}


def tiny_config(**changes):
    raw = {
        "trainer": "mappo",
        "env": {"options": dict(TINY_OPTIONS)},
        "algo": {
            "name": "MAPPO",
            "hyperparameters": {"epochs": 1, "minibatch_size": 16},
            "model": {"actor_cells": [16], "critic_cells": [16], "init_scale": 0.5},
        },
        "num_envs": 2,
        "rollout_steps": 16,
        "total_steps": 32,  # one iteration
        "seed": 3,
        "eval": {"episodes": 2, "every_iterations": 1},
    }
    raw.update(changes)
    return raw


# ---------------------------------------------------------------------- without torchrl
def test_shipped_config_resolves():
    cfg = tm.load_config(tm.CONFIG_DIR / "mappo_formation.yaml")
    assert cfg["trainer"] == "mappo" and cfg["algo"]["name"] == "MAPPO"
    assert cfg["env"]["options"]["follower_transmit"] is False
    assert cfg["env"]["leader_reward"] == "fleet"


def test_one_sample_minibatches_train_without_advantage_normalisation():
    raw = tiny_config()
    raw["algo"] = {**raw.get("algo", {}), "hyperparameters": {
        **(raw.get("algo", {}).get("hyperparameters") or {}),
        "minibatch_size": 1, "normalize_advantage": False}}  # fmt: skip
    assert tm.resolve_config(raw)["algo"]["hyperparameters"]["minibatch_size"] == 1


def test_followers_masked_unless_the_config_says():
    assert tm.resolve_config(tiny_config())["env"]["options"]["follower_transmit"] is False
    raw = tiny_config(env={"options": {**TINY_OPTIONS, "follower_transmit": True}})
    assert tm.resolve_config(raw)["env"]["options"]["follower_transmit"] is True


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"num_env": 4}, ["unknown keys ['num_env']", "num_envs"]),
        ({"env": {"leader_reward": "team"}}, ["env.leader_reward", "fleet"]),
        ({"env": {"leader_variant": "x"}}, ["env.leader_variant", "paper"]),
        ({"env": {"reward_scale": 0}}, ["env.reward_scale", "> 0"]),
        ({"env": {"options": {"pipeline": "nope"}}}, ["env.options", "pipeline"]),
        ({"env": {"options": {"transmit_gate": False}}}, ["transmit_gate", "leader's"]),
        ({"algo": {"name": "PPO"}}, ["algo.name", "MAPPO"]),
        ({"algo": {"hyperparameters": {"lrr": 1}}}, ["lrr", "accepted"]),
        ({"algo": {"hyperparameters": {"gamma": 1.5}}}, ["gamma", "(0, 1]"]),
        ({"algo": {"hyperparameters": {"epochs": 0}}}, ["epochs", ">= 1"]),
        ({"algo": {"model": {"actor_cells": []}}}, ["actor_cells", "non-empty"]),
        ({"algo": {"model": {"activation": "gelu"}}}, ["activation", "tanh"]),
        ({"algo": {"model": {"init_scale": 0}}}, ["algo.model.init_scale", "> 0"]),
        ({"eval": {"every": 3}}, ["unknown keys ['every']", "every_iterations"]),
        ({"rollout_steps": 0}, ["rollout_steps", ">= 1"]),
        ({"trainer": "rllib"}, ["trainer", "mappo"]),
        ({"algo": {"hyperparameters": {"minibatch_size": 1}}}, ["minibatch_size=1", ">= 2"]),
        ({"num_envs": 1, "rollout_steps": 1}, ["rollout_steps=1", "normalize_advantage"]),
    ],
)
def test_bad_config_names_the_key(change, words):
    raw = tiny_config()
    for k, v in change.items():
        raw[k] = {**raw[k], **v} if isinstance(raw.get(k), dict) and isinstance(v, dict) else v
    with pytest.raises(ValueError) as e:
        tm.resolve_config(raw)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_command_line_mistake_is_one_line_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(tiny_config(num_env=3)))
    out = tmp_path / "run"
    assert tm.main(["--config", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: unknown keys ['num_env']")
    assert not out.exists()
    assert tm.main(["--out", str(out), "--set", "algo.model.cells=[3]"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cells" in err[0] and "actor_cells" in err[0]
    assert not out.exists()


def test_help_needs_no_torchrl(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "torchrl", None)
    with pytest.raises(SystemExit) as e:
        tm.parse_args(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "--total-steps" in text and "--seed" in text and "--set" in text


def test_missing_torchrl_gives_the_install_command(tmp_path, capsys, monkeypatch):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(tiny_config()))
    monkeypatch.setitem(sys.modules, "torchrl", None)
    out = tmp_path / "run"
    assert tm.main(["--config", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'torchrl'" in err[0] and ".[torchrl]" in err[0]
    assert not out.exists()


def test_flags_apply_after_set():
    args = tm.parse_args(["--out", "x", "--set", "seed=5", "--seed", "7", "--total-steps", "99",
                          "--set", "algo.hyperparameters.lr=1e-4"])  # fmt: skip
    cfg = tm.load_config(tm.CONFIG_DIR / "mappo_formation.yaml", args)
    assert cfg["seed"] == 7 and cfg["total_steps"] == 99
    assert cfg["algo"]["hyperparameters"]["lr"] == pytest.approx(1e-4)


def test_not_a_mappo_run(tmp_path):
    from agents.mappo_policy import is_mappo_run, resolve_mappo_run

    (tmp_path / "config.yaml").write_text("trainer: rllib\n")
    assert not is_mappo_run(tmp_path)
    with pytest.raises(FileNotFoundError, match="no MAPPO weights"):
        resolve_mappo_run(tmp_path)
    (tmp_path / "policy.pt").write_bytes(b"")
    assert not is_mappo_run(tmp_path)  # weights, but another trainer's config


# ---------------------------------------------------------------------- with torchrl
@pytest.fixture(scope="module")
def run(tmp_path_factory):
    pytest.importorskip("torchrl")
    out = tmp_path_factory.mktemp("mappo") / "run"
    cfg = tm.resolve_config(tiny_config())
    result = tm.train(cfg, out, log=lambda s: None)
    return out, cfg, result


def test_one_iteration_writes_the_layout(run):
    import torch

    from agents.mappo_policy import FleetLayout

    out, cfg, result = run
    for name in ("config.yaml", "policy.pt", "best_policy.pt", "best.json", "progress.csv",
                 "eval_log.csv", "eval.json"):  # fmt: skip
        assert (out / name).is_file(), name
    saved = yaml.safe_load((out / "config.yaml").read_text())
    layout = saved.pop("layout")
    assert saved == cfg
    assert layout == {"n_agents": 3, "obs_dim": layout["obs_dim"], "act_dim": 3, "n_motion": 2,
                      "leader_dim": 1, "follower_dim": 2}  # fmt: skip
    rows = list(csv.DictReader((out / "progress.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [1]
    assert int(rows[0]["env_steps"]) == 32 and float(rows[0]["follower_loss_critic"]) >= 0
    ev = json.loads((out / "eval.json").read_text())
    assert set(ev["policies"]) == {"trained", "trained_best", "analytic_paper",
                                   "analytic_feedforward", "analytic_tuned"}  # fmt: skip
    assert ev["training"]["steps_per_s"] > 0 and ev["training"]["wall_time_s"] > 0
    assert ev["test_seeds"] == [50_000, 50_001] and ev["validation_seeds"] == [10_000, 10_001]
    # one PPO update changed the actors: against the same seed's initial weights
    torch.manual_seed(cfg["seed"])
    venv = formation_v0.vector_env(2, obs_dtype="float32", **cfg["env"]["options"])
    initial, _ = tm.build_losses(cfg, FleetLayout.of(venv, False))
    state = torch.load(out / "policy.pt", weights_only=True)
    for g in ("leader", "follower"):
        init = initial[g].state_dict()
        assert any(not torch.equal(v, init[k]) for k, v in state[g].items()), g


def test_rollout_bootstraps_from_the_terminal_observation():
    pytest.importorskip("torchrl")
    from agents.mappo_policy import FleetLayout
    from train.mappo_rollout import FleetCollector

    cfg = tm.resolve_config(tiny_config())
    venv = formation_v0.vector_env(2, obs_dtype="float32", **cfg["env"]["options"])
    layout = FleetLayout.of(venv, False)
    actors, _ = tm.build_losses(cfg, layout)
    col = FleetCollector(venv, actors, layout, reward_scale=0.5, leader_reward="own", seed=1)
    data = col.steps(25)  # a 2 s episode is 20 steps: the first ends at t = 19
    done = data["next", "follower", "done"][0, :, 0, 0]
    assert done.nonzero().flatten().tolist() == [19]
    nxt = data["next", "follower", "observation"][0, 19]
    assert not np.allclose(nxt.numpy(), data["follower", "observation"][0, 20].numpy())
    assert np.allclose(nxt.numpy(), data["follower", "observation"][0, 19].numpy(), atol=1.0)
    assert data["follower", "fleet_observation"].shape[-1] == 3 * layout.obs_dim
    # rewards: the env's per-agent reward times the scale (leader: its own here)
    ref = formation_v0.vector_env(2, obs_dtype="float32", **cfg["env"]["options"])
    ref.reset(seed=1)
    from agents import AnalyticPolicy

    ana = AnalyticPolicy(ref)
    obs = ref.reset(seed=1)[0]
    acts = layout.assemble(ana.act(obs.astype(np.float64))[:, 0, :2],
                           data["leader", "action"][:, 0].numpy().astype(np.float64),
                           data["follower", "action"][:, 0].numpy().astype(np.float64))  # fmt: skip
    _, rew, *_ = ref.step(acts)
    np.testing.assert_allclose(data["next", "leader", "reward"][:, 0, 0, 0].numpy(),
                               0.5 * rew[:, 0], rtol=1e-6)  # fmt: skip
    np.testing.assert_allclose(data["next", "follower", "reward"][:, 0, :, 0].numpy(),
                               0.5 * rew[:, 1:], rtol=1e-6)  # fmt: skip


def test_loader_reproduces_a_deterministic_episode(run):
    from agents import AnalyticPolicy
    from agents.mappo_policy import MAPPOPolicy, is_mappo_run
    from baselines.env_factory import make_eval_task

    out, cfg, _ = run
    assert is_mappo_run(out) and is_mappo_run(out / "policy.pt")
    options = cfg["env"]["options"]

    def episode():
        env = formation_v0.parallel_env(**options)
        policy = MAPPOPolicy.load(out, env, which="last")
        analytic = AnalyticPolicy(env, variant="paper")
        obs, _ = env.reset(seed=4)
        policy.reset(seed=4)
        acts_seen = []
        while env.agents:
            acts = policy.act(obs)
            ref = analytic.act(obs)
            np.testing.assert_array_equal(acts["leader_0"][:2], ref["leader_0"][:2])
            for f in ("follower_1", "follower_2"):
                assert acts[f][2] == -1.0  # the followers' gates: not learned, masked
            acts_seen.append(np.stack([acts[a] for a in env.possible_agents]))
            obs, *_ = env.step(acts)
        return np.stack(acts_seen)

    first, second = episode(), episode()
    assert first.shape == (20, 3, 3)
    np.testing.assert_array_equal(first, second)
    # the batched task (the benchmark's path) gives the dict form's actions
    task = make_eval_task("formation", 1, options)
    bpol = MAPPOPolicy.load(out / "policy.pt", task)
    bobs, _ = task.reset(seeds=np.array([4]))
    bpol.reset(seed=4)
    np.testing.assert_allclose(bpol.act(bobs)[0], first[0], rtol=0, atol=1e-6)
    # and the saved evaluation is reproduced on its test seeds
    ev = json.loads((out / "eval.json").read_text())
    task = make_eval_task("formation", 2, options)
    again = tm._metrics(task, MAPPOPolicy.load(out, task, which="last"), ev["test_seeds"])
    assert again["mean_abs_delta_s_m"] == ev["policies"]["trained"]["mean_abs_delta_s_m"]
    assert again["mean_return"] == pytest.approx(ev["policies"]["trained"]["mean_return"])


def test_wrong_fleet_is_refused(run):
    from agents.mappo_policy import MAPPOPolicy

    out, cfg, _ = run
    env = formation_v0.parallel_env(n_followers=3, **cfg["env"]["options"])
    with pytest.raises(ValueError, match="space mismatch"):
        MAPPOPolicy.load(out, env)


def test_benchmark_detects_the_run(run):
    from baselines.benchmark import policy_specs

    out, _, _ = run
    specs = policy_specs({"variants": [], "runs": [str(out)], "baselines": False,
                          "tuned": False, "device": "cpu"})  # fmt: skip
    (spec,) = specs
    assert spec.name == out.name and spec.env == "formation" and spec.trained
    assert spec.options["follower_transmit"] is False
    from baselines.env_factory import make_task

    task = make_task("formation", 2, {**TINY_OPTIONS, **spec.options})
    policy = spec.make(task)
    obs, _ = task.reset(seeds=np.array([0, 1]))
    assert policy.act(obs).shape == (2, 3, 3)


def test_init_scale_sets_the_initial_action_noise(run):
    import torch

    from agents.mappo_policy import FleetLayout, MAPPOPolicy, build_actor

    out, cfg, _ = run
    layout = FleetLayout(**yaml.safe_load((out / "config.yaml").read_text())["layout"])
    actor = build_actor("follower", layout, [8], init_scale=0.25)
    for p in actor.parameters():
        torch.nn.init.zeros_(p)
    from tensordict import TensorDict

    td = TensorDict({"follower": TensorDict({"observation": torch.zeros(1, 2, layout.obs_dim)},
                                            batch_size=[1, 2])}, batch_size=[1])  # fmt: skip
    actor(td)
    assert torch.allclose(td["follower", "scale"], torch.tensor(0.25))
    # the loader builds the actors with the run's init_scale: its weights fit and it acts alike
    env = formation_v0.parallel_env(**cfg["env"]["options"])
    policy = MAPPOPolicy.load(out, env)
    td = TensorDict({"follower": TensorDict({"observation": torch.zeros(1, 2, layout.obs_dim)},
                                            batch_size=[1, 2])}, batch_size=[1])  # fmt: skip
    state = torch.load(out / "best_policy.pt", weights_only=True)["follower"]
    fresh = build_actor("follower", layout, [16], init_scale=cfg["algo"]["model"]["init_scale"])
    fresh.load_state_dict(state)
    a, b = (
        fresh(td.clone())["follower", "scale"],
        policy.actors["follower"](td)["follower", "scale"],
    )
    assert torch.equal(a, b)


# ---------------------------------------------------------------------- residual followers
TUNED_RESIDUAL = {
    "scale": 0.2,
    "variant": "feedforward",
    "k_v": 2.483464698967558,
    "path_gains": {"k2": 2.0208361691871937, "theta_a": 0.753530571362504,
                   "k_delta": 0.7017291622933489, "k3": 0.8480543876633871},
}  # fmt: skip


def residual_config(**changes):
    env = {"options": dict(TINY_OPTIONS), "follower_mode": "residual",
           "residual": dict(TUNED_RESIDUAL)}  # fmt: skip
    return tiny_config(env=env, **changes)


def test_shipped_residual_config_resolves():
    cfg = tm.load_config(tm.CONFIG_DIR / "mappo_formation_residual.yaml")
    assert cfg["env"]["follower_mode"] == "residual"
    assert cfg["env"]["residual"]["path_gains"]["k2"] == pytest.approx(2.0208361691871937)
    assert cfg["max_wall_time_s"] == 600.0
    assert tm.resolve_config(tiny_config())["env"]["follower_mode"] == "direct"


@pytest.mark.parametrize(
    ("env", "words"),
    [
        ({"follower_mode": "mixed"}, ["env.follower_mode", "residual"]),
        ({"residual": {"scale": 0.2}}, ["env.residual", "follower_mode: residual"]),
        ({"follower_mode": "residual", "residual": {"scale": 3}}, ["env.residual.scale", "(0, 2"]),
        ({"follower_mode": "residual", "residual": {"gain": 1}}, ["env.residual", "'gain'"]),
        ({"model": {"leader_gate_init": 1.0}}, ["algo.model.leader_gate_init", "(-1, 1)"]),
    ],
)
def test_bad_residual_config_names_the_key(env, words):
    model = env.pop("model", {})
    raw = tiny_config(env={"options": dict(TINY_OPTIONS), **env})
    raw["algo"]["model"].update(model)
    with pytest.raises(ValueError) as e:
        tm.resolve_config(raw)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_max_wall_time_stops_after_the_iteration(tmp_path):
    pytest.importorskip("torchrl")
    with pytest.raises(ValueError, match="max_wall_time_s"):
        tm.resolve_config(tiny_config(max_wall_time_s=0))
    cfg = tm.resolve_config(tiny_config(total_steps=32 * 500, max_wall_time_s=1.0,
                                        eval={"episodes": 0}))  # fmt: skip
    result = tm.train(cfg, tmp_path / "run", log=lambda s: None)
    assert result["planned_iterations"] == 500 and result["iterations"] < 500
    walls = [float(r["wall_time_s"]) for r in csv.DictReader((tmp_path / "run" /
                                                              "progress.csv").open())]  # fmt: skip
    assert len(walls) == result["iterations"]
    assert walls[-1] >= 1.0 and all(w < 1.0 for w in walls[:-1])  # the first past 1 s is last
    assert result["training"]["stopped_by_wall_time"] is True
    assert "stopped by max_wall_time_s after" in tm.summary(result)


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory):
    pytest.importorskip("torchrl")
    out = tmp_path_factory.mktemp("mappo_res") / "run"
    cfg = tm.resolve_config(residual_config())
    result = tm.train(cfg, out, log=lambda s: None)
    return out, cfg, result


def _fresh_residual_fleet(task):
    import torch

    from agents.mappo_policy import FleetLayout, MAPPOPolicy

    raw = residual_config()
    raw["algo"]["model"]["leader_gate_init"] = 0.5
    cfg = tm.resolve_config(raw)
    torch.manual_seed(0)
    actors, _ = tm.build_losses(cfg, FleetLayout.of(task, False))
    return MAPPOPolicy(actors, task, cfg)


def test_zero_initialised_residual_fleet_flies_the_tuned_law():
    pytest.importorskip("torchrl")
    from agents import AnalyticPolicy
    from baselines.env_factory import make_eval_task
    from baselines.tune import make_tuned_policy

    task = make_eval_task("formation", 2, TINY_OPTIONS)
    policy = _fresh_residual_fleet(task)
    tuned, paper = make_tuned_policy("analytic", task), AnalyticPolicy(task, variant="paper")
    obs, _ = task.reset(seeds=np.array([4, 5]))
    policy.reset(seed=4)
    differs = False
    for _ in range(20):
        acts = policy.act(obs)
        # the followers' motion: the tuned law's on the fleet's own observations, same floats
        np.testing.assert_array_equal(acts[:, 1:, :2], tuned.act(obs)[:, 1:, :2])
        np.testing.assert_array_equal(acts[:, 0, :2], paper.act(obs)[:, 0, :2])  # the leader
        assert (acts[:, 1:, 2] == -1.0).all()  # the followers' gates: masked
        np.testing.assert_allclose(acts[:, 0, 2], 0.5, atol=1e-6)  # the leader's: transmit
        differs |= not np.array_equal(acts[:, 1:, :2], paper.act(obs)[:, 1:, :2])
        obs, *_ = task.step(acts)
    assert differs  # the tuned gains are not the paper's: the comparison can fail


def test_residual_rollout_flies_the_composed_action():
    pytest.importorskip("torchrl")
    from agents import AnalyticPolicy
    from agents.mappo_policy import FleetLayout, follower_residual
    from agents.residual import compose
    from baselines.tune import make_tuned_policy
    from train.mappo_rollout import FleetCollector

    cfg = tm.resolve_config(residual_config())
    venv = formation_v0.vector_env(2, obs_dtype="float32", **cfg["env"]["options"])
    layout = FleetLayout.of(venv, False)
    actors, _ = tm.build_losses(cfg, layout)
    col = FleetCollector(venv, actors, layout, reward_scale=1.0, leader_reward="own", seed=1,
                         residual=follower_residual(venv, cfg))  # fmt: skip
    data = col.steps(1)
    learned = data["follower", "action"][:, 0].numpy().astype(np.float64)
    assert np.abs(learned).max() > 1e-3  # sampled corrections: the composition is exercised
    ref = formation_v0.vector_env(2, obs_dtype="float32", **cfg["env"]["options"])
    obs = ref.reset(seed=1)[0].astype(np.float64)
    tuned = make_tuned_policy("analytic", ref).act(obs)[:, 1:, :2]
    lead = AnalyticPolicy(ref).act(obs)[:, 0, :2]
    leader = data["leader", "action"][:, 0].numpy().astype(np.float64)
    acts = layout.assemble(lead, leader, compose(tuned, learned, 0.2))
    _, rew, *_ = ref.step(acts)
    np.testing.assert_allclose(data["next", "follower", "reward"][:, 0, :, 0].numpy(),
                               rew[:, 1:], rtol=1e-6)  # fmt: skip


def test_residual_run_trains_and_loads_by_dir(residual_run):
    import torch

    from agents.mappo_policy import MAPPOPolicy
    from baselines.benchmark import policy_specs
    from baselines.env_factory import make_eval_task

    out, cfg, _ = residual_run
    saved = yaml.safe_load((out / "config.yaml").read_text())
    saved.pop("layout")
    assert saved == cfg and saved["env"]["follower_mode"] == "residual"
    state = torch.load(out / "policy.pt", weights_only=True)["follower"]
    last = [v for k, v in state.items() if k.endswith("weight")][-1]
    assert last.abs().max() > 0  # one PPO update moved the zero-initialised output layer
    ev = json.loads((out / "eval.json").read_text())
    assert {"trained", "trained_best", "analytic_tuned"} <= set(ev["policies"])
    task = make_eval_task("formation", 2, cfg["env"]["options"])
    policy = MAPPOPolicy.load(out, task, which="last")
    assert policy.residual is not None and policy.residual.spec.scale == 0.2
    again = tm._metrics(task, policy, ev["test_seeds"])
    assert again["mean_abs_delta_s_m"] == ev["policies"]["trained"]["mean_abs_delta_s_m"]
    assert again["mean_return"] == pytest.approx(ev["policies"]["trained"]["mean_return"])
    # the benchmark's path (--runs DIR) flies the same fleet
    (spec,) = policy_specs({"variants": [], "runs": [str(out)], "baselines": False,
                            "tuned": False, "device": "cpu"})  # fmt: skip
    bench = spec.make(task)
    obs, _ = task.reset(seeds=np.array([7, 8]))
    bench.reset(seed=7)
    policy.reset(seed=7)
    np.testing.assert_array_equal(bench.act(obs), policy.act(obs))


def test_shipped_residual_config_trains_from_the_command_line(tmp_path, capsys):
    pytest.importorskip("torchrl")
    out = tmp_path / "run"
    sets = ["num_envs=2", "rollout_steps=16", "total_steps=32", "env.options.episode_length_s=2.0",
            "algo.hyperparameters.minibatch_size=16", "algo.hyperparameters.epochs=1",
            "eval.episodes=1"]  # fmt: skip
    argv = ["--config", str(tm.CONFIG_DIR / "mappo_formation_residual.yaml"), "--out", str(out),
            "--no-progress-bar", *[a for s in sets for a in ("--set", s)]]  # fmt: skip
    assert tm.main(argv) == 0
    ev = json.loads((out / "eval.json").read_text())
    assert ev["iterations"] == 1 and "analytic_tuned" in ev["policies"]
    assert "analytic_tuned" in capsys.readouterr().out


# ---------------------------------------------------------------------- shipping (train.ship)
def _formation_benchmark(tmp_path, position_noise_m: float = 0.0):
    """A three-scenario benchmark: a short formation one (the given start noise), one with
    another fleet size (not flown by a 3-vehicle fleet) and a single-AUV one (not flown)."""
    cfg = {
        "episodes": 2,
        "seed": 20000,
        "scenarios": [
            {"name": "short_formation", "env": "formation", "split": "heldout",
             "options": {**TINY_OPTIONS, "position_noise_m": position_noise_m}},
            {"name": "short_4_followers", "env": "formation", "split": "heldout",
             "episodes": 1, "options": {**TINY_OPTIONS, "n_followers": 4}},
            {"name": "short_pipe", "env": "pipeline", "split": "train", "episodes": 1,
             "options": {"episode_length_s": 2.0}},
        ],
    }  # fmt: skip
    path = tmp_path / f"bench_{position_noise_m:g}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_a_mappo_run_ships_loads_by_name_and_reproduces_its_evaluation(
    residual_run, tmp_path, monkeypatch
):
    import agents.shipped as shipped_mod
    from agents import TrainedPolicy
    from agents.mappo_policy import MAPPOPolicy
    from baselines.benchmark import policy_specs
    from baselines.env_factory import make_eval_task
    from train import ship as ship_mod

    out, cfg, _ = residual_run
    dest = tmp_path / "pretrained"
    dest.mkdir()
    lines: list[str] = []
    folder = ship_mod.ship(out, "tiny_mappo", episodes=2, dest=dest,
                           benchmark=_formation_benchmark(tmp_path), log=lines.append)  # fmt: skip
    for f in ("policy.pt", "config.yaml", "eval.json", "best.json", "seed", "evaluation.json"):
        assert (folder / f).is_file(), f
    assert not (folder / "model.zip").exists()
    assert (folder / "policy.pt").read_bytes() == (out / "best_policy.pt").read_bytes()
    entry = yaml.safe_load((dest / "registry.yaml").read_text())["tiny_mappo"]
    assert entry["algo"] == "MAPPO" and entry["kind"] == "formation" and entry["model"] == "best"
    assert entry["timesteps"] == json.loads((out / "best.json").read_text())["env_steps"]
    assert "mean_abs_delta_s_m" in entry["test"]
    # the scenario of another fleet size is named as not flown (the single-AUV one is no fleet's)
    assert len(lines) == 1 and "short_4_followers (heldout)" in lines[0] and "n_agents" in lines[0]
    saved = json.loads((folder / "evaluation.json").read_text())
    assert "torchrl" in saved["versions"] and saved["seeds"] == [50_000, 50_001]
    # the shipped evaluation is the trainer's own of its best actors on the same test seeds
    ev = json.loads((out / "eval.json").read_text())
    assert ev["test_seeds"] == saved["seeds"]
    for key in ("mean_abs_delta_s_m", "fleet_bits_per_s", "mean_return"):
        assert saved["metrics"][key] == pytest.approx(ev["policies"]["trained_best"][key]), key
    again = ship_mod.evaluate_shipped(folder)
    for key, value in saved["metrics"].items():
        if isinstance(value, float) and np.isfinite(value):
            assert again[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    # by name: MAPPOPolicy, TrainedPolicy (dispatching) and the benchmark's --runs
    monkeypatch.setattr(shipped_mod, "PRETRAINED_DIR", dest)
    assert shipped_mod.pretrained_names() == ["tiny_mappo"]
    task = make_eval_task("formation", 2, cfg["env"]["options"])
    obs, _ = task.reset(seeds=np.array([7, 8]))
    ref = MAPPOPolicy.load(out, task)
    ref.reset(seed=7)
    want = ref.act(obs)
    (spec,) = policy_specs({"variants": [], "runs": ["tiny_mappo"], "baselines": False,
                            "tuned": False, "device": "cpu"})  # fmt: skip
    assert spec.name == "tiny_mappo" and spec.env == "formation" and spec.trained
    for policy in (MAPPOPolicy.load("tiny_mappo", task), TrainedPolicy.load("tiny_mappo", task),
                   spec.make(task)):  # fmt: skip
        assert isinstance(policy, MAPPOPolicy)
        policy.reset(seed=7)
        np.testing.assert_array_equal(policy.act(obs), want)
    # --which last ships the final actors; an existing name needs --overwrite
    with pytest.raises(ValueError, match="exists"):
        ship_mod.ship(out, "tiny_mappo", episodes=1, dest=dest, benchmark=None)
    ship_mod.ship(out, "tiny_mappo", which="last", episodes=1, dest=dest, benchmark=None,
                  overwrite=True)  # fmt: skip
    assert (folder / "policy.pt").read_bytes() == (out / "policy.pt").read_bytes()
    assert yaml.safe_load((dest / "registry.yaml").read_text())["tiny_mappo"]["model"] == "last"


def test_an_unsafe_mappo_run_is_not_shipped(residual_run, tmp_path):
    """A fleet that loses vehicles on its validation and test episodes (its config's start noise
    far beyond the lost distance), or on a benchmark episode, is refused; nothing is written."""
    import shutil

    from train import ship as ship_mod

    out, _, _ = residual_run
    dest = tmp_path / "pretrained"
    dest.mkdir()
    unsafe = tmp_path / "unsafe"
    shutil.copytree(out, unsafe)
    cfg = yaml.safe_load((unsafe / "config.yaml").read_text())
    cfg["eval"]["options"]["position_noise_m"] = 5000.0
    (unsafe / "config.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(ship_mod.UnsafeModelError, match="refusing to ship") as err:
        ship_mod.ship(unsafe, "unsafe_mappo", episodes=1, dest=dest, benchmark=None)
    assert err.value.episodes[0] == "validation episode seed 10000: lost vehicle"
    assert "test episode seed 50001: lost vehicle" in err.value.episodes
    with pytest.raises(ship_mod.UnsafeModelError, match="short_formation") as err:
        ship_mod.ship(out, "unsafe_mappo", episodes=1, dest=dest,
                      benchmark=_formation_benchmark(tmp_path, 5000.0))  # fmt: skip
    assert err.value.episodes == [f"benchmark short_formation (heldout) episode seed {20000 + i}: "
                                  "lost vehicle" for i in range(2)]  # fmt: skip
    assert not (dest / "unsafe_mappo").exists() and not (dest / "registry.yaml").exists()


def test_a_mappo_model_without_torchrl_names_the_extra(tmp_path, monkeypatch):
    from agents import TrainedPolicy
    from agents.mappo_policy import MAPPOPolicy

    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"trainer": "mappo"}))
    (tmp_path / "policy.pt").write_bytes(b"")
    monkeypatch.setitem(sys.modules, "torchrl", None)
    for load in (MAPPOPolicy.load, TrainedPolicy.load):
        with pytest.raises(ImportError, match=r"MAPPO model.*'torchrl'.*\.\[torchrl\]"):
            load(tmp_path, None)


def test_actor_weights_load_across_tensordict_versions():
    """tensordict 0.11 writes each parameter tree's batch size and device into an actor's state
    dict, 0.15 does not: the loader takes either (a fleet shipped from one loads in the other)."""
    pytest.importorskip("torchrl")
    import torch

    from agents.mappo_policy import FleetLayout, build_actor, portable_state

    layout = FleetLayout(3, 34, 3, 2, 1, 2)
    torch.manual_seed(0)
    trained = build_actor("follower", layout, [8])
    meta = ("__batch_size", "__device")
    tensors = {k: v for k, v in trained.state_dict().items() if k.rsplit(".", 1)[-1] not in meta}
    trees = {k.rsplit(".", 2)[0] for k in tensors}  # "module.0.module.0.params"
    written_by_011 = {**tensors, **{f"{t}.__batch_size": torch.Size([]) for t in trees},
                      **{f"{t}.__device": None for t in trees}}  # fmt: skip
    for saved in (tensors, written_by_011):
        fresh = build_actor("follower", layout, [8])
        fresh.load_state_dict(portable_state(fresh, saved))
        loaded = fresh.state_dict()
        for k, a in tensors.items():
            assert torch.equal(a, loaded[k]), k
