"""``analytic_event``: the paper's controller with an event-triggered broadcast of ``s_1``.

``policy = EventTriggerPolicy(env, variant="feedforward", threshold_m=0.05,
max_interval_s=None)``, ``policy.reset(seed=..., envs=...)``, ``actions = policy.act(obs)``, for
the formation envs of :class:`agents.AnalyticPolicy` (PettingZoo dict, batched task,
``FormationVectorEnv``), which must have ``transmit_gate=True``. The
motion of every vehicle and the followers' use of what they receive are exactly
:class:`agents.AnalyticPolicy`'s (any ``variant`` / ``path_variant``); only the leading
vehicle's transmit gate differs.

**The trigger.** Between receptions a follower predicts the leader's generalised along-path
length by dead reckoning, ``s_1(t) = s_1(t_last) + v_1^d (t - t_last)`` (docs/method.md, 5.5).
The leading vehicle (the leader, or after a leader failure the follower that took over, by the
takeover rule of :class:`agents.AnalyticPolicy`) runs the same prediction from its last message
and opens its gate at a step when

* it has not sent anything since the reset, or
* ``|sigma_now - (sigma_last + v_1^d (t - t_last))| > threshold_m`` (its own generalised
  along-path length ``sigma_now``, read from its observation, against the followers'
  prediction), or
* ``t - t_last >= max_interval_s`` (a heartbeat).

The error the followers see is then at most ``threshold_m`` plus one step of the leader's
deviation from the prediction, ``|s_1' - v_1^d| dt`` (at most ``v_1^d dt`` while the leader
accelerates from rest; ~0 once settled), plus ``v_1^d`` times the range delay.
``t`` is the env time the policy counts itself (``dt_s`` per ``act`` of that agent since the
reset; an observation carries no clock). Without range delay or airtime the followers' prediction
is exactly the one the leader mirrors; with them, the followers count the age from reception
(without ``timestamped``) and trail by ``v_1^d`` times the delay, as under the every-step
broadcast.

**Richer messages** (:mod:`auv_envs.core.messages`): the prediction is the followers' own for
the env's ``message_mode``, ``s_1 + rate (t - t_last)`` with ``"arc_length_rate"``,
``s_1 + min(v_1^d (t - t_last), max(next_stop - s_1, 0))`` with ``"next_stop"``, from the
values the leading vehicle sent (read from the task's ``message_values``: its own state and
mission plan). ``"arc_length_timestamp"`` keeps the prediction above; the followers then count
the true age, so the range delay and the airtime no longer make them trail.

**The heartbeat is required.** A follower declares a vehicle failed after ``leader_timeout_s``
(the env's, 10 s by default) without its messages. On a straight or steadily curving pipeline
the leader moves at exactly ``v_1^d`` once settled, the prediction is then exact and the trigger
alone would go silent: the followers would take over from a healthy leader. So ``max_interval_s``
must be in ``(0, leader_timeout_s)``; the default is ``leader_timeout_s / 2`` (5 s), which
survives one lost heartbeat. To survive ``k`` consecutive losses take ``max_interval_s <
leader_timeout_s / (k + 1)``.

**What "sent" means.** The policy cannot observe whether the channel put its message on the
medium. It mirrors every rule of the env and the channel that depends only on the mission plan
and its own requests: the ``broadcast_period_s`` schedule (a request is only sent at steps that
are multiples of the period), the sender's token bucket (``bandwidth_bps``, ``capacity_bits``,
``packet_bits``: refilled every step, full after a reset), the modem's airtime (a sender that is
still transmitting cannot start a packet) and the TDMA slots. It opens the gate only when the
trigger holds *and* the mirror says the request will be sent, and then records the message as
sent. Losses (loss models, collisions, blackouts) and the env's own fault injection (a failed
leader transmits nothing) are invisible to it: a lost message is taken as received, and the
heartbeat bounds how long the followers can go without a fresh one.

State per env and agent: the last sent value and time, the mirrored bucket and airtime, and a
step counter, cleared by ``policy.reset()`` or ``policy.reset(envs=mask)`` (see
:meth:`agents.AnalyticPolicy.reset`; ``act`` cannot see a vector env's auto-reset).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.analytic_policy import AnalyticPolicy
from auv_envs.control import CurrentAwareGains, PathFollowingGains
from auv_envs.core.channel import affords_packet, busy_sending, refill_tokens, tdma_may_start
from auv_envs.core.messages import predicted_s1
from auv_envs.core.validation import check_positive, check_range

__all__ = ["EventTriggerCore", "EventTriggerPolicy"]

_TIME_EPS_S = 1e-9  # the channel's slack for touching intervals (auv_envs.core.channel)


class EventTriggerCore:
    """An :class:`agents.AnalyticCore` whose leading vehicle broadcasts on events.

    Args:
        core: the analytic core (its ``act`` decides the motion and who leads).
        options: the formation task's options (``broadcast_period_steps``, ``leader_timeout_s``,
            the channel config ``sim.channel``).
        layout, action_map: the task's observation layout and action map.
        threshold_m: prediction error (m) above which the leading vehicle sends, > 0.
        max_interval_s: heartbeat (s), in ``(0, leader_timeout_s)``; None: half the timeout.
        message_source: a callable returning the values every vehicle's message carries now,
            ``(E, V, M)`` (``FormationTask.message_values``), for a message of several values
            whose second one the followers' prediction uses; None: the paper's prediction.
    """

    def __init__(self, core, options, layout, action_map, threshold_m: float,
                 max_interval_s: float | None, message_source=None):  # fmt: skip
        if action_map.gate_index is None:
            raise ValueError(
                "the event-triggered broadcast needs the transmit gate: transmit_gate must be "
                "True (the default)"
            )
        if getattr(core, "n_vehicles", 1) < 2 or not layout.shared:
            raise ValueError("the event-triggered broadcast needs a formation (>= 2 vehicles)")
        timeout = float(getattr(options, "leader_timeout_s", 10.0))
        self.threshold_m = check_positive("threshold_m", threshold_m, "m")
        if max_interval_s is None:
            max_interval_s = 0.5 * timeout
        self.max_interval_s = check_range(
            "max_interval_s", max_interval_s, 0.0, timeout, low_inclusive=False,
            high_inclusive=False, unit=f"s (below the env's leader_timeout_s = {timeout} s)",
        )  # fmt: skip
        self.core = core
        self.gate = action_map.gate_index
        self.dt_s = float(options.sim.dt_s)
        self.period = int(getattr(options, "broadcast_period_steps", 1))
        self.channel = options.sim.channel
        self.leader_speed = float(options.sim.leader_speed_mps)
        self.n_vehicles = core.n_vehicles
        self._s_col = layout.index["s"]
        self._fields = tuple(getattr(layout, "message_fields", ("s_1",)))
        self._source = message_source if len(self._fields) > 1 else None
        self._s_scale = float(layout.scale[self._s_col])
        self._state: dict[str, np.ndarray] | None = None

    def __getattr__(self, name: str):  # everything else is the analytic core's
        if name == "core":
            raise AttributeError(name)
        return getattr(self.core, name)

    def reset(self, envs: np.ndarray | None = None) -> None:
        """Clear the trigger state (and the core's) of every env or of the selected ones."""
        self.core.reset(envs)
        if envs is None or self._state is None:
            self._state = None
            return
        fresh = self._fresh(1)
        for k, v in self._state.items():
            v[np.asarray(envs)] = fresh[k][0]

    def _fresh(self, E: int) -> dict[str, np.ndarray]:
        V = self.n_vehicles
        return {
            "steps": np.zeros((E, V), dtype=np.int64),  # acts since the reset
            "last_sigma": np.zeros((E, V)),  # m, value of the last message
            "last_extra": np.zeros((E, V)),  # its second value (rate m/s, next stop m)
            "last_t": np.full((E, V), -np.inf),  # s, its sending time (-inf: none)
            "tokens": np.full((E, V), float(self.channel.capacity_bits)),  # bit
            "tx_end": np.full((E, V), -np.inf),  # s, end of the last packet's airtime
            "sent": np.zeros((E, V), dtype=np.int64),  # messages recorded as sent
        }

    def state(self, E: int) -> dict[str, np.ndarray]:
        """The trigger state arrays ``(E, n_vehicles)`` (created on first use)."""
        if self._state is None:
            self._state = self._fresh(E)
        elif self._state["steps"].shape[0] != E:
            raise ValueError(
                f"the event-triggered policy holds state for {self._state['steps'].shape[0]} "
                f"env(s) but got observations of {E}; call reset() before changing the batch"
            )
        return self._state

    def _channel_allows(self, t: np.ndarray, who: np.ndarray, tokens: np.ndarray,
                        tx_end: np.ndarray) -> np.ndarray:  # fmt: skip
        """Whether the channel would send a request now (schedule, busy modem, budget)."""
        cfg = self.channel
        ok = affords_packet(cfg, tokens)
        if cfg.airtime_s > 0.0:
            ok &= ~busy_sending(t, tx_end)
        return ok & tdma_may_start(cfg, t, who, self.n_vehicles)

    def prepare(self, obs: np.ndarray, agents: np.ndarray | None = None) -> dict[str, Any]:
        """Everything the gate decision of this step depends on, without changing the state:
        the core's actions ``out (E, K, act_dim)`` (its gate > 0 marks the leading vehicle),
        and per (env, agent) row, flattened ``(E * K,)``: ``sigma`` (own generalised along-path
        length, m), ``t`` (s), ``tokens`` (the bucket refilled for this step, bit), ``never``
        (nothing sent since the reset), ``since`` (s since the last message, inf if never),
        ``error`` (``sigma`` minus the followers' prediction, m; 0 if never), ``leading``,
        ``allowed`` (the schedule and the channel would send a request now)."""
        out = self.core.act(obs, agents)
        E, K = out.shape[:2]
        who = np.arange(K) if agents is None else np.asarray(agents, dtype=np.intp)
        st = self.state(E)
        idx = (np.repeat(np.arange(E), K), np.tile(who, E))
        x = np.asarray(obs, dtype=np.float64).reshape(E * K, -1)
        sigma = self.core.own_sigma(x[:, self._s_col] * self._s_scale, idx[1])
        steps = st["steps"][idx]
        t = steps * self.dt_s
        tokens = refill_tokens(self.channel, st["tokens"][idx], self.dt_s)
        last_t, last_sigma = st["last_t"][idx], st["last_sigma"][idx]
        never = last_t == -np.inf
        since = np.where(never, np.inf, t - np.where(never, 0.0, last_t))
        extra = st["last_extra"][idx] if self._source is not None else None
        predicted = predicted_s1(self._fields, last_sigma, extra, np.where(never, 0.0, since),
                                 self.leader_speed)  # fmt: skip
        now = None
        if self._source is not None:
            now = np.asarray(self._source(), dtype=np.float64)[idx[0], idx[1], 1]
        allowed = (steps % self.period == 0) & self._channel_allows(
            t, idx[1], tokens, st["tx_end"][idx]
        )
        return {
            "out": out, "idx": idx, "obs": x, "sigma": sigma, "t": t, "steps": steps,
            "tokens": tokens, "never": never, "since": since,
            "error": np.where(never, 0.0, sigma - predicted),
            "leading": out.reshape(E * K, -1)[:, self.gate] > 0.0, "allowed": allowed,
            "extra": now,
        }  # fmt: skip

    def forced(self, pre: dict[str, Any]) -> np.ndarray:
        """Rows that must send whatever the trigger says: nothing sent yet, or the heartbeat
        is due."""
        return pre["never"] | (pre["since"] >= self.max_interval_s - _TIME_EPS_S)

    def trigger(self, pre: dict[str, Any]) -> np.ndarray:
        """The event: the followers' prediction is off by more than the threshold."""
        return self.forced(pre) | (np.abs(pre["error"]) > self.threshold_m)

    def commit(self, pre: dict[str, Any], trigger: np.ndarray) -> np.ndarray:
        """Open the gate of the leading rows whose ``trigger`` holds and whose request the
        channel will send; record the messages and advance the state; returns the actions."""
        st, idx, out = self._state, pre["idx"], pre["out"]
        send = pre["leading"] & trigger & pre["allowed"]
        tokens = pre["tokens"]
        st["tokens"][idx] = np.where(send, np.maximum(tokens - self.channel.packet_bits, 0.0),
                                     tokens)  # fmt: skip
        st["last_t"][idx] = np.where(send, pre["t"], st["last_t"][idx])
        st["last_sigma"][idx] = np.where(send, pre["sigma"], st["last_sigma"][idx])
        if pre.get("extra") is not None:
            st["last_extra"][idx] = np.where(send, pre["extra"], st["last_extra"][idx])
        st["tx_end"][idx] = np.where(send, pre["t"] + self.channel.airtime_s, st["tx_end"][idx])
        st["sent"][idx] += send
        st["steps"][idx] = pre["steps"] + 1
        out[..., self.gate] = np.where(send, 1.0, -1.0).reshape(out.shape[:2])
        return out

    def act(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """``obs (E, K, obs_dim)`` -> actions ``(E, K, act_dim)``: the core's, with the leading
        vehicle's gate opened on events only."""
        pre = self.prepare(obs, agents)
        return self.commit(pre, self.trigger(pre))


class EventTriggerPolicy(AnalyticPolicy):
    """The paper's controller with an event-triggered broadcast (module docstring).

    Args:
        env: a formation env or task (as for :class:`agents.AnalyticPolicy`) with the gate.
        variant, path_variant, current_gains, path_gains, k_v: those of
            :class:`agents.AnalyticPolicy`
            (``variant`` defaults to ``"feedforward"`` here).
        threshold_m: prediction error (m) that triggers a message, > 0 (default 0.05 m).
        max_interval_s: heartbeat (s), in ``(0, leader_timeout_s)``; None (default): half the
            env's ``leader_timeout_s``.
    """

    def __init__(
        self,
        env,
        variant: str = "feedforward",
        path_variant: str = "paper",
        threshold_m: float = 0.05,
        max_interval_s: float | None = None,
        current_gains: CurrentAwareGains | None = None,
        path_gains: PathFollowingGains | None = None,
        k_v: float | None = None,
    ):
        super().__init__(env, variant=variant, path_variant=path_variant,
                         current_gains=current_gains, path_gains=path_gains,
                         k_v=k_v)  # fmt: skip
        inner = getattr(self._task, "inner", self._task)
        source = getattr(inner, "message_values", None) if getattr(inner, "_hand_fields",
                                                                   False) else None  # fmt: skip
        self.core = EventTriggerCore(self.core, inner.options, inner.layout, inner.action_map,
                                     threshold_m, max_interval_s, source)  # fmt: skip
        self.threshold_m = self.core.threshold_m
        self.max_interval_s = self.core.max_interval_s

    @property
    def messages_sent(self) -> np.ndarray | None:
        """Messages each vehicle has recorded as sent since the reset, ``(num_envs,
        n_vehicles)``; None before the first ``act``."""
        st = self.core._state
        return None if st is None else st["sent"].copy()
