"""The index of the shipped models of ``agents/pretrained/`` (package data): their names, the
withdrawn ones, and the resolution of a bare name to its folder, for every loader
(:class:`agents.TrainedPolicy`, :class:`agents.MAPPOPolicy`, ``baselines.benchmark``).

A shipped model is a folder ``agents/pretrained/NAME/`` holding a model file
(:data:`MODEL_FILES`: an SB3 ``model.zip`` or a MAPPO fleet's ``policy.pt``) and its
``config.yaml``; layout: ``agents/pretrained/README.md``. Imports neither torch nor SB3.
"""

from __future__ import annotations

import re
from pathlib import Path

from auv_envs.yaml_io import safe_load

__all__ = [
    "MODEL_FILES",
    "PRETRAINED_DIR",
    "pretrained_names",
    "resolve_name",
    "shipped_model_file",
    "withdrawn_models",
]

#: the shipped models, one folder each (package data)
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
_NAME = re.compile(r"[A-Za-z0-9_.-]+")
_TRAIN_HINT = (
    "train one with: python -m train.train_sb3 --config train/configs/ppo_pipeline.yaml "
    "--out runs/NAME, then load it by path (TrainedPolicy.load('runs/NAME', env)) or ship it "
    "as agents/pretrained/NAME/ (layout: agents/pretrained/README.md)"
)


#: the model file of a shipped model's folder: an SB3 model (``train.train_sb3``) or a MAPPO
#: fleet's actors (``train.train_mappo``, :class:`agents.mappo_policy.MAPPOPolicy`)
MODEL_FILES = ("model.zip", "policy.pt")


def shipped_model_file(folder: str | Path) -> Path | None:
    """The model file (:data:`MODEL_FILES`) of a shipped model's ``folder``; None if it holds
    none."""
    for name in MODEL_FILES:
        if (Path(folder) / name).is_file():
            return Path(folder) / name
    return None


def pretrained_names() -> list[str]:
    """The names of the shipped models: the folders of ``agents/pretrained/`` holding a
    model file (``model.zip``, or a MAPPO fleet's ``policy.pt``)."""
    if not PRETRAINED_DIR.is_dir():
        return []
    return sorted(p.name for p in PRETRAINED_DIR.iterdir() if shipped_model_file(p) is not None)


def withdrawn_models() -> dict[str, dict[str, str]]:
    """The models that were shipped and are no longer: ``{name: {"reason": ..., "replaced_by":
    ...}}`` from the ``withdrawn`` entries of ``agents/pretrained/registry.yaml`` (such an entry
    has no folder)."""
    path = PRETRAINED_DIR / "registry.yaml"
    if not path.is_file():
        return {}
    registry = safe_load(path.read_text()) or {}
    return {
        name: dict(entry["withdrawn"])
        for name, entry in registry.items()
        if isinstance(entry, dict) and isinstance(entry.get("withdrawn"), dict)
    }


def resolve_name(path: str | Path) -> Path:
    """``path`` itself if it exists or is not a bare name; else the shipped model's folder
    (``agents/pretrained/NAME/``, an SB3 or a MAPPO model). A withdrawn model's name raises
    ``FileNotFoundError`` naming its reason and replacement, an unknown one the shipped names."""
    p = Path(path)
    if p.exists() or not isinstance(path, str) or not _NAME.fullmatch(path):
        return p
    if path.endswith((".zip", ".pt")) or path in (".", ".."):
        return p
    folder = PRETRAINED_DIR / path
    if shipped_model_file(folder) is not None:
        return folder
    gone = withdrawn_models().get(path)
    if gone is not None:
        raise FileNotFoundError(
            f"the shipped model {path!r} was withdrawn: {gone.get('reason', 'no reason given')}; "
            f"use {gone.get('replaced_by')!r} instead (TrainedPolicy.load("
            f"{gone.get('replaced_by')!r}, env)), or retrain it from its config"
        )
    names = pretrained_names()
    shipped = f"shipped models: {', '.join(names)}" if names else "no model is shipped yet"
    raise FileNotFoundError(
        f"no trained model named {path!r}: not a path here and not in {PRETRAINED_DIR} "
        f"({shipped}); {_TRAIN_HINT}"
    )
