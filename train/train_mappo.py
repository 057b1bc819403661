"""MAPPO with TorchRL on the batched formation env: the leader's gate and the followers trained
together.

``python -m train.train_mappo --config train/configs/mappo_formation.yaml --out DIR
[--seed S] [--total-steps K] [--set KEY=VALUE ...] [--overwrite] [--no-progress-bar]``

Multi-agent PPO (MAPPO: decentralised actors, centralised critics) built from TorchRL's parts:
``MultiAgentMLP`` actors and critics, ``ProbabilisticActor`` with a ``TanhNormal``,
``ClipPPOLoss`` and its ``GAE`` value estimator, on the native batched formation env
(``formation_v0.vector_env(num_envs)``: one simulator for every scenario) through the thin
adapter :class:`train.mappo_rollout.FleetCollector`. Two groups (:mod:`agents.mappo_policy`):

* ``leader``: the leader's transmit gate (and message with ``message_mode: learned``) from its
  own observation; its motion flies the analytic law (``env.leader_variant``);
* ``follower``: one actor shared by the followers (their motion; their transmit gates are
  masked, ``follower_transmit: false`` unless the config says otherwise). With
  ``env.follower_mode: residual`` its output is a bounded correction to the analytic law's
  action from the same observation (:mod:`agents.residual`, settings ``env.residual`` as an SB3
  residual kind's ``env.options.residual``: ``scale``, ``variant``, ``path_variant``,
  ``path_gains``, ``k_v``), and its output layer starts at zero: the first deterministic
  actions are the analytic law's (``algo.model.init_scale`` is the correction's initial noise).
  ``algo.model.leader_gate_init: G`` (in ``(-1, 1)``; null: the default initialisation) zeroes
  the leader actor's output layer too, its gate's location at ``atanh(G)``: with ``G > 0`` the
  leader starts by transmitting at every step, as the analytic law.

Each group has a centralised critic (``MultiAgentMLP`` over the concatenated observations of
the fleet, one head per agent). Rewards: the env's per-agent rewards times ``env.reward_scale``;
the leader's, with ``env.leader_reward: fleet`` (default), the mean over the fleet (its own
reward holds no formation term: alone it would teach the gate only to save bits), ``own``: its
own.

Config (``train/configs/mappo_formation.yaml``)::

    trainer: mappo
    env: {leader_variant: paper | feedforward, leader_reward: fleet | own,
          reward_scale: 0.01, follower_mode: direct | residual,
          residual: {scale: 0.2, variant: feedforward, path_variant: paper,
                     path_gains: {...}, k_v: ...},   # follower_mode residual only
          options: {...formation_v0 options...}}
    algo: {name: MAPPO,
           hyperparameters: {lr, gamma, lmbda, clip_epsilon, entropy_coeff, critic_coeff,
                             epochs, minibatch_size, max_grad_norm, normalize_advantage},
           model: {actor_cells: [64, 64], critic_cells: [128, 128], activation: tanh,
                   init_scale: 1.0, leader_gate_init: null}}
    num_envs: 16          # scenarios stepped together
    rollout_steps: 128    # steps of every scenario per iteration
    total_steps: 1000000  # scenario steps (each moves the whole fleet)
    seed: 0
    torch_threads: 1
    max_wall_time_s: null # stop after the iteration that passes this wall time (s)
    eval: {episodes: 8, every_iterations: 10, seed: 10000, test_seed: 50000,
           test_episodes: null, options: {}}

Any key can be overridden with ``--set dotted.key=VALUE`` (VALUE as YAML); ``--seed`` and
``--total-steps`` are applied after them. Writes into ``--out`` (nothing before the config is
checked and torchrl imports):

* ``config.yaml``: the resolved config, with the fleet ``layout`` it was trained on;
* ``policy.pt``: the last actors' weights; ``best_policy.pt`` and ``best.json``: the actors of
  the best evaluation on the validation seeds (``eval.seed + i``, lowest followers' mean
  |Delta s|);
* ``progress.csv``: per iteration the steps, wall time, steps/s, the episodes' returns and each
  group's losses; ``eval_log.csv``: the validation evaluations;
* ``eval.json``: the last (``trained``) and best (``trained_best``) fleets and the analytic law
  (both speed laws, and ``analytic_tuned``: the feed-forward law with the gains of
  ``baselines/configs/tuned/analytic.yaml``) on the same held-out test episodes
  (``eval.test_seed + i``), the wall time, steps/s, versions and command.

``agents.mappo_policy.MAPPOPolicy.load(DIR, env)`` flies the trained fleet;
``python -m baselines.benchmark --runs DIR`` benchmarks it.
"""

from __future__ import annotations

import argparse
import copy
import csv
import importlib.util
import json
import math
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.mappo_policy import require_torchrl
from auv_envs.core.validation import check_choice, check_range
from baselines import config_files
from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.config_files import check_keys, check_min_int, load_yaml, save_yaml
from train.config import CONFIG_DIR, as_mapping, check_env_options, json_safe, package_versions

__all__ = ["apply_overrides", "load_config", "main", "parse_args", "resolve_config", "train"]

TOP_KEYS = {"trainer", "env", "algo", "num_envs", "rollout_steps", "total_steps", "seed"}
TOP_KEYS |= {"torch_threads", "eval", "layout", "max_wall_time_s"}
ENV_KEYS = {"leader_variant", "leader_reward", "reward_scale", "options", "follower_mode"}
ENV_KEYS |= {"residual"}
ALGO_KEYS = {"name", "hyperparameters", "model"}
MODEL_KEYS = {"actor_cells", "critic_cells", "activation", "init_scale", "leader_gate_init"}
EVAL_KEYS = {"episodes", "every_iterations", "seed", "test_seed", "test_episodes", "options"}
VARIANTS = ("paper", "feedforward")
FLOAT_HP = {"lr": (0.0, None), "gamma": (0.0, 1.0), "lmbda": (0.0, 1.0)}
FLOAT_HP |= {"clip_epsilon": (0.0, None), "max_grad_norm": (0.0, None)}
NONNEG_HP = {"entropy_coeff", "critic_coeff"}
INT_HP = {"epochs", "minibatch_size"}
HP_DEFAULTS: dict[str, Any] = {
    "lr": 3e-4,
    "gamma": 0.99,
    "lmbda": 0.95,
    "clip_epsilon": 0.2,
    "entropy_coeff": 0.0,
    "critic_coeff": 1.0,
    "epochs": 10,
    "minibatch_size": 1024,
    "max_grad_norm": 1.0,
    "normalize_advantage": True,
}
MODEL_DEFAULTS: dict[str, Any] = {
    "actor_cells": [64, 64],
    "critic_cells": [128, 128],
    "activation": "tanh",
    "init_scale": 1.0,
    "leader_gate_init": None,
}
ENV_DEFAULTS: dict[str, Any] = {
    "leader_variant": "paper",
    "leader_reward": "fleet",
    "reward_scale": 0.01,
    "follower_mode": "direct",
}
DEFAULTS: dict[str, Any] = {
    "num_envs": 16,
    "rollout_steps": 128,
    "total_steps": 1_000_000,
    "seed": 0,
    "torch_threads": 1,
}
EVAL_DEFAULTS: dict[str, Any] = {
    "episodes": 8,
    "every_iterations": 10,
    "seed": 10_000,
    "test_seed": 50_000,
    "test_episodes": None,
    "options": {},
}
SELECT = "mean_abs_delta_s_m"
SECTION_KEYS = {"env": ENV_KEYS, "algo": ALGO_KEYS, "eval": EVAL_KEYS}
OPEN_SECTIONS = {"env.options", "env.residual", "algo.hyperparameters", "algo.model"}
OPEN_SECTIONS |= {"eval.options"}


# ---------------------------------------------------------------------- config
def _number(name: str, value: Any) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _check_hp(raw: Any) -> dict[str, Any]:
    hp = {**HP_DEFAULTS, **as_mapping("algo.hyperparameters", raw)}
    check_keys("algo.hyperparameters", hp, set(HP_DEFAULTS))
    for key, (lo, hi) in FLOAT_HP.items():
        where = f"algo.hyperparameters.{key}"
        v = _number(where, hp[key])
        if not v > lo or (hi is not None and v > hi):
            rng = f"in ({lo:g}, {hi:g}]" if hi is not None else f"> {lo:g}"
            raise ValueError(f"{where} must be {rng}, got {hp[key]!r}")
        hp[key] = v
    for key in NONNEG_HP:
        where = f"algo.hyperparameters.{key}"
        if _number(where, hp[key]) < 0:
            raise ValueError(f"{where} must be a finite number >= 0, got {hp[key]!r}")
        hp[key] = float(hp[key])
    for key in INT_HP:
        check_min_int(f"algo.hyperparameters.{key}", hp[key], 1)
    if not isinstance(hp["normalize_advantage"], bool):
        raise ValueError(
            f"algo.hyperparameters.normalize_advantage must be true or false, "
            f"got {hp['normalize_advantage']!r}"
        )
    return hp


def _check_model(raw: Any) -> dict[str, Any]:
    model = {**MODEL_DEFAULTS, **as_mapping("algo.model", raw)}
    check_keys("algo.model", model, MODEL_KEYS)
    for key in ("actor_cells", "critic_cells"):
        cells = model[key]
        ok = (
            isinstance(cells, list)
            and cells
            and all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in cells)
        )
        if not ok:
            raise ValueError(
                f"algo.model.{key} must be a non-empty list of integers >= 1, got {cells!r}"
            )
    scale = _number("algo.model.init_scale", model["init_scale"])
    if scale <= 0:
        raise ValueError(f"algo.model.init_scale must be a finite number > 0, got {scale!r}")
    model["init_scale"] = scale
    gate = model["leader_gate_init"]
    if gate is not None:
        gate = _number("algo.model.leader_gate_init", gate)
        if not -1.0 < gate < 1.0:
            raise ValueError(f"algo.model.leader_gate_init must be in (-1, 1), got {gate!r}")
        model["leader_gate_init"] = gate
    from agents.mappo_policy import ACTIVATIONS

    check_choice("algo.model.activation", model["activation"], tuple(ACTIVATIONS))
    return model


def _check_env(raw: Any) -> dict[str, Any]:
    from train.mappo_rollout import LEADER_REWARDS

    env = {**ENV_DEFAULTS, **as_mapping("env", raw)}
    check_keys("env", env, ENV_KEYS)
    check_choice("env.leader_variant", env["leader_variant"], VARIANTS)
    check_choice("env.leader_reward", env["leader_reward"], LEADER_REWARDS)
    scale = _number("env.reward_scale", env["reward_scale"])
    if scale <= 0:
        raise ValueError(f"env.reward_scale must be a finite number > 0, got {scale!r}")
    env["reward_scale"] = scale
    _check_follower_mode(env)
    options = {"follower_transmit": False, **as_mapping("env.options", env.get("options"))}
    opts = check_env_options("formation_shared", options)
    if not opts.transmit_gate:
        raise ValueError(
            "env.options.transmit_gate must be true: MAPPO learns the leader's transmit gate"
        )
    from auv_envs import formation_v0

    try:  # a bad pipeline name or degenerate waypoints are found only when the env is built
        formation_v0.parallel_env(**options).close()
    except (TypeError, ValueError) as e:
        raise ValueError(f"env.options: {e}") from None
    env["options"] = options
    return env


def _check_follower_mode(env: dict[str, Any]) -> None:
    """``env.follower_mode`` and, for ``residual``, ``env.residual`` resolved in place (the
    :class:`agents.residual.ResidualSpec` as a mapping, its defaults filled in)."""
    from agents.mappo_policy import FOLLOWER_MODES
    from agents.residual import ResidualSpec

    mode = env["follower_mode"]
    check_choice("env.follower_mode", mode, FOLLOWER_MODES)
    if mode == "direct":
        if "residual" in env:
            raise ValueError(
                "env.residual applies to env.follower_mode: residual only, not 'direct'"
            )
        return
    try:
        spec = ResidualSpec.from_mapping(env.get("residual"))
    except (TypeError, ValueError) as e:
        msg = str(e).replace("env.options.residual", "env.residual")
        raise ValueError(f"env.{msg}" if msg.startswith("residual.") else msg) from None
    env["residual"] = spec.as_dict()


def resolve_config(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The validated config with every default filled in (a new dict). Needs no torch:
    unknown keys and bad values raise ``ValueError`` naming the key and what is accepted."""
    cfg = copy.deepcopy(dict(raw))
    check_keys("top level", cfg, TOP_KEYS)
    if cfg.get("trainer", "mappo") != "mappo":
        raise ValueError(f"trainer must be 'mappo' for this program, got {cfg['trainer']!r}")
    algo = as_mapping("algo", cfg.get("algo"))
    check_keys("algo", algo, ALGO_KEYS)
    if str(algo.get("name", "MAPPO")).upper() != "MAPPO":
        raise ValueError(f"algo.name must be 'MAPPO', got {algo.get('name')!r}")
    out: dict[str, Any] = {"trainer": "mappo", "env": _check_env(cfg.get("env"))}
    out["algo"] = {
        "name": "MAPPO",
        "hyperparameters": _check_hp(algo.get("hyperparameters")),
        "model": _check_model(algo.get("model")),
    }
    for key, default in DEFAULTS.items():
        out[key] = check_min_int(key, cfg.get(key, default), 0 if key == "seed" else 1)
    hp = out["algo"]["hyperparameters"]
    samples = out["num_envs"] * out["rollout_steps"]
    if hp["normalize_advantage"] and min(hp["minibatch_size"], samples) < 2:
        raise ValueError(
            "algo.hyperparameters.minibatch_size and num_envs x rollout_steps must both be >= 2 "
            "with algo.hyperparameters.normalize_advantage: true (advantages normalised over one "
            f"sample are 0 / 0), got minibatch_size={hp['minibatch_size']}, num_envs x "
            f"rollout_steps={samples}"
        )
    wall = cfg.get("max_wall_time_s")
    out["max_wall_time_s"] = None if wall is None else check_range(
        "max_wall_time_s", wall, 1.0, 1e7, unit="s")  # fmt: skip
    ev = {**EVAL_DEFAULTS, **as_mapping("eval", cfg.get("eval"))}
    check_keys("eval", ev, EVAL_KEYS)
    ev["episodes"] = check_min_int("eval.episodes", ev["episodes"], 0)
    ev["every_iterations"] = check_min_int("eval.every_iterations", ev["every_iterations"], 0)
    for key in ("seed", "test_seed"):
        ev[key] = check_min_int(f"eval.{key}", ev[key], 0)
    if ev["test_episodes"] is not None:
        ev["test_episodes"] = check_min_int("eval.test_episodes", ev["test_episodes"], 0)
    ev["options"] = as_mapping("eval.options", ev["options"])
    check_env_options(
        "formation_shared", {**out["env"]["options"], **ev["options"]}, "eval.options"
    )
    out["eval"] = ev
    return out


def apply_overrides(raw: Mapping[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``raw`` with the ``--set dotted.key=VALUE`` overrides applied in order."""
    return config_files.apply_overrides(raw, overrides, TOP_KEYS, SECTION_KEYS, OPEN_SECTIONS)


def load_config(path: str | Path, args: argparse.Namespace | None = None) -> dict[str, Any]:
    """Read ``path``, apply ``--set`` then ``--seed``/``--total-steps``, resolve."""
    raw = load_yaml(path)
    raw.pop("layout", None)  # a run's config.yaml: the layout is measured again
    if args is not None:
        raw = apply_overrides(raw, list(args.overrides or []))
        if args.seed is not None:
            raw["seed"] = args.seed
        if args.total_steps is not None:
            raw["total_steps"] = args.total_steps
    return resolve_config(raw)


# ---------------------------------------------------------------------- model
def _critic(group: str, layout, cells: list[int], activation: str):
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MultiAgentMLP

    from agents.mappo_policy import _activation

    net = MultiAgentMLP(
        n_agent_inputs=layout.n_agents * layout.obs_dim,
        n_agent_outputs=1,
        n_agents=layout.group_size(group),
        centralized=False,  # its input is the whole fleet's observation already
        share_params=False,  # one head per agent: the followers' rewards differ
        num_cells=list(cells),
        activation_class=_activation(activation),
    )
    return TensorDictModule(
        net, in_keys=[(group, "fleet_observation")], out_keys=[(group, "state_value")]
    )


def build_losses(cfg: dict[str, Any], layout) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(actors, losses)`` per group: the actors of :func:`agents.mappo_policy.build_actor`
    (a residual follower's output layer zeroed) and a ``ClipPPOLoss`` with its centralised
    critic and GAE estimator."""
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    from agents.mappo_policy import GROUPS, build_actor, zero_output_layer

    hp, model = cfg["algo"]["hyperparameters"], cfg["algo"]["model"]
    actors, losses = {}, {}
    for g in GROUPS:
        actors[g] = build_actor(
            g, layout, model["actor_cells"], model["activation"], model["init_scale"]
        )
        if g == "follower" and cfg["env"].get("follower_mode", "direct") == "residual":
            zero_output_layer(actors[g])  # the correction starts at 0: the analytic law
        if g == "leader" and model.get("leader_gate_init") is not None:
            start = np.zeros(layout.leader_dim)  # the gate first, then a message's values
            start[0] = model["leader_gate_init"]
            zero_output_layer(actors[g], start)
        loss = ClipPPOLoss(
            actor_network=actors[g],
            critic_network=_critic(g, layout, model["critic_cells"], model["activation"]),
            clip_epsilon=hp["clip_epsilon"],
            entropy_bonus=hp["entropy_coeff"] > 0,
            entropy_coeff=hp["entropy_coeff"],
            critic_coeff=hp["critic_coeff"],
            normalize_advantage=hp["normalize_advantage"],
            normalize_advantage_exclude_dims=(-2,),  # per agent: the agent axis is kept apart
            loss_critic_type="smooth_l1",
        )
        loss.set_keys(
            reward=(g, "reward"),
            action=(g, "action"),
            sample_log_prob=(g, "action_log_prob"),
            value=(g, "state_value"),
            advantage=(g, "advantage"),
            value_target=(g, "value_target"),
            done=(g, "done"),
            terminated=(g, "terminated"),
        )
        loss.make_value_estimator(ValueEstimators.GAE, gamma=hp["gamma"], lmbda=hp["lmbda"])
        losses[g] = loss
    return actors, losses


def save_actors(actors: dict[str, Any], path: Path) -> None:
    import torch

    torch.save({g: a.state_dict() for g, a in actors.items()}, path)


# ---------------------------------------------------------------------- evaluation
def _metrics(task, policy, seeds) -> dict[str, Any]:
    from baselines.evaluation import episode_metrics, run_episodes

    return episode_metrics(run_episodes(task, policy, seeds), np.arange(1, task.n_agents))


def _eval_task(cfg: dict[str, Any], episodes: int):
    from baselines.env_factory import make_eval_task

    options = {**cfg["env"]["options"], **cfg["eval"]["options"]}
    return make_eval_task("formation", episodes, options)


def validate(cfg: dict[str, Any], actors: dict[str, Any], task) -> dict[str, Any]:
    """The live actors' metrics on the validation episodes (``eval.seed + i``)."""
    from agents.mappo_policy import MAPPOPolicy

    for a in actors.values():
        a.eval()
    seeds = cfg["eval"]["seed"] + np.arange(task.num_envs)
    out = _metrics(task, MAPPOPolicy(actors, task, cfg), seeds)
    for a in actors.values():
        a.train()
    return out


def test_metrics(cfg: dict[str, Any], out: Path) -> dict[str, Any]:
    """The last and best fleets and the analytic law (both speed laws, the tuned gains) on the
    held-out test episodes (``eval.test_seed + i``), each on its own batched task."""
    from agents import AnalyticPolicy
    from agents.mappo_policy import MAPPOPolicy
    from baselines.tune import make_tuned_policy

    ev = cfg["eval"]
    n = ev["test_episodes"] if ev["test_episodes"] is not None else ev["episodes"]
    seeds = ev["test_seed"] + np.arange(n)
    makers = {
        "trained": lambda t: MAPPOPolicy.load(out, t, config=cfg, which="last"),
        "trained_best": lambda t: MAPPOPolicy.load(out, t, config=cfg, which="best"),
    }
    for v in VARIANTS:
        makers[f"analytic_{v}"] = lambda t, v=v: AnalyticPolicy(t, variant=v)
    makers["analytic_tuned"] = lambda t: make_tuned_policy("analytic", t)
    return {name: _metrics(t := _eval_task(cfg, n), make(t), seeds) for name, make in
            makers.items()}  # fmt: skip


# ---------------------------------------------------------------------- training
PROGRESS_FIELDS = ["iteration", "env_steps", "wall_time_s", "steps_per_s", "episodes",
                   "episode_return_mean", "episode_len_mean"]  # fmt: skip
LOSS_KEYS = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "explained_variance")


def _progress_fields() -> list[str]:
    from agents.mappo_policy import GROUPS

    return PROGRESS_FIELDS + [f"{g}_{k}" for g in GROUPS for k in LOSS_KEYS]


def _update(cfg, data, actors, losses, optim, params, gen) -> dict[str, float]:
    """PPO epochs over one rollout (GAE per group first); the mean loss terms per group."""
    import torch

    from agents.mappo_policy import GROUPS

    hp = cfg["algo"]["hyperparameters"]
    with torch.no_grad():
        for g in GROUPS:
            loss = losses[g]
            loss.value_estimator(
                data,
                params=loss.critic_network_params,
                target_params=loss.target_critic_network_params,
            )
    flat = data.reshape(-1)
    n = flat.shape[0]
    mb = min(hp["minibatch_size"], n)
    sums: dict[str, float] = {}
    count = 0
    for _ in range(hp["epochs"]):
        perm = torch.randperm(n, generator=gen)
        for start in range(0, n - mb + 1, mb):
            batch = flat[perm[start : start + mb]]
            total = 0.0
            for g in GROUPS:
                vals = losses[g](batch)
                total = total + vals["loss_objective"] + vals["loss_critic"]
                if "loss_entropy" in vals.keys():
                    total = total + vals["loss_entropy"]
                for k in LOSS_KEYS:
                    if k in vals.keys():
                        key = f"{g}_{k}"
                        sums[key] = sums.get(key, 0.0) + float(vals[k].detach().mean())
            optim.zero_grad()
            total.backward()
            torch.nn.utils.clip_grad_norm_(params, hp["max_grad_norm"])
            optim.step()
            count += 1
    return {k: v / max(count, 1) for k, v in sums.items()}


def _progress_bar(total: int, enabled: bool):
    if enabled and importlib.util.find_spec("tqdm") is not None:
        from tqdm import tqdm

        return tqdm(total=total, unit="step", desc="MAPPO", dynamic_ncols=True)
    return None


def train(cfg: dict[str, Any], out: Path, log=print, progress_bar: bool = False) -> dict:
    """Train per the resolved config ``cfg`` into ``out`` (module docstring); returns what
    ``eval.json`` holds."""
    import torch

    from agents.mappo_policy import BEST_FILE, GROUPS, LAST_FILE, FleetLayout, follower_residual
    from auv_envs import formation_v0
    from train.mappo_rollout import FleetCollector

    torch.set_num_threads(cfg["torch_threads"])
    torch.manual_seed(cfg["seed"])
    gen = torch.Generator().manual_seed(cfg["seed"])
    env_cfg = cfg["env"]
    venv = formation_v0.vector_env(cfg["num_envs"], obs_dtype="float32", **env_cfg["options"])
    layout = FleetLayout.of(venv, bool(env_cfg["options"]["follower_transmit"]))
    cfg = {**cfg, "layout": asdict(layout)}
    out.mkdir(parents=True, exist_ok=True)
    save_yaml(cfg, out / "config.yaml")
    actors, losses = build_losses(cfg, layout)
    params = [p for g in GROUPS for p in losses[g].parameters()]
    params = list({id(p): p for p in params}.values())
    optim = torch.optim.Adam(params, lr=cfg["algo"]["hyperparameters"]["lr"])
    collector = FleetCollector(venv, actors, layout, env_cfg["leader_variant"],
                               env_cfg["reward_scale"], env_cfg["leader_reward"],
                               seed=cfg["seed"],
                               residual=follower_residual(venv, cfg))  # fmt: skip
    T, N = cfg["rollout_steps"], cfg["num_envs"]
    iterations = max(1, math.ceil(cfg["total_steps"] / (T * N)))
    ev = cfg["eval"]
    val_task = _eval_task(cfg, ev["episodes"]) if ev["episodes"] else None
    best: dict[str, Any] | None = None
    bar = _progress_bar(iterations * T * N, progress_bar)
    t0 = time.perf_counter()
    steps = 0
    rows: list[dict[str, Any]] = []
    eval_rows: list[dict[str, Any]] = []
    with (out / "progress.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=_progress_fields())
        writer.writeheader()
        for it in range(1, iterations + 1):
            data = collector.steps(T)
            stats = _update(cfg, data, actors, losses, optim, params, gen)
            steps += T * N
            wall = time.perf_counter() - t0
            rets, lens = collector.episode_returns[-N:], collector.episode_lengths[-N:]
            row = {"iteration": it, "env_steps": steps, "wall_time_s": wall,
                   "steps_per_s": steps / wall, "episodes": len(collector.episode_returns),
                   "episode_return_mean": float(np.mean(rets)) if rets else None,
                   "episode_len_mean": float(np.mean(lens)) if lens else None, **stats}  # fmt: skip
            writer.writerow(row)
            f.flush()
            rows.append(row)
            if bar is not None:
                bar.update(T * N)
            else:
                log(_line(row))
            time_up = cfg["max_wall_time_s"] is not None and wall >= cfg["max_wall_time_s"]
            last = it == iterations or time_up
            every = ev["every_iterations"]
            if val_task is not None and ((every and it % every == 0) or last):
                metrics = validate(cfg, actors, val_task)
                eval_rows.append({"iteration": it, "env_steps": steps, **metrics})
                _write_eval_log(out, eval_rows)
                value = metrics.get(SELECT)
                if best is None or (value is not None and value < best["validation"][SELECT]):
                    best = {"iteration": it, "env_steps": steps, "validation": metrics}
                    save_actors(actors, out / BEST_FILE)
                    (out / "best.json").write_text(json.dumps(json_safe(best), indent=2))
            if time_up:
                break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t0
    save_actors(actors, out / LAST_FILE)
    result: dict[str, Any] = {
        "trainer": "mappo",
        "iterations": len(rows),
        "planned_iterations": iterations,
        "last": rows[-1],
        "best": best,
        "training": {
            "wall_time_s": wall,
            "env_steps": steps,
            "steps_per_s": steps / wall,
            "env_steps_per_s": steps / max(collector.env_time_s, 1e-9),
            "env_time_s": collector.env_time_s,
            "stopped_by_wall_time": bool(len(rows) < iterations),
            "versions": package_versions("torch", "torchrl", "tensordict"),
            "command": " ".join(["python -m train.train_mappo", *sys.argv[1:]]),
        },
    }
    if ev["episodes"]:
        t1 = time.perf_counter()
        n_test = ev["test_episodes"] if ev["test_episodes"] is not None else ev["episodes"]
        result["validation_seeds"] = (ev["seed"] + np.arange(ev["episodes"])).tolist()
        result["test_seeds"] = (ev["test_seed"] + np.arange(n_test)).tolist()
        result["episodes"] = n_test
        result["policies"] = test_metrics(cfg, out) if n_test else {}
        result["eval_wall_time_s"] = time.perf_counter() - t1
    (out / "eval.json").write_text(json.dumps(json_safe(result), indent=2))
    return result


def _write_eval_log(out: Path, rows: list[dict[str, Any]]) -> None:
    keys = ["iteration", "env_steps", "mean_return", "mean_abs_delta_s_m", "mean_abs_y_e_m",
            "lost_frac"]  # fmt: skip
    with (out / "eval_log.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in keys})


def _fmt(v: Any) -> str:
    return "-" if v is None else f"{v:.4g}"


def _line(row: dict[str, Any]) -> str:
    return (
        f"iter {row['iteration']:>4}, steps {row['env_steps']}, "
        f"{row['steps_per_s']:.0f} steps/s, return {_fmt(row['episode_return_mean'])}, "
        f"follower critic loss {_fmt(row.get('follower_loss_critic'))}"
    )


def summary(result: dict[str, Any]) -> str:
    tr = result["training"]
    stopped = (
        f" (stopped by max_wall_time_s after {result['iterations']} of "
        f"{result['planned_iterations']} planned iterations)"
        if tr.get("stopped_by_wall_time")
        else ""
    )
    lines = [
        f"trained {result['iterations']} iterations ({tr['env_steps']} scenario steps) in "
        f"{tr['wall_time_s']:.1f} s ({tr['steps_per_s']:.0f} steps/s){stopped}"
    ]
    for name, m in (result.get("policies") or {}).items():
        lines.append(
            f"  {name:>22}: return {m['mean_return']:9.2f}, mean |Delta s| "
            f"{m['mean_abs_delta_s_m']:.3f} m, mean |y_e| {m['mean_abs_y_e_m']:.3f} m, "
            f"lost {m['lost_frac']:.0%}"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------- command line
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m train.train_mappo",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "mappo_formation.yaml",
                   help="YAML config")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--total-steps", type=int, default=None,
                   help="override total_steps (scenario steps)")  # fmt: skip
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, dotted (algo.hyperparameters.lr=1e-4), VALUE "
                        "as YAML; repeatable")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    p.add_argument("--no-progress-bar", action="store_true",
                   help="one log line per iteration instead of tqdm's bar")  # fmt: skip
    return p.parse_args(argv)


def _main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = check_out_dir(args.out)
    cfg = load_config(args.config, args)
    if (out / "config.yaml").exists() and not args.overwrite:
        raise ValueError(
            f"{str(out)!r} holds a run already (config.yaml); choose another --out or pass "
            "--overwrite to replace it"
        )
    require_torchrl("python -m train.train_mappo")
    if args.overwrite:
        for name in ("best_policy.pt", "best.json", "policy.pt", "eval.json"):
            (out / name).unlink(missing_ok=True)
    result = train(cfg, out, progress_bar=not args.no_progress_bar)
    print(summary(result))
    files = ("config.yaml", "policy.pt", "best_policy.pt", "best.json", "progress.csv",
             "eval_log.csv", "eval.json")  # fmt: skip
    print(f"wrote {', '.join(n for n in files if (out / n).exists())} to {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    sys.exit(main())
