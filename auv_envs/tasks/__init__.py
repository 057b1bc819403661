"""Layer 3: batched, RL-library-free tasks over :class:`auv_envs.core.simulator.Simulator`.

* :class:`PipelineFollowingTask` (one vehicle), :class:`FormationTask` (leader + followers over
  the acoustic channel), :class:`FormationFollowerTask` (one learning follower);
* options (:mod:`.options`), observations (:mod:`.observations`), actions (:mod:`.actions`),
  rewards (:mod:`.rewards`).
"""

from auv_envs.tasks.actions import ActionMap, check_actions
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.formation_follower import FormationFollowerTask
from auv_envs.tasks.observations import ObservationLayout
from auv_envs.tasks.options import (
    FormationFollowerOptions,
    FormationOptions,
    PipelineFollowingOptions,
    default_channel,
)
from auv_envs.tasks.pipeline_following import PipelineFollowingTask
from auv_envs.tasks.rewards import FormationRewardWeights, PipelineRewardWeights

__all__ = [
    "ActionMap",
    "FormationFollowerOptions",
    "FormationFollowerTask",
    "FormationOptions",
    "FormationRewardWeights",
    "FormationTask",
    "ObservationLayout",
    "PipelineFollowingOptions",
    "PipelineFollowingTask",
    "PipelineRewardWeights",
    "check_actions",
    "default_channel",
]
