"""The batched core of the paper's analytic controllers: observations -> normalised actions.

:class:`AnalyticCore` maps a batch of a task's observations to its actions for one task's layout;
:class:`agents.AnalyticPolicy` wraps it for every env interface, and the envs fly their
reference vehicles with it (``FormationFollower-v0``'s other vehicles, the analytic leader of
:class:`auv_envs.vector.FormationSB3VecEnv`).

What it uses: the observation (:mod:`auv_envs.tasks.observations`: its exact components give
s_e, y_e, psi_e, u, v, r, c_c, s and, for followers, the received leader arc length s_1 with its
age) and the mission plan (the pipeline, the offsets d and l0, the leader speed v_1^d, the
gains, the vehicle model's limits and parameters, all from the env's options), never the
simulator's state. The speed commands are saturated at ``v_max`` = :func:`mission_speed_limit`
(1.5 m/s, the paper's, at the default mission; raised with the leader's highest mission speed,
so that the outer follower on the tightest bend keeps headroom, up to the vehicle's top speed);
with a mission speed profile (the formation's ``inspection_stops`` /
``speed_schedule``) the leader also reads its mission speed now from the task
(``task.leader_speed_now()``, mission data known to the leader only) and flies it, while the
followers keep the nominal v_1^d. Between receptions a follower predicts
``s_1 = s_1(t_rx) + v_1^d * age``
(``age`` = time since reception; since sending on a timestamped channel). A richer message
(:mod:`auv_envs.core.messages`) refines it: ``s_1(t_rx) + rate * age`` with the received rate
(``"arc_length_rate"``), and ``s_1(t_rx) + min(v_1^d age, max(next_stop - s_1(t_rx), 0))``
with the leader's next planned stop (``"next_stop"``); a learned message's first value is
decoded as s_1 / arc_scale_m, its further values are sent as 0. Before its first reception
(``never`` flag of the leader's message set) it assumes the leader is exactly where its own
slot puts it: it maps its own virtual target onto the pipeline,
``sigma_n(s) = s + d (psi_F(s) - psi_F1(0))`` (its generalised along-path length, the
inverse of ``g_n``; ``psi_F(s)`` is its lane's tangent angle, equal to the pipeline's at
``sigma_n``), and takes ``s_1 = sigma_n + l0``, so ``Delta s = 0``; it then flies
its lane at the mission speed with the feed-forward law, ``v_n^d = (1 - d c_c1(sigma_n)) v_1^d``
(``d`` positive left, ``c_c1`` positive for a left turn: the inner lane is shorter), whichever
variant is selected (the paper assumes continuous reception and has no fallback); the speed-rate
term of the law then pulls its target speed ``s_n'`` toward that value too, as if the leader were
in the slot and moving at ``v_1^d``. The same fallback applies once the age observation is
saturated (``age >= AGE_BOUND * AGE_SCALE = 64 s``): the true age is then unknown, and
dead-reckoning from a frozen age would make the follower stop and lose its lane's progress.

Leader failure (the env's ``leader_failure_time``): every follower applies the env's takeover
rule to what it hears. It coordinates with the lowest-numbered vehicle whose messages have not
been missing for ``leader_timeout_s`` (a leader not heard since the episode's start counts as
missing since then; a follower never heard from counts as alive, it only transmits once it
leads): with
``Delta s = g_n(sigma_L - (l0_n - l0_L)) - s_n`` from that vehicle's broadcast ``sigma_L``. When
no lower-numbered vehicle is alive, the follower itself leads: it flies its own lane at the
mission speed (the fallback above) and opens its transmit gate, broadcasting its generalised
along-path length. The lanes stay as they are, so the fleet keeps the lanes' lateral clearance
from a stopped leader. With the env's ``observed_senders="leader"`` a follower observes the
leader only: once the leader has been missing for ``leader_timeout_s`` every follower leads
itself (its own lane at the mission speed). With ``observed_senders="lead"`` the env has applied
the same rule to what each follower received: the observation holds the chosen vehicle's block,
its index (``lead_index``) and whether the follower leads itself (``lead_self``), and the law
reads them instead (the same actions as from the default layout). The commands come from
:class:`auv_envs.control.fleet_controller.FleetController` (dynamic level: through
``DynamicModel.inner_loop``) and are mapped back to normalised actions by the inverse of the
env's action map. The leading vehicle opens its transmit gate at every step (the paper's
continuous broadcast, thinned by ``broadcast_period_s``), the others keep theirs closed; in
``"learned"`` message mode it sends its generalised along-path length / arc_scale_m (for the
leader, its own s), which the followers decode as s_1.

A bank of pipelines (``pipeline="random"``, ``pipelines=[...]`` or a ``random_curvature`` bank
of ``count > 1``): every env flies its own pipeline of the bank for the episode. The mission's
map is known to the vehicles: the core reads each env's pipeline index (its position in the
bank, ``SimConfig.pipeline_specs``) from the task through ``pipeline_index_source``
(:func:`pipeline_index_source`), as it reads the mission speed through
``leader_speed_source``, and flies each env with the laws of that env's pipeline alone (its
lanes, the leader's path of the along-path map, ``v_max`` = :func:`mission_speed_limit` of that
pipeline): an env's actions are those of an ``AnalyticCore`` built on its pipeline, bit for bit.
The pipelines' tables are looked up row by row in one batch (:class:`PathBank`, the tables' own
arithmetic; ``FleetInputs.pipeline`` gives each row's pipeline to :class:`FleetController`);
where the pipelines' ``v_max`` differ (a mission faster than the paper's, whose outer follower
on a tight bend needs more), the envs are flown by one such core per ``v_max`` (built on first
use), the stateful laws' estimates staying per env in this core. One vehicle flies any bank
without the index (nothing of its law depends on the pipeline).

Actions are float64 (the action spaces are float32 Boxes; the envs accept both), so the
reconstruction loses no precision.

The commands are held for the env's step ``dt_s``: above 0.1 s they are the sampled-data
laws of :mod:`auv_envs.control.sampled` (the yaw-rate and speed commands averaged along the
laws' closed loop predicted over the step), so that the paper's behaviour holds at every
accepted dt (docs/method.md, section 9); at dt <= 0.1 s the laws are evaluated once, as
printed.

``path_variant="current_aware"`` (docs/method.md, section 8) replaces the path-following law of
the leader and the followers by one with an integral current estimate and crab-angle
compensation; the speed law (``variant``) is unchanged. It needs the path's tangent angle, which
it reads from the observation as ``psi_F = psi_B + beta - psi_e`` (``psi_B`` from ``sin_psi``,
``cos_psi``), so it works on any pipeline. The policy is then stateful: one estimate per env and
agent, updated at each ``act`` with the env's ``dt_s``, cleared by ``policy.reset()`` (all envs)
or ``policy.reset(envs=mask)``; ``act`` cannot see a vector env's auto-reset (see
:meth:`agents.AnalyticPolicy.reset`). The default (``path_variant="paper"``) is stateless and
bit-identical to the law without this option.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from auv_envs.control.fleet_controller import FleetController, FleetInputs
from auv_envs.control.gains import (
    PATH_VARIANTS,
    VARIANTS,
    CoordinationGains,
    CurrentAwareGains,
    PathFollowingGains,
)
from auv_envs.control.path_following import integrate_current_estimate
from auv_envs.core.frenet import speed_and_sideslip
from auv_envs.core.geometry import PathBank, PathTable, offset_table
from auv_envs.core.message_age import AGE_BOUND, AGE_SCALE
from auv_envs.core.messages import predicted_s1
from auv_envs.core.mission import controller_speed_limit, peak_mission_speed
from auv_envs.core.pipelines import make_pipeline
from auv_envs.core.vehicles import make_model

__all__ = ["AnalyticCore", "mission_speed_limit", "mission_speed_source", "pipeline_index_source"]


def mission_speed_limit(options, pipeline: PathTable) -> float:
    """The reference controllers' ``v_max`` (m/s) for a task's mission: 1.5 m/s (the paper's)
    up to a 1 m/s-like mission, raised with the leader's highest mission speed
    (``leader_speed_mps`` or the ``speed_schedule``'s peak) so that the follower on the outside
    of the pipeline's tightest bend keeps headroom, capped at the vehicle's top speed
    (:func:`auv_envs.core.mission.controller_speed_limit`)."""
    cfg = options.sim
    peak = peak_mission_speed(cfg.leader_speed_mps, getattr(options, "speed_profile", None))
    c_max = float(np.max(np.abs(pipeline.curvature)))
    return controller_speed_limit(peak, cfg.lateral_offsets_m, c_max, cfg.max_speed_mps)


class AnalyticCore:
    """Batched observation -> action map of the analytic controllers for one task's layout.

    Args:
        options: the task's options (mission plan: pipeline, offsets, speed, model, k1).
        layout: the task's :class:`~auv_envs.tasks.observations.ObservationLayout`.
        action_map: the task's :class:`~auv_envs.tasks.actions.ActionMap`.
        variant: ``"paper"`` or ``"feedforward"`` follower speed law.
        path_variant: ``"paper"`` (the printed path-following law, stateless) or
            ``"current_aware"`` (integral current estimate and crab angle, docs/method.md
            section 8; stateful: one estimate per env and agent, see :meth:`reset`).
        current_gains: gains of the ``current_aware`` law (default :class:`CurrentAwareGains`).
        leader_speed_source: a callable returning the leader's mission speed now ``(E,)``
            (m/s), e.g. ``FormationTask.leader_speed_now`` with a mission speed profile; the
            leader's row flies it, the followers keep the nominal v_1^d. None: constant.
        path_gains: the path-following gains (default: the paper's, ``k1`` from the env's
            ``virtual_target_gain``, ``v_max`` from the mission, :func:`mission_speed_limit`;
            a given ``k1`` must equal it).
        k_v: the followers' speed-adaptation gain (m/s, default
            :attr:`CoordinationGains.k_v`, the paper's 3.0).
        pipeline_index_source: a callable returning each env's pipeline index now ``(E,)``
            (integers in ``[0, number of pipelines)``, e.g. ``lambda: task.sim.pipeline_index``,
            :func:`pipeline_index_source`): needed by a formation on a bank of pipelines
            (module docstring), ignored with one pipeline or one vehicle.
    """

    #: the per-env states of the stateful laws (``(E, ...)`` arrays or None), kept by a
    #: bank's core and handed to its per-v_max cores row by row
    _state_names: tuple[str, ...] = ("current_estimate",)

    def __init__(
        self,
        options,
        layout,
        action_map,
        variant: str = "paper",
        path_gains: PathFollowingGains | None = None,
        path_variant: str = "paper",
        current_gains: CurrentAwareGains | None = None,
        leader_speed_source: Callable[[], np.ndarray] | None = None,
        k_v: float | None = None,
        pipeline_index_source: Callable[[], np.ndarray] | None = None,
    ):
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if path_variant not in PATH_VARIANTS:
            raise ValueError(f"path_variant must be one of {PATH_VARIANTS}, got {path_variant!r}")
        cfg = options.sim
        self.variant = variant
        #: () -> (E,) the leader's mission speed now (m/s), or None (constant v_1^d)
        self.leader_speed_source = leader_speed_source
        self.path_variant = path_variant
        self.current_gains = (
            (current_gains or CurrentAwareGains()) if path_variant == "current_aware" else None
        )
        self.dt_s = float(cfg.dt_s)
        #: (E, n_vehicles, 2) current estimates C_hat (m/s, east/north); None until the first act
        self.current_estimate: np.ndarray | None = None
        self.layout, self.action_map = layout, action_map
        self.n_vehicles = cfg.n_vehicles
        self.options = options
        self._laws_args = {"path_gains": path_gains, "path_variant": path_variant,
                           "current_gains": current_gains, "k_v": k_v}  # fmt: skip
        #: () -> (E,) each env's pipeline index, or None (one pipeline)
        self.pipeline_index_source = None
        specs = cfg.pipeline_specs
        bank = cfg.n_vehicles > 1 and len(specs) > 1
        if bank and (pipeline_index_source is None or not callable(pipeline_index_source)):
            raise ValueError(
                f"pipeline_index_source: the formation flies a bank of {len(specs)} "
                "pipelines (pipeline='random', pipelines=[...] or a random_curvature bank "
                "of count > 1), so the analytic controller needs each env's pipeline "
                "index: pass pipeline_index_source=a callable returning (num_envs,) "
                "indices, e.g. auv_envs.control.analytic.pipeline_index_source(task), got "
                f"{pipeline_index_source!r}"
            )
        if bank:
            self.pipeline_index_source = pipeline_index_source
        #: the pipelines this core flies (the bank's, in ``SimConfig.pipeline_specs`` order)
        flown = specs if bank else specs[:1]
        self.pipelines = [make_pipeline(s, cfg.table_spacing_m) for s in flown]
        pipeline = self.pipelines[0]
        #: groups of pipelines of equal v_max (a bank), flown by one per-group core each; None:
        #: this core flies all its pipelines itself
        self._groups: list[np.ndarray] | None = None
        self._cores: dict[int, AnalyticCore] = {}
        self._group_speed: np.ndarray | None = None
        self._group_pipe: np.ndarray | None = None
        if bank and path_gains is None:
            v_max = [mission_speed_limit(options, table) for table in self.pipelines]
            values = list(dict.fromkeys(v_max))
            if len(values) > 1:
                of = np.array([values.index(v) for v in v_max], dtype=np.intp)
                self._groups = [np.flatnonzero(of == g) for g in range(len(values))]
                self._group_of = of
                self._local = np.zeros(len(v_max), dtype=np.intp)
                for members in self._groups:
                    self._local[members] = np.arange(members.shape[0])
        self.d = np.asarray(cfg.lateral_offsets_m, dtype=float)
        self.l0 = np.asarray(cfg.along_track_offsets_m, dtype=float)
        self.leader_speed = cfg.leader_speed_mps
        #: message age after which a silent vehicle counts as failed (s): the env's own figure
        self.leader_timeout_s = float(getattr(options, "leader_timeout_s", 10.0))
        gains = path_gains or PathFollowingGains(
            k1=cfg.virtual_target_gain, v_max=mission_speed_limit(options, pipeline)
        )
        model = make_model(cfg.vehicle_model, cfg.kinematic, cfg.dynamic, cfg.heave, cfg.actuation)

        def controller(law: str) -> FleetController:
            return FleetController(
                self.pipelines if len(self.pipelines) > 1 else pipeline,
                self.d,
                self.l0,
                cfg.leader_speed_mps,
                model,
                gains,
                CoordinationGains(variant=law) if k_v is None else CoordinationGains(k_v, law),
                virtual_target_gain=cfg.virtual_target_gain,
                current_aware=self.current_gains,
                control_period_s=self.dt_s,
            )

        self.controller = controller(variant)
        #: the law of a follower that has received nothing yet (see the module docstring)
        self.fallback = self.controller if variant == "feedforward" else controller("feedforward")
        # each vehicle's lane (tangent angles only, for sigma_n(s)); same tables as the simulator
        self._lanes = PathBank([offset_table(pipeline, float(d)) for d in self.d])
        self._psi0 = float(pipeline.psi[0])
        if len(self.pipelines) > 1 and self._groups is None:
            # every pipeline's lanes, lane p * n_vehicles + n (same tables as the simulator)
            lanes = [offset_table(table, float(d)) for table in self.pipelines for d in self.d]
            self._bank_lanes = PathBank(lanes)
            self._bank_psi0 = np.array([float(table.psi[0]) for table in self.pipelines])
        ix, sc = layout.index, layout.scale
        self._cols = [ix[n] for n in ("s_e", "y_e", "psi_e", "u", "v", "r", "curvature", "s")]
        self._scales = sc[self._cols]
        self._msg = layout.shared_start if layout.shared and self.n_vehicles > 1 else None
        self._n_slots = getattr(layout, "n_message_slots", self.n_vehicles - 1)
        #: observed_senders="lead": the block is the chosen vehicle's (its index observed)
        self._lead_block = self._msg is not None and getattr(layout, "lead_block", False)
        # learned mode: the message is s / arc_scale; arc_length mode: sigma / arc_scale
        self._msg_scale = layout.arc_scale_m
        #: the message's fields; the scale of the second one where the prediction uses it
        self._fields = getattr(layout, "message_fields", ("s_1",))
        use = self._msg is not None and len(self._fields) > 1
        use = use and self._fields[1] in ("s_1_rate", "next_stop")
        self._extra_scale = float(layout.scale[layout.extra_slot(0, 1)]) if use else None
        self._last_extra = None
        self._s_col = ix["s"]
        self._heading_cols = [ix["sin_psi"], ix["cos_psi"]]

    def reset(self, envs: np.ndarray | None = None) -> None:
        """Clear the current estimates of every env (``envs=None``) or of the envs selected by
        ``envs`` (boolean mask ``(E,)`` or indices): call it for every env whose next
        observation starts a new episode. No-op for the paper's (stateless) law."""
        if envs is None:
            self.current_estimate = None
            return
        sel = np.asarray(envs)
        if sel.dtype != bool and not np.issubdtype(sel.dtype, np.integer) or sel.ndim != 1:
            raise ValueError(
                "envs must be a 1-D boolean mask (num_envs,) or an array of env indices, got "
                f"{envs!r}"
            )
        if self.current_estimate is None:
            return
        E = self.current_estimate.shape[0]
        if sel.dtype == bool and sel.shape != (E,):
            raise ValueError(f"envs mask must have shape ({E},), got {sel.shape}")
        if sel.dtype != bool and sel.size and (sel.min() < -E or sel.max() >= E):
            raise ValueError(f"envs indices must be in [0, {E}), got {sel.tolist()}")
        self.current_estimate[sel] = 0.0

    def _estimate_rows(self, E: int, K: int, who: np.ndarray) -> np.ndarray:
        """The stored estimates as FleetInputs rows ``(E*K, V, 2)`` (row b: agent ``who[b]``)."""
        V = self.n_vehicles
        if self.current_estimate is None:
            self.current_estimate = np.zeros((E, V, 2))
        elif self.current_estimate.shape[0] != E:
            raise ValueError(
                f"the current_aware policy holds estimates for {self.current_estimate.shape[0]} "
                f"env(s) but got observations of {E}; call reset() before changing the batch"
            )
        own = self.current_estimate[np.repeat(np.arange(E), K), who]  # (E*K, 2)
        return np.repeat(own[:, None, :], V, axis=1)

    def own_sigma(
        self, s: np.ndarray, who: np.ndarray, pipeline: np.ndarray | None = None
    ) -> np.ndarray:
        """Pipeline arc length (m) of vehicles ``who`` whose virtual targets are at lane arc
        lengths ``s`` (m): ``sigma_n = s + d_n (psi_Fn(s) - psi_F1(0))``, the inverse of the
        along-path map ``g_n`` (as ``Simulator.sigma_of``). On a bank, ``pipeline`` gives each
        row's pipeline index (default: the rows are env-major, ``E * K`` of them, each env's
        from ``pipeline_index_source``)."""
        if len(self.pipelines) == 1:
            psi = self._lanes.psi_at(who, s)
            return s + self.d[who] * (psi - self._psi0)
        s, who = np.asarray(s, dtype=float), np.asarray(who, dtype=np.intp)
        if pipeline is None:
            env_pipe = self.pipeline_indices()
            if s.shape[0] % env_pipe.shape[0]:
                raise ValueError(
                    f"own_sigma: {s.shape[0]} rows are not env-major rows of "
                    f"{env_pipe.shape[0]} env(s); pass pipeline= (one index per row)"
                )
            pipeline = np.repeat(env_pipe, s.shape[0] // env_pipe.shape[0])
        pipeline = np.asarray(pipeline, dtype=np.intp)
        out = np.empty(s.shape)
        if self._groups is not None:
            group = self._group_of[pipeline]
            for g in np.unique(group):
                m = group == g
                core = self._core_of(int(g))
                out[m] = core.own_sigma(s[m], who[m], self._local[pipeline[m]])
            return out
        psi = self._bank_lanes.psi_at(pipeline * self.n_vehicles + who, s)
        return s + self.d[who] * (psi - self._bank_psi0[pipeline])

    # ------------------------------------------------------------------ bank of pipelines
    @property
    def n_pipelines(self) -> int:
        """Number of pipelines this core flies (1 unless a formation on a bank)."""
        return len(self.pipelines)

    def pipeline_indices(self, num_envs: int | None = None) -> np.ndarray:
        """Each env's pipeline index now ``(E,)`` from ``pipeline_index_source`` (zeros of
        ``num_envs`` with one pipeline), checked: integers in ``[0, n_pipelines)``, ``E ==
        num_envs`` when given."""
        n = len(self.pipelines)
        if n == 1:
            return np.zeros(1 if num_envs is None else num_envs, dtype=np.intp)
        raw = np.asarray(self.pipeline_index_source())
        ok = raw.ndim == 1 and (num_envs is None or raw.shape[0] == num_envs)
        if ok and raw.size and not np.issubdtype(raw.dtype, np.integer):
            ok = bool(np.all(raw == np.floor(raw)))
        idx = raw.astype(np.intp) if ok else raw
        if not ok or (idx.size and (idx.min() < 0 or idx.max() >= n)):
            want = "(num_envs,)" if num_envs is None else f"({num_envs},)"
            raise ValueError(
                f"pipeline_index_source must return {want} integer pipeline indices in "
                f"[0, {n}), got {raw!r}"
            )
        return idx

    def _core_of(self, g: int) -> AnalyticCore:
        """The core of the bank's pipelines of group ``g`` (one ``v_max``), built on first use."""
        core = self._cores.get(g)
        if core is None:
            tables = [self.pipelines[p] for p in self._groups[g]]
            if len(tables) == 1:
                sim = self.options.sim.replace(pipeline=tables[0], pipelines=None)
            else:
                sim = self.options.sim.replace(pipeline=tables[0], pipelines=tuple(tables))
            source = None
            if self.leader_speed_source is not None:
                source = self._group_leader_speed
            core = self._for_pipeline(
                dataclasses.replace(self.options, sim=sim), source, self._group_pipeline
            )
            self._cores[g] = core
        return core

    def _group_leader_speed(self) -> np.ndarray:
        """The leader's mission speed now of the envs a per-group core is acting for."""
        return self._group_speed

    def _group_pipeline(self) -> np.ndarray:
        """The pipeline indices (in their group) of the envs a per-group core is acting for."""
        return self._group_pipe

    def _for_pipeline(
        self, options, leader_speed_source, pipeline_index_source=None
    ) -> AnalyticCore:
        """A core of this kind with this core's arguments on ``options`` (some of the bank's
        pipelines); subclasses with their own arguments override it."""
        if (
            type(self)._for_pipeline is AnalyticCore._for_pipeline
            and type(self) is not AnalyticCore
        ):
            raise NotImplementedError(
                f"{type(self).__name__} must define _for_pipeline to fly a bank of pipelines"
            )
        return AnalyticCore(
            options, self.layout, self.action_map, self.variant,
            leader_speed_source=leader_speed_source, pipeline_index_source=pipeline_index_source,
            **self._laws_args,
        )  # fmt: skip

    def _on_groups(self, method: str, obs: np.ndarray, agents: np.ndarray | None) -> np.ndarray:
        """``method`` of each env's per-group core on that env's rows, the per-env states
        handed in and taken back (module docstring)."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 3:
            raise ValueError(
                f"obs must be (num_envs, n_agents, {self.layout.dim}), got {obs.shape}"
            )
        E = obs.shape[0]
        pipe = self.pipeline_indices(E)
        group = self._group_of[pipe]
        for name in self._state_names:
            held = getattr(self, name)
            if held is not None and held.shape[0] != E:
                raise ValueError(
                    f"the {type(self).__name__} holds {name} for {held.shape[0]} env(s) but "
                    f"got observations of {E}; call reset() before changing the batch"
                )
        speed = None
        if self.leader_speed_source is not None:
            speed = np.asarray(self.leader_speed_source(), dtype=float)
        out = None
        for g in np.unique(group):
            rows = np.flatnonzero(group == g)
            core = self._core_of(int(g))
            self._group_pipe = self._local[pipe[rows]]
            if speed is not None:
                self._group_speed = speed[rows]
            for name in self._state_names:
                held = getattr(self, name)
                setattr(core, name, None if held is None else held[rows])
            res = getattr(core, method)(obs[rows], agents)
            for name in self._state_names:
                part = getattr(core, name)
                if part is None:
                    continue
                if getattr(self, name) is None:
                    setattr(self, name, np.zeros((E,) + part.shape[1:], dtype=part.dtype))
                getattr(self, name)[rows] = part
            if out is None:
                out = np.empty((E,) + res.shape[1:], dtype=res.dtype)
            out[rows] = res
        return out

    def _inputs(self, obs: np.ndarray, agents: np.ndarray | None):
        """``(FleetInputs with E*K batch rows, who (E*K,), fallback rows (E*K,) bool)``."""
        obs = np.asarray(obs, dtype=np.float64)
        E, K, D = obs.shape
        V = self.n_vehicles
        agents = np.arange(K) if agents is None else np.asarray(agents, dtype=np.intp)
        if agents.shape != (K,) or D != self.layout.dim:
            raise ValueError(
                f"obs must be (num_envs, {agents.shape[0]}, {self.layout.dim}), got {obs.shape}"
            )
        x = obs.reshape(E * K, D)
        phys = x[:, self._cols] * self._scales
        s_e, y_e, psi_e, u, v, r, curv, s = phys.T
        v_t, beta = speed_and_sideslip(u, v)
        who = np.tile(agents, E)
        # each row's pipeline (a bank; rows are env-major), None with one pipeline
        pipe = np.repeat(self.pipeline_indices(E), K) if len(self.pipelines) > 1 else None
        fallback = np.zeros(E * K, dtype=bool)
        leading = who == 0
        if self._msg is not None:
            lead, value, age, heard_nothing = self._leading_vehicle(x, who)
            leading = lead == who
            stale = age >= AGE_BOUND * AGE_SCALE  # age clipped: unknown beyond 64 s
            fallback = (heard_nothing | stale | leading) & (who != 0)
            slot = self.own_sigma(s, who, pipe) + self.l0[who]  # Delta s = 0 by construction
            # s_1 the controller expects: the leading vehicle's generalised along-path length
            # predicted to now, shifted by its own l0 so that g_n(s_1 - l0_n) is n's slot
            heard = predicted_s1(self._fields, value, self._last_extra, age,
                                 self.leader_speed) + self.l0[lead]  # fmt: skip
            leader_s = np.where(fallback, slot, heard)
            leader_s = np.where(who == 0, s, leader_s)  # the leader's row ignores it
        else:
            leader_s = s

        def rows(a: np.ndarray) -> np.ndarray:  # every vehicle row of batch entry b = agent b
            return np.repeat(a[:, None], V, axis=1)

        inp = FleetInputs(
            rows(s_e),
            rows(y_e),
            rows(psi_e),
            rows(v_t),
            rows(curv),
            rows(s),
            leader_s,
            np.repeat(np.stack([u, v, r], -1)[:, None, :], V, axis=1),
        )
        inp.pipeline = pipe
        if self.leader_speed_source is not None:
            inp.leader_speed_now = np.repeat(np.asarray(self.leader_speed_source(), float), K)
        if self.current_gains is not None:
            # psi_F = psi_W - psi_e = psi_B + beta - psi_e (from the observation, any pipeline)
            psi_b = np.arctan2(x[:, self._heading_cols[0]], x[:, self._heading_cols[1]])
            inp.path_angle = rows(psi_b + beta - psi_e)
            inp.current_estimate = self._estimate_rows(E, K, who)
        return inp, who, fallback, leading

    def _leading_vehicle(self, x: np.ndarray, who: np.ndarray):
        """The vehicle each observer coordinates with, by the takeover rule (module docstring):
        ``(lead, value (m), age (s), heard_nothing)`` per row. The lowest-numbered vehicle whose
        messages have not been missing for ``leader_timeout_s`` leads (the leader's age counts
        from the episode's start until it is first heard); a follower never heard from counts
        as alive."""
        n = x.shape[0]
        if self._lead_block:
            return self._lead_from_block(x, who)
        lead = who.copy()
        value, age, extra = np.zeros(n), np.zeros(n), np.zeros(n)
        never = np.zeros(n, dtype=bool)
        found = np.zeros(n, dtype=bool)
        # lower-numbered vehicle k sits in message slot k (observed_senders="leader": the
        # leader alone, slot 0: no follower can lead another one)
        for k in range(self._n_slots):
            col = self._msg + 3 * k
            v_k = x[:, col] * self._msg_scale
            a_k = x[:, col + 1] * AGE_SCALE
            n_k = x[:, col + 2] > 0.5
            # the leader must be heard within the timeout (never heard: the age is the time
            # since the start); a follower never heard is presumed alive (it only transmits
            # once it leads), one heard and then silent for the timeout is not
            alive = (a_k < self.leader_timeout_s) | (n_k & (k > 0))
            take = ~found & (k < who) & alive
            lead[take], value[take], age[take], never[take] = k, v_k[take], a_k[take], n_k[take]
            if self._extra_scale is not None:
                col = self.layout.extra_slot(k, 1)
                extra[take] = x[take, col] * self._extra_scale
            found |= take
        self._last_extra = extra if self._extra_scale is not None else None
        return lead, value, age, never

    def _lead_from_block(self, x: np.ndarray, who: np.ndarray):
        """:meth:`_leading_vehicle` from the ``observed_senders="lead"`` layout, whose block is
        already the chosen vehicle's (the env applied the same rule): its ``lead_index``, its
        (value, age, never), nothing where the row leads itself (``lead_self``)."""
        col = self._msg
        own = x[:, col + 3] > 0.5
        lead = np.where(own, who, self.layout.lead_of(x))
        value = np.where(own, 0.0, x[:, col] * self._msg_scale)
        age = np.where(own, 0.0, x[:, col + 1] * AGE_SCALE)
        never = (x[:, col + 2] > 0.5) & ~own
        self._last_extra = None
        if self._extra_scale is not None:
            extra = x[:, self.layout.extra_slot(0, 1)] * self._extra_scale
            self._last_extra = np.where(own, 0.0, extra)
        return lead, value, age, never

    def delta_s(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """The coordination error Delta s (m) each vehicle's controller works with, ``(E, K)``,
        reconstructed from ``obs (E, K, obs_dim)`` as in :meth:`act` (0 for the leader)."""
        if self._groups is not None:
            return self._on_groups("delta_s", obs, agents)
        inp, who, fallback, _ = self._inputs(obs, agents)
        ctl = self.controller
        s_dot = ctl.path_gains.k1 * inp.s_e + inp.v_t * np.cos(inp.psi_e)
        ds = ctl.desired_speeds(inp, s_dot)[2][np.arange(who.shape[0]), who]
        return ds.reshape(np.shape(obs)[:2])

    def act(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """``obs (E, K, obs_dim)`` of the vehicles ``agents`` (K indices; all when None) ->
        normalised actions ``(E, K, act_dim)`` (float64); on a bank each env by the core of
        its pipeline."""
        if self._groups is not None:
            return self._on_groups("_act_one", obs, agents)
        return self._act_one(obs, agents)

    def _act_one(self, obs: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """:meth:`act` on this core's one pipeline (subclasses override this one)."""
        E, K = np.shape(obs)[:2]
        inp, who, fallback, leading = self._inputs(obs, agents)
        x = np.asarray(obs, dtype=np.float64).reshape(E * K, -1)
        cmd, _, rate = self.controller.commands_and_estimate_rate(inp)  # (E*K, V, C)
        if self.fallback is not self.controller and fallback.any():
            sub = FleetInputs(*(getattr(inp, f)[fallback] for f in _INPUT_FIELDS))
            if inp.pipeline is not None:
                sub.pipeline = inp.pipeline[fallback]
            if rate is not None:
                sub.path_angle = inp.path_angle[fallback]
                sub.current_estimate = inp.current_estimate[fallback]
            cmd[fallback], _, sub_rate = self.fallback.commands_and_estimate_rate(sub)
            if rate is not None:
                rate[fallback] = sub_rate
        rows = np.arange(E * K)
        cmd = cmd[rows, who]
        if rate is not None:
            own = self.current_estimate[np.repeat(np.arange(E), K), who]
            own = integrate_current_estimate(own, rate[rows, who], self.dt_s, self.current_gains)
            self.current_estimate[np.repeat(np.arange(E), K), who] = own
        am = self.action_map
        out = np.zeros((E * K, am.dim))  # a learned message's further values: 0
        out[:, : am.command_dim] = np.clip(am.to_normalised(cmd), -1.0, 1.0)
        if am.gate_index is not None:  # the leading vehicle broadcasts, the others listen
            out[:, am.gate_index] = np.where(leading, 1.0, -1.0)
        if am.message_index is not None:  # learned mode: its generalised along-path length
            sigma = self.own_sigma(x[:, self._s_col] * self._msg_scale, who, inp.pipeline)
            sigma = sigma / self._msg_scale
            out[:, am.message_index] = np.where(leading, sigma, 0.0)
        return out.reshape(E, K, am.dim)


_INPUT_FIELDS = ("s_e", "y_e", "psi_e", "v_t", "curvature", "s", "leader_s", "body_velocity")


def mission_speed_source(task) -> Callable[[], np.ndarray] | None:
    """``task.leader_speed_now`` when the task flies a mission speed profile (the formation's
    ``inspection_stops`` / ``speed_schedule``), else None (the constant v_1^d)."""
    if getattr(task, "mission", None) is None:
        return None
    return task.leader_speed_now


def pipeline_index_source(task) -> Callable[[], np.ndarray] | None:
    """``() -> task.sim.pipeline_index`` (each env's pipeline index now, ``(num_envs,)``) when
    the task's simulator flies more than one pipeline, else None."""
    sim = getattr(task, "sim", None)
    if sim is None or len(getattr(sim, "pipelines", ())) < 2:
        return None
    return lambda: task.sim.pipeline_index
