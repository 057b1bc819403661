"""Vehicle models: the paper's kinematic model and a fully actuated 3-DOF dynamic model."""

from auv_envs.core.vehicles.base import VehicleModel
from auv_envs.core.vehicles.dynamic import DynamicModel
from auv_envs.core.vehicles.kinematic import KinematicModel
from auv_envs.core.vehicles.params import DynamicParams, HeaveParams, KinematicParams

MODELS = {"kinematic": KinematicModel, "dynamic": DynamicModel}


def make_model(
    name: str,
    kinematic: KinematicParams | None = None,
    dynamic: DynamicParams | None = None,
    heave: HeaveParams | None = None,
) -> VehicleModel:
    """A vehicle model by name ("kinematic" or "dynamic"), with its parameters (None: defaults)."""
    if name not in MODELS:
        raise ValueError(f"vehicle_model must be one of {tuple(MODELS)}, got {name!r}")
    if name == "kinematic":
        return KinematicModel(kinematic, heave)
    return DynamicModel(dynamic, heave)


__all__ = [
    "DynamicModel",
    "DynamicParams",
    "HeaveParams",
    "KinematicModel",
    "KinematicParams",
    "MODELS",
    "VehicleModel",
    "make_model",
]
