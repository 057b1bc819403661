"""Multi-agent PPO with RLlib on the PettingZoo formation env, on one machine or a Ray cluster.

``python -m train.train_rllib --config train/configs/rllib_formation.yaml --out DIR
[--address ADDR] [--num-env-runners N] [--iterations K] [--seed S] [--set KEY=VALUE ...]``
trains RLlib's PPO (new API
stack: RLModules, Learners, EnvRunners) on ``auv_envs.formation_v0.parallel_env(**options)``
through RLlib's ``ParallelPettingZooEnv``. Two policies: ``leader`` (``leader_0``) and
``follower``, shared by every follower (parameter sharing; each follower's observation holds its
lane offsets d and l0, so the shared policy knows which slot it keeps). With ``env.leader:
analytic`` the leader flies the paper's law (:class:`agents.AnalyticPolicy`, speed law
``env.leader_variant``) inside the env and only the followers are RLlib agents.

Ray: a local Ray by default (``ray.num_cpus`` CPUs); ``--address`` (``ray.address``: ``auto`` or
``HOST:PORT``) joins an existing cluster, whose nodes run the ``ray.num_env_runners`` sampling
actors. The package's code is shipped to the cluster with the job (Ray's ``py_modules``); each
node needs the dependencies (``pip install -e ".[rllib]"`` or the same versions).

Rewards: the agents learn on ``reward * env.reward_scale``. The formation's per-step rewards
reach -50 and episode returns -1e4, so unscaled value targets are in the thousands and RLlib's
``vf_clip_param`` (10 by default; it clips the squared value error) holds the value loss at the
clip, with zero gradient. The default config scales by 0.01 and sets ``vf_clip_param`` to 1000;
``progress.csv`` logs ``vf_loss`` and ``vf_loss_unclipped`` per policy to show it (docs/rllib.md).

Config (``train/configs/rllib_formation.yaml``)::

    trainer: rllib              # marks the file (and the run folder) as this program's
    env: {leader: learned | analytic, leader_variant: paper | feedforward,
          reward_scale: 0.01, options: {...formation_v0 options...}}
    algo: {name: PPO, hyperparameters: {...PPOConfig.training...},
           model: {...DefaultModelConfig fields...}}
    ray: {address: null, num_env_runners: 1, num_envs_per_env_runner: 1,
          num_cpus_per_env_runner: 1, num_learners: 0, num_cpus: null, sample_timeout_s: 60}
    iterations: 50
    checkpoint_every: 10        # 0: only the final checkpoint
    seed: 0
    eval: {episodes: 8, seed: 10000, options: {}}

Any key can be overridden with ``--set dotted.key=VALUE`` (repeatable, VALUE read as YAML, as
``train.train_sb3``'s); ``--iterations``, ``--seed``, ``--address`` and ``--num-env-runners``
are applied after them. An iteration that samples no env steps (the env runners returned
nothing within ``ray.sample_timeout_s``, RLlib's 60 s by default, as on a busy machine) stops
the run with one ``error:`` line (exit 2) before any checkpoint or ``eval.json`` is written.

Writes into ``--out`` (nothing before the config is validated and Ray is importable):

* ``config.yaml``: the resolved config (defaults and command-line overrides filled in);
* ``checkpoint/``: the final RLlib checkpoint (``Algorithm.save_to_path``);
  ``checkpoints/iter_NNNNNN/``: the periodic ones;
* ``progress.csv``: per iteration, env steps, mean episode return (scaled and unscaled), per
  policy the return and the learner's ``vf_loss``, ``vf_loss_unclipped``, ``vf_explained_var``,
  ``policy_loss``, ``entropy``, ``mean_kl_loss``;
* ``eval.json``: the trained policies (``agents.RLlibPolicy``, deterministic) and the analytic
  controller (both speed laws) on the same seeded formation episodes (``baselines.evaluation``).

``agents.RLlibPolicy.load(DIR, env)`` acts with the trained policies.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from baselines import config_files
from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.config_files import check_keys, check_min_int, load_yaml, save_yaml
from train.config import (
    CONFIG_DIR,
    as_mapping,
    check_env_options,
    json_safe,
    package_versions,
)

__all__ = [
    "ENV_NAME",
    "LEADER_MODULE",
    "FOLLOWER_MODULE",
    "RLlibFormationAdapter",
    "NoSamplesError",
    "apply_overrides",
    "build_algo_config",
    "check_sampled",
    "main",
    "make_rllib_env",
    "module_of",
    "parse_args",
    "resolve_config",
    "train",
]

ENV_NAME = "auv_envs_formation_rllib"
LEADER_MODULE = "leader"
FOLLOWER_MODULE = "follower"
INSTALL = 'pip install torch==2.13.0 && pip install -e ".[rllib]"'

TOP_KEYS = {"trainer", "env", "algo", "ray", "iterations", "checkpoint_every", "seed", "eval"}
ENV_KEYS = {"leader", "leader_variant", "reward_scale", "options"}
ALGO_KEYS = {"name", "hyperparameters", "model"}
RAY_KEYS = {"address", "num_env_runners", "num_envs_per_env_runner", "num_cpus_per_env_runner"}
RAY_KEYS |= {"num_learners", "num_cpus", "sample_timeout_s"}
EVAL_KEYS = {"episodes", "seed", "options"}
LEADER_MODES = ("learned", "analytic")
VARIANTS = ("paper", "feedforward")

#: PPOConfig.training keywords accepted under algo.hyperparameters, by kind of value
FLOAT_HPARAMS = {"lr", "gamma", "lambda_", "clip_param", "vf_clip_param", "vf_loss_coeff"}
FLOAT_HPARAMS |= {"entropy_coeff", "kl_coeff", "kl_target", "grad_clip"}
INT_HPARAMS = {"train_batch_size_per_learner", "minibatch_size", "num_epochs"}
BOOL_HPARAMS = {"use_kl_loss", "use_critic", "use_gae", "shuffle_batch_per_epoch"}
HPARAMS = FLOAT_HPARAMS | INT_HPARAMS | BOOL_HPARAMS | {"grad_clip_by"}
GRAD_CLIP_BY = ("value", "norm", "global_norm")

DEFAULTS: dict[str, Any] = {"iterations": 50, "checkpoint_every": 10, "seed": 0}
ENV_DEFAULTS: dict[str, Any] = {"leader": "learned", "leader_variant": "paper"}
ENV_DEFAULTS["reward_scale"] = 0.01
RAY_DEFAULTS: dict[str, Any] = {
    "address": None,
    "num_env_runners": 1,
    "num_envs_per_env_runner": 1,
    "num_cpus_per_env_runner": 1,
    "num_learners": 0,
    "num_cpus": None,
    "sample_timeout_s": 60.0,
}
EVAL_DEFAULTS: dict[str, Any] = {"episodes": 8, "seed": 10_000, "options": {}}
#: learner statistics logged per policy (RLlib's result keys)
LEARNER_STATS = ("vf_loss", "vf_loss_unclipped", "vf_explained_var", "policy_loss", "entropy")
LEARNER_STATS += ("mean_kl_loss",)


# ---------------------------------------------------------------------- config


def _positive(name: str, value: Any) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _choice(name: str, value: Any, accepted: tuple[str, ...]) -> str:
    if value not in accepted:
        raise ValueError(f"{name} must be one of {list(accepted)}, got {value!r}")
    return value


def _check_hyperparameters(hp: dict[str, Any]) -> dict[str, Any]:
    check_keys("algo.hyperparameters", hp, HPARAMS)
    for key, value in hp.items():
        where = f"algo.hyperparameters.{key}"
        if key in INT_HPARAMS:
            check_min_int(where, value, 1)
        elif key in BOOL_HPARAMS and not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        elif key == "grad_clip_by":
            _choice(where, value, GRAD_CLIP_BY)
        elif key in FLOAT_HPARAMS and key not in ("entropy_coeff", "kl_coeff"):
            _positive(where, value)
        elif key in FLOAT_HPARAMS:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not ok or not math.isfinite(value) or value < 0:
                raise ValueError(f"{where} must be a finite number >= 0, got {value!r}")
    for key in ("gamma", "lambda_"):
        if key in hp and hp[key] > 1:
            raise ValueError(f"algo.hyperparameters.{key} must be in (0, 1], got {hp[key]!r}")
    batch, mini = hp.get("train_batch_size_per_learner"), hp.get("minibatch_size")
    if batch is not None and mini is not None and mini > batch:
        raise ValueError(
            f"algo.hyperparameters.minibatch_size ({mini}) must be at most "
            f"train_batch_size_per_learner ({batch})"
        )
    return hp


def _resolve_env(raw: Any) -> dict[str, Any]:
    env = {**ENV_DEFAULTS, **as_mapping("env", raw)}
    check_keys("env", env, ENV_KEYS | {"options"})
    _choice("env.leader", env["leader"], LEADER_MODES)
    _choice("env.leader_variant", env["leader_variant"], VARIANTS)
    env["reward_scale"] = _positive("env.reward_scale", env["reward_scale"])
    env["options"] = as_mapping("env.options", env.get("options"))
    check_env_options("formation_shared", env["options"])
    return env


def _resolve_ray(raw: Any) -> dict[str, Any]:
    out = {**RAY_DEFAULTS, **as_mapping("ray", raw)}
    check_keys("ray", out, RAY_KEYS)
    if out["address"] is not None and (not isinstance(out["address"], str) or not out["address"]):
        raise ValueError(
            f"ray.address must be null (a local Ray), 'auto' or 'HOST:PORT', got {out['address']!r}"
        )
    out["num_env_runners"] = check_min_int("ray.num_env_runners", out["num_env_runners"], 0)
    out["num_envs_per_env_runner"] = check_min_int(
        "ray.num_envs_per_env_runner", out["num_envs_per_env_runner"], 1
    )
    out["num_cpus_per_env_runner"] = _positive(
        "ray.num_cpus_per_env_runner", out["num_cpus_per_env_runner"]
    )
    out["num_learners"] = check_min_int("ray.num_learners", out["num_learners"], 0)
    if out["num_cpus"] is not None:
        out["num_cpus"] = check_min_int("ray.num_cpus", out["num_cpus"], 1)
    out["sample_timeout_s"] = _positive("ray.sample_timeout_s", out["sample_timeout_s"])
    return out


def resolve_config(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The validated config with every default filled in (a new dict; ``raw`` is untouched).
    Needs no Ray: unknown keys, bad values and bad env options raise ``ValueError`` naming the
    key and what is accepted."""
    cfg = copy.deepcopy(dict(raw))
    check_keys("top level", cfg, TOP_KEYS)
    if cfg.get("trainer", "rllib") != "rllib":
        raise ValueError(f"trainer must be 'rllib' for this program, got {cfg['trainer']!r}")
    if "algo" not in cfg:
        raise ValueError("missing required section 'algo'")
    algo = as_mapping("algo", cfg["algo"])
    check_keys("algo", algo, ALGO_KEYS)
    if str(algo.get("name", "")).upper() != "PPO":
        raise ValueError(f"algo.name must be 'PPO', got {algo.get('name')!r}")
    algo["name"] = "PPO"
    algo["hyperparameters"] = _check_hyperparameters(
        as_mapping("algo.hyperparameters", algo.get("hyperparameters"))
    )
    algo["model"] = as_mapping("algo.model", algo.get("model"))
    out: dict[str, Any] = {"trainer": "rllib", "env": _resolve_env(cfg.get("env")), "algo": algo}
    out["ray"] = _resolve_ray(cfg.get("ray"))
    for key, default in DEFAULTS.items():
        out[key] = cfg.get(key, default)
    out["iterations"] = check_min_int("iterations", out["iterations"], 1)
    out["checkpoint_every"] = check_min_int("checkpoint_every", out["checkpoint_every"], 0)
    out["seed"] = check_min_int("seed", out["seed"], 0)
    ev = {**EVAL_DEFAULTS, **as_mapping("eval", cfg.get("eval"))}
    check_keys("eval", ev, EVAL_KEYS)
    ev["episodes"] = check_min_int("eval.episodes", ev["episodes"], 0)
    ev["seed"] = check_min_int("eval.seed", ev["seed"], 0)
    ev["options"] = as_mapping("eval.options", ev["options"])
    check_env_options(
        "formation_shared", {**out["env"]["options"], **ev["options"]}, "eval.options"
    )
    out["eval"] = ev
    return out


def check_with_ray(cfg: dict[str, Any]) -> None:
    """The checks that need RLlib: the model fields against ``DefaultModelConfig`` and the
    hyperparameters against ``PPOConfig.training`` (raises ``ModuleNotFoundError`` without
    Ray, ``ValueError`` for a key this RLlib does not know)."""
    import dataclasses
    import inspect

    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    fields = {f.name for f in dataclasses.fields(DefaultModelConfig)}
    check_keys("algo.model", cfg["algo"]["model"], fields)
    known = set(inspect.signature(PPOConfig.training).parameters)
    known |= set(inspect.signature(PPOConfig.__mro__[1].training).parameters)
    missing = sorted(set(cfg["algo"]["hyperparameters"]) - known)
    if missing:
        raise ValueError(f"algo.hyperparameters {missing} are not PPOConfig.training arguments")


#: the sections of the config whose keys are fixed, and those that ``--set`` may go into deeper
SECTION_KEYS = {"env": ENV_KEYS, "algo": ALGO_KEYS, "ray": RAY_KEYS, "eval": EVAL_KEYS}
OPEN_SECTIONS = {"env.options", "algo.hyperparameters", "algo.model", "eval.options"}


def apply_overrides(raw: Mapping[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``raw`` with the ``--set dotted.key=VALUE`` overrides set in order (VALUE as YAML;
    :func:`baselines.config_files.apply_overrides` with this program's keys)."""
    return config_files.apply_overrides(raw, overrides, TOP_KEYS, SECTION_KEYS, OPEN_SECTIONS)


def load_config(path: str | Path, args: argparse.Namespace | None = None) -> dict[str, Any]:
    """Read ``path``, apply the command-line overrides of ``args`` (``--set`` first, then the
    dedicated flags), resolve."""
    raw = load_yaml(path)
    if args is not None:
        raw = apply_overrides(raw, list(getattr(args, "overrides", None) or []))
        ray_cfg = as_mapping("ray", raw.get("ray"))
        if args.address is not None:
            ray_cfg["address"] = args.address
        if args.num_env_runners is not None:
            ray_cfg["num_env_runners"] = args.num_env_runners
        raw["ray"] = ray_cfg
        for key in ("iterations", "seed"):
            if getattr(args, key) is not None:
                raw[key] = getattr(args, key)
    return resolve_config(raw)


# ---------------------------------------------------------------------- env
def module_of(agent: str) -> str:
    """The RLModule (policy) id that drives ``agent``: ``leader`` for ``leader_*``, else
    ``follower`` (one module shared by all followers)."""
    return LEADER_MODULE if str(agent).startswith("leader") else FOLLOWER_MODULE


def policy_mapping_fn(agent_id, episode=None, **kwargs) -> str:
    """RLlib's agent -> module mapping (:func:`module_of`)."""
    return module_of(agent_id)


class RLlibFormationAdapter:
    """``formation_v0.parallel_env`` as RLlib trains on it (a PettingZoo ParallelEnv).

    Rewards are multiplied by ``reward_scale``. With ``leader="analytic"`` the leader is not an
    agent: its action comes from :class:`agents.AnalyticPolicy` (speed law ``leader_variant``)
    on its own observation, and only the followers are exposed (``possible_agents``). Infos are
    the env's, of the exposed agents.
    """

    metadata = {"name": "formation_v0_rllib", "is_parallelizable": True}

    def __init__(
        self,
        options: Mapping[str, Any] | None = None,
        leader: str = "learned",
        leader_variant: str = "paper",
        reward_scale: float = 1.0,
    ):
        from auv_envs import formation_v0

        _choice("leader", leader, LEADER_MODES)
        self.reward_scale = _positive("reward_scale", reward_scale)
        self.env = formation_v0.parallel_env(**dict(options or {}))
        names = list(self.env.possible_agents)
        self.leader_name = names[0]
        self._analytic = None
        if leader == "analytic":
            from agents.analytic_policy import AnalyticPolicy

            self._analytic = AnalyticPolicy(self.env, variant=_choice(
                "leader_variant", leader_variant, VARIANTS))  # fmt: skip
            names = names[1:]
        self.possible_agents = names
        self.agents: list[str] = []
        self._last_leader_obs = None

    @property
    def unwrapped(self):
        return self.env

    def observation_space(self, agent: str):
        return self.env.observation_space(agent)

    def action_space(self, agent: str):
        return self.env.action_space(agent)

    def _mine(self, d: dict) -> dict:
        return {a: d[a] for a in self.possible_agents if a in d}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        if self._analytic is not None:
            self._analytic.reset(seed)
            self._last_leader_obs = obs[self.leader_name]
        self.agents = list(self.possible_agents)
        return self._mine(obs), self._mine(infos)

    def step(self, actions: dict):
        actions = dict(actions)
        if self._analytic is not None:
            lead = {self.leader_name: self._last_leader_obs}
            actions.update(self._analytic.act(lead))
        obs, rew, term, trunc, infos = self.env.step(actions)
        if self._analytic is not None and self.leader_name in obs:
            self._last_leader_obs = obs[self.leader_name]
        rew = {a: float(r) * self.reward_scale for a, r in rew.items()}
        self.agents = [a for a in self.possible_agents if a in self.env.agents]
        return tuple(self._mine(d) for d in (obs, rew, term, trunc, infos))

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def state(self):
        return self.env.state()


def make_rllib_env(env_config: Mapping[str, Any]):
    """RLlib's env creator: ``ParallelPettingZooEnv(RLlibFormationAdapter(**env_config))``."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    cfg = dict(env_config)
    return ParallelPettingZooEnv(
        RLlibFormationAdapter(
            cfg.get("options"),
            cfg.get("leader", "learned"),
            cfg.get("leader_variant", "paper"),
            cfg.get("reward_scale", 1.0),
        )
    )


def env_config_of(cfg: dict[str, Any]) -> dict[str, Any]:
    """The ``env_config`` RLlib passes to :func:`make_rllib_env` (plain data)."""
    env = cfg["env"]
    keys = ("options", "leader", "leader_variant", "reward_scale")
    return {k: copy.deepcopy(env[k]) for k in keys}


# ---------------------------------------------------------------------- algorithm
def module_ids(cfg: dict[str, Any]) -> tuple[str, ...]:
    """The trained RLModules: ``("leader", "follower")`` or ``("follower",)``."""
    if cfg["env"]["leader"] == "analytic":
        return (FOLLOWER_MODULE,)
    return (LEADER_MODULE, FOLLOWER_MODULE)


def build_algo_config(cfg: dict[str, Any]):
    """The ``PPOConfig`` of a resolved config (new API stack, multi-agent)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    r, algo = cfg["ray"], cfg["algo"]
    ids = module_ids(cfg)
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(ENV_NAME, env_config=env_config_of(cfg))
        .framework("torch")
        .env_runners(
            num_env_runners=r["num_env_runners"],
            num_envs_per_env_runner=r["num_envs_per_env_runner"],
            num_cpus_per_env_runner=r["num_cpus_per_env_runner"],
            sample_timeout_s=r["sample_timeout_s"],
        )
        .learners(num_learners=r["num_learners"])
        .multi_agent(policies=set(ids), policy_mapping_fn=policy_mapping_fn)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(rl_module_specs={m: RLModuleSpec() for m in ids}),
            model_config=dict(algo["model"]),
        )
        .training(**algo["hyperparameters"])
        .debugging(seed=cfg["seed"])
    )


def _py_modules() -> list[Any]:
    """The package's top-level modules, shipped to a cluster with the job."""
    import agents
    import auv_envs
    import baselines
    import train

    return [auv_envs, agents, baselines, train]


def init_ray(ray_cfg: dict[str, Any]) -> bool:
    """Start a local Ray or join ``ray_cfg["address"]``; True when this call started it."""
    import ray

    if ray.is_initialized():
        return False
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if ray_cfg["address"] is None:  # a local Ray talks over the loopback interface only
        kw["num_cpus"] = ray_cfg["num_cpus"]
        kw["_node_ip_address"] = "127.0.0.1"
    else:
        kw["address"] = ray_cfg["address"]
        kw["runtime_env"] = {"py_modules": _py_modules()}
    ray.init(**kw)
    return True


def _get(d: Any, *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, Mapping) or k not in d:
            return None
        d = d[k]
    return d


def _scalar(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def progress_row(it: int, result: Mapping[str, Any], cfg: dict[str, Any]) -> dict[str, Any]:
    """One ``progress.csv`` row from an ``Algorithm.train()`` result."""
    scale = cfg["env"]["reward_scale"]
    ret = _scalar(_get(result, "env_runners", "episode_return_mean"))
    row: dict[str, Any] = {
        "iteration": it,
        "env_steps": _scalar(_get(result, "env_runners", "num_env_steps_sampled_lifetime")),
        "episodes": _scalar(_get(result, "env_runners", "num_episodes_lifetime")),
        "episode_return_mean": ret,
        "episode_return_mean_unscaled": None if ret is None else ret / scale,
        "episode_len_mean": _scalar(_get(result, "env_runners", "episode_len_mean")),
        "time_this_iter_s": _scalar(result.get("time_this_iter_s")),
    }
    for m in module_ids(cfg):
        ret_m = _scalar(_get(result, "env_runners", "module_episode_returns_mean", m))
        row[f"{m}_return_mean_unscaled"] = None if ret_m is None else ret_m / scale
        for k in LEARNER_STATS:
            row[f"{m}_{k}"] = _scalar(_get(result, "learners", m, k))
    return row


def progress_fields(cfg: dict[str, Any]) -> list[str]:
    base = ["iteration", "env_steps", "episodes", "episode_return_mean"]
    base += ["episode_return_mean_unscaled", "episode_len_mean", "time_this_iter_s"]
    for m in module_ids(cfg):
        base += [f"{m}_return_mean_unscaled", *(f"{m}_{k}" for k in LEARNER_STATS)]
    return base


class NoSamplesError(ValueError):
    """A training iteration that sampled no env steps (RLlib's env runners returned nothing
    within ``ray.sample_timeout_s``): training on would only repeat it."""


def check_sampled(row: Mapping[str, Any], previous_steps: float | None, cfg: dict[str, Any]):
    """The lifetime env-step count of the ``progress.csv`` row ``row``, which must exceed that of
    the iteration before (``previous_steps``; None before the first): else
    :class:`NoSamplesError`, naming the iteration and the remedy (``ray.sample_timeout_s``)."""
    steps = row.get("env_steps")
    before = 0.0 if previous_steps is None else previous_steps
    if steps is None or not steps > before:
        timeout = cfg["ray"]["sample_timeout_s"]
        raise NoSamplesError(
            f"iteration {row.get('iteration')} sampled no env steps (lifetime env steps "
            f"{_fmt(steps)}, {_fmt(before)} before): the env runners returned no samples within "
            f"ray.sample_timeout_s ({timeout:g} s), as on a busy machine; raise it (--set "
            f"ray.sample_timeout_s={max(300, 5 * timeout):g}) or give Ray more CPUs "
            f"(ray.num_cpus, fewer ray.num_env_runners). No checkpoint or eval.json was written"
        )
    return steps


def _fmt(v: Any) -> str:
    return "-" if v is None else f"{v:.4g}"


def _versions() -> dict[str, str]:
    return package_versions("ray", "torch", "pettingzoo")


def evaluate(cfg: dict[str, Any], checkpoint: Path) -> dict[str, Any]:
    """The checkpoint's policies and the analytic controller (both speed laws) on the config's
    seeded formation episodes (one batched task per policy): ``baselines.evaluation`` metrics,
    returns unscaled and averaged over the followers."""
    from agents import AnalyticPolicy
    from agents.rllib_policy import RLlibPolicy
    from baselines.env_factory import make_eval_task
    from baselines.evaluation import episode_metrics, run_episodes

    ev = cfg["eval"]
    options = {**cfg["env"]["options"], **ev["options"]}
    seeds = ev["seed"] + np.arange(ev["episodes"])
    makers = {"trained": lambda t: RLlibPolicy.load(checkpoint, t, config=cfg)}
    for v in VARIANTS:
        makers[f"analytic_{v}"] = lambda t, v=v: AnalyticPolicy(t, variant=v)
    out = {}
    for name, make in makers.items():
        task = make_eval_task("formation", ev["episodes"], options)
        ro = run_episodes(task, make(task), seeds)
        out[name] = episode_metrics(ro, np.arange(1, task.n_agents))
    return out


def train(cfg: dict[str, Any], out: Path, log=print) -> dict[str, Any]:
    """Train per the resolved config ``cfg`` and write into ``out`` (module docstring);
    returns the summary that ``eval.json`` holds."""
    import ray
    from ray.tune.registry import register_env

    started = init_ray(cfg["ray"])  # before anything is written: a cluster may be unreachable
    out.mkdir(parents=True, exist_ok=True)
    save_yaml(cfg, out / "config.yaml")
    register_env(ENV_NAME, make_rllib_env)
    algo = build_algo_config(cfg).build_algo()
    fields = progress_fields(cfg)
    t0 = time.perf_counter()
    try:
        with (out / "progress.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            steps = None
            for it in range(1, cfg["iterations"] + 1):
                row = progress_row(it, algo.train(), cfg)
                writer.writerow(row)
                f.flush()
                log(_iteration_line(row, cfg))
                steps = check_sampled(row, steps, cfg)
                every = cfg["checkpoint_every"]
                if every and it % every == 0 and it < cfg["iterations"]:
                    algo.save_to_path(str((out / "checkpoints" / f"iter_{it:06d}").resolve()))
        wall = time.perf_counter() - t0
        checkpoint = out / "checkpoint"
        algo.save_to_path(str(checkpoint.resolve()))
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    result: dict[str, Any] = {
        "trainer": "rllib",
        "iterations": cfg["iterations"],
        "last": row,
        "training": {
            "wall_time_s": wall,
            "env_steps": row["env_steps"],
            "versions": _versions(),
            "command": " ".join(["python -m train.train_rllib", *sys.argv[1:]]),
        },
    }
    if cfg["eval"]["episodes"]:
        result["episodes"] = cfg["eval"]["episodes"]
        result["policies"] = evaluate(cfg, checkpoint)
    (out / "eval.json").write_text(json.dumps(json_safe(result), indent=2))
    return result


def _iteration_line(row: dict[str, Any], cfg: dict[str, Any]) -> str:
    parts = [
        f"iter {row['iteration']:>4}",
        f"env steps {_fmt(row['env_steps'])}",
        f"return {_fmt(row['episode_return_mean_unscaled'])}",
    ]
    for m in module_ids(cfg):
        parts.append(
            f"{m}: vf_loss {_fmt(row[f'{m}_vf_loss'])} "
            f"(unclipped {_fmt(row[f'{m}_vf_loss_unclipped'])}), "
            f"explained var {_fmt(row[f'{m}_vf_explained_var'])}"
        )
    return ", ".join(parts)


def summary(result: dict[str, Any]) -> str:
    tr = result["training"]
    lines = [f"trained {result['iterations']} iterations in {tr['wall_time_s']:.1f} s"]
    for name, m in (result.get("policies") or {}).items():
        lines.append(
            f"  {name:>22}: return {m['mean_return']:9.2f}, mean |y_e| "
            f"{m['mean_abs_y_e_m']:.3f} m, mean |Delta s| {m['mean_abs_delta_s_m']:.3f} m, "
            f"lost {m['lost_frac']:.0%}"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------- command line
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m train.train_rllib",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "rllib_formation.yaml",
                   help="YAML config")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--address", default=None,
                   help="a Ray cluster: 'auto' or HOST:PORT (omitted: a local Ray)")  # fmt: skip
    p.add_argument("--num-env-runners", type=int, default=None,
                   help="override ray.num_env_runners (remote sampling actors)")  # fmt: skip
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, dotted (ray.sample_timeout_s=300, "
                        "algo.hyperparameters.lr=1e-4), VALUE as YAML; repeatable")  # fmt: skip
    p.add_argument("--iterations", type=int, default=None, help="override iterations")
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a run already in --out (its checkpoints are deleted)")  # fmt: skip
    return p.parse_args(argv)


def require_ray() -> None:
    """Import RLlib, or raise ``ValueError`` with the install command (one line, exit 2)."""
    try:
        import ray.rllib  # noqa: F401
    except ModuleNotFoundError as e:
        if (e.name or "").split(".")[0] not in ("ray", "torch"):
            raise
        root = e.name.split(".")[0]
        raise ValueError(f"this needs the optional dependency {root!r}: {INSTALL}") from None


def check_env_builds(cfg: dict[str, Any]) -> None:
    """Build the formation env once from the config's options, so that a bad value (a pipeline
    name, degenerate waypoints) is one line here, not a traceback from a remote env runner."""
    from auv_envs import formation_v0

    try:
        formation_v0.parallel_env(**cfg["env"]["options"]).close()
    except (TypeError, ValueError) as e:
        raise ValueError(f"env.options: {e}") from None


def check_address(address: str | None, timeout_s: float = 5.0) -> None:
    """A ``HOST:PORT`` Ray address must answer within ``timeout_s`` (Ray itself would retry for
    minutes); ``None`` (a local Ray) and ``"auto"`` are left to Ray."""
    if address is None or address == "auto" or address.startswith("ray://"):
        return
    import socket

    host, _, port = address.rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except (OSError, ValueError) as e:
        raise ValueError(f"cannot reach the Ray cluster at {address!r}: {e}") from None


def check_fresh_run(out: Path, overwrite: bool) -> None:
    """Refuse to write into a folder that holds a run already, unless ``--overwrite``."""
    if (out / "config.yaml").exists() and not overwrite:
        raise ValueError(
            f"{str(out)!r} holds a run already (config.yaml); choose another --out or pass "
            "--overwrite to replace it"
        )


def _main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = check_out_dir(args.out)
    cfg = load_config(args.config, args)
    check_env_builds(cfg)
    check_fresh_run(out, args.overwrite)
    require_ray()
    check_with_ray(cfg)
    check_address(cfg["ray"]["address"])
    if args.overwrite and out.exists():
        import shutil

        for name in ("checkpoint", "checkpoints"):
            shutil.rmtree(out / name, ignore_errors=True)
    result = train(cfg, out)
    print(summary(result))
    print(f"wrote config.yaml, checkpoint/, progress.csv, eval.json to {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    sys.exit(main())
