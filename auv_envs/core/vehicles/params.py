"""Physical parameters of the vehicle models, with their units and sources.

Defaults are REMUS-100-like: rigid-body and hydrodynamic coefficients from Prestero (2001),
"Verification of a six-degree of freedom simulation model for the REMUS autonomous underwater
vehicle" (MIT/WHOI thesis), as collected by Sgarioto et al.; Fossen's sign convention (a
damping coefficient such as ``Y_vv`` is negative; the force is ``Y_vv |v| v``). The paper's
vehicle is fully actuated; REMUS-100 is not, so the thrust limits and the small linear damping
terms below are assumptions of this package (stated as such) chosen to give a top speed near
2.5 m/s and well-posed behaviour at low speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from auv_envs.core.validation import check_finite, check_positive, check_range


def _check_all_finite(obj: object) -> None:
    for f in fields(obj):  # type: ignore[arg-type]
        check_finite(f"{type(obj).__name__}.{f.name}", getattr(obj, f.name))


@dataclass(frozen=True)
class KinematicParams:
    """The paper's kinematic model (eq. 2): commanded total speed and yaw rate.

    The speed responds to its command at first order (the paper's eq. 9 with v_d' = 0):
    ``v_t' = speed_response_rate_hz * (v_cmd - v_t)``; the yaw rate follows its command at once.
    Commands are saturated to ``[0, max_speed_mps]`` and ``[-max_yaw_rate, max_yaw_rate]``.
    """

    speed_response_rate_hz: float = 0.2  #: k3 of the paper (1/s)
    max_speed_mps: float = 2.5  #: REMUS-100 top speed (m/s)
    max_yaw_rate_rad_s: float = math.radians(15.0)  #: yaw-rate saturation (rad/s)

    def __post_init__(self) -> None:
        check_positive("KinematicParams.speed_response_rate_hz", self.speed_response_rate_hz)
        check_positive("KinematicParams.max_speed_mps", self.max_speed_mps, "m/s")
        check_positive("KinematicParams.max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, "rad/s")


@dataclass(frozen=True)
class DynamicParams:
    """Fully actuated 3-DOF surge/sway/yaw model in the standard form (Fossen; Aguiar)::

        m_u u' - m_v v r + d_u(u) u = tau_u
        m_v v' + m_u u r + d_v(v) v = tau_v
        m_r r' - m_uv u v + d_r(r) r = tau_r,   m_uv = m_u - m_v

    with ``m_u = m - X_udot``, ``m_v = m - Y_vdot``, ``m_r = I_zz - N_rdot`` and damping
    ``d_u(u) = -(X_u + X_uu |u|)`` etc. The Coriolis/centripetal terms do no work.
    """

    mass_kg: float = 30.48  #: m, Prestero
    inertia_zz_kg_m2: float = 3.45  #: I_zz, Prestero
    X_udot_kg: float = -0.93  #: surge added mass, Prestero
    Y_vdot_kg: float = -35.5  #: sway added mass, Prestero
    N_rdot_kg_m2: float = -4.88  #: yaw added inertia, Prestero
    X_u_kg_s: float = -2.0  #: linear surge damping (assumed, keeps low-speed decay exponential)
    Y_v_kg_s: float = -28.6  #: linear sway damping (assumed: Prestero's Y_uv at u = 1 m/s)
    N_r_kg_m2_s: float = -6.4  #: linear yaw damping (assumed: order of Prestero's N_ur at 1 m/s)
    X_uu_kg_m: float = -1.62  #: quadratic surge drag X_u|u|, Prestero
    Y_vv_kg_m: float = -1310.0  #: quadratic sway drag Y_v|v|, Prestero
    N_rr_kg_m2: float = -94.0  #: quadratic yaw drag N_r|r|, Prestero
    max_tau_u_N: float = 14.0  #: surge force limit (assumed; gives ~2.4 m/s top speed)
    max_tau_v_N: float = 14.0  #: sway force limit (assumed lateral thrusters)
    max_tau_r_N_m: float = 5.0  #: yaw moment limit (assumed)
    inner_surge_gain_hz: float = 0.2  #: inner-loop surge gain (1/s), = k3 so it matches eq. 9
    inner_sway_gain_hz: float = 1.0  #: inner-loop sway gain (1/s), drives v (sideslip) to 0
    inner_yaw_gain_hz: float = 5.0  #: inner-loop yaw-rate gain (1/s)

    def __post_init__(self) -> None:
        _check_all_finite(self)
        check_positive("DynamicParams.mass_kg", self.mass_kg, "kg")
        check_positive("DynamicParams.inertia_zz_kg_m2", self.inertia_zz_kg_m2, "kg m^2")
        for name in ("m_u", "m_v", "m_r"):
            check_positive(
                f"DynamicParams.{name} (rigid body minus added mass)", getattr(self, name)
            )
        for f in ("X_u_kg_s", "Y_v_kg_s", "N_r_kg_m2_s", "X_uu_kg_m", "Y_vv_kg_m", "N_rr_kg_m2"):
            check_range(f"DynamicParams.{f} (damping, Fossen sign)", getattr(self, f), high=0.0)
        for f in ("max_tau_u_N", "max_tau_v_N", "max_tau_r_N_m"):
            check_positive(f"DynamicParams.{f}", getattr(self, f))
        for f in ("inner_surge_gain_hz", "inner_sway_gain_hz", "inner_yaw_gain_hz"):
            check_positive(f"DynamicParams.{f}", getattr(self, f), "1/s")

    @property
    def m_u(self) -> float:
        return self.mass_kg - self.X_udot_kg

    @property
    def m_v(self) -> float:
        return self.mass_kg - self.Y_vdot_kg

    @property
    def m_r(self) -> float:
        return self.inertia_zz_kg_m2 - self.N_rdot_kg_m2

    @property
    def m_uv(self) -> float:
        return self.m_u - self.m_v


@dataclass(frozen=True)
class HeaveParams:
    """Heave (depth) model and its altitude-hold autopilot; the paper's model is planar.

    ``m_w w' + d_w(w) w = tau_w``, ``z' = w`` (depth positive down), ``m_w = m - Z_wdot``. The
    autopilot is a saturated PD with damping compensation placing both poles at
    ``-natural_frequency_rad_s`` (critically damped) when unsaturated.
    """

    mass_kg: float = 30.48
    Z_wdot_kg: float = -35.5  #: heave added mass (Prestero: Z_wdot = Y_vdot by symmetry)
    Z_w_kg_s: float = -28.6  #: linear heave damping (assumed, as Y_v)
    Z_ww_kg_m: float = -131.0  #: quadratic heave drag Z_w|w|, Prestero
    max_tau_w_N: float = 20.0  #: heave force limit (assumed)
    natural_frequency_rad_s: float = 0.3  #: autopilot bandwidth

    def __post_init__(self) -> None:
        _check_all_finite(self)
        check_positive("HeaveParams.m_w (mass minus added mass)", self.m_w, "kg")
        check_range("HeaveParams.Z_w_kg_s (damping, Fossen sign)", self.Z_w_kg_s, high=0.0)
        check_range("HeaveParams.Z_ww_kg_m (damping, Fossen sign)", self.Z_ww_kg_m, high=0.0)
        check_positive("HeaveParams.max_tau_w_N", self.max_tau_w_N, "N")
        check_positive("HeaveParams.natural_frequency_rad_s", self.natural_frequency_rad_s)

    @property
    def m_w(self) -> float:
        return self.mass_kg - self.Z_wdot_kg
