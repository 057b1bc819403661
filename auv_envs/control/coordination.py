"""Leader-follower coordination from the single broadcast scalar s_1 (paper eqs. 13-18).

Follower n flies the leader's path offset by ``d_n`` (m, signed, positive left) and ``l0_n`` (m)
behind it along the track. Its coordination error is

    Delta s_1n = g_n(s_1 - l0_n) - s_n,   g_n(sigma) = sigma - d_n (psi_F1(sigma) - psi_F1(0)),

the leader's arc length shifted back by l0 *on the leader's path* and mapped exactly onto the
follower's path (docs/method.md, section 5.3: exact on curves; the paper subtracts l0 after
mapping, which differs by d_n (psi_F1(s_1) - psi_F1(s_1 - l0)) on a bend). Speed laws (section
5.4):

* ``paper``:        v_n^d = v_1^d + (2/pi) k_v atan(Delta s)                 (eq. 16/18)
* ``feedforward``:  v_n^d = (1 - d_n c_c1) v_1^d + (2/pi) k_v atan(Delta s)

With the paper's law ``Delta s' = -(2/pi) k_v atan(Delta s) - d_n c_c1 v_1^d`` on a curve, which
leaves a residual ``Delta s ~ -pi d_n c_c1 v_1^d / (2 k_v)``; the feed-forward law removes it.
Between receptions a follower predicts ``s_1(t) = s_1(t_rx) + v_1^d (t - t_rx)``.
"""

from __future__ import annotations

import numpy as np

from auv_envs.control.gains import CoordinationGains, PathFollowingGains
from auv_envs.core.geometry import PathTable, along_path_map


def predict_leader_arc_length(
    s1_received: np.ndarray, age_s: np.ndarray, leader_speed_mps: float
) -> np.ndarray:
    """Dead-reckoned leader arc length ``s_1(t_rx) + v_1^d (t - t_rx)`` (m)."""
    return s1_received + leader_speed_mps * age_s


def coordination_error(
    leader_path: PathTable,
    s1: np.ndarray,
    s_n: np.ndarray,
    lateral_offset_m: np.ndarray,
    along_track_offset_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``(Delta s_1n, c_c1)``: coordination error (m) and leader curvature at ``s_1 - l0``."""
    sigma = np.asarray(s1 - along_track_offset_m, dtype=float)
    target, curvature = along_path_map(leader_path, sigma, lateral_offset_m, with_curvature=True)
    return target - s_n, curvature


def follower_desired_speed(
    delta_s: np.ndarray,
    leader_curvature: np.ndarray,
    lateral_offset_m: np.ndarray,
    leader_speed_mps: float,
    s_n_dot: np.ndarray,
    coord: CoordinationGains,
    g: PathFollowingGains,
    weight: np.ndarray | float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Desired follower speed ``v_n^d`` (m/s), saturated to [v_min, v_max], and its derivative.

    The derivative is analytic: ``Delta s' = (1 - d c_c1) v_1^d - s_n'`` (with the leader's
    target moving at ``v_1^d``), ``v_n^d' = (2/pi) k_v Delta s' / (1 + Delta s^2)`` (the curvature
    rate term of the feed-forward variant is neglected); zero where ``v_n^d`` is saturated.
    ``weight`` (in [0, 1], default 1) scales the adaptation term ``(2/pi) k_v atan(Delta s)``
    (and its rate; the weight's own rate is neglected): the ``current_aware`` law's lane-first
    rule (docs/method.md, section 8.5).
    """
    ratio = 1.0 - lateral_offset_m * leader_curvature
    base = ratio * leader_speed_mps if coord.variant == "feedforward" else leader_speed_mps
    gain = 2.0 / np.pi * coord.k_v * weight
    v_d = base + gain * np.arctan(delta_s)
    delta_s_dot = ratio * leader_speed_mps - s_n_dot
    v_d_dot = gain * delta_s_dot / (1.0 + delta_s**2)
    saturated = (v_d < g.v_min) | (v_d > g.v_max)
    return np.clip(v_d, g.v_min, g.v_max), np.where(saturated, 0.0, v_d_dot)
