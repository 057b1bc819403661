"""Optional dependencies: a missing one is a ``ModuleNotFoundError`` that names the extra to
install (the import's ``name`` is kept, so command lines still map it to their one-line hint)."""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRAS", "require"]

#: top-level module -> the install line that provides it (CPU torch first: a plain ``torch``
#: requirement pulls a multi-GB CUDA build)
EXTRAS = {
    "stable_baselines3": 'pip install torch==2.13.0 && pip install -e ".[train]"',
    "torch": 'pip install torch==2.13.0 && pip install -e ".[train]"',
    "torchrl": 'pip install torch==2.13.0 && pip install -e ".[torchrl]"',
    "tensordict": 'pip install torch==2.13.0 && pip install -e ".[torchrl]"',
    "benchmarl": 'pip install torch==2.13.0 && pip install -e ".[benchmarl]"',
}


def require(module: str, what: str) -> ModuleType:
    """``importlib.import_module(module)``; when it (or a module it needs) is missing, a
    ``ModuleNotFoundError`` saying that ``what`` needs it and how to install it."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        root = (e.name or module).split(".")[0]
        hint = EXTRAS.get(root, EXTRAS.get(module.split(".")[0], f"pip install {root}"))
        raise ModuleNotFoundError(
            f"{what} needs the optional dependency {root!r}: {hint}", name=e.name
        ) from e
