"""The compiled step of the acoustic channel: the same semantics as
:meth:`auv_envs.core.channel.AcousticChannel.step`'s NumPy path, in place (Numba; without
it ``_channel_kernel`` is None and the NumPy path runs). Airtime mode has no compiled step.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba as _numba
except ImportError:  # pragma: no cover - numba is optional
    _numba = None

_channel_kernel = None
_NO_DRAWS = np.empty((0, 0, 0, 1))  # the draws of loss model "none"
if _numba is not None:

    @_numba.njit(cache=True, nogil=True)
    def _deliver_env(ei, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount):
        V = pv.shape[1]
        for s in range(V):
            for r in range(V):
                if parr[ei, s, r] <= t_end:
                    lv[ei, s, r] = pv[ei, s, r]
                    lrx[ei, s, r] = parr[ei, s, r]
                    ltx[ei, s, r] = ptx[ei, s, r]
                    parr[ei, s, r] = np.inf
                    delivered[ei, s, r] = True
                    dcount[ei, s, r] += 1

    @_numba.njit(cache=True, nogil=True)
    def _ge_survives(ei, s, r, draws, prm, ge_state):
        """Advance the Gilbert-Elliott chain of link (ei, s, r) by one message; not lost?"""
        st = ge_state[ei, s, r]
        u = draws[ei, s, r, 0]
        if st < 0:
            bad = u < prm[15]
        elif st == 0:
            bad = u < prm[11]
        else:
            bad = not (u < prm[12])
        ge_state[ei, s, r] = 1 if bad else 0
        return not (draws[ei, s, r, 1] < (prm[14] if bad else prm[13]))

    @_numba.njit(cache=True, nogil=True)
    def _channel_kernel_impl(t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                             dropped, sent_count, dropped_count, bits_total, pv, ptx, parr, lv,
                             lrx, ltx, delivered, dcount, lost, overwritten, ge_state,
                             dark_lost):  # fmt: skip
        bw, cap, bits, rtol = prm[0], prm[1], prm[2], prm[3]
        c_sound, delay_on, p_loss = prm[4], prm[5], prm[6]
        sl_minus_nl, alpha, thr, width = prm[7], prm[8], prm[9], prm[10]
        dark_start, dark_end = prm[16], prm[17]
        dark_on = dark_end > dark_start
        E, V = tokens.shape[0], tokens.shape[1]
        for ei in range(E):
            t_end = t[ei] + dt
            for s in range(V):
                tokens[ei, s] = min(tokens[ei, s] + bw * dt, cap)
                for r in range(V):
                    delivered[ei, s, r] = False
            _deliver_env(ei, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount)
            for s in range(V):
                afford = tokens[ei, s] >= bits * (1.0 - rtol)
                sent = tx[ei, s] and afford
                if sent:
                    tokens[ei, s] = max(tokens[ei, s] - bits, 0.0)
                bits_sent[ei, s] = bits if sent else 0.0
                dropped[ei, s] = tx[ei, s] and not afford
                sent_count[ei, s] += 1 if sent else 0
                dropped_count[ei, s] += 1 if dropped[ei, s] else 0
                bits_total[ei, s] += bits_sent[ei, s]
                if not sent:
                    continue
                for r in range(V):
                    if r == s:
                        continue
                    dx = pos[ei, s, 0] - pos[ei, r, 0]
                    dy = pos[ei, s, 1] - pos[ei, r, 1]
                    dz = pos[ei, s, 2] - pos[ei, r, 2]
                    rng_m = math.sqrt(dx * dx + dy * dy + dz * dz)
                    arrival = t[ei] + rng_m / c_sound if delay_on != 0.0 else t[ei]
                    ok = True
                    if code == 3:
                        ok = _ge_survives(ei, s, r, draws, prm, ge_state)
                    elif code != 0:
                        if code == 1:
                            p_ok = 1.0 - p_loss
                        else:
                            tl = 20.0 * math.log10(max(rng_m, 1.0)) + alpha * rng_m / 1000.0
                            z = (sl_minus_nl - tl - thr) / width
                            p_ok = 0.5 * (1.0 + math.tanh(0.5 * z))
                        ok = draws[ei, s, r, 0] < p_ok
                    if dark_on and arrival >= dark_start and arrival < dark_end:
                        dark_lost[ei, s, r] += 1
                        continue
                    if not ok:
                        lost[ei, s, r] += 1
                        continue
                    if math.isfinite(parr[ei, s, r]):
                        overwritten[ei, s, r] += 1
                    pv[ei, s, r] = decoded[ei, s]
                    ptx[ei, s, r] = t[ei]
                    parr[ei, s, r] = arrival
            _deliver_env(ei, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount)

    _channel_kernel = _channel_kernel_impl
