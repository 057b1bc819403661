"""Batched broadcast acoustic channel between the vehicles of each environment.

Every vehicle (sender ``S``) may broadcast one scalar per step to all other vehicles of its env
(receivers ``R``). All link quantities are held in ``(num_envs, S, R)`` tensors with
``S == R == n_vehicles``; the diagonal ``S == R`` is never used or delivered. Units are SI: s, m,
bit, bit/s, dB.

Model (see the "Acoustic channel figures" of the method notes):

* **Payload.** Each message carries one value encoded with ``message_bits`` bits. The receiver
  decodes :func:`quantize` of the sent value (float32 cast, or uniform fixed point over
  ``[value_min, value_max]``).
* **Bandwidth budget.** Each sender owns a token bucket of ``capacity_bits`` that refills at
  ``bandwidth_bps``; sending a message costs ``message_bits``. A requested transmission with too
  few tokens is not sent (``dropped_budget``). Buckets start full after a reset.
* **Propagation.** The delay is ``range / sound_speed_mps`` (3-D range between the vehicles at the
  time of sending) when ``propagation_delay`` is on, else zero.
* **Loss** (drawn independently per link and message): ``"none"``; ``"bernoulli"`` with
  ``loss_probability``; or ``"snr"``: ``SNR = SL - TL - NL`` with
  ``TL = 20 log10(max(r, 1 m)) + alpha r / 1000`` and ``NL = 50 + 10 log10(B)``, success
  probability ``logistic((SNR - snr_threshold_db) / snr_width_db)``.

Timing. :meth:`AcousticChannel.step` covers the interval ``(t, t + dt]``. A message sent at step
time ``t`` with delay ``d`` arrives at ``t + d``; it is delivered during the step whose interval
contains the arrival, i.e. it is visible in the ``last_*`` arrays after the first ``step`` call
that ends at or after ``t + d``. In particular a zero-delay message sent during step ``k`` is
already available to receivers at the end of step ``k``. ``last_rx_time_s`` stores the exact
arrival time ``t + d`` and ``last_tx_time_s`` the sending time ``t``, so the age of the
information at time ``t'`` is ``t' - last_tx_time_s`` (:meth:`AcousticChannel.age_s`).

Each link has a single pending slot: a newer (successfully propagating) message overwrites a
still undelivered older one on the same link, whose content is then lost (counted in
``overwritten_count``); a message lost in the channel leaves the pending slot untouched. Pending
messages that arrive within the current step are delivered before new messages are written, so an
overwrite only discards messages that would have arrived after this step. Consequence: a sender
that transmits more often than the link delay (``range / sound_speed_mps`` greater than its send
interval; at the defaults ``min_interval_s = 0.32 s``, i.e. ranges beyond about 480 m) starves that
link, since every message is overwritten in flight; throttle the transmit schedule if needed.
Collisions, half-duplex operation and multipath are not modelled.

Reading the receiver side: ``last_value[e, s, r]`` is the latest value receiver ``r`` of env ``e``
has decoded from sender ``s`` (``no_message_value``, NaN by default, if ``last_rx_time_s`` is
``-inf``); :meth:`AcousticChannel.received` returns the ``(num_envs, S)`` slice seen by one
receiver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "LOSS_MODELS",
    "QUANTIZATIONS",
    "AcousticChannel",
    "ChannelConfig",
    "noise_level_db",
    "packet_success_probability",
    "quantize",
    "snr_db",
    "transmission_loss_db",
]

LOSS_MODELS = ("none", "bernoulli", "snr")
QUANTIZATIONS = ("float32", "float64", "uniform")
_FLOAT_BITS = {"float32": 32, "float64": 64}
_TOKEN_RTOL = 1e-9  # relative slack when comparing accumulated tokens with a message size


def _fail(name: str, requirement: str, value: object) -> None:
    raise ValueError(f"ChannelConfig.{name} must be {requirement}, got {value!r}")


@dataclass(frozen=True)
class ChannelConfig:
    """Parameters of the acoustic broadcast channel (SI units, levels in dB).

    Attributes:
        message_bits: payload size of one message (bit), integer >= 1.
        quantization: ``"float32"`` (needs 32 bits), ``"float64"`` (needs 64 bits) or
            ``"uniform"`` fixed point with ``2**message_bits`` levels over
            ``[value_min, value_max]`` (message_bits <= 64).
        value_min, value_max: range of the uniform quantiser (same unit as the values).
        bandwidth_bps: token refill rate per sender (bit/s), > 0.
        bucket_capacity_bits: token-bucket depth (bit), >= message_bits; ``None`` means
            ``max(message_bits, bandwidth_bps * 1 s)``.
        sound_speed_mps: speed of sound (m/s), > 0.
        propagation_delay: apply the delay range / sound_speed_mps.
        loss_model: ``"none"``, ``"bernoulli"`` or ``"snr"``.
        loss_probability: per-link loss probability of the Bernoulli model, in [0, 1].
        source_level_db: source level SL (dB re 1 uPa at 1 m).
        absorption_db_per_km: absorption coefficient alpha (dB/km), >= 0.
        bandwidth_hz: receiver bandwidth B for the noise level (Hz), > 0.
        snr_threshold_db: SNR at which packet success probability is 1/2 (dB).
        snr_width_db: logistic width of the success curve (dB), > 0.
    """

    message_bits: int = 32
    quantization: str = "float32"
    value_min: float = 0.0
    value_max: float = 1000.0
    bandwidth_bps: float = 100.0
    bucket_capacity_bits: float | None = None
    sound_speed_mps: float = 1500.0
    propagation_delay: bool = True
    loss_model: str = "none"
    loss_probability: float = 0.0
    source_level_db: float = 168.0
    absorption_db_per_km: float = 6.0
    bandwidth_hz: float = 5000.0
    snr_threshold_db: float = 10.0
    snr_width_db: float = 2.0

    def __post_init__(self) -> None:
        self._validate_payload()
        self._validate_budget()
        self._validate_propagation()

    def _validate_payload(self) -> None:
        bits = self.message_bits
        if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or bits < 1:
            _fail("message_bits", "an integer >= 1", bits)
        if self.quantization not in QUANTIZATIONS:
            _fail("quantization", f"one of {QUANTIZATIONS}", self.quantization)
        if self.quantization in _FLOAT_BITS and bits != _FLOAT_BITS[self.quantization]:
            need = _FLOAT_BITS[self.quantization]
            _fail("message_bits", f"{need} with quantization={self.quantization!r}", bits)
        if self.quantization == "uniform" and bits > 64:
            _fail("message_bits", "<= 64 with quantization='uniform'", bits)
        for name in ("value_min", "value_max"):
            if not math.isfinite(getattr(self, name)):
                _fail(name, "a finite number", getattr(self, name))
        if not self.value_max > self.value_min:
            _fail("value_max", f"> value_min ({self.value_min!r})", self.value_max)

    def _validate_budget(self) -> None:
        if not (math.isfinite(self.bandwidth_bps) and self.bandwidth_bps > 0.0):
            _fail("bandwidth_bps", "a finite number > 0 bit/s", self.bandwidth_bps)
        cap = self.bucket_capacity_bits
        if cap is not None and not (math.isfinite(cap) and cap >= self.message_bits):
            _fail(
                "bucket_capacity_bits",
                f"None or a finite number >= message_bits ({self.message_bits} bit)",
                cap,
            )

    def _validate_propagation(self) -> None:
        if not (math.isfinite(self.sound_speed_mps) and self.sound_speed_mps > 0.0):
            _fail("sound_speed_mps", "a finite number > 0 m/s", self.sound_speed_mps)
        if self.loss_model not in LOSS_MODELS:
            _fail("loss_model", f"one of {LOSS_MODELS}", self.loss_model)
        p = self.loss_probability
        if not (math.isfinite(p) and 0.0 <= p <= 1.0):
            _fail("loss_probability", "in [0, 1]", p)
        for name in ("source_level_db", "snr_threshold_db"):
            if not math.isfinite(getattr(self, name)):
                _fail(name, "a finite number (dB)", getattr(self, name))
        a = self.absorption_db_per_km
        if not (math.isfinite(a) and a >= 0.0):
            _fail("absorption_db_per_km", "a finite number >= 0 dB/km", a)
        if not (math.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0.0):
            _fail("bandwidth_hz", "a finite number > 0 Hz", self.bandwidth_hz)
        if not (math.isfinite(self.snr_width_db) and self.snr_width_db > 0.0):
            _fail("snr_width_db", "a finite number > 0 dB", self.snr_width_db)

    @property
    def capacity_bits(self) -> float:
        """Resolved token-bucket depth (bit)."""
        if self.bucket_capacity_bits is not None:
            return float(self.bucket_capacity_bits)
        return float(max(self.message_bits, self.bandwidth_bps * 1.0))

    @property
    def min_interval_s(self) -> float:
        """Shortest sustained interval between two messages of one sender (s)."""
        return self.message_bits / self.bandwidth_bps


# ---------------------------------------------------------------------------------------------
# Pure functions
# ---------------------------------------------------------------------------------------------


def quantize(values: np.ndarray, config: ChannelConfig) -> np.ndarray:
    """Value a receiver decodes from ``values`` after encoding with ``config`` (pure function).

    ``"float32"``: cast to float32 and back; ``"float64"``: unchanged; ``"uniform"``: clip into
    ``[value_min, value_max]`` and round to the nearest of ``2**message_bits`` evenly spaced
    levels (both end points are levels), so the error inside the range is at most half a step
    ``(value_max - value_min) / (2**message_bits - 1) / 2``. Returns float64.
    """
    x = np.asarray(values, dtype=np.float64)
    if config.quantization == "float32":
        return x.astype(np.float32).astype(np.float64)
    if config.quantization == "float64":
        return x.copy()
    lo, hi = config.value_min, config.value_max
    n_steps = float(2**config.message_bits - 1)
    step = (hi - lo) / n_steps
    code = np.rint((np.clip(x, lo, hi) - lo) / step)
    return np.clip(lo + code * step, lo, hi)


def transmission_loss_db(range_m: np.ndarray, absorption_db_per_km: float) -> np.ndarray:
    """Transmission loss TL = 20 log10(max(r, 1 m)) + alpha r / 1000 (dB), r in m."""
    r = np.asarray(range_m, dtype=np.float64)
    return 20.0 * np.log10(np.maximum(r, 1.0)) + absorption_db_per_km * r / 1000.0


def noise_level_db(bandwidth_hz: float) -> float:
    """Ambient noise level NL = 50 + 10 log10(B) (dB), B in Hz."""
    return 50.0 + 10.0 * math.log10(bandwidth_hz)


def snr_db(range_m: np.ndarray, config: ChannelConfig) -> np.ndarray:
    """Signal-to-noise ratio SNR = SL - TL(r) - NL (dB) at range ``range_m`` (m)."""
    tl = transmission_loss_db(range_m, config.absorption_db_per_km)
    return config.source_level_db - tl - noise_level_db(config.bandwidth_hz)


def packet_success_probability(range_m: np.ndarray, config: ChannelConfig) -> np.ndarray:
    """Probability that one message crosses a link of length ``range_m`` (m).

    ``"none"``: 1; ``"bernoulli"``: ``1 - loss_probability``; ``"snr"``:
    ``logistic((SNR - snr_threshold_db) / snr_width_db)``. Same shape as ``range_m``.
    """
    r = np.asarray(range_m, dtype=np.float64)
    if config.loss_model == "none":
        return np.ones_like(r)
    if config.loss_model == "bernoulli":
        return np.full_like(r, 1.0 - config.loss_probability)
    z = (snr_db(r, config) - config.snr_threshold_db) / config.snr_width_db
    # logistic(z) = (1 + tanh(z / 2)) / 2, overflow-free for large |z|
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def link_ranges(positions: np.ndarray) -> np.ndarray:
    """Pairwise 3-D distances ``(E, S, R)`` (m) from positions ``(E, V, 3)``."""
    diff = positions[:, :, None, :] - positions[:, None, :, :]
    d0, d1, d2 = diff[..., 0], diff[..., 1], diff[..., 2]
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)  # this summation order in the kernel too


# ---------------------------------------------------------------------------------------------
# Stateful batched channel
# ---------------------------------------------------------------------------------------------


class AcousticChannel:
    """Batched broadcast channel for ``num_envs`` envs of ``n_vehicles`` vehicles each.

    Per-sender arrays ``(E, V)``:
        tokens: bits available in each sender's bucket.
        bits_sent: bits put on the channel during the last step (0 or message_bits).
        dropped_budget: a transmission was requested last step but the bucket was too low.
        sent_count, dropped_budget_count, bits_sent_total: cumulative since reset.
    Per-link arrays ``(E, S, R)`` (sender S, receiver R; the diagonal stays empty):
        pending_value, pending_tx_time_s, pending_arrival_s: message in flight
            (``pending_arrival_s = inf`` when none).
        last_value: latest decoded value of S at R (``no_message_value`` if never).
        last_rx_time_s: arrival time of that message (-inf if never).
        last_tx_time_s: sending time of that message (-inf if never).
        delivered: a message was delivered during the last step.
        delivered_count, lost_count, overwritten_count: cumulative since reset.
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
        e, v = self.num_envs, self.n_vehicles
        self._offdiag = ~np.eye(v, dtype=bool)[None]  # (1, S, R)
        self.tokens = np.empty((e, v))
        self.bits_sent = np.empty((e, v))
        self.dropped_budget = np.empty((e, v), dtype=bool)
        self.sent_count = np.empty((e, v), dtype=np.int64)
        self.dropped_budget_count = np.empty((e, v), dtype=np.int64)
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
        #: use the compiled step (same semantics, in place) when Numba is installed
        self.use_kernel = True
        self.reset(None)

    # -- state management ---------------------------------------------------------------------

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Empty the selected envs (boolean ``(num_envs,)``; ``None`` = all): full buckets,
        nothing pending or received, counters zeroed."""
        m = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.tokens[m] = self.config.capacity_bits
        self.bits_sent[m] = 0.0
        self.dropped_budget[m] = False
        self.sent_count[m] = 0
        self.dropped_budget_count[m] = 0
        self.bits_sent_total[m] = 0.0
        self.pending_value[m] = 0.0
        self.pending_tx_time_s[m] = -np.inf
        self.pending_arrival_s[m] = np.inf
        self.last_value[m] = self.no_message_value
        self.last_rx_time_s[m] = -np.inf
        self.last_tx_time_s[m] = -np.inf
        self.delivered[m] = False
        self.delivered_count[m] = 0
        self.lost_count[m] = 0
        self.overwritten_count[m] = 0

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
            values: ``(E, V)`` float, the value each vehicle would send.
            rng: generator for the per-link loss draws (one ``(E, S, R)`` uniform draw per step
                unless the loss model is ``"none"``, regardless of who transmits).
        """
        if not dt_s > 0.0:
            raise ValueError(f"AcousticChannel.step dt_s must be > 0 s, got {dt_s!r}")
        t = np.broadcast_to(np.asarray(t_s, dtype=np.float64), (self.num_envs,))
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

    def _refill(self, dt_s: float) -> None:
        cfg = self.config
        np.minimum(self.tokens + cfg.bandwidth_bps * dt_s, cfg.capacity_bits, out=self.tokens)

    def _spend(self, transmit: np.ndarray) -> np.ndarray:
        """Charge the buckets of requesting senders that can afford a message; (E, V) bool."""
        bits = float(self.config.message_bits)
        afford = self.tokens >= bits * (1.0 - _TOKEN_RTOL)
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
        if cfg.loss_model != "none":
            p_ok = packet_success_probability(ranges, cfg)
            ok = rng.random(ranges.shape) < p_ok
            self.lost_count += links & ~ok
            links &= ok
        if cfg.propagation_delay:
            arrival = t[:, None, None] + ranges / cfg.sound_speed_mps
        else:
            arrival = np.broadcast_to(t[:, None, None], links.shape)
        decoded = quantize(np.asarray(values, dtype=np.float64), cfg)[:, :, None]
        self.overwritten_count += links & np.isfinite(self.pending_arrival_s)
        self.pending_value = np.where(links, decoded, self.pending_value)
        self.pending_tx_time_s = np.where(links, t[:, None, None], self.pending_tx_time_s)
        self.pending_arrival_s = np.where(links, arrival, self.pending_arrival_s)

    def _deliver(self, t_end: np.ndarray) -> None:
        """Move pending messages with arrival <= ``t_end`` (per env) into the ``last_*`` arrays."""
        due = self.pending_arrival_s <= t_end[:, None, None]
        self.last_value = np.where(due, self.pending_value, self.last_value)
        self.last_rx_time_s = np.where(due, self.pending_arrival_s, self.last_rx_time_s)
        self.last_tx_time_s = np.where(due, self.pending_tx_time_s, self.last_tx_time_s)
        self.pending_arrival_s = np.where(due, np.inf, self.pending_arrival_s)
        self.delivered |= due
        self.delivered_count += due

    def _step_kernel(self, t, dt_s, positions, transmit, values, rng) -> None:
        cfg = self.config
        code = LOSS_MODELS.index(cfg.loss_model)
        e, v = self.num_envs, self.n_vehicles
        draws = rng.random((e, v, v)) if code != 0 else np.empty((0, 0, 0))
        _channel_kernel(
            t, float(dt_s), np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(transmit, dtype=np.bool_),
            quantize(np.asarray(values, dtype=np.float64), cfg), draws, code,
            np.array([
                cfg.bandwidth_bps, cfg.capacity_bits, float(cfg.message_bits), _TOKEN_RTOL,
                cfg.sound_speed_mps, 1.0 if cfg.propagation_delay else 0.0, cfg.loss_probability,
                cfg.source_level_db - noise_level_db(cfg.bandwidth_hz), cfg.absorption_db_per_km,
                cfg.snr_threshold_db, cfg.snr_width_db,
            ]),
            self.tokens, self.bits_sent, self.dropped_budget, self.sent_count,
            self.dropped_budget_count, self.bits_sent_total, self.pending_value,
            self.pending_tx_time_s, self.pending_arrival_s, self.last_value, self.last_rx_time_s,
            self.last_tx_time_s, self.delivered, self.delivered_count, self.lost_count,
            self.overwritten_count,
        )  # fmt: skip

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


# ---------------------------------------------------------------------------------------------
# Compiled step (same semantics as AcousticChannel.step's NumPy path, in place)
# ---------------------------------------------------------------------------------------------

try:
    import numba as _numba
except ImportError:  # pragma: no cover - numba is optional
    _numba = None

_channel_kernel = None
if _numba is not None:

    @_numba.njit(cache=True, nogil=True)
    def _deliver_env(ei, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount):
        V = pv.shape[1]
        for s in range(V):
            for r in range(V):
                if parr[ei, s, r] <= t_end:
                    lv[ei, s, r] = pv[ei, s, r]
                    lrx[ei, s, r] = parr[ei, s, r]
                    ltx[ei, s, r] = ptx[ei, s, r]
                    parr[ei, s, r] = np.inf
                    delivered[ei, s, r] = True
                    dcount[ei, s, r] += 1

    @_numba.njit(cache=True, nogil=True)
    def _channel_kernel_impl(t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                             dropped, sent_count, dropped_count, bits_total, pv, ptx, parr, lv,
                             lrx, ltx, delivered, dcount, lost, overwritten):  # fmt: skip
        bw, cap, bits, rtol = prm[0], prm[1], prm[2], prm[3]
        c_sound, delay_on, p_loss = prm[4], prm[5], prm[6]
        sl_minus_nl, alpha, thr, width = prm[7], prm[8], prm[9], prm[10]
        E, V = tokens.shape[0], tokens.shape[1]
        for ei in range(E):
            t_end = t[ei] + dt
            for s in range(V):
                tokens[ei, s] = min(tokens[ei, s] + bw * dt, cap)
                for r in range(V):
                    delivered[ei, s, r] = False
            _deliver_env(ei, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount)
            for s in range(V):
                afford = tokens[ei, s] >= bits * (1.0 - rtol)
                sent = tx[ei, s] and afford
                if sent:
                    tokens[ei, s] = max(tokens[ei, s] - bits, 0.0)
                bits_sent[ei, s] = bits if sent else 0.0
                dropped[ei, s] = tx[ei, s] and not afford
                sent_count[ei, s] += 1 if sent else 0
                dropped_count[ei, s] += 1 if dropped[ei, s] else 0
                bits_total[ei, s] += bits_sent[ei, s]
                if not sent:
                    continue
                for r in range(V):
                    if r == s:
                        continue
                    dx = pos[ei, s, 0] - pos[ei, r, 0]
                    dy = pos[ei, s, 1] - pos[ei, r, 1]
                    dz = pos[ei, s, 2] - pos[ei, r, 2]
                    rng_m = math.sqrt(dx * dx + dy * dy + dz * dz)
                    if code != 0:
                        if code == 1:
                            p_ok = 1.0 - p_loss
                        else:
                            tl = 20.0 * math.log10(max(rng_m, 1.0)) + alpha * rng_m / 1000.0
                            z = (sl_minus_nl - tl - thr) / width
                            p_ok = 0.5 * (1.0 + math.tanh(0.5 * z))
                        if not draws[ei, s, r] < p_ok:
                            lost[ei, s, r] += 1
                            continue
                    arrival = t[ei] + rng_m / c_sound if delay_on != 0.0 else t[ei]
                    if math.isfinite(parr[ei, s, r]):
                        overwritten[ei, s, r] += 1
                    pv[ei, s, r] = decoded[ei, s]
                    ptx[ei, s, r] = t[ei]
                    parr[ei, s, r] = arrival
            _deliver_env(ei, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount)

    _channel_kernel = _channel_kernel_impl
