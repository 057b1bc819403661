"""Every accepted dt is controllable: the reference laws (the analytic policy, both path laws,
and ILOS), sampled for the step they act over (``auv_envs.control.sampled``), keep the paper's
behaviour at every dt the env accepts (no collision, path errors and Delta s settled) on the
paper's mission from the paper's, the far and random starts; a dt above the bound is an error
naming dt_s and the bound. The full grid with numbers: ``python -m baselines.controllability
dt`` (docs/method.md, section 9)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401
from agents import AnalyticPolicy
from agents.ilos import ILOSPolicy
from auv_envs import formation_v0
from auv_envs.control.sampled import prediction_substeps, step_average
from auv_envs.core.config import MAX_DT_S, MAX_DYNAMIC_DT_S, SimConfig
from auv_envs.tasks import FormationOptions, FormationTask
from baselines.controllability import FAR_START, RANDOM_START

POLICIES = {
    "paper": lambda task: AnalyticPolicy(task, variant="paper"),
    "current_aware": lambda task: AnalyticPolicy(
        task, variant="feedforward", path_variant="current_aware"
    ),
    "ilos": lambda task: ILOSPolicy(task),
}
#: settled: over the last 50 s, |y_e| and |s_e| below this (m) ...
PATH_TOLERANCE_M = 0.05
#: ... and |Delta s| below this (m): the paper law's residual on the last bend is 0.080 m
DELTA_S_TOLERANCE_M = 0.1
#: closest approach allowed (m): the env's collision distance is 2 m; keep margin
MIN_SEPARATION_M = 4.0


def fly(policy: str, num_envs: int, duration_s: float, **options) -> dict[str, np.ndarray]:
    """A batch of formation episodes under ``POLICIES[policy]``: the max |y_e|, |s_e|, |Delta
    s| over the last 50 s (per env), the smallest separation and any collision."""
    opts = FormationOptions.from_kwargs(episode_length_s=duration_s, **options)
    task = FormationTask(opts, num_envs=num_envs)
    pol = POLICIES[policy](task)
    obs, _ = task.reset(seeds=np.arange(num_envs) + 1)
    pol.reset()
    dt = opts.sim.dt_s
    n = opts.max_steps
    last = n - int(round(50.0 / dt))
    out = {"y_e": 0.0, "s_e": 0.0, "delta_s": 0.0, "sep": np.inf, "collision": False}
    for k in range(n):
        obs, _, _, _, infos = task.step(pol.act(obs))
        out["sep"] = min(out["sep"], float(np.min(infos["min_separation_m"])))
        out["collision"] |= bool(np.any(infos["collision"]))
        if k >= last:
            for key, name in (("y_e", "cross_track_error"), ("s_e", "along_track_error"),
                              ("delta_s", "formation_error")):  # fmt: skip
                out[key] = max(out[key], float(np.abs(infos[name]).max()))
    return out


def check(out: dict) -> None:
    assert not out["collision"]
    assert out["sep"] > MIN_SEPARATION_M
    assert out["y_e"] < PATH_TOLERANCE_M and out["s_e"] < PATH_TOLERANCE_M
    assert out["delta_s"] < DELTA_S_TOLERANCE_M


@pytest.mark.parametrize("dt", [0.5, 1.0, 1.5, MAX_DT_S])
@pytest.mark.parametrize("policy", list(POLICIES))
def test_the_reference_laws_keep_the_papers_behaviour_at_every_accepted_dt(policy, dt):
    """Kinematic model (the paper's), up to MAX_DT_S: far start and three random starts (the
    paper's start is in the random starts' neighbourhood and at dt 0.1 s in the paper tests)."""
    check(fly(policy, 1, 400.0, dt_s=dt, start=FAR_START))
    check(fly(policy, 3, 300.0, dt_s=dt, **RANDOM_START))


@pytest.mark.parametrize("policy", list(POLICIES))
def test_the_dynamic_model_at_its_largest_accepted_dt(policy):
    check(fly(policy, 1, 400.0, dt_s=MAX_DYNAMIC_DT_S, vehicle_model="dynamic", start=FAR_START))
    check(fly(policy, 2, 300.0, dt_s=MAX_DYNAMIC_DT_S, vehicle_model="dynamic", **RANDOM_START))


# ------------------------------------------------------------------------------ the bound
@pytest.mark.parametrize(
    ("make", "dt", "bound"),
    [
        (lambda **kw: formation_v0.parallel_env(**kw), MAX_DT_S * 1.25, MAX_DT_S),
        (lambda **kw: gym.make("auv_envs/PipelineFollowing-v0", **kw), 2.5, MAX_DT_S),
        (lambda **kw: SimConfig(**kw), 3.0, MAX_DT_S),
        (lambda **kw: formation_v0.parallel_env(vehicle_model="dynamic", **kw), 0.75,
         MAX_DYNAMIC_DT_S),
        (lambda **kw: gym.make("auv_envs/PipelineFollowing-v0", vehicle_model="dynamic", **kw),
         1.0, MAX_DYNAMIC_DT_S),
    ],
)  # fmt: skip
def test_a_dt_above_the_bound_is_an_error_naming_it(make, dt, bound):
    with pytest.raises(ValueError, match=rf"dt_s.*\(0(\.0)?, {bound}\]"):
        make(dt_s=dt)


def test_the_dynamic_bound_is_accepted_exactly():
    assert SimConfig(vehicle_model="dynamic", dt_s=MAX_DYNAMIC_DT_S).dt_s == MAX_DYNAMIC_DT_S
    assert SimConfig(dt_s=MAX_DT_S).dt_s == MAX_DT_S


def test_a_float32_dt_at_the_bound_is_accepted():
    """``np.float32(0.6)`` is 0.6000000238 s: the bound, not above it (and 2.0 is exact)."""
    assert SimConfig(vehicle_model="dynamic", dt_s=np.float32(MAX_DYNAMIC_DT_S)).dt_s == (
        pytest.approx(MAX_DYNAMIC_DT_S, rel=1e-6)
    )
    formation_v0.parallel_env(dt_s=np.float32(0.6), vehicle_model="dynamic")
    assert SimConfig(dt_s=np.float32(MAX_DT_S)).dt_s == MAX_DT_S
    with pytest.raises(ValueError, match="vehicle_model='dynamic'"):
        SimConfig(vehicle_model="dynamic", dt_s=MAX_DYNAMIC_DT_S * (1.0 + 1e-5))


def test_the_stable_dynamic_model_accepts_0_6_s_and_not_0_65_s():
    """Re-measured with the directionally stable model (hull and fin lift): every reference
    law keeps the paper's behaviour at 0.6 s (the test above flies them there), not at 0.7 s
    (``python -m baselines.controllability dt --vehicle-model dynamic --beyond-bound``)."""
    SimConfig(vehicle_model="dynamic", dt_s=0.6)
    with pytest.raises(ValueError, match=r"dt_s.*\(0, 0\.6\] s with vehicle_model='dynamic'"):
        SimConfig(vehicle_model="dynamic", dt_s=0.65)


# ------------------------------------------------------------------ the sampled-data laws
def test_one_substep_is_the_continuous_law_itself():
    """dt <= 0.1 s: the law evaluated once (the paper's figures at dt 0.1 s are unchanged)."""
    assert prediction_substeps(0.1) == 1 and prediction_substeps(0.05) == 1
    assert prediction_substeps(0.1000001) == 2 and prediction_substeps(2.0) == 20
    rng = np.random.default_rng(0)
    x = {k: rng.normal(size=5) for k in ("s_e", "y_e", "psi_e", "v_t")}

    def law(state, s_dot):
        return np.sin(state["y_e"]) * s_dot, state["v_t"] + 1.0, {"z": state["psi_e"]}

    r, v, rates = step_average(law, x, np.zeros(5), 0.5, 0.2, 0.1)
    s_dot = 0.5 * x["s_e"] + x["v_t"] * np.cos(x["psi_e"])
    np.testing.assert_array_equal(r, np.sin(x["y_e"]) * s_dot)
    np.testing.assert_array_equal(rates["z"], x["psi_e"])
    np.testing.assert_array_equal(v, x["v_t"] + 1.0)


def test_the_held_yaw_rate_lands_the_heading_where_the_continuous_law_does():
    """Straight path, no curvature: the average command of a 2 s step, held, turns the heading
    exactly as far as the law's closed loop predicted at 0.1 s substeps does; and the held
    command differs from the first instant's (which overshoots)."""
    x = {"s_e": np.array([0.0]), "y_e": np.array([3.0]), "psi_e": np.array([0.0]),
         "v_t": np.array([1.0])}  # fmt: skip
    k = 1.0  # psi_e' = r = -k (psi_e - delta(y_e)), delta = -0.8 tanh(y_e)

    def law(state, s_dot):
        return -k * (state["psi_e"] + 0.8 * np.tanh(state["y_e"])), state["v_t"], {}

    r_held, _, _ = step_average(law, x, np.zeros(1), 0.5, 0.2, 2.0)
    psi, y = 0.0, 3.0
    for _ in range(20):
        r = -k * (psi + 0.8 * np.tanh(y))
        psi, y = psi + 0.1 * r, y + 0.1 * np.sin(psi)
    np.testing.assert_allclose(r_held * 2.0, psi, rtol=1e-12)
    assert abs(r_held[0]) < 0.8 * abs(law(x, None)[0][0])
