"""The interface every vehicle model implements, and the kinematics they share.

A model maps the batched state ``(..., STATE_DIM)`` (layout in :mod:`auv_envs.core.state`), a
command ``(..., command_dim)`` in physical units, the water velocity ``(num_envs, 2)`` and the depth
reference ``(...)`` to the state derivative. The virtual-target column ``S`` is left at zero: the
simulator owns that law. Horizontal velocities are relative to the water; the current is added in
the inertial frame.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from auv_envs.core import state as st
from auv_envs.core.vehicles.heave import heave_acceleration
from auv_envs.core.vehicles.params import HeaveParams


class VehicleModel(ABC):
    """Batched vehicle model: no Python loop over environments or vehicles."""

    #: short name used in configs ("kinematic", "dynamic")
    name: str = ""
    #: names and units of the command components
    command_names: tuple[str, ...] = ()

    def __init__(self, heave: HeaveParams | None = None):
        self.heave = heave if heave is not None else HeaveParams()

    @property
    def command_dim(self) -> int:
        return len(self.command_names)

    #: saturation bounds of each command component (physical units), set by each model
    _low: np.ndarray
    _high: np.ndarray

    @property
    def command_low(self) -> np.ndarray:
        """Lower saturation bound of each command component (physical units)."""
        return self._low

    @property
    def command_high(self) -> np.ndarray:
        """Upper saturation bound of each command component (physical units)."""
        return self._high

    def saturate(self, command: np.ndarray) -> np.ndarray:
        """Clip a finite command to the actuator limits (documented saturation, not an error)."""
        return np.clip(command, self.command_low, self.command_high)

    def prepare(self, state: np.ndarray, command: np.ndarray) -> None:
        """Apply algebraic effects of a (saturated) command to the state before integration."""
        return None

    @abstractmethod
    def body_derivatives(self, state: np.ndarray, command: np.ndarray) -> np.ndarray:
        """``(u', v', r')`` stacked on the last axis, shape ``(..., 3)``."""

    def derivatives(
        self, state: np.ndarray, command: np.ndarray, current: np.ndarray, z_ref: np.ndarray
    ) -> np.ndarray:
        """Full state derivative ``(..., STATE_DIM)``; ``current`` broadcasts as ``(E, 1, 2)``."""
        d = np.zeros_like(state)
        psi, u, v = state[..., st.PSI], state[..., st.U], state[..., st.V]
        c, s = np.cos(psi), np.sin(psi)
        d[..., st.X] = u * c - v * s + current[..., 0]
        d[..., st.Y] = u * s + v * c + current[..., 1]
        d[..., st.PSI] = state[..., st.R]
        d[..., st.U : st.R + 1] = self.body_derivatives(state, command)
        d[..., st.Z] = state[..., st.W]
        d[..., st.W] = heave_acceleration(self.heave, state[..., st.Z], state[..., st.W], z_ref)
        return d
