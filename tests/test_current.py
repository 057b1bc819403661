"""Tests for the Gauss-Markov ocean current (auv_envs.core.current)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_envs.core.current import CurrentConfig, OceanCurrent, current_config_from_spec
from auv_envs.core.validation import OptionTypeError


def _run(cfg: CurrentConfig, num_envs: int, dt: float, n_steps: int, seed: int) -> np.ndarray:
    """Simulate from the mean state; return the speed history (n_steps, num_envs)."""
    rng = np.random.default_rng(seed)
    cur = OceanCurrent(cfg, num_envs)  # starts exactly at the mean, zero variance
    out = np.empty((n_steps, num_envs))
    for k in range(n_steps):
        cur.step(dt, rng)
        out[k] = cur.speed
    return out


@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_stationary_mean_and_std_independent_of_dt(dt: float) -> None:
    cfg = CurrentConfig(mean_speed_mps=0.5, speed_std_mps=0.05, time_constant_s=5.0)
    horizon_s = 30.0  # 6 time constants: transient variance factor 1 - exp(-12) ~ 1
    hist = _run(cfg, num_envs=4000, dt=dt, n_steps=round(horizon_s / dt), seed=1)
    tail = hist[round(15.0 / dt) :]  # past 3 time constants
    assert tail.mean() == pytest.approx(0.5, rel=0.01)
    assert tail.std() == pytest.approx(0.05, rel=0.03)


@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_autocorrelation_decays_with_time_constant(dt: float) -> None:
    cfg = CurrentConfig(mean_speed_mps=0.5, speed_std_mps=0.05, time_constant_s=5.0)
    rng = np.random.default_rng(2)
    cur = OceanCurrent(cfg, 20000)
    cur.reset(None, rng)
    v0 = cur.speed.copy()
    for _ in range(round(5.0 / dt)):
        cur.step(dt, rng)
    corr = np.corrcoef(v0, cur.speed)[0, 1]
    assert corr == pytest.approx(math.exp(-1.0), abs=0.03)


def test_direction_process_stationary() -> None:
    cfg = CurrentConfig(
        mean_speed_mps=0.3, time_constant_s=5.0, mean_direction_rad=1.0, direction_std_rad=0.2
    )
    rng = np.random.default_rng(3)
    cur = OceanCurrent(cfg, 20000)
    cur.reset(None, rng)
    for _ in range(50):
        cur.step(0.2, rng)
    assert cur.direction.mean() == pytest.approx(1.0, abs=0.01)
    assert cur.direction.std() == pytest.approx(0.2, rel=0.03)
    np.testing.assert_allclose(cur.speed, 0.3)  # zero speed std: speed untouched


def test_saturation_bounds_hold() -> None:
    cfg = CurrentConfig(
        mean_speed_mps=0.5,
        speed_std_mps=0.5,
        min_speed_mps=0.3,
        max_speed_mps=0.7,
        time_constant_s=2.0,
    )
    rng = np.random.default_rng(4)
    cur = OceanCurrent(cfg, 1000)
    cur.reset(None, rng)
    assert cur.speed.min() >= 0.3 and cur.speed.max() <= 0.7
    for _ in range(100):
        cur.step(0.5, rng)
        assert cur.speed.min() >= 0.3 and cur.speed.max() <= 0.7
    # both bounds are actually reached with this wide std
    assert np.isclose(cur.speed, 0.3).any() and np.isclose(cur.speed, 0.7).any()


def test_zero_std_gives_constant_current_without_draws() -> None:
    cfg = CurrentConfig(mean_speed_mps=0.4, mean_direction_rad=math.pi / 2)
    assert cfg.enabled
    rng = np.random.default_rng(5)
    state_before = rng.bit_generator.state
    cur = OceanCurrent(cfg, 3)
    cur.reset(None, rng)
    for _ in range(10):
        cur.step(0.1, rng)
    assert rng.bit_generator.state == state_before  # no random numbers consumed
    np.testing.assert_allclose(cur.velocity(), [[0.0, 0.4]] * 3, atol=1e-15)


def test_velocity_components_and_enabled_flag() -> None:
    assert not CurrentConfig().enabled
    assert CurrentConfig(speed_std_mps=0.1).enabled
    cur = OceanCurrent(CurrentConfig(mean_speed_mps=0.2, mean_direction_rad=math.pi), 2)
    vel = cur.velocity()
    assert vel.shape == (2, 2)
    np.testing.assert_allclose(vel, [[-0.2, 0.0]] * 2, atol=1e-15)


def test_reset_mask_only_touches_selected_envs() -> None:
    cfg = CurrentConfig(mean_speed_mps=0.5, speed_std_mps=0.1)
    rng = np.random.default_rng(6)
    cur = OceanCurrent(cfg, 4)
    cur.reset(np.array([False, True, False, True]), rng)
    np.testing.assert_array_equal(cur.speed[[0, 2]], 0.5)
    assert np.all(cur.speed[[1, 3]] != 0.5)


def test_determinism_with_same_seed() -> None:
    cfg = CurrentConfig(
        mean_speed_mps=0.5, speed_std_mps=0.1, direction_std_rad=0.3, time_constant_s=10.0
    )

    def trajectory(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        cur = OceanCurrent(cfg, 8)
        cur.reset(None, rng)
        for _ in range(20):
            cur.step(0.1, rng)
        return cur.velocity()

    np.testing.assert_array_equal(trajectory(7), trajectory(7))
    assert not np.array_equal(trajectory(7), trajectory(8))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"time_constant_s": -1.0}, "time_constant_s"),
        ({"time_constant_s": 0.0}, "time_constant_s"),
        ({"speed_std_mps": -0.1}, "speed_std_mps"),
        ({"direction_std_rad": -0.1}, "direction_std_rad"),
        ({"min_speed_mps": -0.1}, "min_speed_mps"),
        ({"mean_speed_mps": 2.0}, "mean_speed_mps"),
        ({"min_speed_mps": 0.5, "max_speed_mps": 0.2, "mean_speed_mps": 0.3}, "max_speed_mps"),
        ({"mean_speed_mps": float("nan")}, "mean_speed_mps"),
        ({"mean_direction_rad": float("inf")}, "mean_direction_rad"),
    ],
)
def test_bad_config_names_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"CurrentConfig.{name}"):
        CurrentConfig(**kwargs)


def test_time_constant_message_states_range() -> None:
    with pytest.raises(ValueError, match=r"time_constant_s must be > 0 s, got -1"):
        CurrentConfig(time_constant_s=-1)


# ------------------------------------------------------------------ the current= option's forms
def test_short_form_is_the_constant_long_form() -> None:
    short = current_config_from_spec({"speed_mps": 0.3, "direction_rad": 0.7})
    assert short == CurrentConfig(mean_speed_mps=0.3, mean_direction_rad=0.7)
    assert short.speed_std_mps == 0.0 and short.direction_std_rad == 0.0 and short.enabled
    assert CurrentConfig.from_spec({"speed_mps": 2.5, "direction_rad": -1.0}).max_speed_mps == 2.5
    cur = OceanCurrent(short, 2)
    cur.reset(None, np.random.default_rng(0))
    cur.step(0.1, np.random.default_rng(1))
    np.testing.assert_allclose(cur.velocity(), [[0.3 * math.cos(0.7), 0.3 * math.sin(0.7)]] * 2)


def test_long_form_and_instances_pass_through() -> None:
    long = {"mean_speed_mps": 0.2, "speed_std_mps": 0.05, "time_constant_s": 30.0}
    assert current_config_from_spec(long) == CurrentConfig(**long)
    cfg = CurrentConfig(mean_speed_mps=0.1)
    assert current_config_from_spec(cfg) is cfg
    assert current_config_from_spec({}) == CurrentConfig()


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"speed_mps": 0.3}, r"also needs \['direction_rad'\]"),
        ({"direction_rad": 0.3}, r"also needs \['speed_mps'\]"),
        ({"speed_mps": 0.3, "direction_rad": 0.0, "speed_std_mps": 0.1},
         r"cannot be combined with \['speed_std_mps'\]"),
        ({"mean_speed": 0.3}, r"unknown current keys \['mean_speed'\]"),
        ({"speed_mps": "0.3", "direction_rad": 0.0}, r"current.speed_mps must be a number"),
        ([0.3, 0.0], r"current must be a dict"),
    ],
)  # fmt: skip
def test_bad_current_specs_name_the_keys(spec, match: str) -> None:
    with pytest.raises(OptionTypeError, match=match):
        current_config_from_spec(spec)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"speed_mps": 3.5, "direction_rad": 0.0}, r"current.speed_mps must be in \[0.0, 3.0\]"),
        ({"speed_mps": -0.1, "direction_rad": 0.0}, r"current.speed_mps must be in"),
        ({"speed_mps": 0.3, "direction_rad": float("nan")}, r"current.direction_rad must be"),
    ],
)
def test_short_form_values_out_of_range(spec, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        current_config_from_spec(spec)


@pytest.mark.parametrize(
    "cfg",
    [
        CurrentConfig(mean_speed_mps=0.4, speed_std_mps=0.1, direction_std_rad=0.7),
        CurrentConfig(mean_speed_range_mps=(0.1, 0.9), mean_direction_range_rad=(0.0, 6.2832)),
    ],
)
def test_masked_reset_updates_the_cached_velocity_of_its_rows(cfg: CurrentConfig) -> None:
    """After a masked reset the cached velocity (the reset rows recomputed, in a copy) equals a
    whole recomputation bit for bit, and an array handed out before stays as it was."""
    n = 8195  # not a multiple of a SIMD width: the reset rows fall anywhere
    rng = np.random.default_rng(5)
    cur = OceanCurrent(cfg, n)
    cur.reset(None, rng)
    cur.step(0.1, rng)
    for k in range(4):
        before = cur.velocity()
        kept = before.copy()
        mask = rng.random(n) < (0.002, 0.3, 0.9, 1.0)[k]
        cur.reset(mask, rng)
        if not mask.all():  # kept valid: only the reset rows are recomputed
            assert cur._velocity is not None and cur._velocity is not before
        got = cur.velocity()
        cur._velocity = None
        want = cur.velocity()
        assert got.tobytes() == want.tobytes()
        assert before.tobytes() == kept.tobytes()
        assert not np.array_equal(got[mask], kept[mask])


def test_reset_by_indices_equals_reset_by_mask() -> None:
    """``reset`` takes the reset envs as a bool mask or as their indices: the same state."""
    cfg = CurrentConfig(mean_speed_range_mps=(0.1, 0.9), speed_std_mps=0.1, direction_std_rad=0.3)
    a, b = OceanCurrent(cfg, 50), OceanCurrent(cfg, 50)
    mask = np.zeros(50, dtype=bool)
    mask[[3, 17, 49]] = True
    a.reset(mask, np.random.default_rng(8))
    b.reset(np.flatnonzero(mask), np.random.default_rng(8))
    for name in ("speed", "direction", "mean_speed", "mean_direction"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.speed[3] != cfg.mean_speed_mps and a.speed[4] == cfg.mean_speed_mps
