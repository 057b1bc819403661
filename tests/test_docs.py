"""The README is short and speaks of the package as it is; every relative link of the README and
of ``docs/*.md`` points to a file that exists; the code blocks of the docs' usage pages run.

Links are Markdown links ``[text](target)`` and images ``![alt](target)`` outside fenced code
blocks; a target with a scheme (``https:``, ``mailto:``) or a bare ``#anchor`` is not a file and
is not checked here (``mkdocs build --strict`` checks the anchors of the site).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: a newcomer's ten-minute read
README_MAX_CHARS = 12_500
#: words of revision history and work items, which belong in CHANGELOG.md
FORBIDDEN = ("issue", "closing note", "this revision", "until this revision")
#: the docs pages whose ```python blocks are usage examples (run like the README's)
EXAMPLE_PAGES = ("environments.md", "training.md")
BLOCK_TIMEOUT_S = 600.0

_FENCED = re.compile(r"^```.*?^```[ \t]*$", re.DOTALL | re.MULTILINE)
_LINK = re.compile(r"!?\[[^\]]*\]\((?P<target>[^)\s]+)(?:\s+\"[^\"]*\")?\)")
_PYTHON = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)


def relative_links(text: str) -> list[str]:
    """The file part of every relative link of Markdown ``text`` outside fenced code."""
    out = []
    for m in _LINK.finditer(_FENCED.sub("", text)):
        target = m.group("target")
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith("#"):
            continue
        out.append(target.split("#", 1)[0])
    return out


def broken_links(path: Path) -> list[str]:
    """The relative links of the Markdown file ``path`` whose target does not exist."""
    return [t for t in relative_links(path.read_text()) if not (path.parent / t).exists()]


MARKDOWN = [README, *sorted(DOCS.rglob("*.md"))]


def test_link_extraction():
    text = (
        "[a](docs/x.md) ![i](img/p.png) [w](https://e.org) [s](#top) [b](y.md#sec)\n"
        "```bash\n[not](a/link.md)\n```\n"
    )
    assert relative_links(text) == ["docs/x.md", "img/p.png", "y.md"]


def test_broken_link_is_found(tmp_path):
    (tmp_path / "there.md").write_text("x")
    page = tmp_path / "page.md"
    page.write_text("[ok](there.md) [gone](missing.md#a) ![img](img/none.png)")
    assert broken_links(page) == ["missing.md", "img/none.png"]


@pytest.mark.parametrize("path", MARKDOWN, ids=[str(p.relative_to(ROOT)) for p in MARKDOWN])
def test_relative_links_exist(path):
    assert broken_links(path) == [], f"{path.relative_to(ROOT)}: broken relative links"


def test_readme_is_short():
    n = len(README.read_text())
    assert n <= README_MAX_CHARS, f"README.md has {n} characters, at most {README_MAX_CHARS}"


@pytest.mark.parametrize("word", FORBIDDEN)
def test_readme_has_no_history_words(word):
    text = README.read_text().lower()
    assert word not in text, f"README.md says {word!r}: history goes to CHANGELOG.md"


def test_readme_keeps_the_two_commands():
    text = README.read_text()
    assert "python -m baselines.reproduce_paper --out results/paper" in text
    assert 'pip install -e ".[test]" && python -m pytest -q' in text


def test_mkdocs_nav_lists_every_page():
    """Every Markdown page of docs/ is in mkdocs.yml's nav (none reachable only by search)."""
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = [p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")]
    missing = [p for p in pages if f": {p}" not in nav]
    assert missing == [], f"pages missing from mkdocs.yml's nav: {missing}"


def _example_blocks() -> list[tuple[str, str]]:
    out = []
    for name in EXAMPLE_PAGES:
        text = (DOCS / name).read_text()
        for m in _PYTHON.finditer(text):
            out.append((f"docs/{name}:{text.count(chr(10), 0, m.start()) + 1}", m.group(1)))
    return out


EXAMPLES = _example_blocks()


@pytest.mark.parametrize("where, code", EXAMPLES, ids=[w for w, _ in EXAMPLES])
def test_docs_example_runs(where, code):
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=BLOCK_TIMEOUT_S,
        cwd=ROOT,
    )
    assert proc.returncode == 0, f"{where} failed:\n{proc.stderr[-3000:]}"


def _hooks():
    import importlib.util

    spec = importlib.util.spec_from_file_location("mkdocs_hooks", ROOT / ".ci" / "mkdocs_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_mkdocs_hook_rewrites_links_to_repository_files(tmp_path):
    """Links to existing files outside docs/ become text (or repo links); others stay for strict."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "cfg.yaml").write_text("a: 1")
    (tmp_path / "docs" / "page2.md").write_text("x")
    text = (
        "[`cfg.yaml`](../cfg.yaml) [the config](../cfg.yaml#a) [p](page2.md) [gone](../none.yaml)"
        "\n```\n[code](../cfg.yaml)\n```\n"
    )
    rewrite = _hooks()._rewrite
    docs = (tmp_path / "docs").resolve()
    out = rewrite(text, docs, docs, tmp_path.resolve(), None)
    assert out.startswith("`cfg.yaml` the config (`cfg.yaml`) [p](page2.md) [gone](../none.yaml)")
    assert "[code](../cfg.yaml)" in out
    out = rewrite(text, docs, docs, tmp_path.resolve(), "https://example.org/auv_envs/")
    assert "[`cfg.yaml`](https://example.org/auv_envs/blob/main/cfg.yaml)" in out
