"""The README is short and speaks of the package as it is; every relative link of the README and
of ``docs/*.md`` points to a file that exists; every ```python block of ``docs/`` runs as written.

A docs example runs in a fresh interpreter (``python -c``) in an empty temporary folder (what it
writes stays out of the repository), with the project importable. It is skipped when a package
it imports is not installed (BenchMARL, Ray, ...), and when the line before its fence is the
comment ``<!-- not run by the tests: REASON -->`` (an example that needs a training run first).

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
#: the comment that keeps the next ```python block of a docs page from being run
NOT_RUN = re.compile(r"<!--\s*not run by the tests:\s*(?P<reason>.*?)\s*-->\s*$")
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


@pytest.mark.parametrize("word", FORBIDDEN)
def test_docs_pages_have_no_history_words(word):
    """The docs speak about the package as it is: no work items or revision history."""
    said = [p.name for p in sorted(DOCS.glob("*.md")) if word in p.read_text().lower()]
    assert not said, f"{said} say {word!r}: history goes to CHANGELOG.md"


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


def example_blocks(text: str) -> list[tuple[int, str, str | None]]:
    """``(line of the opening fence, code, reason not to run or None)`` of every ```python
    block of the Markdown ``text``."""
    out = []
    for m in _PYTHON.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = NOT_RUN.search(before)
        out.append((line, m.group(1), skip.group("reason") if skip else None))
    return out


def imported_modules(code: str) -> list[str]:
    """The top-level modules ``code`` imports (``import a.b``, ``from a import b``)."""
    import ast

    names = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names += [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module.split(".")[0])
    return sorted(set(names))


def test_example_extraction():
    text = (
        "x\n```python\nimport numpy as np\nfrom auv_envs.core import modem\n```\n"
        "<!-- not run by the tests: needs runs/x -->\n```python\nimport ray\n```\n"
        "```bash\nls\n```\n"
    )
    blocks = example_blocks(text)
    assert [(n, r) for n, _, r in blocks] == [(2, None), (7, "needs runs/x")]
    assert imported_modules(blocks[0][1]) == ["auv_envs", "numpy"]


EXAMPLES = [
    (f"{path.relative_to(ROOT)}:{line}", code, reason)
    for path in sorted(DOCS.rglob("*.md"))
    for line, code, reason in example_blocks(path.read_text())
]


@pytest.mark.parametrize("where, code, reason", EXAMPLES, ids=[w for w, _, _ in EXAMPLES])
def test_docs_example_runs(where, code, reason, tmp_path):
    import importlib.util
    import os

    if reason is not None:
        pytest.skip(f"{where}: {reason}")
    for name in imported_modules(code):
        if importlib.util.find_spec(name) is None:
            pytest.skip(f"{where} needs {name!r}, not installed")
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=BLOCK_TIMEOUT_S,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": path},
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


def run_folders_named_like_shipped_models(text: str, shipped: list[str]) -> list[str]:
    """The ``runs/NAME`` of ``text`` whose NAME is a shipped model's: the benchmark labels a run
    by its folder name, so such an example run would stand in the tables as the shipped model."""
    found = re.findall(r"\bruns/([A-Za-z0-9_.-]+)", text)
    return sorted({f"runs/{n}" for n in found if n in shipped})


def test_example_runs_are_not_named_like_shipped_models():
    from agents.trained import pretrained_names

    shipped = pretrained_names()
    assert run_folders_named_like_shipped_models(
        "--out runs/ppo_pipeline and runs/my_ppo_pipeline, runs/ppo_pipeline_s1", ["ppo_pipeline"]
    ) == ["runs/ppo_pipeline"]
    files = [README, *sorted(DOCS.rglob("*.md"))]
    for folder in ("agents", "baselines", "train"):
        files += sorted((ROOT / folder).rglob("*.py")) + sorted((ROOT / folder).rglob("*.yaml"))
    bad = {
        str(p.relative_to(ROOT)): hits
        for p in files
        if (hits := run_folders_named_like_shipped_models(p.read_text(), shipped))
    }
    assert bad == {}, f"example runs named like shipped models: {bad}"
