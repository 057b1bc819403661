"""The single-vehicle pipeline-following task, batched (layer 3 of ``PipelineFollowing-v0``)."""

from __future__ import annotations

from auv_envs.tasks.base import BaseTask
from auv_envs.tasks.options import PipelineFollowingOptions

__all__ = ["PipelineFollowingTask"]


class PipelineFollowingTask(BaseTask):
    """One AUV follows the pipeline at the altitude and speed of the mission, ``num_envs`` copies.

    Observation: the own part of :mod:`auv_envs.tasks.observations`; action: the motion
    components of :mod:`auv_envs.tasks.actions`; reward: the single-vehicle terms of
    :mod:`auv_envs.tasks.rewards`; episode end: :mod:`auv_envs.tasks.base`.
    """

    def __init__(self, options: PipelineFollowingOptions | None = None, num_envs: int = 1):
        options = options if options is not None else PipelineFollowingOptions()
        if not isinstance(options, PipelineFollowingOptions):
            raise TypeError(f"options must be PipelineFollowingOptions, got {type(options)}")
        super().__init__(options, num_envs)
        self.agent_names = ("auv_0",)
