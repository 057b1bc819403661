"""The acoustic links, as pure functions: what a receiver decodes (:func:`quantize`), the
ranges between the vehicles, and the loss models' figures (transmission loss, noise level, SNR
and the probability that one message crosses a link).

The model and its conventions: :mod:`auv_envs.core.channel`.
"""

from __future__ import annotations

import math

import numpy as np

from auv_envs.core.channel_config import ChannelConfig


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


def quantize_fields(
    values: np.ndarray, config: ChannelConfig, value_min: np.ndarray, value_max: np.ndarray
) -> np.ndarray:
    """:func:`quantize` of every field of ``values (..., M)``, field ``m`` over its own range
    ``[value_min[m], value_max[m]]`` with ``"uniform"`` (each field has ``message_bits`` bits;
    the float quantisations ignore the ranges). Field ``m`` equals ``quantize`` of it with a
    config whose range is the field's, bit for bit. Returns float64."""
    x = np.asarray(values, dtype=np.float64)
    if config.quantization != "uniform":
        return quantize(x, config)
    lo = np.asarray(value_min, dtype=np.float64)
    hi = np.asarray(value_max, dtype=np.float64)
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
    ``logistic((SNR - snr_threshold_db) / snr_width_db)``; ``"gilbert_elliott"``: the
    stationary (marginal) value ``1 - ge_stationary_loss`` (successive messages on one link are
    correlated). Same shape as ``range_m``; a blackout is not included.
    """
    r = np.asarray(range_m, dtype=np.float64)
    if config.loss_model == "none":
        return np.ones_like(r)
    if config.loss_model == "bernoulli":
        return np.full_like(r, 1.0 - config.loss_probability)
    if config.loss_model == "gilbert_elliott":
        return np.full_like(r, 1.0 - config.ge_stationary_loss)
    z = (snr_db(r, config) - config.snr_threshold_db) / config.snr_width_db
    # logistic(z) = (1 + tanh(z / 2)) / 2, overflow-free for large |z|
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def link_ranges(positions: np.ndarray) -> np.ndarray:
    """Pairwise 3-D distances ``(E, S, R)`` (m) from positions ``(E, V, 3)``."""
    diff = positions[:, :, None, :] - positions[:, None, :, :]
    d0, d1, d2 = diff[..., 0], diff[..., 1], diff[..., 2]
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)  # this summation order in the kernel too
