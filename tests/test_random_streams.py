"""The per-env counter-based streams: the compiled whole-batch uniform draw gives the NumPy
arithmetic's numbers bit for bit (and advances the counters alike, wrapping at 2**64)."""

import numpy as np
import pytest

import auv_envs.core.random as rnd

pytestmark = pytest.mark.skipif(rnd._uniform_all is None, reason="numba not installed")


@pytest.mark.parametrize("tail", [(), (3,), (3, 3), (3, 3, 2), (5, 1), (0,)])
def test_compiled_uniform_equals_numpy(monkeypatch, tail) -> None:
    seeds = np.array([0, 1, 2**40, 5, 99, 12345678901, 3])
    fast, ref = rnd.BatchedRandom(7, seeds), rnd.BatchedRandom(7, seeds)
    fast.counters[3] = ref.counters[3] = np.uint64(2**64 - 2)  # the counter wraps
    for _ in range(4):
        x = fast.uniform(tail)
        with monkeypatch.context() as m:
            m.setattr(rnd, "_uniform_all", None)
            y = ref.uniform(tail)
        assert x.shape == y.shape == (7, *tail) and x.dtype == y.dtype == np.float64
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(fast.counters, ref.counters)
    assert fast.counters[3] == np.uint64(2)
    # the masked draw (NumPy) continues the same streams
    mask = np.array([1, 0, 1, 0, 0, 1, 0], dtype=bool)
    np.testing.assert_array_equal(fast.uniform(tail, mask), ref.uniform(tail, mask))


def test_generator_view_draws_through_the_compiled_path() -> None:
    r = rnd.BatchedRandom(2, np.array([4, 5]))
    u = r.view(None).random((2, 3, 3))
    assert u.shape == (2, 3, 3) and np.all((u >= 0) & (u < 1))
    np.testing.assert_array_equal(r.counters, [1, 1])


@pytest.mark.parametrize("tail", [(), (3,), (3, 4), (0,)])
@pytest.mark.parametrize(
    "mask",
    [
        np.array([1, 0, 1, 0, 0, 1, 0], dtype=bool),
        np.array([6, 2, 2, 0]),  # an index array, one env given twice
        np.array([-1, 3]),
        np.zeros(7, dtype=bool),
    ],
)
def test_compiled_masked_uniform_equals_numpy(monkeypatch, tail, mask) -> None:
    """The compiled draw for some envs (a reset's) gives NumPy's numbers and counters."""
    seeds = np.array([0, 1, 2**40, 5, 99, 12345678901, 3])
    fast, ref = rnd.BatchedRandom(7, seeds), rnd.BatchedRandom(7, seeds)
    fast.counters[3] = ref.counters[3] = np.uint64(2**64 - 1)  # the counter wraps
    for _ in range(3):
        x = fast.uniform(tail, mask)
        with monkeypatch.context() as m:
            m.setattr(rnd, "_uniform_rows", None)
            y = ref.uniform(tail, mask)
        assert x.shape == y.shape and x.dtype == y.dtype == np.float64
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(fast.counters, ref.counters)
