"""The formation task over the acoustic channel, batched (layer 3 of ``formation_v0``).

Agents: ``leader_0`` (index 0) and ``follower_1 ... follower_N``. Each observes its own part and
the shared part of :mod:`auv_envs.tasks.observations` (what it has received over the channel,
its age, and its lane). Actions (:mod:`auv_envs.tasks.actions`): motion components, then the
transmit gate (``transmit_gate=True``), then the message (``message_mode="learned"``).

Transmission. An agent requests a broadcast when its gate is ``> 0`` (with ``transmit_gate=
False``: the leader always, the followers never), and only at the steps allowed by
``broadcast_period_s`` (every step by default; ``1.0``: once per second, at t = 0, 1, 2, ... s).
The channel then charges the sender's token bucket (a request over budget is not sent), applies
the loss model and the range delay. The message carries the sender's generalised along-path
length (``"arc_length"``) or its message action (``"learned"``).

Formation error of follower n: ``Delta s_n = g_n(s_1 - l0_n) - s_n`` with the *true* leader arc
length ``s_1`` and ``g_n(sigma) = sigma - d_n (psi_F(sigma) - psi_F(0))`` on the pipeline; its
formation slot is the point of its own path at ``g_n(s_1 - l0_n)``.
"""

from __future__ import annotations

import numpy as np

from auv_envs.core import state as st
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
        )
        V = self.n_agents
        self._period = options.broadcast_period_steps
        self._leader_only = np.zeros((self.num_envs, V), dtype=bool)
        self._leader_only[:, 0] = True
        self._gate = self.action_map.gate_index
        self._msg = self.action_map.message_index
        self._pipe_psi0 = self.sim.pipeline_bank.psi_start
        self._alt = np.asarray(options.sim.altitudes_m, dtype=float)
        self._slot = np.full((self.num_envs, V, 3), np.nan)
        self._pipes = PathSampler(self.sim.pipeline_bank)

    def _transmit(self, a: np.ndarray):
        tx = a[..., self._gate] > 0.0 if self._gate is not None else self._leader_only.copy()
        if self._period > 1:
            tx &= (self.sim.step_count % self._period == 0)[:, None]
        message = a[..., self._msg] if self._msg is not None else None
        return tx, message

    def _formation(self, o):
        sim = self.sim
        E, V = self.num_envs, self.n_agents
        delta = np.zeros((E, V))
        dist = np.zeros((E, V))
        slot = self._slot
        if V > 1 and tk.HAVE_NUMBA:
            slot = np.full((E, V, 3), np.nan)
            p = self._pipes
            tk.formation(
                np.ascontiguousarray(o.sigma[:, 0]), sim.pipeline_index, sim.state, self._l0,
                self._d, self._alt, self._pipe_psi0, p.table, p.lengths, p.ds, p.n_samples,
                p.kmax, delta, dist, slot,
            )  # fmt: skip
        elif V > 1:
            pidx = sim.pipeline_index[:, None]
            sigma = o.sigma[:, :1] - self._l0[1:]
            pt = self._pipes.at(pidx, sigma)  # (E, V-1, 5): x, y, z, psi, c
            psi = pt[..., 3]
            g = sigma - self._d[1:] * (psi - self._pipe_psi0[pidx])
            delta[:, 1:] = g - sim.state[:, 1:, st.S]
            # the slot P_n(g_n(sigma)) = P_1(sigma) + d_n N_1(sigma), altitude_n above the pipe
            slot = np.full((E, V, 3), np.nan)
            slot[:, 1:, 0] = pt[..., 0] - self._d[1:] * np.sin(psi)
            slot[:, 1:, 1] = pt[..., 1] + self._d[1:] * np.cos(psi)
            slot[:, 1:, 2] = pt[..., 2] - self._alt[1:]
            diff = sim.state[:, 1:, : st.Z + 1] - slot[:, 1:]
            d0, d1, d2 = diff[..., 0], diff[..., 1], diff[..., 2]
            dist[:, 1:] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        return delta, dist, slot
