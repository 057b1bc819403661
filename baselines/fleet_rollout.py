"""Roll the analytic fleet controller out on the batched simulator and record what the paper plots.

This is the paper reproduction's engine: the controller reads the simulator's observables
directly (with continuous, lossless reception of s_1, as the paper assumes). The environments
(`auv_envs.envs`) run the same :class:`auv_envs.control.FleetController` through their
observations instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_envs.control import CoordinationGains, PathFollowingGains
from auv_envs.control.fleet_controller import FleetController, FleetInputs
from auv_envs.core import state as st
from auv_envs.core.config import SimConfig, vehicle_names
from auv_envs.core.simulator import Simulator

#: per-vehicle series recorded at every step, in this order
SERIES = (
    "x", "y", "z", "psi", "u", "v", "r", "s",
    "s_e", "y_e", "psi_e", "depth_error", "v_t", "speed_cmd", "yaw_rate_cmd", "delta_s",
)  # fmt: skip


@dataclass
class Trajectory:
    """Recorded rollout of one environment: ``data[name]`` is (n_steps, n_vehicles)."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    vehicle_names: tuple[str, ...]
    config: SimConfig

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]


def make_controller(
    sim: Simulator,
    path_gains: PathFollowingGains | None = None,
    coord_gains: CoordinationGains | None = None,
) -> FleetController:
    cfg = sim.config
    return FleetController(
        sim.pipelines[0],
        cfg.lateral_offsets_m,
        cfg.along_track_offsets_m,
        cfg.leader_speed_mps,
        sim.model,
        path_gains,
        coord_gains,
        virtual_target_gain=cfg.virtual_target_gain,
    )


def rollout(
    config: SimConfig,
    duration_s: float,
    path_gains: PathFollowingGains | None = None,
    coord_gains: CoordinationGains | None = None,
    seed: int = 0,
) -> Trajectory:
    """Simulate one scenario under the fleet controller for ``duration_s`` and record it."""
    if len(config.pipeline_specs) != 1:
        raise ValueError("rollout needs a single pipeline (config.pipelines must be None)")
    sim = Simulator(config, num_envs=1)
    sim.reset(seeds=np.array([seed]))
    ctl = make_controller(sim, path_gains, coord_gains)
    n = int(round(duration_s / config.dt_s))
    V = config.n_vehicles
    rec = {name: np.empty((n + 1, V)) for name in SERIES}
    t = np.arange(n + 1) * config.dt_s
    for k in range(n + 1):
        o = sim.observables()
        y = sim.state[0]
        inp = FleetInputs(
            o.s_e, o.y_e, o.psi_e, o.v_t, o.curvature, sim.state[..., st.S], o.sigma[:, 0],
            sim.state[..., st.U : st.R + 1],
        )  # fmt: skip
        cmd, delta_s = ctl.commands(inp)
        kin, _ = ctl.kinematic_commands(inp)
        for name, idx in (("x", st.X), ("y", st.Y), ("z", st.Z), ("psi", st.PSI), ("u", st.U),
                          ("v", st.V), ("r", st.R), ("s", st.S)):  # fmt: skip
            rec[name][k] = y[:, idx]
        rec["s_e"][k], rec["y_e"][k], rec["psi_e"][k] = o.s_e[0], o.y_e[0], o.psi_e[0]
        rec["depth_error"][k], rec["v_t"][k] = o.depth_error[0], o.v_t[0]
        rec["speed_cmd"][k], rec["yaw_rate_cmd"][k] = kin[0, :, 0], kin[0, :, 1]
        rec["delta_s"][k] = delta_s[0]
        if k < n:
            sim.step(cmd)
    return Trajectory(t, rec, vehicle_names(V), config)


#: default settling thresholds: |s_e|, |y_e| (m), |psi_e| (rad), |Delta s| (m). 0.02 m for Delta s
#: lies below the paper law's residual on the paper pipeline's last bend (pi d c_c v_1 / (2 k_v)
#: = 0.073 m at d = 7 m, R = 50 m, k_v = 3), so that residual does not count as settled.
SETTLING_DEFAULTS = {"path_error_m": 0.05, "heading_error_rad": 0.05, "delta_s_m": 0.02}


def settling_time(
    traj: Trajectory, path_error_m: float, heading_error_rad: float, delta_s_m: float
) -> float | None:
    """First time (s) from which every vehicle's |s_e|, |y_e| <= path_error_m (m), |psi_e| <=
    heading_error_rad (rad) and every follower's |Delta s| <= delta_s_m (m) hold until the end;
    ``None`` when they do not hold at the end (not settled).
    """
    for name, value in (("path_error_m", path_error_m), ("heading_error_rad", heading_error_rad),
                        ("delta_s_m", delta_s_m)):  # fmt: skip
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"settling.{name} must be a finite number > 0, got {value!r}")
    ok = _path_settled(traj, path_error_m, heading_error_rad) & (
        np.abs(traj["delta_s"]) <= delta_s_m
    ).all(axis=1)
    return _first_time_for_good(traj.t, ok)


def path_settling_time(
    traj: Trajectory, path_error_m: float, heading_error_rad: float, **_ignored: float
) -> float | None:
    """As :func:`settling_time` with the path errors only (Delta s not considered)."""
    return _first_time_for_good(traj.t, _path_settled(traj, path_error_m, heading_error_rad))


def _path_settled(traj: Trajectory, path_error_m: float, heading_error_rad: float) -> np.ndarray:
    return (
        (np.abs(traj["s_e"]) <= path_error_m)
        & (np.abs(traj["y_e"]) <= path_error_m)
        & (np.abs(traj["psi_e"]) <= heading_error_rad)
    ).all(axis=1)


def _first_time_for_good(t: np.ndarray, ok: np.ndarray) -> float | None:
    """First time from which ``ok`` holds until the end; None if it does not hold at the end."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[bad[-1] + 1]) if bad.size else 0.0


def min_separation_m(traj: Trajectory) -> float:
    """Smallest 3-D distance between any two vehicles over the run (m); inf for one vehicle."""
    q = np.stack([traj["x"], traj["y"], traj["z"]], axis=-1)  # (T, V, 3)
    V = q.shape[1]
    gaps = [np.linalg.norm(q[:, i] - q[:, j], axis=-1).min() for i in range(V)
            for j in range(i + 1, V)]  # fmt: skip
    return float(min(gaps)) if gaps else float("inf")


LAST_WINDOW_S = 50.0  #: the steady-state window of the paper metrics (s)


def steady_state_metrics(traj: Trajectory, settling: dict) -> dict:
    """The reproduction's figures of merit (SI units; per vehicle by name).

    Over the last 50 s: the largest |errors|, the leader's speed range. Over the whole run:
    the settling time (``None`` when not settled, see :func:`settling_time`) and that of the
    path errors alone (``path_settling_time_s``), the initial
    distance of each vehicle to its virtual target ``hypot(s_e(0), y_e(0))`` (the target
    starts at the path point closest to the vehicle, so this is the distance to the path), the
    smallest depth (m, positive down: < 0 is above the sea surface) and the smallest distance
    between two vehicles.
    """
    last = traj.t >= traj.t[-1] - LAST_WINDOW_S + 1e-9
    names = traj.vehicle_names

    def per_vehicle(series: str, followers_only: bool = False) -> dict[str, float]:
        a = np.abs(traj[series][last]).max(axis=0)
        return {n: float(a[i]) for i, n in enumerate(names) if not (followers_only and i == 0)}

    v_lead = traj["v_t"][last, 0]
    t_settle = settling_time(traj, **settling)
    d0 = np.hypot(traj["s_e"][0], traj["y_e"][0])
    sep = min_separation_m(traj)
    return {
        "max_abs_cross_track_last_50s_m": per_vehicle("y_e"),
        "max_abs_along_track_last_50s_m": per_vehicle("s_e"),
        "max_abs_heading_error_last_50s_rad": per_vehicle("psi_e"),
        "max_abs_depth_error_last_50s_m": per_vehicle("depth_error"),
        "max_abs_delta_s_last_50s_m": per_vehicle("delta_s", followers_only=True),
        "leader_speed_range_last_50s_mps": [float(v_lead.min()), float(v_lead.max())],
        "leader_speed_max_rel_error_last_50s": float(
            np.abs(v_lead / traj.config.leader_speed_mps - 1.0).max()
        ),
        "settled": t_settle is not None,
        "settling_time_s": t_settle,
        "path_settling_time_s": path_settling_time(traj, **settling),
        "initial_distance_to_path_m": {n: float(d0[i]) for i, n in enumerate(names)},
        "min_depth_m": float(traj["z"].min()),
        "min_separation_m": sep if np.isfinite(sep) else None,  # None: a single vehicle
    }
