"""Train a Stable-Baselines3 agent (PPO or SAC) on an auv_envs task and compare it with the paper.

The YAML config (``train/configs/*.yaml``, keys: :mod:`train.config`) names the env kind
(``pipeline``: PipelineFollowing-v0; ``formation_follower``: FormationFollower-v0;
``formation_shared``: the formation with one policy shared by all followers), its options, the
algorithm with its hyperparameters, the budget and the evaluation. Any key can be overridden
from the command line with ``--set dotted.key=VALUE`` (repeatable, VALUE read as YAML). The
whole config, the overrides, the device and the optional dependencies are checked before
anything is written. Writes into ``--out``:

* ``config.yaml``: the resolved config as run (defaults and overrides filled in, the device
  it actually runs on);
* ``model.zip``: the trained SB3 model (``agents.TrainedPolicy.load(out, env)`` acts with it);
* ``checkpoints/model_<steps>.zip`` every ``checkpoint_every_steps`` transitions and at the end
  (with ``vecnormalize_<steps>.pkl`` and, for SAC, the latest ``replay_buffer_<steps>.pkl``);
  ``--resume`` continues the run of ``--out`` from the newest one with its saved config (the
  step counter, learning-rate schedule and logs carry on; the environments restart from fresh
  episodes, so a resumed run is not bit-identical to an uninterrupted one). Ctrl-C saves a
  checkpoint before it stops;
* ``tensorboard/``: SB3's logger (``tensorboard --logdir OUT/tensorboard``): losses, entropy,
  KL and clip fraction (PPO), actor/critic losses and the entropy coefficient (SAC), episode
  returns, the env's reward terms (``env/reward_term/<name>``, weighted, mean per step) and
  errors (``env/abs_cross_track_error_m``, ...), the periodic and the final evaluations
  (``eval/...``, at the step they were made); written out completely at the end (SB3 writes
  at each rollout; the last update's losses and the final evaluation are flushed after it);
* ``train_log.csv``: every training episode's return and length over timesteps;
* ``eval_log.csv``: the periodic evaluations (``eval.every_steps``, and one of the final model)
  on the validation episodes (seeds ``eval.seed + i``, never used for training);
* ``vecnormalize.pkl`` / ``best_vecnormalize.pkl`` (``normalize_observation: true`` only): the
  observation statistics of the final / the best model, read by ``TrainedPolicy.load``;
* ``best_model.zip`` and ``best.json``: the model of the best periodic evaluation by
  ``eval.select`` (default: mean |y_e| for one AUV, mean |Delta s| for the formation), its step
  count and validation metrics: PPO can degrade late in training, the best model is kept;
* ``eval.json``: the final model (``trained``), the best one (``trained_best``) and the analytic
  controller (both speed laws) on the same *test* episodes (seeds ``eval.test_seed + i``, held
  out from both training and selection): mean return, mean/max |y_e|, mean |Delta s|
  (formation), bits per second, lost share, settling; plus training time and versions;
* ``learning_curve.png``.

SB3 trains whole rollouts (``n_steps x num_envs`` transitions for PPO), so it stops at the
first multiple of the rollout past ``total_timesteps``; the program says so in one line when
that is more (``total_timesteps 20000 rounds up to 24576 (12 rollouts of 2048 x 1 envs)``).

Examples::

    python -m train.train_sb3 --config train/configs/ppo_pipeline.yaml --out runs/my_ppo_pipeline
    python -m train.train_sb3 --config train/configs/ppo_pipeline.yaml --out runs/ppo_512 \\
        --set algo.hyperparameters.n_steps=512 --set env.options.pipeline=s_curve
    python -m train.train_sb3 --out runs/my_ppo_pipeline --resume --total-timesteps 5000000
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.trained import load_obs_normalizer, obs_stats_path, policy_of
from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.config_files import load_yaml, save_yaml
from baselines.env_factory import make_eval_task, make_train_env
from baselines.evaluation import episode_metrics, run_episodes
from train.config import (
    ACTIVATIONS,
    CONFIG_DIR,
    SCHEDULABLE,
    algo_class,
    apply_overrides,
    json_safe,
    linear_schedule,
    package_versions,
    resolve_config,
    resolve_device,
)

__all__ = [
    "Plan",
    "budget_note",
    "evaluate_policies",
    "flush_logs",
    "main",
    "parse_args",
    "prepare",
    "rounded_budget",
    "train",
]

DEFAULT_CONFIG = CONFIG_DIR / "ppo_pipeline.yaml"
#: config keys a resumed run may change (the rest would make it a different run)
RESUME_KEYS = (
    "total_timesteps",
    "device",
    "verbose",
    "checkpoint_every_steps",
    "tensorboard",
    "torch_threads",
    "eval",
    "max_wall_time_s",
)
#: what a folder holds when it already has a training run
RUN_FILES = ("config.yaml", "model.zip", "checkpoints")
TB_INSTALL = 'pip install -e ".[train]"'


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m train.train_sb3",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--config", type=Path, default=None,
                   help="YAML training config; None: train/configs/ppo_pipeline.yaml, or with "
                        "--resume the one saved in --out")  # fmt: skip
    p.add_argument("--out", type=Path, required=True,
                   help="output directory (created once the config is valid)")  # fmt: skip
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, dotted (algo.hyperparameters.n_steps=512, "
                        "env.options.pipeline=s_curve), VALUE as YAML; repeatable")  # fmt: skip
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its newest checkpoint, with its saved "
                        f"config (may change: {', '.join(RESUME_KEYS)})")  # fmt: skip
    p.add_argument("--overwrite", action="store_true",
                   help="replace a training run already in --out (its checkpoints and "
                        "TensorBoard logs are deleted)")  # fmt: skip
    p.add_argument("--total-timesteps", type=int, default=None, help="override total_timesteps")
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--num-envs", type=int, default=None,
                   help="override num_envs (scenarios for formation_shared)")  # fmt: skip
    p.add_argument("--device", default=None,
                   help="override device: auto, cpu, cuda, cuda:N, mps (config default: cpu); "
                        "an error if torch cannot use it here")  # fmt: skip
    p.add_argument("--eval-episodes", type=int, default=None, help="override eval.episodes")
    p.add_argument("--no-progress-bar", action="store_true",
                   help="plain logging instead of SB3's progress bar")  # fmt: skip
    return p.parse_args(argv)


def progress_bar_available() -> bool:
    """SB3's progress bar needs both tqdm and rich."""
    return all(importlib.util.find_spec(m) is not None for m in ("tqdm", "rich"))


def _policy_kwargs(raw: dict[str, Any]) -> dict[str, Any]:
    kw = dict(raw)
    if "activation_fn" in kw:
        import torch

        kw["activation_fn"] = getattr(torch.nn, ACTIVATIONS[kw["activation_fn"]])
    return kw


def _return_agents(kind: str, task) -> np.ndarray | None:
    """Agents whose returns count: the learned followers of ``formation_shared``, else all."""
    if kind in ("formation_shared", "formation_residual", "leader_gate"):
        return np.arange(1, task.n_agents)
    return None


def reference_policies(kind: str, task) -> dict[str, Any]:
    """The analytic policies a run of ``kind`` is compared with on its evaluation task: both
    speed laws; for ``leader_gate`` the feed-forward law broadcasting whenever the env lets it
    and the event-triggered broadcast (``analytic_event``, 5 cm, heartbeat 5 s)."""
    from agents import AnalyticPolicy

    refs: dict[str, Any] = {}
    if kind == "leader_gate":
        from agents import EventTriggerPolicy

        refs["analytic_feedforward"] = AnalyticPolicy(task, variant="feedforward")
        refs["analytic_event"] = EventTriggerPolicy(
            task, variant="feedforward", threshold_m=0.05, max_interval_s=5.0
        )
        return refs
    for variant in ("paper", "feedforward"):
        refs[f"analytic_{variant}"] = AnalyticPolicy(task, variant=variant)
    return refs


def policy_metrics(cfg: dict[str, Any], task, policy, seeds) -> dict[str, Any]:
    """The figures of merit (:func:`baselines.evaluation.episode_metrics`, plus ``gate_cost`` for a
    gate) of ``policy`` on one episode per sub-env of ``task`` from ``seeds``; the returns are
    those of the agents the config's kind learns."""
    ro = run_episodes(task, policy, seeds)
    return add_gate_cost(cfg, episode_metrics(ro, _return_agents(cfg["env"]["kind"], task)))


def reference_metrics(cfg: dict[str, Any], task=None) -> dict[str, dict[str, Any]]:
    """The analytic policies' metrics (:func:`reference_policies`) on the config's validation
    episodes (``eval.seed + i``, one per sub-env of ``task``, built when None)."""
    kind, ev = cfg["env"]["kind"], cfg["eval"]
    if task is None:
        task = make_eval_task(kind, ev["episodes"], {**cfg["env"]["options"], **ev["options"]})
    seeds = ev["seed"] + np.arange(task.num_envs)
    return {
        name: policy_metrics(cfg, task, pol, seeds)
        for name, pol in reference_policies(kind, task).items()
    }


def add_gate_cost(cfg: dict[str, Any], metrics: dict[str, Any]) -> dict[str, Any]:
    """``leader_gate`` runs: ``gate_cost``, the mean per-step cost the gate was trained against
    (:func:`agents.learned_gate.gate_cost`), from the formation error and the bits sent."""
    if cfg["env"]["kind"] == "leader_gate":
        from agents.learned_gate import gate_cost

        metrics["gate_cost"] = gate_cost(cfg, metrics)
    return metrics


def evaluate_policies(
    cfg: dict[str, Any],
    model,
    analytic: bool = True,
    task=None,
    seed: int | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """Metrics of the model (``"trained"``), of the ``extra`` ``(model, obs_normalizer)`` by name
    and of the analytic
    controller (:func:`reference_policies`) on the config's seeded episodes (``seed + i``;
    default ``eval.seed``, the validation episodes; one per sub-env of ``task``)."""
    kind, ev = cfg["env"]["kind"], cfg["eval"]
    if task is None:
        task = make_eval_task(kind, ev["episodes"], {**cfg["env"]["options"], **ev["options"]})
    seeds = (ev["seed"] if seed is None else seed) + np.arange(task.num_envs)
    policies: dict[str, Any] = {"trained": policy_of(model, task, cfg)}
    for name, (other, norm) in (extra or {}).items():
        policies[name] = policy_of(other, task, cfg, norm)
    if analytic:
        policies.update(reference_policies(kind, task))
    return {name: policy_metrics(cfg, task, pol, seeds) for name, pol in policies.items()}


def _versions() -> dict[str, str]:
    return package_versions("stable_baselines3", "torch")


@dataclass
class Plan:
    """A validated training run: everything checked, nothing written yet."""

    cfg: dict[str, Any]
    out: Path
    resume: Any = None  #: the train.callbacks.Checkpoint to continue from (None: a new run)
    overwrite: bool = False
    progress_bar: bool = True
    command: str = ""


def _flag_overrides(args: argparse.Namespace) -> list[tuple[list[str], Any]]:
    """The dedicated flags as (dotted key, value) pairs, applied after ``--set``."""
    flags = [
        (["total_timesteps"], args.total_timesteps),
        (["seed"], args.seed),
        (["num_envs"], args.num_envs),
        (["device"], args.device),
        (["eval", "episodes"], args.eval_episodes),
    ]
    return [(k, v) for k, v in flags if v is not None]


def _check_resume_keys(keys: list[str]) -> None:
    bad = sorted({k for k in keys if k not in RESUME_KEYS})
    if bad:
        raise ValueError(
            f"--resume keeps the run's config: cannot change {bad}; accepted on resume: "
            f"{list(RESUME_KEYS)}"
        )


def _raw_config(args: argparse.Namespace):
    """The raw config of the run (the file, or the run's saved one on --resume) and the
    checkpoint to resume from."""
    from train.callbacks import latest_checkpoint

    out = check_out_dir(args.out)
    if not args.resume:
        existing = [name for name in RUN_FILES if (out / name).exists()]
        if existing and not args.overwrite:
            raise ValueError(
                f"--out {out} already holds a training run ({', '.join(existing)}): continue "
                "it with --resume, replace it with --overwrite, or choose another --out"
            )
        return load_yaml(args.config or DEFAULT_CONFIG), None
    if args.config is not None or args.overwrite:
        raise ValueError("--resume continues with the config saved in --out: leave out "
                         "--config and --overwrite")  # fmt: skip
    if not (out / "config.yaml").is_file():
        raise ValueError(f"--resume: {out} holds no training run (no config.yaml)")
    ckpt = latest_checkpoint(out / "checkpoints")
    if ckpt is None:
        raise ValueError(
            f"--resume: no checkpoint in {out / 'checkpoints'} (model_<steps>.zip) to resume from"
        )
    return load_yaml(out / "config.yaml"), ckpt


def prepare(args: argparse.Namespace, argv: list[str] | None = None) -> Plan:
    """Validate everything of a run (config file, ``--set`` overrides, flags, device, optional
    dependencies, the output folder, the checkpoint to resume from); writes nothing. Raises
    ``ValueError`` (or ``FileNotFoundError``, ``yaml.YAMLError``) naming the mistake."""
    raw, ckpt = _raw_config(args)
    flags = _flag_overrides(args)
    if ckpt is not None:
        keys = [o.partition("=")[0].split(".")[0].strip() for o in args.overrides]
        _check_resume_keys(keys + [k[0] for k, _ in flags])
    raw = apply_overrides(raw, args.overrides)
    for keys, value in flags:
        node = raw
        for part in keys[:-1]:
            node[part] = dict(node[part]) if isinstance(node.get(part), dict) else {}
            node = node[part]
        node[keys[-1]] = value
    cfg = resolve_config(raw)
    cfg["device"] = resolve_device(cfg["device"])
    if cfg["tensorboard"] and importlib.util.find_spec("tensorboard") is None:
        raise ValueError(
            "TensorBoard logging (config key tensorboard: true) needs the optional dependency "
            f"'tensorboard': {TB_INSTALL}; or turn it off with --set tensorboard=false"
        )
    if ckpt is not None and ckpt.steps >= cfg["total_timesteps"]:
        raise ValueError(
            f"--resume: the run already has {ckpt.steps} steps of total_timesteps "
            f"{cfg['total_timesteps']}: raise it (--total-timesteps N) to train on"
        )
    pb = progress_bar_available() and not args.no_progress_bar
    if not pb and not args.no_progress_bar:
        print("(tqdm and rich not both installed: no progress bar; pip install rich)")
    command = shlex.join(
        ["python", "-m", "train.train_sb3", *(sys.argv[1:] if argv is None else argv)]
    )
    return Plan(cfg, Path(args.out), ckpt, bool(args.overwrite), pb, command)


def _build_model(cfg: dict[str, Any], venv, ckpt):
    """A new SB3 model of the config, or the checkpoint's loaded onto ``venv``; SB3's own
    rejections of hyperparameter values become ``ValueError`` naming the section."""
    algo = cfg["algo"]
    cls = algo_class(algo["name"])
    if ckpt is not None:
        model = cls.load(str(ckpt.model), env=venv, device=cfg["device"])
        if ckpt.replay_buffer is not None and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(ckpt.replay_buffer)
        return model
    hyper = dict(algo["hyperparameters"])
    for key in SCHEDULABLE:
        if isinstance(hyper.get(key), str):
            hyper[key] = linear_schedule(hyper[key], key)
    try:
        return cls(
            algo["policy"],
            venv,
            policy_kwargs=_policy_kwargs(algo["policy_kwargs"]),
            seed=cfg["seed"],
            device=cfg["device"],
            verbose=cfg["verbose"],
            **hyper,
        )
    except (AssertionError, TypeError, ValueError) as e:
        raise ValueError(
            f"algo.hyperparameters / policy_kwargs rejected by {cls.__name__}: {e}"
        ) from None


def _make_logger(cfg: dict[str, Any], out: Path):
    """SB3's logger: TensorBoard files in ``out/tensorboard`` (config ``tensorboard``) and,
    with ``verbose`` >= 1, its tables on stdout."""
    from stable_baselines3.common.logger import HumanOutputFormat, Logger, TensorBoardOutputFormat

    formats = [HumanOutputFormat(sys.stdout)] if cfg["verbose"] >= 1 else []
    folder = None
    if cfg["tensorboard"]:
        folder = out / "tensorboard"
        formats.append(TensorBoardOutputFormat(str(folder)))
    return Logger(None if folder is None else str(folder), formats)


def _build_env(cfg: dict[str, Any], ckpt):
    """The training VecEnv (a resumed run restores its reward-normalisation statistics and
    starts from fresh episodes seeded ``seed + steps``)."""
    env, algo = cfg["env"], cfg["algo"]
    seed = cfg["seed"] + (ckpt.steps if ckpt is not None else 0)
    venv = make_train_env(
        env["kind"],
        cfg["num_envs"],
        env["options"],
        seed,
        env.get("leader_variant", "paper"),
        normalize_reward=cfg["normalize_reward"],
        gamma=float(algo["hyperparameters"].get("gamma", 0.99)),
        gate=env.get("gate"),
        normalize_observation=cfg["normalize_observation"],
        mirror_lanes=bool(env.get("mirror_lanes", False)),
        mixture=env.get("mixture"),
    )
    normalized = cfg["normalize_reward"] or cfg["normalize_observation"]
    if ckpt is not None and ckpt.vecnormalize is not None and normalized:
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize.load(str(ckpt.vecnormalize), venv.venv)
        venv.training = True
    return venv


def _clear_run(out: Path) -> None:
    """--overwrite: remove the previous run's checkpoints, best model and TensorBoard logs (a
    stale best model must never stand for the new run)."""
    import shutil

    for name in ("checkpoints", "tensorboard"):
        if (out / name).is_dir():
            shutil.rmtree(out / name)
    for model in ("model.zip", "best_model.zip"):
        obs_stats_path(out / model).unlink(missing_ok=True)
    for name in ("best_model.zip", "best.json"):
        (out / name).unlink(missing_ok=True)


def rollout_steps(model) -> tuple[int, int] | None:
    """``(steps per env, envs)`` of one SB3 rollout: ``n_steps`` for PPO, ``train_freq`` in steps
    for SAC; None when a rollout's length is not fixed (``train_freq`` in episodes)."""
    n_envs = int(model.n_envs)
    if hasattr(model, "n_steps"):
        return int(model.n_steps), n_envs
    freq = getattr(model, "train_freq", None)
    unit = getattr(getattr(freq, "unit", None), "value", None)
    if freq is not None and unit == "step":
        return int(freq.frequency), n_envs
    return None


def rounded_budget(total: int, start: int, per_env: int, n_envs: int) -> tuple[int, int]:
    """``(steps SB3 trains to, rollouts)``: SB3 collects whole rollouts of ``per_env * n_envs``
    transitions until it has ``total``, starting at ``start``, so it stops at the first
    multiple of the rollout past ``total``."""
    size = per_env * n_envs
    rollouts = -(-(total - start) // size)
    return start + rollouts * size, rollouts


def budget_note(cfg: dict[str, Any], model, start: int) -> str | None:
    """One line when SB3 will train past ``total_timesteps`` (whole rollouts), e.g.
    ``total_timesteps 20000 rounds up to 24576 (12 rollouts of 2048 x 1 envs)``; None when the
    budget is a whole number of rollouts or a rollout has no fixed length."""
    size = rollout_steps(model)
    if size is None:
        return None
    total = int(cfg["total_timesteps"])
    end, rollouts = rounded_budget(total, start, *size)
    if end == total:
        return None
    return (
        f"total_timesteps {total} rounds up to {end} ({rollouts} rollouts of {size[0]} x "
        f"{size[1]} envs{f', from {start}' if start else ''}): SB3 trains whole rollouts"
    )


def flush_logs(model) -> None:
    """Write what SB3's logger holds and has not written (the last update's ``train/*`` and the
    final evaluation's ``eval/*``, which SB3 records after its last dump), with the mean
    episode return and length of its episode buffer (``rollout/*``), at the final step; the
    TensorBoard files are complete once the logger is closed."""
    logger = model.logger
    buf = list(getattr(model, "ep_info_buffer", None) or [])
    if buf:
        logger.record("rollout/ep_rew_mean", float(np.mean([e["r"] for e in buf])))
        logger.record("rollout/ep_len_mean", float(np.mean([e["l"] for e in buf])))
    if logger.name_to_value:
        logger.dump(int(model.num_timesteps))


class TrainingInterrupted(Exception):
    """Ctrl-C during training; a checkpoint was saved (``checkpoint``: its step count)."""

    def __init__(self, steps: int, out: Path):
        super().__init__(steps, out)
        self.steps, self.out = steps, out


def train(plan: Plan) -> dict[str, Any]:
    """Train per the validated ``plan`` (:func:`prepare`), write everything into ``plan.out``;
    returns eval.json. The envs and the model are built before the first file is written."""
    from stable_baselines3.common.utils import set_random_seed

    from train.callbacks import (
        CheckpointCallback,
        EnvTermsCallback,
        EpisodeLogCallback,
        PeriodicEvalCallback,
        WallTimeCallback,
    )
    from train.plots import plot_learning_curve

    cfg, out, ckpt = plan.cfg, plan.out, plan.resume
    env, algo, ev = cfg["env"], cfg["algo"], cfg["eval"]
    seed = cfg["seed"]
    import torch

    torch.set_num_threads(cfg["torch_threads"])
    t_start = time.perf_counter()  # max_wall_time_s counts the warm start too
    set_random_seed(seed + (ckpt.steps if ckpt is not None else 0))
    venv = _build_env(cfg, ckpt)
    model = _build_model(cfg, venv, ckpt)
    eval_task = make_eval_task(env["kind"], ev["episodes"], {**env["options"], **ev["options"]})
    # ---- validated: from here on files are written
    out.mkdir(parents=True, exist_ok=True)
    if plan.overwrite:
        _clear_run(out)
    save_yaml(cfg, out / "config.yaml")
    model.set_logger(_make_logger(cfg, out))
    warm = None
    if cfg.get("pretrain") is not None and ckpt is None:
        from train.pretrain import PretrainSpec, pretrain

        print("behaviour cloning from the analytic law (pretrain) ...", flush=True)
        warm = pretrain(model, venv, PretrainSpec(**cfg["pretrain"]), seed)
        # the cloned policy on the validation episodes: the first candidate for best model (PPO's
        # models must beat it to replace it)
        warm["validation"] = evaluate_policies(cfg, model, analytic=False, task=eval_task)[
            "trained"
        ]
        _save_best(out, model, warm["validation"], ev["select"])
        (out / "pretrain.json").write_text(json.dumps(json_safe(warm), indent=2))
        print(
            f"pretrain: held-out action MSE to the expert {warm['heldout_mse_before']:.4f} -> "
            f"{warm['heldout_mse_after']:.4f} (constant prediction "
            f"{warm['heldout_mse_constant']:.4f}) in {warm['wall_time_s']:.1f} s; validation "
            f"mean |y_e| {warm['validation']['mean_abs_y_e_m']:.4f} m (the best model so far)",
            flush=True,
        )
    resumed = ckpt is not None
    prior = None if warm is None else warm["validation"]
    episodes_cb = EpisodeLogCallback(out / "train_log.csv", append=resumed)
    periodic = PeriodicEvalCallback(
        out / "eval_log.csv",
        ev["every_steps"],
        lambda m: evaluate_policies(cfg, m, analytic=False, task=eval_task)["trained"],
        append=resumed,
        select=ev["select"],
        on_best=lambda m, metrics: _save_best(out, m, metrics, ev["select"]),
        best=(_previous_best(out) or {}).get("validation") if resumed else prior,
    )
    checkpoints = CheckpointCallback(out / "checkpoints", cfg["checkpoint_every_steps"])
    callbacks = [episodes_cb, periodic, EnvTermsCallback(venv), checkpoints]
    clock = None
    if cfg.get("max_wall_time_s") is not None:
        clock = WallTimeCallback(cfg["max_wall_time_s"], start=t_start)
        callbacks.append(clock)
    start = int(model.num_timesteps)
    what = f"resuming at {start} steps" if resumed else "training"
    print(
        f"{what} {algo['name']} on {env['kind']} ({venv.num_envs} env slots) to "
        f"{cfg['total_timesteps']} steps, seed {seed}, device {cfg['device']}",
        flush=True,
    )
    note = budget_note(cfg, model, start)
    if note is not None:
        print(note, flush=True)
    t0 = time.perf_counter()
    try:
        model.learn(
            cfg["total_timesteps"] - start,
            callback=callbacks,
            progress_bar=plan.progress_bar,
            reset_num_timesteps=not resumed,
        )
    except KeyboardInterrupt:
        checkpoints.save(model)
        flush_logs(model)
        model.logger.close()
        raise TrainingInterrupted(int(model.num_timesteps), out) from None
    wall = time.perf_counter() - t0
    checkpoints.save(model)  # the final state (replaces one saved at the same step count)
    model.save(out / "model.zip")
    _save_obs_stats(model, obs_stats_path(out / "model.zip"))
    if periodic.last_eval_steps != int(model.num_timesteps):
        periodic.evaluate_now()  # the final model competes for best too
    if not (out / "best_model.zip").is_file():  # no finite value of the metric: keep the last
        _save_best(out, model, periodic.rows[-1] if periodic.rows else {}, ev["select"])
    flush_logs(model)
    model.logger.close()
    venv.close()
    t1 = time.perf_counter()
    steps = int(model.num_timesteps) - start
    best = _previous_best(out)
    best_model = algo_class(algo["name"]).load(str(out / "best_model.zip"), device=cfg["device"])
    best_obs = load_obs_normalizer(out / "best_model.zip")  # None without normalisation
    test_task = make_eval_task(
        env["kind"], ev["test_episodes"], {**env["options"], **ev["options"]}
    )
    result: dict[str, Any] = {
        "kind": env["kind"],
        "algo": algo["name"],
        "timesteps": int(model.num_timesteps),
        "episodes": ev["test_episodes"],
        "seeds": (ev["test_seed"] + np.arange(ev["test_episodes"])).tolist(),
        "validation_seeds": (ev["seed"] + np.arange(ev["episodes"])).tolist(),
        "eval_options": {**env["options"], **ev["options"]},
        "best": best,
        "policies": evaluate_policies(
            cfg,
            model,
            task=test_task,
            seed=ev["test_seed"],
            extra={"trained_best": (best_model, best_obs)},
        ),
        # the analytic law on the validation episodes: the reference of eval_log.csv's curve
        "validation_reference": reference_metrics(cfg, eval_task),
    }
    result["training"] = {
        "wall_time_s": wall,
        "steps_per_s": steps / wall if wall > 0 else None,
        "resumed_from_steps": ckpt.steps if resumed else None,
        "train_episodes": episodes_cb.n_episodes,
        "eval_wall_time_s": time.perf_counter() - t1,
        "versions": _versions(),
        "device": cfg["device"],
        "command": plan.command,
        "stopped_by_wall_time": bool(clock is not None and clock.stopped),
        "pretrain": warm,
    }
    (out / "eval.json").write_text(json.dumps(json_safe(result), indent=2))
    plot_learning_curve(
        out / "train_log.csv",
        out / "eval_log.csv",
        result,
        out / "learning_curve.png",
        title=f"{algo['name']} on {env['kind']} (seed {seed})",
    )
    return result


def _save_best(out: Path, model, metrics: dict[str, Any], select: str) -> None:
    """Keep ``model`` as ``best_model.zip`` with ``best.json`` (its step count and validation
    metrics) and, with observation normalisation, its statistics (``best_vecnormalize.pkl``)."""
    model.save(out / "best_model.zip")
    _save_obs_stats(model, obs_stats_path(out / "best_model.zip"))
    best = {"timesteps": int(model.num_timesteps), "select": select,
            "value": metrics.get(select), "validation": metrics}  # fmt: skip
    (out / "best.json").write_text(json.dumps(json_safe(best), indent=2))


def _save_obs_stats(model, path: Path) -> None:
    """The observation statistics the model acts with, when it was trained on normalised
    observations (read back by ``agents.TrainedPolicy.load``)."""
    vn = model.get_vec_normalize_env()
    if vn is not None and vn.norm_obs:
        vn.save(str(path))


def _previous_best(out: Path) -> dict[str, Any] | None:
    """best.json of the run in ``out`` (None when there is none)."""
    path = out / "best.json"
    return json.loads(path.read_text()) if path.is_file() else None


def summary(result: dict[str, Any]) -> str:
    """A few lines comparing the policies of ``eval.json``."""
    tr = result["training"]
    lines = [
        f"trained {result['timesteps']} steps in {tr['wall_time_s']:.1f} s "
        f"({tr['steps_per_s']:.0f} steps/s, {tr['train_episodes']} training episodes); "
        f"evaluation on {result['episodes']} held-out test episodes (seeds "
        f"{result['seeds'][0]}..{result['seeds'][-1]}); best model (trained_best): "
        f"{result['best']['timesteps']} steps, by validation {result['best']['select']}:"
    ]
    for name, m in result["policies"].items():
        ds = m["mean_abs_delta_s_m"]
        ds_txt = "" if ds is None or not math.isfinite(ds) else f", mean |Delta s| {ds:.4f} m"
        bits = m.get("bits_per_s")
        if bits is not None and math.isfinite(bits):
            ds_txt += f", {bits:.1f} bit/s"
        lines.append(
            f"  {name:>22}: return {m['mean_return']:9.2f}, mean |y_e| "
            f"{m['mean_abs_y_e_m']:.4f} m, max |y_e| {m['max_abs_y_e_m']:.2f} m{ds_txt}, "
            f"lost {m['lost_frac']:.0%}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """The command line; user mistakes raise (``python -m`` prints them through
    :func:`baselines.cli.run_main` as one ``error: ...`` line, exit status 2)."""
    args = parse_args(argv)
    plan = prepare(args, argv)
    try:
        result = train(plan)
    except TrainingInterrupted as e:
        print(f"\ninterrupted at {e.steps} steps; checkpoint saved in {e.out / 'checkpoints'}; "
              f"continue with: python -m train.train_sb3 --out {e.out} --resume")  # fmt: skip
        return 130
    print(summary(result))
    written = ["model.zip", "best_model.zip", "best.json", "config.yaml", "checkpoints/",
               "train_log.csv", "eval_log.csv", "eval.json", "learning_curve.png"]  # fmt: skip
    if plan.cfg["tensorboard"]:
        written.append("tensorboard/")
    print(f"wrote {', '.join(written)} to {plan.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
