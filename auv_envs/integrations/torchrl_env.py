"""The native vector env as a TorchRL env, set up the way TorchRL takes it.

``make_torchrl_env("auv_envs/PipelineFollowing-v0", num_envs=8, **options)`` returns
``torchrl.envs.GymWrapper`` over ``gymnasium.make_vec(env_id, num_envs,
vectorization_mode="vector_entry_point", autoreset_mode=..., obs_dtype=...)``: one batched
simulator stepping every sub-env, with

* ``autoreset_mode="disabled"`` (default; TorchRL resets the ended sub-envs itself through
  ``reset(options={"reset_mask": ...})``, its preferred mode) or ``"same_step"``; Gymnasium's
  default ``"next_step"`` is refused by ``GymWrapper`` and so here, with that reason;
* ``obs_dtype="float32"`` (default here): float32 observations and observation spec, what torch
  networks take without a ``DoubleToFloat`` transform; ``"float64"`` keeps the simulator's values;
* ``infos=True``: the env's flat infos (``cross_track_error``, ``reward_term_<name>``, ...) in the
  TensorDict (``auto_register_info_dict``; in ``same_step`` mode ``GymWrapper`` registers them
  itself); ``False`` leaves them out (faster).

``env_id``: ``"auv_envs/PipelineFollowing-v0"`` or ``"auv_envs/FormationFollower-v0"``;
``options``: the env's keyword options (:mod:`auv_envs.tasks.options`); ``device``: TorchRL's.
For the multi-agent formation use ``torchrl.envs.PettingZooWrapper(env=formation_v0.parallel_env(
obs_dtype="float32"))`` (``docs/torchrl.md``). Needs torchrl (``pip install -e ".[torchrl]"``),
imported on call only.
"""

from __future__ import annotations

from typing import Any

__all__ = ["AUTORESET_MODES", "ENV_IDS", "make_torchrl_env"]

#: the Gymnasium ids with a native vector env
ENV_IDS = ("auv_envs/PipelineFollowing-v0", "auv_envs/FormationFollower-v0")
#: the autoreset modes TorchRL's GymWrapper accepts (the first is its preferred one)
AUTORESET_MODES = ("disabled", "same_step")


def make_torchrl_env(
    env_id: str = ENV_IDS[0],
    num_envs: int = 8,
    autoreset_mode: str = "disabled",
    obs_dtype: str = "float32",
    infos: bool = True,
    device: Any = "cpu",
    **options: Any,
):
    """``torchrl.envs.GymWrapper`` over the native vector env of ``env_id`` (module docstring).
    ``ValueError`` for an unknown ``env_id``, an autoreset mode TorchRL refuses or a bad
    ``obs_dtype``; the env's own options are checked by the env."""
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id must be one of {list(ENV_IDS)}, got {env_id!r}")
    mode = str(autoreset_mode).lower() if isinstance(autoreset_mode, str) else autoreset_mode
    if mode not in AUTORESET_MODES:
        raise ValueError(
            f"autoreset_mode must be one of {list(AUTORESET_MODES)} (TorchRL's GymWrapper "
            f"refuses Gymnasium's default 'next_step'), got {autoreset_mode!r}"
        )
    from auv_envs.envs._common import check_obs_dtype

    check_obs_dtype(obs_dtype)
    import gymnasium as gym

    from auv_envs.optional import require

    GymWrapper = require("torchrl.envs", "make_torchrl_env").GymWrapper

    import auv_envs  # noqa: F401  (registers the ids)

    venv = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        obs_dtype=obs_dtype,
        **options,
    )
    env = GymWrapper(venv, device=device)
    if infos and mode == "disabled":
        env.auto_register_info_dict()
    return env
