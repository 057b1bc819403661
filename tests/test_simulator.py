"""The batched simulator: the paper's scenario under the fleet controller, determinism and
batch independence of the random streams, masked resets, and the dynamic model."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import available_backends, make_controller, run_closed_loop, with_backend

from auv_envs.core import pipelines
from auv_envs.core import state as st
from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.current import CurrentConfig
from auv_envs.core.simulator import Simulator
from auv_envs.core.vehicles import KinematicModel, KinematicParams

T_END, TAIL = 300.0, 50.0


def _paper_run(variant: str, vehicle_model: str = "kinematic") -> dict[str, np.ndarray]:
    """Run the default scenario (dt 0.1 s) for T_END seconds; return the last TAIL seconds."""
    cfg = SimConfig(vehicle_model=vehicle_model)
    sim = Simulator(cfg)
    sim.reset(seeds=np.array([0]))
    ctrl = make_controller(sim, variant)
    n = int(round(T_END / cfg.dt_s))
    keep = int(round(TAIL / cfg.dt_s))
    rec: dict[str, list] = {k: [] for k in ("s_e", "y_e", "delta_s", "v_t", "depth", "beta")}
    all_delta_s = []

    def record(sim, inp, cmd, delta_s):
        all_delta_s.append(delta_s[0].copy())
        if sim.step_count[0] < n - keep:
            return
        o = sim.observables()
        for key, val in (
            ("s_e", o.s_e),
            ("y_e", o.y_e),
            ("delta_s", delta_s),
            ("v_t", o.v_t),
            ("depth", o.depth_error),
            ("beta", o.beta),
        ):
            rec[key].append(val[0].copy())

    run_closed_loop(sim, ctrl, n, record)
    out = {k: np.array(v) for k, v in rec.items()}
    out["all_delta_s"] = np.array(all_delta_s)
    out["s_end"] = sim.state[0, :, st.S].copy()
    out["path_lengths"] = sim.path_lengths()[0].copy()
    return out


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, dict[str, np.ndarray]]:
    return {variant: _paper_run(variant) for variant in ("paper", "feedforward")}


@pytest.mark.parametrize("variant", ["paper", "feedforward"])
def test_paper_scenario_converges(paper_runs, variant: str) -> None:
    r = paper_runs[variant]
    assert r["s_e"].shape[0] == int(TAIL / 0.1)
    # Path-following errors over the last 50 s (the fleet has formed by ~100 s).
    assert np.max(np.abs(r["s_e"])) < 0.05
    assert np.max(np.abs(r["y_e"])) < 0.05
    # The paper's law leaves |Delta s| = pi |d| c v / (2 k_v) = 0.073 m on the final 50 m turn.
    assert np.max(np.abs(r["delta_s"])) < 0.1
    np.testing.assert_allclose(r["v_t"][:, 0], 1.0, rtol=0.01)  # leader within 1 % of v_1^d
    assert np.max(np.abs(r["depth"])) < 0.05  # the altitude hold has converged too
    # The mission ends before any virtual target reaches the end of its path.
    assert np.all(r["s_end"] < r["path_lengths"])


def test_feedforward_removes_the_coordination_residual(paper_runs) -> None:
    paper = np.max(np.abs(paper_runs["paper"]["delta_s"]))
    ff = np.max(np.abs(paper_runs["feedforward"]["delta_s"]))
    assert paper > 0.05  # the residual of the printed law is really there on the curve
    assert ff <= paper / 10.0


def test_dynamic_model_converges_on_the_paper_scenario() -> None:
    r = _paper_run("feedforward", vehicle_model="dynamic")
    assert np.max(np.abs(r["s_e"])) < 0.05
    assert np.max(np.abs(r["y_e"])) < 0.05
    assert np.max(np.abs(r["delta_s"])) < 0.05
    assert np.max(np.abs(r["beta"])) < 1e-3  # the inner loop holds zero sideslip
    np.testing.assert_allclose(r["v_t"][:, 0], 1.0, rtol=0.01)


# --------------------------------------------------------------------------- determinism
NOISY = SimConfig(
    start=StartConfig(position_noise_m=2.0, heading_noise_rad=0.3, speed_noise_mps=0.05),
    current=CurrentConfig(speed_std_mps=0.05, mean_speed_mps=0.1),
)


def _noisy_run(seeds, backend, n_steps: int = 100, model: str = "kinematic") -> Simulator:
    cfg = with_backend(NOISY.replace(vehicle_model=model), backend)
    sim = Simulator(cfg, num_envs=len(seeds))
    sim.reset(seeds=np.asarray(seeds))
    run_closed_loop(sim, make_controller(sim), n_steps)
    return sim


@pytest.mark.parametrize("backend", available_backends())
def test_same_seeds_give_bit_identical_runs(backend) -> None:
    a = _noisy_run([3, 4], backend)
    b = _noisy_run([3, 4], backend)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.current.velocity(), b.current.velocity())
    assert np.all(a.current.speed != NOISY.current.mean_speed_mps)  # the current really moved


@pytest.mark.parametrize("model", ["kinematic", "dynamic"])
@pytest.mark.parametrize("backend", available_backends())
def test_batch_equals_single_environments(backend, model: str) -> None:
    seeds = [11, 12, 13, 14]
    batch = _noisy_run(seeds, backend, model=model)
    for i, seed in enumerate(seeds):
        single = _noisy_run([seed], backend, model=model)
        np.testing.assert_array_equal(batch.state[i], single.state[0])
        np.testing.assert_array_equal(batch.current.speed[i], single.current.speed[0])


@pytest.mark.parametrize("backend", available_backends())
def test_different_seeds_differ(backend) -> None:
    cfg = with_backend(NOISY, backend)
    sim = Simulator(cfg, num_envs=2)
    sim.reset(seeds=np.array([1, 2]))
    x0 = sim.state.copy()
    # Noise of +-2 m and +-0.3 rad: two draws coincide with probability zero.
    assert np.all(x0[0, :, st.X] != x0[1, :, st.X])
    assert np.all(x0[0, :, st.PSI] != x0[1, :, st.PSI])
    assert sim.current.speed[0] != sim.current.speed[1]
    # Noise is within its configured half-widths around the paper's positions.
    pos = np.asarray(cfg.start.positions_m)
    assert np.all(np.abs(x0[..., st.X : st.Y + 1] - pos[None, :, :2]) <= 2.0)
    run_closed_loop(sim, make_controller(sim), 20)
    assert not np.array_equal(sim.state[0], sim.state[1])


@pytest.mark.parametrize("backend", available_backends())
def test_masked_reset_only_resets_masked_envs(backend) -> None:
    cfg = with_backend(NOISY, backend)
    sim = Simulator(cfg, num_envs=3)
    sim.reset(seeds=np.array([5, 6, 7]))
    ctrl = make_controller(sim)
    run_closed_loop(sim, ctrl, 30)
    before = sim.state.copy()
    t_before, n_before = sim.time_s.copy(), sim.step_count.copy()
    cur_before = sim.current.speed.copy()
    sim.reset(seeds=np.array([42]), mask=np.array([False, True, False]))
    keep = np.array([0, 2])
    np.testing.assert_array_equal(sim.state[keep], before[keep])
    np.testing.assert_array_equal(sim.time_s[keep], t_before[keep])
    np.testing.assert_array_equal(sim.step_count[keep], n_before[keep])
    np.testing.assert_array_equal(sim.current.speed[keep], cur_before[keep])
    # The masked env is exactly a fresh env with that seed.
    fresh = Simulator(cfg)
    fresh.reset(seeds=np.array([42]))
    np.testing.assert_array_equal(sim.state[1], fresh.state[0])
    assert sim.time_s[1] == 0.0 and sim.step_count[1] == 0
    assert sim.current.speed[1] == fresh.current.speed[0]
    # An all-False mask is a no-op; and the untouched envs continue as if nothing happened.
    snap = sim.state.copy()
    sim.reset(mask=np.zeros(3, dtype=bool))
    np.testing.assert_array_equal(sim.state, snap)
    run_closed_loop(sim, ctrl, 10)
    ref = Simulator(cfg, num_envs=3)
    ref.reset(seeds=np.array([5, 6, 7]))
    run_closed_loop(ref, make_controller(ref), 40)
    np.testing.assert_array_equal(sim.state[keep], ref.state[keep])


def test_observables_are_consistent_with_the_state() -> None:
    sim = Simulator(SimConfig())
    sim.reset(seeds=np.array([0]))
    run_closed_loop(sim, make_controller(sim), 50)
    o = sim.observables()
    x = sim.state[0]
    tgt = o.target_xyz[0]
    # Frenet errors rebuild the relative position: q - P = s_e T + y_e N.
    psi = o.path_heading[0]
    rebuilt_x = tgt[:, 0] + o.s_e[0] * np.cos(psi) - o.y_e[0] * np.sin(psi)
    rebuilt_y = tgt[:, 1] + o.s_e[0] * np.sin(psi) + o.y_e[0] * np.cos(psi)
    np.testing.assert_allclose(rebuilt_x, x[:, st.X], atol=1e-9)
    np.testing.assert_allclose(rebuilt_y, x[:, st.Y], atol=1e-9)
    assert o.sigma[0, 0] == pytest.approx(x[0, st.S], abs=1e-12)  # the leader's path is the pipe
    np.testing.assert_allclose(o.depth_error[0], x[:, st.Z] - tgt[:, 2], atol=1e-12)
    assert np.all(sim.time_s == pytest.approx(50 * 0.1))


@pytest.mark.parametrize("backend", available_backends())
def test_a_model_swapped_in_before_reset_is_the_one_integrated(backend) -> None:
    cfg = SimConfig(
        pipeline=pipelines.straight(400.0),
        lateral_offsets_m=(0.0,),
        along_track_offsets_m=(0.0,),
        start=StartConfig(positions_m=((0.0, 0.0, 5.0),), speed_mps=0.0),
    )
    sim = Simulator(with_backend(cfg, backend))
    sim.model = KinematicModel(KinematicParams(speed_response_rate_hz=1.0))
    sim.reset(seeds=np.array([0]))
    for _ in range(10):  # 1 s at dt = 0.1 s
        sim.step(np.array([[[1.0, 0.0]]]))
    # u(1 s) = 1 - exp(-1.0 * 1 s) = 0.632 (RK4 error ~1e-7); the default rate would give 0.181.
    assert sim.state[0, 0, st.U] == pytest.approx(1.0 - np.exp(-1.0), abs=1e-5)
