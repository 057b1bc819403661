"""The training config: read a YAML file, check every key, fill the defaults.

Layout (see ``train/configs/*.yaml`` for commented examples)::

    env:
      kind: pipeline | formation_follower | formation_shared
            | pipeline_residual | formation_residual | leader_gate
      options: {...}            # the env's keyword arguments (auv_envs.tasks.options)
        residual: {scale: 0.2, variant: feedforward, path_variant: paper}
                                # *_residual kinds only (agents.residual): the learned action
                                # is a correction, clip(a_analytic + scale * a_learned, -1, 1)
      leader_variant: paper     # formation_shared / formation_residual: the analytic leader's
                                # speed law
      mirror_lanes: false       # formation_shared only (agents.mirror): the shared network
                                # sees the followers left of the leader reflected to the right
      mixture: null             # [{share: 2, options: {channel: nanomodem}}, ...]: train on
                                # several env configurations side by side, each entry's options
                                # on top of env.options, its share of num_envs
                                # (baselines.vec_mixture; evaluation flies env.options)
      gate: {formation_weight: 10, bits_weight: 1.0, max_interval_s: 5, variant: feedforward}
                                # leader_gate only (agents.learned_gate): the learned transmit
                                # gate's reward weights, heartbeat and the analytic speed law
    algo:
      name: PPO | SAC
      policy: MlpPolicy
      hyperparameters: {...}    # keyword arguments of the SB3 algorithm's constructor;
                                # learning_rate and clip_range may be 'lin_<start>': a linear
                                # decay from <start> to 0 over the run (RL Zoo's notation)
      policy_kwargs: {...}      # of its policy (activation_fn by name: tanh, relu, elu, ...)
    total_timesteps: 200000     # environment transitions (formation_shared: agent transitions)
    num_envs: 32                # sub-envs (formation_shared: scenarios, x n_followers slots)
    seed: 0
    device: cpu
    verbose: 0                  # SB3's logger verbosity (1: its tables)
    normalize_reward: false     # train on rewards scaled by a running std of the return
                                # (SB3's VecNormalize; needs no statistics at inference)
    normalize_observation: false  # also standardise observations by running mean and std
                                # (VecNormalize norm_obs, clipped at 10); the statistics are
                                # saved beside every model (vecnormalize.pkl,
                                # best_vecnormalize.pkl) and applied by TrainedPolicy
    torch_threads: 1            # torch.set_num_threads: 1 is 2-3x faster than 2 for these small
                                # nets on the 2-core machine (threads fight the simulator)
    checkpoint_every_steps: 100000  # checkpoints/model_<steps>.zip every this many transitions
                                # (0: only at the end); --resume continues from the newest
    tensorboard: true           # SB3's logger writes TensorBoard logs into OUT/tensorboard
    pretrain: null              # behaviour cloning from the analytic law before PPO (keys:
                                # train.pretrain.PretrainSpec; env.kind pipeline, PPO only)
    max_wall_time_s: null       # stop training after this many seconds of wall time (checked
                                # every step; for comparisons at equal wall time), null: never
    eval:
      episodes: 16              # seeded episodes, trained policy vs the analytic controller
      every_steps: 0            # also evaluate during training every this many steps (0: never)
      seed: 10000               # validation episode i uses seed + i (held out: training
                                # episodes use seed .. seed + num_envs, then SB3's draws)
      select: auto              # metric of the periodic evaluations that picks the best
                                # model (best_model.zip); auto: mean_abs_y_e_m (pipeline
                                # kinds), mean_abs_delta_s_m (formation kinds), gate_cost
                                # (leader_gate); mean_return is maximised, the others minimised
      test_seed: 50000          # the final evaluation (eval.json: the last and the best model
      test_episodes: null       # and the analytic law) on other held-out seeds, so the best
                                # model is not judged on the episodes that selected it
                                # (null: as many as episodes)
      options: {}               # overrides of env.options for evaluation only

Unknown keys anywhere raise ``ValueError`` naming them and the accepted ones; env options are
checked by building the env's options dataclass, hyperparameters against the signature of the
SB3 class. :func:`apply_overrides` sets dotted keys (``algo.hyperparameters.n_steps=512``, the
command line's ``--set``); :func:`resolve_device` checks that a torch device exists here (it
and the env-options check :func:`check_env_options` live in :mod:`baselines.env_options`, which
the benchmark shares).
Nothing here imports torch or stable_baselines3 at import time.
"""

from __future__ import annotations

import copy
import inspect
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from auv_envs.core.validation import check_range
from baselines import config_files
from baselines.config_files import (  # noqa: F401 (parse_override re-exported)
    check_keys,
    check_min_int,
    load_yaml,
    parse_override,
    safe_load,
)
from baselines.env_options import (
    KIND_DEFAULTS,
    RESIDUAL_BASE,
    available_devices,
    check_env_options,
    options_class,
    resolve_device,
    split_residual,
)
from train.pretrain import PretrainSpec

__all__ = [
    "KIND_DEFAULTS",
    "RESIDUAL_BASE",
    "ACTIVATIONS",
    "ALGOS",
    "CONFIG_DIR",
    "KINDS",
    "algo_class",
    "apply_overrides",
    "available_devices",
    "check_env_options",
    "load_config",
    "options_class",
    "resolve_config",
    "resolve_device",
    "split_residual",
]

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
KINDS = ("pipeline", "formation_follower", "formation_shared", *RESIDUAL_BASE, "leader_gate")
#: kinds with an analytic leader and learned followers (``env.leader_variant`` applies)
SHARED_KINDS = ("formation_shared", "formation_residual")
ALGOS = ("PPO", "SAC")
#: ``policy_kwargs.activation_fn`` by name -> attribute of ``torch.nn``
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}

TOP_KEYS = {"env", "algo", "total_timesteps", "num_envs", "seed", "device", "verbose", "eval"}
TOP_KEYS |= {"normalize_reward", "torch_threads", "checkpoint_every_steps", "tensorboard"}
TOP_KEYS |= {"normalize_observation", "max_wall_time_s", "pretrain"}
ENV_KEYS = {"kind", "options", "leader_variant", "gate", "mirror_lanes", "mixture"}
ALGO_KEYS = {"name", "policy", "hyperparameters", "policy_kwargs"}
PRETRAIN_KEYS = set(PretrainSpec.__dataclass_fields__)
EVAL_KEYS = {"episodes", "every_steps", "seed", "options", "select", "test_seed", "test_episodes"}
#: constructor arguments that the program sets itself (not hyperparameters)
_RESERVED = {"self", "policy", "env", "policy_kwargs", "seed", "device", "verbose"}
_RESERVED |= {"tensorboard_log", "_init_setup_model"}

DEFAULTS: dict[str, Any] = {
    "total_timesteps": 100_000,
    "num_envs": 16,
    "seed": 0,
    "device": "cpu",
    "verbose": 0,
    "normalize_reward": False,
    "normalize_observation": False,
    "torch_threads": 1,
    "checkpoint_every_steps": 100_000,
    "tensorboard": True,
    "max_wall_time_s": None,
}
EVAL_DEFAULTS: dict[str, Any] = {
    "episodes": 8,
    "every_steps": 0,
    "seed": 10_000,
    "options": {},
    "select": "auto",
    "test_seed": 50_000,
    "test_episodes": None,
}
#: metrics of baselines.evaluation.episode_metrics a run may select its best model by
SELECT_METRICS = (
    "mean_abs_y_e_m",
    "steady_abs_y_e_m",
    "cross_track_rms_m",
    "mean_abs_delta_s_m",
    "slot_distance_rms_m",
    "mean_return",
    "gate_cost",
)


def select_metrics(kind: str) -> tuple[str, ...]:
    """The metrics a run of ``kind`` may select its best model by (those defined for it: no
    formation error on one AUV, the gate cost for gates only)."""
    if kind == "leader_gate":
        return ("gate_cost", "mean_abs_delta_s_m", "mean_return")
    formation = ("mean_abs_delta_s_m", "slot_distance_rms_m")
    if RESIDUAL_BASE.get(kind, kind) == "pipeline":
        return tuple(m for m in SELECT_METRICS if m not in formation and m != "gate_cost")
    return tuple(m for m in SELECT_METRICS if m != "gate_cost")


def default_select_metric(kind: str) -> str:
    """The metric that picks a run's best model when ``eval.select`` is ``auto``."""
    if kind == "leader_gate":
        return "gate_cost"
    return "mean_abs_y_e_m" if RESIDUAL_BASE.get(kind, kind) == "pipeline" else "mean_abs_delta_s_m"


def algo_class(name: str) -> type:
    """The SB3 algorithm class of ``name`` (``"PPO"`` or ``"SAC"``, any case)."""
    key = str(name).upper()
    if key not in ALGOS:
        raise ValueError(f"algo.name must be one of {list(ALGOS)}, got {name!r}")
    import stable_baselines3 as sb3

    return getattr(sb3, key)


def package_versions(*modules: str) -> dict[str, str]:
    """Python's and the given packages' versions (plus auv_envs, gymnasium, numpy), saved with
    every run so that its results say what made them."""
    import importlib
    import platform

    out = {"python": platform.python_version()}
    for name in ("auv_envs", *modules, "gymnasium", "numpy"):
        out[name] = str(importlib.import_module(name).__version__)
    return out


def json_safe(v: Any) -> Any:
    """Plain JSON data for results files: NaN/inf become None, numpy scalars Python numbers."""
    if isinstance(v, Mapping):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def as_mapping(section: str, value: Any) -> dict[str, Any]:
    """``value`` (a mapping or None) as a dict; a clear error naming ``section`` otherwise."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"'{section}' must be a mapping, got {type(value).__name__}")
    return dict(value)


#: hyperparameters that may be a linear schedule, ``"lin_<start>"`` (RL Zoo's notation)
SCHEDULABLE = ("learning_rate", "clip_range")


def linear_schedule(text: str, key: str):
    """``"lin_3e-4"`` -> SB3 schedule ``progress_remaining -> 3e-4 * progress_remaining``
    (from the value at the start to 0 at the end of training); ``ValueError`` naming ``key``
    otherwise."""
    start = None
    if isinstance(text, str) and text.startswith("lin_"):
        try:
            start = float(text[4:])
        except ValueError:
            start = None
    if start is None or not math.isfinite(start) or start <= 0:
        raise ValueError(
            f"algo.hyperparameters.{key} must be a number or 'lin_<start>' (a linear decay to 0, "
            f"e.g. 'lin_3e-4'), got {text!r}"
        )
    return _Linear(start)


class _Linear:
    """A picklable linear schedule (SB3 saves the schedule with the model)."""

    def __init__(self, start: float):
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining


def _check_algo(algo: dict[str, Any]) -> None:
    cls = algo_class(algo["name"])
    params = set(inspect.signature(cls.__init__).parameters) - _RESERVED
    check_keys("algo.hyperparameters", algo["hyperparameters"], params)
    for key in SCHEDULABLE:
        if isinstance(algo["hyperparameters"].get(key), str):
            linear_schedule(algo["hyperparameters"][key], key)
    policy = algo["policy"]
    if not isinstance(policy, str) or policy not in cls.policy_aliases:
        raise ValueError(
            f"algo.policy must be one of {sorted(cls.policy_aliases)} for {cls.__name__}, "
            f"got {policy!r}"
        )
    policy_cls = cls.policy_aliases[policy]
    pol_params = set(inspect.signature(policy_cls.__init__).parameters)
    pol_params -= {"self", "observation_space", "action_space", "lr_schedule"}
    check_keys("algo.policy_kwargs", algo["policy_kwargs"], pol_params)
    act = algo["policy_kwargs"].get("activation_fn")
    if act is not None and act not in ACTIVATIONS:
        raise ValueError(
            f"algo.policy_kwargs.activation_fn must be one of {sorted(ACTIVATIONS)}, got {act!r}"
        )


def resolve_config(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The validated config with every default filled in (a new dict; ``raw`` is untouched)."""
    cfg = copy.deepcopy(dict(raw))
    trainer = cfg.get("trainer")
    if trainer in ("rllib", "mappo"):
        raise ValueError(
            f"this config says trainer: {trainer}, a train.train_{trainer} config: run "
            f"python -m train.train_{trainer} --config FILE --out DIR"
        )
    check_keys("top level", cfg, TOP_KEYS)
    for key in ("env", "algo"):
        if key not in cfg:
            raise ValueError(f"missing required section '{key}'")
    env = as_mapping("env", cfg["env"])
    check_keys("env", env, ENV_KEYS)
    kind = env.get("kind")
    if kind not in KINDS:
        raise ValueError(f"env.kind must be one of {list(KINDS)}, got {kind!r}")
    env["options"] = as_mapping("env.options", env.get("options"))
    if kind in SHARED_KINDS:
        env.setdefault("leader_variant", "paper")
        if env["leader_variant"] not in ("paper", "feedforward"):
            bad = env["leader_variant"]
            raise ValueError(f"env.leader_variant must be 'paper' or 'feedforward', got {bad!r}")
    elif "leader_variant" in env:
        raise ValueError(f"env.leader_variant applies to env.kind {' or '.join(SHARED_KINDS)} only")
    if kind == "leader_gate":
        from agents.learned_gate import GateSpec

        env["gate"] = as_mapping("env.gate", env.get("gate"))
        spec = GateSpec.from_mapping(env["gate"])
        timeout = float(check_env_options(kind, env["options"]).leader_timeout_s)
        hb = spec.max_interval_s
        if hb is not None and not 0.0 < hb < timeout:
            raise ValueError(
                f"env.gate.max_interval_s must be in (0, {timeout}) s, below the env's "
                f"leader_timeout_s (without a message for that long the followers take over), "
                f"got {hb!r}"
            )
    elif "gate" in env:
        raise ValueError("env.gate applies to env.kind leader_gate only")
    if "mirror_lanes" in env:
        if not isinstance(env["mirror_lanes"], bool):
            raise ValueError(f"env.mirror_lanes must be true or false, got {env['mirror_lanes']!r}")
        if env["mirror_lanes"] and kind != "formation_shared":
            raise ValueError("env.mirror_lanes applies to env.kind formation_shared only")
    check_env_options(kind, env["options"])
    if env.get("mixture") is not None:
        from baselines.vec_mixture import check_mixture

        env["mixture"] = check_mixture(env["mixture"])
        for k, entry in enumerate(env["mixture"]):
            if "residual" in entry["options"]:
                raise ValueError(
                    f"env.mixture[{k}].options.residual: the residual composition is part of "
                    f"the trained policy; set it in env.options.residual"
                )
            check_env_options(kind, {**env["options"], **entry["options"]},
                              f"env.mixture[{k}].options")  # fmt: skip
    algo = as_mapping("algo", cfg["algo"])
    check_keys("algo", algo, ALGO_KEYS)
    if "name" not in algo:
        raise ValueError("missing required key 'algo.name'")
    algo["name"] = str(algo["name"]).upper()
    algo.setdefault("policy", "MlpPolicy")
    algo["hyperparameters"] = as_mapping("algo.hyperparameters", algo.get("hyperparameters"))
    algo["policy_kwargs"] = as_mapping("algo.policy_kwargs", algo.get("policy_kwargs"))
    _check_algo(algo)
    out: dict[str, Any] = {"env": env, "algo": algo}
    for key, default in DEFAULTS.items():
        out[key] = cfg.get(key, default)
    out["total_timesteps"] = check_min_int("total_timesteps", out["total_timesteps"], 1)
    out["num_envs"] = check_min_int("num_envs", out["num_envs"], 1)
    out["seed"] = check_min_int("seed", out["seed"], 0)
    out["verbose"] = check_min_int("verbose", out["verbose"], 0)
    out["torch_threads"] = check_min_int("torch_threads", out["torch_threads"], 1)
    out["checkpoint_every_steps"] = check_min_int(
        "checkpoint_every_steps", out["checkpoint_every_steps"], 0
    )
    for key in ("normalize_reward", "normalize_observation", "tensorboard"):
        if not isinstance(out[key], bool):
            raise ValueError(f"{key} must be true or false, got {out[key]!r}")
    if out["max_wall_time_s"] is not None:
        out["max_wall_time_s"] = check_range(
            "max_wall_time_s", out["max_wall_time_s"], 1.0, 1e7, unit="s"
        )
    if not isinstance(out["device"], str):
        raise ValueError(f"device must be a string such as 'cpu', got {out['device']!r}")
    ev = as_mapping("eval", cfg.get("eval"))
    check_keys("eval", ev, EVAL_KEYS)
    ev = {**EVAL_DEFAULTS, **ev}
    ev["episodes"] = check_min_int("eval.episodes", ev["episodes"], 1)
    ev["every_steps"] = check_min_int("eval.every_steps", ev["every_steps"], 0)
    ev["seed"] = check_min_int("eval.seed", ev["seed"], 0)
    ev["options"] = as_mapping("eval.options", ev["options"])
    ev["test_seed"] = check_min_int("eval.test_seed", ev["test_seed"], 0)
    if ev["test_episodes"] is None:
        ev["test_episodes"] = ev["episodes"]
    ev["test_episodes"] = check_min_int("eval.test_episodes", ev["test_episodes"], 1)
    if ev["select"] == "auto":
        ev["select"] = default_select_metric(kind)
    ok = select_metrics(kind)
    if ev["select"] not in ok:
        raise ValueError(
            f"eval.select must be 'auto' or one of {list(ok)} for env.kind {kind!r}, "
            f"got {ev['select']!r}"
        )
    if "residual" in ev["options"]:
        raise ValueError(
            "eval.options.residual: the residual composition is part of the trained policy; "
            "set it in env.options.residual"
        )
    check_env_options(kind, {**env["options"], **ev["options"]}, "eval.options")
    out["eval"] = ev
    if env.get("mixture") is not None and out["num_envs"] < len(env["mixture"]):
        raise ValueError(
            f"num_envs ({out['num_envs']}) must be at least the number of env.mixture entries "
            f"({len(env['mixture'])})"
        )
    if cfg.get("pretrain") is not None:
        if env.get("mixture") is not None:
            raise ValueError("pretrain: behaviour cloning flies one env, not an env.mixture")
        spec = PretrainSpec.from_mapping(cfg["pretrain"])
        spec.check_run(out)
        out["pretrain"] = spec.as_dict()
    return out


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read, override (top-level keys, e.g. from the command line) and resolve a config file."""
    raw = load_yaml(path)
    for key, value in (overrides or {}).items():
        if value is not None:
            raw[key] = value
    return resolve_config(raw)


#: sections of the config whose keys are fixed (deeper sections are checked by resolve_config)
_SECTION_KEYS = {"env": ENV_KEYS, "algo": ALGO_KEYS, "eval": EVAL_KEYS, "pretrain": PRETRAIN_KEYS}
_OPEN_SECTIONS = {
    "env.options",
    "env.gate",
    "algo.hyperparameters",
    "algo.policy_kwargs",
    "eval.options",
}


def apply_overrides(raw: Mapping[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A copy of the raw config ``raw`` with every ``"dotted.key=VALUE"`` of ``overrides`` set
    in order (intermediate sections created as needed). The top two levels are checked here;
    deeper keys (env options, hyperparameters, policy kwargs) by :func:`resolve_config`, whose
    errors name the section, the unknown key and the accepted ones
    (:func:`baselines.config_files.apply_overrides`)."""
    return config_files.apply_overrides(raw, overrides, TOP_KEYS, _SECTION_KEYS, _OPEN_SECTIONS)
