"""The formation task over the acoustic channel, batched (layer 3 of ``formation_v0``).

Agents: ``leader_0`` (index 0) and ``follower_1 ... follower_N``. Each observes its own part and
the shared part of :mod:`auv_envs.tasks.observations` (what it has received over the channel,
its age, and its lane). Actions (:mod:`auv_envs.tasks.actions`): motion components, then the
transmit gate (``transmit_gate=True``), then the message (``message_mode="learned"``).

Transmission. An agent requests a broadcast when its gate is ``> 0`` (with ``transmit_gate=
False``: the leading vehicle always, the others never; with ``follower_transmit=False`` the
followers' gates are ignored and that no-gate rule applies to them, the leader's gate is
obeyed), and only at the steps allowed by
``broadcast_period_s`` (every step by default; ``1.0``: once per second, at t = 0, 1, 2, ... s).
The channel then charges the sender's token bucket (a request over budget is not sent), applies
the loss model and the range delay. The message carries the sender's generalised along-path
length (``"arc_length"``), with its rate, its send time or the leader's next planned stop
(``"arc_length_rate"``, ``"arc_length_timestamp"``, ``"next_stop"``), or its message action
components (``"learned"``): :mod:`auv_envs.core.messages`. A message of several values is one
packet of the channel (``ChannelConfig.message_fields``); its task steps stage by stage (the
fused step carries one value per packet), with the same values.

Formation error of follower n: ``Delta s_n = g_n(s_1 - l0_n) - s_n`` with the *true* leader arc
length ``s_1`` and ``g_n(sigma) = sigma - d_n (psi_F(sigma) - psi_F(0))`` on the pipeline; its
formation slot is the point of its own path at ``g_n(s_1 - l0_n)``.

Mission speed profile (``inspection_stops``, ``speed_schedule``; :mod:`auv_envs.core.mission`):
drawn per episode at reset, after the simulator's own draws, from each env's stream; exposed as
:meth:`FormationTask.leader_speed_now` (and ``task.mission``) for the leader's policy, which
flies it (:class:`agents.AnalyticPolicy`); the step itself does not read it.

Leader failure (``leader_failure_time``, s; ``None`` = never; ``[lo, hi]``: each episode's
failure time drawn uniformly in it at reset, one draw of the env's stream after the mission
profile's, kept in :attr:`FormationTask.leader_failure_time_s`). At that time the leader fails:
``leader_failure_mode="stop"`` halts it in place (position and heading frozen, velocities zero,
its actions ignored), ``"silent"`` lets it fly on under its actions but it never transmits
again. The followers can only notice from the age of its last message: after
``leader_timeout_s`` (10 s for the paper's link) without it, the documented rule takes over: the
lowest-numbered follower that has not failed becomes the *leading vehicle*. It keeps its own
lane (so everyone keeps the lateral clearance of the lanes from a stopped vehicle over the
pipeline), and from then on the formation errors, slots and the end of the mission are measured
about it: ``Delta s_n = g_n(sigma_L - (l0_n - l0_L)) - s_n`` with ``sigma_L`` the leading vehicle's
generalised along-path length; the failed vehicle has no formation error (0). ``infos`` carry
``is_leader`` and ``failed`` flags (the PettingZoo env adds ``leader_agent``, the index of the
leading agent in ``possible_agents``). These report the rule applied to the true failure. The
reference policy (:class:`agents.AnalyticPolicy`) applies the same rule to what it hears, from
its last reception rather than from the failure, so after a real failure it takes over up to one
broadcast interval (and airtime) before ``infos`` announce it; and a link that is down longer than
``leader_timeout_s`` (a blackout, a long burst of losses) looks the same to it as a failed
leader, and it then takes over from a live leader until it hears from it again, which ``infos``
do not report (the price of detecting failures from message age).
"""

from __future__ import annotations

import numpy as np

from auv_envs.core import state as st
from auv_envs.core.messages import HAND_MADE, field_ranges, next_stop_m
from auv_envs.core.mission import MissionProfile, check_fleet_headroom, peak_mission_speed
from auv_envs.tasks import kernels as tk
from auv_envs.tasks.base import BaseTask
from auv_envs.tasks.observations import PathSampler
from auv_envs.tasks.options import FormationOptions

__all__ = ["FormationTask"]


class FormationTask(BaseTask):
    """Leader-follower formation of ``1 + n_followers`` AUVs, ``num_envs`` copies."""

    shared_observation = True

    def __init__(self, options: FormationOptions | None = None, num_envs: int = 1):
        options = options if options is not None else FormationOptions()
        if not isinstance(options, FormationOptions):
            raise TypeError(f"options must be FormationOptions, got {type(options)}")
        super().__init__(
            options,
            num_envs,
            transmit_gate=options.transmit_gate,
            learned_message=options.message_mode == "learned",
            message_fields=options.message_fields,
        )
        #: the fields of one message (:mod:`auv_envs.core.messages`)
        self.message_fields = options.message_fields
        self._hand_fields = options.message_mode in HAND_MADE and len(self.message_fields) > 1
        ch = self.sim.channel
        if ch.n_fields > 1:
            ch.set_field_ranges(*field_ranges(self.message_fields, ch.config.value_min,
                                              ch.config.value_max))  # fmt: skip
        V = self.n_agents
        self._period = options.broadcast_period_steps
        self._leader_only = np.zeros((self.num_envs, V), dtype=bool)
        self._leader_only[:, 0] = True
        self._gate = self.action_map.gate_index
        #: the followers' gates masked (``follower_transmit=False``)
        self._mask_followers = self._gate is not None and not options.follower_transmit
        self._msg = self.action_map.message_index
        self._pipe_psi0 = self.sim.pipeline_bank.psi_start
        self._alt = np.asarray(options.sim.altitudes_m, dtype=float)
        self._slot = np.full((self.num_envs, V, 3), np.nan)
        self._pipes = PathSampler(self.sim.pipeline_bank)
        t, self._fail_range = options.leader_failure_time, options.leader_failure_range_s
        #: each env's leader failure time this episode (s), ``(num_envs,)``; None: never
        self._fail_time = None if t is None else np.full(self.num_envs, np.inf)
        if t is not None and self._fail_range is None:
            self._fail_time[:] = t
        self._fail_stop = options.leader_failure_mode == "stop"
        self._timeout = options.leader_timeout_s
        self.leader = np.zeros(self.num_envs, dtype=np.intp)  #: index of the leading vehicle
        self.failed = np.zeros((self.num_envs, V), dtype=bool)  #: vehicles that have failed
        self._failed_at = np.full(self.num_envs, np.inf)
        self._frozen = np.zeros((self.num_envs, self.sim.state.shape[-1]))
        spec = options.speed_profile
        self._check_speed_headroom(spec)
        #: the leader's mission speed profile (None: constant ``leader_speed_mps``)
        self.mission = (
            None if spec is None else MissionProfile(spec, self.num_envs, options.episode_length_s)
        )

    def _check_speed_headroom(self, spec) -> None:
        """Refuse a mission whose highest leader speed leaves the outer follower no headroom
        below the vehicles' top speed (:func:`auv_envs.core.mission.check_fleet_headroom`)."""
        sim = self.options.sim
        peak = peak_mission_speed(sim.leader_speed_mps, spec)
        check_fleet_headroom(peak, sim.lateral_offsets_m, self.max_curvature_1pm,
                             sim.max_speed_mps, profiled=peak > sim.leader_speed_mps)  # fmt: skip

    @property
    def max_curvature_1pm(self) -> float:
        """The largest |curvature| (1/m) of the mission's pipelines."""
        return max(float(np.max(np.abs(p.curvature))) for p in self.sim.pipelines)

    def _on_reset(self, mask) -> None:
        m = slice(None) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        self.leader[m] = 0
        self.failed[m] = False
        self._failed_at[m] = np.inf
        rows = np.arange(self.num_envs) if mask is None else m
        if self.mission is not None:  # drawn after the simulator's own reset draws
            self.mission.reset(rows, self.sim.rng.view(rows))
        if self._fail_range is not None:  # then the episode's leader failure time
            lo, hi = self._fail_range
            u = self.sim.rng.uniform((), rows)
            self._fail_time[rows] = np.minimum(lo + (hi - lo) * u, hi)

    @property
    def leader_failure_time_s(self) -> np.ndarray | None:
        """Each env's leader failure time of this episode (s), ``(num_envs,)`` (a copy; drawn
        at reset when ``leader_failure_time`` is ``[lo, hi]``); None without failures."""
        return None if self._fail_time is None else self._fail_time.copy()

    def leader_speed_now(self) -> np.ndarray:
        """The leader's mission speed v_1^d (m/s) of every env now, ``(num_envs,)``: its
        profile (``inspection_stops`` / ``speed_schedule``) at the env's time, else the
        constant ``leader_speed_mps``. Mission data for the leader's policy: the followers'
        prediction keeps the nominal speed."""
        if self.mission is None:
            return np.full(self.num_envs, self.leader_speed)
        return self.mission.speed_at(self.sim.time_s)

    def _transmit(self, a: np.ndarray):
        if self._gate is not None:
            tx = a[..., self._gate] > 0.0
            if self._mask_followers:  # a follower sends only while it leads (no-gate rule)
                tx[:, 1:] = False
                took = np.flatnonzero(self.leader > 0)
                tx[took, self.leader[took]] = True
        else:  # no gate: the leading vehicle always transmits, the others never
            tx = np.zeros_like(self._leader_only)
            tx[np.arange(self.num_envs), self.leader] = True
        if self._period > 1:
            tx &= (self.sim.step_count % self._period == 0)[:, None]
        if self._fail_time is not None:
            tx &= ~self.failed
        if self._msg is None:
            message = self.message_values() if self._hand_fields else None
        elif self.action_map.message_size > 1:
            message = a[..., self._msg : self._msg + self.action_map.message_size]
        else:
            message = a[..., self._msg]
        return tx, message

    def message_values(self) -> np.ndarray:
        """``(num_envs, n_agents, M)`` the values every vehicle's message would carry now, in
        the fields of :attr:`message_fields` (SI units, before quantisation; a hand-made
        mode's, from the state: :mod:`auv_envs.core.messages`). The leading vehicle's policy
        may read it (it is its own state and mission plan)."""
        o = self.sim.observables()
        out = np.empty(o.sigma.shape + (len(self.message_fields),))
        out[..., 0] = o.sigma
        for i, name in enumerate(self.message_fields[1:], start=1):
            if name == "s_1_rate":
                out[..., i] = o.s_dot * (1.0 + self._d * o.curvature)
            elif name == "next_stop":
                end = self.sim.pipeline_bank.lengths[self.sim.pipeline_index]
                out[..., i] = end[:, None]
                out[:, 0, i] = next_stop_m(o.sigma[:, 0], self.sim.time_s, self.mission,
                                           self.leader_speed, end)  # fmt: skip
            else:
                raise ValueError(f"no hand-made value for message field {name!r}")
        return out

    def _before_sim(self, command: np.ndarray) -> np.ndarray:
        if self._fail_time is None:
            return command
        sim = self.sim
        now = (sim.time_s >= self._fail_time - 1e-9) & ~self.failed[:, 0]
        if np.any(now):
            self.failed[now, 0] = True
            self._failed_at[now] = sim.time_s[now]
            self._frozen[now] = sim.state[now, 0]
        if self._fail_stop and np.any(self.failed[:, 0]):
            command = command.copy()
            command[self.failed[:, 0], 0] = 0.0
        return command

    def _after_sim(self) -> None:
        if self._fail_time is None:
            return
        sim = self.sim
        if self._fail_stop:
            f = self.failed[:, 0]
            if np.any(f):  # halted in place: pose frozen, velocities zero, its target moves on
                keep = sim.state[f, 0, st.S].copy()
                sim.state[f, 0] = self._frozen[f]
                sim.state[f, 0, st.U : st.R + 1] = 0.0
                sim.state[f, 0, st.W] = 0.0
                sim.state[f, 0, st.S] = keep
                # it never left its place: the swept safety checks see it there all step
                sim.track[f, 0, :, :3] = self._frozen[f, None, : st.Z + 1]
                sim.invalidate()
        # the rule: after the timeout the lowest-numbered vehicle that has not failed leads
        noticed = sim.time_s >= self._failed_at + self._timeout - 1e-9
        switch = noticed & self.failed[np.arange(self.num_envs), self.leader]
        if np.any(switch):
            self.leader[switch] = np.argmax(~self.failed[switch], axis=1)

    def _leading_s_reached_end(self) -> np.ndarray:
        e = np.arange(self.num_envs)
        s = self.sim.state[e, self.leader, st.S]
        return s >= self.sim.bank.lengths[self.sim.path_index[e, self.leader]]

    def _formation(self, o, rows=None):
        sim = self.sim
        if rows is None:
            y, pipe, lead, failed = sim.state, sim.pipeline_index, self.leader, self.failed
            slot = self._slot
        else:  # only the envs ``rows`` (``o`` describes them)
            y, pipe, lead = sim.state[rows], sim.pipeline_index[rows], self.leader[rows]
            failed, slot = self.failed[rows], self._slot[rows]
        E, V = y.shape[0], self.n_agents
        delta = np.zeros((E, V))
        dist = np.zeros((E, V))
        e = np.arange(E)
        sigma_lead = np.ascontiguousarray(o.sigma[e, lead])
        if V > 1 and tk.HAVE_NUMBA:
            slot = np.full((E, V, 3), np.nan)
            p = self._pipes
            tk.formation(
                sigma_lead, pipe, y, self._l0, self._d, self._alt, self._pipe_psi0, p.table,
                p.lengths, p.ds, p.n_samples, p.kmax, delta, dist, slot, lead, failed,
            )  # fmt: skip
        elif V > 1:
            pidx = pipe[:, None]
            sigma = sigma_lead[:, None] - (self._l0[None, :] - self._l0[lead][:, None])
            pt = self._pipes.at(pidx, sigma)  # (E, V, 5): x, y, z, psi, c
            psi = pt[..., 3]
            g = sigma - self._d * (psi - self._pipe_psi0[pidx])
            # the slot P_n(g_n(sigma)) = P_1(sigma) + d_n N_1(sigma), altitude_n above the pipe
            slot = np.empty((E, V, 3))
            slot[..., 0] = pt[..., 0] - self._d * np.sin(psi)
            slot[..., 1] = pt[..., 1] + self._d * np.cos(psi)
            slot[..., 2] = pt[..., 2] - self._alt
            diff = y[..., : st.Z + 1] - slot
            d0, d1, d2 = diff[..., 0], diff[..., 1], diff[..., 2]
            off = failed.copy()
            off[e, lead] = True
            delta = np.where(off, 0.0, g - y[..., st.S])
            dist = np.where(off, 0.0, np.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
            slot[off] = np.nan
        return delta, dist, slot

    def _extra_infos(self, rows=None) -> dict[str, np.ndarray]:
        if rows is None and self._fail_time is None:  # vehicle 0 leads and nobody fails
            return {"is_leader": self._leader_only.copy(), "failed": self.failed.copy()}
        lead = self.leader if rows is None else self.leader[rows]
        failed = self.failed if rows is None else self.failed[rows]
        is_leader = np.zeros((lead.shape[0], self.n_agents), dtype=bool)
        is_leader[np.arange(lead.shape[0]), lead] = True
        return {"is_leader": is_leader, "failed": failed.copy()}
