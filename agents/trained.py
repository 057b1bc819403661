"""A policy trained by ``train.train_sb3``, with the interface of :class:`agents.AnalyticPolicy`.

``policy = TrainedPolicy.load(run_dir_or_model_zip, env, device="cpu")`` reads ``model.zip``
and the ``config.yaml`` saved next to it (the env kind, the algorithm, the analytic roles), then
``policy.reset(seed=...)`` and ``actions = policy.act(observations)``, deterministic:

* Gymnasium env (``PipelineFollowing-v0``, ``FormationFollower-v0``, wrapped or not):
  ``obs (obs_dim,)`` -> ``action (act_dim,)``, or a batch ``(N, obs_dim)`` -> ``(N, act_dim)``;
* SB3 ``VecEnv`` / Gymnasium ``VectorEnv`` of those (or ``FormationSB3VecEnv``, whose slots are
  followers): ``(num_envs, obs_dim)`` -> ``(num_envs, act_dim)``;
* PettingZoo ``formation_v0`` (parallel or AEC): ``{agent: obs}`` -> ``{agent: action}``. The
  model drives the agents it was trained for and :class:`agents.AnalyticPolicy` the others: a
  ``formation_shared`` model (parameter sharing over followers) every follower, the leader then
  flying the analytic law (``env.leader_variant`` of the config); a ``formation_follower`` model
  its learner (``env.options.learner``, default 1), the other vehicles flying the analytic law
  of its ``reference_variant`` (default ``"feedforward"``), as in training;
* a batched task of :mod:`auv_envs.tasks` or a ``FormationVectorEnv``: ``(E, V, obs_dim)`` ->
  ``(E, V, act_dim)``, agents routed as for PettingZoo.

A model trained with ``normalize_observation: true`` standardises its observations with the
``VecNormalize`` statistics saved beside it (``vecnormalize.pkl`` beside ``model.zip``,
``best_vecnormalize.pkl`` beside ``best_model.zip``); :meth:`TrainedPolicy.load` reads them.

The env's per-agent observation and action spaces must equal the model's (shape and bounds):
otherwise ``ValueError`` names the differing observation components (e.g. a model trained at
the kinematic level on a ``vehicle_model="dynamic"`` env, or a single-vehicle model on the
formation). Actions are float64, within ``[-1, 1]``.

Residual models (env kinds ``pipeline_residual``, ``formation_residual``; :mod:`agents.residual`)
act as ``clip(a_analytic + scale * a_model, -1, 1)`` for the agents the model drives, the
analytic part rebuilt from the saved ``env.options.residual`` (``scale``, ``variant``,
``path_variant``); routed like ``pipeline`` / ``formation_shared`` models. With
``path_variant="current_aware"`` the analytic part keeps one current estimate per env and agent:
``policy.reset()`` clears them; on a vector env that auto-resets, call
``policy.reset(envs=dones)`` after each step (SB3 ``VecEnv``: the dones just returned; for
``FormationSB3VecEnv`` one flag per slot or per scenario).

A ``leader_gate`` model (:mod:`agents.learned_gate`) loads as a
:class:`agents.learned_gate.LearnedGatePolicy`: the analytic law with the learned transmit gate.

``TrainedPolicy.load(NAME, env)`` with a bare name (letters, digits, ``_ . -``; not an existing
path) loads the shipped model ``agents/pretrained/NAME/`` (:func:`pretrained_names` lists them;
layout: ``agents/pretrained/README.md``); a shipped MAPPO fleet's name (registry ``algo: MAPPO``)
loads as :class:`agents.mappo_policy.MAPPOPolicy`, as its run folder does.

Importing this module imports neither torch nor stable_baselines3; :meth:`TrainedPolicy.load`
does.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from agents.learned_common import (
    _task_of,
    deterministic_actions,
    load_obs_normalizer,
    obs_normalizer_for,
    obs_stats_path,
)
from agents.shipped import (  # the shipped models' index (re-exported here)
    MODEL_FILES,
    PRETRAINED_DIR,
    pretrained_names,
    resolve_name,
    shipped_model_file,
    withdrawn_models,
)
from auv_envs.yaml_io import safe_load

__all__ = [
    "MODEL_FILES",
    "PRETRAINED_DIR",
    "TrainedPolicy",
    "deterministic_actions",
    "load_obs_normalizer",
    "obs_normalizer_for",
    "obs_stats_path",
    "observation_options_of",
    "policy_of",
    "pretrained_names",
    "resolve_name",
    "resolve_run_paths",
    "shipped_model_file",
    "withdrawn_models",
]

_DEFAULT_REFERENCE = "feedforward"  # FormationFollowerOptions.reference_variant
#: env kinds of a model and the kind whose agents it drives
_KIND_BASE = {
    "pipeline": "pipeline",
    "formation_follower": "formation_follower",
    "formation_shared": "formation_shared",
    "pipeline_residual": "pipeline",
    "formation_residual": "formation_shared",
}


def resolve_run_paths(path: str | Path) -> tuple[Path, Path]:
    """``(model.zip, config.yaml)`` of a run folder, of a model file (config next to it) or of
    a shipped model's bare name (``agents/pretrained/NAME/``)."""
    p = resolve_name(path)
    model = p / "model.zip" if p.is_dir() else p
    if not model.is_file() and model.suffix != ".zip":
        model = model.with_suffix(".zip")
    if not model.is_file():
        raise FileNotFoundError(f"no trained model at {p} (expected a run folder or model.zip)")
    config = model.parent / "config.yaml"
    if not config.is_file():
        raise FileNotFoundError(
            f"no config.yaml next to {model}: TrainedPolicy needs the training config to know "
            "the env kind and the analytic roles"
        )
    return model, config


def _same_option(a: Any, b: Any) -> bool:
    """Whether two observation option values are the same (numbers and sequences by value)."""
    if a is None or b is None or isinstance(a, str) or isinstance(b, str):
        return a == b
    return bool(np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float)))


def policy_of(model, env, config: dict[str, Any], obs_normalizer: Any = None):
    """The policy of a trained ``model`` of training ``config`` on ``env``: a
    :class:`TrainedPolicy`, or for a ``leader_gate`` model a
    :class:`agents.learned_gate.LearnedGatePolicy` (the analytic law with the learned gate).
    ``obs_normalizer``: the observation statistics of a saved model (a live one uses its
    training env's)."""
    if (config.get("env") or {}).get("kind") == "leader_gate":
        from agents.learned_gate import LearnedGatePolicy

        return LearnedGatePolicy(model, env, config, obs_normalizer)
    return TrainedPolicy(model, env, config, obs_normalizer)


def observation_options_of(config_or_run: dict[str, Any] | str | Path) -> dict[str, Any]:
    """The observation-only env options (:data:`auv_envs.tasks.options.OBSERVATION_OPTIONS`) a
    model was trained with, from its training config or its run folder / model file / shipped
    name: ``gym.make(ID, **observation_options_of("ppo_pipeline"))`` builds an env it fits."""
    from auv_envs.tasks.options import OBSERVATION_OPTIONS

    config = config_or_run
    if not isinstance(config, dict):
        _, path = resolve_run_paths(config_or_run)
        config = safe_load(path.read_text()) or {}
    options = (config.get("env") or {}).get("options") or {}
    return {k: options[k] for k in OBSERVATION_OPTIONS if k in options}


def policy_options_of(config_or_run: dict[str, Any] | str | Path) -> dict[str, Any]:
    """The env options a model flies with on any scenario: its observation options
    (:func:`observation_options_of`) and, for the follower env kinds, whether its followers'
    transmit gates are obeyed (``follower_transmit``, the kind's default
    :data:`auv_envs.tasks.options.FOLLOWER_KIND_DEFAULTS` when its config does not say:
    masked), so that a benchmark scenario flies a model's followers as it was trained."""
    from auv_envs.tasks.options import FOLLOWER_KIND_DEFAULTS

    config = config_or_run
    if not isinstance(config, dict):
        _, path = resolve_run_paths(config_or_run)
        config = safe_load(path.read_text()) or {}
    out = observation_options_of(config)
    env = config.get("env") or {}
    follower_kind = _KIND_BASE.get(env.get("kind")) in ("formation_follower", "formation_shared")
    defaults = FOLLOWER_KIND_DEFAULTS if follower_kind else {}
    options = env.get("options") or {}
    out.update({k: options.get(k, v) for k, v in defaults.items()})
    return out


def _is_pettingzoo(env) -> bool:
    import gymnasium

    base = getattr(env, "unwrapped", env)
    return hasattr(base, "possible_agents") and not isinstance(base, gymnasium.Env)


def _is_vector(env) -> bool:
    import gymnasium

    if isinstance(env, gymnasium.vector.VectorEnv):
        return True
    return hasattr(env, "step_async") and hasattr(env, "num_envs")  # SB3 VecEnv


def check_model_spaces(
    who: str, model_obs, model_act, env_obs, env_act, names=None, where: str = "", hint: str = ""
) -> None:
    """Raise ``ValueError`` when a trained model's observation or action space does not fit the
    env's: shapes first, then the observation bounds (naming the components by ``names``, the
    observation layout's names, when given). ``where`` adds e.g. `` for follower_1``; ``hint``
    ends an observation mismatch's message."""
    if tuple(model_obs.shape) != tuple(env_obs.shape):
        raise ValueError(
            f"observation space mismatch: {who} expects observations of shape "
            f"{tuple(model_obs.shape)}, the env gives {tuple(env_obs.shape)}{where} (different "
            f"env kind, fleet size, curvature preview or fine error features?){hint}"
        )
    if tuple(model_act.shape) != tuple(env_act.shape):
        raise ValueError(
            f"action space mismatch: {who} outputs actions of shape {tuple(model_act.shape)}, "
            f"the env takes {tuple(env_act.shape)}{where} (different vehicle_model, "
            "transmit_gate or message_mode?)"
        )
    bad = np.flatnonzero(
        (np.asarray(model_obs.low) != np.asarray(env_obs.low))
        | (np.asarray(model_obs.high) != np.asarray(env_obs.high))
    )
    if bad.size:
        which = [names[i] if names else int(i) for i in bad]
        raise ValueError(
            f"observation space mismatch: the bounds of components {which} differ between "
            f"{who} and the env{where} (different lost_distance_m or arc_scale_m?){hint}"
        )


class TrainedPolicy:
    """A trained SB3 model acting in an auv_envs environment (see the module docstring).

    Build with :meth:`load`; or directly from a live ``model`` and the training ``config`` dict
    (``train.config.resolve_config``), as the training program does for its evaluations.
    """

    def __init__(self, model, env, config: dict[str, Any], obs_normalizer: Any = None):
        import gymnasium

        self.model = model
        self.config = config
        #: SB3 VecNormalize statistics of a model trained on normalised observations
        self.obs_normalizer = obs_normalizer_for(model, config, obs_normalizer)
        env_cfg = config.get("env") or {}
        self.kind = env_cfg.get("kind")
        if self.kind not in _KIND_BASE:
            raise ValueError(
                f"config env.kind must name a trained env kind ({list(_KIND_BASE)}), "
                f"got {self.kind!r}"
            )
        #: the kind whose agents the model drives (a residual kind: the one it wraps)
        self.base_kind = _KIND_BASE[self.kind]
        self.algo = (config.get("algo") or {}).get("name")
        self.seed: int | None = None
        self._analytic = None
        options = dict(env_cfg.get("options") or {})
        residual = options.pop("residual", None)
        self._task = _task_of(env)
        if _is_pettingzoo(env):
            self._mode = "dict"
            self._names = tuple(getattr(env, "unwrapped", env).possible_agents)
        elif _is_vector(env):
            self._mode, self._names = "vector", ()
        elif isinstance(getattr(env, "unwrapped", env), gymnasium.Env):
            self._mode, self._names = "single", ()
        elif hasattr(env, "agent_names") and hasattr(self._task, "layout"):
            self._mode, self._names = "batch", tuple(env.agent_names)
        else:
            raise TypeError(f"TrainedPolicy needs an auv_envs environment or task, got {env!r}")
        #: the vehicle the model was trained on (its commands), ``(vehicle_model, actuation)``
        base_sim = options.get("sim")  # a SimConfig (or its dict) that options may start from
        if isinstance(base_sim, dict):
            base_sim = SimpleNamespace(**base_sim)
        self.vehicle = (
            options.get("vehicle_model", getattr(base_sim, "vehicle_model", "kinematic")),
            options.get("actuation", getattr(base_sim, "actuation", "full")),
        )
        self._mine = self._model_agents(options)
        if self._mode in ("dict", "batch") and len(self._mine) < len(self._names):
            from agents.analytic_policy import AnalyticPolicy

            variant = (
                env_cfg.get("leader_variant", "paper")
                if self.base_kind == "formation_shared"
                else options.get("reference_variant", _DEFAULT_REFERENCE)
            )
            self._analytic = AnalyticPolicy(env, variant=variant)
        self._check_spaces(env)
        #: the analytic part of a residual model (None: the model's actions are applied)
        self.residual = None
        if self.kind != self.base_kind:
            self.residual = self._residual_part(env, residual)
        #: the lane reflection of an ``env.mirror_lanes`` model (agents.mirror), else None
        self.mirror = None
        self._slot_agents = self._vector_slot_agents(env)
        if env_cfg.get("mirror_lanes", False):
            from agents.mirror import LaneMirror

            self.mirror = LaneMirror.of_task(self._task)

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, path: str | Path, env, device: str = "cpu") -> TrainedPolicy:
        """Load ``model.zip`` and ``config.yaml`` of a run folder (or a model file) for ``env``;
        a MAPPO fleet (a ``train.train_mappo`` run or shipped name) loads as
        :meth:`agents.mappo_policy.MAPPOPolicy.load` (its best actors; ``device`` unused)."""
        from agents.mappo_policy import MAPPOPolicy, is_mappo_run

        if is_mappo_run(resolved := resolve_name(path)):
            return MAPPOPolicy.load(resolved, env)
        model_path, config_path = resolve_run_paths(path)
        config = safe_load(config_path.read_text()) or {}
        name = str((config.get("algo") or {}).get("name", "")).upper()
        import stable_baselines3 as sb3

        if name not in ("PPO", "SAC"):
            raise ValueError(f"{config_path}: algo.name must be PPO or SAC, got {name!r}")
        model = getattr(sb3, name).load(str(model_path), device=device)
        norm = load_obs_normalizer(model_path) if config.get("normalize_observation") else None
        return policy_of(model, env, config, norm)

    def _model_agents(self, options: dict[str, Any]) -> tuple[int, ...]:
        """Indices (into the env's agents) of the agents the model drives (all: ``()`` names)."""
        names = self._names
        if len(names) <= 1:
            return tuple(range(len(names)))
        if self.base_kind == "pipeline":
            raise ValueError(
                f"a model trained on env kind {self.kind!r} drives one vehicle; this env has the "
                f"agents {list(names)} (use a formation_shared or formation_follower run)"
            )
        if self.base_kind == "formation_shared":
            return tuple(i for i, n in enumerate(names) if n.startswith("follower"))
        learner = f"follower_{int(options.get('learner', 1))}"
        if learner not in names:
            raise ValueError(f"the model's learner {learner!r} is not an agent of {list(names)}")
        return (names.index(learner),)

    @staticmethod
    def _vector_slot_agents(env) -> np.ndarray | None:
        """The vehicle of each slot of a ``FormationSB3VecEnv`` (under any wrappers), else None."""
        inner = getattr(env, "unwrapped", env)
        while not hasattr(inner, "slot_agent") and hasattr(inner, "venv"):
            inner = inner.venv
        return np.asarray(inner.slot_agent) if hasattr(inner, "slot_agent") else None

    def _residual_part(self, env, raw) -> Any:
        """The analytic part of a residual model for the agents it drives in ``env``."""
        from agents.residual import ResidualAnalytic, ResidualSpec

        spec = ResidualSpec.from_mapping(raw)
        if self._mode in ("dict", "batch"):
            agents = np.asarray(self._mine)
            self._group = len(agents)
        else:
            base = getattr(env, "unwrapped", env)
            inner = base
            while not hasattr(inner, "learned_agents") and hasattr(inner, "venv"):
                inner = inner.venv
            if hasattr(inner, "learned_agents"):  # FormationSB3VecEnv: followers' slots
                agents = np.asarray(inner.learned_agents)
            else:
                task = self._task
                agents = np.asarray(getattr(task, "agent_indices", [0])).reshape(-1)[:1]
            self._group = len(agents)
        return ResidualAnalytic(env, agents, spec)

    def _compose(self, obs: np.ndarray, learned: np.ndarray) -> np.ndarray:
        """Residual models: ``clip(a_analytic + scale * learned, -1, 1)`` for the model's
        observations ``obs (..., obs_dim)`` (grouped per scenario), same shape as ``learned``."""
        if self.residual is None:
            return learned
        D, A = obs.shape[-1], learned.shape[-1]
        g = self._group
        out = self.residual.apply(obs.reshape(-1, g, D), learned.reshape(-1, g, A))
        return out.reshape(learned.shape)

    # ------------------------------------------------------------------ checks
    def _env_spaces(self, env) -> tuple[Any, Any]:
        """The per-agent observation and action spaces of the model's agents in ``env``."""
        from gymnasium import spaces

        if self._mode == "dict":
            base = getattr(env, "unwrapped", env)
            name = self._names[self._mine[0]]
            return base.observation_space(name), base.action_space(name)
        if self._mode == "vector" or self._mode == "batch":
            if hasattr(env, "single_observation_space"):
                return env.single_observation_space, env.single_action_space
            if self._mode == "vector":
                return env.observation_space, env.action_space
            t = self._task
            obs = spaces.Box(t.obs_low, t.obs_high, dtype=np.float64)
            return obs, spaces.Box(-1.0, 1.0, shape=(t.act_dim,), dtype=np.float32)
        return env.observation_space, env.action_space

    @property
    def observation_options(self) -> dict[str, Any]:
        """The model's observation-only env options (``fine_error_scale_m``,
        ``curvature_preview_m``, ``observed_senders``, when it was trained with them): build
        its env with them."""
        return observation_options_of(self.config)

    def _check_env_kind(self) -> None:
        """A one-AUV model on a formation env, or a formation model on the one-AUV env: an
        error naming both (before the spaces, whose sizes would only hint at it)."""
        from auv_envs.tasks import PipelineFollowingTask

        task = self._task
        if task is None:
            return
        single = isinstance(task, PipelineFollowingTask)
        if self.base_kind == "pipeline" and not single:
            raise ValueError(
                f"a model trained on env kind {self.kind!r} drives one AUV on "
                f"auv_envs/PipelineFollowing-v0; this env is a formation "
                f"({type(task).__name__}): use a formation_follower, formation_shared or "
                "formation_residual run"
            )
        if self.base_kind != "pipeline" and single:
            raise ValueError(
                f"a model trained on env kind {self.kind!r} drives followers of a formation; "
                "this env is the one-AUV auv_envs/PipelineFollowing-v0: use a pipeline or "
                "pipeline_residual run"
            )

    def _check_observation_options(self) -> None:
        """The env's observation-only options (fine error scale, curvature preview, observed
        senders) must be the model's: the same shape with another scale means other features."""
        from auv_envs.tasks.options import OBSERVATION_OPTIONS

        env_opts = getattr(self._task, "options", None)
        if env_opts is None or not dataclasses.is_dataclass(env_opts):
            return
        fields = {f.name: f for f in dataclasses.fields(env_opts)}
        trained = observation_options_of(self.config)
        for key in OBSERVATION_OPTIONS:
            if key not in fields:
                continue
            default = fields[key].default
            if (
                default is dataclasses.MISSING
                and fields[key].default_factory is not dataclasses.MISSING
            ):
                default = fields[key].default_factory()
            mine, theirs = trained.get(key, default), getattr(env_opts, key)
            if not _same_option(mine, theirs):
                raise ValueError(
                    f"observation options mismatch: the {self.algo} model was trained with "
                    f"{key}={mine!r}, the env has {key}={theirs!r} (same shape, other features): "
                    f"build the env with {observation_options_of(self.config) or {key: mine}}"
                )

    def _check_vehicle(self) -> None:
        """The env's vehicle must be the model's: other commands even at the same shape (a
        kinematic model's [speed, yaw rate] against an underactuated one's [tau_u, delta_r])."""
        sim = getattr(getattr(self._task, "inner", self._task), "sim", None)
        if sim is not None:
            env_vehicle = (sim.config.vehicle_model, sim.config.actuation)
            if env_vehicle != self.vehicle:
                raise ValueError(
                    f"action space mismatch: the {self.algo} model was trained on vehicle_model="
                    f"{self.vehicle[0]!r}, actuation={self.vehicle[1]!r}; the env has "
                    f"vehicle_model={env_vehicle[0]!r}, actuation={env_vehicle[1]!r} (its "
                    "actions command other quantities)"
                )

    def _check_spaces(self, env) -> None:
        self._check_env_kind()
        self._check_vehicle()
        self._check_observation_options()
        obs_space, act_space = self._env_spaces(env)
        names = getattr(getattr(self._task, "layout", None), "names", None)
        opts = self.observation_options
        hint = ""
        if opts:
            hint = (f" (it observes with {opts}: build the env with these options; "
                    "agents.trained.observation_options_of(run) returns them)")  # fmt: skip
        check_model_spaces(
            f"the {self.algo} model (trained on env kind {self.kind!r})",
            self.model.observation_space,
            self.model.action_space,
            obs_space,
            act_space,
            names,
            hint=hint,
        )
        if not (
            np.all(np.asarray(act_space.low) == -1) and np.all(np.asarray(act_space.high) == 1)
        ):
            raise ValueError("the env's action space must be Box(-1, 1) (an auv_envs env)")

    # ------------------------------------------------------------------ policy api
    def reset(self, seed: int | None = None, envs: np.ndarray | None = None) -> None:
        """Start a new episode (the policy is deterministic; ``seed`` is kept). Clears the
        ``current_aware`` estimates of a residual model's analytic part: of every env, or with
        ``envs`` (boolean mask or indices) of those envs only (a ``FormationSB3VecEnv``'s mask
        may have one flag per slot: a scenario is reset when any of its slots is)."""
        self.seed = seed
        if self._analytic is not None and envs is None:
            self._analytic.reset(seed)
        if self.residual is None:
            return
        if envs is None:
            self.residual.reset()
            return
        sel = np.asarray(envs)
        if sel.dtype == bool and self._group > 1 and sel.ndim == 1 and sel.size % self._group == 0:
            est = self.residual.core.current_estimate
            if est is None or sel.size != est.shape[0]:
                sel = sel.reshape(-1, self._group).any(axis=1)
        self.residual.reset(envs=sel)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """The model's deterministic actions for ``obs (..., obs_dim)`` (float64)."""
        obs = np.asarray(obs, dtype=np.float64)
        lead = obs.shape[:-1]
        flat = obs.reshape(-1, obs.shape[-1])
        if self.obs_normalizer is not None:
            flat = self.obs_normalizer.normalize_obs(flat)
        act = deterministic_actions(self.model, flat)
        act = np.clip(np.asarray(act, dtype=np.float64), -1.0, 1.0)
        return act.reshape(lead + act.shape[-1:])

    def act(self, observations):
        """Actions for ``observations`` (array or dict, see the module docstring)."""
        if self._mode == "dict":
            if not isinstance(observations, dict):
                raise TypeError("observations must be a dict {agent: obs} for a PettingZoo env")
            unknown = sorted(set(observations) - set(self._names))
            if unknown:
                raise ValueError(f"unknown agent(s) {unknown}; possible: {list(self._names)}")
            mine = [self._names[i] for i in self._mine if self._names[i] in observations]
            out: dict[str, np.ndarray] = {}
            if mine:
                own = np.stack([np.asarray(observations[n], dtype=np.float64) for n in mine])
                acts = self._predict_as(own, [self._names.index(n) for n in mine])
                if self.residual is not None:  # any subset of its agents (AEC: one at a time)
                    who = [self._names.index(n) for n in mine]
                    acts = self.residual.apply(own[None], acts[None], who)[0]
                out.update(zip(mine, acts, strict=True))
            others = {n: o for n, o in observations.items() if n not in out}
            if others:
                out.update(self._analytic.act(others))
            return {n: out[n] for n in observations}
        obs = np.asarray(observations, dtype=np.float64)
        if self._mode != "batch" or self._analytic is None:
            return self._compose(obs, self._predict_as(obs, self._slot_agents))
        if obs.ndim != 3 or obs.shape[1] != len(self._names):
            raise ValueError(
                f"observations must be (num_envs, {len(self._names)}, obs_dim), got {obs.shape}"
            )
        acts = self._analytic.act(obs)
        mine = list(self._mine)
        acts[:, mine] = self._compose(obs[:, mine], self._predict_as(obs[:, mine], mine))
        return acts

    def _predict_as(self, obs: np.ndarray, agents) -> np.ndarray:
        """:meth:`predict` for the observations ``(..., K, obs_dim)`` of the vehicles ``agents``
        (K of them), through the lane mirror of an ``env.mirror_lanes`` model."""
        if self.mirror is None:
            return self.predict(obs)
        if agents is None:
            raise ValueError(
                "a mirror_lanes model needs to know which follower each observation is of: use "
                "it on the formation (PettingZoo, batched task or FormationSB3VecEnv)"
            )
        mirrored = self.mirror.observations(obs, agents)
        return self.mirror.actions(self.predict(mirrored), agents)
