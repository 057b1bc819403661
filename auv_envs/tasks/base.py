"""Batched task machinery shared by the single-vehicle and the formation tasks.

A task owns a :class:`~auv_envs.core.simulator.Simulator` over ``num_envs`` environments and turns
it into an RL problem with no RL library and no Python loop over environments:

* ``reset(seeds (n,), mask (num_envs,))`` resets the masked envs (all when None) with one seed
  each (``Simulator.reset``: per-env counter-based streams, so a batch equals N single envs bit
  for bit) and returns ``(obs, infos)`` for the whole batch; ``reset_rows(seeds, mask)`` does
  the same reset and returns only the masked rows, computing only them (the auto-resets of the
  vector envs: O(number of envs reset), not O(batch));
* ``step(actions (num_envs, n_agents, act_dim))`` returns ``obs (num_envs, n_agents, obs_dim)``,
  ``rewards (num_envs, n_agents)``, ``terminated (num_envs,)``, ``truncated (num_envs,)`` and
  ``infos``: a dict of ``(num_envs, n_agents)`` arrays (SI units) plus ``infos["reward_terms"]``,
  a dict of ``(num_envs, n_agents)`` arrays of the unweighted terms (left out when the task's
  ``reward_term_infos`` is off, as the Gymnasium and PettingZoo envs set it: they read the terms
  from ``last_terms``, ``(num_envs, n_agents, n_terms)``).

Safety (every step, per vehicle), swept over the whole step ``[t, t + dt]``, not only its end
(:mod:`auv_envs.tasks.swept`): ``altitude_m``, the least height above the seabed under the
vehicle during the step (:func:`auv_envs.core.world.seabed_depth_under`: the pipeline's depth
abeam of the vehicle plus the cross slope times its distance from the pipeline), checked at the
start of every substep, the end, and every seabed table sample passed in between (the vehicle
moving straight between substeps); ``grounded`` when it is ``<= 0`` (the vehicle reached the
seabed at some time in the step); with more than one vehicle ``min_separation_m``, the least
3-D distance to any other vehicle during the step (the closest approach of the straight
segments between substeps), and ``collision`` (``min_separation_m < collision_distance_m``).
So a vehicle crossing a 1 m ridge or two vehicles meeting head-on are reported at every
``dt_s``; the ``failure`` and ``separation`` reward terms use these swept values. The infos of
a reset (no step) are those of the state itself; no reset starts two vehicles closer than
``collision_distance_m`` (the simulator's ``min_start_separation_m``: start noise that would
is drawn again, a start too close without noise is refused at construction).

With Numba (the simulator's ``"numba"`` backend) the safety checks, failures and reward terms
of a step are one compiled kernel (``auv_envs.tasks.kernels.terms_serial`` / ``terms_parallel``
above ``PARALLEL_THRESHOLD`` vehicles), bit for bit the NumPy reference ``_rewards_numpy``
(``tests/test_task_kernels.py``).

Inspection coverage (:mod:`auv_envs.tasks.coverage`): every step records which metres of
pipeline each vehicle's camera images; the step that ends an episode adds ``infos["coverage"]``,
a dict of ``(num_envs,)`` arrays (``at_least_1``, ``at_least_2``, ``all``, ``longest_gap_m``,
``inspected_m``; NaN for the envs whose episode did not end).

Episode end (the whole fleet together): **terminated** when a vehicle is lost (horizontal distance
to its virtual target ``hypot(s_e, y_e) > lost_distance_m``), grounded
(``terminate_on_grounding``, default on) or in a collision (``terminate_on_collision``, default
on), or the leader's virtual target has reached the end of its path; **truncated** after
``episode_length_s`` (``max_steps`` steps). The task does not auto-reset; stepping a finished
env continues its simulation (the Gymnasium and PettingZoo envs raise instead, the vector envs
auto-reset).
"""

from __future__ import annotations

import numpy as np

from auv_envs.core import kernels as ck
from auv_envs.core import state as st
from auv_envs.core.config import vehicle_names
from auv_envs.core.simulator import Simulator, observables_of
from auv_envs.core.world import seabed_depth_under
from auv_envs.tasks import kernels as tk
from auv_envs.tasks.actions import ActionMap, check_actions
from auv_envs.tasks.coverage import CoverageTracker
from auv_envs.tasks.fused import FusedStep, fused_unsupported_reason
from auv_envs.tasks.infos import InfoBlock, compiled_safety, info_dict, term_views
from auv_envs.tasks.observations import (
    DEPTH_ERR_SCALE,
    DEPTH_SCALE,
    ERR_SCALE,
    PSI_SCALE,
    SPEED_SCALE,
    YAW_RATE_SCALE,
    ObservationLayout,
)
from auv_envs.tasks.swept import level_pipelines, swept_altitude, swept_separation

__all__ = ["BaseTask", "STATE_VEHICLE_NAMES", "take_rows"]

#: per-vehicle components of the global state (see :meth:`BaseTask.state`)
STATE_VEHICLE_NAMES = (
    "x",
    "y",
    "z",
    "sin_psi",
    "cos_psi",
    "u",
    "v",
    "r",
    "w",
    "s",
    "s_e",
    "y_e",
    "psi_e",
    "depth_error",
    "formation_error",
)

#: info keys of every agent, SI units (the followers also get formation_error / slot_distance)
INFO_KEYS = (
    "cross_track_error",
    "along_track_error",
    "heading_error",
    "depth_error",
    "speed",
    "distance_to_target",
    "bits_sent",
)


def take_rows(infos: dict, rows: np.ndarray) -> dict:
    """The rows ``rows`` of batched task infos (nested dicts too), as new arrays."""
    return {k: take_rows(v, rows) if isinstance(v, dict) else v[rows] for k, v in infos.items()}


class BaseTask:
    """Common part of the tasks (see the module docstring); subclasses set the specifics."""

    shared_observation = False
    agent_prefixes = ("leader",)
    #: index of the leading vehicle of every env (the formation task changes it on failure)
    leader: np.ndarray | None = None
    #: step by one compiled call where it applies (:mod:`auv_envs.tasks.fused`); False: the
    #: stage-by-stage step (the same values), e.g. to compare the two
    use_fused_step = True
    #: whether ``step``'s infos carry ``"reward_terms"`` (the dict of term views); an adapter
    #: that reads the terms from :attr:`last_terms` instead turns it off (one view per term
    #: less at every step; every other info the same)
    reward_term_infos = True
    #: the last step's per-agent infos as one :class:`~auv_envs.tasks.infos.InfoBlock` (the
    #: fused serial step writes it; None after a step by another path)
    last_info_block: InfoBlock | None = None
    _fused: FusedStep | bool | None = None

    def __init__(
        self,
        options,
        num_envs: int = 1,
        transmit_gate: bool = False,
        learned_message: bool = False,
        message_fields: tuple[str, ...] = ("s_1",),
    ):
        self.options = options
        # no reset starts two vehicles within the collision distance (Simulator's start check)
        self.sim = Simulator(
            options.sim,
            num_envs,
            min_start_separation_m=float(getattr(options, "collision_distance_m", 0.0)),
            separation_name="collision_distance_m",
        )
        self.num_envs = self.sim.num_envs
        self.n_agents = self.sim.n_vehicles
        V = self.n_agents
        self.agent_names = vehicle_names(V)
        self.layout = ObservationLayout(
            self.sim,
            options.lost_distance_m,
            options.curvature_preview_m,
            self.shared_observation,
            learned_message,
            options.fine_error_scale_m,
            message_fields,
            getattr(options, "observed_senders", "all"),
            getattr(options, "leader_timeout_s", None) or 10.0,
        )
        self.action_map = ActionMap(
            self.sim.model, transmit_gate, learned_message, len(message_fields)
        )
        self.obs_dim, self.act_dim = self.layout.dim, self.action_map.dim
        self.term_names = options.reward_weights.term_names()
        self.weights = options.reward_weights.vector()
        self.max_steps = options.max_steps
        self.lost_distance_m = float(options.lost_distance_m)
        self.dt_s = options.sim.dt_s
        self._action_shape = (self.num_envs, V, self.act_dim)
        self.leader_speed = options.sim.leader_speed_mps
        self._d = self.sim.lateral_offsets
        self._l0 = self.sim.along_track_offsets
        self._progress_scale = 1.0 / (self.leader_speed * self.dt_s)
        n_state = V * len(STATE_VEHICLE_NAMES) + 3
        self.state_dim = n_state
        L = self.layout.arc_scale_m
        eb = self.layout.high[self.layout.index["s_e"]]
        per_vehicle_scale = [
            L,
            L,
            DEPTH_SCALE,
            1,
            1,
            SPEED_SCALE,
            SPEED_SCALE,
            YAW_RATE_SCALE,
            1.0,
            L,
            ERR_SCALE,
            ERR_SCALE,
            PSI_SCALE,
            DEPTH_ERR_SCALE,
            ERR_SCALE,
        ]
        per_vehicle_bound = [4, 4, 8, 1, 1, 4, 4, 8, 8, 1, eb, eb, 1, 8, 2 * L / ERR_SCALE]
        self._state_scale = np.array(per_vehicle_scale * V + [self.max_steps * self.dt_s, 1, 1])
        self.state_high = np.array(per_vehicle_bound * V + [1.0, 4.0, 4.0], dtype=float)
        self.state_low = -self.state_high
        self.state_low[-3] = 0.0
        self._origin = np.array([self.sim.pipelines[0].x[0], self.sim.pipelines[0].y[0]])
        self.last_delta_s = np.zeros((self.num_envs, V))
        self.last_slot_xyz = np.full((self.num_envs, V, 3), np.nan)
        self.terminate_on_grounding = bool(options.terminate_on_grounding)
        self.collision_distance_m = float(getattr(options, "collision_distance_m", 0.0))
        self.near_miss_distance_m = float(getattr(options, "near_miss_distance_m", 0.0))
        self.terminate_on_collision = bool(getattr(options, "terminate_on_collision", False))
        self._pairs = ~np.eye(V, dtype=bool)
        seabed = options.sim.seabed
        self._slope = seabed.slope if seabed is not None else 0.0
        self._level = level_pipelines(self.sim.pipeline_bank)  # (n_pipelines,) one depth each
        self.coverage = CoverageTracker(
            self.sim.pipeline_bank,
            self.sim.lateral_offsets,
            self.num_envs,
            camera=options.camera,
            backend=self.sim.backend,
        )
        #: rewards, safety and failures by one compiled kernel (else the NumPy reference)
        self.compiled_rewards = tk.HAVE_NUMBA and self.sim.backend == "numba"
        if self.compiled_rewards:
            self._codes = np.array([tk.TERM_CODES.index(n) for n in self.term_names], np.int64)
            self._ptab = ck.pack_tables(self.sim.pipeline_bank)
            self._cmd_dim = self.action_map.command_dim
            ch = self.sim.channel
            self._bits_scale = ch.config.bandwidth_bps * self.dt_s if ch is not None else 1.0
            self._span = max(self.near_miss_distance_m - self.collision_distance_m, 1e-9)

    # ------------------------------------------------------------------ spaces
    @property
    def obs_low(self) -> np.ndarray:
        return self.layout.low

    @property
    def obs_high(self) -> np.ndarray:
        return self.layout.high

    # ------------------------------------------------------------------ api
    def reset(self, seeds: np.ndarray | None = None, mask: np.ndarray | None = None):
        """Reset the envs of ``mask`` (all when None) with ``seeds`` (one per masked env)."""
        if seeds is not None:
            seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        self.sim.reset(seeds=seeds, mask=mask)
        self._on_reset(mask)
        self.coverage.reset(mask)
        obs = self.layout.build(self.sim)
        zeros = np.zeros((self.num_envs, self.n_agents))
        kept = None
        if mask is not None and hasattr(self, "last_terms"):
            keep = ~np.asarray(mask, dtype=bool)
            kept = (keep, self.last_terms.copy(), self.last_delta_s.copy(),
                    self.last_slot_xyz.copy())  # fmt: skip
        _, infos = self._rewards(zeros, None, np.zeros(self._action_shape))
        if kept is not None:  # envs that did not reset keep the values of their last step
            keep, terms, delta_s, slot = kept
            self.last_terms = self.last_terms.copy()  # not the infos' reward_terms (views)
            self.last_terms[keep], self.last_delta_s[keep] = terms[keep], delta_s[keep]
            self.last_slot_xyz[keep] = slot[keep]
        return obs, infos

    def reset_rows(
        self,
        seeds: np.ndarray | None,
        mask: np.ndarray,
        reuse_buffers: bool = False,
        reuse_terms: bool = False,
    ):
        """Reset the envs of ``mask`` like :meth:`reset` and return ``(obs, infos)`` of those envs
        only (``n = mask.sum()`` rows, in env order): bit for bit the rows of ``reset``'s
        result, with work proportional to ``n`` (the compiled path; the NumPy reference
        resets through :meth:`reset` and takes the rows). Vector envs auto-reset with it.

        ``reuse_buffers=True`` writes the reset envs' observables into the simulator's current
        observables buffer in place, where the default keeps it and writes a copy of the whole
        buffer (``(num_envs, n_agents, 14)``): for callers that have copied the infos of the
        last step (their error and speed arrays are views of that buffer), as the vector envs
        do; it also writes the reset envs' ``last_delta_s`` and ``last_slot_xyz`` in place
        (the infos' ``formation_error`` is ``last_delta_s``). ``reuse_terms=True`` (with
        ``reuse_buffers``) writes their reward terms into ``last_terms`` in place too, for
        callers that have also copied the last step's ``reward_terms`` (views of
        ``last_terms``). The values are the same either way."""
        mask = np.asarray(mask, dtype=bool)
        rows = np.flatnonzero(mask)
        fast = self.compiled_rewards and self.layout._use_kernel and hasattr(self, "last_terms")
        if not fast:
            obs, infos = self.reset(seeds, mask)
            return obs[rows], take_rows(infos, rows)
        if seeds is not None:
            seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        sim = self.sim
        cached = sim._obs_buffer if sim.has_observables() else None
        sim.reset(seeds=seeds, mask=mask)
        self._on_reset(mask)
        self.coverage.reset(mask)
        ob = sim.observe_rows(rows)
        if cached is not None:  # the other envs' observables stay valid: a buffer with them
            buf = cached if reuse_buffers else cached.copy()
            buf[rows] = ob
            sim.set_observables_buffer(buf)
        obs = self.layout.build(self.sim, rows=rows, ob=ob)
        n = rows.shape[0]
        _, infos = self._rewards_compiled(None, np.zeros((n, self.n_agents, self.act_dim)),
                                          rows=rows, ob=ob, reuse=(reuse_buffers,
                                          reuse_buffers and reuse_terms))  # fmt: skip
        return obs, infos

    def step(self, actions: np.ndarray):
        """Advance every env by ``dt_s`` under normalised ``actions`` (see the module docstring)."""
        fused = self._fused_step()
        if fused is not None:  # one compiled call (auv_envs.tasks.fused), the same values
            a, command = fused.prepare_actions(actions)
            command = fused.apply_faults(command)  # before the transmit decision reads them
            transmit, message = self._transmit(a)
            obs, rewards, terminated, truncated, infos = fused.step(a, command, transmit, message)
        else:
            a = check_actions(actions, self._action_shape, self.agent_names)
            a = np.clip(a, -1.0, 1.0)
            command = self.action_map.to_command(a)
            command = self._before_sim(command)
            transmit, message = self._transmit(a)
            s_prev = self.sim.state[..., st.S].copy()
            self.sim.step(command, transmit, message)
            self._after_sim()
            obs = self.layout.build(self.sim)
            rewards, infos = self._rewards(None, s_prev, a)
            terminated, truncated = self._done(infos)
            if not self.reward_term_infos:
                del infos["reward_terms"]
            self.last_info_block = None
        if terminated.any() or truncated.any():  # the episode's inspection coverage,
            # (num_envs,) arrays, NaN elsewhere
            infos["coverage"] = self.coverage.summary(terminated | truncated)
        return obs, rewards, terminated, truncated, infos

    def _fused_step(self) -> FusedStep | None:
        """The task's fused step (built on first use), or None where it does not apply
        (:func:`auv_envs.tasks.fused.fused_unsupported_reason`) or ``use_fused_step`` is off."""
        if not self.use_fused_step:
            return None
        if self._fused is None:
            ok = fused_unsupported_reason(self) is None
            self._fused = FusedStep(self) if ok else False
        return self._fused or None

    def state(self) -> np.ndarray:
        """Global state ``(num_envs, state_dim)`` for centralised critics.

        For every vehicle (leader first) :data:`STATE_VEHICLE_NAMES`: x, y relative to the
        pipeline's first point / ``arc_scale_m``, z / 16 m, sin/cos psi, u, v / 2 m/s, r / 0.25
        rad/s, w / 1 m/s, s / ``arc_scale_m``, s_e, y_e / 16 m, psi_e / 4 rad, depth error / 4 m,
        Delta s / 16 m (0 for the leader); then t / episode length and the current's (east,
        north) velocity / 1 m/s. Clipped to ``state_low``/``state_high``.
        """
        y = self.sim.state
        o = self.sim.observables()
        E, V = self.num_envs, self.n_agents
        per = np.stack(
            [
                y[..., st.X] - self._origin[0],
                y[..., st.Y] - self._origin[1],
                y[..., st.Z],
                np.sin(y[..., st.PSI]),
                np.cos(y[..., st.PSI]),
                y[..., st.U],
                y[..., st.V],
                y[..., st.R],
                y[..., st.W],
                y[..., st.S],
                o.s_e,
                o.y_e,
                o.psi_e,
                o.depth_error,
                self.last_delta_s,
            ],
            axis=-1,
        ).reshape(E, V * len(STATE_VEHICLE_NAMES))
        env = np.concatenate([self.sim.time_s[:, None], self.sim.current.velocity()], axis=1)
        out = np.concatenate([per, env], axis=1) / self._state_scale
        return np.clip(out, self.state_low, self.state_high, out=out)

    # ------------------------------------------------------------------ pieces
    def _on_reset(self, mask) -> None:
        return None

    def _transmit(self, a: np.ndarray):
        return None, None

    def _extra_infos(self, rows=None) -> dict[str, np.ndarray]:
        """Hook: task-specific ``(num_envs, n_agents)`` infos (of the envs ``rows`` only)."""
        return {}

    def _before_sim(self, command: np.ndarray) -> np.ndarray:
        """Hook: the physical command actually applied (faults override it)."""
        return command

    def _after_sim(self) -> None:
        """Hook: after the simulator's step, before observations and rewards."""
        return None

    def _leading_s_reached_end(self) -> np.ndarray:
        """(num_envs,) whether the leading vehicle's virtual target reached its path's end."""
        s = self.sim.state[:, 0, st.S]
        return s >= self.sim.bank.lengths[self.sim.path_index[:, 0]]

    def _formation(self, o, rows=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Delta s, slot distance, slot xyz) per vehicle; zeros / NaN for the leader. ``rows``:
        only those envs (``o`` then describes them)."""
        slot = self.last_slot_xyz if rows is None else self.last_slot_xyz[rows]
        E, V = slot.shape[0], self.n_agents
        return np.zeros((E, V)), np.zeros((E, V)), slot

    def _safety(self, o, swept: bool = False) -> dict[str, np.ndarray]:
        """Grounding, separation and collision of every vehicle, each ``(num_envs, n_agents)``:
        at the current state, or (``swept``, after a step) the least over the step
        (:mod:`auv_envs.tasks.swept`)."""
        sim = self.sim
        z = sim.state[..., st.Z]
        # the vehicle's lateral distance from the pipeline: its lane's offset plus its y_e
        lateral = self._d + o.y_e
        seabed = seabed_depth_under(
            sim.pipeline_bank, sim.pipeline_index, o.sigma, lateral, self._slope
        )
        altitude = seabed - z
        if swept:
            end = (o.sigma, z, lateral)
            least = swept_altitude(sim, self._d, self._slope, end, self._level)
            altitude = np.minimum(altitude, least)
        out = {"altitude_m": altitude, "grounded": altitude <= 0.0}
        if self.n_agents > 1:
            q = sim.state[..., : st.Z + 1]
            diff = q[:, :, None, :] - q[:, None, :, :]
            dist = np.sqrt(np.einsum("esrk,esrk->esr", diff, diff))
            sep = np.min(np.where(self._pairs, dist, np.inf), axis=2)
            if swept:
                sep = np.minimum(sep, swept_separation(sim.track, q, self._pairs))
            out["min_separation_m"] = sep
            out["collision"] = sep < self.collision_distance_m
        else:
            out["collision"] = np.zeros_like(out["grounded"])
        return out

    def _rewards(self, zeros, s_prev, a):
        if self.compiled_rewards:
            return self._rewards_compiled(s_prev, a)
        return self._rewards_numpy(zeros, s_prev, a)

    def _rewards_compiled(self, s_prev, a, rows=None, ob=None, reuse=(False, False)):
        """:meth:`_rewards_numpy` by one compiled kernel (the same values), for every env or
        for the envs ``rows`` only (``ob``: their observables buffer, ``Simulator.observe_rows``;
        the task's last_* arrays are then updated in those rows: in copies, or in place for
        ``last_delta_s`` and ``last_slot_xyz`` where ``reuse[0]``, for ``last_terms`` where
        ``reuse[1]``; see :meth:`reset_rows`)."""
        sim = self.sim
        V = self.n_agents
        if rows is None:
            o = sim.observables()
            ob = sim._obs_buffer
            y, pipe, lead, vpidx = sim.state, sim.pipeline_index, self.leader, sim.path_index
            bits = sim.channel.bits_sent.copy() if sim.channel is not None else None
        else:
            o = observables_of(ob)
            y, pipe, vpidx = sim.state[rows], sim.pipeline_index[rows], sim.path_index[rows]
            lead = None if self.leader is None else self.leader[rows]
            bits = sim.channel.bits_sent[rows] if sim.channel is not None else None
        E = y.shape[0]
        if bits is None:
            bits = np.zeros((E, V))
        self.coverage.record(y[..., : st.Z + 1], y[..., st.PSI], o.sigma, pipe, o.s_e, lead, rows)
        delta_s, slot_dist, slot_xyz = self._formation(o, rows)
        T = self._codes.shape[0]
        stacked = np.empty((E, V, T))
        fout = np.empty((3, E, V))
        bout = np.empty((4, E, V), dtype=bool)
        has_prev = s_prev is not None
        pb, vb = sim.pipeline_bank, sim.bank
        kernel = tk.terms_parallel if E * V >= ck.PARALLEL_THRESHOLD else tk.terms_serial
        kernel(
            ob, y, np.cos(o.psi_e), self._ptab, pb.kmax, pb.ds, pb.n_samples, pb.lengths, pipe,
            self._d, float(self._slope), self.collision_distance_m, self.near_miss_distance_m,
            self._span, self.lost_distance_m, float(self.leader_speed), self._progress_scale,
            s_prev if has_prev else bits, has_prev, sim.track, sim._tables, vb.kmax, vb.ds,
            vb.n_samples, vb.lengths, vpidx, pb.psi_start, self._level, a, self._cmd_dim, bits,
            self._bits_scale, delta_s, slot_dist, self._codes, stacked, fout, bout,
        )  # fmt: skip
        rewards = stacked @ self.weights
        errors = (o.y_e, o.s_e, o.psi_e, o.depth_error, o.v_t)
        infos = info_dict(errors, fout[2], bits, delta_s, slot_dist, bout[2],
                          compiled_safety(fout, bout), self._extra_infos(rows), rewards,
                          term_views(self.term_names, stacked))  # fmt: skip
        if rows is None:
            self.last_delta_s, self.last_slot_xyz = delta_s, slot_xyz
            self.last_terms = stacked
        else:  # fresh arrays (unless reused): those handed out earlier are never written
            if not reuse[0]:
                self.last_delta_s = self.last_delta_s.copy()
                self.last_slot_xyz = self.last_slot_xyz.copy()
            self.last_delta_s[rows] = delta_s
            self.last_slot_xyz[rows] = slot_xyz
            if not reuse[1]:
                self.last_terms = self.last_terms.copy()
            self.last_terms[rows] = stacked
        return rewards, infos

    def _rewards_numpy(self, zeros, s_prev, a):
        """The reference: safety, formation, rewards and infos of every env (NumPy)."""
        sim, o = self.sim, self.sim.observables()
        y = sim.state
        E, V = self.num_envs, self.n_agents
        safety = self._safety(o, swept=s_prev is not None)
        self.coverage.update(
            y[..., : st.Z + 1], y[..., st.PSI], o.sigma, sim.pipeline_index, o.s_e, self.leader
        )
        distance = np.hypot(o.s_e, o.y_e)  # to the virtual target
        lost = distance > self.lost_distance_m
        failed = lost | safety["grounded"] | safety["collision"]
        v_lane = self.leader_speed / (1.0 + self._d * o.curvature)
        delta_s, slot_dist, slot_xyz = self._formation(o)
        self.last_delta_s, self.last_slot_xyz = delta_s, slot_xyz
        if s_prev is None:
            progress = zeros
        else:
            # capped at 1 (the nominal speed): flying faster than the mission earns nothing
            progress = np.minimum((y[..., st.S] - s_prev) * self._progress_scale, 1.0)
        motion = a[..., : self.action_map.command_dim]
        # a copy: the channel updates its arrays in place and infos must stay valid
        bits = sim.channel.bits_sent.copy() if sim.channel is not None else np.zeros((E, V))
        terms = {
            "cross_track": -np.abs(o.y_e),
            "along_track": -np.abs(o.s_e),
            "heading": np.cos(o.psi_e) - 1.0,
            "depth": -np.abs(o.depth_error),
            "speed": -np.abs(o.v_t - v_lane),
            "control_effort": -np.mean(motion * motion, axis=-1),
            "progress": progress,
            "failure": -failed.astype(float),
        }
        if "formation" in self.term_names:
            terms["formation"] = -np.abs(delta_s)
            terms["slot"] = -slot_dist
            terms["bits"] = -bits / (sim.channel.config.bandwidth_bps * self.dt_s)
            span = max(self.near_miss_distance_m - self.collision_distance_m, 1e-9)
            closeness = (self.near_miss_distance_m - safety["min_separation_m"]) / span
            terms["separation"] = -np.clip(closeness, 0.0, 1.0)
        stacked = np.stack([terms[n] for n in self.term_names], axis=-1)
        rewards = stacked @ self.weights
        errors = (o.y_e, o.s_e, o.psi_e, o.depth_error, o.v_t)
        infos = info_dict(errors, distance, bits, delta_s, slot_dist, lost, safety,
                          self._extra_infos(), rewards, terms)  # fmt: skip
        self.last_terms = stacked  # (E, V, n_terms) in term_names order
        return rewards, infos

    def _done(self, infos) -> tuple[np.ndarray, np.ndarray]:
        end = self._leading_s_reached_end()
        terminated = infos["lost"].any(axis=1) | end
        if self.terminate_on_grounding:
            terminated |= infos["grounded"].any(axis=1)
        if self.terminate_on_collision:
            terminated |= infos["collision"].any(axis=1)
        truncated = self.sim.step_count >= self.max_steps
        infos["reached_end"] = end
        return terminated, truncated

    # ------------------------------------------------------------------ rendering data
    def render_data(self, env_index: int = 0) -> dict:
        """What a top-view frame of env ``env_index`` shows (positions, links, slots, status)."""
        sim, e = self.sim, env_index
        o = sim.observables()
        V = self.n_agents
        links = None
        if sim.channel is not None and V > 1:
            age_rx = sim.time_s[e] - sim.channel.last_rx_time_s[e]
            links = np.clip(1.0 - age_rx / 1.0, 0.0, 1.0)
            np.fill_diagonal(links, 0.0)
        status = {
            "t [s]": float(sim.time_s[e]),
            "max |y_e| [m]": float(np.abs(o.y_e[e]).max()),
            "max |s_e| [m]": float(np.abs(o.s_e[e]).max()),
        }
        if V > 1:
            status["max |ds| [m]"] = float(np.abs(self.last_delta_s[e, 1:]).max())
        if sim.channel is not None:
            status["bits sent"] = int(sim.channel.bits_sent_total[e].sum())
        slots = self.last_slot_xyz[e, :, :2] if V > 1 else None
        return {
            "coverage": self.coverage.counts(e),
            "positions": sim.state[e, :, : st.Z + 1],
            "headings": sim.state[e, :, st.PSI],
            "links": links,
            "status": status,
            "slots": slots,
        }
