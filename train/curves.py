"""Learning curves over several seeds: mean and spread of the validation metric, per step count.

``python -m train.curves --runs runs/ppo_s1 runs/ppo_s2 runs/ppo_s3 --out results/curve.png``
reads every run's ``eval_log.csv`` (the periodic evaluations of ``train.train_sb3`` on the
validation episodes) and plots, against training steps, the selection metric of the runs
(``eval.select`` of their config, or ``--metric``): every seed as a thin line, their mean as a
thick one and the min-max band; the analytic law on the same validation episodes as a dashed
line (``validation_reference`` of ``eval.json``, evaluated here when a run lacks it), and each
run's best model as a star. The title says how many seeds stand behind the curve. Beside the
PNG it writes ``<out>.csv`` with ``timesteps, n_seeds, mean, std, min, max`` and the reference.
The runs must share the env kind and the metric; their evaluation steps may differ (the curve
is taken at the steps all of them have).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import ArgumentParser, check_out_file, run_main
from baselines.config_files import load_yaml
from train.plots import read_csv

__all__ = ["main", "seed_curves"]

LOWER_IS_BETTER_LABEL = {
    "mean_abs_y_e_m": "mean |y_e| (m)",
    "steady_abs_y_e_m": "steady |y_e| (m)",
    "cross_track_rms_m": "RMS y_e (m)",
    "mean_abs_delta_s_m": "mean |Delta s| (m)",
    "slot_distance_rms_m": "RMS slot distance (m)",
    "gate_cost": "gate cost (per step)",
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m train.curves",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--runs", type=Path, nargs="+", required=True, help="train_sb3 run folders")
    p.add_argument("--out", type=Path, required=True, help="the PNG to write (and <out>.csv)")
    p.add_argument("--metric", default=None,
                   help="eval_log.csv column; None: the runs' eval.select")  # fmt: skip
    p.add_argument("--title", default="", help="plot title (default: algo and env kind)")
    return p.parse_args(argv)


def _reference(run: Path, cfg: dict[str, Any], metric: str) -> dict[str, float]:
    """The analytic policies' ``metric`` on the run's validation episodes."""
    result = json.loads((run / "eval.json").read_text()) if (run / "eval.json").is_file() else {}
    ref = result.get("validation_reference")
    if ref is None:  # a run from before eval.json kept it: evaluate the analytic law here
        from train.train_sb3 import reference_metrics

        ref = reference_metrics(cfg)
    return {name: float(m[metric]) for name, m in ref.items() if m.get(metric) is not None}


def seed_curves(runs: list[Path], metric: str | None = None) -> dict[str, Any]:
    """The per-seed curves, their statistics at the common steps and the references."""
    cfgs = [load_yaml(Path(r) / "config.yaml") for r in runs]
    kinds = {c["env"]["kind"] for c in cfgs}
    if len(kinds) != 1:
        raise ValueError(f"--runs mix env kinds {sorted(kinds)}: one curve is one setting")
    selects = {c["eval"]["select"] for c in cfgs}
    if metric is None and len(selects) != 1:
        raise ValueError(f"--runs select their best models by different metrics {sorted(selects)}: "
                         "give --metric")  # fmt: skip
    metric = metric or cfgs[0]["eval"]["select"]
    logs = []
    for r in runs:
        path = Path(r) / "eval_log.csv"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing: the run has no periodic evaluations")
        log = read_csv(path)
        if not log or metric not in log:
            raise ValueError(f"{path} has no column {metric!r} (or no rows)")
        logs.append(log)
    common = sorted(set.intersection(*(set(log["timesteps"].tolist()) for log in logs)))
    if not common:
        raise ValueError("the runs share no evaluation step (eval.every_steps differ?)")
    y = np.array([[log[metric][log["timesteps"] == t][0] for t in common] for log in logs])
    best = []
    for r in runs:
        path = Path(r) / "best.json"
        best.append(json.loads(path.read_text()) if path.is_file() else None)
    return {
        "metric": metric,
        "kind": kinds.pop(),
        "algo": cfgs[0]["algo"]["name"],
        "seeds": [int(c["seed"]) for c in cfgs],
        "steps": np.array(common),
        "values": y,
        "logs": logs,
        "best": best,
        "reference": _reference(Path(runs[0]), cfgs[0], metric),
    }


def write_csv(curves: dict[str, Any], path: Path) -> None:
    y = curves["values"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        refs = sorted(curves["reference"])
        w.writerow(["timesteps", "n_seeds", "mean", "std", "min", "max", *refs])
        for k, t in enumerate(curves["steps"]):
            col = y[:, k]
            w.writerow([int(t), col.size, f"{col.mean():.6g}", f"{col.std():.6g}",
                        f"{col.min():.6g}", f"{col.max():.6g}",
                        *(f"{curves['reference'][n]:.6g}" for n in refs)])  # fmt: skip


def plot(curves: dict[str, Any], path: Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metric, steps, y = curves["metric"], curves["steps"], curves["values"]
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for seed, log in zip(curves["seeds"], curves["logs"], strict=True):
        ax.plot(log["timesteps"], log[metric], lw=0.8, alpha=0.6, label=f"seed {seed}")
    ax.fill_between(steps, y.min(axis=0), y.max(axis=0), color="#1f77b4", alpha=0.15,
                    label="min-max over seeds")  # fmt: skip
    ax.plot(steps, y.mean(axis=0), color="#1f77b4", lw=2.2, label="mean over seeds")
    for b, log in zip(curves["best"], curves["logs"], strict=True):
        at = log["timesteps"] == b["timesteps"] if b is not None else np.zeros(0, bool)
        if at.any():  # the plotted metric of the best model's evaluation
            ax.plot([b["timesteps"]], [log[metric][at][0]], "*", ms=11, color="#ff7f0e")
    ax.plot([], [], "*", ms=11, color="#ff7f0e", label="best model (kept)")
    styles = ["--", ":", "-."]
    same: dict[float, list[str]] = {}  # references with equal values share one line
    for name, v in sorted(curves["reference"].items()):
        same.setdefault(v, []).append(name)
    for k, (v, names) in enumerate(same.items()):
        ax.axhline(v, ls=styles[k % 3], color="#d62728", lw=1.4,
                   label=f"{' = '.join(names)} (same episodes)")  # fmt: skip
    positive = np.concatenate([y.ravel(), np.array(list(curves["reference"].values()))])
    if metric != "mean_return" and (positive > 0).all():
        ax.set_yscale("log")
    ax.set_xlabel("training steps")
    ax.set_ylabel(LOWER_IS_BETTER_LABEL.get(metric, metric) + ", validation episodes")
    n = y.shape[0]
    ax.set_title(title or f"{curves['algo']} on {curves['kind']}: {n} seed{'s' * (n != 1)}")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    check_out_file(args.out)
    for r in args.runs:
        if not (Path(r) / "config.yaml").is_file():
            raise FileNotFoundError(f"{r} is not a train_sb3 run folder (no config.yaml)")
    curves = seed_curves(args.runs, args.metric)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot(curves, args.out, args.title)
    write_csv(curves, args.out.with_suffix(".csv"))
    y = curves["values"][:, -1]
    print(f"{curves['metric']} at {int(curves['steps'][-1])} steps over {y.size} seeds: "
          f"mean {y.mean():.4g}, std {y.std():.4g}, min {y.min():.4g}, max {y.max():.4g}; "
          f"wrote {args.out} and {args.out.with_suffix('.csv')}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
