"""``from auv_envs import formation_v0``: the formation env in the PettingZoo/MPE pattern.

* ``formation_v0.parallel_env(**options)``: the ParallelEnv
  (:class:`auv_envs.envs.formation.FormationParallelEnv`);
* ``formation_v0.env(**options)``: the AEC env (``parallel_to_aec``, with PettingZoo's
  order-enforcing wrapper);
* ``formation_v0.raw_env(**options)``: the AEC env without the order-enforcing wrapper;
* ``formation_v0.vector_env(num_envs, **options)``: ``num_envs`` scenarios batched in one task,
  arrays ``(num_envs, n_agents, ...)``, same-step auto-reset
  (:class:`auv_envs.vector.formation_vector.FormationVectorEnv`);
* ``formation_v0.sb3_vec_env(num_envs, **options)``: a Stable-Baselines3 ``VecEnv`` with one
  slot per learned agent of each of the ``num_envs`` scenarios (parameter sharing;
  :class:`auv_envs.vector.sb3_formation.FormationSB3VecEnv`, needs stable-baselines3).

Also registered as ``pettingzoo.make("parallel" | "aec", "auv_envs/Formation-v0")``. Options and
documentation: :mod:`auv_envs.envs.formation`.
"""

from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from auv_envs.envs.formation import FormationParallelEnv

__all__ = ["env", "parallel_env", "raw_env", "sb3_vec_env", "vector_env"]


def parallel_env(**kwargs) -> FormationParallelEnv:
    """The formation ParallelEnv (keyword options: :mod:`auv_envs.tasks.options`)."""
    return FormationParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC form without the order-enforcing wrapper."""
    return parallel_to_aec_wrapper(FormationParallelEnv(**kwargs))


def env(**kwargs):
    """The AEC form, wrapped as usual (``pettingzoo.utils.conversions.parallel_to_aec``)."""
    return parallel_to_aec(FormationParallelEnv(**kwargs))


def vector_env(num_envs: int, **kwargs):
    """``num_envs`` formation scenarios in one batched multi-agent vector env (keyword options:
    :mod:`auv_envs.tasks.options`); see :mod:`auv_envs.vector.formation_vector`."""
    from auv_envs.vector.formation_vector import FormationVectorEnv

    return FormationVectorEnv(num_envs, **kwargs)


def sb3_vec_env(num_envs: int, **kwargs):
    """SB3 ``VecEnv`` over ``num_envs`` scenarios, one slot per learned agent (``learn_leader``,
    ``leader_variant``, ``info_keys`` and the formation's keyword options); its ``num_envs`` is
    ``num_envs * n_followers`` (``num_envs * n_agents`` with ``learn_leader=True``). See
    :mod:`auv_envs.vector.sb3_formation`."""
    from auv_envs.vector.sb3_formation import FormationSB3VecEnv

    return FormationSB3VecEnv(num_envs, **kwargs)
