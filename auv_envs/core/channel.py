"""Batched broadcast acoustic channel between the vehicles of each environment.

Every vehicle (sender ``S``) may broadcast one scalar per step to all other vehicles of its env
(receivers ``R``). All link quantities are held in ``(num_envs, S, R)`` tensors with
``S == R == n_vehicles``; the diagonal ``S == R`` is never used or delivered. Units are SI: s, m,
bit, bit/s, dB.

Model (see the "Acoustic channel figures" of the method notes):

* **Payload.** Each message carries one value encoded with ``message_bits`` bits (plus the
  optional header, timestamp and frame padding of "Packet timing" below). The receiver
  decodes :func:`quantize` of the sent value (float32 cast, or uniform fixed point over
  ``[value_min, value_max]``).
* **Bandwidth budget.** Each sender owns a token bucket of ``capacity_bits`` that refills at
  ``bandwidth_bps``; sending a message costs ``packet_bits`` (``message_bits`` at the defaults).
  A requested transmission with too few tokens is not sent (``dropped_budget``). Buckets start
  full after a reset.
* **Propagation.** The delay is ``range / sound_speed_mps`` (3-D range between the vehicles at the
  time of sending) when ``propagation_delay`` is on, else zero.
* **Loss**: ``"none"``; ``"bernoulli"`` with ``loss_probability`` (independent per link and
  message); ``"snr"``: ``SNR = SL - TL - NL`` with ``TL = 20 log10(max(r, 1 m)) + alpha r /
  1000`` and ``NL = 50 + 10 log10(B)``, success probability ``logistic((SNR -
  snr_threshold_db) / snr_width_db)`` (independent per link and message); or
  ``"gilbert_elliott"``, bursts (below).
* **Gilbert-Elliott bursts.** Every link (env, sender, receiver) carries a two-state Markov
  chain, good (0) or bad (1), in ``ge_state``. It advances once per message put on the link
  (a message the sender actually sends; requests dropped by the budget, the schedule or a busy
  transmitter do not count): from good to bad with probability ``ge_p_good_to_bad``, from bad
  to good with ``ge_p_bad_to_good`` (per message, not per second), then the message is lost
  with ``ge_loss_good`` or ``ge_loss_bad`` according to the new state. After a reset the state
  is undrawn (``-1``): the first message on the link draws it from the stationary distribution
  ``pi_bad = p_gb / (p_gb + p_bg)``, so the loss process is stationary from the first message.
  Stationary loss rate ``pi_good l_good + pi_bad l_bad``; mean stay in the bad state ``1 /
  p_bg`` messages (with ``l_good = 0, l_bad = 1``: the mean run of consecutive losses).
* **Blackout** (``blackout_start_s``, ``blackout_end_s``; off when None): a message whose
  arrival (delivery) time falls in ``[start, end)`` (env time, s) is lost and counted in
  ``blackout_lost_count`` only (the loss model's draw and Gilbert-Elliott transition are still
  made, and it is not counted in ``lost_count``). Like a loss-model loss, it leaves the pending
  slot untouched and, in airtime mode, does not occupy the receiver.

Random draws (from ``rng``, one per step whoever transmits): none with ``"none"``; an ``(E, S,
R)`` uniform draw with ``"bernoulli"`` / ``"snr"`` (a message on link ``(s, r)`` survives if its
draw ``< p_success``); an ``(E, S, R, 2)`` draw with ``"gilbert_elliott"`` (``[..., 0]`` the
transition: good -> bad if ``< p_gb``, bad -> good if ``< p_bg``, undrawn -> bad if ``<
pi_bad``; ``[..., 1]`` the loss: lost if ``< ge_loss_<state>``).

Timing. :meth:`AcousticChannel.step` covers the interval ``(t, t + dt]``. A message sent at step
time ``t`` with delay ``d`` arrives at ``t + d``; it is delivered during the step whose interval
contains the arrival, i.e. it is visible in the ``last_*`` arrays after the first ``step`` call
that ends at or after ``t + d``. In particular a zero-delay message sent during step ``k`` is
already available to receivers at the end of step ``k``. ``last_rx_time_s`` stores the exact
arrival time ``t + d`` and ``last_tx_time_s`` the sending time ``t``, so the age of the
information at time ``t'`` is ``t' - last_tx_time_s`` (:meth:`AcousticChannel.age_s`).

Without airtime (the default) each link has a single pending slot: a newer (successfully
propagating) message overwrites a still undelivered older one on the same link, whose content is
then lost (counted in ``overwritten_count``); a message lost in the channel leaves the pending
slot untouched. Pending messages that arrive within the current step are delivered before new
messages are written, so an overwrite only discards messages that would have arrived after this
step. Consequence: a sender that transmits more often than the link delay (``range /
sound_speed_mps`` greater than its send interval; at the defaults ``min_interval_s = 0.32 s``,
i.e. ranges beyond about 480 m) starves that link, since every message is overwritten in flight;
throttle the transmit schedule if needed. Multipath is not modelled.

Packet timing (off by default; the defaults reproduce the instantaneous model above bit for
bit). A packet holds ``packet_bits = header_bits + message_bits (+ timestamp_bits if
timestamped)`` bits, rounded up to whole ``frame_bits`` frames when given; ``packet_bits`` is what
the budget charges and what ``bits_sent`` counts. With ``bit_rate_bps`` and/or ``preamble_s`` it
occupies the medium for its **airtime** ``A = preamble_s + packet_bits / bit_rate_bps``
(``preamble_s`` alone when ``bit_rate_bps`` is None): sent at ``t``, it is received at receiver
``r`` over ``[t + d_r, t + d_r + A]`` (``d_r`` the range delay) and decoded, i.e. delivered, at
its end ``t + A + d_r`` (``last_rx_time_s``). With ``A > 0`` ("airtime mode"):

* **One transmitter.** A vehicle cannot start a packet while its previous one is still on the
  air (``t < t_prev + A``): the request is not sent and costs nothing (``dropped_busy``). So a
  sender puts at most one packet per airtime on the medium, whatever it requests.
* **Half duplex** (``half_duplex=True``): a vehicle cannot receive while it transmits; a packet
  whose reception interval at ``r`` overlaps one of ``r``'s own transmissions is lost at ``r``
  (``half_duplex_lost_count``).
* **Collisions** (``collisions=True``): two packets from different senders whose reception
  intervals overlap at a receiver are both lost there (``collided_count``). A packet lost to a
  collision or to half duplex still occupies the receiver (it can collide with a third one); a
  packet lost to the loss model does not.
* Intervals that only touch (end of one == start of the other, within 1e-9 s) do not overlap.
* In flight, each link holds up to ``INFLIGHT_DEPTH`` packets (``inflight_*`` arrays, ``(E, S,
  R, K)``), enough unless the range delay exceeds about three airtimes; beyond that the oldest
  is dropped (``overwritten_count``). The single-slot ``pending_*`` arrays stay empty.
* Airtime mode has its compiled step too (``channel_kernel._airtime_kernel``, bit for bit the
  NumPy path; ``use_kernel = False`` takes the NumPy path).

**TDMA** (``tdma_slot_s``, any mode): time is cut into slots of ``tdma_slot_s``; vehicle ``i``
may start a packet at step time ``t`` only if ``floor(t / slot) mod n_vehicles == i`` and the
packet plus ``tdma_guard_s`` fits in the rest of the slot (``t - slot_start + A + guard <=
slot``); other requests are not sent and cost nothing (``dropped_schedule``). With ``guard >=``
the largest range / sound speed no two packets ever overlap at a receiver. The guard is the
user's responsibility (the channel does not know future ranges); only ``slot >= A + guard`` is
checked. Choose the slot as a multiple of ``dt`` so that a step time falls in every window.

**Timestamps** (``timestamped=True``): every message also carries its sending time in
``timestamp_bits`` bits (charged to the budget), so a receiver knows the true age ``t -
last_tx_time_s``; without it a receiver only knows when the message arrived
(``last_rx_time_s``). The channel keeps both times either way; the observation
(:mod:`auv_envs.tasks.observations`) exposes the one the receiver can know.

**Messages of several values** (``message_fields = M > 1``): a message carries ``M`` values,
each encoded with ``message_bits`` bits (field ``m`` over its own uniform range
:attr:`AcousticChannel.field_min` / ``field_max``, which field 0 shares with the channel's
``[value_min, value_max]``); the packet holds all of them (``packet_bits``). Field 0 travels
through the step above (the compiled steps included, unchanged); the other fields ride with
it: the channel keeps the decoded fields of each sender's last ``FIELD_HISTORY`` packets keyed
by their sending time, and when a packet is delivered the receiver decodes the fields of the
packet with that sending time (``last_tx_time_s``), into ``last_fields`` ``(E, S, R, M)``
(``last_fields[..., 0] == last_value``). A delivered packet whose fields have left the history
(more than ``FIELD_HISTORY`` newer sends of its sender still in flight, far beyond any
range of a formation) raises ``RuntimeError`` rather than decode wrong values.

Reading the receiver side: ``last_value[e, s, r]`` is the latest value receiver ``r`` of env ``e``
has decoded from sender ``s`` (``no_message_value``, NaN by default, if ``last_rx_time_s`` is
``-inf``); :meth:`AcousticChannel.received` returns the ``(num_envs, S)`` slice seen by one
receiver.

Code: the parameters are :mod:`auv_envs.core.channel_config`, the links and loss models
:mod:`auv_envs.core.channel_links`, the transmit schedule (TDMA, token buckets, one
transmitter) :mod:`auv_envs.core.channel_schedule`, the compiled step
:mod:`auv_envs.core.channel_kernel`; this module holds the channel's state machine,
:class:`AcousticChannel`, and re-exports their names.
"""

from __future__ import annotations

import numpy as np

from auv_envs.core.channel_config import (
    _TIME_EPS_S,
    _TOKEN_RTOL,
    GE_UNDRAWN,
    INFLIGHT_DEPTH,
    LOSS_MODELS,
    QUANTIZATIONS,
    ChannelConfig,
)
from auv_envs.core.channel_kernel import _NO_DRAWS, _airtime_kernel, _channel_kernel
from auv_envs.core.channel_links import (
    link_ranges,
    noise_level_db,
    packet_success_probability,
    quantize,
    quantize_fields,
    snr_db,
    transmission_loss_db,
)
from auv_envs.core.channel_schedule import (
    affords_packet,
    busy_sending,
    refill_tokens,
    tdma_may_start,
)

__all__ = [
    "INFLIGHT_DEPTH",
    "LOSS_MODELS",
    "GE_UNDRAWN",
    "QUANTIZATIONS",
    "AcousticChannel",
    "ChannelConfig",
    "affords_packet",
    "busy_sending",
    "noise_level_db",
    "packet_success_probability",
    "quantize",
    "quantize_fields",
    "refill_tokens",
    "snr_db",
    "tdma_may_start",
    "transmission_loss_db",
]


# ---------------------------------------------------------------------------------------------
# Stateful batched channel
# ---------------------------------------------------------------------------------------------


#: packets per sender whose fields the channel keeps for delivery (messages of several values)
FIELD_HISTORY = 64


class AcousticChannel:
    """Batched broadcast channel for ``num_envs`` envs of ``n_vehicles`` vehicles each.

    Per-sender arrays ``(E, V)``:
        tokens: bits available in each sender's bucket.
        bits_sent: bits put on the channel during the last step (0 or packet_bits).
        dropped_budget: a transmission was requested last step but the bucket was too low.
        dropped_busy: requested while the sender's previous packet was still on the air.
        dropped_schedule: requested outside the sender's TDMA slot.
        tx_start_s, tx_end_s: interval of the sender's latest packet on the air (airtime mode;
            ``-inf`` before the first).
        sent_count, dropped_budget_count, dropped_busy_count, dropped_schedule_count,
        bits_sent_total: cumulative since reset.
    Per-link arrays ``(E, S, R)`` (sender S, receiver R; the diagonal stays empty):
        pending_value, pending_tx_time_s, pending_arrival_s: message in flight
            (``pending_arrival_s = inf`` when none; unused in airtime mode).
        last_value: latest decoded value of S at R (``no_message_value`` if never).
        last_rx_time_s: arrival (decoding) time of that message (-inf if never).
        last_tx_time_s: sending time of that message (-inf if never).
        last_fields: ``(E, S, R, M)`` every value of that message (kept when ``message_fields
            = M > 1``; ``last_fields[..., 0]`` is then ``last_value``).
        delivered: a message was delivered during the last step.
        delivered_count, lost_count, overwritten_count, collided_count,
        half_duplex_lost_count, blackout_lost_count: cumulative since reset.
        ge_state: Gilbert-Elliott state of the link, int8: 0 good, 1 bad, ``GE_UNDRAWN`` (-1)
            before its first message since reset (stays -1 with other loss models).
    Per-link in-flight packets ``(E, S, R, INFLIGHT_DEPTH)`` (airtime mode only):
        inflight_value, inflight_tx_time_s, inflight_rx_start_s, inflight_rx_end_s,
        inflight_occupied (the packet's signal is still due at R), inflight_decodable (not yet
        lost to a collision or to half duplex).
    """

    def __init__(
        self,
        config: ChannelConfig,
        num_envs: int,
        n_vehicles: int,
        *,
        no_message_value: float = np.nan,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"AcousticChannel num_envs must be >= 1, got {num_envs!r}")
        if n_vehicles < 1:
            raise ValueError(f"AcousticChannel n_vehicles must be >= 1, got {n_vehicles!r}")
        self.config = config
        self.num_envs = int(num_envs)
        self.n_vehicles = int(n_vehicles)
        self.no_message_value = float(no_message_value)
        #: airtime mode (packets occupy the medium)
        self.airtime_mode = config.airtime_s > 0.0
        e, v, k = self.num_envs, self.n_vehicles, INFLIGHT_DEPTH
        self._offdiag = ~np.eye(v, dtype=bool)[None]  # (1, S, R)
        self.tokens = np.empty((e, v))
        self.bits_sent = np.empty((e, v))
        self.dropped_budget = np.empty((e, v), dtype=bool)
        self.dropped_busy = np.empty((e, v), dtype=bool)
        self.dropped_schedule = np.empty((e, v), dtype=bool)
        self.tx_start_s = np.empty((e, v))
        self.tx_end_s = np.empty((e, v))
        self.sent_count = np.empty((e, v), dtype=np.int64)
        self.dropped_budget_count = np.empty((e, v), dtype=np.int64)
        self.dropped_busy_count = np.empty((e, v), dtype=np.int64)
        self.dropped_schedule_count = np.empty((e, v), dtype=np.int64)
        self.bits_sent_total = np.empty((e, v))
        self.pending_value = np.empty((e, v, v))
        self.pending_tx_time_s = np.empty((e, v, v))
        self.pending_arrival_s = np.empty((e, v, v))
        self.last_value = np.empty((e, v, v))
        self.last_rx_time_s = np.empty((e, v, v))
        self.last_tx_time_s = np.empty((e, v, v))
        self.delivered = np.empty((e, v, v), dtype=bool)
        self.delivered_count = np.empty((e, v, v), dtype=np.int64)
        self.lost_count = np.empty((e, v, v), dtype=np.int64)
        self.overwritten_count = np.empty((e, v, v), dtype=np.int64)
        self.collided_count = np.empty((e, v, v), dtype=np.int64)
        self.half_duplex_lost_count = np.empty((e, v, v), dtype=np.int64)
        self.blackout_lost_count = np.empty((e, v, v), dtype=np.int64)
        self.ge_state = np.empty((e, v, v), dtype=np.int8)
        q = (e, v, v, k) if self.airtime_mode else (e, v, v, 0)
        self.inflight_value = np.empty(q)
        self.inflight_tx_time_s = np.empty(q)
        self.inflight_rx_start_s = np.empty(q)
        self.inflight_rx_end_s = np.empty(q)
        self.inflight_occupied = np.empty(q, dtype=bool)
        self.inflight_decodable = np.empty(q, dtype=bool)
        #: values per message and, per field, the range of the uniform quantiser (field 0: the
        #: channel's own; see the module docstring)
        self.n_fields = int(config.message_fields)
        m = self.n_fields
        self.field_min = np.full(m, float(config.value_min))
        self.field_max = np.full(m, float(config.value_max))
        self.last_fields = np.empty((e, v, v, m))
        d = FIELD_HISTORY if m > 1 else 0
        self._sent_time = np.empty((e, v, d))
        self._sent_fields = np.empty((e, v, d, m))
        self._sent_next = np.zeros((e, v), dtype=np.intp)
        #: use the compiled step (same semantics, in place) when Numba is installed
        self.use_kernel = True
        self.reset(None)

    def set_field_ranges(self, value_min, value_max) -> None:
        """The uniform quantiser's range of every field (``(M,)`` each; field 0 must keep the
        channel's ``[value_min, value_max]``, which its compiled step uses)."""
        lo = np.asarray(value_min, dtype=np.float64).reshape(-1)
        hi = np.asarray(value_max, dtype=np.float64).reshape(-1)
        cfg = self.config
        if lo.shape != (self.n_fields,) or hi.shape != (self.n_fields,):
            raise ValueError(f"field ranges must have {self.n_fields} entries (message_fields)")
        if lo[0] != cfg.value_min or hi[0] != cfg.value_max:
            raise ValueError("field 0 keeps the channel's [value_min, value_max]")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(f"field ranges must be finite with max > min, got {lo}, {hi}")
        self.field_min, self.field_max = lo, hi

    # -- state management ---------------------------------------------------------------------

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Empty the selected envs (boolean ``(num_envs,)``; ``None`` = all): full buckets,
        nothing pending or received, counters zeroed, Gilbert-Elliott states undrawn."""
        # indices, not the mask: cheaper for a few of many envs (auto-resets)
        m = slice(None) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        self.tokens[m] = self.config.capacity_bits
        self.bits_sent[m] = 0.0
        for name in ("dropped_budget", "dropped_busy", "dropped_schedule", "delivered",
                     "inflight_occupied", "inflight_decodable"):  # fmt: skip
            getattr(self, name)[m] = False
        for name in ("sent_count", "dropped_budget_count", "dropped_busy_count",
                     "dropped_schedule_count", "delivered_count", "lost_count",
                     "overwritten_count", "collided_count", "half_duplex_lost_count",
                     "blackout_lost_count"):  # fmt: skip
            getattr(self, name)[m] = 0
        self.ge_state[m] = GE_UNDRAWN
        self.bits_sent_total[m] = 0.0
        self.tx_start_s[m] = -np.inf
        self.tx_end_s[m] = -np.inf
        self.pending_value[m] = 0.0
        self.pending_tx_time_s[m] = -np.inf
        self.pending_arrival_s[m] = np.inf
        self.last_value[m] = self.no_message_value
        self.last_rx_time_s[m] = -np.inf
        self.last_tx_time_s[m] = -np.inf
        self.inflight_value[m] = 0.0
        self.inflight_tx_time_s[m] = -np.inf
        self.inflight_rx_start_s[m] = np.inf
        self.inflight_rx_end_s[m] = np.inf
        self.last_fields[m] = self.no_message_value
        self._sent_time[m] = np.nan
        self._sent_fields[m] = 0.0
        self._sent_next[m] = 0

    # -- step ---------------------------------------------------------------------------------

    def step(
        self,
        t_s: np.ndarray | float,
        dt_s: float,
        positions: np.ndarray,
        transmit: np.ndarray,
        values: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        """Advance the channel over ``(t_s, t_s + dt_s]``.

        Args:
            t_s: current time per env ``(E,)`` (or a scalar), s.
            dt_s: step length, s (> 0).
            positions: vehicle positions ``(E, V, 3)`` (x, y, z) in m at time ``t_s``.
            transmit: ``(E, V)`` bool, which vehicles want to broadcast now.
            values: ``(E, V)`` float, the value each vehicle would send, or ``(E, V, M)``: its
                ``M = message_fields`` values (required when ``M > 1``).
            rng: generator for the per-link loss draws (one ``(E, S, R)`` uniform draw per step
                with ``"bernoulli"`` / ``"snr"``, ``(E, S, R, 2)`` with ``"gilbert_elliott"``,
                none with ``"none"``, regardless of who transmits; see the module docstring).
        """
        if not dt_s > 0.0:
            raise ValueError(f"AcousticChannel.step dt_s must be > 0 s, got {dt_s!r}")
        t = np.broadcast_to(np.asarray(t_s, dtype=np.float64), (self.num_envs,))
        if self.n_fields > 1:
            fields = np.asarray(values, dtype=np.float64)
            if fields.shape != (self.num_envs, self.n_vehicles, self.n_fields):
                raise ValueError(
                    f"values must be (num_envs, n_vehicles, message_fields) = "
                    f"{(self.num_envs, self.n_vehicles, self.n_fields)}, got {fields.shape}"
                )
            self._step_one(t, dt_s, positions, transmit, fields[..., 0], rng)
            self._carry_fields(t, fields)
            return
        self._step_one(t, dt_s, positions, transmit, values, rng)

    def _carry_fields(self, t: np.ndarray, fields: np.ndarray) -> None:
        """Record the fields of the packets sent this step; decode those of the delivered ones
        (see "Messages of several values" in the module docstring)."""
        decoded = quantize_fields(fields, self.config, self.field_min, self.field_max)
        e, v = np.nonzero(self.bits_sent > 0.0)
        k = self._sent_next[e, v]
        self._sent_time[e, v, k] = t[e]
        self._sent_fields[e, v, k] = decoded[e, v]
        self._sent_next[e, v] = (k + 1) % FIELD_HISTORY
        de, ds, dr = np.nonzero(self.delivered)
        if de.size == 0:
            return
        match = self._sent_time[de, ds] == self.last_tx_time_s[de, ds, dr][:, None]
        if not match.any(axis=-1).all():
            raise RuntimeError(
                "a delivered packet's fields have left the channel's history (FIELD_HISTORY "
                "newer packets of its sender in flight)"
            )
        self.last_fields[de, ds, dr] = self._sent_fields[de, ds, match.argmax(axis=-1)]

    def _step_one(self, t, dt_s, positions, transmit, values, rng) -> None:
        """The step of the first field (every field of a one-value message)."""
        if self.config.tdma_slot_s is not None:
            transmit = self._schedule(t, np.asarray(transmit, dtype=bool))
        if self.airtime_mode and _airtime_kernel is not None and self.use_kernel:
            self._step_kernel(t, dt_s, positions, transmit, values, rng)
            return
        if self.airtime_mode:
            self._step_airtime(t, dt_s, positions, np.asarray(transmit, dtype=bool), values, rng)
            return
        if _channel_kernel is not None and self.use_kernel:
            self._step_kernel(t, dt_s, positions, transmit, values, rng)
            return
        t_end = t + dt_s
        self._refill(dt_s)
        self.delivered[...] = False
        self._deliver(t_end)  # older messages arriving this step, before any overwrite
        sent = self._spend(np.asarray(transmit, dtype=bool))
        self._launch(t, sent, positions, values, rng)
        self._deliver(t_end)

    def tdma_allowed(self, t_s: np.ndarray | float) -> np.ndarray:
        """``(E, V)`` bool: who may start a packet at time ``t_s`` under the TDMA schedule
        (all True without one); see the module docstring for the rule."""
        t = np.broadcast_to(np.asarray(t_s, dtype=np.float64), (self.num_envs,))
        sender = np.arange(self.n_vehicles)[None, :]
        allowed = tdma_may_start(self.config, t[:, None], sender, self.n_vehicles)
        return np.broadcast_to(allowed, (self.num_envs, self.n_vehicles)).copy()

    def _schedule(self, t: np.ndarray, transmit: np.ndarray) -> np.ndarray:
        """Drop the requests outside the sender's TDMA slot (counted); the remaining ones."""
        allowed = self.tdma_allowed(t)
        self.dropped_schedule = transmit & ~allowed
        self.dropped_schedule_count += self.dropped_schedule
        return transmit & allowed

    def _refill(self, dt_s: float) -> None:
        self.tokens[...] = refill_tokens(self.config, self.tokens, dt_s)

    def _spend(self, transmit: np.ndarray) -> np.ndarray:
        """Charge the buckets of requesting senders that can afford a packet; (E, V) bool."""
        bits = float(self.config.packet_bits)
        afford = affords_packet(self.config, self.tokens)
        sent = transmit & afford
        self.tokens = np.where(sent, np.maximum(self.tokens - bits, 0.0), self.tokens)
        self.bits_sent = np.where(sent, bits, 0.0)
        self.dropped_budget = transmit & ~afford
        self.sent_count += sent
        self.dropped_budget_count += self.dropped_budget
        self.bits_sent_total += self.bits_sent
        return sent

    def _launch(
        self,
        t: np.ndarray,
        sent: np.ndarray,
        positions: np.ndarray,
        values: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        """Put the messages of ``sent`` senders on every off-diagonal link that survives loss."""
        cfg = self.config
        ranges = link_ranges(np.asarray(positions, dtype=np.float64))
        links = sent[:, :, None] & self._offdiag  # (E, S, R)
        if cfg.propagation_delay:
            arrival = t[:, None, None] + ranges / cfg.sound_speed_mps
        else:
            arrival = np.broadcast_to(t[:, None, None], links.shape)
        links = self._survivors(links, ranges, arrival, rng)
        decoded = quantize(np.asarray(values, dtype=np.float64), cfg)[:, :, None]
        self.overwritten_count += links & np.isfinite(self.pending_arrival_s)
        self.pending_value = np.where(links, decoded, self.pending_value)
        self.pending_tx_time_s = np.where(links, t[:, None, None], self.pending_tx_time_s)
        self.pending_arrival_s = np.where(links, arrival, self.pending_arrival_s)

    def _survivors(
        self,
        links: np.ndarray,
        ranges: np.ndarray,
        arrival: np.ndarray,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The messages of ``links`` (E, S, R) that survive the loss model and the blackout.

        ``arrival`` is each message's delivery time (s); losses are counted (the blackout
        first, see the module docstring).
        """
        cfg = self.config
        if cfg.loss_model == "gilbert_elliott":
            ok = self._gilbert_elliott_ok(links, rng)
        elif cfg.loss_model != "none":
            ok = rng.random(ranges.shape) < packet_success_probability(ranges, cfg)
        else:
            ok = None
        if cfg.has_blackout:
            dark = links & (arrival >= cfg.blackout_start_s) & (arrival < cfg.blackout_end_s)
            self.blackout_lost_count += dark
            links = links & ~dark
        if ok is not None:
            self.lost_count += links & ~ok
            links = links & ok
        return links

    def _gilbert_elliott_ok(self, links: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Advance the chains of ``links`` (E, S, R) by one message; which messages survive."""
        cfg = self.config
        u = rng.random(links.shape + (2,))
        u_move, u_loss = u[..., 0], u[..., 1]
        state = self.ge_state
        bad = np.where(
            state == GE_UNDRAWN,
            u_move < cfg.ge_stationary_bad,
            np.where(state == 0, u_move < cfg.ge_p_good_to_bad, ~(u_move < cfg.ge_p_bad_to_good)),
        )
        self.ge_state = np.where(links, bad.astype(np.int8), state)
        return ~(u_loss < np.where(bad, cfg.ge_loss_bad, cfg.ge_loss_good))

    def _deliver(self, t_end: np.ndarray) -> None:
        """Move pending messages with arrival <= ``t_end`` (per env) into the ``last_*`` arrays."""
        due = self.pending_arrival_s <= t_end[:, None, None]
        self.last_value = np.where(due, self.pending_value, self.last_value)
        self.last_rx_time_s = np.where(due, self.pending_arrival_s, self.last_rx_time_s)
        self.last_tx_time_s = np.where(due, self.pending_tx_time_s, self.last_tx_time_s)
        self.pending_arrival_s = np.where(due, np.inf, self.pending_arrival_s)
        self.delivered |= due
        self.delivered_count += due

    # -- airtime mode (the NumPy reference of channel_kernel._airtime_kernel) -------------------

    def _step_airtime(self, t, dt_s, positions, transmit, values, rng) -> None:
        """One step with packets that occupy the medium (see "Packet timing")."""
        airtime = self.config.airtime_s
        self._refill(dt_s)
        self.delivered[...] = False
        busy = busy_sending(t[:, None], self.tx_end_s)
        self.dropped_busy = transmit & busy
        self.dropped_busy_count += self.dropped_busy
        sent = self._spend(transmit & ~busy)
        self.tx_start_s = np.where(sent, t[:, None], self.tx_start_s)
        self.tx_end_s = np.where(sent, t[:, None] + airtime, self.tx_end_s)
        if self.config.half_duplex:
            self._deafen_inflight(sent)
        self._enqueue(t, sent, positions, values, rng)
        if self.config.collisions:
            self._collide()
        self._deliver_inflight(t + dt_s)

    def _lose(self, hit: np.ndarray, counter: np.ndarray) -> None:
        """Mark the decodable in-flight packets of ``hit`` (E, S, R, K) lost, counted once."""
        newly = hit & self.inflight_decodable
        counter += newly.sum(axis=-1)
        self.inflight_decodable &= ~newly

    def _deafen_inflight(self, sent: np.ndarray) -> None:
        """Receivers that started a packet now lose the in-flight packets overlapping it."""
        start = self.tx_start_s[:, None, :, None]  # (E, 1, R, 1): receiver's own packet
        end = self.tx_end_s[:, None, :, None]
        hit = (
            self.inflight_occupied
            & sent[:, None, :, None]
            & (self.inflight_rx_start_s < end - _TIME_EPS_S)
            & (self.inflight_rx_end_s > start + _TIME_EPS_S)
        )
        self._lose(hit, self.half_duplex_lost_count)

    def _enqueue(self, t, sent, positions, values, rng) -> None:
        """Put the packets of ``sent`` senders in flight on every link that survives loss."""
        cfg = self.config
        ranges = link_ranges(np.asarray(positions, dtype=np.float64))
        links = sent[:, :, None] & self._offdiag  # (E, S, R)
        delay = ranges / cfg.sound_speed_mps if cfg.propagation_delay else np.zeros_like(ranges)
        rx_start = t[:, None, None] + delay
        rx_end = rx_start + cfg.airtime_s
        links = self._survivors(links, ranges, rx_end, rng)
        decodable = np.ones_like(links)
        if cfg.half_duplex:  # the receiver's own latest packet overlaps the reception
            deaf = (self.tx_start_s[:, None, :] < rx_end - _TIME_EPS_S) & (
                self.tx_end_s[:, None, :] > rx_start + _TIME_EPS_S
            )
            self.half_duplex_lost_count += links & deaf
            decodable = ~deaf
        occupied = self.inflight_occupied
        has_free = ~occupied.all(axis=-1)
        oldest = np.where(occupied, self.inflight_rx_end_s, np.inf).argmin(axis=-1)
        slot = np.where(has_free, (~occupied).argmax(axis=-1), oldest)
        e, s, r = np.nonzero(links)
        k = slot[e, s, r]
        evicted = ~has_free[e, s, r] & self.inflight_decodable[e, s, r, k]
        np.add.at(self.overwritten_count, (e[evicted], s[evicted], r[evicted]), 1)
        decoded = quantize(np.asarray(values, dtype=np.float64), cfg)
        self.inflight_value[e, s, r, k] = decoded[e, s]
        self.inflight_tx_time_s[e, s, r, k] = t[e]
        self.inflight_rx_start_s[e, s, r, k] = rx_start[e, s, r]
        self.inflight_rx_end_s[e, s, r, k] = rx_end[e, s, r]
        self.inflight_occupied[e, s, r, k] = True
        self.inflight_decodable[e, s, r, k] = decodable[e, s, r]

    def _collide(self) -> None:
        """Packets of different senders overlapping at a receiver are all lost there."""
        V, K = self.n_vehicles, INFLIGHT_DEPTH
        occupied = self.inflight_occupied
        # only envs where some receiver has packets of two or more senders in flight
        busy_env = (occupied.any(axis=-1).sum(axis=1) >= 2).any(axis=1)
        if not busy_env.any():
            return
        envs = np.flatnonzero(busy_env)
        n = envs.size

        def per_receiver(x: np.ndarray) -> np.ndarray:  # (n, S, R, K) -> (n, R, S * K)
            return x[envs].transpose(0, 2, 1, 3).reshape(n, V, V * K)

        occ = per_receiver(occupied)
        a, b = per_receiver(self.inflight_rx_start_s), per_receiver(self.inflight_rx_end_s)
        sender = np.repeat(np.arange(V), K)
        other = sender[:, None] != sender[None, :]
        overlap = (
            occ[..., :, None]
            & occ[..., None, :]
            & other
            & (a[..., :, None] < b[..., None, :] - _TIME_EPS_S)
            & (a[..., None, :] < b[..., :, None] - _TIME_EPS_S)
        )
        hit = np.zeros_like(occupied)
        hit[envs] = overlap.any(axis=-1).reshape(n, V, V, K).transpose(0, 2, 1, 3)
        self._lose(hit, self.collided_count)

    def _deliver_inflight(self, t_end: np.ndarray) -> None:
        """Deliver the decodable packets ending by ``t_end``; free every packet that ended."""
        due = self.inflight_occupied & (self.inflight_rx_end_s <= t_end[:, None, None, None])
        ok = due & self.inflight_decodable
        n_ok = ok.sum(axis=-1)
        got = n_ok > 0
        k = np.where(ok, self.inflight_rx_end_s, -np.inf).argmax(axis=-1)[..., None]

        def newest(x: np.ndarray) -> np.ndarray:
            return np.take_along_axis(x, k, axis=-1)[..., 0]

        self.last_value = np.where(got, newest(self.inflight_value), self.last_value)
        self.last_rx_time_s = np.where(got, newest(self.inflight_rx_end_s), self.last_rx_time_s)
        self.last_tx_time_s = np.where(got, newest(self.inflight_tx_time_s), self.last_tx_time_s)
        self.delivered |= got
        self.delivered_count += n_ok
        self.inflight_occupied &= ~due
        self.inflight_decodable &= ~due

    def _kernel_params(self) -> tuple[int, np.ndarray]:
        """The compiled step's loss-model code and parameter vector (the config is frozen:
        worked out once per channel)."""
        cached = getattr(self, "_kparams", None)
        if cached is None:
            cfg = self.config
            dark = (cfg.blackout_start_s, cfg.blackout_end_s) if cfg.has_blackout else (
                np.inf, np.inf)  # fmt: skip
            prm = np.array([
                cfg.bandwidth_bps, cfg.capacity_bits, float(cfg.packet_bits), _TOKEN_RTOL,
                cfg.sound_speed_mps, 1.0 if cfg.propagation_delay else 0.0, cfg.loss_probability,
                cfg.source_level_db - noise_level_db(cfg.bandwidth_hz), cfg.absorption_db_per_km,
                cfg.snr_threshold_db, cfg.snr_width_db, cfg.ge_p_good_to_bad,
                cfg.ge_p_bad_to_good, cfg.ge_loss_good, cfg.ge_loss_bad, cfg.ge_stationary_bad,
                dark[0], dark[1],
            ])  # fmt: skip
            cached = self._kparams = (LOSS_MODELS.index(cfg.loss_model), prm)
        return cached

    def kernel_inputs(self, transmit, values, rng) -> tuple:
        """``(transmit, decoded, draws, code, params)`` of the compiled step
        (``_channel_kernel_impl``): the requests as contiguous bools, the values a receiver
        decodes, this step's loss draws (``(E, S, R, n)``: n = 1 for bernoulli / snr, 2 for
        gilbert_elliott, none for ``"none"``), the loss-model code and the parameter vector."""
        cfg = self.config
        code, prm = self._kernel_params()
        e, v = self.num_envs, self.n_vehicles
        if code == 0:
            draws = _NO_DRAWS
        elif code == 3:
            draws = rng.random((e, v, v, 2))
        else:
            draws = rng.random((e, v, v)).reshape(e, v, v, 1)
        decoded = values if cfg.quantization == "float64" else quantize(values, cfg)
        return (np.ascontiguousarray(transmit, dtype=np.bool_),
                np.ascontiguousarray(decoded, dtype=np.float64), draws, code, prm)  # fmt: skip

    def kernel_state(self) -> tuple[np.ndarray, ...]:
        """The arrays the compiled step updates in place, in its argument order."""
        return (self.tokens, self.bits_sent, self.dropped_budget, self.sent_count,
                self.dropped_budget_count, self.bits_sent_total, self.pending_value,
                self.pending_tx_time_s, self.pending_arrival_s, self.last_value,
                self.last_rx_time_s, self.last_tx_time_s, self.delivered, self.delivered_count,
                self.lost_count, self.overwritten_count, self.ge_state,
                self.blackout_lost_count)  # fmt: skip

    def airtime_state(self) -> tuple:
        """The airtime kernel's last argument (``_airtime_kernel``): ``(airtime_mode, params,
        *arrays)`` with params ``[airtime_s, _TIME_EPS_S, half_duplex, collisions,
        source_level_db, noise level (dB)]`` and the airtime arrays it updates in place
        (dropped_busy, dropped_busy_count, tx_start_s, tx_end_s, collided_count,
        half_duplex_lost_count and the six ``inflight_*``)."""
        prm = getattr(self, "_aparams", None)
        if prm is None:
            cfg = self.config
            prm = self._aparams = np.array([
                cfg.airtime_s, _TIME_EPS_S, float(cfg.half_duplex), float(cfg.collisions),
                cfg.source_level_db, noise_level_db(cfg.bandwidth_hz),
            ])  # fmt: skip
        return (self.airtime_mode, prm, self.dropped_busy, self.dropped_busy_count,
                self.tx_start_s, self.tx_end_s, self.collided_count, self.half_duplex_lost_count,
                self.inflight_value, self.inflight_tx_time_s, self.inflight_rx_start_s,
                self.inflight_rx_end_s, self.inflight_occupied,
                self.inflight_decodable)  # fmt: skip

    def _step_kernel(self, t, dt_s, positions, transmit, values, rng) -> None:
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        inputs = self.kernel_inputs(transmit, values, rng)
        if self.airtime_mode:
            _airtime_kernel(t, float(dt_s), pos, *inputs, *self.kernel_state(),
                            self.airtime_state())  # fmt: skip
        else:
            _channel_kernel(t, float(dt_s), pos, *inputs, *self.kernel_state())

    # -- receiver-side helpers ----------------------------------------------------------------

    def received(self, receiver_index: int) -> np.ndarray:
        """Latest values ``(E, S)`` decoded by vehicle ``receiver_index`` from every sender.

        Entry ``[:, receiver_index]`` (itself) is always ``no_message_value``.
        """
        return self.last_value[:, :, receiver_index]

    def has_received(self) -> np.ndarray:
        """``(E, S, R)`` bool: receiver R has decoded at least one message from S since reset."""
        return np.isfinite(self.last_rx_time_s)

    def age_s(self, t_s: np.ndarray | float) -> np.ndarray:
        """Age of the latest delivered information ``(E, S, R)`` at time ``t_s`` (s).

        ``t_s - last_tx_time_s`` (time since the message was *sent*); ``inf`` if never received.
        """
        t = np.broadcast_to(np.asarray(t_s, dtype=np.float64), (self.num_envs,))
        return t[:, None, None] - self.last_tx_time_s
