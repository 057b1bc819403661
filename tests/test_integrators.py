"""Fixed-step integrators: convergence order on a linear system with a known solution."""

from __future__ import annotations

import numpy as np
import pytest

from auv_envs.core.integrators import ORDERS, euler_step, get_integrator, rk4_step

OMEGA = 1.3  # rad/s
A = np.array([[0.0, -OMEGA], [OMEGA, 0.0]])  # y' = A y: rotation at OMEGA
T_END = 2.0 * np.pi / OMEGA  # one period: y(T) = y(0)


def _global_error(name: str, dt: float) -> float:
    step = get_integrator(name)
    y0 = np.array([1.0, 0.5])
    y = y0.copy()
    n = int(round(T_END / dt))
    for _ in range(n):
        y = step(lambda z: A @ z, y, dt)
    t = n * dt
    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)
    exact = np.array([[c, -s], [s, c]]) @ y0
    return float(np.linalg.norm(y - exact))


# Step sizes where the error is in the asymptotic regime and well above round-off:
# rk4 errors ~ T (OMEGA dt)^4 / 120 from ~3e-4 down to ~1e-8; euler ~ T OMEGA^2 dt / 2.
STEPS = {"rk4": [0.2, 0.1, 0.05, 0.025], "euler": [0.004, 0.002, 0.001, 0.0005]}


@pytest.mark.parametrize("name", sorted(ORDERS))
def test_global_error_scales_with_the_method_order(name: str) -> None:
    dts = np.array(STEPS[name])
    errs = np.array([_global_error(name, dt) for dt in dts])
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    # Accept the slope of log(error) vs log(dt) within +-0.3 of the nominal order.
    assert slope == pytest.approx(ORDERS[name], abs=0.3)
    assert np.all(np.diff(errs) < 0)  # the error falls monotonically with dt


def test_expected_orders_are_the_classical_ones() -> None:
    assert ORDERS == {"euler": 1, "rk4": 4}


def test_get_integrator_returns_the_steppers() -> None:
    assert get_integrator("rk4") is rk4_step
    assert get_integrator("euler") is euler_step


@pytest.mark.parametrize("bad", ["rk5", "RK4", "", "heun"])
def test_get_integrator_rejects_unknown_names(bad: str) -> None:
    with pytest.raises(ValueError, match="integrator"):
        get_integrator(bad)


def test_steppers_work_on_batched_arrays() -> None:
    """Any array shape: each element evolves independently (y' = -k y, exact exp(-k t))."""
    rng = np.random.default_rng(0)
    k = rng.uniform(0.1, 2.0, (3, 4, 5))
    y0 = rng.normal(size=(3, 4, 5))
    y = y0.copy()
    dt = 0.01
    for _ in range(100):
        y = rk4_step(lambda z: -k * z, y, dt)
    # Local error (k dt)^5 / 120 <= 3e-10 relative per step, 100 steps: < 1e-7.
    np.testing.assert_allclose(y, y0 * np.exp(-k * 1.0), rtol=1e-7)
    y1 = euler_step(lambda z: -k * z, y0, dt)
    np.testing.assert_allclose(y1, y0 * (1.0 - k * dt), rtol=1e-14)
