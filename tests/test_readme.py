"""The README runs as written: every ```python block of README.md, each on its own.

Each block runs in a fresh interpreter (``python -c``, cwd = the repository root), so a block
that uses a name without importing it fails here as it would for a reader who pastes it.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: seconds one block may take (the README's blocks are examples, not benchmarks)
BLOCK_TIMEOUT_S = 600.0
_FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``(line number of the opening fence, code)`` of every ```python block of ``text``."""
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in _FENCE.finditer(text)]


BLOCKS = python_blocks(README.read_text())


def test_extraction():
    text = "a\n```python\nx = 1\n```\n```bash\nls\n```\n```python\ny = 2\n\nz = 3\n```\n"
    assert python_blocks(text) == [(2, "x = 1\n"), (8, "y = 2\n\nz = 3\n")]
    assert BLOCKS, "README.md has no ```python block"


@pytest.mark.parametrize("line, code", BLOCKS, ids=[f"README.md:{n}" for n, _ in BLOCKS])
def test_block_runs(line, code):
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=BLOCK_TIMEOUT_S,
        cwd=ROOT,
    )
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, (
        f"README.md block at line {line} failed ({elapsed:.1f} s):\n{proc.stderr[-3000:]}"
    )
