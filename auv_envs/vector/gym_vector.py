"""Native Gymnasium vector envs: ``num_envs`` scenarios stepped by ONE batched task call.

``gymnasium.make_vec("auv_envs/PipelineFollowing-v0", num_envs=N,
vectorization_mode="vector_entry_point", **options)`` (and the same for
``auv_envs/FormationFollower-v0``) returns a :class:`PipelineFollowingVectorEnv`
(:class:`FormationFollowerVectorEnv`): a :class:`gymnasium.vector.VectorEnv` over one batched task
(:mod:`auv_envs.tasks`) with ``num_envs`` environments. There is no Python loop over environments
in ``step``; sub-env ``i`` behaves exactly (bit for bit) like a single
``gymnasium.make(<id>, **options)`` env with the same seed, reset by
:class:`gymnasium.vector.SyncVectorEnv` in the same autoreset mode.

Semantics
---------

* **Autoreset** (``autoreset_mode=``, also in ``metadata["autoreset_mode"]``):

  - ``AutoresetMode.NEXT_STEP`` (default, Gymnasium's): the step that ends an episode returns its
    final observation, reward and ``terminated``/``truncated``; the *next* ``step`` ignores that
    sub-env's action, resets it and returns its reset observation with reward 0,
    ``terminated = truncated = False`` and its reset info.
  - ``AutoresetMode.SAME_STEP``: the step that ends an episode resets the sub-env at once and
    returns its reset observation (with the episode's last reward and flags) and reset info;
    the final observation is in ``infos["final_obs"]`` (object array, ``None`` for the sub-envs
    that did not end) and the final info in ``infos["final_info"]`` (a vector info dict, masks
    true only for the sub-envs that ended); ``infos["_final_obs"]``/``["_final_info"]`` mark them.
  - ``AutoresetMode.DISABLED``: no reset in ``step``; call
    ``reset(options={"reset_mask": mask})`` for the finished sub-envs (stepping a finished
    sub-env raises ``RuntimeError``).

* **Seeding** (as N single envs): ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``;
  ``reset(seed=[s_0, ..., s_{N-1}])`` one each (``None`` entries: that sub-env draws its own);
  ``reset(seed=None)`` lets every sub-env draw. Each sub-env owns a generator
  (``gymnasium.utils.seeding.np_random(seed_i)``, created on first use) from which every later
  (auto-)reset draws its episode seed, exactly as ``TaskEnv.reset(seed=None)`` does: the whole
  seed sequence of sub-env ``i`` depends on its own seed only, not on the batch.

* **Infos**: Gymnasium's vector format, built from the task's batched infos with no loop: for
  every key of the single env's ``info`` (``cross_track_error``, ``along_track_error``,
  ``heading_error``, ``depth_error``, ``speed``, ``distance_to_target``, ``bits_sent``,
  ``altitude_m``, and for a follower ``formation_error``, ``slot_distance``,
  ``min_separation_m``; SI units; ``reward_term_<name>`` per reward term; the coverage keys
  ``coverage_at_least_1`` ... ``coverage_inspected_m``, 0 but for the sub-envs whose episode
  ended at this step; the flags ``lost``, ``grounded``, ``collision``, for a follower
  ``is_leader``, ``failed``) an array ``(N,)`` (float64; flags bool) and its mask ``"_<key>"``
  (all true after ``step``: then one shared, read-only array serves every key). Flat, the same
  keys at every step and no key named ``reward``, so TorchRL's ``GymWrapper`` reads them into
  fixed specs (``docs/torchrl.md``). The arrays are fresh copies each step.

* **Spaces**: ``single_observation_space``/``single_action_space`` are those of the single env
  (``Box(obs_low, obs_high, float64)``, ``Box(-1, 1, (act_dim,), float32)``),
  ``observation_space``/``action_space`` their :func:`gymnasium.vector.utils.batch_space`.

* **Actions**: an array ``(N, act_dim)`` (any float dtype; cast to float64 like the single env);
  a wrong shape or a non-finite entry raises ``ValueError`` naming the sub-env; finite values
  outside ``[-1, 1]`` are clipped by the task (as in the single env).

* **Rendering**: ``render_mode="rgb_array"`` (or ``"human"``): ``render()`` draws sub-env 0 only
  and returns one frame ``(H, W, 3)`` (not a tuple).

* **Cost of a reset**: the task's masked ``reset`` rebuilds the observations/infos of the whole
  batch; the adapter keeps the stepped values of the sub-envs that did not reset.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from auv_envs.envs._common import (
    COVERAGE_INFO_KEYS,
    REWARD_TERM_PREFIX,
    RenderMixin,
    check_obs_dtype,
    check_render_mode,
    check_seed,
    check_vector_seed,
    coverage_columns,
    draw_seed,
    obs_box,
    task_info_keys,
)
from auv_envs.tasks.actions import as_float_array

__all__ = [
    "BatchedTaskCore",
    "FormationFollowerVectorEnv",
    "PipelineFollowingVectorEnv",
    "TaskVectorEnv",
    "parse_autoreset_mode",
]

FlatInfo = dict[str, Any]  # {key: (N,) array}, the keys of the single env's info


def parse_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """``AutoresetMode`` from the enum, its value (``"NextStep"``) or its name (``"next_step"``)."""
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        for m in AutoresetMode:
            if mode == m.value or mode.upper() == m.name:
                return m
    raise ValueError(
        f"autoreset_mode must be one of {[m.name for m in AutoresetMode]} "
        f"(an AutoresetMode or its name/value), got {mode!r}"
    )


class _Env0Renderer(RenderMixin):
    """The single env's top-view renderer, pointed at sub-env 0 of a batched task."""

    def __init__(self, task, render_mode: str | None):
        self.task = task
        self.task_agent_names = getattr(task, "inner", task).agent_names
        self.render_mode = check_render_mode(render_mode)


class BatchedTaskCore:
    """A batched single-agent task (``n_agents == 1``) seen as ``num_envs`` independent envs.

    Shared by the Gymnasium and the SB3 vector envs; holds no autoreset policy. It validates
    actions, keeps each sub-env's seed generator (module docstring, *Seeding*) and turns the
    task's ``(N, 1, ...)`` outputs into ``(N, ...)`` arrays and flat infos: ``{key: (N,) array}``
    with the keys of the single env's ``info``.
    """

    def __init__(self, task, obs_dtype="float64"):
        if task.n_agents != 1:
            raise ValueError(f"the vector envs need a single-agent task, got {task.n_agents}")
        self.task = task
        self.obs_dtype = check_obs_dtype(obs_dtype)
        self.num_envs = int(task.num_envs)
        self.act_dim = int(task.act_dim)
        self.obs_dim = int(task.obs_dim)
        self.term_names = tuple(task.term_names)
        self._gens: list[np.random.Generator | int | None] = [None] * self.num_envs
        self._action_names = tuple(task.action_map.names)

    # ------------------------------------------------------------------ seeds
    def episode_seeds(self, idx: np.ndarray, given: Sequence[int | None] | None) -> np.ndarray:
        """Task seeds of the sub-envs ``idx``: ``given[j]`` (re-seeds sub-env ``idx[j]``'s
        generator) or, for ``None``, the next draw of its own generator."""
        out = np.empty(len(idx), dtype=np.int64)
        for j, i in enumerate(idx.tolist()):
            s = None if given is None else given[j]
            if s is not None:
                s = check_seed(s)
                self._gens[i] = s  # generator built from it on first draw
                out[j] = s
                continue
            g = self._gens[i]
            if not isinstance(g, np.random.Generator):
                g, _ = seeding.np_random(g)  # g: a seed or None (fresh entropy)
                self._gens[i] = g
            out[j] = draw_seed(g)
        return out

    # ------------------------------------------------------------------ io
    def check_actions(self, actions) -> np.ndarray:
        """``actions (N, act_dim)`` as float64 ``(N, 1, act_dim)``; ``ValueError`` otherwise."""
        shape = (self.num_envs, self.act_dim)
        a = as_float_array(actions, f"actions (an array of shape {shape}: num_envs, act_dim)")
        if a.shape != shape:
            raise ValueError(
                f"actions must have shape {shape} (num_envs, act_dim = {self._action_names}), "
                f"got {a.shape}"
            )
        if not np.isfinite(a).all():
            e, k = (int(i) for i in np.argwhere(~np.isfinite(a))[0])
            raise ValueError(
                f"actions contain non-finite values (NaN or inf): sub-env {e}, component {k} "
                f"({self._action_names[k]!r})"
            )
        return a[:, None, :]

    def flat_infos(self, infos: dict) -> FlatInfo:
        """The single env's info keys as ``(N,)`` arrays (fresh copies) from task infos: the
        float keys, the reward terms (``reward_term_<name>``) and the coverage keys (0 but
        for the sub-envs whose episode ended) float64, copied in one block (rows of one
        array); the flags bool."""
        fkeys, bkeys = task_info_keys(infos, self.term_names)
        terms = infos["reward_terms"]
        cols = [infos[k][:, 0] for k in fkeys] + [terms[n][:, 0] for n in self.term_names]
        cols += coverage_columns(infos, infos["lost"].shape[0])
        block = np.array(cols, dtype=np.float64)
        out: FlatInfo = dict(zip(self._names(fkeys), block, strict=True))
        for k in bkeys:
            out[k] = infos[k][:, 0].copy()
        return out

    def _names(self, fkeys: list[str]) -> list[str]:
        return fkeys + [REWARD_TERM_PREFIX + n for n in self.term_names] + list(COVERAGE_INFO_KEYS)

    def reset(
        self, seeds: Sequence[int | None] | None = None, mask: np.ndarray | None = None
    ) -> tuple[np.ndarray, FlatInfo]:
        """Reset the sub-envs of ``mask`` (all when None); ``seeds`` one per masked sub-env (or
        None). Returns obs ``(N, obs_dim)`` and flat infos of the *whole* batch (rows outside
        ``mask`` describe the current, un-reset state)."""
        idx = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if seeds is not None and len(seeds) != len(idx):
            raise ValueError(f"expected {len(idx)} seeds (one per reset env), got {len(seeds)}")
        task_seeds = self.episode_seeds(idx, seeds)
        obs, infos = self.task.reset(seeds=task_seeds, mask=mask)
        return np.array(obs[:, 0], dtype=self.obs_dtype), self.flat_infos(infos)

    def reset_rows(
        self, seeds: Sequence[int | None] | None, mask: np.ndarray
    ) -> tuple[np.ndarray, FlatInfo]:
        """:meth:`reset` of the sub-envs of ``mask`` returning their rows only: obs ``(n,
        obs_dim)`` and flat infos of ``(n,)`` arrays (the masked rows of :meth:`reset`'s
        result), at a cost proportional to ``n`` (``task.reset_rows``)."""
        idx = np.flatnonzero(mask)
        if seeds is not None and len(seeds) != len(idx):
            raise ValueError(f"expected {len(idx)} seeds (one per reset env), got {len(seeds)}")
        task_seeds = self.episode_seeds(idx, seeds)
        # every array step() and reset() returned is a copy (the reward terms too): the
        # buffers may be reused
        obs, infos = self.task.reset_rows(task_seeds, mask, reuse_buffers=True, reuse_terms=True)
        return np.array(obs[:, 0], dtype=self.obs_dtype), self.flat_infos(infos)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, FlatInfo]:
        """One task step of every sub-env: obs ``(N, D)``, rewards ``(N,)`` float64,
        terminated, truncated ``(N,)`` bool, flat infos. No reset."""
        obs, rew, term, trunc, infos = self.task.step(self.check_actions(actions))
        return (
            np.array(obs[:, 0], dtype=self.obs_dtype),
            np.array(rew[:, 0], dtype=np.float64),
            np.asarray(term, dtype=bool).copy(),
            np.asarray(trunc, dtype=bool).copy(),
            self.flat_infos(infos),
        )


# ---------------------------------------------------------------------- flat-info helpers
def merge_rows(dst: FlatInfo, src: FlatInfo, mask: np.ndarray) -> FlatInfo:
    """``dst`` with its rows of ``mask`` replaced by ``src``'s (in place)."""
    for k, v in src.items():
        dst[k][mask] = v[mask]
    return dst


def put_rows(dst: FlatInfo, src: FlatInfo, mask: np.ndarray) -> FlatInfo:
    """``dst`` with its rows of ``mask`` (a bool mask, or the increasing indices of its rows)
    replaced by ``src``'s ``(mask.sum(),)`` rows (in place). The rows are written by their
    indices (a few rows of a large batch: no scan of the mask per key)."""
    idx = _indices(mask)
    for k, v in src.items():
        dst[k][idx] = v
    return dst


def select_rows(src: FlatInfo, mask: np.ndarray) -> FlatInfo:
    """Copy of ``src`` with zeros (False) outside ``mask`` (as ``VectorEnv._add_info`` fills):
    fresh zero arrays with the rows of ``mask`` copied in (the values of ``np.where(mask, v,
    0)``)."""
    idx = _indices(mask)
    out: FlatInfo = {}
    for k, v in src.items():
        out[k] = np.zeros_like(v)
        out[k][idx] = v[idx]
    return out


def _indices(mask: np.ndarray) -> np.ndarray:
    """The row indices of a bool ``mask`` (an integer index array as it is)."""
    mask = np.asarray(mask)
    return mask if mask.dtype.kind in "iu" else np.flatnonzero(mask)


def all_true(n: int) -> np.ndarray:
    """A read-only all-true mask ``(n,)``, shared by every key of a full vector info."""
    mask = np.ones(n, dtype=bool)
    mask.flags.writeable = False
    return mask


def to_vector_info(flat: FlatInfo, mask: np.ndarray) -> dict[str, Any]:
    """Gymnasium's vector info dict of flat infos: every key with its ``"_key"`` mask (the same
    ``mask`` object for all keys)."""
    out: dict[str, Any] = dict(flat)
    for k in flat:
        out[f"_{k}"] = mask
    return out


# ---------------------------------------------------------------------- the vector env
class TaskVectorEnv(gym.vector.VectorEnv):
    """A :class:`gymnasium.vector.VectorEnv` over a batched single-agent task (module docstring).

    Args:
        task: a batched task with ``n_agents == 1`` (``PipelineFollowingTask``,
            ``FormationFollowerTask``), ``num_envs`` environments.
        autoreset_mode: ``AutoresetMode`` (or its name/value); default ``NEXT_STEP``.
        render_mode: ``None``, ``"rgb_array"`` or ``"human"`` (sub-env 0 only).
        obs_dtype: ``"float64"`` (default) or ``"float32"``: the observation spaces and the
            returned observations (``final_obs`` included).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        obs_dtype="float64",
    ):
        self.core = BatchedTaskCore(task, obs_dtype)
        self.task = task
        self.options = task.options
        self.num_envs = self.core.num_envs
        self.autoreset_mode = parse_autoreset_mode(autoreset_mode)
        self.render_mode = check_render_mode(render_mode)
        self.metadata = dict(
            type(self).metadata,
            autoreset_mode=self.autoreset_mode,
            render_fps=max(1, round(1.0 / task.dt_s)),
        )
        self.single_observation_space = obs_box(task.obs_low, task.obs_high, self.core.obs_dtype)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(task.act_dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._all_true = all_true(self.num_envs)
        self._renderer = _Env0Renderer(task, self.render_mode)
        self._needs_reset = True

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs, or those of ``options["reset_mask"]`` (bool array ``(N,)``).

        ``seed``: ``None`` (each sub-env draws from its generator), an int ``s`` (sub-env ``i``
        gets ``s + i``) or a sequence of ``N`` ints/None. With a reset mask only the masked
        sub-envs use their seeds; the returned infos' masks are true for them only (values 0
        elsewhere) and the other rows of the observation are their current observation. Other
        ``options`` are ignored (as by the single env).
        """
        N = self.num_envs
        given = check_vector_seed(seed, N, none_entries=True)
        seeds: list[int | None] = [None] * N if given is None else given
        if isinstance(seed, (int, np.integer)):  # an integer seed (check_vector_seed: not bool)
            super().reset(seed=given[0])
        mask = None
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (N,):
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({N},), "
                    f"got dtype {mask.dtype} shape {mask.shape}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one sub-env")
            seeds = [s for s, m in zip(seeds, mask.tolist(), strict=True) if m]
        obs, flat = self.core.reset(seeds, mask)
        if mask is None:
            self._autoreset[:] = False
            infos = to_vector_info(flat, self._all_true)
        else:
            self._autoreset[mask] = False
            infos = to_vector_info(select_rows(flat, mask), mask.copy())
        self._needs_reset = False
        if mask is None or mask[0]:
            self._renderer._render_reset()
            if self.render_mode == "human":
                self._renderer.render()
        return obs, infos

    # ------------------------------------------------------------------ step
    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env with ``actions (N, act_dim)`` in one task call (module docstring:
        autoreset, infos)."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        mode = self.autoreset_mode
        if mode is AutoresetMode.DISABLED and self._autoreset.any():
            bad = np.flatnonzero(self._autoreset)[:8].tolist()
            raise RuntimeError(
                f"autoreset_mode=DISABLED: sub-envs {bad} ended; reset them with "
                "reset(options={'reset_mask': mask}) before stepping"
            )
        obs, rew, term, trunc, flat = self.core.step(actions)
        extra: dict[str, Any] = {}
        reset_mask = None
        if mode is AutoresetMode.NEXT_STEP:
            if self._autoreset.any():
                reset_mask = self._autoreset.copy()
                rew[reset_mask] = 0.0
                term[reset_mask] = False
                trunc[reset_mask] = False
        elif mode is AutoresetMode.SAME_STEP:
            done = term | trunc
            if done.any():
                reset_mask = done
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done).tolist():
                    final_obs[i] = obs[i].copy()
                extra = {
                    "final_obs": final_obs,
                    "_final_obs": done.copy(),
                    "final_info": to_vector_info(select_rows(flat, done), done.copy()),
                    "_final_info": done.copy(),
                }
        if reset_mask is not None:
            r_obs, r_flat = self.core.reset_rows(None, reset_mask)
            idx = np.flatnonzero(reset_mask)
            obs[idx] = r_obs
            put_rows(flat, r_flat, idx)  # coverage 0: a new episode
            if reset_mask[0]:
                self._renderer._render_reset()
        self._autoreset = term | trunc
        if self.render_mode is not None:
            self._renderer._render_track()
        infos = to_vector_info(flat, self._all_true)
        infos.update(extra)
        return obs, rew, term, trunc, infos

    # ------------------------------------------------------------------ misc
    def render(self) -> np.ndarray | None:
        """Frame ``(H, W, 3)`` of sub-env 0 (``"rgb_array"``), ``None`` otherwise."""
        return self._renderer.render()

    def state(self) -> np.ndarray:
        """Global state ``(N, state_dim)`` of the simulated fleets (``BaseTask.state``)."""
        return self.task.state()

    def close_extras(self, **kwargs: Any) -> None:
        self._renderer.close()


def _options_of(cls, options, kwargs: dict[str, Any]):
    if options is None:
        return cls.from_kwargs(**kwargs)
    if kwargs:
        raise TypeError(f"pass either options= or keyword arguments, not both: {sorted(kwargs)}")
    return options


class PipelineFollowingVectorEnv(TaskVectorEnv):
    """``auv_envs/PipelineFollowing-v0`` as a native vector env (module docstring).

    ``PipelineFollowingVectorEnv(num_envs, autoreset_mode=AutoresetMode.NEXT_STEP,
    render_mode=None, options=None, obs_dtype="float64", **kwargs)``; ``kwargs`` are the single
    env's (:class:`~auv_envs.tasks.PipelineFollowingOptions`).
    """

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        options=None,
        obs_dtype="float64",
        **kwargs: Any,
    ):
        from auv_envs.tasks.options import PipelineFollowingOptions
        from auv_envs.tasks.pipeline_following import PipelineFollowingTask

        opts = _options_of(PipelineFollowingOptions, options, kwargs)
        super().__init__(
            PipelineFollowingTask(opts, num_envs=num_envs), autoreset_mode, render_mode, obs_dtype
        )


class FormationFollowerVectorEnv(TaskVectorEnv):
    """``auv_envs/FormationFollower-v0`` as a native vector env (module docstring): one learning
    follower per sub-env, the other vehicles driven by the reference policy, all batched.

    Arguments as :class:`PipelineFollowingVectorEnv`, ``kwargs`` those of
    :class:`~auv_envs.tasks.FormationFollowerOptions`.
    """

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        options=None,
        obs_dtype="float64",
        **kwargs: Any,
    ):
        from auv_envs.tasks.formation_follower import FormationFollowerTask
        from auv_envs.tasks.options import FormationFollowerOptions

        opts = _options_of(FormationFollowerOptions, options, kwargs)
        super().__init__(
            FormationFollowerTask(opts, num_envs=num_envs), autoreset_mode, render_mode, obs_dtype
        )
