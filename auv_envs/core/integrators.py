"""Fixed-step explicit integrators for the batched state.

``rk4_step`` is the classical fourth-order Runge-Kutta method (global error O(dt^4)); it is the
simulator's default. ``euler_step`` (order 1) is kept as a cheap option and as the baseline of the
convergence-order test. Both take ``f(y) -> dy/dt`` over an array of any shape.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Rhs = Callable[[np.ndarray], np.ndarray]

ORDERS = {"euler": 1, "rk4": 4}


def euler_step(f: Rhs, y: np.ndarray, dt: float) -> np.ndarray:
    """One explicit Euler step (order 1)."""
    return y + dt * f(y)


def rk4_step(f: Rhs, y: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step (order 4)."""
    k1 = f(y)
    k2 = f(y + 0.5 * dt * k1)
    k3 = f(y + 0.5 * dt * k2)
    k4 = f(y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


INTEGRATORS: dict[str, Callable[[Rhs, np.ndarray, float], np.ndarray]] = {
    "euler": euler_step,
    "rk4": rk4_step,
}


def get_integrator(name: str) -> Callable[[Rhs, np.ndarray, float], np.ndarray]:
    if name not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {name!r}")
    return INTEGRATORS[name]
