"""What the learned policies share: the task under an env, the observation statistics saved
beside a model, and SB3's deterministic actions without its per-call overhead.

:class:`agents.TrainedPolicy` (:mod:`agents.trained`) and
:class:`agents.learned_gate.LearnedGatePolicy` both use these helpers; they live here so that
neither of the two modules imports the other's internals. A model trained with
``normalize_observation: true`` standardises its observations with SB3's ``VecNormalize``
statistics saved beside it (``vecnormalize.pkl`` beside ``model.zip``, ``best_vecnormalize.pkl``
beside ``best_model.zip``).

Importing this module imports neither torch nor stable_baselines3.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "deterministic_actions",
    "formation_env_mode",
    "load_obs_normalizer",
    "obs_normalizer_for",
    "obs_stats_path",
]


def formation_env_mode(env, who: str) -> tuple[Any, str, tuple[str, ...]]:
    """``(task, mode, agent names)`` of a formation ``env`` that a fleet policy (``who``, for
    the error) acts on: ``"dict"`` for a PettingZoo env (``{agent: obs}`` in and out),
    ``"batch"`` for a batched task or formation vector env (``(E, V, obs_dim)``);
    ``TypeError`` for anything else."""
    import gymnasium

    base = getattr(env, "unwrapped", env)
    task = getattr(base, "task", base)
    if hasattr(base, "possible_agents") and not isinstance(base, gymnasium.Env):
        return task, "dict", tuple(base.possible_agents)
    if hasattr(env, "agent_names") and hasattr(task, "layout"):
        return task, "batch", tuple(env.agent_names)
    raise TypeError(f"{who} needs a formation env or task, got {env!r}")


def _task_of(env) -> Any:
    base = getattr(env, "unwrapped", env)
    task = getattr(base, "task", None)
    if task is None and hasattr(base, "vector_env"):  # FormationSB3VecEnv
        task = base.vector_env.task
    if task is None and hasattr(base, "venv"):  # an SB3 VecEnvWrapper
        return _task_of(base.venv)
    return task if task is not None else base


def obs_stats_path(model_path: str | Path) -> Path:
    """Where the observation statistics of a model are saved: ``vecnormalize.pkl`` beside
    ``model.zip``, ``best_vecnormalize.pkl`` beside ``best_model.zip``."""
    p = Path(model_path)
    return p.with_name(p.stem.replace("model", "vecnormalize") + ".pkl")


def load_obs_normalizer(model_path: str | Path) -> Any | None:
    """SB3's ``VecNormalize`` statistics saved beside a model (its ``normalize_obs`` standardises
    observations as in training); None when there are none."""
    path = obs_stats_path(model_path)
    if not path.is_file():
        return None
    import pickle

    with path.open("rb") as f:
        return pickle.load(f)


def obs_normalizer_for(model, config: dict[str, Any], given: Any = None) -> Any | None:
    """The observation normaliser a model of ``config`` acts with: ``given``, else the live
    training env's (during training), else None; ``ValueError`` when the config trained on
    normalised observations and there is none."""
    if not config.get("normalize_observation", False):
        return None
    norm = given if given is not None else model.get_vec_normalize_env()
    if norm is None or not getattr(norm, "norm_obs", False):
        raise ValueError(
            "the model was trained on normalised observations (normalize_observation: true) but "
            "its statistics are missing: vecnormalize.pkl (best_vecnormalize.pkl for "
            "best_model.zip) must lie beside the model file"
        )
    return norm


def deterministic_actions(model: Any, obs: np.ndarray) -> np.ndarray:
    """``model.predict(obs, deterministic=True)[0]`` of an SB3 model for a batch ``obs (N,
    obs_dim)`` of a Box observation space, the same numbers without its per-call overhead:
    the policy is put in eval mode only when it is not (SB3 switches it at every call), and the
    array goes to the policy's own ``_predict`` directly (SB3's ``obs_to_tensor`` checks are for
    user input of any shape). Any other observation space, and a model that is not an SB3
    model (anything with ``predict``), goes through ``model.predict``."""
    from gymnasium import spaces

    policy = getattr(model, "policy", None)
    if (
        not hasattr(policy, "_predict")
        or not isinstance(getattr(policy, "observation_space", None), spaces.Box)
        or np.ndim(obs) != 2
    ):
        return model.predict(obs, deterministic=True)[0]
    import torch as th

    if policy.training:
        policy.set_training_mode(False)
    with th.no_grad():
        act = policy._predict(th.as_tensor(obs, device=policy.device), deterministic=True)
    act = act.cpu().numpy().reshape((-1, *policy.action_space.shape))
    if isinstance(policy.action_space, spaces.Box):  # as SB3's predict
        if policy.squash_output:
            return policy.unscale_action(act)
        return np.clip(act, policy.action_space.low, policy.action_space.high)
    return act
