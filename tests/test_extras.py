"""The install extras keep the CPU build of torch: every torch-dependent package of an extra is
pinned to releases that take torch 2.13.0, so pip never replaces the installed CPU torch by a
CUDA build (an unpinned torchvision under BenchMARL did: its newest release requires torch
2.14.1, about 4 GB of nvidia packages).

The pins were checked with ``pip install --dry-run -e ".[EXTRA]"`` next to torch 2.13.0 (CPU):
nothing of torch or nvidia is installed for ``torchrl``, ``benchmarl``, ``train,benchmarl``,
``test``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")
Requirement = pytest.importorskip("packaging.requirements").Requirement

ROOT = Path(__file__).resolve().parents[1]
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
#: packages built against one torch release: an open upper bound lets pip pull a newer torch
TORCH_BOUND = ("torchrl", "tensordict", "torchvision", "benchmarl")
#: the first release of each past those tested with torch 2.13.0 (torchvision 0.29 requires torch
#: 2.14; torchrl and tensordict 0.15, the newest tested, require torch>=2.11)
FIRST_UNTESTED = {"torchvision": "0.29.0", "torchrl": "0.16.0", "tensordict": "0.16.0"}


def _requirements(extra: str) -> list[Requirement]:
    return [Requirement(r) for r in EXTRAS[extra]]


CASES = [(e, r) for e in EXTRAS for r in _requirements(e) if r.name.lower() in TORCH_BOUND]


def test_the_extras_hold_torch_dependent_packages():
    assert {e for e, _ in CASES} >= {"torchrl", "benchmarl", "test"}


@pytest.mark.parametrize("extra, req", CASES, ids=[f"{e}:{r.name}" for e, r in CASES])
def test_torch_dependent_packages_are_bounded(extra, req):
    ops = {s.operator for s in req.specifier}
    assert ops & {"<", "<=", "==", "~="}, f".[{extra}] leaves {req} open above"
    first = FIRST_UNTESTED.get(req.name.lower())
    if first is not None:
        assert not req.specifier.contains(first), f".[{extra}] allows {req.name} {first}"


def test_benchmarl_pins_the_torchvision_of_torch_2_13():
    reqs = {r.name.lower(): r for r in _requirements("benchmarl")}
    assert "torchvision" in reqs, "BenchMARL's torchvision must be pinned in the extra"
    assert list(reqs["torchvision"].specifier) and all(
        s.operator == "==" and s.version == "0.28.0" for s in reqs["torchvision"].specifier
    )
    assert reqs["benchmarl"].specifier.contains("1.5.2")


def test_the_ci_test_command_runs_with_the_test_extra():
    """``.ci/run``'s pytest command needs nothing beyond the ``test`` extra: its parallel
    workers (``-n``) are pytest-xdist's, with each module in one worker (``--dist loadscope``:
    a module-scoped fixture, such as a tiny training, runs once)."""
    text = (ROOT / ".ci" / "run").read_text()
    (command,) = [ln for ln in text.splitlines() if ln.startswith("python -m pytest")]
    args = command.split()
    if "-n" in args:
        assert "pytest-xdist" in {r.name for r in _requirements("test")}
        assert "--dist" in args and args[args.index("--dist") + 1] == "loadscope"
