"""One learning follower inside the formation (layer 3 of ``FormationFollower-v0``).

The other vehicles (the leader and the other followers) are driven by the reference policy
(:class:`auv_envs.control.analytic.AnalyticCore`, speed law ``reference_variant``) from their own
observations; the channel, its budget and every other rule are those of
:class:`~auv_envs.tasks.formation.FormationTask`. Arrays have ``n_agents = 1`` (the learner).
"""

from __future__ import annotations

import numpy as np

from auv_envs.control.analytic import AnalyticCore, mission_speed_source, pipeline_index_source
from auv_envs.tasks.actions import check_actions
from auv_envs.tasks.base import take_rows
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationFollowerOptions

__all__ = ["FormationFollowerTask"]


class FormationFollowerTask:
    """The formation task seen by follower ``options.learner`` alone, ``num_envs`` copies."""

    def __init__(self, options: FormationFollowerOptions | None = None, num_envs: int = 1):
        options = options if options is not None else FormationFollowerOptions()
        if not isinstance(options, FormationFollowerOptions):
            raise TypeError(f"options must be FormationFollowerOptions, got {type(options)}")
        self.options = options
        self.inner = FormationTask(options, num_envs)
        self.coverage = self.inner.coverage
        self.sim = self.inner.sim
        self.num_envs = self.inner.num_envs
        self.learner = int(options.learner)
        V = self.inner.n_agents
        self.others = np.array([i for i in range(V) if i != self.learner], dtype=np.intp)
        self.agent_indices = np.array([self.learner], dtype=np.intp)
        self.n_agents = 1
        self.agent_names = (self.inner.agent_names[self.learner],)
        self.layout, self.action_map = self.inner.layout, self.inner.action_map
        self.obs_dim, self.act_dim = self.inner.obs_dim, self.inner.act_dim
        self.obs_low, self.obs_high = self.inner.obs_low, self.inner.obs_high
        self.term_names = self.inner.term_names
        self.max_steps = self.inner.max_steps
        self.dt_s = self.inner.dt_s
        self.state_low, self.state_high = self.inner.state_low, self.inner.state_high
        self.state_dim = self.inner.state_dim
        self.reference = AnalyticCore(
            options, self.layout, self.action_map, options.reference_variant,
            leader_speed_source=mission_speed_source(self.inner),
            pipeline_index_source=pipeline_index_source(self.inner),
        )  # fmt: skip
        self._full = np.zeros((self.num_envs, V, self.act_dim))
        self._obs = None
        self._sel = slice(self.learner, self.learner + 1)

    def _sub(self, infos: dict) -> dict:
        out = {
            k: v[:, self._sel]
            for k, v in infos.items()
            if k not in ("reward_terms",) and np.ndim(v) == 2
        }
        out["reward_terms"] = {k: v[:, self._sel] for k, v in infos["reward_terms"].items()}
        for k in ("reached_end", "coverage"):
            if k in infos:
                out[k] = infos[k]
        return out

    @property
    def last_terms(self) -> np.ndarray:
        return self.inner.last_terms[:, self._sel]

    def reset(self, seeds=None, mask=None):
        obs, infos = self.inner.reset(seeds, mask)
        self._obs = obs
        return obs[:, self._sel], self._sub(infos)

    def reset_rows(self, seeds, mask, reuse_buffers: bool = False, reuse_terms: bool = False):
        """:meth:`reset` of the envs of ``mask``, returning their rows only (see
        ``BaseTask.reset_rows``, also for ``reuse_buffers`` and ``reuse_terms``)."""
        if self._obs is None:
            rows = np.flatnonzero(mask)
            obs, infos = self.reset(seeds, mask)
            return obs[rows], take_rows(infos, rows)
        obs, infos = self.inner.reset_rows(seeds, mask, reuse_buffers, reuse_terms)
        full = self._obs.copy()  # the arrays returned by earlier steps stay as they were
        full[np.asarray(mask, dtype=bool)] = obs
        self._obs = full
        return obs[:, self._sel], self._sub(infos)

    def step(self, actions: np.ndarray):
        a = check_actions(actions, (self.num_envs, 1, self.act_dim), self.agent_names)
        full = self._full
        full[:, self.others] = self.reference.act(self._obs[:, self.others], self.others)
        full[:, self.learner] = a[:, 0]
        obs, rewards, terminated, truncated, infos = self.inner.step(full)
        self._obs = obs
        return obs[:, self._sel], rewards[:, self._sel], terminated, truncated, self._sub(infos)

    def state(self) -> np.ndarray:
        return self.inner.state()

    def render_data(self, env_index: int = 0) -> dict:
        return self.inner.render_data(env_index)
