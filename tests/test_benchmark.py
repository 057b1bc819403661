"""baselines.benchmark: a tiny benchmark (analytic + a tiny trained run), config errors, --help."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines import benchmark
from baselines.cli import run_main

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "episodes": 1,
    "seed": 5,
    "tuned": False,  # the tuned baselines: test_quick_benchmark_fills_every_column
    "scenarios": [
        {"name": "short_pipe", "env": "pipeline", "split": "train",
         "options": {"episode_length_s": 3.0}},
        {"name": "short_formation", "env": "formation", "split": "heldout",
         "options": {"episode_length_s": 3.0}},
    ],
}  # fmt: skip


def write(tmp: Path, data: dict, name: str = "bench.yaml") -> Path:
    p = tmp / name
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    pytest.importorskip("stable_baselines3")
    from train import train_sb3

    tmp = tmp_path_factory.mktemp("bench_run")
    cfg = {
        "env": {"kind": "pipeline", "options": {"episode_length_s": 3.0}},
        "algo": {
            "name": "PPO",
            "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
            "policy_kwargs": {"net_arch": [8]},
        },
        "eval": {"episodes": 1},
    }
    out = tmp / "tiny_ppo"
    args = ["--config", str(write(tmp, cfg, "train.yaml")), "--out", str(out),
            "--total-timesteps", "128", "--num-envs", "2", "--no-progress-bar"]  # fmt: skip
    assert train_sb3.main(args) == 0
    return out


def test_tiny_benchmark_writes_table_and_plots(tmp_path, tiny_run):
    out = tmp_path / "bench"
    args = ["--config", str(write(tmp_path, TINY)), "--out", str(out), "--runs", str(tiny_run)]
    assert benchmark.main(args) == 0
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    got = {(r["scenario"], r["policy"]) for r in rows}
    assert got == {
        ("short_pipe", "analytic_paper"),
        ("short_pipe", "analytic_feedforward"),
        ("short_pipe", "ilos"),
        ("short_pipe", "tiny_ppo"),
        ("short_formation", "analytic_paper"),
        ("short_formation", "analytic_feedforward"),
        ("short_formation", "ilos"),
        ("short_formation", "analytic_event"),
    }
    for r in rows:
        assert np.isfinite(float(r["mean_return"])) and float(r["max_abs_y_e_m"]) >= 0
        assert r["episodes"] == "1"
        if r["scenario"] == "short_formation":
            assert float(r["mean_abs_delta_s_m"]) >= 0
    md = (out / "results.md").read_text()
    assert "| scenario | policy | mean return |" in md and "| short_pipe | tiny_ppo |" in md
    assert "## Split: train" in md and "## Split: heldout" in md
    for name in ("metrics.png", "trajectories_short_pipe.png", "trajectories_short_formation.png"):
        assert (out / name).stat().st_size > 1000, name
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["runs"] == [str(tiny_run)] and resolved["settling"]["delta_s_m"] > 0


#: columns that may be NaN, and when (benchmark module docstring): everything else is a number
NAN_ON_ONE_AUV = {"mean_abs_delta_s_m", "final_abs_delta_s_m", "slot_distance_rms_m",
                  "steady_abs_delta_s_m", "fleet_bits_per_s", "leader_bits_per_s",
                  "follower_bits_per_s", "min_separation_m",
                  *(f"{k}_{s}" for k in ("mean_abs_delta_s_m", "steady_abs_delta_s_m",
                                         "fleet_bits_per_s") for s in ("ci_low", "ci_high",
                                                                       "iqm"))}  # fmt: skip
#: NaN on the kinematic vehicle model, which has no forces (every scenario below)
NAN_ON_KINEMATIC = {"energy_j", "energy_j_ci_low", "energy_j_ci_high", "energy_j_iqm"}
QUICK_TINY = {
    **TINY,
    "tuned": True,
    "quick": {"episodes": 1, "episode_length_s": 2.0},
    "scenarios": [
        {"name": "short_pipe", "env": "pipeline", "episodes": 2, "split": "train",
         "options": {"episode_length_s": 3.0}},
        {"name": "short_formation", "env": "formation", "split": "train",
         "options": {"episode_length_s": 3.0}},
        {"name": "shorter_formation", "env": "formation", "split": "heldout",
         "options": {"episode_length_s": 1.0}},
        {"name": "short_dynamic", "env": "pipeline", "split": "heldout",
         "options": {"episode_length_s": 3.0, "vehicle_model": "dynamic"}},
    ],
}  # fmt: skip


def test_quick_benchmark_fills_every_column(tmp_path):
    out = tmp_path / "quick"
    # one process (the worker pool, which gives the same rows: test_benchmark_speed, is
    # exercised by test_tiny_benchmark_writes_table_and_plots)
    args = ["--config", str(write(tmp_path, QUICK_TINY)), "--out", str(out), "--quick",
            "--workers", "1"]  # fmt: skip
    assert benchmark.main(args) == 0
    with (out / "results.csv").open() as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == benchmark.CSV_FIELDS
        rows = list(reader)
    policies = {"analytic_paper", "analytic_feedforward", "ilos", "analytic_event",
                "analytic_tuned", "ilos_tuned", "analytic_event_tuned"}  # fmt: skip
    assert {r["policy"] for r in rows} == policies  # every policy of the config
    assert len(rows) == 5 + 7 + 7 + 5  # every scenario (analytic_event* on the formation only)
    for r in rows:
        where = (r["scenario"], r["policy"])
        assert r["episodes"] == "1", where  # quick.episodes beats the scenario's own 2
        # cut to quick.episode_length_s, a shorter episode kept as it is
        want_s = 1.0 if r["scenario"] == "shorter_formation" else 2.0
        assert float(r["mean_length_s"]) == pytest.approx(want_s), where
        for key in benchmark.CSV_FIELDS:
            assert r[key] != "", (where, key)
            if key in ("scenario", "env", "policy"):
                continue
            if key == "split":
                assert r[key] in benchmark.SPLITS, where
                continue
            value = float(r[key])
            kinematic = r["scenario"] != "short_dynamic"
            nan_ok = (
                (r["env"] == "pipeline" and key in NAN_ON_ONE_AUV)
                or (kinematic and key in NAN_ON_KINEMATIC)
                or (key == "settle_time_s" and float(r["settled_frac"]) == 0.0)
            )
            assert np.isfinite(value) or nan_ok, (where, key, r[key])
            if r["env"] == "pipeline" and key in NAN_ON_ONE_AUV:
                assert np.isnan(value), (where, key)  # documented: NaN without followers
            if kinematic and key in NAN_ON_KINEMATIC:
                assert np.isnan(value), (where, key)  # documented: no forces, no work
        assert float(r["cross_track_rms_m"]) >= float(r["mean_abs_y_e_m"]) > 0, where
        assert 0 < float(r["control_effort"]) <= 1, where
        assert int(r["rank"]) >= 1, where
        for k in benchmark.HEADLINE:  # one episode: the interval is the point
            if np.isfinite(float(r[k])):
                assert float(r[f"{k}_ci_low"]) == float(r[k]) == float(r[f"{k}_ci_high"])
        if r["env"] == "formation":
            assert float(r["slot_distance_rms_m"]) > 0, where
            assert float(r["fleet_bits_per_s"]) > 0, where
            assert float(r["min_separation_m"]) > 0, where
        if r["scenario"] == "short_dynamic":
            assert float(r["energy_j"]) > 0, where
    for name in ("short_pipe", "short_formation", "shorter_formation"):
        assert (out / f"timeseries_{name}.png").stat().st_size > 1000, name
    with (out / "aggregate.csv").open() as f:
        agg = list(csv.DictReader(f))
    assert {a["split"] for a in agg} == {"train", "heldout"}
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["quick"]["enabled"] is True
    if resolved.get("tuned", True):  # the results name the tuned gains they were flown with
        from baselines.tune import TUNED_DIR

        ilos = yaml.safe_load((TUNED_DIR / "ilos.yaml").read_text())
        assert resolved["tuned_gains"]["ilos"]["gains"] == ilos["gains"]


def test_quick_benchmark_with_the_shipped_models_fills_every_column(tmp_path):
    """The default config's trained policies are the shipped models, by name: each flies the
    scenarios of its env and fills every column."""
    pytest.importorskip("stable_baselines3")
    shipped = benchmark.resolve_config(benchmark.load_yaml(benchmark.CONFIG_DIR / "benchmark.yaml"))
    assert shipped["runs"], "the default benchmark config lists the shipped models"
    cfg = {**QUICK_TINY, "runs": shipped["runs"]}
    out = tmp_path / "quick"
    argv = ["--config", str(write(tmp_path, cfg)), "--out", str(out), "--quick", "--no-plots",
            "--workers", "1"]  # fmt: skip
    assert benchmark.main(argv) == 0
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert set(shipped["runs"]) <= {r["policy"] for r in rows}
    for r in rows:
        for key in benchmark.CSV_FIELDS:
            assert r[key] != "", (r["policy"], key)


def test_quick_combines_with_episodes_and_scenarios(tmp_path):
    cfg_path = write(tmp_path, QUICK_TINY)
    argv = ["--config", str(cfg_path), "--out", str(tmp_path / "o"), "--quick",
            "--episodes", "3", "--scenarios", "short_formation"]  # fmt: skip
    cfg = benchmark.resolve_config(QUICK_TINY, benchmark.parse_args(argv))
    (sc,) = cfg["scenarios"]
    assert sc["name"] == "short_formation" and sc["episodes"] == 3
    assert sc["options"]["episode_length_s"] == 2.0
    full = benchmark.resolve_config(QUICK_TINY, benchmark.parse_args(argv[:4]))
    assert not full["quick"]["enabled"]
    assert [s["episodes"] for s in full["scenarios"]] == [2, 1, 1, 1]
    assert full["scenarios"][0]["options"]["episode_length_s"] == 3.0


def test_bits_per_s_of_a_1hz_broadcast_of_32_bit_messages():
    """The leader sends one 32-bit message a second and the followers never: 32 bit/s per
    sender (the followers do not count); every-step broadcast (dt 0.1 s) sends ten times more."""
    channel = {"message_bits": 32}
    scenarios = [
        {"name": "hz1", "env": "formation", "split": "train",
         "options": {"episode_length_s": 10.0, "broadcast_period_s": 1.0, "channel": channel}},
        {"name": "every_step", "env": "formation", "split": "train",
         "options": {"episode_length_s": 10.0, "channel": channel}},
    ]  # fmt: skip
    cfg = benchmark.resolve_config(
        {**TINY, "variants": ["paper"], "baselines": False, "scenarios": scenarios}
    )
    rows, _, _ = benchmark.run(cfg)
    by = {r["scenario"]: r for r in rows}
    assert by["hz1"]["fleet_bits_per_s"] == pytest.approx(32.0)
    assert by["every_step"]["fleet_bits_per_s"] == pytest.approx(320.0)
    assert by["hz1"]["leader_bits_per_s"] == pytest.approx(32.0)
    assert by["hz1"]["follower_bits_per_s"] == 0.0


def test_bits_per_second_counts_senders_only():
    from baselines.evaluation import bits_per_second

    T, dt_s = 10, 0.5  # 5 s episodes
    bits = np.zeros((T, 2, 3))
    bits[::2, 0, 0] = 32.0  # episode 0: vehicle 0 sends 32 bit every 1 s -> 32 bit/s
    bits[:, 0, 2] = 16.0  # vehicle 2 sends 16 bit every 0.5 s -> 32 bit/s; vehicle 1 never
    bits[:, 1, 1] = 8.0  # episode 1, 5 steps recorded (2.5 s): 40 bit / 2.5 s = 16 bit/s
    active = np.ones((T, 2), dtype=bool)
    active[5:, 1] = False
    lengths = np.array([10, 5])
    assert bits_per_second(bits, active, lengths, dt_s) == pytest.approx((32.0 + 16.0) / 2)
    assert bits_per_second(np.zeros_like(bits), active, lengths, dt_s) == 0.0


def test_rms_metrics_of_known_errors():
    """RMS per episode over active steps and vehicles, then the mean over episodes."""
    from baselines.evaluation import Rollout, episode_metrics

    T, E, V = 4, 2, 2
    zeros = np.zeros((T, E, V))
    y_e = np.zeros((T, E, V))
    y_e[:, 0] = [3.0, -4.0]  # episode 0: RMS 5/sqrt(2)
    y_e[:2, 1] = 2.0  # episode 1: 2 m for its 2 recorded steps, junk after its end
    y_e[2:, 1] = 100.0
    slot = np.zeros((T, E, V))
    slot[:, :, 1] = 3.0  # vehicle 1 (the follower) 3 m off its slot; the leader's 0 ignored
    active = np.ones((T, E), dtype=bool)
    active[2:, 1] = False
    ro = Rollout(
        dt_s=1.0, rewards=zeros, s_e=zeros, y_e=y_e, psi_e=zeros, delta_s=zeros, active=active,
        lengths=np.array([4, 2]), lost=np.zeros(E, bool), followers=np.array([1]),
        seeds=np.arange(E), xy=np.zeros((5, V, 2)), pipeline_xy=np.zeros((2, 2)),
        vehicle_names=("leader", "follower_1"), slot_distance=slot, bits_sent=zeros,
        has_channel=False,
    )  # fmt: skip
    m = episode_metrics(ro)
    assert m["cross_track_rms_m"] == pytest.approx((5.0 / np.sqrt(2.0) + 2.0) / 2)
    assert m["slot_distance_rms_m"] == pytest.approx(3.0)
    assert np.isnan(m["bits_per_s"]) and np.isnan(m["fleet_bits_per_s"])  # no channel


def test_same_seeds_for_every_policy():
    """The analytic variants coincide on one AUV: same episodes, same numbers."""
    cfg = benchmark.resolve_config(
        {**TINY, "episodes": 2, "scenarios": TINY["scenarios"][:1], "baselines": False}
    )
    rows, rollouts, notes = benchmark.run(cfg)
    assert not notes
    a, b = (r for r in rows if r["scenario"] == "short_pipe")
    assert a["mean_return"] == b["mean_return"] and a["max_abs_y_e_m"] == b["max_abs_y_e_m"]
    ro = rollouts["short_pipe"]["analytic_paper"]  # episode 0 (of seed 5), for the figures
    assert list(ro.seeds) == [5] and ro.xy.shape[1:] == (1, 2) and ro.y_e.shape[1] == 1


@pytest.mark.parametrize(
    "change, words",
    [
        ({"episods": 3}, ["episods", "top level"]),
        ({"variants": ["papr"]}, ["papr"]),
        ({"settling": {"path_err": 1.0}}, ["settling", "path_err"]),
        ({"quick": {"episode_length": 1.0}}, ["quick", "episode_length"]),
        ({"quick": {"episode_length_s": -1.0}}, ["quick.episode_length_s", "> 0"]),
        ({"quick": {"episodes": 0}}, ["quick.episodes", ">= 1"]),
        (
            {"scenarios": [{"name": "x", "env": "pipeline", "split": "train", "optons": {}}]},
            ["scenarios[0]", "optons"],
        ),
        ({"scenarios": [{"name": "x", "env": "boat", "split": "train"}]}, ["scenarios[0]", "boat"]),
        ({"scenarios": [{"name": "x", "env": "pipeline"}]}, ["scenarios[0] (x).split", "heldout"]),
        (
            {"scenarios": [{"name": "x", "env": "pipeline", "split": "test"}]},
            ["scenarios[0] (x).split", "'test'", "train"],
        ),
        (
            {
                "scenarios": [
                    {"name": "x", "env": "pipeline", "split": "train", "options": {"channel": {}}}
                ]
            },  # fmt: skip
            ["scenarios[0] (x).options", "channel"],
        ),
    ],
)
def test_bad_config_keys_are_named(change, words):
    with pytest.raises(ValueError) as e:
        benchmark.resolve_config({**TINY, **change})
    for w in words:
        assert w in str(e.value)


def test_bad_config_exits_with_a_message(tmp_path, capsys):
    bad = write(tmp_path, {**TINY, "scenario": []})
    assert run_main(benchmark.main, ["--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "scenario" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_shipped_config_resolves():
    cfg = benchmark.resolve_config(benchmark.load_yaml(benchmark.CONFIG_DIR / "benchmark.yaml"))
    names = [s["name"] for s in cfg["scenarios"]]
    assert "formation_paper" in names and "formation_degraded_channel" in names
    assert {s["env"] for s in cfg["scenarios"]} == {"pipeline", "formation"}
    assert {s["split"] for s in cfg["scenarios"]} == {"train", "heldout"}
    heldout = {s["name"] for s in cfg["scenarios"] if s["split"] == "heldout"}
    for name in ("pipeline_meander", "pipeline_cross_current_0p5", "pipeline_far_start",
                 "pipeline_dynamic", "formation_cross_current_0p2", "formation_micromodem",
                 "formation_nanomodem", "formation_leader_stop", "formation_4_followers",
                 "formation_6_followers", "formation_dynamic"):  # fmt: skip
        assert name in heldout, name
    # at least 16 episodes per randomised scenario: the deterministic ones set 1
    assert cfg["episodes"] >= 16
    benchmark.check_scenarios(cfg)  # every scenario builds


def test_help():
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.benchmark", "--help"],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for option in ("--config", "--out", "--runs", "--episodes", "--quick"):
        assert option in proc.stdout


def test_seed_groups_summarise_runs_named_by_seed():
    def row(policy, y, scenario="a"):
        r = {k: math.nan for k, _, _ in benchmark.METRICS}
        r.update(scenario=scenario, policy=policy, mean_abs_y_e_m=y, steady_abs_y_e_m=y / 2,
                 mean_return=-y)  # fmt: skip
        return r

    rows = [row("ppo_s1", 1.0), row("ppo_s2", 3.0), row("ppo_s3", 2.0), row("analytic", 5.0),
            row("lone_s1", 1.0), row("ppo_s1", 7.0, "b")]  # fmt: skip
    groups = benchmark.seed_groups(rows)
    assert [(g["scenario"], g["policy"], g["seeds"]) for g in groups] == [("a", "ppo", 3)]
    g = groups[0]
    assert g["mean_abs_y_e_m_mean"] == pytest.approx(2.0)
    assert g["mean_abs_y_e_m_std"] == pytest.approx(np.std([1.0, 3.0, 2.0]))
    assert (g["mean_abs_y_e_m_min"], g["mean_abs_y_e_m_max"]) == (1.0, 3.0)
    table = benchmark.seed_table(groups)
    assert "| a | ppo | 3 |" in table and "2 +- 0.816 [1, 3]" in table


def test_a_collision_counts_as_a_failed_episode():
    """lost_frac counts every failure that ends an episode: lost, grounded or collided."""
    from agents import AnalyticPolicy
    from baselines.env_factory import make_eval_task
    from baselines.evaluation import episode_metrics, run_episodes

    # follower_1 starts 2.2 m left of the leader (a start inside the 2 m collision distance is
    # refused) and crosses its track towards its lane on the right
    start = {"positions_m": [[20.0, 0.0, 5.0], [20.0, 2.2, 5.0], [13.0, 7.0, 5.0]],
             "headings_rad": 0.0, "speed_mps": 0.5}  # fmt: skip
    options = {"pipeline": "straight", "start": start, "randomize_start": False,
               "episode_length_s": 20.0}  # fmt: skip
    task = make_eval_task("formation", 1, options)
    ro = run_episodes(task, AnalyticPolicy(task), np.array([0]))
    assert ro.lengths[0] < 200  # ended by the collision, not the time limit
    m = episode_metrics(ro, np.arange(1, 3))
    assert m["failed_frac"] == 1.0 and m["collision_frac"] == 1.0
    assert m["lost_frac"] == 0.0 and m["grounded_frac"] == 0.0
    assert m["min_separation_m"] < 2.0  # the collision distance
