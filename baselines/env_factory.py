"""The environments of a training config: the SB3 VecEnv to learn on, the tasks to evaluate on.

* ``pipeline``: ``auv_envs/PipelineFollowing-v0`` through its native SB3 VecEnv
  (:func:`auv_envs.vector.make_sb3_vec_env`), one vehicle per sub-env;
* ``formation_follower``: ``auv_envs/FormationFollower-v0`` (native SB3 VecEnv), one learning
  follower per sub-env, the other vehicles flown by the analytic controller;
* ``formation_shared``: :class:`auv_envs.vector.FormationSB3VecEnv` over ``num_envs`` formation
  scenarios, one slot per follower (parameter sharing), the leaders analytic. Its episode
  statistics come from SB3's ``VecMonitor`` (the native VecEnvs write them themselves);
* ``leader_gate``: :class:`agents.gate_env.LeaderGateVecEnv`, one slot per formation scenario:
  the leader's transmit gate is learned (``env.gate``: :class:`agents.learned_gate.GateSpec`),
  every vehicle's motion is the analytic law;
* ``pipeline_residual`` / ``formation_residual``: the VecEnv of ``pipeline`` /
  ``formation_shared`` under :func:`agents.residual.make_residual_vec_env`: the learner's action
  is a bounded correction of the analytic one, ``clip(a_analytic + scale * a_learned, -1, 1)``
  (for the single AUV; for every follower, shared parameters, the leader analytic). Its settings
  are ``env.options.residual`` (``scale``, ``variant``, ``path_variant``; see
  :mod:`agents.residual`), removed from the options before the env is built.

Evaluation runs on the batched *tasks* (:mod:`auv_envs.tasks`) that these VecEnvs step: one task
call per step for all evaluation episodes, and no auto-reset, so that sub-env ``i`` plays exactly
one episode from seed ``seed + i`` (the same episode as ``env.reset(seed=seed + i)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from baselines.env_options import RESIDUAL_BASE, check_env_options, split_residual

__all__ = ["EVAL_INFO", "make_eval_task", "make_task", "make_train_env"]

_GYM_IDS = {
    "pipeline": "auv_envs/PipelineFollowing-v0",
    "formation_follower": "auv_envs/FormationFollower-v0",
}
#: what the evaluation records: the task's per-agent info keys
EVAL_INFO = ("cross_track_error", "along_track_error", "heading_error", "formation_error")


def make_train_env(
    kind: str,
    num_envs: int,
    options: Mapping[str, Any],
    seed: int,
    leader_variant: str = "paper",
    normalize_reward: bool = False,
    gamma: float = 0.99,
    gate: Mapping[str, Any] | None = None,
    normalize_observation: bool = False,
    mirror_lanes: bool = False,
    mixture: list[Mapping[str, Any]] | None = None,
):
    """The SB3 VecEnv of ``kind`` with ``num_envs`` sub-envs (scenarios for ``formation_shared``),
    seeded so that its first reset uses ``seed + i`` for sub-env (scenario) ``i``.

    ``mixture`` (``env.mixture`` of a training config, :mod:`baselines.vec_mixture`): entries
    ``{share, options}``, each a VecEnv of ``options`` updated by the entry's options with its
    share of the ``num_envs``, side by side (:class:`baselines.vec_mixture.ConcatVecEnv`) under the
    reward and observation normalisation.

    ``normalize_reward`` wraps it in SB3's ``VecNormalize(norm_obs=False, norm_reward=True,
    gamma=gamma)``: rewards divided by a running std of the discounted return (the episode
    statistics in the infos stay raw); ``normalize_observation`` also standardises the
    observations by their running mean and std (``norm_obs=True``)."""
    if kind == "leader_gate":
        from agents.learned_gate import GateSpec

        gate = GateSpec.from_mapping(gate)
    if mixture is None:
        venv = _one_train_env(kind, num_envs, options, leader_variant, gate, mirror_lanes)
    else:
        from baselines.vec_mixture import ConcatVecEnv, check_mixture, split_counts

        entries = check_mixture(list(mixture))
        counts = split_counts(num_envs, [e["share"] for e in entries])
        parts = [
            _one_train_env(
                kind, n, {**options, **e["options"]}, leader_variant, gate, mirror_lanes
            )  # fmt: skip
            for n, e in zip(counts, entries, strict=True)
        ]
        venv = ConcatVecEnv(parts, np.cumsum([0] + counts[:-1]).tolist())
    if normalize_reward or normalize_observation:
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize(venv, norm_obs=normalize_observation, norm_reward=normalize_reward,
                            gamma=gamma)  # fmt: skip
    venv.seed(seed)
    return venv


def _one_train_env(kind, num_envs, options, leader_variant, gate, mirror_lanes):
    """One batched training VecEnv of ``kind`` (its residual and lane-mirroring wrappers)."""
    options, residual = split_residual(kind, options)
    venv = _base_train_env(RESIDUAL_BASE.get(kind, kind), num_envs, options, leader_variant, gate)
    if residual is not None:
        from agents.residual import make_residual_vec_env

        venv = make_residual_vec_env(venv, residual)
    if mirror_lanes:
        from agents.mirror import LaneMirrorVecEnv

        venv = LaneMirrorVecEnv(venv)
    return venv


def _base_train_env(
    kind: str, num_envs: int, options: dict[str, Any], leader_variant: str, gate=None
):
    """The SB3 VecEnv of a non-residual ``kind``."""
    if kind in _GYM_IDS:
        from auv_envs.vector import make_sb3_vec_env

        venv = make_sb3_vec_env(num_envs, env_id=_GYM_IDS[kind], info_keys=(), **options)
    elif kind == "leader_gate":
        from agents.gate_env import LeaderGateVecEnv

        venv = LeaderGateVecEnv(num_envs, gate, **options)
    elif kind == "formation_shared":
        from stable_baselines3.common.vec_env import VecMonitor

        from auv_envs.vector import FormationSB3VecEnv

        venv = VecMonitor(
            FormationSB3VecEnv(
                num_envs, learn_leader=False, leader_variant=leader_variant, **options
            )
        )
    else:
        raise ValueError(f"unknown env kind {kind!r}")
    return venv


def make_eval_task(kind: str, num_envs: int, options: Mapping[str, Any]):
    """The batched task of ``kind`` (``"formation"`` for the full formation) with ``num_envs``
    copies; ``formation_shared`` and ``formation_residual`` evaluate on the full formation
    (the residual settings of ``options`` are dropped: the policy composes, not the task)."""
    from auv_envs.tasks import FormationFollowerTask, FormationTask, PipelineFollowingTask

    options, _ = split_residual(kind, options)
    kind = RESIDUAL_BASE.get(kind, kind)

    if kind == "pipeline":
        return PipelineFollowingTask(check_env_options("pipeline", options), num_envs)
    if kind == "formation_follower":
        return FormationFollowerTask(check_env_options("formation_follower", options), num_envs)
    if kind in ("formation_shared", "formation", "leader_gate"):
        # the options already hold the kind's defaults (``split_residual``); a benchmark
        # scenario (``"formation"``) and a leader gate's env take none
        return FormationTask(check_env_options("leader_gate", options), num_envs)
    raise ValueError(f"unknown env kind {kind!r}")


def make_task(env: str, num_envs: int, options: dict[str, Any]):
    """The batched task of a benchmark or tuning scenario (``env``: ``"pipeline"`` or a
    formation scenario; ``num_envs`` episodes at once)."""
    return make_eval_task("pipeline" if env == "pipeline" else "formation", num_envs, options)
