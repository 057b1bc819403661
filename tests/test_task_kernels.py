"""The compiled task-layer kernels agree with their NumPy reference (observations, look-ups)."""

import numpy as np
import pytest
from conftest import assert_same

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


def _stepped(cls, opts_cls, n_envs: int, steps: int, **kw):
    opts = opts_cls.from_kwargs(position_noise_m=3.0, heading_noise_rad=0.3, **kw)
    task = cls(opts, num_envs=n_envs)
    task.reset(seeds=np.arange(n_envs))
    rng = np.random.default_rng(3)
    for _ in range(steps):
        task.step(rng.uniform(-1.2, 1.2, (n_envs, task.n_agents, task.act_dim)))
    return task, rng


CASES = [
    ("formation", {}),
    ("formation", {"n_followers": 6, "seabed": {"cross_slope_rad": 0.05}}),
    ("formation", {"seabed": "rolling"}),
    ("formation", {"leader_failure_time": 3.0, "pipelines": ["paper", "s_curve"]}),
    ("single", {}),
    # long steps: several substeps, swept safety over segments of metres, a seabed not flat
    ("formation", {"dt_s": 2.0, "seabed": "rolling"}),
    ("single", {"dt_s": 0.5, "vehicle_model": "dynamic", "seabed": "rolling"}),
]


def _classes(kind):
    from auv_envs.tasks.options import PipelineFollowingOptions
    from auv_envs.tasks.pipeline_following import PipelineFollowingTask

    if kind == "formation":
        return FormationTask, FormationOptions
    return PipelineFollowingTask, PipelineFollowingOptions


@pytest.mark.parametrize(("kind", "kw"), CASES)
def test_compiled_rewards_equal_numpy(kind, kw) -> None:
    """The fused rewards/safety kernel gives the reference's infos and rewards bit for bit."""
    task, rng = _stepped(*_classes(kind), 6, 80, **kw)
    assert task.compiled_rewards
    s_prev = task.sim.state[..., 8] - rng.uniform(0.0, 0.2, (6, task.n_agents))
    a = rng.uniform(-1.0, 1.0, (6, task.n_agents, task.act_dim))
    fast, fast_infos = task._rewards_compiled(s_prev, a)
    fast_terms = task.last_terms
    ref, ref_infos = task._rewards_numpy(None, s_prev, a)
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(fast_terms, task.last_terms)
    assert_same(fast_infos, ref_infos)


@pytest.mark.parametrize(("kind", "kw"), CASES)
def test_reset_rows_equals_masked_reset_rows(kind, kw) -> None:
    """reset_rows (work on the reset envs only) returns the masked rows of reset(mask), leaves
    the task in the same state, and the runs continue bit for bit the same."""
    import copy

    task, rng = _stepped(*_classes(kind), 7, 60, **kw)
    twin = copy.deepcopy(task)
    mask = np.array([1, 0, 0, 1, 1, 0, 1], dtype=bool)
    seeds = np.array([11, 12, 13, 14])
    obs, infos = task.reset(seeds, mask)
    rows_obs, rows_infos = twin.reset_rows(seeds, mask)
    rows = np.flatnonzero(mask)
    np.testing.assert_array_equal(obs[rows], rows_obs)
    assert_same({k: v[rows] for k, v in infos.items() if k != "reward_terms"},
           {k: v for k, v in rows_infos.items() if k != "reward_terms"})  # fmt: skip
    assert_same({k: v[rows] for k, v in infos["reward_terms"].items()}, rows_infos["reward_terms"])
    for name in ("last_terms", "last_delta_s", "last_slot_xyz"):
        np.testing.assert_array_equal(getattr(task, name), getattr(twin, name), err_msg=name)
    np.testing.assert_array_equal(task.coverage._seen, twin.coverage._seen)
    for f in ("s_e", "y_e", "sigma", "target_xyz"):  # reset_rows keeps the cache of the others
        ref, got = getattr(task.sim.observables(), f), getattr(twin.sim.observables(), f)
        np.testing.assert_array_equal(ref, got)
    for _ in range(40):
        a = rng.uniform(-1.2, 1.2, (7, task.n_agents, task.act_dim))
        one, two = task.step(a), twin.step(a)
        for x, y in zip(one, two, strict=True):
            assert_same(x, y) if isinstance(x, dict) else np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("n_envs", [6, 2 * tk.BLOCK_ENVS + 5])
def test_parallel_task_kernels_equal_serial(monkeypatch, n_envs: int) -> None:
    """Above the batch threshold the task's kernels run over the Numba threads (prange, in
    blocks of ``BLOCK_ENVS`` envs: here one partial block, or two whole ones and a partial
    one): the same observations, rewards, infos and coverage bit for bit."""
    import auv_envs.core.kernels as ck
    import auv_envs.tasks.coverage as cov

    def run(threshold: int):
        for module in (ck, tk, cov):
            monkeypatch.setattr(module, "PARALLEL_THRESHOLD", threshold)
        task, rng = _stepped(FormationTask, FormationOptions, n_envs, 40)
        a = rng.uniform(-1.0, 1.0, (n_envs, task.n_agents, task.act_dim))
        out = task.step(a)
        mask = np.resize(np.array([1, 0, 1, 0, 0, 1], dtype=bool), n_envs)
        rows = task.reset_rows(np.arange(mask.sum()), mask)
        return out, rows, task.coverage._seen.copy()

    (fast, fast_rows, fast_seen), (ref, ref_rows, ref_seen) = run(1), run(10**9)
    for x, y in zip((*fast, *fast_rows), (*ref, *ref_rows), strict=True):
        assert_same(x, y) if isinstance(x, dict) else np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(fast_seen, ref_seen)


def test_swept_safety_compiled_equals_numpy() -> None:
    """Where the swept checks decide (two vehicles meeting head-on within a 2 s step, a 1 m
    ridge crossed on a cross-sloping seabed), the compiled terms kernel and the fused step give
    the NumPy reference's altitude, separation, flags and rewards bit for bit."""
    ridge = [(0.0, 10.0), (52.0, 10.0), (52.5, 4.2), (53.0, 10.0), (400.0, 10.0)]
    opts = FormationOptions.from_kwargs(
        pipeline="straight", dt_s=2.0, altitudes_m=3.0, terminate_on_collision=False,
        seabed={"profile_m": ridge, "cross_slope_rad": 0.1},
        start={"positions_m": ((50.0, 0.0, 7.0), (56.0, 0.5, 7.0), (50.0, 30.0, 7.0)),
               "headings_rad": (0.0, 3.14159, 0.0), "speed_mps": 2.5},
    )  # fmt: skip
    task = FormationTask(opts, num_envs=2)
    task.reset(seeds=np.arange(2))
    a = np.zeros((2, task.n_agents, task.act_dim))
    a[..., 0] = 1.0  # full speed, no turn
    s_prev = task.sim.state[..., 8].copy()
    _, _, _, _, fused = task.step(a)
    q = task.sim.state[..., :3]
    end = np.linalg.norm(q[:, 0] - q[:, 1], axis=-1)
    assert np.all(fused["min_separation_m"][:, 0] < 0.6) and np.all(end > 3.0)
    assert np.all(fused["collision"][:, :2]) and np.all(fused["grounded"][:, :2])
    assert np.all(fused["altitude_m"][:, :2] < -2.0)  # 2.8 m inside the ridge, not above it
    compiled, c_infos = task._rewards_compiled(s_prev, a)
    ref, r_infos = task._rewards_numpy(None, s_prev, a)
    np.testing.assert_array_equal(compiled, ref)
    assert_same(c_infos, r_infos)
    for k in ("altitude_m", "min_separation_m", "grounded", "collision"):
        np.testing.assert_array_equal(fused[k], r_infos[k], err_msg=k)
