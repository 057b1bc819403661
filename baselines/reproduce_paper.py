"""Reproduce the paper's Section 5 simulation: three AUVs in a triangle over a curved pipeline.

Runs the analytic leader-follower controller for each speed-law variant ("paper": the printed
law; "feedforward": with the (1 - d c_c) term of docs/method.md, section 5.4) on the scenario of
a YAML config and writes into ``--out``:

* ``fig5_paths_3d.png`` ... ``fig9_delta_s.png``: the paper's figures 5-9 (each title names the
  speed law and the start);
* ``timeseries.csv``: every recorded series, per variant, time step and vehicle;
* ``metrics.json``: steady-state errors over the last 50 s, settling time (``null`` if not
  settled) and its thresholds, the start, per variant;
* ``config.yaml``: the exact config that produced them.

``--start`` picks the scenario: ``paper`` (default, ``baselines/configs/paper.yaml``: the
paper's initial positions, every vehicle on or next to its lane) or ``far``
(``baselines/configs/paper_far_start.yaml``: every vehicle 30-40 m to the side of its lane,
heading away, virtual target at the path's start, to test the claim that the law converges from
any start). The far start's files carry the suffix ``_far`` (``fig7_errors_far.png``,
``metrics_far.json``, ...), so both runs can share ``--out``.

Settled means: from then on every |s_e|, |y_e| <= 0.05 m, |psi_e| <= 0.05 rad and every
follower's |Delta s| <= 0.02 m (``settling:`` in the config). The paper's law keeps a residual
Delta s of 0.073 m on the paper pipeline's last bend, so it is reported as not settled.

Example::

    python -m baselines.reproduce_paper --out results/paper
    python -m baselines.reproduce_paper --out results/paper --start far
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from auv_envs.control import CoordinationGains, PathFollowingGains
from auv_envs.core.config import SimConfig
from auv_envs.core.simulator import build_paths
from auv_envs.core.validation import check_range
from auv_envs.envs._common import check_seed
from baselines import paper_figures as figs
from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.config_files import (
    CONFIG_DIR,
    check_keys,
    gains_from_dict,
    load_yaml,
    save_yaml,
    sim_from_dict,
)
from baselines.fleet_rollout import (
    LAST_WINDOW_S,
    SERIES,
    SETTLING_DEFAULTS,
    Trajectory,
    rollout,
    steady_state_metrics,
)

#: the start scenarios of ``--start`` and their config files
START_CONFIGS = {"paper": "paper.yaml", "far": "paper_far_start.yaml"}
TOP_KEYS = {
    "duration_s",
    "variants",
    "primary_variant",
    "settling",
    "sim",
    "gains",
    "seed",
    "start_name",
    "start_description",
}
FIGURES = ("fig5_paths_3d", "fig6_formation_2d", "fig7_errors", "fig8_speeds", "fig9_delta_s")


MAX_DURATION_S = 20_000.0  #: longest accepted run (s): 200 k steps at dt = 0.1 s


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.reproduce_paper",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True,
                   help="output directory (created once the arguments are valid)")  # fmt: skip
    p.add_argument("--start", choices=tuple(START_CONFIGS), default="paper",
                   help="initial state: the paper's positions, or 30-40 m off the lanes "
                        "heading away (its files carry the suffix _far)")  # fmt: skip
    p.add_argument("--config", type=Path, default=None,
                   help="YAML config (default: baselines/configs/paper.yaml for --start paper, "
                        "paper_far_start.yaml for --start far)")  # fmt: skip
    p.add_argument("--vehicle-model", choices=("kinematic", "dynamic"), default=None,
                   help="override sim.vehicle_model")  # fmt: skip
    p.add_argument("--duration", type=float, default=None,
                   help=f"override duration_s (s, > {LAST_WINDOW_S:g})")  # fmt: skip
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return p.parse_args(argv)


@dataclass
class Plan:
    """A validated run: everything checked before anything is written."""

    out: Path
    cfg: dict
    sim: SimConfig
    path_gains: PathFollowingGains
    coord_gains: CoordinationGains
    duration_s: float
    variants: list[str]
    primary: str
    settling: dict
    start_name: str
    start_description: str
    seed: int
    figures: bool

    @property
    def suffix(self) -> str:
        """File-name suffix of this start ("" for the paper's start, "_far" for the far one)."""
        return "" if self.start_name == "paper" else f"_{self.start_name}"

    def file(self, stem: str, ext: str) -> Path:
        return self.out / f"{stem}{self.suffix}.{ext}"


def _check_settling(data: dict) -> dict:
    check_keys("settling", data, set(SETTLING_DEFAULTS))
    out = SETTLING_DEFAULTS | data
    for name, value in out.items():
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok or not np.isfinite(value) or value <= 0.0:
            raise ValueError(f"settling.{name} must be a finite number > 0, got {value!r}")
    return {k: float(v) for k, v in out.items()}


def _check_start_name(name: object) -> str:
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"start_name must be a short identifier (e.g. 'far'), got {name!r}")
    return name


def _check_gain_keys(gains: object) -> None:
    """Unknown gain names raise ``ValueError`` listing the accepted ones (per section)."""
    if not isinstance(gains, dict):
        return  # None, or a wrong type that gains_from_dict reports
    for section, cls in (
        ("path_following", PathFollowingGains),
        ("coordination", CoordinationGains),
    ):
        given = gains.get(section)
        if isinstance(given, dict):
            check_keys(f"gains.{section}", given, {f.name for f in fields(cls) if f.init})


def prepare(args: argparse.Namespace) -> Plan:
    """Load and validate the config and the overrides; raises ``ValueError`` naming the option."""
    check_out_dir(args.out)
    path = args.config if args.config is not None else CONFIG_DIR / START_CONFIGS[args.start]
    cfg = load_yaml(path)
    check_keys("top level", cfg, TOP_KEYS)
    sim_dict = dict(cfg.get("sim") or {})
    if args.vehicle_model:
        sim_dict["vehicle_model"] = args.vehicle_model
    if args.duration is not None:
        cfg["duration_s"] = args.duration
    if args.seed is not None:
        cfg["seed"] = args.seed
    sim_cfg = sim_from_dict(sim_dict)
    _check_gain_keys(cfg.get("gains"))
    path_gains, coord_gains = gains_from_dict(cfg.get("gains"))
    duration = check_range(
        "duration_s (--duration)",
        cfg.get("duration_s", 300.0),
        LAST_WINDOW_S,
        MAX_DURATION_S,
        low_inclusive=False,
        unit="s (above the metrics window)",
    )
    variants = list(cfg.get("variants", ["paper", "feedforward"]))
    for v in variants:
        CoordinationGains(k_v=coord_gains.k_v, variant=v)  # names the bad variant
    primary = cfg.get("primary_variant", variants[0])
    if primary not in variants:
        raise ValueError(f"primary_variant {primary!r} must be one of variants {variants}")
    start_name = _check_start_name(cfg.get("start_name", args.start))
    return Plan(
        out=args.out,
        cfg=cfg,
        sim=sim_cfg,
        path_gains=path_gains,
        coord_gains=coord_gains,
        duration_s=duration,
        variants=variants,
        primary=primary,
        settling=_check_settling(dict(cfg.get("settling") or {})),
        start_name=start_name,
        start_description=str(cfg.get("start_description", f"start: {start_name}")),
        seed=check_seed(cfg.get("seed", 0)),
        figures=not args.no_figures,
    )


def write_timeseries(trajs: dict[str, Trajectory], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "t_s", "vehicle", *SERIES])
        for variant, traj in trajs.items():
            stacked = np.stack([traj[name] for name in SERIES], axis=-1)  # (T, V, n_series)
            for k, t in enumerate(traj.t):
                for i, name in enumerate(traj.vehicle_names):
                    w.writerow([variant, f"{t:.3f}", name, *(f"{x:.9g}" for x in stacked[k, i])])


def write_figures(plan: Plan, trajs: dict[str, Trajectory]) -> dict:
    """Figures 5-9 into ``plan.out``; returns ``{figure name: matplotlib Figure}``."""
    pipes, lanes = build_paths(plan.sim)
    traj = trajs[plan.primary]
    one = figs.run_label(plan.primary, plan.start_description)
    both = figs.run_label(list(trajs), plan.start_description)
    return {
        "fig5_paths_3d": figs.fig5_paths_3d(
            traj, pipes[0], plan.file("fig5_paths_3d", "png"), one
        ),  # fmt: skip
        "fig6_formation_2d": figs.fig6_formation_2d(
            traj, pipes[0], lanes, plan.file("fig6_formation_2d", "png"), one
        ),
        "fig7_errors": figs.fig7_errors(traj, plan.file("fig7_errors", "png"), one),
        "fig8_speeds": figs.fig8_speeds(traj, plan.file("fig8_speeds", "png"), one),
        "fig9_delta_s": figs.fig9_delta_s(trajs, plan.file("fig9_delta_s", "png"), both),
    }


def simulate(plan: Plan) -> tuple[dict[str, Trajectory], dict]:
    """Roll every variant out; ``(trajectories, metrics)``."""
    trajs: dict[str, Trajectory] = {}
    metrics: dict = {
        "start": plan.start_name,
        "start_description": plan.start_description,
        "duration_s": plan.duration_s,
        "vehicle_model": plan.sim.vehicle_model,
        "settling_thresholds": {
            "abs_s_e_and_y_e_max_m": plan.settling["path_error_m"],
            "abs_psi_e_max_rad": plan.settling["heading_error_rad"],
            "abs_delta_s_max_m": plan.settling["delta_s_m"],
            "rule": "settled from the first time after which all hold until the end",
        },
        "variants": {},
    }
    for variant in plan.variants:
        t0 = time.perf_counter()
        coord = CoordinationGains(k_v=plan.coord_gains.k_v, variant=variant)
        trajs[variant] = rollout(plan.sim, plan.duration_s, plan.path_gains, coord, plan.seed)
        m = steady_state_metrics(trajs[variant], plan.settling)
        m["wall_time_s"] = time.perf_counter() - t0
        metrics["variants"][variant] = m
        print(f"[{variant}, {plan.start_name} start] simulated {plan.duration_s:.0f} s in "
              f"{m['wall_time_s']:.1f} s", flush=True)  # fmt: skip
    primary = metrics["variants"][plan.primary]
    metrics.update({k: v for k, v in primary.items() if k != "wall_time_s"})
    metrics["primary_variant"] = plan.primary
    if {"paper", "feedforward"} <= set(plan.variants):
        p = max(metrics["variants"]["paper"]["max_abs_delta_s_last_50s_m"].values(), default=0.0)
        f = max(metrics["variants"]["feedforward"]["max_abs_delta_s_last_50s_m"].values(),
                default=0.0)  # fmt: skip
        metrics["delta_s_ratio_paper_over_feedforward"] = p / f if f > 0 else None
    return trajs, metrics


def execute(plan: Plan) -> tuple[dict, dict]:
    """Run a validated plan and write its files; ``(metrics, figures)``."""
    trajs, metrics = simulate(plan)
    plan.out.mkdir(parents=True, exist_ok=True)
    plan.file("metrics", "json").write_text(json.dumps(metrics, indent=2, allow_nan=False))
    write_timeseries(trajs, plan.file("timeseries", "csv"))
    resolved = dict(plan.cfg, sim=plan.sim.to_dict(), duration_s=plan.duration_s,
                    settling=plan.settling, start_name=plan.start_name,
                    start_description=plan.start_description)  # fmt: skip
    save_yaml(resolved, plan.file("config", "yaml"))
    figures = write_figures(plan, trajs) if plan.figures else {}
    return metrics, figures


def run(args: argparse.Namespace) -> dict:
    """Validate ``args``, simulate, write the files; the metrics (as in ``metrics.json``)."""
    return execute(prepare(args))[0]


def _settled_text(t: float | None) -> str:
    return "not settled" if t is None else f"settled at {t:.1f} s"


def summary(metrics: dict) -> str:
    th = metrics["settling_thresholds"]
    lines = [
        f"{metrics['start_description']}; settled = |s_e|, |y_e| <= "
        f"{th['abs_s_e_and_y_e_max_m']:g} m, |psi_e| <= {th['abs_psi_e_max_rad']:g} rad, "
        f"|Delta s| <= {th['abs_delta_s_max_m']:g} m until the end"
    ]
    for variant, m in metrics["variants"].items():
        ye = max(m["max_abs_cross_track_last_50s_m"].values())
        ds = max(m["max_abs_delta_s_last_50s_m"].values(), default=0.0)
        d0 = max(m["initial_distance_to_path_m"].values())
        lines.append(
            f"{variant:>12}: max|y_e| last 50 s = {ye:.2e} m, max|Delta s| last 50 s = {ds:.2e} m, "
            f"leader speed error {m['leader_speed_max_rel_error_last_50s']:.1e}, "
            f"{_settled_text(m['settling_time_s'])} (path errors alone: "
            f"{_settled_text(m['path_settling_time_s'])}; start up to {d0:.1f} m off the path, "
            f"min depth {m['min_depth_m']:.2f} m, min separation {m['min_separation_m']:.2f} m)"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    plan = prepare(args)
    metrics, _ = execute(plan)
    print(summary(metrics))
    what = "figures, timeseries" if plan.figures else "timeseries"
    print(f"wrote {what}, metrics and config ({plan.suffix or 'no'} suffix) to {plan.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
