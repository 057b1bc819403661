"""The env options of a task kind and the torch device: the checks that training and the
benchmark share.

* :func:`check_env_options` builds the options dataclass of an env kind
  (:mod:`auv_envs.tasks.options`) from a mapping; errors name the config section and the bad
  keys;
* the residual kinds (``pipeline_residual``, ``formation_residual``, :data:`RESIDUAL_BASE`)
  carry their :class:`agents.residual.ResidualSpec` in ``options['residual']``
  (:func:`split_residual`);
* the follower env kinds mask the followers' transmit gates unless the config says otherwise
  (:data:`KIND_DEFAULTS`: ``follower_transmit: false``, filled in by :func:`split_residual`, so
  every env a config builds, for training and evaluation, has it);
* :func:`resolve_device` checks that a torch device exists here (SB3 itself falls back to the
  CPU silently).

Nothing here imports torch or stable_baselines3 at import time.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from auv_envs.tasks.options import FOLLOWER_KIND_DEFAULTS

__all__ = [
    "KIND_DEFAULTS",
    "RESIDUAL_BASE",
    "available_devices",
    "check_env_options",
    "options_class",
    "resolve_device",
    "split_residual",
]

#: the residual env kinds and the kind whose env (and options) each one wraps
RESIDUAL_BASE = {"pipeline_residual": "pipeline", "formation_residual": "formation_shared"}
#: env options an env kind sets unless its config gives them (the residual kinds take their
#: base kind's): the followers of the follower kinds send nothing (their transmit gates are
#: masked, :class:`auv_envs.tasks.FormationOptions`'s ``follower_transmit``); a config that
#: lets them transmit says ``follower_transmit: true``
KIND_DEFAULTS: dict[str, dict[str, Any]] = {
    "formation_follower": FOLLOWER_KIND_DEFAULTS,
    "formation_shared": FOLLOWER_KIND_DEFAULTS,
}


def options_class(kind: str) -> type:
    """The options dataclass of an env kind (its ``from_kwargs`` validates the env options)."""
    from auv_envs.tasks.options import (
        FormationFollowerOptions,
        FormationOptions,
        PipelineFollowingOptions,
    )

    return {
        "pipeline": PipelineFollowingOptions,
        "formation_follower": FormationFollowerOptions,
        "formation_shared": FormationOptions,
        "leader_gate": FormationOptions,
    }[RESIDUAL_BASE.get(kind, kind)]


def split_residual(kind: str, options: Mapping[str, Any]):
    """``(env options without 'residual', ResidualSpec or None)``: the spec of a residual kind
    (``options['residual']``, defaults where absent); ``ValueError`` for a ``residual`` key on
    another kind. The options have the kind's :data:`KIND_DEFAULTS` where they do not give
    them."""
    opts = {**KIND_DEFAULTS.get(RESIDUAL_BASE.get(kind, kind), {}), **options}
    raw = opts.pop("residual", None)
    if kind not in RESIDUAL_BASE:
        if raw is not None:
            raise ValueError(
                f"env.options.residual applies to the env kinds {list(RESIDUAL_BASE)} only, "
                f"not {kind!r}"
            )
        return opts, None
    from agents.residual import ResidualSpec

    return opts, ResidualSpec.from_mapping(raw)


def check_env_options(kind: str, options: Mapping[str, Any], section: str = "env.options"):
    """Build the env's options from ``options``; errors name ``section`` and the bad keys."""
    try:
        options, _ = split_residual(kind, options)
        return options_class(kind).from_kwargs(**options)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{section}: {e}") from None


def available_devices() -> list[str]:
    """The torch devices usable here: ``cpu``, then ``cuda``, ``cuda:0``, ... and ``mps``."""
    import torch

    devices = ["cpu"]
    if torch.cuda.is_available():
        devices += ["cuda", *(f"cuda:{i}" for i in range(torch.cuda.device_count()))]
    mps = getattr(torch.backends, "mps", None)
    if mps is not None and mps.is_available():
        devices.append("mps")
    return devices


def resolve_device(name: str) -> str:
    """The device to train on: ``name`` if torch can use it here (``"auto"``: ``cuda`` if
    available, else ``cpu``); ``ValueError`` naming the available ones otherwise (SB3 itself
    falls back to the CPU silently)."""
    import torch

    available = available_devices()
    if name == "auto":
        return "cuda" if "cuda" in available else "cpu"
    try:
        torch.device(name)
    except (RuntimeError, TypeError):
        raise ValueError(
            f"device {name!r} is not a torch device name; accepted: auto, cpu, cuda, cuda:N, "
            f"mps; available here: {', '.join(available)}"
        ) from None
    if name not in available:
        build = "" if torch.version.cuda else ", a build without CUDA"
        raise ValueError(
            f"device {name!r} is not available here (torch {torch.__version__}{build}); "
            f"available: {', '.join(available)}"
        )
    return name
