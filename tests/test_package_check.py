"""An installed package named like one of the project's (OpenAI's ``baselines``) is an
``ImportError`` that names it and the fix, not ``No module named 'baselines.cli'``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from auv_envs.package_check import MARKER, OWN_PACKAGES, require_own_packages

ROOT = Path(__file__).resolve().parents[1]


def test_the_project_packages_carry_the_marker():
    for name in OWN_PACKAGES:
        assert MARKER in (ROOT / name / "__init__.py").read_text(), name
    require_own_packages(*OWN_PACKAGES)  # they are found as the project's own here
    require_own_packages("not_installed_anywhere_xyz")  # not installed: left to the import


def _run_with_impostor(tmp_path: Path, name: str, code: str) -> subprocess.CompletedProcess:
    """``python -c code`` with a package ``name`` (OpenAI-baselines-like: a ``logger`` module)
    found before the project's."""
    (tmp_path / name).mkdir()
    (tmp_path / name / "__init__.py").write_text("")
    (tmp_path / name / "logger.py").write_text("")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=tmp_path,
        env=env,
    )  # fmt: skip


@pytest.mark.parametrize(
    "name, code",
    [
        ("baselines", "import train.train_sb3"),
        ("baselines", "import train"),
        ("agents", "import baselines.benchmark"),
        ("agents", "import train.train_rllib"),
    ],
)
def test_a_shadowing_package_is_a_clear_import_error(tmp_path, name, code):
    proc = _run_with_impostor(tmp_path, name, code)
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: the package"), proc.stderr[-2000:]
    assert f"{name!r} found at {tmp_path / name}" in last
    assert f"pip uninstall {name}" in last and "virtual environment" in last


def test_the_error_as_a_function(tmp_path, monkeypatch):
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "train", raising=False)
    with pytest.raises(ImportError, match=r"'train' found at .* \(pip uninstall train") as e:
        require_own_packages("agents", "train")
    assert e.value.name == "train" and e.value.path == str(tmp_path / "train")


def test_the_mixed_state_is_caught_and_a_users_own_module_is_not(tmp_path, monkeypatch):
    """A shadowing package cannot check itself; ``auv_envs`` (which the project's modules
    import) catches the project's module imported under another distribution's package, and
    leaves a user's own ``train`` module alone."""
    import types

    from auv_envs.package_check import require_imported_own

    foreign = types.ModuleType("baselines")
    foreign.__file__ = str(tmp_path / "baselines" / "__init__.py")
    ours = types.ModuleType("baselines.benchmark")
    ours.__file__ = str(ROOT / "baselines" / "benchmark.py")
    for key in [k for k in sys.modules if k.startswith("baselines.")]:  # the suite's own
        monkeypatch.delitem(sys.modules, key)
    monkeypatch.setitem(sys.modules, "baselines", foreign)
    monkeypatch.setitem(sys.modules, "baselines.benchmark", ours)
    with pytest.raises(ImportError, match=rf"'baselines' found at {tmp_path / 'baselines'}"):
        require_imported_own()
    monkeypatch.delitem(sys.modules, "baselines.benchmark")
    require_imported_own()  # a foreign package alone: nothing of ours under it
    user = types.ModuleType("train")
    user.__file__ = str(tmp_path / "train.py")
    monkeypatch.setitem(sys.modules, "train", user)
    for key in [k for k in sys.modules if k.startswith("train.")]:
        monkeypatch.delitem(sys.modules, key)
    require_imported_own()


def test_the_projects_own_packages_pass_auv_envs_check():
    code = "import agents, baselines, train, auv_envs; import baselines.benchmark, train.config"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
