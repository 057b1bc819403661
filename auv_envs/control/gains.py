"""Gains of the paper's controllers, validated at construction.

Defaults are the paper's Section 5 values (k1 = 0.5, k2 = 0.1, k3 = 0.2, k_v = 3.0); the paper
does not print theta_a and k_delta, we take theta_a = 0.8 rad, k_delta = 1 1/m (a published set
for this law). Speed bounds: the followers' commanded speed is saturated to [v_min, v_max]
(docs/method.md, section 4.7: without it the adaptation term alone spans +-3 m/s and a follower
reverses). The bounds are chosen for robustness from randomised starts: a follower that chases
its slot at 2 m/s with the yaw rate saturated can fall into a limit cycle around its lane (21 of
48 random starts with 5 m / 0.5 rad noise at v_max = 2 m/s, r_max = 10 deg/s; none at 1.5 m/s,
15 deg/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_envs.core.current import MAX_CURRENT_SPEED_MPS
from auv_envs.core.validation import check_choice, check_positive, check_range

VARIANTS = ("paper", "feedforward")
#: path-following variants: the paper's law, or the law with an integral current estimate
#: (docs/method.md, section 8); independent of the speed-law variant
PATH_VARIANTS = ("paper", "current_aware")


@dataclass(frozen=True)
class PathFollowingGains:
    """Gains of the individual path-following law (paper eqs. 6-9)."""

    k1: float = 0.5  #: virtual-target gain (1/s)
    k2: float = 0.1  #: heading gain (1/s)
    k3: float = 0.2  #: speed gain (1/s)
    theta_a: float = 0.8  #: approach angle amplitude (rad), 0 < theta_a <= pi/2
    k_delta: float = 1.0  #: approach angle slope (1/m)
    v_min: float = 0.2  #: lowest commanded speed (m/s), > 0
    v_max: float = 1.5  #: highest commanded speed (m/s): REMUS-100 cruise speed
    r_max: float = math.radians(15.0)  #: yaw-rate command saturation (rad/s), = the vehicle's

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k_delta"):
            check_positive(f"PathFollowingGains.{name}", getattr(self, name))
        check_range(
            "PathFollowingGains.theta_a",
            self.theta_a,
            0.0,
            math.pi / 2,
            low_inclusive=False,
            unit="rad",
        )
        check_positive("PathFollowingGains.v_min", self.v_min, "m/s")
        check_range("PathFollowingGains.v_max", self.v_max, self.v_min, unit="m/s")
        check_positive("PathFollowingGains.r_max", self.r_max, "rad/s")


@dataclass(frozen=True)
class CoordinationGains:
    """Gains of the leader-follower speed adaptation (paper eqs. 16-18)."""

    k_v: float = 3.0  #: speed-adaptation gain (m/s); the atan term spans +-k_v
    variant: str = "feedforward"  #: "paper" (printed law) or "feedforward" ((1 - d c_c) term)

    def __post_init__(self) -> None:
        check_positive("CoordinationGains.k_v", self.k_v, "m/s")
        check_choice("CoordinationGains.variant", self.variant, VARIANTS)


@dataclass(frozen=True)
class CurrentAwareGains:
    """Gains of the ``current_aware`` path follower (docs/method.md, section 8).

    The follower integrates an estimate ``C_hat`` (m/s, inertial east/north) of the current,
    ``C_hat' = gamma N (y_e - A (psi_e - delta_c))`` (N: the path's left normal), and crabs into
    it: ``sin delta_c = sin delta - N.C_hat / v_t``. Anti-windup: the estimate is frozen while
    the yaw-rate command or the crab angle saturates, ``|y_e| > integration_zone_m`` or
    ``|psi_e - delta_c| > integration_heading_rad``, and its norm is clamped to
    ``max_current_mps``.

    Speeds (``FleetController``, docs/method.md, section 8.5): the leader flies the mission
    speed; the followers' speed law is the coordination law with three additions that keep
    them able to hold against the current from any start: **lane first** (a follower farther
    than ``coordination_zone_m`` from its lane has its adaptation term scaled by
    ``(coordination_zone_m / |y_e|)^2``, so it approaches its own lane instead of chasing its
    slot, at v_min, while the current carries it off, or at v_max into the leader's lane),
    **off-lane speeds** (off its lane a follower flies at least ``approach_speed_fraction`` x
    the mission speed, and, heading backwards along its
    path near its lane, slows to ``turn_speed_mps`` for the turn-around, whose circle ``v /
    r_max`` must stay short of the neighbouring lane) and a **speed floor** ``|C_hat| /
    current_margin`` (the crab angle ``asin(|C| / v)`` stays below ``asin(current_margin)``, 44
    deg, leaving ``max_course_rad`` room for the approach angle).

    Its convergence argument (``V2``, docs/method.md, sections 8.2 and 8.5) is local: it holds
    for a constant current, a speed through the water ``|v_t| >= v_min``, unclipped commands
    (yaw rate and crab-compensated course) and the estimator inside its zone; the fleet's
    approach from far off its lanes is not covered by it (measured only, up to the current
    bound ``auv_envs.core.config.MAX_CURRENT_FRACTION`` of the mission speed).
    """

    gamma: float = 0.5  #: adaptation gain (1/s^2): m/s of estimate per m s of cross-track error
    max_current_mps: float = 1.0  #: clamp of |C_hat| (m/s)
    integration_zone_m: float = 2.0  #: integrate only while |y_e| <= this (m)
    integration_heading_rad: float = 0.8  #: ... and |psi_e - delta_c| <= this (rad)
    max_course_rad: float = 1.2  #: |delta_c| bound (rad), < pi/2: the largest crab + approach
    #: lane-first rule: a follower farther than this from its lane (m) has its coordination
    #: term scaled by ``(coordination_zone_m / |y_e|)^2``
    coordination_zone_m: float = 2.0
    #: speed floor: every follower keeps ``|v| >= |C_hat| / current_margin`` through the water
    current_margin: float = 0.7
    #: off its lane a follower flies at least this fraction of the mission speed (capped v_max)
    approach_speed_fraction: float = 1.5
    #: ... and slows to this (m/s) for the turn-around when heading backwards near its lane:
    #: twice the accepted current at the paper's mission speed (0.4 x 1 m/s)
    turn_speed_mps: float = 0.8

    def __post_init__(self) -> None:
        check_positive("CurrentAwareGains.gamma", self.gamma, "1/s^2")
        check_range("CurrentAwareGains.max_current_mps", self.max_current_mps, 0.0,
                    MAX_CURRENT_SPEED_MPS,
                    low_inclusive=False, unit="m/s")  # fmt: skip
        check_positive("CurrentAwareGains.integration_zone_m", self.integration_zone_m, "m")
        check_range("CurrentAwareGains.integration_heading_rad", self.integration_heading_rad,
                    0.0, math.pi, low_inclusive=False, unit="rad")  # fmt: skip
        check_positive("CurrentAwareGains.coordination_zone_m", self.coordination_zone_m, "m")
        check_range("CurrentAwareGains.current_margin", self.current_margin, 0.0, 1.0,
                    low_inclusive=False)  # fmt: skip
        check_positive("CurrentAwareGains.approach_speed_fraction",
                       self.approach_speed_fraction)  # fmt: skip
        check_positive("CurrentAwareGains.turn_speed_mps", self.turn_speed_mps, "m/s")
        check_range("CurrentAwareGains.max_course_rad", self.max_course_rad, 0.0, 1.5,
                    low_inclusive=False, unit="rad")  # fmt: skip
