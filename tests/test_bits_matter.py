"""Scenarios where communication matters: the leader's mission speed profile (inspection stops,
speed schedules) and the along-track current, and the "bits buy accuracy" design requirement:
the steady |Delta s| of the cheapest periodic broadcast is at least 10x that of the richest."""

from __future__ import annotations

import numpy as np
import pytest

from auv_envs.core import state as st
from auv_envs.core.mission import MissionProfile, speed_profile_spec
from auv_envs.tasks import FormationTask
from auv_envs.tasks.options import FormationOptions
from baselines.config_files import CONFIG_DIR, load_yaml
from baselines.pareto import steady_by_period

STOPS = {"per_100m": 2, "duration_s": [30, 90], "speed_mps": 0.0}
SCHEDULE = {"segment_s": [20, 60], "speed_mps": [0.2, 1.4]}


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"inspection_stops": {"per_100m": 0, "duration_s": [1, 2]}}, "per_100m"),
        ({"inspection_stops": {"per_100m": 1, "duration_s": [5, 2]}}, r"duration_s\[1\]"),
        ({"inspection_stops": {"per_100m": 1, "duration_s": [1, 2], "speed_mps": 1.0}},
         "speed_mps"),
        ({"inspection_stops": {"per_100m": 1}}, "duration_s"),
        ({"inspection_stops": {"per_100m": 1, "duration_s": [1, 2], "bogus": 1}}, "bogus"),
        ({"speed_schedule": [[1.0, 1.0]]}, "start at 0 s"),
        ({"speed_schedule": [[0.0, 1.0], [5.0, 2.0]]}, r"speed_schedule\[1\]\[1\]"),
        ({"speed_schedule": {"segment_s": [0, 2], "speed_mps": [0.2, 1.0]}}, "segment_s"),
        ({"speed_schedule": [[0.0, 1.0]], "inspection_stops": STOPS}, "not both"),
    ],
)  # fmt: skip
def test_profile_options_raise_naming_the_option(kw, match):
    with pytest.raises(ValueError, match=match):
        FormationOptions.from_kwargs(**kw)


def test_profile_type_errors():
    with pytest.raises(TypeError, match="inspection_stops"):
        FormationOptions.from_kwargs(inspection_stops=3)
    with pytest.raises(TypeError, match="speed_schedule"):
        FormationOptions.from_kwargs(speed_schedule="fast")


def test_a_random_schedule_may_hold_station():
    """The lowest speed of a random schedule may be 0 m/s (the docstring's ``[0, 1.5 v_1^d]``);
    its shortest segment must stay > 0 s."""
    opts = FormationOptions.from_kwargs(speed_schedule={"segment_s": [20, 60],
                                                        "speed_mps": [0.0, 1.4]})  # fmt: skip
    task = FormationTask(opts, 2)
    task.reset(seeds=np.array([1, 2]))
    assert task.mission.speeds.min() >= 0.0
    assert opts.speed_profile.speed_range_mps == (0.0, 1.4)
    with pytest.raises(ValueError, match=r"speed_schedule\.segment_s\[0\] must be in \(0"):
        FormationOptions.from_kwargs(speed_schedule={"segment_s": [0, 60], "speed_mps": [0, 1]})


@pytest.mark.parametrize(
    "sched",
    [
        np.array([[0.0, 1.0], [60.0, 0.5]]),
        ((0.0, 1.0), (60.0, 0.5)),
        [np.array([0.0, 1.0]), np.array([60.0, 0.5])],
    ],
)
def test_a_fixed_schedule_accepts_arrays_and_tuples(sched):
    opts = FormationOptions.from_kwargs(speed_schedule=sched)
    assert opts.speed_profile.fixed == ((0.0, 1.0), (60.0, 0.5))
    assert all(type(v) is float for row in opts.speed_profile.fixed for v in row)


def test_a_random_schedule_accepts_arrays_and_tuples():
    opts = FormationOptions.from_kwargs(
        speed_schedule={"segment_s": np.array([20, 60]), "speed_mps": (0.2, np.float32(1.0))}
    )
    assert opts.speed_profile.segment_s == (20.0, 60.0)
    assert opts.speed_profile.speed_range_mps == (0.2, 1.0)


@pytest.mark.parametrize(
    "sched",
    [
        np.array([["0", "1"], ["60", "0.5"]]),
        [[0.0, 1.0], [60.0]],
        np.array([[0.0, 1.0, 2.0]]),
        np.array([0.0, 1.0]),
        {"segment_s": np.array([20, 40, 60]), "speed_mps": [0.2, 1.0]},
        {"segment_s": "ab", "speed_mps": [0.2, 1.0]},
    ],
)
def test_schedules_of_strings_or_wrong_shapes_are_still_rejected(sched):
    with pytest.raises((ValueError, TypeError), match="speed_schedule"):
        FormationOptions.from_kwargs(speed_schedule=sched)


def test_default_has_no_profile():
    task = FormationTask(FormationOptions(), 2)
    assert task.mission is None
    np.testing.assert_array_equal(task.leader_speed_now(), [1.0, 1.0])


@pytest.mark.parametrize("kw", [{"inspection_stops": STOPS}, {"speed_schedule": SCHEDULE}])
def test_profile_reproducible_and_batch_equals_single(kw):
    opts = FormationOptions.from_kwargs(**kw)
    batch = FormationTask(opts, 3)
    batch.reset(seeds=np.array([5, 6, 7]))
    single = FormationTask(opts, 1)
    single.reset(seeds=np.array([6]))
    np.testing.assert_array_equal(batch.mission.times[1], single.mission.times[0])
    np.testing.assert_array_equal(batch.mission.speeds[1], single.mission.speeds[0])
    assert not np.array_equal(batch.mission.times[0], batch.mission.times[1])
    again = FormationTask(opts, 3)
    again.reset(seeds=np.array([5, 6, 7]))
    np.testing.assert_array_equal(again.mission.times, batch.mission.times)
    # an unseeded reset draws a new profile (the stream moves on)
    first = batch.mission.times.copy()
    batch.reset()
    assert not np.array_equal(first, batch.mission.times)


def test_stops_profile_shape():
    spec = speed_profile_spec(STOPS, None, 1.0)
    prof = MissionProfile(spec, 4, 400.0)
    prof.reset(np.arange(4), np.random.default_rng(0))
    t, v = prof.times, prof.speeds
    assert (np.diff(t, axis=1) > 0).all()
    np.testing.assert_array_equal(v[:, 1::2], 0.0)  # stops
    np.testing.assert_array_equal(v[:, 0::2], 1.0)  # cruise between them
    dur = t[:, 2::2] - t[:, 1::2]
    assert dur.min() >= 30.0 and dur.max() <= 90.0
    np.testing.assert_array_equal(prof.speed_at(t[:, 1] + 1.0), 0.0)
    np.testing.assert_array_equal(prof.speed_at(np.zeros(4)), 1.0)


def test_fixed_schedule_flown_by_the_leader():
    """The analytic leader slows to the scheduled speed; without the profile it does not."""
    from agents import AnalyticPolicy

    sched = [[0.0, 1.0], [20.0, 0.5]]
    speeds = {}
    for name, kw in {"sched": {"speed_schedule": sched}, "none": {}}.items():
        task = FormationTask(FormationOptions.from_kwargs(episode_length_s=40.0, **kw), 1)
        obs, _ = task.reset(seeds=np.array([0]))
        pol = AnalyticPolicy(task, variant="feedforward")
        for _ in range(400):
            obs, *_ = task.step(pol.act(obs))
        speeds[name] = float(task.sim.state[0, 0, st.U])  # leader surge speed (m/s)
    assert abs(speeds["sched"] - 0.5) < 0.05
    assert abs(speeds["none"] - 1.0) < 0.05


def _bits_scenarios() -> list[dict]:
    cfg = load_yaml(CONFIG_DIR / "pareto.yaml")
    return [s for s in cfg["scenarios"] if s["name"].startswith("bits_")]


def _periods() -> tuple[float, float]:
    p = load_yaml(CONFIG_DIR / "pareto.yaml")["periodic"]["periods_s"]
    return min(p), max(p)


def test_every_kind_with_every_link_is_configured():
    names = {s["name"] for s in _bits_scenarios()}
    for kind in ("stops", "schedule", "current"):
        for link in ("paper", "nanomodem", "nanomodem_ts", "micromodem", "micromodem_ts"):
            assert f"bits_{kind}_{link}" in names


#: the reduced run: every "bits matter" scenario, 200 s, two episodes
LINKS = ("paper", "nanomodem", "nanomodem_ts", "micromodem", "micromodem_ts")
REDUCED = [f"bits_{k}_{link}" for k in ("stops", "schedule", "current") for link in LINKS]


def test_the_ladder_runs_from_every_step_to_one_message_per_mission():
    """The period ladder of pareto.yaml (docs/baselines.md, section 4): the richest broadcast is
    every env step, the cheapest one message per mission (a period at least as long as every
    bits scenario, so that its only message is the one at t = 0)."""
    richest, cheapest = _periods()
    assert richest == FormationTask(FormationOptions(), 1).dt_s
    longest = max(float(s["options"].get("episode_length_s", 300.0)) for s in _bits_scenarios())
    assert cheapest >= longest


def test_slowest_usable_period_is_below_the_observed_age_bound():
    from auv_envs.tasks.observations import AGE_BOUND, AGE_SCALE
    from baselines.bits_matter import USABLE_AGE_S, slowest_usable

    assert USABLE_AGE_S == AGE_BOUND * AGE_SCALE
    cfg = load_yaml(CONFIG_DIR / "pareto.yaml")
    assert slowest_usable(cfg["periodic"]["periods_s"]) == 60.0
    assert slowest_usable([0.1, 64.0, 120.0]) == 0.1
    assert np.isnan(slowest_usable([64.0, 400.0]))


@pytest.mark.parametrize("name", REDUCED)
def test_cheapest_periodic_broadcast_is_10x_worse(name):
    sc = next(s for s in _bits_scenarios() if s["name"] == name)
    richest, cheapest = _periods()
    opts = {**sc["options"], "episode_length_s": 200.0}
    steady = steady_by_period(opts, [richest, cheapest], np.array([30000, 30001]))
    assert steady[1] >= 10.0 * steady[0], (name, steady)


def test_fleet_bits_sum_every_sender() -> None:
    """Env 0: the leader sends every step (32 bit per 0.1 s), follower 1 once: 352 bit over
    1 s; env 1 sends only after its end (inactive): 0. Mean over episodes: 176 bit/s (the
    per-sender average of the same arrays is 88)."""
    from baselines.evaluation import fleet_bits_per_second

    T, E, V = 12, 2, 3
    bits = np.zeros((T, E, V))
    bits[:, 0, 0] = 32.0
    bits[3, 0, 1] = 32.0
    bits[11, 1, 2] = 32.0
    active = np.zeros((T, E), dtype=bool)
    active[:10] = True
    per_episode = fleet_bits_per_second(bits, active, np.array([10, 10]), 0.1)
    np.testing.assert_allclose(per_episode, [352.0, 0.0])
    assert per_episode.mean() == pytest.approx(176.0)


def test_axis_scale_follows_the_spread() -> None:
    from baselines.pareto import axis_scale, spread

    assert axis_scale(np.array([0.285, 0.289])) == "linear"
    assert axis_scale(np.array([0.1, 45.0])) == "log"
    assert spread(np.array([0.5, 5.0, np.nan, 0.0])) == pytest.approx(10.0)


def test_quick_false_leaves_the_long_scenarios_out_of_quick() -> None:
    from baselines import benchmark
    from baselines import pareto as par

    raw = benchmark.load_yaml(benchmark.CONFIG_DIR / "benchmark.yaml")
    full = {s["name"] for s in benchmark.resolve_config(raw)["scenarios"]}
    quick = {s["name"] for s in benchmark.resolve_config({**raw, "quick": {"enabled": True}})[
        "scenarios"]}  # fmt: skip
    bits = {n for n in full if n.startswith("formation_bits_")}
    assert len(bits) == 15 and not bits & quick and quick == full - bits
    bad = {**raw, "scenarios": [{**raw["scenarios"][0], "quick": "no"}]}
    with pytest.raises(ValueError, match="quick must be true or false"):
        benchmark.resolve_config(bad)
    praw = load_yaml(CONFIG_DIR / "pareto.yaml")
    pq = {s["name"] for s in par.resolve_config(praw, quick=True)["scenarios"]}
    assert {"bits_stops_paper", "bits_schedule_paper", "bits_current_paper"} <= pq
    assert "bits_stops_micromodem" not in pq


def test_reference_leader_of_formation_follower_flies_the_schedule() -> None:
    from auv_envs.tasks import FormationFollowerTask
    from auv_envs.tasks.options import FormationFollowerOptions

    opts = FormationFollowerOptions.from_kwargs(
        episode_length_s=40.0, speed_schedule=[[0.0, 1.0], [20.0, 0.5]]
    )
    task = FormationFollowerTask(opts, 1)
    task.reset(seeds=np.array([0]))
    for _ in range(400):
        task.step(np.zeros((1, 1, task.act_dim)))
    assert abs(task.sim.state[0, 0, st.U] - 0.5) < 0.05


@pytest.mark.parametrize(
    "options",
    [
        {"channel": "nanomodem", "inspection_stops": STOPS},
        {"channel": {"preset": "micromodem", "timestamped": True}, "speed_schedule": SCHEDULE},
        # the leader falls silent at 10 s: the followers take over and transmit too
        {"leader_failure_time": 10.0, "leader_failure_mode": "silent",
         "channel": {"loss_model": "bernoulli", "loss_probability": 0.2}},
    ],
)  # fmt: skip
def test_fleet_bits_are_what_the_channel_carried(options) -> None:
    """The benchmark's fleet / leader / follower bit rates times the episode's duration are the
    bits the channel itself counted as sent (its per-vehicle ``bits_sent_total``), episode by
    episode, under the event trigger (messages at irregular times)."""
    from agents import EventTriggerPolicy
    from baselines.benchmark import make_task
    from baselines.evaluation import episode_values, run_episodes

    task = make_task("formation", 3, {"episode_length_s": 40.0, **options})
    policy = EventTriggerPolicy(task, variant="feedforward", threshold_m=0.05, max_interval_s=5.0)
    ro = run_episodes(task, policy, np.array([7, 8, 9]))
    assert (ro.lengths == ro.lengths[0]).all()  # every episode ran to its end
    v = episode_values(ro, np.arange(1, task.n_agents))
    duration = ro.lengths * ro.dt_s
    carried = task.sim.channel.bits_sent_total  # (E, V) bit, since the reset
    assert carried.sum() > 0
    np.testing.assert_allclose(v["fleet_bits_per_s"] * duration, carried.sum(axis=1))
    np.testing.assert_allclose(v["leader_bits_per_s"] * duration, carried[:, 0])
    np.testing.assert_allclose(v["follower_bits_per_s"] * duration, carried[:, 1:].sum(axis=1))
    if "leader_failure_time" in options:
        assert (carried[:, 1:].sum(axis=1) > 0).all()  # the followers did send


@pytest.mark.parametrize("policy", ["ilos", "event"])
def test_every_baseline_leader_flies_the_schedule(policy) -> None:
    """ILOS and the event trigger fly the mission speed profile as the analytic leader does (a
    leader that ignored it would skip the inspection stops and win the bits scenarios)."""
    from agents import EventTriggerPolicy, ILOSPolicy

    make = {"ilos": ILOSPolicy, "event": EventTriggerPolicy}[policy]
    task = FormationTask(
        FormationOptions.from_kwargs(
            episode_length_s=40.0, speed_schedule=[[0.0, 1.0], [20.0, 0.5]]
        ),
        1,
    )
    obs, _ = task.reset(seeds=np.array([0]))
    pol = make(task, variant="feedforward")
    for _ in range(400):
        obs, *_ = task.step(pol.act(obs))
    assert abs(float(task.sim.state[0, 0, st.U]) - 0.5) < 0.05
