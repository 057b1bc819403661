"""When a sender may transmit, as pure functions: the TDMA slots, the token buckets of the
bandwidth budget and the one transmitter of a modem.

The model and its conventions: :mod:`auv_envs.core.channel`.
"""

from __future__ import annotations

import numpy as np

from auv_envs.core.channel_config import _TIME_EPS_S, _TOKEN_RTOL, ChannelConfig


def tdma_may_start(
    config: ChannelConfig, t_s: np.ndarray | float, sender: np.ndarray, n_vehicles: int
) -> np.ndarray:
    """Whether ``sender`` (vehicle indices) may start a packet at ``t_s`` (s) under the TDMA
    schedule: its slot ``floor(t / slot) mod n_vehicles == sender`` and the packet plus the guard
    fit in what is left of the slot. All True without a schedule. ``t_s`` and ``sender``
    broadcast together."""
    t = np.asarray(t_s, dtype=np.float64)
    if config.tdma_slot_s is None:
        return np.ones(np.broadcast_shapes(t.shape, np.shape(sender)), dtype=bool)
    slot = config.tdma_slot_s
    k = np.floor((t + _TIME_EPS_S) / slot)
    fits = (t - k * slot) + config.airtime_s + config.tdma_guard_s <= slot + _TIME_EPS_S
    return (np.mod(k, n_vehicles) == sender) & fits


def refill_tokens(config: ChannelConfig, tokens: np.ndarray, dt_s: float) -> np.ndarray:
    """The token buckets ``tokens`` (bit) after ``dt_s`` of refill at ``bandwidth_bps``."""
    return np.minimum(tokens + config.bandwidth_bps * dt_s, config.capacity_bits)


def affords_packet(config: ChannelConfig, tokens: np.ndarray) -> np.ndarray:
    """Whether buckets holding ``tokens`` (bit) can pay for one packet (``packet_bits``)."""
    return tokens >= float(config.packet_bits) * (1.0 - _TOKEN_RTOL)


def busy_sending(t_s: np.ndarray | float, tx_end_s: np.ndarray) -> np.ndarray:
    """Whether a sender whose last packet leaves the air at ``tx_end_s`` is still sending at
    ``t_s`` (s): a modem has one transmitter, so it cannot start another packet then."""
    return np.asarray(t_s) < tx_end_s - _TIME_EPS_S
