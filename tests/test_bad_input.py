"""Bad input raises ValueError with a message that names the offending parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_envs.control import CoordinationGains, PathFollowingGains
from auv_envs.control.fleet_controller import FleetController
from auv_envs.core import pipelines
from auv_envs.core.config import SimConfig, StartConfig
from auv_envs.core.geometry import offset_table, table_from_waypoints
from auv_envs.core.simulator import Simulator
from auv_envs.core.vehicles import make_model


# ----------------------------------------------------------------------------------- gains
@pytest.mark.parametrize("v_min", [-1.0, 0.0, float("nan")])
def test_nonpositive_speed_bound(v_min: float) -> None:
    with pytest.raises(ValueError, match="v_min"):
        PathFollowingGains(v_min=v_min)


def test_v_max_below_v_min() -> None:
    with pytest.raises(ValueError, match="v_max"):
        PathFollowingGains(v_min=1.0, v_max=0.5)
    PathFollowingGains(v_min=1.0, v_max=1.0)  # equal bounds are a (degenerate) valid choice


@pytest.mark.parametrize("name", ["k1", "k2", "k3", "k_delta", "r_max", "theta_a", "v_max"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_path_gains(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"PathFollowingGains.{name}"):
        PathFollowingGains(**{name: value})


@pytest.mark.parametrize("value", [float("inf"), float("nan"), 0.0, -3.0])
def test_bad_coordination_gain(value: float) -> None:
    with pytest.raises(ValueError, match="k_v"):
        CoordinationGains(k_v=value)


@pytest.mark.parametrize("variant", ["foo", "Paper", "", "feed-forward"])
def test_unknown_variant(variant: str) -> None:
    with pytest.raises(ValueError, match="variant"):
        CoordinationGains(variant=variant)


@pytest.mark.parametrize("theta_a", [0.0, -0.1, math.pi / 2 + 1e-9, 2.0, float("nan")])
def test_theta_a_outside_its_interval(theta_a: float) -> None:
    with pytest.raises(ValueError, match="theta_a"):
        PathFollowingGains(theta_a=theta_a)


def test_theta_a_upper_end_is_allowed() -> None:
    assert PathFollowingGains(theta_a=math.pi / 2).theta_a == math.pi / 2


def test_controller_gain_must_match_the_environment() -> None:
    sim = Simulator(SimConfig())
    with pytest.raises(ValueError, match="virtual_target_gain"):
        FleetController(sim.pipelines[0], (0, -7, 7), (0, 5, 5), 1.0, sim.model, None, None, 0.3)


# -------------------------------------------------------------------------------- pipelines
def test_offset_that_folds_the_path() -> None:
    cfg = SimConfig(pipeline=pipelines.arc(radius_m=5.0), lateral_offsets_m=(0.0, 7.0, -7.0))
    with pytest.raises(ValueError, match=r"lateral_offsets_m\[1\]"):
        Simulator(cfg)
    # The right-hand offset does not fold a left turn: swap them and entry 2 is the culprit.
    cfg = cfg.replace(lateral_offsets_m=(0.0, -7.0, 7.0))
    with pytest.raises(ValueError, match=r"lateral_offsets_m\[2\]"):
        Simulator(cfg)


@pytest.mark.parametrize("d", [50.0, 49.99])
def test_offset_equal_to_the_radius_folds(d: float) -> None:
    with pytest.raises(ValueError, match="folds"):
        offset_table(pipelines.circle(50.0), d)
    offset_table(pipelines.circle(50.0), -d)  # the outside is fine


@pytest.mark.parametrize(
    "waypoints", [[[0.0, 0.0], [0.0, 0.0]], [[1.0, 2.0]], [[3.0, 3.0, 5.0], [3.0, 3.0, 9.0]]]
)
def test_fewer_than_two_distinct_waypoints(waypoints) -> None:
    with pytest.raises(ValueError, match="waypoints"):
        table_from_waypoints(np.array(waypoints))


def test_fewer_than_two_distinct_waypoints_through_the_simulator() -> None:
    with pytest.raises(ValueError, match="waypoints"):
        Simulator(SimConfig(pipeline=np.array([[0.0, 0.0], [0.0, 0.0]])))


@pytest.mark.parametrize(
    "waypoints", [np.zeros((3, 4)), np.zeros(5), np.array([[0.0, 0.0], [np.nan, 1.0]])]
)
def test_malformed_waypoints(waypoints) -> None:
    with pytest.raises(ValueError, match="waypoints"):
        table_from_waypoints(waypoints)


DOUBLE_BACK = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]])


def test_waypoints_that_double_back_are_rejected() -> None:
    with pytest.raises(ValueError, match="waypoints"):
        table_from_waypoints(DOUBLE_BACK)


def test_simulator_rejects_a_pipeline_that_doubles_back() -> None:
    with pytest.raises(ValueError, match="waypoints|pipeline|lateral_offsets_m"):
        Simulator(SimConfig(pipeline=DOUBLE_BACK, start=StartConfig(positions_m=None)))


def test_unknown_pipeline_name() -> None:
    with pytest.raises(ValueError, match="pipeline"):
        Simulator(SimConfig(pipeline="zigzag"))


@pytest.mark.parametrize("radius", [0.0, -5.0, float("inf")])
def test_bad_radius(radius: float) -> None:
    with pytest.raises(ValueError, match="radius_m"):
        pipelines.circle(radius)


# ------------------------------------------------------------------------------ SimConfig
@pytest.mark.parametrize("model", ["foo", "Kinematic", ""])
def test_unknown_vehicle_model(model: str) -> None:
    with pytest.raises(ValueError, match="vehicle_model"):
        SimConfig(vehicle_model=model)
    with pytest.raises(ValueError, match="vehicle_model"):
        make_model(model)


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf"), 3.0])
def test_bad_dt(dt: float) -> None:
    with pytest.raises(ValueError, match="dt_s"):
        SimConfig(dt_s=dt)


def test_unknown_integrator() -> None:
    with pytest.raises(ValueError, match="integrator"):
        SimConfig(integrator="rk5")


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"lateral_offsets_m": (0.0, 7.0)}, "along_track_offsets_m"),
        ({"along_track_offsets_m": (0.0, 5.0)}, "along_track_offsets_m"),
        ({"altitudes_m": (5.0, 5.0)}, "altitudes_m"),
        (
            {"lateral_offsets_m": (0.0, 7.0), "along_track_offsets_m": (0.0, 5.0)},
            "positions_m",
        ),
        ({"start": StartConfig(headings_rad=(0.0, 0.0))}, "headings_rad"),
        ({"lateral_offsets_m": ()}, "lateral_offsets_m"),
        ({"lateral_offsets_m": (0.0, float("nan"), 7.0)}, "lateral_offsets_m"),
        ({"lateral_offsets_m": "abc"}, "lateral_offsets_m"),
    ],
)
def test_mismatched_or_malformed_offsets(kwargs, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        SimConfig(**kwargs)


def test_leader_along_track_offset_must_be_zero() -> None:
    with pytest.raises(ValueError, match="along_track_offsets_m"):
        SimConfig(along_track_offsets_m=(1.0, 5.0, 5.0))


def test_from_dict_unknown_key() -> None:
    with pytest.raises(ValueError, match="bogus_key"):
        SimConfig.from_dict({"dt_s": 0.1, "bogus_key": 1})


def test_from_dict_round_trip_of_the_defaults() -> None:
    assert SimConfig.from_dict(SimConfig().to_dict()) == SimConfig()


def test_from_dict_round_trip_of_a_waypoint_pipeline() -> None:
    wp = np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 10.0]])
    cfg = SimConfig.from_dict(SimConfig(pipeline=wp).to_dict())
    np.testing.assert_array_equal(cfg.pipeline, wp)
    assert Simulator(cfg).pipelines[0].length == pytest.approx(table_from_waypoints(wp).length)


def test_from_dict_round_trip_of_a_table_pipeline() -> None:
    cfg = SimConfig(pipeline=pipelines.circle(30.0))
    back = SimConfig.from_dict(cfg.to_dict())
    # Any faithful serialisation (full table or subsampled waypoints) keeps the length to 1e-3.
    assert Simulator(back).pipelines[0].length == pytest.approx(2 * np.pi * 30.0, rel=1e-3)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"speed_mps": -0.1}, "speed_mps"),
        ({"position_noise_m": -1.0}, "position_noise_m"),
        ({"heading_noise_rad": 4.0}, "heading_noise_rad"),
        ({"positions_m": ((0.0, 0.0),)}, "positions_m"),
    ],
)
def test_bad_start_config(kwargs, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        StartConfig(**kwargs)


# ------------------------------------------------------------------------------- Simulator
@pytest.fixture(scope="module")
def sim() -> Simulator:
    s = Simulator(SimConfig())
    s.reset(seeds=np.array([0]))
    return s


@pytest.mark.parametrize("shape", [(1, 3, 3), (3, 2), (1, 2, 2), (2, 3, 2), ()])
def test_command_of_wrong_shape(sim: Simulator, shape) -> None:
    with pytest.raises(ValueError, match="command"):
        sim.step(np.zeros(shape))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_command(sim: Simulator, bad: float) -> None:
    cmd = np.full((1, 3, 2), 0.5)
    cmd[0, 1, 1] = bad
    before = sim.state.copy()
    with pytest.raises(ValueError, match="command"):
        sim.step(cmd)
    np.testing.assert_array_equal(sim.state, before)  # rejected before touching the state


def test_bad_num_envs_and_mask(sim: Simulator) -> None:
    with pytest.raises(ValueError, match="num_envs"):
        Simulator(SimConfig(), num_envs=0)
    with pytest.raises(ValueError, match="mask"):
        sim.reset(mask=np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="seed"):
        sim.reset(seeds=np.array([1, 2]))
    with pytest.raises(ValueError, match="seed"):
        sim.reset(seeds=np.array([-1]))


def test_env_with_degenerate_waypoints_names_the_waypoints() -> None:
    from auv_envs import formation_v0

    with pytest.raises(ValueError, match="waypoints"):
        formation_v0.parallel_env(pipeline=[[0.0, 0.0], [0.0, 0.0]])
