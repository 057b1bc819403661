"""``auv_envs/PipelineFollowing-v0``: one AUV follows a pipeline at a given altitude and speed.

## Description

An autonomous underwater vehicle must fly along a pipeline lying on the seabed, ``altitude``
metres above it, at the mission speed ``v_1^d`` (1 m/s), as the leader of the paper's formation
does (Xiang et al., "Coordinated formation control of multiple AUVs for pipeline inspection").
A virtual target moves along the pipeline with ``s' = k1 s_e + v_t cos psi_e``; the errors are
measured in its Serret-Frenet frame. Depth is held by an altitude autopilot; the agent steers in
the horizontal plane. Physics: :class:`auv_envs.core.simulator.Simulator` (RK4, dt = 0.1 s).
Logic: :class:`auv_envs.tasks.PipelineFollowingTask` (this class is only the adapter).

## Action Space

``Box(-1, 1, (2,), float32)`` at the kinematic level: ``[speed, yaw_rate]`` mapped onto
``[0, 2.5] m/s`` and ``[-15, 15] deg/s``; ``Box(-1, 1, (3,), float32)`` at the dynamic level
(``vehicle_model="dynamic"``): ``[tau_u, tau_v, tau_r]`` mapped onto ``+-14 N, +-14 N, +-12 N m``;
``Box(-1, 1, (2,), float32)`` for the underactuated vehicle (``vehicle_model="dynamic",
actuation="underactuated"``, propeller and rudder): ``[tau_u, delta_r]`` mapped onto ``+-14 N``
and ``+-13.6 deg`` (:mod:`auv_envs.tasks.actions`). Finite actions outside [-1, 1] are
clipped; NaN/inf or a wrong shape raise ``ValueError``.

## Observation Space

``Box(low, high, (21,), float64)``, every component ``physical / scale`` clipped to its bound
(full table with the exact components: :mod:`auv_envs.tasks.observations`):

| idx | name | scale | | idx | name | scale |
|-----|------|-------|-|-----|------|-------|
| 0 | s_e (m) | 16 m | | 11-14 | curvature 5, 10, 20, 40 m ahead | 1/16 1/m |
| 1 | y_e (m) | 16 m | | 15 | target speed s' | 2 m/s |
| 2, 3 | sin, cos psi_e | 1 | | 16 | progress s / L | 1 |
| 4 | psi_e (rad) | 4 rad | | 17 | s (m) | arc_scale_m |
| 5 | depth error (m) | 4 m | | 18, 19 | sin, cos psi_B | 1 |
| 6, 7 | u, v (m/s) | 2 m/s | | 20 | depth z (m) | 16 m |
| 8 | r (rad/s) | 0.25 rad/s | | | | |
| 9 | v_t - v_1^d (m/s) | 2 m/s | | | | |
| 10 | curvature at the target (1/m) | 1/16 1/m | | | | |

## Rewards

``r = sum_k w_k term_k`` with the terms (``info["reward_term_<name>"]``) cross_track ``-|y_e|``,
along_track ``-|s_e|``, heading ``cos psi_e - 1``, depth ``-|z - z_ref|``, speed
``-|v_t - v_1^d|``, control_effort ``-mean(a^2)``, progress ``min(1, delta s / (v_1^d dt))``
(capped: flying faster than the mission earns nothing), failure ``-1`` on the step the vehicle
is lost or grounded (weight 100, so ending an episode early never pays); weights
:class:`auv_envs.tasks.PipelineRewardWeights` (``reward_weights={...}``).

## Starting State

Near the pipeline point at arc length 20 m: uniform noise +-5 m in x and y, heading along the
pipeline +-0.5 rad, speed 0.5 +- 0.3 m/s, at the depth of its path: 5 m above a pipeline
lying 10 m deep on a seabed that is flat across it.

## Episode End

Terminated when the vehicle is lost (``hypot(s_e, y_e) > lost_distance_m`` = 50 m), grounded
(its depth reaches the seabed under it at any time within the step;
``terminate_on_grounding=True`` by default) or its
virtual target reaches the end of the pipeline; truncated after ``episode_length_s`` (200 s) or
``max_cycles`` steps (exactly that many). The sea surface is a hard boundary (depth >= 0
always). A step after the one that ended the episode raises ``RuntimeError`` until ``reset()``
(as the PettingZoo env does; the vector envs auto-reset instead).

## Arguments

``gymnasium.make("auv_envs/PipelineFollowing-v0", pipeline="s_curve", vehicle_model=
"kinematic", dt_s=0.1, episode_length_s=200.0, current={...}, start={...} | position_noise_m=5,
heading_noise_rad=0.5, speed_noise_mps=0.3, randomize_start=True, reward_weights={...},
render_mode=None, ...)``: see :mod:`auv_envs.tasks.options`. ``render_mode``: None,
``"human"``, ``"rgb_array"`` or ``"rgb_array_list"``, checked before the env is built.
``pipeline`` is a built-in name, ``"random"`` (drawn per episode), or (N, 2) / (N, 3)
waypoints. ``obs_dtype``: ``"float64"`` (default) or ``"float32"`` (the observation space and
observations). Unknown keywords raise TypeError.

Every numeric option is type- and range-checked at construction: a string, a bool or a list
where a number is meant, an altitude that would put the vehicle above the surface or into the
seabed, waypoints above the surface, a start speed or mission speed beyond the vehicle's top
speed raise an error naming the option. ``reset(seed=...)`` takes any integer >= 0.

``info`` (SI units): cross_track_error, along_track_error, heading_error, depth_error, speed,
distance_to_target, bits_sent (0), altitude_m (the least height above the seabed during the
step, :mod:`auv_envs.tasks.swept`), lost, grounded (``altitude_m <= 0``),
collision (always False here), ``reward_term_<name>`` per term, ``coverage_at_least_1`` ...
``coverage_inspected_m`` (0 but on the episode's last step); flat NumPy scalars
(docs/torchrl.md).

## Version History

* v0: initial version.
"""

from __future__ import annotations

from auv_envs.envs._gym_base import TaskEnv, make_task_env
from auv_envs.tasks.options import PipelineFollowingOptions
from auv_envs.tasks.pipeline_following import PipelineFollowingTask

__all__ = ["PipelineFollowingEnv", "make_env"]


class PipelineFollowingEnv(TaskEnv):
    """Gymnasium env of :class:`~auv_envs.tasks.PipelineFollowingTask` (see module docstring)."""

    def __init__(self, render_mode: str | None = None, options=None, obs_dtype="float64", **kwargs):
        if options is None:
            options = PipelineFollowingOptions.from_kwargs(**kwargs)
        elif kwargs:
            raise TypeError(
                f"pass either options= or keyword arguments, not both: {sorted(kwargs)}"
            )
        super().__init__(PipelineFollowingTask(options, num_envs=1), render_mode, obs_dtype)


def make_env(**kwargs) -> TaskEnv:
    """``gymnasium.make``'s entry point: ``render_mode`` checked first (see
    :func:`~auv_envs.envs._gym_base.make_task_env`), then ``PipelineFollowingEnv(**kwargs)``."""
    return make_task_env(PipelineFollowingEnv, **kwargs)
