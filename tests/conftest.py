"""Shared helpers for the tests: the closed loop of the paper reproduction, and the exact
comparison of step results.

The loop is the one every consumer of :class:`auv_envs.control.FleetController` runs: read
the simulator's observables, pack them into :class:`FleetInputs` (the leader's along-path length
is its own virtual-target arc length, the leader flies the pipeline itself), ask for commands,
step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from auv_envs.control import CoordinationGains, PathFollowingGains
from auv_envs.control.fleet_controller import FleetController, FleetInputs
from auv_envs.core import state as st
from auv_envs.core.config import SimConfig
from auv_envs.core.simulator import Simulator


def fleet_inputs(sim: Simulator) -> FleetInputs:
    """The controller's inputs read from the simulator (leader's s_1 = its pipeline arc length)."""
    o = sim.observables()
    return FleetInputs(
        s_e=o.s_e,
        y_e=o.y_e,
        psi_e=o.psi_e,
        v_t=o.v_t,
        curvature=o.curvature,
        s=sim.state[..., st.S].copy(),
        leader_s=o.sigma[:, 0].copy(),
        body_velocity=sim.state[..., st.U : st.R + 1].copy(),
    )


def make_controller(
    sim: Simulator,
    variant: str = "feedforward",
    path_gains: PathFollowingGains | None = None,
) -> FleetController:
    cfg = sim.config
    return FleetController(
        sim.pipelines[0],
        np.asarray(cfg.lateral_offsets_m),
        np.asarray(cfg.along_track_offsets_m),
        cfg.leader_speed_mps,
        sim.model,
        path_gains=path_gains,
        coord_gains=CoordinationGains(variant=variant),
        virtual_target_gain=cfg.virtual_target_gain,
    )


def run_closed_loop(
    sim: Simulator,
    ctrl: FleetController,
    n_steps: int,
    record: Callable[[Simulator, FleetInputs, np.ndarray, np.ndarray], None] | None = None,
) -> None:
    """Step ``sim`` ``n_steps`` times under ``ctrl``; ``record(sim, inputs, cmd, delta_s)`` is
    called before each step (so it sees the state the command was computed from)."""
    for _ in range(n_steps):
        inp = fleet_inputs(sim)
        cmd, delta_s = ctrl.commands(inp)
        if record is not None:
            record(sim, inp, cmd, delta_s)
        sim.step(cmd)


def available_backends() -> list[str | None]:
    """Simulator backends to test: None (the config has no backend switch) or the installed ones."""
    names = {f.name for f in dataclasses.fields(SimConfig)}
    if "backend" not in names:
        return [None]
    out: list[str | None] = ["numpy"]
    try:
        from auv_envs.core import kernels

        if kernels.HAVE_NUMBA:
            out.append("numba")
    except ImportError:  # pragma: no cover
        pass
    return out


def with_backend(cfg: SimConfig, backend: str | None) -> SimConfig:
    return cfg if backend is None else cfg.replace(backend=backend)


def assert_same(a, b, path: str = "") -> None:
    """``a`` and ``b`` identical: nested dicts with the same keys in the same order, arrays (or
    scalars) of the same dtype and shape with the same values (NaN equal to NaN); ``path``
    names the entry that differs."""
    if isinstance(a, dict):
        assert list(a) == list(b), path
        for k in a:
            assert_same(a[k], b[k], f"{path}/{k}")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, path
    np.testing.assert_array_equal(a, b, err_msg=path)
