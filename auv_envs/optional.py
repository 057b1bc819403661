"""Optional dependencies: a missing one is a ``ModuleNotFoundError`` that names the extra to
install (the import's ``name`` is kept, so command lines still map it to their one-line hint)."""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRAS", "require"]

#: top-level module -> the install line that provides it (CPU torch first: a plain ``torch``
#: requirement pulls a multi-GB CUDA build)
EXTRAS = {
    "torch": 'pip install torch==2.13.0 && pip install -e ".[train]"',
    "stable_baselines3": 'pip install torch==2.13.0 && pip install -e ".[train]"',
    "tensorboard": 'pip install torch==2.13.0 && pip install -e ".[train]"',
    "rich": 'pip install torch==2.13.0 && pip install -e ".[train]"',
    "torchrl": 'pip install torch==2.13.0 && pip install -e ".[torchrl]"',
    "tensordict": 'pip install torch==2.13.0 && pip install -e ".[torchrl]"',
    "benchmarl": 'pip install torch==2.13.0 && pip install -e ".[benchmarl]"',
    "ray": 'pip install torch==2.13.0 && pip install -e ".[rllib]" (a venv of its own)',
    "imageio": 'pip install -e ".[render]"',
    "PIL": 'pip install -e ".[render]"',
    "imageio_ffmpeg": "pip install 'imageio[ffmpeg]'",
    "numba": 'pip install -e ".[fast]"',
    "mpe2": 'pip install -e ".[peers]"',
    "vmas": 'pip install -e ".[peers]"',
    "optuna": 'pip install -e ".[tune]"',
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
