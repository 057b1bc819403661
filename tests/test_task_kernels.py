"""The compiled task-layer kernels agree with their NumPy reference (observations, look-ups)."""

import numpy as np
import pytest

from auv_envs.tasks import kernels as tk
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions

pytestmark = pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")


def _task() -> FormationTask:
    opts = FormationOptions.from_kwargs(
        channel={"loss_model": "bernoulli", "loss_probability": 0.3},
        position_noise_m=3.0,
        heading_noise_rad=0.3,
    )
    return FormationTask(opts, num_envs=6)


def test_compiled_observation_equals_numpy() -> None:
    task = _task()
    task.reset(seeds=np.arange(6))
    rng = np.random.default_rng(0)
    for _ in range(120):
        task.step(rng.uniform(-1.2, 1.2, (6, task.n_agents, task.act_dim)))
        fast = task.layout.build(task.sim)
        task.layout._use_kernel = False
        ref = task.layout.build(task.sim)
        task.layout._use_kernel = True
        # sin/cos come from different libm implementations: allow 1 ulp there, exact elsewhere
        np.testing.assert_allclose(fast, ref, rtol=0, atol=4e-16)
        exact = [i for i, n in enumerate(task.layout.names) if not n.startswith(("sin", "cos"))]
        np.testing.assert_array_equal(fast[..., exact], ref[..., exact])


def test_compiled_linear_sampler_equals_numpy() -> None:
    task = _task()
    sampler = task.layout._paths
    rng = np.random.default_rng(1)
    pidx = rng.integers(0, task.sim.bank.n_paths, (50, 7))
    s = rng.uniform(-30.0, 450.0, (50, 7))  # beyond both ends too
    fast = sampler.at(pidx, s)
    tk_have = tk.HAVE_NUMBA
    try:
        tk.HAVE_NUMBA = False
        ref = sampler.at(pidx, s)
    finally:
        tk.HAVE_NUMBA = tk_have
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)


def test_compiled_formation_terms_equal_numpy() -> None:
    task = _task()
    task.reset(seeds=np.arange(6))
    rng = np.random.default_rng(2)
    for _ in range(50):
        task.step(rng.uniform(-1.0, 1.0, (6, task.n_agents, task.act_dim)))
    o = task.sim.observables()
    fast = task._formation(o)
    tk_have = tk.HAVE_NUMBA
    try:
        tk.HAVE_NUMBA = False
        ref = task._formation(o)
    finally:
        tk.HAVE_NUMBA = tk_have
    for a, b in zip(fast, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
