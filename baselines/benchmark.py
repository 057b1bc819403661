"""Benchmark trained agents against the paper's analytic controller on the same seeded scenarios.

Every scenario of the YAML config (default ``baselines/configs/benchmark.yaml``) is a single-AUV
(``env: pipeline``, PipelineFollowing-v0) or a formation (``env: formation``, formation_v0)
mission with its env options. Each policy flies the same episodes (episode ``i`` of a scenario
from seed ``seed + i``), all episodes of a scenario in one batched task:

* the analytic controller, each speed-law variant of ``variants`` (the variants differ in the
  followers' speed law only, so they coincide on the single AUV);
* each trained run of ``--runs`` (or ``runs:``; folders written by ``train.train_sb3`` or
  ``train.train_rllib`` or ``train.train_mappo``, the latter two on the formation scenarios, or
  the names of shipped models,
  ``agents/pretrained/NAME``: the default config lists every shipped model, so the benchmark
  needs no training; ``--runs`` with no value benchmarks the analytic policies alone), on the
  scenarios of its env: a ``pipeline`` or ``pipeline_residual`` run on the single-AUV ones, a
  ``formation_shared`` / ``formation_residual`` run (followers from the model, leader analytic),
  a ``formation_follower`` run (its learner from the model, the other vehicles analytic) or a
  ``leader_gate`` run (the analytic law with the learned transmit gate) on the formation ones.
  A run's observation-only options (``fine_error_scale_m``, ``curvature_preview_m``,
  ``observed_senders``) are added to the scenario's for that run (the episodes stay the same).
  A run whose observation or action space does not fit a scenario is skipped with a warning.

Metrics per policy and scenario (:mod:`baselines.evaluation`, SI units): mean return (the vehicle's;
for the formation the mean over the followers), mean, max and steady (the steady window: the last
50 s, the second half of a shorter episode than 100 s) |y_e| (all vehicles), RMS y_e
(``cross_track_rms_m``), mean, steady and final |Delta s| (followers), the RMS distance of the
followers to their formation slots (``slot_distance_rms_m``, NaN on one AUV), the 2 % settling
time of the tracking error (``transient_time_s``), the bits the fleet, the leader and the
followers put on the channel per second (``fleet_bits_per_s``, ``leader_bits_per_s``,
``follower_bits_per_s``; NaN on one AUV, which has no channel), the mean squared normalised
action (``control_effort``), the propulsive work (``energy_j``, dynamic vehicle model only), the
shares of episodes failed / with a lost vehicle / a collision / a grounding (``failed_frac``,
``lost_frac``, ``collision_frac``, ``grounded_frac``), the smallest separation
(``min_separation_m``), time to settle (and share settled), inspection coverage by all cameras
and the longest unseen stretch. In the CSV ``nan`` (``-`` in the markdown table) marks exactly
these not-applicable cases and a settle time no episode reached. For the :data:`HEADLINE`
metrics the CSV also holds the 95 % bootstrap interval and the IQM over episodes
(``<metric>_ci_low``, ``<metric>_ci_high``, ``<metric>_iqm``, :mod:`baselines.stats`), and
``rank`` ranks each scenario's policies by :data:`RANK_METRIC`, tied where the intervals
overlap. Every scenario carries ``split: train`` or ``split: heldout`` (:data:`SPLITS`; a
scenario without one is refused); ``results.md`` has a section per split, and
``aggregate.csv`` the per-split aggregate score (:func:`baselines.stats.aggregate_scores`, the
hand-designed policies as the reference). A policy that failed an episode is marked
:data:`FAIL_MARK` in every table. The analytic
controller flies each speed law of ``variants``, and of ``current_aware_variants`` with the
current-aware path follower (``analytic_<law>_current_aware``); with ``baselines: true`` (the
default) also ``ilos`` (integral line-of-sight steering, the feed-forward speed law), on the
formation ``analytic_event`` (event-triggered broadcast) and, on the scenarios of the
underactuated vehicle (``actuation: underactuated``), ``lapierre`` (Lapierre and Jouvencel's
path follower with the rudder's authority, the feed-forward speed law): docs/baselines.md; with
``tuned: true`` (the default) also ``analytic_tuned``, ``ilos_tuned`` and
``analytic_event_tuned``, the same laws with the gains of ``baselines/configs/tuned/``
(:mod:`baselines.tune`). Writes into ``--out``: ``results.csv``, ``aggregate.csv``,
``results.md`` (markdown tables), ``metrics.png`` (grouped bars),
``trajectories_<scenario>.png`` (top view of episode 0 for every policy),
``timeseries_<scenario>.png`` (largest |y_e| over the vehicles and largest |Delta s| over the
followers against time, episode 0, every policy, log scale), ``config.yaml`` (the resolved
config) and, when runs named ``<policy>_s<seed>`` give several seeds of one policy,
``seeds.csv`` and a section of ``results.md`` with their mean, std, min and max.

``--quick`` runs the reduced grid of the config's ``quick:`` section (default: every scenario
but those marked ``quick: false`` and every policy, 1 episode per scenario, each episode cut
to at most 120 s, which keeps the faults at 100 s in view; ``--episodes`` still sets the
episodes and ``--scenarios`` still selects). Without runs (``--runs`` given no value) it
benchmarks the analytic policies only (fast, no torch).

Example::

    python -m baselines.benchmark --out results/benchmark --runs runs/my_ppo_pipeline
    python -m baselines.benchmark --quick --out results/benchmark_quick
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import re
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.config_files import (
    CONFIG_DIR,
    check_keys,
    check_min_int,
    check_scenario_entry,
    load_yaml,
    safe_load,
    save_yaml,
    write_rows_csv,
)
from baselines.env_factory import make_task
from baselines.stats import FAIL_MARK

TOP_KEYS = {
    "episodes",
    "seed",
    "variants",
    "current_aware_variants",
    "baselines",
    "tuned",
    "runs",
    "settling",
    "scenarios",
    "device",
    "quick",
}
SCENARIO_KEYS = {"name", "env", "options", "episodes", "quick", "split"}
#: ``quick: false`` leaves a scenario out of ``--quick`` (the long "bits matter" scenarios)
#: every scenario is ``train`` (inside the distribution the shipped models train on,
#: train/configs/*.yaml) or ``heldout`` (never trained on)
SPLITS = ("train", "heldout")
SETTLING_KEYS = {"path_error_m", "heading_error_rad", "delta_s_m"}
QUICK_KEYS = {"enabled", "episodes", "episode_length_s"}
#: the reduced grid of ``--quick`` (``quick:`` in the config overrides): every scenario and
#: policy, ``episodes`` episodes per scenario, each at most ``episode_length_s`` long
QUICK_DEFAULTS = {"enabled": False, "episodes": 1, "episode_length_s": 120.0}
ENVS = ("pipeline", "formation")
#: env kind of a training run -> the benchmark env it flies in
RUN_ENV = {
    "pipeline": "pipeline",
    "pipeline_residual": "pipeline",
    "formation_shared": "formation",
    "formation_residual": "formation",
    "formation_follower": "formation",
    "leader_gate": "formation",
}
METRICS = (
    ("mean_return", "mean return", "{:.1f}"),
    ("mean_abs_y_e_m", "mean abs y_e (m)", "{:.3g}"),
    ("max_abs_y_e_m", "max abs y_e (m)", "{:.3g}"),
    ("steady_abs_y_e_m", "steady abs y_e (m)", "{:.3g}"),
    ("cross_track_rms_m", "RMS y_e (m)", "{:.3g}"),
    ("mean_abs_delta_s_m", "mean abs Delta s (m)", "{:.3g}"),
    ("steady_abs_delta_s_m", "steady abs Delta s (m)", "{:.3g}"),
    ("final_abs_delta_s_m", "final abs Delta s (m)", "{:.3g}"),
    ("slot_distance_rms_m", "RMS slot distance (m)", "{:.3g}"),
    ("transient_time_s", "transient (s)", "{:.1f}"),
    ("fleet_bits_per_s", "fleet bit/s", "{:.3g}"),
    ("leader_bits_per_s", "leader bit/s", "{:.3g}"),
    ("follower_bits_per_s", "follower bit/s", "{:.3g}"),
    ("control_effort", "control effort", "{:.3g}"),
    ("energy_j", "energy (J)", "{:.4g}"),
    ("failed_frac", "failed", "{:.0%}"),
    ("lost_frac", "lost", "{:.0%}"),
    ("collision_frac", "collision", "{:.0%}"),
    ("grounded_frac", "grounded", "{:.0%}"),
    ("min_separation_m", "min separation (m)", "{:.3g}"),
    ("settle_time_s", "settle time (s)", "{:.1f}"),
    ("settled_frac", "settled", "{:.0%}"),
    ("coverage_all", "coverage all", "{:.1%}"),
    ("coverage_longest_gap_m", "longest gap (m)", "{:.0f}"),
    ("mean_length_s", "length (s)", "{:.0f}"),
)
#: the metrics reported with a 95 % bootstrap interval and the IQM over episodes
#: (``<metric>_ci_low``, ``<metric>_ci_high``, ``<metric>_iqm``; :mod:`baselines.stats`)
HEADLINE = (
    "mean_abs_y_e_m",
    "steady_abs_y_e_m",
    "mean_abs_delta_s_m",
    "steady_abs_delta_s_m",
    "fleet_bits_per_s",
    "control_effort",
    "energy_j",
)
#: the metric a scenario ranks its policies by, and the aggregate score's, per env
RANK_METRIC = {"pipeline": "steady_abs_y_e_m", "formation": "steady_abs_delta_s_m"}
CI_FIELDS = tuple(f"{k}_{s}" for k in HEADLINE for s in ("ci_low", "ci_high", "iqm"))
CSV_FIELDS = ("scenario", "split", "env", "policy", "episodes", "rank",
              *(m for m, _, _ in METRICS), *CI_FIELDS, "wall_s")  # fmt: skip
AGGREGATE_FIELDS = ("split", "policy", "scenarios", "score_iqm", "score_ci_low", "score_ci_high",
                    "score_mean", "better", "tie", "worse", "failed_frac")  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.benchmark",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "benchmark.yaml", help="YAML config")
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--runs", type=Path, nargs="*", default=None,
                   help="training run folders (override the config's runs)")  # fmt: skip
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes of every scenario (overrides the config)")  # fmt: skip
    p.add_argument("--scenarios", nargs="*", default=None, help="only these scenario names")
    p.add_argument("--quick", action="store_true",
                   help="reduced grid: every scenario and policy, 1 episode each (--episodes "
                   "overrides), episodes cut to 120 s (the config's quick: section)")  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--workers", type=int, default=None,
                   help="processes running the (scenario, policy) jobs; default: the CPUs this "
                   "process may use; the results do not depend on it")  # fmt: skip
    return p.parse_args(argv)


# ---------------------------------------------------------------------- config


def resolve_config(raw: dict[str, Any], args: argparse.Namespace | None = None) -> dict[str, Any]:
    """The validated benchmark config with defaults and command-line overrides filled in."""
    from baselines.env_options import check_env_options
    from baselines.evaluation import DEFAULT_SETTLING

    cfg = dict(raw)
    check_keys("top level", cfg, TOP_KEYS)
    out: dict[str, Any] = {
        "episodes": check_min_int("episodes", cfg.get("episodes", 8), 1),
        "seed": check_min_int("seed", cfg.get("seed", 20_000), 0),
        "variants": list(cfg.get("variants", ["paper", "feedforward"])),
        "runs": [str(r) for r in (cfg.get("runs") or [])],
        "device": str(cfg.get("device", "cpu")),
    }
    out["current_aware_variants"] = list(cfg.get("current_aware_variants", []))
    out["baselines"] = cfg.get("baselines", True)
    out["tuned"] = cfg.get("tuned", True)
    if not isinstance(out["tuned"], bool):
        raise ValueError(f"tuned must be true or false, got {out['tuned']!r}")
    if not isinstance(out["baselines"], bool):
        raise ValueError(f"baselines must be true or false, got {out['baselines']!r}")
    for key in ("variants", "current_aware_variants"):
        bad = [v for v in out[key] if v not in ("paper", "feedforward")]
        if bad:
            raise ValueError(
                f"{key}: unknown analytic variant(s) {bad}; accepted: paper, feedforward"
            )
    settling = dict(cfg.get("settling") or {})
    check_keys("settling", settling, SETTLING_KEYS)
    out["settling"] = {**DEFAULT_SETTLING, **settling}
    if args is not None and args.runs is not None:
        out["runs"] = [str(r) for r in args.runs]
    out["quick"] = _quick(cfg.get("quick"), args)
    if out["quick"]["enabled"]:
        out["episodes"] = out["quick"]["episodes"]
    if args is not None and args.episodes is not None:
        out["episodes"] = check_min_int("--episodes", args.episodes, 1)
    scenarios = cfg.get("scenarios")
    if not isinstance(scenarios, list) or not scenarios:
        raise ValueError("'scenarios' must be a non-empty list of {name, env, options}")
    names: set[str] = set()
    out["scenarios"] = []
    not_quick: set[str] = set()
    for k, sc in enumerate(scenarios):
        where = f"scenarios[{k}]"
        sc, name = check_scenario_entry(where, sc, SCENARIO_KEYS, names)
        if sc.get("env") not in ENVS:
            raise ValueError(
                f"{where} ({name}).env must be one of {list(ENVS)}, got {sc.get('env')!r}"
            )
        options = dict(sc.get("options") or {})
        kind = "pipeline" if sc["env"] == "pipeline" else "formation_shared"
        check_env_options(kind, options, f"{where} ({name}).options")
        split = sc.get("split")
        if split not in SPLITS:
            raise ValueError(
                f"{where} ({name}).split must be one of {list(SPLITS)} (train: inside the "
                f"shipped models' training distribution; heldout: never trained on), "
                f"got {split!r}"
            )
        in_quick = sc.get("quick", True)
        if not isinstance(in_quick, bool):
            raise ValueError(f"{where} ({name}).quick must be true or false, got {in_quick!r}")
        if out["quick"]["enabled"] and not in_quick:
            not_quick.add(name)
            continue
        episodes = sc.get("episodes", out["episodes"])
        if out["quick"]["enabled"] or (args is not None and args.episodes is not None):
            episodes = out["episodes"]
        if out["quick"]["enabled"]:
            options = _cap_length(kind, options, out["quick"]["episode_length_s"])
        out["scenarios"].append(
            {"name": name, "env": sc["env"], "options": options, "split": split,
             "episodes": check_min_int(f"{where}.episodes", episodes, 1)}
        )  # fmt: skip
    if args is not None and args.scenarios:
        unknown = sorted(set(args.scenarios) - names)
        if unknown:
            raise ValueError(f"--scenarios: unknown scenario(s) {unknown}; known: {sorted(names)}")
        left_out = sorted(set(args.scenarios) & not_quick)
        if left_out:
            raise ValueError(
                f"--scenarios: {left_out} are marked quick: false (left out of --quick: full "
                f"length only); run them without --quick"
            )
        out["scenarios"] = [s for s in out["scenarios"] if s["name"] in args.scenarios]
    return out


def _quick(raw: Any, args: argparse.Namespace | None) -> dict[str, Any]:
    """The validated ``quick:`` section (:data:`QUICK_DEFAULTS` filled in); ``--quick`` enables
    it."""
    if raw is not None and not isinstance(raw, dict):
        raise ValueError(f"quick must be a mapping of {sorted(QUICK_KEYS)}, got {raw!r}")
    q = dict(raw or {})
    check_keys("quick", q, QUICK_KEYS)
    q = {**QUICK_DEFAULTS, **q}
    if not isinstance(q["enabled"], bool):
        raise ValueError(f"quick.enabled must be true or false, got {q['enabled']!r}")
    q["enabled"] = q["enabled"] or bool(args is not None and getattr(args, "quick", False))
    q["episodes"] = check_min_int("quick.episodes", q["episodes"], 1)
    length = q["episode_length_s"]
    if isinstance(length, bool) or not isinstance(length, int | float) or not length > 0:
        raise ValueError(f"quick.episode_length_s must be a number > 0 (s), got {length!r}")
    q["episode_length_s"] = float(length)
    return q


def _cap_length(kind: str, options: dict[str, Any], cap_s: float) -> dict[str, Any]:
    """``options`` with the episode at most ``cap_s`` long (``episode_length_s``, from the
    env's default or ``max_cycles`` when unset; a shorter episode is kept as it is)."""
    from baselines.env_options import check_env_options

    length = float(check_env_options(kind, options).episode_length_s)
    out = {k: v for k, v in options.items() if k != "max_cycles"}
    out["episode_length_s"] = min(length, cap_s)
    return out


# ---------------------------------------------------------------------- policies
@dataclass
class PolicySpec:
    """A named policy: ``make(task)`` builds it for a scenario's task; ``env``: where it flies
    (None: everywhere); ``actuation``: on which vehicle (None: every)."""

    name: str
    make: Callable[[Any], Any]
    env: str | None = None
    #: env options the policy needs on top of the scenario's (a trained model's observation
    #: options, :data:`auv_envs.tasks.options.OBSERVATION_OPTIONS`: they change what it sees,
    #: not the episode; and a follower model's ``follower_transmit``:
    #: :func:`agents.trained.policy_options_of`)
    options: dict[str, Any] = field(default_factory=dict)
    #: the vehicle actuation it flies (a scenario's ``actuation`` option, ``"full"`` when
    #: unset); None: every
    actuation: str | None = None

    def flies(self, scenario: dict[str, Any]) -> bool:
        """Whether this policy flies ``scenario`` (its env and its vehicle's actuation)."""
        actuation = scenario.get("options", {}).get("actuation", "full")
        return self.env in (None, scenario["env"]) and self.actuation in (None, actuation)

    #: a trained run (not a hand-designed baseline of the aggregate score)
    trained: bool = False


def policy_specs(cfg: dict[str, Any]) -> list[PolicySpec]:
    """The analytic variants, then one spec per trained run (loaded lazily per scenario)."""

    from agents import AnalyticPolicy

    specs = [
        PolicySpec(f"analytic_{v}", lambda task, v=v: AnalyticPolicy(task, variant=v))
        for v in cfg["variants"]
    ]
    specs += [  # the same speed laws with the current-aware path follower
        PolicySpec(
            f"analytic_{v}_current_aware",
            lambda task, v=v: AnalyticPolicy(task, variant=v, path_variant="current_aware"),
        )
        for v in cfg.get("current_aware_variants", [])
    ]
    if cfg.get("baselines", True):
        from agents import EventTriggerPolicy, ILOSPolicy, LapierrePolicy

        specs.append(PolicySpec("ilos", lambda task: ILOSPolicy(task, variant="feedforward")))
        specs.append(
            PolicySpec(
                "lapierre",
                lambda task: LapierrePolicy(task, variant="feedforward"),
                actuation="underactuated",
            )
        )
        specs.append(
            PolicySpec(
                "analytic_event",
                lambda task: EventTriggerPolicy(
                    task, variant="feedforward", threshold_m=0.05, max_interval_s=5.0
                ),
                "formation",
            )
        )
    if cfg.get("tuned", True):  # baselines/configs/tuned/ (python -m baselines.tune)
        specs += tuned_specs()
    used = {s.name for s in specs}
    if cfg["runs"]:
        import torch

        from baselines.env_options import resolve_device

        cfg["device"] = resolve_device(cfg["device"])  # not SB3's silent CPU fallback
        torch.set_num_threads(1)  # small nets, small batches: threads only contend (2-3x slower)
    for run in cfg["runs"]:
        from agents.rllib_policy import RLlibPolicy, is_rllib_run
        from agents.trained import TrainedPolicy, policy_options_of, resolve_run_paths

        if is_rllib_run(run):  # train.train_rllib: config.yaml (trainer: rllib) + checkpoint/
            if importlib.util.find_spec("ray") is None:  # now, not after the analytic runs
                raise ModuleNotFoundError(f"{run} is an RLlib run: it needs ray", name="ray")
            name = _unique_name(Path(run).resolve().name or "rllib", used)
            specs.append(
                PolicySpec(
                    name, lambda task, p=run: RLlibPolicy.load(p, task), "formation", trained=True
                )
            )
            continue
        from agents.mappo_policy import MAPPOPolicy, is_mappo_run

        if is_mappo_run(run):  # train.train_mappo: config.yaml (trainer: mappo) + policy .pt
            if importlib.util.find_spec("torchrl") is None:
                raise ModuleNotFoundError(f"{run} is a MAPPO run: it needs torchrl", name="torchrl")
            name = _unique_name(Path(run).resolve().name or "mappo", used)
            specs.append(
                PolicySpec(
                    name,
                    lambda task, p=run: MAPPOPolicy.load(p, task),
                    "formation",
                    MAPPOPolicy.policy_options_of(run),
                    trained=True,
                )
            )
            continue
        model_path, config_path = resolve_run_paths(run)
        run_cfg = safe_load(config_path.read_text()) or {}
        kind = (run_cfg.get("env") or {}).get("kind")
        if kind not in RUN_ENV:
            raise ValueError(f"{config_path}: env.kind {kind!r} is not a trained env kind")
        name = _unique_name(model_path.parent.name or "trained", used)
        specs.append(
            PolicySpec(
                name,
                lambda task, p=model_path: TrainedPolicy.load(p, task, device=cfg["device"]),
                RUN_ENV[kind],
                policy_options_of(run_cfg),
                trained=True,
            )
        )
    return specs


def with_tuned_gains(cfg: dict[str, Any]) -> dict[str, Any]:
    """``cfg`` with, when it flies the tuned baselines, the tuned gains files' contents under
    ``tuned_gains`` (``{analytic, ilos, event}``): the saved results name the gains they were
    flown with, whatever ``baselines/configs/tuned/`` holds later."""
    if not cfg.get("tuned", True):
        return cfg
    from baselines.tune import POLICIES, TUNED_DIR

    files = {n: TUNED_DIR / f"{n}.yaml" for n in POLICIES}
    return {**cfg, "tuned_gains": {n: load_yaml(f) for n, f in files.items() if f.is_file()}}


def tuned_specs() -> list[PolicySpec]:
    """``analytic_tuned``, ``ilos_tuned`` and (formation) ``analytic_event_tuned``: the
    baselines with the gains shipped in ``baselines/configs/tuned/`` (:mod:`baselines.tune`)."""
    from baselines.tune import TUNED_DIR, make_tuned_policy

    specs = []
    for name, label, env in (("analytic", "analytic_tuned", None), ("ilos", "ilos_tuned", None),
                             ("event", "analytic_event_tuned", "formation")):  # fmt: skip
        if (TUNED_DIR / f"{name}.yaml").is_file():
            specs.append(PolicySpec(label, lambda task, n=name: make_tuned_policy(n, task), env))
    return specs


def _unique_name(base: str, used: set[str]) -> str:
    """``base``, or ``base_2``, ``base_3``, ... when taken; recorded in ``used``."""
    name, k = base, 2
    while name in used:
        name, k = f"{base}_{k}", k + 1
    used.add(name)
    return name


# ---------------------------------------------------------------------- running
def check_scenarios(cfg: dict[str, Any]) -> None:
    """Build every scenario's task once (one episode), so that options which only the
    simulator can check (a pipeline name, a current, a channel preset) fail before any
    scenario runs; errors name the scenario."""
    for sc in cfg["scenarios"]:
        try:
            make_task(sc["env"], 1, sc["options"])
        except ValueError as e:
            raise ValueError(f"scenario {sc['name']!r}: {e}") from None


def run(
    cfg: dict[str, Any], specs: list[PolicySpec] | None = None, workers: int = 1
) -> tuple[list[dict[str, Any]], dict[str, dict], list[str]]:
    """Every (scenario, policy); returns the result rows (with their intervals and ranks), the
    rollouts of episode 0 by scenario and policy (:func:`first_episode`, for the plots) and the
    skip notes. ``specs``:
    :func:`policy_specs` of ``cfg`` (built here when None). ``workers > 1`` runs the jobs in
    that many processes (:func:`baselines.job_pool.ordered_map`; each builds
    :func:`policy_specs` of ``cfg`` itself, so ``specs`` must be those); the rows are the same
    as with one (only ``wall_s`` differs)."""
    from tqdm import tqdm

    from baselines.job_pool import ordered_map
    from baselines.stats import interval_ranks

    if specs is None:
        specs = policy_specs(cfg)
    jobs = [(k, sp.name) for k, sc in enumerate(cfg["scenarios"]) for sp in specs if sp.flies(sc)]
    if workers > 1 and [s.name for s in specs] != [s.name for s in policy_specs(dict(cfg))]:
        raise ValueError("run(workers > 1) needs the policy_specs of cfg (the workers build them)")
    rows: list[dict[str, Any]] = []
    rollouts: dict[str, dict] = {sc["name"]: {} for sc in cfg["scenarios"]}
    notes: list[str] = []
    bar = tqdm(total=len(jobs), desc="benchmark", unit="run", file=sys.stderr)
    state = (cfg, {s.name: s for s in specs})
    results = ordered_map(run_job, jobs, _job_state, (cfg,), workers, state)
    for (k, name), (row, ro, note) in zip(jobs, results, strict=True):
        bar.set_postfix_str(f"{cfg['scenarios'][k]['name']} / {name}")
        bar.update()
        if note is not None:
            warnings.warn(note, stacklevel=1)
            notes.append(note)
            continue
        rows.append(row)
        rollouts[row["scenario"]][name] = ro
    bar.close()
    for r in rows:
        r["rank"] = 0
    for env, metric in RANK_METRIC.items():
        mine = [r for r in rows if r["env"] == env]
        for r, k in zip(mine, interval_ranks(mine, metric), strict=True):
            r["rank"] = k
    return rows, rollouts, notes


#: the time-major ``(T, E, ...)`` and the per-episode ``(E,)`` arrays of a Rollout
_TIME_MAJOR = ("rewards", "s_e", "y_e", "psi_e", "delta_s", "active", "slot_distance",
               "bits_sent", "action_sq", "power_w", "collision", "grounded", "lost_vehicle",
               "min_separation")  # fmt: skip
_PER_EPISODE = ("lengths", "lost", "seeds")


def first_episode(ro: Any) -> Any:
    """Episode 0 of a :class:`baselines.evaluation.Rollout` (every array cut to it, ``E = 1``):
    what the figures draw, without holding every episode's records of every job (16 episodes of
    400 s of 15 policies on 40 scenarios would be gigabytes)."""
    import dataclasses

    cut = {k: getattr(ro, k)[:, :1] for k in _TIME_MAJOR if getattr(ro, k) is not None}
    cut.update({k: getattr(ro, k)[:1] for k in _PER_EPISODE})
    if ro.coverage is not None:
        cut["coverage"] = {k: v[:1] for k, v in ro.coverage.items()}
    return dataclasses.replace(ro, **cut)


def _job_state(cfg: dict[str, Any]) -> tuple[dict[str, Any], dict[str, PolicySpec]]:
    """A worker's state: the config and its policies by name."""
    return cfg, {s.name: s for s in policy_specs(cfg)}


def run_job(
    state: tuple[dict[str, Any], dict[str, PolicySpec]], job: tuple[int, str]
) -> tuple[dict[str, Any] | None, Any, str | None]:
    """One (scenario index, policy name) job of :func:`run`: ``(row, rollout, None)``, or
    ``(None, None, note)`` when the policy does not fit the scenario."""
    from baselines.evaluation import episode_metrics, episode_values, run_episodes
    from baselines.stats import summarise

    cfg, specs = state
    sc, sp = cfg["scenarios"][job[0]], specs[job[1]]
    t0 = time.perf_counter()
    task = make_task(sc["env"], sc["episodes"], {**sc["options"], **sp.options})
    try:
        policy = sp.make(task)
    except ValueError as e:
        return None, None, f"{sp.name} skipped on {sc['name']}: {e}"
    seeds = cfg["seed"] + np.arange(sc["episodes"])
    ro = run_episodes(task, policy, seeds)
    agents = np.arange(1, task.n_agents) if sc["env"] == "formation" else None
    m = episode_metrics(ro, agents, cfg["settling"])
    ci = summarise(episode_values(ro, agents), HEADLINE, seed=cfg["seed"])
    row = {"scenario": sc["name"], "split": sc["split"], "env": sc["env"],
           "policy": sp.name, **m, **ci, "wall_s": time.perf_counter() - t0}  # fmt: skip
    return row, first_episode(ro), None


def baseline_names(specs: list[PolicySpec]) -> set[str]:
    """The hand-designed policies among ``specs`` (every spec but the trained runs)."""
    return {s.name for s in specs if not s.trained}


# ---------------------------------------------------------------------- outputs
def _fmt(fmt: str, v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return fmt.format(v)


def _md_label(label: str, bar: str = "\\|") -> str:
    """``"mean abs y_e (m)"`` -> ``"mean |y_e| (m)"`` (``bar`` escaped for markdown tables)."""
    if "abs " not in label:
        return label
    head, _, rest = label.partition("abs ")
    name, _, unit = rest.partition(" (")
    return f"{head}{bar}{name}{bar}" + (f" ({unit}" if unit else "")


def _policy_cell(r: dict[str, Any]) -> str:
    """The policy's name, marked with :data:`FAIL_MARK` when it failed an episode."""
    failed = float(r.get("failed_frac", 0.0) or 0.0)
    return f"{r['policy']} {FAIL_MARK}" if failed > 0 else str(r["policy"])


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The results as one markdown table of means (``-``: not applicable or never reached;
    :data:`FAIL_MARK`: the policy failed an episode)."""
    head = ["scenario", "policy", *(_md_label(label) for _, label, _ in METRICS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["scenario"], _policy_cell(r), *(_fmt(f, r[k]) for k, _, f in METRICS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _with_ci(r: dict[str, Any], key: str, fmt: str) -> str:
    """``mean [low, high]`` of a headline metric (``-`` when it does not apply); the interval
    is left out when it is a point (one episode)."""
    mean = r.get(key, math.nan)
    if not (isinstance(mean, float | int) and math.isfinite(mean)):
        return "-"
    lo, hi = r.get(f"{key}_ci_low", math.nan), r.get(f"{key}_ci_high", math.nan)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo == hi:
        return _fmt(fmt, mean)
    return f"{_fmt(fmt, mean)} [{_fmt(fmt, lo)}, {_fmt(fmt, hi)}]"


def headline_table(rows: list[dict[str, Any]]) -> str:
    """Per scenario and policy: the rank (by the env's :data:`RANK_METRIC`, tied where the 95 %
    intervals overlap), the :data:`HEADLINE` metrics as ``mean [low, high]``, and the safety
    figures; :data:`FAIL_MARK` marks a policy that failed an episode."""
    fmt = {k: f for k, _, f in METRICS}
    keys = (*HEADLINE, "failed_frac", "min_separation_m")
    labels = {k: label for k, label, _ in METRICS}
    head = ["scenario", "policy", "episodes", "rank", *(_md_label(labels[k]) for k in keys)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["scenario"], _policy_cell(r), str(r["episodes"]),
                 str(r["rank"]) if r.get("rank") else "-"]  # fmt: skip
        cells += [_with_ci(r, k, fmt[k]) if k in HEADLINE else _fmt(fmt[k], r[k]) for k in keys]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def aggregate_table(
    agg: list[dict[str, Any]], split: str, rows: list[dict[str, Any]] | None = None
) -> str:
    """The aggregate scores of one split: IQM [95 % interval] over its scenarios; a policy that
    failed an episode on one of them (in ``rows``) is marked :data:`FAIL_MARK`."""
    failed = {r["policy"] for r in rows or [] if r.get("split") == split
              and float(r.get("failed_frac", 0.0) or 0.0) > 0}  # fmt: skip
    head = ["policy", "scenarios", "score IQM [95 % CI]", "score mean",
            "better / tie / worse", "failed episodes"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for a in sorted((a for a in agg if a["split"] == split), key=lambda a: a["score_iqm"]):
        name = f"{a['policy']} {FAIL_MARK}" if a["policy"] in failed else a["policy"]
        lines.append(
            f"| {name} | {a['scenarios']} | {a['score_iqm']:.3g} "
            f"[{a['score_ci_low']:.3g}, {a['score_ci_high']:.3g}] | {a['score_mean']:.3g} "
            f"| {a['better']} / {a['tie']} / {a['worse']} | {a['failed_frac']:.0%} |"
        )
    return "\n".join(lines)


#: a run named ``<stem>_s<seed>`` is one seed of the policy ``<stem>``
_SEED_SUFFIX = re.compile(r"^(?P<stem>.+)_s(?P<seed>\d+)$")
#: figures summarised over the seeds of a policy
SEED_METRICS = ("mean_abs_y_e_m", "steady_abs_y_e_m", "mean_abs_delta_s_m", "fleet_bits_per_s",
                "mean_return")  # fmt: skip


def seed_groups(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario, the policies benchmarked with several seeds (runs named ``<stem>_s<k>``,
    at least two of them): ``{scenario, policy: stem, seeds, <metric>_mean, _std, _min, _max}``
    for :data:`SEED_METRICS` (std over the seeds, ddof 0)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        m = _SEED_SUFFIX.match(r["policy"])
        if m:
            groups.setdefault((r["scenario"], m.group("stem")), []).append(r)
    out = []
    for (scenario, stem), members in groups.items():
        if len(members) < 2:
            continue
        g: dict[str, Any] = {"scenario": scenario, "policy": stem, "seeds": len(members)}
        for k in SEED_METRICS:
            v = np.array([float(r[k]) for r in members])
            g.update({f"{k}_mean": float(v.mean()), f"{k}_std": float(v.std()),
                      f"{k}_min": float(v.min()), f"{k}_max": float(v.max())})  # fmt: skip
        out.append(g)
    return out


def seed_table(groups: list[dict[str, Any]]) -> str:
    """The seed groups as a markdown table: mean +- std [min, max] over the seeds."""
    head = ["scenario", "policy", "seeds", *(_md_label(label) for k, label, _ in METRICS
                                            if k in SEED_METRICS)]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    fmt = {k: f for k, _, f in METRICS}
    for g in groups:
        cells = [g["scenario"], g["policy"], str(g["seeds"])]
        for k, _, _ in METRICS:
            if k not in SEED_METRICS:
                continue
            if not np.isfinite(g[f"{k}_mean"]):
                cells.append("-")
                continue
            f = fmt[k]
            cells.append(f"{_fmt(f, g[f'{k}_mean'])} +- {_fmt(f, g[f'{k}_std'])} "
                         f"[{_fmt(f, g[f'{k}_min'])}, {_fmt(f, g[f'{k}_max'])}]")  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_markdown(
    cfg: dict[str, Any],
    rows: list[dict[str, Any]],
    notes: list[str],
    path: Path,
    aggregate: list[dict[str, Any]] | None = None,
) -> None:
    """``results.md``: per split, the headline table with intervals and ranks, the aggregate
    score and the table of every metric's mean; then the seed groups and the notes."""
    st = cfg["settling"]
    text = [
        "# Benchmark: trained agents vs the hand-designed controllers",
        "",
        f"Same seeded episodes for every policy (episode i from seed {cfg['seed']} + i). "
        "Return: the vehicle's (pipeline) or the followers' mean (formation), under the "
        "scenario's reward (the env's default weights unless the scenario sets reward_weights). "
        f"Settled: |s_e|, |y_e| <= {st['path_error_m']} m, |psi_e| <= "
        f"{st['heading_error_rad']} rad and |Delta s| <= {st['delta_s_m']} m from then on; "
        "the settle time is the mean over the settled episodes. Steady: the last 50 s of each "
        "episode (the second half of a shorter one than 100 s). Bits: the fleet's, all "
        "vehicles together, per second of the episode.",
        "",
        f"Intervals: mean [95 % percentile bootstrap interval] over the episodes. Rank: by the "
        f"steady |y_e| (one AUV) or steady |Delta s| (formation), policies whose intervals "
        f"overlap share a rank (errors below 1 cm count as 1 cm, intervals must be more than "
        f"1 % apart). {FAIL_MARK}: the policy failed (lost a vehicle, collided or "
        "grounded) in at least one episode. Score: the policy's steady error divided by the "
        "best hand-designed baseline's (the best tuned one where present) on each scenario, "
        "both floored at 1 cm, IQM over the split's scenarios [95 % bootstrap interval over "
        "scenarios]; below 1 is better than the best baseline.",
        "",
    ]
    for split in SPLITS:
        mine = [r for r in rows if r.get("split") == split]
        if not mine:
            continue
        text += [f"## Split: {split}", "", headline_table(mine), ""]
        if aggregate and any(a["split"] == split for a in aggregate):
            table = aggregate_table(aggregate, split, mine)
            text += [f"### Aggregate score ({split})", "", table, ""]
        text += [f"### Every metric ({split}, means over episodes)", "", markdown_table(mine), ""]
    groups = seed_groups(rows)
    if groups:
        text += [
            "## Across seeds",
            "",
            "Runs named `<policy>_s<seed>` are seeds of one policy: mean +- std [min, max] over "
            "them (each seed's own row is above).",
            "",
            seed_table(groups),
            "",
        ]
    text += [f"- {n}" for n in notes]
    path.write_text("\n".join(text) + "\n")


def plot_metrics(rows: list[dict[str, Any]], path: Path) -> None:
    """Grouped bars: one panel per metric, scenarios on x, one bar per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    by = {(r["scenario"], r["policy"]): r for r in rows}
    n_panels = len(METRICS) - 1  # every metric but the length
    n_cols = 5
    n_rows = -(-n_panels // n_cols)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(4.2 * n_cols, 3.75 * n_rows), squeeze=False)
    width = 0.8 / max(len(policies), 1)
    x = np.arange(len(scenarios))
    log_metrics = {
        "mean_abs_y_e_m",
        "max_abs_y_e_m",
        "steady_abs_y_e_m",
        "cross_track_rms_m",
        "mean_abs_delta_s_m",
        "steady_abs_delta_s_m",
        "final_abs_delta_s_m",
        "slot_distance_rms_m",
    }
    for ax, (key, label, _) in zip(axes.flat, METRICS, strict=False):
        any_bar = False
        for j, pol in enumerate(policies):
            vals = np.array([by.get((s, pol), {}).get(key, np.nan) for s in scenarios], float)
            vals[~np.isfinite(vals)] = np.nan
            if key in log_metrics:
                vals[vals <= 0] = np.nan
            any_bar |= bool(np.isfinite(vals).any())
            ax.bar(x + (j - (len(policies) - 1) / 2) * width, vals, width, label=pol)
        if key in log_metrics and any_bar:
            ax.set_yscale("log")
        ax.set_title(_md_label(label, "|"))
        ax.set_xticks(x, scenarios, rotation=30, ha="right", fontsize=7)
        ax.grid(axis="y", alpha=0.3)
    for ax in list(axes.flat)[n_panels:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_trajectories(name: str, rollouts: dict[str, Any], path: Path) -> None:
    """Top view (x east, y north) of episode 0 of every policy: pipeline and vehicle paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auv_envs.render import VEHICLE_COLORS

    n = len(rollouts)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 5.0), squeeze=False)
    for ax, (pol, ro) in zip(axes[0], rollouts.items(), strict=True):
        ax.plot(*ro.pipeline_xy.T, color="#8c7b6b", lw=3, alpha=0.5, label="pipeline")
        for i in range(ro.xy.shape[1]):
            c = VEHICLE_COLORS[i % len(VEHICLE_COLORS)]
            vname = ro.vehicle_names[i] if i < len(ro.vehicle_names) else f"vehicle {i}"
            ax.plot(*ro.xy[:, i].T, color=c, lw=1.2, label=vname)
            ax.plot(*ro.xy[0, i], "o", color=c, ms=4)
            ax.plot(*ro.xy[-1, i], "x", color=c, ms=6)
        lost = " (lost)" if ro.lost[0] else ""
        ax.set_title(f"{pol}: {ro.lengths[0] * ro.dt_s:.0f} s{lost}", fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{name}: episode 0 (seed {int(next(iter(rollouts.values())).seeds[0])})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


#: floor of the log-scale time series (m): an exact zero would vanish from the plot
TIMESERIES_FLOOR_M = 1e-6


def episode0_errors(ro: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Episode 0 of a rollout as ``(t_s, |y_e|, |Delta s|)``: time (s) at the end of each
    recorded step, the largest |y_e| over the vehicles and the largest |Delta s| over the
    followers (None without followers), each ``(T0,)`` in m."""
    n = int(ro.lengths[0])
    t_s = (np.arange(n) + 1) * ro.dt_s
    y = np.abs(ro.y_e[:n, 0]).max(axis=1)
    ds = np.abs(ro.delta_s[:n, 0][:, ro.followers]).max(axis=1) if ro.followers.size else None
    return t_s, y, ds


def plot_timeseries(name: str, rollouts: dict[str, Any], path: Path) -> None:
    """|y_e| (largest over the vehicles) and, with followers, |Delta s| (largest over the
    followers) against time of episode 0, every policy on the same log-scale axes (values
    below :data:`TIMESERIES_FLOOR_M` drawn at it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = {pol: episode0_errors(ro) for pol, ro in rollouts.items()}
    has_ds = any(ds is not None for _, _, ds in series.values())
    n = 2 if has_ds else 1
    fig, axes = plt.subplots(n, 1, figsize=(10, 3.4 * n), sharex=True, squeeze=False)
    panels = [(axes[0][0], 1, "max |y_e| over vehicles (m)")]
    if has_ds:
        panels.append((axes[1][0], 2, "max |Delta s| over followers (m)"))
    for ax, k, label in panels:
        for pol, s in series.items():
            if s[k] is not None:
                ax.plot(s[0], np.maximum(s[k], TIMESERIES_FLOOR_M), lw=1.0, label=pol)
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    axes[0][0].legend(fontsize=7, loc="best")
    axes[-1][0].set_xlabel("time (s)")
    seed = int(next(iter(rollouts.values())).seeds[0])
    fig.suptitle(f"{name}: episode 0 (seed {seed})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _no_state() -> bool:
    return True


def plot_figure(_state: Any, job: tuple[str, str, Any, str]) -> None:
    """One figure job of :func:`main` (a :func:`baselines.job_pool.ordered_map` job):
    ``("metrics", "", rows, folder)`` writes ``metrics.png``, ``("scenario", name, rollouts by
    policy, folder)`` the scenario's ``trajectories_<name>.png`` and ``timeseries_<name>.png``."""
    kind, name, data, out = job
    if kind == "metrics":
        plot_metrics(data, Path(out) / "metrics.png")
        return
    plot_trajectories(name, data, Path(out) / f"trajectories_{name}.png")
    plot_timeseries(name, data, Path(out) / f"timeseries_{name}.png")


def main(argv: list[str] | None = None) -> int:
    """The command line; user mistakes raise (``python -m`` prints them through
    :func:`baselines.cli.run_main` as one ``error: ...`` line, exit status 2). Everything is
    checked (config, scenarios, run folders, torch for trained runs, the output folder) before
    anything runs, and files are written only once the benchmark has run."""
    from baselines.job_pool import default_workers

    args = parse_args(argv)
    workers = default_workers() if args.workers is None else args.workers
    workers = check_min_int("--workers", workers, 1)
    if workers > default_workers():
        raise ValueError(
            f"--workers must be in 1..{default_workers()} (the CPUs this process may use; each "
            f"worker holds its own policies and episodes), got {workers}"
        )
    out = check_out_dir(args.out)
    cfg = resolve_config(load_yaml(args.config), args)
    check_scenarios(cfg)
    specs = policy_specs(cfg)
    t0 = time.perf_counter()
    rows, rollouts, notes = run(cfg, specs, workers)
    from baselines.stats import aggregate_scores

    agg = aggregate_scores(rows, baseline_names(specs), RANK_METRIC, seed=cfg["seed"])
    out.mkdir(parents=True, exist_ok=True)
    save_yaml(with_tuned_gains(cfg), out / "config.yaml")
    write_rows_csv(rows, CSV_FIELDS, out / "results.csv")
    write_rows_csv(agg, AGGREGATE_FIELDS, out / "aggregate.csv")
    write_markdown(cfg, rows, notes, out / "results.md", agg)
    written = ["results.csv", "aggregate.csv", "results.md", "config.yaml"]
    groups = seed_groups(rows)
    if groups:
        with (out / "seeds.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(groups[0]))
            w.writeheader()
            w.writerows(groups)
        written.append("seeds.csv")
    if not args.no_plots and rows:
        from baselines.job_pool import ordered_map

        figures = [("metrics", "", rows, str(out))]
        figures += [("scenario", name, ros, str(out)) for name, ros in rollouts.items() if ros]
        for _ in ordered_map(plot_figure, figures, _no_state, (), workers, True):
            pass
        written.append("metrics.png")
        written += ["trajectories_<scenario>.png", "timeseries_<scenario>.png"]
    print(headline_table(rows))
    for n in notes:
        print(f"note: {n}")
    print(f"benchmark took {time.perf_counter() - t0:.1f} s; wrote {', '.join(written)} to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
