"""Batched multi-agent vector env of the formation: ``N`` scenarios x ``n_agents`` AUVs, one task.

:class:`FormationVectorEnv` is a thin adapter (layer 4) over one
:class:`~auv_envs.tasks.FormationTask` with ``num_envs = N``: every :meth:`~FormationVectorEnv.step`
is **one** task call for all scenarios (plus one masked task reset when some scenarios ended);
there is no Python loop over scenarios or agents except over the seeds of the scenarios that
restart. It holds no physics and no reward logic.

Arrays (``V = n_agents``, leader first, then ``follower_1 ... follower_{V-1}``, the order of
:attr:`FormationVectorEnv.agent_names` and of ``formation_v0.parallel_env().possible_agents``):

* ``reset(seed=None | int | sequence)`` -> ``obs (N, V, obs_dim) float64, infos``;
* ``step(actions (N, V, act_dim))`` -> ``obs (N, V, obs_dim) float64``, ``rewards (N, V)
  float64``, ``terminated (N, V) bool``, ``truncated (N, V) bool``, ``infos``;
* ``state()`` -> ``(N, state_dim) float64`` (global state for centralised critics, of the
  scenarios as they are now, i.e. after any auto-reset).

Episode end is per scenario, for the whole fleet together (the task's rule), so ``terminated[i]``
and ``truncated[i]`` are the same for every agent of scenario ``i`` (broadcast over agents).

**Autoreset mode: SAME_STEP** (``metadata["autoreset_mode"] = gymnasium.vector.AutoresetMode.
SAME_STEP``). When scenario ``i`` terminates or truncates in a step, it is reset within that
same step: ``obs[i]`` is the first observation of its next episode, and the observation its
last action led to is ``infos["final_obs"][i]``. ``rewards``, ``terminated``, ``truncated``
and the per-agent info arrays all describe the transition just taken (for an ended scenario:
its terminal transition, what Gymnasium calls ``final_info``). The next step's actions of
scenario ``i`` therefore act on its new episode: no step is wasted and no action is ignored
(unlike Gymnasium's NEXT_STEP default). The reset infos of a restarted scenario (errors at its
new start) are not returned.

``infos`` of :meth:`~FormationVectorEnv.step` (every array has ``N`` rows):

* the per-agent ``(N, V)`` arrays, with the keys and values of the per-agent infos of
  ``formation_v0.parallel_env`` (``infos[key][i, j] == parallel_infos[agent_j][key]``; listed
  in :attr:`FormationVectorEnv.agent_info_keys`), SI units: ``cross_track_error``,
  ``along_track_error``, ``heading_error``, ``depth_error``, ``speed``,
  ``distance_to_target``, ``bits_sent``, ``formation_error`` (Delta s, 0 for the leader),
  ``slot_distance`` (0 for the leader), ``altitude_m``, ``min_separation_m`` (both the least
  over the step, :mod:`auv_envs.tasks.swept`),
  ``reward_term_<name>`` (the unweighted reward terms), ``coverage_at_least_1`` ...
  ``coverage_inspected_m`` (the scenario's inspection coverage, 0 but for the scenarios that
  ended), the flags ``lost``, ``grounded``, ``collision``, ``is_leader``, ``failed`` (bool) and
  ``leader_agent`` (int64, the index into ``agent_names`` of the agent leading at the end of
  the step); ``reached_end`` ``(N,)`` bool;
* ``final_obs`` ``(N, V, obs_dim)``: the observation every scenario reached by this step,
  before its auto-reset (equal to ``obs`` for the scenarios that did not end; the very same
  array object when none ended: copy before writing into either);
* ``_final_obs`` ``(N,)`` bool: the scenarios that ended (``terminated | truncated``) and were
  reset in this step (Gymnasium's mask naming);
* ``episode_seed`` ``(N,)`` int64: the seed of every scenario's current episode (new seeds in the
  restarted rows).

Every returned array is owned by the caller: none is a view of the simulator's buffers, so it
stays valid after later steps (the task's own infos are not: see :func:`_own`).

``infos`` of :meth:`~FormationVectorEnv.reset`: the per-agent arrays at the start state
and ``episode_seed``.

**Seeding** (the convention of ``formation_v0.parallel_env`` applied per scenario, so that the
vector env equals ``N`` separate parallel envs bit for bit, auto-resets included):

* ``reset(seed=s)`` (an int): scenario ``i`` is reset with seed ``s + i``, and its episode-seed
  generator becomes ``gymnasium.utils.seeding.np_random(s + i)``;
* ``reset(seed=[s_0, ..., s_{N-1}])``: scenario ``i`` with ``s_i`` (generator from ``s_i``);
* ``reset(seed=None)``: every scenario draws its next seed from its own generator, exactly like
  ``parallel_env.reset(seed=None)`` (``auv_envs.envs._common.draw_seed``); before any seeded
  reset a root seed ``s`` is drawn from OS entropy and used as ``reset(seed=s)``;
* every auto-reset of scenario ``i`` draws the next seed from scenario ``i``'s generator, so a
  run is deterministic after a seeded reset and scenario ``i`` does not depend on the others.

Seeds are non-negative integers (``ValueError`` otherwise). Generators are created lazily
(only for scenarios that need a new seed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from auv_envs.core.validation import check_num_envs
from auv_envs.envs._common import (
    BOOL_INFO_KEYS,
    COVERAGE_INFO_KEYS,
    DROPPED_TASK_INFOS,
    FORMATION_INFO_KEYS,
    REWARD_TERM_PREFIX,
    check_obs_dtype,
    check_vector_seed,
    coverage_columns,
    draw_seed,
    obs_box,
)
from auv_envs.tasks.base import INFO_KEYS
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions

__all__ = ["FormationVectorEnv"]

SeedArg = int | Sequence[int] | np.ndarray | None


def _flatten(infos: dict[str, Any], term_names: Sequence[str], leader: np.ndarray) -> None:
    """The task's infos in the per-agent layout of ``formation_v0.parallel_env``, in place:
    ``reward_terms`` as ``reward_term_<name>`` ``(N, V)`` arrays, the coverage as
    :data:`~auv_envs.envs._common.COVERAGE_INFO_KEYS` ``(N, V)`` arrays (the scenario's value
    for every agent; 0 but for the scenarios that ended), ``leader_agent`` ``(N, V)`` int64
    (``leader (N,)``, an index into ``agent_names``), no ``reward``."""
    N, V = infos["lost"].shape
    for k in DROPPED_TASK_INFOS:
        infos.pop(k, None)
    terms = infos.pop("reward_terms")
    for n in term_names:
        infos[REWARD_TERM_PREFIX + n] = terms[n]
    cols = coverage_columns(infos, N)
    infos.pop("coverage", None)
    for k, c in zip(COVERAGE_INFO_KEYS, cols, strict=True):
        infos[k] = np.repeat(c[:, None], V, axis=1)
    infos["leader_agent"] = np.repeat(leader.astype(np.int64)[:, None], V, axis=1)


def _own(infos: dict[str, Any]) -> None:
    """Replace the task's info arrays by copies, in place.

    Some of the task's info arrays are live simulator buffers, rewritten by the next step or
    reset: ``cross_track_error``, ``along_track_error``, ``heading_error``, ``depth_error``,
    ``speed`` are views of the Numba observables buffer, ``bits_sent`` is the channel's own
    array (zeroed by a reset of its scenario). Copying all of them (a few ``(N, V)`` arrays)
    keeps this adapter correct whatever the task aliases.
    """
    for k, v in infos.items():
        if isinstance(v, np.ndarray):
            infos[k] = v.copy()


class FormationVectorEnv:
    """``num_envs`` formation scenarios stepped together (see the module docstring).

    Args:
        num_envs: number of scenarios ``N`` (each with ``n_agents = 1 + n_followers`` AUVs).
        options: a :class:`~auv_envs.tasks.FormationOptions`; or pass the keyword options of
            ``formation_v0.parallel_env`` (``**kwargs``, see :mod:`auv_envs.tasks.options`).
        obs_dtype: ``"float64"`` (default) or ``"float32"``: the observation and state spaces,
            the returned observations (``final_obs`` included) and :meth:`state`.

    Attributes:
        num_envs: ``N``; n_agents: ``V``; obs_dim, act_dim, state_dim: per-agent sizes.
        agent_names: ``("leader_0", "follower_1", ...)``, the order of axis 1 of every array.
            (Named ``agent_names``, not ``possible_agents``, on purpose: this is not a
            PettingZoo env, and :class:`agents.AnalyticPolicy` then treats it as a batched
            env: ``AnalyticPolicy(vec_env).act(obs (N, V, D)) -> (N, V, A)``.)
        single_observation_space: per-agent ``Box(low, high, (obs_dim,), float64)`` (the same
            as ``parallel_env().observation_space(agent)``).
        single_action_space: per-agent ``Box(-1, 1, (act_dim,), float32)``.
        observation_space, action_space: the batched ``(N, V, .)`` Boxes.
        single_state_space / state_space: ``(state_dim,)`` / ``(N, state_dim)`` Boxes.
        task: the underlying :class:`~auv_envs.tasks.FormationTask` (``num_envs = N``).
        episode_seed: ``(N,)`` int64 seed of each scenario's current episode.
        agent_info_keys: the per-agent ``(N, V)`` info keys: those of
            ``parallel_env().step(...)[4][agent]`` (module docstring).
    """

    metadata: dict[str, Any] = {
        "render_modes": [],
        "name": "formation_v0_vector",
        "autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP,
    }
    render_mode: str | None = None

    def __init__(
        self,
        num_envs: int,
        options: FormationOptions | None = None,
        obs_dtype="float64",
        **kwargs: Any,
    ):
        num_envs = check_num_envs(num_envs)
        self.obs_dtype = check_obs_dtype(obs_dtype)
        self._cast = self.obs_dtype != np.float64
        if options is None:
            options = FormationOptions.from_kwargs(**kwargs)
        elif kwargs:
            raise TypeError(
                f"pass either options= or keyword arguments, not both: {sorted(kwargs)}"
            )
        self.options = options
        self.task = FormationTask(options, num_envs=int(num_envs))
        t = self.task
        self.num_envs = t.num_envs
        self.n_agents = t.n_agents
        self.obs_dim, self.act_dim, self.state_dim = t.obs_dim, t.act_dim, t.state_dim
        self.agent_names: tuple[str, ...] = tuple(t.agent_names)
        N, V = self.num_envs, self.n_agents
        dtype = self.obs_dtype
        self.single_observation_space = obs_box(t.obs_low, t.obs_high, dtype)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.act_dim,), dtype=np.float32)
        self.observation_space = obs_box(
            np.broadcast_to(t.obs_low, (N, V, self.obs_dim)),
            np.broadcast_to(t.obs_high, (N, V, self.obs_dim)),
            dtype,
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(N, V, self.act_dim), dtype=np.float32)
        self.single_state_space = obs_box(t.state_low, t.state_high, dtype)
        self.state_space = obs_box(
            np.broadcast_to(t.state_low, (N, self.state_dim)),
            np.broadcast_to(t.state_high, (N, self.state_dim)),
            dtype,
        )
        floats = INFO_KEYS + FORMATION_INFO_KEYS + ("altitude_m",)
        floats += ("min_separation_m",) if V > 1 else ()
        self.agent_info_keys: tuple[str, ...] = (
            floats
            + tuple(REWARD_TERM_PREFIX + n for n in t.term_names)
            + COVERAGE_INFO_KEYS
            + BOOL_INFO_KEYS
            + ("leader_agent",)
        )
        self.episode_seed = np.zeros(N, dtype=np.int64)
        self._base_seed: np.ndarray | None = None  # (N,) seeds of the lazy generators
        self._rngs: list[np.random.Generator | None] = [None] * N
        self._needs_reset = True

    # ------------------------------------------------------------------ seeding
    def _generator(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng, _ = seeding.np_random(int(self._base_seed[i]))
            self._rngs[i] = rng
        return rng

    def _next_seeds(self, index: np.ndarray) -> np.ndarray:
        """Next episode seed of each scenario in ``index`` (from its own generator)."""
        return np.array([draw_seed(self._generator(int(i))) for i in index], dtype=np.int64)

    def _seed_all(self, seeds: np.ndarray) -> None:
        self._base_seed = seeds
        self._rngs = [None] * self.num_envs

    def _reset_seeds(self, seed: SeedArg) -> np.ndarray:
        N = self.num_envs
        if seed is None:
            if self._base_seed is None:
                root = draw_seed(np.random.default_rng())
                seeds = root + np.arange(N, dtype=np.int64)
                self._seed_all(seeds)
                return seeds
            return self._next_seeds(np.arange(N))
        seeds = np.array(check_vector_seed(seed, N, none_entries=False), dtype=np.int64)
        self._seed_all(seeds)
        return seeds

    # ------------------------------------------------------------------ api
    def reset(
        self, seed: SeedArg = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every scenario (seeding: see the module docstring); ``options`` is unused.

        Returns ``obs (N, V, obs_dim)`` and the task's reset infos plus ``episode_seed``.
        """
        seeds = self._reset_seeds(seed)
        obs, infos = self.task.reset(seeds=seeds)
        _own(infos)
        _flatten(infos, self.task.term_names, self.task.leader)
        self.episode_seed = seeds.copy()
        infos["episode_seed"] = self.episode_seed.copy()
        self._needs_reset = False
        return self._obs(obs), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance every scenario by one step under ``actions (N, V, act_dim)`` (normalised,
        clipped to [-1, 1]; wrong shape or non-finite raise ``ValueError``) and auto-reset the
        scenarios that ended (SAME_STEP, see the module docstring)."""
        if self._needs_reset:
            raise RuntimeError("step() called before reset()")
        obs, rewards, term, trunc, infos = self.task.step(actions)
        obs = self._obs(obs)
        _own(infos)  # before the masked reset below, which rewrites some of them
        _flatten(infos, self.task.term_names, self.task.leader)  # the leader before any reset
        done = term | trunc
        final_obs = obs
        if done.any():
            index = np.flatnonzero(done)
            seeds = self._next_seeds(index)
            # work on those rows only; the infos are copies (_own), the buffers may be reused
            reset_obs, _ = self.task.reset_rows(seeds, done, reuse_buffers=True)
            reset_obs = self._obs(reset_obs)
            obs = obs.copy()
            obs[index] = reset_obs
            self.episode_seed[index] = seeds
        infos["final_obs"] = final_obs
        infos["_final_obs"] = done
        infos["episode_seed"] = self.episode_seed.copy()
        V = self.n_agents
        terminated = np.repeat(term[:, None], V, axis=1)
        truncated = np.repeat(trunc[:, None], V, axis=1)
        return obs, rewards, terminated, truncated, infos

    def state(self) -> np.ndarray:
        """Global state ``(N, state_dim)`` of the scenarios now (``BaseTask.state``)."""
        return self._obs(self.task.state())

    def _obs(self, x: np.ndarray) -> np.ndarray:
        """``x`` in the env's ``obs_dtype`` (``x`` itself for float64)."""
        return x.astype(self.obs_dtype) if self._cast else x

    @property
    def unwrapped(self) -> FormationVectorEnv:
        return self

    def close(self) -> None:
        """Nothing to release (no processes, no renderer)."""
        return None

    def __repr__(self) -> str:
        return (
            f"FormationVectorEnv(num_envs={self.num_envs}, agents={list(self.agent_names)}, "
            f"obs_dim={self.obs_dim}, act_dim={self.act_dim})"
        )
