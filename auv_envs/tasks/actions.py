"""Normalised actions <-> physical commands, batched, one shared map for envs and policies.

Every agent's action is a vector in ``[-1, 1]^act_dim`` laid out as

=====  ==========================  ===========================================================
index  component                   physical meaning
=====  ==========================  ===========================================================
0..    motion (``command_dim``)    kinematic: ``[speed, yaw_rate]`` mapped affinely onto
                                   ``[0, max_speed_mps]`` and ``[-max_yaw_rate, +max_yaw_rate]``;
                                   dynamic: ``[tau_u, tau_v, tau_r]`` mapped onto
                                   ``[-max_tau, +max_tau]`` of each axis (``DynamicParams``);
                                   underactuated: ``[tau_u, delta_r]`` onto ``+-max_tau_u``
                                   and ``+-max_rudder_rad``.
next   transmit gate (optional)    broadcast this step when ``> 0`` (formation, ``transmit_gate``)
next   message (optional)          the broadcast values themselves, in ``[-1, 1]`` (``"learned"``
                                   mode: ``message_size`` components, ``message``,
                                   ``message_1``, ...)
=====  ==========================  ===========================================================

The map of a motion component is ``c = centre + a * half_range`` with ``centre = (low + high)/2``
and ``half_range = (high - low)/2`` of the model's actuator limits; :meth:`ActionMap.to_normalised`
is its exact inverse (used by :class:`agents.AnalyticPolicy`). Finite out-of-range actions are
clipped to ``[-1, 1]`` (documented saturation, not an error); a wrong shape or a non-finite entry
raises ``ValueError``, and so does anything that is not an array of real numbers (booleans,
integers and floats are; complex numbers, strings, bytes, dates, durations, ``None``, Python
integers beyond int64 and partly masked arrays are not: :func:`as_float_array`).
"""

from __future__ import annotations

import numpy as np

from auv_envs.core.vehicles import VehicleModel

__all__ = ["ActionMap", "as_float_array", "check_actions"]


def as_float_array(x, what: str = "actions") -> np.ndarray:
    """``x`` as a float64 array when it holds real numbers (bool, integer or float dtype, any
    nesting of sequences of them); ``ValueError`` naming ``what`` otherwise (complex, strings,
    bytes, datetimes, timedeltas, objects such as ``None`` or ``Decimal``, ragged nestings,
    partly masked arrays), instead of NumPy's silent casts (complex to real, ``"0.5"`` to
    0.5, a mask dropped)."""
    if type(x) is np.ndarray and x.dtype == np.float64:  # the common case
        return x
    if isinstance(x, np.ma.MaskedArray) and np.ma.is_masked(x):
        raise ValueError(f"{what} must not be a masked array with masked entries")
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError):  # ragged nestings
        arr = None
    if arr is None or arr.dtype.kind not in "biuf":
        kind = type(x).__name__ if arr is None else f"dtype {arr.dtype}"
        raise ValueError(f"{what} must be numeric (real numbers: bool, int or float), got {kind}")
    return arr.astype(np.float64, copy=False)


def check_actions(actions: np.ndarray, shape: tuple[int, ...], names=None) -> np.ndarray:
    """``actions`` as float64 of exactly ``shape``; ``ValueError`` on bad shape or non-finite.

    ``names`` (optional, one per agent on axis 1) makes the non-finite message name the agent.
    """
    a = as_float_array(actions)
    if a.shape != shape:
        raise ValueError(
            f"actions must have shape {shape} (num_envs, n_agents, act_dim), got {a.shape}"
        )
    finite = np.isfinite(a)
    if not finite.all():
        bad = np.argwhere(~finite)[0]
        who = f" (agent {names[bad[1]]!r})" if names is not None and len(bad) > 1 else ""
        raise ValueError(
            f"actions contain non-finite values (NaN or inf){who}: index "
            f"{tuple(int(i) for i in bad)}"
        )
    return a


class ActionMap:
    """The action layout of one task (see the module docstring).

    Args:
        model: the vehicle model (its ``command_low`` / ``command_high`` are the limits).
        transmit_gate: add a transmit-gate component.
        learned_message: add the message components.
        message_size: how many (``message_index`` is the first, ``message_size`` of them).
    """

    def __init__(
        self,
        model: VehicleModel,
        transmit_gate: bool = False,
        learned_message: bool = False,
        message_size: int = 1,
    ):
        self.command_dim = model.command_dim
        low = np.asarray(model.command_low, dtype=float)
        high = np.asarray(model.command_high, dtype=float)
        self.centre = 0.5 * (low + high)
        self.half_range = 0.5 * (high - low)
        self.names = list(model.command_names)
        self.gate_index = None
        self.message_index = None
        self.message_size = int(message_size) if learned_message else 0
        if transmit_gate:
            self.gate_index = len(self.names)
            self.names.append("transmit_gate")
        if learned_message:
            self.message_index = len(self.names)
            self.names.append("message")
            self.names += [f"message_{k}" for k in range(1, self.message_size)]
        self.names = tuple(self.names)
        self.dim = len(self.names)

    def to_command(self, normalised: np.ndarray) -> np.ndarray:
        """Physical commands ``(..., command_dim)`` of (already clipped) normalised actions."""
        return self.centre + normalised[..., : self.command_dim] * self.half_range

    def to_normalised(self, command: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_command`: normalised motion components ``(..., command_dim)``."""
        return (np.asarray(command, dtype=float) - self.centre) / self.half_range
