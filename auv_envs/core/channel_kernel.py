"""The compiled steps of the acoustic channel: the same semantics as
:meth:`auv_envs.core.channel.AcousticChannel.step`'s NumPy path, bit for bit, in place (Numba;
without it ``_channel_kernel`` and ``_airtime_kernel`` are None and the NumPy path runs).

``_channel_kernel`` is the instantaneous link (one pending slot per link;
``_channel_kernel_parallel`` the same with the envs over the Numba threads); ``_airtime_kernel``
the airtime mode (packets occupy the medium: one transmitter, half duplex, collisions, the
in-flight queue of ``INFLIGHT_DEPTH`` packets per link). Both take the same arguments (the
airtime kernel ignores the pending slot) plus, for the airtime kernel, ``air``: the tuple of
:meth:`AcousticChannel.airtime_state`. The random draws and the quantisation are made by the
caller before the step (``AcousticChannel.kernel_inputs``), so the random streams stay those of
the NumPy path; the TDMA schedule too (``AcousticChannel._schedule``).
"""

from __future__ import annotations

import math

import numpy as np

from auv_envs.core.kernels import BLOCK_ENVS

try:
    import numba as _numba
except ImportError:  # pragma: no cover - numba is optional
    _numba = None

_channel_kernel = _channel_kernel_parallel = _airtime_kernel = None
_NO_DRAWS = np.empty((0, 0, 0, 1))  # the draws of loss model "none"
#: the fates of a link's packet (:func:`_link_fate`)
FATE_OK, FATE_LOST, FATE_DARK = 0, 1, 2
#: the SNR sum's order of operations (:func:`_link_fate`'s ``snr_order``): the paper link's
#: ``(sl_minus_nl - tl - thr)`` (``channel.py``'s NumPy step) and the airtime mode's
#: ``(sl - tl - nl - thr)`` (``channel_links.snr_db``); each is its reference's order, so the
#: kernels match them bit for bit (floating-point sums depend on the order)
SNR_PAPER, SNR_AIRTIME = 0, 1

if _numba is not None:

    @_numba.njit(cache=True, nogil=True, inline="always")
    def _deliver_link(ei, s, r, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount):
        """Deliver link (ei, s, r)'s pending message if it arrives by ``t_end``."""
        if parr[ei, s, r] <= t_end:
            lv[ei, s, r] = pv[ei, s, r]
            lrx[ei, s, r] = parr[ei, s, r]
            ltx[ei, s, r] = ptx[ei, s, r]
            parr[ei, s, r] = np.inf
            delivered[ei, s, r] = True
            dcount[ei, s, r] += 1

    @_numba.njit(cache=True, nogil=True, inline="always")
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

    @_numba.njit(cache=True, nogil=True, inline="always")
    def _link_fate(ei, s, r, pos, t0, code, prm, draws, ge_state, snr_order, sl, nl, tail,
                   dark_on, dark_start, dark_end):  # fmt: skip
        """The shared part of a packet on link (ei, s, r) sent at ``t0``: its range, arrival
        and whether it survives the loss model and the blackout. Returns ``(arrival, fate)``:
        ``arrival = t0 + range / c_sound`` (``t0`` without delay), and the fate
        :data:`FATE_DARK` (the time ``arrival + tail`` lies in ``[dark_start, dark_end)``),
        :data:`FATE_LOST` (the loss model dropped it) or :data:`FATE_OK`. The loss model
        (``code``: 0 none, 1 Bernoulli ``1 - prm[6]``, 2 SNR, 3 Gilbert-Elliott) is applied
        first, so a Gilbert-Elliott chain advances even for a packet lost to the blackout, as
        in the NumPy steps. SNR (``code`` 2): ``tl = 20 log10(max(range, 1)) + alpha range /
        1000`` and ``z = (sl - tl - thr) / width`` (``snr_order`` :data:`SNR_PAPER`, ``sl``
        then being SL - NL) or ``z = (sl - tl - nl - thr) / width`` (:data:`SNR_AIRTIME`),
        ``p_ok = (1 + tanh(z / 2)) / 2``."""
        c_sound, delay_on = prm[4], prm[5]
        dx = pos[ei, s, 0] - pos[ei, r, 0]
        dy = pos[ei, s, 1] - pos[ei, r, 1]
        dz = pos[ei, s, 2] - pos[ei, r, 2]
        rng_m = math.sqrt(dx * dx + dy * dy + dz * dz)
        arrival = t0 + rng_m / c_sound if delay_on != 0.0 else t0
        ok = True
        if code == 3:
            ok = _ge_survives(ei, s, r, draws, prm, ge_state)
        elif code != 0:
            if code == 1:
                p_ok = 1.0 - prm[6]
            else:
                alpha, thr, width = prm[8], prm[9], prm[10]
                tl = 20.0 * math.log10(max(rng_m, 1.0)) + alpha * rng_m / 1000.0
                if snr_order == SNR_PAPER:
                    z = (sl - tl - thr) / width
                else:
                    z = (sl - tl - nl - thr) / width
                p_ok = 0.5 * (1.0 + math.tanh(0.5 * z))
            ok = draws[ei, s, r, 0] < p_ok
        at = arrival + tail
        if dark_on and at >= dark_start and at < dark_end:
            return arrival, FATE_DARK
        return arrival, FATE_OK if ok else FATE_LOST

    @_numba.njit(cache=True, nogil=True, inline="always")
    def _channel_env(ei, t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent, dropped,
                     sent_count, dropped_count, bits_total, pv, ptx, parr, lv, lrx, ltx,
                     delivered, dcount, lost, overwritten, ge_state, dark_lost):  # fmt: skip
        """The instantaneous link's step of env ``ei`` (``AcousticChannel.step``'s NumPy path):
        link by link, the pending message delivered if it arrives by ``t + dt``, then the new
        one (its sender's budget settled first) written and delivered if it arrives by then.
        Each link's state depends on that link and its sender only, so this order gives the
        reference's values (which delivers every link, then writes every new message, then
        delivers again)."""
        bw, cap, bits, rtol = prm[0], prm[1], prm[2], prm[3]
        sl_minus_nl = prm[7]
        dark_start, dark_end = prm[16], prm[17]
        dark_on = dark_end > dark_start
        V = tokens.shape[1]
        te = t[ei]
        t_end = te + dt
        for s in range(V):
            tokens[ei, s] = min(tokens[ei, s] + bw * dt, cap)
            afford = tokens[ei, s] >= bits * (1.0 - rtol)
            sent = tx[ei, s] and afford
            if sent:
                tokens[ei, s] = max(tokens[ei, s] - bits, 0.0)
            bits_sent[ei, s] = bits if sent else 0.0
            dropped[ei, s] = tx[ei, s] and not afford
            sent_count[ei, s] += 1 if sent else 0
            dropped_count[ei, s] += 1 if dropped[ei, s] else 0
            bits_total[ei, s] += bits_sent[ei, s]
            value = decoded[ei, s]
            for r in range(V):
                # the pending message delivered, the new one written, it delivered
                delivered[ei, s, r] = False
                _deliver_link(ei, s, r, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount)
                if not sent or r == s:
                    continue
                arrival, fate = _link_fate(ei, s, r, pos, te, code, prm, draws, ge_state,
                                           SNR_PAPER, sl_minus_nl, 0.0, 0.0, dark_on,
                                           dark_start, dark_end)  # fmt: skip
                if fate == FATE_DARK:
                    dark_lost[ei, s, r] += 1
                    continue
                if fate == FATE_LOST:
                    lost[ei, s, r] += 1
                    continue
                if math.isfinite(parr[ei, s, r]):
                    overwritten[ei, s, r] += 1
                pv[ei, s, r] = value
                ptx[ei, s, r] = te
                parr[ei, s, r] = arrival
                _deliver_link(ei, s, r, t_end, pv, ptx, parr, lv, lrx, ltx, delivered, dcount)

    @_numba.njit(cache=True, nogil=True)
    def _channel_kernel_impl(t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                             dropped, sent_count, dropped_count, bits_total, pv, ptx, parr, lv,
                             lrx, ltx, delivered, dcount, lost, overwritten, ge_state,
                             dark_lost):  # fmt: skip
        """The instantaneous link's step of every env (:func:`_channel_env`), in place."""
        for ei in range(tokens.shape[0]):
            _channel_env(ei, t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                         dropped, sent_count, dropped_count, bits_total, pv, ptx, parr, lv, lrx,
                         ltx, delivered, dcount, lost, overwritten, ge_state,
                         dark_lost)  # fmt: skip

    @_numba.njit(cache=True, nogil=True, parallel=True)
    def _channel_kernel_parallel(t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                                 dropped, sent_count, dropped_count, bits_total, pv, ptx, parr,
                                 lv, lrx, ltx, delivered, dcount, lost, overwritten, ge_state,
                                 dark_lost):  # fmt: skip
        """:func:`_channel_kernel_impl` with the envs (independent of each other) spread over
        the Numba threads in blocks of ``BLOCK_ENVS``: the same values."""
        E = tokens.shape[0]
        for b in _numba.prange((E + BLOCK_ENVS - 1) // BLOCK_ENVS):
            for ei in range(b * BLOCK_ENVS, min(E, (b + 1) * BLOCK_ENVS)):
                _channel_env(ei, t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                             dropped, sent_count, dropped_count, bits_total, pv, ptx, parr, lv,
                             lrx, ltx, delivered, dcount, lost, overwritten, ge_state,
                             dark_lost)  # fmt: skip

    _channel_kernel = _channel_kernel_impl

    @_numba.njit(cache=True, nogil=True)
    def _airtime_kernel_impl(t, dt, pos, tx, decoded, draws, code, prm, tokens, bits_sent,
                             dropped, sent_count, dropped_count, bits_total, pv, ptx, parr, lv,
                             lrx, ltx, delivered, dcount, lost, overwritten, ge_state, dark_lost,
                             air):  # fmt: skip
        """``AcousticChannel._step_airtime``, env by env in its order: refill, the busy
        transmitters, the budget, the new packets' air intervals, half duplex on the packets
        already in flight, the new packets in flight (loss model, blackout, half duplex, the
        queue), collisions, delivery of the packets ended by ``t + dt``."""
        (_, aprm, busy_now, busy_count, tx_start, tx_end, collided, hd_lost, iv, itx, irs, ire,
         iocc, idec) = air  # fmt: skip
        bw, cap, bits, rtol = prm[0], prm[1], prm[2], prm[3]
        dark_start, dark_end = prm[16], prm[17]
        dark_on = dark_end > dark_start
        airtime, eps, half_duplex, collisions = aprm[0], aprm[1], aprm[2] != 0.0, aprm[3] != 0.0
        sl, nl = aprm[4], aprm[5]
        E, V, K = tokens.shape[0], tokens.shape[1], iv.shape[3]
        for ei in range(E):
            te = t[ei]
            # refill, the one transmitter, the budget, the new packets' intervals on the air
            for s in range(V):
                tokens[ei, s] = min(tokens[ei, s] + bw * dt, cap)
                for r in range(V):
                    delivered[ei, s, r] = False
                busy = te < tx_end[ei, s] - eps
                busy_now[ei, s] = tx[ei, s] and busy
                busy_count[ei, s] += 1 if busy_now[ei, s] else 0
                want = tx[ei, s] and not busy
                afford = tokens[ei, s] >= bits * (1.0 - rtol)
                sent = want and afford
                if sent:
                    tokens[ei, s] = max(tokens[ei, s] - bits, 0.0)
                bits_sent[ei, s] = bits if sent else 0.0
                dropped[ei, s] = want and not afford
                sent_count[ei, s] += 1 if sent else 0
                dropped_count[ei, s] += 1 if dropped[ei, s] else 0
                bits_total[ei, s] += bits_sent[ei, s]
                if sent:
                    tx_start[ei, s] = te
                    tx_end[ei, s] = te + airtime
            # half duplex: a receiver that starts a packet loses those in flight overlapping it
            if half_duplex:
                for r in range(V):
                    if bits_sent[ei, r] == 0.0:  # r started no packet now
                        continue
                    for s in range(V):
                        for k in range(K):
                            if (iocc[ei, s, r, k] and idec[ei, s, r, k]
                                    and irs[ei, s, r, k] < tx_end[ei, r] - eps
                                    and ire[ei, s, r, k] > tx_start[ei, r] + eps):  # fmt: skip
                                hd_lost[ei, s, r] += 1
                                idec[ei, s, r, k] = False
            # the new packets in flight on every link that survives the loss model
            for s in range(V):
                if bits_sent[ei, s] == 0.0:  # s started no packet now
                    continue
                for r in range(V):
                    if r == s:
                        continue
                    rx_start, fate = _link_fate(ei, s, r, pos, te, code, prm, draws, ge_state,
                                                SNR_AIRTIME, sl, nl, airtime, dark_on,
                                                dark_start, dark_end)  # fmt: skip
                    rx_end = rx_start + airtime
                    if fate == FATE_DARK:
                        dark_lost[ei, s, r] += 1
                        continue
                    if fate == FATE_LOST:
                        lost[ei, s, r] += 1
                        continue
                    decodable = True
                    if half_duplex and (tx_start[ei, r] < rx_end - eps
                                        and tx_end[ei, r] > rx_start + eps):  # fmt: skip
                        hd_lost[ei, s, r] += 1
                        decodable = False
                    # the queue: the first free place, else the oldest packet (evicted)
                    slot = -1
                    for k in range(K):
                        if not iocc[ei, s, r, k]:
                            slot = k
                            break
                    if slot < 0:
                        slot, oldest = 0, np.inf
                        for k in range(K):
                            if ire[ei, s, r, k] < oldest:
                                slot, oldest = k, ire[ei, s, r, k]
                        if idec[ei, s, r, slot]:
                            overwritten[ei, s, r] += 1
                    iv[ei, s, r, slot] = decoded[ei, s]
                    itx[ei, s, r, slot] = te
                    irs[ei, s, r, slot] = rx_start
                    ire[ei, s, r, slot] = rx_end
                    iocc[ei, s, r, slot] = True
                    idec[ei, s, r, slot] = decodable
            # collisions: packets of different senders overlapping at a receiver, all lost
            if collisions:
                for r in range(V):
                    for s in range(V):
                        for k in range(K):
                            if not iocc[ei, s, r, k]:
                                continue
                            a, b = irs[ei, s, r, k], ire[ei, s, r, k]
                            hit = False
                            for s2 in range(V):
                                if s2 == s:
                                    continue
                                for k2 in range(K):
                                    if (iocc[ei, s2, r, k2] and a < ire[ei, s2, r, k2] - eps
                                            and irs[ei, s2, r, k2] < b - eps):  # fmt: skip
                                        hit = True
                                        break
                                if hit:
                                    break
                            if hit and idec[ei, s, r, k]:
                                collided[ei, s, r] += 1
                                idec[ei, s, r, k] = False
            # delivery: the newest decodable packet ended by t + dt; every ended one freed
            t_end = te + dt
            for s in range(V):
                for r in range(V):
                    n_ok, best, kb = 0, -np.inf, -1
                    for k in range(K):
                        if iocc[ei, s, r, k] and ire[ei, s, r, k] <= t_end:
                            if idec[ei, s, r, k]:
                                n_ok += 1
                                if kb < 0 or ire[ei, s, r, k] > best:
                                    kb, best = k, ire[ei, s, r, k]
                            iocc[ei, s, r, k] = False
                            idec[ei, s, r, k] = False
                    if n_ok > 0:
                        lv[ei, s, r] = iv[ei, s, r, kb]
                        lrx[ei, s, r] = ire[ei, s, r, kb]
                        ltx[ei, s, r] = itx[ei, s, r, kb]
                        delivered[ei, s, r] = True
                        dcount[ei, s, r] += n_ok

    _airtime_kernel = _airtime_kernel_impl
