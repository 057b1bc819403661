"""Tune the hand-designed controllers' gains on training seeds (``python -m baselines.tune``).

``python -m baselines.tune --policy analytic|ilos|event --out DIR`` searches the gains of one
baseline with optuna's TPE sampler (seeded by ``--seed``: the same seed gives the same trials and
the same best gains, the episodes being seeded too) over the scenario distribution of the config
(default ``baselines/configs/tune.yaml``):

* ``analytic``: the paper's law (:class:`agents.AnalyticPolicy`, feed-forward speed law): the
  path-following gains ``k2`` (1/s), ``theta_a`` (rad), ``k_delta`` (1/m), the followers' speed
  gain ``k3`` (1/s) and speed-adaptation gain ``k_v`` (m/s); ``k1`` is the simulator's
  virtual-target gain (``virtual_target_gain``) and stays the env's;
* ``ilos``: :class:`agents.ILOSPolicy`: ``lookahead_m``, ``integral_gain_mps``, ``heading_gain``;
* ``event``: :class:`agents.EventTriggerPolicy` with the tuned analytic gains: ``threshold_m``
  at a stated bit price (``bit_price_m_per_bps``, default 1 mm per bit/s of fleet traffic).

Objective (minimised), per scenario, from :func:`baselines.evaluation.run_episodes` and
:func:`baselines.evaluation.episode_metrics`: ``mean_abs_y_e_m`` (all vehicles), plus on the
formation ``mean_abs_delta_s_m`` (followers), plus ``loss_penalty_m`` (100 m) times the share of
episodes lost, grounded or in a collision, plus for ``event`` ``bit_price_m_per_bps`` times the
fleet's bits per second (every vehicle's bits over the episode's duration, summed over the
vehicles); the trial's value is the mean over the scenarios. A trial whose gains fail to build
or whose value is not finite scores ``loss_penalty_m``.

Seeds: episode ``i`` of every scenario starts from ``seed_start + i`` (``70000 + i`` by default);
the range ``[seed_start, seed_start + seed_count)`` is checked against
:func:`reserved_seed_ranges` (the benchmark's, the Pareto study's and every training config's
training, validation and test seeds): the tuner refuses an overlap.

Budget: ``--trials`` (default 40) or ``--budget-min`` minutes, whichever ends first; a budget
cut leaves a prefix of the same seed's full sequence. On the 2-core development machine, shared
with other jobs, one analytic or ILOS trial (12 episodes over 4 scenarios) took 8-16 s: the
shipped 40 analytic trials took 6.5 min (docs/baselines.md, section 4).

Writes into ``--out``: ``best.yaml`` (the best gains, their objective and trial), ``trials.csv``
(every trial's gains, value, per-scenario costs and wall time), ``config.yaml`` (the resolved
tuning config) and ``history.png`` (objective per trial and the running best). Copy
``best.yaml`` to ``baselines/configs/tuned/<policy>.yaml`` to ship it; :func:`load_tuned` reads
the shipped gains by name and :func:`make_tuned_policy` builds a policy from them (the
benchmark's ``analytic_tuned``, ``ilos_tuned`` and ``analytic_event_tuned``).

Example::

    python -m baselines.tune --policy analytic --out results/tune_analytic --seed 0
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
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

__all__ = [
    "POLICIES",
    "TUNED_DIR",
    "check_seed_range",
    "load_tuned",
    "make_tuned_policy",
    "reserved_seed_ranges",
    "resolve_config",
    "tune",
]

POLICIES = ("analytic", "ilos", "event")
#: the shipped tuned gains, one YAML per policy (a copy of the tuner's best.yaml)
TUNED_DIR = CONFIG_DIR / "tuned"
TRAIN_CONFIG_DIR = Path(__file__).resolve().parents[1] / "train" / "configs"
#: width (seeds) reserved from each evaluation config's first seed: the configs' episode counts
#: may grow (the benchmark's full run), so the whole block of 1000 counts as theirs
RESERVED_WIDTH = 1000
TOP_KEYS = {
    "seed_start",
    "seed_count",
    "sampler_seed",
    "trials",
    "loss_penalty_m",
    "bit_price_m_per_bps",
    "policies",
}
POLICY_KEYS = {"variant", "space", "scenarios", "analytic_gains", "max_interval_s"}
SCENARIO_KEYS = {"name", "env", "options", "episodes"}
#: the gains each policy's search space may name
SPACE_NAMES = {
    "analytic": {"k2", "theta_a", "k_delta", "k3", "k_v", "v_min", "v_max"},
    "ilos": {"lookahead_m", "integral_gain_mps", "heading_gain", "max_crab_rad"},
    "event": {"threshold_m"},
}


# ---------------------------------------------------------------------- seeds
def reserved_seed_ranges() -> list[tuple[int, int, str]]:
    """Seed ranges ``(start, stop, owner)`` (``stop`` exclusive) the tuner must not use: the
    benchmark's and the Pareto study's episodes (``seed`` + i), and per training config the
    training envs' seeds (``seed`` .. ``seed + num_envs``), validation (``eval.seed``, default
    10000) and test (``eval.test_seed``, default 50000) episodes; each evaluation range is at
    least :data:`RESERVED_WIDTH` wide."""
    out: list[tuple[int, int, str]] = []
    for name in ("benchmark.yaml", "pareto.yaml"):
        path = CONFIG_DIR / name
        if path.is_file():
            raw = load_yaml(path)
            seed = int(raw.get("seed", 20_000 if name == "benchmark.yaml" else 30_000))
            episodes = [int(raw.get("episodes", 8))]
            episodes += [int(s.get("episodes", 0)) for s in raw.get("scenarios") or []]
            out.append((seed, seed + max(RESERVED_WIDTH, *episodes), f"baselines/configs/{name}"))
    for path in sorted(TRAIN_CONFIG_DIR.glob("*.yaml")):
        raw = safe_load(path.read_text()) or {}
        ev = raw.get("eval") or {}
        where = f"train/configs/{path.name}"
        seed = int(raw.get("seed", 0))
        out.append((seed, seed + max(1, int(raw.get("num_envs", 1))), f"{where} (training)"))
        for key, default, what in (("seed", 10_000, "validation"), ("test_seed", 50_000, "test")):
            s = int(ev.get(key, default))
            n = int(ev.get("test_episodes" if what == "test" else "episodes") or 16)
            out.append((s, s + max(RESERVED_WIDTH, n), f"{where} ({what})"))
    return out


def check_seed_range(start: int, count: int) -> tuple[int, int]:
    """``(start, start + count)`` if the tuning seeds overlap no :func:`reserved_seed_ranges`,
    else ``ValueError`` naming the config whose seeds they would see."""
    check_min_int("seed_start", start, 0)
    check_min_int("seed_count", count, 1)
    stop = start + count
    for lo, hi, owner in reserved_seed_ranges():
        if start < hi and lo < stop:
            raise ValueError(
                f"tuning seeds [{start}, {stop}) overlap the seeds [{lo}, {hi}) of {owner}: "
                "choose seed_start/seed_count outside every benchmark and evaluation range"
            )
    return start, stop


# ---------------------------------------------------------------------- config
def _space(policy: str, raw: Any) -> dict[str, tuple[float, float, bool]]:
    if not isinstance(raw, dict) or not raw:
        raise ValueError(f"policies.{policy}.space must be a mapping name: [low, high, log]")
    check_keys(f"policies.{policy}.space", raw, SPACE_NAMES[policy])
    out = {}
    for name, v in raw.items():
        ok = isinstance(v, list | tuple) and len(v) == 3 and isinstance(v[2], bool)
        if not ok or not all(isinstance(x, int | float) for x in v[:2]) or not 0 < v[0] < v[1]:
            raise ValueError(
                f"policies.{policy}.space.{name} must be [low, high, log] with 0 < low < high "
                f"and log true/false, got {v!r}"
            )
        out[name] = (float(v[0]), float(v[1]), bool(v[2]))
    return out


def resolve_config(raw: dict[str, Any], policy: str, args: argparse.Namespace | None = None):
    """The validated tuning config of ``policy`` with defaults and command-line overrides; the
    seed range is checked (:func:`check_seed_range`)."""
    from baselines.env_options import check_env_options

    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {list(POLICIES)}, got {policy!r}")
    check_keys("top level", raw, TOP_KEYS)
    pols = raw.get("policies") or {}
    if policy not in pols:
        raise ValueError(f"the config has no policies.{policy} section")
    pc = dict(pols[policy])
    check_keys(f"policies.{policy}", pc, POLICY_KEYS)
    a = args
    cfg: dict[str, Any] = {
        "policy": policy,
        "seed_start": int(raw.get("seed_start", 70_000)),
        "seed_count": int(raw.get("seed_count", 1000)),
        "sampler_seed": raw.get("sampler_seed", 0) if a is None or a.seed is None else a.seed,
        "trials": raw.get("trials", 40) if a is None or a.trials is None else a.trials,
        "budget_min": None if a is None else a.budget_min,
        "loss_penalty_m": float(raw.get("loss_penalty_m", 100.0)),
        "bit_price_m_per_bps": float(raw.get("bit_price_m_per_bps", 1e-3)),
        "variant": str(pc.get("variant", "feedforward")),
        "space": _space(policy, pc.get("space")),
    }
    check_min_int("--seed", cfg["sampler_seed"], 0)
    check_min_int("--trials", cfg["trials"], 1)
    if cfg["budget_min"] is not None and not cfg["budget_min"] > 0:
        raise ValueError(f"--budget-min must be > 0 (minutes), got {cfg['budget_min']!r}")
    if policy == "event":
        cfg["analytic_gains"] = str(pc.get("analytic_gains", "tuned"))
        if cfg["analytic_gains"] not in ("tuned", "paper"):
            raise ValueError("policies.event.analytic_gains must be 'tuned' or 'paper'")
        cfg["max_interval_s"] = float(pc.get("max_interval_s", 5.0))
    names: set[str] = set()
    cfg["scenarios"] = []
    for k, sc in enumerate(pc.get("scenarios") or []):
        where = f"policies.{policy}.scenarios[{k}]"
        sc, name = check_scenario_entry(where, sc, SCENARIO_KEYS, names)
        if sc.get("env") not in ("pipeline", "formation"):
            raise ValueError(f"{where}.env must be 'pipeline' or 'formation'")
        options = dict(sc.get("options") or {})
        if a is not None and a.episode_length_s is not None:
            options["episode_length_s"] = float(a.episode_length_s)
            options.pop("max_cycles", None)
        kind = "pipeline" if sc["env"] == "pipeline" else "formation_shared"
        check_env_options(kind, options, f"{where} ({name}).options")
        episodes = sc.get("episodes", 2) if a is None or a.episodes is None else a.episodes
        cfg["scenarios"].append(
            {
                "name": name,
                "env": sc["env"],
                "options": options,
                "episodes": check_min_int(f"{where}.episodes", episodes, 1),
            }
        )
    if not cfg["scenarios"]:
        raise ValueError(f"policies.{policy}.scenarios must be a non-empty list")
    if policy == "event" and any(s["env"] != "formation" for s in cfg["scenarios"]):
        raise ValueError("policies.event.scenarios: the event trigger flies formations only")
    most = max(s["episodes"] for s in cfg["scenarios"])
    if most > cfg["seed_count"]:
        raise ValueError(f"seed_count ({cfg['seed_count']}) < the most episodes ({most})")
    check_seed_range(cfg["seed_start"], cfg["seed_count"])
    return cfg


# ---------------------------------------------------------------------- gains and policies
def _with_k1(path_gains, task):
    """``path_gains`` with ``k1`` = the task's ``virtual_target_gain`` (the simulator's) and
    ``v_max`` raised to the mission's speed limit where that is higher
    (:func:`auv_envs.control.analytic.mission_speed_limit`; 1.5 m/s at the default mission)."""
    from auv_envs.control.analytic import mission_speed_limit
    from auv_envs.core.pipelines import make_pipeline

    inner = getattr(task, "inner", task)
    sim = inner.options.sim
    spec = sim.pipeline if sim.pipelines is None else sim.pipelines[0]
    v_max = max(
        path_gains.v_max,
        mission_speed_limit(inner.options, make_pipeline(spec, sim.table_spacing_m)),
    )
    return dataclasses.replace(path_gains, k1=float(sim.virtual_target_gain), v_max=v_max)


def gains_from_params(policy: str, params: dict[str, float], cfg: dict[str, Any] | None = None):
    """The policy constructor's keyword arguments for the gains ``params`` (names of
    :data:`SPACE_NAMES`): ``analytic``: ``path_gains``, ``k_v``; ``ilos``: ``gains``;
    ``event``: ``threshold_m`` (+ the analytic gains and ``max_interval_s`` of ``cfg``)."""
    from agents import ILOSGains
    from auv_envs.control import PathFollowingGains

    if policy == "analytic":
        p = {k: v for k, v in params.items() if k != "k_v"}
        return {"path_gains": PathFollowingGains(**p), "k_v": params.get("k_v")}
    if policy == "ilos":
        return {"gains": ILOSGains(**params)}
    cfg = cfg or {}
    base = {"path_gains": None, "k_v": None}
    if cfg.get("analytic_gains", "tuned") == "tuned":
        base = load_tuned("analytic")
    return {
        **base,
        "threshold_m": float(params["threshold_m"]),
        "max_interval_s": float(cfg.get("max_interval_s", 5.0)),
    }


def build_policy(policy: str, task, kwargs: dict[str, Any], variant: str = "feedforward"):
    """The ``policy`` baseline on ``task`` with the constructor ``kwargs`` (``k1`` set to the
    task's). ``ilos`` on an underactuated vehicle: ``ValueError`` (tuned on the fully actuated
    vehicle; the benchmark skips it there)."""
    from agents import AnalyticPolicy, EventTriggerPolicy, ILOSPolicy
    from auv_envs.core.vehicles import UnderactuatedModel

    kw = dict(kwargs)
    if kw.get("path_gains") is not None:
        kw["path_gains"] = _with_k1(kw["path_gains"], task)
    if policy == "analytic":
        return AnalyticPolicy(task, variant=variant, **kw)
    if policy == "ilos":
        pol = ILOSPolicy(task, variant=variant, **kw)
        if isinstance(pol.core.controller.model, UnderactuatedModel):
            raise ValueError("the tuned ILOS gains are for the fully actuated vehicle")
        return pol
    if policy == "event":
        return EventTriggerPolicy(task, variant=variant, **kw)
    raise ValueError(f"policy must be one of {list(POLICIES)}, got {policy!r}")


def load_tuned(name: str, directory: str | Path | None = None) -> dict[str, Any]:
    """The shipped tuned gains of ``name`` (``analytic``, ``ilos``, ``event``) as the policy
    constructor's keyword arguments: ``analytic``: ``{path_gains: PathFollowingGains, k_v}``;
    ``ilos``: ``{gains: ILOSGains}``; ``event``: ``{path_gains, k_v, threshold_m,
    max_interval_s}``. ``directory``: default :data:`TUNED_DIR`."""
    from agents import ILOSGains
    from auv_envs.control import PathFollowingGains

    if name not in POLICIES:
        raise ValueError(f"tuned gains name must be one of {list(POLICIES)}, got {name!r}")
    path = Path(directory or TUNED_DIR) / f"{name}.yaml"
    raw = load_yaml(path)
    g = dict(raw.get("gains") or {})
    if name == "ilos":
        return {"gains": ILOSGains(**g)}
    if name == "analytic":
        return gains_from_params("analytic", g)
    a = dict(raw.get("analytic_gains") or {})
    k_v = a.pop("k_v", None)
    return {
        "path_gains": PathFollowingGains(**a) if a else None,
        "k_v": k_v,
        "threshold_m": float(g["threshold_m"]),
        "max_interval_s": float(raw.get("max_interval_s", 5.0)),
    }


def make_tuned_policy(name: str, task, directory: str | Path | None = None):
    """The ``name`` baseline (``analytic``, ``ilos``, ``event``; feed-forward speed law) with
    its shipped tuned gains on ``task``."""
    return build_policy(name, task, load_tuned(name, directory))


# ---------------------------------------------------------------------- objective
def scenario_cost(cfg: dict[str, Any], sc: dict[str, Any], kwargs: dict[str, Any]) -> float:
    """The objective of one scenario (module docstring) for the gains ``kwargs``."""
    from baselines.env_factory import make_task
    from baselines.evaluation import episode_metrics, run_episodes

    task = make_task(sc["env"], sc["episodes"], sc["options"])
    pol = build_policy(cfg["policy"], task, kwargs, cfg["variant"])
    ro = run_episodes(task, pol, cfg["seed_start"] + np.arange(sc["episodes"]))
    agents = np.arange(1, task.n_agents) if sc["env"] == "formation" else None
    m = episode_metrics(ro, agents)
    cost = m["mean_abs_y_e_m"] + cfg["loss_penalty_m"] * m["failed_frac"]
    if sc["env"] == "formation":
        cost += m["mean_abs_delta_s_m"]
    if cfg["policy"] == "event":
        cost += cfg["bit_price_m_per_bps"] * m["fleet_bits_per_s"]
    return float(cost) if math.isfinite(cost) else cfg["loss_penalty_m"]


def evaluate(cfg: dict[str, Any], params: dict[str, float]) -> tuple[float, dict[str, float]]:
    """``(objective, cost per scenario)`` of the gains ``params``: the mean over the scenarios;
    gains that fail to build score ``loss_penalty_m``."""
    try:
        kwargs = gains_from_params(cfg["policy"], params, cfg)
        costs = {sc["name"]: scenario_cost(cfg, sc, kwargs) for sc in cfg["scenarios"]}
    except ValueError:
        return cfg["loss_penalty_m"], {}
    return float(np.mean(list(costs.values()))), costs


def tune(cfg: dict[str, Any], progress: bool = True):
    """Run the study of ``cfg`` (:func:`resolve_config`); returns ``(study, rows)``: the optuna
    study and one row per trial (number, value, gains, per-scenario costs, wall_s)."""
    import optuna
    from tqdm import tqdm

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=int(cfg["sampler_seed"]))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    rows: list[dict[str, Any]] = []
    deadline = None if cfg["budget_min"] is None else time.perf_counter() + 60 * cfg["budget_min"]
    bar = tqdm(
        total=cfg["trials"],
        desc=f"tune {cfg['policy']}",
        unit="trial",
        file=sys.stderr,
        disable=not progress,
    )

    def objective(trial) -> float:
        t0 = time.perf_counter()
        params = {
            n: trial.suggest_float(n, lo, hi, log=log) for n, (lo, hi, log) in cfg["space"].items()
        }
        value, costs = evaluate(cfg, params)
        rows.append(
            {
                "trial": trial.number,
                "value": value,
                **params,
                **{f"cost_{k}": v for k, v in costs.items()},
                "wall_s": time.perf_counter() - t0,
            }
        )
        return value

    def after(study, trial) -> None:
        bar.update(1)
        bar.set_postfix_str(f"best {study.best_value:.4g}")
        if deadline is not None and time.perf_counter() > deadline:
            study.stop()

    study.optimize(objective, n_trials=cfg["trials"], callbacks=[after])
    bar.close()
    return study, rows


# ---------------------------------------------------------------------- outputs
def best_record(cfg: dict[str, Any], study, rows: list[dict[str, Any]], wall_s: float):
    """The ``best.yaml`` mapping: policy, gains, objective, trial and how it was tuned."""
    best = study.best_trial
    rec: dict[str, Any] = {
        "policy": cfg["policy"],
        "variant": cfg["variant"],
        "gains": {k: float(v) for k, v in best.params.items()},
        "objective": float(best.value),
        "trial": int(best.number),
        "costs": {k[5:]: v for k, v in rows[best.number].items() if k.startswith("cost_")},
        "trials": len(rows),
        "sampler_seed": int(cfg["sampler_seed"]),
        "seeds": [cfg["seed_start"], cfg["seed_start"] + cfg["seed_count"]],
        "scenarios": [s["name"] for s in cfg["scenarios"]],
        "wall_min": round(wall_s / 60.0, 2),
    }
    if cfg["policy"] == "event":
        kw = gains_from_params("event", best.params, cfg)
        a = {} if kw["path_gains"] is None else dataclasses.asdict(kw["path_gains"])
        a = {k: a[k] for k in ("k2", "theta_a", "k_delta", "k3") if k in a}
        if kw["k_v"] is not None:
            a["k_v"] = float(kw["k_v"])
        rec["analytic_gains"] = a
        rec["max_interval_s"] = kw["max_interval_s"]
        rec["bit_price_m_per_bps"] = cfg["bit_price_m_per_bps"]
    return rec


def plot_history(rows: list[dict[str, Any]], path: Path, policy: str) -> None:
    """Objective per trial (dots, log scale) and the running best (line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = np.array([r["value"] for r in rows])
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.semilogy(np.arange(len(v)), v, "o", ms=3, alpha=0.6, label="trial")
    ax.semilogy(np.arange(len(v)), np.minimum.accumulate(v), "-", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (m)")
    ax.set_title(f"baselines.tune --policy {policy}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_outputs(cfg, study, rows, out: Path, wall_s: float, plots: bool = True) -> dict:
    """``best.yaml``, ``trials.csv``, ``config.yaml`` and ``history.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    rec = best_record(cfg, study, rows, wall_s)
    save_yaml(rec, out / "best.yaml")
    resolved = {**cfg, "space": {k: list(v) for k, v in cfg["space"].items()}}
    save_yaml(resolved, out / "config.yaml")
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    write_rows_csv(rows, tuple(fields), out / "trials.csv")
    if plots:
        plot_history(rows, out / "history.png", cfg["policy"])
    return rec


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.tune",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--policy", required=True, choices=POLICIES, help="the baseline to tune")
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument(
        "--config",
        type=Path,
        default=CONFIG_DIR / "tune.yaml",
        help="YAML config: scenario distribution, seeds, search space, objective",
    )
    p.add_argument("--seed", type=int, default=None, help="TPE sampler seed (config: sampler_seed)")
    p.add_argument("--trials", type=int, default=None, help="trials (config: trials)")
    p.add_argument(
        "--budget-min",
        type=float,
        default=None,
        help="stop after the trial that passes this many minutes",
    )
    p.add_argument("--episodes", type=int, default=None, help="episodes of every scenario")
    p.add_argument(
        "--episode-length-s",
        type=float,
        default=None,
        help="every episode this long (s; a short smoke run)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip history.png")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    check_out_dir(args.out)
    cfg = resolve_config(load_yaml(args.config), args.policy, args)
    t0 = time.perf_counter()
    study, rows = tune(cfg)
    wall = time.perf_counter() - t0
    rec = write_outputs(cfg, study, rows, args.out, wall, plots=not args.no_plots)
    gains = ", ".join(f"{k} = {v:.4g}" for k, v in rec["gains"].items())
    print(
        f"best of {len(rows)} trials ({wall / 60:.1f} min): {gains}; objective "
        f"{rec['objective']:.4g} m -> {args.out / 'best.yaml'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
