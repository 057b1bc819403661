"""The paper's analytic controllers as a policy over the environments' observations and actions.

``policy = AnalyticPolicy(env, variant="paper" | "feedforward", path_variant="paper" |
"current_aware")``, ``policy.reset(seed=...)``, ``actions = policy.act(observations)``:

* Gymnasium env (``PipelineFollowing-v0``, ``FormationFollower-v0``): ``obs (obs_dim,)`` ->
  ``action (act_dim,)``;
* PettingZoo env (``formation_v0``, parallel or AEC): ``{agent: obs}`` -> ``{agent: action}``
  (in AEC, pass ``{agent: env.observe(agent)}`` of the agents to act for);
* a batched task (``auv_envs.tasks``, ``num_envs >= 1``) or ``FormationVectorEnv``:
  ``obs (num_envs, n_agents, obs_dim)`` -> ``actions (num_envs, n_agents, act_dim)``;
* a single-agent vector env (``gymnasium.make_vec(...)`` or the SB3 ``VecEnv`` of
  ``auv_envs.vector``): ``obs (num_envs, obs_dim)`` -> ``actions (num_envs, act_dim)``, one
  call for all scenarios.

The law behind it, what it reads from the observation, its fallbacks and the leader takeover
rule: :mod:`auv_envs.control.analytic` (its batched core, :class:`AnalyticCore`, lives below the
envs, which fly their reference vehicles with it).
"""

from __future__ import annotations

import numpy as np

from auv_envs.control import CurrentAwareGains, PathFollowingGains
from auv_envs.control.analytic import (
    AnalyticCore,
    mission_speed_limit,
    mission_speed_source,
    pipeline_index_source,
)

__all__ = ["AnalyticCore", "AnalyticPolicy", "SteeringPolicy", "mission_speed_limit"]


def _task_of(env):
    base = getattr(env, "unwrapped", env)
    return base, getattr(base, "task", base)


class AnalyticPolicy:
    """The reference policy of the environments (see the module docstring).

    Args:
        env: a ``PipelineFollowing-v0`` / ``FormationFollower-v0`` Gymnasium env (wrapped or
            not), a ``formation_v0`` env (parallel or AEC) or a task of ``auv_envs.tasks``.
        variant: ``"paper"`` (the printed speed law) or ``"feedforward"``.
        path_variant: ``"paper"`` (the printed path-following law) or ``"current_aware"``
            (integral current estimate with crab-angle compensation, for the leader and the
            followers; docs/method.md, section 8). Independent of ``variant``.
        current_gains: gains of the ``current_aware`` law (default :class:`CurrentAwareGains`).
        path_gains: path-following gains (default: the paper's; ``k1`` must equal the env's
            ``virtual_target_gain``), e.g. the tuned ones of ``baselines.tune.load_tuned``.
        k_v: the followers' speed-adaptation gain (m/s; default: the paper's 3.0).
    """

    def __init__(
        self,
        env,
        variant: str = "paper",
        path_variant: str = "paper",
        current_gains: CurrentAwareGains | None = None,
        path_gains: PathFollowingGains | None = None,
        k_v: float | None = None,
    ):
        base, task = _task_of(env)
        if not hasattr(task, "layout") or not hasattr(task, "options"):
            raise TypeError(f"AnalyticPolicy needs an auv_envs environment or task, got {env!r}")
        self.variant = variant
        self._task = task
        inner = getattr(task, "inner", task)  # FormationFollowerTask wraps the formation task
        self.path_variant = path_variant
        self.core = self._make_core(
            inner,
            variant,
            path_gains=path_gains,
            path_variant=path_variant,
            current_gains=current_gains,
            k_v=k_v,
        )
        self._agents = np.asarray(getattr(task, "agent_indices", np.arange(task.n_agents)))
        self._names = tuple(getattr(base, "possible_agents", ()))
        self._index = {n: i for i, n in enumerate(self._names)}
        import gymnasium

        self._mode = (
            "dict"
            if self._names and not isinstance(base, gymnasium.Env)
            else "single"
            if isinstance(base, gymnasium.Env)
            else "batch"
        )
        self.seed = None

    def _make_core(self, inner, variant: str, **kw) -> AnalyticCore:
        """The batched core of this policy for the (inner) task ``inner``; subclasses
        return their own core (ILOS, Lapierre) with the same mission speed source."""
        return AnalyticCore(
            inner.options,
            inner.layout,
            inner.action_map,
            variant,
            leader_speed_source=mission_speed_source(inner),
            pipeline_index_source=pipeline_index_source(inner),
            **kw,
        )

    def reset(self, seed: int | None = None, envs: np.ndarray | None = None) -> None:
        """Start a new episode: clear the ``current_aware`` law's current estimates (the paper's
        law is stateless), of every env, or with ``envs`` (boolean mask ``(num_envs,)`` or
        indices) of those envs only. The policy is deterministic; ``seed`` is kept.

        ``act`` cannot see the auto-resets of a vector env: after each step, call
        ``policy.reset(envs=mask)`` with the mask of the envs whose *next* observation is a new
        episode's (SB3 ``VecEnv``, same-step reset: the ``dones`` just returned; Gymnasium
        ``NEXT_STEP`` autoreset: the ``terminated | truncated`` of the step before, whose
        following step returned the reset observation).
        """
        self.seed = seed
        self.core.reset(envs)

    @property
    def current_estimate(self) -> np.ndarray | None:
        """A copy of the ``current_aware`` estimates ``(num_envs, n_vehicles, 2)`` (m/s, east /
        north), None before the first ``act`` or with the paper's law."""
        c = self.core.current_estimate
        return None if c is None else c.copy()

    def act(self, observations):
        """Actions for ``observations`` (array or dict, see the module docstring)."""
        if self._mode == "dict":
            if not isinstance(observations, dict):
                raise TypeError("observations must be a dict {agent: obs} for a PettingZoo env")
            unknown = sorted(set(observations) - set(self._index))
            if unknown:
                raise ValueError(f"unknown agent(s) {unknown}; possible: {list(self._names)}")
            names = [n for n in self._names if n in observations]
            obs = np.stack([np.asarray(observations[n], dtype=np.float64) for n in names])
            acts = self.core.act(obs[None], np.array([self._index[n] for n in names]))[0]
            return {n: acts[i] for i, n in enumerate(names)}
        if self._mode == "single":
            obs = np.asarray(observations, dtype=np.float64)
            return self.core.act(obs[None, None], self._agents)[0, 0]
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim == 2 and self._agents.shape[0] == 1:
            # a single-agent vector env (Gymnasium VectorEnv or SB3 VecEnv): (N, D) -> (N, A)
            return self.core.act(obs[:, None], self._agents)[:, 0]
        return self.core.act(obs, self._agents)


class SteeringPolicy(AnalyticPolicy):
    """:class:`AnalyticPolicy` with another path follower: the speed coordination, takeover and
    gate of :class:`AnalyticCore`, the steering of :attr:`core_class` (a subclass of
    ``AnalyticCore`` taking ``gains``), built with the mission's speed source. The base of
    :class:`agents.ILOSPolicy` and :class:`agents.LapierrePolicy`.

    Args:
        env: as for :class:`AnalyticPolicy`.
        variant: the follower speed law, ``"feedforward"`` (default) or ``"paper"``.
        gains: the steering law's gains (default: :attr:`core_class`'s).
    """

    #: the batched core of the steering law
    core_class: type[AnalyticCore] = AnalyticCore

    def __init__(self, env, variant: str = "feedforward", gains=None):
        self._gains_arg = gains
        super().__init__(env, variant=variant)
        self.gains = self.core.gains

    def _make_core(self, inner, variant: str, **_paper_law_options) -> AnalyticCore:
        return self.core_class(
            inner.options,
            inner.layout,
            inner.action_map,
            variant,
            self._gains_arg,
            leader_speed_source=mission_speed_source(inner),
            pipeline_index_source=pipeline_index_source(inner),
        )
