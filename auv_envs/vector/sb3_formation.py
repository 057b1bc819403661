"""Stable-Baselines3 ``VecEnv`` view of the formation with parameter sharing: one slot per agent.

:class:`FormationSB3VecEnv` wraps one :class:`~auv_envs.vector.formation_vector.FormationVectorEnv`
of ``N`` scenarios. Every learned agent of every scenario is one SB3 env slot, so a single SB3
policy is shared by all of them:

* ``learn_leader=False`` (default): the learned agents are the followers; ``num_envs =
  N * n_followers``. The leader of every scenario is driven by the reference policy
  (:class:`agents.AnalyticCore`, the batched core of :class:`agents.AnalyticPolicy`, variant
  ``leader_variant``) on the same batched task: **one** batched call per step for all scenarios;
* ``learn_leader=True``: every agent is learned; ``num_envs = N * n_agents``.

**Slot order: scenario-major, then agent** in ``agent_names`` order (leader first): slot
``k`` is scenario ``k // n_learned`` and agent ``learned_agents[k % n_learned]``
(:attr:`FormationSB3VecEnv.slot_scenario`, :attr:`~FormationSB3VecEnv.slot_agent`,
:attr:`~FormationSB3VecEnv.slot_names`). Observations ``(num_envs, obs_dim) float64``,
rewards ``(num_envs,) float32`` (SB3's ``DummyVecEnv`` convention), dones ``(num_envs,) bool``;
actions ``(num_envs, act_dim)`` in the per-agent ``Box(-1, 1, (act_dim,), float32)``.

**SB3 semantics.** A step is one call of the vector env (one task call for all scenarios) plus
the leader's policy call. A scenario that terminates or truncates is reset in the same step
(SAME_STEP auto-reset): ``obs`` holds the first observation of its next episode and ``done`` is
True for every slot of that scenario, whose info dict then holds ``"terminal_observation"`` (the
slot's observation before the reset, ``(obs_dim,)`` float64) and ``"TimeLimit.truncated"``
(``truncated and not terminated``), which is what SB3's on/off-policy algorithms read to
bootstrap the value of time-limit truncations. Per-step infos are cheap: an empty dict for the
slots of scenarios that go on, those two keys for the slots of ended scenarios, plus the float
of each per-agent info named in ``info_keys`` (none by default; e.g. ``("formation_error",)``).
(SB3 reads ``TimeLimit.truncated`` only where ``done``, so it is not written elsewhere.)

**Seeding.** ``seed(s)`` makes the next ``reset()`` reset scenario ``i`` with seed ``s + i``
(the vector env's ``reset(seed=s)``); it returns the per-slot list of scenario seeds
``[s + slot_scenario[k]]``. ``seed(None)`` draws ``s`` from NumPy's global generator as SB3
does. Without a pending seed, ``reset()`` is ``reset(seed=None)`` of the vector env (each scenario
draws its next seed from its own generator). Auto-resets draw per-scenario seeds the same way
(deterministic after a seeded reset). ``set_options`` is accepted and ignored (the env has no
reset options).

``get_attr`` / ``set_attr`` / ``env_method``: all slots view the same ``FormationVectorEnv``, so
they act on that one object **once** and replicate the result for each requested index
(``set_attr`` sets it once, whatever ``indices``); ``env_is_wrapped`` is ``False`` for every
slot (there are no Gymnasium wrappers inside).

**Relation to SuperSuit** (checked against supersuit 3.11 source, ``supersuit/vector/``):
``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(formation_v0.parallel_env(**o)), N,
num_cpus=0, base_class="stable_baselines3")`` builds ``SB3VecEnvWrapper(ConcatVecEnv([
MarkovVectorEnv(copy_i) for i in range(N)]))`` with ``N`` cloudpickled copies of the parallel
env. Its slots are in the same order as this class with ``learn_leader=True`` (scenario-major,
then ``possible_agents`` order, leader first), and on a seeded rollout the two agree bit for bit
(``tests/test_vector_formation.py``) in observations (float64 in both), rewards (float32 in
both: SuperSuit casts with ``np.array(..., dtype=np.float32)``) and terminal observations, when
the actions are float32 (SuperSuit's ``ConcatVecEnv`` copies actions into a float32 buffer
of the action space's dtype; this class passes them on as float64). Differences:

* bootstrapping: SuperSuit's ``MarkovVectorEnv.step`` puts ``terminal_observation`` into the info
  of every agent of a finished scenario (correct, same step auto-reset), but nothing sets
  ``TimeLimit.truncated``: ``SB3VecEnvWrapper.step_wait`` returns only ``dones = terminated or
  truncated`` (``uint8``), so SB3 treats every truncation (the 300 s episode end) as a true
  termination and never bootstraps its value; this class sets ``TimeLimit.truncated``;
* seeding: ``SB3VecEnvWrapper.seed(s)`` and ``reset(seed=s)`` raise ``AttributeError``
  (``'ConcatVecEnv' object has no attribute 'seed'``) and ``SB3VecEnvWrapper.reset()`` calls
  ``ConcatVecEnv.reset()`` without a seed; the only working way is ``vec.venv.reset(seed=s)``
  (copy ``i`` gets ``s + i``, as here). An unseeded pipeline is worse: the ``N`` copies are
  cloudpickled from one env, so their generators are equal and all ``N`` scenarios draw the
  same episode seeds (identical scenarios, identical auto-resets);
* ``get_attr`` / ``set_attr`` / ``env_method`` raise ``AttributeError`` (``ConcatVecEnv`` has
  none of them);
* cost: ``ConcatVecEnv.step`` loops in Python over the ``N`` scenarios, each
  ``MarkovVectorEnv.step`` over the agents (dict of actions, ``ParallelEnv.step`` with
  ``num_envs=1`` task calls, full per-agent info dicts (every reward term), then
  ``gymnasium.vector.utils.concatenate``); here one task call serves all scenarios and the info
  dicts are empty unless an episode ended.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from auv_envs.control.analytic import AnalyticCore, mission_speed_source, pipeline_index_source
from auv_envs.envs._common import check_seed
from auv_envs.tasks.options import FormationOptions
from auv_envs.vector.formation_vector import FormationVectorEnv

__all__ = ["FormationSB3VecEnv"]


class FormationSB3VecEnv(VecEnv):
    """Parameter-sharing SB3 ``VecEnv`` over ``num_scenarios`` formations (module docstring).

    Args:
        num_scenarios: number of scenarios ``N``; the VecEnv's ``num_envs`` is ``N * n_learned``.
        learn_leader: also learn the leader (``n_learned = n_agents``); ``False``: only the
            followers (``n_learned = n_followers``), the leader flies the reference policy.
        leader_variant: variant of the reference policy driving the leader (``"paper"`` or
            ``"feedforward"``; the leader's law is the same in both).
        info_keys: per-agent infos of the vector env (``"formation_error"``, ...) copied as
            floats into every slot's info dict at every step (costs one dict entry per slot).
        options: :class:`~auv_envs.tasks.FormationOptions`, or the keyword options of
            ``formation_v0.parallel_env`` (``**kwargs``).

    Attributes:
        vector_env: the underlying :class:`FormationVectorEnv` (``vector_env.state()`` gives the
            global state ``(N, state_dim)`` for centralised critics).
        learned_agents: ``(n_learned,)`` agent indices of the slots of one scenario.
        slot_scenario, slot_agent: ``(num_envs,)`` scenario and agent index of every slot.
        slot_names: ``(num_envs,)`` agent name of every slot.
    """

    def __init__(
        self,
        num_scenarios: int,
        learn_leader: bool = False,
        leader_variant: str = "paper",
        info_keys: Sequence[str] = (),
        options: FormationOptions | None = None,
        **kwargs: Any,
    ):
        if not isinstance(learn_leader, (bool, np.bool_)):
            raise TypeError(f"learn_leader must be a bool, got {learn_leader!r}")
        self.vector_env = FormationVectorEnv(num_scenarios, options=options, **kwargs)
        ve = self.vector_env
        self.num_scenarios = ve.num_envs
        self.n_agents = ve.n_agents
        self.learn_leader = bool(learn_leader)
        self.learned_agents = np.arange(0 if learn_leader else 1, ve.n_agents)
        self.n_learned = len(self.learned_agents)
        if self.n_learned == 0:
            raise ValueError("no learned agent: a formation without followers needs learn_leader")
        self._learned = slice(int(self.learned_agents[0]), ve.n_agents)
        n = self.num_scenarios * self.n_learned
        self.slot_scenario = np.repeat(np.arange(self.num_scenarios), self.n_learned)
        self.slot_agent = np.tile(self.learned_agents, self.num_scenarios)
        self.slot_names = np.array(ve.agent_names)[self.slot_agent]
        known = ve.agent_info_keys
        bad = sorted(set(info_keys) - set(known))
        if bad:
            raise ValueError(f"unknown info_keys {bad}; accepted: {sorted(known)}")
        self.info_keys = tuple(info_keys)
        self._leader = None
        if not self.learn_leader:
            t = ve.task
            self._leader = AnalyticCore(t.options, t.layout, t.action_map, leader_variant,
                                        leader_speed_source=mission_speed_source(t),
                                        pipeline_index_source=pipeline_index_source(t))  # fmt: skip
            self._leader_index = np.array([0])
        self._actions = np.zeros((self.num_scenarios, ve.n_agents, ve.act_dim))
        self._obs: np.ndarray | None = None
        self._pending_seed: int | None = None
        self._step_actions: np.ndarray | None = None
        super().__init__(n, ve.single_observation_space, ve.single_action_space)

    # ------------------------------------------------------------------ helpers
    def _slots(self, a: np.ndarray) -> np.ndarray:
        """``(N, V, ...)`` -> ``(num_envs, ...)`` in slot order."""
        return a[:, self._learned].reshape((self.num_envs,) + a.shape[2:])

    # ------------------------------------------------------------------ VecEnv api
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next ``reset()``: scenario ``i`` gets ``seed + i`` (module docstring)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, np.iinfo(np.uint32).max))
        self._pending_seed = check_seed(seed)  # an integer >= 0, else ValueError
        return (self._pending_seed + self.slot_scenario).tolist()

    def reset(self) -> VecEnvObs:
        obs, _ = self.vector_env.reset(seed=self._pending_seed)
        self._pending_seed = None
        self._reset_options()
        self._obs = obs
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._slots(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._step_actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._obs is None:
            raise RuntimeError("step() called before reset()")
        if self._step_actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        ve = self.vector_env
        a = np.asarray(self._step_actions, dtype=np.float64)
        self._step_actions = None
        if a.shape != (self.num_envs, ve.act_dim):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, {ve.act_dim}) (one row per slot), "
                f"got {a.shape}"
            )
        buf = self._actions
        buf[:, self._learned] = a.reshape(self.num_scenarios, self.n_learned, ve.act_dim)
        if self._leader is not None:
            buf[:, :1] = self._leader.act(self._obs[:, :1], self._leader_index)
        obs, rewards, term, trunc, infos = ve.step(buf)
        self._obs = obs
        done_s = infos["_final_obs"]
        dones = np.repeat(done_s, self.n_learned)
        infos_out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if self.info_keys:
            cols = [self._slots(np.asarray(infos[k], dtype=float)).tolist() for k in self.info_keys]
            for k, row in enumerate(zip(*cols, strict=True)):
                infos_out[k].update(zip(self.info_keys, row, strict=True))
        if done_s.any():
            final = infos["final_obs"]
            time_limit = trunc[:, 0] & ~term[:, 0]
            for k in np.flatnonzero(dones).tolist():
                i, j = self.slot_scenario[k], self.slot_agent[k]
                infos_out[k]["terminal_observation"] = final[i, j].copy()
                infos_out[k]["TimeLimit.truncated"] = bool(time_limit[i])
        return (
            self._slots(obs),
            self._slots(rewards).astype(np.float32),
            dones,
            infos_out,
        )

    def close(self) -> None:
        self.vector_env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The shared vector env's attribute, once per requested slot."""
        value = getattr(self.vector_env, attr_name)
        return [value] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute on the shared vector env (once, for every slot)."""
        setattr(self.vector_env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call the shared vector env's method once; its result is repeated per requested slot."""
        result = getattr(self.vector_env, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def __repr__(self) -> str:
        return (
            f"FormationSB3VecEnv(num_scenarios={self.num_scenarios}, num_envs={self.num_envs}, "
            f"learn_leader={self.learn_leader})"
        )
