"""Stable-Baselines3 ``VecEnv`` over the batched single-AUV tasks (no Dummy/SubprocVecEnv loop).

``venv = make_sb3_vec_env(num_envs, **options)`` (or ``PipelineFollowingVecEnv(num_envs,
**options)``; ``FormationFollowerVecEnv`` for ``FormationFollower-v0``) steps all ``num_envs``
scenarios in one task call. Sub-env ``i`` behaves like ``DummyVecEnv`` over a single
``gymnasium.make(<id>, **options)`` env with the same seed, bit for bit in its observations.

SB3 semantics:

* ``reset()`` returns obs ``(N, obs_dim)`` float64 and fills ``reset_infos``; it uses the seeds
  of the last ``seed(s)`` call (sub-env ``i`` gets ``s + i``; ``seed`` returns that list), which
  apply to that next reset only; without them every sub-env draws its episode seed from its own
  generator (as a single env's ``reset(seed=None)``). Every automatic reset draws the next seed
  from the sub-env's own generator, so sub-env ``i``'s seed sequence depends on its seed only.
* ``step_async(actions)`` / ``step_wait()`` (``step``): actions ``(N, act_dim)`` (checked: shape,
  finite; out-of-range clipped as in the single env); returns ``obs``, ``rewards (N,)`` float32,
  ``dones (N,)`` bool (terminated or truncated) and a list of ``N`` info dicts. A finished
  sub-env is **reset in the same step**: ``obs[i]`` is its reset observation,
  ``reset_infos[i]`` its reset info.
* Info dicts are kept cheap (RL throughput): every step they hold only the scalar keys
  ``info_keys`` (default :data:`DEFAULT_INFO_KEYS`, the SI error metrics of the single env;
  any key of the single env's info may be asked for, e.g. ``"reward_term_cross_track"`` or
  ``"coverage_at_least_1"``; ``()`` for none; values are Python floats and bools).
  When sub-env ``i``'s episode ends, its dict also holds ``"terminal_observation"`` (the last
  observation, float64 copy), ``"TimeLimit.truncated"`` (``truncated and not terminated``; the
  key is present only on that step: SB3 reads it with ``.get(..., False)``), ``"lost"`` (bool)
  and ``"episode": {"r": return, "l": length, "t": seconds since creation}`` as SB3's
  ``Monitor`` writes it (so ``env_is_wrapped(Monitor)`` is ``[True, ...]`` and ep_rew_mean is
  logged without a ``VecMonitor``; wrapping one is harmless).
* There is one batched simulator, not N env objects: ``get_attr(name)`` returns the attribute
  of this VecEnv (or else of its task), repeated once per requested index; ``set_attr`` sets it
  for all sub-envs at once (a subset of indices raises ``ValueError``); ``env_method`` calls the
  method once and repeats its result per index; ``env_is_wrapped`` is ``True`` for SB3's
  ``Monitor`` only.
* ``render()`` returns the frame of sub-env 0 (``render_mode="rgb_array"``); ``close()`` closes
  the renderer.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from auv_envs.envs._common import check_render_mode
from auv_envs.vector.gym_vector import BatchedTaskCore, FlatInfo, _Env0Renderer, _options_of

__all__ = [
    "DEFAULT_INFO_KEYS",
    "FormationFollowerVecEnv",
    "PipelineFollowingVecEnv",
    "TaskVecEnv",
    "make_sb3_vec_env",
]

#: per-step info keys of the SB3 VecEnv (SI units)
DEFAULT_INFO_KEYS = ("cross_track_error", "along_track_error", "heading_error", "depth_error")


class TaskVecEnv(VecEnv):
    """SB3 ``VecEnv`` over a batched single-agent task (module docstring).

    Args:
        task: a batched task with ``n_agents == 1``.
        info_keys: scalar keys of each per-step info dict (see the module docstring).
        render_mode: ``None`` or ``"rgb_array"`` (sub-env 0).
    """

    def __init__(
        self,
        task,
        info_keys: Sequence[str] = DEFAULT_INFO_KEYS,
        render_mode: str | None = None,
    ):
        self.core = BatchedTaskCore(task)
        self.task = task
        self.options = task.options
        self.render_mode = check_render_mode(render_mode)
        self.info_keys = tuple(info_keys)
        obs_space = spaces.Box(task.obs_low, task.obs_high, dtype=np.float64)
        act_space = spaces.Box(-1.0, 1.0, shape=(task.act_dim,), dtype=np.float32)
        super().__init__(self.core.num_envs, obs_space, act_space)
        N = self.num_envs
        self._actions: np.ndarray | None = None
        self._ep_return = np.zeros(N)
        self._ep_length = np.zeros(N, dtype=np.int64)
        self._t0 = time.time()
        self._renderer = _Env0Renderer(task, self.render_mode)
        self._keys_checked = False

    # ------------------------------------------------------------------ helpers
    def _check_keys(self, flat: FlatInfo) -> None:
        if self._keys_checked:
            return
        unknown = [k for k in self.info_keys if k not in flat]
        if unknown:
            raise ValueError(
                f"info_keys {unknown} are not info keys of this env; available: {sorted(flat)}"
            )
        self._keys_checked = True

    def _info_dicts(self, flat: FlatInfo, idx: np.ndarray | None = None) -> list[dict[str, Any]]:
        """Per-env dicts with the ``info_keys`` values of ``flat`` (rows ``idx``; all if None).

        Built column by column from ``tolist()`` (Python floats/bools only), so the dicts hold
        no containers and are not tracked by the cyclic garbage collector: a list of thousands
        of them does not trigger full collections."""
        keys = self.info_keys
        n = self.num_envs if idx is None else len(idx)
        if not keys:
            return [{} for _ in range(n)]
        cols = [(flat[k] if idx is None else flat[k][idx]).tolist() for k in keys]
        k0 = keys[0]
        dicts = [{k0: v} for v in cols[0]]
        for k, col in zip(keys[1:], cols[1:], strict=True):
            for d, v in zip(dicts, col, strict=True):
                d[k] = v
        return dicts

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every sub-env (seeds of the last :meth:`seed` call, else drawn); see module."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, flat = self.core.reset(seeds)
        self._check_keys(flat)
        self.reset_infos = self._info_dicts(flat)
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self._reset_seeds()
        self._reset_options()
        self._renderer._render_reset()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step all sub-envs in one task call; reset the finished ones in the same step."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async(actions)")
        actions, self._actions = self._actions, None
        obs, rew, term, trunc, flat = self.core.step(actions)
        self._check_keys(flat)
        infos = self._info_dicts(flat)
        self._ep_return += rew
        self._ep_length += 1
        done = term | trunc
        if done.any():
            idx = np.flatnonzero(done)
            r_obs, r_flat = self.core.reset_rows(None, done)
            now = round(time.time() - self._t0, 6)
            reset_rows = self._info_dicts(r_flat, np.arange(len(idx)))
            lost = flat["lost"]
            for j, i in enumerate(idx.tolist()):
                info = infos[i]
                info["terminal_observation"] = obs[i].copy()
                info["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                info["lost"] = bool(lost[i])
                info["episode"] = {
                    "r": float(self._ep_return[i]),
                    "l": int(self._ep_length[i]),
                    "t": now,
                }
                self.reset_infos[i] = reset_rows[j]
            obs[done] = r_obs
            self._ep_return[done] = 0.0
            self._ep_length[done] = 0
            if done[0]:
                self._renderer._render_reset()
        if self.render_mode is not None:
            self._renderer._render_track()
        return obs, rew.astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds ``seed + i`` for sub-env ``i`` at the next :meth:`reset` (returned as a list)."""
        return super().seed(seed)

    def close(self) -> None:
        self._renderer.close()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """Frame of sub-env 0 (``render_mode="rgb_array"``; ``mode`` must match it if given)."""
        if mode is not None and mode != self.render_mode:
            raise ValueError(f"render mode {mode!r} differs from render_mode={self.render_mode!r}")
        return self._renderer.render()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Frame of sub-env 0, ``None`` for the others (only sub-env 0 is drawn)."""
        return [self._renderer.render()] + [None] * (self.num_envs - 1)

    # ------------------------------------------------------------------ attributes
    def _target(self, name: str) -> Any:
        if hasattr(self, name):
            return self
        if hasattr(self.task, name):
            return self.task
        raise AttributeError(f"neither {type(self).__name__} nor its task has {name!r}")

    def _count(self, indices: VecEnvIndices) -> int:
        idx = list(self._get_indices(indices))
        bad = [i for i in idx if not 0 <= int(i) < self.num_envs]
        if bad:
            raise IndexError(f"env indices {bad} out of range for num_envs={self.num_envs}")
        return len(idx)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of this VecEnv (else of its task), once per requested index."""
        n = self._count(indices)
        return [getattr(self._target(attr_name), attr_name)] * n

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute for all sub-envs at once (one batched simulator)."""
        idx = sorted(set(int(i) for i in self._get_indices(indices)))
        if idx != list(range(self.num_envs)):
            raise ValueError(
                "set_attr: the sub-envs share one batched simulator; set attributes for all "
                f"indices (None), not {idx}"
            )
        try:
            target = self._target(attr_name)
        except AttributeError:
            target = self
        setattr(target, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call the method of this VecEnv (else of its task) once; its result once per index."""
        n = self._count(indices)
        method = getattr(self._target(method_name), method_name)
        return [method(*method_args, **method_kwargs)] * n

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """``True`` for SB3's ``Monitor`` (episode stats are built in), ``False`` otherwise."""
        return [wrapper_class is Monitor] * self._count(indices)


class PipelineFollowingVecEnv(TaskVecEnv):
    """SB3 VecEnv of ``auv_envs/PipelineFollowing-v0`` (module docstring).

    ``PipelineFollowingVecEnv(num_envs, info_keys=DEFAULT_INFO_KEYS, render_mode=None,
    options=None, **kwargs)``; ``kwargs`` as the single env's
    (:class:`~auv_envs.tasks.PipelineFollowingOptions`).
    """

    def __init__(
        self,
        num_envs: int = 1,
        info_keys: Sequence[str] = DEFAULT_INFO_KEYS,
        render_mode: str | None = None,
        options=None,
        **kwargs: Any,
    ):
        from auv_envs.tasks.options import PipelineFollowingOptions
        from auv_envs.tasks.pipeline_following import PipelineFollowingTask

        opts = _options_of(PipelineFollowingOptions, options, kwargs)
        super().__init__(PipelineFollowingTask(opts, num_envs=num_envs), info_keys, render_mode)


class FormationFollowerVecEnv(TaskVecEnv):
    """SB3 VecEnv of ``auv_envs/FormationFollower-v0`` (one learning follower per sub-env);
    arguments as :class:`PipelineFollowingVecEnv` with FormationFollower's keywords."""

    def __init__(
        self,
        num_envs: int = 1,
        info_keys: Sequence[str] = DEFAULT_INFO_KEYS + ("formation_error",),
        render_mode: str | None = None,
        options=None,
        **kwargs: Any,
    ):
        from auv_envs.tasks.formation_follower import FormationFollowerTask
        from auv_envs.tasks.options import FormationFollowerOptions

        opts = _options_of(FormationFollowerOptions, options, kwargs)
        super().__init__(FormationFollowerTask(opts, num_envs=num_envs), info_keys, render_mode)


_BY_ID = {
    "auv_envs/PipelineFollowing-v0": PipelineFollowingVecEnv,
    "auv_envs/FormationFollower-v0": FormationFollowerVecEnv,
}


def make_sb3_vec_env(
    num_envs: int, env_id: str = "auv_envs/PipelineFollowing-v0", **options: Any
) -> TaskVecEnv:
    """The SB3 VecEnv of ``env_id`` with ``num_envs`` sub-envs; ``options`` are the env's
    keyword arguments (plus ``info_keys``, ``render_mode``)."""
    if env_id not in _BY_ID:
        raise ValueError(f"env_id must be one of {sorted(_BY_ID)}, got {env_id!r}")
    return _BY_ID[env_id](num_envs, **options)
