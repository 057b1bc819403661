"""baselines.tune: reproducible from its seed, never on benchmark / test seeds, shipped gains."""

from __future__ import annotations

import argparse
import csv

import numpy as np
import pytest
import yaml

pytest.importorskip("optuna")

from agents import AnalyticPolicy, EventTriggerPolicy, ILOSGains, ILOSPolicy  # noqa: E402
from auv_envs.control import PathFollowingGains  # noqa: E402
from baselines import benchmark, tune  # noqa: E402
from baselines.config_files import CONFIG_DIR, load_yaml  # noqa: E402


def tiny_args(**kw) -> argparse.Namespace:
    base = {"seed": 3, "trials": 3, "budget_min": None, "episodes": 1, "episode_length_s": 1.0}
    return argparse.Namespace(**{**base, **kw})


def tiny_cfg(policy: str = "analytic", raw: dict | None = None, **kw) -> dict:
    raw = raw or load_yaml(CONFIG_DIR / "tune.yaml")
    return tune.resolve_config(raw, policy, tiny_args(**kw))


def test_same_seed_same_trials_other_seed_other_trials():
    runs = [tune.tune(tiny_cfg(seed=s), progress=False) for s in (3, 3, 4)]
    (a, rows_a), (b, rows_b), (c, _) = runs
    assert [t.params for t in a.trials] == [t.params for t in b.trials]
    assert [r["value"] for r in rows_a] == [r["value"] for r in rows_b]
    assert a.best_params == b.best_params
    assert [t.params for t in a.trials] != [t.params for t in c.trials]


def test_tuner_episodes_use_only_tuning_seeds(monkeypatch):
    import baselines.evaluation as ev

    seen: list[int] = []
    real = ev.run_episodes

    def spy(task, policy, seeds):
        seen.extend(int(s) for s in seeds)
        return real(task, policy, seeds)

    monkeypatch.setattr(ev, "run_episodes", spy)
    cfg = tiny_cfg(trials=1, episodes=2)
    tune.tune(cfg, progress=False)
    assert seen and set(seen) <= set(range(cfg["seed_start"], cfg["seed_start"] + 2))
    for lo, hi, owner in tune.reserved_seed_ranges():
        assert not any(lo <= s < hi for s in seen), owner


def test_refuses_benchmark_validation_and_test_seeds():
    owners = {o for _, _, o in tune.reserved_seed_ranges()}
    assert "baselines/configs/benchmark.yaml" in owners
    assert "train/configs/ppo_pipeline.yaml (test)" in owners
    for start, where in (
        (20_000, "benchmark.yaml"),
        (19_990, "benchmark.yaml"),
        (10_003, "(validation)"),
        (50_000, "(test)"),
        (0, "(training)"),
    ):
        with pytest.raises(ValueError, match=where.replace("(", r"\(").replace(")", r"\)")):
            tune.check_seed_range(start, 20)
    raw = load_yaml(CONFIG_DIR / "tune.yaml")
    start, stop = tune.check_seed_range(raw["seed_start"], raw["seed_count"])  # the shipped one
    assert (start, stop) == (70_000, 71_000)
    with pytest.raises(ValueError, match="overlap"):
        tiny_cfg(raw={**raw, "seed_start": 20_000})


def test_bad_config_is_a_clear_error():
    raw = load_yaml(CONFIG_DIR / "tune.yaml")
    bad = {
        **raw,
        "policies": {"ilos": {**raw["policies"]["ilos"], "space": {"k2": [0.1, 1, True]}}},
    }
    with pytest.raises(ValueError, match="unknown keys"):
        tiny_cfg("ilos", raw=bad)
    bad["policies"]["ilos"]["space"] = {"lookahead_m": [2.0, 1.0, True]}
    with pytest.raises(ValueError, match="low < high"):
        tiny_cfg("ilos", raw=bad)
    with pytest.raises(ValueError, match="policy must be one of"):
        tiny_cfg("ppo")


def test_main_writes_best_trials_config_and_history(tmp_path):
    out = tmp_path / "t"
    args = [
        "--policy",
        "ilos",
        "--out",
        str(out),
        "--trials",
        "2",
        "--seed",
        "1",
        "--episodes",
        "1",
        "--episode-length-s",
        "1.0",
    ]
    assert tune.main(args) == 0
    best = yaml.safe_load((out / "best.yaml").read_text())
    assert best["policy"] == "ilos" and set(best["gains"]) == {
        "lookahead_m",
        "integral_gain_mps",
        "heading_gain",
    }
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 2
    assert min(float(r["value"]) for r in rows) == pytest.approx(best["objective"], rel=1e-5)
    assert yaml.safe_load((out / "config.yaml").read_text())["sampler_seed"] == 1
    assert (out / "history.png").stat().st_size > 1000
    ILOSGains(**best["gains"])  # loads


def task(env: str, n: int = 1, **options):
    return benchmark.make_task(env, n, {"episode_length_s": 10.0, **options})


def test_shipped_tuned_gains_load_by_name_and_build_policies():
    a = tune.load_tuned("analytic")
    assert isinstance(a["path_gains"], PathFollowingGains) and a["k_v"] > 0
    assert a["path_gains"] != PathFollowingGains()  # tuned: not the paper's
    assert isinstance(tune.load_tuned("ilos")["gains"], ILOSGains)
    e = tune.load_tuned("event")
    assert e["threshold_m"] > 0 and isinstance(e["path_gains"], PathFollowingGains)
    with pytest.raises(ValueError, match="tuned gains name"):
        tune.load_tuned("ppo")
    for name, cls, env in (
        ("analytic", AnalyticPolicy, "pipeline"),
        ("ilos", ILOSPolicy, "formation"),
        ("event", EventTriggerPolicy, "formation"),
    ):
        t = task(env)
        pol = tune.make_tuned_policy(name, t)
        assert isinstance(pol, cls)
        obs, _ = t.reset(seeds=np.array([70_000]))
        assert np.isfinite(pol.act(obs)).all()


def test_analytic_policy_takes_the_gains():
    t = task("formation", position_noise_m=3.0)
    obs, _ = t.reset(seeds=np.array([70_000]))
    ref = AnalyticPolicy(t, variant="feedforward")
    for _ in range(30):  # until the followers have heard the leader (Delta s != 0)
        obs = t.step(ref.act(obs))[0]
    paper = ref.act(obs)
    same = AnalyticPolicy(t, variant="feedforward", path_gains=PathFollowingGains(), k_v=3.0)
    np.testing.assert_array_equal(same.act(obs), paper)  # the defaults: bit-identical
    for kw in ({"path_gains": PathFollowingGains(k2=1.0)}, {"k_v": 0.5}):
        assert not np.array_equal(AnalyticPolicy(t, variant="feedforward", **kw).act(obs), paper)
    with pytest.raises(ValueError, match="virtual_target_gain"):
        AnalyticPolicy(t, path_gains=PathFollowingGains(k1=0.9))


def test_benchmark_lists_the_tuned_baselines():
    raw = load_yaml(CONFIG_DIR / "benchmark.yaml")
    names = {s.name for s in benchmark.policy_specs(benchmark.resolve_config({**raw, "runs": []}))}
    assert {
        "analytic_paper",
        "analytic_feedforward",
        "analytic_tuned",
        "ilos_tuned",
        "analytic_event_tuned",
    } <= names
    off = benchmark.resolve_config({**raw, "runs": [], "tuned": False})
    assert not {s.name for s in benchmark.policy_specs(off)} & {"analytic_tuned", "ilos_tuned"}
    with pytest.raises(ValueError, match="tuned must be true or false"):
        benchmark.resolve_config({**raw, "tuned": "yes"})


def test_cli_help_and_one_line_errors(tmp_path, capsys):
    import subprocess
    import sys

    from baselines.cli import run_main

    proc = subprocess.run([sys.executable, "-m", "baselines.tune", "--help"],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0 and "--budget-min" in proc.stdout
    raw = load_yaml(CONFIG_DIR / "tune.yaml")
    cfg = tmp_path / "tune.yaml"
    cfg.write_text(yaml.safe_dump({**raw, "seed_start": 50_000}))
    out = tmp_path / "o"
    argv = ["--policy", "analytic", "--out", str(out), "--config", str(cfg), "--trials", "1"]
    assert run_main(tune.main, argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: tuning seeds") and "(test)" in err, err
    assert not out.exists()
