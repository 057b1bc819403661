"""The tests tolerate a busy machine: no subprocess timeout below MIN_TIMEOUT_S and no assertion
on wall-clock time (CI shares its cores; a cold Numba cache alone takes tens of seconds)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
#: the shortest subprocess timeout a test may set (seconds)
MIN_TIMEOUT_S = 300.0

#: a ``timeout=N`` keyword argument (not a dotted config key such as ``ray.timeout=3``)
_TIMEOUT = re.compile(r"(?<![\w.])timeout=(?P<value>[0-9][0-9_.eE]*)")
_TIMEOUT_CONST = re.compile(r"^[A-Z_]*TIMEOUT_S\s*=\s*(?P<value>[0-9][0-9_.eE]*)", re.MULTILINE)
_WALL_ASSERT = re.compile(r"^\s*assert\s+(elapsed|wall|dt_wall)\w*\s*[<>]", re.MULTILINE)


def short_timeouts(text: str) -> list[str]:
    """The literal subprocess timeouts (``timeout=N``, ``*TIMEOUT_S = N``) below MIN_TIMEOUT_S."""
    found = [*_TIMEOUT.finditer(text), *_TIMEOUT_CONST.finditer(text)]
    return [m.group(0) for m in found if float(m.group("value")) < MIN_TIMEOUT_S]


def wall_clock_asserts(text: str) -> list[str]:
    return [m.group(0).strip() for m in _WALL_ASSERT.finditer(text)]


def test_detection():
    text = "run(x, timeout=60)\nBLOCK_TIMEOUT_S = 15.0\nrun(y, timeout=600)\n"
    text += "    assert elapsed < 5\n" + 'override("ray.timeout=3")\n'
    assert short_timeouts(text) == ["timeout=60", "BLOCK_TIMEOUT_S = 15.0"]
    assert wall_clock_asserts(text) == ["assert elapsed <"]


FILES = sorted(p for p in TESTS.glob("test_*.py") if p.name != Path(__file__).name)


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_no_short_timeouts_or_wall_clock_asserts(path):
    text = path.read_text()
    assert short_timeouts(text) == [], f"{path.name}: subprocess timeouts below {MIN_TIMEOUT_S} s"
    assert wall_clock_asserts(text) == [], f"{path.name}: assertions on wall-clock time"
