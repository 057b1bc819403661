"""One error style for every command line: a user's mistake is one line ``error: ...``, exit 2.

Mistakes are what validation raises (``ValueError`` and its subclasses, the options'
``OptionTypeError`` included), a missing file, unreadable YAML, or a missing optional dependency
(with the command that installs it), and what the argument parser rejects (:class:`ArgumentParser`
prints those as one line too). Anything else is a bug and keeps its traceback.

Every script: ``p = ArgumentParser(...)`` for its options, :func:`check_out_dir` (or
:func:`check_out_file`) on its ``--out`` first, then all other checks before the first file is
written, and
``if __name__ == "__main__": sys.exit(run_main(main))``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from auv_envs.optional import EXTRAS

#: optional dependencies and the line that installs them (one table: auv_envs.optional)
INSTALL_HINTS = EXTRAS


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's defaults formatter without its ``(default: None)``, and without a second
    default where the help text already names one (``"... (default: ...)"``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default is None or "(default" in text:
            return action.help
        return super()._get_help_string(action)


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors are one line ``error: ...`` (exit 2); its
    ``--help`` shows each option's default once (:class:`HelpFormatter`, also for a parser
    given argparse's ``ArgumentDefaultsHelpFormatter``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("formatter_class") in (None, argparse.ArgumentDefaultsHelpFormatter):
            kwargs["formatter_class"] = HelpFormatter
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def run_main(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """``main(argv)``, with user mistakes turned into ``error: ...`` on stderr and exit code 2
    (argparse's own exits, ``--help`` and usage errors, return their status)."""
    try:
        return main(argv)
    except SystemExit as e:
        if e.code is None or isinstance(e.code, int):
            return 0 if e.code is None else e.code
        raise
    except ModuleNotFoundError as e:
        root = (e.name or "").split(".")[0]
        hint = INSTALL_HINTS.get(root)
        if hint is None:
            raise
        print(f"error: this needs the optional dependency {root!r}: {hint}", file=sys.stderr)
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as e:
        print(f"error: {e}", file=sys.stderr)
    except yaml.YAMLError as e:
        print(f"error: unreadable YAML: {' '.join(str(e).split())}", file=sys.stderr)
    except ValueError as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
    return 2


def check_out_dir(path: str | Path, option: str = "--out") -> Path:
    """``path`` as an output folder this process can write into, checked by trying: a temporary
    folder is made and removed in ``path`` (when it exists) or in its nearest existing parent, so
    a read-only file system, ``/proc`` or a folder of another user is found before any work, not
    after it (nothing is left behind). Raises ``ValueError``
    ``"{option} PATH is not writable: REASON"``, and for an empty ``path`` (which would write into
    the current folder) ``"{option} must name a folder"``."""
    if not str(path).strip():
        raise ValueError(f"{option} must name a folder, got an empty string")
    p = Path(path)
    parent = p
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        where = "it" if parent == p else repr(str(parent))
        raise ValueError(f"{option} {p} is not writable: {where} is a file, not a folder")
    try:
        tempfile.TemporaryDirectory(dir=parent, prefix=".write-check-").cleanup()
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise ValueError(
            f"{option} {p} is not writable: cannot create a folder in {parent}: {reason}"
        ) from None
    return p


def check_out_file(path: str | Path, option: str = "--out") -> Path:
    """``path`` as an output file: not a folder, and its folder writable (:func:`check_out_dir`);
    raises ``ValueError`` ``"{option} PATH is not writable: REASON"`` (an empty ``path``:
    ``"{option} must name a file"``)."""
    if not str(path).strip():
        raise ValueError(f"{option} must name a file, got an empty string")
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{option} {p} is not writable: it is a folder; name a file")
    try:
        check_out_dir(p.parent, option)
    except ValueError as e:
        raise ValueError(str(e).replace(f"{option} {p.parent} ", f"{option} {p} ", 1)) from None
    return p
