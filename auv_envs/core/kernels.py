"""Compiled (Numba) kernels for the simulator's hot path: one fused loop over all vehicles.

The NumPy implementation in :mod:`auv_envs.core.simulator` (vehicle models, path look-up, RK4)
is the reference; these kernels compute the same step and the same observables for every
vehicle independently (so results do not depend on batch composition) in one pass with no
temporaries. They are used when Numba is installed (``pip install auv_envs[fast]``) and
``SimConfig``'s backend allows it; ``tests/test_kernels.py`` checks they agree with the reference
to round-off. Each (env, vehicle) is integrated by RK4 (or Euler) with its command held, in
``nsub`` equal substeps of ``dt / nsub`` (the simulator's ``n_substeps``); every RK4 stage reads
the path (position, tangent, depth reference and depth slope, the cubic Hermite depth interpolant
of :class:`~auv_envs.core.geometry.PathBank`) at its own virtual target; after each substep
the heading is wrapped, the virtual target clamped to its path's end, and a vehicle above the
sea surface held on it (``z = 0``, ``w = max(w, 0)``), as in the reference. The step kernels
record, when given a ``track`` array, every vehicle's position and virtual-target arc length at
the start of each substep (``Simulator.track``, read by the swept safety checks).

Model codes: 0 kinematic, 1 dynamic (full actuation), 2 dynamic underactuated (commands
``[tau_u, delta_r]``, the rudder's lift as sway force and yaw moment). Parameter vector layout:
see :func:`pack_params`.
"""

from __future__ import annotations

import math

import numpy as np

try:  # Numba is optional
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised on machines without numba
    numba = None
    HAVE_NUMBA = False

from auv_envs.core import state as st
from auv_envs.core.vehicles import DynamicModel, KinematicModel, UnderactuatedModel, VehicleModel

#: indices into the parameter vector
P_K1, P_KSPEED = 0, 1
P_MU, P_MV, P_MR, P_MUV = 2, 3, 4, 5
P_XU, P_XUU, P_YV, P_YVV, P_NR, P_NRR = 6, 7, 8, 9, 10, 11
P_MW, P_ZW, P_ZWW, P_TWMAX, P_WN = 12, 13, 14, 15, 16
#: hull and fin lift (Y_uv, Y_ur, N_uv, N_ur) and the rudder's (Y_uudr, N_uudr)
P_YUV, P_YUR, P_NUV, P_NUR, P_YDR, P_NDR = 17, 18, 19, 20, 21, 22
N_PARAMS = 23

#: columns of the observables array written by :func:`observe`
OBS_FIELDS = (
    "v_t", "beta", "course", "s_e", "y_e", "psi_e", "depth_error", "s_dot", "curvature",
    "path_heading", "sigma", "target_x", "target_y", "target_z",
)  # fmt: skip


def pack_params(model: VehicleModel, virtual_target_gain: float) -> np.ndarray:
    """The kernel's flat parameter vector for ``model`` (see the P_* indices)."""
    p = np.zeros(N_PARAMS)
    p[P_K1] = virtual_target_gain
    if isinstance(model, KinematicModel):
        p[P_KSPEED] = model.params.speed_response_rate_hz
    elif isinstance(model, DynamicModel):
        d = model.params
        p[P_MU], p[P_MV], p[P_MR], p[P_MUV] = d.m_u, d.m_v, d.m_r, d.m_uv
        p[P_XU], p[P_XUU], p[P_YV] = d.X_u_kg_s, d.X_uu_kg_m, d.Y_v_kg_s
        p[P_YVV], p[P_NR], p[P_NRR] = d.Y_vv_kg_m, d.N_r_kg_m2_s, d.N_rr_kg_m2
        p[P_YUV], p[P_YUR], p[P_NUV], p[P_NUR] = d.Y_uv_kg_m, d.Y_ur_kg, d.N_uv_kg, d.N_ur_kg_m
        p[P_YDR], p[P_NDR] = d.Y_uudr_kg_m, d.N_uudr_kg
    else:  # pragma: no cover
        raise TypeError(f"no kernel for vehicle model {type(model).__name__}")
    h = model.heave
    p[P_MW], p[P_ZW], p[P_ZWW] = h.m_w, h.Z_w_kg_s, h.Z_ww_kg_m
    p[P_TWMAX], p[P_WN] = h.max_tau_w_N, h.natural_frequency_rad_s
    return p


def model_code(model: VehicleModel) -> int:
    """0 kinematic, 1 dynamic (full actuation), 2 dynamic underactuated."""
    if isinstance(model, UnderactuatedModel):
        return 2
    return 1 if isinstance(model, DynamicModel) else 0


if HAVE_NUMBA:
    _jit = numba.njit(cache=True, fastmath=False, nogil=True)
    #: the step's helpers, inlined into their callers by Numba (``inline="always"``): the same
    #: operations in the same order (so the same values bit for bit), without a call per
    #: vehicle and RK4 stage, whose argument passing cost more than the stage's arithmetic
    _inline = numba.njit(cache=True, fastmath=False, nogil=True, inline="always")

    @_inline
    def _depth(tab, i0, t, h):
        """Depth z (m) and slope dz/ds of the cubic Hermite depth interpolant at the fraction t
        of the cell starting at flat sample i0 (length h): PathBank._depth_at's arithmetic."""
        z0 = tab[2, i0]
        dz = tab[2, i0 + 1] - z0
        d = dz / h
        a0 = tab[7, i0] - d
        a1 = tab[7, i0 + 1] - d
        t2 = t * t
        t3 = t2 * t
        z = z0 + t * dz + (t3 - 2.0 * t2 + t) * h * a0 + (t3 - t2) * h * a1
        slope = d + (3.0 * t2 - 4.0 * t + 1.0) * a0 + (3.0 * t2 - 2.0 * t) * a1
        return z, slope

    @_inline
    def _cell_xy(tab, kmax, ds, nsamp, lengths, p, s):
        """The cell of path ``p`` at ``s`` (clamped to the path) and the Hermite x, y there (the
        arithmetic of PathBank.lookup) -> ``(sc, length, h, t, i0, x, y)``."""
        length = lengths[p]
        sc = min(max(s, 0.0), length)
        h = ds[p]
        u = sc / h
        k = min(int(u), nsamp[p] - 2)
        t = u - k
        i0 = p * kmax + k
        i1 = i0 + 1
        t2 = t * t
        t3 = t2 * t
        h00 = 2 * t3 - 3 * t2 + 1
        h10 = (t3 - 2 * t2 + t) * h
        h01 = -2 * t3 + 3 * t2
        h11 = (t3 - t2) * h
        x = h00 * tab[0, i0] + h10 * tab[5, i0] + h01 * tab[0, i1] + h11 * tab[5, i1]
        y = h00 * tab[1, i0] + h10 * tab[6, i0] + h01 * tab[1, i1] + h11 * tab[6, i1]
        return sc, length, h, t, i0, x, y

    @_inline
    def _lookup(tab, kmax, ds, nsamp, lengths, p, s):
        """Path look-up (same arithmetic as PathBank.lookup) -> (x, y, z, psi, c)."""
        sc, _length, h, t, i0, x, y = _cell_xy(tab, kmax, ds, nsamp, lengths, p, s)
        i1 = i0 + 1
        z = _depth(tab, i0, t, h)[0]
        psi = tab[3, i0] + t * (tab[3, i1] - tab[3, i0])
        c = tab[4, i0] + t * (tab[4, i1] - tab[4, i0])
        extra = s - sc
        if extra != 0.0:
            x = x + extra * math.cos(psi)
            y = y + extra * math.sin(psi)
            c = 0.0
        return x, y, z, psi, c

    @_inline
    def _depth_slope(tab, kmax, ds, nsamp, lengths, p, s):
        """dz/ds of the path (same arithmetic as PathBank.depth_slope: the derivative of the
        depth interpolant of _lookup); 0 beyond its ends."""
        length = lengths[p]
        if s < 0.0 or s > length:
            return 0.0
        h = ds[p]
        u = min(max(s, 0.0), length) / h
        k = min(int(u), nsamp[p] - 2)
        return _depth(tab, p * kmax + k, u - k, h)[1]

    @_inline
    def _lookup_slope(tab, kmax, ds, nsamp, lengths, p, s):
        """``(x, y, z, psi, dz/ds)`` of path ``p`` at ``s``: :func:`_lookup`'s x, y, z, psi and
        :func:`_depth_slope`'s slope from one cell look-up (within the path both compute the
        cell of ``min(max(s, 0), length) / ds`` and call :func:`_depth` with the same arguments,
        so the values are theirs bit for bit; beyond the ends the slope is 0, as theirs)."""
        sc, length, h, t, i0, x, y = _cell_xy(tab, kmax, ds, nsamp, lengths, p, s)
        i1 = i0 + 1
        z, slope = _depth(tab, i0, t, h)
        psi = tab[3, i0] + t * (tab[3, i1] - tab[3, i0])
        extra = s - sc
        if extra != 0.0:
            x = x + extra * math.cos(psi)
            y = y + extra * math.sin(psi)
        if s < 0.0 or s > length:
            slope = 0.0
        return x, y, z, psi, slope

    @_inline
    def _wrap(a):
        return (a + math.pi) % (2.0 * math.pi) - math.pi

    @_inline
    def _speed_beta(u, v):
        if v == 0.0:  # kinematic model: no sideslip (same values as the general formula)
            return u, 0.0
        sgn = -1.0 if u < 0.0 else 1.0
        return sgn * math.hypot(u, v), sgn * math.atan2(v, abs(u))

    @_inline
    def _rhs(y, cmd, cx, cy, prm, code, tab, kmax, ds, nsamp, lengths, p):
        """State derivative as a 9-tuple (same equations as the NumPy models). The path is read
        at this evaluation's own virtual target ``s_arc``: position and tangent for ``s'``, depth
        ``z_ref(s)`` for the depth autopilot and slope ``dz/ds(s)`` for its feed-forward of the
        reference depth rate ``dz/ds * s'``."""
        x0, x1, z, psi, u, v, r, w, s_arc = y
        c, s = math.cos(psi), math.sin(psi)
        if code == 0:
            du = prm[P_KSPEED] * (cmd[0] - u)
            dv = 0.0
            dr = 0.0
        else:
            fu = (prm[P_XU] + prm[P_XUU] * abs(u)) * u
            fv = (prm[P_YV] + prm[P_YVV] * abs(v)) * v
            fr = (prm[P_NR] + prm[P_NRR] * abs(r)) * r
            lv = (prm[P_YUV] * v + prm[P_YUR] * r) * u  # hull and fin lift
            lr = (prm[P_NUV] * v + prm[P_NUR] * r) * u
            if code == 2:  # rudder only: its lift is the sway force and the yaw moment
                fin = u * u * cmd[1]
                tv, tr = prm[P_YDR] * fin, prm[P_NDR] * fin
            else:
                tv, tr = cmd[1], cmd[2]
            du = (cmd[0] + prm[P_MV] * v * r + fu) / prm[P_MU]
            dv = (tv + (-prm[P_MU] * u * r) + fv + lv) / prm[P_MV]
            dr = (tr + prm[P_MUV] * u * v + fr + lr) / prm[P_MR]
        px, py, zref, ppsi, zslope = _lookup_slope(tab, kmax, ds, nsamp, lengths, p, s_arc)
        cf, sf = math.cos(ppsi), math.sin(ppsi)
        s_e = cf * (x0 - px) + sf * (x1 - py)
        vx = u * c - v * s  # velocity through the water, = v_t (cos psi_W, sin psi_W)
        vy = u * s + v * c
        s_dot = prm[P_K1] * s_e + (vx * cf + vy * sf)  # s' = k1 s_e + v_t cos psi_e
        wn, mw = prm[P_WN], prm[P_MW]
        fw = (prm[P_ZW] + prm[P_ZWW] * abs(w)) * w
        w_err = w if zslope == 0.0 else w - zslope * s_dot  # reference depth rate fed forward
        tau = mw * (-(wn**2) * (z - zref) - 2.0 * wn * w_err) - fw
        tmax = prm[P_TWMAX]
        tau = min(max(tau, -tmax), tmax)
        return (vx + cx, vy + cy, w, r, du, dv, dr, (tau + fw) / mw, s_dot)

    @_inline
    def _axpy(y, a, k):
        return (
            y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4],
            y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7], y[8] + a * k[8],
        )  # fmt: skip

    @_inline
    def _rk4_sum(y, h, k1, k2, k3, k4):
        """``y + h (k1 + 2 k2 + 2 k3 + k4)`` per component (h = dt / 6), as the reference."""
        return (
            y[0] + h * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            y[1] + h * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            y[2] + h * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            y[3] + h * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            y[4] + h * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            y[5] + h * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            y[6] + h * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            y[7] + h * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            y[8] + h * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
        )

    @_inline
    def _finish(y, length):
        """Wrap psi, clamp s to the path's end, hold a vehicle above the surface on it."""
        z, w = y[2], y[7]
        if z < 0.0:
            z = 0.0
            w = max(w, 0.0)
        return (y[0], y[1], z, _wrap(y[3]), y[4], y[5], y[6], w, min(y[8], length))

    @_inline
    def _substep(y0, c, cx, cy, prm, code, integ, dt, tab, kmax, ds, nsamp, lengths, p):
        """One substep of length dt from y0 (a 9-tuple) under the held command c; every stage
        reads the depth reference and slope at its own virtual target (in ``_rhs``)."""
        k1 = _rhs(y0, c, cx, cy, prm, code, tab, kmax, ds, nsamp, lengths, p)
        if integ == 0:
            return _finish(_axpy(y0, dt, k1), lengths[p])
        k2 = _rhs(_axpy(y0, 0.5 * dt, k1), c, cx, cy, prm, code, tab, kmax, ds, nsamp, lengths,
                  p)  # fmt: skip
        k3 = _rhs(_axpy(y0, 0.5 * dt, k2), c, cx, cy, prm, code, tab, kmax, ds, nsamp, lengths,
                  p)  # fmt: skip
        k4 = _rhs(_axpy(y0, dt, k3), c, cx, cy, prm, code, tab, kmax, ds, nsamp, lengths, p)
        return _finish(_rk4_sum(y0, dt / 6.0, k1, k2, k3, k4), lengths[p])

    @_inline
    def _step_one(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds, nsamp,
                  lengths, e, v, nsub=1, track=None):  # fmt: skip
        """Step vehicle (e, v) by dt in nsub substeps (nsub last, defaulting to 1 for callers
        of the earlier signature such as baselines.fused_reference). ``track`` (optional,
        ``(E, V, nsub, 4)``): receives x, y, z and s at the start of every substep (the swept
        safety checks of ``auv_envs.tasks``; ``Simulator.track``)."""
        p = pidx[e, v]
        row = state[e, v]
        c = cmd[e, v]
        if code == 0:  # the kinematic model's yaw rate is its command; no sway
            row[6] = c[1]
            row[5] = 0.0
        y = (row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8])
        cx, cy = current[e, 0], current[e, 1]
        h = dt / nsub
        for k in range(nsub):
            if track is not None:
                tr = track[e, v, k]
                tr[0], tr[1], tr[2], tr[3] = y[0], y[1], y[2], y[8]
            y = _substep(y, c, cx, cy, prm, code, integ, h, tab, kmax, ds, nsamp, lengths, p)
        for i in range(9):
            row[i] = y[i]

    def _make_step(parallel: bool):
        loop = numba.prange if parallel else range

        @numba.njit(cache=True, parallel=parallel, nogil=True)
        def step_kernel(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds, nsamp,
                        lengths, nsub=1, track=None):  # fmt: skip
            """Step every vehicle by dt in nsub equal substeps (the simulator's n_substeps);
            ``track`` (optional ``(E, V, nsub, 4)``) receives x, y, z, s at every substep's
            start (see :func:`_step_one`)."""
            E, V = state.shape[0], state.shape[1]
            for e in loop(E):
                for v in range(V):
                    _step_one(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds,
                              nsamp, lengths, e, v, nsub, track)  # fmt: skip

        return step_kernel

    def _make_observe(parallel: bool):
        loop = numba.prange if parallel else range

        @numba.njit(cache=True, parallel=parallel, nogil=True)
        def observe_kernel(state, pidx, lat, psi_start, pipe_idx, k1, tab, kmax, ds, nsamp,
                           lengths, out):  # fmt: skip
            E, V = state.shape[0], state.shape[1]
            for e in loop(E):
                for v in range(V):
                    p = pidx[e, v]
                    y = state[e, v]
                    px, py, pz, ppsi, pc = _lookup(tab, kmax, ds, nsamp, lengths, p, y[8])
                    vt, beta = _speed_beta(y[4], y[5])
                    course = y[3] + beta
                    cf, sf = math.cos(ppsi), math.sin(ppsi)
                    dx, dy = y[0] - px, y[1] - py
                    s_e = cf * dx + sf * dy
                    psi_e = _wrap(course - ppsi)
                    o = out[e, v]
                    o[0], o[1], o[2] = vt, beta, course
                    o[3], o[4], o[5] = s_e, -sf * dx + cf * dy, psi_e
                    o[6] = y[2] - pz
                    o[7] = k1 * s_e + vt * math.cos(psi_e)
                    o[8], o[9] = pc, ppsi
                    o[10] = y[8] + lat[v] * (ppsi - psi_start[pipe_idx[e]])
                    o[11], o[12], o[13] = px, py, pz

        return observe_kernel

    @_jit
    def closest_arc_length_kernel(tab, kmax, ds, nsamp, lengths, pidx, q, stride, out):
        """``PathBank.closest_arc_length`` (the same arithmetic): for each point ``q[i]`` (x, y)
        the arc length of path ``pidx[i]`` closest to it, clamped to the path, into ``out``:
        the best sample of a grid of every ``stride``-th one, then 8 Newton iterations on
        ``T . (q - P(s)) = 0`` with steps bounded by the grid spacing."""
        for i in range(pidx.shape[0]):
            p = pidx[i]
            qx, qy = q[i, 0], q[i, 1]
            best, best_g = math.inf, 0
            for g in range(0, kmax, stride):
                dx = qx - tab[0, p * kmax + g]
                dy = qy - tab[1, p * kmax + g]
                d2 = dx * dx + dy * dy
                if d2 < best:
                    best, best_g = d2, g
            s = min(best_g * ds[p], lengths[p])
            lim = stride * ds[p]
            for _ in range(8):
                x, y, _z, psi, c = _lookup(tab, kmax, ds, nsamp, lengths, p, s)
                dx, dy = qx - x, qy - y
                cp, sp = math.cos(psi), math.sin(psi)
                se = cp * dx + sp * dy
                ye = -sp * dx + cp * dy
                denom = max(1.0 - c * ye, 0.1)
                step = min(max(se / denom, -lim), lim)
                s = min(max(s + step, 0.0), lengths[p])
            out[i] = s

    @_jit
    def lookup_kernel(tab, kmax, ds, nsamp, lengths, pidx, s, out):
        """``PathBank.lookup`` (the same arithmetic) of points ``i``: path ``pidx[i]`` at arc
        length ``s[i]`` (m) into ``out[:, i]`` = x, y, z (m), psi (rad), curvature (1/m)."""
        for i in range(pidx.shape[0]):
            x, y, z, psi, c = _lookup(tab, kmax, ds, nsamp, lengths, pidx[i], s[i])
            out[0, i], out[1, i], out[2, i], out[3, i], out[4, i] = x, y, z, psi, c

    step_serial = _make_step(False)
    step_parallel = _make_step(True)
    observe_serial = _make_observe(False)
    observe_parallel = _make_observe(True)

#: batches with at least this many vehicles use the multi-threaded kernels: measured on a
#: 2-core machine (docs/throughput.md, "Threads"), two threads against one run a vector env's
#: step 1.5-1.7x faster from 1024 vehicles up (1.25-1.3x at 256-512, where a busy second core
#: costs more than that), and one thread on the threaded path costs within 10 % of serial
PARALLEL_THRESHOLD = 1024
#: envs per block of the threaded task kernels (``auv_envs.tasks.kernels``, the coverage
#: update): each thread takes whole blocks, one call of the row function per block (a call per
#: env, with its dozens of array arguments, cost more than the env's arithmetic)
BLOCK_ENVS = 32


def lookup(bank, tables: np.ndarray, path_index: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``bank.lookup(path_index, s)`` by :func:`lookup_kernel` (``tables``: ``pack_tables(bank)``):
    an array ``(5, *s.shape)`` of x, y, z (m), psi (rad) and curvature (1/m), the same values."""
    shape = np.broadcast_shapes(np.shape(path_index), np.shape(s))
    p = np.ascontiguousarray(np.broadcast_to(path_index, shape), dtype=np.intp).reshape(-1)
    q = np.ascontiguousarray(np.broadcast_to(s, shape), dtype=np.float64).reshape(-1)
    out = np.empty((5, p.shape[0]))
    lookup_kernel(tables, bank.kmax, bank.ds, bank.n_samples, bank.lengths, p, q, out)
    return out.reshape((5, *shape))


def pack_tables(bank) -> np.ndarray:
    """(8, n_paths * kmax) table rows x, y, z, psi, c, cos psi, sin psi, dz/ds (the depth
    slopes at the samples, :func:`~auv_envs.core.geometry.depth_node_slopes`) of a PathBank."""
    return np.ascontiguousarray(
        np.stack([bank._x, bank._y, bank._z, bank._psi, bank._c, bank._cos, bank._sin, bank._dz])
    )


__all__ = [
    "BLOCK_ENVS",
    "HAVE_NUMBA",
    "OBS_FIELDS",
    "PARALLEL_THRESHOLD",
    "pack_params",
    "pack_tables",
]
_ = st  # the state layout documented in auv_envs.core.state is the one hard-coded above
