"""``--out`` (and ship's ``--dest``) is checked for writability first thing, by every script:
one line ``error: --out PATH is not writable: REASON``, exit 2, before any other check or work.

``/proc`` is the unwritable place (a folder nobody, root included, can create anything in); a
missing config file next to it shows that the output folder is checked before anything else.
"""

from __future__ import annotations

import importlib

import pytest

from baselines.cli import check_out_dir, check_out_file, run_main

MISSING = "/nonexistent/config.yaml"
#: (module, argv with OUT for the unwritable path)
SCRIPTS = [
    ("baselines.benchmark", ["--config", MISSING, "--out", "OUT"]),
    ("baselines.reproduce_paper", ["--config", MISSING, "--out", "OUT"]),
    ("baselines.pareto", ["--config", MISSING, "--out", "OUT"]),
    ("baselines.tune", ["--policy", "analytic", "--config", MISSING, "--out", "OUT"]),
    ("baselines.throughput", ["--only", "single", "--out", "OUT"]),
    ("baselines.record_episode", ["--seconds", "0", "--out", "OUT/a.gif"]),
    ("train.train_sb3", ["--config", MISSING, "--out", "OUT"]),
    ("train.train_rllib", ["--config", MISSING, "--out", "OUT"]),
    ("train.curves", ["--runs", "/nonexistent/run", "--out", "OUT/c.png"]),
    ("train.ship", ["--run", "/nonexistent/run", "--name", "x", "--dest", "OUT"]),
]


@pytest.mark.parametrize("module, argv", SCRIPTS, ids=[m for m, _ in SCRIPTS])
def test_unwritable_out_is_the_first_error(module, argv, capsys):
    main = importlib.import_module(module).main
    bad = "/proc/auv_envs_out"
    argv = [a.replace("OUT", bad) for a in argv]
    assert run_main(main, argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    option = "--dest" if "--dest" in argv else "--out"
    assert err.startswith(f"error: {option} {bad}") and "is not writable: " in err, err


def test_check_out_dir(tmp_path):
    assert check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # nothing is created
    assert list(tmp_path.iterdir()) == []  # the probe is removed
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"--out .*file/o is not writable: .* is a file"):
        check_out_dir(tmp_path / "file" / "o")
    with pytest.raises(ValueError, match=r"--dest /proc/x is not writable: cannot create"):
        check_out_dir("/proc/x", "--dest")


def test_check_out_file(tmp_path):
    assert check_out_file(tmp_path / "a.gif") == tmp_path / "a.gif"
    with pytest.raises(ValueError, match=r"--out /proc/a.gif is not writable: cannot create"):
        check_out_file("/proc/a.gif")
    with pytest.raises(ValueError, match="it is a folder"):
        check_out_file(tmp_path)


def test_an_empty_out_is_refused():
    """An empty --out would write into the current folder."""
    with pytest.raises(ValueError, match="--out must name a folder, got an empty string"):
        check_out_dir("")
    with pytest.raises(ValueError, match="--out must name a file, got an empty string"):
        check_out_file(" ")
