"""The "bits matter" check: steady |Delta s| of the periodic broadcast on the scenarios where
communication matters.

``python -m baselines.bits_matter [--config FILE] [--episodes N] [--periods P ...]
[--length S]`` flies, for every scenario of the Pareto config whose name starts with ``bits_``
(default ``baselines/configs/pareto.yaml``), the analytic controller (feed-forward law) with a
periodic broadcast at each period, episode ``i`` from the config's seed + ``i``, and prints a
markdown table of the steady |Delta s| (the last 50 s, mean over followers and episodes, m) per
period with the ratios of the cheapest and of the slowest usable broadcast to the richest.

The period ladder is the config's ``periodic.periods_s`` (docs/baselines.md, section 4):

* the **richest** broadcast is its shortest period, one env step (0.1 s): a message at every
  step the channel allows (a modem drops the requests it cannot carry, it queues none);
* the **slowest usable** one (:func:`slowest_usable`) is its longest period below
  :data:`USABLE_AGE_S`, the message age the followers' observation still expresses (beyond,
  the age is unknown and the followers fly their own slot): 60 s;
* the **cheapest** is its longest period, at least as long as every ``bits_`` mission: one
  message at t = 0, the followers dead-reckon the whole mission from it.

The design requirement of these scenarios is that the cheapest broadcast's steady |Delta s| is
at least 10x the richest's (tested on a reduced run in ``tests/test_bits_matter.py``); the
slowest usable one's ratio is printed beside it. Default periods: the richest, the slowest
usable, 120 s and the cheapest. All periods of a scenario fly in one batched task
(:func:`baselines.pareto.steady_by_period`).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from baselines.cli import ArgumentParser, run_main
from baselines.config_files import CONFIG_DIR, load_yaml
from baselines.pareto import steady_by_period

#: the longest message age (s) the followers' observation expresses (``AGE_BOUND x AGE_SCALE``
#: of :mod:`auv_envs.tasks.observations`): an older message's age reads as unknown
USABLE_AGE_S = 64.0


def slowest_usable(periods_s: list[float]) -> float:
    """The longest of ``periods_s`` (s) below :data:`USABLE_AGE_S` (nan when none is)."""
    below = [float(p) for p in periods_s if float(p) < USABLE_AGE_S]
    return max(below) if below else float("nan")


def parse_args(argv: list[str] | None = None):
    p = ArgumentParser(
        prog="python -m baselines.bits_matter",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "pareto.yaml", help="YAML config")
    p.add_argument("--episodes", type=int, default=2, help="episodes per scenario (>= 1)")
    p.add_argument("--periods", type=float, nargs="+", default=None,
                   help="periods (s); default: the config's shortest, its slowest usable "
                   "(below 64 s), 120 s and its longest")  # fmt: skip
    p.add_argument("--length", type=float, default=None, help="episode length (s) override")
    return p.parse_args(argv)


def table(config: Path, episodes: int, periods: list[float] | None, length: float | None):
    """``(markdown table, rows)``: one row per ``bits_`` scenario, ``(name, steady (P,))``."""
    if episodes < 1:
        raise ValueError(f"--episodes must be an integer >= 1, got {episodes}")
    from baselines.pareto import resolve_config  # the Pareto config's checks

    cfg = resolve_config(load_yaml(config))
    all_p = sorted(float(p) for p in cfg["periods_s"])
    default = {all_p[0], 120.0, all_p[-1]}
    if math.isfinite(slowest_usable(all_p)):
        default.add(slowest_usable(all_p))
    periods = sorted(periods) if periods else sorted(default)
    if any(not p > 0 for p in periods):
        raise ValueError(f"--periods must be > 0 (s), got {periods}")
    seeds = int(cfg.get("seed", 30_000)) + np.arange(episodes)
    scenarios = [s for s in cfg["scenarios"] if str(s["name"]).startswith("bits_")]
    if not scenarios:
        raise ValueError(f"{config} has no scenario whose name starts with 'bits_'")
    usable = slowest_usable(periods)
    j_usable = periods.index(usable) if math.isfinite(usable) and usable > periods[0] else None
    head = ["scenario"] + [f"period {p:g} s" for p in periods] + ["cheapest / richest"]
    if j_usable is not None:
        head.append(f"{usable:g} s / richest")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rows = []
    for sc in scenarios:
        opts = dict(sc.get("options") or {})
        if length is not None:
            opts["episode_length_s"] = float(length)
        steady = steady_by_period(opts, periods, seeds)
        rows.append((sc["name"], steady))
        cells = [f"{v:.3g}" for v in steady] + [f"{steady[-1] / steady[0]:.3g}x"]
        if j_usable is not None:
            cells.append(f"{steady[j_usable] / steady[0]:.3g}x")
        lines.append(f"| {sc['name']} | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines), rows


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    t0 = time.perf_counter()
    text, _ = table(args.config, args.episodes, args.periods, args.length)
    print(text)
    print(f"bits_matter took {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
