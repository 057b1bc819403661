"""Compiled (Numba) versions of the task layer's per-step work, used when Numba is installed.

Same arithmetic, in the same order, as the NumPy code they replace (kept as the reference and
the fallback): :meth:`auv_envs.tasks.observations.ObservationLayout.build` and
:meth:`auv_envs.tasks.observations.PathSampler.at`. Each env is computed independently, so a
batch still equals N single envs bit for bit. ``tests/test_task_kernels.py`` checks agreement.
"""

from __future__ import annotations

import math

import numpy as np

# the same batch threshold and block size as the simulator kernels
from auv_envs.core.kernels import BLOCK_ENVS, PARALLEL_THRESHOLD  # noqa: F401

try:
    import numba
except ImportError:  # pragma: no cover - numba is optional
    numba = None

HAVE_NUMBA = numba is not None

#: the serial kernels' block: the whole batch
_ONE_BLOCK = 1 << 40

if HAVE_NUMBA:
    _jit = numba.njit(cache=True, nogil=True)
    #: helpers inlined into their callers by Numba (a call per vehicle with many arrays costs
    #: more than their work): the same operations in the same order, so the same values
    _inline = numba.njit(cache=True, nogil=True, inline="always")

    @_inline
    def _linear(table, lengths, ds, nsamp, kmax, p, s):
        """Linear look-up (PathSampler.at's arithmetic) of path ``p`` at ``s``: (x, y, z, psi, c);
        beyond the ends straight along the end tangent with zero curvature."""
        sc = min(max(s, 0.0), lengths[p])
        u = sc / ds[p]
        k = min(int(u), nsamp[p] - 2)
        t = u - k
        i0 = p * kmax + k
        x = table[i0, 0] + t * (table[i0 + 1, 0] - table[i0, 0])
        y = table[i0, 1] + t * (table[i0 + 1, 1] - table[i0, 1])
        z = table[i0, 2] + t * (table[i0 + 1, 2] - table[i0, 2])
        psi = table[i0, 3] + t * (table[i0 + 1, 3] - table[i0, 3])
        c = table[i0, 4] + t * (table[i0 + 1, 4] - table[i0, 4])
        extra = s - sc
        if extra != 0.0:
            x += extra * math.cos(psi)
            y += extra * math.sin(psi)
            c = 0.0
        return x, y, z, psi, c

    @_jit
    def sample_linear(table, lengths, ds, nsamp, kmax, pidx, s, out):
        """Linear look-up of (x, y, z, psi, c) for flat ``pidx``/``s`` into ``out (n, 5)``."""
        for i in range(s.shape[0]):
            r = _linear(table, lengths, ds, nsamp, kmax, pidx[i], s[i])
            for j in range(5):
                out[i, j] = r[j]

    @_jit
    def _own_rows(e0, e1, state, ob, table, lengths, ds, nsamp, kmax, pidx, preview,
                  leader_speed, inv, low, high, out):  # fmt: skip
        """Own part of the observation of env rows ``e0 .. e1 - 1`` (see
        :func:`own_observation`)."""
        V = state.shape[1]
        P = preview.shape[0]
        for i in range(e0 * V, e1 * V):
            e, v = i // V, i % V
            y = state[e, v]
            o = ob[e, v]
            p = pidx[e, v]
            s = y[8]
            col = out[e, v]
            psi_e = o[5]
            col[0], col[1] = o[3], o[4]
            col[2], col[3], col[4] = math.sin(psi_e), math.cos(psi_e), psi_e
            col[5], col[6], col[7], col[8] = o[6], y[4], y[5], y[6]
            col[9], col[10] = o[0] - leader_speed, o[8]
            for j in range(P):
                col[11 + j] = _linear(table, lengths, ds, nsamp, kmax, p, s + preview[j])[4]
            n = 11 + P
            col[n] = o[7]
            col[n + 1] = s / lengths[p]
            col[n + 2] = s
            col[n + 3] = math.sin(y[3])
            col[n + 4] = math.cos(y[3])
            col[n + 5] = y[2]
            for j in range(n + 6):
                col[j] = min(max(col[j] * inv[j], low[j]), high[j])

    @_jit
    def prepare_actions(act, centre, half, low, high, a_out, cmd_out):
        """Normalised actions ``act (E, V, A)`` clipped into [-1, 1] (``a_out``) and their
        saturated physical commands ``cmd_out (E, V, C)``: ``clip(centre + a * half, low,
        high)`` (the arithmetic of check_actions, np.clip, ActionMap.to_command and
        VehicleModel.saturate). Returns -1, or the flat index of the first non-finite action
        (then the outputs are incomplete)."""
        E, V, A = act.shape
        C = cmd_out.shape[2]
        for e in range(E):
            for v in range(V):
                for k in range(A):
                    x = act[e, v, k]
                    if not math.isfinite(x):
                        return (e * V + v) * A + k
                    a_out[e, v, k] = min(max(x, -1.0), 1.0)
                for k in range(C):
                    c = centre[k] + a_out[e, v, k] * half[k]
                    cmd_out[e, v, k] = min(max(c, low[k]), high[k])
        return -1

    def _make_own(parallel: bool):
        loop = numba.prange if parallel else range
        block = BLOCK_ENVS if parallel else _ONE_BLOCK

        @numba.njit(cache=True, parallel=parallel, nogil=True)
        def own_kernel(state, ob, table, lengths, ds, nsamp, kmax, pidx, preview, leader_speed,
                       inv, low, high, out):  # fmt: skip
            """Own part of the observation; ``ob`` is the simulator's observables buffer
            (kernels.OBS_FIELDS order), ``out`` (E, V, D) receives columns 0 .. own_dim-1."""
            E = state.shape[0]
            for b in loop((E + block - 1) // block):
                e0 = b * block
                _own_rows(e0, min(E, e0 + block), state, ob, table, lengths, ds, nsamp, kmax,
                          pidx, preview, leader_speed, inv, low, high, out)  # fmt: skip

        return own_kernel

    own_observation = _make_own(False)
    own_observation_parallel = _make_own(True)

    @_jit
    def _shared_rows(e0, e1, last_rx, last_value, time_s, others, message_scale, age_scale,
                     age_bound, lane, start, out):  # fmt: skip
        """Shared part of the observation of env rows ``e0 .. e1 - 1`` (see
        :func:`shared_observation`)."""
        V = out.shape[1]
        K = others.shape[1]
        for e in range(e0, e1):
            te = time_s[e]
            age_never = min(max(te / age_scale, 0.0), age_bound)  # no information yet: age t
            for i in range(V):
                col = out[e, i]
                for k in range(K):
                    j = others[i, k]
                    rx = last_rx[e, j, i]
                    c = start + 3 * k
                    if rx == -np.inf:  # never received since the episode began
                        col[c] = 0.0
                        col[c + 1] = age_never
                        col[c + 2] = 1.0
                    else:
                        col[c] = min(max(last_value[e, j, i] / message_scale, -1.0), 1.0)
                        col[c + 1] = min(max((te - rx) / age_scale, 0.0), age_bound)
                        col[c + 2] = 0.0
                col[start + 3 * K] = lane[i, 0]
                col[start + 3 * K + 1] = lane[i, 1]

    def _make_shared(parallel: bool):
        loop = numba.prange if parallel else range
        block = BLOCK_ENVS if parallel else _ONE_BLOCK

        @numba.njit(cache=True, parallel=parallel, nogil=True)
        def shared_kernel(last_rx, last_value, time_s, others, message_scale, age_scale,
                          age_bound, lane, start, out):  # fmt: skip
            """Shared part: per other agent (value, age, never) then the lane, from column
            start."""
            E = out.shape[0]
            for b in loop((E + block - 1) // block):
                e0 = b * block
                _shared_rows(e0, min(E, e0 + block), last_rx, last_value, time_s, others,
                             message_scale, age_scale, age_bound, lane, start, out)  # fmt: skip

        return shared_kernel

    shared_observation = _make_shared(False)
    shared_observation_parallel = _make_shared(True)

    @_jit
    def lead_observation(last_rx, last_value, time_s, timeout_s, message_scale, age_scale,
                         age_bound, index_scale, relative, lane, start, out):  # fmt: skip
        """Shared part of ``observed_senders="lead"`` from column ``start``: the block (value,
        age, never) of the vehicle each receiver coordinates with by the takeover rule (the
        lowest-numbered vehicle below it not missing for ``timeout_s``, the leader's age
        counted from the start; a follower never heard from counts as alive), then
        ``lead_self``, ``lead_index``, the relative lane ``relative[i, lead]`` and the own lane;
        a receiver that leads itself holds an empty block (0, the time since the start, 1)."""
        E, V = out.shape[0], out.shape[1]
        for e in range(E):
            t = time_s[e]
            for i in range(V):
                lead = i
                for k in range(i):
                    rx = last_rx[e, k, i]
                    never = rx == -np.inf
                    ref = 0.0 if never else rx
                    age = min(max((t - ref) / age_scale, 0.0), age_bound) * age_scale
                    if age < timeout_s or (never and k > 0):
                        lead = k
                        break
                col = out[e, i]
                rx = last_rx[e, lead, i]
                if lead == i or rx == -np.inf:  # nothing (since the start): its age is t
                    col[start] = 0.0
                    col[start + 1] = min(max(t / age_scale, 0.0), age_bound)
                    col[start + 2] = 1.0
                else:
                    col[start] = min(max(last_value[e, lead, i] / message_scale, -1.0), 1.0)
                    col[start + 1] = min(max((t - rx) / age_scale, 0.0), age_bound)
                    col[start + 2] = 0.0
                col[start + 3] = 1.0 if lead == i else 0.0
                col[start + 4] = lead / index_scale
                col[start + 5] = relative[i, lead, 0]
                col[start + 6] = relative[i, lead, 1]
                col[start + 7] = lane[i, 0]
                col[start + 8] = lane[i, 1]

    @_jit
    def formation(sigma1, pipe_idx, state, l0, d, alt, psi0, table, lengths, ds, nsamp, kmax,
                  delta, dist, slot, leader, skip):  # fmt: skip
        """Delta s, slot distance and slot position of every vehicle about its env's leading
        vehicle ``leader[e]`` (whose pipeline arc length is ``sigma1[e]``), except the leader and
        the vehicles with ``skip[e, v]`` (see tasks.formation)."""
        E, V = state.shape[0], state.shape[1]
        for e in range(E):
            p = pipe_idx[e]
            lead = leader[e]
            for v in range(V):
                if v == lead or skip[e, v]:
                    continue
                sigma = sigma1[e] - (l0[v] - l0[lead])
                x, y, z, psi, _ = _linear(table, lengths, ds, nsamp, kmax, p, sigma)
                g = sigma - d[v] * (psi - psi0[p])
                delta[e, v] = g - state[e, v, 8]
                sx = x - d[v] * math.sin(psi)
                sy = y + d[v] * math.cos(psi)
                sz = z - alt[v]
                slot[e, v, 0], slot[e, v, 1], slot[e, v, 2] = sx, sy, sz
                dx, dy, dz = state[e, v, 0] - sx, state[e, v, 1] - sy, state[e, v, 2] - sz
                dist[e, v] = math.sqrt(dx * dx + dy * dy + dz * dz)


#: the reward terms the compiled kernel computes, by code (``terms`` columns follow
#: ``term_names`` through ``codes``); the order of :meth:`auv_envs.tasks.base.BaseTask._rewards`
TERM_CODES = (
    "cross_track", "along_track", "heading", "depth", "speed", "control_effort", "progress",
    "failure", "formation", "slot", "bits", "separation",
)  # fmt: skip

if HAVE_NUMBA:

    @_inline
    def _pipe_z(tab, kmax, ds, nsamp, lengths, p, s):
        """Depth of pipeline ``p`` at ``s``: PathBank.lookup's cubic Hermite z arithmetic
        (``PathBank._depth_at``, ``core.kernels._depth``) on the core table rows (z in row 2,
        the sample slopes dz/ds in row 7)."""
        sc = min(max(s, 0.0), lengths[p])
        h = ds[p]
        u = sc / h
        k = min(int(u), nsamp[p] - 2)
        t = u - k
        i0 = p * kmax + k
        z0 = tab[2, i0]
        dz = tab[2, i0 + 1] - z0
        d = dz / h
        a0 = tab[7, i0] - d
        a1 = tab[7, i0 + 1] - d
        t2 = t * t
        t3 = t2 * t
        return z0 + t * dz + (t3 - 2.0 * t2 + t) * h * a0 + (t3 - t2) * h * a1

    @_inline
    def _boundary_frame(x, y, s, vtab, vkmax, vds, vnsamp, vlengths, p, d, psi0, slope):
        """``(sigma, lateral)`` of the track point at ``(x, y)`` with target arc length ``s`` on
        vehicle path ``p`` of lane offset ``d`` (``auv_envs.tasks.swept._boundary_frame``)."""
        sc = min(max(s, 0.0), vlengths[p])
        u = sc / vds[p]
        k = min(int(u), vnsamp[p] - 2)
        t = u - k
        i0 = p * vkmax + k
        i1 = i0 + 1
        psi = vtab[3, i0] + t * (vtab[3, i1] - vtab[3, i0])
        sigma = s + d * (psi - psi0)
        if slope == 0.0:
            return sigma, d
        px = vtab[0, i0] + t * (vtab[0, i1] - vtab[0, i0])
        py = vtab[1, i0] + t * (vtab[1, i1] - vtab[1, i0])
        cf = vtab[5, i0] + t * (vtab[5, i1] - vtab[5, i0])
        sf = vtab[6, i0] + t * (vtab[6, i1] - vtab[6, i0])
        extra = s - sc
        if extra != 0.0:
            px = px + extra * cf
            py = py + extra * sf
        return sigma, d + (-sf * (x - px) + cf * (y - py))

    @_inline
    def _segment_min(ptab, pkmax, pds, pnsamp, p, sa, za, la, sb, zb, lb, slope):
        """Least altitude at pipeline ``p``'s table samples strictly between ``sa`` and ``sb``
        (``auv_envs.tasks.swept._segment_min``); inf where none."""
        lo, hi = min(sa, sb), max(sa, sb)
        ds, n = pds[p], pnsamp[p]
        j = int(lo / ds) + 1 if lo >= 0.0 else 0
        best = math.inf
        while j < n:
            sj = j * ds
            if sj >= hi:
                break
            if sj > lo:
                t = (sj - sa) / (sb - sa)
                zt = za + t * (zb - za)
                zp = ptab[2, p * pkmax + j]
                seabed = zp + (la + t * (lb - la)) * slope if slope != 0.0 else zp
                best = min(best, seabed - zt)
            j += 1
        return best

    @_inline
    def _swept_altitude(e, v, track, vtab, vkmax, vds, vnsamp, vlengths, vpidx, psi0, ptab,
                        pkmax, pds, pnsamp, plengths, p, level, d, slope, s_end, z_end,
                        l_end):  # fmt: skip
        """Least altitude of vehicle (e, v) over the last step, its end left to the caller
        (``auv_envs.tasks.swept.swept_altitude``); ``level``: pipeline ``p`` lies at one depth
        (the altitude is then linear along a segment: no table sample to check)."""
        nsub = track.shape[2]
        pv = vpidx[e, v]
        sa, la = _boundary_frame(track[e, v, 0, 0], track[e, v, 0, 1], track[e, v, 0, 3], vtab,
                                 vkmax, vds, vnsamp, vlengths, pv, d, psi0, slope)  # fmt: skip
        za = track[e, v, 0, 2]
        zp = _pipe_z(ptab, pkmax, pds, pnsamp, plengths, p, sa)
        best = (zp + la * slope if slope != 0.0 else zp) - za  # the step's start
        for k in range(1, nsub + 1):
            if k < nsub:
                sb, lb = _boundary_frame(track[e, v, k, 0], track[e, v, k, 1], track[e, v, k, 3],
                                         vtab, vkmax, vds, vnsamp, vlengths, pv, d, psi0,
                                         slope)  # fmt: skip
                zb = track[e, v, k, 2]
            else:
                sb, zb, lb = s_end, z_end, l_end
            if not level:
                best = min(best, _segment_min(ptab, pkmax, pds, pnsamp, p, sa, za, la, sb, zb,
                                              lb, slope))  # fmt: skip
            if k < nsub:
                zp = _pipe_z(ptab, pkmax, pds, pnsamp, plengths, p, sb)
                seabed = zp + lb * slope if slope != 0.0 else zp
                best = min(best, seabed - zb)
            sa, za, la = sb, zb, lb
        return best

    @_inline
    def _swept_pair(track, e, v, r, end_v, end_r):
        """Least distance of vehicles v and r over the last step, its end left to the caller
        (``auv_envs.tasks.swept.swept_separation``)."""
        nsub = track.shape[2]
        ax = track[e, v, 0, 0] - track[e, r, 0, 0]
        ay = track[e, v, 0, 1] - track[e, r, 0, 1]
        az = track[e, v, 0, 2] - track[e, r, 0, 2]
        best = math.sqrt((ax * ax + ay * ay) + az * az)  # the step's start
        for k in range(1, nsub + 1):
            if k < nsub:
                bx = track[e, v, k, 0] - track[e, r, k, 0]
                by = track[e, v, k, 1] - track[e, r, k, 1]
                bz = track[e, v, k, 2] - track[e, r, k, 2]
                best = min(best, math.sqrt((bx * bx + by * by) + bz * bz))
            else:
                bx, by, bz = end_v[0] - end_r[0], end_v[1] - end_r[1], end_v[2] - end_r[2]
            cx, cy, cz = bx - ax, by - ay, bz - az
            cc = (cx * cx + cy * cy) + cz * cz
            if cc > 0.0:
                t = -((ax * cx + ay * cy) + az * cz) / cc
                if t > 0.0 and t < 1.0:
                    mx, my, mz = ax + t * cx, ay + t * cy, az + t * cz
                    best = min(best, math.sqrt((mx * mx + my * my) + mz * mz))
            ax, ay, az = bx, by, bz
        return best

    @_inline
    def _separation(e, state, track, has_prev, scratch, fout):
        """Least distance of every vehicle of env ``e`` to any other into ``fout[1, e]``: at
        the end of the step, and with ``has_prev`` swept over it (``_swept_pair``). The same
        values as every pair's ``min(end, swept)`` (a minimum does not depend on its order;
        ``sqrt`` is correctly rounded, so the root of the least square is the least root),
        with a pair's swept check skipped where it cannot lower either vehicle's minimum: its
        relative position moves along a path no longer than the two vehicles' own paths
        (``travel``), so over the step it stays at least ``end - travel_v - travel_r`` away.
        The skip asks that bound to exceed the larger of the two minima so far by a relative
        margin of 1e-9 (the rounding of these sums and of the swept check is some 1e-16 of
        the distances and paths involved), so a skipped check would have changed nothing.
        ``scratch (V + 1, V)``: row ``V`` the paths, rows ``v < V`` the squared end distances
        of the pairs ``(v, r > v)``."""
        V = state.shape[1]
        for v in range(V):
            fout[1, e, v] = math.inf
        for v in range(V):
            x, y, z = state[e, v, 0], state[e, v, 1], state[e, v, 2]
            mv = fout[1, e, v]
            for r in range(v + 1, V):
                dx = x - state[e, r, 0]
                dy = y - state[e, r, 1]
                dz = z - state[e, r, 2]
                d2 = (dx * dx + dz * dz) + dy * dy  # the order of NumPy's einsum over x, y, z
                scratch[v, r] = d2
                if d2 < mv:
                    mv = d2
                if d2 < fout[1, e, r]:
                    fout[1, e, r] = d2
            fout[1, e, v] = math.sqrt(mv)
        if not has_prev:
            return
        nsub = track.shape[2]
        for v in range(V):
            length = 0.0
            for k in range(nsub):
                if k + 1 < nsub:
                    x1, y1, z1 = track[e, v, k + 1, 0], track[e, v, k + 1, 1], track[e, v, k + 1, 2]
                else:
                    x1, y1, z1 = state[e, v, 0], state[e, v, 1], state[e, v, 2]
                dx, dy, dz = x1 - track[e, v, k, 0], y1 - track[e, v, k, 1], z1 - track[e, v, k, 2]
                length += math.sqrt((dx * dx + dy * dy) + dz * dz)
            scratch[V, v] = length
        for v in range(V):
            mv, tv = fout[1, e, v], scratch[V, v]
            for r in range(v + 1, V):
                reach = (max(mv, fout[1, e, r]) + (tv + scratch[V, r])) * (1.0 + 1e-9)
                d2 = scratch[v, r]
                if d2 * (1.0 - 1e-9) > reach * reach:
                    continue  # stays farther than both minima all step
                dd = min(math.sqrt(d2), _swept_pair(track, e, v, r, state[e, v], state[e, r]))
                if dd < mv:
                    mv = dd
                if dd < fout[1, e, r]:
                    fout[1, e, r] = dd
            fout[1, e, v] = mv

    @_jit
    def _terms_rows(e0, e1, ob, state, cos_e, ptab, pkmax, pds, pnsamp, plengths, pipe_idx, lat,
                   slope, coll_d, near_d, span, lost_d, v_lead, prog_scale, s_prev, has_prev,
                   track, vtab, vkmax, vds, vnsamp, vlengths, vpidx, psi0, plevel, act, ncmd,
                   bits, bits_scale, delta, slot_dist, codes, terms, fout, bout):  # fmt: skip
        """Safety, failure and reward terms of env rows ``e0 .. e1 - 1`` (BaseTask._rewards'
        arithmetic); with ``has_prev`` (after a step) the safety checks swept over the step."""
        V = state.shape[1]
        scratch = np.empty((V + 1, V))  # _separation's
        for e in range(e0, e1):
            p = pipe_idx[e]
            if V > 1:  # each pair once (the distance is symmetric bit for bit)
                _separation(e, state, track, has_prev, scratch, fout)
            for v in range(V):
                o = ob[e, v]
                y = state[e, v]
                z = _pipe_z(ptab, pkmax, pds, pnsamp, plengths, p, o[10])
                lateral = lat[v] + o[4]
                seabed = z + lateral * slope if slope != 0.0 else z
                alt = seabed - y[2]
                if has_prev:
                    alt = min(alt, _swept_altitude(e, v, track, vtab, vkmax, vds, vnsamp, vlengths,
                                                   vpidx, psi0[p], ptab, pkmax, pds, pnsamp,
                                                   plengths, p, plevel[p], lat[v], slope, o[10],
                                                   y[2], lateral))  # fmt: skip
                grounded = alt <= 0.0
                sep = fout[1, e, v] if V > 1 else math.inf
                coll = sep < coll_d if V > 1 else False
                dist = math.hypot(o[3], o[4])
                lost = dist > lost_d
                failed = lost or grounded or coll
                acc = 0.0
                for k in range(ncmd):
                    m = act[e, v, k]
                    acc += m * m
                for j in range(codes.shape[0]):
                    c = codes[j]
                    if c == 0:
                        val = -abs(o[4])
                    elif c == 1:
                        val = -abs(o[3])
                    elif c == 2:
                        val = cos_e[e, v] - 1.0
                    elif c == 3:
                        val = -abs(o[6])
                    elif c == 4:
                        val = -abs(o[0] - v_lead / (1.0 + lat[v] * o[8]))
                    elif c == 5:
                        val = -(acc / ncmd)
                    elif c == 6:
                        val = min((y[8] - s_prev[e, v]) * prog_scale, 1.0) if has_prev else 0.0
                    elif c == 7:
                        val = -1.0 if failed else -0.0
                    elif c == 8:
                        val = -abs(delta[e, v])
                    elif c == 9:
                        val = -slot_dist[e, v]
                    elif c == 10:
                        val = -bits[e, v] / bits_scale
                    else:
                        val = -min(max((near_d - sep) / span, 0.0), 1.0)
                    terms[e, v, j] = val
                fout[0, e, v] = alt
                fout[1, e, v] = sep
                fout[2, e, v] = dist
                bout[0, e, v] = grounded
                bout[1, e, v] = coll
                bout[2, e, v] = lost
                bout[3, e, v] = failed

    def _make_terms(parallel: bool):
        loop = numba.prange if parallel else range
        block = BLOCK_ENVS if parallel else _ONE_BLOCK

        @numba.njit(cache=True, parallel=parallel, nogil=True)
        def terms_kernel(ob, state, cos_e, ptab, pkmax, pds, pnsamp, plengths, pipe_idx, lat,
                         slope, coll_d, near_d, span, lost_d, v_lead, prog_scale, s_prev,
                         has_prev, track, vtab, vkmax, vds, vnsamp, vlengths, vpidx, psi0,
                         plevel, act, ncmd, bits, bits_scale, delta, slot_dist, codes, terms,
                         fout, bout):  # fmt: skip
            """Per (env, vehicle): the reward terms (columns by ``codes``, TERM_CODES) into
            ``terms (E, V, T)``; altitude, min separation, distance to target into ``fout
            (3, E, V)``; grounded, collision, lost, failed into ``bout (4, E, V)``. With
            ``has_prev`` (after a step) altitude and separation are the least over the step
            (``auv_envs.tasks.swept``) from ``track`` (``Simulator.track``) and the vehicle
            paths' core tables ``vtab`` (``vpidx``: each vehicle's path, ``psi0``: each
            pipeline's start heading, ``plevel``: whether it lies at one depth)."""
            E = state.shape[0]
            for b in loop((E + block - 1) // block):
                e0 = b * block
                _terms_rows(e0, min(E, e0 + block), ob, state, cos_e, ptab, pkmax, pds, pnsamp,
                            plengths, pipe_idx, lat, slope, coll_d, near_d, span, lost_d, v_lead,
                            prog_scale, s_prev, has_prev, track, vtab, vkmax, vds, vnsamp,
                            vlengths, vpidx, psi0, plevel, act, ncmd, bits, bits_scale, delta,
                            slot_dist, codes, terms, fout, bout)  # fmt: skip

        return terms_kernel

    terms_serial = _make_terms(False)
    terms_parallel = _make_terms(True)
