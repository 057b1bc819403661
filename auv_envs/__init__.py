"""auv_envs: batched multi-AUV simulator and RL environments for underwater pipeline inspection.

Importing the package registers (cheaply: entry points are strings, nothing heavy is imported)

* Gymnasium: ``auv_envs/PipelineFollowing-v0`` (one AUV) and ``auv_envs/FormationFollower-v0``
  (one learning follower in the formation);
* PettingZoo: ``auv_envs/Formation-v0`` in the ``"parallel"`` and ``"aec"`` registries.

``from auv_envs import formation_v0`` gives ``parallel_env``, ``env`` and ``raw_env``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register as _gym_register
from gymnasium.envs.registration import registry as _gym_registry

from auv_envs.package_check import require_imported_own as _require_imported_own

__version__ = "0.1.0"

# an imported agents / baselines / train that is another distribution's: a clear ImportError
_require_imported_own()

#: entry points: functions that check ``render_mode`` before the env is built (a class would
#: have ``gymnasium.make`` read it against its metadata first: ``make_task_env``)
_GYM_ENVS = {
    "auv_envs/PipelineFollowing-v0": "auv_envs.envs.pipeline_following:make_env",
    "auv_envs/FormationFollower-v0": "auv_envs.envs.formation_follower:make_env",
}
#: native vector envs (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``)
_GYM_VECTOR_ENVS = {
    "auv_envs/PipelineFollowing-v0": "auv_envs.vector.gym_vector:PipelineFollowingVectorEnv",
    "auv_envs/FormationFollower-v0": "auv_envs.vector.gym_vector:FormationFollowerVectorEnv",
}
for _id, _entry in _GYM_ENVS.items():
    if _id not in _gym_registry:
        _gym_register(
            id=_id,
            entry_point=_entry,
            vector_entry_point=_GYM_VECTOR_ENVS[_id],
            disable_env_checker=False,
        )


def _register_pettingzoo() -> None:
    try:
        import pettingzoo
        from pettingzoo.env_registry.registration import aec_registry, parallel_registry
    except ImportError:  # pragma: no cover - pettingzoo is a dependency
        return
    if "auv_envs/Formation-v0" not in parallel_registry:
        pettingzoo.register(
            "parallel", "auv_envs/Formation-v0", entry_point="auv_envs.formation_v0:parallel_env"
        )
    if "auv_envs/Formation-v0" not in aec_registry:
        pettingzoo.register("aec", "auv_envs/Formation-v0", entry_point="auv_envs.formation_v0:env")


_register_pettingzoo()
