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
* ``steady_abs_y_e_m`` / ``steady_abs_delta_s_m`` (followers only): mean |y_e| over every vehicle
  / mean |Delta s| over the followers in the *steady window*, the last ``STEADY_WINDOW_S``
  (50 s) of each episode (the second half of one shorter than 100 s), then over episodes: the
  same window for every policy, after the start transient (``transient_time_s`` says whether
  it had ended by then);
* ``transient_time_s``: the 2 % settling time of the tracking error ``e(t) = max(max_v |y_e|,
  max_f |Delta s|)`` (vehicles v, followers f): the first time from which ``e(t) <= e_ss +
  0.02 (e_peak - e_ss)`` holds to the episode's end, with ``e_peak`` the largest ``e`` of the
  episode and ``e_ss`` the largest ``e`` in the steady window (the steady ripple's envelope);
  an episode whose error peaks inside the steady window (growing, never settled) counts its
  whole length; mean over episodes. A ``transient_time_s`` beyond ``length - 50 s`` means the
  steady window still holds some of the transient;
* ``control_effort``: mean of the squared normalised motion actions (the first
  ``command_dim`` components of every recorded agent's action, clipped to [-1, 1], without the
  transmit gate or message) over steps, agents and components, then over episodes: 0 for no
  actuation, 1 for every actuator at its limit all the time;
* ``energy_j`` (dynamic vehicle model only, NaN on the kinematic one, which has no forces): the
  fleet's propulsive work per episode, ``sum_v integral |tau_u u| + |tau_v v| + |tau_r r| dt``
  (J; thrust times surge speed through the water, plus the lateral thruster's and the yaw
  moment's work when fully actuated; the underactuated vehicle's rudder does no work of its own,
  only ``|tau_u u|`` counts), each actuator's power taken as an absolute value (no
  regeneration), the velocities averaged over the start and end of the step for which the
  command is held; mean over episodes;
* ``cross_track_rms_m``: root mean square of y_e over steps and vehicles, per episode, then
  averaged over episodes;
* ``slot_distance_rms_m`` (followers only, NaN without followers): the RMS of the followers' 3-D
  distance to their formation slot (the task's ``slot_distance`` info) over steps and
  followers, per episode, then averaged over episodes;
* ``fleet_bits_per_s``: per episode, the bits every recorded vehicle put on the channel (the
  task's ``bits_sent`` info summed over the episode's steps and the vehicles) divided by the
  episode's duration, then the mean over episodes: what the fleet spends on the channel;
  ``leader_bits_per_s`` / ``follower_bits_per_s``: the same for the leader alone / the
  followers together (the two add up to the fleet's); NaN for a task without an acoustic
  channel (one AUV);
* ``bits_per_s`` (deprecated, kept for the learned gate's cost and the shipped models'
  registry): the per-sender average of :func:`bits_per_second`;
* ``failed_frac``: share of episodes that ended in a failure: a vehicle lost (farther than
  ``lost_distance_m`` from its target), grounded or in a collision (the env's ``failure``
  term; the episode's end, before its time limit, and the vehicles' fate); ``lost_frac``,
  ``collision_frac``, ``grounded_frac``: share of episodes in which a vehicle was lost / in a
  collision / grounded at some recorded step (an episode may count in several);
* ``min_separation_m``: the smallest 3-D distance between two vehicles over the recorded steps
  of an episode (the task's ``min_separation_m`` info), then the minimum over episodes (the
  closest any episode came); NaN with one vehicle;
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
    "EPISODE_VALUES",
    "Rollout",
    "ever_flagged",
    "bits_per_second",
    "episode_metrics",
    "episode_values",
    "fleet_bits_per_second",
    "run_episodes",
]

#: looser than the paper reproduction's 5 cm: a learned policy's steady state is noisier
DEFAULT_SETTLING = {"path_error_m": 0.25, "heading_error_rad": 0.1, "delta_s_m": 0.25}
#: the steady-state window at the end of every episode (s), as the paper reproduction's
STEADY_WINDOW_S = 50.0
COVERAGE_KEYS = ("at_least_1", "at_least_2", "all", "longest_gap_m")
#: the transient ends when the error stays within this share of its peak above the steady ripple
TRANSIENT_BAND = 0.02
#: the metrics :func:`episode_values` gives per episode (for confidence intervals)
EPISODE_VALUES = (
    "mean_return",
    "mean_abs_y_e_m",
    "steady_abs_y_e_m",
    "mean_abs_delta_s_m",
    "steady_abs_delta_s_m",
    "transient_time_s",
    "fleet_bits_per_s",
    "leader_bits_per_s",
    "follower_bits_per_s",
    "control_effort",
    "energy_j",
)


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
    action_sq: np.ndarray | None = None  # (T, E, V) mean squared normalised motion action
    power_w: np.ndarray | None = None  # (T, E) fleet propulsive power (W), dynamic model only
    collision: np.ndarray | None = None  # (T, E, V) bool
    grounded: np.ndarray | None = None  # (T, E, V) bool
    lost_vehicle: np.ndarray | None = None  # (T, E, V) bool
    min_separation: np.ndarray | None = None  # (T, E, V) m, None with one vehicle
    leader: int | None = None  # index (into V) of the recorded leader, None without one


def _followers(task) -> np.ndarray:
    """Indices of the task's recorded agents that are followers (have a formation error)."""
    return np.array(
        [i for i, n in enumerate(task.agent_names) if n.startswith("follower")], dtype=np.intp
    )


def _leader(task) -> int | None:
    """Index of the task's recorded agent named ``leader*`` (None: no leader, one AUV)."""
    lead = [i for i, n in enumerate(task.agent_names) if n.startswith("leader")]
    return lead[0] if lead else None


#: (command name, body velocity index) pairs whose product is an actuator's mechanical power
_POWER_TERMS = {"tau_u_N": "U", "tau_v_N": "V", "tau_r_N_m": "R"}


def _power_terms(model) -> list[tuple[int, int]]:
    """``(command index, state index)`` of every force / moment command of ``model`` (empty for
    the kinematic model, whose commands are a speed and a yaw rate)."""
    from auv_envs.core import state as st

    names = tuple(getattr(model, "command_names", ()))
    return [(i, getattr(st, _POWER_TERMS[n])) for i, n in enumerate(names) if n in _POWER_TERMS]


def propulsive_power_w(
    command: np.ndarray, vel0: np.ndarray, vel1: np.ndarray, terms: list[tuple[int, int]]
) -> np.ndarray:
    """The fleet's propulsive power (W) over one step, ``(E,)``: the sum over vehicles and the
    force commands ``terms`` (:func:`_power_terms`) of ``|command * (v0 + v1) / 2|``, with
    ``command (E, V, C)`` the held physical command and ``vel0`` / ``vel1 (E, V, STATE_DIM)`` the
    states at the step's start and end (body velocities through the water)."""
    p = np.zeros(command.shape[0])
    for ci, si in terms:
        p += np.abs(command[..., ci] * 0.5 * (vel0[..., si] + vel1[..., si])).sum(axis=1)
    return p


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
    keys = ("rewards", "s_e", "y_e", "psi_e", "delta_s", "slot_distance", "bits_sent",
            "action_sq", "min_separation")  # fmt: skip
    rec = {k: np.zeros((T, E, V)) for k in keys}
    flags = {k: np.zeros((T, E, V), dtype=bool) for k in ("collision", "grounded", "lost")}
    terms = _power_terms(sim.model)
    power = np.zeros((T, E)) if terms else None
    n_motion = int(sim.model.command_dim)
    has_sep = False
    active = np.zeros((T, E), dtype=bool)
    lengths = np.zeros(E, dtype=np.int64)
    lost = np.zeros(E, dtype=bool)
    xy = np.full((T + 1, sim.n_vehicles, 2), np.nan)
    xy[0] = sim.state[0, :, :2]
    live = np.ones(E, dtype=bool)
    coverage = {k: np.full(E, np.nan) for k in COVERAGE_KEYS}
    t = 0
    for t in range(T):
        action = np.asarray(policy.act(obs), dtype=float)
        before = sim.state.copy() if terms else None
        obs, rew, term, trunc, infos = task.step(action)
        active[t] = live
        a = np.clip(action.reshape(E, V, -1)[..., :n_motion], -1.0, 1.0)
        rec["action_sq"][t] = (a * a).mean(axis=-1)
        if terms:
            power[t] = propulsive_power_w(sim.last_command, before, sim.state, terms)
        for k, v in flags.items():
            v[t] = np.asarray(infos.get(k, False), dtype=bool)
        if "min_separation_m" in infos:
            has_sep = True
            rec["min_separation"][t] = infos["min_separation_m"]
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
        **{k: v[:T_used] for k, v in rec.items() if k != "min_separation"},
        min_separation=rec["min_separation"][:T_used] if has_sep else None,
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
        power_w=None if power is None else power[:T_used],
        collision=flags["collision"][:T_used],
        grounded=flags["grounded"][:T_used],
        lost_vehicle=flags["lost"][:T_used],
        leader=_leader(task),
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


def fleet_bits_per_second(
    bits: np.ndarray, active: np.ndarray, lengths: np.ndarray, dt_s: float
) -> np.ndarray:
    """Per episode, the bits all vehicles put on the channel per second, ``(E,)`` (bit/s).

    Args: ``bits (T, E, V)`` put on the channel per step (bit; pass a subset of ``V`` for the
    leader's or the followers' share), ``active (T, E)`` recorded steps, ``lengths (E,)``
    episode steps, ``dt_s`` (s). E.g. a leader sending 32 bit a second and two followers 8 bit
    a second each: 48 bit/s (the per-sender average of :func:`bits_per_second` says 16)."""
    total = (bits * active[..., None]).sum(axis=(0, 2))  # (E,)
    return total / (np.maximum(lengths, 1) * dt_s)


def _steady_window(lengths: np.ndarray, dt_s: float, e: int) -> slice:
    """The steady window of episode ``e``: its last ``STEADY_WINDOW_S``, or its second half
    when it is shorter than twice that (so that a short episode keeps a transient)."""
    L = int(lengths[e])
    n = max(1, min(int(round(STEADY_WINDOW_S / dt_s)), L - L // 2))
    return slice(max(0, L - n), L)


def _steady_per_episode(x: np.ndarray, lengths: np.ndarray, dt_s: float) -> np.ndarray:
    """Mean of ``x (T, E, V)`` over the steady window and the vehicles, per episode ``(E,)``
    (NaN for an empty episode or no vehicle)."""
    out = np.full(len(lengths), math.nan)
    for e, L in enumerate(lengths):
        if L > 0 and x.shape[2] > 0:
            out[e] = x[_steady_window(lengths, dt_s, e), e].mean()
    return out


def _transient_per_episode(err: np.ndarray, lengths: np.ndarray, dt_s: float) -> np.ndarray:
    """The 2 % settling time (s) of ``err (T, E)`` per episode ``(E,)`` (module docstring)."""
    out = np.full(len(lengths), math.nan)
    for e, L in enumerate(lengths):
        L = int(L)
        if L == 0:
            continue
        x = err[:L, e]
        window = _steady_window(lengths, dt_s, e)
        if int(np.argmax(x)) >= window.start:  # the error peaks late: growing, never settled
            out[e] = L * dt_s
            continue
        e_ss = float(x[window].max())
        band = e_ss + TRANSIENT_BAND * (float(x.max()) - e_ss)
        bad = np.flatnonzero(x > band)
        out[e] = float((bad[-1] + 1) * dt_s) if bad.size else 0.0
    return out


def episode_values(ro: Rollout, return_agents: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The metrics of :data:`EPISODE_VALUES` per episode, each ``(E,)`` (NaN where a metric does
    not apply: no followers, no channel, a kinematic vehicle); :func:`episode_metrics` reports
    their means, ``baselines.stats`` their confidence intervals."""
    E = ro.lengths.shape[0]
    mask = ro.active[..., None]
    n_steps = np.maximum(ro.lengths, 1)
    nan = np.full(E, math.nan)
    agents = slice(None) if return_agents is None else np.asarray(return_agents)
    abs_y = np.abs(ro.y_e)
    out = {
        "mean_return": (ro.rewards * mask).sum(axis=0)[:, agents].mean(axis=1),
        "mean_abs_y_e_m": (abs_y * mask).sum(axis=(0, 2)) / (n_steps * ro.y_e.shape[2]),
        "steady_abs_y_e_m": _steady_per_episode(abs_y, ro.lengths, ro.dt_s),
        "mean_abs_delta_s_m": nan.copy(),
        "steady_abs_delta_s_m": nan.copy(),
    }
    err = abs_y.max(axis=2)
    f = ro.followers
    if f.size:
        ds = np.abs(ro.delta_s[:, :, f])
        out["mean_abs_delta_s_m"] = (ds * mask).sum(axis=(0, 2)) / (n_steps * f.size)
        out["steady_abs_delta_s_m"] = _steady_per_episode(ds, ro.lengths, ro.dt_s)
        err = np.maximum(err, ds.max(axis=2))
    out["transient_time_s"] = _transient_per_episode(err, ro.lengths, ro.dt_s)
    for k in ("fleet_bits_per_s", "leader_bits_per_s", "follower_bits_per_s"):
        out[k] = nan.copy()
    if ro.has_channel and ro.bits_sent is not None:
        rate = lambda idx: fleet_bits_per_second(  # noqa: E731
            ro.bits_sent[:, :, idx], ro.active, ro.lengths, ro.dt_s
        )
        out["fleet_bits_per_s"] = rate(slice(None))
        lead = [] if ro.leader is None else [ro.leader]
        out["leader_bits_per_s"] = rate(np.asarray(lead, dtype=np.intp))
        out["follower_bits_per_s"] = rate(f)
    out["control_effort"] = nan.copy()
    if ro.action_sq is not None:
        out["control_effort"] = (ro.action_sq * mask).sum(axis=(0, 2)) / (
            n_steps * max(ro.action_sq.shape[2], 1)
        )
    out["energy_j"] = nan.copy()
    if ro.power_w is not None:
        out["energy_j"] = (ro.power_w * ro.active).sum(axis=0) * ro.dt_s
    return out


def ever_flagged(flag: np.ndarray | None, active: np.ndarray) -> np.ndarray | None:
    """Per episode ``(E,)``: ``flag (T, E, V)`` held for some vehicle at a recorded step."""
    if flag is None:
        return None
    return (flag & active[..., None]).any(axis=(0, 2))


def _safety(ro: Rollout) -> dict[str, float]:
    """``failed_frac``, ``lost_frac``, ``collision_frac``, ``grounded_frac`` and
    ``min_separation_m`` (module docstring)."""
    out = {"failed_frac": float(ro.lost.mean())}
    for key, flag in (("lost_frac", ro.lost_vehicle), ("collision_frac", ro.collision),
                      ("grounded_frac", ro.grounded)):  # fmt: skip
        ever = ever_flagged(flag, ro.active)
        if ever is None and key == "lost_frac":  # a rollout without per-step flags
            ever = ro.lost
        out[key] = float(ever.mean()) if ever is not None else math.nan
    out["min_separation_m"] = math.nan
    if ro.min_separation is not None and ro.active.any():
        sep = np.where(ro.active[..., None], ro.min_separation, np.inf)
        out["min_separation_m"] = float(sep.min())
    return out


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
        "steady_abs_y_e_m": math.nan,  # from episode_values
        "cross_track_rms_m": float(np.nanmean(_rms_per_episode(ro.y_e, ro.active))),
        "slot_distance_rms_m": math.nan,
        "bits_per_s": math.nan,
        "lost_frac": float(ro.lost.mean()),
        "mean_length_s": float(ro.lengths.mean() * ro.dt_s),
    }
    values = episode_values(ro, return_agents)
    for k in EPISODE_VALUES:
        if k not in out or k == "steady_abs_y_e_m":
            v = values[k]
            out[k] = float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
    out.update(_safety(ro))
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
