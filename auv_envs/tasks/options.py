"""Options of the tasks: one frozen, validated dataclass per environment.

Each holds a :class:`~auv_envs.core.config.SimConfig` (the scenario) plus the task's own options.
``from_kwargs(**kwargs)`` maps the environments' keyword arguments (``gymnasium.make(...,
**kwargs)``, ``formation_v0.parallel_env(**kwargs)``) onto it; an unknown keyword raises
``TypeError`` naming it.

Keywords shared by every env (SI units):

* ``sim``: a base :class:`SimConfig` (the keywords below override its fields);
* ``start``: a dict of :class:`StartConfig` fields merged over the env's default start, or a
  ``StartConfig``;
* ``pipeline``: a built-in name (``"straight"``, ``"arc"``, ``"s_curve"``, ``"circle"``,
  ``"paper"``), ``"random"`` (one of the built-ins drawn per episode), an ``(N, 2)`` / ``(N, 3)``
  array of waypoints (x, y[, depth]) or a ``PathTable``, or ``"random_curvature"`` / ``{"kind":
  "random_curvature", "count": K, "length_m": ..., "max_curvature_1pm": ..., "seed": ...}`` (a
  bank of K random smooth pipelines built at construction from its seed, one drawn per
  episode: :mod:`auv_envs.core.random_pipelines`); ``pipelines``: a non-empty list of specs
  to draw from per episode (None, the default: every episode runs ``pipeline``);
* ``vehicle_model`` (``"kinematic"`` | ``"dynamic"``), ``actuation`` (of the dynamic model:
  ``"full"``, the default, or ``"underactuated"``: propeller and rudder, 2 commands), ``dt_s``,
  ``integrator``,
  ``leader_speed_mps``, ``virtual_target_gain``, ``current`` (dict or ``CurrentConfig``;
  ``{"mean_speed_range_mps": [lo, hi], "mean_direction_range_rad": [lo, hi]}`` draws each
  episode's mean speed and direction uniformly: :mod:`auv_envs.core.current`);
* ``start_arc_length_m``: the leader's start arc length along the pipeline (m, slot starts):
  a number (fixed), ``[lo, hi]`` (drawn per episode uniformly in it) or ``"random"`` (drawn per
  episode anywhere along the episode's pipeline that leaves a mission:
  ``[max(0, max l0), L - 50 m]``), ``StartConfig.arc_length_range_m``; the random forms need a
  slot start (``start={"positions_m": None}`` on the paper's pipeline, whose default start is
  the paper's positions);
* ``start`` (dict or ``StartConfig``), or any of ``start_arc_length_m``, ``start_speed_mps``,
  ``position_noise_m``, ``heading_noise_rad``, ``speed_noise_mps`` to change the default start,
  and ``randomize_start=False`` to zero its noise (a bool: every boolean option must be
  ``True`` or ``False``, a Python or NumPy bool; ``"False"`` or ``0`` raise);
* ``episode_length_s``, ``lost_distance_m``, ``reward_weights`` (dict or weights dataclass),
  ``curvature_preview_m`` (arc lengths ahead of the target for the curvature preview);
* ``fine_error_scale_m`` (None, the default, or a scale f in [0.001, 100] m): append the
  saturating error features ``tanh(s_e / f)``, ``tanh(y_e / f)``, ``tanh(psi_e 5 m / f)`` to the
  observation (:mod:`auv_envs.tasks.observations`), so that a learned policy sees centimetre
  errors (at f = 0.5 m a 5 cm error is 0.1, against 0.003 in ``y_e / 16 m``);
* ``altitudes_m`` (scalar or one per vehicle): height above the local seabed (> 0 m, at most the
  seabed's smallest depth under the vehicle's lane, so that no path lies above the surface);
* ``camera``: the inspection cameras (dict or :class:`~auv_envs.tasks.coverage.CameraConfig`:
  field of view, range, mounting), for ``infos["coverage"]``;
* ``seabed``: bathymetry, None (flat across the pipeline, the pipeline's own depth profile),
  ``"rolling"`` (sand waves along, a cross slope), or ``{"profile_m": [[sigma, depth], ...],
  "cross_slope_rad": ...}`` (:mod:`auv_envs.core.seabed`);
* ``terminate_on_grounding`` (default True): end the episode when a vehicle reaches the seabed.

Every numeric option is type-checked (a string, a bool or a list where a number is meant raise
an error naming the option) and range-checked at construction.

Formation keywords: ``n_followers``; ``lateral_offsets_m``, ``altitudes_m``,
``along_track_offsets_m`` (one entry per vehicle, **the leader's first**, as in SimConfig;
``n_followers`` takes the first ``n_followers`` followers, more followers than offsets raise);
``channel`` (a modem preset name ``"ideal"`` | ``"micromodem"`` | ``"nanomodem"``, a dict of
``ChannelConfig`` fields overriding :func:`default_channel` (or a preset, with ``"preset":
NAME``), or a ``ChannelConfig``; see
:mod:`auv_envs.core.modem`; the default is :func:`default_channel`, the paper's scenario with
range delay); ``message_mode`` (``"arc_length"`` | ``"arc_length_rate"`` |
``"arc_length_timestamp"`` | ``"next_stop"`` | ``"learned"``: :mod:`auv_envs.core.messages`),
``message_size`` (values of a learned message, 1 to 16; the channel's ``message_fields``
follows the mode and the size, and ``"arc_length_timestamp"`` turns the channel's
``timestamped`` on); ``observed_senders`` (``"all"``, the default: the shared observation
holds one message block per other vehicle, so its size grows with the fleet; ``"leader"``: the
leader's block only, the same size for any fleet, for one follower policy flying fleets of any
size; ``"lead"``: the block of the vehicle each follower coordinates with by the takeover rule,
with its index, the relative lane and a flag for leading itself, also of fixed size;
:mod:`auv_envs.tasks.observations`);
``transmit_gate`` (bool); ``follower_transmit`` (bool, default True in ``formation_v0`` and
``FormationFollower-v0``, False in the training configs' follower env kinds: with False every
follower's gate component is ignored, so a follower sends nothing unless it has taken the lead
after a leader failure, when it always sends; the action space keeps its shape);
``broadcast_period_s`` (None = every step); ``collision_distance_m``
(default 2 m), ``near_miss_distance_m`` (5 m, where the ``separation`` penalty starts),
``terminate_on_collision`` (True; no reset starts two vehicles closer than
``collision_distance_m``: start noise that would is redrawn, and a start that is too close
without noise is refused, :class:`~auv_envs.core.simulator.Simulator`);
``leader_failure_time`` (s: None = never, a number, or ``[lo, hi]``: drawn per episode
uniformly in it, ``0 <= lo <= hi <= episode_length_s``, from the env's stream at reset after
the mission profile), ``leader_failure_mode`` (``"stop"`` | ``"silent"``),
``leader_timeout_s`` (the message age after which the lowest-numbered follower takes the
lead; None, the default: ``max(10 s, 2.5 x`` the leader's normal silence), 10 s for the
paper's link; see :mod:`auv_envs.tasks.formation`);
``max_cycles`` (the MPE convention: the exact number of steps until truncation, an integer
>= 1; ``episode_length_s`` then reads ``max_cycles * dt_s``, so give one or the other);
``inspection_stops`` (points of interest where the leader slows or holds station) or
``speed_schedule`` (a piecewise-constant mission speed, fixed or random): the leader's mission
speed profile, drawn per episode, known to the leader's policy only
(:mod:`auv_envs.core.mission`).
A scalar ``altitudes_m``, ``lateral_offsets_m`` or ``along_track_offsets_m`` applies to every
vehicle. FormationFollower adds
``learner`` (index of the learning follower, 1 = first follower) and ``reference_variant``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auv_envs.core.channel import ChannelConfig
from auv_envs.core.config import MAX_DT_S, PAPER_INITIAL_POSITIONS_M, SimConfig, StartConfig
from auv_envs.core.messages import MESSAGE_MODES, field_names
from auv_envs.core.mission import SpeedProfileSpec, speed_profile_spec
from auv_envs.core.modem import channel_config_from_spec, quantization_for
from auv_envs.core.pipelines import BUILTIN_NAMES
from auv_envs.core.validation import (
    OptionTypeError,
    check_bool,
    check_choice,
    check_int,
    check_positive,
    check_range,
    coerce_fields,
)
from auv_envs.tasks.coverage import CameraConfig
from auv_envs.tasks.observations import OBSERVED_SENDERS
from auv_envs.tasks.rewards import FormationRewardWeights, PipelineRewardWeights, weights_from

__all__ = [
    "FormationFollowerOptions",
    "FormationOptions",
    "PipelineFollowingOptions",
    "default_channel",
]

MAX_MESSAGE_SIZE = 16
LEADER_FAILURE_MODES = ("stop", "silent")
DEFAULT_PREVIEW_M = (5.0, 10.0, 20.0, 40.0)
#: options that change only what agents observe, never the simulated episode: a trained model's
#: values of them are applied to an evaluation scenario (``baselines.benchmark``)
OBSERVATION_OPTIONS = ("curvature_preview_m", "fine_error_scale_m", "observed_senders")
#: env options of the training configs' follower env kinds (``formation_follower``,
#: ``formation_shared`` and ``formation_residual``: ``train.config``) where a config does not
#: give them: the followers' transmit gates are masked, so they send nothing
FOLLOWER_KIND_DEFAULTS = {"follower_transmit": False}
#: Default start of the single env: near the start of the pipeline, randomised at every reset.
SINGLE_START = StartConfig(
    positions_m=None,
    headings_rad=0.0,
    speed_mps=0.5,
    arc_length_m=20.0,
    position_noise_m=5.0,
    heading_noise_rad=0.5,
    speed_noise_mps=0.3,
)
#: Headroom of the default channel budget over the continuous broadcast (1.25: 400 bit/s for
#: 32-bit messages every 0.1 s).
BUDGET_HEADROOM = 1.25


def default_channel(
    dt_s: float, message_bits: int = 32, message_fields: int = 1, timestamped: bool = False
) -> ChannelConfig:
    """The formation's default channel: float32 messages, range delay at 1500 m/s, no loss, and
    a budget ``1.25 * packet_bits / dt_s`` (400 bit/s at dt = 0.1 s for the paper's one 32-bit
    value) so that the paper's continuous broadcast (one message per step) always fits;
    ``message_fields`` values per message and ``timestamped`` as the message mode needs."""
    cfg = ChannelConfig(
        message_bits=message_bits,
        quantization="float32",
        message_fields=message_fields,
        timestamped=timestamped,
    )
    return dataclasses.replace(cfg, bandwidth_bps=BUDGET_HEADROOM * cfg.packet_bits / dt_s)


def _packet_keys(mode: Any, size: Any) -> dict[str, Any]:
    """The channel fields a message mode sets (``message_fields``, ``timestamped``); an
    invalid mode or size sets none (the options' own checks name it)."""
    if mode not in MESSAGE_MODES or isinstance(size, bool):
        return {}
    if not isinstance(size, (int, np.integer)) or not 1 <= size <= MAX_MESSAGE_SIZE:
        return {}
    keys: dict[str, Any] = {"message_fields": len(field_names(mode, int(size)))}
    if mode == "arc_length_timestamp":
        keys["timestamped"] = True
    return keys


def _over_default_channel(
    spec: Mapping[str, Any], dt_s: float, stamp_bits: int = 0
) -> dict[str, Any]:
    """A ``channel={...}`` dict as overrides of :func:`default_channel` (so that changing the
    loss model does not silently change the budget); the budget follows the message's values,
    ``1.25 x message_fields x message_bits / dt_s``, plus ``stamp_bits`` (the timestamp the
    message mode adds)."""
    bits = spec.get("message_bits", 32)
    if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or bits < 1:
        return dict(spec)  # ChannelConfig names the bad message_bits
    base = dataclasses.asdict(default_channel(dt_s))
    base.update(
        message_bits=int(bits),
        quantization=quantization_for(int(bits)),  # as the presets: float32 for 32 bits
    )
    merged = {**base, **spec}
    fields = merged.get("message_fields", 1)
    if "bandwidth_bps" not in spec and isinstance(fields, (int, np.integer)) and fields >= 1:
        payload = int(fields) * int(bits) + stamp_bits
        merged["bandwidth_bps"] = BUDGET_HEADROOM * payload / dt_s
    return merged


_SIM_KEYS = (
    "seabed",
    "vehicle_model",
    "actuation",
    "dt_s",
    "integrator",
    "leader_speed_mps",
    "virtual_target_gain",
    "backend",
)
_START_KEYS = {
    "start_arc_length_m": "arc_length_m",
    "start_speed_mps": "speed_mps",
    "position_noise_m": "position_noise_m",
    "heading_noise_rad": "heading_noise_rad",
    "speed_noise_mps": "speed_noise_mps",
}
_COMMON_KEYS = (
    {"sim", "pipeline", "pipelines", "current", "start", "randomize_start", "altitudes_m"}
    | {"max_cycles"}
    | set(_SIM_KEYS)
    | set(_START_KEYS)
)
_FORMATION_KEYS = {"n_followers", "lateral_offsets_m", "along_track_offsets_m", "channel"}


def _check_unknown(kwargs: Mapping[str, Any], accepted: set[str], who: str) -> None:
    unknown = sorted(set(kwargs) - accepted)
    if unknown:  # Python's own wording, which wrappers (TorchRL's GymEnv) recognise
        names = ", ".join(repr(k) for k in unknown)
        raise TypeError(
            f"{who}() got an unexpected keyword argument {names}; accepted: {sorted(accepted)}"
        )


def _pipeline_changes(kw: dict[str, Any]) -> dict[str, Any]:
    ch: dict[str, Any] = {}
    if "pipeline" in kw:
        spec = kw.pop("pipeline")
        if isinstance(spec, str) and spec == "random":
            ch["pipelines"] = BUILTIN_NAMES
        else:
            if isinstance(spec, (list, tuple)):
                try:
                    spec = np.asarray(spec, dtype=float)
                except (TypeError, ValueError):
                    raise ValueError(f"pipeline waypoints must be numbers, got {spec!r}") from None
            ch["pipeline"], ch["pipelines"] = spec, None
    if "pipelines" in kw:
        ch["pipelines"] = _pipeline_list(kw.pop("pipelines"))
    return ch


def _pipeline_list(specs: Any) -> tuple[Any, ...] | None:
    """``pipelines=``: None (no draw per episode: every episode runs ``pipeline``, as
    ``SimConfig.pipelines``) or a non-empty list of pipeline specs (names, waypoint arrays,
    ``PathTable`` s), one drawn per episode."""
    if specs is None:
        return None
    if isinstance(specs, (str, bytes, Mapping)) or not hasattr(specs, "__iter__"):
        raise OptionTypeError(
            "pipelines must be None or a list of pipeline specs (built-in names "
            f"{BUILTIN_NAMES}, waypoint arrays or PathTables), got {specs!r}"
        )
    specs = tuple(specs)
    if not specs:
        raise ValueError("pipelines must list at least one pipeline spec (or be None), got []")
    return specs


def _base_sim(kw: dict[str, Any]) -> SimConfig | None:
    base = kw.pop("sim", None)
    if base is not None and not isinstance(base, SimConfig):
        raise OptionTypeError(f"sim must be None or a SimConfig, got {base!r}")
    return base


def _max_cycles(kw: dict[str, Any]) -> None:
    """``max_cycles`` (steps until truncation, the MPE convention) is kept as the integer step
    count (``_TaskOptions.max_cycles``); it excludes ``episode_length_s``. None: not given."""
    if kw.get("max_cycles") is None:
        kw.pop("max_cycles", None)
        return
    if "episode_length_s" in kw:
        raise ValueError("give max_cycles or episode_length_s, not both")
    kw["max_cycles"] = check_int("max_cycles", kw["max_cycles"], 1)


def _sim_changes(kw: dict[str, Any]) -> dict[str, Any]:
    ch = _pipeline_changes(kw)
    for k in _SIM_KEYS:
        if k in kw:
            ch[k] = kw.pop(k)
    if "current" in kw:
        ch["current"] = kw.pop("current")  # SimConfig checks it (a dict or a CurrentConfig)
    return ch


def _start(kw: dict[str, Any], default: StartConfig) -> StartConfig:
    start = start_spec = kw.pop("start", None)
    if start is None:
        start = default
    elif isinstance(start, Mapping):
        unknown = sorted(set(start) - {f.name for f in dataclasses.fields(StartConfig)})
        if unknown:
            raise OptionTypeError(f"unknown start keys {unknown}; accepted: {_START_FIELDS}")
        start = dataclasses.replace(default, **start)  # merged over the env's default start
    elif not isinstance(start, StartConfig):
        raise OptionTypeError(f"start must be a dict or StartConfig, got {start!r}")
    changes = {_START_KEYS[k]: kw.pop(k) for k in list(kw) if k in _START_KEYS}
    if "arc_length_m" in changes and changes["arc_length_m"] is None:
        raise OptionTypeError(
            "start_arc_length_m must be a number >= 0 (m), [lo, hi] (m) or 'random', got None "
            "(leave it out for the env's default start)"
        )
    arc = changes.get("arc_length_m")
    if isinstance(arc, str) or (np.ndim(arc) == 1 and not isinstance(arc, bytes)):
        # "random" or [lo, hi]: the leader's start arc length drawn per episode
        changes["arc_length_range_m"] = tuple(arc) if np.ndim(arc) == 1 else changes["arc_length_m"]
        del changes["arc_length_m"]
    elif "arc_length_m" in changes:
        changes["arc_length_range_m"] = None
    if not check_bool("randomize_start", kw.pop("randomize_start", True)):
        changes.update(position_noise_m=0.0, heading_noise_rad=0.0, speed_noise_mps=0.0)
    out = dataclasses.replace(start, **changes) if changes else start
    given_arc = "arc_length_m" in changes or (
        isinstance(start_spec, Mapping) and "arc_length_m" in start_spec
    )
    if given_arc and out.positions_m is not None:
        raise ValueError(
            f"start_arc_length_m (start.arc_length_m) = {out.arc_length_m!r} places the fleet in "
            "its formation slots at that arc length, but the start has fixed positions "
            "(start.positions_m, the paper's initial positions on its pipeline), which it would "
            "ignore: give start={'positions_m': None} to start in the slots"
        )
    return out


_START_FIELDS = sorted(f.name for f in dataclasses.fields(StartConfig))


def _power_of_two_at_least(x: float) -> float:
    return float(2.0 ** math.ceil(math.log2(max(float(x), 1.0))))


_GEOMETRY_KEYS = ("lateral_offsets_m", "altitudes_m", "along_track_offsets_m")


def _default_geometry(key: str, value: Any, n: int) -> Any:
    """The base config's per-vehicle list extended to ``n`` vehicles when the user sized the
    fleet with ``n_followers`` without giving this list: followers alternate
    right/left at the base's spacing, further rows farther out; altitudes and l0 repeat the
    last follower's."""
    v = [float(x) for x in value]
    if len(v) >= n:
        return v[:n]
    if key == "lateral_offsets_m" and len(v) >= 2:
        step = abs(v[1]) or 7.0
        out = [v[0]]
        for i in range(1, n):
            out.append((-1) ** i * step * ((i + 1) // 2))
        return out
    return v + [v[-1]] * (n - len(v))


@dataclass(frozen=True)
class _TaskOptions:
    episode_length_s: float = 300.0
    lost_distance_m: float = 50.0
    curvature_preview_m: tuple[float, ...] = DEFAULT_PREVIEW_M
    terminate_on_grounding: bool = True
    camera: CameraConfig | None = None
    fine_error_scale_m: float | None = None
    #: None, or the exact number of steps until truncation (an integer >= 1, the MPE
    #: convention); then ``episode_length_s`` is ``max_cycles * dt_s`` (for display only)
    max_cycles: int | None = None

    def _validate_common(self) -> None:
        sim = self.sim  # type: ignore[attr-defined]
        if not isinstance(sim, SimConfig):
            raise OptionTypeError(f"sim must be a SimConfig, got {sim!r}")
        coerce_fields(self, "")
        if self.max_cycles is not None:
            self._resolve_max_cycles(sim.dt_s)
        cam = self.camera
        if isinstance(cam, Mapping):
            known = {f.name for f in dataclasses.fields(CameraConfig)}
            unknown = sorted(set(cam) - known)
            if unknown:
                raise OptionTypeError(f"unknown camera keys {unknown}; accepted: {sorted(known)}")
            object.__setattr__(self, "camera", CameraConfig(**cam))
        elif cam is not None and not isinstance(cam, CameraConfig):
            raise OptionTypeError(f"camera must be None, a dict or a CameraConfig, got {cam!r}")
        check_positive("episode_length_s", self.episode_length_s, "s")
        if self.episode_length_s < sim.dt_s:
            raise ValueError(
                f"episode_length_s ({self.episode_length_s}) must be >= dt_s ({sim.dt_s})"
            )
        check_positive("lost_distance_m", self.lost_distance_m, "m")
        prev = self.curvature_preview_m
        prev = (prev,) if np.ndim(prev) == 0 else prev
        if isinstance(prev, (str, bytes)) or np.ndim(prev) != 1 or len(prev) == 0:
            raise OptionTypeError(f"curvature_preview_m must be a list of distances, got {prev!r}")
        prev = tuple(
            check_positive(f"curvature_preview_m[{i}]", p, "m") for i, p in enumerate(prev)
        )
        object.__setattr__(self, "curvature_preview_m", prev)
        if self.fine_error_scale_m is not None:
            check_range("fine_error_scale_m", self.fine_error_scale_m, 1e-3, 100.0, unit="m")

    def _resolve_max_cycles(self, dt_s: float) -> None:
        """``max_cycles`` checked (an integer >= 1) and ``episode_length_s`` set from it; an
        ``episode_length_s`` other than the default and ``max_cycles * dt_s`` conflicts."""
        n = check_int("max_cycles", self.max_cycles, 1)
        length = n * dt_s
        default = type(self).__dataclass_fields__["episode_length_s"].default
        given = self.episode_length_s
        if given != default and abs(given - length) > 1e-9 * max(1.0, length):
            raise ValueError(
                f"give max_cycles ({n} steps of {dt_s} s) or episode_length_s ({given} s), not both"
            )
        object.__setattr__(self, "max_cycles", n)
        object.__setattr__(self, "episode_length_s", length)

    @property
    def max_steps(self) -> int:
        """Number of steps after which the episode is truncated: ``max_cycles`` exactly when
        given, else ``ceil(episode_length_s / dt_s)``."""
        if self.max_cycles is not None:
            return self.max_cycles
        return max(1, int(math.ceil(self.episode_length_s / self.sim.dt_s - 1e-9)))  # type: ignore[attr-defined]


@dataclass(frozen=True)
class PipelineFollowingOptions(_TaskOptions):
    """Options of ``auv_envs/PipelineFollowing-v0`` (one vehicle, no channel).

    Defaults: the ``"s_curve"`` pipeline, kinematic model, dt = 0.1 s, a 200 s episode, start
    randomised around the pipeline point at arc length 20 m (+-5 m in x and y, +-0.5 rad heading,
    speed 0.5 +- 0.3 m/s), lost when farther than 50 m from the virtual target.
    """

    sim: SimConfig = field(
        default_factory=lambda: SimConfig(
            pipeline="s_curve",
            lateral_offsets_m=(0.0,),
            altitudes_m=(5.0,),
            along_track_offsets_m=(0.0,),
            start=SINGLE_START,
        )
    )
    episode_length_s: float = 200.0
    reward_weights: PipelineRewardWeights = field(default_factory=PipelineRewardWeights)

    def __post_init__(self) -> None:
        self._validate_common()
        if self.sim.n_vehicles != 1:
            raise ValueError(f"PipelineFollowing has one vehicle; sim has {self.sim.n_vehicles}")
        if self.sim.channel is not None:
            raise ValueError("PipelineFollowing has no acoustic channel (sim.channel must be None)")
        object.__setattr__(
            self, "reward_weights", weights_from(PipelineRewardWeights, self.reward_weights)
        )

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> PipelineFollowingOptions:
        own = {f.name for f in dataclasses.fields(cls)} - {"sim"}
        _check_unknown(kwargs, _COMMON_KEYS | own, "PipelineFollowing")
        kw = dict(kwargs)
        base = _base_sim(kw) or cls().sim
        ch = _sim_changes(kw)
        _max_cycles(kw)
        if "altitudes_m" in kw:
            ch["altitudes_m"] = kw.pop("altitudes_m")
        ch["start"] = _start(kw, base.start)
        sim = base.replace(**ch)
        return cls(sim=sim, **kw)


@dataclass(frozen=True)
class FormationOptions(_TaskOptions):
    """Options of ``formation_v0`` (leader + followers over the acoustic channel).

    Defaults: the paper's Section 5 scenario (``SimConfig()``: pipeline ``"paper"``, triangle of
    three vehicles, d = (0, -7, +7) m, l0 = (0, 5, 5) m, 5 m above the pipeline, the paper's
    initial positions), a 300 s episode at dt = 0.1 s, the channel :func:`default_channel`,
    ``message_mode="arc_length"``, ``transmit_gate=True``, a message every step.

    Attributes:
        message_mode: ``"arc_length"``: a transmitted message carries the sender's generalised
            along-path length (its virtual target's pipeline arc length, the paper's s_1);
            ``"arc_length_rate"``, ``"arc_length_timestamp"``, ``"next_stop"``: s_1 with its
            rate, with its send time, with the leader's next planned stop
            (:mod:`auv_envs.core.messages`); ``"learned"``: it carries the agent's
            ``message_size`` message action components in [-1, 1].
        message_size: values of a learned message (integer in [1, 16], default 1; 1 with the
            other modes, whose size is their own). The channel's ``message_fields`` must equal
            the message's number of values (``from_kwargs`` sets it; the packet must fit the
            modem's ``max_packet_bits``).
        transmit_gate: every agent's action has a gate component, it transmits when ``> 0``;
            ``False``: no gate, the leader always transmits and the followers never.
        follower_transmit: ``True`` (default): every agent's gate is obeyed; ``False``: the
            followers' gates are masked: a follower's gate component is ignored (the action
            space keeps its shape), it never transmits while vehicle 0 leads, and always
            transmits once it has taken the lead after a leader failure (the no-gate rule, as
            ``transmit_gate=False``); the leader's gate is obeyed. The training configs'
            follower env kinds (``formation_follower``, ``formation_shared``,
            ``formation_residual``) default to ``False`` (``baselines.env_options``).
        observed_senders: whose message blocks the shared observation holds: ``"all"``
            (default) every other vehicle's, ``"leader"`` the leader's only, ``"lead"`` the one
            of the vehicle each follower coordinates with by the takeover rule (both: an
            observation whose size does not depend on the fleet's;
            :mod:`auv_envs.tasks.observations`).
        broadcast_period_s: ``None``: an agent may transmit every step; a multiple of ``dt_s``:
            only at the steps where ``t`` is a multiple of it (``1.0``: the 1 Hz broadcast).
            Requests at other steps are not sent (and cost nothing).
    """

    sim: SimConfig = field(default_factory=lambda: SimConfig(channel=default_channel(0.1)))
    episode_length_s: float = 300.0
    reward_weights: FormationRewardWeights = field(default_factory=FormationRewardWeights)
    message_mode: str = field(default="arc_length", metadata={"choices": MESSAGE_MODES})
    message_size: int = 1
    transmit_gate: bool = True
    follower_transmit: bool = True
    observed_senders: str = field(default="all", metadata={"choices": OBSERVED_SENDERS})
    broadcast_period_s: float | None = None
    collision_distance_m: float = 2.0
    near_miss_distance_m: float = 5.0
    terminate_on_collision: bool = True
    #: None (never), a time (s) or ``[lo, hi]`` (s): drawn per episode uniformly in it
    leader_failure_time: float | tuple[float, float] | None = None
    leader_failure_mode: str = field(default="stop", metadata={"choices": LEADER_FAILURE_MODES})
    leader_timeout_s: float | None = None
    #: leader mission speed profile (mission data, known to the leader's policy only):
    #: points of interest where it slows or holds station (:mod:`auv_envs.core.mission`)
    inspection_stops: Any = None
    #: or a piecewise-constant mission speed schedule, fixed or random (same module)
    speed_schedule: Any = None

    def __post_init__(self) -> None:
        self._validate_common()
        sim = self.sim
        _ = self.speed_profile  # validates inspection_stops / speed_schedule
        if sim.channel is None:  # before anything reads the channel's timing
            raise ValueError(
                "the formation needs an acoustic channel: channel must be a modem preset name "
                "('ideal', 'micromodem', 'nanomodem'), a dict of ChannelConfig fields or a "
                "ChannelConfig, got None (channel='ideal' is the paper's instantaneous, "
                "lossless link)"
            )
        check_range("collision_distance_m", self.collision_distance_m, 0.0, unit="m")
        self._check_failure_time()
        check_choice("leader_failure_mode", self.leader_failure_mode, LEADER_FAILURE_MODES)
        self._resolve_leader_timeout()
        if self.leader_failure_time is not None:
            self._check_failure_plan()
        check_range(
            "near_miss_distance_m",
            self.near_miss_distance_m,
            self.collision_distance_m,
            low_inclusive=False,
            unit="m (> collision_distance_m)",
        )
        if not sim.channel.bandwidth_bps > 0:
            raise ValueError(
                f"channel budget bandwidth_bps must be > 0 bit/s, got {sim.channel.bandwidth_bps}"
            )
        check_choice("message_mode", self.message_mode, MESSAGE_MODES)
        self._check_message(sim.channel)
        check_choice("observed_senders", self.observed_senders, OBSERVED_SENDERS)
        if self.message_mode == "learned" and sim.channel.quantization == "uniform":
            if sim.channel.value_min > -1.0 or sim.channel.value_max < 1.0:
                raise ValueError(
                    "message_mode='learned' sends values in [-1, 1]: the uniform "
                    "quantiser's [value_min, value_max] must contain it"
                )
        if self.broadcast_period_s is not None:
            p = check_positive("broadcast_period_s", self.broadcast_period_s, "s")
            k = round(p / sim.dt_s)
            if k < 1 or abs(k * sim.dt_s - p) > 1e-9 * max(1.0, p):
                raise ValueError(
                    f"broadcast_period_s ({p}) must be a whole multiple of dt_s ({sim.dt_s})"
                )
            object.__setattr__(self, "broadcast_period_s", p)
        object.__setattr__(
            self, "reward_weights", weights_from(FormationRewardWeights, self.reward_weights)
        )

    @property
    def message_fields(self) -> tuple[str, ...]:
        """The fields of one message, in packet order (:mod:`auv_envs.core.messages`)."""
        return field_names(self.message_mode, self.message_size)

    def _check_message(self, channel: ChannelConfig) -> None:
        size = check_int("message_size", self.message_size, 1, MAX_MESSAGE_SIZE)
        if size != 1 and self.message_mode != "learned":
            raise ValueError(
                f"message_size applies to message_mode='learned' only (1 with "
                f"{self.message_mode!r}), got {size}"
            )
        n = len(self.message_fields)
        if channel.message_fields != n:
            raise ValueError(
                f"message_mode={self.message_mode!r} (message_size={size}) sends {n} value(s) "
                f"per message: the channel's message_fields must be {n}, got "
                f"{channel.message_fields} (the env keywords channel=NAME or a dict set it)"
            )
        if self.message_mode == "arc_length_timestamp" and not channel.timestamped:
            raise ValueError(
                "message_mode='arc_length_timestamp' sends the send time in the channel's "
                "timestamp: the channel must have timestamped=True (the env keywords "
                "channel=NAME or a dict set it)"
            )
        if self.message_mode == "next_stop" and self.speed_profile is None:
            raise ValueError(
                "message_mode='next_stop' sends the leader's next planned stop: it needs "
                "inspection_stops or speed_schedule"
            )

    @property
    def speed_profile(self) -> SpeedProfileSpec | None:
        """The validated leader mission speed profile (None: the constant ``leader_speed_mps``)."""
        return speed_profile_spec(
            self.inspection_stops, self.speed_schedule, self.sim.leader_speed_mps
        )

    @property
    def normal_silence_s(self) -> float:
        """The longest age of the leader's message a follower sees in normal operation (s): the
        interval between its broadcasts (the period, the channel's budget or airtime, a whole
        TDMA cycle), plus the airtime when messages carry their send time."""
        sim, ch = self.sim, self.sim.channel
        interval = max(self.broadcast_period_s or sim.dt_s, ch.min_interval_s)
        if ch.tdma_slot_s is not None:
            interval = max(interval, sim.n_vehicles * ch.tdma_slot_s)
        return interval + (ch.airtime_s if ch.timestamped else 0.0)

    def _resolve_leader_timeout(self) -> None:
        """``leader_timeout_s``: None gives ``max(10 s, 2.5 x normal_silence_s)``; a given value
        must be at least twice the normal silence, or a follower would take over from a live
        leader (the takeover rule of the reference policy applies on every mission)."""
        silence = self.normal_silence_s
        if self.leader_timeout_s is None:
            object.__setattr__(self, "leader_timeout_s", max(10.0, 2.5 * silence))
            return
        timeout = check_positive("leader_timeout_s", self.leader_timeout_s, "s")
        if timeout < 2.0 * silence:
            raise ValueError(
                f"leader_timeout_s ({timeout} s) must be at least twice the leader's longest "
                f"normal silence ({silence:.3g} s: the broadcast interval, budget, airtime or "
                "TDMA cycle, plus the airtime with timestamps), or a follower would take over "
                "from a live leader; None chooses max(10 s, 2.5 x that)"
            )
        object.__setattr__(self, "leader_timeout_s", timeout)

    def _check_failure_time(self) -> None:
        """``leader_failure_time``: None, a time in ``[0, episode_length_s]``, or ``[lo, hi]``
        with ``0 <= lo <= hi <= episode_length_s`` (stored as a tuple of floats): a failure
        after the episode's end would never happen."""
        t, name = self.leader_failure_time, "leader_failure_time"
        if t is None:
            return
        length = self.episode_length_s
        if np.ndim(t) == 0 or isinstance(t, (str, bytes)):
            t = check_range(name, t, 0.0, length, unit="s (episode_length_s)")
            object.__setattr__(self, name, t)
            return
        if isinstance(t, Mapping) or np.ndim(t) != 1 or len(t) != 2:
            raise OptionTypeError(
                f"{name} must be None, a time in s or [lo, hi] (s, drawn per episode), got {t!r}"
            )
        lo, hi = (
            check_range(f"{name}[{i}]", v, 0.0, length, unit="s (episode_length_s)")
            for i, v in enumerate(t)
        )
        if lo > hi:
            raise ValueError(f"{name} = [lo, hi] needs lo <= hi (s), got {[lo, hi]}")
        object.__setattr__(self, name, (lo, hi))

    @property
    def leader_failure_range_s(self) -> tuple[float, float] | None:
        """``(lo, hi)`` (s) of a leader failure time drawn per episode, else None."""
        t = self.leader_failure_time
        return t if isinstance(t, tuple) else None

    def _check_failure_plan(self) -> None:
        """A leader failure must be survivable: someone to take over, and lanes that keep
        clear of a stopped leader."""
        sim = self.sim
        if sim.n_vehicles < 2:
            raise ValueError("leader_failure_time needs at least one follower to take over")
        d = np.asarray(sim.lateral_offsets_m)
        for v in range(1, sim.n_vehicles):
            if abs(d[v] - d[0]) < self.near_miss_distance_m:
                raise ValueError(
                    f"with leader_failure_time, lateral_offsets_m[{v}] = {d[v]} m must keep "
                    f"near_miss_distance_m ({self.near_miss_distance_m} m) from the leader's "
                    f"lane ({d[0]} m): its lane would run into a stopped leader"
                )

    @property
    def broadcast_period_steps(self) -> int:
        if self.broadcast_period_s is None:
            return 1
        return int(round(self.broadcast_period_s / self.sim.dt_s))

    @property
    def n_followers(self) -> int:
        return self.sim.n_vehicles - 1

    @classmethod
    def _accepted(cls) -> set[str]:
        own = {f.name for f in dataclasses.fields(cls)} - {"sim"}
        return _COMMON_KEYS | _FORMATION_KEYS | own

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> FormationOptions:
        _check_unknown(kwargs, cls._accepted(), cls.__name__.replace("Options", ""))
        kw = dict(kwargs)
        base = _base_sim(kw)
        base_given = base is not None
        base = base or SimConfig()
        ch = _sim_changes(kw)
        _max_cycles(kw)
        given = {k: kw.pop(k) for k in _GEOMETRY_KEYS if k in kw}
        n_f = kw.pop("n_followers", None)
        if n_f is not None:
            n_f = check_int("n_followers", n_f, 1)
        # a scalar applies to every vehicle: the fleet's size comes from n_followers or the
        # lists given (else the base config's)
        sizes = [len(np.atleast_1d(v)) for v in given.values() if np.ndim(v) != 0]
        n_default = n_f + 1 if n_f is not None else (sizes[0] if sizes else base.n_vehicles)
        geometry = {}
        for k in _GEOMETRY_KEYS:
            value = given.get(k, getattr(base, k))
            if k not in given and n_f is not None and np.ndim(value) != 0:
                value = _default_geometry(k, value, n_default)
            if isinstance(value, (str, bytes)) or np.ndim(value) > 1:
                raise OptionTypeError(f"{k} must be a number or a list of numbers, got {value!r}")
            geometry[k] = (
                np.full(n_default, value, dtype=object)
                if np.ndim(value) == 0
                else np.asarray(value, dtype=object).reshape(-1)
            )
        lens = {k: len(v) for k, v in geometry.items()}
        if n_f is not None:
            for k, n in lens.items():
                if n - 1 < n_f:
                    raise ValueError(
                        f"n_followers={n_f} but {k} lists only {n - 1} follower(s) "
                        f"(entries after the leader's): give one offset per "
                        f"vehicle, the leader's first"
                    )
            geometry = {k: v[: n_f + 1] for k, v in geometry.items()}
        elif len(set(lens.values())) != 1:
            raise ValueError(
                f"lateral_offsets_m, altitudes_m and along_track_offsets_m must "
                f"have one entry per vehicle (leader first); got lengths {lens}"
            )
        ch.update({k: tuple(v.tolist()) for k, v in geometry.items()})
        n_vehicles = len(ch["lateral_offsets_m"])
        # default start: the paper's initial positions for the paper's scenario, else the slots
        if "start" in kw or base_given:
            default_start = base.start
        elif (
            isinstance(ch.get("pipeline", base.pipeline), str)
            and ch.get("pipeline", base.pipeline) == "paper"
            and ch.get("pipelines") is None
            and (n_vehicles == len(PAPER_INITIAL_POSITIONS_M))
        ):
            default_start = StartConfig()
        else:
            default_start = StartConfig(positions_m=None, speed_mps=0.1, arc_length_m=20.0)
        ch["start"] = _start(kw, default_start)
        # the channel's budget and timing depend on dt: dt_s checked first, as SimConfig does
        dt = check_range(
            "dt_s", ch.get("dt_s", base.dt_s), 0.0, MAX_DT_S, low_inclusive=False, unit="s"
        )
        packet = _packet_keys(kw.get("message_mode", "arc_length"), kw.get("message_size", 1))
        if "channel" in kw:
            spec = kw.pop("channel")
            if isinstance(spec, str):
                spec = {"preset": spec}
            if isinstance(spec, Mapping):
                spec = {**packet, **spec}
            if isinstance(spec, Mapping) and "preset" not in spec:
                # the timestamp the message mode adds is in the budget
                tsb = spec.get("timestamp_bits", 32)
                stamp = packet.get("timestamped", False) and spec.get("timestamped") is True
                stamp = stamp and isinstance(tsb, (int, np.integer)) and not isinstance(tsb, bool)
                spec = _over_default_channel(spec, dt, int(tsb) if stamp else 0)
            ch["channel"] = channel_config_from_spec(spec, dt)
        elif not base_given:
            ch["channel"] = default_channel(dt, **packet)
        sim = base.replace(**ch)
        return cls(sim=sim, **kw)


@dataclass(frozen=True)
class FormationFollowerOptions(FormationOptions):
    """Options of ``auv_envs/FormationFollower-v0``: the formation, one learning follower.

    Attributes:
        learner: index of the learning vehicle (1 = the first follower).
        reference_variant: speed law of the reference policy driving the other vehicles.
    """

    learner: int = 1
    reference_variant: str = field(
        default="feedforward", metadata={"choices": ("paper", "feedforward")}
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        n = self.sim.n_vehicles
        if isinstance(self.learner, bool) or not isinstance(self.learner, (int, np.integer)):
            raise ValueError(f"learner must be an integer in [1, {n - 1}], got {self.learner!r}")
        check_range("learner", self.learner, 1, n - 1)
        check_choice("reference_variant", self.reference_variant, ("paper", "feedforward"))
