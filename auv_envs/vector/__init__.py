"""Layer 4: vector envs over the batched tasks, one task call per step (no loop over envs).

* :mod:`.gym_vector`: native ``gymnasium.vector.VectorEnv`` s, the ``vector_entry_point`` of
  ``auv_envs/PipelineFollowing-v0`` and ``auv_envs/FormationFollower-v0``
  (``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", ...)``);
* :mod:`.sb3_vec`: Stable-Baselines3 ``VecEnv`` s (``make_sb3_vec_env``), imported lazily here
  because it imports stable_baselines3 and torch;
* :mod:`.formation_vector`: ``FormationVectorEnv``, N formation scenarios x agents;
* :mod:`.sb3_formation`: ``FormationSB3VecEnv``, the SB3 view with one slot per learning agent of
  every scenario (parameter sharing), imported lazily.
"""

from __future__ import annotations

from typing import Any

from auv_envs.vector.formation_vector import FormationVectorEnv
from auv_envs.vector.gym_vector import (
    FormationFollowerVectorEnv,
    PipelineFollowingVectorEnv,
    TaskVectorEnv,
)

__all__ = [
    "FormationSB3VecEnv",
    "FormationVectorEnv",
    "FormationFollowerVecEnv",
    "FormationFollowerVectorEnv",
    "PipelineFollowingVecEnv",
    "PipelineFollowingVectorEnv",
    "TaskVecEnv",
    "TaskVectorEnv",
    "make_sb3_vec_env",
]

_SB3_NAMES = (
    "FormationFollowerVecEnv",
    "PipelineFollowingVecEnv",
    "TaskVecEnv",
    "make_sb3_vec_env",
)


def __getattr__(name: str) -> Any:
    from auv_envs.optional import require

    if name == "FormationSB3VecEnv":
        sb3_formation = require("auv_envs.vector.sb3_formation", f"auv_envs.vector.{name}")
        return sb3_formation.FormationSB3VecEnv
    if name in _SB3_NAMES:
        return getattr(require("auv_envs.vector.sb3_vec", f"auv_envs.vector.{name}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
