"""The compiled separation check (``auv_envs.tasks.kernels._separation``) skips the swept
closest approach of a pair that cannot come closer than either vehicle's least distance so far;
it still gives the NumPy reference's least distance of every vehicle bit for bit, crossings
between far-apart step ends included."""

import numpy as np
import pytest
from conftest import assert_same

from auv_envs.tasks import kernels as tk
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions
from auv_envs.tasks.swept import swept_separation

pytestmark = pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")


def _reference(track: np.ndarray, end: np.ndarray) -> np.ndarray:
    """BaseTask._safety's least separation: the end of the step and the swept check."""
    V = end.shape[1]
    pairs = ~np.eye(V, dtype=bool)
    diff = end[:, :, None, :] - end[:, None, :, :]
    dist = np.sqrt(np.einsum("esrk,esrk->esr", diff, diff))
    sep = np.min(np.where(pairs, dist, np.inf), axis=2)
    return np.minimum(sep, swept_separation(track, end, pairs))


def _end_reference(end: np.ndarray) -> np.ndarray:
    """The least separation at the end of the step (before any step: no swept check)."""
    V = end.shape[1]
    diff = end[:, :, None, :] - end[:, None, :, :]
    dist = np.sqrt(np.einsum("esrk,esrk->esr", diff, diff))
    return np.min(np.where(~np.eye(V, dtype=bool), dist, np.inf), axis=2)


def _compiled(track: np.ndarray, end: np.ndarray, has_prev: bool = True) -> np.ndarray:
    E, V = end.shape[:2]
    state = np.zeros((E, V, 9))
    state[..., :3] = end
    fout = np.full((3, E, V), np.nan)
    scratch = np.empty((V + 1, V))
    for e in range(E):
        tk._separation(e, state, track, has_prev, scratch, fout)
    return fout[1]


def _track(start: np.ndarray, inner: np.ndarray | None = None) -> np.ndarray:
    """``Simulator.track`` of substeps starting at ``start`` (E, V, 3) and ``inner`` (E, V,
    nsub - 1, 3)."""
    pts = start[:, :, None] if inner is None else np.concatenate([start[:, :, None], inner], 2)
    return np.concatenate([pts, np.zeros(pts.shape[:3] + (1,))], axis=-1)


def test_a_crossing_far_at_both_ends_is_caught() -> None:
    """Vehicles 0 and 1 are 10 m apart at both ends of the step but pass 0.5 m from each other
    within it, while each keeps a partner 3 m away all step (so both least distances stand at
    3 m before the pair's swept check): the pair's 0.5 m is reported, as by the reference."""
    start = np.array([[[50.0, 0.0, 7.0], [60.0, 0.5, 7.0], [50.0, 3.0, 7.0], [60.0, 3.5, 7.0]]])
    end = start + np.array([[[10.0, 0, 0], [-10.0, 0, 0], [10.0, 0, 0], [-10.0, 0, 0]]])
    track = _track(start)
    got = _compiled(track, end)
    np.testing.assert_array_equal(got, _reference(track, end))
    assert got[0, 0] == pytest.approx(0.5) and got[0, 1] == pytest.approx(0.5)
    assert np.linalg.norm(end[0, 0] - end[0, 1]) > 10.0 < np.linalg.norm(start[0, 0] - start[0, 1])


@pytest.mark.parametrize("nsub", [1, 3])
def test_random_fleets_equal_numpy(nsub: int) -> None:
    """Fleets of 2-17 vehicles, some tight (pairs skipped and pairs checked side by side),
    some spread out, each moving up to 0.3 m or up to 30 m a step along random substep
    polylines, and steps with vehicles that stand still: bit for bit the reference."""
    rng = np.random.default_rng(7)
    for V in (2, 3, 5, 9, 17):
        for spread, move in ((5.0, 0.3), (5.0, 30.0), (200.0, 0.3), (200.0, 30.0)):
            E = 40
            start = rng.uniform(-spread, spread, (E, V, 3)) + rng.uniform(-1e4, 1e4, (E, 1, 3))
            inner = start[:, :, None] + np.cumsum(
                rng.uniform(-move, move, (E, V, nsub - 1, 3)), axis=2
            )
            last = start if nsub == 1 else inner[:, :, -1]
            end = last + rng.uniform(-move, move, (E, V, 3))
            still = rng.random((E, V)) < 0.2  # vehicles that do not move at all
            inner[still] = start[still][:, None]
            end[still] = start[still]
            track = _track(start, inner if nsub > 1 else None)
            np.testing.assert_array_equal(_compiled(track, end), _reference(track, end))
            np.testing.assert_array_equal(
                _compiled(track, end, has_prev=False), _end_reference(end)
            )


def test_ties_and_grazing_passes_equal_numpy() -> None:
    """Pairs whose swept minimum equals, or lies within rounding of, another pair's distance
    (a mirror-symmetric fleet; a vehicle passing a standing one at that one's distance to a
    third, scaled by 1 - 4e-16 .. 1 + 4e-16): bit for bit the reference."""
    rng = np.random.default_rng(3)
    E, V = 300, 6
    flip = np.array([-1.0, 1.0, 1.0])
    start = rng.uniform(-20.0, 20.0, (E, V, 3))
    end = start + rng.uniform(-2.0, 2.0, (E, V, 3))
    start[:, V // 2 :], end[:, V // 2 :] = start[:, : V // 2] * flip, end[:, : V // 2] * flip
    end[:, 0] = start[:, 0]  # vehicle 0 stands still
    d02 = np.linalg.norm(end[:, 0] - end[:, 2], axis=-1) * rng.uniform(1 - 4e-16, 1 + 4e-16, E)
    u = rng.normal(size=(E, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    w = np.cross(u, rng.normal(size=(E, 3)))
    w /= np.linalg.norm(w, axis=-1, keepdims=True)  # perpendicular to u
    closest = start[:, 0] + w * d02[:, None]
    start[:, 1], end[:, 1] = closest - 6.0 * u, closest + 6.0 * u
    track = _track(start)
    np.testing.assert_array_equal(_compiled(track, end), _reference(track, end))


def test_large_formation_steps_equal_numpy() -> None:
    """A 17-AUV formation with large steps (dt 2 s) and random actions: the compiled terms
    kernel and the fused step give the reference's separations, flags and rewards bit for
    bit."""
    opts = FormationOptions.from_kwargs(
        n_followers=16, pipeline="straight", dt_s=2.0, terminate_on_collision=False
    )
    task = FormationTask(opts, num_envs=3)
    task.reset(seeds=np.arange(3))
    rng = np.random.default_rng(0)
    for _ in range(12):
        a = rng.uniform(-1.0, 1.0, (3, task.n_agents, task.act_dim))
        s_prev = task.sim.state[..., 8].copy()
        _, _, _, _, fused = task.step(a)
        compiled, c_infos = task._rewards_compiled(s_prev, a)
        ref, r_infos = task._rewards_numpy(None, s_prev, a)
        np.testing.assert_array_equal(compiled, ref)
        assert_same(c_infos, r_infos)
        np.testing.assert_array_equal(fused["min_separation_m"], r_infos["min_separation_m"])
