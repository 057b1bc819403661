"""The throughput benchmark script runs, and its fused reference computes the paper's commands."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_envs.control import PathFollowingGains, speed_command, yaw_rate_command

ROOT = Path(__file__).resolve().parents[1]
#: the subprocess timeout of the tiny run (seconds): a few seconds on a quiet machine, generous so
#: that a busy one (CI beside other jobs, a cold Numba cache) does not fail a test that checks
#: the table, not the speed
TINY_RUN_LIMIT_S = 600.0


def _run(*args: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "baselines.throughput", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def test_help():
    proc = _run("--help", timeout=600)
    assert proc.returncode == 0, proc.stderr
    for option in ("--seconds", "--sizes", "--only", "--out", "--no-peers"):
        assert option in proc.stdout


def test_bad_option_is_an_error():
    proc = _run("--only", "nonsense", timeout=600)
    assert proc.returncode == 2
    assert "unknown row group" in proc.stderr


@pytest.mark.filterwarnings("ignore")
def test_tiny_run_prints_a_table(tmp_path):
    """``--seconds 0.05 --sizes 1 --no-peers``: a few seconds on a quiet machine."""
    proc = _run(
        "--seconds", "0.05", "--sizes", "1", "--no-peers", "--out", str(tmp_path),
        timeout=TINY_RUN_LIMIT_S,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    assert "calls/s" in out and "veh-steps/s" in out
    assert "gym.make(PipelineFollowing-v0)" in out
    assert "formation_v0.parallel_env()" in out
    assert "target checks:" in out
    assert "machine:" in out and "command:" in out
    assert "MPE" not in out.split("target checks:")[0]  # --no-peers
    data = json.loads((tmp_path / "throughput.json").read_text())
    assert data["config"]["sizes"] == [1]
    assert (tmp_path / "config.json").exists()
    single = next(r for r in data["rows"] if r["group"] == "single")
    assert single["status"] == "ok" and single["calls_per_s"] > 0
    assert len(single["repeats"]) == 3
    # the rows beside the original ones: one vs all Numba threads, the per-agent cost from 3
    # to 33 AUVs per formation, SB3 PPO training end to end (its steps scale with --seconds)
    groups = [r["group"] for r in data["rows"]]
    assert groups.count("cores") >= 2 and groups.count("per_agent") == 4
    fleets = [r["vehicles"] for r in data["rows"] if r["group"] == "per_agent"]
    assert fleets == [3, 9, 17, 33]
    assert all(r["status"] == "ok" for r in data["rows"] if r["group"] in ("cores", "per_agent"))
    sb3 = next(r for r in data["rows"] if r["group"] == "sb3")
    if importlib.util.find_spec("stable_baselines3") is not None:
        assert sb3["status"] == "ok" and sb3["env_steps_per_s"] > 0
    assert "(d) FormationVectorEnv cost per agent-step" in out
    assert "1 thread" in out


# ------------------------------------------------------------------ peers
@pytest.mark.parametrize(
    "names, expected",
    [
        (("simple_spread_v4", "simple_spread_v3"), "simple_spread_v4"),  # mpe2 >= 1.2
        (("simple_spread_v3",), "simple_spread_v3"),  # older mpe2
    ],
)
def test_simple_spread_under_either_name(monkeypatch, names, expected):
    """Whichever of mpe2's names exists is used, the newest first."""
    import types

    from baselines import throughput

    package = types.ModuleType("mpe2")
    package.__path__ = []  # a package without those submodules on disk
    monkeypatch.setitem(sys.modules, "mpe2", package)
    for name in ("simple_spread_v4", "simple_spread_v3"):
        monkeypatch.delitem(sys.modules, f"mpe2.{name}", raising=False)
    for name in names:
        monkeypatch.setitem(sys.modules, f"mpe2.{name}", types.ModuleType(f"mpe2.{name}"))
    assert throughput.import_simple_spread().__name__ == f"mpe2.{expected}"


def test_simple_spread_missing_names_both(monkeypatch):
    import types

    from baselines import throughput

    package = types.ModuleType("mpe2")
    package.__path__ = []
    monkeypatch.setitem(sys.modules, "mpe2", package)
    for name in ("simple_spread_v4", "simple_spread_v3"):
        monkeypatch.delitem(sys.modules, f"mpe2.{name}", raising=False)
    with pytest.raises(ImportError, match="simple_spread_v4.*simple_spread_v3"):
        throughput.import_simple_spread()


@pytest.mark.skipif(
    importlib.util.find_spec("mpe2") is None, reason="mpe2 (the peers extra) not installed"
)
@pytest.mark.filterwarnings("ignore")
def test_mpe_row_runs_with_the_installed_mpe2(tmp_path):
    proc = _run("--only", "mpe", "--seconds", "0.02", "--repeats", "1", "--out", str(tmp_path),
                timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    row = json.loads((tmp_path / "throughput.json").read_text())["rows"][0]
    assert row["status"] == "ok" and row["calls_per_s"] > 0
    assert row["note"].startswith("simple_spread_v")


# ------------------------------------------------------------------ the fused reference
numba = pytest.importorskip("numba")

from baselines.fused_reference import FusedReference, yaw_rate_batch  # noqa: E402


@pytest.mark.parametrize(
    "gains",
    [PathFollowingGains(), PathFollowingGains(k2=0.7, theta_a=1.2, k_delta=0.3, r_max=0.5)],
)
def test_fused_yaw_rate_equals_the_numpy_law(gains):
    rng = np.random.default_rng(12345)
    n = 20000
    s_e = rng.normal(0.0, 5.0, n)
    y_e = rng.normal(0.0, 5.0, n)
    psi_e = rng.uniform(-np.pi, np.pi, n)
    v_t = rng.uniform(-0.5, 2.5, n)
    curvature = rng.normal(0.0, 0.05, n)
    s_dot = rng.uniform(-1.0, 3.0, n)
    # edge cases: psi_e = delta exactly (the sinc form's removable point), zero speed and
    # errors, straight path, strongly saturated commands
    delta = -np.where(v_t < 0.0, -1.0, 1.0) * gains.theta_a * np.tanh(gains.k_delta * y_e)
    psi_e[:500] = delta[:500]
    v_t[500:600] = 0.0
    y_e[600:700] = 0.0
    curvature[700:800] = 0.0
    y_e[800:900] *= 100.0
    args = (s_e, y_e, psi_e, v_t, curvature, s_dot)
    expected = yaw_rate_command(*args, gains)
    got = yaw_rate_batch(*args, gains)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12)
    assert np.any(np.abs(expected) == gains.r_max) and np.any(np.abs(expected) < gains.r_max)


@pytest.mark.parametrize("scenario", ["single", "formation"])
@pytest.mark.parametrize("parallel", [False, True])
def test_fused_step_is_controller_plus_simulator_step(scenario, parallel):
    """One fused step = the NumPy controller's commands, then the simulator's own step."""
    from auv_envs.core.simulator import Simulator
    from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions

    options = FormationOptions if scenario == "formation" else PipelineFollowingOptions
    cfg = options.from_kwargs().sim.replace(backend="numba")
    n = 7
    ref = FusedReference(cfg, n, parallel=parallel, seed=3)
    sim = Simulator(cfg, n)
    sim.reset(seeds=np.arange(n) + 3)
    g = ref.gains
    for _ in range(30):
        np.testing.assert_array_equal(ref.sim.state, sim.state)
        o = sim.observables()
        r = yaw_rate_command(o.s_e, o.y_e, o.psi_e, o.v_t, o.curvature, o.s_dot, g)
        v = speed_command(np.full_like(r, cfg.leader_speed_mps), 0.0, g)
        cmd = sim.model.saturate(np.stack([v, r], axis=-1))
        ref.step()
        np.testing.assert_allclose(ref.last_command, cmd, rtol=0.0, atol=1e-12)
        sim.step(ref.last_command)  # the same commands: the dynamics must agree bit for bit
    np.testing.assert_array_equal(ref.sim.state, sim.state)
    assert np.abs(sim.observables().y_e).max() < 50.0


def test_option_rows_compare_each_option_with_the_default():
    """The ``options`` rows: every option on both envs, fused and forced stage-by-stage (the
    same values: one step of each agrees), and check (f) is each option's slowdown against the
    default on the same env."""
    from baselines.throughput import OPTION_CONFIGS, build_option, parse_args, plan
    from baselines.throughput_measure import Row
    from baselines.throughput_report import TARGET_OPTION, target_checks

    rows, _, _ = plan(parse_args(["--only", "options", "--sizes", "4"]))
    names = [name for _, name, _, _ in rows]
    for option in OPTION_CONFIGS:
        for env in ("vector_env", "parallel_env"):
            assert f"{env}, {option}" in names and f"{env}, {option}, unfused" in names
    fused, unfused = build_option("vector", "micromodem", 2), build_option(
        "vector", "micromodem", 2, fused=False
    )  # fmt: skip
    for case in (fused, unfused):
        case.step(0)
    assert unfused.note.endswith("NumPy airtime channel") and fused.note == "fused step"
    timed = [Row("options", "vector_env, default", 4, 12, calls_per_s=100.0),
             Row("options", "vector_env, micromodem", 4, 12, calls_per_s=50.0)]  # fmt: skip
    checks = [c for c in target_checks(timed, 8192, 2731, 2731) if "(f)" in c["label"]]
    assert [c["ratio"] for c in checks] == [2.0, None, None, None]  # the others not timed
    assert checks[0]["target"] == TARGET_OPTION and checks[0]["result"] == "MISS"
    assert "micromodem" in checks[0]["label"] and checks[1]["result"].startswith("n/a")
