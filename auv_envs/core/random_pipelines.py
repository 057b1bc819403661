"""Random pipelines: a bank of smooth pipelines of random piecewise curvature, for training.

``pipeline="random_curvature"`` (or ``{"kind": "random_curvature", ...}`` with the fields of
:class:`RandomPipelineSpec`) builds, at construction, ``count`` pipelines from the spec's
``seed``; every episode then runs one of them, drawn from the env's stream at reset (the
simulator's per-episode pipeline draw, as ``pipelines=[...]``). The bank is the same for every
env built from the same spec; which pipeline an episode gets follows the env's reset seed.

Each pipeline: a straight lead-in of ``segment_length_m[0]``, then pieces of constant curvature,
their lengths uniform in ``segment_length_m``, a fraction ``straight_fraction`` of them
straight and the others of curvature uniform in ``[-max_curvature_1pm, max_curvature_1pm]``,
joined by clothoid transitions (continuous curvature), ``length_m`` long in all, from the
origin with a uniform random heading, on the flat seabed at ``SEABED_DEPTH_M``. A pipeline that
comes back within :data:`CLEARANCE_M` of itself (a loop) is drawn again. None of them is a
named pipeline (the held-out ``"meander"`` included).

Bounds: ``|curvature| <= max_curvature_1pm``, so the smallest radius is ``1 /
max_curvature_1pm``; :class:`~auv_envs.core.config.SimConfig` requires it to be at least
:data:`RADIUS_MARGIN` times the largest ``|lateral_offsets_m|`` (else an error naming both), so
that no lane comes near folding (the simulator raises for a radius below an offset).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from auv_envs.core.geometry import PathTable, table_from_segments
from auv_envs.core.pipelines import SEABED_DEPTH_M
from auv_envs.core.validation import OptionTypeError, check_int, check_range, coerce_fields

__all__ = [
    "CLEARANCE_M",
    "RADIUS_MARGIN",
    "RANDOM_KIND",
    "RandomPipelineSpec",
    "is_random_pipeline",
    "random_pipeline_spec",
]

RANDOM_KIND = "random_curvature"
#: the smallest radius of curvature must be at least this many times the largest |offset|
RADIUS_MARGIN = 2.0
#: points of a pipeline farther apart along it than half a turn at the tightest radius plus
#: this (m) must also be this far apart in the plane (no loop back onto itself)
CLEARANCE_M = 40.0
_MAX_TRIES = 200
_TRANSITION_M = 10.0


@dataclass(frozen=True)
class RandomPipelineSpec:
    """The bank of random pipelines (see the module docstring; SI units).

    Attributes:
        count: number of pipelines K in the bank, in [1, 1024].
        length_m: length of each pipeline (m), in [100, 5000].
        max_curvature_1pm: bound of |curvature| (1/m), in (0, 0.1] (radius >= 10 m); default
            0.02 (radius 50 m, the paper pipeline's tightest).
        segment_length_m: ``(lo, hi)``: each piece's length uniform in it (m), 20 <= lo <=
            length_m / 2, lo <= hi <= length_m.
        straight_fraction: probability that a piece is straight, in [0, 1].
        seed: seed of the bank (an integer >= 0): the same seed, the same pipelines.
    """

    count: int = 16
    length_m: float = 400.0
    max_curvature_1pm: float = 0.02
    segment_length_m: tuple[float, float] = (30.0, 90.0)
    straight_fraction: float = 0.3
    seed: int = 0

    def __post_init__(self) -> None:
        coerce_fields(self, "pipeline")
        check_int("pipeline.count", self.count, 1, 1024)
        check_range("pipeline.length_m", self.length_m, 100.0, 5000.0, unit="m")
        check_range("pipeline.max_curvature_1pm", self.max_curvature_1pm, 0.0, 0.1, False,
                    unit="1/m")  # fmt: skip
        check_range("pipeline.straight_fraction", self.straight_fraction, 0.0, 1.0)
        check_int("pipeline.seed", self.seed, 0)
        seg = self.segment_length_m
        if isinstance(seg, (str, bytes, Mapping)) or np.ndim(seg) != 1 or len(seg) != 2:
            raise OptionTypeError(f"pipeline.segment_length_m must be [lo, hi] (m), got {seg!r}")
        lo = check_range("pipeline.segment_length_m[0]", seg[0], 20.0, self.length_m / 2,
                         unit="m (at most half of length_m)")  # fmt: skip
        hi = check_range("pipeline.segment_length_m[1]", seg[1], lo, self.length_m, unit="m")
        object.__setattr__(self, "segment_length_m", (lo, hi))

    @property
    def min_radius_m(self) -> float:
        """The smallest radius of curvature of the bank's pipelines (m)."""
        return 1.0 / self.max_curvature_1pm

    def check_offsets(self, lateral_offsets_m) -> None:
        """Raise ``ValueError`` unless ``1 / max_curvature_1pm >= RADIUS_MARGIN * max |d|``."""
        widest = float(np.max(np.abs(np.asarray(lateral_offsets_m, dtype=float))))
        if widest * RADIUS_MARGIN > self.min_radius_m:
            raise ValueError(
                f"pipeline.max_curvature_1pm = {self.max_curvature_1pm} 1/m (radius "
                f"{self.min_radius_m:.1f} m) is too tight for lateral_offsets_m up to {widest} m: "
                f"the radius must be at least {RADIUS_MARGIN:g} x the largest |offset|, so "
                f"max_curvature_1pm <= {1.0 / (RADIUS_MARGIN * widest):.4g} 1/m"
            )

    def build(self, ds: float) -> list[PathTable]:
        """The ``count`` pipelines (tables of spacing ``ds`` m), deterministic in ``seed``."""
        return [self._one(k, ds) for k in range(self.count)]

    def _one(self, k: int, ds: float) -> PathTable:
        rng = np.random.default_rng([self.seed, k])
        for _ in range(_MAX_TRIES):
            table = table_from_segments(
                self._segments(rng), ds, _TRANSITION_M, (0.0, 0.0),
                float(rng.uniform(0.0, 2.0 * math.pi)), SEABED_DEPTH_M,
            )  # fmt: skip
            if _clear_of_itself(table, self.min_radius_m):
                return table
        raise ValueError(
            f"pipeline: no random pipeline of length {self.length_m} m without a loop in "
            f"{_MAX_TRIES} draws: lower max_curvature_1pm ({self.max_curvature_1pm}) or raise "
            "straight_fraction"
        )

    def _segments(self, rng: np.random.Generator) -> list[tuple[float, float]]:
        lo, hi = self.segment_length_m
        segs = [(lo, 0.0)]  # a straight lead-in
        total = lo
        while total < self.length_m:
            n = float(rng.uniform(lo, hi))
            straight = rng.uniform() < self.straight_fraction
            c = 0.0 if straight else float(rng.uniform(-1.0, 1.0)) * self.max_curvature_1pm
            left = self.length_m - total
            if left - n < lo:  # the last piece: the rest (at least lo long)
                n = left
            segs.append((n, c))
            total += n
        return segs

    def as_dict(self) -> dict[str, Any]:
        return {"kind": RANDOM_KIND, **dataclasses.asdict(self)}


def _clear_of_itself(table: PathTable, min_radius_m: float) -> bool:
    """Whether points of ``table`` more than ``pi R_min + CLEARANCE_M`` apart along it are at
    least ``CLEARANCE_M`` apart in the plane (sampled every 5 m)."""
    step = max(1, int(round(5.0 / table.ds)))
    xy = np.stack([table.x[::step], table.y[::step]], axis=1)
    s = np.arange(xy.shape[0]) * step * table.ds
    far = np.abs(s[:, None] - s[None, :]) > math.pi * min_radius_m + CLEARANCE_M
    d2 = np.sum((xy[:, None, :] - xy[None, :, :]) ** 2, axis=-1)
    return not np.any(far & (d2 < CLEARANCE_M**2))


def is_random_pipeline(spec: Any) -> bool:
    """Whether a pipeline spec is a random bank: ``"random_curvature"``, a mapping with
    ``kind: random_curvature`` or a :class:`RandomPipelineSpec`."""
    if isinstance(spec, RandomPipelineSpec):
        return True
    if isinstance(spec, str):
        return spec == RANDOM_KIND
    return isinstance(spec, Mapping) and spec.get("kind") == RANDOM_KIND


def random_pipeline_spec(spec: Any) -> RandomPipelineSpec:
    """The :class:`RandomPipelineSpec` of a random-bank pipeline spec (unknown keys raise
    naming them and the accepted ones)."""
    if isinstance(spec, RandomPipelineSpec):
        return spec
    if isinstance(spec, str):
        return RandomPipelineSpec()
    fields = {f.name for f in dataclasses.fields(RandomPipelineSpec)}
    rest = {k: v for k, v in spec.items() if k != "kind"}
    unknown = sorted(set(rest) - fields)
    if unknown:
        raise OptionTypeError(
            f"unknown pipeline keys {unknown} for kind {RANDOM_KIND!r}; accepted: "
            f"{['kind', *sorted(fields)]}"
        )
    return RandomPipelineSpec(**rest)
