"""Counter-based random numbers, one independent stream per environment.

Every draw for environment ``e`` is a hash (SplitMix64 finaliser) of the environment's key (from
its seed), the number of draws it has made so far, and the element index within the draw. So an
environment's random numbers do not depend on which other environments share the batch: a batch
of N environments reproduces N single environments with the same seeds bit for bit, with no
Python loop over environments. The object duck-types the two ``numpy.random.Generator`` methods
the core uses (``random`` and ``standard_normal``) for sizes whose first axis is the batch.

With Numba, a uniform draw for the whole batch (no mask) is one compiled call
(:func:`_uniform_all`, the same uint64 arithmetic, so the same numbers bit for bit): the
per-step draws of a lossy channel cost a few microseconds instead of the NumPy temporaries'
tens.
"""

from __future__ import annotations

import numpy as np

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix(z: np.ndarray) -> np.ndarray:
    z = z ^ (z >> np.uint64(30))
    z = z * _M1
    z = z ^ (z >> np.uint64(27))
    z = z * _M2
    return z ^ (z >> np.uint64(31))


try:
    import numba as _numba
except ImportError:  # pragma: no cover - numba is optional
    _numba = None

_uniform_all = _uniform_rows = None
if _numba is not None:

    @_numba.njit(cache=True, nogil=True)
    def _mix_one(z):
        z = z ^ (z >> np.uint64(30))
        z = z * np.uint64(0xBF58476D1CE4E5B9)
        z = z ^ (z >> np.uint64(27))
        z = z * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))

    @_numba.njit(cache=True, nogil=True)
    def _uniform_all_impl(keys, counters, out):
        """:meth:`BatchedRandom.uniform` of every env into ``out`` ``(E, n)``: env ``e``'s
        element ``j`` from its key, its counter (then advanced by one) and ``j``."""
        golden = np.uint64(0x9E3779B97F4A7C15)
        for e in range(out.shape[0]):
            base = _mix_one(keys[e] ^ _mix_one(counters[e] + golden))
            counters[e] += np.uint64(1)
            for j in range(out.shape[1]):
                bits = _mix_one(base + np.uint64(j) * golden)
                out[e, j] = np.float64(bits >> np.uint64(11)) * 2.0**-53

    @_numba.njit(cache=True, nogil=True)
    def _uniform_rows_impl(keys, counters, idx, out):
        """:meth:`BatchedRandom.uniform` of the envs ``idx`` into ``out`` ``(len(idx), n)``:
        NumPy's ``_bits`` arithmetic, the counters read before any is advanced (an index given
        twice gets the same numbers and one advance, as with NumPy's fancy indexing)."""
        golden = np.uint64(0x9E3779B97F4A7C15)
        old = np.empty(idx.shape[0], dtype=np.uint64)
        for r in range(idx.shape[0]):
            old[r] = counters[idx[r]]
        for r in range(idx.shape[0]):
            base = _mix_one(keys[idx[r]] ^ _mix_one(old[r] + golden))
            counters[idx[r]] = old[r] + np.uint64(1)
            for j in range(out.shape[1]):
                bits = _mix_one(base + np.uint64(j) * golden)
                out[r, j] = np.float64(bits >> np.uint64(11)) * 2.0**-53

    _uniform_all = _uniform_all_impl
    _uniform_rows = _uniform_rows_impl


def seed_to_key(seeds: np.ndarray) -> np.ndarray:
    """Stream keys (uint64) from integer seeds (any non-negative integers)."""
    s = np.asarray(seeds, dtype=np.uint64)
    return _mix(_mix(s * _GOLDEN + np.uint64(0x632BE59BD9B4E019)))


class BatchedRandom:
    """Per-environment random streams for ``num_envs`` environments (see module docstring)."""

    def __init__(self, num_envs: int, seeds: np.ndarray | None = None):
        self.num_envs = int(num_envs)
        self.keys = np.zeros(self.num_envs, dtype=np.uint64)
        self.counters = np.zeros(self.num_envs, dtype=np.uint64)
        self.seed(np.arange(self.num_envs) if seeds is None else seeds)

    def seed(self, seeds: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Re-key the envs in ``mask`` (all when None) from ``seeds`` (one per masked env)."""
        idx = self._indices(mask)
        seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        if seeds.shape[0] != idx.shape[0]:
            raise ValueError(f"seed: expected {idx.shape[0]} seeds, got {seeds.shape[0]}")
        if np.any(seeds < 0):
            raise ValueError("seed must be a non-negative integer")
        self.keys[idx] = seed_to_key(seeds)
        self.counters[idx] = 0

    def _indices(self, mask: np.ndarray | None) -> np.ndarray:
        """Env indices of ``mask``: None (all), a bool mask ``(num_envs,)``, or already an
        integer index array (used as it is)."""
        if mask is None:
            return np.arange(self.num_envs)
        if isinstance(mask, np.ndarray) and mask.dtype.kind in "iu":
            return mask
        return np.flatnonzero(np.asarray(mask, dtype=bool))

    def _bits(self, tail: tuple[int, ...], idx: np.ndarray) -> np.ndarray:
        n = int(np.prod(tail, dtype=np.int64))
        elem = np.arange(n, dtype=np.uint64)[None, :]
        base = _mix(self.keys[idx] ^ _mix(self.counters[idx] + _GOLDEN))[:, None]
        self.counters[idx] += np.uint64(1)
        return _mix(base + elem * _GOLDEN).reshape((idx.shape[0],) + tail)

    def uniform(self, tail: tuple[int, ...] = (), mask: np.ndarray | None = None) -> np.ndarray:
        """Uniform draws in [0, 1), shape ``(n_masked,) + tail``; one draw per masked env."""
        if mask is None and _uniform_all is not None and self.counters.flags.c_contiguous:
            shape = (self.num_envs, *tail)
            out = np.empty(shape)
            _uniform_all(self.keys, self.counters, out.reshape(self.num_envs, -1))
            return out
        idx = self._indices(mask)
        if _uniform_rows is not None and self.counters.flags.c_contiguous:
            n = int(np.prod(tail, dtype=np.int64))
            out = np.empty((idx.shape[0], *tail))
            idx = np.asarray(idx, dtype=np.intp)
            _uniform_rows(self.keys, self.counters, idx, out.reshape(idx.shape[0], n))
            return out
        return (self._bits(tuple(tail), idx) >> np.uint64(11)).astype(np.float64) * 2.0**-53

    def normal(self, tail: tuple[int, ...] = (), mask: np.ndarray | None = None) -> np.ndarray:
        """Standard normal draws (Box-Muller), shape ``(n_masked,) + tail``."""
        tail = tuple(tail)
        u = self.uniform(tail + (2,), mask)
        r = np.sqrt(-2.0 * np.log1p(-u[..., 0]))
        return r * np.cos(2.0 * np.pi * u[..., 1])

    def view(self, mask: np.ndarray | None = None) -> _GeneratorView:
        """A ``Generator``-like view for the envs in ``mask`` (sizes start with their count)."""
        return _GeneratorView(self, mask)


class _GeneratorView:
    def __init__(self, parent: BatchedRandom, mask: np.ndarray | None):
        self.parent, self.mask = parent, mask

    def random(self, size: tuple[int, ...] | int) -> np.ndarray:
        size = (size,) if isinstance(size, int) else tuple(size)
        return self.parent.uniform(size[1:], self.mask)

    def standard_normal(self, size: tuple[int, ...] | int) -> np.ndarray:
        size = (size,) if isinstance(size, int) else tuple(size)
        return self.parent.normal(size[1:], self.mask)
