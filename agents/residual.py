"""Residual policies: the analytic controller's action plus a bounded learned correction.

The action applied to the env is ``a = clip(a_analytic + residual_scale * a_learned, -1, 1)``
(normalised actions, every component, the transmit gate and message included), with
``a_analytic`` from :class:`agents.AnalyticCore` (speed law ``variant``, path-following law
``path_variant``) and ``a_learned`` in ``[-1, 1]`` from the learner. ``residual_scale`` (default
:data:`DEFAULT_SCALE` = 0.2, accepted ``(0, 2]``) bounds the correction to that fraction of the
action range: the learner can improve the analytic law but not fly something else, and a zero
correction is exactly the analytic law (same floats).

The learner's observation is the env's observation, unchanged (the analytic action is not
appended: it is a function of that observation and, for ``path_variant="current_aware"``, of the
law's integral current estimate, which the learner does not see).

* :class:`ResidualSpec`: the settings, read from a config's ``env.options.residual`` mapping
  (``scale``, ``variant``, ``path_variant``);
* :class:`ResidualAnalytic`: the analytic part for a group of agents of a task, batched
  ``(E, K, obs_dim) -> (E, K, act_dim)``, with ``reset(envs=mask)`` for the current estimates;
* :class:`ResidualVecEnv`: an SB3 ``VecEnvWrapper`` that trains the correction: it takes
  ``a_learned`` per slot, adds the analytic action of the slot's last observation, steps the
  env and, after the step, clears the current estimates of the sub-envs whose episode ended (SB3
  auto-resets them within the step: their returned observation is a new episode's). Slots are
  one vehicle per sub-env (``PipelineFollowing-v0``) or the followers of
  :class:`auv_envs.vector.FormationSB3VecEnv`, ``n_group`` consecutive slots per scenario.

Importing this module imports neither torch nor stable_baselines3 (the wrapper class is built
on first use).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from auv_envs.control import PATH_VARIANTS, VARIANTS, PathFollowingGains
from auv_envs.control.analytic import AnalyticCore, mission_speed_source, pipeline_index_source

__all__ = [
    "DEFAULT_SCALE",
    "ResidualAnalytic",
    "ResidualSpec",
    "compose",
    "make_residual_vec_env",
]

#: default bound of the learned correction, as a fraction of the normalised action range
DEFAULT_SCALE = 0.2
MAX_SCALE = 2.0
_SPEC_KEYS = ("scale", "variant", "path_variant", "path_gains", "k_v")


@dataclass(frozen=True)
class ResidualSpec:
    """The residual composition: ``clip(a_analytic + scale * a_learned, -1, 1)``.

    Args:
        scale: ``residual_scale``, in ``(0, 2]`` (0.2: the correction moves each normalised
            action component by at most 0.2, a tenth of its range).
        variant: the analytic speed law, ``"paper"`` or ``"feedforward"``.
        path_variant: the analytic path-following law, ``"paper"`` or ``"current_aware"``.
        path_gains: the analytic law's path-following gains (a mapping of
            :class:`auv_envs.control.PathFollowingGains` fields but ``k1``, which is the env's
            ``virtual_target_gain``), e.g. the tuned ones of
            ``baselines/configs/tuned/analytic.yaml``; None: the paper's.
        k_v: the followers' speed-adaptation gain (m/s); None: the paper's.
    """

    scale: float = DEFAULT_SCALE
    variant: str = "feedforward"
    path_variant: str = "paper"
    path_gains: Mapping[str, float] | None = None
    k_v: float | None = None

    def __post_init__(self) -> None:
        s = self.scale
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not 0 < s <= MAX_SCALE:
            raise ValueError(f"residual.scale must be a number in (0, {MAX_SCALE}], got {s!r}")
        if self.variant not in VARIANTS:
            raise ValueError(f"residual.variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.path_variant not in PATH_VARIANTS:
            raise ValueError(
                f"residual.path_variant must be one of {PATH_VARIANTS}, got {self.path_variant!r}"
            )
        if self.path_gains is not None:
            if not isinstance(self.path_gains, Mapping):
                raise ValueError(
                    f"residual.path_gains must be a mapping of gains, got {self.path_gains!r}"
                )
            names = {f.name for f in dataclasses.fields(PathFollowingGains)} - {"k1"}
            bad = sorted(set(self.path_gains) - names)
            if bad:
                raise ValueError(
                    f"residual.path_gains: unknown gain(s) {bad}; accepted: {sorted(names)} "
                    "(k1 is the env's virtual_target_gain)"
                )
            PathFollowingGains(**self.path_gains)  # range checks, naming the gain
            object.__setattr__(
                self, "path_gains", {k: float(v) for k, v in self.path_gains.items()}
            )
        if self.k_v is not None:
            k = self.k_v
            if isinstance(k, bool) or not isinstance(k, (int, float)) or not 0 < k < 1e3:
                raise ValueError(f"residual.k_v must be a number in (0, 1000) m/s, got {k!r}")

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any] | None) -> ResidualSpec:
        """The spec of a config's ``env.options.residual`` (None or ``{}``: the defaults)."""
        if raw is None:
            return cls()
        if not isinstance(raw, Mapping):
            raise ValueError(f"env.options.residual must be a mapping, got {raw!r}")
        bad = sorted(set(raw) - set(_SPEC_KEYS))
        if bad:
            raise ValueError(
                f"env.options.residual: unknown key(s) {bad}; accepted: {list(_SPEC_KEYS)}"
            )
        return cls(**dict(raw))

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "scale": float(self.scale),
            "variant": self.variant,
            "path_variant": self.path_variant,
        }
        if self.path_gains is not None:
            out["path_gains"] = dict(self.path_gains)
        if self.k_v is not None:
            out["k_v"] = float(self.k_v)
        return out

    def gains_for(self, task) -> dict[str, Any]:
        """``path_gains`` / ``k_v`` keyword arguments of :class:`AnalyticCore` on ``task``:
        ``k1`` set to the simulator's ``virtual_target_gain`` and ``v_max`` raised to the
        mission's speed limit where that is higher (as ``baselines.tune`` does for the tuned
        baselines); empty for the paper's gains."""
        kw: dict[str, Any] = {}
        if self.path_gains is not None:
            from auv_envs.control.analytic import mission_speed_limit
            from auv_envs.core.pipelines import make_pipeline

            sim = task.options.sim
            g = PathFollowingGains(**{**self.path_gains, "k1": float(sim.virtual_target_gain)})
            spec = sim.pipeline if sim.pipelines is None else sim.pipelines[0]
            limit = mission_speed_limit(task.options, make_pipeline(spec, sim.table_spacing_m))
            kw["path_gains"] = dataclasses.replace(g, v_max=max(g.v_max, limit))
        if self.k_v is not None:
            kw["k_v"] = float(self.k_v)
        return kw


def compose(analytic: np.ndarray, learned: np.ndarray, scale: float) -> np.ndarray:
    """``clip(analytic + scale * learned, -1, 1)`` (float64); ``learned`` is clipped to
    ``[-1, 1]`` first, so the correction is at most ``scale`` per component."""
    learned = np.clip(np.asarray(learned, dtype=np.float64), -1.0, 1.0)
    return np.clip(np.asarray(analytic, dtype=np.float64) + scale * learned, -1.0, 1.0)


def _inner_task(env) -> Any:
    """The batched task behind ``env`` (Gym env, SB3 VecEnv / wrapper, FormationSB3VecEnv,
    PettingZoo env, FormationVectorEnv or a task), the formation task for FormationFollower."""
    base = getattr(env, "unwrapped", env)
    for _ in range(8):
        if hasattr(base, "layout") and hasattr(base, "options"):
            break
        if getattr(base, "task", None) is not None:
            base = base.task
        elif hasattr(base, "vector_env"):
            base = base.vector_env
        elif hasattr(base, "venv"):
            base = base.venv
        else:
            raise TypeError(f"no auv_envs task behind {env!r}")
    return getattr(base, "inner", base)


class ResidualAnalytic:
    """The analytic part of a residual policy for agents ``agents`` of ``env``'s task.

    ``act(obs (E, K, obs_dim))`` -> ``(E, K, act_dim)`` with ``K = len(agents)``; stateful for
    ``path_variant="current_aware"`` (one current estimate per env and agent): ``reset()`` clears
    all, ``reset(envs=mask)`` those of the envs whose next observation starts an episode.
    """

    def __init__(self, env, agents, spec: ResidualSpec):
        task = _inner_task(env)
        self.spec = spec
        self.agents = np.asarray(agents, dtype=np.intp).reshape(-1)
        self.core = AnalyticCore(
            task.options,
            task.layout,
            task.action_map,
            spec.variant,
            path_variant=spec.path_variant,
            leader_speed_source=mission_speed_source(task),
            pipeline_index_source=pipeline_index_source(task),
            **spec.gains_for(task),
        )

    def act(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """Analytic actions of ``agents`` (default: :attr:`agents`) for ``obs (E, K, D)``."""
        who = self.agents if agents is None else np.asarray(agents, dtype=np.intp)
        return self.core.act(np.asarray(obs, dtype=np.float64), who)

    def reset(self, envs: np.ndarray | None = None) -> None:
        self.core.reset(envs)

    def apply(
        self, obs: np.ndarray, learned: np.ndarray, agents: np.ndarray | None = None
    ) -> np.ndarray:
        """``compose(act(obs, agents), learned, scale)`` for ``obs (E, K, D)``, ``learned
        (E, K, A)``."""
        return compose(self.act(obs, agents), learned, self.spec.scale)


_WRAPPER: type | None = None


def _wrapper_class() -> type:
    """:class:`ResidualVecEnv`, built on first use (SB3 imported lazily)."""
    global _WRAPPER
    if _WRAPPER is not None:
        return _WRAPPER
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ResidualVecEnv(VecEnvWrapper):
        """SB3 VecEnv whose actions are the learned corrections (see the module docstring).

        Args:
            venv: the VecEnv of the env kind (slots in groups of ``n_group`` per scenario).
            analytic: the analytic part for the ``n_group`` agents of each scenario.
            n_group: slots per scenario (1: one vehicle per sub-env; the followers of a
                ``FormationSB3VecEnv``: its ``n_learned``).
        """

        def __init__(self, venv, analytic: ResidualAnalytic, n_group: int = 1):
            super().__init__(venv)
            if venv.num_envs % n_group:
                raise ValueError(f"n_group must divide num_envs {venv.num_envs}, got {n_group}")
            self.analytic = analytic
            self.n_group = int(n_group)
            self.residual_scale = float(analytic.spec.scale)
            self._obs: np.ndarray | None = None
            #: the composed actions of the last step (num_envs, act_dim), for inspection
            self.last_actions: np.ndarray | None = None

        def _grouped(self, a: np.ndarray) -> np.ndarray:
            return np.asarray(a, dtype=np.float64).reshape(-1, self.n_group, a.shape[-1])

        def reset(self):
            obs = self.venv.reset()
            self.analytic.reset()
            self._obs = np.asarray(obs, dtype=np.float64)
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            if self._obs is None:
                raise RuntimeError("step() called before reset()")
            learned = self._grouped(np.asarray(actions))
            act = self.analytic.apply(self._grouped(self._obs), learned)
            self.last_actions = act.reshape(self.num_envs, -1)
            self.venv.step_async(self.last_actions)

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self._obs = np.asarray(obs, dtype=np.float64)
            done_groups = np.asarray(dones, dtype=bool).reshape(-1, self.n_group).any(axis=1)
            if done_groups.any():  # auto-reset: these observations start new episodes
                self.analytic.reset(envs=done_groups)
            return obs, rewards, dones, infos

    _WRAPPER = ResidualVecEnv
    return ResidualVecEnv


def make_residual_vec_env(venv, spec: ResidualSpec):
    """Wrap the SB3 VecEnv ``venv`` (a ``PipelineFollowing-v0`` VecEnv or a
    ``FormationSB3VecEnv`` with ``learn_leader=False``, possibly under ``VecMonitor``) so that
    its actions are the learned corrections of ``spec``'s residual policy."""
    inner = venv
    while not hasattr(inner, "learned_agents") and hasattr(inner, "venv"):
        inner = inner.venv
    if hasattr(inner, "learned_agents"):  # FormationSB3VecEnv: the followers' slots
        agents, n_group = inner.learned_agents, int(inner.n_learned)
    else:
        task = getattr(inner, "task", None)
        agents, n_group = np.asarray(getattr(task, "agent_indices", [0])), 1
    analytic = ResidualAnalytic(venv, agents, spec)
    return _wrapper_class()(venv, analytic, n_group)
