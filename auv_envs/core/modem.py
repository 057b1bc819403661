"""Named acoustic-modem presets of the channel, and the parser of ``channel=`` specs.

``channel_config_from_spec(spec, dt_s, message_bits=32)`` turns what a user passes as
``channel=`` into a :class:`~auv_envs.core.channel.ChannelConfig`:

* ``None`` -> ``None``; a ``ChannelConfig`` -> itself;
* a preset name (:data:`MODEM_PRESETS`): ``"ideal"``, ``"micromodem"``, ``"nanomodem"``;
* a mapping: ``ChannelConfig(**mapping)``, or, when it holds ``"preset": NAME``, that preset with
  the other keys as overrides (``{"preset": "micromodem", "timestamped": True}``).

Presets (every figure with its source in ``docs/acoustic_modem.md``, whose table
``tests/test_modem_figures.py`` checks against these presets; SI units):

``"ideal"``
    The paper's link: a message every step, instantaneous (no propagation delay, no airtime),
    lossless, float32; budget ``1.25 packet_bits / dt_s`` so that one message per step always
    fits.
``"micromodem"``
    WHOI Micro-Modem, FH-FSK rate 0: 80 bit/s, one 32-byte frame per packet, 0.3 s of probe and
    null before it (airtime 3.5 s), half duplex, collisions, range delay at 1500 m/s, SNR loss
    with the Micro-Modem's own figures: source level 185 dB re 1 uPa at 1 m, the 4 kHz FSK band
    at 25 kHz, Thorp's absorption there (6.68 dB/km), 50 % success at 10 dB.
``"nanomodem"``
    Newcastle Nanomodem (v3): 640 bit/s raw, 64-byte packets, the per-packet overhead
    (preamble, guard) derived from the 463 bit/s throughput figure (airtime 512 bit / 463 bit/s
    = 1.106 s), half duplex, collisions, range delay at 1500 m/s, no loss model (its source
    level, 168 dB, is in :data:`NANOMODEM` for an ``loss_model="snr"`` override).

The budget (``bandwidth_bps``) of the modem presets is the modem's raw bit rate, so it never
binds below the airtime limit (one packet per airtime); override it to ration the link further.
A preset's budget follows its resolved packet size and bit rate (so ``timestamped=True`` or a
``bit_rate_bps`` override keeps it consistent) unless ``bandwidth_bps`` is overridden. TDMA is
off in every preset; ``tdma_slot_s`` / ``tdma_guard_s`` overrides turn it on (docs give the slot
a 3-vehicle fleet needs).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from auv_envs.core.channel import ChannelConfig

__all__ = [
    "MICROMODEM",
    "MICROMODEM_SNR_THRESHOLD_DB",
    "MICROMODEM_SNR_WIDTH_DB",
    "MODEM_PRESETS",
    "NANOMODEM",
    "ModemFigures",
    "ModemPreset",
    "channel_config_from_spec",
    "thorp_absorption_db_per_km",
]

SOUND_SPEED_MPS = 1500.0
#: headroom of the ideal link's budget over one message per step (as ``default_channel``)
IDEAL_BUDGET_HEADROOM = 1.25


@dataclass(frozen=True)
class ModemFigures:
    """Published figures of a modem class (SI units), from which its preset is computed.

    Attributes:
        bit_rate_bps: raw (burst) bit rate of the data part of a packet (bit/s).
        packet_bytes: size of one packet (frame) on the air (byte); shorter payloads are padded.
        preamble_s: time per packet before (or besides) its data: probe, synchronisation, null
            and guard (s).
        source_level_db: acoustic source level SL (dB re 1 uPa at 1 m).
        centre_frequency_hz: centre of the acoustic band (Hz), where the absorption is taken.
        band_hz: width of the acoustic band (Hz), the receiver bandwidth of the noise level.
    """

    bit_rate_bps: float
    packet_bytes: int
    preamble_s: float
    source_level_db: float
    centre_frequency_hz: float
    band_hz: float

    @property
    def packet_bits(self) -> int:
        return 8 * self.packet_bytes

    @property
    def airtime_s(self) -> float:
        """``preamble_s + 8 packet_bytes / bit_rate_bps`` (s)."""
        return self.preamble_s + self.packet_bits / self.bit_rate_bps

    @property
    def absorption_db_per_km(self) -> float:
        """Thorp's absorption at the band centre (dB/km), :func:`thorp_absorption_db_per_km`."""
        return thorp_absorption_db_per_km(self.centre_frequency_hz)


#: metres in a kiloyard (Thorp's formula is in dB/kyd)
_M_PER_KYD = 914.4


def thorp_absorption_db_per_km(frequency_hz: float) -> float:
    """Thorp's sea-water absorption (W. H. Thorp, "Analytic description of the low-frequency
    attenuation coefficient", J. Acoust. Soc. Am. 42, 270 (1967), with the usual high-frequency
    terms): ``alpha = 0.11 f^2 / (1 + f^2) + 44 f^2 / (4100 + f^2) + 2.75e-4 f^2 + 0.003``
    dB/kyd, ``f`` in kHz; returned in dB/km (6.68 dB/km at 25 kHz)."""
    f2 = (float(frequency_hz) / 1000.0) ** 2
    db_per_kyd = 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
    return db_per_kyd * 1000.0 / _M_PER_KYD


#: WHOI Micro-Modem FH-FSK rate 0 (acomms.whoi.edu/micro-modem; Freitag et al. 2005): 80 bit/s
#: burst rate, one 32-byte frame, 0.3 s probe + null, 185 dB source level, 4 kHz band at 25 kHz.
MICROMODEM = ModemFigures(
    bit_rate_bps=80.0,
    packet_bytes=32,
    preamble_s=0.3,
    source_level_db=185.0,
    centre_frequency_hz=25_000.0,
    band_hz=4_000.0,
)
#: SNR at which half the Micro-Modem's packets are decoded, and the logistic width (dB):
#: modelling assumptions (docs/acoustic_modem.md), not vendor figures
MICROMODEM_SNR_THRESHOLD_DB = 10.0
MICROMODEM_SNR_WIDTH_DB = 2.0
#: Newcastle Nanomodem v3 (Newcastle University USMART, October 2018 specification): 640 bit/s
#: raw, up to 64-byte messages, 463 bit/s throughput (gives the overhead), ~168 dB source level,
#: 24-32 kHz band.
NANOMODEM_THROUGHPUT_BPS = 463.0
NANOMODEM = ModemFigures(
    bit_rate_bps=640.0,
    packet_bytes=64,
    preamble_s=64 * 8 / NANOMODEM_THROUGHPUT_BPS - 64 * 8 / 640.0,
    source_level_db=168.0,
    centre_frequency_hz=28_000.0,
    band_hz=8_000.0,
)


@dataclass(frozen=True)
class ModemPreset:
    """A named channel preset.

    Attributes:
        name: the name ``channel=`` accepts.
        summary: one line for listings.
        fields: ``(dt_s, message_bits) -> ChannelConfig keyword arguments``.
        budget_bps: ``(resolved config, dt_s) -> bandwidth_bps`` applied unless overridden.
    """

    name: str
    summary: str
    fields: Callable[[float, int], dict[str, Any]]
    budget_bps: Callable[[ChannelConfig, float], float]

    def config(self, dt_s: float, message_bits: int = 32, **overrides: Any) -> ChannelConfig:
        """The preset's :class:`ChannelConfig` for step ``dt_s`` (s), with ``overrides``."""
        unknown = sorted(set(overrides) - _CONFIG_FIELDS)
        if unknown:
            raise TypeError(
                f"channel preset {self.name!r} got unknown key(s) {unknown}; accepted: "
                f"{sorted(_CONFIG_FIELDS)}"
            )
        bits = overrides.get("message_bits", message_bits)
        cfg = ChannelConfig(**{**self.fields(dt_s, bits), **overrides})
        if "bandwidth_bps" in overrides:
            return cfg
        return dataclasses.replace(cfg, bandwidth_bps=self.budget_bps(cfg, dt_s))


_CONFIG_FIELDS = {f.name for f in dataclasses.fields(ChannelConfig)}


def quantization_for(message_bits: int) -> str:
    """float32 for 32 bits, float64 for 64, uniform fixed point otherwise."""
    return {32: "float32", 64: "float64"}.get(message_bits, "uniform")


def _ideal(dt_s: float, message_bits: int) -> dict[str, Any]:
    return {
        "message_bits": message_bits,
        "quantization": quantization_for(message_bits),
        "propagation_delay": False,
        "loss_model": "none",
    }


def _modem(figures: ModemFigures, **extra: Any) -> Callable[[float, int], dict[str, Any]]:
    def build(dt_s: float, message_bits: int) -> dict[str, Any]:
        return {
            "message_bits": message_bits,
            "quantization": quantization_for(message_bits),
            "bit_rate_bps": figures.bit_rate_bps,
            "frame_bits": figures.packet_bits,
            "max_packet_bits": figures.packet_bits,
            "preamble_s": figures.preamble_s,
            "half_duplex": True,
            "collisions": True,
            "propagation_delay": True,
            "sound_speed_mps": SOUND_SPEED_MPS,
            **extra,
        }

    return build


def _per_step_budget(cfg: ChannelConfig, dt_s: float) -> float:
    return IDEAL_BUDGET_HEADROOM * cfg.packet_bits / dt_s


def _raw_rate_budget(cfg: ChannelConfig, dt_s: float) -> float:
    return float(cfg.bit_rate_bps) if cfg.bit_rate_bps is not None else cfg.bandwidth_bps


MODEM_PRESETS: dict[str, ModemPreset] = {
    p.name: p
    for p in (
        ModemPreset(
            "ideal",
            "the paper's link: every step, instantaneous, lossless",
            _ideal,
            _per_step_budget,
        ),
        ModemPreset(
            "micromodem",
            "WHOI Micro-Modem FH-FSK: 80 bit/s, 32-byte frames, SNR loss",
            _modem(
                MICROMODEM,
                loss_model="snr",
                source_level_db=MICROMODEM.source_level_db,
                bandwidth_hz=MICROMODEM.band_hz,
                absorption_db_per_km=MICROMODEM.absorption_db_per_km,
                snr_threshold_db=MICROMODEM_SNR_THRESHOLD_DB,
                snr_width_db=MICROMODEM_SNR_WIDTH_DB,
            ),
            _raw_rate_budget,
        ),
        ModemPreset(
            "nanomodem",
            "Newcastle Nanomodem: 640 bit/s raw, 64-byte packets",
            _modem(NANOMODEM, loss_model="none"),
            _raw_rate_budget,
        ),
    )
}


def _check_dt(dt_s: Any) -> float:
    if isinstance(dt_s, bool) or not isinstance(dt_s, numbers.Real):
        raise ValueError(f"dt_s must be a finite number > 0 s, got {dt_s!r}")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be a finite number > 0 s, got {dt_s!r}")
    return float(dt_s)


def _preset(name: Any) -> ModemPreset:
    if not isinstance(name, str) or name not in MODEM_PRESETS:
        raise ValueError(f"channel preset must be one of {tuple(MODEM_PRESETS)}, got {name!r}")
    return MODEM_PRESETS[name]


def channel_config_from_spec(
    spec: None | str | Mapping[str, Any] | ChannelConfig, dt_s: float, message_bits: int = 32
) -> ChannelConfig | None:
    """The :class:`ChannelConfig` a ``channel=`` spec stands for (see the module docstring).

    Args:
        spec: ``None``, a ``ChannelConfig``, a preset name, or a mapping (``ChannelConfig``
            fields, optionally with ``"preset": NAME``).
        dt_s: the simulation step (s), > 0; the ideal preset's budget depends on it.
        message_bits: payload bits of a preset's messages (a ``"message_bits"`` key of the
            mapping wins).

    Raises:
        ValueError: an unknown preset name (the message lists the accepted ones), a bad
            ``dt_s`` or a field out of range.
        TypeError: a spec of another type, or an unknown key in the mapping.
    """
    if spec is None:
        return None
    if isinstance(spec, ChannelConfig):
        return spec
    dt = _check_dt(dt_s)
    if isinstance(spec, str):
        return _preset(spec).config(dt, message_bits)
    if isinstance(spec, Mapping):
        kw = dict(spec)
        if "preset" in kw:  # a message_bits key of the mapping wins
            bits = kw.pop("message_bits", message_bits)
            return _preset(kw.pop("preset")).config(dt, bits, **kw)
        unknown = sorted(set(kw) - _CONFIG_FIELDS)
        if unknown:
            raise TypeError(
                f"channel got unknown key(s) {unknown}; accepted: 'preset' and "
                f"{sorted(_CONFIG_FIELDS)}"
            )
        return ChannelConfig(**kw)
    raise TypeError(
        "channel must be None, a preset name "
        f"{tuple(MODEM_PRESETS)}, a mapping or a ChannelConfig, got {type(spec).__name__}"
    )
