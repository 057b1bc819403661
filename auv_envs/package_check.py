"""The project's top-level packages ``agents``, ``baselines`` and ``train`` are found as its own.

Those names are generic: another installed distribution can provide a package of the same name
(OpenAI's ``baselines`` is a known one) that Python finds first. Without a check the mistake
shows as ``No module named 'baselines.cli'`` far from its cause; :func:`require_own_packages`
turns it into an ``ImportError`` that names the clashing package's folder and the fix. Each of
the project's packages calls it, at import, for the packages it imports itself (``train`` for
``agents`` and ``baselines``; ``baselines`` for ``agents``), and ``auv_envs`` at its own import
checks those of the three already imported (:func:`require_imported_own`): a shadowing package
cannot check itself, but the project's code it reaches imports ``auv_envs``.

A package is the project's own when its ``__init__.py`` holds the line :data:`MARKER`; the check
reads the file and imports nothing. A name that is not installed at all is left to the import
that follows (its ``ModuleNotFoundError`` is clear already).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

__all__ = ["MARKER", "OWN_PACKAGES", "require_imported_own", "require_own_packages"]

#: the line every one of the project's top-level packages has in its ``__init__.py``
MARKER = '__project__ = "auv_envs"'
#: the project's top-level packages besides ``auv_envs``
OWN_PACKAGES = ("agents", "baselines", "train")


def _init_file(name: str) -> Path | None:
    """The ``__init__.py`` Python would import for the top-level package ``name`` (None when
    ``name`` is not installed; the folder for a namespace package)."""
    spec = importlib.util.find_spec(name)
    if spec is None:
        return None
    if spec.origin not in (None, "namespace") and Path(spec.origin).name == "__init__.py":
        return Path(spec.origin)
    locations = list(spec.submodule_search_locations or [])
    return Path(locations[0]) if locations else Path(str(spec.origin))


def require_own_packages(*names: str) -> None:
    """``ImportError`` when a top-level package of ``names`` is found but is not the project's
    (no :data:`MARKER` in its ``__init__.py``): it names the package, where it was found, and the
    fix (uninstall the other distribution, or a virtual environment of its own)."""
    for name in names:
        path = _init_file(name)
        if path is None:
            continue
        text = path.read_text(errors="replace") if path.is_file() else ""
        if MARKER in text:
            continue
        where = path.parent if path.name == "__init__.py" else path
        raise _clash(name, where)


def _clash(name: str, where) -> ImportError:
    return ImportError(
        f"the package {name!r} found at {where} is not auv_envs' own {name!r}: another "
        f"installed package of that name shadows it (OpenAI's 'baselines' is a known one). "
        f"Uninstall it (pip uninstall {name}, or the distribution that provides {where}) or "
        f"install auv_envs into a virtual environment of its own.",
        name=name,
        path=str(where),
    )


def require_imported_own() -> None:
    """``ImportError`` (as :func:`require_own_packages`') when a package of
    :data:`OWN_PACKAGES` already imported is not the project's (no ``__project__ ==
    "auv_envs"``: the project's packages set it before any import) while one of the project's
    own modules was imported under it (the mixed state an editable install gives:
    ``baselines`` from another distribution, ``baselines.benchmark`` from this project). A
    foreign ``train`` or ``agents`` module that nothing of the project's sits under is left
    alone: a user's own module of that name does not stop ``import auv_envs``. Imports
    nothing and reads no file."""
    root = Path(__file__).resolve().parents[1]
    for name in OWN_PACKAGES:
        mod = sys.modules.get(name)
        if mod is None or getattr(mod, "__project__", None) == "auv_envs":
            continue
        ours = [m for key, m in list(sys.modules.items()) if key.startswith(name + ".")
                and _inside(getattr(m, "__file__", None), root / name)]  # fmt: skip
        if not ours:
            continue
        file = getattr(mod, "__file__", None)
        where = Path(file).parent if file else next(iter(getattr(mod, "__path__", [])), name)
        raise _clash(name, where)


def _inside(file: str | None, folder: Path) -> bool:
    """Whether ``file`` lies in ``folder``."""
    if not file:
        return False
    try:
        Path(file).resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True
