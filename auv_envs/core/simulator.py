"""The batched simulator: many independent scenarios, each with a fleet of vehicles.

State is one array ``(num_envs, n_vehicles, STATE_DIM)`` (layout: :mod:`auv_envs.core.state`),
stepped by one call with no Python loop over environments or vehicles. Each step:

1. the command ``(num_envs, n_vehicles, command_dim)`` (physical units) is checked (shape,
   finiteness) and saturated to the actuator limits;
2. vehicle states and virtual targets are integrated together over ``dt_s`` by the configured
   integrator (RK4 by default) with the command held (zero-order hold), in ``n_substeps`` equal
   substeps (see below); the virtual target moves with ``s' = k1 s_e + v_t cos psi_e``
   evaluated at every stage, then is clamped to the end of its path (it may run back along the
   straight extension before the start, so that a vehicle that starts behind the pipeline joins
   its extension without breaking the Lyapunov decrease);
3. within that integration the depth autopilot tracks the path's depth at the virtual target: at
   every stage the depth reference ``z_ref(s)``, the seabed slope ``dz/ds(s)`` and so the
   reference depth rate ``dz/ds(s) s'`` (fed forward) are read at that stage's own ``s``, so
   depth converges at the integrator's order (the depth profile is a C1 cubic Hermite
   interpolant, :class:`~auv_envs.core.geometry.PathBank`); after every substep the sea surface
   is a hard boundary: a vehicle whose depth would be negative is held at ``z = 0`` with
   ``w = max(w, 0)`` (buoyancy holds a vehicle there), so depth is never negative;
4. every vehicle's position and virtual-target arc length at the start of each substep are kept
   in ``track`` (the task's swept separation and grounding checks, :mod:`auv_envs.tasks.base`);
5. the ocean current and the acoustic channel advance (the channel delivers what was sent this
   step after its propagation delay, within the budget, through the loss model).

Substeps: ``n_substeps = ceil(dt_s / max_substep_s)``, with ``max_substep_s`` from
:func:`~auv_envs.core.integrators.max_stable_step` over the model's stiffest time constants
(``VehicleModel.time_constants_s``: the damping at the largest reachable speeds, and the heave
autopilot) and the virtual target's ``1 / k1``, computed once per model. The kinematic model at
``dt_s = 0.1`` takes one substep (identical to a plain step); the dynamic model's yaw damping at
its reachable yaw rate (with the fins' lift at the terminal speed: time constant 0.089 s with the
defaults) gives 1 RK4 substep at 0.1 s and 17 at 2 s (underactuated: 0.100 s, 1 and 15), so no
accepted ``dt_s`` diverges.

The simulator knows no RL library. Observation and reward functions (layer 3) read
:meth:`Simulator.observables`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_envs.core import kernels
from auv_envs.core import state as st
from auv_envs.core.channel import AcousticChannel
from auv_envs.core.config import SimConfig
from auv_envs.core.current import OceanCurrent
from auv_envs.core.frenet import (
    frenet_errors,
    speed_and_sideslip,
    virtual_target_rate,
    wrap_angle,
)
from auv_envs.core.geometry import PathBank, PathTable, offset_table
from auv_envs.core.integrators import get_integrator, max_stable_step, substep_count
from auv_envs.core.pipelines import make_pipeline
from auv_envs.core.random import BatchedRandom
from auv_envs.core.seabed import apply_profile
from auv_envs.core.validation import check_num_envs, check_range
from auv_envs.core.vehicles import VehicleModel, make_model
from auv_envs.core.vehicles.heave import heave_acceleration
from auv_envs.core.world import check_in_water, start_arc_bounds


@dataclass
class Observables:
    """Derived quantities of the current state, each ``(num_envs, n_vehicles)`` (SI units)."""

    v_t: np.ndarray  #: signed total speed through the water (m/s)
    beta: np.ndarray  #: sideslip (rad)
    course: np.ndarray  #: psi_W = psi_B + beta (rad)
    s_e: np.ndarray  #: along-track error to the virtual target (m)
    y_e: np.ndarray  #: cross-track error, + left of the path (m)
    psi_e: np.ndarray  #: heading (course) error, wrapped (rad)
    depth_error: np.ndarray  #: z - z_ref, + too deep (m)
    s_dot: np.ndarray  #: virtual-target speed (m/s)
    curvature: np.ndarray  #: path curvature at the virtual target (1/m)
    path_heading: np.ndarray  #: psi_F at the virtual target (rad, unwrapped)
    sigma: (
        np.ndarray
    )  #: pipeline arc length of the virtual target (m): generalised along-path length
    target_xyz: np.ndarray  #: virtual-target position (num_envs, n_vehicles, 3) (m)


def observables_of(ob: np.ndarray) -> Observables:
    """The :class:`Observables` views of a compiled observables buffer ``(E, V, 14)`` (the
    columns of ``kernels.OBS_FIELDS``)."""
    return Observables(*(ob[..., i] for i in range(11)), target_xyz=ob[..., 11:14])


def build_paths(config: SimConfig) -> tuple[list[PathTable], list[PathTable]]:
    """(pipelines, vehicle paths); vehicle path ``p * n_vehicles + v`` belongs to pipeline p.

    Raises ``ValueError`` naming the offending ``lateral_offsets_m`` entry when an offset folds
    a pipeline (radius of curvature on its side not larger than the offset), and the offending
    ``altitudes_m`` / ``start.positions_m`` entry when a path or a start lies outside the water
    column (:func:`auv_envs.core.world.check_in_water`).
    """
    seabed = config.seabed
    slope = seabed.slope if seabed is not None else 0.0
    pipes = [
        apply_profile(make_pipeline(spec, config.table_spacing_m), seabed)
        for spec in config.pipeline_specs
    ]
    paths = []
    for p, pipe in enumerate(pipes):
        for v, (d, h) in enumerate(zip(config.lateral_offsets_m, config.altitudes_m, strict=True)):
            name = f"lateral_offsets_m[{v}] on pipeline {p}"
            # altitude above the local seabed, which lies d tan(slope) deeper at the lane
            paths.append(offset_table(pipe, d, h - d * slope, name=name))
    check_in_water(config, pipes, paths)
    return pipes, paths


def hold_at_surface(state: np.ndarray) -> None:
    """In place: a vehicle above the sea surface (depth z < 0) is put on it, ``z = 0``, and may
    only move down from there, ``w = max(w, 0)`` (depth positive down). Others are untouched."""
    above = state[..., st.Z] < 0.0
    if np.any(above):
        state[..., st.Z] = np.where(above, 0.0, state[..., st.Z])
        state[..., st.W] = np.where(above, np.maximum(state[..., st.W], 0.0), state[..., st.W])


def resolve_backend(name: str) -> str:
    """ "numba" or "numpy" for a config's backend ("auto" picks Numba when it is installed)."""
    if name == "numba" and not kernels.HAVE_NUMBA:
        raise ValueError('backend="numba" needs Numba: pip install "auv_envs[fast]"')
    if name == "auto":
        return "numba" if kernels.HAVE_NUMBA else "numpy"
    return name


#: redraws of a row's horizontal start noise while its vehicles start too close (then shrunk)
START_REDRAWS = 16
#: halvings of a row's start noise tried after the redraws (then it starts without noise)
START_SHRINK_STEPS = 8
#: most arc lengths per pipeline at which a drawn start arc length's slots are checked
START_CHECK_POINTS = 1024


class Simulator:
    """Batched simulation of ``num_envs`` scenarios of ``config.n_vehicles`` vehicles each.

    ``min_start_separation_m`` (m, default 0: unchecked): no reset starts two vehicles closer
    than this 3-D distance (the formation tasks pass their ``collision_distance_m``, named in
    the errors by ``separation_name``). A row whose horizontal start noise puts two vehicles
    closer gets fresh noise from its own stream (up to :data:`START_REDRAWS` draws), then its
    last noise halved until it fits (up to :data:`START_SHRINK_STEPS` times), then none: so a
    start stays a function of the env's seed, the same on both backends, and the rows whose
    first draw fits are unchanged. A configuration whose vehicles start too close without any
    noise is refused at construction with a ``ValueError`` naming the options.
    """

    def __init__(
        self,
        config: SimConfig,
        num_envs: int = 1,
        min_start_separation_m: float = 0.0,
        separation_name: str = "min_start_separation_m",
    ):
        self.config = config
        self.num_envs = check_num_envs(num_envs)
        self.n_vehicles = config.n_vehicles
        self.min_start_separation_m = check_range(
            separation_name, min_start_separation_m, 0.0, unit="m"
        )
        self._separation_name = separation_name
        self._diagonal = np.eye(self.n_vehicles, dtype=bool)
        self._model = make_model(config.vehicle_model, config.kinematic, config.dynamic,
                                 config.heave, config.actuation)  # fmt: skip
        self.pipelines, self.paths = build_paths(config)
        self.bank = PathBank(self.paths)
        self.pipeline_bank = PathBank(self.pipelines)
        #: (lo, hi) per pipeline of a start arc length drawn per episode, or None
        self._start_arc = start_arc_bounds(config, self.pipelines)
        self._integrate = get_integrator(config.integrator)
        E, V = self.num_envs, self.n_vehicles
        self.lateral_offsets = np.asarray(config.lateral_offsets_m)
        self.along_track_offsets = np.asarray(config.along_track_offsets_m)
        self.state = np.zeros((E, V, st.STATE_DIM))
        self.time_s = np.zeros(E)
        self.step_count = np.zeros(E, dtype=np.int64)
        self.pipeline_index = np.zeros(E, dtype=np.intp)
        self.path_index = np.tile(np.arange(V, dtype=np.intp), (E, 1))
        self.rng = BatchedRandom(E)
        self.current = OceanCurrent(config.current, E)
        self.channel = AcousticChannel(config.channel, E, V) if config.channel else None
        self.last_command = np.zeros((E, V, self.model.command_dim))
        self._obs: Observables | None = None
        #: ``_obs_buffer`` holds the observables of the current state (compiled backend)
        self._obs_ready = False
        self.backend = resolve_backend(config.backend)
        self._update_substeps()
        #: ``(num_envs, n_vehicles, n_substeps, 4)``: x, y, z (m) and the virtual target's arc
        #: length s (m) of every vehicle at the start of each substep of the last step (index 0:
        #: the start of the step; its end is ``state``), for the swept safety checks
        #: (:mod:`auv_envs.tasks.base`); meaningful after a step (zeros before the first)
        self.track = np.zeros((E, V, self.n_substeps, 4))
        if self.backend == "numba":
            self._tables = kernels.pack_tables(self.bank)
            self._pipe_tables = kernels.pack_tables(self.pipeline_bank)  # the resets' look-ups
            self.model = self._model  # packs the kernel's parameters
            self._integ = 0 if config.integrator == "euler" else 1
            parallel = E * V >= kernels.PARALLEL_THRESHOLD
            self._step_kernel = kernels.step_parallel if parallel else kernels.step_serial
            self._obs_kernel = kernels.observe_parallel if parallel else kernels.observe_serial
        if self.min_start_separation_m > 0.0 and V > 1:
            self._check_start_separation()

    @property
    def model(self) -> VehicleModel:
        """The vehicle model (shared by all vehicles); assigning one re-packs the kernels."""
        return self._model

    @model.setter
    def model(self, model: VehicleModel) -> None:
        want = (self.config.vehicle_model, self.config.actuation)
        if not isinstance(model, VehicleModel) or (
            model.name, getattr(model, "actuation", "full")) != want:  # fmt: skip
            raise ValueError(
                f"model must be a {want[0]} VehicleModel of actuation {want[1]!r} "
                "(config.vehicle_model, config.actuation)"
            )
        self._model = model
        self._update_substeps()
        if self.backend == "numba":
            self._params = kernels.pack_params(model, self.config.virtual_target_gain)
            self._code = kernels.model_code(model)

    def _update_substeps(self) -> None:
        """Set ``max_substep_s`` (s) and ``n_substeps`` from the model's stiffness (see module)."""
        tcs = tuple(self._model.time_constants_s()) + (1.0 / self.config.virtual_target_gain,)
        self.max_substep_s = max_stable_step(self.config.integrator, tcs)
        self.n_substeps = substep_count(self.config.dt_s, self.max_substep_s)

    @property
    def n_substeps(self) -> int:
        """Equal substeps per step (see module); setting it (e.g. to study convergence in the
        substep) resizes :attr:`track` to match."""
        return self._n_substeps

    @n_substeps.setter
    def n_substeps(self, n: int) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n_substeps must be an integer >= 1, got {n!r}")
        self._n_substeps = int(n)
        track = getattr(self, "track", None)
        if track is not None and track.shape[2] != self._n_substeps:
            self.track = np.zeros(track.shape[:2] + (self._n_substeps, 4))

    # ------------------------------------------------------------------ reset
    def reset(self, seeds: np.ndarray | None = None, mask: np.ndarray | None = None) -> None:
        """Reset the environments in ``mask`` (all when None); ``seeds`` re-key their streams.

        Draws per env, in order: the pipeline (several), the start noise, the start arc length
        (when drawn), fresh start noise where the vehicles would start closer than
        ``min_start_separation_m`` (class docstring), then the current's."""
        E, V = self.num_envs, self.n_vehicles
        mask = np.ones(E, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (E,):
            raise ValueError(f"mask must have shape ({E},), got {mask.shape}")
        rows = np.flatnonzero(mask)  # indices: cheaper than the mask for a few of many envs
        n = rows.shape[0]
        if n == 0:
            return
        if seeds is not None:
            self.rng.seed(seeds, rows)
        start = self.config.start
        if len(self.pipelines) > 1:
            choice = np.floor(self.rng.uniform((), rows) * len(self.pipelines)).astype(np.intp)
            self.pipeline_index[rows] = choice
        pipe = self.pipeline_index[rows]
        self.path_index[rows] = pipe[:, None] * V + np.arange(V)
        pidx = self.path_index[rows]
        noise = self.rng.uniform((V, 4), rows) * 2.0 - 1.0  # (n, V, 4) in [-1, 1)
        x = np.zeros((n, V, st.STATE_DIM))
        if start.positions_m is not None:
            base = np.broadcast_to(np.asarray(start.positions_m), (n, V, 3)).copy()
            heading = np.broadcast_to(np.asarray(start.headings_rad, dtype=float), (n, V)).copy()
        else:
            s0 = None
            if self._start_arc is not None:  # the leader's start arc length drawn per episode
                lo, hi = self._start_arc[0][pipe], self._start_arc[1][pipe]
                s0 = np.minimum(lo + (hi - lo) * self.rng.uniform((), rows), hi)
            base, psi = self._slot_poses(pipe, s0)
            heading = psi + np.asarray(start.headings_rad, dtype=float)
        pos = base.copy()
        pos[..., :2] += start.position_noise_m * noise[..., :2]
        if self.min_start_separation_m > 0.0 and V > 1:
            self._separate_start(rows, base, pos)
        heading = heading + start.heading_noise_rad * noise[..., 2]
        x[..., st.X : st.Z + 1] = pos
        x[..., st.PSI] = wrap_angle(heading)
        x[..., st.U] = np.maximum(start.speed_mps + start.speed_noise_mps * noise[..., 3], 0.0)
        x[..., st.S] = self._closest_arc_length(pidx, pos[..., :2])
        self.state[rows] = x
        self.time_s[rows] = 0.0
        self.step_count[rows] = 0
        self.last_command[rows] = 0.0
        self.current.reset(rows, self.rng.view(rows))
        if self.channel is not None:
            self.channel.reset(mask)
        self._obs = None
        self._obs_ready = False

    def _slot_poses(self, pipe: np.ndarray, s0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The fleet in its formation slots without noise: positions ``(n, V, 3)`` (x, y,
        depth, m) and path headings ``(n, V)`` (rad) on pipelines ``pipe`` ``(n,)`` with the
        leader at arc length ``s0`` ``(n,)`` (m), or at ``start.arc_length_m`` when None."""
        V = self.n_vehicles
        pidx = pipe[:, None] * V + np.arange(V, dtype=np.intp)
        if s0 is not None:
            sigma = s0[:, None] - self.along_track_offsets  # (n, V) leader-path arc lengths
            psi = self._lookup(self.pipeline_bank, np.repeat(pipe[:, None], V, axis=1), sigma)[3]
            s_own = sigma - self.lateral_offsets * (psi - self.pipeline_bank.psi_start[pipe, None])
            pt = self._lookup(self.bank, pidx, s_own)
        else:
            sigma = self.config.start.arc_length_m - self.along_track_offsets  # leader path
            s_own = sigma - self.lateral_offsets * (
                self._lookup_psi(pipe, sigma) - self.pipeline_bank.psi_start[pipe, None]
            )
            pt = self._lookup(self.bank, pidx, np.broadcast_to(s_own, pidx.shape))
        return np.moveaxis(pt[:3], 0, -1).copy(), pt[3]

    def _too_close(self, pos: np.ndarray) -> np.ndarray:
        """``(m,)`` bool: rows of positions ``(m, V, 3)`` (m) where two vehicles are closer
        than ``min_start_separation_m`` (3-D distance, as the tasks' collision check)."""
        diff = pos[:, :, None, :] - pos[:, None, :, :]
        dist = np.sqrt(np.einsum("esrk,esrk->esr", diff, diff))
        dist[:, self._diagonal] = np.inf
        return np.min(dist, axis=(1, 2)) < self.min_start_separation_m

    def _separate_start(self, rows: np.ndarray, base: np.ndarray, pos: np.ndarray) -> None:
        """In place: the rows of start positions ``pos`` ``(n, V, 3)`` (``base`` without the
        noise) whose vehicles are closer than ``min_start_separation_m`` get fresh horizontal
        noise from their own streams, up to :data:`START_REDRAWS` times; a row still too close
        then keeps its last noise scaled by 1/2, 1/4, ... (the first that fits, up to
        :data:`START_SHRINK_STEPS` halvings), and else starts without noise. A start that is
        too close even without noise raises ``ValueError`` (the construction check refuses
        such configurations; see :meth:`_check_start_separation`)."""
        bad = np.flatnonzero(self._too_close(pos))
        if bad.size == 0:
            return
        V, width = self.n_vehicles, self.config.start.position_noise_m
        noise = np.zeros((bad.size, V, 2))
        if width > 0.0:
            for _ in range(START_REDRAWS):
                noise = self.rng.uniform((V, 2), rows[bad]) * 2.0 - 1.0
                pos[bad, :, :2] = base[bad, :, :2] + width * noise
                keep = self._too_close(pos[bad])
                bad, noise = bad[keep], noise[keep]
                if bad.size == 0:
                    return
            for k in range(1, START_SHRINK_STEPS + 1):
                pos[bad, :, :2] = base[bad, :, :2] + (width * 0.5**k) * noise
                keep = self._too_close(pos[bad])
                bad, noise = bad[keep], noise[keep]
                if bad.size == 0:
                    return
        pos[bad] = base[bad]
        still = bad[self._too_close(pos[bad])]
        if still.size:
            e = int(rows[still[0]])
            raise ValueError(
                f"env {e}: its fleet starts closer than {self._separation_name} "
                f"({self.min_start_separation_m} m) even without start noise; give lanes "
                "(lateral_offsets_m, along_track_offsets_m, altitudes_m), start positions or a "
                "start arc length that keep the vehicles apart"
            )

    def _check_start_separation(self) -> None:
        """Refuse (``ValueError`` naming the options) a start that puts two vehicles closer
        than ``min_start_separation_m`` without any noise: fixed ``start.positions_m``; the
        formation slots at ``start.arc_length_m`` on every pipeline; or, with the start arc
        length drawn per episode, the slots at every point of its range on every pipeline
        (sampled at ``table_spacing_m``, at most :data:`START_CHECK_POINTS` points per
        pipeline). With fixed positions the slots at ``start.arc_length_m`` are checked too:
        slots that close would fly the fleet into a collision."""
        start = self.config.start
        if start.positions_m is not None:
            fixed = np.asarray(start.positions_m, dtype=float)[None]
            self._refuse_close(fixed, np.zeros(1), np.zeros(1, dtype=np.intp),
                               "start.positions_m", True)  # fmt: skip
        if start.positions_m is not None or self._start_arc is None:
            pipe = np.arange(len(self.pipelines), dtype=np.intp)
            pos = self._slot_poses(pipe, None)[0]
            where = np.full(pipe.shape, start.arc_length_m)
            what = "the formation slots at start.arc_length_m"
        else:
            lo, hi = self._start_arc
            pipes, s0s = [], []
            for p in range(len(self.pipelines)):
                span = hi[p] - lo[p]
                m = int(min(START_CHECK_POINTS, np.ceil(span / self.config.table_spacing_m))) + 1
                s0s.append(np.linspace(lo[p], hi[p], m))
                pipes.append(np.full(m, p, dtype=np.intp))
            pipe, where = np.concatenate(pipes), np.concatenate(s0s)
            pos = self._slot_poses(pipe, where)[0]
            what = "the formation slots along start.arc_length_range_m (start_arc_length_m)"
        self._refuse_close(pos, where, pipe, what, False)

    def _refuse_close(self, pos: np.ndarray, where: np.ndarray, pipe: np.ndarray, what: str,
                      fixed: bool) -> None:  # fmt: skip
        """``ValueError`` naming the pair and the options to move when two of the start
        positions ``pos (n, V, 3)`` (the leader at arc lengths ``where`` of pipelines ``pipe``)
        are closer than ``min_start_separation_m``; ``fixed``: they are ``start.positions_m``."""
        name, dmin = self._separation_name, self.min_start_separation_m
        bad = np.flatnonzero(self._too_close(pos))
        if bad.size == 0:
            return
        r = int(bad[0])
        diff = pos[r, :, None, :] - pos[r, None, :, :]
        dist = np.sqrt(np.einsum("srk,srk->sr", diff, diff))
        dist[self._diagonal] = np.inf
        i, j = np.unravel_index(int(np.argmin(dist)), dist.shape)
        i, j = min(i, j), max(i, j)
        if fixed:
            at, hint = "", f"start.positions_m[{i}] and start.positions_m[{j}]"
        else:
            at = f" with the leader at arc length {where[r]:.2f} m of pipeline {int(pipe[r])}"
            hint = f"lateral_offsets_m, along_track_offsets_m, altitudes_m [{i}] and [{j}]"
        raise ValueError(
            f"{what} put vehicles {i} and {j} {dist[i, j]:.3f} m apart{at}, closer than "
            f"{name} ({dmin} m) before any start noise: move {hint} apart (at least {dmin} m "
            "in 3-D)"
        )

    def _lookup(self, bank, pidx: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``bank.lookup(pidx, s)`` (``bank``: :attr:`bank` or :attr:`pipeline_bank`) as an
        array ``(5, *shape)`` of x, y, z, psi, curvature; one compiled call on the Numba
        backend (``kernels.lookup``: the same arithmetic, bit for bit)."""
        if self.backend == "numba":
            tables = self._tables if bank is self.bank else self._pipe_tables
            return kernels.lookup(bank, tables, pidx, s)
        pt = bank.lookup(pidx, s)
        return np.stack([pt.x, pt.y, pt.z, pt.psi, pt.curvature])

    def _lookup_psi(self, pipe: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Pipeline angle (rad) ``(n, V)`` of pipelines ``pipe`` ``(n,)`` at arc lengths
        ``sigma`` ``(V,)`` (m)."""
        return self._lookup(self.pipeline_bank, pipe[:, None], sigma[None, :])[3]

    def _closest_arc_length(self, pidx: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """``bank.closest_arc_length`` (compiled on the Numba backend: the same arithmetic)."""
        if self.backend != "numba":
            return self.bank.closest_arc_length(pidx, xy)
        b = self.bank
        flat_idx = np.ascontiguousarray(pidx, dtype=np.intp).reshape(-1)
        out = np.empty(flat_idx.shape[0])
        kernels.closest_arc_length_kernel(
            self._tables, b.kmax, b.ds, b.n_samples, b.lengths, flat_idx,
            np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2), b.search_stride, out,
        )  # fmt: skip
        return out.reshape(pidx.shape)

    # ------------------------------------------------------------------- step
    def check_command(self, command: np.ndarray) -> np.ndarray:
        """Validate a physical command array; raise ``ValueError`` on wrong shape or non-finite."""
        expected = (self.num_envs, self.n_vehicles, self.model.command_dim)
        command = np.asarray(command, dtype=float)
        if command.shape != expected:
            raise ValueError(
                f"command must have shape {expected} (num_envs, n_vehicles, "
                f"{self.model.command_names}), got {command.shape}"
            )
        if not np.all(np.isfinite(command)):
            raise ValueError("command contains non-finite values (NaN or inf)")
        return command

    def _rhs(self, command: np.ndarray, current: np.ndarray):
        """The state derivative ``f(y)``. At every evaluation (every RK4 stage) the path is read
        at the stage's own virtual target ``y[..., S]``: its position and tangent for ``s'``,
        its depth ``z_ref(s)`` for the depth autopilot and its slope ``dz/ds(s)``, which feeds
        the reference depth rate ``dz/ds * s'`` forward (skipped where every path is level
        there, with the same values)."""
        k1 = self.config.virtual_target_gain
        model, bank, pidx = self.model, self.bank, self.path_index

        def f(y: np.ndarray) -> np.ndarray:
            pt = bank.lookup(pidx, y[..., st.S])
            d = model.derivatives(y, command, current, pt.z)
            cf, sf = np.cos(pt.psi), np.sin(pt.psi)
            s_e = cf * (y[..., st.X] - pt.x) + sf * (y[..., st.Y] - pt.y)
            # v_t cos psi_e as the projection of the velocity through the water on the tangent
            # (the same value without atan2/hypot): s' = k1 s_e + v_t cos psi_e.
            psi, u, v = y[..., st.PSI], y[..., st.U], y[..., st.V]
            c, s = np.cos(psi), np.sin(psi)
            vx, vy = u * c - v * s, u * s + v * c
            d[..., st.S] = k1 * s_e + (vx * cf + vy * sf)
            z_slope = bank.depth_slope(pidx, y[..., st.S])
            if np.any(z_slope != 0.0):
                w_ref = z_slope * d[..., st.S]
                d[..., st.W] = heave_acceleration(
                    model.heave, y[..., st.Z], y[..., st.W], pt.z, w_ref
                )
            return d

        return f

    def step(
        self,
        command: np.ndarray,
        transmit: np.ndarray | None = None,
        message: np.ndarray | None = None,
    ) -> None:
        """Advance every environment by ``dt_s``.

        Args:
            command: (num_envs, n_vehicles, command_dim) in physical units; finite values out of
                the actuator range are clipped.
            transmit: (num_envs, n_vehicles) bool, which vehicles broadcast this step (needs a
                channel); None = nobody.
            message: (num_envs, n_vehicles) values to broadcast; None = each sender's generalised
                along-path length (``Observables.sigma``), as in the paper.
        """
        command = self.model.saturate(self.check_command(command))
        obs = self.observables() if self.channel else None
        # messages leave at the start of the step: ranges (delays) from the positions then
        sent_from = self.state[..., : st.Z + 1].copy() if self.channel is not None else None
        if self.backend == "numba":
            b = self.bank
            self._step_kernel(
                self.state, command, self.current.velocity(), self.path_index, self._params,
                self._code, self._integ, self.config.dt_s, self._tables, b.kmax, b.ds,
                b.n_samples, b.lengths, self.n_substeps, self.track,
            )  # fmt: skip
        else:
            self._integrate_numpy(command)
        self.last_command = command
        if self.channel is not None:
            shape = (self.num_envs, self.n_vehicles)
            tx = np.zeros(shape, dtype=bool) if transmit is None else np.asarray(transmit, bool)
            if tx.shape != shape:
                raise ValueError(f"transmit must have shape {shape}, got {tx.shape}")
            values = obs.sigma if message is None else np.asarray(message, dtype=float)
            self.channel.step(
                self.time_s, self.config.dt_s, sent_from, tx, values, self.rng.view(None)
            )
        self.current.step(self.config.dt_s, self.rng.view(None))
        self.time_s = self.time_s + self.config.dt_s
        self.step_count += 1
        self._obs = None
        self._obs_ready = False

    def _integrate_numpy(self, command: np.ndarray) -> None:
        """The reference integration of one step: ``n_substeps`` substeps of ``dt_s / n``."""
        self.model.prepare(self.state, command)
        current = self.current.velocity()[:, None, :]
        h = self.config.dt_s / self.n_substeps
        lengths = self.bank.lengths[self.path_index]
        f = self._rhs(command, current)
        y = self.state
        for k in range(self.n_substeps):
            self.track[:, :, k, :3] = y[..., : st.Z + 1]  # the swept safety checks' samples
            self.track[:, :, k, 3] = y[..., st.S]
            y = self._integrate(f, y, h)
            y[..., st.PSI] = wrap_angle(y[..., st.PSI])
            y[..., st.S] = np.minimum(y[..., st.S], lengths)
            hold_at_surface(y)
        self.state = y

    def invalidate(self) -> None:
        """Drop the cached observables: call after changing ``state`` in place."""
        self._obs = None
        self._obs_ready = False

    # ------------------------------------------------------------ observables
    def observables(self) -> Observables:
        """Derived quantities of the current state (computed once per step, then cached)."""
        if self._obs is None and self._obs_ready:  # computed by a compiled step: wrap it
            self._obs = observables_of(self._obs_buffer)
        elif self._obs is None and self.backend == "numba":
            # a fresh buffer each time: arrays handed out earlier (infos) are never overwritten
            self._obs_buffer = np.empty((self.num_envs, self.n_vehicles, len(kernels.OBS_FIELDS)))
            b, out = self.bank, self._obs_buffer
            self._obs_kernel(
                self.state, self.path_index, self.lateral_offsets, self.pipeline_bank.psi_start,
                self.pipeline_index, self.config.virtual_target_gain, self._tables, b.kmax, b.ds,
                b.n_samples, b.lengths, out,
            )  # fmt: skip
            self._obs, self._obs_ready = observables_of(out), True
        elif self._obs is None:
            y = self.state
            pt = self.bank.lookup(self.path_index, y[..., st.S])
            v_t, beta = speed_and_sideslip(y[..., st.U], y[..., st.V])
            course = y[..., st.PSI] + beta
            s_e, y_e, psi_e = frenet_errors(y[..., st.X], y[..., st.Y], course, pt)
            s_dot = virtual_target_rate(s_e, psi_e, v_t, self.config.virtual_target_gain)
            self._obs = Observables(
                v_t=v_t,
                beta=beta,
                course=course,
                s_e=s_e,
                y_e=y_e,
                psi_e=psi_e,
                depth_error=y[..., st.Z] - pt.z,
                s_dot=s_dot,
                curvature=pt.curvature,
                path_heading=pt.psi,
                sigma=self.sigma_of(y[..., st.S]),
                target_xyz=np.stack([pt.x, pt.y, pt.z], axis=-1),
            )
        return self._obs

    def set_observables_buffer(self, buffer: np.ndarray) -> None:
        """Adopt ``buffer`` ``(num_envs, n_vehicles, 14)`` (``kernels.OBS_FIELDS``), computed by a
        compiled step from the current state, as the cached observables (Numba backend)."""
        self._obs_buffer = buffer
        self._obs, self._obs_ready = None, True  # wrapped on first use (observables())

    def observables_buffer(self) -> np.ndarray:
        """The observables of the current state as the compiled backend's array ``(num_envs,
        n_vehicles, 14)`` (columns ``kernels.OBS_FIELDS``); computed if not cached."""
        if not self._obs_ready:
            self.observables()
        return self._obs_buffer

    def has_observables(self) -> bool:
        """Whether the observables of the current state are cached (nothing to compute)."""
        return self._obs is not None or self._obs_ready

    def observe_rows(self, rows: np.ndarray) -> np.ndarray:
        """The compiled observables buffer ``(n, n_vehicles, 14)`` (``kernels.OBS_FIELDS``) of
        the envs ``rows`` only (Numba backend): the same values as those rows of
        :meth:`observables`, at a cost proportional to ``n``; the cache is left alone."""
        n, V = rows.shape[0], self.n_vehicles
        out = np.empty((n, V, len(kernels.OBS_FIELDS)))
        b = self.bank
        kernel = kernels.observe_parallel if n * V >= kernels.PARALLEL_THRESHOLD else (
            kernels.observe_serial)  # fmt: skip
        kernel(
            self.state[rows], self.path_index[rows], self.lateral_offsets,
            self.pipeline_bank.psi_start, self.pipeline_index[rows],
            self.config.virtual_target_gain, self._tables, b.kmax, b.ds, b.n_samples, b.lengths,
            out,
        )  # fmt: skip
        return out

    def sigma_of(self, s: np.ndarray) -> np.ndarray:
        """Pipeline arc length (m) at own-path arc lengths ``s`` (num_envs, n_vehicles)."""
        base = self.pipeline_bank.psi_start[self.pipeline_index][:, None]
        # s_n = sigma - d (psi(sigma) - psi0) with psi(sigma) = the vehicle path's own psi at s_n.
        psi = self.bank.lookup(self.path_index, s).psi
        return s + self.lateral_offsets * (psi - base)

    def pipeline_length(self) -> np.ndarray:
        """(num_envs,) horizontal length of each environment's pipeline (m)."""
        return self.pipeline_bank.lengths[self.pipeline_index]

    def path_lengths(self) -> np.ndarray:
        """(num_envs, n_vehicles) length of each vehicle's own path (m)."""
        return self.bank.lengths[self.path_index]
