"""Seeded evaluation episodes of any policy on a batched task, and their figures of merit.

:func:`run_episodes` plays one episode per sub-env of a task (``task.num_envs`` episodes from the
given seeds, one batched task call per step, no auto-reset: a sub-env that ended keeps being
stepped but is no longer recorded) under a batched policy (``policy.act(obs (E, V, D)) ->
(E, V, A)``: :class:`agents.AnalyticPolicy` or :class:`agents.TrainedPolicy` of the task), and
returns per-step records. :func:`episode_metrics` turns them into the numbers reported by
``train_sb3``'s ``eval.json`` and by ``baselines.benchmark`` (SI units):

* ``mean_return``: the episode return, averaged over ``return_agents`` and then episodes;
* ``mean_abs_y_e_m`` / ``max_abs_y_e_m``: cross-track error over steps and vehicles, mean per
  episode then over episodes / maximum over everything;
* ``mean_abs_delta_s_m`` / ``final_abs_delta_s_m`` (followers only, NaN without followers): the
  coordination error |Delta s| averaged over steps and followers / the largest follower's at the
  episode's last step, then averaged over episodes;
* ``steady_abs_y_e_m``: mean |y_e| over the last ``STEADY_WINDOW_S`` (50 s) of each episode and
  every vehicle, then over episodes (the steady state, without the start transient);
* ``cross_track_rms_m``: root mean square of y_e over steps and vehicles, per episode, then
  averaged over episodes;
* ``slot_distance_rms_m`` (followers only, NaN without followers): the RMS of the followers' 3-D
  distance to their formation slot (the task's ``slot_distance`` info) over steps and
  followers, per episode, then averaged over episodes;
* ``bits_per_s``: per episode, the bits each recorded vehicle put on the channel (the task's
  ``bits_sent`` info summed over the episode's steps) divided by the episode's duration,
  averaged over the *senders* (the vehicles that sent at least once in that episode; 0 when
  none did), then over episodes; NaN for a task without an acoustic channel (one AUV);
* ``lost_frac``: share of episodes that ended in a failure: a vehicle lost (farther than
  ``lost_distance_m`` from its target), grounded or in a collision (the env's ``failure``
  term; the episode's end, before its time limit, and the vehicles' fate);
* ``coverage_all`` / ``coverage_longest_gap_m``: the inspection coverage at the episode's end
  (:mod:`auv_envs.tasks.coverage`: share of the inspected pipeline imaged by every camera, longest
  stretch no camera imaged), averaged over episodes;
* ``settle_time_s``: mean over the episodes that settled of the first time from which every
  vehicle's |s_e|, |y_e| <= ``path_error_m``, |psi_e| <= ``heading_error_rad`` and every
  follower's |Delta s| <= ``delta_s_m`` until the episode's end (a lost episode never settles);
  NaN when none did; ``settled_frac``: share of episodes that settled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_SETTLING",
    "Rollout",
    "bits_per_second",
    "episode_metrics",
    "run_episodes",
]

#: looser than the paper reproduction's 5 cm: a learned policy's steady state is noisier
DEFAULT_SETTLING = {"path_error_m": 0.25, "heading_error_rad": 0.1, "delta_s_m": 0.25}
#: the steady-state window at the end of every episode (s), as the paper reproduction's
STEADY_WINDOW_S = 50.0
COVERAGE_KEYS = ("at_least_1", "at_least_2", "all", "longest_gap_m")


@dataclass
class Rollout:
    """Per-step records of ``E`` episodes of ``V`` recorded vehicles (steps beyond an episode's
    end are masked by ``active``); ``xy`` is the top-view path of every simulated vehicle in
    episode 0 (``(T0, V_sim, 2)``) and ``pipeline_xy`` its pipeline polyline."""

    dt_s: float
    rewards: np.ndarray  # (T, E, V)
    s_e: np.ndarray  # (T, E, V) m
    y_e: np.ndarray  # (T, E, V) m
    psi_e: np.ndarray  # (T, E, V) rad
    delta_s: np.ndarray  # (T, E, V) m, 0 for a leader / a single vehicle
    active: np.ndarray  # (T, E) bool
    lengths: np.ndarray  # (E,) steps
    lost: np.ndarray  # (E,) bool
    followers: np.ndarray  # indices (into V) of the recorded followers
    seeds: np.ndarray  # (E,)
    xy: np.ndarray
    pipeline_xy: np.ndarray
    vehicle_names: tuple[str, ...]
    coverage: dict[str, np.ndarray] | None = None  # (E,) per key of COVERAGE_KEYS
    slot_distance: np.ndarray | None = None  # (T, E, V) m, 0 for a leader / a single vehicle
    bits_sent: np.ndarray | None = None  # (T, E, V) bit put on the channel at each step
    has_channel: bool = False  # the task has an acoustic channel (bits_per_s is defined)


def _followers(task) -> np.ndarray:
    """Indices of the task's recorded agents that are followers (have a formation error)."""
    return np.array(
        [i for i, n in enumerate(task.agent_names) if n.startswith("follower")], dtype=np.intp
    )


def run_episodes(task, policy, seeds) -> Rollout:
    """Play one episode per sub-env of ``task`` from ``seeds`` (one per sub-env) under
    ``policy`` (batched ``act``; ``reset(seed)`` is called with the first seed)."""
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    E, V, T = task.num_envs, task.n_agents, int(task.max_steps)
    if seeds.shape != (E,):
        raise ValueError(f"expected {E} seeds (one per sub-env), got {seeds.shape[0]}")
    obs, _ = task.reset(seeds=seeds)
    if hasattr(policy, "reset"):
        policy.reset(seed=int(seeds[0]))
    sim = task.sim
    keys = ("rewards", "s_e", "y_e", "psi_e", "delta_s", "slot_distance", "bits_sent")
    rec = {k: np.zeros((T, E, V)) for k in keys}
    active = np.zeros((T, E), dtype=bool)
    lengths = np.zeros(E, dtype=np.int64)
    lost = np.zeros(E, dtype=bool)
    xy = np.full((T + 1, sim.n_vehicles, 2), np.nan)
    xy[0] = sim.state[0, :, :2]
    live = np.ones(E, dtype=bool)
    coverage = {k: np.full(E, np.nan) for k in COVERAGE_KEYS}
    t = 0
    for t in range(T):
        obs, rew, term, trunc, infos = task.step(policy.act(obs))
        active[t] = live
        rec["rewards"][t] = rew
        rec["s_e"][t] = infos["along_track_error"]
        rec["y_e"][t] = infos["cross_track_error"]
        rec["psi_e"][t] = infos["heading_error"]
        rec["delta_s"][t] = infos["formation_error"]
        rec["slot_distance"][t] = infos.get("slot_distance", 0.0)
        rec["bits_sent"][t] = infos.get("bits_sent", 0.0)
        if live[0]:
            xy[t + 1] = sim.state[0, :, :2]
        done = live & (np.asarray(term) | np.asarray(trunc))
        if done.any() and "coverage" in infos:
            for k, v in coverage.items():
                v[done] = infos["coverage"][k][done]
        lengths[done] = t + 1
        failed = np.asarray(infos["lost"]) | np.asarray(infos.get("grounded", False))
        failed = failed | np.asarray(infos.get("collision", False))
        lost |= done & failed.any(axis=1)
        live &= ~done
        if not live.any():
            break
    T_used = t + 1
    lengths[live] = T_used  # cannot happen (truncation at max_steps), kept for safety
    pipe = sim.pipelines[int(sim.pipeline_index[0])]
    inner = getattr(task, "inner", task)
    return Rollout(
        dt_s=float(task.dt_s),
        **{k: v[:T_used] for k, v in rec.items()},
        active=active[:T_used],
        lengths=lengths,
        lost=lost,
        followers=_followers(task),
        seeds=seeds,
        xy=xy[: int(lengths[0]) + 1],
        pipeline_xy=np.stack([pipe.x, pipe.y], axis=-1),
        vehicle_names=tuple(inner.agent_names),
        coverage=coverage,
        has_channel=getattr(sim, "channel", None) is not None,
    )


def _rms_per_episode(x: np.ndarray, active: np.ndarray) -> np.ndarray:
    """RMS of ``x (T, E, V)`` over the active steps (``active (T, E)``) and the vehicles of each
    episode, ``(E,)``; NaN for an episode without a recorded step or vehicle."""
    n = active.sum(axis=0) * x.shape[2]
    sq = (x * x * active[..., None]).sum(axis=(0, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(n > 0, sq / np.maximum(n, 1), np.nan))


def bits_per_second(bits: np.ndarray, active: np.ndarray, lengths: np.ndarray, dt_s: float):
    """Mean over episodes of the mean over *senders* of bits sent per second (module docstring).

    Args: ``bits (T, E, V)`` put on the channel per step (bit), ``active (T, E)`` recorded
    steps, ``lengths (E,)`` episode steps, ``dt_s`` (s). An episode where no vehicle sent
    counts 0 bit/s. E.g. one vehicle of three sending 32 bit every second: 32 bit/s."""
    total = (bits * active[..., None]).sum(axis=0)  # (E, V)
    duration = np.maximum(lengths, 1) * dt_s
    rate = total / duration[:, None]
    senders = total > 0
    n = senders.sum(axis=1)
    per = np.where(n > 0, rate.sum(axis=1) / np.maximum(n, 1), 0.0)
    return float(per.mean())


def _steady_mean(x: np.ndarray, lengths: np.ndarray, dt_s: float) -> float:
    """Mean of ``x (T, E, V)`` over the last ``STEADY_WINDOW_S`` of each episode (all of a
    shorter one) and the vehicles, then over episodes."""
    n = max(1, int(round(STEADY_WINDOW_S / dt_s)))
    per = [x[max(0, int(L) - n) : int(L), e].mean() for e, L in enumerate(lengths) if L > 0]
    return float(np.mean(per)) if per else math.nan


def _settle_time(ok: np.ndarray, length: int, dt_s: float) -> float:
    """First time (s) from which ``ok[:length]`` holds to the end; inf if not at the end."""
    ok = ok[:length]
    if length == 0 or not ok[-1]:
        return math.inf
    bad = np.flatnonzero(~ok)
    return float((bad[-1] + 1) * dt_s) if bad.size else 0.0


def episode_metrics(
    ro: Rollout,
    return_agents: np.ndarray | None = None,
    settling: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Figures of merit of a rollout (module docstring); ``return_agents``: indices of the
    recorded agents whose returns are averaged (all when None)."""
    st = {**DEFAULT_SETTLING, **(settling or {})}
    mask = ro.active[..., None]  # (T, E, 1)
    n_steps = np.maximum(ro.lengths, 1)
    agents = slice(None) if return_agents is None else np.asarray(return_agents)
    returns = (ro.rewards * mask).sum(axis=0)[:, agents].mean(axis=1)  # (E,)
    abs_y = np.abs(ro.y_e) * mask
    mean_y = abs_y.sum(axis=(0, 2)) / (n_steps * ro.y_e.shape[2])
    out: dict[str, Any] = {
        "episodes": int(ro.lengths.shape[0]),
        "mean_return": float(returns.mean()),
        "std_return": float(returns.std()),
        "mean_abs_y_e_m": float(mean_y.mean()),
        "max_abs_y_e_m": float(abs_y.max()),
        "mean_abs_delta_s_m": math.nan,
        "final_abs_delta_s_m": math.nan,
        "steady_abs_y_e_m": _steady_mean(np.abs(ro.y_e), ro.lengths, ro.dt_s),
        "cross_track_rms_m": float(np.nanmean(_rms_per_episode(ro.y_e, ro.active))),
        "slot_distance_rms_m": math.nan,
        "bits_per_s": math.nan,
        "lost_frac": float(ro.lost.mean()),
        "mean_length_s": float(ro.lengths.mean() * ro.dt_s),
    }
    cov = ro.coverage or {}
    for key, name in (("all", "coverage_all"), ("longest_gap_m", "coverage_longest_gap_m")):
        x = cov.get(key)
        finite = x is not None and bool(np.isfinite(x).any())
        out[name] = float(np.nanmean(x)) if finite else math.nan
    f = ro.followers
    ok = (
        (np.abs(ro.s_e) <= st["path_error_m"])
        & (np.abs(ro.y_e) <= st["path_error_m"])
        & (np.abs(ro.psi_e) <= st["heading_error_rad"])
    ).all(axis=2)
    if f.size:
        ds = np.abs(ro.delta_s[:, :, f])
        out["mean_abs_delta_s_m"] = float(
            ((ds * mask).sum(axis=(0, 2)) / (n_steps * f.size)).mean()
        )
        last = np.maximum(ro.lengths - 1, 0)
        out["final_abs_delta_s_m"] = float(ds[last, np.arange(len(last))].max(axis=1).mean())
        ok &= (ds <= st["delta_s_m"]).all(axis=2)
        if ro.slot_distance is not None:
            rms = _rms_per_episode(ro.slot_distance[:, :, f], ro.active)
            out["slot_distance_rms_m"] = float(np.nanmean(rms))
    if ro.has_channel and ro.bits_sent is not None:
        out["bits_per_s"] = bits_per_second(ro.bits_sent, ro.active, ro.lengths, ro.dt_s)
    times = np.array(
        [
            math.inf if ro.lost[e] else _settle_time(ok[:, e], int(ro.lengths[e]), ro.dt_s)
            for e in range(len(ro.lengths))
        ]
    )
    settled = np.isfinite(times)
    out["settled_frac"] = float(settled.mean())
    out["settle_time_s"] = float(times[settled].mean()) if settled.any() else math.nan
    return out
