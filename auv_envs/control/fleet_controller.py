"""The paper's leader-follower controller for a whole fleet, batched over environments.

One call computes every vehicle's command from its Frenet errors and the leader's (received or
predicted) along-path length. Both the paper reproduction (which reads the simulator) and
:class:`agents.AnalyticPolicy` (which reads only environment observations) call
:meth:`FleetController.commands`, so the control law has one home. The equations, conventions
and corrections to the printed ones are in docs/method.md (sections 4-6; this module: 5.6).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from auv_envs.control.coordination import coordination_error, follower_desired_speed
from auv_envs.control.gains import CoordinationGains, CurrentAwareGains, PathFollowingGains
from auv_envs.control.path_following import (
    current_aware_yaw_rate_command,
    speed_command,
    yaw_rate_command,
)
from auv_envs.control.sampled import step_average
from auv_envs.core.geometry import PathBank, PathTable
from auv_envs.core.vehicles import DynamicModel, VehicleModel


@dataclass
class FleetInputs:
    """What the controller needs, each ``(num_envs, n_vehicles)`` unless noted (SI units)."""

    s_e: np.ndarray
    y_e: np.ndarray
    psi_e: np.ndarray
    v_t: np.ndarray
    curvature: np.ndarray  #: at each vehicle's virtual target
    s: np.ndarray  #: each vehicle's virtual-target arc length on its own path
    leader_s: np.ndarray  #: (num_envs,) leader arc length as known to the followers
    body_velocity: np.ndarray | None = None  #: (num_envs, n_vehicles, 3) u, v, r (dynamic only)
    extras: dict = field(default_factory=dict)
    #: (num_envs, n_vehicles) tangent angle psi_F at each virtual target (rad; current_aware only)
    path_angle: np.ndarray | None = None
    #: (num_envs, n_vehicles, 2) current estimate C_hat, east/north (m/s; current_aware only)
    current_estimate: np.ndarray | None = None
    #: (num_envs,) the leader's mission speed now (m/s; None: the constant ``leader_speed``):
    #: the leader's column flies it, the followers' laws keep the nominal speed
    leader_speed_now: np.ndarray | None = None
    #: (num_envs,) each row's pipeline, an index into the controller's ``leader_paths`` (a
    #: bank of pipelines; None: its one path)
    pipeline: np.ndarray | None = None


class FleetController:
    """Leader: path following at ``leader_speed``; followers: path following + speed adaptation.

    Args:
        leader_path: the leader's path (the pipeline) used for the exact along-path map; or a
            list of them (a bank of pipelines), row ``b`` of the inputs on
            ``leader_path[inp.pipeline[b]]``.
        lateral_offsets_m, along_track_offsets_m: (n_vehicles,) formation geometry; entry 0 is
            the leader.
        leader_speed_mps: v_1^d.
        model: the vehicle model; with a :class:`DynamicModel` the kinematic commands are turned
            into forces by its inner loop.
        current_aware: gains of the ``current_aware`` path follower (docs/method.md, section 8),
            or None (default) for the paper's law. With it, the inputs must carry
            ``path_angle`` and ``current_estimate``, and :meth:`commands_and_estimate_rate`
            returns the estimate's rate, which the caller integrates (the controller is
            stateless).
        control_period_s: the step (s) each command is held for (the env's ``dt_s``), or None
            (default): the continuous law evaluated once. With a period longer than
            :data:`auv_envs.control.sampled.MAX_PREDICTION_STEP_S` the commands are the
            sampled-data law of :mod:`auv_envs.control.sampled` (the yaw-rate and speed
            commands and the laws' state rates averaged along the closed loop predicted over
            the step), so that the held commands keep
            the continuous law's behaviour. The dynamic model's inner loop is not sampled (its
            force is held; docs/method.md, section 9).
    """

    def __init__(
        self,
        leader_path: PathTable,
        lateral_offsets_m: np.ndarray,
        along_track_offsets_m: np.ndarray,
        leader_speed_mps: float,
        model: VehicleModel,
        path_gains: PathFollowingGains | None = None,
        coord_gains: CoordinationGains | None = None,
        virtual_target_gain: float | None = None,
        current_aware: CurrentAwareGains | None = None,
        control_period_s: float | None = None,
    ):
        paths = (leader_path,) if isinstance(leader_path, PathTable) else tuple(leader_path)
        if not paths or not all(isinstance(p, PathTable) for p in paths):
            raise TypeError(
                f"leader_path must be a PathTable or a list of them, got {leader_path!r}"
            )
        #: the pipelines the rows may be on (``inp.pipeline`` indexes them)
        self.leader_paths = paths
        self.leader_path = paths[0]
        if len(paths) > 1:  # batched look-ups, the tables' own arithmetic (bit for bit)
            self._leader_bank = PathBank(list(paths))
            self._psi0 = np.array([float(p.psi[0]) for p in paths])
        self.control_period_s = control_period_s
        self.d = np.asarray(lateral_offsets_m, dtype=float)
        self.l0 = np.asarray(along_track_offsets_m, dtype=float)
        self.leader_speed = float(leader_speed_mps)
        self.model = model
        self.path_gains = path_gains or PathFollowingGains()
        self.coord_gains = coord_gains or CoordinationGains()
        self.current_aware = current_aware
        if virtual_target_gain is not None and virtual_target_gain != self.path_gains.k1:
            raise ValueError(
                f"PathFollowingGains.k1 ({self.path_gains.k1}) must equal the environment's "
                f"virtual_target_gain ({virtual_target_gain}): the law assumes s' = k1 s_e + ..."
            )

    def coordination(self, inp: FleetInputs) -> tuple[np.ndarray, np.ndarray]:
        """``(Delta s (E, V), c_c1 (E, V))``: each vehicle's coordination error (m) and the
        leader path's curvature at its slot (1/m); both 0 in the leader's column."""
        E, V = inp.s.shape
        delta_s, c1 = np.zeros((E, V)), np.zeros((E, V))
        if V > 1 and len(self.leader_paths) > 1:
            if inp.pipeline is None:
                raise ValueError("FleetInputs.pipeline is needed: the controller flies a bank")
            # coordination_error on each row's pipeline (the same arithmetic, batched)
            pipe = np.asarray(inp.pipeline, dtype=np.intp)[:, None]
            sigma = np.asarray(inp.leader_s[:, None] - self.l0[1:], dtype=float)
            pt = self._leader_bank.lookup(np.broadcast_to(pipe, sigma.shape), sigma)
            target = sigma - self.d[1:] * (pt.psi - self._psi0[pipe])
            delta_s[:, 1:], c1[:, 1:] = target - inp.s[:, 1:], pt.curvature
        elif V > 1:
            delta_s[:, 1:], c1[:, 1:] = coordination_error(
                self.leader_path, inp.leader_s[:, None], inp.s[:, 1:], self.d[1:], self.l0[1:]
            )
        return delta_s, c1

    def speeds_from(
        self,
        delta_s: np.ndarray,
        c1: np.ndarray,
        s_dot: np.ndarray,
        leader_speed: np.ndarray | None = None,
        weight: np.ndarray | float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(v_d, v_d')`` (E, V) of the speed laws for coordination errors ``delta_s`` (m),
        slot curvatures ``c1`` (1/m) and virtual-target speeds ``s_dot`` (m/s): the leader
        flies ``v_1^d`` (``leader_speed (E,)``, its mission speed now, when given), the
        followers the coordination law about the nominal ``v_1^d``, its adaptation term scaled
        by ``weight`` (the followers' columns, ``(E, V - 1)`` or a number)."""
        E, V = delta_s.shape
        v_d = np.full((E, V), self.leader_speed)
        if leader_speed is not None:
            v_d[:, 0] = leader_speed
        v_d_dot = np.zeros((E, V))
        if V > 1:
            v_d[:, 1:], v_d_dot[:, 1:] = follower_desired_speed(
                delta_s[:, 1:],
                c1[:, 1:],
                self.d[1:],
                self.leader_speed,
                s_dot[:, 1:],
                self.coord_gains,
                self.path_gains,
                weight,
            )
        return v_d, v_d_dot

    def speed_commands(
        self,
        delta_s: np.ndarray,
        c1: np.ndarray,
        s_dot: np.ndarray,
        leader_speed: np.ndarray | None = None,
    ):
        """Saturated speed commands (E, V) (m/s) of :meth:`speeds_from` (eq. 9)."""
        return speed_command(*self.speeds_from(delta_s, c1, s_dot, leader_speed), self.path_gains)

    def desired_speeds(self, inp: FleetInputs, s_dot: np.ndarray) -> tuple[np.ndarray, ...]:
        """(v_d, v_d', Delta s) per vehicle; the leader's Delta s is 0 and it flies its
        mission speed now (``inp.leader_speed_now``) when given."""
        delta_s, c1 = self.coordination(inp)
        return (*self.speeds_from(delta_s, c1, s_dot, inp.leader_speed_now), delta_s)

    def held_commands(
        self,
        inp: FleetInputs,
        yaw_law: Callable,
        state: dict | None = None,
        speed_law: Callable | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict]:
        """Kinematic commands ``(E, V, 2) = [v_cmd, r_cmd]`` to hold over the control period,
        ``Delta s (E, V)`` and the average rates of the laws' states.

        ``yaw_law(x, s_dot, v_cmd) -> (r_cmd, {name: rate})`` is the path follower on the
        prediction's state ``x`` (the Frenet errors, ``delta_s`` and ``state``'s entries);
        ``speed_law(x, c1, s_dot) -> v_cmd`` on the same state (default
        :meth:`speed_commands` of ``x["delta_s"]``). Without a control period (or with one
        substep) the laws are evaluated once; otherwise
        :func:`auv_envs.control.sampled.step_average` averages them along their closed loop
        predicted over the period, ``Delta s`` moving at ``(1 - d c_c1) v_1^d - s'``.
        """
        g = self.path_gains
        delta_s, c1 = self.coordination(inp)
        lead_v = inp.leader_speed_now
        speed = speed_law or (lambda x, c, sd: self.speed_commands(x["delta_s"], c, sd, lead_v))
        ratio = np.where(np.arange(delta_s.shape[1]) == 0, 0.0, 1.0 - self.d * c1)
        leader = np.arange(delta_s.shape[1]) == 0

        def law(x: dict, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
            v = speed(x, c1, sd)
            r, rates = yaw_law(x, sd, v)
            rates["delta_s"] = np.where(leader, 0.0, ratio * self.leader_speed - sd)
            return r, v, rates

        x = {"s_e": inp.s_e, "y_e": inp.y_e, "psi_e": inp.psi_e, "v_t": inp.v_t}
        x.update(state or {}, delta_s=delta_s)
        dt = self.control_period_s
        if dt is None:
            s_dot = g.k1 * inp.s_e + inp.v_t * np.cos(inp.psi_e)
            r, v, rates = law(x, s_dot)
        else:
            r, v, rates = step_average(law, x, inp.curvature, g.k1, g.k3, dt)
        return np.stack([v, r], axis=-1), delta_s, rates

    def kinematic_commands(self, inp: FleetInputs) -> tuple[np.ndarray, np.ndarray]:
        """``(commands (E, V, 2) = [v_cmd, r_cmd], Delta s (E, V))``."""
        kin, delta_s, _ = self._kinematic(inp)
        return kin, delta_s

    def _kinematic(self, inp: FleetInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Kinematic commands, Delta s and the current estimate's rate (None: paper's law)."""
        g = self.path_gains
        curv = inp.curvature
        if self.current_aware is None:

            def law(x: dict, sd: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, dict]:
                r = yaw_rate_command(x["s_e"], x["y_e"], x["psi_e"], x["v_t"], curv, sd, g)
                return r, {}

            kin, delta_s, _ = self.held_commands(inp, law)
            return kin, delta_s, None
        if inp.path_angle is None or inp.current_estimate is None:
            raise ValueError(
                "the current_aware law needs FleetInputs.path_angle and .current_estimate"
            )

        def law(x: dict, sd: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, dict]:
            # the speed loop both models realise (docs/method.md 2.1, 2.3), for delta_c'
            r, rate = current_aware_yaw_rate_command(
                x["s_e"], x["y_e"], x["psi_e"], x["v_t"], curv, sd, x["path_angle"],
                x["estimate"], g, self.current_aware, v_t_dot=g.k3 * (v - x["v_t"]),
            )  # fmt: skip
            return r, {"estimate": rate}

        state = {"path_angle": inp.path_angle, "estimate": inp.current_estimate}
        lead_v = inp.leader_speed_now

        def speeds(x: dict, c1: np.ndarray, sd: np.ndarray) -> np.ndarray:
            return self._current_aware_speeds(x, c1, sd, lead_v)

        kin, delta_s, rates = self.held_commands(inp, law, state, speeds)
        return kin, delta_s, rates["estimate"]

    def _current_aware_speeds(
        self,
        x: dict,
        c1: np.ndarray,
        s_dot: np.ndarray,
        leader_speed: np.ndarray | None = None,
    ) -> np.ndarray:
        """Speed commands (E, V) (m/s) of the ``current_aware`` law (docs/method.md, 8.5);
        ``leader_speed (E,)``: the leader's mission speed now (a mission speed profile), else
        the nominal ``v_1^d``.

        A single vehicle flies ``v_1^d`` (the paper's law). In a formation, with ``z =
        coordination_zone_m`` and ``v_c = clip(turn_speed_mps, v_min, v_max)``:

        * **lane first**: the adaptation term is scaled by ``min(1, (z / |y_e|)^2)``, so a
          follower off its lane does not chase its slot (ahead of it: slowed to v_min and
          carried off by the current; behind it: at v_max across the leader's lane);
        * **off the lane** (``|y_e| > z``, every vehicle, the leader too: the fleet approaches
          at one speed, so that a follower starting beside the leader does not run into it):
          at least ``v_a = max(v_c, min(approach_speed_fraction v_1^d, v_max))``, so that the
          cross current does not carry it while it approaches; a vehicle heading backwards
          along its path
          (``cos psi_e < 0``, the turn-around ahead) slows from ``v_a`` at ``|y_e| >= 5 z``
          to ``v_c`` at ``|y_e| <= 2 z``: its turning circle ``v / r_max`` stays short of the
          neighbouring lane;
        * **speed floor** (every vehicle): never below ``|C_hat| / current_margin`` (at most
          ``v_max``), so that the crab angle ``asin(|C| / v)`` stays below
          ``asin(current_margin)``.

        On the lane (``|y_e| <= z``) with ``|C_hat| <= current_margin v_min`` these are the
        feed-forward (or paper) speed law bit for bit; a single vehicle's always.
        """
        ca, g = self.current_aware, self.path_gains
        delta_s, y, z = x["delta_s"], np.abs(x["y_e"]), ca.coordination_zone_m
        V = delta_s.shape[1]
        weight = np.where(y[:, 1:] <= z, 1.0, (z / np.maximum(y[:, 1:], z)) ** 2)
        v_cmd = speed_command(*self.speeds_from(delta_s, c1, s_dot, leader_speed, weight), g)
        v_turn = min(max(ca.turn_speed_mps, g.v_min), g.v_max)
        fast = np.maximum(v_cmd, max(v_turn, min(ca.approach_speed_fraction * self.leader_speed,
                                                 g.v_max)))  # fmt: skip
        ramp = np.clip((y - 2.0 * z) / (3.0 * z), 0.0, 1.0)
        v_off = np.where(np.cos(x["psi_e"]) < 0.0, v_turn + (fast - v_turn) * ramp, fast)
        c = x["estimate"]
        floor = np.minimum(np.hypot(c[..., 0], c[..., 1]) / ca.current_margin, g.v_max)
        if V == 1:  # a single vehicle flies v_1^d, as in the paper's law
            return v_cmd
        return np.maximum(np.where(y > z, v_off, v_cmd), floor)

    def _to_model(self, inp: FleetInputs, kin: np.ndarray) -> np.ndarray:
        if isinstance(self.model, DynamicModel):
            if inp.body_velocity is None:
                raise ValueError("the dynamic model's inner loop needs body_velocity (u, v, r)")
            bv = inp.body_velocity
            return self.model.inner_loop(
                bv[..., 0], bv[..., 1], bv[..., 2], kin[..., 0], kin[..., 1]
            )
        return self.model.saturate(kin)

    def commands(self, inp: FleetInputs) -> tuple[np.ndarray, np.ndarray]:
        """Commands in the model's own units (E, V, command_dim), and Delta s (E, V)."""
        kin, delta_s, _ = self._kinematic(inp)
        return self._to_model(inp, kin), delta_s

    def commands_and_estimate_rate(
        self, inp: FleetInputs
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """As :meth:`commands`, plus ``C_hat'`` (E, V, 2) (m/s^2) of the current_aware law
        (None for the paper's law); integrate it with
        :func:`auv_envs.control.path_following.integrate_current_estimate`."""
        kin, delta_s, rate = self._kinematic(inp)
        return self._to_model(inp, kin), delta_s, rate
