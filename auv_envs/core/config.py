"""Scenario configuration: one frozen, validated dataclass the simulator and every adapter share.

The defaults are the paper's Section 5 scenario: three AUVs, the leader above the pipeline, the
followers +-7 m to its sides and l0 = 5 m behind it, all 5 m above the pipeline; initial
positions (30, -30, 5), (20, -30, 0), (40, -30, 0) m (x east, y north, depth); initial speeds
0.1 m/s. Values the paper leaves out and our choices: the pipeline (``pipelines.paper``), the
initial headings (0 rad, due east, 45 deg off the pipeline's first leg), the time step (0.1 s),
theta_a = 0.8 rad and k_delta = 1 1/m (in ``agents``).

Sign conventions: lateral offsets are positive to the LEFT of the leader's path, so the paper's
right-hand follower (its d_2 = +7 m) is ``-7.0`` here; along-track offsets are positive BEHIND
the leader.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auv_envs.core.channel import ChannelConfig
from auv_envs.core.current import CurrentConfig, current_config_from_spec
from auv_envs.core.geometry import PathTable
from auv_envs.core.integrators import INTEGRATORS
from auv_envs.core.modem import channel_config_from_spec
from auv_envs.core.random_pipelines import is_random_pipeline, random_pipeline_spec
from auv_envs.core.seabed import SeabedConfig, seabed_config_from_spec
from auv_envs.core.validation import (
    OptionTypeError,
    check_choice,
    check_finite,
    check_range,
    coerce_fields,
)
from auv_envs.core.vehicles import ACTUATIONS, MODELS, DynamicParams, HeaveParams, KinematicParams

PAPER_INITIAL_POSITIONS_M = ((30.0, -30.0, 5.0), (20.0, -30.0, 0.0), (40.0, -30.0, 0.0))
#: largest accepted time step (s); the models substep internally below it. At every accepted
#: step the reference laws (``agents.AnalyticPolicy``, ``agents.ilos.ILOSPolicy``, sampled for
#: the step they act over: ``auv_envs.control.sampled``) keep the paper's behaviour: no
#: collision, path errors and Delta s settled, from the paper's, the far and random starts
#: (``python -m baselines.controllability dt``; docs/method.md, section 9).
MAX_DT_S = 2.0
#: largest accepted time step (s) of the dynamic model: above it the reference inner loop's
#: held forces no longer keep the paper's behaviour. Measured with the directionally stable
#: model (hull and fin lift; ``python -m baselines.controllability dt --vehicle-model dynamic
#: --beyond-bound``): every law settles at 0.6 s; at 0.7 s the current-aware law ends 0.21-0.26
#: m off its lane and the paper law's Delta s is 0.108 m, at 1.0 s the current-aware law and
#: ILOS end 0.3-0.4 m off and the speed laws' Delta s is 0.15-0.22 m (the inner loop's yaw
#: gain 5 1/s held over the step)
MAX_DYNAMIC_DT_S = 0.6
#: relative tolerance of the dt bounds: a float32 step at the bound (``np.float32(0.6)`` is
#: 0.6000000238 s) is the bound, not above it
DT_BOUND_RTOL = 1e-6
#: largest accepted current, as a fraction of the mission speed ``leader_speed_mps`` (through
#: the water): the current the fleet can hold, with margin. On the paper's mission the
#: current-aware law settles, without collision, from the paper's and random starts in currents
#: across, against and along the track up to 0.45 x the mission speed; at 0.5 x a follower
#: slowed to v_min (0.2 m/s) was carried into the leader across the track (both measured before
#: the law's speed rules). A head current at the bound leaves the fleet 0.6 of its mission speed
#: as headway. From the far start (30-40 m off the lanes) it settles up to the bound in every
#: direction since the speed rules (lane first, off-lane speeds, floor |C_hat| / 0.7); before
#: them only up to 0.2 x across the track (``python -m baselines.controllability current``;
#: docs/method.md, section 8.5)
MAX_CURRENT_FRACTION = 0.4
#: a Gauss-Markov current's speed counts at ``mean + CURRENT_SPEED_SIGMAS * std`` (capped at its
#: max_speed_mps) against the bound: the process rarely leaves it
CURRENT_SPEED_SIGMAS = 2.0

PipelineSpec = Any  # str | np.ndarray | PathTable; kept loose for YAML round-trips


def _tuple(name: str, value: Any, n: int | None = None) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, Mapping)) or np.ndim(value) > 1:
        raise OptionTypeError(f"{name} must be a flat sequence of numbers, got {value!r}")
    items = np.asarray(value, dtype=object).reshape(-1)
    for i, v in enumerate(items):
        check_finite(f"{name}[{i}]", v)
    arr = items.astype(float)
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} must have {n} entries (one per vehicle), got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class StartConfig:
    """Initial state of every vehicle, and its randomisation at each reset.

    ``positions_m`` is ``None`` (spawn each vehicle in its formation slot at arc length
    ``arc_length_m`` along the pipeline, heading along its path) or an (n_vehicles, 3) tuple
    of (x, y, depth) in metres. Randomisation (uniform, half-widths): ``position_noise_m``
    horizontally (each axis), ``heading_noise_rad``, ``speed_noise_mps``.

    ``arc_length_range_m`` (slot starts only, ``positions_m=None``): None (the leader starts at
    ``arc_length_m``), ``(lo, hi)`` (its start arc length drawn per episode uniformly in
    ``[lo, hi]`` m, ``0 <= lo <= hi`` below the shortest pipeline's length) or ``"random"``
    (anywhere along the episode's pipeline that leaves the fleet a mission: uniform in
    ``[max(0, max l0), L - START_END_MARGIN_M]`` for a pipeline of length ``L``;
    :func:`auv_envs.core.world.start_arc_bounds`). One uniform draw of the env's stream per
    reset, after the start noise.

    The formation tasks keep every start at least their ``collision_distance_m`` apart: the
    position noise of an env whose draw puts two vehicles closer is drawn again
    (:class:`~auv_envs.core.simulator.Simulator`, ``min_start_separation_m``).
    """

    positions_m: tuple[tuple[float, float, float], ...] | None = PAPER_INITIAL_POSITIONS_M
    headings_rad: tuple[float, ...] | float = 0.0
    speed_mps: float = 0.1
    arc_length_m: float = 20.0
    position_noise_m: float = 0.0
    heading_noise_rad: float = 0.0
    speed_noise_mps: float = 0.0
    arc_length_range_m: tuple[float, float] | str | None = None

    def __post_init__(self) -> None:
        coerce_fields(self, "start")
        self._check_arc_range()
        if self.positions_m is not None:
            rows = self.positions_m
            if isinstance(rows, (str, bytes)) or np.ndim(rows) != 2 or np.shape(rows)[1] != 3:
                raise ValueError(
                    f"start.positions_m must be None or an (n_vehicles, 3) array of "
                    f"(x, y, depth) in m, got {rows!r}"
                )
            arr = np.array(
                [[check_finite(f"start.positions_m[{i}][{j}]", v) for j, v in enumerate(r)]
                 for i, r in enumerate(rows)]
            )  # fmt: skip
            if np.any(arr[:, 2] < 0.0):
                i = int(np.argmin(arr[:, 2]))
                raise ValueError(
                    f"start.positions_m[{i}] has depth {arr[i, 2]} m: above the sea surface "
                    "(depth is positive down and must be >= 0)"
                )
            object.__setattr__(self, "positions_m", tuple(tuple(map(float, p)) for p in arr))
        h = self.headings_rad
        if np.ndim(h) == 0:
            object.__setattr__(self, "headings_rad", check_finite("start.headings_rad", h))
        else:
            object.__setattr__(self, "headings_rad", _tuple("start.headings_rad", h))
        # speeds are bounded by the vehicle's top speed in SimConfig, which knows the vehicle
        check_range("start.speed_mps", self.speed_mps, 0.0, unit="m/s")
        check_range("start.arc_length_m", self.arc_length_m, 0.0, unit="m")
        check_range("start.position_noise_m", self.position_noise_m, 0.0, unit="m")
        check_range("start.heading_noise_rad", self.heading_noise_rad, 0.0, math.pi)
        check_range("start.speed_noise_mps", self.speed_noise_mps, 0.0, unit="m/s")

    def _check_arc_range(self) -> None:
        r = self.arc_length_range_m
        if r is None:
            return
        name = "start.arc_length_range_m (start_arc_length_m)"
        if isinstance(r, str) and r != "random":
            raise ValueError(f"{name} must be None, 'random' or [lo, hi] (m), got {r!r}")
        if self.positions_m is not None:
            raise ValueError(
                f"{name} = {r!r} draws where the fleet starts along the pipeline, in its "
                "formation slots: it needs start.positions_m = None (give start={'positions_m': "
                "None}), not fixed start positions"
            )
        if isinstance(r, str):
            return
        if isinstance(r, (bytes, Mapping)) or np.ndim(r) != 1 or len(r) != 2:
            raise OptionTypeError(f"{name} must be None, 'random' or [lo, hi] (m), got {r!r}")
        lo, hi = (check_finite(f"{name}[{i}]", v) for i, v in enumerate(r))
        if not 0.0 <= lo <= hi:
            raise ValueError(f"{name} must be [lo, hi] with 0 <= lo <= hi (m), got {[lo, hi]}")
        object.__setattr__(self, "arc_length_range_m", (lo, hi))


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines a scenario for the batched simulator (see module docstring).

    Attributes:
        pipeline: built-in name, (N, 2)/(N, 3) waypoints (m) or a PathTable; or a list of these
            (``pipelines``) to draw one per environment at each reset; or a bank of random
            pipelines, ``"random_curvature"`` / ``{"kind": "random_curvature", ...}``
            (:mod:`auv_envs.core.random_pipelines`), built into its tables here (``pipelines``,
            drawn per episode; a bank of one: ``pipeline``).
        lateral_offsets_m: signed offset of each vehicle's path from the pipeline (m, + left);
            entry 0 is the leader (normally 0).
        altitudes_m: height of each vehicle's path above the pipeline (m).
        along_track_offsets_m: l0 of each follower, distance behind the leader (m); entry 0 is 0.
        vehicle_model: "kinematic" (paper eq. 2) or "dynamic" (3-DOF, REMUS-100-like).
        actuation: of the dynamic model: "full" (default, the paper's vehicle with lateral
            thrusters: commands tau_u, tau_v, tau_r) or "underactuated" (propeller and rudder,
            a REMUS-100: commands tau_u, delta_r); only "full" with the kinematic model.
        dt_s: fixed integration step (s); integrator: "rk4" (default) or "euler".
        virtual_target_gain: k1 of the virtual-target law s' = k1 s_e + v_t cos psi_e (1/s).
        leader_speed_mps: the mission's desired speed v_1^d (m/s).
        kinematic, dynamic, heave: the vehicle models' parameters (REMUS-100-like defaults).
        current, channel: ocean current and acoustic channel configs (channel None = no channel;
            a modem preset name is accepted, see :mod:`auv_envs.core.modem`).
        seabed: bathymetry (:mod:`auv_envs.core.seabed`): None (the pipeline's own depth
            profile, flat across it), a preset name (``"flat"``, ``"rolling"``), a dict or a
            SeabedConfig; altitudes are held above the local seabed.
        table_spacing_m: arc-length spacing of the path tables (m).
        backend: "auto" (the compiled Numba kernels when Numba is installed, else NumPy),
            "numpy" (the reference implementation) or "numba".
    """

    pipeline: PipelineSpec = "paper"
    pipelines: tuple[PipelineSpec, ...] | None = None
    lateral_offsets_m: tuple[float, ...] = (0.0, -7.0, 7.0)
    altitudes_m: tuple[float, ...] | float = 5.0
    along_track_offsets_m: tuple[float, ...] = (0.0, 5.0, 5.0)
    vehicle_model: str = "kinematic"
    actuation: str = "full"
    dt_s: float = 0.1
    integrator: str = "rk4"
    virtual_target_gain: float = 0.5
    leader_speed_mps: float = 1.0
    start: StartConfig = field(default_factory=StartConfig)
    kinematic: KinematicParams = field(default_factory=KinematicParams)
    dynamic: DynamicParams = field(default_factory=DynamicParams)
    heave: HeaveParams = field(default_factory=HeaveParams)
    current: CurrentConfig = field(default_factory=CurrentConfig)
    channel: ChannelConfig | None = None
    seabed: SeabedConfig | None = None
    table_spacing_m: float = 0.05
    backend: str = "auto"

    def __post_init__(self) -> None:
        lat = _tuple("lateral_offsets_m", self.lateral_offsets_m)
        n = len(lat)
        if n < 1:
            raise ValueError("lateral_offsets_m must list at least the leader")
        object.__setattr__(self, "lateral_offsets_m", lat)
        alt = self.altitudes_m
        alt = (check_finite("altitudes_m", alt),) * n if np.ndim(alt) == 0 else alt
        alt = _tuple("altitudes_m", alt, n)
        for i, a in enumerate(alt):
            if a <= 0.0:
                raise ValueError(
                    f"altitudes_m[{i}] must be > 0 m (height above the pipeline on the seabed; "
                    f"<= 0 puts the vehicle in the seabed), got {a}"
                )
        object.__setattr__(self, "altitudes_m", alt)
        l0 = _tuple("along_track_offsets_m", self.along_track_offsets_m, n)
        object.__setattr__(self, "along_track_offsets_m", l0)
        if l0[0] != 0.0:
            raise ValueError("along_track_offsets_m[0] (the leader's) must be 0")
        check_choice("vehicle_model", self.vehicle_model, tuple(MODELS))
        check_choice("actuation", self.actuation, tuple(ACTUATIONS))
        if self.actuation != "full" and self.vehicle_model != "dynamic":
            raise ValueError(
                f"actuation={self.actuation!r} needs vehicle_model='dynamic' (got "
                f"{self.vehicle_model!r}: the kinematic model commands speed and yaw rate)"
            )
        check_choice("integrator", self.integrator, tuple(INTEGRATORS))
        if self.vehicle_model == "dynamic":
            dt = check_range("dt_s", self.dt_s, 0.0, MAX_DT_S, low_inclusive=False, unit="s")
            if dt > MAX_DYNAMIC_DT_S * (1.0 + DT_BOUND_RTOL):
                raise ValueError(
                    f"dt_s must be in (0, {MAX_DYNAMIC_DT_S}] s with vehicle_model='dynamic' "
                    f"(got {dt}): above it the reference controllers' held forces no longer "
                    f"keep the paper's behaviour (docs/method.md, section 9); the kinematic "
                    f"model accepts dt_s up to {MAX_DT_S} s"
                )
        check_choice("backend", self.backend, ("auto", "numpy", "numba"))
        for name, high, unit in (
            ("dt_s", MAX_DT_S, "s"),
            ("virtual_target_gain", 10.0, "1/s"),
            ("table_spacing_m", 5.0, "m"),
        ):
            value = check_range(
                name, getattr(self, name), 0.0, high, low_inclusive=False, unit=unit
            )
            object.__setattr__(self, name, value)
        #: the constant-current short form {speed_mps, direction_rad}: its error names speed_mps
        short_current = isinstance(self.current, Mapping) and "speed_mps" in self.current
        for name, cls in (("start", StartConfig), ("kinematic", KinematicParams),
                          ("dynamic", DynamicParams), ("heave", HeaveParams),
                          ("current", CurrentConfig), ("channel", ChannelConfig)):  # fmt: skip
            value = getattr(self, name)
            if name == "channel" and isinstance(value, (str, Mapping)):
                object.__setattr__(self, name, channel_config_from_spec(value, self.dt_s))
            elif name == "current" and isinstance(value, Mapping):
                object.__setattr__(self, name, current_config_from_spec(value))
            elif isinstance(value, Mapping):
                object.__setattr__(self, name, _from_mapping(name, cls, value))
            elif not (isinstance(value, cls) or (name == "channel" and value is None)):
                allowed = "None, a modem preset name, " if name == "channel" else ""
                raise OptionTypeError(
                    f"{name} must be {allowed}a dict or {cls.__name__}, got {value!r}"
                )
        object.__setattr__(self, "seabed", seabed_config_from_spec(self.seabed))
        v_max = self.max_speed_mps
        speed = check_range(
            "leader_speed_mps", self.leader_speed_mps, 0.0, v_max, False, unit="m/s"
        )
        object.__setattr__(self, "leader_speed_mps", speed)
        self._check_current_holdable(short_current)
        top = self.start.speed_mps + self.start.speed_noise_mps
        if top > v_max:
            raise ValueError(
                f"start.speed_mps + start.speed_noise_mps ({top} m/s) must be <= the vehicle's "
                f"top speed {v_max} m/s ({self.vehicle_model} model)"
            )
        if self.start.positions_m is not None and len(self.start.positions_m) != n:
            raise ValueError(
                f"start.positions_m has {len(self.start.positions_m)} rows but there are {n} "
                "vehicles (len(lateral_offsets_m)): give one row per vehicle, or "
                "start={'positions_m': None, ...} to start the fleet in its formation slots "
                "(a start dict updates the default start, the paper's three positions)"
            )
        if not isinstance(self.start.headings_rad, float) and len(self.start.headings_rad) != n:
            raise ValueError(f"start.headings_rad must be a number or have {n} entries")
        if self.pipelines is not None:
            if isinstance(self.pipelines, (str, PathTable)) or len(self.pipelines) == 0:
                raise ValueError("pipelines must be None or a non-empty list of pipeline specs")
            object.__setattr__(self, "pipelines", tuple(self.pipelines))
        self._expand_random_pipelines()

    def _expand_random_pipelines(self) -> None:
        """Build the banks of random pipelines (``"random_curvature"``,
        :mod:`auv_envs.core.random_pipelines`) into their tables: ``pipeline`` one (a bank of
        one pipeline) or ``pipelines`` the bank's tables; a bank inside ``pipelines`` adds its
        tables there. Each bank's curvature bound is checked against the lateral offsets."""
        specs = self.pipeline_specs
        if not any(is_random_pipeline(p) for p in specs):
            return
        tables: list[Any] = []
        for spec in specs:
            if not is_random_pipeline(spec):
                tables.append(spec)
                continue
            bank = random_pipeline_spec(spec)
            bank.check_offsets(self.lateral_offsets_m)
            tables.extend(bank.build(self.table_spacing_m))
        if len(tables) == 1:
            object.__setattr__(self, "pipeline", tables[0])
            object.__setattr__(self, "pipelines", None)
        else:
            object.__setattr__(self, "pipeline", tables[0])
            object.__setattr__(self, "pipelines", tuple(tables))

    @property
    def current_speed_bound_mps(self) -> float:
        """The largest current the fleet can hold (m/s): ``MAX_CURRENT_FRACTION *
        leader_speed_mps``."""
        return MAX_CURRENT_FRACTION * self.leader_speed_mps

    def _check_current_holdable(self, short_form: bool = False) -> None:
        """Raise when the current's speed exceeds :attr:`current_speed_bound_mps`; the message
        names what the user gave: ``speed_mps`` (``short_form``: the constant-current short
        form), ``mean_speed_mps`` (a constant Gauss-Markov current) or ``mean_speed_mps + 2
        speed_std_mps`` capped at ``max_speed_mps`` (a varying one); with a random mean
        (``mean_speed_range_mps``) the top of its range stands for ``mean_speed_mps``."""
        c = self.current
        if not c.enabled:
            return
        top = c.top_mean_speed_mps
        what = "current.speed_mps" if short_form else "current.mean_speed_mps"
        if c.mean_speed_range_mps is not None:
            what = "current.mean_speed_range_mps[1]"
        cap = ""
        if c.speed_std_mps > 0.0:
            top = min(c.max_speed_mps, top + CURRENT_SPEED_SIGMAS * c.speed_std_mps)
            what = f"{what} + {CURRENT_SPEED_SIGMAS:g} current.speed_std_mps"
            cap = ", capped at current.max_speed_mps"
        bound = self.current_speed_bound_mps
        if top > bound * (1.0 + 1e-12):
            raise ValueError(
                f"current: its speed ({what} = {top:g} m/s{cap}) must be <= "
                f"{MAX_CURRENT_FRACTION:g} x leader_speed_mps = {bound:g} m/s, the current "
                "the fleet can hold: a stronger head current stops its headway, a stronger "
                "cross current leaves its path-following laws no room to converge "
                "(docs/method.md, section 8.5)"
            )

    @property
    def max_speed_mps(self) -> float:
        """The vehicle's top speed through the water (m/s) for the configured model."""
        if self.vehicle_model == "dynamic":  # the speed it can hold on a straight line
            return self.dynamic.terminal_surge_speed_mps
        return self.kinematic.max_speed_mps

    @property
    def n_vehicles(self) -> int:
        return len(self.lateral_offsets_m)

    @property
    def pipeline_specs(self) -> tuple[PipelineSpec, ...]:
        return self.pipelines if self.pipelines is not None else (self.pipeline,)

    def replace(self, **changes: Any) -> SimConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for YAML/JSON next to results); arrays become nested lists."""

        def plain(v: Any) -> Any:
            if isinstance(v, PathTable):  # a table is saved as the samples that define it
                return {"table": {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}}
            if dataclasses.is_dataclass(v) and not isinstance(v, type):
                return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, (tuple, list)):
                return [plain(x) for x in v]
            return v

        return plain(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise an error naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown SimConfig keys {unknown}; accepted: {sorted(known)}")
        kw = dict(data)

        def pipeline(spec: Any) -> Any:
            if isinstance(spec, Mapping) and set(spec) == {"table"}:
                t = dict(spec["table"])
                arrays = {
                    k: np.asarray(v, dtype=float) for k, v in t.items() if isinstance(v, list)
                }
                return PathTable(**(t | arrays))
            if isinstance(spec, (list, tuple)):
                return np.asarray(spec, dtype=float)
            return spec

        if "pipeline" in kw:
            kw["pipeline"] = pipeline(kw["pipeline"])
        if kw.get("pipelines") is not None:
            kw["pipelines"] = tuple(pipeline(p) for p in kw["pipelines"])
        if isinstance(kw.get("start"), Mapping):
            start = dict(kw["start"])
            if start.get("positions_m") is not None:
                start["positions_m"] = tuple(tuple(p) for p in start["positions_m"])
            kw["start"] = StartConfig(**start)
        return cls(**kw)


def _from_mapping(name: str, cls: type, value: Mapping[str, Any]) -> Any:
    """``cls(**value)`` with unknown keys reported by name with the accepted ones."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise OptionTypeError(f"unknown {name} keys {unknown}; accepted: {sorted(known)}")
    return cls(**value)


def vehicle_names(n_vehicles: int) -> tuple[str, ...]:
    """``("leader_0", "follower_1", ...)``: the names of the vehicles in environments, metrics
    and plots (index 0 is the leader)."""
    return ("leader_0",) + tuple(f"follower_{i}" for i in range(1, n_vehicles))
