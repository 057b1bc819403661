"""One compiled call per step: the whole batch's step of a task in a single Numba kernel.

:meth:`auv_envs.tasks.base.BaseTask.step` on the compiled backend does, in one call of
:func:`fused_step` for every env of the batch,

1. the vehicles' step: the saturated commands held over ``dt_s``, RK4 with the virtual target
   (:func:`auv_envs.core.kernels.step_serial`), the positions at the start of the step kept for
   the channel's ranges, and every vehicle's position and virtual-target arc length at the start
   of each substep in ``Simulator.track`` (for the swept safety checks of stage 7);
2. the acoustic channel's step (token buckets, propagation delay, losses, delivery:
   ``auv_envs.core.channel_kernel._channel_kernel_impl``; in the airtime mode of the modem
   presets ``_airtime_kernel_impl``: one transmitter, half duplex, collisions, the in-flight
   queue, after the TDMA schedule);
   then a leader failure's part (:func:`leader_failure`, ``FormationTask._after_sim``'s): a
   stopped failed leader held at its pose of the failure (velocities zero, its swept track
   there), and the takeover rule handing the lead to the lowest-numbered vehicle that has not
   failed once the timeout has passed;
3. the observables of the new state (Frenet errors, ``kernels.observe_serial``);
4. the observations' own and shared parts (:mod:`auv_envs.tasks.kernels`);
5. the formation errors about each env's leading vehicle;
6. the cameras' coverage record;
7. the safety checks (swept over the step, :mod:`auv_envs.tasks.swept`), failures and reward
   terms (``tasks.kernels.terms_serial``);
8. the episode ends: ``terminated`` (a vehicle lost, the leading target at its path's end, and
   grounding / collision where they terminate) and ``truncated`` (``max_steps``).

Each stage is the batched kernel the unfused path calls (the same code, so the same values bit for
bit). Batches of at least ``PARALLEL_THRESHOLD`` vehicles take :func:`threaded_step` instead: the
same stages with the ``prange`` twins (envs spread over the Numba threads), called in sequence
from Python (there the calls cost nothing beside the work; a cached kernel that calls ``prange``
kernels crashes when Numba loads it from its cache, numba issue 8578). What stays in Python per
step is only what needs NumPy's or the caller's objects: the action check (one small kernel), a
leader failure's start and its zeroed command (``_before_sim``), the transmit decision, the
channel's random draws and message quantisation (``AcousticChannel.kernel_inputs``: they come
before the physics and do not depend on it), the ocean current's update (after, as in
``Simulator.step``), the weighted sum of the reward terms (the reference's ``stacked @
weights``), the shared part of ``observed_senders="lead"`` (one more compiled call,
``tasks.kernels.lead_observation``, on the channel's state after the step), the fine
observation features when configured, and the infos dict of views into the
kernel's output arrays. The arguments that stay the same from step to step (the simulator's,
the channel's and the task's arrays, tables and settings) are built once and kept while every
attribute they come from is the same object (a setting changed between steps takes effect at
the next); on the serial path they travel as one :class:`StaticArgs` object, so that the call
unboxes about 20 arrays rather than about 110 (:func:`packed_step` puts the tuples together in
the compiled code). ``tests/test_fused_step.py`` checks that fused and unfused steps agree
bit for bit over whole episodes of every supported configuration (the modem presets with and
without TDMA and timestamps, both leader-failure modes with their takeovers, bursts), and
against the NumPy backend.

Not fused (the task falls back to its stage-by-stage step, with the same results): the NumPy
backend, a channel whose compiled step is turned off (``use_kernel = False``), and a task
subclass with its own ``_after_sim`` hook (``_before_sim`` is applied on both paths).
"""

from __future__ import annotations

import operator

import numpy as np

from auv_envs.core import kernels as ck
from auv_envs.core import state as st
from auv_envs.core.channel import _NO_DRAWS, _airtime_kernel, _channel_kernel
from auv_envs.core.channel_kernel import _channel_kernel_parallel
from auv_envs.tasks import kernels as tk
from auv_envs.tasks.actions import as_float_array, check_actions
from auv_envs.tasks.coverage import _update_kernel, _update_parallel
from auv_envs.tasks.infos import (
    BLOCK_FLAG_KEYS,
    BLOCK_FLOAT_KEYS,
    BlockLayout,
    InfoBlock,
    block_infos,
    compiled_safety,
    info_dict,
    term_views,
)
from auv_envs.tasks.observations import AGE_BOUND, AGE_SCALE, _age_reference_s

__all__ = ["FusedStep", "fused_step", "fused_unsupported_reason", "packed_step", "threaded_step"]

#: columns of the observables buffer (``kernels.OBS_FIELDS``) the Python side reads
_V_T, _S_E, _Y_E, _PSI_E, _DEPTH, _SIGMA = (
    ck.OBS_FIELDS.index(n) for n in ("v_t", "s_e", "y_e", "psi_e", "depth_error", "sigma")
)

if tk.HAVE_NUMBA:
    import numba

    @numba.njit(cache=True, nogil=True)
    def leader_failure(state, track, leader, failed, fail):
        """The leader failure's part of the step, after the physics and the channel
        (``FormationTask._after_sim``): a stopped failed leader (``failed[e, 0]``) put back at
        its pose of the failure, velocities zero, its virtual target kept, and its swept track
        held there; then the takeover rule: once ``t_new >= failed_at + timeout`` and the
        leading vehicle has failed, the lowest-numbered vehicle that has not failed leads
        (vehicle 0 when all have). ``fail``: ``(on, stop, t_new, failed_at, timeout,
        frozen)``."""
        on, stop, t_new, failed_at, timeout, frozen = fail
        if not on:
            return
        for e in range(state.shape[0]):
            if stop and failed[e, 0]:
                for k in range(state.shape[2]):
                    if k == 8:  # the virtual target's arc length moves on
                        continue
                    state[e, 0, k] = 0.0 if 4 <= k <= 7 else frozen[e, k]  # U, V, R, W zero
                for j in range(track.shape[2]):
                    for k in range(3):
                        track[e, 0, j, k] = frozen[e, k]
            if t_new[e] >= failed_at[e] + timeout - 1e-9 and failed[e, leader[e]]:
                first = 0
                for v in range(state.shape[1]):
                    if not failed[e, v]:
                        first = v
                        break
                leader[e] = first

    @numba.njit(cache=True, nogil=True)
    def start_of_step(state, has_ch, sent_from, s_prev):
        """The virtual targets' arc lengths at the start of the step into ``s_prev`` (the
        progress term) and, with a channel, the positions into ``sent_from`` (its ranges)."""
        for e in range(state.shape[0]):
            for v in range(state.shape[1]):
                s_prev[e, v] = state[e, v, 8]
                if has_ch:
                    for k in range(3):
                        sent_from[e, v, k] = state[e, v, k]

    @numba.njit(cache=True, nogil=True)
    def leader_sigma(ob, leader, has_form, sigma_lead, sigma_lo, sigma_hi):
        """Each env's leading vehicle's leader-path arc length: into ``sigma_lead`` (the
        formation stage, ``has_form``) and into the coverage record's range ``sigma_lo`` ..
        ``sigma_hi``."""
        for e in range(ob.shape[0]):
            s1 = ob[e, leader[e], 10]
            if has_form:
                sigma_lead[e] = s1
            sigma_lo[e] = min(sigma_lo[e], s1)
            sigma_hi[e] = max(sigma_hi[e], s1)

    @numba.njit(cache=True, nogil=True)
    def episode_ends(state, leader, pidx, lengths, bout, done):
        """Stage 8: ``terminated`` (a vehicle lost, the leading target at its path's end,
        grounding / collision where they terminate), ``truncated`` (``max_steps``) and ``end``
        (the leading target at its path's end), from the safety flags ``bout``."""
        step_count, max_steps, on_ground, on_coll, terminated, truncated, end = done
        for e in range(state.shape[0]):
            lead = leader[e]
            p = pidx[e, lead]
            reached = state[e, lead, 8] >= lengths[p]
            term = reached
            for v in range(state.shape[1]):
                if bout[2, e, v] or (on_ground and bout[0, e, v]) or (on_coll and bout[1, e, v]):
                    term = True
            end[e] = reached
            terminated[e] = term
            truncated[e] = step_count[e] >= max_steps[e]

    @numba.njit(cache=True, nogil=True)
    def write_info_block(ob, fout, bits, delta, dist, stacked, bout, leader, failed, fblk, bblk):
        """The step's per-agent infos into one :class:`~auv_envs.tasks.infos.InfoBlock`:
        ``fblk (E, V, n + n_terms)`` the float infos (``BLOCK_FLOAT_KEYS``, the first ``n``:
        10, or 11 with ``min_separation_m``) then the reward terms, ``bblk (E, V, 5)`` the
        flags (``BLOCK_FLAG_KEYS``: lost, grounded, collision, is_leader, failed)."""
        n_terms = stacked.shape[2]
        n = fblk.shape[2] - n_terms
        for e in range(fblk.shape[0]):
            for v in range(fblk.shape[1]):
                f = fblk[e, v]
                f[0] = ob[e, v, _Y_E]
                f[1] = ob[e, v, _S_E]
                f[2] = ob[e, v, _PSI_E]
                f[3] = ob[e, v, _DEPTH]
                f[4] = ob[e, v, _V_T]
                f[5] = fout[2, e, v]
                f[6] = bits[e, v]
                f[7] = delta[e, v]
                f[8] = dist[e, v]
                f[9] = fout[0, e, v]
                if n > 10:
                    f[10] = fout[1, e, v]
                for j in range(n_terms):
                    f[n + j] = stacked[e, v, j]
                b = bblk[e, v]
                b[0] = bout[2, e, v]
                b[1] = bout[0, e, v]
                b[2] = bout[1, e, v]
                b[3] = v == leader[e]
                b[4] = failed[e, v]

    @numba.njit(cache=True, nogil=True)
    def fused_step(dyn, chan, fail, obsv, own, shared, form, cov, terms, done, info):
        """The batch's step (module docstring) by the serial kernels; every output is written
        in place. (It calls no ``prange`` kernel: a cached function that does crashes when
        loaded from Numba's cache, numba issue 8578; the threaded step is
        :func:`threaded_step`.)"""
        # 1. dynamics (positions at the start kept for the channel)
        (state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds, nsamp, lengths, nsub,
         track) = dyn  # fmt: skip
        E, V = state.shape[0], state.shape[1]
        has_ch, sent_from, s_prev = chan[0], chan[1], chan[2]
        start_of_step(state, has_ch, sent_from, s_prev)
        ck.step_serial(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds,
                       nsamp, lengths, nsub, track)  # fmt: skip
        # 2. channel
        if has_ch:
            (_, _, _, t, tx, decoded, draws, lcode, cprm, tokens, bits_sent, dropped, sent_count,
             dropped_count, bits_total, pv, ptx, parr, lv, lrx, ltx, delivered, dcount, lost,
             overwritten, ge_state, dark_lost, air) = chan  # fmt: skip
            if air[0]:  # airtime mode
                _airtime_kernel(t, dt, sent_from, tx, decoded, draws, lcode, cprm, tokens,
                                bits_sent, dropped, sent_count, dropped_count, bits_total, pv,
                                ptx, parr, lv, lrx, ltx, delivered, dcount, lost, overwritten,
                                ge_state, dark_lost, air)  # fmt: skip
            else:
                _channel_kernel(t, dt, sent_from, tx, decoded, draws, lcode, cprm, tokens,
                                bits_sent, dropped, sent_count, dropped_count, bits_total, pv,
                                ptx, parr, lv, lrx, ltx, delivered, dcount, lost, overwritten,
                                ge_state, dark_lost)  # fmt: skip
        # 2b. the leader failure (a stopped leader held in place, the takeover rule)
        leader, failed = form[13], form[14]
        leader_failure(state, track, leader, failed, fail)
        # 3. observables
        lat, psi_start, pipe_idx, k1, ob = obsv
        ck.observe_serial(state, pidx, lat, psi_start, pipe_idx, k1, tab, kmax, ds, nsamp,
                          lengths, ob)  # fmt: skip
        # 4. observations
        otab, olen, ods, onsamp, okmax, preview, v_lead, inv, low, high, obs = own
        tk.own_observation(state, ob, otab, olen, ods, onsamp, okmax, pidx, preview, v_lead,
                           inv, low, high, obs)  # fmt: skip
        has_shared, ref, val, t_new, others, msg_scale, age_scale, age_bound, lane, own_dim = shared
        if has_shared:
            tk.shared_observation(ref, val, t_new, others, msg_scale, age_scale, age_bound, lane,
                                  own_dim, obs)  # fmt: skip
        # 5. formation
        (has_form, l0, lat_d, alt, psi0, ftab, flen, fds, fnsamp, fkmax, delta, dist, slot,
         leader, failed, sigma_lead) = form  # fmt: skip
        sigma_lo, sigma_hi = cov[1], cov[2]
        leader_sigma(ob, leader, has_form, sigma_lead, sigma_lo, sigma_hi)
        if has_form:
            for e in range(E):
                for v in range(V):
                    for k in range(3):
                        slot[e, v, k] = np.nan
            tk.formation(sigma_lead, pipe_idx, state, l0, lat_d, alt, psi0, ftab, flen, fds,
                         fnsamp, fkmax, delta, dist, slot, leader, failed)  # fmt: skip
        # 6. coverage
        (seen, sigma_lo, sigma_hi, bin_xyz, stride, pad, window, n_bins, bins_env, width, reach,
         axis_h, axis_z, cos2, range2, hits) = cov  # fmt: skip
        q = state[:, :, 0:3]
        psi = state[:, :, 3]
        sigma = ob[:, :, 10]
        along = ob[:, :, 3]
        _update_kernel(seen, q, psi, sigma, along, pipe_idx, bin_xyz, stride, pad, window,
                       n_bins, bins_env, width, reach, axis_h, axis_z, cos2, range2,
                       hits)  # fmt: skip
        # 7. safety, failures, reward terms
        (cos_e, ptab, pkmax, pds, pnsamp, plengths, slope, coll_d, near_d, span, lost_d,
         prog_scale, psi0, plevel, act, ncmd, bits, bits_scale, codes, stacked, fout,
         bout) = terms  # fmt: skip
        for e in range(E):
            for v in range(V):
                cos_e[e, v] = np.cos(ob[e, v, 5])
        if has_ch:
            for e in range(E):
                for v in range(V):
                    bits[e, v] = chan[10][e, v]
        tk.terms_serial(ob, state, cos_e, ptab, pkmax, pds, pnsamp, plengths, pipe_idx, lat,
                        slope, coll_d, near_d, span, lost_d, v_lead, prog_scale, s_prev,
                        True, track, tab, kmax, ds, nsamp, lengths, pidx, psi0, plevel, act,
                        ncmd, bits, bits_scale, delta, dist, codes, stacked, fout,
                        bout)  # fmt: skip
        # 8. episode ends
        episode_ends(state, leader, pidx, lengths, bout, done)
        # 9. the per-agent infos in one block (on the serial path, for the adapters)
        if info[0]:
            write_info_block(ob, fout, bits, delta, dist, stacked, bout, leader, failed, info[1],
                             info[2])  # fmt: skip

    from numba.core import types as _nbt
    from numba.experimental import structref

    @structref.register
    class _StaticArgsType(_nbt.StructRef):
        def preprocess_fields(self, fields):
            return tuple((name, _nbt.unliteral(t)) for name, t in fields)

    class StaticArgs(structref.StructRefProxy):
        """:func:`fused_step`'s arguments that stay the same from step to step, in one object:
        a call unboxes it at the cost of one argument, not of its ~90 arrays (:func:`packed_step`).
        Its fields hold the arrays themselves (the kernel writes into them in place)."""

    #: the parts of fused_step's argument tuples in StaticArgs (packed_step puts them together)
    STATIC_FIELDS = ("dyn_head", "dyn_tail", "chan_head", "chan_tail", "obsv_head", "own",
                     "shared_tail", "form_head", "form_tail", "cov", "terms_head", "terms_mid",
                     "terms_bits", "done_mid")  # fmt: skip
    structref.define_proxy(StaticArgs, _StaticArgsType, list(STATIC_FIELDS))

    @numba.njit(cache=True)
    def new_static_args(
        dyn_head, dyn_tail, chan_head, chan_tail, obsv_head, own, shared_tail, form_head,
        form_tail, cov, terms_head, terms_mid, terms_bits, done_mid,
    ):  # fmt: skip
        """A :class:`StaticArgs` (built by a cached compiled function: no compilation per
        process)."""
        return StaticArgs(dyn_head, dyn_tail, chan_head, chan_tail, obsv_head, own, shared_tail,
                          form_head, form_tail, cov, terms_head, terms_mid, terms_bits,
                          done_mid)  # fmt: skip

    @numba.njit(cache=True, nogil=True)
    def packed_step(s, dyn, chan, fail, ob, obs, shared, form, terms, done, info):
        """:func:`fused_step` with its per-step-constant arguments in ``s`` (a
        :class:`StaticArgs`) and the rest, per step: ``dyn (command, current)``, ``chan``
        (the channel's time and inputs), ``fail``, the observables ``ob`` and observations
        ``obs``, ``shared (on, ref, val, t_new)``, ``form (delta, dist, slot)``, ``terms (a,
        bits, stacked, fout, bout)``, ``done (step_count, terminated, truncated, end)``,
        ``info (on, fblk, bblk)`` (the info block, :func:`write_info_block`, when ``on``). The
        same call with the same tuples (only put together here)."""
        fused_step(
            (*s.dyn_head, dyn[0], dyn[1], *s.dyn_tail),
            (*s.chan_head, *chan, *s.chan_tail),
            fail,
            (*s.obsv_head, ob),
            (*s.own, obs),
            (*shared, *s.shared_tail),
            (*s.form_head, *form, *s.form_tail),
            s.cov,
            (*s.terms_head, terms[0], *s.terms_mid, terms[1], *s.terms_bits, *terms[2:]),
            (done[0], *s.done_mid, done[1], done[2], done[3]),
            info,
        )

else:  # pragma: no cover - exercised on machines without numba
    fused_step = leader_failure = start_of_step = leader_sigma = episode_ends = None
    write_info_block = None
    packed_step = new_static_args = None


def threaded_step(dyn, chan, fail, obsv, own, shared, form, cov, terms, done, info) -> None:
    """:func:`fused_step` for batches of at least ``PARALLEL_THRESHOLD`` vehicles: the same
    stages in the same order with the ``prange`` kernels (envs over the Numba threads), called
    from here (at that size the calls cost nothing beside the work), the glue in NumPy (the
    same values)."""
    state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds, nsamp, lengths, nsub, track = (
        dyn
    )
    has_ch, sent_from, s_prev = chan[0], chan[1], chan[2]
    start_of_step(state, has_ch, sent_from, s_prev)
    ck.step_parallel(state, cmd, current, pidx, prm, code, integ, dt, tab, kmax, ds, nsamp,
                     lengths, nsub, track)  # fmt: skip
    if has_ch and chan[-1][0]:  # airtime mode
        _airtime_kernel(chan[3], dt, sent_from, *chan[4:])
    elif has_ch:
        _channel_kernel_parallel(chan[3], dt, sent_from, *chan[4:-1])
    leader_failure(state, track, form[13], form[14], fail)
    lat, psi_start, pipe_idx, k1, ob = obsv
    ck.observe_parallel(state, pidx, lat, psi_start, pipe_idx, k1, tab, kmax, ds, nsamp, lengths,
                        ob)  # fmt: skip
    otab, olen, ods, onsamp, okmax, preview, v_lead, inv, low, high, obs = own
    tk.own_observation_parallel(state, ob, otab, olen, ods, onsamp, okmax, pidx, preview, v_lead,
                                inv, low, high, obs)  # fmt: skip
    has_shared, ref, val, t_new, others, msg_scale, age_scale, age_bound, lane, own_dim = shared
    if has_shared:
        tk.shared_observation_parallel(ref, val, t_new, others, msg_scale, age_scale, age_bound,
                                       lane, own_dim, obs)  # fmt: skip
    (has_form, l0, lat_d, alt, psi0, ftab, flen, fds, fnsamp, fkmax, delta, dist, slot, leader,
     failed, sigma_lead) = form  # fmt: skip
    seen, sigma_lo, sigma_hi = cov[:3]
    leader_sigma(ob, leader, has_form, sigma_lead, sigma_lo, sigma_hi)
    if has_form:
        slot[...] = np.nan
        tk.formation(sigma_lead, pipe_idx, state, l0, lat_d, alt, psi0, ftab, flen, fds, fnsamp,
                     fkmax, delta, dist, slot, leader, failed)  # fmt: skip
    _update_parallel(seen, state[:, :, 0:3], state[:, :, 3], ob[:, :, 10], ob[:, :, 3], pipe_idx,
                     *cov[3:])  # fmt: skip
    (cos_e, ptab, pkmax, pds, pnsamp, plengths, slope, coll_d, near_d, span, lost_d, prog_scale,
     psi0, plevel, act, ncmd, bits, bits_scale, codes, stacked, fout, bout) = terms  # fmt: skip
    np.cos(ob[:, :, 5], out=cos_e)
    if has_ch:
        bits[...] = chan[10]
    tk.terms_parallel(ob, state, cos_e, ptab, pkmax, pds, pnsamp, plengths, pipe_idx, lat, slope,
                      coll_d, near_d, span, lost_d, v_lead, prog_scale, s_prev, True, track, tab,
                      kmax, ds, nsamp, lengths, pidx, psi0, plevel, act, ncmd, bits, bits_scale,
                      delta, dist, codes, stacked, fout, bout)  # fmt: skip
    episode_ends(state, leader, pidx, lengths, bout, done)
    if info[0]:
        write_info_block(ob, fout, bits, delta, dist, stacked, bout, leader, failed, info[1],
                         info[2])  # fmt: skip


def _drop_stale_cache() -> None:
    """Numba's on-disk cache of :func:`fused_step` (and :func:`packed_step`) is keyed by this
    file only, while the
    kernels it calls live in other modules: when any of those files changed since the cache
    was written, the cached machine code would call the old kernels (a crash). Flush it then;
    the stamp of the callees' files is kept beside the cache."""
    import os

    from auv_envs.core import channel, channel_kernel
    from auv_envs.tasks import coverage, observations

    try:
        files = (ck.__file__, tk.__file__, channel.__file__, channel_kernel.__file__,
                 coverage.__file__, observations.__file__, __file__)  # fmt: skip
        stamp = repr([(os.stat(f).st_mtime_ns, os.stat(f).st_size) for f in files])
        cache = fused_step._cache
        path = os.path.join(cache.cache_path, "fused_step.callees")
        try:
            with open(path) as fh:
                old = fh.read()
        except OSError:
            old = None
        if old != stamp:
            for f in (fused_step, packed_step, new_static_args):  # (packed_step calls it)
                f._cache.flush()
            with open(path, "w") as fh:
                fh.write(stamp)
    except (OSError, AttributeError):  # no writable cache (then Numba compiles afresh)
        pass


if fused_step is not None:
    _drop_stale_cache()


def fused_unsupported_reason(task) -> str | None:
    """Why ``task`` cannot take the fused step (None when it can)."""
    sim = task.sim
    if fused_step is None:
        return "Numba is not installed"
    if sim.backend != "numba" or not task.compiled_rewards or not task.layout._use_kernel:
        return "the NumPy backend"
    if sim.channel is not None and not sim.channel.use_kernel:
        return "the channel's NumPy path (use_kernel off)"
    if sim.channel is not None and sim.channel.n_fields > 1:
        return "a message of several values (the fused step carries one per packet)"
    hook = type(task)._after_sim
    if getattr(hook, "__module__", None) not in _OWN_HOOK_MODULES:  # the kernel does its own
        return f"a task's own _after_sim hook ({getattr(hook, '__qualname__', hook)!s})"
    return None


#: the tasks' ``_extra_infos`` hooks the fused step knows, ``(module, qualname)``: what the info
#: block holds of them (``FusedStep._extras``)
_EXTRA_INFO_HOOKS = {
    ("auv_envs.tasks.base", "BaseTask._extra_infos"): "none",
    ("auv_envs.tasks.formation", "FormationTask._extra_infos"): "block",
}

#: the modules whose ``_after_sim`` hooks the fused step does in the kernel (the leader failure)
_OWN_HOOK_MODULES = ("auv_envs.tasks.base", "auv_envs.tasks.formation")


def _per_env(value, name: str, num_envs: int) -> np.ndarray:
    """A task setting given as one number or one per env, as ``(num_envs,)`` float64."""
    if np.ndim(value) == 0 and not isinstance(value, (str, bytes)):
        try:
            return np.full(num_envs, float(value))
        except (TypeError, ValueError):
            pass
    else:
        try:
            return np.array(np.broadcast_to(as_float_array(value, name), (num_envs,)))
        except ValueError:
            pass
    raise ValueError(f"{name} must be a number or one per env ({num_envs}), got {value!r}")


class FusedStep:
    """The fused step of one task (module docstring): ``step(a)`` for actions already checked
    and clipped, returning what :meth:`BaseTask.step` returns."""

    def __init__(self, task):
        self.task = task
        E, V = task.num_envs, task.n_agents
        self.parallel = E * V >= ck.PARALLEL_THRESHOLD
        am = task.action_map
        self._ncmd = am.command_dim
        self._act_map = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in (
            am.centre, am.half_range))  # fmt: skip
        self._limits_of, self._limits = (None, None), ()
        self._max_steps_key = self._max_steps = None
        self._static_of = None  # the sources of the cached arguments (_sources)
        self._packed = None  # those arguments as one StaticArgs (the serial path)
        self._sent_from = np.zeros((E, V, 3))
        self._cos_e, self._hits = np.zeros((E, V)), np.zeros((E, V), dtype=np.int64)  # internal
        self._s_prev = np.zeros((E, V))
        self._leader0 = np.zeros(E, dtype=np.intp)
        self._no_failed = np.zeros((E, V), dtype=bool)
        self._sigma_lead = np.zeros(E)
        #: the per-agent infos also as one InfoBlock (the serial path: the single-env adapters
        #: read an agent's infos as one row of it; ``task.last_info_block``)
        self.info_block = not self.parallel
        self._n_float = len(BLOCK_FLOAT_KEYS) - (V == 1)  # min_separation_m with partners only
        self._float_keys = BLOCK_FLOAT_KEYS[: self._n_float]
        self._no_info = (False, np.zeros((E, V, 0)), np.zeros((E, V, 0), dtype=bool))
        hook = type(task)._extra_infos
        hook = (getattr(hook, "__module__", None), getattr(hook, "__qualname__", None))
        #: the task's extra infos: "block" (the formation task's is_leader and failed, which the
        #: kernel writes), "none" (the base task's: none) or "hook" (another task's own, called)
        self._extras = _EXTRA_INFO_HOOKS.get(hook, "hook")
        self._flag_keys = BLOCK_FLAG_KEYS if self._extras == "block" else BLOCK_FLAG_KEYS[:3]
        #: the blocks' layout (the infos' keys are the same at every step but for a task's own
        #: extra infos): a new one whenever the block's shape changes
        self._block_layout = self._block_shape = None
        self._has_fail = getattr(task, "_fail_time", None) is not None
        D = task.sim.state.shape[-1]
        self._no_fail = (False, False, np.zeros(E), np.zeros(E), 0.0, np.zeros((E, D)))
        lay = task.layout
        p = lay._paths
        self._own_static = (p.table, p.lengths, p.ds, p.n_samples, p.kmax, lay.preview_m,
                            float(lay.leader_speed), lay._inv_own, lay._low_own,
                            lay._high_own)  # fmt: skip
        #: ``observed_senders="lead"``: the shared part is written after the kernel (its
        #: ``lead_observation``, called from here), the kernel's shared stage skipped
        self._lead_block = bool(getattr(lay, "lead_block", False))
        self._has_shared = bool(lay.shared and V > 1) and not self._lead_block
        self._lane_only = bool(lay.shared and V == 1)
        self._no_others, self._no_lane = np.zeros((V, 0), dtype=np.intp), np.zeros((V, 2))
        self._has_form = V > 1 and hasattr(task, "_pipes")
        if self._has_form:
            fp = task._pipes
            self._form_static = (task._l0, task._d, task._alt, task._pipe_psi0, fp.table,
                                 fp.lengths, fp.ds, fp.n_samples, fp.kmax)  # fmt: skip
        else:  # not read: the formation stage is skipped (arrays of the same types)
            self._form_static = (task._l0, task._d, np.zeros(V), np.zeros(1), p.table,
                                 p.lengths, p.ds, p.n_samples, p.kmax)  # fmt: skip
        c = task.coverage
        self._cov_static = (c._bin_xyz, c._stride, c._pad, c._window, c.n_bins,
                            c.bins_per_pipeline, c.bin_width_m, c._reach_m,
                            c._side * c._axis_h, c._axis_z, c._cos2_half, c._range2)  # fmt: skip
        # no channel: the channel stage is skipped (placeholders, never read), in the channel's
        # split into kept and per-step parts (head, 6 per step, tail): the same packed_step
        # argument types with and without a channel, so one compilation serves both
        z2, zb2, z3 = np.zeros((E, V)), np.zeros((E, V), dtype=bool), np.zeros((E, V, V))
        zi2, zi3, zb3 = np.zeros((E, V), np.int64), np.zeros((E, V, V), np.int64), z3 > 0
        z4, zb4 = np.zeros((E, V, V, 0)), np.zeros((E, V, V, 0), dtype=bool)
        no_air = (False, np.zeros(6), zb2, zi2, z2, z2, zi3, zi3, z4, z4, z4, z4, zb4, zb4)
        self._no_channel = (False, self._sent_from, self._s_prev, z2[:, 0], zb2, z2, _NO_DRAWS,
                            0, np.zeros(18), z2, z2, zb2, zi2, zi2, z2, z3, z3, z3, z3, z3, z3,
                            zb3, zi3, zi3, zi3, zi3.astype(np.int8), zi3, no_air)  # fmt: skip

    def __getstate__(self) -> dict:
        """Picklable (copies, subprocess vector envs): the kept arguments are left out (the
        compiled :class:`StaticArgs` does not pickle) and rebuilt at the next step."""
        state = self.__dict__.copy()
        state["_static_of"] = state["_packed"] = None
        return state

    def prepare_actions(self, actions) -> tuple[np.ndarray, np.ndarray]:
        """``(a, command)``: the actions checked (:func:`~auv_envs.tasks.actions.check_actions`'s
        errors), clipped into [-1, 1], and their saturated physical commands."""
        task = self.task
        a = np.ascontiguousarray(as_float_array(actions))
        if a.shape != task._action_shape:
            check_actions(actions, task._action_shape, task.agent_names)  # raises
        out = np.empty(a.shape)
        command = np.empty(a.shape[:2] + (self._ncmd,))
        model = task.sim.model  # its limits, read as Simulator.step reads them
        low, high = model.command_low, model.command_high
        if low is not self._limits_of[0] or high is not self._limits_of[1]:  # new arrays
            self._limits = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in (low, high))
            self._limits_of = (low, high)
        bad = tk.prepare_actions(a, *self._act_map, *self._limits, out, command)
        if bad >= 0:
            check_actions(actions, task._action_shape, task.agent_names)  # raises
        return out, command

    def apply_faults(self, command: np.ndarray) -> np.ndarray:
        """The physical command actually applied: the task's fault hook (``_before_sim``: a
        stopped failed leader's command zeroed) on :meth:`prepare_actions`' saturated command,
        saturated again where the hook changed it (as ``Simulator.step`` saturates the
        hook's output on the stage-by-stage path)."""
        out = self.task._before_sim(command)
        if out is not command:
            out = np.minimum(np.maximum(out, self._limits[0]), self._limits[1])
        return out

    def _fail_args(self, t_new):
        task = self.task
        if not self._has_fail:
            return self._no_fail
        return (True, bool(task._fail_stop), t_new, task._failed_at, float(task._timeout),
                task._frozen)  # fmt: skip

    def _sources(self, max_steps) -> tuple:
        """Every task, simulator and channel attribute the kernel's per-step-constant
        arguments are built from (read afresh at every step: a setting changed between steps
        takes effect at the next, as on the stage-by-stage path)."""
        task = self.task
        sim = task.sim
        ch = sim.channel
        lay = task.layout
        cv = task.coverage
        return (
            sim.state, sim.path_index, sim._params, sim._code, sim._integ, sim.config,
            sim._tables, sim.bank, sim.n_substeps, sim.track, sim.lateral_offsets,
            sim.pipeline_bank, sim.pipeline_index, ch, max_steps, task.terminate_on_grounding,
            task.terminate_on_collision, task._slope, task.collision_distance_m,
            task.near_miss_distance_m, task._span, task.lost_distance_m, task._progress_scale,
            task._ptab, task._level, task._cmd_dim, task._bits_scale, task._codes, task.leader,
            getattr(task, "failed", None), cv, cv._seen, cv._sigma_lo, cv._sigma_hi, lay,
            lay.message_scale, getattr(lay, "_others_c", None), getattr(lay, "_lane_c", None),
            lay.own_dim,
        ) + (() if ch is None else ch.kernel_state() + ch.airtime_state())  # fmt: skip

    def _build_static(self, max_steps) -> None:
        """The kernel's argument parts that stay the same from step to step (their sources:
        :meth:`_sources`), as the kernel's fixed types."""
        self._static_of = None  # until every part is built (a bad setting raises midway)
        task = self.task
        sim = task.sim
        b, pb, cfg = sim.bank, sim.pipeline_bank, sim.config
        self._dyn_head = (sim.state,)
        self._dyn_tail = (sim.path_index, sim._params, int(sim._code), int(sim._integ),
                          float(cfg.dt_s), sim._tables, int(b.kmax), b.ds, b.n_samples,
                          b.lengths, int(sim.n_substeps), sim.track)  # fmt: skip
        self._obsv_head = (sim.lateral_offsets, pb.psi_start, sim.pipeline_index,
                           float(cfg.virtual_target_gain))  # fmt: skip
        lay = task.layout
        E, V = task.num_envs, task.n_agents
        if self._has_shared:
            self._shared_mid = (lay._others_c, float(lay.message_scale), AGE_SCALE, AGE_BOUND,
                                lay._lane_c, int(lay.own_dim))  # fmt: skip
        else:  # not read (the shared stage is skipped): arrays of the same types
            z3 = np.zeros((E, V, V))
            self._shared_off = (False, z3, z3)
            self._shared_mid = (self._no_others, 1.0, 1.0, 1.0, self._no_lane, 0)
        leader = task.leader if task.leader is not None else self._leader0
        failed = getattr(task, "failed", self._no_failed)
        self._form_tail = (leader, failed, self._sigma_lead)
        cv = task.coverage
        self._cov = (cv._seen, cv._sigma_lo, cv._sigma_hi) + self._cov_static + (self._hits,)
        limits = tuple(float(x) for x in (task._slope, task.collision_distance_m,
                       task.near_miss_distance_m, task._span, task.lost_distance_m,
                       task._progress_scale))  # fmt: skip
        self._terms_head = (self._cos_e, task._ptab, int(pb.kmax), pb.ds, pb.n_samples,
                            pb.lengths) + limits + (pb.psi_start, task._level)  # fmt: skip
        self._terms_mid = (int(task._cmd_dim),)
        self._terms_bits = (float(task._bits_scale), task._codes)
        self._done_mid = (max_steps, bool(task.terminate_on_grounding),
                          bool(task.terminate_on_collision))  # fmt: skip
        self._n_terms = task._codes.shape[0]
        shape = (E, V, self._n_float + self._n_terms)
        if self._extras != "hook" and shape != self._block_shape:
            self._block_layout, self._block_shape = BlockLayout(), shape
        ch = sim.channel
        if ch is None:
            nc = self._no_channel
            self._chan_head, self._no_chan_step, self._chan_tail = nc[:3], nc[3:9], nc[9:]
        else:
            self._chan_head = (True, self._sent_from, self._s_prev)
            self._chan_tail = ch.kernel_state() + (ch.airtime_state(),)
        self._form_head = (self._has_form,) + self._form_static
        if not self.parallel:
            self._packed = new_static_args(
                self._dyn_head, self._dyn_tail, self._chan_head, self._chan_tail,
                self._obsv_head, self._own_static, self._shared_mid, self._form_head,
                self._form_tail, self._cov, self._terms_head, self._terms_mid, self._terms_bits,
                self._done_mid,
            )  # fmt: skip

    def _channel_step(self, tx, values):
        """The channel's per-step arguments ``(t, transmit, decoded, draws, code, params)``
        (TDMA's schedule applied to ``tx``; the loss draws taken from the stream)."""
        sim = self.task.sim
        ch = sim.channel
        t = sim.time_s
        if ch.config.tdma_slot_s is not None:
            tx = ch._schedule(t, tx)
        return (t,) + ch.kernel_inputs(tx, values, sim.rng.view(None))

    def step(self, a: np.ndarray, command: np.ndarray, tx, message):
        """One step of every env under clipped actions ``a`` and saturated ``command``;
        ``tx``/``message``: the task's transmit decision (``message`` None: each sender's
        pipeline arc length at the start of the step).

        The kernel's arguments that do not change from step to step are built once and kept
        while every attribute they come from (:meth:`_sources`) is the same object; the arrays
        the step returns or keeps (observations, rewards, terms, infos, ends) are new at every
        step, so what a caller holds from an earlier step is never overwritten."""
        task = self.task
        sim = task.sim
        E, V = task.num_envs, task.n_agents
        # the task's settings, read at every step (as unfused) and checked before anything
        # changes, as the kernel's fixed types
        ms = task.max_steps
        key = (type(ms), ms) if isinstance(ms, (int, float, np.number)) else None
        if key is None or key != self._max_steps_key:  # (a scalar is converted once)
            self._max_steps, self._max_steps_key = _per_env(ms, "max_steps", E), key
        sources = self._sources(self._max_steps)
        old = self._static_of
        if old is None or not all(map(operator.is_, sources, old)):
            self._build_static(self._max_steps)
            self._static_of = sources
        ch = sim.channel
        # the channel's draws are undone if the call fails
        counters = sim.rng.counters.copy() if ch is not None else None
        if ch is not None:
            if message is None:
                values = sim.observables_buffer()[..., _SIGMA]  # at the start of the step
            else:
                values = np.asarray(message, dtype=float)
            chan = self._channel_step(tx, values)
        else:
            chan = self._no_chan_step
        dyn = (command, sim.current.velocity())
        ob = np.empty((E, V, len(ck.OBS_FIELDS)))
        lay = task.layout
        obs = np.empty((E, V, lay._fine_start))
        t_new = sim.time_s + sim.config.dt_s
        if self._has_shared:
            shared = (True, _age_reference_s(ch), ch.last_value, t_new)
        else:
            shared = self._shared_off + (t_new,)
        delta = np.zeros((E, V))
        dist = np.zeros((E, V))
        slot = np.empty((E, V, 3)) if self._has_form else task.last_slot_xyz  # NaN-filled
        stacked = np.empty((E, V, self._n_terms))
        fout = np.empty((3, E, V))
        bout = np.empty((4, E, V), dtype=bool)
        bits = np.zeros((E, V))
        step_count = sim.step_count + 1  # Simulator.step's increment, read by the truncation
        terminated = np.empty(E, dtype=bool)
        truncated = np.empty(E, dtype=bool)
        end = np.empty(E, dtype=bool)
        fail = self._fail_args(t_new) if self._has_fail else self._no_fail
        if self.info_block:
            fblk = np.empty((E, V, self._n_float + self._n_terms))
            bblk = np.empty((E, V, len(BLOCK_FLAG_KEYS)), dtype=bool)
            info = (True, fblk, bblk)
        else:
            info = self._no_info
        try:
            if self.parallel:  # fused_step's argument tuples, put together here
                threaded_step(
                    self._dyn_head + dyn + self._dyn_tail,
                    self._chan_head + chan + self._chan_tail,
                    fail,
                    self._obsv_head + (ob,),
                    self._own_static + (obs,),
                    shared + self._shared_mid,
                    self._form_head + (delta, dist, slot) + self._form_tail,
                    self._cov,
                    self._terms_head + (a,) + self._terms_mid + (bits,) + self._terms_bits
                    + (stacked, fout, bout),
                    (step_count,) + self._done_mid + (terminated, truncated, end),
                    info,
                )  # fmt: skip
            else:  # the same tuples, put together in the compiled call
                packed_step(self._packed, dyn, chan, fail, ob, obs, shared, (delta, dist, slot),
                            (a, bits, stacked, fout, bout),
                            (step_count, terminated, truncated, end), info)  # fmt: skip
        except BaseException:
            if counters is not None:
                sim.rng.counters[...] = counters
            raise
        sim.step_count[...] = step_count  # in place, as Simulator.step
        # the simulator's bookkeeping (Simulator.step's, in its order)
        sim.last_command = command
        if not sim.current._constant:
            sim.current.step(sim.config.dt_s, sim.rng.view(None))
        sim.time_s = t_new
        sim.set_observables_buffer(ob)
        task.coverage._pidx = sim.pipeline_index
        if self._lane_only:
            obs[..., lay.own_dim :] = lay._lane
        if self._lead_block:  # the channel's arrays as the kernel left them (in place)
            lay.write_lead(_age_reference_s(ch), ch.last_value, t_new, obs)
        obs = lay.add_fine(obs, sim, None, None)
        # rewards and infos (the layout of auv_envs.tasks.infos)
        rewards = stacked @ task.weights
        terms = term_views(task.term_names, stacked) if task.reward_term_infos else None
        if self.info_block:  # the infos are views of the block (the same values)
            ex = self._extras
            extra = None if ex == "block" else {} if ex == "none" else task._extra_infos(None)
            infos = block_infos(fblk, bblk, self._n_float, extra, rewards, terms)
            task.last_info_block = InfoBlock(infos, fblk, bblk, self._float_keys, self._flag_keys,
                                             task.term_names, self._block_layout)  # fmt: skip
        else:
            errors = (ob[..., _Y_E], ob[..., _S_E], ob[..., _PSI_E], ob[..., _DEPTH],
                      ob[..., _V_T])  # fmt: skip
            infos = info_dict(errors, fout[2], bits, delta, dist, bout[2],
                              compiled_safety(fout, bout), task._extra_infos(None), rewards,
                              terms)  # fmt: skip
            task.last_info_block = None
        task.last_delta_s, task.last_slot_xyz, task.last_terms = delta, slot, stacked
        infos["reached_end"] = end
        return obs, rewards, terminated, truncated, infos


_ = st  # the state layout (auv_envs.core.state) is the one the kernels hard-code
