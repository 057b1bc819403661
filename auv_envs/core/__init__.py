"""Layers 1-2: the batched simulator and the mathematics under it; no RL library is imported.

Main entry points: :class:`~auv_envs.core.config.SimConfig` (the validated scenario),
:class:`~auv_envs.core.simulator.Simulator` (``reset(seeds, mask)``, ``step(command, transmit,
message)``, ``observables()``), :func:`~auv_envs.core.pipelines.make_pipeline` and the path
tables of :mod:`~auv_envs.core.geometry`. Conventions: ``docs/conventions.md``.
"""

from auv_envs.core.config import SimConfig, StartConfig, vehicle_names
from auv_envs.core.pipelines import make_pipeline
from auv_envs.core.simulator import Observables, Simulator

__all__ = ["Observables", "SimConfig", "Simulator", "StartConfig", "make_pipeline", "vehicle_names"]
