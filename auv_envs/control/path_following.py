"""The individual path-following law with a virtual target (paper eqs. 6-9, corrected).

All functions are batched: arguments broadcast, no Python loops. Corrections to the printed
equations (see docs/method.md, sections 4 and 6): the sin-difference quotient is evaluated in its
sinc form, so psi_e = delta is regular; delta' is analytic (from the error kinematics, not a
finite difference); angles are wrapped; the speed command is saturated to [v_min, v_max].
:func:`current_aware_yaw_rate_command` adds an integral current estimate and crab-angle
compensation (docs/method.md, section 8).
"""

from __future__ import annotations

import numpy as np

from auv_envs.control.gains import CurrentAwareGains, PathFollowingGains


def approach_angle(
    y_e: np.ndarray, v_t: np.ndarray, g: PathFollowingGains
) -> tuple[np.ndarray, np.ndarray]:
    """``delta = -sign(v_t) theta_a tanh(k_delta y_e)`` (eq. 6) and ``d delta / d y_e``."""
    sgn = np.where(v_t < 0.0, -1.0, 1.0)
    th = np.tanh(g.k_delta * y_e)
    return -sgn * g.theta_a * th, -sgn * g.theta_a * g.k_delta * (1.0 - th * th)


def sin_difference_quotient(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(sin a - sin b) / (a - b) = cos((a + b)/2) sinc((a - b)/2)``, finite at a = b."""
    return np.cos(0.5 * (a + b)) * np.sinc(0.5 * (a - b) / np.pi)


def lyapunov_v1(s_e: np.ndarray, y_e: np.ndarray, psi_e: np.ndarray, delta: np.ndarray):
    """``V1 = (s_e^2 + y_e^2 + (psi_e - delta)^2) / 2``."""
    return 0.5 * (s_e**2 + y_e**2 + (psi_e - delta) ** 2)


def yaw_rate_command(
    s_e: np.ndarray,
    y_e: np.ndarray,
    psi_e: np.ndarray,
    v_t: np.ndarray,
    curvature: np.ndarray,
    s_dot: np.ndarray,
    g: PathFollowingGains,
    beta_dot: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Yaw-rate command (rad/s), eq. 8 corrected.

    ``psi_e'* = delta' - y_e v_t sigma - k2 (psi_e - delta)`` with ``sigma`` the sinc form of the
    sin-difference quotient, ``delta' = (d delta/d y_e) y_e'``, ``y_e' = -c_c s' s_e + v_t sin
    psi_e``, and ``r = psi_e'* - beta' + c_c s'``. It makes ``V1' = -k1 s_e^2 + y_e v_t sin delta
    - k2 (psi_e - delta)^2 <= 0`` when the virtual target moves with ``s' = k1 s_e + v_t cos
    psi_e``. The command is saturated to ``[-r_max, r_max]`` (the Lyapunov argument holds where
    it is not saturated).
    """
    delta, ddelta_dy = approach_angle(y_e, v_t, g)
    y_e_dot = -curvature * s_dot * s_e + v_t * np.sin(psi_e)
    delta_dot = ddelta_dy * y_e_dot
    sigma = sin_difference_quotient(psi_e, delta)
    psi_e_dot = delta_dot - y_e * v_t * sigma - g.k2 * (psi_e - delta)
    return np.clip(psi_e_dot - beta_dot + curvature * s_dot, -g.r_max, g.r_max)


def speed_command(
    v_desired: np.ndarray, v_desired_dot: np.ndarray | float, g: PathFollowingGains
) -> np.ndarray:
    """Speed command (m/s) realising ``v_t' = v_d' - k3 (v_t - v_d)`` (eq. 9) on a vehicle whose
    speed loop is ``v_t' = k3 (v_cmd - v_t)``: ``v_cmd = v_d + v_d'/k3``, saturated to
    ``[v_min, v_max]``."""
    return np.clip(v_desired + np.asarray(v_desired_dot) / g.k3, g.v_min, g.v_max)


def current_aware_yaw_rate_command(
    s_e: np.ndarray,
    y_e: np.ndarray,
    psi_e: np.ndarray,
    v_t: np.ndarray,
    curvature: np.ndarray,
    s_dot: np.ndarray,
    path_angle: np.ndarray,
    current_estimate: np.ndarray,
    g: PathFollowingGains,
    ca: CurrentAwareGains,
    beta_dot: np.ndarray | float = 0.0,
    v_t_dot: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Yaw-rate command (rad/s) of the ``current_aware`` law and the estimate's rate (m/s^2).

    docs/method.md, section 8. With ``C_hat = current_estimate (..., 2)`` (east, north, m/s),
    ``T = (cos psi_F, sin psi_F)``, ``N = (-sin psi_F, cos psi_F)`` (``psi_F = path_angle``, rad),
    ``V_hat = N.C_hat`` (estimated cross-track drift, + left), ``U_hat = T.C_hat`` and
    ``w = c_c s' s_e`` (the drift of y_e due to a virtual target off abeam on a curve):

    * crab-compensated course ``delta_c = asin(sin delta + (w - V_hat) / v)``, ``v = sign(v_t)
      max(|v_t|, v_min)``, the arcsine argument clipped to ``+-sin(max_course_rad)``; then
      ``y_e' = v sin delta + N.(C - C_hat) + v (sin psi_e - sin delta_c)``;
    * ``psi_e'* = delta_c' - y_e v_t sigma(psi_e, delta_c) - k2 (psi_e - delta_c)``, with
      ``delta_c'`` analytic from ``y_e' = -w + v_t sin psi_e + V_hat``,
      ``V_hat' = -c_c s' U_hat + N.C_hat'`` and ``w' = c_c s' s_e'``, ``s_e' = -k1 s_e +
      c_c s' y_e + U_hat`` (``c_c'`` and ``s''`` neglected) and the speed's rate ``v_t_dot``
      (m/s^2; the caller's speed-loop model); ``r = clip(psi_e'* - beta' + c_c s')``;
    * ``C_hat' = gamma (N (y_e - A e) - T B e)``, ``e = psi_e - delta_c``, ``A = d delta_c / d
      y_e``, ``B = c_c s' / (v cos delta_c)``: then ``V2 = (y_e^2 + e^2 + |C - C_hat|^2 /
      gamma) / 2`` has ``V2' = y_e v sin delta - k2 e^2 <= 0`` for a constant current ``C``.
      Zero (the estimate frozen) where ``r`` or the arcsine saturates, ``|y_e| >
      integration_zone_m`` or ``|e| > integration_heading_rad``.

    With ``C_hat = 0``, ``C_hat' = 0`` (``gamma -> 0`` or frozen) and the target abeam and
    staying abeam (``s_e = 0``, ``s_e' = 0``) the command equals :func:`yaw_rate_command`'s to
    round-off.
    """
    delta, ddelta_dy = approach_angle(y_e, v_t, g)
    cos_f, sin_f = np.cos(path_angle), np.sin(path_angle)
    cx, cy = current_estimate[..., 0], current_estimate[..., 1]
    v_perp = cy * cos_f - cx * sin_f  # N . C_hat
    v_par = cx * cos_f + cy * sin_f  # T . C_hat
    v_eff = np.where(v_t < 0.0, -1.0, 1.0) * np.maximum(np.abs(v_t), g.v_min)
    turn = curvature * s_dot  # psi_F' (rad/s)
    w = turn * s_e
    q_max = np.sin(ca.max_course_rad)
    q_raw = np.sin(delta) + (w - v_perp) / v_eff
    free = np.abs(q_raw) <= q_max
    q = np.clip(q_raw, -q_max, q_max)
    delta_c = np.arcsin(q)
    cos_c = np.sqrt(1.0 - q * q)  # cos delta_c > 0
    cos_d = np.cos(delta)
    slope_y = np.where(free, cos_d * ddelta_dy / cos_c, 0.0)  # A = d delta_c / d y_e
    slope_s = np.where(free, turn / (v_eff * cos_c), 0.0)  # B
    e = psi_e - delta_c
    integrate = (
        free & (np.abs(y_e) <= ca.integration_zone_m) & (np.abs(e) <= ca.integration_heading_rad)
    )
    rate_n = np.where(integrate, ca.gamma * (y_e - slope_y * e), 0.0)  # N . C_hat'
    rate_t = np.where(integrate, -ca.gamma * slope_s * e, 0.0)  # T . C_hat'
    y_e_dot = -w + v_t * np.sin(psi_e) + v_perp
    s_e_dot = -g.k1 * s_e + turn * y_e + v_par
    v_perp_dot = -turn * v_par + rate_n
    v_eff_dot = np.where(np.abs(v_t) >= g.v_min, v_t_dot, 0.0)
    q_dot = (
        cos_d * ddelta_dy * y_e_dot
        + (turn * s_e_dot - v_perp_dot) / v_eff
        - (w - v_perp) * v_eff_dot / (v_eff * v_eff)
    )
    delta_c_dot = np.where(free, q_dot / cos_c, 0.0)
    sigma = sin_difference_quotient(psi_e, delta_c)
    psi_e_dot = delta_c_dot - y_e * v_t * sigma - g.k2 * e
    r_raw = psi_e_dot - beta_dot + turn
    frozen = np.abs(r_raw) > g.r_max  # anti-windup: no integration while r saturates
    rate_n, rate_t = np.where(frozen, 0.0, rate_n), np.where(frozen, 0.0, rate_t)
    rate = np.stack([cos_f * rate_t - sin_f * rate_n, sin_f * rate_t + cos_f * rate_n], -1)
    return np.clip(r_raw, -g.r_max, g.r_max), rate


def integrate_current_estimate(
    current_estimate: np.ndarray, rate: np.ndarray, dt_s: float, ca: CurrentAwareGains
) -> np.ndarray:
    """One explicit Euler step ``C_hat + dt C_hat'`` (m/s), its norm clamped to
    ``max_current_mps`` (projection: the estimate never winds up beyond a plausible current)."""
    c = current_estimate + dt_s * rate
    norm = np.hypot(c[..., 0], c[..., 1])
    scale = np.where(norm > ca.max_current_mps, ca.max_current_mps / np.maximum(norm, 1e-300), 1.0)
    return c * scale[..., None]
