"""The analytic leader-follower control laws of the paper, batched, below the envs that use them.

Functions of Frenet errors and path data (:mod:`~auv_envs.control.path_following`,
:mod:`~auv_envs.control.coordination`, their gains :mod:`~auv_envs.control.gains` and their
sampled-data form :mod:`~auv_envs.control.sampled`), the fleet's controller that combines them
(:class:`~auv_envs.control.fleet_controller.FleetController`) and the batched observation ->
action core of the analytic policy (:class:`~auv_envs.control.analytic.AnalyticCore`). The
policies over the env interfaces (:class:`agents.AnalyticPolicy` and the other baselines) live
in :mod:`agents`; :mod:`agents.controllers` re-exports the laws' names.
"""

from auv_envs.control.analytic import AnalyticCore, mission_speed_limit, mission_speed_source
from auv_envs.control.coordination import (
    coordination_error,
    follower_desired_speed,
    predict_leader_arc_length,
)
from auv_envs.control.fleet_controller import FleetController, FleetInputs
from auv_envs.control.gains import (
    PATH_VARIANTS,
    VARIANTS,
    CoordinationGains,
    CurrentAwareGains,
    PathFollowingGains,
)
from auv_envs.control.path_following import (
    approach_angle,
    current_aware_yaw_rate_command,
    integrate_current_estimate,
    lyapunov_v1,
    sin_difference_quotient,
    speed_command,
    yaw_rate_command,
)

__all__ = [
    "PATH_VARIANTS",
    "VARIANTS",
    "AnalyticCore",
    "CoordinationGains",
    "CurrentAwareGains",
    "FleetController",
    "FleetInputs",
    "PathFollowingGains",
    "approach_angle",
    "current_aware_yaw_rate_command",
    "integrate_current_estimate",
    "coordination_error",
    "follower_desired_speed",
    "lyapunov_v1",
    "mission_speed_limit",
    "mission_speed_source",
    "predict_leader_arc_length",
    "sin_difference_quotient",
    "speed_command",
    "yaw_rate_command",
]
