"""Integral line-of-sight (ILOS) guidance with the paper's speed coordination, as an env policy.

``policy = ILOSPolicy(env, variant="feedforward" | "paper", gains=ILOSGains(...))``,
``policy.reset(seed=..., envs=...)``, ``actions = policy.act(observations)``, for the same envs
as :class:`agents.AnalyticPolicy` (Gymnasium single env, PettingZoo dict, batched task or vector
env). Only the path-following part differs from the paper's law; the speed law, the followers'
coordination (``Delta s`` from the received ``s_1``, dead reckoning between receptions, the
fallback before the first reception, the takeover rule after a leader failure) and the transmit
gate are :class:`agents.AnalyticCore`'s, so the two policies differ in steering only.

Guidance (Borhaug, Pavlov and Pettersen, "Integral LOS control for path following of
underactuated marine surface vessels in the presence of constant ocean currents", IEEE CDC 2008;
Caharija et al., "Integral line-of-sight guidance and control of underactuated marine vehicles:
theory, simulations, and experiments", IEEE Trans. Control Syst. Technol. 24(5), 2016). With the
package's conventions (docs/method.md, section 1: angles counter-clockwise, ``y_e`` positive
left of the path, ``psi_e = psi_W - psi_F`` the course error through the water):

    psi_d  = psi_F - atan((y_e + sigma y_int) / Delta)          (desired course)
    y_int' = Delta y_e / (Delta^2 + (y_e + sigma y_int)^2)      (integral state, s)

``Delta`` (m) is the lookahead distance, ``sigma`` (m/s) the integral gain. The integral's rate
is at most ``|y_e| / Delta`` and falls as ``Delta / |y_e|`` far from the path, the built-in
anti-windup of the law; the state is further clamped to ``|sigma y_int| <= Delta
tan(max_crab_rad)``. In a constant current the equilibrium has ``y_e = 0`` and
``atan(sigma y_int / Delta)`` equal to the crab angle that cancels the current's cross-track
component. Linearised on a straight path at speed ``U`` (heading loop fast), ``y_e'' + (U /
Delta) y_e' + (U sigma / Delta^2) y_e = 0``: critically damped at ``sigma = U / 4``, poles at
``-U / (2 Delta)``; a cross-track drift that grows at ``a`` m/s^2 (a current turning relative to
a curved path) leaves ``y_e = a Delta^2 / (U sigma)``.

Heading controller (yaw-rate command, rad/s): with ``chi_d = -atan(z / Delta)`` the desired
course error and ``z = y_e + sigma y_int``,

    r = c_c s' + chi_d' - k_psi wrap(psi_e - chi_d),
    chi_d' = -Delta z' / (Delta^2 + z^2),  z' = v_t sin psi_e - c_c s' s_e + sigma y_int',

saturated to ``+-r_max`` of :class:`auv_envs.control.PathFollowingGains` (``c_c s'`` is the
path's turn rate at the virtual target, ``s' = k1 s_e + v_t cos psi_e`` the env's virtual-target
law; the current is unknown to ``z'``; the sideslip rate is neglected as in the paper's law).
At the dynamic level the commands go through the model's inner loop, as the paper's law does;
on the underactuated vehicle (``actuation="underactuated"``) that inner loop is a surge loop and
a yaw-rate autopilot on the rudder (:meth:`UnderactuatedModel.inner_loop`), so the policy is LOS
guidance with a heading autopilot in the sense of Fossen, Breivik and Skjetne ("Line-of-sight
path following of underactuated marine craft", IFAC MCMC 2003), with the gains of
:meth:`ILOSGains.underactuated` by default.

State: one ``y_int`` per env and agent, updated at every ``act`` with the env's ``dt_s``
(``y_int + dt y_int'``, after the command is computed; above dt 0.1 s the command and
``y_int'`` are averaged along the closed loop predicted over the step, as for the paper's law:
:mod:`auv_envs.control.sampled`, docs/method.md, section 9), cleared by
``policy.reset()`` or, for the auto-reset envs of a vector env, ``policy.reset(envs=mask)`` (see
:meth:`agents.AnalyticPolicy.reset`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.analytic_policy import SteeringPolicy
from auv_envs.control import AnalyticCore, PathFollowingGains, speed_command
from auv_envs.core.frenet import wrap_angle
from auv_envs.core.validation import check_positive, check_range
from auv_envs.core.vehicles import DynamicModel, UnderactuatedModel

__all__ = ["ILOSCore", "ILOSGains", "ILOSPolicy", "ilos_yaw_rate_command"]


@dataclass(frozen=True)
class ILOSGains:
    """Gains of the integral line-of-sight law (module docstring).

    Defaults (tuned on the package's scenarios, see docs/baselines.md): ``Delta = 1 m``, close
    to the paper's approach angle, whose slope ``theta_a k_delta = 0.8 rad/m`` at the path is
    that of a lookahead of 1.25 m; ``sigma = 0.5 m/s`` (damping ratio ``sqrt(U / sigma) / 2 =
    0.71`` at the mission speed U = 1 m/s, natural frequency ``sqrt(U sigma) / Delta = 0.71
    rad/s``); ``k_psi = 1.5 1/s``, twice the guidance's natural frequency. A longer lookahead is
    gentler but leaves more cross-track error where the current turns relative to the path
    (``a Delta^2 / (U sigma)``): with ``Delta = 2 m``, ``sigma = 0.25 m/s`` the steady |y_e| of
    the S-curve in a 0.3 m/s current is 0.11 m instead of 0.014 m.
    """

    lookahead_m: float = 1.0  #: Delta (m), > 0
    integral_gain_mps: float = 0.5  #: sigma (m/s), > 0
    heading_gain: float = 1.5  #: k_psi (1/s), > 0
    max_crab_rad: float = 1.0  #: clamp of atan(sigma y_int / Delta) (rad), in (0, pi/2)

    def __post_init__(self) -> None:
        check_positive("ILOSGains.lookahead_m", self.lookahead_m, "m")
        check_positive("ILOSGains.integral_gain_mps", self.integral_gain_mps, "m/s")
        check_positive("ILOSGains.heading_gain", self.heading_gain, "1/s")
        check_range("ILOSGains.max_crab_rad", self.max_crab_rad, 0.0, math.pi / 2,
                    low_inclusive=False, high_inclusive=False, unit="rad")  # fmt: skip

    @classmethod
    def underactuated(cls) -> ILOSGains:
        """Defaults for the underactuated (rudder-steered) vehicle: ``Delta = 5 m``, ``sigma =
        0.25 m/s`` (critically damped at U = 1 m/s, ``sigma = U / 4``), ``k_psi = 0.5 1/s``.
        The rudder holds about 7 deg/s at 1 m/s (a turning radius near 8 m), so the 1 m
        lookahead of the fully actuated defaults asks for turns it cannot make and ends in a
        +-7 m limit cycle; a lookahead of the order of the turning radius converges
        (tests/test_underactuated.py)."""
        return cls(lookahead_m=5.0, integral_gain_mps=0.25, heading_gain=0.5)

    @property
    def max_integral_s(self) -> float:
        """Clamp of ``|y_int|`` (s): ``Delta tan(max_crab_rad) / sigma``."""
        return self.lookahead_m * math.tan(self.max_crab_rad) / self.integral_gain_mps


def ilos_yaw_rate_command(
    s_e: np.ndarray,
    y_e: np.ndarray,
    psi_e: np.ndarray,
    v_t: np.ndarray,
    curvature: np.ndarray,
    s_dot: np.ndarray,
    y_int: np.ndarray,
    gains: ILOSGains,
    path_gains: PathFollowingGains,
) -> tuple[np.ndarray, np.ndarray]:
    """``(r (rad/s), y_int' (1))``: the ILOS yaw-rate command and the integral's rate.

    Batched (arguments broadcast). ``s_e``, ``y_e`` (m), ``psi_e`` (rad, course error), ``v_t``
    (m/s), ``curvature`` (1/m at the virtual target), ``s_dot`` (m/s, virtual-target speed),
    ``y_int`` (s, the integral state). See the module docstring for the law.
    """
    D, sig = gains.lookahead_m, gains.integral_gain_mps
    z = y_e + sig * y_int
    den = D * D + z * z
    y_int_dot = D * y_e / den
    chi_d = -np.arctan(z / D)
    turn = curvature * s_dot  # psi_F' (rad/s)
    z_dot = v_t * np.sin(psi_e) - turn * s_e + sig * y_int_dot
    chi_d_dot = -D * z_dot / den
    r = turn + chi_d_dot - gains.heading_gain * wrap_angle(psi_e - chi_d)
    return np.clip(r, -path_gains.r_max, path_gains.r_max), y_int_dot


class ILOSCore(AnalyticCore):
    """:class:`AnalyticCore` with the ILOS path follower (module docstring).

    Args: those of :class:`AnalyticCore` (``path_variant`` must stay ``"paper"``: the path
    follower is ILOS) and ``gains`` (default :class:`ILOSGains`).
    """

    _state_names = (*AnalyticCore._state_names, "integral")

    def __init__(self, options, layout, action_map, variant: str = "feedforward",
                 gains: ILOSGains | None = None, leader_speed_source=None,
                 pipeline_index_source=None):  # fmt: skip
        super().__init__(options, layout, action_map, variant,
                         leader_speed_source=leader_speed_source,
                         pipeline_index_source=pipeline_index_source)  # fmt: skip
        if gains is None:
            under = isinstance(self.controller.model, UnderactuatedModel)
            gains = ILOSGains.underactuated() if under else ILOSGains()
        self.gains = gains
        if not isinstance(self.gains, ILOSGains):
            raise TypeError(f"gains must be ILOSGains, got {type(self.gains).__name__}")
        #: (E, n_vehicles) integral states y_int (s); None until the first act
        self.integral: np.ndarray | None = None

    def reset(self, envs: np.ndarray | None = None) -> None:
        """Clear the integral states of every env (``envs=None``) or of the selected envs
        (boolean mask ``(E,)`` or indices)."""
        super().reset(envs)
        if envs is None or self.integral is None:
            self.integral = None
        else:
            self.integral[np.asarray(envs)] = 0.0

    def _integral_rows(self, E: int, K: int, who: np.ndarray) -> tuple[np.ndarray, tuple]:
        if self.integral is None:
            self.integral = np.zeros((E, self.n_vehicles))
        elif self.integral.shape[0] != E:
            raise ValueError(
                f"the ILOS policy holds integral states for {self.integral.shape[0]} env(s) "
                f"but got observations of {E}; call reset() before changing the batch"
            )
        idx = (np.repeat(np.arange(E), K), who)
        return self.integral[idx], idx

    def _speed_law(self, fallback: np.ndarray, leader_speed: np.ndarray | None = None):
        """``speed_law(x, c1, s_dot) -> v_cmd (E*K, V)`` (m/s) of the coordination law on the
        prediction's state ``x`` (its ``delta_s``), the leader at ``leader_speed`` (its mission
        speed now; None: the constant v_1^d)
        (fallback rows: the feed-forward law with the slot as the leader's position, as in
        AnalyticCore)."""
        ctl, fb = self.controller, self.fallback

        def law(x: dict, c1: np.ndarray, s_dot: np.ndarray) -> np.ndarray:
            delta_s = x["delta_s"]
            v_d, v_d_dot = ctl.speeds_from(delta_s, c1, s_dot, leader_speed)
            if fb is not ctl and fallback.any():
                f_d, f_d_dot = fb.speeds_from(delta_s, c1, s_dot, leader_speed)
                v_d = np.where(fallback[:, None], f_d, v_d)
                v_d_dot = np.where(fallback[:, None], f_d_dot, v_d_dot)
            return speed_command(v_d, v_d_dot, ctl.path_gains)

        return law

    def _to_model(self, kin: np.ndarray, body: np.ndarray) -> np.ndarray:
        """Kinematic commands ``(n, 2)`` -> the model's commands (inner loop or saturation)."""
        model = self.controller.model
        if isinstance(model, DynamicModel):
            return model.inner_loop(body[:, 0], body[:, 1], body[:, 2], kin[:, 0], kin[:, 1])
        return model.saturate(kin)

    def _for_pipeline(self, options, leader_speed_source, pipeline_index_source=None) -> ILOSCore:
        """This core's law on ``options`` (some of a bank's pipelines, see AnalyticCore)."""
        return ILOSCore(options, self.layout, self.action_map, self.variant, self.gains,
                  leader_speed_source=leader_speed_source,
                  pipeline_index_source=pipeline_index_source)  # fmt: skip

    def _act_one(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """``obs (E, K, obs_dim)`` -> normalised actions ``(E, K, act_dim)`` (float64)."""
        E, K = np.shape(obs)[:2]
        inp, who, fallback, leading = self._inputs(obs, agents)
        g = self.controller.path_gains
        rows = np.arange(E * K)
        col = (rows, who)
        y_int, idx = self._integral_rows(E, K, who)
        curv = inp.curvature

        def law(x: dict, sd: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, dict]:
            r, rate = ilos_yaw_rate_command(
                x["s_e"], x["y_e"], x["psi_e"], x["v_t"], curv, sd, x["y_int"], self.gains, g
            )
            return r, {"y_int": rate}

        # every column of a row is that row's observer (as AnalyticCore's inputs): its y_int
        state = {"y_int": np.repeat(y_int[:, None], self.n_vehicles, axis=1)}
        kin, _, rates = self.controller.held_commands(
            inp, law, state, self._speed_law(fallback, inp.leader_speed_now)
        )
        v_cmd, r_cmd = kin[rows, who, 0], kin[rows, who, 1]
        y_int_dot = rates["y_int"][col]
        lim = self.gains.max_integral_s
        self.integral[idx] = np.clip(y_int + self.dt_s * y_int_dot, -lim, lim)
        cmd = self._to_model(np.stack([v_cmd, r_cmd], -1), inp.body_velocity[col])
        x = np.asarray(obs, dtype=np.float64).reshape(E * K, -1)
        return self._finish(cmd, x, who, leading).reshape(E, K, -1)

    def _finish(self, cmd, x, who, leading) -> np.ndarray:
        """Normalised motion, the leading vehicle's gate and (learned mode) message, as
        :meth:`AnalyticCore.act` writes them."""
        am = self.action_map
        out = np.zeros((x.shape[0], am.dim))  # a learned message's further values: 0
        out[:, : am.command_dim] = np.clip(am.to_normalised(cmd), -1.0, 1.0)
        if am.gate_index is not None:
            out[:, am.gate_index] = np.where(leading, 1.0, -1.0)
        if am.message_index is not None:
            sigma = self.own_sigma(x[:, self._s_col] * self._msg_scale, who) / self._msg_scale
            out[:, am.message_index] = np.where(leading, sigma, 0.0)
        return out


class ILOSPolicy(SteeringPolicy):
    """Integral LOS steering with the paper's speed coordination (module docstring).

    Args:
        env: as for :class:`agents.AnalyticPolicy`.
        variant: the follower speed law, ``"feedforward"`` (default) or ``"paper"``.
        gains: :class:`ILOSGains` (default: the documented defaults; on the underactuated
            vehicle :meth:`ILOSGains.underactuated`).
    """

    core_class = ILOSCore

    def __init__(self, env, variant: str = "feedforward", gains: ILOSGains | None = None):
        super().__init__(env, variant, gains)

    @property
    def integral_state(self) -> np.ndarray | None:
        """A copy of the integral states ``y_int (num_envs, n_vehicles)`` (s), None before the
        first ``act``."""
        c = self.core.integral
        return None if c is None else c.copy()
