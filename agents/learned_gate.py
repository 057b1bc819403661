"""A learned transmit gate for the leader: when to broadcast ``s_1``, trained against the bits.

The motion of every vehicle and the followers' use of what they receive are exactly
:class:`agents.AnalyticPolicy`'s (``variant`` of the gate spec, default ``"feedforward"``); only
the leading vehicle's decision to broadcast is learned. It is the event-triggered broadcast of
:mod:`agents.event_trigger` with its threshold rule replaced by a small network:

* the same mirror of the channel (schedule, token bucket, airtime, TDMA) and the same dead
  reckoning of the followers' prediction ``sigma_last + v_1^d (t - t_last)``, or the one of
  the env's hand-made ``message_mode`` (``sigma_last + rate_last (t - t_last)`` with
  ``"arc_length_rate"``: :func:`auv_envs.core.messages.predicted_s1`);
* the same safety rules, which the network cannot override: the first message after a reset and
  the heartbeat every ``max_interval_s`` (below the followers' ``leader_timeout_s``, so that a
  quiet healthy leader is never taken for a failed one);
* at every other step the network sees the features below and asks to send (action 1) or not
  (action 0); a request is sent only when the channel allows it.

Features (``GATE_FEATURES``, all in [-1, 1] or [0, 1]), of the leading vehicle:

===================  ==============================================================  ======
name                 value                                                           range
===================  ==============================================================  ======
``error_m``          ``clip(e / 1 m)``, ``e = sigma - predicted`` (m), 0 if never     [-1, 1]
``error_fine``       ``tanh(e / 0.05 m)``                                             [-1, 1]
``since``            ``min(t - t_last, max_interval_s) / max_interval_s`` (1: never)   [0, 1]
``tokens``           the mirrored bucket / its capacity                              [0, 1]
``allowed``          1 when a request would be sent now (schedule, bucket, airtime)  {0, 1}
``speed_error``      ``tanh((s' - r) / 0.1 m/s)``, the leader's target rate against   [-1, 1]
                     the rate ``r`` the followers predict with: how fast ``e`` grows
                     (``r = v_1^d``; with ``message_mode="arc_length_rate"`` the
                     last sent ``s_1_rate``, ``v_1^d`` before the first message)
``curvature``        ``c_c`` at the leader's target x 16 m, clipped                   [-1, 1]
===================  ==============================================================  ======

**Reward** (the training env :class:`agents.gate_env.LeaderGateVecEnv`), per scenario and step,
``r = -formation_weight * E - bits_weight * bits_sent / (bandwidth_bps dt_s)``; the second is
the env's ``bits`` term (the share of the budget a step used). ``E`` depends on
``GateSpec.objective``:

* ``"information"`` (default): ``|e|`` after the step, the error of the followers' prediction of
  the leader's generalised along-path length: the part of the followers' |Delta s| that the gate
  controls. The rest of |Delta s| (start transients, currents, the followers' own dynamics) is
  the same whatever the gate does and only adds variance to the return: with it, PPO's gate
  sent every message the budget allowed (measured: 32 bit/s at every evaluation);
* ``"formation"``: the followers' mean |Delta s| itself (the env's ``formation`` term).

Runs are selected and judged on the formation error and the bits, whatever the objective:
``gate_cost`` (:func:`gate_cost`) = ``formation_weight * mean |Delta s| + bits_weight *
bits_per_s / bandwidth_bps`` from the evaluation metrics.

``LearnedGatePolicy(model, env, config)`` acts like :class:`agents.EventTriggerPolicy` (same
envs: PettingZoo dict, batched task, ``FormationVectorEnv``; state cleared by ``reset``); load a
trained one with ``agents.TrainedPolicy.load(run_or_name, env)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from agents.event_trigger import EventTriggerCore, EventTriggerPolicy
from agents.learned_common import _task_of, deterministic_actions, obs_normalizer_for
from auv_envs.core.validation import check_choice, check_range, coerce_fields

__all__ = [
    "GATE_FEATURES",
    "check_gate_env",
    "GateSpec",
    "LearnedGateCore",
    "LearnedGatePolicy",
    "gate_cost",
    "gate_features",
]

GATE_FEATURES = (
    "error_m",
    "error_fine",
    "since",
    "tokens",
    "allowed",
    "speed_error",
    "curvature",
)
OBJECTIVES = ("information", "formation")
ERROR_SCALE_M = 1.0
ERROR_FINE_M = 0.05
SPEED_FINE_MPS = 0.1
CURVATURE_SCALE_M = 16.0


@dataclass(frozen=True)
class GateSpec:
    """Settings of a learned gate (config key ``env.gate``).

    Args:
        formation_weight: weight of the followers' mean |Delta s| (per m), >= 0.
        bits_weight: weight of the bits term (the share of the budget used), >= 0.
        max_interval_s: heartbeat (s), in ``(0, leader_timeout_s)``; None: half the timeout.
        variant: the analytic speed law of every vehicle (``"paper"`` | ``"feedforward"``).
        objective: what ``formation_weight`` weighs (``"information"`` | ``"formation"``, see
            the module docstring).
    """

    formation_weight: float = 10.0
    bits_weight: float = 1.0
    max_interval_s: float | None = 5.0
    variant: str = "feedforward"
    objective: str = "information"

    def __post_init__(self) -> None:
        coerce_fields(self, "env.gate")
        check_range("env.gate.formation_weight", self.formation_weight, 0.0, 1e6)
        check_range("env.gate.bits_weight", self.bits_weight, 0.0, 1e6)
        check_choice("env.gate.variant", self.variant, ("paper", "feedforward"))
        check_choice("env.gate.objective", self.objective, OBJECTIVES)

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any] | None) -> GateSpec:
        raw = dict(raw or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValueError(f"unknown env.gate keys {unknown}; accepted: {sorted(known)}")
        return cls(**raw)


def check_gate_env(env) -> None:
    """A learned gate flies a whole formation (it decides for whichever vehicle leads):
    ``ValueError`` for a single-AUV env or a one-learner ``FormationFollower`` env."""
    from auv_envs.tasks import FormationTask

    if not isinstance(_task_of(env), FormationTask):
        raise ValueError(
            "a leader_gate model decides the leader's broadcasts of a whole formation: use it "
            "on formation_v0 (parallel or AEC), a FormationVectorEnv or a batched FormationTask, "
            f"not {type(getattr(env, 'unwrapped', env)).__name__}"
        )


def gate_cost(config: Mapping[str, Any], metrics: Mapping[str, Any]) -> float:
    """The mean per-step cost of the gate's reward: ``formation_weight * mean |Delta s| +
    bits_weight * bits_per_s / bandwidth_bps`` (``bits_per_s`` per sender, see
    :func:`baselines.evaluation.bits_per_second`), of evaluation ``metrics``."""
    spec = GateSpec.from_mapping((config.get("env") or {}).get("gate"))
    bandwidth = _bandwidth_bps((config.get("env") or {}).get("options") or {})
    bits = float(metrics.get("bits_per_s", 0.0))
    bits = 0.0 if not np.isfinite(bits) else bits
    return spec.formation_weight * float(metrics["mean_abs_delta_s_m"]) + (
        spec.bits_weight * bits / bandwidth
    )


def _bandwidth_bps(options: Mapping[str, Any]) -> float:
    from auv_envs.tasks.options import FormationOptions

    return float(FormationOptions.from_kwargs(**options).sim.channel.bandwidth_bps)


def gate_features(core: EventTriggerCore, pre: dict[str, Any]) -> np.ndarray:
    """``(rows, len(GATE_FEATURES))`` features of :meth:`EventTriggerCore.prepare`'s rows."""
    x = pre["obs"]
    e = pre["error"]
    since = np.where(pre["never"], 1.0, np.minimum(pre["since"], core.max_interval_s))
    since = np.where(pre["never"], 1.0, since / core.max_interval_s)
    s_dot = x[:, core._speed_col] * core._speed_scale
    rate = core.leader_speed
    if core._source is not None and core._fields[1:2] == ("s_1_rate",) and core._state is not None:
        rate = np.where(pre["never"], core.leader_speed, core._state["last_extra"][pre["idx"]])
    curv = x[:, core._curv_col] * core._curv_scale
    return np.stack(
        [
            np.clip(e / ERROR_SCALE_M, -1.0, 1.0),
            np.tanh(e / ERROR_FINE_M),
            since,
            pre["tokens"] / max(float(core.channel.capacity_bits), 1e-12),
            pre["allowed"].astype(float),
            np.tanh((s_dot - rate) / SPEED_FINE_MPS),
            np.clip(curv * CURVATURE_SCALE_M, -1.0, 1.0),
        ],
        axis=-1,
    )


class LearnedGateCore(EventTriggerCore):
    """An :class:`EventTriggerCore` whose trigger (beyond the first message and the heartbeat)
    is ``decide(features) -> bool`` per row; ``decide=None``: the decisions are given to
    :meth:`commit` by the caller (the training env). ``message_source``: the task's
    ``message_values`` for a hand-made message of several values (the followers' prediction
    is then theirs for the env's ``message_mode``, :func:`auv_envs.core.messages.predicted_s1`),
    None for the paper's ``s_1``."""

    def __init__(self, core, options, layout, action_map, max_interval_s, decide=None,
                 message_source=None):  # fmt: skip
        super().__init__(core, options, layout, action_map, threshold_m=1.0,
                         max_interval_s=max_interval_s,
                         message_source=message_source)  # fmt: skip
        self.decide = decide
        self._speed_col = layout.index["target_speed"]
        self._speed_scale = float(layout.scale[self._speed_col])
        self._curv_col = layout.index["curvature"]
        self._curv_scale = float(layout.scale[self._curv_col])

    def trigger(self, pre: dict[str, Any]) -> np.ndarray:
        """The forced messages, and the network's requests at the leading rows where the
        channel would send (the network is not asked where its answer changes nothing)."""
        send = self.forced(pre)
        rows = np.flatnonzero(pre["leading"] & pre["allowed"] & ~send)
        if rows.size and self.decide is not None:
            send[rows] = self.decide(gate_features(self, pre)[rows])
        return send


class LearnedGatePolicy(EventTriggerPolicy):
    """The analytic controller with a learned transmit gate (module docstring).

    Args:
        model: an SB3 model with a ``Box`` observation of ``len(GATE_FEATURES)`` and a
            ``Discrete(2)`` action (1: send).
        env: a formation env or task with the transmit gate.
        config: the training config (``env.gate`` holds the :class:`GateSpec`).
        obs_normalizer: the VecNormalize statistics of a model trained with
            ``normalize_observation`` (see :class:`agents.TrainedPolicy`).
    """

    def __init__(self, model, env, config: Mapping[str, Any], obs_normalizer: Any = None):
        check_gate_env(env)
        env_cfg = config.get("env") or {}
        spec = GateSpec.from_mapping(env_cfg.get("gate"))
        super().__init__(env, variant=spec.variant, max_interval_s=spec.max_interval_s)
        self.model, self.config, self.spec = model, config, spec
        self.obs_normalizer = obs_normalizer_for(model, dict(config), obs_normalizer)
        self.kind = "leader_gate"
        self.seed: int | None = None
        n = len(GATE_FEATURES)
        obs_shape = tuple(getattr(model.observation_space, "shape", ()) or ())
        if obs_shape != (n,) or getattr(model.action_space, "n", None) != 2:
            raise ValueError(
                f"a learned gate model must observe the {n} gate features and choose from "
                f"Discrete(2); this one has observation shape {obs_shape} and action space "
                f"{model.action_space}"
            )
        inner = getattr(self._task, "inner", self._task)
        old = self.core
        self.core = LearnedGateCore(old.core, inner.options, inner.layout, inner.action_map,
                                    old.max_interval_s, self._decide,
                                    old._source)  # fmt: skip

    def _decide(self, features: np.ndarray) -> np.ndarray:
        if self.obs_normalizer is not None:
            features = self.obs_normalizer.normalize_obs(features)
        act = deterministic_actions(self.model, features.astype(np.float32))
        return np.asarray(act).reshape(-1) == 1

    def reset(self, seed: int | None = None, envs=None) -> None:
        self.seed = seed
        super().reset(seed=seed, envs=envs)
