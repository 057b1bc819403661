"""Reproduce the paper's Section 5 simulation: three AUVs in a triangle over a curved pipeline.

Runs the analytic leader-follower controller for each speed-law variant ("paper": the printed
law; "feedforward": with the (1 - d c_c) term of METHOD.md) on the scenario of a YAML config
(default ``baselines/configs/paper.yaml``), and writes into ``--out``:

* ``fig5_paths_3d.png`` ... ``fig9_delta_s.png``: the paper's figures 5-9;
* ``timeseries.csv``: every recorded series, per variant, time step and vehicle;
* ``metrics.json``: steady-state errors over the last 50 s, settling time, per variant;
* ``config.yaml``: the exact config that produced them.

Example::

    python -m baselines.reproduce_paper --out results/paper
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from auv_envs.core.simulator import build_paths
from baselines import paper_figures as figs
from baselines.config_files import (
    CONFIG_DIR,
    check_keys,
    gains_from_dict,
    load_yaml,
    save_yaml,
    sim_from_dict,
)
from baselines.fleet_rollout import SERIES, Trajectory, rollout, steady_state_metrics

TOP_KEYS = {"duration_s", "variants", "primary_variant", "settling", "sim", "gains", "seed"}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m baselines.reproduce_paper",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "paper.yaml", help="YAML config")
    p.add_argument("--vehicle-model", choices=("kinematic", "dynamic"), default=None,
                   help="override sim.vehicle_model")  # fmt: skip
    p.add_argument("--duration", type=float, default=None, help="override duration_s (s)")
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return p.parse_args(argv)


def write_timeseries(trajs: dict[str, Trajectory], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "t_s", "vehicle", *SERIES])
        for variant, traj in trajs.items():
            stacked = np.stack([traj[name] for name in SERIES], axis=-1)  # (T, V, n_series)
            for k, t in enumerate(traj.t):
                for i, name in enumerate(traj.vehicle_names):
                    w.writerow([variant, f"{t:.3f}", name, *(f"{x:.9g}" for x in stacked[k, i])])


def run(args: argparse.Namespace) -> dict:
    cfg = load_yaml(args.config)
    check_keys("top level", cfg, TOP_KEYS)
    sim_dict = dict(cfg.get("sim") or {})
    if args.vehicle_model:
        sim_dict["vehicle_model"] = args.vehicle_model
    if args.duration is not None:
        cfg["duration_s"] = args.duration
    if args.seed is not None:
        cfg["seed"] = args.seed
    sim_cfg = sim_from_dict(sim_dict)
    path_gains, coord_gains = gains_from_dict(cfg.get("gains"))
    duration = float(cfg.get("duration_s", 300.0))
    if not np.isfinite(duration) or duration <= 50.0:
        raise ValueError(f"duration_s must be > 50 s (the metrics window), got {duration}")
    variants = list(cfg.get("variants", ["paper", "feedforward"]))
    primary = cfg.get("primary_variant", variants[0])
    if primary not in variants:
        raise ValueError(f"primary_variant {primary!r} must be one of variants {variants}")
    settling = dict(cfg.get("settling") or {})
    check_keys("settling", settling, {"path_error_m", "heading_error_rad", "delta_s_m"})
    settling = {"path_error_m": 0.05, "heading_error_rad": 0.05, "delta_s_m": 0.1} | settling

    args.out.mkdir(parents=True, exist_ok=True)
    trajs: dict[str, Trajectory] = {}
    metrics: dict = {"variants": {}}
    for variant in variants:
        t0 = time.perf_counter()
        coord = type(coord_gains)(k_v=coord_gains.k_v, variant=variant)
        trajs[variant] = rollout(sim_cfg, duration, path_gains, coord, int(cfg.get("seed", 0)))
        m = steady_state_metrics(trajs[variant], settling)
        m["wall_time_s"] = time.perf_counter() - t0
        metrics["variants"][variant] = m
        print(f"[{variant}] simulated {duration:.0f} s in {m['wall_time_s']:.1f} s", flush=True)
    metrics.update({k: v for k, v in metrics["variants"][primary].items() if k != "wall_time_s"})
    metrics["primary_variant"] = primary
    if {"paper", "feedforward"} <= set(variants):
        p = max(metrics["variants"]["paper"]["max_abs_delta_s_last_50s_m"].values(), default=0.0)
        f = max(metrics["variants"]["feedforward"]["max_abs_delta_s_last_50s_m"].values(),
                default=0.0)  # fmt: skip
        metrics["delta_s_ratio_paper_over_feedforward"] = p / f if f > 0 else float("inf")

    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    write_timeseries(trajs, args.out / "timeseries.csv")
    resolved = dict(cfg, sim=sim_cfg.to_dict(), duration_s=duration, settling=settling)
    save_yaml(resolved, args.out / "config.yaml")
    if not args.no_figures:
        pipes, lanes = build_paths(sim_cfg)
        traj = trajs[primary]
        figs.fig5_paths_3d(traj, pipes[0], args.out / "fig5_paths_3d.png")
        figs.fig6_formation_2d(traj, pipes[0], lanes, args.out / "fig6_formation_2d.png")
        figs.fig7_errors(traj, args.out / "fig7_errors.png")
        figs.fig8_speeds(traj, args.out / "fig8_speeds.png")
        figs.fig9_delta_s(trajs, args.out / "fig9_delta_s.png")
    return metrics


def summary(metrics: dict) -> str:
    lines = []
    for variant, m in metrics["variants"].items():
        ye = max(m["max_abs_cross_track_last_50s_m"].values())
        ds = max(m["max_abs_delta_s_last_50s_m"].values(), default=0.0)
        lines.append(
            f"{variant:>12}: max|y_e| last 50 s = {ye:.2e} m, max|Delta s| last 50 s = {ds:.2e} m, "
            f"leader speed error {m['leader_speed_max_rel_error_last_50s']:.1e}, "
            f"settled at {m['settling_time_s']:.1f} s"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    metrics = run(args)
    print(summary(metrics))
    print(f"wrote figures, timeseries.csv, metrics.json and config.yaml to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
