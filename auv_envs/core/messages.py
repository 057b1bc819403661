"""What a formation message carries: the message modes, their fields and how a receiver uses them.

A message is one packet of ``M`` values (``ChannelConfig.message_fields``), each encoded with the
channel's ``message_bits`` by its ``quantization``; the packet holds ``header_bits + M x
message_bits`` (``+ timestamp_bits`` when timestamped), padded to whole frames, which is what
the budget charges and ``bits_sent`` counts (:mod:`auv_envs.core.channel`).

=========================  ======================================  ==============================
``message_mode``           fields (SI)                             what a follower predicts
=========================  ======================================  ==============================
``"arc_length"``           ``s_1`` (m): the sender's generalised   ``s_1 + v_1^d age``
                           along-path length (the paper's)
``"arc_length_rate"``      ``s_1`` (m), ``s_1_rate`` = ds_1/dt     ``s_1 + rate age``
                           (m/s) at the sending time
``"arc_length_timestamp"`` ``s_1`` (m), plus the channel's send    ``s_1 + v_1^d age`` with the
                           time (``timestamped=True``: the         true age since sending (the
                           channel's own ``timestamp_bits``)       airtime and the range delay)
``"next_stop"``            ``s_1`` (m), ``next_stop`` (m): the     ``s_1 + min(v_1^d age,
                           leader's planned arc length of its      max(next_stop - s_1, 0))``
                           next slow-down (below)
``"learned"``              ``message_size`` values in [-1, 1]      (the policy's own decoding)
=========================  ======================================  ==============================

``s_1_rate`` of vehicle n is ``s' (1 + d_n c_n)`` (its virtual target's speed ``s'`` and its
lane's curvature ``c_n`` there: the rate of ``sigma`` along its lane of offset ``d_n``; ``s'``
for the leader). ``next_stop`` is the leader's mission plan (``inspection_stops`` /
``speed_schedule``, :mod:`auv_envs.core.mission`): ``s_1`` plus the distance its plan flies
until it next flies slower than the nominal ``v_1^d`` (a stop, or a slow segment of a
schedule); while it flies slower, ``s_1`` itself; with no slow-down left in the plan, the end
of its pipeline. A vehicle other than the leader sends the end of the pipeline (it flies no
plan). The mode needs a speed profile.

With the ``"uniform"`` quantiser ``s_1`` and ``next_stop`` use the channel's ``[value_min,
value_max]``, ``s_1_rate`` ``[-RATE_BOUND_MPS, RATE_BOUND_MPS]`` and learned values [-1, 1].
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MESSAGE_MODES",
    "RATE_BOUND_MPS",
    "field_names",
    "field_ranges",
    "predicted_s1",
]

MESSAGE_MODES = ("arc_length", "arc_length_rate", "arc_length_timestamp", "next_stop", "learned")
#: the modes whose fields the task computes from the state (all but ``"learned"``)
HAND_MADE = MESSAGE_MODES[:4]
#: range of ``s_1_rate`` under the uniform quantiser (m/s)
RATE_BOUND_MPS = 4.0
#: observation scale and bound of each extra field kind (``(scale, bound)``); ``None``: arc
_OBS = {"s_1_rate": (2.0, 2.0), "next_stop": (None, 1.0)}


def field_names(mode: str, message_size: int = 1) -> tuple[str, ...]:
    """The fields of one message of ``mode``, in packet order."""
    if mode == "learned":
        return tuple(f"m{k}" for k in range(message_size))
    if mode == "arc_length_rate":
        return ("s_1", "s_1_rate")
    if mode == "next_stop":
        return ("s_1", "next_stop")
    return ("s_1",)


def field_ranges(names: tuple[str, ...], value_min: float, value_max: float):
    """``(lo, hi)`` arrays ``(M,)``: each field's uniform-quantiser range (module docstring)."""
    lo, hi = np.empty(len(names)), np.empty(len(names))
    for i, n in enumerate(names):
        if n.startswith("m") and n[1:].isdigit():
            lo[i], hi[i] = -1.0, 1.0
        elif n == "s_1_rate":
            lo[i], hi[i] = -RATE_BOUND_MPS, RATE_BOUND_MPS
        else:
            lo[i], hi[i] = value_min, value_max
    if names and names[0] != "s_1" and not names[0].startswith("m"):
        raise ValueError(f"unknown first field {names[0]!r}")
    lo[0], hi[0] = value_min, value_max  # the channel's own range (its compiled step's)
    return lo, hi


def obs_scale(name: str, arc_scale_m: float) -> tuple[float, float]:
    """``(scale, bound)`` of an extra field in the observation (the learned values: 1, 1)."""
    scale, bound = _OBS.get(name, (1.0, 1.0))
    return (arc_scale_m if scale is None else scale), bound


def predicted_s1(fields: tuple[str, ...], s1: np.ndarray, extra: np.ndarray | None,
                 age_s: np.ndarray, nominal_mps: float) -> np.ndarray:  # fmt: skip
    """A follower's prediction of ``s_1`` now from the last message (module docstring's
    table): a message of ``fields`` (:func:`field_names`) whose ``s_1`` is ``s1`` (m) and
    second field ``extra`` (or None), received ``age_s`` (s) ago; ``nominal_mps`` is v_1^d.
    ``"arc_length"``, ``"arc_length_timestamp"`` and learned messages: ``s1 + v_1^d age`` (the
    paper's dead reckoning, bit for bit)."""
    second = fields[1] if len(fields) > 1 else None
    if second == "s_1_rate" and extra is not None:
        return s1 + extra * age_s
    if second == "next_stop" and extra is not None:
        return s1 + np.minimum(nominal_mps * age_s, np.maximum(extra - s1, 0.0))
    return s1 + nominal_mps * age_s


def next_stop_m(sigma: np.ndarray, time_s: np.ndarray, mission, nominal_mps: float,
                end_m: np.ndarray) -> np.ndarray:  # fmt: skip
    """``(E,)`` the leader's planned arc length of its next slow-down (module docstring) from
    its ``sigma (E,)`` (m) at ``time_s (E,)`` (s), the ``MissionProfile`` ``mission`` and the
    pipeline ends ``end_m (E,)`` (m)."""
    times, speeds = mission.times, mission.speeds
    t = np.asarray(time_s, dtype=float)[:, None]
    slow = speeds < nominal_mps - 1e-9
    # planned distance flown from t to each breakpoint (m), 0 for those already passed
    seg_end = np.concatenate([times[:, 1:], np.full((times.shape[0], 1), np.inf)], axis=1)
    overlap = np.clip(seg_end - np.maximum(times, t), 0.0, None)
    flown = np.where(np.isfinite(overlap), overlap * speeds, 0.0)
    before = np.cumsum(flown, axis=1) - flown  # distance from t to the start of segment k
    ends = seg_end > t + 1e-9
    ahead = slow & ends  # slow segments not yet over (the current one: distance 0)
    dist = np.where(ahead, before, np.inf).min(axis=1)
    return np.minimum(sigma + dist, end_m)
