"""Gymnasium adapter over a batched task with ``num_envs = 1`` (no physics, no reward logic)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from auv_envs.envs._common import (
    RENDER_MODES,
    RenderMixin,
    check_obs_dtype,
    check_render_mode,
    check_seed,
    draw_seed,
    infos_per_agent,
    obs_box,
)
from auv_envs.tasks.actions import as_float_array
from auv_envs.tasks.base import BaseTask

#: the render modes ``gymnasium.make`` accepts: the env's own, and ``"rgb_array_list"``
#: (Gymnasium's ``RenderCollection`` over ``"rgb_array"``)
MAKE_RENDER_MODES = (*RENDER_MODES, "rgb_array_list")


def make_task_env(cls, render_mode: str | None = None, **kwargs) -> gym.Env:
    """``gymnasium.make``'s entry point of the env class ``cls``.

    ``render_mode`` is checked here, before the env is built: registered with the class
    itself, ``gymnasium.make`` would look the mode up in the class's metadata first and fail
    inside its own code on a non-string (``AttributeError: 'int' object has no attribute
    'endswith'``). A plain function has no metadata, so ``make`` passes the mode on unread;
    ``"rgb_array_list"`` is then served here (``RenderCollection`` over ``"rgb_array"``), as
    ``make`` would."""
    if render_mode is not None and (
        not isinstance(render_mode, str) or render_mode not in MAKE_RENDER_MODES
    ):
        raise ValueError(
            f"render_mode must be None or one of {MAKE_RENDER_MODES}, got {render_mode!r}"
        )
    if render_mode == "rgb_array_list":
        from gymnasium.wrappers import RenderCollection

        return RenderCollection(cls(render_mode="rgb_array", **kwargs))
    return cls(render_mode=render_mode, **kwargs)


class TaskEnv(RenderMixin, gym.Env):
    """A single-agent Gymnasium env over ``task`` (its agent 0 of env 0).

    ``obs_dtype``: ``"float64"`` (default, the simulator's values as they are) or ``"float32"``
    (the observation space and every returned observation in float32, cast once here)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, task, render_mode: str | None = None, obs_dtype="float64"):
        self.render_mode = check_render_mode(render_mode)
        self.obs_dtype = check_obs_dtype(obs_dtype)
        self._cast = self.obs_dtype != np.float64
        self.task = task
        if isinstance(task, BaseTask):  # the per-agent infos read task.last_terms
            task.reward_term_infos = False
        self.options = task.options
        self.task_agent_names = getattr(task, "inner", task).agent_names
        self.observation_space = obs_box(task.obs_low, task.obs_high, self.obs_dtype)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(task.act_dim,), dtype=np.float32)
        self.metadata = dict(
            self.metadata,
            render_fps=max(1, round(1.0 / task.dt_s)) if hasattr(task, "dt_s") else 10,
        )
        self._act_shape = (task.act_dim,)
        self._names = task.agent_names
        self._indices = (0,)
        self._done = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset; ``seed`` goes to the simulator's stream, ``None`` draws the next seed from
        ``self.np_random`` (deterministic after a seeded reset). ``options`` is unused."""
        if seed is not None:
            seed = check_seed(seed)
        super().reset(seed=seed)
        task_seed = seed if seed is not None else draw_seed(self.np_random)
        obs, infos = self.task.reset(seeds=np.array([task_seed]))
        self._done = False
        self._render_reset()
        if self.render_mode == "human":
            self.render()
        info = infos_per_agent(
            infos, self.task.term_names, self.task.last_terms, self._names, self._indices
        )[self._names[0]]
        return self._obs(obs[0, 0]), info

    def step(self, action):
        """One step; after a step that ended the episode (terminated or truncated) every
        further step raises ``RuntimeError`` until :meth:`reset`, as the PettingZoo env does
        (the task itself would go on simulating a finished episode)."""
        if self._done:
            raise RuntimeError(
                "step() called on a finished episode (terminated or truncated): call reset()"
            )
        a = as_float_array(action, "action")
        if a.shape != self._act_shape:
            raise ValueError(f"action must have shape {self._act_shape}, got {a.shape}")
        obs, rewards, terminated, truncated, infos = self.task.step(a[None, None])
        info = infos_per_agent(
            infos, self.task.term_names, self.task.last_terms, self._names, self._indices,
            block=getattr(self.task, "last_info_block", None),
        )[self._names[0]]  # fmt: skip
        self._render_track()
        term, trunc = bool(terminated[0]), bool(truncated[0])
        self._done = term or trunc
        return self._obs(obs[0, 0]), float(rewards[0, 0]), term, trunc, info

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return obs.astype(self.obs_dtype) if self._cast else obs

    def state(self) -> np.ndarray:
        """Global state of the (whole) simulated fleet, see ``BaseTask.state``."""
        return self.task.state()[0]
