"""Pipeline geometry: arc-length parametrised paths, offset paths and fast batched look-up.

Conventions (see ``docs/conventions.md``):

* A path is parametrised by the arc length ``s`` (m) of its **horizontal projection**; the depth
  ``z(s)`` (m, positive down) is a profile along it. The paper's controller is planar, the depth
  is held by a separate autopilot, so the horizontal arc length is the natural parameter.
* ``psi_F(s)`` is the tangent angle (rad, counter-clockwise from +x), stored unwrapped so that it
  is continuous; ``c_c(s) = d psi_F / ds`` (1/m) is positive where the path turns left.
* ``N = (-sin psi_F, cos psi_F)`` is the left normal. A follower's path is the leader's path
  shifted by a signed lateral offset ``d`` (m, positive left): ``P_n(sigma) = P_1(sigma) +
  d N_1(sigma)``. Its own arc length is exactly ``s_n(sigma) = sigma - d (psi_F1(sigma) -
  psi_F1(0))`` because ``d s_n / d sigma = 1 - d c_c1(sigma)``; an offset with ``1 - d c_c1 <= 0``
  somewhere folds the path (cusps) and is rejected.
* Beyond its ends a path is extended along its end tangents (straight, zero curvature) so that
  look-ups never fail; the simulator clamps virtual targets at the end of their path only (a
  target may run back along the straight extension before the start).

Every path is sampled once on a uniform arc-length grid (:class:`PathTable`); look-ups use cubic
Hermite interpolation of the position with the exact tangent (error O(ds^4)), cubic Hermite
interpolation of the depth with the table's own slopes (:func:`depth_node_slopes`: z is C1, its
slope ``dz/ds`` is the interpolant's derivative, so the integrator that reads them meets no
slope jumps at the samples), and linear interpolation of angle and curvature. :class:`PathBank`
stacks several tables so that one call evaluates many vehicles on many different paths with no
Python loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

DEFAULT_DS_M = 0.05  #: default table spacing (m)
MAX_PIPELINE_LENGTH_M = 20_000.0  #: longest accepted pipeline (m): 400 k samples at 5 cm


@dataclass(frozen=True)
class PathTable:
    """One path sampled on a uniform grid of its own arc length ``s = k * ds``.

    Attributes:
        ds: grid spacing (m).
        x, y: horizontal position (m), shape (K,).
        z: depth (m, positive down), shape (K,).
        psi: tangent angle psi_F (rad), unwrapped, shape (K,).
        curvature: signed curvature c_c (1/m), shape (K,).
        sigma: arc length of the *base* path (the pipeline) at each sample (m); equal to ``s``
            for the base path itself.
        lateral_offset_m: signed offset from the base path (m, positive left).
    """

    ds: float
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    psi: np.ndarray
    curvature: np.ndarray
    sigma: np.ndarray
    lateral_offset_m: float = 0.0

    @property
    def n_samples(self) -> int:
        return int(self.x.shape[0])

    @property
    def length(self) -> float:
        """Horizontal arc length of the path (m)."""
        return float((self.n_samples - 1) * self.ds)

    @property
    def s(self) -> np.ndarray:
        return np.arange(self.n_samples) * self.ds

    def xy(self) -> np.ndarray:
        """The sampled path as an (K, 2) polyline (m)."""
        return np.stack([self.x, self.y], axis=-1)

    def evaluate(self, s: np.ndarray | float) -> PathPoint:
        """Evaluate the path at arc lengths ``s`` (any shape); see :meth:`PathBank.lookup`."""
        bank = self.__dict__.get("_bank")
        if bank is None:  # built once, cached on the (frozen) table
            bank = PathBank([self])
            object.__setattr__(self, "_bank", bank)
        return bank.lookup(np.zeros(np.shape(s), dtype=np.intp), np.asarray(s))

    def min_radius_of_curvature(self) -> float:
        """Smallest radius of curvature 1/max|c_c| along the path (m); inf for a straight line."""
        cmax = float(np.max(np.abs(self.curvature)))
        return np.inf if cmax == 0.0 else 1.0 / cmax


@dataclass(frozen=True)
class PathPoint:
    """Result of a batched path look-up; every field has the shape of the query."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    psi: np.ndarray
    curvature: np.ndarray

    @property
    def xy(self) -> np.ndarray:
        return np.stack([self.x, self.y], axis=-1)


def _check_ds(ds: float) -> float:
    ds = float(ds)
    if not np.isfinite(ds) or ds <= 0.0 or ds > 5.0:
        raise ValueError(f"ds (table spacing) must be in (0, 5] m, got {ds}")
    return ds


def _depth_profile(depth: float | Callable[[np.ndarray], np.ndarray], s: np.ndarray) -> np.ndarray:
    z = np.broadcast_to(np.asarray(depth(s) if callable(depth) else depth, dtype=float), s.shape)
    if not np.all(np.isfinite(z)):
        raise ValueError("seabed_depth_m must be finite along the whole path")
    return np.array(z, dtype=float)


def table_from_curvature(
    curvature: np.ndarray,
    ds: float,
    start_xy: Sequence[float] = (0.0, 0.0),
    start_heading_rad: float = 0.0,
    seabed_depth_m: float | Callable[[np.ndarray], np.ndarray] = 10.0,
) -> PathTable:
    """Integrate a sampled curvature profile c_c(k ds) into a path table.

    The curvature is taken as piecewise linear between samples; the tangent angle is then
    integrated exactly (trapezoid) and the position with Simpson's rule using the exact mid-point
    angle, so the local error is O(ds^5): a circle closes to ~1e-12 m.
    """
    ds = _check_ds(ds)
    c = np.asarray(curvature, dtype=float)
    if c.ndim != 1 or c.shape[0] < 2:
        raise ValueError("curvature must be a 1-D array of at least 2 samples")
    if not np.all(np.isfinite(c)):
        raise ValueError("curvature must be finite")
    if not (np.isfinite(start_heading_rad) and np.all(np.isfinite(start_xy))):
        raise ValueError("start_xy and start_heading_rad must be finite")
    dpsi = 0.5 * (c[:-1] + c[1:]) * ds
    psi = start_heading_rad + np.concatenate([[0.0], np.cumsum(dpsi)])
    psi_mid = psi[:-1] + c[:-1] * ds / 2 + (c[1:] - c[:-1]) * ds / 8
    dx = ds / 6 * (np.cos(psi[:-1]) + 4 * np.cos(psi_mid) + np.cos(psi[1:]))
    dy = ds / 6 * (np.sin(psi[:-1]) + 4 * np.sin(psi_mid) + np.sin(psi[1:]))
    x = start_xy[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = start_xy[1] + np.concatenate([[0.0], np.cumsum(dy)])
    s = np.arange(c.shape[0]) * ds
    return PathTable(ds, x, y, _depth_profile(seabed_depth_m, s), psi, c, s)


def table_from_segments(
    segments: Sequence[tuple[float, float]],
    ds: float = DEFAULT_DS_M,
    transition_m: float = 10.0,
    start_xy: Sequence[float] = (0.0, 0.0),
    start_heading_rad: float = 0.0,
    seabed_depth_m: float | Callable[[np.ndarray], np.ndarray] = 10.0,
) -> PathTable:
    """A path made of constant-curvature segments ``[(length_m, curvature_1_per_m), ...]``.

    Between consecutive segments the curvature ramps linearly over ``transition_m`` (a clothoid),
    centred on the junction, so the curvature is continuous (as a real pipeline's lay is).
    """
    ds = _check_ds(ds)
    if len(segments) == 0:
        raise ValueError("segments must hold at least one (length_m, curvature) pair")
    lengths = np.array([float(seg[0]) for seg in segments])
    curv = np.array([float(seg[1]) for seg in segments])
    if not (np.all(np.isfinite(lengths)) and np.all(lengths > 0)):
        raise ValueError(f"segment lengths must be finite and > 0 m, got {lengths.tolist()}")
    if not np.all(np.isfinite(curv)):
        raise ValueError("segment curvatures must be finite")
    if not (np.isfinite(transition_m) and transition_m >= 0):
        raise ValueError(f"transition_m must be >= 0 m, got {transition_m}")
    if len(segments) > 1 and transition_m > lengths.min():
        raise ValueError(
            f"transition_m={transition_m} m must not exceed the shortest segment "
            f"({lengths.min()} m)"
        )
    total = float(lengths.sum())
    n = max(2, int(round(total / ds)) + 1)
    ds = total / (n - 1)  # exact length: the grid spacing is adjusted to fit a whole number
    s = np.arange(n) * ds
    ends = np.cumsum(lengths)
    idx = np.minimum(np.searchsorted(ends, s, side="right"), len(segments) - 1)
    c = curv[idx]
    half = transition_m / 2
    for j in range(len(segments) - 1):  # few segments: a loop over junctions, not over samples
        if half == 0:
            continue
        junction = ends[j]
        w = np.clip((s - (junction - half)) / transition_m, 0.0, 1.0)
        inside = (s >= junction - half) & (s <= junction + half)
        c = np.where(inside, curv[j] + (curv[j + 1] - curv[j]) * w, c)
    return table_from_curvature(c, ds, start_xy, start_heading_rad, seabed_depth_m)


def table_from_waypoints(waypoints: np.ndarray, ds: float = DEFAULT_DS_M) -> PathTable:
    """A smooth path through waypoints (N, 2) or (N, 3) (x, y[, depth z]) in metres.

    The horizontal track is interpolated by a C2 cubic spline in the cumulative chord length
    (periodic when the first and last waypoints coincide, so a closed loop has continuous
    curvature everywhere), re-parametrised by its horizontal arc length, and sampled every
    ``ds``. Depth (positive down, the seabed on which the pipeline lies) is interpolated
    separately by a shape-preserving monotone cubic (PCHIP, Fritsch-Carlson) in the same chord
    length, so between two waypoints it stays within their depths: no overshoot above the
    surface or below the seabed the waypoints describe. 2-D waypoints get a depth of 10 m; depths
    must be > 0 m. Consecutive duplicate waypoints are dropped.
    """
    ds = _check_ds(ds)
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] not in (2, 3) or wp.shape[0] < 2:
        raise ValueError(f"waypoints must have shape (N >= 2, 2) or (N >= 2, 3), got {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints must be finite")
    if wp.shape[1] == 2:
        wp = np.concatenate([wp, np.full((wp.shape[0], 1), 10.0)], axis=1)
    if np.any(wp[:, 2] <= 0.0):
        i = int(np.argmin(wp[:, 2]))
        raise ValueError(
            f"waypoints[{i}] has depth {wp[i, 2]} m: the pipeline lies on the seabed, below the "
            "sea surface, so every waypoint depth must be > 0 m (depth positive down)"
        )
    keep = np.concatenate([[True], np.linalg.norm(np.diff(wp[:, :2], axis=0), axis=1) > 1e-9])
    same_xy = np.flatnonzero(~keep)
    if np.any(wp[same_xy, 2] != wp[same_xy - 1, 2]):
        i = int(same_xy[np.flatnonzero(wp[same_xy, 2] != wp[same_xy - 1, 2])[0]])
        raise ValueError(
            f"waypoints[{i - 1}] and waypoints[{i}] share x, y but not depth: a pipeline on the "
            "seabed cannot be vertical"
        )
    wp = wp[keep]
    chord_m = float(np.linalg.norm(np.diff(wp[:, :2], axis=0), axis=1).sum())
    if chord_m > MAX_PIPELINE_LENGTH_M:
        raise ValueError(
            f"waypoints span {chord_m:.0f} m of chord: a pipeline may be at most "
            f"{MAX_PIPELINE_LENGTH_M:.0f} m long (split a longer survey into missions)"
        )
    if wp.shape[0] < 2:
        raise ValueError("waypoints must contain at least 2 distinct points (horizontally)")
    closed = wp.shape[0] > 3 and np.linalg.norm(wp[0, :2] - wp[-1, :2]) < 1e-9
    if closed:
        wp[-1] = wp[0]
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp[:, :2], axis=0), axis=1))])
    if wp.shape[0] == 2:
        bc: str = "natural"
    else:
        bc = "periodic" if closed else "not-a-knot"
    spline = CubicSpline(chord, wp[:, :2], bc_type=bc, axis=0)
    depth = PchipInterpolator(chord, wp[:, 2])
    d1, d2 = spline.derivative(1), spline.derivative(2)
    # Arc length of the horizontal projection by 5-point Gauss-Legendre on a fine parameter grid.
    u = np.linspace(0.0, chord[-1], max(64, int(np.ceil(chord[-1] / ds)) * 2 + 1))
    gx, gw = np.polynomial.legendre.leggauss(5)
    a, b = u[:-1, None], u[1:, None]
    uq = (a + b) / 2 + (b - a) / 2 * gx[None, :]
    speed = np.linalg.norm(d1(uq.ravel())[:, :2], axis=1).reshape(uq.shape)
    if speed.min() < 1e-3 * np.median(speed):
        where = float(np.interp(uq.ravel()[np.argmin(speed)], chord, np.arange(len(chord))))
        raise ValueError(
            "waypoints: the smoothed path reverses direction (a cusp) near waypoint "
            f"{where:.1f}; a pipeline must not double back on itself"
        )
    arc = np.concatenate([[0.0], np.cumsum(((b - a) / 2 * speed * gw).sum(axis=1))])
    length = float(arc[-1])
    n = max(2, int(round(length / ds)) + 1)
    ds = length / (n - 1)
    s = np.arange(n) * ds
    # Invert s(u): linear interpolation then two Newton steps on the exact arc length.
    uq = np.interp(s, arc, u)
    for _ in range(2):
        k = np.clip(np.searchsorted(u, uq) - 1, 0, len(u) - 2)
        uu = (u[k, None] + (uq[:, None] - u[k, None]) / 2 * (1 + gx[None, :])).ravel()
        sp = np.linalg.norm(d1(uu)[:, :2], axis=1).reshape(-1, 5)
        s_of_uq = arc[k] + (uq - u[k]) / 2 * (sp * gw).sum(axis=1)
        uq = uq - (s_of_uq - s) / np.linalg.norm(d1(uq)[:, :2], axis=1)
    p, dp, ddp = spline(uq), d1(uq), d2(uq)
    z = np.clip(depth(uq), wp[:, 2].min(), wp[:, 2].max())  # round-off at the knots only
    psi = np.unwrap(np.arctan2(dp[:, 1], dp[:, 0]))
    if np.any(np.abs(np.diff(psi)) > 0.5):
        k = int(np.argmax(np.abs(np.diff(psi))))
        raise ValueError(
            f"waypoints: the smoothed path turns by more than 0.5 rad within {ds:.3f} m at "
            f"s = {k * ds:.1f} m (a cusp or kink); space the waypoints more evenly"
        )
    curvature = (dp[:, 0] * ddp[:, 1] - dp[:, 1] * ddp[:, 0]) / np.hypot(dp[:, 0], dp[:, 1]) ** 3
    return PathTable(ds, p[:, 0], p[:, 1], z, psi, curvature, s)


def offset_table(
    base: PathTable, lateral_offset_m: float, altitude_m: float = 0.0, name: str = "offset"
) -> PathTable:
    """The path parallel to ``base`` at a signed lateral offset (m, positive left).

    The returned table is sampled in the offset path's own arc length; its depth is the base
    path's depth minus ``altitude_m`` (a path ``altitude_m`` above the pipeline). Raises
    ``ValueError`` when ``1 - d c_c <= 0`` anywhere, i.e. when the radius of curvature on the
    offset's side is not larger than ``|d|``.
    """
    d = float(lateral_offset_m)
    if not np.isfinite(d) or not np.isfinite(altitude_m):
        raise ValueError(
            f"{name}: lateral offset and altitude must be finite, got {d}, {altitude_m}"
        )
    stretch = 1.0 - d * base.curvature
    if np.any(stretch <= 1e-3):
        k = int(np.argmin(stretch))
        radius = abs(1.0 / base.curvature[k])
        side = "left" if d > 0 else "right"
        raise ValueError(
            f"{name}: lateral offset {d:+.3f} m folds the path: at s = {k * base.ds:.1f} m the "
            f"pipeline's radius of curvature on the {side} side is {radius:.2f} m; |offset| must "
            f"be smaller than the minimum radius of curvature on its side "
            f"({1.0 / max(np.max(base.curvature * np.sign(d)), 1e-12):.2f} m)"
        )
    s_of_sigma = base.s - d * (base.psi - base.psi[0])
    length = float(s_of_sigma[-1])
    n = max(2, int(round(length / base.ds)) + 1)
    ds = length / (n - 1)
    s_n = np.arange(n) * ds
    sigma = np.interp(s_n, s_of_sigma, base.s)
    bank = PathBank([base])
    zero = np.zeros(n, dtype=np.intp)
    for _ in range(2):  # Newton refinement of the inverse map on the interpolated psi
        pt = bank.lookup(zero, sigma)
        resid = sigma - d * (pt.psi - base.psi[0]) - s_n
        sigma = sigma - resid / (1.0 - d * pt.curvature)
    pt = bank.lookup(zero, sigma)
    x = pt.x - d * np.sin(pt.psi)
    y = pt.y + d * np.cos(pt.psi)
    curvature = pt.curvature / (1.0 - d * pt.curvature)
    return PathTable(ds, x, y, pt.z - altitude_m, pt.psi, curvature, sigma, d)


def along_path_map(
    base: PathTable,
    s_base: np.ndarray,
    lateral_offset_m: np.ndarray,
    with_curvature: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Map base-path arc lengths onto offset paths: ``s_n = s - d (psi_F(s) - psi_F(0))`` (m).

    This is the paper's generalised along-path length (its eq. 13, with the integral of
    ``c_c s'`` written as a change of tangent angle). ``lateral_offset_m`` broadcasts with
    ``s_base``. With ``with_curvature`` also returns the base path's curvature at ``s_base``.
    """
    pt = base.evaluate(s_base)
    s_n = np.asarray(s_base) - np.asarray(lateral_offset_m) * (pt.psi - base.psi[0])
    return (s_n, pt.curvature) if with_curvature else s_n


def depth_node_slopes(z: np.ndarray, ds: float) -> np.ndarray:
    """``dz/ds`` (m/m) at the samples of a depth profile ``z`` (m) on a grid of spacing ``ds``
    (m): central differences inside, second-order one-sided differences at the ends (the secant
    for a 2-sample table). A level profile gets exactly 0 everywhere; the error is O(ds^2)."""
    z = np.asarray(z, dtype=float)
    m = np.empty_like(z)
    if z.shape[0] == 2:
        m[:] = (z[1] - z[0]) / ds
        return m
    m[1:-1] = (z[2:] - z[:-2]) / (2.0 * ds)
    m[0] = (-3.0 * z[0] + 4.0 * z[1] - z[2]) / (2.0 * ds)
    m[-1] = (3.0 * z[-1] - 4.0 * z[-2] + z[-3]) / (2.0 * ds)
    return m


class PathBank:
    """Several path tables stacked for batched look-up by (path index, arc length).

    Shorter tables are padded with their last sample; the padding is never read because arc
    lengths are clamped to each path's length and the remainder is extrapolated along the end
    tangent.
    """

    def __init__(self, tables: Sequence[PathTable]):
        if len(tables) == 0:
            raise ValueError("PathBank needs at least one path table")
        self.tables = tuple(tables)
        self.ds = np.array([t.ds for t in tables])
        self.n_paths = len(tables)
        self.n_samples = np.array([t.n_samples for t in tables], dtype=np.intp)
        self.lengths = np.array([t.length for t in tables])
        kmax = int(self.n_samples.max())
        self.kmax = kmax

        def stack(field: str) -> np.ndarray:
            out = np.empty((self.n_paths, kmax))
            for i, t in enumerate(tables):
                v = getattr(t, field)
                out[i, : v.shape[0]] = v
                out[i, v.shape[0] :] = v[-1]
            return out.ravel()

        self._x, self._y, self._z = stack("x"), stack("y"), stack("z")
        self._psi, self._c = stack("psi"), stack("curvature")
        self._dz = np.zeros((self.n_paths, kmax))  # depth slope at the samples (padding: 0)
        for i, t in enumerate(tables):
            self._dz[i, : t.n_samples] = depth_node_slopes(t.z, t.ds)
        self._dz = self._dz.ravel()
        self._cos, self._sin = np.cos(self._psi), np.sin(self._psi)
        self.psi_start = np.array([t.psi[0] for t in tables])

    def lookup(self, path_index: np.ndarray, s: np.ndarray) -> PathPoint:
        """Evaluate paths ``path_index`` at arc lengths ``s`` (same shape, any shape).

        Inside ``[0, length]`` the position is a cubic Hermite interpolant using the sampled
        tangents, the depth a cubic Hermite interpolant using the sampled depth slopes
        (:meth:`_depth_at`), the angle and curvature are linear interpolants; outside, the path
        continues straight along its end tangent with zero curvature, at its end depth.
        """
        path_index = np.asarray(path_index, dtype=np.intp)
        s = np.asarray(s, dtype=float)
        length = self.lengths[path_index]
        sc = np.clip(s, 0.0, length)
        ds = self.ds[path_index]
        u = sc / ds
        k = np.minimum(u.astype(np.intp), self.n_samples[path_index] - 2)
        t = u - k
        i0 = path_index * self.kmax + k
        i1 = i0 + 1
        t2, t3 = t * t, t * t * t
        h00, h10 = 2 * t3 - 3 * t2 + 1, (t3 - 2 * t2 + t) * ds
        h01, h11 = -2 * t3 + 3 * t2, (t3 - t2) * ds
        x = h00 * self._x[i0] + h10 * self._cos[i0] + h01 * self._x[i1] + h11 * self._cos[i1]
        y = h00 * self._y[i0] + h10 * self._sin[i0] + h01 * self._y[i1] + h11 * self._sin[i1]
        z = self._depth_at(i0, t, ds)[0]
        psi = self._psi[i0] + t * (self._psi[i1] - self._psi[i0])
        c = self._c[i0] + t * (self._c[i1] - self._c[i0])
        extra = s - sc
        if np.any(extra != 0.0):
            x = x + extra * np.cos(psi)
            y = y + extra * np.sin(psi)
            c = np.where(extra != 0.0, 0.0, c)
        return PathPoint(x, y, z, psi, c)

    def psi_at(self, path_index: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The path angle (rad) of :meth:`lookup` alone (the same arithmetic, bit for bit,
        without the position, depth and curvature): paths ``path_index`` at arc lengths ``s``."""
        path_index = np.asarray(path_index, dtype=np.intp)
        sc = np.clip(np.asarray(s, dtype=float), 0.0, self.lengths[path_index])
        u = sc / self.ds[path_index]
        k = np.minimum(u.astype(np.intp), self.n_samples[path_index] - 2)
        t = u - k
        i0 = path_index * self.kmax + k
        return self._psi[i0] + t * (self._psi[i0 + 1] - self._psi[i0])

    def _depth_at(
        self, i0: np.ndarray, t: np.ndarray, ds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Depth z (m) and slope dz/ds (m/m) of the cubic Hermite depth interpolant at the
        fraction ``t`` of the cell starting at flat sample ``i0`` (cell length ``ds``, m).

        With the cell's secant ``d = (z1 - z0) / ds`` and the sample slopes ``m0, m1``::

            z     = z0 + t (z1 - z0) + (t^3 - 2 t^2 + t) ds (m0 - d) + (t^3 - t^2) ds (m1 - d)
            dz/ds = d + (3 t^2 - 4 t + 1) (m0 - d) + (3 t^2 - 2 t) (m1 - d)

        (the linear interpolant plus the Hermite correction, so a level cell gives exactly z0
        and 0). The compiled copies (``core.kernels._depth``) use the same arithmetic.
        """
        z0, z1 = self._z[i0], self._z[i0 + 1]
        dz = z1 - z0
        d = dz / ds
        a0, a1 = self._dz[i0] - d, self._dz[i0 + 1] - d
        t2 = t * t
        t3 = t2 * t
        z = z0 + t * dz + (t3 - 2.0 * t2 + t) * ds * a0 + (t3 - t2) * ds * a1
        slope = d + (3.0 * t2 - 4.0 * t + 1.0) * a0 + (3.0 * t2 - 2.0 * t) * a1
        return z, slope

    def depth_slope(self, path_index: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``dz/ds`` of paths ``path_index`` at arc lengths ``s``: the derivative of the depth
        interpolant of :meth:`lookup` (0 beyond the ends, where the paths continue level)."""
        path_index = np.asarray(path_index, dtype=np.intp)
        s = np.asarray(s, dtype=float)
        length = self.lengths[path_index]
        ds = self.ds[path_index]
        u = np.clip(s, 0.0, length) / ds
        k = np.minimum(u.astype(np.intp), self.n_samples[path_index] - 2)
        inside = (s >= 0.0) & (s <= length)
        slope = self._depth_at(path_index * self.kmax + k, u - k, ds)[1]
        return np.where(inside, slope, 0.0)

    @property
    def search_stride(self) -> int:
        """Sample stride of :meth:`closest_arc_length`'s global search (<= 2048 per path)."""
        return max(1, int(np.ceil(self.kmax / 2048)))

    def closest_arc_length(self, path_index: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Arc length of the point of each path closest to ``xy`` (..., 2), clamped to the path.

        A global search on a coarse grid (at most 2048 samples per path) followed by Newton
        iterations on ``T . (q - P(s)) = 0``. Used for initialisation, not in the step loop.
        """
        path_index = np.asarray(path_index, dtype=np.intp)
        q = np.asarray(xy, dtype=float)
        flat_idx, flat_q = path_index.ravel(), q.reshape(-1, 2)
        stride = self.search_stride
        grid = np.arange(0, self.kmax, stride)
        best = np.empty(flat_idx.shape[0])
        for p in np.unique(flat_idx):  # one vectorised search per distinct path
            sel = flat_idx == p
            gx = self._x[p * self.kmax + grid]
            gy = self._y[p * self.kmax + grid]
            d2 = (flat_q[sel, 0, None] - gx) ** 2 + (flat_q[sel, 1, None] - gy) ** 2
            best[sel] = np.minimum(grid[np.argmin(d2, axis=1)] * self.ds[p], self.lengths[p])
        s = best
        for _ in range(8):
            pt = self.lookup(flat_idx, s)
            dx, dy = flat_q[:, 0] - pt.x, flat_q[:, 1] - pt.y
            se = np.cos(pt.psi) * dx + np.sin(pt.psi) * dy
            ye = -np.sin(pt.psi) * dx + np.cos(pt.psi) * dy
            denom = np.maximum(1.0 - pt.curvature * ye, 0.1)
            lim = stride * self.ds[flat_idx]
            step = np.clip(se / denom, -lim, lim)
            s = np.clip(s + step, 0.0, self.lengths[flat_idx])
        return s.reshape(path_index.shape)
