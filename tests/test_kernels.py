"""The compiled kernels agree with the NumPy reference implementation of the simulator."""

import numpy as np
import pytest

from auv_envs.core import kernels
from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.current import CurrentConfig
from auv_envs.core.simulator import Simulator

pytestmark = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba not installed")

FIELDS = ("v_t", "beta", "course", "s_e", "y_e", "psi_e", "depth_error", "s_dot", "curvature",
          "path_heading", "sigma", "target_xyz")  # fmt: skip


@pytest.mark.parametrize(
    ("model", "dt"),
    [
        ("kinematic", 0.1),
        ("dynamic", 0.1),
        ("kinematic", 2.0),
        ("dynamic", 0.5),
        ("underactuated", 0.1),
        ("underactuated", 0.5),
    ],  # fmt: skip
)
@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_numba_matches_numpy(model: str, dt: float, integrator: str) -> None:
    """Also with internal substeps (n_substeps > 1: the dynamic model at 0.1 s, both at 0.5-2 s)."""
    start = StartConfig(position_noise_m=3.0, heading_noise_rad=0.4, speed_noise_mps=0.05)
    cfg = SimConfig(
        vehicle_model="dynamic" if model == "underactuated" else model,
        actuation="underactuated" if model == "underactuated" else "full",
        dt_s=dt,
        integrator=integrator,
        start=start,
        current=CurrentConfig(mean_speed_mps=0.2, speed_std_mps=0.05, max_speed_mps=0.5),
    )
    sims = [Simulator(cfg.replace(backend=b), num_envs=5) for b in ("numpy", "numba")]
    rng = np.random.default_rng(1)
    assert sims[0].n_substeps == sims[1].n_substeps >= (1 if dt == 0.1 else 2)
    assert sims[1]._code == (2 if model == "underactuated" else int(model == "dynamic"))
    for sim in sims:
        sim.reset(seeds=np.arange(5) + 10)
    for _ in range(150):
        # random commands beyond the limits on purpose: saturation must agree too
        cmd = rng.uniform(-1.5, 1.5, (5, 3, sims[0].model.command_dim)) * sims[0].model.command_high
        for sim in sims:
            sim.step(cmd)
    a, b = sims
    scale = np.maximum(1.0, np.abs(a.state))
    assert np.all(np.abs(a.state - b.state) / scale < 1e-10)
    oa, ob = a.observables(), b.observables()
    for f in FIELDS:
        np.testing.assert_allclose(getattr(oa, f), getattr(ob, f), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(
    ("model", "dt"), [("kinematic", 0.1), ("kinematic", 1.0), ("dynamic", 0.5)]
)
def test_numba_matches_numpy_bit_for_bit_over_the_rolling_seabed(model: str, dt: float) -> None:
    """The depth reference, its rate and the seabed slope read at every RK4 stage (cubic
    Hermite depth) give the same state and observables in both backends, to the last bit."""
    start = StartConfig(position_noise_m=3.0, heading_noise_rad=0.4, speed_noise_mps=0.05)
    cfg = SimConfig(vehicle_model=model, dt_s=dt, seabed="rolling", pipeline="s_curve",
                    start=start)  # fmt: skip
    sims = [Simulator(cfg.replace(backend=b), num_envs=4) for b in ("numpy", "numba")]
    rng = np.random.default_rng(2)
    for sim in sims:
        sim.reset(seeds=np.arange(4))
    for _ in range(60):
        cmd = rng.uniform(-1.5, 1.5, (4, 3, sims[0].model.command_dim)) * sims[0].model.command_high
        for sim in sims:
            sim.step(cmd)
    a, b = sims
    assert np.ptp(a.state[..., 2]) > 1.0  # the depths differ: the seabed is not flat
    np.testing.assert_array_equal(a.state, b.state)
    oa, ob = a.observables(), b.observables()
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(oa, f), getattr(ob, f), err_msg=f)


def test_parallel_kernel_matches_serial() -> None:
    cfg = SimConfig(backend="numba", start=StartConfig(position_noise_m=2.0))
    sim = Simulator(cfg, num_envs=64)
    sim.reset(seeds=np.arange(64))
    state = sim.state.copy()
    cmd = np.tile(np.array([1.2, 0.05]), (64, 3, 1))
    b = sim.bank
    outs = []
    for kern in (kernels.step_serial, kernels.step_parallel):
        s = state.copy()
        args = (sim.path_index, sim._params, sim._code, sim._integ, 0.1, sim._tables)
        kern(s, cmd, sim.current.velocity(), *args, b.kmax, b.ds, b.n_samples, b.lengths)
        outs.append(s)
    np.testing.assert_array_equal(outs[0], outs[1])


def test_compiled_closest_arc_length_equals_reference() -> None:
    """The reset's closest-point search, compiled, gives PathBank.closest_arc_length's arc
    lengths bit for bit (points on, beside, before and beyond several paths)."""
    from auv_envs.tasks.formation import FormationTask
    from auv_envs.tasks.options import FormationOptions

    opts = FormationOptions.from_kwargs(pipelines=["paper", "s_curve", "straight"])
    sim = FormationTask(opts, num_envs=4).sim
    assert sim.backend == "numba"
    rng = np.random.default_rng(0)
    pidx = rng.integers(0, sim.bank.n_paths, (300, 3))
    xy = rng.uniform(-150.0, 700.0, (300, 3, 2))
    np.testing.assert_array_equal(
        sim._closest_arc_length(pidx, xy), sim.bank.closest_arc_length(pidx, xy)
    )


def test_compiled_lookup_equals_reference() -> None:
    """The resets' path look-up, compiled, gives PathBank.lookup's values bit for bit (inside,
    before and beyond several paths and pipelines, a rolling seabed's depths)."""
    from auv_envs.tasks.formation import FormationTask
    from auv_envs.tasks.options import FormationOptions

    opts = FormationOptions.from_kwargs(pipelines=["paper", "s_curve", "straight"],
                                        seabed="rolling")  # fmt: skip
    sim = FormationTask(opts, num_envs=4).sim
    rng = np.random.default_rng(3)
    for bank in (sim.bank, sim.pipeline_bank):
        pidx = rng.integers(0, bank.n_paths, (200, 3))
        s = rng.uniform(-50.0, 900.0, (200, 3))
        got, ref = sim._lookup(bank, pidx, s), bank.lookup(pidx, s)
        for i, f in enumerate(("x", "y", "z", "psi", "curvature")):
            np.testing.assert_array_equal(got[i], getattr(ref, f), err_msg=f)
        assert np.ptp(got[2]) > 0.5


@pytest.mark.parametrize("n_envs", [1, 6])
def test_masked_reset_numba_equals_numpy(n_envs: int) -> None:
    """A masked reset (the compiled look-ups and draws of the Numba backend) puts the same
    state, bit for bit, as the NumPy backend's, other envs untouched."""
    start = StartConfig(position_noise_m=3.0, heading_noise_rad=0.4, speed_noise_mps=0.05)
    cfg = SimConfig(start=start, pipeline="s_curve", seabed="rolling",
                    current=CurrentConfig(mean_speed_mps=0.2, speed_std_mps=0.05,
                                          direction_std_rad=0.3, max_speed_mps=0.5))  # fmt: skip
    sims = [Simulator(cfg.replace(backend=b), num_envs=n_envs) for b in ("numpy", "numba")]
    for sim in sims:
        sim.reset(seeds=np.arange(n_envs) + 7)
    mask = np.arange(n_envs) % 2 == 0
    for k in range(3):
        for sim in sims:
            sim.reset(seeds=np.arange(mask.sum()) + 100 * k, mask=mask)
            sim.reset(mask=~mask)
        np.testing.assert_array_equal(sims[0].state, sims[1].state)
        np.testing.assert_array_equal(sims[0].current.velocity(), sims[1].current.velocity())
        np.testing.assert_array_equal(sims[0].rng.counters, sims[1].rng.counters)


def _rolling_bank():
    cfg = SimConfig(backend="numba", seabed="rolling", pipeline="s_curve")
    sim = Simulator(cfg, num_envs=2)
    return sim, sim.bank


def test_one_lookup_per_stage_is_the_lookup_and_the_slope_bit_for_bit() -> None:
    """``_lookup_slope`` (each RK4 stage's one cell look-up) gives ``_lookup``'s x, y, z, psi
    and ``_depth_slope``'s slope to the last bit: inside the path, on its samples, at and
    beyond both ends, on a rolling seabed's depths."""
    sim, b = _rolling_bank()
    tab, args = sim._tables, (b.kmax, b.ds, b.n_samples, b.lengths)
    rng = np.random.default_rng(5)
    n_checked = 0
    for p in range(b.n_paths):
        L, h = float(b.lengths[p]), float(b.ds[p])
        s = np.concatenate([
            rng.uniform(-30.0, L + 30.0, 400),  # before, inside and beyond the path
            h * rng.integers(0, int(L / h) + 1, 50),  # on the table's samples
            [0.0, -0.0, L, np.nextafter(L, 0.0), np.nextafter(L, np.inf), -1e-12, L + 1e-9],
        ])  # fmt: skip
        for q in s.tolist():
            got = kernels._lookup_slope(tab, *args, p, q)
            ref = kernels._lookup(tab, *args, p, q)[:4] + (kernels._depth_slope(tab, *args, p, q),)
            assert np.array_equal(np.array(got), np.array(ref)), (p, q, got, ref)
            n_checked += 1
    assert n_checked > 900


@pytest.mark.parametrize(("model", "dt"), [("kinematic", 0.1), ("dynamic", 0.5)])
def test_inlined_step_equals_its_helpers_called_one_by_one(model: str, dt: float) -> None:
    """The step kernels, whose helpers Numba inlines, give bit for bit what the same helpers
    give called one vehicle at a time from Python (``_step_one``, compiled on its own), the
    swept track included (substeps with the dynamic model at 0.5 s, a rolling seabed)."""
    start = StartConfig(position_noise_m=3.0, heading_noise_rad=0.4, speed_noise_mps=0.05)
    cfg = SimConfig(backend="numba", vehicle_model=model, dt_s=dt, seabed="rolling",
                    pipeline="s_curve", start=start)  # fmt: skip
    sim = Simulator(cfg, num_envs=70)
    sim.reset(seeds=np.arange(70))
    b = sim.bank
    rng = np.random.default_rng(7)
    cmd = rng.uniform(-1.2, 1.2, (70, 3, sim.model.command_dim)) * sim.model.command_high
    cmd = np.minimum(np.maximum(cmd, sim.model.command_low), sim.model.command_high)
    args = (cmd, sim.current.velocity(), sim.path_index, sim._params, sim._code, sim._integ, dt,
            sim._tables, b.kmax, b.ds, b.n_samples, b.lengths)  # fmt: skip
    nsub = sim.n_substeps
    assert nsub >= (2 if model == "dynamic" else 1)
    ref, ref_track = sim.state.copy(), np.zeros_like(sim.track)
    for e in range(70):
        for v in range(3):
            kernels._step_one(ref, *args, e, v, nsub, ref_track)
    for kern in (kernels.step_serial, kernels.step_parallel):
        s, track = sim.state.copy(), np.zeros_like(sim.track)
        kern(s, *args, nsub, track)
        np.testing.assert_array_equal(s, ref)
        np.testing.assert_array_equal(track, ref_track)
    assert not np.array_equal(ref, sim.state)
