"""Messages of several values on a real packet: the hand-made modes (s_1 with its rate, with a
timestamp, with the leader's next stop), learned messages of ``message_size`` values, their
packet accounting, quantisation and decoding, and the followers' use of them."""

from __future__ import annotations

import numpy as np
import pytest

from agents import AnalyticPolicy, EventTriggerPolicy
from auv_envs.core.channel import AcousticChannel, ChannelConfig, quantize, quantize_fields
from auv_envs.core.messages import field_names, next_stop_m, predicted_s1
from auv_envs.core.modem import channel_config_from_spec
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.fused import fused_unsupported_reason
from auv_envs.tasks.options import FormationOptions

SCHEDULE = {"speed_schedule": [[0, 0.5], [20, 0.8], [40, 0.3], [60, 0.5]]}
STOPS = {"inspection_stops": {"per_100m": 3.0, "duration_s": [5, 10]}}


# ------------------------------------------------------------------ the packet
def test_packet_bits_count_every_value_header_and_timestamp() -> None:
    cfg = ChannelConfig(message_fields=3, message_bits=12, quantization="uniform",
                        header_bits=8, timestamped=True, timestamp_bits=16)  # fmt: skip
    assert cfg.payload_bits == 36 and cfg.raw_packet_bits == 8 + 36 + 16
    assert cfg.packet_bits == 60
    framed = ChannelConfig(message_fields=3, header_bits=8, frame_bits=64)
    assert framed.raw_packet_bits == 104 and framed.packet_bits == 128


@pytest.mark.parametrize(("preset", "most"), [("micromodem", 8), ("nanomodem", 16)])
def test_the_modems_packet_limits_the_values(preset: str, most: int) -> None:
    cfg = channel_config_from_spec({"preset": preset, "message_fields": most}, 0.1)
    assert cfg.raw_packet_bits == cfg.max_packet_bits == cfg.frame_bits
    with pytest.raises(ValueError, match="does not fit the modem.*max_packet_bits"):
        channel_config_from_spec({"preset": preset, "message_fields": most + 1}, 0.1)
    with pytest.raises(ValueError, match="does not fit the modem"):
        channel_config_from_spec(
            {"preset": preset, "message_fields": most, "timestamped": True}, 0.1
        )


def test_a_learned_message_too_big_for_the_modem_is_refused() -> None:
    with pytest.raises(ValueError, match="max_packet_bits"):
        FormationOptions.from_kwargs(message_mode="learned", message_size=9, channel="micromodem")


# ------------------------------------------------------------------ the channel carries them
CONFIGS = [
    ChannelConfig(
        message_fields=2, bandwidth_bps=500.0, loss_model="bernoulli", loss_probability=0.3
    ),  # fmt: skip
    ChannelConfig(
        message_fields=3,
        preamble_s=0.2,
        collisions=True,
        half_duplex=True,
        loss_model="bernoulli",
        loss_probability=0.2,
        bandwidth_bps=600.0,
    ),  # fmt: skip
    ChannelConfig(
        message_fields=2,
        quantization="uniform",
        message_bits=10,
        value_max=600.0,
        preamble_s=0.15,
        collisions=True,
        bandwidth_bps=400.0,
    ),  # fmt: skip
]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_every_value_rides_with_its_packet(cfg: ChannelConfig) -> None:
    """Field m of the packet a receiver decoded is the field m sent with that packet (each
    field a known function of the first and the send time), on the compiled and the NumPy
    step alike, bit for bit; the budget charges the whole packet."""
    E, V, M = 4, 3, cfg.message_fields
    chans = [AcousticChannel(cfg, E, V) for _ in range(2)]
    chans[1].use_kernel = False
    lo, hi = np.full(M, -50.0), np.full(M, 50.0)
    lo[0], hi[0] = cfg.value_min, cfg.value_max
    for c in chans:
        c.set_field_ranges(lo, hi)
    rngs = [np.random.default_rng(0), np.random.default_rng(0)]
    r = np.random.default_rng(3)
    history = []
    for k in range(400):
        pos = r.uniform(-300.0, 300.0, (E, V, 3))  # delays of several steps
        tx = r.random((E, V)) < 0.15
        vals = np.empty((E, V, M))
        vals[..., 0] = r.uniform(0.0, 500.0, (E, V))
        vals[..., 1:] = r.uniform(-60.0, 60.0, (E, V, M - 1))  # beyond the range: clipped
        history.append(vals)
        t = np.full(E, 0.1 * k)
        for c, g in zip(chans, rngs, strict=True):
            c.step(t, 0.1, pos, tx, vals, g)
            np.testing.assert_array_equal(c.bits_sent[c.bits_sent > 0], cfg.packet_bits)
    fast, ref = chans
    for name in ("last_value", "last_tx_time_s", "last_fields", "bits_sent_total"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    got = np.isfinite(ref.last_tx_time_s)
    assert ref.delivered_count.sum() > 50  # and packets lost, collided or overwritten:
    assert (ref.lost_count + ref.collided_count + ref.overwritten_count).sum() > 0
    np.testing.assert_array_equal(ref.last_fields[..., 0][got], ref.last_value[got])
    # the fields decoded are those sent with the packet of that send time, quantised as sent
    e, s, rcv = np.nonzero(got)
    k = np.rint(ref.last_tx_time_s[e, s, rcv] / 0.1).astype(int)
    raw = np.stack(history)[k, e, s]  # (n, M)
    np.testing.assert_array_equal(ref.last_fields[e, s, rcv], quantize_fields(raw, cfg, lo, hi))
    np.testing.assert_array_equal(ref.last_value[e, s, rcv], quantize(raw[:, 0], cfg))


def test_values_of_the_wrong_shape_raise() -> None:
    c = AcousticChannel(ChannelConfig(message_fields=2), 2, 3)
    with pytest.raises(ValueError, match="message_fields"):
        c.step(0.0, 0.1, np.zeros((2, 3, 3)), np.ones((2, 3), bool), np.zeros((2, 3)),
               np.random.default_rng(0))  # fmt: skip


# ------------------------------------------------------------------ learned messages
def test_a_learned_message_fits_the_modems_packet_and_is_quantised_as_sent() -> None:
    """Three learned values on the nanomodem, 8-bit uniform: one 512-bit frame per message
    (counted in ``bits_sent``), and the follower observes exactly the quantised values."""
    chan = {"preset": "nanomodem", "message_bits": 8, "quantization": "uniform",
            "value_min": -1.0, "value_max": 1.0, "propagation_delay": False}  # fmt: skip
    opts = FormationOptions.from_kwargs(message_mode="learned", message_size=3, channel=chan)
    cfg = opts.sim.channel
    assert cfg.message_fields == 3 and cfg.raw_packet_bits == 24 <= cfg.max_packet_bits
    task = FormationTask(opts, num_envs=2)
    assert fused_unsupported_reason(task) == (
        "a message of several values (the fused step carries one per packet)"
    )
    am, lay = task.action_map, task.layout
    assert am.message_size == 3 and am.names[-3:] == ("message", "message_1", "message_2")
    one = FormationTask(FormationOptions.from_kwargs(message_mode="learned", channel=chan))
    assert lay.dim == one.layout.dim + 2 * (task.n_agents - 1)  # 2 more values per sender
    assert lay.names[lay.extra_slot(0, 2)] == "msg_0_m2"
    task.reset(seeds=np.array([0, 1]))
    rng = np.random.default_rng(1)
    sent = None
    for k in range(40):
        a = rng.uniform(-1, 1, (2, task.n_agents, task.act_dim))
        a[:, :, am.gate_index] = -1.0
        if k == 5:  # the leader sends once
            a[:, 0, am.gate_index] = 1.0
            sent = a[:, 0, am.message_index : am.message_index + 3].copy()
            obs, *_, infos = task.step(a)
            np.testing.assert_array_equal(infos["bits_sent"][:, 0], cfg.packet_bits)
            assert cfg.packet_bits == 512
        else:
            obs, *_ = task.step(a)
    q = quantize(sent, cfg)
    got = np.stack([obs[:, 1, lay.message_slot(1, 0)]]
                   + [obs[:, 1, lay.extra_slot(0, m)] for m in (1, 2)], -1)  # fmt: skip
    np.testing.assert_array_equal(got, q)
    assert np.abs(got - sent).max() <= 1.0 / 255 + 1e-12


# ------------------------------------------------------------------ options
def test_modes_set_the_channels_packet() -> None:
    base = FormationOptions.from_kwargs()
    assert base.sim.channel.packet_bits == 32 and base.sim.channel.bandwidth_bps == 400.0
    rate = FormationOptions.from_kwargs(message_mode="arc_length_rate")
    assert rate.sim.channel.message_fields == 2 and rate.sim.channel.bandwidth_bps == 800.0
    stamp = FormationOptions.from_kwargs(message_mode="arc_length_timestamp", channel="ideal")
    assert stamp.sim.channel.timestamped and stamp.sim.channel.message_fields == 1
    assert stamp.sim.channel.packet_bits == 64
    micro = FormationOptions.from_kwargs(message_mode="arc_length_rate", channel="micromodem")
    assert micro.sim.channel.message_fields == 2 and micro.sim.channel.packet_bits == 256


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"message_mode": "next_stop"}, "needs inspection_stops or speed_schedule"),
        ({"message_mode": "arc_length", "message_size": 2}, "message_size applies to"),
        ({"message_mode": "learned", "message_size": 17}, "message_size"),
        ({"message_mode": "arc_length_timestamp", "channel": {"timestamped": False}},
         "timestamped=True"),
        ({"message_mode": "arc_length_rate", "channel": {"message_fields": 1}},
         "message_fields must be 2"),
        ({"message_mode": "rate"}, "message_mode"),
    ],
)  # fmt: skip
def test_bad_message_options_name_the_parameter(kw, match) -> None:
    with pytest.raises(ValueError, match=match):
        FormationOptions.from_kwargs(**kw)


def test_direct_options_need_a_matching_channel() -> None:
    with pytest.raises(ValueError, match="message_fields must be 2"):
        FormationOptions(message_mode="arc_length_rate")


# ------------------------------------------------------------------ what is sent and seen
def test_next_stop_follows_the_plan() -> None:
    class Plan:
        times = np.array([[0.0, 10.0, 20.0]])
        speeds = np.array([[0.5, 0.0, 0.5]])

    end = np.array([400.0])
    at = [next_stop_m(np.array([100.0]), np.array([t]), Plan, 0.5, end)[0] for t in (0, 4, 15)]
    assert at == [105.0, 103.0, 100.0]
    assert next_stop_m(np.array([100.0]), np.array([25.0]), Plan, 0.5, end)[0] == 400.0


def test_prediction_of_each_mode() -> None:
    s1, age = np.array([10.0, 10.0]), np.array([4.0, 4.0])
    assert predicted_s1(("s_1",), s1, None, age, 0.5).tolist() == [12.0, 12.0]
    rate = predicted_s1(field_names("arc_length_rate"), s1, np.array([0.25, 1.0]), age, 0.5)
    assert rate.tolist() == [11.0, 14.0]
    stop = predicted_s1(field_names("next_stop"), s1, np.array([11.0, 30.0]), age, 0.5)
    assert stop.tolist() == [11.0, 12.0]


@pytest.mark.parametrize(
    "kw",
    [
        {"message_mode": "arc_length_rate", **SCHEDULE},
        {"message_mode": "next_stop", **STOPS, "channel": "nanomodem"},
        {"message_mode": "learned", "message_size": 2},
    ],
)
def test_compiled_and_numpy_backends_step_alike(kw) -> None:
    """A message of several values steps stage by stage on the Numba backend, bit for bit the
    NumPy reference (observations, rewards, infos, the channel's decoded fields)."""
    runs = []
    for backend in ("numba", "numpy"):
        task = FormationTask(FormationOptions.from_kwargs(backend=backend, **kw), num_envs=3)
        if backend == "numpy":
            task.sim.channel.use_kernel = False
        pol = AnalyticPolicy(task)
        obs, _ = task.reset(seeds=np.arange(3))
        rng = np.random.default_rng(2)
        out = []
        for _ in range(150):
            a = pol.act(obs)
            a[..., : task.action_map.command_dim] += rng.normal(0, 0.05, (3, 3, 1))
            obs, rew, term, trunc, infos = task.step(np.clip(a, -1, 1))
            out.append((obs.copy(), rew.copy(), infos["formation_error"].copy()))
        runs.append((out, task))
    (fa, ft), (ra, rt) = runs
    assert ft._fused is False
    for x, y in zip(fa, ra, strict=True):
        for u, w in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, w)
    np.testing.assert_array_equal(ft.sim.channel.last_fields, rt.sim.channel.last_fields)
    assert np.isfinite(ft.sim.channel.last_fields[:, 0, 1]).all()


def test_the_rate_message_is_decoded_and_used() -> None:
    """The follower observes the leader's rate (s' for the leader) and predicts with it."""
    task = FormationTask(
        FormationOptions.from_kwargs(message_mode="arc_length_rate", broadcast_period_s=2.0,
                                     **SCHEDULE), num_envs=1)  # fmt: skip
    pol = AnalyticPolicy(task)
    obs, _ = task.reset(seeds=np.array([0]))
    for _ in range(301):
        sent = task.message_values()[0, 0]
        obs, *_ = task.step(pol.act(obs))
    lay = task.layout
    rate = obs[0, 1, lay.extra_slot(0, 1)] * lay.scale[lay.extra_slot(0, 1)]
    assert rate == np.float32(task.sim.channel.last_fields[0, 0, 1, 1])
    assert abs(rate - 0.8) < 0.05  # the leader flies the schedule's 0.8 m/s at t = 30 s
    assert sent.shape == (2,)


def test_arc_length_timestamp_is_the_timestamped_channel() -> None:
    """The mode is the paper's message on a timestamped channel, bit for bit."""
    obs = []
    for kw in ({"message_mode": "arc_length_timestamp", "channel": "nanomodem"},
               {"channel": {"preset": "nanomodem", "timestamped": True}}):  # fmt: skip
        task = FormationTask(FormationOptions.from_kwargs(**kw), num_envs=2)
        pol = AnalyticPolicy(task)
        o, _ = task.reset(seeds=np.arange(2))
        for _ in range(100):
            o, *_ = task.step(pol.act(o))
        obs.append(o)
    np.testing.assert_array_equal(obs[0], obs[1])


def _event_run(mode: str, extra: dict) -> tuple[float, float]:
    task = FormationTask(FormationOptions.from_kwargs(message_mode=mode, **extra), num_envs=2)
    pol = EventTriggerPolicy(task, threshold_m=0.2)
    obs, _ = task.reset(seeds=np.arange(2))
    pol.reset()
    err = []
    for _ in range(900):
        obs, _, _, _, infos = task.step(pol.act(obs))
        err.append(np.abs(infos["formation_error"][:, 1:]).mean())
    return float(np.mean(err[200:])), float(task.sim.channel.bits_sent_total.sum())


def test_event_trigger_predicts_with_the_rate() -> None:
    """Under a speed schedule the leader's trigger mirrors the rate prediction: far fewer
    messages than with s_1 alone (which dead-reckons at the nominal speed)."""
    err0, bits0 = _event_run("arc_length", SCHEDULE)
    err1, bits1 = _event_run("arc_length_rate", SCHEDULE)
    assert bits1 < 0.5 * bits0
    assert err1 < 1.2 * err0


def test_a_dict_channels_budget_follows_the_messages_values() -> None:
    """The budget of a ``channel={...}`` dict covers the mode's values and timestamp, and no
    more than before for the paper's message (a user's own timestamp or header is theirs)."""
    budget = {}
    for name, kw in {
        "own_stamp": {"channel": {"timestamped": True}},
        "header": {"channel": {"header_bits": 16}},
        "rate": {"message_mode": "arc_length_rate", "channel": {"loss_model": "none"}},
        "stamp": {"message_mode": "arc_length_timestamp", "channel": {"loss_model": "none"}},
        "learned4": {"message_mode": "learned", "message_size": 4},
    }.items():
        budget[name] = FormationOptions.from_kwargs(**kw).sim.channel.bandwidth_bps
    assert budget == {"own_stamp": 400.0, "header": 400.0, "rate": 800.0, "stamp": 800.0,
                      "learned4": 1600.0}  # fmt: skip


def test_pareto_runs_the_hand_made_messages(tmp_path) -> None:
    """``messages.modes`` adds each message under the trigger (and the periodic broadcast)
    where the scenario can send it, with a note where not; the packets are the message's."""
    from baselines import pareto

    raw = {
        "seed": 3, "episodes": 1, "learned_gates": [],
        "scenarios": [
            {"name": "plain", "options": {"episode_length_s": 20.0}},
            {"name": "stops", "options": {"episode_length_s": 20.0, **STOPS}},
        ],
        "periodic": {"periods_s": [1.0]}, "event": {"thresholds_m": [0.5]},
        "messages": {"modes": ["arc_length_rate", "next_stop"], "periodic": True},
    }  # fmt: skip
    cfg = pareto.resolve_config(raw)
    todo, notes = pareto.jobs(cfg)
    names = [(j.scenario["name"], j.policy) for j in todo]
    assert ("plain", "analytic_event_rate") in names and (
        "plain",
        "analytic_periodic_rate",
    ) in names
    assert ("stops", "analytic_event_next_stop") in names
    assert ("plain", "analytic_event_next_stop") not in names
    assert any("plain: message next_stop left out" in n for n in notes)
    job = next(j for j in todo if j.policy == "analytic_event_rate")
    row = pareto.run_job(job, cfg["seed"])
    assert row["fleet_bits_per_s"] > 0
    assert row["messages_per_s"] == row["fleet_bits_per_s"] / 64.0  # s_1 and its rate
    with pytest.raises(ValueError, match="messages.modes"):
        pareto.resolve_config({**raw, "messages": {"modes": ["arc_length"]}})


def test_followers_dead_reckon_with_the_received_rate() -> None:
    """At one message every 5 s under a speed schedule the followers that predict with the
    leader's rate keep a far smaller error than those that assume the nominal speed."""
    err = {}
    for mode in ("arc_length", "arc_length_rate"):
        task = FormationTask(FormationOptions.from_kwargs(
            message_mode=mode, broadcast_period_s=5.0, **SCHEDULE), num_envs=2)  # fmt: skip
        pol = AnalyticPolicy(task)
        obs, _ = task.reset(seeds=np.arange(2))
        e = []
        for _ in range(700):
            obs, _, _, _, infos = task.step(pol.act(obs))
            e.append(np.abs(infos["formation_error"][:, 1:]).mean())
        err[mode] = float(np.mean(e[200:]))
    assert err["arc_length_rate"] < 0.6 * err["arc_length"], err
