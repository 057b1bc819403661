"""Command-line mistakes are one line ``error: ...`` with exit status 2, and write nothing."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from baselines import benchmark, controllability, record_episode, reproduce_paper, throughput
from baselines.cli import run_main
from train import train_sb3

needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="stable_baselines3 not installed"
)


@pytest.mark.parametrize(
    "extra, expected",
    [
        (["--config", "/nope/missing.yaml"], "config file not found"),
        (["--duration", "1e9"], "duration_s"),
        (["--duration", "nan"], "duration_s"),
        (["--seed", "-1"], "seed"),
    ],
)
def test_reproduce_paper_user_errors(tmp_path, capsys, extra, expected):
    out = tmp_path / "out"
    rc = run_main(reproduce_paper.main, ["--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("error: ") and expected in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = run_main(reproduce_paper.main, ["--out", str(blocker / "sub"), "--duration", "60"])
    assert rc == 2 and "is not writable" in capsys.readouterr().err


def test_bad_yaml(tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("sim: [unclosed\n")
    rc = run_main(reproduce_paper.main, ["--out", str(tmp_path / "o"), "--config", str(cfg)])
    assert rc == 2 and capsys.readouterr().err.startswith("error: unreadable YAML")


def test_huge_seed_is_accepted(tmp_path):
    argv = ["--out", str(tmp_path / "o"), "--duration", "51", "--no-figures"]
    assert run_main(reproduce_paper.main, [*argv, "--seed", str(10**30)]) == 0


# ------------------------------------------------------------------ every script
ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = [
    "train.train_sb3",
    "baselines.benchmark",
    "baselines.record_episode",
    "baselines.throughput",
    "baselines.reproduce_paper",
]
OPTIONAL = ["torch", "stable_baselines3", "tensorboard", "mpe2", "vmas", "PIL", "imageio", "numba"]
TINY_BENCH = {
    "episodes": 1,
    "scenarios": [
        {"name": "short", "env": "pipeline", "split": "train", "options": {"episode_length_s": 2.0}}
    ],
}


def one_error_line(capsys, *words: str) -> str:
    """The captured stderr: one line ``error: ...`` holding every word (no traceback)."""
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    return err


def write_yaml(tmp: Path, data, name: str = "c.yaml") -> Path:
    p = tmp / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("module", [*SCRIPTS, "baselines.controllability", "baselines.enjoy"])
def test_help_works_without_optional_dependencies(module):
    """``--help`` with torch, SB3, tensorboard, the peers, Pillow, imageio and numba blocked."""
    code = (
        "import runpy, sys; "
        f"sys.modules.update(dict.fromkeys({OPTIONAL!r})); "
        f"sys.argv = [{module!r}, '--help']; "
        f"runpy.run_module({module!r}, run_name='__main__')"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("usage: python -m " + module)


@pytest.mark.parametrize("module", SCRIPTS)
def test_usage_errors_are_one_line(module, capsys, tmp_path):
    mod = importlib.import_module(module)
    out = tmp_path / "o"
    assert run_main(mod.main, ["--out", str(out), "--no-such-option"]) == 2
    one_error_line(capsys, "unrecognized arguments: --no-such-option", f"{module} --help")
    assert not out.exists()


# ------------------------------------------------------------------ train.train_sb3
TINY_TRAIN = {
    "env": {"kind": "pipeline", "options": {"episode_length_s": 2.0}},
    "algo": {"name": "PPO", "hyperparameters": {"n_steps": 16, "batch_size": 32}},
    "tensorboard": False,
}


@needs_sb3
@pytest.mark.parametrize(
    "setup, words",
    [
        (lambda tmp: ["--config", str(tmp / "missing.yaml")], ["config file not found"]),
        (lambda tmp: ["--config", str(write_yaml(tmp, "env: [unclosed\n"))], ["unreadable YAML"]),
        (
            lambda tmp: ["--config", str(write_yaml(tmp, {**TINY_TRAIN, "sed": 1}))],
            ["unknown keys ['sed']", "accepted"],
        ),
        (
            lambda tmp: [
                "--config",
                str(write_yaml(tmp, TINY_TRAIN)),
                "--set",
                "algo.hyperparameters.n_stepz=3",
            ],  # fmt: skip
            ["n_stepz", "accepted", "n_steps"],
        ),
        (
            lambda tmp: ["--config", str(write_yaml(tmp, TINY_TRAIN)), "--set", "env.kindd=x"],
            ["unknown key 'kindd'", "accepted"],
        ),
        (
            lambda tmp: [
                "--config",
                str(write_yaml(tmp, TINY_TRAIN)),
                "--set",
                "env.options.pipeline=nowhere",
            ],  # fmt: skip
            ["pipeline", "nowhere"],
        ),
        (lambda tmp: ["--resume"], ["--resume", "no training run"]),
    ],
)
def test_train_user_errors(tmp_path, capsys, setup, words):
    out = tmp_path / "out"
    assert run_main(train_sb3.main, [*setup(tmp_path), "--out", str(out)]) == 2
    one_error_line(capsys, *words)
    assert not out.exists()


@needs_sb3
def test_train_missing_tensorboard_names_the_install(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "tensorboard" else real(n, *a)
    )
    cfg = write_yaml(tmp_path, {**TINY_TRAIN, "tensorboard": True})
    out = tmp_path / "out"
    assert run_main(train_sb3.main, ["--config", str(cfg), "--out", str(out)]) == 2
    one_error_line(capsys, "'tensorboard'", 'pip install -e ".[train]"', "tensorboard=false")
    assert not out.exists()


@needs_sb3
def test_missing_sb3_names_the_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    out = tmp_path / "out"
    argv = ["--config", str(write_yaml(tmp_path, TINY_TRAIN)), "--out", str(out)]
    assert run_main(train_sb3.main, argv) == 2
    one_error_line(capsys, "'stable_baselines3'", 'pip install -e ".[train]"')
    assert not out.exists()


# ------------------------------------------------------------------ baselines.benchmark
@pytest.mark.parametrize(
    "setup, words",
    [
        (lambda tmp: ["--config", str(tmp / "missing.yaml")], ["config file not found"]),
        (lambda tmp: ["--config", str(write_yaml(tmp, "scenarios: [\n"))], ["unreadable YAML"]),
        (
            lambda tmp: ["--config", str(write_yaml(tmp, TINY_BENCH)), "--scenarios", "nope"],
            ["unknown scenario", "nope", "short"],
        ),
        (
            lambda tmp: [
                "--config",
                str(
                    write_yaml(
                        tmp,
                        {
                            **TINY_BENCH,
                            "scenarios": [
                                {
                                    "name": "s",
                                    "env": "pipeline",
                                    "split": "train",
                                    "options": {"pipeline": "nowhere"},
                                }
                            ],
                        },
                    )
                ),
            ],
            ["scenario 's'", "nowhere", "s_curve"],
        ),  # fmt: skip
        (
            lambda tmp: [
                "--config",
                str(write_yaml(tmp, TINY_BENCH)),
                "--runs",
                str(tmp / "no_run"),
            ],  # fmt: skip
            ["no trained model", "no_run"],
        ),
        (
            lambda tmp: ["--config", str(write_yaml(tmp, TINY_BENCH)), "--episodes", "0"],
            ["--episodes", ">= 1"],
        ),  # fmt: skip
        (
            lambda tmp: ["--config", str(write_yaml(tmp, TINY_BENCH)), "--workers", "0"],
            ["--workers", ">= 1"],
        ),  # fmt: skip
    ],
)
def test_benchmark_user_errors(tmp_path, capsys, setup, words):
    out = tmp_path / "out"
    assert run_main(benchmark.main, [*setup(tmp_path), "--out", str(out)]) == 2
    one_error_line(capsys, *words)
    assert not out.exists()


def test_benchmark_unwritable_out_is_checked_first(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = ["--config", str(write_yaml(tmp_path, TINY_BENCH)), "--out", str(blocker / "o")]
    assert run_main(benchmark.main, argv) == 2
    one_error_line(capsys, "is not writable")


def test_benchmark_no_plots_says_so(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["--config", str(write_yaml(tmp_path, TINY_BENCH)), "--out", str(out), "--no-plots",
            "--workers", "1"]  # fmt: skip
    assert run_main(benchmark.main, argv) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1].rpartition(" to ")[0]
    assert "results.csv" in last and "png" not in last and "plots" not in last
    assert not list(out.glob("*.png"))


# ------------------------------------------------------------------ baselines.record_episode
@pytest.mark.parametrize(
    "extra, words",
    [
        (["--out", "{tmp}/a.avi"], ["--out", ".gif", ".mp4"]),
        (["--seconds", "0"], ["--seconds", "> 0"]),
        (["--seconds", "nan"], ["--seconds"]),
        (["--every", "0"], ["--every", ">= 1"]),
        (["--fps", "0"], ["--fps", ">= 1"]),
        (["--seed", "-1"], ["--seed", ">= 0"]),
        (["--variant", "fast"], ["--variant", "paper", "feedforward"]),
        (["--out", "{tmp}/blocker/a.gif"], ["is not writable"]),
    ],
)
def test_record_episode_user_errors(tmp_path, capsys, extra, words):
    (tmp_path / "blocker").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in extra]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "sub" / "a.gif")]
    assert run_main(record_episode.main, argv) == 2
    one_error_line(capsys, *words)
    assert not (tmp_path / "sub").exists()


def test_record_episode_missing_writer_names_the_install(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "PIL" else real(n, *a)
    )
    out = tmp_path / "sub" / "a.gif"
    assert run_main(record_episode.main, ["--out", str(out), "--seconds", "1"]) == 2
    one_error_line(capsys, "PIL", 'pip install -e ".[render]"')
    assert not out.parent.exists()


# ------------------------------------------------------------------ baselines.throughput
@pytest.mark.parametrize(
    "extra, words",
    [
        (["--seconds", "nan"], ["--seconds"]),
        (["--seconds", "0"], ["--seconds"]),
        (["--sizes", "1,x"], ["--sizes", "integers"]),
        (["--sizes", "0"], ["--sizes", "positive"]),
        (["--only", "nonsense"], ["unknown row group", "single"]),
        (["--out", "{tmp}/blocker/o"], ["is not writable"]),
    ],
)
def test_throughput_user_errors(tmp_path, capsys, extra, words):
    (tmp_path / "blocker").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in extra]
    assert run_main(throughput.main, argv) == 2
    one_error_line(capsys, *words)


def test_throughput_missing_peer_asked_for_by_name(capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "mpe2" else real(n, *a)
    )
    assert run_main(throughput.main, ["--only", "mpe", "--seconds", "0.01"]) == 2
    one_error_line(capsys, "'mpe2'", 'pip install -e ".[peers]"')


# ------------------------------------------------------------------ reproduce_paper
def test_reproduce_paper_no_figures_does_not_claim_figures(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["--out", str(out), "--duration", "51", "--no-figures"]
    assert run_main(reproduce_paper.main, argv) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1].rpartition(" to ")[0]
    assert last.startswith("wrote ") and "figure" not in last
    assert not list(out.glob("*.png"))


def test_reproduce_paper_unknown_gain_lists_the_accepted(tmp_path, capsys):
    cfg = write_yaml(tmp_path, {"gains": {"path_following": {"k9": 1.0}}})
    out = tmp_path / "o"
    assert run_main(reproduce_paper.main, ["--out", str(out), "--config", str(cfg)]) == 2
    one_error_line(capsys, "k9", "gains.path_following", "accepted", "'k1'", "'theta_a'")
    assert not out.exists()


# ------------------------------------------------------------------ baselines.controllability
@pytest.mark.parametrize(
    "argv, words",
    [
        (["dt", "--dt", "5", "--seeds"], ["--dt", "(0.0, 2.0] s", "5.0"]),
        (["dt", "--policies", "bogus", "--dt", "0.5", "--seeds", "0"],
         ["--policies", "'bogus'", "'current_aware'", "python -m baselines.controllability dt"]),
        (["dt", "--dt", "0.7", "--vehicle-model", "dynamic", "--seeds", "0"],
         ["--dt", "(0, 0.6] s", "--vehicle-model dynamic", "--beyond-bound"]),
        (["dt", "--dt", "0.5", "--seeds", "-1"], ["--seeds", "an integer >= 0"]),
        (["dt", "--dt", "0.5", "--beyond-bound"], ["--beyond-bound", "--vehicle-model dynamic"]),
        (["current", "--speeds", "0.2", "--starts", "bogus"], ["--starts", "'bogus'", "'far'"]),
        (["current", "--dt", "0"], ["--dt", "(0.0, 2.0] s"]),
        (["current", "--speeds", "nan"], ["--speeds", "finite"]),
        (["current", "--nope"], ["unrecognized arguments: --nope",
                                 "python -m baselines.controllability --help"]),
        ([], ["required", "python -m baselines.controllability --help"]),
    ],
)  # fmt: skip
def test_controllability_user_errors(capsys, monkeypatch, argv, words):
    """Checked before the first run: no episode is flown, nothing is printed to stdout."""

    def no_run(*a, **k):
        raise AssertionError("an episode was flown before the check")

    monkeypatch.setattr(controllability, "run_formation", no_run)
    monkeypatch.setattr(controllability, "run_single", no_run)
    assert run_main(controllability.main, argv) == 2
    one_error_line(capsys, *words)


def test_controllability_help_describes_the_grids_and_options(capsys):
    assert run_main(controllability.main, ["--help"]) == 0
    top = capsys.readouterr().out
    assert top.startswith("usage: python -m baselines.controllability")
    assert "dt " in top and "current " in top and "time steps" in top and "currents" in top
    for grid, helps in {
        "dt": ["time steps dt_s", "laws to fly", "seeds (>= 0)", "the envs' vehicle_model",
               "raise MAX_DYNAMIC_DT_S"],
        "current": ["current speeds (m/s)", "time step dt_s", "starts to fly from"],
    }.items():  # fmt: skip
        assert run_main(controllability.main, [grid, "--help"]) == 0
        text = " ".join(capsys.readouterr().out.split())
        assert text.startswith(f"usage: python -m baselines.controllability {grid}")
        for h in helps:  # every option has a help text
            assert h in text, (h, text)


def test_controllability_beyond_bound_restores_the_bound(monkeypatch, capsys):
    from auv_envs.core import config

    seen = []
    monkeypatch.setattr(
        controllability, "dt_grid", lambda *a, **k: seen.append(config.MAX_DYNAMIC_DT_S)
    )
    bound = config.MAX_DYNAMIC_DT_S
    argv = ["dt", "--dt", "0.9", "--vehicle-model", "dynamic", "--beyond-bound"]
    assert run_main(controllability.main, argv) == 0
    assert seen == [0.9] and config.MAX_DYNAMIC_DT_S == bound


def test_benchmark_refuses_more_workers_than_cpus_and_quick_false_scenarios(tmp_path, capsys):
    """``--workers`` beyond the usable CPUs, and a ``quick: false`` scenario named with
    ``--quick``, are one-line errors (they started hundreds of processes / ran nothing)."""
    out = str(tmp_path / "o")
    assert run_main(benchmark.main, ["--quick", "--runs", "--workers", "999", "--out", out]) == 2
    one_error_line(capsys, "--workers must be in 1..")
    argv = ["--quick", "--runs", "--scenarios", "formation_bits_stops_nanomodem", "--out", out]
    assert run_main(benchmark.main, argv) == 2
    one_error_line(capsys, "marked quick: false")


def test_help_shows_each_default_once_and_no_none(capsys):
    """``--help`` through :class:`baselines.cli.ArgumentParser`: argparse's defaults formatter
    without ``(default: None)`` and without a second default after one the text names."""
    from baselines.cli import ArgumentParser

    p = ArgumentParser(prog="x", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--a", default=None, help="an optional path")
    p.add_argument("--b", default=None, help="a count (default: each scenario's own)")
    p.add_argument("--c", type=int, default=4, help="episodes")
    p.add_argument("--d", default="feedforward", help="speed law of the default policy")
    text = p.format_help()
    assert "(default: None)" not in text
    assert text.count("default:") == 3 and "(default: 4)" in text
    assert "(default: feedforward)" in text  # the word alone does not hide the default
    from train import ship

    with pytest.raises(SystemExit):
        ship.main(["--help"])
    out = capsys.readouterr().out
    assert "(default: None)" not in out and "kind) (default" not in out.replace("\n", " ")
