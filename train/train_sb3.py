"""Train a Stable-Baselines3 agent (PPO or SAC) on an auv_envs task and compare it with the paper.

The YAML config (``train/configs/*.yaml``, keys: :mod:`train.config`) names the env kind
(``pipeline``: PipelineFollowing-v0; ``formation_follower``: FormationFollower-v0;
``formation_shared``: the formation with one policy shared by all followers), its options, the
algorithm with its hyperparameters, the budget and the evaluation. Writes into ``--out``:

* ``model.zip``: the trained SB3 model (``agents.TrainedPolicy.load(out, env)`` acts with it);
* ``config.yaml``: the resolved config (defaults and command-line overrides filled in);
* ``train_log.csv``: every training episode's return and length over timesteps;
* ``eval_log.csv``: the periodic evaluations (``eval.every_steps``);
* ``eval.json``: the trained policy and the analytic controller (both speed laws) on the same
  seeded evaluation episodes: mean return, mean/max |y_e|, mean |Delta s| (formation), lost
  share, settling; plus training time and versions;
* ``learning_curve.png``.

Example::

    python -m train.train_sb3 --config train/configs/ppo_pipeline.yaml --out runs/ppo_pipeline
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.config_files import save_yaml
from train.config import ACTIVATIONS, CONFIG_DIR, algo_class, load_config
from train.envs import make_eval_task, make_train_env
from train.evaluation import episode_metrics, run_episodes

__all__ = ["evaluate_policies", "main", "parse_args", "train"]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m train.train_sb3",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "ppo_pipeline.yaml",
                   help="YAML training config")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--total-timesteps", type=int, default=None, help="override total_timesteps")
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--num-envs", type=int, default=None,
                   help="override num_envs (scenarios for formation_shared)")  # fmt: skip
    p.add_argument("--device", default=None, help="override device (default in config: cpu)")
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


def _json_safe(v: Any) -> Any:
    """Plain JSON data: NaN/inf become None, numpy scalars floats."""
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _return_agents(kind: str, task) -> np.ndarray | None:
    """Agents whose returns count: the learned followers of ``formation_shared``, else all."""
    if kind == "formation_shared":
        return np.arange(1, task.n_agents)
    return None


def evaluate_policies(
    cfg: dict[str, Any], model, analytic: bool = True, task=None
) -> dict[str, dict[str, Any]]:
    """Metrics of the model (``"trained"``) and of the analytic controller
    (``"analytic_paper"``, ``"analytic_feedforward"``) on the config's seeded episodes."""
    from agents import AnalyticPolicy
    from agents.trained import TrainedPolicy

    kind, ev = cfg["env"]["kind"], cfg["eval"]
    if task is None:
        task = make_eval_task(kind, ev["episodes"], {**cfg["env"]["options"], **ev["options"]})
    seeds = ev["seed"] + np.arange(ev["episodes"])
    policies: dict[str, Any] = {"trained": TrainedPolicy(model, task, cfg)}
    if analytic:
        for variant in ("paper", "feedforward"):
            policies[f"analytic_{variant}"] = AnalyticPolicy(task, variant=variant)
    agents = _return_agents(kind, task)
    return {
        name: episode_metrics(run_episodes(task, pol, seeds), agents)
        for name, pol in policies.items()
    }


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import auv_envs

    return {
        "python": platform.python_version(),
        "auv_envs": auv_envs.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
    }


def train(cfg: dict[str, Any], out: Path, progress_bar: bool = True) -> dict[str, Any]:
    """Train per the resolved config ``cfg``, write everything into ``out``; returns eval.json."""
    from stable_baselines3.common.utils import set_random_seed

    from train.callbacks import EpisodeLogCallback, PeriodicEvalCallback
    from train.plots import plot_learning_curve

    out.mkdir(parents=True, exist_ok=True)
    save_yaml(cfg, out / "config.yaml")
    env, algo, ev = cfg["env"], cfg["algo"], cfg["eval"]
    seed = cfg["seed"]
    import torch

    torch.set_num_threads(cfg["torch_threads"])
    set_random_seed(seed)
    venv = make_train_env(
        env["kind"],
        cfg["num_envs"],
        env["options"],
        seed,
        env.get("leader_variant", "paper"),
        normalize_reward=cfg["normalize_reward"],
        gamma=float(algo["hyperparameters"].get("gamma", 0.99)),
    )
    cls = algo_class(algo["name"])
    model = cls(
        algo["policy"],
        venv,
        policy_kwargs=_policy_kwargs(algo["policy_kwargs"]),
        seed=seed,
        device=cfg["device"],
        verbose=cfg["verbose"],
        **algo["hyperparameters"],
    )
    eval_task = make_eval_task(env["kind"], ev["episodes"], {**env["options"], **ev["options"]})
    episodes_cb = EpisodeLogCallback(out / "train_log.csv")
    periodic = PeriodicEvalCallback(
        out / "eval_log.csv",
        ev["every_steps"],
        lambda m: evaluate_policies(cfg, m, analytic=False, task=eval_task)["trained"],
    )
    print(
        f"training {algo['name']} on {env['kind']} ({venv.num_envs} env slots) for "
        f"{cfg['total_timesteps']} steps, seed {seed}, device {cfg['device']}",
        flush=True,
    )
    t0 = time.perf_counter()
    model.learn(cfg["total_timesteps"], callback=[episodes_cb, periodic], progress_bar=progress_bar)
    wall = time.perf_counter() - t0
    model.save(out / "model.zip")
    venv.close()
    t1 = time.perf_counter()
    result: dict[str, Any] = {
        "kind": env["kind"],
        "algo": algo["name"],
        "timesteps": int(model.num_timesteps),
        "episodes": ev["episodes"],
        "seeds": (ev["seed"] + np.arange(ev["episodes"])).tolist(),
        "eval_options": {**env["options"], **ev["options"]},
        "policies": evaluate_policies(cfg, model, task=eval_task),
    }
    result["training"] = {
        "wall_time_s": wall,
        "steps_per_s": model.num_timesteps / wall if wall > 0 else None,
        "train_episodes": episodes_cb.n_episodes,
        "eval_wall_time_s": time.perf_counter() - t1,
        "versions": _versions(),
        "command": " ".join(["python -m train.train_sb3", *sys.argv[1:]]),
    }
    (out / "eval.json").write_text(json.dumps(_json_safe(result), indent=2))
    plot_learning_curve(
        out / "train_log.csv",
        out / "eval_log.csv",
        result,
        out / "learning_curve.png",
        title=f"{algo['name']} on {env['kind']} (seed {seed})",
    )
    return result


def summary(result: dict[str, Any]) -> str:
    """A few lines comparing the policies of ``eval.json``."""
    tr = result["training"]
    lines = [
        f"trained {result['timesteps']} steps in {tr['wall_time_s']:.1f} s "
        f"({tr['steps_per_s']:.0f} steps/s, {tr['train_episodes']} training episodes); "
        f"evaluation on {result['episodes']} seeded episodes:"
    ]
    for name, m in result["policies"].items():
        ds = m["mean_abs_delta_s_m"]
        ds_txt = "" if ds is None or not math.isfinite(ds) else f", mean |Delta s| {ds:.3f} m"
        lines.append(
            f"  {name:>22}: return {m['mean_return']:9.2f}, mean |y_e| "
            f"{m['mean_abs_y_e_m']:.3f} m, max |y_e| {m['max_abs_y_e_m']:.2f} m{ds_txt}, "
            f"lost {m['lost_frac']:.0%}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    overrides = {
        "total_timesteps": args.total_timesteps,
        "seed": args.seed,
        "num_envs": args.num_envs,
        "device": args.device,
    }
    try:
        cfg = load_config(args.config, overrides)
        if args.eval_episodes is not None:
            cfg = load_config_eval(cfg, args.eval_episodes)
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    pb = progress_bar_available() and not args.no_progress_bar
    if not pb and not args.no_progress_bar:
        print("(tqdm and rich not both installed: no progress bar; pip install rich)")
    result = train(cfg, args.out, progress_bar=pb)
    print(summary(result))
    print(
        f"wrote model.zip, config.yaml, train_log.csv, eval.json, learning_curve.png to {args.out}"
    )
    return 0


def load_config_eval(cfg: dict[str, Any], episodes: int) -> dict[str, Any]:
    """``cfg`` with ``eval.episodes`` replaced (validated again)."""
    from train.config import resolve_config

    return resolve_config({**cfg, "eval": {**cfg["eval"], "episodes": episodes}})


if __name__ == "__main__":
    sys.exit(main())
