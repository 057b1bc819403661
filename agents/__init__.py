"""The paper's analytic leader-follower controllers, as control laws and as env policies.

* :class:`auv_envs.control.FleetController`: the batched control law of the fleet (the laws
  live in :mod:`auv_envs.control`, below the envs; :mod:`agents.controllers` re-exports them);
* :class:`AnalyticPolicy`: the same law as a policy over the environments' observations
  (``policy = AnalyticPolicy(env, variant="paper" | "feedforward")``, ``policy.reset(seed=...)``,
  ``policy.act(observations)``; ``path_variant="current_aware"`` adds an integral current
  estimate with crab-angle compensation, docs/method.md section 8);
* :class:`ILOSPolicy`: integral line-of-sight steering with the same speed coordination
  (:mod:`agents.ilos`, docs/baselines.md);
* :class:`LapierrePolicy`: Lapierre and Jouvencel's path follower for the rudder-steered
  (underactuated) vehicle, with the same speed coordination (:mod:`agents.lapierre`);
* :class:`EventTriggerPolicy`: the paper's controller whose leader broadcasts only when the
  followers' prediction of ``s_1`` is off by more than a threshold (:mod:`agents.event_trigger`);
* :class:`TrainedPolicy`: a policy trained by ``train.train_sb3``, same interface
  (``TrainedPolicy.load(run_dir, env)``); imported lazily, so ``import agents`` does not import
  torch or stable_baselines3;
* :class:`RLlibPolicy`: the policies of a ``train.train_rllib`` run or checkpoint
  (``RLlibPolicy.load(path, env)``, :mod:`agents.rllib_policy`); imported lazily too, and its
  import needs no Ray (:meth:`RLlibPolicy.load` does);
* :class:`MAPPOPolicy`: the fleet of a ``train.train_mappo`` run (``MAPPOPolicy.load(path,
  env)``, :mod:`agents.mappo_policy`); imported lazily, its import needs no torch.
"""

#: marks the package as the project's own (auv_envs.package_check); set before any import
__project__ = "auv_envs"

from typing import Any  # noqa: E402

from agents.analytic_policy import AnalyticPolicy
from agents.event_trigger import EventTriggerPolicy
from agents.ilos import ILOSGains, ILOSPolicy
from agents.lapierre import LapierreGains, LapierrePolicy
from auv_envs.control import AnalyticCore

__all__ = [
    "AnalyticCore",
    "AnalyticPolicy",
    "EventTriggerPolicy",
    "ILOSGains",
    "ILOSPolicy",
    "LapierreGains",
    "LapierrePolicy",
    "MAPPOPolicy",
    "RLlibPolicy",
    "TrainedPolicy",
]


def __getattr__(name: str) -> Any:
    if name == "TrainedPolicy":
        from agents.trained import TrainedPolicy

        return TrainedPolicy
    if name == "MAPPOPolicy":
        from agents.mappo_policy import MAPPOPolicy

        return MAPPOPolicy
    if name == "RLlibPolicy":
        from agents.rllib_policy import RLlibPolicy

        return RLlibPolicy
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
