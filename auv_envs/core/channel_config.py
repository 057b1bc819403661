"""The acoustic channel's parameters: :class:`ChannelConfig`, one frozen, validated dataclass
(SI units, levels in dB), and the names of its loss models and quantisations.

What the parameters mean: :mod:`auv_envs.core.channel` (the model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from auv_envs.core.validation import coerce_fields

LOSS_MODELS = ("none", "bernoulli", "snr", "gilbert_elliott")


#: ``ge_state`` of a link whose Gilbert-Elliott state has not been drawn since reset
GE_UNDRAWN = -1


QUANTIZATIONS = ("float32", "float64", "uniform")


_FLOAT_BITS = {"float32": 32, "float64": 64}


_TOKEN_RTOL = 1e-9  # relative slack when comparing accumulated tokens with a message size


_TIME_EPS_S = 1e-9  # intervals closer than this (s) touch but do not overlap; slot-edge slack


#: packets in flight per link in airtime mode (see the module docstring)
INFLIGHT_DEPTH = 4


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
        bucket_capacity_bits: token-bucket depth (bit), >= packet_bits; ``None`` means
            ``max(packet_bits, bandwidth_bps * 1 s)``.
        sound_speed_mps: speed of sound (m/s), > 0.
        propagation_delay: apply the delay range / sound_speed_mps.
        loss_model: ``"none"``, ``"bernoulli"``, ``"snr"`` or ``"gilbert_elliott"``.
        loss_probability: per-link loss probability of the Bernoulli model, in [0, 1].
        ge_p_good_to_bad: Gilbert-Elliott transition probability good -> bad per message on a
            link, in [0, 1].
        ge_p_bad_to_good: transition probability bad -> good per message on a link, in [0, 1];
            ``ge_p_good_to_bad + ge_p_bad_to_good > 0``. The defaults (0.05, 0.25, loss 0 and
            1) give a stationary loss rate of 1/6 in bursts of 4 messages on average.
        ge_loss_good: loss probability of a message in the good state, in [0, 1].
        ge_loss_bad: loss probability of a message in the bad state, in [0, 1].
        blackout_start_s, blackout_end_s: ``None`` (no blackout), or both finite with
            ``end > start`` (s, env time): messages arriving in ``[start, end)`` are lost.
        source_level_db: source level SL (dB re 1 uPa at 1 m); the default, 168 dB, is the
            Nanomodem's figure (the modem presets set their own: docs/acoustic_modem.md).
        absorption_db_per_km: absorption coefficient alpha (dB/km), >= 0.
        bandwidth_hz: receiver bandwidth B for the noise level (Hz), > 0.
        snr_threshold_db: SNR at which packet success probability is 1/2 (dB).
        snr_width_db: logistic width of the success curve (dB), > 0.
        header_bits: packet header (addressing, CRC) bits on top of the payload, integer >= 0.
        frame_bits: ``None``, or the modem's frame size (bit, integer >= 1): a packet is padded
            up to a whole number of frames.
        bit_rate_bps: raw bit rate of the modem (bit/s), ``None`` (no bit time) or > 0.
        preamble_s: preamble, synchronisation and guard time of every packet (s), >= 0.
        half_duplex: a vehicle cannot receive while it transmits (needs airtime > 0).
        collisions: packets overlapping at a receiver are lost (needs airtime > 0).
        tdma_slot_s: ``None`` (no schedule) or the TDMA slot length (s), >= airtime + guard.
        tdma_guard_s: time kept free at the end of a slot (s), >= 0; choose it >= the largest
            range / sound speed (only with ``tdma_slot_s``).
        timestamped: every message carries its sending time in ``timestamp_bits`` extra bits.
        timestamp_bits: size of that timestamp (bit), integer >= 1.
        message_fields: values per message (integer >= 1), each encoded with ``message_bits``
            bits by ``quantization`` (a message mode of several values: ``s_1`` and its rate,
            a learned message of ``k`` values); the payload is ``message_fields *
            message_bits``.
        max_packet_bits: ``None`` (no limit) or the most bits one packet may hold before frame
            padding, ``header_bits + payload (+ timestamp_bits)`` (integer >= 1): the modem's
            largest packet (the presets: one frame); a larger packet raises ``ValueError``.
    """

    message_bits: int = 32
    quantization: str = field(default="float32", metadata={"choices": QUANTIZATIONS})
    value_min: float = 0.0
    value_max: float = 1000.0
    bandwidth_bps: float = 100.0
    bucket_capacity_bits: float | None = None
    sound_speed_mps: float = 1500.0
    propagation_delay: bool = True
    loss_model: str = field(default="none", metadata={"choices": LOSS_MODELS})
    loss_probability: float = 0.0
    ge_p_good_to_bad: float = 0.05
    ge_p_bad_to_good: float = 0.25
    ge_loss_good: float = 0.0
    ge_loss_bad: float = 1.0
    blackout_start_s: float | None = None
    blackout_end_s: float | None = None
    source_level_db: float = 168.0
    absorption_db_per_km: float = 6.0
    bandwidth_hz: float = 5000.0
    snr_threshold_db: float = 10.0
    snr_width_db: float = 2.0
    header_bits: int = 0
    frame_bits: int | None = None
    bit_rate_bps: float | None = None
    preamble_s: float = 0.0
    half_duplex: bool = False
    collisions: bool = False
    tdma_slot_s: float | None = None
    tdma_guard_s: float = 0.0
    timestamped: bool = False
    timestamp_bits: int = 32
    message_fields: int = 1
    max_packet_bits: int | None = None

    def __post_init__(self) -> None:
        coerce_fields(self)  # strict types: a str, a bool or a list where a number is meant
        self._validate_payload()
        self._validate_budget()
        self._validate_propagation()
        self._validate_bursts()
        self._validate_timing()

    def _validate_payload(self) -> None:
        bits = self.message_bits
        if bits < 1:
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
        if self.header_bits < 0:
            _fail("header_bits", "an integer >= 0 bit", self.header_bits)
        if self.timestamp_bits < 1:
            _fail("timestamp_bits", "an integer >= 1 bit", self.timestamp_bits)
        if self.frame_bits is not None and self.frame_bits < 1:
            _fail("frame_bits", "None or an integer >= 1 bit", self.frame_bits)
        if self.message_fields < 1:
            _fail("message_fields", "an integer >= 1 (values per message)", self.message_fields)
        cap = self.max_packet_bits
        if cap is not None and cap < 1:
            _fail("max_packet_bits", "None or an integer >= 1 bit", cap)
        if cap is not None and self.raw_packet_bits > cap:
            ts = f" + timestamp {self.timestamp_bits}" if self.timestamped else ""
            raise ValueError(
                f"the packet does not fit the modem: header {self.header_bits} + "
                f"{self.message_fields} value(s) x {self.message_bits} bit{ts} = "
                f"{self.raw_packet_bits} bit > ChannelConfig.max_packet_bits ({cap} bit); send "
                "fewer values (message_mode, message_size) or fewer message_bits"
            )

    def _validate_budget(self) -> None:
        if not (math.isfinite(self.bandwidth_bps) and self.bandwidth_bps > 0.0):
            _fail("bandwidth_bps", "a finite number > 0 bit/s", self.bandwidth_bps)
        cap = self.bucket_capacity_bits
        if cap is not None and not (math.isfinite(cap) and cap >= self.packet_bits):
            _fail(
                "bucket_capacity_bits",
                f"None or a finite number >= packet_bits ({self.packet_bits} bit)",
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

    def _validate_bursts(self) -> None:
        for name in ("ge_p_good_to_bad", "ge_p_bad_to_good", "ge_loss_good", "ge_loss_bad"):
            p = getattr(self, name)
            if not (math.isfinite(p) and 0.0 <= p <= 1.0):
                _fail(name, "in [0, 1]", p)
        if not self.ge_p_good_to_bad + self.ge_p_bad_to_good > 0.0:
            _fail("ge_p_bad_to_good", "in [0, 1] with ge_p_good_to_bad + ge_p_bad_to_good > 0",
                  self.ge_p_bad_to_good)  # fmt: skip
        start, end = self.blackout_start_s, self.blackout_end_s
        if start is None and end is None:
            return
        if start is None or not math.isfinite(start):
            _fail("blackout_start_s", "a finite number (s) when blackout_end_s is set", start)
        if end is None or not (math.isfinite(end) and end > start):
            _fail("blackout_end_s", f"a finite number > blackout_start_s ({start!r} s)", end)

    def _validate_timing(self) -> None:
        rate = self.bit_rate_bps
        if rate is not None and not (math.isfinite(rate) and rate > 0.0):
            _fail("bit_rate_bps", "None or a finite number > 0 bit/s", rate)
        if not (math.isfinite(self.preamble_s) and self.preamble_s >= 0.0):
            _fail("preamble_s", "a finite number >= 0 s", self.preamble_s)
        for name in ("half_duplex", "collisions"):
            if getattr(self, name) and not self.airtime_s > 0.0:
                _fail(name, "False when a packet has no airtime (set bit_rate_bps or preamble_s)",
                      True)  # fmt: skip
        guard = self.tdma_guard_s
        if not (math.isfinite(guard) and guard >= 0.0):
            _fail("tdma_guard_s", "a finite number >= 0 s", guard)
        slot = self.tdma_slot_s
        if slot is None:
            if guard > 0.0:
                _fail("tdma_guard_s", "0 without tdma_slot_s", guard)
            return
        need = self.airtime_s + guard
        if not (math.isfinite(slot) and slot > 0.0 and slot >= need - _TIME_EPS_S):
            _fail(
                "tdma_slot_s",
                f"None or a finite number > 0 s and >= airtime_s + tdma_guard_s ({need:.6g} s)",
                slot,
            )

    @property
    def payload_bits(self) -> int:
        """Bits of a message's values, ``message_fields * message_bits`` (bit)."""
        return self.message_fields * self.message_bits

    @property
    def raw_packet_bits(self) -> int:
        """Header + payload (+ timestamp) before frame padding (bit)."""
        raw = self.header_bits + self.payload_bits
        return raw + self.timestamp_bits if self.timestamped else raw

    @property
    def packet_bits(self) -> int:
        """Bits of one packet: header + payload (+ timestamp), padded to whole frames (bit)."""
        raw = self.raw_packet_bits
        if self.frame_bits is None:
            return raw
        return -(-raw // self.frame_bits) * self.frame_bits

    @property
    def airtime_s(self) -> float:
        """Time one packet occupies the medium: ``preamble_s + packet_bits / bit_rate_bps`` (s)."""
        if self.bit_rate_bps is None:
            return self.preamble_s
        return self.preamble_s + self.packet_bits / self.bit_rate_bps

    @property
    def ge_stationary_bad(self) -> float:
        """Stationary probability of the Gilbert-Elliott bad state, ``p_gb / (p_gb + p_bg)``."""
        return self.ge_p_good_to_bad / (self.ge_p_good_to_bad + self.ge_p_bad_to_good)

    @property
    def ge_stationary_loss(self) -> float:
        """Stationary Gilbert-Elliott loss rate ``pi_good l_good + pi_bad l_bad`` per message."""
        pi_bad = self.ge_stationary_bad
        return (1.0 - pi_bad) * self.ge_loss_good + pi_bad * self.ge_loss_bad

    @property
    def ge_mean_bad_run(self) -> float:
        """Mean stay in the bad state, ``1 / p_bg`` messages (``inf`` if ``p_bg = 0``)."""
        p = self.ge_p_bad_to_good
        return 1.0 / p if p > 0.0 else math.inf

    @property
    def has_blackout(self) -> bool:
        """A blackout window is set."""
        return self.blackout_start_s is not None

    @property
    def capacity_bits(self) -> float:
        """Resolved token-bucket depth (bit)."""
        if self.bucket_capacity_bits is not None:
            return float(self.bucket_capacity_bits)
        return float(max(self.packet_bits, self.bandwidth_bps * 1.0))

    @property
    def min_interval_s(self) -> float:
        """Shortest sustained interval between two messages of one sender (s): the larger of
        the budget's ``packet_bits / bandwidth_bps`` and the airtime."""
        return max(self.packet_bits / self.bandwidth_bps, self.airtime_s)

    @property
    def max_message_rate_hz(self) -> float:
        """Most messages one sender can sustain per second (1/s), ``1 / min_interval_s``."""
        return 1.0 / self.min_interval_s
