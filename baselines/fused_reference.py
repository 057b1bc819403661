"""The fused reference of the throughput benchmark: ONE Numba kernel, dynamics + controller only.

Per vehicle and per step the kernel

1. reads the Frenet errors of the vehicle from its state (path look-up at its virtual target, the
   same arithmetic as :func:`auv_envs.core.kernels` ``observe_kernel``);
2. computes the path-following commands inline: the yaw-rate law of
   :func:`auv_envs.control.path_following.yaw_rate_command` (paper eq. 8 corrected, with the
   sinc form of the sin-difference quotient, ``beta' = 0``) and the constant leader speed
   command ``clip(v_1^d, v_min, v_max)`` (``speed_command`` with ``v_d' = 0``), then saturates
   both to the actuator limits (``VehicleModel.saturate``);
3. integrates the vehicle over one step with :func:`auv_envs.core.kernels._step_one` (the
   simulator's own compiled step: RK4, virtual target, heave autopilot).

There is no observation building, no reward, no ocean-current update, no acoustic channel, no
action validation and no Python work per step other than the one kernel call: it is the bound
that a batched environment stepping the same vehicles can approach ("within 2x of").

Only the kinematic vehicle model is supported (the dynamic model needs its inner loop).
"""

from __future__ import annotations

import math

import numpy as np

from auv_envs.control import PathFollowingGains
from auv_envs.core import kernels
from auv_envs.core.config import SimConfig
from auv_envs.core.simulator import Simulator

__all__ = ["FusedReference", "HAVE_NUMBA", "yaw_rate_batch"]

HAVE_NUMBA = kernels.HAVE_NUMBA

#: layout of the gains vector passed to the kernel
G_K1, G_K2, G_THETA_A, G_K_DELTA, G_R_MAX, G_V_MIN, G_V_MAX = range(7)

if HAVE_NUMBA:
    import numba

    _lookup = kernels._lookup
    _speed_beta = kernels._speed_beta
    _wrap = kernels._wrap
    _step_one = kernels._step_one

    @numba.njit(cache=True, nogil=True)
    def yaw_rate_law(s_e, y_e, psi_e, v_t, curvature, s_dot, k2, theta_a, k_delta, r_max):
        """Scalar form of ``auv_envs.control.yaw_rate_command`` (``beta' = 0``)."""
        sgn = -1.0 if v_t < 0.0 else 1.0
        th = math.tanh(k_delta * y_e)
        delta = -sgn * theta_a * th
        ddelta_dy = -sgn * theta_a * k_delta * (1.0 - th * th)
        y_e_dot = -curvature * s_dot * s_e + v_t * math.sin(psi_e)
        delta_dot = ddelta_dy * y_e_dot
        # (sin a - sin b) / (a - b) = cos((a + b)/2) sinc((a - b)/2), np.sinc's convention
        half = 0.5 * (psi_e - delta)
        x = half / math.pi
        if x == 0.0:
            sinc = 1.0
        else:
            px = math.pi * x
            sinc = math.sin(px) / px
        sigma = math.cos(0.5 * (psi_e + delta)) * sinc
        psi_e_dot = delta_dot - y_e * v_t * sigma - k2 * (psi_e - delta)
        r = psi_e_dot + curvature * s_dot
        return min(max(r, -r_max), r_max)

    @numba.njit(cache=True, nogil=True)
    def _yaw_rate_batch(s_e, y_e, psi_e, v_t, curvature, s_dot, k2, theta_a, k_delta, r_max):
        out = np.empty(s_e.size)
        for i in range(s_e.size):
            out[i] = yaw_rate_law(s_e[i], y_e[i], psi_e[i], v_t[i], curvature[i], s_dot[i], k2,
                                  theta_a, k_delta, r_max)  # fmt: skip
        return out

    def _make_fused(parallel: bool):
        loop = numba.prange if parallel else range

        @numba.njit(cache=True, parallel=parallel, nogil=True)
        def fused_step(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds, nsamp,
                       lengths, gains, leader_speed, cmd_low, cmd_high):  # fmt: skip
            E, V = state.shape[0], state.shape[1]
            k1, k2 = gains[G_K1], gains[G_K2]
            theta_a, k_delta, r_max = gains[G_THETA_A], gains[G_K_DELTA], gains[G_R_MAX]
            for e in loop(E):
                for v in range(V):
                    p = pidx[e, v]
                    y = state[e, v]
                    px, py, _, ppsi, pc = _lookup(tab, kmax, ds, nsamp, lengths, p, y[8])
                    vt, beta = _speed_beta(y[4], y[5])
                    cf, sf = math.cos(ppsi), math.sin(ppsi)
                    dx, dy = y[0] - px, y[1] - py
                    s_e = cf * dx + sf * dy
                    y_e = -sf * dx + cf * dy
                    psi_e = _wrap(y[3] + beta - ppsi)
                    s_dot = k1 * s_e + vt * math.cos(psi_e)
                    r = yaw_rate_law(s_e, y_e, psi_e, vt, pc, s_dot, k2, theta_a, k_delta, r_max)
                    speed = min(max(leader_speed, gains[G_V_MIN]), gains[G_V_MAX])
                    c = cmd[e, v]
                    c[0] = min(max(speed, cmd_low[0]), cmd_high[0])
                    c[1] = min(max(r, cmd_low[1]), cmd_high[1])
                    _step_one(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds,
                              nsamp, lengths, e, v)  # fmt: skip

        return fused_step

    fused_step_serial = _make_fused(False)
    fused_step_parallel = _make_fused(True)


def yaw_rate_batch(s_e, y_e, psi_e, v_t, curvature, s_dot, g: PathFollowingGains) -> np.ndarray:
    """The kernel's yaw-rate law on arrays (any common shape), for tests against the NumPy law."""
    if not HAVE_NUMBA:
        raise RuntimeError("the fused reference needs Numba: pip install 'auv_envs[fast]'")
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                   for a in (s_e, y_e, psi_e, v_t, curvature, s_dot)))  # fmt: skip
    flat = [np.ascontiguousarray(a).reshape(-1) for a in arrays]
    out = _yaw_rate_batch(*flat, g.k2, g.theta_a, g.k_delta, g.r_max)
    return out.reshape(arrays[0].shape)


class FusedReference:
    """``num_envs`` scenarios of ``config`` stepped by the fused dynamics + controller kernel.

    The simulator is built (and reset) as usual, for its state, path tables and packed
    parameters; :meth:`step` then makes one kernel call and nothing else. ``last_command``
    holds the commands (physical units) the last step applied, ``(num_envs, n_vehicles, 2)``.
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        num_envs: int = 1,
        gains: PathFollowingGains | None = None,
        parallel: bool | None = None,
        seed: int = 0,
    ):
        if not HAVE_NUMBA:
            raise RuntimeError("the fused reference needs Numba: pip install 'auv_envs[fast]'")
        config = (config or SimConfig()).replace(backend="numba")
        if config.vehicle_model != "kinematic":
            raise ValueError("the fused reference supports the kinematic vehicle model only")
        self.gains = gains or PathFollowingGains(k1=config.virtual_target_gain)
        if self.gains.k1 != config.virtual_target_gain:
            raise ValueError("PathFollowingGains.k1 must equal config.virtual_target_gain")
        self.sim = Simulator(config, num_envs)
        self.sim.reset(seeds=np.arange(num_envs) + seed)
        self.num_envs, self.n_vehicles = self.sim.num_envs, self.sim.n_vehicles
        if parallel is None:
            parallel = self.num_envs * self.n_vehicles >= kernels.PARALLEL_THRESHOLD
        self.parallel = bool(parallel)
        self._kernel = fused_step_parallel if parallel else fused_step_serial
        g = self.gains
        self._gains = np.array([g.k1, g.k2, g.theta_a, g.k_delta, g.r_max, g.v_min, g.v_max])
        self._low = np.ascontiguousarray(self.sim.model.command_low, dtype=float)
        self._high = np.ascontiguousarray(self.sim.model.command_high, dtype=float)
        self.last_command = np.zeros((self.num_envs, self.n_vehicles, 2))
        self._current = np.ascontiguousarray(self.sim.current.velocity())
        self.leader_speed = float(config.leader_speed_mps)

    @property
    def n_vehicles_total(self) -> int:
        return self.num_envs * self.n_vehicles

    def step(self) -> None:
        s, b = self.sim, self.sim.bank
        self._kernel(
            s.state, self.last_command, self._current, s.path_index, s._params, s._code,
            s._integ, s.config.dt_s, s._tables, b.kmax, b.ds, b.n_samples, b.lengths,
            self._gains, self.leader_speed, self._low, self._high,
        )  # fmt: skip
        s._obs = None  # the simulator's cached observables are stale now

    def step_dynamics_only(self) -> None:
        """The simulator's own step kernel alone, under the last commands (no controller, no
        observables): what the dynamics cost by themselves."""
        s, b = self.sim, self.sim.bank
        kernel = kernels.step_parallel if self.parallel else kernels.step_serial
        kernel(
            s.state, self.last_command, self._current, s.path_index, s._params, s._code,
            s._integ, s.config.dt_s, s._tables, b.kmax, b.ds, b.n_samples, b.lengths,
        )  # fmt: skip
        s._obs = None
