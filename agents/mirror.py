"""Lane mirroring for a policy shared by followers on both sides of the leader.

Reflect the whole world in the vertical x-z plane (``y -> -y``): the pipeline becomes its mirror
image, a follower on the left lane (lateral offset ``d > 0``) becomes a follower on the right lane
of the mirrored pipeline, and the dynamics, the controller and the channel are unchanged (a
reflection is a symmetry of the kinematic and the dynamic models, of the Frenet frame and of the
currents, which are reflected with the world). In the observation and the action this is a
change of sign of every lateral quantity, turn and heading sine; the along-track quantities,
speeds along the body, depths and arc lengths stay. With ``env.mirror_lanes: true`` (env kind
``formation_shared``) the shared network sees every follower with ``d > 0`` in the mirrored world
and its lateral commands are reflected back: it learns the right lane of the mission and of its
mirror image instead of two lane problems. Without it two seeds of three learned one lane only
(``docs/learning.md``).

Reflected observation components (sign flipped): ``y_e``, ``sin_psi_e``, ``psi_e``, ``v``,
``r``, ``curvature`` and every ``curvature_ahead_*``, ``sin_psi`` (the heading psi -> -psi, so
its cosine stays), ``lane_d``, ``lead_d`` (``observed_senders="lead"``), ``y_e_fine``,
``psi_e_fine``; all others unchanged (their bounds
are symmetric, so a reflected observation is in the space). Reflected action components:
``yaw_rate_rad_s`` (kinematic), ``tau_v_N`` and ``tau_r_N_m`` (dynamic), ``delta_r_rad``
(underactuated: the rudder's lift flips with it, as the hull's); the speed, surge
force, gate and message are unchanged. The reflection is its own inverse;
``tests/test_mirror.py`` checks that it is a symmetry of the dynamics and of the analytic law
(two mirror-image followers see and do the same, kinematic, dynamic and underactuated models).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvWrapper

__all__ = ["MIRRORED_ACTIONS", "MIRRORED_OBSERVATIONS", "LaneMirror", "LaneMirrorVecEnv"]

MIRRORED_OBSERVATIONS = ("y_e", "sin_psi_e", "psi_e", "v", "r", "curvature", "sin_psi", "lane_d",
                         "lead_d", "y_e_fine", "psi_e_fine")  # fmt: skip
MIRRORED_ACTIONS = ("yaw_rate_rad_s", "tau_v_N", "tau_r_N_m", "delta_r_rad")


class LaneMirror:
    """Signs that reflect the observations and actions of the vehicles with ``d > 0``.

    Args:
        layout: the task's :class:`~auv_envs.tasks.observations.ObservationLayout`.
        action_names: the task's action component names (``ActionMap.names``).
        lateral_offsets_m: ``(n_vehicles,)`` lane offsets d (m, + left).
    """

    def __init__(self, layout, action_names, lateral_offsets_m):
        names = layout.names
        self.obs_sign = np.array(
            [-1.0 if n in MIRRORED_OBSERVATIONS or n.startswith("curvature_ahead_") else 1.0
             for n in names]
        )  # fmt: skip
        kept = MIRRORED_ACTIONS + ("speed_mps", "tau_u_N", "transmit_gate", "message")
        unknown = [n for n in action_names if n not in kept]
        if unknown:
            raise ValueError(f"LaneMirror: no reflection rule for the action components {unknown}")
        self.act_sign = np.array([-1.0 if n in MIRRORED_ACTIONS else 1.0 for n in action_names])
        self.flip = np.asarray(lateral_offsets_m, dtype=float) > 0.0

    @classmethod
    def of_task(cls, task) -> LaneMirror:
        inner = getattr(task, "inner", task)
        return cls(inner.layout, inner.action_map.names, inner.sim.lateral_offsets)

    def _signs(self, sign: np.ndarray, agents: np.ndarray) -> np.ndarray:
        return np.where(self.flip[np.asarray(agents)][:, None], sign, 1.0)

    def observations(self, obs: np.ndarray, agents) -> np.ndarray:
        """``obs (..., K, obs_dim)`` of the vehicles ``agents (K,)``, reflected where d > 0."""
        return np.asarray(obs) * self._signs(self.obs_sign, agents)

    def actions(self, act: np.ndarray, agents) -> np.ndarray:
        """``act (..., K, act_dim)`` of the vehicles ``agents (K,)``, reflected where d > 0."""
        return np.asarray(act) * self._signs(self.act_sign, agents)


class LaneMirrorVecEnv(VecEnvWrapper):
    """A ``FormationSB3VecEnv`` (possibly under ``VecMonitor``) whose slots of followers with
    ``d > 0`` observe and act reflected (module docstring); ``terminal_observation`` too."""

    def __init__(self, venv):
        super().__init__(venv)
        slot_agent = venv.slot_agent  # VecEnvWrappers forward attributes to the wrapped env
        task = venv.vector_env.task
        self.mirror = LaneMirror.of_task(task)
        self._obs_sign = self.mirror._signs(self.mirror.obs_sign, slot_agent)
        self._act_sign = self.mirror._signs(self.mirror.act_sign, slot_agent)

    def reset(self):
        return self.venv.reset() * self._obs_sign

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(np.asarray(actions) * self._act_sign)

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        for k in np.flatnonzero(done):
            info = infos[k]
            if "terminal_observation" in info:
                info["terminal_observation"] = info["terminal_observation"] * self._obs_sign[k]
        return obs * self._obs_sign, rew, done, infos
