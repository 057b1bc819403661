"""``python -m baselines.pareto``: a tiny grid fills every column, the bits follow the period,
the figures of merit, and user mistakes (one ``error:`` line, exit 2, nothing written)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines import pareto
from baselines.cli import run_main

TINY = {
    "seed": 7,
    "episodes": 1,
    "scenarios": [{"name": "paper_short", "options": {"episode_length_s": 20.0}}],
    "periodic": {"periods_s": [0.1, 1.0]},
    "event": {"thresholds_m": [0.05, 0.5], "max_interval_s": 5.0},
    "learned_gates": [],
}


def write_config(tmp_path: Path, **changes) -> Path:
    cfg = {**TINY, **changes}
    path = tmp_path / "pareto.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_tiny_grid_fills_every_column_and_bits_follow_the_period(tmp_path: Path) -> None:
    out = tmp_path / "out"
    rc = run_main(pareto.main, ["--out", str(out), "--config", str(write_config(tmp_path))])
    assert rc == 0
    assert (out / "pareto.png").stat().st_size > 1000
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["periods_s"] == [0.1, 1.0] and saved["seed"] == 7
    with (out / "pareto.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[:5] == ["scenario", "policy", "setting", "fleet_bits_per_s",
                                 "mean_abs_delta_s_m"]  # fmt: skip
    assert [(r["policy"], r["setting"]) for r in rows] == [
        ("analytic_periodic", "period_s=0.1"),
        ("analytic_periodic", "period_s=1"),
        ("analytic_event", "threshold_m=0.05"),
        ("analytic_event", "threshold_m=0.5"),
    ]
    for r in rows:
        for k in pareto.CSV_FIELDS[3:]:
            assert math.isfinite(float(r[k])), (r["setting"], k)
        assert float(r["fleet_bits_per_s"]) > 0 and float(r["mean_abs_delta_s_m"]) > 0
    bps = [float(r["fleet_bits_per_s"]) for r in rows]
    # one 32-bit float per step (10 Hz) from the leader alone, then one per second
    assert bps[0] == pytest.approx(320.0) and bps[1] == pytest.approx(32.0)
    assert bps[0] > bps[2] > bps[3]  # a coarser threshold sends less


def test_bits_per_second_averages_over_senders() -> None:
    """Env 0: the leader sends every step (320 bit/s), follower 1 once (32 bit over 1 s);
    env 1 sends nothing. Mean over senders: 176 and 0 bit/s; over episodes: 88 bit/s. Steps
    after an episode's end (inactive) do not count."""
    T, E, V = 12, 2, 3
    bits = np.zeros((T, E, V))
    bits[:, 0, 0] = 32.0
    bits[3, 0, 1] = 32.0
    bits[11, 1, 2] = 32.0  # after env 1's end
    active = np.zeros((T, E), dtype=bool)
    active[:10] = True
    assert pareto.bits_per_second(bits, active, np.array([10, 10]), 0.1) == pytest.approx(88.0)


def test_pareto_front_keeps_the_non_dominated_points() -> None:
    pts = np.array([[1.0, 5.0], [2.0, 3.0], [3.0, 4.0], [4.0, 1.0], [0.5, 9.0], [2.0, 2.5]])
    assert pareto.pareto_front(pts).tolist() == [4, 0, 5, 3]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"periodic": {"periods_s": [0.15]}}, "broadcast_period_s"),
        ({"event": {"thresholds_m": [0.1], "max_interval_s": 10.0}}, "leader_timeout_s"),
        ({"event": {"thresholds_m": [-1.0]}}, "thresholds_m"),
        ({"learned_gates": [{"model": "no/such/run"}]}, "no trained model"),
        ({"variant": "fast"}, "variant"),
        ({"colour": "red"}, "unknown keys"),
    ],
)
def test_user_mistakes_are_one_line_and_write_nothing(tmp_path, capsys, changes, message) -> None:
    out = tmp_path / "out"
    config = write_config(tmp_path, **changes)
    rc = run_main(pareto.main, ["--out", str(out), "--config", str(config)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert not out.exists()


def test_help_and_missing_out(capsys) -> None:
    assert run_main(pareto.main, ["--help"]) == 0
    assert "--quick" in capsys.readouterr().out
    assert run_main(pareto.main, []) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_a_policy_that_failed_an_episode_is_marked_in_the_pareto_table():
    from baselines import pareto
    from baselines.stats import FAIL_MARK

    def row(policy, failed):
        return {"scenario": "s", "policy": policy, "setting": "1 s", "fleet_bits_per_s": 32.0,
                "mean_abs_delta_s_m": 0.3, "final_abs_delta_s_m": 0.01,
                "steady_abs_delta_s_m": 0.02, "failed_frac": failed}  # fmt: skip

    table = pareto.markdown_table([row("gate", 0.25), row("analytic_event", 0.0)])
    assert f"| gate {FAIL_MARK} |" in table and f"analytic_event {FAIL_MARK}" not in table
    assert "failed_frac" in pareto.CSV_FIELDS


def test_rows_carry_episode_intervals_of_bits_and_steady_error() -> None:
    """Over 3 noisy episodes each row holds the 95 % bootstrap interval of its fleet bits and
    steady |Delta s|, bracketing the mean (the event trigger's bits vary from episode to
    episode)."""
    noisy = {"episode_length_s": 20.0, "position_noise_m": 5.0}
    raw = {**TINY, "episodes": 3, "periodic": {"periods_s": [1.0]},
           "event": {"thresholds_m": [0.05], "max_interval_s": 5.0},
           "scenarios": [{"name": "noisy", "options": noisy}]}  # fmt: skip
    cfg = pareto.resolve_config(raw)
    rows, _ = pareto.run(cfg, progress=False)
    for r in rows:
        for k in ("fleet_bits_per_s", "steady_abs_delta_s_m"):
            lo, hi = r[f"{k}_ci_low"], r[f"{k}_ci_high"]
            assert lo <= r[k] + 1e-12 and r[k] <= hi + 1e-12, (r["policy"], k)
    event = next(r for r in rows if r["policy"] == "analytic_event")
    assert event["steady_abs_delta_s_m_ci_high"] > event["steady_abs_delta_s_m_ci_low"]


SHIPPED_CONFIGS = sorted(pareto.CONFIG_DIR.glob("pareto*.yaml"))


@pytest.mark.parametrize("path", SHIPPED_CONFIGS, ids=lambda p: p.name)
def test_every_shipped_pareto_config_resolves(path: Path) -> None:
    """Each config in baselines/configs/ gives valid env options for every (scenario, setting),
    the hand-made messages and the learned gates' options included."""
    cfg = pareto.resolve_config(yaml.safe_load(path.read_text()))
    assert cfg["scenarios"] and cfg["periods_s"]
