"""The world's boundaries: the sea surface and the seabed on which the pipeline lies.

Conventions: depth ``z`` is positive down, the sea surface is ``z = 0``. The pipeline lies on the
seabed, so a pipeline table's depth profile *is* the seabed depth along the pipeline; across the
pipeline the seabed is a plane of the configured cross slope (flat by default;
:mod:`auv_envs.core.seabed`). A vehicle path flies ``altitude_m`` above the local seabed. So:

* every pipeline depth must be ``> 0`` (below the surface);
* every vehicle path depth must be ``>= 0`` (``altitude < pipeline depth`` everywhere);
* every start position must lie in the water column: ``0 <= depth < seabed depth`` under it;
* a start arc length and every along-track offset must be shorter than the pipeline; a start
  arc length drawn per episode (``start.arc_length_range_m``) has its range inside every
  pipeline (:func:`start_arc_bounds`).

:func:`check_in_water` raises a ``ValueError`` naming the option at construction;
:func:`seabed_depth_under` gives the seabed depth under each vehicle while stepping (for
``grounded``, see :mod:`auv_envs.tasks.base`). The simulator itself keeps ``z >= 0`` (the
surface is a hard boundary).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from auv_envs.core.geometry import PathBank, PathTable

if TYPE_CHECKING:  # pragma: no cover
    from auv_envs.core.config import SimConfig

__all__ = ["START_END_MARGIN_M", "check_in_water", "seabed_depth_under", "start_arc_bounds"]

#: ``start.arc_length_range_m = "random"`` starts the leader at least this far (m) before the
#: end of its pipeline, so that every episode has a mission to fly (50 s at 1 m/s)
START_END_MARGIN_M = 50.0


def start_arc_bounds(
    config: SimConfig, pipelines: Sequence[PathTable]
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lo, hi)``, each ``(n_pipelines,)`` (m): the range of the leader's start arc length on
    each pipeline when it is drawn per episode (``start.arc_length_range_m``), else None.
    ``"random"``: ``[max(0, max l0), L - START_END_MARGIN_M - max(0, -min l0)]`` (every
    vehicle starts on the pipeline, the foremost at least the margin before its end);
    ``(lo, hi)``: as given. Raises
    ``ValueError`` naming the option when a range does not fit a pipeline."""
    r = config.start.arc_length_range_m
    if r is None or config.start.positions_m is not None:
        return None
    lengths = np.array([p.length for p in pipelines])
    name = "start.arc_length_range_m (start_arc_length_m)"
    behind = max(0.0, *config.along_track_offsets_m)  # the rearmost vehicle's l0
    ahead = max(0.0, -min(config.along_track_offsets_m))  # the foremost's distance ahead
    if isinstance(r, str):  # "random"
        lo = np.full(lengths.shape, behind)
        hi = lengths - START_END_MARGIN_M - ahead
        bad = np.flatnonzero(hi < lo)
        if bad.size:
            p = int(bad[0])
            need = behind + ahead + START_END_MARGIN_M
            raise ValueError(
                f"{name} = 'random' needs pipelines longer than max(0, max l0) + max(0, -min "
                f"l0) + {START_END_MARGIN_M} m = {need} m; pipeline {p} is {lengths[p]:.1f} m: "
                "give a range [lo, hi] instead"
            )
        return lo, hi
    lo, hi = r
    if hi + ahead >= lengths.min():
        raise ValueError(
            f"{name} = {list(r)}: hi (plus the foremost vehicle's {ahead} m ahead of the "
            f"leader) must be below the shortest pipeline's length ({lengths.min():.1f} m), so "
            "that the fleet starts on every pipeline"
        )
    return np.full(lengths.shape, lo), np.full(lengths.shape, hi)


def check_in_water(
    config: SimConfig, pipelines: Sequence[PathTable], paths: Sequence[PathTable]
) -> None:
    """Raise ``ValueError`` naming the option when a pipeline, a vehicle path or a start lies
    outside the water column (see the module docstring). ``paths[p * V + v]`` is vehicle v's
    path over pipeline p, as :func:`auv_envs.core.simulator.build_paths` builds them."""
    V = config.n_vehicles
    for p, pipe in enumerate(pipelines):
        k = int(np.argmin(pipe.z))
        if pipe.z[k] <= 0.0:
            raise ValueError(
                f"pipeline {p} lies {pipe.z[k]:.3f} m deep at s = {k * pipe.ds:.1f} m: the "
                "pipeline is on the seabed, so its depth must be > 0 m everywhere"
            )
        for v in range(V):
            path = paths[p * V + v]
            k = int(np.argmin(path.z))
            if path.z[k] < 0.0:
                alt = config.altitudes_m[v]
                seabed = path.z + alt  # the seabed under the lane
                raise ValueError(
                    f"altitudes_m[{v}] = {alt} m puts vehicle {v} above the sea surface over "
                    f"pipeline {p}: the seabed under its lane lies {seabed[k]:.3f} m deep at "
                    f"s = {k * path.ds:.1f} m; each altitude must be at most the smallest "
                    f"seabed depth under its lane ({seabed.min():.3f} m)"
                )
    shortest = min(pipe.length for pipe in pipelines)
    for v, l0 in enumerate(config.along_track_offsets_m):
        if abs(l0) >= shortest:
            raise ValueError(
                f"along_track_offsets_m[{v}] = {l0} m must be shorter than the pipeline "
                f"({shortest:.1f} m): |l0| < pipeline length"
            )
    positions = config.start.positions_m
    if positions is None:
        if config.start.arc_length_range_m is not None:
            start_arc_bounds(config, pipelines)
            return
        if config.start.arc_length_m >= shortest:
            raise ValueError(
                f"start.arc_length_m (start_arc_length_m) = {config.start.arc_length_m} m must "
                f"be in [0, {shortest:.1f}) m: the leader starts on the pipeline"
            )
        return
    pos = np.asarray(positions, dtype=float)
    bank = PathBank(list(pipelines))
    slope = config.seabed.slope if config.seabed is not None else 0.0
    for p in range(len(pipelines)):
        idx = np.full(V, p, dtype=np.intp)
        pt = bank.lookup(idx, bank.closest_arc_length(idx, pos[:, :2]))
        lateral = -np.sin(pt.psi) * (pos[:, 0] - pt.x) + np.cos(pt.psi) * (pos[:, 1] - pt.y)
        seabed = pt.z + lateral * slope
        for v in range(V):
            if pos[v, 2] >= seabed[v]:
                raise ValueError(
                    f"start.positions_m[{v}] has depth {pos[v, 2]} m, at or below the seabed "
                    f"({seabed[v]:.3f} m deep there, pipeline {p}): a start must lie in the "
                    "water column, 0 <= depth < seabed depth"
                )


def seabed_depth_under(
    pipeline_bank: PathBank,
    pipeline_index: np.ndarray,
    sigma: np.ndarray,
    lateral_m: np.ndarray | float = 0.0,
    slope: float = 0.0,
) -> np.ndarray:
    """Seabed depth (m, positive down) under vehicles abeam of pipeline arc lengths ``sigma``.

    ``pipeline_index`` (num_envs,) and ``sigma`` (num_envs, n_vehicles): each vehicle's
    generalised along-path length (its virtual target's pipeline arc length); ``lateral_m`` its
    signed distance from the pipeline (m, + left), ``slope`` the tangent of the cross slope
    (:class:`~auv_envs.core.seabed.SeabedConfig`): ``z_pipe(sigma) + lateral_m * slope``.
    """
    idx = np.broadcast_to(np.asarray(pipeline_index)[:, None], np.shape(sigma))
    z = pipeline_bank.lookup(idx, sigma).z
    return z + np.asarray(lateral_m) * slope if slope != 0.0 else z
