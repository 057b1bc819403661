"""Formation error against bits per second: periodic, event-triggered and learned broadcasts.

``python -m baselines.pareto --out DIR [--config FILE] [--quick]`` flies every scenario of the
YAML config (default ``baselines/configs/pareto.yaml``; formation_v0 options) under the
analytic controller with

* ``analytic_periodic``: the leading vehicle broadcasts at every step the env allows, thinned by
  ``broadcast_period_s`` (setting ``period_s=P``; ``P = dt_s`` is the paper's every-step
  broadcast);
* ``analytic_event``: :class:`agents.event_trigger.EventTriggerPolicy`, a message when the
  followers' dead-reckoned prediction of ``s_1`` is off by more than the threshold, plus a
  heartbeat (setting ``threshold_m=T``);
* each hand-made message of ``messages`` (:mod:`auv_envs.core.messages`: ``arc_length_rate``,
  ``arc_length_timestamp``, ``next_stop``) under the same trigger at the same thresholds
  (policy ``analytic_event_<message>``, e.g. ``analytic_event_rate``: the followers and the
  trigger predict with the message's values, and the packet carries them) and, with
  ``messages.periodic: true``, under the periodic broadcast (``analytic_periodic_<message>``,
  left out by ``--quick``);
  a message a scenario cannot send is left out with a note (``next_stop`` needs a mission
  speed profile; ``arc_length_timestamp`` on a timestamped channel is ``analytic_event``);
* each learned transmit gate of ``learned_gates`` (a trained run, with the env options it was
  trained for, e.g. its budget); skipped with a note when the list is empty.

All settings of a scenario fly the same seeded episodes (episode ``i`` from seed ``seed + i``,
all episodes of a setting in one batched task). Figures (SI units):

* ``fleet_bits_per_s``: per episode, the bits all vehicles put on the channel (the env's
  ``bits_sent`` info, summed over the episode's steps and the vehicles) divided by the
  episode's duration, then the mean over episodes (:func:`baselines.evaluation.
  fleet_bits_per_second`: what the fleet spends, not the per-sender average);
* ``mean_abs_delta_s_m``: |Delta s| averaged over steps and followers, then episodes (as in
  ``baselines.benchmark``); ``final_abs_delta_s_m``: the largest follower's at the last step;
  ``steady_abs_delta_s_m``: the mean over the steady window (the last 50 s, the second half
  of an episode shorter than 100 s; :mod:`baselines.evaluation`);
* ``messages_per_s``: ``fleet_bits_per_s`` / packet bits;
* ``fleet_bits_per_s_ci_low`` / ``_ci_high`` and ``steady_abs_delta_s_m_ci_low`` /
  ``_ci_high``: the 95 % percentile-bootstrap intervals of those means over the episodes
  (:func:`baselines.stats.bootstrap_ci`; the value itself with one episode).

Writes into ``--out``: ``pareto.csv`` (columns ``scenario``, ``policy``, ``setting``,
``fleet_bits_per_s``, ``mean_abs_delta_s_m`` and the others above),
``pareto.png`` (per scenario, mean and steady |Delta s| against fleet bits per second, one
marker series per policy, the Pareto front of all of them as a line; each axis is linear unless
its data span more than :data:`LOG_SPREAD` (then log), so that no axis zooms into a narrow
window, and each panel's title states the spread, max / min, of its |Delta s|) and
``config.yaml`` (the resolved config). Nothing is
written before the config, the scenarios and every model have been checked.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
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
    save_yaml,
    write_rows_csv,
)
from baselines.evaluation import bits_per_second, fleet_bits_per_second
from baselines.stats import FAIL_MARK

__all__ = ["bits_per_second", "fleet_bits_per_second", "main", "pareto_front"]

TOP_KEYS = {"seed", "episodes", "variant", "scenarios", "periodic", "event", "learned_gates",
            "quick", "messages"}  # fmt: skip
#: the hand-made messages of ``messages.modes`` and their short names in the policy column
MESSAGE_NAMES = {"arc_length_rate": "rate", "arc_length_timestamp": "timestamp",
                 "next_stop": "next_stop"}  # fmt: skip
#: ``quick: false`` leaves a scenario out of ``--quick``
SCENARIO_KEYS = {"name", "options", "episodes", "quick"}
GATE_KEYS = {"model", "setting", "options", "name"}
QUICK_KEYS = {"episode_length_s", "episodes", "periods_s", "thresholds_m"}
CSV_FIELDS = ("scenario", "policy", "setting", "fleet_bits_per_s", "mean_abs_delta_s_m",
              "final_abs_delta_s_m", "steady_abs_delta_s_m", "messages_per_s", "failed_frac",
              "episodes", "wall_s", *(f"{k}_ci_{e}" for k in ("fleet_bits_per_s",
              "steady_abs_delta_s_m") for e in ("low", "high")))  # fmt: skip


def parse_args(argv: list[str] | None = None):
    p = ArgumentParser(
        prog="python -m baselines.pareto",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--config", type=Path, default=CONFIG_DIR / "pareto.yaml", help="YAML config")
    p.add_argument("--quick", action="store_true", help="the config's reduced grid, short episodes")
    p.add_argument("--no-plot", action="store_true", help="skip pareto.png")
    return p.parse_args(argv)


# ---------------------------------------------------------------------- config


def _positive_list(name: str, value: Any, unit: str) -> list[float]:
    ok = isinstance(value, list) and value
    nums = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not nums or not all(math.isfinite(v) and v > 0 for v in value):
        raise ValueError(f"{name} must be a non-empty list of numbers > 0 ({unit}), got {value!r}")
    return [float(v) for v in value]


def _scenarios(raw: Any, episodes: int, quick: dict | None) -> list[dict[str, Any]]:
    if not isinstance(raw, list) or not raw:
        raise ValueError("'scenarios' must be a non-empty list of {name, options, episodes}")
    out, names = [], set()
    for k, sc in enumerate(raw):
        where = f"scenarios[{k}]"
        sc, name = check_scenario_entry(where, sc, SCENARIO_KEYS, names)
        options = dict(sc.get("options") or {})
        n = check_min_int(f"{where}.episodes", sc.get("episodes", episodes), 1)
        in_quick = sc.get("quick", True)
        if not isinstance(in_quick, bool):
            raise ValueError(f"{where}.quick must be true or false, got {in_quick!r}")
        if quick is not None and not in_quick:
            continue
        if quick is not None:
            options["episode_length_s"] = quick["episode_length_s"]
            n = min(n, quick["episodes"])
        out.append({"name": name, "options": options, "episodes": n})
    return out


def _quick(raw: Any) -> dict[str, Any]:
    q = dict(raw or {})
    check_keys("quick", q, QUICK_KEYS)
    length = q.get("episode_length_s", 100.0)
    if isinstance(length, bool) or not isinstance(length, (int, float)) or not length > 0:
        raise ValueError(f"quick.episode_length_s must be a number > 0 (s), got {length!r}")
    return {
        "episode_length_s": float(length),
        "episodes": check_min_int("quick.episodes", q.get("episodes", 2), 1),
        "periods_s": _positive_list("quick.periods_s", q.get("periods_s", [0.1, 1.0, 10.0]), "s"),
        "thresholds_m": _positive_list(
            "quick.thresholds_m", q.get("thresholds_m", [0.05, 0.5]), "m"
        ),
    }


def _gates(raw: Any) -> list[dict[str, Any]]:
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise ValueError(
            f"learned_gates must be a list of {{model, setting, options}}, got {raw!r}"
        )
    out = []
    for k, g in enumerate(raw):
        where = f"learned_gates[{k}]"
        if not isinstance(g, dict) or not isinstance(g.get("model"), str) or not g["model"]:
            raise ValueError(f"{where} must be a mapping with a 'model' path or name, got {g!r}")
        check_keys(where, g, GATE_KEYS)
        name = str(g.get("name") or Path(g["model"]).stem)
        if name == "model":  # a run folder's model.zip: name it after the folder
            name = Path(g["model"]).parent.name or "learned_gate"
        out.append({"model": g["model"], "name": name, "setting": str(g.get("setting", name)),
                    "options": dict(g.get("options") or {})})  # fmt: skip
    return out


def _messages(raw: Any) -> dict[str, Any]:
    m = dict(raw or {})
    check_keys("messages", m, {"modes", "periodic"})
    modes = m.get("modes", [])
    if not isinstance(modes, list) or any(x not in MESSAGE_NAMES for x in modes):
        raise ValueError(f"messages.modes must be a list of {sorted(MESSAGE_NAMES)}, got {modes!r}")
    periodic = m.get("periodic", False)
    if not isinstance(periodic, bool):
        raise ValueError(f"messages.periodic must be true or false, got {periodic!r}")
    return {"modes": list(dict.fromkeys(modes)), "periodic": periodic}


def message_applies(mode: str, opts) -> str | None:
    """Why scenario options ``opts`` (FormationOptions) leave message ``mode`` out (None:
    they do not)."""
    if mode == "next_stop" and opts.speed_profile is None:
        return "needs a mission speed profile (inspection_stops or speed_schedule)"
    if mode == "arc_length_timestamp" and opts.sim.channel.timestamped:
        return "the channel is timestamped already: it is analytic_event"
    return None


def resolve_config(raw: dict[str, Any], quick: bool = False) -> dict[str, Any]:
    """The validated config with defaults filled in (``quick``: the reduced grid applied)."""
    from auv_envs.control import VARIANTS

    cfg = dict(raw)
    check_keys("top level", cfg, TOP_KEYS)
    q = _quick(cfg.get("quick"))
    periodic = dict(cfg.get("periodic") or {})
    check_keys("periodic", periodic, {"periods_s"})
    event = dict(cfg.get("event") or {})
    check_keys("event", event, {"thresholds_m", "max_interval_s"})
    variant = cfg.get("variant", "feedforward")
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {list(VARIANTS)}, got {variant!r}")
    heartbeat = event.get("max_interval_s", 5.0)
    if isinstance(heartbeat, bool) or not isinstance(heartbeat, (int, float)) or heartbeat <= 0:
        raise ValueError(f"event.max_interval_s must be a number > 0 (s), got {heartbeat!r}")
    episodes = check_min_int("episodes", cfg.get("episodes", 4), 1)
    out: dict[str, Any] = {
        "seed": check_min_int("seed", cfg.get("seed", 30_000), 0),
        "episodes": episodes,
        "variant": variant,
        "quick": bool(quick),
        "periods_s": _positive_list(
            "periodic.periods_s", periodic.get("periods_s", [0.1, 1.0, 10.0]), "s"
        ),
        "thresholds_m": _positive_list(
            "event.thresholds_m", event.get("thresholds_m", [0.05, 0.5]), "m"
        ),
        "max_interval_s": float(heartbeat),
        "learned_gates": _gates(cfg.get("learned_gates")),
        "messages": _messages(cfg.get("messages")),
        "scenarios": _scenarios(cfg.get("scenarios"), episodes, q if quick else None),
    }
    if quick:
        out["periods_s"], out["thresholds_m"] = q["periods_s"], q["thresholds_m"]
    _check_runs(out)
    return out


def _check_runs(cfg: dict[str, Any]) -> None:
    """Every (scenario, setting) gives valid env options and a valid policy (raises)."""
    from baselines.env_options import check_env_options

    for sc in cfg["scenarios"]:
        where = f"scenarios ({sc['name']}).options"
        opts = check_env_options("formation_shared", sc["options"], where)
        if not opts.transmit_gate:
            raise ValueError(f"{where}: transmit_gate must be True (the policies use the gate)")
        for p in cfg["periods_s"]:
            check_env_options("formation_shared", {**sc["options"], "broadcast_period_s": p},
                              f"{where} with periodic.periods_s {p}")  # fmt: skip
        timeout = opts.leader_timeout_s
        if not cfg["max_interval_s"] < timeout:
            raise ValueError(
                f"event.max_interval_s ({cfg['max_interval_s']} s) must be below the "
                f"leader_timeout_s ({timeout} s) of scenario {sc['name']!r}: without a message "
                "for that long the followers take over from the leader"
            )
        for g in cfg["learned_gates"]:
            check_env_options("formation_shared", {**sc["options"], **g["options"]},
                              f"{where} with learned_gates {g['name']!r}")  # fmt: skip
        for mode in cfg["messages"]["modes"]:
            if message_applies(mode, opts) is None:
                check_env_options("formation_shared", {**sc["options"], "message_mode": mode},
                                  f"{where} with messages.modes {mode!r}")  # fmt: skip


# ---------------------------------------------------------------------- runs
@dataclass
class Job:
    """One (scenario, policy, setting): env options and a policy factory."""

    scenario: dict[str, Any]
    policy: str
    setting: str
    options: dict[str, Any]
    make: Any  # task -> policy


def jobs(cfg: dict[str, Any]) -> tuple[list[Job], list[str]]:
    """Every run of the grid, and the notes on what is skipped."""
    from agents import AnalyticPolicy
    from agents.event_trigger import EventTriggerPolicy

    v, hb = cfg["variant"], cfg["max_interval_s"]
    out: list[Job] = []
    notes: list[str] = []
    for sc in cfg["scenarios"]:
        for p in cfg["periods_s"]:
            out.append(Job(sc, "analytic_periodic", f"period_s={p:g}",
                           {**sc["options"], "broadcast_period_s": p},
                           lambda task, v=v: AnalyticPolicy(task, variant=v)))  # fmt: skip
        for th in cfg["thresholds_m"]:
            out.append(Job(sc, "analytic_event", f"threshold_m={th:g}", dict(sc["options"]),
                           lambda task, v=v, th=th: EventTriggerPolicy(
                               task, variant=v, threshold_m=th, max_interval_s=hb)))  # fmt: skip
        for g in cfg["learned_gates"]:
            out.append(Job(sc, g["name"], g["setting"], {**sc["options"], **g["options"]},
                           lambda task, m=g["model"]: _load_gate(m, task)))  # fmt: skip
        out += _message_jobs(cfg, sc, notes)
    if not cfg["learned_gates"]:
        notes.append(
            "learned gates skipped: no trained gate models are listed (learned_gates in the config)"
        )
    return out, notes


def _message_jobs(cfg: dict[str, Any], sc: dict[str, Any], notes: list[str]) -> list[Job]:
    """The hand-made messages' runs of scenario ``sc`` (notes on those it leaves out)."""
    from agents import AnalyticPolicy
    from agents.event_trigger import EventTriggerPolicy
    from baselines.env_options import check_env_options

    v, hb = cfg["variant"], cfg["max_interval_s"]
    out: list[Job] = []
    for mode in cfg["messages"]["modes"]:
        why = message_applies(mode, check_env_options("formation_shared", sc["options"], "s"))
        if why is not None:
            notes.append(f"{sc['name']}: message {mode} left out: {why}")
            continue
        opts, short = {**sc["options"], "message_mode": mode}, MESSAGE_NAMES[mode]
        for th in cfg["thresholds_m"]:
            out.append(Job(sc, f"analytic_event_{short}", f"threshold_m={th:g}", dict(opts),
                           lambda task, v=v, th=th: EventTriggerPolicy(
                               task, variant=v, threshold_m=th, max_interval_s=hb)))  # fmt: skip
        if cfg["messages"]["periodic"] and not cfg["quick"]:  # --quick: the trigger only
            for p in cfg["periods_s"]:
                out.append(Job(sc, f"analytic_periodic_{short}", f"period_s={p:g}",
                               {**opts, "broadcast_period_s": p},
                               lambda task, v=v: AnalyticPolicy(task, variant=v)))  # fmt: skip
    return out


def _load_gate(model: str, task):
    from agents import TrainedPolicy

    return TrainedPolicy.load(model, task)


class _BitsRecorder:
    """A task proxy that records each step's ``bits_sent`` info ``(E, V)`` (bit)."""

    def __init__(self, task):
        self._task = task
        self.bits: list[np.ndarray] = []

    def __getattr__(self, name: str):
        return getattr(self._task, name)

    def reset(self, *args, **kwargs):
        self.bits = []
        return self._task.reset(*args, **kwargs)

    def step(self, actions):
        out = self._task.step(actions)
        self.bits.append(np.asarray(out[4]["bits_sent"], dtype=float).copy())
        return out


def run_job(job: Job, seed: int) -> dict[str, Any]:
    """Fly one job's episodes; its result row."""
    from baselines.env_factory import make_eval_task
    from baselines.evaluation import episode_metrics, episode_values, run_episodes
    from baselines.stats import summarise

    t0 = time.perf_counter()
    n = job.scenario["episodes"]
    task = _BitsRecorder(make_eval_task("formation", n, job.options))
    policy = job.make(task._task)
    ro = run_episodes(task, policy, seed + np.arange(n))
    m = episode_metrics(ro, np.arange(1, task.n_agents))
    bits = np.stack(task.bits)[: ro.active.shape[0]]
    per_episode = fleet_bits_per_second(bits, ro.active, ro.lengths, ro.dt_s)
    bps = float(per_episode.mean())
    packet = float(task.sim.channel.config.packet_bits)
    steady = episode_values(ro, np.arange(1, task.n_agents))["steady_abs_delta_s_m"]
    ci = summarise({"fleet_bits_per_s": per_episode, "steady_abs_delta_s_m": steady},
                   ("fleet_bits_per_s", "steady_abs_delta_s_m"))  # fmt: skip
    return {
        "scenario": job.scenario["name"],
        "policy": job.policy,
        "setting": job.setting,
        "fleet_bits_per_s": bps,
        "mean_abs_delta_s_m": m["mean_abs_delta_s_m"],
        "final_abs_delta_s_m": m["final_abs_delta_s_m"],
        "steady_abs_delta_s_m": m["steady_abs_delta_s_m"],
        "messages_per_s": bps / packet,
        "failed_frac": m["failed_frac"],
        "episodes": n,
        "wall_s": time.perf_counter() - t0,
        **{k: v for k, v in ci.items() if "_ci_" in k},
    }


class _PeriodicGate:
    """The analytic policy with each env's gate thinned to its own broadcast period: env ``e``
    may transmit only at the steps that are multiples of ``period_steps[e]`` (as the env's
    ``broadcast_period_s``), so that several periods fly in one batched task."""

    def __init__(self, task, policy, period_steps: np.ndarray):
        self.task, self.policy, self.k = task, policy, np.asarray(period_steps, np.int64)
        self.gate = task.action_map.gate_index

    def reset(self, *args, **kwargs):
        return self.policy.reset(*args, **kwargs)

    def act(self, obs):
        a = self.policy.act(obs)
        closed = (self.task.sim.step_count % self.k) != 0
        a[closed, :, self.gate] = -1.0
        return a


def steady_by_period(
    options: dict[str, Any],
    periods_s: list[float],
    seeds: np.ndarray,
    variant: str = "feedforward",
) -> np.ndarray:
    """Steady |Delta s| (m, the steady window of ``steady_abs_delta_s_m``) of the analytic policy
    broadcasting every ``periods_s[j]`` s, ``(len(periods_s),)``, each the mean over the
    episodes ``seeds``; all in one batched task (:class:`_PeriodicGate`). Its leader timeout is
    ``max(10 s, 2.5 x (longest period + airtime))`` for every period, so that no follower
    takes over from the live leader (a shorter period is never silent that long). The "bits
    matter" check of ``tests/test_bits_matter.py`` and docs/baselines.md."""
    from agents import AnalyticPolicy
    from baselines.env_factory import make_eval_task
    from baselines.evaluation import _steady_per_episode, run_episodes

    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    P, N = len(periods_s), seeds.shape[0]
    probe = make_eval_task("formation", 1, options)
    dt, air = probe.dt_s, probe.sim.channel.config.airtime_s
    timeout = max(10.0, 2.5 * (max(periods_s) + air))
    task = make_eval_task("formation", P * N, {**options, "leader_timeout_s": timeout})
    k = np.repeat([max(1, int(round(p / dt))) for p in periods_s], N)
    policy = _PeriodicGate(task, AnalyticPolicy(task, variant=variant), k)
    ro = run_episodes(task, policy, np.tile(seeds, P))
    per = _steady_per_episode(np.abs(ro.delta_s[:, :, ro.followers]), ro.lengths, ro.dt_s)
    return per.reshape(P, N).mean(axis=1)


def run(cfg: dict[str, Any], progress: bool = True) -> tuple[list[dict[str, Any]], list[str]]:
    """Every job of the grid (tqdm bar on stderr); the rows and the notes."""
    from tqdm import tqdm

    todo, notes = jobs(cfg)
    rows = []
    bar = tqdm(todo, desc="pareto", unit="run", file=sys.stderr, disable=not progress)
    for job in bar:
        bar.set_postfix_str(f"{job.scenario['name']} / {job.policy} {job.setting}")
        rows.append(run_job(job, cfg["seed"]))
    return rows, notes


def _check_gates(cfg: dict[str, Any]) -> None:
    """Load every learned gate once on each scenario (before anything is written)."""
    from baselines.env_factory import make_eval_task

    for g in cfg["learned_gates"]:
        for sc in cfg["scenarios"]:
            _load_gate(g["model"], make_eval_task("formation", 1, {**sc["options"],
                                                                   **g["options"]}))  # fmt: skip


# ---------------------------------------------------------------------- outputs
def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points of ``points (n, 2)`` (both coordinates minimised),
    sorted by the first coordinate."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    front, best = [], math.inf
    for i in order:
        if points[i, 1] < best:
            front.append(i)
            best = points[i, 1]
    return np.asarray(front, dtype=np.intp)


def markdown_table(rows: list[dict[str, Any]]) -> str:
    head = ["scenario", "policy", "setting", "fleet bit/s", "mean \\|Delta s\\| (m)",
            "final \\|Delta s\\| (m)", "steady \\|Delta s\\| (m)"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        failed = float(r.get("failed_frac", 0.0) or 0.0) > 0  # a failed episode: the mark
        policy = f"{r['policy']} {FAIL_MARK}" if failed else r["policy"]
        lines.append(
            f"| {r['scenario']} | {policy} | {r['setting']} | {r['fleet_bits_per_s']:.3g} | "
            f"{r['mean_abs_delta_s_m']:.3g} | {r['final_abs_delta_s_m']:.3g} | "
            f"{r['steady_abs_delta_s_m']:.3g} |"
        )
    return "\n".join(lines)


#: an axis spans a log scale when its positive data span more than this ratio (max / min)
LOG_SPREAD = 20.0


def spread(values: np.ndarray) -> float:
    """max / min of the finite positive ``values`` (nan when there are none)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    return float(v.max() / v.min()) if v.size else math.nan


def axis_scale(values: np.ndarray) -> str:
    """``"log"`` when the data span more than :data:`LOG_SPREAD`, else ``"linear"``."""
    r = spread(values)
    return "log" if math.isfinite(r) and r > LOG_SPREAD else "linear"


def _panel(ax, mine: list[dict[str, Any]], policies: list[str], key: str) -> float:
    """Markers per policy and the Pareto front of ``key`` against fleet bits/s, each axis
    linear or log by :func:`axis_scale` (linear axes start at 0); returns the spread of
    ``key``."""
    markers = "os^Dv<>P*X"
    pts = np.array([[r["fleet_bits_per_s"], r[key]] for r in mine], float)
    ok = np.isfinite(pts).all(axis=1) & (pts > 0).all(axis=1)
    for j, pol in enumerate(policies):
        sel = [i for i, r in enumerate(mine) if r["policy"] == pol and ok[i]]
        if sel:
            ax.plot(pts[sel, 0], pts[sel, 1], markers[j % len(markers)], label=pol, ms=7,
                    alpha=0.85)  # fmt: skip
            for i in sel:
                ax.annotate(mine[i]["setting"].split("=")[-1], pts[i], fontsize=6,
                            xytext=(3, 3), textcoords="offset points")  # fmt: skip
    good = np.flatnonzero(ok)
    if good.size:
        f = good[pareto_front(pts[good])]
        ax.step(pts[f, 0], pts[f, 1], "k--", where="post", lw=1, alpha=0.6,
                label="Pareto front")  # fmt: skip
        from matplotlib.ticker import NullFormatter

        xs, ys = axis_scale(pts[good, 0]), axis_scale(pts[good, 1])
        ax.set_xscale(xs)
        ax.set_yscale(ys)
        for axis, scale in ((ax.xaxis, xs), (ax.yaxis, ys)):
            if scale == "log":  # decade labels only (minor labels overlap on short spans)
                axis.set_minor_formatter(NullFormatter())
        if xs == "linear":
            ax.set_xlim(left=0.0)
        if ys == "linear":
            ax.set_ylim(bottom=0.0)
    ax.set_xlabel("fleet bits per second (all vehicles)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return spread(pts[good, 1]) if good.size else math.nan


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Per scenario (columns), against fleet bits/s: mean |Delta s| (top, the Pareto figure)
    and the steady |Delta s| of the last 50 s (bottom); settings annotated; each title states
    the spread (max / min) of the panel's |Delta s| and its axes' scales follow the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    fig, axes = plt.subplots(2, len(scenarios), figsize=(6.0 * len(scenarios), 9.0),
                             squeeze=False)  # fmt: skip
    for k, sc in enumerate(scenarios):
        mine = [r for r in rows if r["scenario"] == sc]
        r0 = _panel(axes[0, k], mine, policies, "mean_abs_delta_s_m")
        axes[0, k].set_ylabel("mean |Delta s| (m)")
        axes[0, k].set_title(f"{sc}\nmean |Delta s| spread {r0:.3g}x (max/min)", fontsize=9)
        r1 = _panel(axes[1, k], mine, policies, "steady_abs_delta_s_m")
        axes[1, k].set_ylabel("steady |Delta s|, steady window (m)")
        axes[1, k].set_title(f"steady |Delta s| spread {r1:.3g}x (max/min)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    check_out_dir(args.out)
    cfg = resolve_config(load_yaml(args.config), quick=args.quick)
    _check_gates(cfg)
    args.out.mkdir(parents=True, exist_ok=True)
    save_yaml(cfg, args.out / "config.yaml")
    t0 = time.perf_counter()
    rows, notes = run(cfg)
    write_rows_csv(rows, CSV_FIELDS, args.out / "pareto.csv")
    if not args.no_plot:
        plot(rows, args.out / "pareto.png")
    print(markdown_table(rows))
    for n in notes:
        print(f"note: {n}")
    print(f"pareto took {time.perf_counter() - t0:.1f} s; wrote pareto.csv"
          f"{'' if args.no_plot else ', pareto.png'} and config.yaml to {args.out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
