"""Options a new user can get wrong, each a clear error naming the option (issue 16,
"Validation"): boolean options given as strings, ``channel=None``, a non-integer ``num_envs``,
``max_cycles`` beyond float precision, a non-string ``render_mode`` through ``gymnasium.make``,
non-integer vector seeds, ``pipelines=None``, and stepping a finished Gymnasium episode."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401  (registers the envs)
from auv_envs import formation_v0
from auv_envs.core.config import SimConfig
from auv_envs.tasks import FormationOptions, PipelineFollowingOptions
from auv_envs.vector.formation_vector import FormationVectorEnv
from auv_envs.vector.sb3_vec import make_sb3_vec_env

SINGLE = "auv_envs/PipelineFollowing-v0"
FOLLOWER = "auv_envs/FormationFollower-v0"
NOT_BOOLS = ["False", "True", "", 0, 1, None, 1.0]


# ------------------------------------------------------------------ boolean options
@pytest.mark.parametrize("value", NOT_BOOLS)
def test_randomize_start_must_be_a_bool(value) -> None:
    with pytest.raises(TypeError, match="randomize_start must be True or False"):
        PipelineFollowingOptions.from_kwargs(randomize_start=value)
    with pytest.raises(TypeError, match="randomize_start"):
        formation_v0.parallel_env(randomize_start=value)


def test_randomize_start_bools_still_work() -> None:
    for off in (False, np.False_):
        start = PipelineFollowingOptions.from_kwargs(randomize_start=off).sim.start
        assert start.position_noise_m == start.heading_noise_rad == start.speed_noise_mps == 0
    assert PipelineFollowingOptions.from_kwargs(randomize_start=True).sim.start.position_noise_m


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda v: PipelineFollowingOptions.from_kwargs(terminate_on_grounding=v),
         "terminate_on_grounding"),
        (lambda v: FormationOptions.from_kwargs(terminate_on_collision=v),
         "terminate_on_collision"),
        (lambda v: FormationOptions.from_kwargs(transmit_gate=v), "transmit_gate"),
        (lambda v: FormationOptions.from_kwargs(channel={"timestamped": v}), "timestamped"),
        (lambda v: FormationOptions.from_kwargs(channel={"preset": "nanomodem",
                                                         "half_duplex": v}), "half_duplex"),
        (lambda v: FormationOptions.from_kwargs(channel={"collisions": v}), "collisions"),
        (lambda v: FormationOptions.from_kwargs(channel={"propagation_delay": v}),
         "propagation_delay"),
    ],
)  # fmt: skip
@pytest.mark.parametrize("value", ["False", 0, None])
def test_every_boolean_option_rejects_non_bools(make, name, value) -> None:
    with pytest.raises(TypeError, match=f"{name} must be True or False"):
        make(value)


# ------------------------------------------------------------------ channel=None
def test_channel_none_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="the formation needs an acoustic channel: channel"):
        formation_v0.parallel_env(channel=None)
    with pytest.raises(ValueError, match="channel must be a modem preset name"):
        FormationOptions(sim=SimConfig(channel=None))
    with pytest.raises(ValueError, match="acoustic channel"):
        gym.make(FOLLOWER, channel=None)


@pytest.mark.parametrize("dt", [-1, 0.0, 5.0, float("nan")])
def test_formation_dt_named_before_the_channel_uses_it(dt) -> None:
    # the default channel's budget is 1.25 * 32 bit / dt: a bad dt must not surface as a budget
    with pytest.raises(ValueError, match="dt_s must be"):
        formation_v0.parallel_env(dt_s=dt)


# ------------------------------------------------------------------ num_envs
BAD_NUM_ENVS = [1.5, "4", 0, -2, True, None, 2.0]


@pytest.mark.parametrize("n", BAD_NUM_ENVS)
@pytest.mark.parametrize("env_id", [SINGLE, FOLLOWER])
def test_make_vec_num_envs_must_be_an_integer(env_id, n) -> None:
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("n", BAD_NUM_ENVS)
def test_every_vector_env_checks_num_envs_the_same_way(n) -> None:
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        FormationVectorEnv(n)
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        make_sb3_vec_env(n)


def test_integer_num_envs_still_work() -> None:
    env = gym.make_vec(SINGLE, num_envs=np.int64(3), vectorization_mode="vector_entry_point")
    assert env.num_envs == 3 and env.reset(seed=0)[0].shape[0] == 3


# ------------------------------------------------------------------ max_cycles
@pytest.mark.parametrize("cls", [PipelineFollowingOptions, FormationOptions])
def test_max_cycles_is_the_exact_step_count(cls) -> None:
    # 1000000003 * 0.1 s / 0.1 s rounds to 1000000003.0000001: the float round trip gave 1 more
    opts = cls.from_kwargs(max_cycles=1000000003)
    assert opts.max_steps == 1000000003
    assert opts.episode_length_s == pytest.approx(1000000003 * 0.1)
    assert cls.from_kwargs(max_cycles=7, dt_s=0.3).max_steps == 7
    assert cls(max_cycles=5).max_steps == 5  # the dataclass field itself
    # None is "not given" (the field's default), also beside episode_length_s
    assert cls.from_kwargs(max_cycles=None, episode_length_s=2.0).max_steps == 20


def test_max_cycles_truncates_at_that_step() -> None:
    env = gym.make(SINGLE, max_cycles=3, pipeline="straight", randomize_start=False).unwrapped
    env.reset(seed=0)
    out = [env.step(np.zeros(2, np.float32))[3] for _ in range(3)]
    assert out == [False, False, True]


def test_max_cycles_and_episode_length_conflict() -> None:
    with pytest.raises(ValueError, match="max_cycles or episode_length_s, not both"):
        FormationOptions.from_kwargs(max_cycles=10, episode_length_s=5.0)
    opts = FormationOptions.from_kwargs(max_cycles=10)
    with pytest.raises(ValueError, match="not both"):
        dataclasses.replace(opts, episode_length_s=60.0)


@pytest.mark.parametrize("n", [1.5, "10", 0, True])
def test_bad_max_cycles_named(n) -> None:
    with pytest.raises(ValueError, match="max_cycles"):
        FormationOptions.from_kwargs(max_cycles=n)


# ------------------------------------------------------------------ render_mode
@pytest.mark.parametrize("mode", [1, 2.0, b"human", "rgb", "ansi"])
@pytest.mark.parametrize("env_id", [SINGLE, FOLLOWER])
def test_render_mode_checked_before_gymnasium_reads_it(env_id, mode) -> None:
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        gym.make(env_id, render_mode=mode)
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                     render_mode=mode)  # fmt: skip


def test_render_modes_still_served() -> None:
    env = gym.make(SINGLE, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().ndim == 3
    lst = gym.make(SINGLE, render_mode="rgb_array_list")
    lst.reset(seed=0)
    lst.step(lst.action_space.sample())
    frames = lst.render()
    assert isinstance(frames, list) and len(frames) == 2 and frames[0].ndim == 3
    assert gym.make(SINGLE).render_mode is None


# ------------------------------------------------------------------ vector seeds
BAD_SEEDS = [1.5, "12", b"12", True, -1, [1.5, 2], [1], [1, 2, 3], ["a", "b"], {"a": 1, "b": 2}]


@pytest.mark.parametrize("seed", BAD_SEEDS)
def test_vector_seed_must_be_integers(seed) -> None:
    env = gym.make_vec(SINGLE, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="seed must be None, an integer >= 0 or a list of 2"):
        env.reset(seed=seed)
    fv = FormationVectorEnv(2)
    with pytest.raises(ValueError, match="seed must be None, an integer >= 0 or a list of 2"):
        fv.reset(seed=seed)


def test_vector_seed_forms_still_accepted() -> None:
    env = gym.make_vec(SINGLE, num_envs=2, vectorization_mode="vector_entry_point")
    a = env.reset(seed=5)[0]
    b = env.reset(seed=[5, 6])[0]
    c = env.reset(seed=np.array([5, 6]))[0]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    env.reset(seed=[None, 3])  # a sub-env may draw its own
    fv = FormationVectorEnv(2)
    np.testing.assert_array_equal(fv.reset(seed=5)[0], fv.reset(seed=(5, 6))[0])
    with pytest.raises(ValueError, match="a list of 2 integers >= 0 \\(one"):
        fv.reset(seed=[None, 3])  # the formation vector env's seeds are all given or none


def test_sb3_formation_seed_must_be_an_integer() -> None:
    from auv_envs.vector.sb3_formation import FormationSB3VecEnv

    venv = FormationSB3VecEnv(1)
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        venv.seed(1.5)


# ------------------------------------------------------------------ pipelines
def test_pipelines_none_means_no_draw() -> None:
    opts = PipelineFollowingOptions.from_kwargs(pipeline="arc", pipelines=None)
    assert opts.sim.pipelines is None and opts.sim.pipeline == "arc"
    gym.make(SINGLE, pipelines=None).reset(seed=0)
    formation_v0.parallel_env(pipelines=None).reset(seed=0)


@pytest.mark.parametrize("specs", ["paper", b"paper", 3, {"a": "paper"}, []])
def test_bad_pipelines_named(specs) -> None:
    with pytest.raises(ValueError, match="pipelines must"):
        PipelineFollowingOptions.from_kwargs(pipelines=specs)


# ------------------------------------------------------------------ finished episodes
FINISHED = "step\\(\\) called on a finished episode"


def test_stepping_a_terminated_gymnasium_episode_raises() -> None:
    env = gym.make(SINGLE, lost_distance_m=0.1).unwrapped  # lost on the first step
    env.reset(seed=0)
    a = np.zeros(2, np.float32)
    assert env.step(a)[2]
    with pytest.raises(RuntimeError, match=FINISHED + " \\(terminated or truncated\\): call reset"):
        env.step(a)
    env.reset(seed=1)
    assert env.step(a)[2]  # a reset episode steps again
    wrapped = gym.make(SINGLE, lost_distance_m=0.1)  # through gymnasium's wrappers too
    wrapped.reset(seed=0)
    wrapped.step(a)
    with pytest.raises(RuntimeError, match=FINISHED):
        wrapped.step(a)


def test_stepping_a_truncated_episode_raises_like_pettingzoo() -> None:
    env = gym.make(FOLLOWER, max_cycles=2).unwrapped
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    assert not env.step(a)[3] and env.step(a)[3]
    with pytest.raises(RuntimeError, match=FINISHED):
        env.step(a)
    par = formation_v0.parallel_env(max_cycles=1)
    par.reset(seed=0)
    par.step({n: np.zeros(par.action_space(n).shape, np.float32) for n in par.agents})
    with pytest.raises(RuntimeError, match=FINISHED):  # the PettingZoo env's own message
        par.step({})


def test_vector_envs_still_auto_reset() -> None:
    env = gym.make_vec(SINGLE, num_envs=2, vectorization_mode="vector_entry_point",
                       lost_distance_m=0.1)  # fmt: skip
    env.reset(seed=0)
    a = np.zeros((2, 2), np.float32)
    for _ in range(5):  # ends every step, resets on the next: never raises
        env.step(a)


# ------------------------------------------------------------------ string options given None
@pytest.mark.parametrize(
    ("kw", "valid"),
    [
        ({"message_mode": None}, "arc_length_rate"),
        ({"observed_senders": None}, "leader"),
        ({"leader_failure_mode": None}, "silent"),
        ({"channel": {"loss_model": None}}, "gilbert_elliott"),
        ({"channel": {"quantization": None}}, "uniform"),
    ],
)
def test_a_string_option_given_none_lists_its_choices(kw, valid) -> None:
    name = next(iter(kw["channel"])) if "channel" in kw else next(iter(kw))
    with pytest.raises(TypeError, match=rf"{name} must be one of \(.*'{valid}'.*\), got None"):
        formation_v0.parallel_env(**kw)


def test_the_reference_variant_given_none_lists_its_choices() -> None:
    with pytest.raises(TypeError, match=r"reference_variant must be one of \('paper', 'feed"):
        gym.make(FOLLOWER, reference_variant=None)


def test_an_integer_bounded_on_one_side_names_that_bound_alone() -> None:
    with pytest.raises(ValueError, match=r"n_followers must be an integer >= 1, got 0$"):
        formation_v0.parallel_env(n_followers=0)
