"""The paper's analytic leader-follower controllers, as control laws and as env policies.

* :class:`agents.fleet_controller.FleetController`: the batched control law of the fleet;
* :class:`AnalyticPolicy`: the same law as a policy over the environments' observations
  (``policy = AnalyticPolicy(env, variant="paper" | "feedforward")``, ``policy.reset(seed=...)``,
  ``policy.act(observations)``).
"""

from agents.analytic_policy import AnalyticCore, AnalyticPolicy

__all__ = ["AnalyticCore", "AnalyticPolicy"]
