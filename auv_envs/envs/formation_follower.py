"""``auv_envs/FormationFollower-v0``: one learning follower in the leader-follower formation.

## Description

The formation task of :mod:`auv_envs.envs.formation` as a single-agent problem: the agent is
follower ``learner`` (1 = ``follower_1``, d = -7 m to the right of the leader, l0 = 5 m behind
it at the defaults); the leader and the other followers are driven by the reference policy
(:class:`agents.AnalyticPolicy`'s core, ``reference_variant="feedforward"``) from their own
observations. The agent hears the leader over the same acoustic channel, with the same budget.
Logic: :class:`auv_envs.tasks.FormationFollowerTask`.

## Action Space

The follower's action of ``formation_v0``: ``Box(-1, 1, (2 or 3,) + gate + message, float32)``:
motion components (kinematic ``[speed, yaw_rate]`` or dynamic ``[tau_u, tau_v, tau_r]``), then the
transmit gate (``transmit_gate=True``, transmit when > 0; ignored with
``follower_transmit=False``), then the message (``"learned"``).

## Observation Space

``Box(low, high, (29,), float64)`` at the defaults: the own part (21 components, see
:mod:`auv_envs.envs.pipeline_following`) and the shared part: for the leader and the other
follower, the latest received value / arc_scale_m, its age / 4 s and a never-received flag, then
the agent's lane (d, l0) / lane_scale_m (:mod:`auv_envs.tasks.observations`). The shared part
grows by three components per follower; with ``observed_senders="leader"`` it holds the
leader's block and the lane only (``(26,)`` for any fleet size), so that one follower policy
flies fleets of any size; with ``observed_senders="lead"`` the block of the vehicle the follower
coordinates with by the takeover rule (after a leader failure, the follower that took the
lead), its index, the lane relative to it and a flag for leading itself (``(30,)``).

## Rewards

The follower's reward of ``formation_v0`` (path, heading, depth, speed, control effort, progress,
formation ``-|Delta s|``, slot ``-distance to the slot``, bits ``-bits / budget``).

## Starting State

The paper's initial positions (default) or the formation slots with ``start`` noise.

## Episode End

As ``formation_v0``: terminated when any vehicle is lost (50 m from its target) or the leader's
target reaches the end of the pipeline; truncated after ``episode_length_s`` (300 s) or
``max_cycles`` steps. A step after the one that ended the episode raises ``RuntimeError`` until
``reset()``.

## Arguments

Those of ``formation_v0`` (:mod:`auv_envs.tasks.options`) plus ``learner=1`` and
``reference_variant="feedforward"``.

## Version History

* v0: initial version.
"""

from __future__ import annotations

from auv_envs.envs._gym_base import TaskEnv, make_task_env
from auv_envs.tasks.formation_follower import FormationFollowerTask
from auv_envs.tasks.options import FormationFollowerOptions

__all__ = ["FormationFollowerEnv", "make_env"]


class FormationFollowerEnv(TaskEnv):
    """Gymnasium env of :class:`~auv_envs.tasks.FormationFollowerTask` (see module docstring)."""

    def __init__(self, render_mode: str | None = None, options=None, obs_dtype="float64", **kwargs):
        if options is None:
            options = FormationFollowerOptions.from_kwargs(**kwargs)
        elif kwargs:
            raise TypeError(
                f"pass either options= or keyword arguments, not both: {sorted(kwargs)}"
            )
        task = FormationFollowerTask(options, num_envs=1)
        super().__init__(task, render_mode, obs_dtype)
        self._indices = (0,)


def make_env(**kwargs) -> TaskEnv:
    """``gymnasium.make``'s entry point: ``render_mode`` checked first (see
    :func:`~auv_envs.envs._gym_base.make_task_env`), then ``FormationFollowerEnv(**kwargs)``."""
    return make_task_env(FormationFollowerEnv, **kwargs)
