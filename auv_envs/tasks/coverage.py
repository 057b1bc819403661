"""Inspection coverage: which metres of pipeline each vehicle's camera has imaged.

Camera model (see ``docs/coverage.md`` for the figures). Every vehicle carries one camera at its
position, fixed to the hull, with a **conical** field of view of full angle ``fov_rad`` (a
circular approximation of the sensor's rectangle) and an optical range limit ``range_m`` (the
distance at which turbid water leaves no usable contrast). Its optical axis, in the world frame
(x east, y north, z depth positive down), for a vehicle of yaw ``psi`` (counter-clockwise from
+x):

* ``"down"``: ``a = (0, 0, 1)`` (straight down, whatever the heading);
* ``"left"``: ``a = cos(t) (-sin psi, cos psi, 0) + sin(t) (0, 0, 1)``, tilted ``t =
  side_tilt_rad`` below the horizontal towards the vehicle's port (left) side;
* ``"right"``: ``a = cos(t) (sin psi, -cos psi, 0) + sin(t) (0, 0, 1)``, towards starboard.

By default (``CameraConfig.mounting = None``) the mounting follows the vehicle's role: the
vehicle at lateral offset 0 (above the pipeline) looks down; a vehicle with a positive offset
(left of the pipeline) looks right, one with a negative offset looks left, i.e. every side camera
looks towards the pipeline when the vehicle flies its lane along the pipeline's direction.

A pipeline point ``p`` (on the pipeline's centre line, on the seabed: the pipeline table's
``x, y, z``) is **imaged** at a step by a camera at ``q`` when ``r = p - q`` lies inside the
cone, ``r . a >= cos(fov_rad / 2) |r|`` (and ``r . a > 0``), and within range, ``|r| <=
range_m``. Occlusion is ignored (flat seabed, camera above it).

Record. The pipeline of every environment is cut into bins of ``bin_width_m`` ``w`` (1 m by
default) of its horizontal arc length ``sigma``: bin ``k`` covers ``[k w, (k + 1) w)`` and is
represented by the pipeline point at its centre ``sigma_k = (k + 1/2) w`` (the *bin point*);
a pipeline of length ``L`` has ``floor(L / w)`` bins (a tail shorter than a bin at its far end is
not recorded). :meth:`CoverageTracker.update` marks, per vehicle, the bins whose point the camera
images at this step; the record ``seen`` (num_envs, n_bins, n_vehicles) accumulates (logical
OR) from the last reset. Only the bins near each vehicle are tested: those within ``range_m +
search_margin_m`` (+ one bin) of the pipeline arc length abeam of the vehicle, its virtual
target's ``sigma`` plus its along-track offset from that target (``s_e``). A pipeline point
within the range limit lies in that window whenever that estimate of the abeam arc length is
right to within the margin: exactly on straight pipe, and on a curve of radius ``R_c`` for a
vehicle at lateral offset ``d`` to within ``|s_e d| / R_c``.

Summary (:meth:`CoverageTracker.summary`, one value per environment). The **inspected** pipeline
is the set of bins whose centre lies between the smallest and the largest pipeline arc length
the *leading* vehicle's virtual target has had since the reset (vehicle 0, the leader, unless
``update(leader_index=...)`` names another, e.g. after a leader failure): the stretch the
mission has flown. Over it:

* ``at_least_1``, ``at_least_2``, ``all``: fractions of the inspected length imaged by at least
  one, at least two, and all ``n_vehicles`` cameras (NaN while nothing is inspected);
* ``longest_gap_m``: the longest run of consecutive inspected bins that **no** camera imaged
  (m, a whole number of bins; 0 when there is none);
* ``inspected_m``: the inspected length (m).

Everything is batched: one call tests every (environment, vehicle, nearby bin) with NumPy
arrays, no Python loop over environments or vehicles. Calling :meth:`update` twice on the same
state changes nothing (the record is an OR), so a task may call it from every reward evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_envs.core.geometry import PathBank, PathTable
from auv_envs.core.kernels import BLOCK_ENVS, PARALLEL_THRESHOLD
from auv_envs.core.validation import check_int, check_range, coerce_fields

try:  # Numba is optional
    import numba
except ImportError:  # pragma: no cover - numba is optional
    numba = None

HAVE_NUMBA = numba is not None

__all__ = ["MOUNTINGS", "CameraConfig", "CoverageTracker", "mountings_from_offsets"]

MOUNTINGS = ("down", "left", "right")
SUMMARY_KEYS = ("at_least_1", "at_least_2", "all", "longest_gap_m", "inspected_m")
_OFFSET_ZERO_M = 1e-9  #: |lateral offset| below this counts as "above the pipeline"


@dataclass(frozen=True)
class CameraConfig:
    """The camera every vehicle carries (module docstring for the geometry).

    Attributes:
        fov_rad: full angle of the conical field of view, in (0, pi) rad; default 60 deg
            (an 80-degree lens behind a flat port, underwater).
        range_m: optical range limit (m), in (0, 1000]; default 10 m.
        side_tilt_rad: depression of a side camera's axis below the horizontal, in [0, pi/2]
            rad; default 45 deg.
        mounting: one of ``"down"``, ``"left"``, ``"right"`` per vehicle (leader first), or
            ``None`` to derive it from the lateral offsets (:func:`mountings_from_offsets`).

    With the defaults the paper's formation (leader 5 m above the pipeline, followers 7 m to
    the sides at 5 m altitude) images the pipeline with all three cameras on its slots: the
    leader a strip of +-5 tan(30 deg) = +-2.89 m along the pipe, each follower +-4.69 m (the
    pipe abeam is 8.6 m away, 9.5 deg off its axis).
    """

    fov_rad: float = math.radians(60.0)
    range_m: float = 10.0
    side_tilt_rad: float = math.radians(45.0)
    mounting: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        coerce_fields(self, "camera")
        check_range("camera.fov_rad", self.fov_rad, 0.0, math.pi, False, False, "rad")
        check_range("camera.range_m", self.range_m, 0.0, 1000.0, False, True, "m")
        check_range("camera.side_tilt_rad", self.side_tilt_rad, 0.0, math.pi / 2, unit="rad")
        if self.mounting is not None:
            if isinstance(self.mounting, str):
                raise ValueError(
                    f"camera.mounting must be None or a sequence of {MOUNTINGS} (one per "
                    f"vehicle), got {self.mounting!r}"
                )
            items = tuple(self.mounting)
            for i, m in enumerate(items):
                if m not in MOUNTINGS:
                    raise ValueError(f"camera.mounting[{i}] must be one of {MOUNTINGS}, got {m!r}")
            object.__setattr__(self, "mounting", items)


def mountings_from_offsets(lateral_offsets_m: Sequence[float]) -> tuple[str, ...]:
    """The default mounting per vehicle: ``"down"`` at offset 0, else towards the pipeline
    (offset > 0, left of the pipeline: ``"right"``; offset < 0: ``"left"``)."""
    out = []
    for d in np.asarray(lateral_offsets_m, dtype=float).reshape(-1):
        if abs(d) < _OFFSET_ZERO_M:
            out.append("down")
        else:
            out.append("right" if d > 0 else "left")
    return tuple(out)


def _resolve_backend(name: str) -> str:
    if name not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend must be one of ('auto', 'numpy', 'numba'), got {name!r}")
    if name == "numba" and not HAVE_NUMBA:
        raise ValueError('backend="numba" needs Numba: pip install "auv_envs[fast]"')
    if name == "auto":
        return "numba" if HAVE_NUMBA else "numpy"
    return name


class CoverageTracker:
    """Per-metre record of which cameras imaged each env's pipeline (module docstring).

    Args:
        pipelines: the pipelines (a :class:`PathBank`, e.g. ``Simulator.pipeline_bank``, or
            their tables); env ``e`` flies pipeline ``pipeline_index[e]`` (given to
            :meth:`update`).
        lateral_offsets_m: each vehicle's signed lateral offset (m, + left; leader first), for
            the default mounting and the number of vehicles.
        num_envs: number of environments.
        camera: the camera (default :class:`CameraConfig`).
        bin_width_m: bin width along the pipeline (m), in (0, 100]; default 1 m.
        search_margin_m: along-track slack (m, >= 0) added to the range when choosing the bins
            to test around each vehicle; default 2 m.
        backend: ``"numpy"`` (the reference), ``"numba"`` (a compiled loop, same arithmetic;
            needs Numba) or ``"auto"`` (Numba when installed).
    """

    def __init__(
        self,
        pipelines: PathBank | Sequence[PathTable],
        lateral_offsets_m: Sequence[float],
        num_envs: int = 1,
        camera: CameraConfig | None = None,
        bin_width_m: float = 1.0,
        search_margin_m: float = 2.0,
        backend: str = "auto",
    ) -> None:
        self.bank = pipelines if isinstance(pipelines, PathBank) else PathBank(list(pipelines))
        self.num_envs = check_int("num_envs", num_envs, 1)
        offsets = np.asarray(lateral_offsets_m, dtype=float).reshape(-1)
        if offsets.size == 0 or not np.all(np.isfinite(offsets)):
            raise ValueError(f"lateral_offsets_m must be finite, one per vehicle, got {offsets}")
        self.n_vehicles = int(offsets.size)
        self.camera = CameraConfig() if camera is None else camera
        if not isinstance(self.camera, CameraConfig):
            raise ValueError(f"camera must be a CameraConfig, got {type(self.camera).__name__}")
        mounting = self.camera.mounting or mountings_from_offsets(offsets)
        if len(mounting) != self.n_vehicles:
            raise ValueError(
                f"camera.mounting has {len(mounting)} entries for {self.n_vehicles} vehicles"
            )
        self.mounting = tuple(mounting)
        self.bin_width_m = check_range("bin_width_m", bin_width_m, 0.0, 100.0, False, unit="m")
        margin = check_range("search_margin_m", search_margin_m, 0.0, 1000.0, unit="m")
        self.search_margin_m = margin
        self.backend = _resolve_backend(backend)
        self._build_tables()
        self._cos2_half = math.cos(self.camera.fov_rad / 2) ** 2
        self._range2 = self.camera.range_m**2
        self.reset()

    # ------------------------------------------------------------------ construction
    def _build_tables(self) -> None:
        """Bins per pipeline and the padded table of bin points (x, y, z)."""
        w, P = self.bin_width_m, self.bank.n_paths
        self.bins_per_pipeline = np.floor(self.bank.lengths / w + 1e-9).astype(np.intp)
        if self.bins_per_pipeline.min() < 1:
            raise ValueError(
                f"bin_width_m = {w} m must not exceed the shortest pipeline's length "
                f"({self.bank.lengths.min():.3f} m)"
            )
        self.n_bins = int(self.bins_per_pipeline.max())
        centres = (np.arange(self.n_bins) + 0.5) * w
        reach = self.camera.range_m + self.search_margin_m
        self._window = 2 * int(np.ceil(reach / w)) + 2  # bins tested per vehicle and step
        self._pad = self._window  # window starts are clipped to [-pad, n_bins]
        self._stride = self.n_bins + 2 * self._pad
        pt = self.bank.lookup(
            np.repeat(np.arange(P), self.n_bins).reshape(P, -1), np.tile(centres, (P, 1))
        )
        table = np.zeros((3, P, self._stride))
        inner = slice(self._pad, self._pad + self.n_bins)
        table[0, :, inner], table[1, :, inner], table[2, :, inner] = pt.x, pt.y, pt.z
        self._bin_xyz = table.reshape(3, -1)  # flat (3, P * stride), padding never imaged
        self._reach_m = reach
        side = {"down": 0.0, "left": 1.0, "right": -1.0}
        self._side = np.array([side[m] for m in self.mounting])  # +1 port, -1 starboard
        tilt = self.camera.side_tilt_rad
        self._axis_h = np.where(self._side != 0.0, math.cos(tilt), 0.0)  # horizontal part
        self._axis_z = np.where(self._side != 0.0, math.sin(tilt), 1.0)  # downward part

    # ------------------------------------------------------------------ api
    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the record and the inspected stretch of the envs in ``mask`` (all when None)."""
        E, V = self.num_envs, self.n_vehicles
        if mask is None:
            self._seen = np.zeros((E, V, self._stride), dtype=bool)  # vehicle-major
            self._seen_flat = self._seen.reshape(-1)  # a view: the array is contiguous
            self._sigma_lo = np.full(E, np.inf)
            self._sigma_hi = np.full(E, -np.inf)
            self._pidx = np.zeros(E, dtype=np.intp)
            return
        m = np.asarray(mask, dtype=bool)
        if m.shape != (E,):
            raise ValueError(f"mask must have shape ({E},), got {m.shape}")
        rows = np.flatnonzero(m)  # indices: cheaper than the mask for a few of many envs
        self._seen[rows] = False
        self._sigma_lo[rows], self._sigma_hi[rows] = np.inf, -np.inf

    def camera_axes(self, headings_rad: np.ndarray) -> np.ndarray:
        """Unit optical axes (num_envs, n_vehicles, 3) (x east, y north, z down) for yaws
        ``headings_rad`` (num_envs, n_vehicles) (module docstring)."""
        psi = np.asarray(headings_rad, dtype=float)
        h = self._side * self._axis_h
        return np.stack(
            [-np.sin(psi) * h, np.cos(psi) * h, np.broadcast_to(self._axis_z, psi.shape)], axis=-1
        )

    def update(
        self,
        positions_m: np.ndarray,
        headings_rad: np.ndarray,
        sigma_m: np.ndarray,
        pipeline_index: np.ndarray | None = None,
        along_track_m: np.ndarray | None = None,
        leader_index: np.ndarray | None = None,
    ) -> np.ndarray:
        """Record what every camera images at this step (OR into :attr:`seen`).

        Args:
            positions_m: (num_envs, n_vehicles, 3) camera positions (x east, y north, depth).
            headings_rad: (num_envs, n_vehicles) yaw psi_B (rad, counter-clockwise from +x).
            sigma_m: (num_envs, n_vehicles) pipeline arc length of each vehicle's virtual target
                (``Observables.sigma``, m); vehicle 0's defines the inspected stretch.
            pipeline_index: (num_envs,) pipeline of every env (default: all pipeline 0).
            along_track_m: (num_envs, n_vehicles) along-track offset of each vehicle from its
                target (m, ``Observables.s_e``), centring the bins tested; None computes it
                from a pipeline look-up at ``sigma_m``.
            leader_index: (num_envs,) the vehicle whose target's ``sigma`` extends the inspected
                stretch at this step (the leading vehicle; default 0, the leader).

        Returns:
            ``(num_envs, n_vehicles)`` int: how many bins each camera images at this step.
        """
        q, psi, sigma, pidx = self._check_update(positions_m, headings_rad, sigma_m, pipeline_index)
        self._pidx = pidx
        lead = sigma[np.arange(self.num_envs), self._check_leader(leader_index)]
        self._sigma_lo = np.minimum(self._sigma_lo, lead)
        self._sigma_hi = np.maximum(self._sigma_hi, lead)
        along = self._along_track(q, sigma, pidx, along_track_m)
        hits = np.zeros(sigma.shape, dtype=np.int64)
        if self.backend == "numba":
            _update_kernel(
                self._seen, q, psi, sigma, along, pidx, self._bin_xyz, self._stride, self._pad,
                self._window, self.n_bins, self.bins_per_pipeline, self.bin_width_m,
                self._reach_m, self._side * self._axis_h, self._axis_z, self._cos2_half,
                self._range2, hits,
            )  # fmt: skip
        else:
            self._update_numpy(q, psi, sigma, along, pidx, hits)
        return hits

    def record(self, q, psi, sigma, pidx, along, leader_index=None, rows=None) -> np.ndarray:
        """:meth:`update` without its argument checks (for the tasks, which pass valid arrays
        of their simulator, ``along`` given), compiled backend only; ``rows``: the envs these
        ``(n, ...)`` arrays describe (None: all), so that only those envs are touched."""
        n = sigma.shape[0]
        lead = sigma[np.arange(n), 0 if leader_index is None else leader_index]
        hits = np.zeros(sigma.shape, dtype=np.int64)
        if rows is None:
            self._pidx = pidx
            self._sigma_lo = np.minimum(self._sigma_lo, lead)
            self._sigma_hi = np.maximum(self._sigma_hi, lead)
            seen = self._seen
        else:
            p = self._pidx.copy()
            p[rows] = pidx
            self._pidx = p
            self._sigma_lo[rows] = np.minimum(self._sigma_lo[rows], lead)
            self._sigma_hi[rows] = np.maximum(self._sigma_hi[rows], lead)
            seen = self._seen[rows]
        kernel = _update_parallel if hits.size >= PARALLEL_THRESHOLD else _update_kernel
        kernel(
            seen, q, psi, sigma, along, pidx, self._bin_xyz, self._stride, self._pad,
            self._window, self.n_bins, self.bins_per_pipeline, self.bin_width_m,
            self._reach_m, self._side * self._axis_h, self._axis_z, self._cos2_half,
            self._range2, hits,
        )  # fmt: skip
        if rows is not None:
            self._seen[rows] = seen
        return hits

    def _along_track(self, q, sigma, pidx, along_track_m) -> np.ndarray:
        if along_track_m is not None:
            along = np.asarray(along_track_m, dtype=float)
            if along.shape != sigma.shape or not np.all(np.isfinite(along)):
                raise ValueError(f"along_track_m must be finite with shape {sigma.shape}")
            return along
        pt = self.bank.lookup(np.broadcast_to(pidx[:, None], sigma.shape), sigma)
        return np.cos(pt.psi) * (q[..., 0] - pt.x) + np.sin(pt.psi) * (q[..., 1] - pt.y)

    def _update_numpy(self, q, psi, sigma, along, pidx, hits) -> None:
        """The reference update (same arithmetic as the compiled kernel)."""
        E, V, W = self.num_envs, self.n_vehicles, self._window
        k0 = self._window_start(sigma, along)
        k = k0[..., None] + np.arange(W)  # (E, V, W) bin indices
        valid = (k >= 0) & (k < self.bins_per_pipeline[pidx][:, None, None])
        flat = (pidx[:, None, None] * self._stride + self._pad) + k
        rx = np.take(self._bin_xyz[0], flat) - q[..., 0, None]
        ry = np.take(self._bin_xyz[1], flat) - q[..., 1, None]
        rz = np.take(self._bin_xyz[2], flat) - q[..., 2, None]
        axis = self.camera_axes(psi)
        dot = rx * axis[..., 0, None] + ry * axis[..., 1, None] + rz * axis[..., 2, None]
        dist2 = rx * rx + ry * ry + rz * rz
        hit = valid & (dist2 <= self._range2) & (dot > 0.0) & (dot * dot >= self._cos2_half * dist2)
        base = (np.arange(E * V).reshape(E, V) * self._stride + self._pad) + k0
        target = (base[..., None] + np.arange(W))[hit]
        self._seen_flat[target] = True
        hits[...] = hit.sum(axis=-1)

    def _window_start(self, sigma: np.ndarray, along: np.ndarray) -> np.ndarray:
        """First bin tested per (env, vehicle): ``reach`` before the abeam arc length, clipped
        into the padding so that every tested index exists."""
        start = np.floor((sigma + along - self._reach_m) / self.bin_width_m)
        return np.clip(start, -self._pad, self.n_bins).astype(np.intp)

    def _check_leader(self, leader_index) -> np.ndarray:
        if leader_index is None:
            return np.zeros(self.num_envs, dtype=np.intp)
        lead = np.asarray(leader_index)
        if lead.shape != (self.num_envs,) or lead.min() < 0 or lead.max() >= self.n_vehicles:
            raise ValueError(
                f"leader_index must have shape ({self.num_envs},) with values in "
                f"[0, {self.n_vehicles - 1}]"
            )
        return lead.astype(np.intp)

    def _check_update(self, positions_m, headings_rad, sigma_m, pipeline_index):
        E, V = self.num_envs, self.n_vehicles
        q = np.asarray(positions_m, dtype=float)
        psi = np.asarray(headings_rad, dtype=float)
        sigma = np.asarray(sigma_m, dtype=float)
        for name, arr, shape in (
            ("positions_m", q, (E, V, 3)),
            ("headings_rad", psi, (E, V)),
            ("sigma_m", sigma, (E, V)),
        ):
            if arr.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")
        if pipeline_index is None:
            pidx = np.zeros(E, dtype=np.intp)
        else:
            pidx = np.asarray(pipeline_index, dtype=np.intp)
            if pidx.shape != (E,) or pidx.min() < 0 or pidx.max() >= self.bank.n_paths:
                raise ValueError(
                    f"pipeline_index must have shape ({E},) with values in "
                    f"[0, {self.bank.n_paths - 1}]"
                )
        return q, psi, sigma, pidx

    # ------------------------------------------------------------------ read-out
    @property
    def seen(self) -> np.ndarray:
        """(num_envs, n_bins, n_vehicles) bool view: bin imaged by that camera since the reset
        (bins beyond an env's pipeline stay False)."""
        return self._seen[:, :, self._pad : self._pad + self.n_bins].transpose(0, 2, 1)

    def counts(self, env_index: int = 0) -> np.ndarray:
        """(bins of env ``env_index``'s pipeline,) int: how many cameras imaged each bin."""
        n = int(self.bins_per_pipeline[self._pidx[env_index]])
        return self._seen[env_index, :, self._pad : self._pad + n].sum(axis=0)

    def inspected_range(self, rows: np.ndarray | slice = slice(None)):
        """(first, last) inspected bin of the envs ``rows`` ((n,) int each; last < first when
        nothing is inspected): the bins whose centre lies in the leader target's arc-length
        range since the reset."""
        w = self.bin_width_m
        n_env = self.bins_per_pipeline[self._pidx[rows]]
        with np.errstate(invalid="ignore"):  # inf - inf before the first update
            lo = np.ceil(self._sigma_lo[rows] / w - 0.5)
            hi = np.floor(self._sigma_hi[rows] / w - 0.5)
        first = np.clip(np.nan_to_num(lo, nan=0.0), 0, n_env).astype(np.intp)
        last = np.clip(np.nan_to_num(hi, nan=-1.0), -1, n_env - 1).astype(np.intp)
        return first, last

    def summary(self, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Coverage of every env (module docstring): a dict of (num_envs,) float arrays.

        ``mask`` (num_envs,) bool restricts the computation to those envs (the others are NaN),
        e.g. the envs whose episode ends at this step.
        """
        E = self.num_envs
        m = np.ones(E, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if m.shape != (E,):
            raise ValueError(f"mask must have shape ({E},), got {m.shape}")
        block = np.full((len(SUMMARY_KEYS), E), np.nan)  # one allocation, a row per key
        out = dict(zip(SUMMARY_KEYS, block, strict=True))
        if not m.any():
            return out
        if self.backend == "numba":  # one compiled pass over the ended envs' bins
            rows = np.flatnonzero(m)
            first, last = self.inspected_range(rows)
            _summary_kernel(self._seen, rows, first, last, self._pad, self.n_vehicles,
                            self.bin_width_m, block)  # fmt: skip
            return out
        rows = slice(None) if m.all() else np.flatnonzero(m)
        seen = self._seen[rows, :, self._pad : self._pad + self.n_bins]
        count = seen.sum(axis=1, dtype=np.int32)  # (n, B) cameras per bin
        first, last = self.inspected_range(rows)
        k = np.arange(self.n_bins)
        inspected = (k >= first[:, None]) & (k <= last[:, None])
        n_insp = np.maximum(last - first + 1, 0)
        safe = np.maximum(n_insp, 1)
        for key, need in (("at_least_1", 1), ("at_least_2", 2), ("all", self.n_vehicles)):
            covered = np.count_nonzero(inspected & (count >= need), axis=1)
            out[key][rows] = np.where(n_insp > 0, covered / safe, np.nan)
        gap = inspected & (count == 0)
        out["longest_gap_m"][rows] = _longest_run(gap) * self.bin_width_m
        out["inspected_m"][rows] = n_insp * self.bin_width_m
        return out


def _summary_loop(seen, rows, first, last, pad, need_all, width, out) -> None:
    """:meth:`CoverageTracker.summary`'s NumPy arithmetic for the envs ``rows`` as one loop
    over their inspected bins (``first[j]..last[j]``, :meth:`~CoverageTracker.inspected_range`):
    the fractions at least 1 / 2 / ``need_all`` cameras image (``covered / n`` in float64, NaN
    when nothing is inspected), the longest run of bins no camera images times ``width`` (m)
    and the inspected length ``n * width`` (m) into ``out[:, rows[j]]`` (rows of
    :data:`SUMMARY_KEYS`). Bins outside the inspected range count for nothing, so the range is
    all the loop reads (compiled by Numba when installed)."""
    V = seen.shape[1]
    for j in range(rows.shape[0]):
        e = rows[j]
        n = max(last[j] - first[j] + 1, 0)
        c1 = 0
        c2 = 0
        ca = 0
        run = 0
        best = 0
        for k in range(first[j], last[j] + 1):
            count = 0
            for v in range(V):
                if seen[e, v, pad + k]:
                    count += 1
            if count >= 1:
                c1 += 1
            if count >= 2:
                c2 += 1
            if count >= need_all:
                ca += 1
            if count == 0:
                run += 1
                if run > best:
                    best = run
            else:
                run = 0
        if n > 0:
            out[0, e] = c1 / n
            out[1, e] = c2 / n
            out[2, e] = ca / n
        out[3, e] = best * width
        out[4, e] = n * width


def _longest_run(flags: np.ndarray) -> np.ndarray:
    """Length of the longest run of consecutive True per row of ``flags`` (n, B) (bins)."""
    c = np.cumsum(flags, axis=1, dtype=np.int32)
    base = np.maximum.accumulate(np.where(flags, 0, c), axis=1)
    return (c - base).max(axis=1, initial=0)


def _update_envs(e0, e1, seen, q, psi, sigma, along, pidx, table, stride, pad, window, n_bins,
                 bins_env, width, reach, axis_h, axis_z, cos2, range2, hits):  # fmt: skip
    """The bins imaged by the cameras of envs ``e0 .. e1 - 1`` (a block of
    :func:`_update_loop`'s envs: one call per block, not per env)."""
    V = sigma.shape[1]
    for i in range(e0 * V, e1 * V):
        e, v = i // V, i % V
        p = pidx[e]
        start = math.floor((sigma[e, v] + along[e, v] - reach) / width)
        k0 = int(min(max(start, -pad), n_bins))
        ax = -math.sin(psi[e, v]) * axis_h[v]
        ay = math.cos(psi[e, v]) * axis_h[v]
        az = axis_z[v]
        n = 0
        for j in range(window):
            k = k0 + j
            if k < 0 or k >= bins_env[p]:
                continue
            i = p * stride + pad + k
            rx = table[0, i] - q[e, v, 0]
            ry = table[1, i] - q[e, v, 1]
            rz = table[2, i] - q[e, v, 2]
            dot = rx * ax + ry * ay + rz * az
            dist2 = rx * rx + ry * ry + rz * rz
            if dist2 <= range2 and dot > 0.0 and dot * dot >= cos2 * dist2:
                seen[e, v, pad + k] = True
                n += 1
        hits[e, v] = n


def _update_loop(seen, q, psi, sigma, along, pidx, table, stride, pad, window, n_bins,
                 bins_env, width, reach, axis_h, axis_z, cos2, range2, hits):  # fmt: skip
    """:meth:`CoverageTracker._update_numpy` as one loop over (env, vehicle, bin): the same
    arithmetic in the same order, no temporaries (compiled by Numba when installed)."""
    _update_envs(0, sigma.shape[0], seen, q, psi, sigma, along, pidx, table, stride, pad,
                 window, n_bins, bins_env, width, reach, axis_h, axis_z, cos2, range2,
                 hits)  # fmt: skip


if HAVE_NUMBA:
    _update_envs = numba.njit(cache=True, nogil=True)(_update_envs)

    @numba.njit(cache=True, nogil=True, parallel=True)
    def _update_parallel(seen, q, psi, sigma, along, pidx, table, stride, pad, window, n_bins,
                         bins_env, width, reach, axis_h, axis_z, cos2, range2, hits):  # fmt: skip
        """:func:`_update_loop` with its envs spread over the Numba threads, in blocks of
        ``BLOCK_ENVS`` envs (:mod:`auv_envs.tasks.kernels`)."""
        E = sigma.shape[0]
        for b in numba.prange((E + BLOCK_ENVS - 1) // BLOCK_ENVS):
            e0 = b * BLOCK_ENVS
            _update_envs(e0, min(E, e0 + BLOCK_ENVS), seen, q, psi, sigma, along, pidx, table,
                         stride, pad, window, n_bins, bins_env, width, reach, axis_h, axis_z,
                         cos2, range2, hits)  # fmt: skip

    _update_kernel = numba.njit(cache=True, nogil=True)(_update_loop)
    _summary_kernel = numba.njit(cache=True, nogil=True)(_summary_loop)
else:  # pragma: no cover - exercised on machines without numba
    _update_kernel = _update_parallel = _update_loop
    _summary_kernel = _summary_loop
