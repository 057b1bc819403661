"""Batched analytic control laws of the paper (functions of Frenet errors and path data)."""

from agents.controllers.coordination import (
    coordination_error,
    follower_desired_speed,
    predict_leader_arc_length,
)
from agents.controllers.gains import VARIANTS, CoordinationGains, PathFollowingGains
from agents.controllers.path_following import (
    approach_angle,
    lyapunov_v1,
    sin_difference_quotient,
    speed_command,
    yaw_rate_command,
)

__all__ = [
    "VARIANTS",
    "CoordinationGains",
    "PathFollowingGains",
    "approach_angle",
    "coordination_error",
    "follower_desired_speed",
    "lyapunov_v1",
    "predict_leader_arc_length",
    "sin_difference_quotient",
    "speed_command",
    "yaw_rate_command",
]
