"""Fleet bits, steady errors, transient time, control effort, energy and the benchmark's
statistics (baselines.stats): intervals, IQM, interval ranks, the aggregate score."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import stats
from baselines.evaluation import (
    Rollout,
    episode_metrics,
    episode_values,
    propulsive_power_w,
    run_episodes,
)


def test_fleet_bits_equal_what_the_channel_carried():
    """Periodic broadcast on the formation: the fleet's bits per second are the channel's own
    cumulative counter (every vehicle) over the episode's duration; leader + followers = fleet."""
    from agents import AnalyticPolicy
    from baselines.env_factory import make_eval_task

    options = {"episode_length_s": 12.0, "broadcast_period_s": 0.7,
               "channel": {"message_bits": 24}}  # fmt: skip
    task = make_eval_task("formation", 2, options)
    ro = run_episodes(task, AnalyticPolicy(task), np.array([3, 4]))
    m = episode_metrics(ro, np.arange(1, 3))
    carried = task.sim.channel.bits_sent_total.sum(axis=1)  # (E,) bit
    want = float((carried / (ro.lengths * ro.dt_s)).mean())
    assert want > 0
    assert m["fleet_bits_per_s"] == pytest.approx(want)
    assert m["leader_bits_per_s"] + m["follower_bits_per_s"] == pytest.approx(want)


def test_fleet_bits_sum_over_senders_where_the_old_metric_averaged():
    T, dt = 10, 1.0
    bits = np.zeros((T, 1, 3))
    bits[:, 0, 0] = 32.0  # leader 32 bit/s
    bits[:, 0, 1] = 8.0  # follower_1 8 bit/s
    ro = _rollout(np.zeros((T, 1, 3)), dt, bits=bits)
    m = episode_metrics(ro, np.arange(1, 3))
    assert m["fleet_bits_per_s"] == pytest.approx(40.0)
    assert m["leader_bits_per_s"] == pytest.approx(32.0)
    assert m["follower_bits_per_s"] == pytest.approx(8.0)
    assert m["bits_per_s"] == pytest.approx(20.0)  # deprecated per-sender average


def _rollout(delta_s: np.ndarray, dt_s: float, bits=None, y_e=None) -> Rollout:
    T, E, V = delta_s.shape
    z = np.zeros((T, E, V))
    return Rollout(
        dt_s=dt_s, rewards=z, s_e=z, y_e=z if y_e is None else y_e, psi_e=z, delta_s=delta_s,
        active=np.ones((T, E), bool), lengths=np.full(E, T), lost=np.zeros(E, bool),
        followers=np.arange(1, V), seeds=np.arange(E), xy=np.zeros((T + 1, V, 2)),
        pipeline_xy=np.zeros((2, 2)), vehicle_names=tuple(f"v{i}" for i in range(V)),
        bits_sent=z if bits is None else bits, has_channel=True,
        action_sq=np.full((T, E, V), 0.25), leader=0,
    )  # fmt: skip


def test_steady_window_and_transient_time_of_a_known_error():
    """|Delta s| = 5 m for 30 s, then a 0.1 m ripple: over a 200 s episode the steady window is
    the last 50 s (mean 0.1 m), the transient ends at 30 s; over an 80 s one the window is its
    second half."""
    dt = 0.5
    t = (np.arange(400) + 1) * dt
    ds = np.where(t <= 30.0, 5.0, 0.1)
    x = np.zeros((400, 1, 2))
    x[:, 0, 1] = ds
    m = episode_metrics(_rollout(x, dt), np.arange(1, 2))
    assert m["steady_abs_delta_s_m"] == pytest.approx(0.1)
    assert m["mean_abs_delta_s_m"] == pytest.approx((60 * 5.0 + 340 * 0.1) / 400)
    assert m["transient_time_s"] == pytest.approx(30.0)
    assert m["control_effort"] == pytest.approx(0.25)
    assert math.isnan(m["energy_j"])  # no forces recorded
    short = x[:160].copy()  # 80 s: steady window 40-80 s
    short[100:, 0, 1] = 0.3
    m = episode_metrics(_rollout(short, dt), np.arange(1, 2))
    assert m["steady_abs_delta_s_m"] == pytest.approx((20 * 0.1 + 60 * 0.3) / 80)
    assert m["transient_time_s"] == pytest.approx(30.0)  # 0.3 m is inside the steady envelope
    growing = x.copy()
    growing[:, 0, 1] = t * 0.01  # an error that grows to the end never settles
    m = episode_metrics(_rollout(growing, dt), np.arange(1, 2))
    assert m["transient_time_s"] == pytest.approx(200.0)


def test_propulsive_power_of_known_forces():
    """|tau_u u| + |tau_v v| + |tau_r r|, velocities averaged over the step, summed over
    vehicles; a braking thrust counts as work too (no regeneration)."""
    from auv_envs.core import state as st

    cmd = np.array([[[10.0, 2.0, -3.0], [-5.0, 0.0, 0.0]]])  # (1, 2, 3)
    v0 = np.zeros((1, 2, st.STATE_DIM))
    v1 = np.zeros((1, 2, st.STATE_DIM))
    v0[0, 0, [st.U, st.V, st.R]] = [1.0, 0.5, 0.1]
    v1[0, 0, [st.U, st.V, st.R]] = [1.0, 0.5, 0.3]
    v0[0, 1, st.U] = v1[0, 1, st.U] = 2.0
    terms = [(0, st.U), (1, st.V), (2, st.R)]
    assert propulsive_power_w(cmd, v0, v1, terms)[0] == pytest.approx(10 + 1 + 0.6 + 10)


def test_energy_on_the_dynamic_model_only():
    from agents import AnalyticPolicy
    from baselines.env_factory import make_eval_task

    for model, finite in (("kinematic", False), ("dynamic", True)):
        task = make_eval_task("pipeline", 1, {"episode_length_s": 5.0, "vehicle_model": model})
        ro = run_episodes(task, AnalyticPolicy(task), np.array([0]))
        e = episode_values(ro)["energy_j"][0]
        assert math.isfinite(e) is finite, model
        if finite:  # at least the surge drag's work at the mean speed, at most 5 s at full force
            assert 0 < e < 5.0 * float(np.abs(task.sim.model._high).sum()) * 2.5


def test_bootstrap_interval_is_seeded_and_degenerate_for_one_episode():
    x = np.random.default_rng(0).normal(1.0, 0.2, 16)
    a = stats.bootstrap_ci(x, seed=5)
    assert a == stats.bootstrap_ci(x, seed=5)  # reproducible
    assert a[0] < x.mean() < a[1]
    assert a[1] - a[0] < 4 * 0.2 / 4  # about 2 * 1.96 * sigma / sqrt(16)
    assert stats.bootstrap_ci([0.3]) == (0.3, 0.3)
    assert all(math.isnan(v) for v in stats.bootstrap_ci([math.nan]))
    with pytest.raises(ValueError, match="confidence"):
        stats.bootstrap_ci(x, confidence=1.5)


def test_iqm_trims_the_outer_quartiles():
    assert stats.iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]) == pytest.approx(4.5)
    assert stats.iqm([2.0, math.nan]) == 2.0


def _row(policy, lo, hi, scenario="a", mean=None, split="train", env="pipeline"):
    return {"scenario": scenario, "policy": policy, "split": split, "env": env,
            "steady_abs_y_e_m": (lo + hi) / 2 if mean is None else mean,
            "steady_abs_y_e_m_ci_low": lo, "steady_abs_y_e_m_ci_high": hi}  # fmt: skip


def test_ranks_tie_where_intervals_overlap():
    rows = [_row("a", 1.0, 2.0), _row("b", 1.5, 2.5), _row("c", 3.0, 4.0), _row("d", 0.1, 0.2),
            _row("e", 9.0, 9.0, scenario="other")]  # fmt: skip
    assert stats.interval_ranks(rows, "steady_abs_y_e_m") == [2, 2, 4, 1, 1]


def test_point_intervals_tie_below_the_resolution_and_within_the_tolerance():
    """One episode: point intervals. Sub-centimetre errors tie (1e-9 vs 1e-6 m), and so do
    values within 1 % (0.992 vs 0.9925 m); 1.04 m is worse than 0.992 m."""
    rows = [_row("a", 1e-9, 1e-9), _row("b", 1e-6, 1e-6), _row("c", 0.992, 0.992),
            _row("d", 0.9925, 0.9925), _row("e", 1.04, 1.04)]  # fmt: skip
    assert stats.interval_ranks(rows, "steady_abs_y_e_m") == [1, 1, 3, 3, 5]


def test_aggregate_score_prefers_the_tuned_baseline():
    rows = []
    for k, sc in enumerate(("s1", "s2", "s3")):
        rows += [_row("analytic_paper", 0, 0, sc, mean=2.0), _row("analytic_tuned", 0, 0, sc,
                 mean=1.0), _row("ilos", 0, 0, sc, mean=0.5), _row("ppo", 0, 0, sc,
                 mean=0.8 + 0.1 * k)]  # fmt: skip
    rows.append(_row("ppo", 0, 0, "h1", mean=3.0, split="heldout"))
    rows.append(_row("ilos", 0, 0, "h1", mean=1.5, split="heldout"))
    base = {"analytic_paper", "analytic_tuned", "ilos"}
    agg = stats.aggregate_scores(rows, base, {"pipeline": "steady_abs_y_e_m"})
    by = {(a["split"], a["policy"]): a for a in agg}
    assert by[("train", "analytic_tuned")]["score_iqm"] == pytest.approx(1.0)
    assert by[("train", "ppo")]["score_mean"] == pytest.approx(0.9)  # 0.8, 0.9, 1.0 / 1.0
    ci = by[("train", "ppo")]
    assert ci["score_ci_low"] <= ci["score_iqm"] <= ci["score_ci_high"]
    assert by[("heldout", "ppo")]["score_iqm"] == pytest.approx(2.0)  # no tuned: best is ilos
    tiny = [_row("ilos", 0, 0, "t", mean=1e-9), _row("ppo", 0, 0, "t", mean=5e-3)]
    (i, p) = stats.aggregate_scores(tiny, {"ilos"}, {"pipeline": "steady_abs_y_e_m"})
    assert i["score_iqm"] == p["score_iqm"] == 1.0  # both below 1 cm: no ratio of noise


def test_meander_pipeline_has_its_amplitude_and_wavelength_and_stays_out_of_random():
    from auv_envs.core import pipelines
    from auv_envs.tasks.options import _pipeline_changes

    p = pipelines.make_pipeline("meander")
    assert np.abs(p.y).max() == pytest.approx(25.0, rel=0.01)
    assert p.x.max() == pytest.approx(400.0, rel=0.01)  # two wavelengths of 200 m
    # tightest radius wavelength^2 / (4 pi^2 amplitude) = 40.5 m
    assert np.abs(p.curvature).max() == pytest.approx(4 * np.pi**2 * 25.0 / 200.0**2, rel=0.03)
    wide = pipelines.meander(amplitude_m=10.0, wavelength_m=100.0, n_waves=1.0)
    assert np.abs(wide.y).max() == pytest.approx(10.0, rel=0.01)
    assert "meander" not in _pipeline_changes({"pipeline": "random"})["pipelines"]
    with pytest.raises(ValueError, match="amplitude_m"):
        pipelines.meander(amplitude_m=-1.0)


def test_a_policy_that_failed_an_episode_is_marked_in_every_table():
    from baselines import benchmark

    def row(policy, failed):
        r = {k: math.nan for k, _, _ in benchmark.METRICS}
        r.update({f"{k}_{s}": math.nan for k in benchmark.HEADLINE for s in ("ci_low", "ci_high")})
        r.update(scenario="a", split="heldout", env="pipeline", policy=policy, episodes=16,
                 rank=1, failed_frac=failed, steady_abs_y_e_m=0.5, steady_abs_y_e_m_ci_low=0.4,
                 steady_abs_y_e_m_ci_high=0.6)  # fmt: skip
        return r

    rows = [row("ppo", 1 / 16), row("ilos", 0.0)]
    agg = stats.aggregate_scores(rows, {"ilos"}, benchmark.RANK_METRIC)
    mark = benchmark.FAIL_MARK
    for table in (benchmark.headline_table(rows), benchmark.markdown_table(rows),
                  benchmark.aggregate_table(agg, "heldout", rows)):  # fmt: skip
        assert f"| ppo {mark} |" in table and f"ilos {mark}" not in table
    assert "0.5 [0.4, 0.6]" in benchmark.headline_table(rows)


def test_better_tie_worse_counts_follow_the_intervals():
    """The aggregate counts a scenario better / worse only where the policy's 95 % interval
    lies below / above the best tuned baseline's (floored at 1 cm, 1 % tolerance)."""

    def r(policy, scenario, mean, lo, hi, failed=0.0):
        out = _row(policy, lo, hi, scenario, mean=mean)
        out["failed_frac"] = failed
        return out

    rows = [
        r("ilos_tuned", "a", 0.20, 0.18, 0.22), r("ppo", "a", 0.10, 0.08, 0.12),  # better
        r("ilos_tuned", "b", 0.20, 0.18, 0.22), r("ppo", "b", 0.21, 0.15, 0.30),  # tie
        r("ilos_tuned", "c", 0.20, 0.18, 0.22), r("ppo", "c", 0.50, 0.40, 0.60, 0.5),  # worse
        r("ilos_tuned", "d", 1e-6, 1e-6, 1e-6), r("ppo", "d", 5e-3, 4e-3, 6e-3),  # tie < 1 cm
    ]  # fmt: skip
    metric = {"pipeline": "steady_abs_y_e_m"}
    agg = {a["policy"]: a for a in stats.aggregate_scores(rows, {"ilos_tuned"}, metric)}
    assert (agg["ppo"]["better"], agg["ppo"]["tie"], agg["ppo"]["worse"]) == (1, 2, 1)
    assert agg["ppo"]["failed_frac"] == pytest.approx(0.125)
    assert (agg["ilos_tuned"]["better"], agg["ilos_tuned"]["worse"]) == (0, 0)
    assert stats.verdict(rows[1], rows[0], "steady_abs_y_e_m") == "better"
