"""Lapierre-Jouvencel path following for the rudder-steered (underactuated) REMUS, as a policy.

``policy = LapierrePolicy(env, variant="feedforward" | "paper", gains=LapierreGains(...))``,
``policy.reset(seed=..., envs=...)``, ``actions = policy.act(observations)``, for the same envs
as :class:`agents.AnalyticPolicy`. Only the steering differs from the paper's law: the speed
law, the followers' coordination and the transmit gate are :class:`agents.AnalyticCore`'s (as
for :class:`agents.ILOSPolicy`), so a formation of underactuated vehicles flies the paper's
coordination on top of this path follower.

Source: L. Lapierre and B. Jouvencel, "Robust nonlinear path-following control of an AUV",
IEEE J. Oceanic Eng. 33(2), 2008, and L. Lapierre and D. Soetanto, "Nonlinear path-following
control of an AUV", Ocean Engineering 34, 2007 (the paper's pointer for the underactuated case).
Their structure, with the package's conventions (docs/method.md, section 1: angles
counter-clockwise, ``y_e`` positive left, ``psi_e = psi_W - psi_F`` the *course* error, course
= heading + sideslip ``beta = atan2(v, u)``):

* virtual target ``s' = k1 s_e + v_t cos psi_e`` (the simulator integrates it);
* approach angle ``delta = -sign(v_t) theta_a tanh(k_delta y_e)`` on the course error, so the
  sideslip of the underactuated hull is absorbed by the guidance;
* Lyapunov function ``V = (s_e^2 + y_e^2) / 2 + (psi_e - delta)^2 / (2 gamma)``; the desired
  course-error rate

      psi_e'* = delta' - gamma y_e v_t sigma(psi_e, delta) - k2 (psi_e - delta),
      sigma = (sin psi_e - sin delta) / (psi_e - delta)   (sinc form, regular at psi_e = delta)

  gives ``V' = -k1 s_e^2 + y_e v_t sin delta - (k2 / gamma) (psi_e - delta)^2 <= 0``
  (``delta' = (d delta / d y_e) y_e'``, ``y_e' = -c_c s' s_e + v_t sin psi_e``, analytic);
* desired course rate ``chi_d' = psi_e'* + c_c s'``, **saturated to the rudder's authority**:
  ``|chi_d'| <= curvature_share kappa_max v_t`` (``kappa_max`` the curvature of the vehicle's
  steady full-rudder turn, computed from the model: 1 / 8.25 m for the REMUS; every term of a
  steady turn scales with ``u^2``, so the turn rate the rudder can hold grows like ``v_t``);
* yaw-rate reference ``r_d = chi_d' - beta'`` with the sideslip rate compensated, ``beta' =
  (u v' - v u') / (u^2 + v^2)`` from the model's own surge and sway equations at the observed
  ``(u, v, r)``, with the surge force of the speed loop and the rudder angle that *holds* the
  current yaw rate (the yaw moments balanced, ``delta_r = -(C_r + D_r + L_r) / (N_uudr u^2)``):
  exact in a steady turn (where ``beta' = 0``), it leaves out in a transient only the rudder's
  sway force due to the yaw acceleration;
* backstepping through the yaw dynamics to the rudder: ``z = r - r_d``, ``m_r r' = C_r + D_r +
  L_r + N_uudr u^2 delta_r``, with ``delta_r`` chosen so that ``z' = -k_r z``: this is the
  vehicle's yaw-rate autopilot :meth:`UnderactuatedModel.inner_loop` (``k_r`` =
  ``inner_yaw_gain_hz``, 5 1/s), saturated to the rudder's +-13.6 deg; a speed loop on the
  propeller (the surge law of the same inner loop, ``v_t' = k3 (v_cmd - v_t)``).

Differences from the publication: (1) the course rate is saturated to the rudder's authority
(the publication assumes the yaw torque it asks for; a REMUS rudder gives ``N_uudr u^2
delta_r``, 1.5 N m at 1 m/s, about 0.12 rad/s of steady turn); (2) the backstepping step omits
the ``r_d'`` feed-forward (the reference is tracked with the autopilot's first-order lag, 0.2 s,
much faster than the guidance's 3 s); (3) the publication's sway equation has no actuator (its
rudder gives a yaw moment only), Prestero's rudder also pushes sideways (``Y_uudr u^2
delta_r``): ``beta'`` uses the rudder angle that holds the current yaw rate, not the applied one.
With the applied (previous step's) angle, ``beta'`` depends on the rudder directly: the
autopilot's rudder changes ``r_d`` by ``-Y_uudr u delta_r / m_v`` and answers with ``m_r k_r
Y_uudr / (m_v N_uudr u)`` = ``-0.99 / u`` times its own change, a one-step loop of gain 0.99
at 1 m/s (measured: a slow full-rudder oscillation, rudder saturated 26 % of the time on the
paper's mission); leaving the rudder's sway force out altogether biases ``beta'`` in a steady
turn (1 cm off the 50 m arcs); (4) Lapierre and Jouvencel's robust (sliding-type) term against
parameter uncertainty is not implemented: the policy uses the model's nominal coefficients,
which are the simulator's; (5) the approach angle depends on ``y_e`` only (Lapierre and
Soetanto write ``tanh(k_delta y_e u)``, the same at the constant cruise speed); (6) ``psi_e -
delta`` is wrapped to ``(-pi, pi]`` (and ``sigma`` taken over the wrapped difference), so the
command is continuous where the observed ``psi_e`` wraps and a vehicle heading nearly backwards
turns the shorter way (the paper's law uses the raw difference: it differs only beyond pi).

Why the paper's law limit-cycles on this vehicle (docs/method.md 2.5): with ``gamma = 1``,
``theta_a k_delta = 0.8 1/m`` and ``k2 = 0.1 1/s``, its error dynamics linearised on a straight
at ``U = 1 m/s`` (``y_e' = U (e - theta_a k_delta y_e)``, ``e' = -gamma U y_e - k2 e``, ``e =
psi_e - delta``) have poles ``-0.45 +- 0.94i`` rad/s, and 1 m off the path on its approach
course (``psi_e = delta``) it asks for a turn of 0.63 rad/s, five times the 0.12 rad/s the rudder
holds at 1 m/s (the yaw-rate command's 15 deg/s clip is twice the rudder's 7 deg/s). The rudder
saturates, the vehicle lags the commanded course, and the saturated loop settles into a 14 m
limit cycle. The cause is the guidance's bandwidth, not the autopilot nor a missing saturation:
the paper's gains through this policy's authority saturation and sideslip compensation still
limit-cycle (15 m). :meth:`LapierreGains.underactuated` lowers the bandwidth (poles ``-0.33 +-
0.15i`` rad/s at 1 m/s; 0.025 rad/s of turn 1 m off the path, a fifth of the authority) and the
authority saturation keeps the command feasible farther out (``tests/test_lapierre.py``).

The policy is stateless (``reset`` only passes ``seed`` on) and deterministic; with the
default :class:`LapierreGains` on the kinematic vehicle (no sideslip) it is the paper's law
(:class:`agents.AnalyticPolicy`, same speed law) to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.analytic_policy import SteeringPolicy
from agents.ilos import ILOSCore
from auv_envs.control import AnalyticCore, PathFollowingGains
from auv_envs.control.path_following import (
    approach_angle,
    sin_difference_quotient,
    speed_command,
)
from auv_envs.core import state as st
from auv_envs.core.frenet import wrap_angle
from auv_envs.core.validation import check_positive, check_range
from auv_envs.core.vehicles import DynamicModel, UnderactuatedModel

#: smallest ``u^2 + v^2`` (m^2/s^2) the sideslip rate divides by
MIN_SPEED_SQ = 1e-6

__all__ = [
    "LapierreCore",
    "LapierreGains",
    "LapierrePolicy",
    "full_rudder_curvature",
    "lapierre_course_rate",
    "lapierre_lyapunov",
]


@dataclass(frozen=True)
class LapierreGains:
    """Gains of the Lapierre-Jouvencel path follower (module docstring).

    Defaults: the paper's law (``theta_a = 0.8 rad``, ``k_delta = 1 1/m``, ``k2 = 0.1 1/s``,
    ``gamma = 1``, no authority saturation beyond ``r_max``); with them, on the kinematic
    vehicle (no sideslip), the law is the paper's to round-off. For the rudder-steered vehicle
    use :meth:`underactuated` (the policy's default there).
    """

    theta_a: float = 0.8  #: approach angle amplitude (rad), in (0, pi/2]
    k_delta: float = 1.0  #: approach angle slope (1/m), > 0
    k2: float = 0.1  #: course-error gain (1/s), > 0
    gamma: float = 1.0  #: weight of the cross-track coupling (1/m^2 per rad^2 in V), > 0
    #: share of the full-rudder turn curvature the guidance may ask for, in (0, 1]; None: no
    #: authority saturation (only the path gains' r_max)
    curvature_share: float | None = None

    def __post_init__(self) -> None:
        check_range("LapierreGains.theta_a", self.theta_a, 0.0, math.pi / 2,
                    low_inclusive=False, unit="rad")  # fmt: skip
        check_positive("LapierreGains.k_delta", self.k_delta, "1/m")
        check_positive("LapierreGains.k2", self.k2, "1/s")
        check_positive("LapierreGains.gamma", self.gamma, "1/m^2")
        if self.curvature_share is not None:
            check_range("LapierreGains.curvature_share", self.curvature_share, 0.0, 1.0,
                        low_inclusive=False)  # fmt: skip

    @classmethod
    def underactuated(cls) -> LapierreGains:
        """Defaults for the rudder-steered REMUS: ``theta_a = 0.8 rad``, ``k_delta = 0.2 1/m``
        (approach slope 0.16 rad/m, that of a 6 m lookahead, of the order of the 8 m turning
        radius), ``k2 = 0.5 1/s``, ``gamma = 0.05``: linearised poles ``-0.33 +- 0.15i`` rad/s
        at 1 m/s (damping 0.92), a turn of 0.025 rad/s 1 m off the path on the approach course
        (the paper's gains: 0.63 rad/s; the rudder holds 0.12 rad/s at 1 m/s); course
        rate within 80 % of the full-rudder turn (``curvature_share = 0.8``, a 10.3 m radius),
        so the autopilot keeps a margin for the transients."""
        return cls(theta_a=0.8, k_delta=0.2, k2=0.5, gamma=0.05, curvature_share=0.8)


def lapierre_lyapunov(
    s_e: np.ndarray, y_e: np.ndarray, psi_e: np.ndarray, v_t: np.ndarray, gains: LapierreGains
) -> np.ndarray:
    """``V = (s_e^2 + y_e^2) / 2 + (psi_e - delta)^2 / (2 gamma)`` (m^2; ``s_e``, ``y_e`` m,
    ``psi_e`` rad, ``v_t`` m/s; the angle difference wrapped to ``(-pi, pi]``)."""
    g = PathFollowingGains(theta_a=gains.theta_a, k_delta=gains.k_delta)
    delta, _ = approach_angle(np.asarray(y_e), np.asarray(v_t), g)
    e = wrap_angle(np.asarray(psi_e) - delta)
    return 0.5 * (np.asarray(s_e) ** 2 + np.asarray(y_e) ** 2) + 0.5 * e * e / gains.gamma


def lapierre_course_rate(
    s_e: np.ndarray,
    y_e: np.ndarray,
    psi_e: np.ndarray,
    v_t: np.ndarray,
    curvature: np.ndarray,
    s_dot: np.ndarray,
    gains: LapierreGains,
    max_rate_rad_s: np.ndarray | float,
) -> np.ndarray:
    """Desired course rate ``chi_d' = psi_e'* + c_c s'`` (rad/s), clipped to
    ``+-max_rate_rad_s`` (module docstring). Batched; ``s_e``, ``y_e`` (m), ``psi_e`` (rad,
    course error), ``v_t`` (m/s), ``curvature`` (1/m at the virtual target), ``s_dot`` (m/s)."""
    g = PathFollowingGains(theta_a=gains.theta_a, k_delta=gains.k_delta)
    delta, ddelta_dy = approach_angle(y_e, v_t, g)
    turn = curvature * s_dot  # psi_F' (rad/s)
    y_e_dot = -turn * s_e + v_t * np.sin(psi_e)
    e = wrap_angle(psi_e - delta)  # the shorter way round; sigma of the same difference, so
    sigma = sin_difference_quotient(delta + e, delta)  # that e sigma = sin psi_e - sin delta
    psi_e_rate = ddelta_dy * y_e_dot - gains.gamma * y_e * v_t * sigma - gains.k2 * e
    return np.clip(psi_e_rate + turn, -max_rate_rad_s, max_rate_rad_s)


def full_rudder_curvature(model: UnderactuatedModel, speed_mps: float = 1.0) -> float:
    """Curvature (1/m) of the steady turn at full rudder and surge ``speed_mps``: ``|r| /
    hypot(u, v)`` at the zero of the sway and yaw equations (Newton's method on the model's own
    derivatives). 1 / 8.25 m for the default REMUS, independent of speed."""
    x = np.zeros(st.STATE_DIM)
    x[st.U] = speed_mps
    cmd = np.array([0.0, model.params.max_rudder_rad])

    def f(vr: np.ndarray) -> np.ndarray:
        y = x.copy()
        y[st.V], y[st.R] = vr
        return model.body_derivatives(y, cmd)[1:]

    vr = np.zeros(2)
    for _ in range(50):
        res = f(vr)
        jac = np.empty((2, 2))
        for j in range(2):
            h = np.zeros(2)
            h[j] = 1e-7
            jac[:, j] = (f(vr + h) - f(vr - h)) / 2e-7
        step = np.linalg.solve(jac, res)
        vr = vr - step
        if np.max(np.abs(step)) < 1e-13:
            break
    return float(abs(vr[1]) / math.hypot(speed_mps, vr[0]))


class LapierreCore(AnalyticCore):
    """:class:`AnalyticCore` with the Lapierre-Jouvencel path follower (module docstring).

    Args: those of :class:`AnalyticCore` and ``gains`` (default :class:`LapierreGains`, on the
    underactuated vehicle :meth:`LapierreGains.underactuated`).
    """

    # the action mapping is ILOS's
    _finish = ILOSCore._finish

    def __init__(self, options, layout, action_map, variant: str = "feedforward",
                 gains: LapierreGains | None = None, leader_speed_source=None,
                 pipeline_index_source=None):  # fmt: skip
        super().__init__(options, layout, action_map, variant,
                         leader_speed_source=leader_speed_source,
                         pipeline_index_source=pipeline_index_source)  # fmt: skip
        model = self.controller.model
        self.underactuated = isinstance(model, UnderactuatedModel)
        if gains is None:
            gains = LapierreGains.underactuated() if self.underactuated else LapierreGains()
        if not isinstance(gains, LapierreGains):
            raise TypeError(f"gains must be LapierreGains, got {type(gains).__name__}")
        self.gains = gains
        #: curvature of the full-rudder steady turn (1/m); None on the other vehicles
        self.max_curvature = full_rudder_curvature(model) if self.underactuated else None

    def _speed(self, inp, s_dot: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """Speed commands ``(E*K, V)`` (m/s) of the coordination law at the observed state
        (fallback rows: the feed-forward law with the slot as the leader's position, as in
        AnalyticCore); evaluated once per step, not averaged over it like the sampled-data
        laws of :mod:`auv_envs.control.sampled`."""
        ctl, fb = self.controller, self.fallback
        v_d, v_d_dot, _ = ctl.desired_speeds(inp, s_dot)
        if fb is not ctl and fallback.any():
            f_d, f_d_dot, _ = fb.desired_speeds(inp, s_dot)
            v_d = np.where(fallback[:, None], f_d, v_d)
            v_d_dot = np.where(fallback[:, None], f_d_dot, v_d_dot)
        return speed_command(v_d, v_d_dot, ctl.path_gains)

    def _max_rate(self, v_t: np.ndarray) -> np.ndarray | float:
        """Course-rate bound (rad/s): the rudder's authority share, within ``r_max``."""
        r_max = self.controller.path_gains.r_max
        if self.max_curvature is None or self.gains.curvature_share is None:
            return r_max
        auth = self.gains.curvature_share * self.max_curvature * np.abs(v_t)
        return np.minimum(auth, r_max)

    def _sideslip_rate(self, body: np.ndarray, v_cmd: np.ndarray) -> np.ndarray:
        """``beta' = (u v' - v u') / (u^2 + v^2)`` (rad/s; 0 on the kinematic vehicle), from the
        model's surge and sway equations at the observed ``(u, v, r)`` under the command that
        *holds* the current yaw rate (the inner loop with ``r_ref = r``: on the underactuated
        vehicle the rudder angle that balances the yaw moments, ``delta_r = -(C_r + D_r + L_r)
        / (N_uudr u^2)``) and the surge force of the speed loop. Exact in a steady turn; in a
        transient it leaves out the rudder's sway force due to the yaw acceleration (module
        docstring, why not the applied rudder angle)."""
        model = self.controller.model
        if not isinstance(model, DynamicModel):
            return np.zeros(body.shape[0])
        u, v, r = body.T
        hold = model.inner_loop(u, v, r, v_cmd, r)
        x = np.zeros((body.shape[0], st.STATE_DIM))
        x[:, st.U], x[:, st.V], x[:, st.R] = u, v, r
        d = model.body_derivatives(x, hold)
        return (u * d[:, 1] - v * d[:, 0]) / np.maximum(u * u + v * v, MIN_SPEED_SQ)

    def _for_pipeline(
        self, options, leader_speed_source, pipeline_index_source=None
    ) -> LapierreCore:
        """This core's law on ``options`` (some of a bank's pipelines, see AnalyticCore)."""
        return LapierreCore(options, self.layout, self.action_map, self.variant, self.gains,
                  leader_speed_source=leader_speed_source,
                  pipeline_index_source=pipeline_index_source)  # fmt: skip

    def _act_one(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """``obs (E, K, obs_dim)`` -> normalised actions ``(E, K, act_dim)`` (float64)."""
        E, K = np.shape(obs)[:2]
        inp, who, fallback, leading = self._inputs(obs, agents)
        g = self.controller.path_gains
        rows = np.arange(E * K)
        col = (rows, who)
        s_dot = g.k1 * inp.s_e + inp.v_t * np.cos(inp.psi_e)
        v_cmd = self._speed(inp, s_dot, fallback)[rows, who]
        v_t = inp.v_t[col]
        chi_rate = lapierre_course_rate(
            inp.s_e[col], inp.y_e[col], inp.psi_e[col], v_t, inp.curvature[col], s_dot[col],
            self.gains, self._max_rate(v_t),
        )  # fmt: skip
        body = inp.body_velocity[col]
        model = self.controller.model
        r_ref = chi_rate - self._sideslip_rate(body, v_cmd)
        if isinstance(model, DynamicModel):
            cmd = model.inner_loop(body[:, 0], body[:, 1], body[:, 2], v_cmd, r_ref)
        else:
            cmd = model.saturate(np.stack([v_cmd, np.clip(r_ref, -g.r_max, g.r_max)], -1))
        x = np.asarray(obs, dtype=np.float64).reshape(E * K, -1)
        return self._finish(cmd, x, who, leading).reshape(E, K, -1)


class LapierrePolicy(SteeringPolicy):
    """Lapierre-Jouvencel steering with the paper's speed coordination (module docstring).

    Args:
        env: as for :class:`agents.AnalyticPolicy`.
        variant: the follower speed law, ``"feedforward"`` (default) or ``"paper"``.
        gains: :class:`LapierreGains` (default: the paper's values; on the underactuated
            vehicle :meth:`LapierreGains.underactuated`).
    """

    core_class = LapierreCore

    def __init__(self, env, variant: str = "feedforward", gains: LapierreGains | None = None):
        super().__init__(env, variant, gains)
