"""Batched horizontal ocean current driven by first-order Gauss-Markov processes.

Each of ``num_envs`` environments carries one uniform horizontal current described by a speed
``V_c`` (m/s) and a direction ``beta_c`` (rad, the direction the water flows *toward*,
counter-clockwise from +x / east, see ``docs/conventions.md``). Both follow the first-order
Gauss-Markov model

    V_c' + mu (V_c - V_mean) = w,        mu = 1 / time_constant_s,

with white noise ``w``. Note that the process decays toward its **mean**, not toward zero (the
printed model ``V_c' + mu V_c = w`` is the zero-mean special case).

The model is discretised exactly (it is linear), so for any step ``dt``

    V_{k+1} = V_mean + (V_k - V_mean) exp(-mu dt) + sigma sqrt(1 - exp(-2 mu dt)) n_k,
    n_k ~ N(0, 1),

where ``sigma`` is the *stationary* standard deviation (``speed_std_mps``). The noise is scaled so
that the stationary std equals ``sigma`` whatever ``dt`` is; for small ``dt`` the factor reduces to
the familiar ``sigma sqrt(2 mu dt)``, i.e. noise scaled by ``sqrt(dt)``. The speed is then
saturated to ``[min_speed_mps, max_speed_mps]``; the direction follows the same recursion with
``direction_std_rad`` and is neither clipped nor wrapped (only its cosine and sine are used).

When a standard deviation is zero no random numbers are drawn for that component, so a
zero-std current is exactly constant and deterministic.

The ``current=`` option takes either the Gauss-Markov keys (the fields of
:class:`CurrentConfig`) or the short form of a constant current, exactly
``{"speed_mps": V, "direction_rad": beta}`` (:func:`current_config_from_spec`).

Random means per episode (domain randomisation): ``mean_speed_range_mps = [lo, hi]`` draws each
env's mean speed uniformly in ``[lo, hi]`` m/s at every reset, ``mean_direction_range_rad =
[lo, hi]`` its mean direction uniformly in ``[lo, hi)`` rad (``[0, 2 pi]``: any direction); the
process then runs about the drawn means (constant with zero standard deviations, Gauss-Markov
otherwise). The two uniforms are one draw of the env's stream at reset (speed first), before the
stationary normals, so a batch reproduces single envs and both backends bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from auv_envs.core.validation import OptionTypeError, check_finite, check_range, coerce_fields

__all__ = [
    "CONSTANT_CURRENT_KEYS",
    "MAX_CURRENT_SPEED_MPS",
    "CurrentConfig",
    "OceanCurrent",
    "current_config_from_spec",
    "gauss_markov_step",
]

#: Upper bound of any current speed (m/s): about the strongest tidal streams of survey areas.
MAX_CURRENT_SPEED_MPS = 3.0


@dataclass(frozen=True)
class CurrentConfig:
    """Parameters of the Gauss-Markov ocean current (SI units).

    Attributes:
        mean_speed_mps: mean current speed (m/s), in ``[min_speed_mps, max_speed_mps]``.
        speed_std_mps: stationary standard deviation of the speed process (m/s), >= 0.
        time_constant_s: correlation time 1/mu of both processes (s), > 0.
        min_speed_mps: lower saturation of the speed (m/s), >= 0.
        max_speed_mps: upper saturation of the speed (m/s), >= min_speed_mps.
        mean_direction_rad: mean direction the water flows toward (rad, CCW from +x).
        direction_std_rad: stationary standard deviation of the direction process (rad), >= 0.
        mean_speed_range_mps: None (the mean is ``mean_speed_mps``) or ``(lo, hi)``: each
            episode's mean speed uniform in ``[lo, hi]`` m/s, within ``[min_speed_mps,
            max_speed_mps]`` (``mean_speed_mps`` must then stay at its default 0).
        mean_direction_range_rad: None (the mean is ``mean_direction_rad``) or ``(lo, hi)``
            with ``lo <= hi <= lo + 2 pi``: each episode's mean direction uniform in ``[lo,
            hi)`` rad (``mean_direction_rad`` must then stay at its default 0).
    """

    mean_speed_mps: float = 0.0
    speed_std_mps: float = 0.0
    time_constant_s: float = 60.0
    min_speed_mps: float = 0.0
    max_speed_mps: float = 1.0
    mean_direction_rad: float = 0.0
    direction_std_rad: float = 0.0
    mean_speed_range_mps: tuple[float, float] | None = None
    mean_direction_range_rad: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        coerce_fields(self)
        if self.max_speed_mps > MAX_CURRENT_SPEED_MPS:
            raise ValueError(
                f"CurrentConfig.max_speed_mps must be <= {MAX_CURRENT_SPEED_MPS} m/s (stronger "
                f"than the tidal streams an AUV survey is flown in), got {self.max_speed_mps!r}"
            )
        for name in (
            "mean_speed_mps",
            "speed_std_mps",
            "time_constant_s",
            "min_speed_mps",
            "max_speed_mps",
            "mean_direction_rad",
            "direction_std_rad",
        ):
            check_finite(f"CurrentConfig.{name}", getattr(self, name))
        for name in ("speed_std_mps", "min_speed_mps", "direction_std_rad"):
            value = getattr(self, name)
            if value < 0.0:
                raise ValueError(f"CurrentConfig.{name} must be >= 0, got {value!r}")
        if self.time_constant_s <= 0.0:
            raise ValueError(
                f"CurrentConfig.time_constant_s must be > 0 s, got {self.time_constant_s!r}"
            )
        if self.max_speed_mps < self.min_speed_mps:
            raise ValueError(
                "CurrentConfig.max_speed_mps must be >= min_speed_mps "
                f"({self.min_speed_mps!r} m/s), got {self.max_speed_mps!r}"
            )
        if not self.min_speed_mps <= self.mean_speed_mps <= self.max_speed_mps:
            raise ValueError(
                "CurrentConfig.mean_speed_mps must lie in [min_speed_mps, max_speed_mps] = "
                f"[{self.min_speed_mps!r}, {self.max_speed_mps!r}] m/s, "
                f"got {self.mean_speed_mps!r}"
            )
        self._check_ranges()

    def _check_ranges(self) -> None:
        """Validate and store the random-mean ranges as float pairs."""
        for name, mean in (("mean_speed_range_mps", "mean_speed_mps"),
                           ("mean_direction_range_rad", "mean_direction_rad")):  # fmt: skip
            value = getattr(self, name)
            if value is None:
                continue
            pair = _pair(f"CurrentConfig.{name}", value)
            if getattr(self, mean) != 0.0:
                raise ValueError(
                    f"CurrentConfig: give {mean} or {name} (drawn per episode), not both"
                )
            object.__setattr__(self, name, pair)
        lo_hi = self.mean_speed_range_mps
        if lo_hi is not None and not self.min_speed_mps <= lo_hi[0] <= lo_hi[1] <= (
            self.max_speed_mps
        ):
            raise ValueError(
                "CurrentConfig.mean_speed_range_mps must be [lo, hi] with min_speed_mps <= lo "
                f"<= hi <= max_speed_mps ([{self.min_speed_mps!r}, {self.max_speed_mps!r}] "
                f"m/s; raise max_speed_mps for a faster range), got {list(lo_hi)}"
            )
        lo_hi = self.mean_direction_range_rad
        # 2 pi rounded up to 4 decimals (6.2832) is accepted as the whole circle
        if lo_hi is not None and not lo_hi[0] <= lo_hi[1] <= lo_hi[0] + 2.0 * math.pi + 1e-4:
            raise ValueError(
                "CurrentConfig.mean_direction_range_rad must be [lo, hi] (rad) with lo <= hi "
                f"<= lo + 2 pi ([0, 6.2832]: any direction), got {list(lo_hi)}"
            )

    @property
    def top_mean_speed_mps(self) -> float:
        """The largest mean speed an episode can draw (m/s): ``mean_speed_mps`` or the top of
        ``mean_speed_range_mps``."""
        r = self.mean_speed_range_mps
        return self.mean_speed_mps if r is None else r[1]

    @property
    def randomized(self) -> bool:
        """True when the means are drawn per episode (a speed or direction range is set)."""
        return self.mean_speed_range_mps is not None or self.mean_direction_range_rad is not None

    @property
    def enabled(self) -> bool:
        """True when the current is not identically zero (nonzero mean speed or speed std, or a
        speed range above 0)."""
        return self.top_mean_speed_mps != 0.0 or self.speed_std_mps != 0.0

    @property
    def mu(self) -> float:
        """Inverse correlation time mu = 1 / time_constant_s (1/s)."""
        return 1.0 / self.time_constant_s

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any], name: str = "current") -> CurrentConfig:
        """:func:`current_config_from_spec` (a mapping of either form)."""
        return current_config_from_spec(spec, name)


def _pair(name: str, value: Any) -> tuple[float, float]:
    """``value`` as two finite floats ``(lo, hi)``, or an error naming ``name``."""
    if isinstance(value, (str, bytes, Mapping)) or np.ndim(value) != 1 or len(value) != 2:
        raise OptionTypeError(f"{name} must be a pair [lo, hi] of numbers, got {value!r}")
    return (check_finite(f"{name}[0]", value[0]), check_finite(f"{name}[1]", value[1]))


#: the keys of the short form of a constant current: speed (m/s), direction it flows toward
#: (rad, counter-clockwise from +x / east)
CONSTANT_CURRENT_KEYS = ("direction_rad", "speed_mps")


def current_config_from_spec(
    spec: CurrentConfig | Mapping[str, Any], name: str = "current"
) -> CurrentConfig:
    """A :class:`CurrentConfig` from the ``current=`` option.

    Accepted: a :class:`CurrentConfig` (returned as is); a mapping of Gauss-Markov keys (any of
    :class:`CurrentConfig`'s fields, the others at their defaults); or exactly the short form
    ``{"speed_mps": V, "direction_rad": beta}`` of a constant current: ``V`` (m/s) in
    ``[0, MAX_CURRENT_SPEED_MPS]``, ``beta`` (rad) the direction the water flows toward,
    counter-clockwise from +x (east). The short form is ``CurrentConfig(mean_speed_mps=V,
    mean_direction_rad=beta, max_speed_mps=max(V, 1))`` with zero standard deviations, i.e.
    the same config as the long form with the same speed and direction.

    Raises:
        OptionTypeError: not a mapping, unknown keys, the two forms mixed, or a short form with
            one key missing (the message names the keys and the accepted ones); a value that is
            not a number.
        ValueError: a value out of range (named, with the range).
    """
    if isinstance(spec, CurrentConfig):
        return spec
    if not isinstance(spec, Mapping):
        raise OptionTypeError(f"{name} must be a dict or CurrentConfig, got {spec!r}")
    gauss_markov = {f.name for f in fields(CurrentConfig)}
    keys = set(spec)
    short = keys & set(CONSTANT_CURRENT_KEYS)
    if not short:
        unknown = sorted(keys - gauss_markov)
        if unknown:
            raise OptionTypeError(
                f"unknown {name} keys {unknown}; accepted: the Gauss-Markov keys "
                f"{sorted(gauss_markov)} or exactly {list(CONSTANT_CURRENT_KEYS)} (a constant "
                "current)"
            )
        return CurrentConfig(**spec)
    if keys != set(CONSTANT_CURRENT_KEYS):
        extra, missing = sorted(keys - short), sorted(set(CONSTANT_CURRENT_KEYS) - keys)
        what = f"cannot be combined with {extra}" if extra else f"also needs {missing}"
        raise OptionTypeError(
            f"{name}: the constant-current short form {sorted(short)} {what}; give exactly "
            f"{list(CONSTANT_CURRENT_KEYS)} or only Gauss-Markov keys {sorted(gauss_markov)}"
        )
    speed = check_range(f"{name}.speed_mps", spec["speed_mps"], 0.0, MAX_CURRENT_SPEED_MPS,
                        unit="m/s")  # fmt: skip
    direction = check_finite(f"{name}.direction_rad", spec["direction_rad"])
    return CurrentConfig(
        mean_speed_mps=speed, mean_direction_rad=direction, max_speed_mps=max(speed, 1.0)
    )


def gauss_markov_step(
    x: np.ndarray,
    mean: float | np.ndarray,
    std: float,
    mu: float,
    dt: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Advance a batch of first-order Gauss-Markov processes by ``dt`` (exact discretisation).

    ``x_{k+1} = mean + (x_k - mean) exp(-mu dt) + std sqrt(1 - exp(-2 mu dt)) n_k``, so ``std`` is
    the stationary standard deviation independently of ``dt``. Draws no random numbers when
    ``std == 0``. Returns a new array; ``x`` is not modified.
    """
    decay = math.exp(-mu * dt)
    out = mean + (x - mean) * decay
    if std > 0.0:
        scale = std * math.sqrt(-math.expm1(-2.0 * mu * dt))
        out = out + scale * rng.standard_normal(x.shape)
    return out


class OceanCurrent:
    """Batched ocean current state: one uniform horizontal current per environment.

    State arrays (float64, shape ``(num_envs,)``):
        speed: current speed V_c (m/s), always within ``[min_speed_mps, max_speed_mps]``.
        direction: direction the water flows toward, beta_c (rad, CCW from +x), unwrapped.
        mean_speed, mean_direction: each env's means (the config's, or drawn at its reset from
            the config's ranges).

    Before the first :meth:`reset` the state sits at the configured means.
    """

    def __init__(self, config: CurrentConfig, num_envs: int) -> None:
        if num_envs < 1:
            raise ValueError(f"OceanCurrent num_envs must be >= 1, got {num_envs!r}")
        self.config = config
        self.num_envs = int(num_envs)
        self.speed = np.full(self.num_envs, config.mean_speed_mps, dtype=np.float64)
        self.direction = np.full(self.num_envs, config.mean_direction_rad, dtype=np.float64)
        self.mean_speed = self.speed.copy()
        self.mean_direction = self.direction.copy()
        #: a current with zero std never changes after reset: its velocity is computed once
        self._constant = config.speed_std_mps == 0.0 and config.direction_std_rad == 0.0
        self._velocity: np.ndarray | None = None

    def _saturate(self, speed: np.ndarray) -> np.ndarray:
        return np.clip(speed, self.config.min_speed_mps, self.config.max_speed_mps)

    def reset(self, mask: np.ndarray | None, rng: np.random.Generator) -> None:
        """Redraw the state of the selected envs from the stationary distribution.

        With ranges, the env's means first (one uniform draw: speed, then direction). Speed ~
        N(mean speed, speed_std_mps) clipped to the saturation range, direction ~ N(mean
        direction, direction_std_rad). ``mask`` is a boolean array ``(num_envs,)`` or the
        increasing indices of its envs (an integer array); ``None`` resets every env.
        Components with zero std are set to their mean without drawing.
        """
        cfg = self.config
        if mask is None:
            idx = np.arange(self.num_envs)
        elif isinstance(mask, np.ndarray) and mask.dtype.kind in "iu":
            idx = mask
        else:
            idx = np.flatnonzero(np.asarray(mask, dtype=bool))
        n = idx.size
        if n == 0:
            return
        speed = np.full(n, cfg.mean_speed_mps)
        direction = np.full(n, cfg.mean_direction_rad)
        if cfg.randomized:
            ranges = [r for r in (cfg.mean_speed_range_mps, cfg.mean_direction_range_rad) if r]
            u = rng.random((n, len(ranges)))
            k = 0
            if cfg.mean_speed_range_mps is not None:
                lo, hi = cfg.mean_speed_range_mps
                speed = np.minimum(lo + (hi - lo) * u[:, 0], hi)
                k = 1
            if cfg.mean_direction_range_rad is not None:
                lo, hi = cfg.mean_direction_range_rad
                direction = lo + (hi - lo) * u[:, k]
            self.mean_speed[idx] = speed
            self.mean_direction[idx] = direction
        if cfg.speed_std_mps > 0.0:
            speed = speed + cfg.speed_std_mps * rng.standard_normal(n)
        if cfg.direction_std_rad > 0.0:
            direction = direction + cfg.direction_std_rad * rng.standard_normal(n)
        self.speed[idx] = self._saturate(speed)
        self.direction[idx] = direction
        if self._velocity is not None and n < self.num_envs:
            # the other envs' velocities are unchanged: recompute the reset rows only (the same
            # values as a whole recomputation), in a copy (an array handed out stays as it was)
            velocity = self._velocity.copy()
            velocity[idx] = _velocity_of(self.speed[idx], self.direction[idx])
            self._velocity = velocity
        else:
            self._velocity = None

    def step(self, dt: float, rng: np.random.Generator) -> None:
        """Advance every env by ``dt`` seconds (exact Gauss-Markov update, then saturation)."""
        if not dt > 0.0:
            raise ValueError(f"OceanCurrent.step dt must be > 0 s, got {dt!r}")
        cfg = self.config
        if self._constant:
            return
        mu = cfg.mu
        self._velocity = None
        mean_speed = self.mean_speed if cfg.randomized else cfg.mean_speed_mps
        mean_dir = self.mean_direction if cfg.randomized else cfg.mean_direction_rad
        if cfg.speed_std_mps > 0.0 or np.any(self.speed != mean_speed):
            speed = gauss_markov_step(self.speed, mean_speed, cfg.speed_std_mps, mu, dt, rng)
            self.speed = self._saturate(speed)
        if cfg.direction_std_rad > 0.0 or np.any(self.direction != mean_dir):
            self.direction = gauss_markov_step(
                self.direction, mean_dir, cfg.direction_std_rad, mu, dt, rng
            )

    def velocity(self) -> np.ndarray:
        """Inertial water velocity ``(num_envs, 2)`` = (east, north) components (m/s)."""
        if self._velocity is None:
            self._velocity = _velocity_of(self.speed, self.direction)
        return self._velocity


def _velocity_of(speed: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(east, north) water velocity ``(n, 2)`` (m/s) of speeds ``(n,)`` (m/s) and directions
    ``(n,)`` (rad, CCW from +x); elementwise, so any subset of rows gives the same values."""
    return speed[:, None] * np.stack((np.cos(direction), np.sin(direction)), -1)
