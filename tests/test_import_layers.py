"""The import layers (docs/architecture.md): auv_envs -> agents -> baselines -> train, each
importing only downward (lazy imports inside functions count), no cycle inside a package.

The contracts are ``[tool.importlinter]`` of pyproject.toml; import-linter checks them on the
source files (nothing is imported). The contracts are also run on small packages of the same
names with an upward import or a cycle, to show that they fail when they should.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("importlinter")

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("auv_envs", "agents", "baselines", "train")
#: the auv_envs layers of the contract, top to bottom
AUV_ENVS_LAYERS = ("integrations", "formation_v0", "vector", "envs", "tasks", "control", "core")


def lint(where: Path, *contracts: str) -> subprocess.CompletedProcess:
    """``lint-imports`` with the repository's contracts on the packages found in ``where``."""
    args = [f"--contract={c}" for c in contracts]
    code = "from importlinter.cli import lint_imports_command; lint_imports_command()"
    env = {**os.environ, "PYTHONPATH": str(where)}
    return subprocess.run(
        [sys.executable, "-c", code, str(ROOT / "pyproject.toml"), "--no-cache", *args],
        cwd=where,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_repository_keeps_its_import_contracts():
    res = lint(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 kept, 0 broken" in res.stdout


def fake_packages(tmp_path: Path, files: dict[str, str]) -> Path:
    """Empty packages named as the repository's (and auv_envs' layers), plus ``files``."""
    for pkg in PACKAGES:
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    for layer in AUV_ENVS_LAYERS:
        if layer == "formation_v0":
            (tmp_path / "auv_envs" / "formation_v0.py").write_text("")
        else:
            (tmp_path / "auv_envs" / layer).mkdir()
            (tmp_path / "auv_envs" / layer / "__init__.py").write_text("")
    for name, text in files.items():
        (tmp_path / name).write_text(textwrap.dedent(text))
    return tmp_path


def test_a_lazy_upward_import_breaks_the_layers(tmp_path):
    where = fake_packages(
        tmp_path,
        {
            "baselines/bench.py": """
                def run():
                    from train import config  # upward, inside a function
                    return config
            """,
        },
    )
    res = lint(where, "packages")
    assert res.returncode != 0
    assert "BROKEN" in res.stdout
    assert "baselines is not allowed to import train" in res.stdout
    assert "baselines.bench -> train (l.3)" in res.stdout  # the line inside run()


def test_the_envs_may_not_import_the_policies(tmp_path):
    where = fake_packages(tmp_path, {"auv_envs/tasks/task.py": "from agents import policy\n"})
    (where / "agents" / "policy.py").write_text("")
    res = lint(where, "packages")
    assert res.returncode != 0
    assert "auv_envs is not allowed to import agents" in res.stdout


def test_the_control_core_may_not_import_the_tasks(tmp_path):
    where = fake_packages(
        tmp_path,
        {
            "auv_envs/control/analytic.py": "from auv_envs.tasks import observations\n",
            "auv_envs/tasks/observations.py": "",
        },
    )
    res = lint(where, "auv_envs")
    assert res.returncode != 0
    assert "auv_envs.control is not allowed to import auv_envs.tasks" in res.stdout


def test_a_cycle_inside_a_package_is_refused(tmp_path):
    where = fake_packages(
        tmp_path,
        {
            "agents/trained.py": "from agents import learned_gate\n",
            "agents/learned_gate.py": """
                def helper():
                    from agents.trained import something
                    return something
            """,
        },
    )
    res = lint(where, "acyclic")
    assert res.returncode != 0
    assert "No cycles are allowed in agents" in res.stdout


def test_agents_keeps_exporting_the_laws_that_moved_below_the_envs():
    import agents
    import agents.analytic_policy
    import agents.controllers
    import auv_envs.control as control

    for name in agents.controllers.__all__:
        assert getattr(agents.controllers, name) is getattr(control, name), name
    assert agents.AnalyticCore is control.AnalyticCore
    assert agents.analytic_policy.AnalyticCore is control.AnalyticCore
    assert agents.analytic_policy.mission_speed_limit is control.mission_speed_limit


def test_the_training_config_keeps_the_env_option_checks_it_shares():
    import baselines.env_options as eo
    import train.config as tc

    for name in eo.__all__:
        assert getattr(tc, name) is getattr(eo, name), name
