"""Serret-Frenet errors of vehicles with respect to their virtual targets, and the target's law.

Conventions: ``s_e = T.(q - P)``, ``y_e = N.(q - P)`` (positive: vehicle left of its path),
``psi_e = wrap(psi_W - psi_F)`` with the course ``psi_W = psi_B + beta``. The errors are computed
geometrically from positions every time; only the arc length ``s`` is integrated.
"""

from __future__ import annotations

import numpy as np

from auv_envs.core.geometry import PathPoint


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def speed_and_sideslip(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed total speed ``v_t`` (m/s) and sideslip ``beta`` (rad) from body velocities.

    ``v_t = sign(u) hypot(u, v)`` and ``beta = atan(v / u)`` (continuous through u < 0), so that
    the ground velocity through the water is ``v_t (cos psi_W, sin psi_W)`` for any sign of u;
    ``sign(0)`` is taken as +1.
    """
    sgn = np.where(u < 0.0, -1.0, 1.0)
    return sgn * np.hypot(u, v), sgn * np.arctan2(v, np.abs(u))


def frenet_errors(
    x: np.ndarray, y: np.ndarray, course: np.ndarray, target: PathPoint
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s_e, y_e, psi_e)`` of positions (m) and courses (rad) w.r.t. path points ``target``."""
    dx, dy = x - target.x, y - target.y
    c, s = np.cos(target.psi), np.sin(target.psi)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(course - target.psi)


def virtual_target_rate(
    s_e: np.ndarray, psi_e: np.ndarray, v_t: np.ndarray, k1: float
) -> np.ndarray:
    """The virtual target's speed along its path, ``s' = k1 s_e + v_t cos psi_e`` (m/s, eq. 7).

    It makes ``V1``'s ``s_e`` part decay as ``-k1 s_e^2`` and has no singularity at
    ``y_e = 1/c_c``, unlike the closest-point projection.
    """
    return k1 * s_e + v_t * np.cos(psi_e)
