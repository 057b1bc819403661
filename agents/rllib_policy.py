"""Policies trained by ``train.train_rllib`` (RLlib checkpoints), with the interface of
:class:`agents.AnalyticPolicy` and :class:`agents.TrainedPolicy`.

``policy = RLlibPolicy.load(path, env)``: ``path`` is a run folder of ``train.train_rllib``
(``config.yaml`` with ``trainer: rllib`` and ``checkpoint/``) or one of its checkpoints
(``checkpoint/``, ``checkpoints/iter_NNNNNN/``: the config is read from the run folder above
it). It restores the RLModules (``leader``, ``follower``) from the checkpoint's learner state,
on the CPU, without starting Ray. Then ``policy.reset(seed=...)`` and
``actions = policy.act(observations)``, deterministic (the mean of the Gaussian, clipped to
``[-1, 1]``), float64:

* PettingZoo ``formation_v0`` (parallel or AEC): ``{agent: obs}`` -> ``{agent: action}``;
  ``leader_0`` from the ``leader`` module, every follower from the shared ``follower`` module;
  a run trained with ``env.leader: analytic`` flies the leader with
  :class:`agents.AnalyticPolicy` (speed law ``env.leader_variant``), as in training;
* a batched formation task (:class:`auv_envs.tasks.FormationTask`) or ``FormationVectorEnv``:
  ``(E, V, obs_dim)`` -> ``(E, V, act_dim)``, agents routed the same way (what
  ``baselines.benchmark`` and ``baselines.evaluation`` use).

The env's per-agent observation and action spaces must equal the modules' (shape and bounds):
otherwise ``ValueError`` says which (e.g. a different fleet size, ``vehicle_model`` or
``transmit_gate``). Rewards play no part here: the ``env.reward_scale`` of training only
scaled what the agents learned on.

Importing this module imports neither Ray nor torch; :meth:`RLlibPolicy.load` does (``pip
install -e ".[rllib]"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from auv_envs.yaml_io import safe_load

__all__ = ["RLlibPolicy", "is_rllib_run", "resolve_rllib_run"]

CHECKPOINT_MARK = "rllib_checkpoint.json"
MODULES_SUBDIR = ("learner_group", "learner", "rl_module")


def _module_of(agent: str) -> str:
    """The module id of an agent (as ``train.train_rllib.module_of``)."""
    return "leader" if str(agent).startswith("leader") else "follower"


def _run_config(checkpoint: Path) -> Path | None:
    for folder in (checkpoint.parent, checkpoint.parent.parent):
        cfg = folder / "config.yaml"
        if cfg.is_file():
            return cfg
    return None


def resolve_rllib_run(path: str | Path) -> tuple[Path, Path]:
    """``(checkpoint folder, config.yaml)`` of a ``train.train_rllib`` run folder or of one of
    its checkpoints; ``FileNotFoundError`` when ``path`` is neither."""
    p = Path(path)
    if (p / CHECKPOINT_MARK).is_file():
        checkpoint = p
    elif (p / "checkpoint" / CHECKPOINT_MARK).is_file():
        checkpoint = p / "checkpoint"
    else:
        raise FileNotFoundError(
            f"no RLlib checkpoint at {p} (expected a train.train_rllib run folder with "
            f"checkpoint/{CHECKPOINT_MARK}, or a checkpoint folder)"
        )
    config = _run_config(checkpoint)
    if config is None:
        raise FileNotFoundError(
            f"no config.yaml in the run folder of {checkpoint}: RLlibPolicy needs the training "
            "config to know the env options and the leader's role"
        )
    return checkpoint, config


def is_rllib_run(path: str | Path) -> bool:
    """Whether ``path`` is a ``train.train_rllib`` run folder or checkpoint (with its
    ``config.yaml``, ``trainer: rllib``)."""
    try:
        _, config = resolve_rllib_run(path)
    except FileNotFoundError:
        return False
    try:
        data = safe_load(config.read_text()) or {}
    except yaml.YAMLError:
        return False
    return isinstance(data, dict) and data.get("trainer") == "rllib"


def _load_modules(checkpoint: Path, ids: tuple[str, ...]) -> dict[str, Any]:
    from ray.rllib.core.rl_module.rl_module import RLModule

    root = checkpoint.joinpath(*MODULES_SUBDIR)
    modules = {}
    for m in ids:
        folder = root / m
        if not folder.is_dir():
            found = sorted(d.name for d in root.iterdir() if d.is_dir()) if root.is_dir() else []
            raise ValueError(f"checkpoint {checkpoint} has no module {m!r} (it has {found})")
        module = RLModule.from_checkpoint(folder)
        module.eval()
        modules[m] = module
    return modules


class RLlibPolicy:
    """RLlib RLModules acting in a formation env or task (see the module docstring).

    Build with :meth:`load`, or from live ``modules`` (``{"leader": RLModule, "follower":
    RLModule}``, the leader's absent for an analytic leader) and the resolved training
    ``config`` of ``train.train_rllib``.
    """

    def __init__(self, modules: dict[str, Any], env, config: dict[str, Any]):
        from agents.learned_common import formation_env_mode

        env_cfg = config.get("env") or {}
        self.config = config
        self.leader_mode = env_cfg.get("leader", "learned")
        if self.leader_mode not in ("learned", "analytic"):
            raise ValueError(
                f"config env.leader must be 'learned' or 'analytic', got {self.leader_mode!r}"
            )
        self.modules = dict(modules)
        self.seed: int | None = None
        task, self._mode, self._names = formation_env_mode(env, "RLlibPolicy")
        if len(self._names) < 2 or not self._names[0].startswith("leader"):
            raise ValueError(
                f"RLlibPolicy drives a formation (a leader and followers); this env has the "
                f"agents {list(self._names)}"
            )
        self._analytic = None
        if self.leader_mode == "analytic":
            from agents.analytic_policy import AnalyticPolicy

            variant = env_cfg.get("leader_variant", "paper")
            self._analytic = AnalyticPolicy(env, variant=variant)
        need = {_module_of(n) for n in self._names[self._first_learned() :]}
        missing = sorted(need - set(self.modules))
        if missing:
            raise ValueError(f"no RLModule {missing} for this env (have {sorted(self.modules)})")
        self._task = task
        self._check_spaces(env)

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, path: str | Path, env, config: dict[str, Any] | None = None) -> RLlibPolicy:
        """Restore the modules of a run folder or checkpoint (``config``: the run's resolved
        config, read from its ``config.yaml`` when None) for ``env``."""
        checkpoint, config_path = resolve_rllib_run(path)
        if config is None:
            config = safe_load(config_path.read_text()) or {}
        if config.get("trainer") != "rllib":
            raise ValueError(f"{config_path} is not a train.train_rllib config (trainer: rllib)")
        analytic = (config.get("env") or {}).get("leader") == "analytic"
        ids = ("follower",) if analytic else ("leader", "follower")
        return cls(_load_modules(checkpoint, ids), env, config)

    def _first_learned(self) -> int:
        return 1 if self._analytic is not None else 0

    # ------------------------------------------------------------------ checks
    def _env_spaces(self, env, agent: str) -> tuple[Any, Any]:
        from gymnasium import spaces

        if self._mode == "dict":
            base = getattr(env, "unwrapped", env)
            return base.observation_space(agent), base.action_space(agent)
        if hasattr(env, "single_observation_space"):
            return env.single_observation_space, env.single_action_space
        t = self._task
        obs = spaces.Box(t.obs_low, t.obs_high, dtype=np.float64)
        return obs, spaces.Box(-1.0, 1.0, shape=(t.act_dim,), dtype=np.float32)

    def _check_spaces(self, env) -> None:
        from agents.trained import check_model_spaces

        names = getattr(getattr(self._task, "layout", None), "names", None)
        for agent in self._names[self._first_learned() :]:
            m = _module_of(agent)
            obs_space, act_space = self._env_spaces(env, agent)
            module = self.modules[m]
            check_model_spaces(
                f"the RLlib module {m!r}",
                module.observation_space,
                module.action_space,
                obs_space,
                act_space,
                names,
                where=f" for {agent}",
            )

    # ------------------------------------------------------------------ policy api
    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (the modules are deterministic and stateless; ``seed`` is
        kept, the analytic leader's state is cleared)."""
        self.seed = seed
        if self._analytic is not None:
            self._analytic.reset(seed)

    def predict(self, module_id: str, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions of module ``module_id`` for ``obs (N, obs_dim)``:
        ``(N, act_dim)`` float64 in ``[-1, 1]``."""
        import torch
        from ray.rllib.core.columns import Columns

        module = self.modules[module_id]
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        with torch.no_grad():
            out = module.forward_inference({Columns.OBS: x})
            dist = module.get_inference_action_dist_cls().from_logits(
                out[Columns.ACTION_DIST_INPUTS]
            )
            act = dist.to_deterministic().sample()
        return np.clip(act.cpu().numpy().astype(np.float64), -1.0, 1.0)

    def act(self, observations):
        """Actions for ``observations`` (dict or batch, see the module docstring)."""
        if self._mode == "dict":
            return self._act_dict(observations)
        obs = np.asarray(observations, dtype=np.float64)
        V = len(self._names)
        if obs.ndim != 3 or obs.shape[1] != V:
            raise ValueError(f"observations must be (num_envs, {V}, obs_dim), got {obs.shape}")
        E = obs.shape[0]
        acts = None
        first = self._first_learned()
        if self._analytic is not None:
            acts = self._analytic.act(obs)
        groups: dict[str, list[int]] = {}
        for i in range(first, V):
            groups.setdefault(_module_of(self._names[i]), []).append(i)
        for m, idx in groups.items():
            a = self.predict(m, obs[:, idx].reshape(E * len(idx), -1))
            if acts is None:
                acts = np.zeros((E, V, a.shape[-1]))
            acts[:, idx] = a.reshape(E, len(idx), -1)
        return acts

    def _act_dict(self, observations) -> dict[str, np.ndarray]:
        if not isinstance(observations, dict):
            raise TypeError("observations must be a dict {agent: obs} for a PettingZoo env")
        unknown = sorted(set(observations) - set(self._names))
        if unknown:
            raise ValueError(f"unknown agent(s) {unknown}; possible: {list(self._names)}")
        out: dict[str, np.ndarray] = {}
        learned = set(self._names[self._first_learned() :])
        others = {n: o for n, o in observations.items() if n not in learned}
        if others:
            out.update(self._analytic.act(others))
        groups: dict[str, list[str]] = {}
        for n in observations:
            if n in learned:
                groups.setdefault(_module_of(n), []).append(n)
        for m, names in groups.items():
            acts = self.predict(m, np.stack([observations[n] for n in names]))
            out.update(zip(names, acts, strict=True))
        return {n: out[n] for n in observations}
