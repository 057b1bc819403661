"""Batched analytic control laws of the paper (functions of Frenet errors and path data).

The laws live in :mod:`auv_envs.control` (below the envs, which fly their reference vehicles
with them); this package re-exports their names, so ``from agents.controllers import ...``
keeps working."""

from auv_envs.control import (
    PATH_VARIANTS,
    VARIANTS,
    CoordinationGains,
    CurrentAwareGains,
    PathFollowingGains,
    approach_angle,
    coordination_error,
    current_aware_yaw_rate_command,
    follower_desired_speed,
    integrate_current_estimate,
    lyapunov_v1,
    predict_leader_arc_length,
    sin_difference_quotient,
    speed_command,
    yaw_rate_command,
)

__all__ = [
    "PATH_VARIANTS",
    "VARIANTS",
    "CoordinationGains",
    "CurrentAwareGains",
    "PathFollowingGains",
    "approach_angle",
    "current_aware_yaw_rate_command",
    "integrate_current_estimate",
    "coordination_error",
    "follower_desired_speed",
    "lyapunov_v1",
    "predict_leader_arc_length",
    "sin_difference_quotient",
    "speed_command",
    "yaw_rate_command",
]
