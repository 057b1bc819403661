"""The learning curve of a training run (matplotlib, off-screen Agg canvas)."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_learning_curve", "read_csv"]


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Numeric columns of a CSV file (empty cells are NaN); ``{}`` if it has no rows."""
    path = Path(path)
    if not path.is_file():
        return {}
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}

    def num(v: str) -> float:
        try:
            return float(v)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([num(r[k]) for r in rows]) for k in rows[0]}


def _rolling_mean(x: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or x.size < window:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    head = c[1:window] / np.arange(1, window)
    return np.concatenate([head, (c[window:] - c[:-window]) / window])


def plot_learning_curve(
    train_log: Path,
    eval_log: Path,
    eval_result: dict[str, Any],
    path: Path,
    title: str = "",
) -> None:
    """Training episode returns over timesteps (with a rolling mean), the periodic evaluations
    and the analytic controller's evaluation returns as reference lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr, ev = read_csv(train_log), read_csv(eval_log)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    ax = axes[0]
    if tr:
        ax.scatter(tr["timesteps"], tr["return"], s=4, alpha=0.25, color="#1f77b4", label="episode")
        win = max(1, tr["return"].size // 25)
        ax.plot(tr["timesteps"], _rolling_mean(tr["return"], win), color="#1f77b4",
                label=f"rolling mean ({win} episodes)")  # fmt: skip
    ax.set_yscale("symlog", linthresh=100.0)  # early returns are -1e4 and worse
    ax.set_xlabel("timesteps")
    ax.set_ylabel("training episode return (symlog)")
    ax.set_title("training episodes")
    if ax.get_legend_handles_labels()[0]:  # a short run may have no episode yet
        ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[1]
    if ev:
        ax.plot(ev["timesteps"], ev["mean_return"], "o-", color="#1f77b4", label="trained (eval)")
    final = (eval_result.get("policies") or {}).get("trained")
    if final is not None:
        x = eval_result.get("timesteps", 0)
        ax.plot([x], [final["mean_return"]], "*", ms=12, color="#1f77b4", label="trained (final)")
    colors = {"analytic_paper": "#d62728", "analytic_feedforward": "#2ca02c"}
    for name, m in (eval_result.get("policies") or {}).items():
        if name in colors:
            ls = "--" if name.endswith("paper") else ":"
            ax.axhline(m["mean_return"], ls=ls, lw=1.5, color=colors[name], label=name)
    ax.set_yscale("symlog", linthresh=100.0)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("mean evaluation return (symlog)")
    ax.set_title(f"evaluation ({eval_result.get('episodes', '?')} seeded episodes)")
    if ax.get_legend_handles_labels()[0]:  # a short run may have no episode yet
        ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
