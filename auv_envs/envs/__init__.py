"""Layer 4: Gymnasium and PettingZoo adapters over the batched tasks (no physics, no rewards).

Imported lazily by the registry entry points; importing this package imports gymnasium and
pettingzoo but not matplotlib.
"""

from auv_envs.envs.formation import FormationParallelEnv
from auv_envs.envs.formation_follower import FormationFollowerEnv
from auv_envs.envs.pipeline_following import PipelineFollowingEnv

__all__ = ["FormationFollowerEnv", "FormationParallelEnv", "PipelineFollowingEnv"]
