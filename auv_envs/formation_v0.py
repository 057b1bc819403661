"""``from auv_envs import formation_v0``: the formation env in the PettingZoo/MPE pattern.

* ``formation_v0.parallel_env(**options)``: the ParallelEnv
  (:class:`auv_envs.envs.formation.FormationParallelEnv`);
* ``formation_v0.env(**options)``: the AEC env (``parallel_to_aec``, with PettingZoo's
  order-enforcing wrapper);
* ``formation_v0.raw_env(**options)``: the AEC env without the order-enforcing wrapper.

Also registered as ``pettingzoo.make("parallel" | "aec", "auv_envs/Formation-v0")``. Options and
documentation: :mod:`auv_envs.envs.formation`.
"""

from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from auv_envs.envs.formation import FormationParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]


def parallel_env(**kwargs) -> FormationParallelEnv:
    """The formation ParallelEnv (keyword options: :mod:`auv_envs.tasks.options`)."""
    return FormationParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC form without the order-enforcing wrapper."""
    return parallel_to_aec_wrapper(FormationParallelEnv(**kwargs))


def env(**kwargs):
    """The AEC form, wrapped as usual (``pettingzoo.utils.conversions.parallel_to_aec``)."""
    return parallel_to_aec(FormationParallelEnv(**kwargs))
