"""Tests for the batched acoustic broadcast channel (auv_envs.core.channel)."""

from __future__ import annotations

import numpy as np
import pytest

from auv_envs.core.channel import (
    AcousticChannel,
    ChannelConfig,
    link_ranges,
    packet_success_probability,
    quantize,
    snr_db,
)


def _line_positions(num_envs: int, spacing_m: float, n_vehicles: int = 2) -> np.ndarray:
    """Vehicles on the x axis, ``spacing_m`` apart, identical in every env."""
    pos = np.zeros((num_envs, n_vehicles, 3))
    pos[:, :, 0] = spacing_m * np.arange(n_vehicles)
    return pos


def _run(
    chan: AcousticChannel,
    positions: np.ndarray,
    dt: float,
    n_steps: int,
    rng: np.random.Generator,
    transmit: np.ndarray | None = None,
    values_fn=None,
) -> None:
    e, v = chan.num_envs, chan.n_vehicles
    tx = np.ones((e, v), dtype=bool) if transmit is None else transmit
    for k in range(n_steps):
        t = np.full(e, k * dt)
        vals = np.full((e, v), k * dt) if values_fn is None else values_fn(k)
        chan.step(t, dt, positions, tx, vals, rng)


def test_delay_equals_range_over_sound_speed() -> None:
    cfg = ChannelConfig(quantization="float64", message_bits=64, bandwidth_bps=64.0)
    chan = AcousticChannel(cfg, num_envs=1, n_vehicles=2)
    pos = _line_positions(1, 1500.0)
    rng = np.random.default_rng(0)
    once = np.array([[True, False]])  # vehicle 0 sends one message at t = 0, then stays quiet
    never = np.zeros((1, 2), dtype=bool)
    t_first = None
    for k in range(20):
        tx = once if k == 0 else never
        chan.step(np.array([k * 0.1]), 0.1, pos, tx, np.array([[42.0, 0.0]]), rng)
        if t_first is None and chan.delivered[0, 0, 1]:
            t_first = (k + 1) * 0.1  # end of the step that delivered it
    assert t_first == pytest.approx(1.0, abs=1e-9)
    assert chan.last_value[0, 0, 1] == 42.0
    assert chan.last_tx_time_s[0, 0, 1] == 0.0
    assert chan.last_rx_time_s[0, 0, 1] == pytest.approx(1.0)
    assert chan.age_s(2.0)[0, 0, 1] == pytest.approx(2.0)
    assert np.isinf(chan.age_s(2.0)[0, 1, 0])  # never received in the other direction
    assert not chan.has_received()[0, 1, 0]


def test_zero_delay_message_available_same_step() -> None:
    cfg = ChannelConfig(propagation_delay=False)
    chan = AcousticChannel(cfg, num_envs=2, n_vehicles=3)
    pos = _line_positions(2, 1000.0, 3)
    chan.step(
        np.zeros(2),
        0.1,
        pos,
        np.ones((2, 3), bool),
        np.arange(6.0).reshape(2, 3),
        np.random.default_rng(0),
    )
    off = ~np.eye(3, dtype=bool)
    assert np.all(chan.delivered[:, off]) and not np.any(chan.delivered[:, ~off])
    np.testing.assert_array_equal(chan.received(2)[1], [3.0, 4.0, np.nan])
    np.testing.assert_array_equal(chan.last_rx_time_s[:, off], 0.0)


def test_budget_one_message_per_second() -> None:
    cfg = ChannelConfig(bandwidth_bps=32.0, message_bits=32, propagation_delay=False)
    assert cfg.min_interval_s == 1.0
    chan = AcousticChannel(cfg, num_envs=3, n_vehicles=2)
    _run(chan, _line_positions(3, 10.0), 0.1, 1000, np.random.default_rng(0))
    assert np.all(np.abs(chan.delivered_count[:, 0, 1] - 100) <= 1)
    assert np.all(np.abs(chan.sent_count - 100) <= 1)
    assert np.all(chan.dropped_budget_count + chan.sent_count == 1000)
    assert np.all(chan.bits_sent_total == 32 * chan.sent_count)


def test_low_budget_never_exceeds_bucket_plus_refill() -> None:
    cfg = ChannelConfig(bandwidth_bps=10.0, message_bits=32, propagation_delay=False)
    assert cfg.capacity_bits == 32.0  # default max(message_bits, bandwidth * 1 s)
    chan = AcousticChannel(cfg, num_envs=2, n_vehicles=3)
    pos = _line_positions(2, 10.0, 3)
    dt, n = 0.1, 500
    _run(chan, pos, dt, n, np.random.default_rng(0))
    assert np.all(chan.bits_sent_total <= cfg.capacity_bits + cfg.bandwidth_bps * dt * n + 1e-9)
    assert np.all(np.abs(chan.sent_count - (1 + 10.0 * dt * n / 32)) <= 1)
    assert np.all(chan.tokens >= 0.0) and np.all(chan.tokens <= cfg.capacity_bits)
    assert set(np.unique(chan.bits_sent)) <= {0.0, 32.0}


def test_bucket_smaller_than_message_rejected() -> None:
    with pytest.raises(ValueError, match="bucket_capacity_bits"):
        ChannelConfig(message_bits=32, bucket_capacity_bits=16.0)


def test_bernoulli_loss_fraction() -> None:
    cfg = ChannelConfig(
        loss_model="bernoulli", loss_probability=0.2, propagation_delay=False, bandwidth_bps=320.0
    )
    chan = AcousticChannel(cfg, num_envs=50, n_vehicles=4)
    _run(chan, _line_positions(50, 10.0, 4), 0.1, 100, np.random.default_rng(1))
    n_links_msgs = chan.sent_count.sum() * 3  # each message goes to 3 receivers
    delivered = chan.delivered_count.sum()
    assert n_links_msgs == 50 * 4 * 3 * 100
    assert delivered / n_links_msgs == pytest.approx(0.8, abs=0.02)
    assert delivered + chan.lost_count.sum() == n_links_msgs


def test_snr_success_decreases_with_range() -> None:
    cfg = ChannelConfig(loss_model="snr")
    r = np.array([1.0, 100.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0])
    p = packet_success_probability(r, cfg)
    snr = snr_db(r, cfg)
    assert np.all(np.diff(p) <= 0) and np.all(np.diff(snr) < 0)
    assert p[1] > 0.999 and p[-1] < 1e-6
    # SNR(100 m) = 168 - (40 + 0.6) - (50 + 10 log10 5000)
    assert snr[1] == pytest.approx(168 - 40.6 - 50 - 10 * np.log10(5000.0))
    # logistic midpoint at the threshold
    r_mid = r[np.argmin(np.abs(snr - cfg.snr_threshold_db))]
    assert 0.05 < packet_success_probability(np.array([r_mid]), cfg)[0] < 0.95


def test_snr_channel_drops_far_links() -> None:
    cfg = ChannelConfig(loss_model="snr", propagation_delay=False)
    chan = AcousticChannel(cfg, num_envs=4, n_vehicles=3)
    pos = np.zeros((4, 3, 3))
    pos[:, 1, 0] = 100.0
    pos[:, 2, 0] = 20000.0  # far away from both others
    _run(chan, pos, 0.5, 20, np.random.default_rng(2))
    assert np.all(chan.delivered_count[:, 0, 1] == chan.sent_count[:, 0])
    assert np.all(chan.delivered_count[:, :, 2] == 0) and np.all(chan.delivered_count[:, 2] == 0)


def test_uniform_quantisation_error_bounded() -> None:
    cfg = ChannelConfig(quantization="uniform", message_bits=10, value_min=-5.0, value_max=5.0)
    x = np.random.default_rng(3).uniform(-5.0, 5.0, 10000)
    q = quantize(x, cfg)
    half_step = 0.5 * 10.0 / (2**10 - 1)
    assert np.max(np.abs(q - x)) <= half_step * (1 + 1e-9)
    assert np.unique(q).size <= 2**10
    np.testing.assert_array_equal(quantize(np.array([-9.0, 9.0]), cfg), [-5.0, 5.0])
    np.testing.assert_array_equal(quantize(np.array([-5.0, 5.0]), cfg), [-5.0, 5.0])
    one_bit = ChannelConfig(quantization="uniform", message_bits=1, value_min=0, value_max=1)
    np.testing.assert_array_equal(quantize(np.array([0.2, 0.7]), one_bit), [0.0, 1.0])


def test_float32_round_trip() -> None:
    cfg = ChannelConfig()
    x = np.array([0.1, 123.456789, 1e-3, -7.0])
    q = quantize(x, cfg)
    np.testing.assert_array_equal(q, x.astype(np.float32).astype(np.float64))
    assert q.dtype == np.float64
    np.testing.assert_array_equal(quantize(q, cfg), q)  # idempotent
    assert np.max(np.abs(q - x) / np.abs(x)) < 2**-24 * 1.0001
    x64 = ChannelConfig(quantization="float64", message_bits=64)
    np.testing.assert_array_equal(quantize(x, x64), x)


def test_channel_delivers_quantised_value() -> None:
    cfg = ChannelConfig(
        quantization="uniform", message_bits=4, value_min=0, value_max=15, propagation_delay=False
    )
    chan = AcousticChannel(cfg, 1, 2)
    chan.step(
        0.0,
        0.1,
        _line_positions(1, 5.0),
        np.ones((1, 2), bool),
        np.array([[3.4, 20.0]]),
        np.random.default_rng(0),
    )
    assert chan.last_value[0, 0, 1] == 3.0 and chan.last_value[0, 1, 0] == 15.0


def test_newer_message_overwrites_pending() -> None:
    # 3000 m -> 2 s delay; the budget allows (and the sender uses) one message every 0.5 s
    cfg = ChannelConfig(quantization="float64", message_bits=64, bandwidth_bps=128.0)
    chan = AcousticChannel(cfg, 1, 2)
    pos = _line_positions(1, 3000.0)
    _run(chan, pos, 0.5, 10, np.random.default_rng(0))
    # sent at t = 0, 0.5, ..., 4.5: each one is overwritten in flight by the next (single
    # pending slot per link), so with delay > send interval nothing is ever delivered.
    assert chan.overwritten_count[0, 0, 1] == 9
    assert chan.delivered_count[0, 0, 1] == 0
    assert chan.pending_tx_time_s[0, 0, 1] == 4.5
    # once the sender stops, the last message arrives 2 s after it was sent
    quiet = np.zeros((1, 2), dtype=bool)
    for k in range(10, 15):
        chan.step(np.array([k * 0.5]), 0.5, pos, quiet, np.zeros((1, 2)), np.random.default_rng(0))
    assert chan.delivered_count[0, 0, 1] == 1
    assert chan.last_tx_time_s[0, 0, 1] == 4.5
    assert chan.last_rx_time_s[0, 0, 1] == pytest.approx(6.5)


def test_delay_shorter_than_interval_delivers_every_message() -> None:
    cfg = ChannelConfig(quantization="float64", message_bits=64, bandwidth_bps=128.0)
    chan = AcousticChannel(cfg, 1, 2)
    _run(chan, _line_positions(1, 600.0), 0.5, 10, np.random.default_rng(0))  # 0.4 s delay
    assert chan.overwritten_count[0, 0, 1] == 0
    assert chan.delivered_count[0, 0, 1] == 10
    assert chan.last_tx_time_s[0, 0, 1] == 4.5
    assert chan.last_rx_time_s[0, 0, 1] == pytest.approx(4.9)


def test_reset_mask() -> None:
    cfg = ChannelConfig(propagation_delay=False)
    chan = AcousticChannel(cfg, 3, 2)
    _run(chan, _line_positions(3, 5.0), 0.1, 5, np.random.default_rng(0))
    chan.reset(np.array([True, False, False]))
    assert np.all(np.isnan(chan.last_value[0])) and np.all(chan.delivered_count[0] == 0)
    assert chan.delivered_count[1, 0, 1] > 0
    assert np.all(chan.tokens[0] == cfg.capacity_bits)


def test_determinism_with_seeded_rng() -> None:
    cfg = ChannelConfig(loss_model="bernoulli", loss_probability=0.5)

    def final_state(seed: int) -> tuple[np.ndarray, np.ndarray]:
        chan = AcousticChannel(cfg, 5, 3)
        rng = np.random.default_rng(seed)
        pos = rng.uniform(0, 2000, (5, 3, 3))
        _run(chan, pos, 0.1, 50, rng, values_fn=lambda k: np.full((5, 3), float(k)))
        return chan.last_value.copy(), chan.delivered_count.copy()

    a, b = final_state(11), final_state(11)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[1], final_state(12)[1])


def test_link_ranges_symmetric_3d() -> None:
    pos = np.array([[[0.0, 0.0, 0.0], [3.0, 4.0, 12.0]]])
    r = link_ranges(pos)
    np.testing.assert_allclose(r, [[[0.0, 13.0], [13.0, 0.0]]])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"bandwidth_bps": 0.0}, "bandwidth_bps"),
        ({"bandwidth_bps": -5.0}, "bandwidth_bps"),
        ({"loss_probability": 1.5}, "loss_probability"),
        ({"loss_probability": -0.1}, "loss_probability"),
        ({"message_bits": 0, "quantization": "uniform"}, "message_bits"),
        ({"message_bits": 16}, "message_bits"),  # float32 needs 32 bits
        ({"message_bits": 32, "quantization": "float64"}, "message_bits"),
        ({"quantization": "uniform", "value_min": 1.0, "value_max": 1.0}, "value_max"),
        ({"quantization": "int8"}, "quantization"),
        ({"loss_model": "gilbert"}, "loss_model"),
        ({"sound_speed_mps": 0.0}, "sound_speed_mps"),
        ({"snr_width_db": 0.0}, "snr_width_db"),
        ({"bandwidth_hz": -1.0}, "bandwidth_hz"),
        ({"absorption_db_per_km": -1.0}, "absorption_db_per_km"),
        ({"source_level_db": float("nan")}, "source_level_db"),
        ({"bit_rate_bps": 0.0}, "bit_rate_bps"),
        ({"bit_rate_bps": float("inf")}, "bit_rate_bps"),
        ({"preamble_s": -0.1}, "preamble_s"),
        ({"header_bits": -1}, "header_bits"),
        ({"header_bits": 8.0}, "header_bits"),  # a float where an integer is meant
        ({"frame_bits": 0}, "frame_bits"),
        ({"timestamp_bits": 0}, "timestamp_bits"),
        ({"half_duplex": True}, "half_duplex"),  # no airtime: nothing to be deaf to
        ({"collisions": True}, "collisions"),
        ({"half_duplex": 1, "preamble_s": 1.0}, "half_duplex"),  # an int where a bool is meant
        ({"tdma_slot_s": 0.0}, "tdma_slot_s"),
        ({"tdma_slot_s": 0.5, "preamble_s": 1.0}, "tdma_slot_s"),  # slot < airtime
        ({"tdma_slot_s": 1.0, "preamble_s": 0.9, "tdma_guard_s": 0.2}, "tdma_slot_s"),
        ({"tdma_guard_s": -1.0, "tdma_slot_s": 1.0}, "tdma_guard_s"),
        ({"tdma_guard_s": 0.1}, "tdma_guard_s"),  # a guard without slots
        ({"loss_probability": "0.2"}, "loss_probability"),  # a string where a number is meant
        ({"bandwidth_bps": [100.0]}, "bandwidth_bps"),
        ({"ge_p_good_to_bad": 1.5}, "ge_p_good_to_bad"),
        ({"ge_p_bad_to_good": -0.1}, "ge_p_bad_to_good"),
        ({"ge_p_good_to_bad": 0.0, "ge_p_bad_to_good": 0.0}, "ge_p_bad_to_good"),  # no chain
        ({"ge_loss_good": float("nan")}, "ge_loss_good"),
        ({"ge_loss_bad": 2.0}, "ge_loss_bad"),
        ({"ge_loss_bad": "1"}, "ge_loss_bad"),
        ({"blackout_start_s": 10.0}, "blackout_end_s"),  # an end is needed
        ({"blackout_end_s": 10.0}, "blackout_start_s"),
        ({"blackout_start_s": 10.0, "blackout_end_s": 10.0}, "blackout_end_s"),  # empty window
        ({"blackout_start_s": float("-inf"), "blackout_end_s": 1.0}, "blackout_start_s"),
        ({"blackout_start_s": 0.0, "blackout_end_s": float("inf")}, "blackout_end_s"),
        (
            {
                "message_bits": 64,
                "quantization": "float64",
                "bucket_capacity_bits": 80.0,
                "timestamped": True,
            },
            "bucket_capacity_bits",
        ),  # 96-bit packets  # fmt: skip
    ],
)
def test_bad_config_names_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"ChannelConfig.{name}"):
        ChannelConfig(**kwargs)


def test_unknown_names_list_accepted_ones() -> None:
    with pytest.raises(ValueError, match="'none', 'bernoulli', 'snr', 'gilbert_elliott'"):
        ChannelConfig(loss_model="gilbert")
    with pytest.raises(ValueError, match="'float32', 'float64', 'uniform'"):
        ChannelConfig(quantization="int8")


@pytest.mark.parametrize(
    "cfg",
    [
        ChannelConfig(),
        ChannelConfig(loss_model="bernoulli", loss_probability=0.3, bandwidth_bps=40.0),
        ChannelConfig(loss_model="snr", bandwidth_bps=50.0, propagation_delay=False),
        ChannelConfig(quantization="uniform", message_bits=12, value_max=600.0),
        # no airtime: packet sizes and TDMA gating stay on the compiled path
        ChannelConfig(header_bits=16, timestamped=True, bandwidth_bps=300.0),
        ChannelConfig(frame_bits=48, loss_model="bernoulli", loss_probability=0.1),
        ChannelConfig(tdma_slot_s=0.3, bandwidth_bps=500.0),
        # burst losses and a blackout window (inside the 30 s run) stay compiled too
        ChannelConfig(loss_model="gilbert_elliott", bandwidth_bps=200.0),
        ChannelConfig(
            loss_model="gilbert_elliott",
            ge_p_good_to_bad=0.3,
            ge_p_bad_to_good=0.1,
            ge_loss_good=0.1,
            ge_loss_bad=0.8,
            blackout_start_s=5.0,
            blackout_end_s=12.5,
            bandwidth_bps=300.0,
        ),
        ChannelConfig(loss_model="snr", blackout_start_s=3.05, blackout_end_s=20.0),
        ChannelConfig(blackout_start_s=1.0, blackout_end_s=2.0, propagation_delay=False),
        # airtime mode: one transmitter, half duplex, collisions, the in-flight queue (ranges
        # of km: up to ~4 packets in flight per link, the oldest evicted), TDMA, timestamps
        ChannelConfig(preamble_s=0.25, bandwidth_bps=400.0),
        ChannelConfig(preamble_s=0.3, half_duplex=True, collisions=True, bandwidth_bps=400.0),
        ChannelConfig(
            bit_rate_bps=200.0,
            frame_bits=64,
            half_duplex=True,
            collisions=True,
            loss_model="snr",
            source_level_db=170.0,
            bandwidth_bps=400.0,
        ),
        ChannelConfig(
            preamble_s=0.2,
            collisions=True,
            timestamped=True,
            loss_model="bernoulli",
            loss_probability=0.2,
            bandwidth_bps=600.0,
            propagation_delay=False,
        ),
        ChannelConfig(
            preamble_s=0.15,
            half_duplex=True,
            collisions=True,
            tdma_slot_s=0.5,
            tdma_guard_s=0.2,
            bandwidth_bps=400.0,
        ),
        ChannelConfig(
            preamble_s=0.4,
            half_duplex=True,
            collisions=True,
            loss_model="gilbert_elliott",
            ge_p_good_to_bad=0.3,
            ge_p_bad_to_good=0.2,
            ge_loss_good=0.1,
            ge_loss_bad=0.9,
            blackout_start_s=4.0,
            blackout_end_s=9.0,
            bandwidth_bps=300.0,
        ),
        ChannelConfig(
            preamble_s=0.2,
            quantization="uniform",
            message_bits=12,
            value_max=600.0,
            collisions=True,
            bandwidth_bps=100.0,
        ),
    ],
)
def test_compiled_step_equals_numpy_step(cfg: ChannelConfig) -> None:
    """The Numba step and the NumPy step leave identical channel states (bit for bit)."""
    pytest.importorskip("numba")
    E, V = 5, 4
    ref, fast = AcousticChannel(cfg, E, V), AcousticChannel(cfg, E, V)
    ref.use_kernel = False
    r_ref, r_fast, r = np.random.default_rng(0), np.random.default_rng(0), np.random.default_rng(5)
    names = ["tokens", "bits_sent", "dropped_budget", "sent_count", "dropped_budget_count",
             "bits_sent_total", "pending_value", "pending_tx_time_s", "pending_arrival_s",
             "last_value", "last_rx_time_s", "last_tx_time_s", "delivered", "delivered_count",
             "lost_count", "overwritten_count", "dropped_schedule_count", "dropped_busy_count",
             "collided_count", "half_duplex_lost_count", "blackout_lost_count",
             "ge_state", "dropped_busy", "dropped_schedule", "tx_start_s", "tx_end_s",
             "inflight_value", "inflight_tx_time_s", "inflight_rx_start_s", "inflight_rx_end_s",
             "inflight_occupied", "inflight_decodable"]  # fmt: skip
    for k in range(300):
        pos = r.uniform(-1500.0, 1500.0, (E, V, 3))  # ranges up to km: delays span steps
        tx, val = r.random((E, V)) < 0.5, r.uniform(0.0, 500.0, (E, V))
        t = np.full(E, k * 0.1)
        ref.step(t, 0.1, pos, tx, val, r_ref)
        fast.step(t, 0.1, pos, tx, val, r_fast)
        if k % 37 == 0:  # every step alike, not only the end
            for n in names:
                np.testing.assert_array_equal(getattr(ref, n), getattr(fast, n), err_msg=n)
    for n in names:
        np.testing.assert_array_equal(getattr(ref, n), getattr(fast, n), err_msg=n)
    assert ref.delivered_count.sum() > 0
    if ref.airtime_mode:  # the airtime machine was exercised
        assert ref.dropped_busy_count.sum() > 0
        if cfg.collisions:
            assert ref.collided_count.sum() > 0
        if cfg.half_duplex:
            assert ref.half_duplex_lost_count.sum() > 0


def test_defaults_keep_the_instantaneous_compiled_model() -> None:
    cfg = ChannelConfig()
    assert cfg.packet_bits == cfg.message_bits == 32 and cfg.airtime_s == 0.0
    assert cfg.min_interval_s == pytest.approx(0.32)  # 32 bit / 100 bit/s, as before
    assert not AcousticChannel(cfg, 1, 2).airtime_mode
    assert AcousticChannel(ChannelConfig(preamble_s=0.5), 1, 2).airtime_mode


def test_packet_bits_header_timestamp_and_frames() -> None:
    cfg = ChannelConfig(header_bits=24, timestamped=True, timestamp_bits=40)
    assert cfg.packet_bits == 24 + 32 + 40
    framed = ChannelConfig(header_bits=24, frame_bits=64)  # 56 bits -> one 64-bit frame
    assert framed.packet_bits == 64
    assert ChannelConfig(header_bits=40, frame_bits=64).packet_bits == 128  # 72 -> two frames
    timed = ChannelConfig(bit_rate_bps=100.0, preamble_s=0.25, header_bits=8)
    assert timed.airtime_s == pytest.approx(0.25 + (8 + 32) / 100.0)
    assert timed.min_interval_s == pytest.approx(max(40 / 100.0, timed.airtime_s))


def test_budget_and_bits_sent_count_the_whole_packet() -> None:
    # 32 payload + 16 header + 32 timestamp = 80 bits per message, 160 bit/s: one per 0.5 s
    cfg = ChannelConfig(header_bits=16, timestamped=True, bandwidth_bps=160.0,
                        bucket_capacity_bits=80.0, propagation_delay=False)  # fmt: skip
    chan = AcousticChannel(cfg, 2, 2)
    _run(chan, _line_positions(2, 10.0), 0.1, 100, np.random.default_rng(0))
    assert set(np.unique(chan.bits_sent_total / np.maximum(chan.sent_count, 1))) == {80.0}
    assert np.all(np.abs(chan.sent_count - 20) <= 1)  # 10 s at one 80-bit packet per 0.5 s


def test_tdma_gates_requests_outside_the_slot() -> None:
    cfg = ChannelConfig(tdma_slot_s=0.5, bandwidth_bps=1000.0, propagation_delay=False)
    chan = AcousticChannel(cfg, 1, 3)
    sends = []
    for k in range(30):
        t = k * 0.1
        chan.step(t, 0.1, _line_positions(1, 10.0, 3), np.ones((1, 3), bool),
                  np.zeros((1, 3)), np.random.default_rng(0))  # fmt: skip
        sends.append(chan.bits_sent[0] > 0)
    sends = np.array(sends)  # (30, 3)
    owner = np.floor(np.arange(30) * 0.1 / 0.5 + 1e-9).astype(int) % 3
    np.testing.assert_array_equal(sends, owner[:, None] == np.arange(3)[None, :])
    assert np.all(chan.dropped_schedule_count + chan.sent_count == 30)


@pytest.mark.parametrize(
    "cfg",
    [
        ChannelConfig(),
        ChannelConfig(loss_model="snr", blackout_start_s=2.0, blackout_end_s=4.0),
        ChannelConfig(loss_model="gilbert_elliott", ge_p_good_to_bad=0.3, ge_p_bad_to_good=0.2),
        ChannelConfig(loss_model="bernoulli", loss_probability=0.3, bandwidth_bps=60.0),
    ],
    ids=["default", "snr-blackout", "gilbert-elliott", "bernoulli-budget"],
)
def test_threaded_compiled_step_equals_numpy_step(monkeypatch, cfg: ChannelConfig) -> None:
    """The instantaneous link's threaded kernel (envs over the Numba threads, in blocks of
    ``BLOCK_ENVS``: two whole blocks and a partial one here) leaves the NumPy step's state."""
    pytest.importorskip("numba")
    from auv_envs.core import channel as channel_module
    from auv_envs.core import channel_kernel
    from auv_envs.core.kernels import BLOCK_ENVS

    monkeypatch.setattr(channel_module, "_channel_kernel", channel_kernel._channel_kernel_parallel)
    E, V = 2 * BLOCK_ENVS + 5, 7
    ref, fast = AcousticChannel(cfg, E, V), AcousticChannel(cfg, E, V)
    ref.use_kernel = False
    r_ref, r_fast, r = np.random.default_rng(0), np.random.default_rng(0), np.random.default_rng(5)
    names = ["tokens", "bits_sent", "dropped_budget", "sent_count", "dropped_budget_count",
             "bits_sent_total", "pending_value", "pending_tx_time_s", "pending_arrival_s",
             "last_value", "last_rx_time_s", "last_tx_time_s", "delivered", "delivered_count",
             "lost_count", "overwritten_count", "blackout_lost_count", "ge_state"]  # fmt: skip
    for k in range(60):
        pos = r.uniform(-900.0, 900.0, (E, V, 3))  # delays of up to about one step
        tx, val = r.random((E, V)) < 0.6, r.uniform(0.0, 500.0, (E, V))
        t = np.full(E, k * 0.1)
        ref.step(t, 0.1, pos, tx, val, r_ref)
        fast.step(t, 0.1, pos, tx, val, r_fast)
        for n in names:
            np.testing.assert_array_equal(getattr(ref, n), getattr(fast, n), err_msg=n)
    assert ref.delivered_count.sum() > 0 and ref.overwritten_count.sum() > 0
