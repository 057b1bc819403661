"""Statistics of the benchmark: bootstrap confidence intervals, the interquartile mean, rankings
that only separate what the intervals separate, and an aggregate score over scenarios.

* :func:`bootstrap_ci`: the 95 % percentile bootstrap confidence interval of the mean of one
  policy's per-episode values on one scenario (``scipy.stats.bootstrap``, ``n_resamples``
  resamples, seeded, so that a rerun gives the same interval); one episode (a deterministic
  scenario) gives the degenerate interval ``[x, x]``.
* :func:`iqm`: the interquartile mean (rliable's robust aggregate, Agarwal et al. 2021): the mean
  of the middle 50 % of the values, ``scipy.stats.trim_mean(x, 0.25)`` (the plain mean below 4
  values, where nothing is trimmed).
* :func:`interval_ranks`: per scenario, rank 1 + the number of policies whose interval lies
  entirely below this one's (lower is better): policies whose intervals overlap share a rank,
  so a rank difference is a separation at the 95 % level of both intervals. Errors are compared
  at a resolution of :data:`RESOLUTION_M` (1 cm: values below it count as 1 cm, below what an
  AUV's navigation resolves) and intervals must be apart by more than :data:`RANK_RTOL` (1 %)
  to separate, so that the point "intervals" of a deterministic scenario (one episode) do not
  rank digits of numerical noise.
* :func:`aggregate_scores`: per policy and split, the score of each scenario is the policy's
  mean of the headline metric divided by the best reference's mean on that scenario (the best
  *tuned* baseline, a policy whose name ends in ``_tuned``, when one flew it; else the best
  hand-designed one), so 1 is as good as the best baseline and below 1 better; both errors are
  floored at :data:`RESOLUTION_M` first (a ratio of two sub-centimetre errors says nothing). The
  aggregate is the IQM of the scores over the split's scenarios, with a percentile bootstrap
  interval over scenarios (resampled with replacement).

NaN values (a metric that does not apply) are dropped before any statistic; no value left gives
NaN.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CONFIDENCE",
    "N_RESAMPLES",
    "RANK_RTOL",
    "FAIL_MARK",
    "RESOLUTION_M",
    "verdict",
    "aggregate_scores",
    "bootstrap_ci",
    "interval_ranks",
    "iqm",
    "summarise",
]

CONFIDENCE = 0.95
N_RESAMPLES = 2000
#: errors (m) below this count as this in ranks and scores: 1 cm, below an AUV's navigation
RESOLUTION_M = 0.01
#: the mark of a policy that failed an episode (a vehicle lost, grounded or collided) in tables
FAIL_MARK = "\u2020"
#: two intervals separate when one's upper end is below the other's lower end by more than this
#: share of the latter
RANK_RTOL = 0.01


def _finite(x: Iterable[float]) -> np.ndarray:
    a = np.asarray(list(x) if not isinstance(x, np.ndarray) else x, dtype=float).reshape(-1)
    return a[np.isfinite(a)]


def iqm(x: Iterable[float]) -> float:
    """Interquartile mean of the finite values of ``x`` (NaN when none)."""
    from scipy.stats import trim_mean

    a = _finite(x)
    return float(trim_mean(a, 0.25)) if a.size else math.nan


def bootstrap_ci(
    x: Iterable[float],
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
    statistic: str = "mean",
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (``statistic="mean"``) or the IQM (``"iqm"``)
    of the finite values of ``x``; ``(x, x)`` for one value, ``(nan, nan)`` for none."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if statistic not in ("mean", "iqm"):
        raise ValueError(f"statistic must be 'mean' or 'iqm', got {statistic!r}")
    a = _finite(x)
    if a.size == 0:
        return math.nan, math.nan
    if a.size == 1 or np.all(a == a[0]):
        return float(a[0]), float(a[0])
    from scipy.stats import bootstrap, trim_mean

    def stat(s, axis=-1):
        return np.mean(s, axis=axis) if statistic == "mean" else trim_mean(s, 0.25, axis=axis)

    res = bootstrap(
        (a,), stat, confidence_level=confidence, n_resamples=n_resamples, method="percentile",
        vectorized=True, random_state=np.random.default_rng(seed),
    )  # fmt: skip
    lo, hi = res.confidence_interval
    return float(lo), float(hi)


def summarise(values: dict[str, np.ndarray], metrics: Sequence[str], seed: int = 0):
    """``{<m>_ci_low, <m>_ci_high, <m>_iqm}`` of the per-episode ``values`` of each metric."""
    out: dict[str, float] = {}
    for k in metrics:
        v = values.get(k, np.array([math.nan]))
        out[f"{k}_ci_low"], out[f"{k}_ci_high"] = bootstrap_ci(v, seed=seed)
        out[f"{k}_iqm"] = iqm(v)
    return out


def interval_ranks(
    rows: list[dict[str, Any]],
    metric: str,
    key: str = "scenario",
    resolution: float = RESOLUTION_M,
    rtol: float = RANK_RTOL,
) -> list[int]:
    """Per row, its rank among the rows of the same ``key`` by ``metric`` (lower is better):
    1 + the number of rows whose ``<metric>_ci_high`` lies below this row's ``<metric>_ci_low``
    (both floored at ``resolution``) by more than ``rtol`` of the latter; 0 for a row without a
    finite interval (not ranked)."""
    ranks = []
    for r in rows:
        lo = float(r.get(f"{metric}_ci_low", math.nan))
        if not math.isfinite(lo):
            ranks.append(0)
            continue
        lo = max(lo, resolution)
        better = 0
        for o in rows:
            if o is r or o[key] != r[key]:
                continue
            hi = float(o.get(f"{metric}_ci_high", math.nan))
            better += math.isfinite(hi) and max(hi, resolution) < lo * (1.0 - rtol)
        ranks.append(1 + better)
    return ranks


def _reference(rows: list[dict[str, Any]], baselines: set[str], metric: str):
    """The row of the best (smallest mean ``metric``) tuned baseline of one scenario's rows,
    else of all its baselines; None when none flew it."""
    cands = [r for r in rows if r["policy"] in baselines and math.isfinite(float(r[metric]))]
    tuned = [r for r in cands if r["policy"].endswith("_tuned")]
    pool = tuned or cands
    return min(pool, key=lambda r: float(r[metric])) if pool else None


def _interval(r: dict[str, Any], metric: str, resolution: float) -> tuple[float, float]:
    """``(low, high)`` of a row's 95 % interval of ``metric`` floored at ``resolution`` (the
    mean for both when the row has none: one deterministic episode)."""
    v = float(r[metric])
    lo, hi = (float(r.get(f"{metric}_ci_{k}", math.nan)) for k in ("low", "high"))
    lo, hi = (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else (v, v)
    return max(lo, resolution), max(hi, resolution)


def verdict(
    row: dict[str, Any],
    reference: dict[str, Any],
    metric: str,
    resolution: float = RESOLUTION_M,
    rtol: float = RANK_RTOL,
) -> str:
    """``"better"`` / ``"worse"`` when ``row``'s interval of ``metric`` lies entirely below /
    above ``reference``'s by more than ``rtol`` (both floored at ``resolution``, as the ranks),
    else ``"tie"``."""
    lo, hi = _interval(row, metric, resolution)
    ref_lo, ref_hi = _interval(reference, metric, resolution)
    if hi < ref_lo * (1.0 - rtol):
        return "better"
    if lo > ref_hi * (1.0 + rtol):
        return "worse"
    return "tie"


def aggregate_scores(
    rows: list[dict[str, Any]],
    baselines: set[str],
    metric_of: dict[str, str],
    seed: int = 0,
    resolution: float = RESOLUTION_M,
) -> list[dict[str, Any]]:
    """Per split and policy, the IQM over scenarios of ``metric / best baseline's metric``
    (module docstring) with its bootstrap interval over scenarios: rows ``{split, policy,
    scenarios, score_iqm, score_ci_low, score_ci_high, score_mean, better, tie, worse,
    failed_frac}``: ``better`` / ``tie`` / ``worse`` count the scenarios by :func:`verdict`
    against the best tuned baseline's row, ``failed_frac`` is the mean over the scenarios of
    the share of failed episodes. ``metric_of``: the
    headline metric per env (e.g. ``{"pipeline": "steady_abs_y_e_m", "formation":
    "steady_abs_delta_s_m"}``); ``baselines``: the names of the hand-designed policies."""
    by_scenario: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_scenario.setdefault(r["scenario"], []).append(r)
    scores: dict[tuple[str, str], list[float]] = {}
    counts: dict[tuple[str, str], dict[str, int]] = {}
    failed: dict[tuple[str, str], list[float]] = {}
    for mine in by_scenario.values():
        metric = metric_of[mine[0]["env"]]
        ref_row = _reference(mine, baselines, metric)
        if ref_row is None:
            continue
        ref = float(ref_row[metric])
        for r in mine:
            v = float(r[metric])
            if math.isfinite(v):
                key = (r["split"], r["policy"])
                scores.setdefault(key, []).append(max(v, resolution) / max(ref, resolution))
                tally = counts.setdefault(key, {"better": 0, "tie": 0, "worse": 0})
                tally[verdict(r, ref_row, metric, resolution)] += 1
                failed.setdefault(key, []).append(float(r.get("failed_frac", 0.0) or 0.0))
    out = []
    for (split, policy), s in sorted(scores.items()):
        lo, hi = bootstrap_ci(s, seed=seed, statistic="iqm")
        out.append(
            {"split": split, "policy": policy, "scenarios": len(s), "score_iqm": iqm(s),
             "score_ci_low": lo, "score_ci_high": hi, "score_mean": float(np.mean(s)),
             **counts[(split, policy)],
             "failed_frac": float(np.mean(failed[(split, policy)]))}
        )  # fmt: skip
    return out
