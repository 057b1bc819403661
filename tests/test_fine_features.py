"""The optional fine error features (``fine_error_scale_m``): values, layout, both backends."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401
from agents import AnalyticPolicy
from auv_envs import formation_v0
from auv_envs.tasks import FormationTask, PipelineFollowingTask
from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions


def test_default_layout_has_no_fine_features():
    env = gym.make("auv_envs/PipelineFollowing-v0")
    names = env.unwrapped.task.layout.names
    assert not any(n.endswith("_fine") for n in names)


@pytest.mark.parametrize("f", [0.05, 0.5, 3.0])
def test_pipeline_fine_features_are_tanh_of_the_errors(f):
    plain = gym.make("auv_envs/PipelineFollowing-v0")
    fine = gym.make("auv_envs/PipelineFollowing-v0", fine_error_scale_m=f)
    o0, _ = plain.reset(seed=3)
    o1, info = fine.reset(seed=3)
    lay = fine.unwrapped.task.layout
    assert lay.names[-3:] == ("s_e_fine", "y_e_fine", "psi_e_fine")
    assert fine.observation_space.shape[0] == plain.observation_space.shape[0] + 3
    policy = AnalyticPolicy(plain)
    for _ in range(40):
        # the same episode: every other component identical, bit for bit
        np.testing.assert_array_equal(o1[:-3], o0)
        expect = np.tanh(
            [info["along_track_error"] / f, info["cross_track_error"] / f,
             info["heading_error"] / (f / 5.0)]
        )  # fmt: skip
        np.testing.assert_allclose(o1[-3:], expect, rtol=1e-12, atol=1e-15)
        assert fine.observation_space.contains(o1)
        a = policy.act(o0)
        o0, *_ = plain.step(a)
        o1, _, _, _, info = fine.step(a)


@pytest.mark.parametrize("kind", ["pipeline", "formation"])
def test_fine_features_agree_across_backends(kind):
    out = []
    for backend in ("numpy", "numba"):
        if kind == "pipeline":
            base = PipelineFollowingOptions().sim.replace(backend=backend)
            task = PipelineFollowingTask(
                PipelineFollowingOptions.from_kwargs(sim=base, fine_error_scale_m=0.5), 3
            )
        else:
            base = FormationOptions().sim.replace(backend=backend)
            task = FormationTask(FormationOptions.from_kwargs(sim=base, fine_error_scale_m=0.5), 3)
        obs, _ = task.reset(seeds=np.arange(3))
        policy = AnalyticPolicy(task)
        rows = [obs]
        for _ in range(30):
            obs, *_ = task.step(policy.act(obs))
            rows.append(obs)
        out.append(np.array(rows))
    np.testing.assert_allclose(out[0], out[1], rtol=1e-9, atol=1e-12)


def test_lead_gap_tracks_delta_s_in_the_formation():
    env = formation_v0.parallel_env(fine_error_scale_m=0.5)
    obs, _ = env.reset(seed=0)
    lay = env.unwrapped.task.layout
    assert lay.names[-2:] == ("lead_gap", "lead_gap_fine")
    policy = AnalyticPolicy(env)
    for k in range(1200):
        obs, _, _, _, infos = env.step(policy.act(obs))
        assert obs["leader_0"][-2] == 0.0 and obs["leader_0"][-1] == 0.0
        if k > 300:  # settled: the gap is the follower's Delta s to a few centimetres
            for name in ("follower_1", "follower_2"):
                gap = obs[name][-2] * 16.0
                assert abs(gap - infos[name]["formation_error"]) < 0.05
                assert obs[name][-1] == pytest.approx(np.tanh(gap / 0.5), abs=1e-12)


def test_lead_gap_is_zero_before_the_first_message_and_in_learned_mode():
    opts = FormationOptions.from_kwargs(fine_error_scale_m=0.5, message_mode="learned",
                                        channel={"quantization": "float32"})  # fmt: skip
    task = FormationTask(opts, 2)
    obs, _ = task.reset(seeds=np.arange(2))
    actions = np.full((2, task.n_agents, task.act_dim), 0.5)  # every gate open, message 0.5
    for _ in range(20):
        assert (obs[..., -2:] == 0.0).all()
        obs, *_ = task.step(actions)
    assert (task.sim.channel.last_rx_time_s > -np.inf).any()  # messages did arrive
    task2 = FormationTask(FormationOptions.from_kwargs(fine_error_scale_m=0.5), 2)
    obs, _ = task2.reset(seeds=np.arange(2))
    assert (obs[..., -2:] == 0.0).all()  # nothing received yet


@pytest.mark.parametrize("bad", [0.0, -1.0, 1e-4, 1e3, float("nan"), "0.5", True])
def test_bad_fine_scale_is_named(bad):
    with pytest.raises((ValueError, TypeError), match="fine_error_scale_m"):
        gym.make("auv_envs/PipelineFollowing-v0", fine_error_scale_m=bad)


@pytest.mark.parametrize("kind", ["pipeline", "formation"])
def test_reset_rows_builds_the_fine_features_of_the_reset_envs(kind):
    """The vector envs' auto-reset (``reset_rows``) gives the rows of a full masked reset."""

    def make():
        if kind == "pipeline":
            return PipelineFollowingTask(
                PipelineFollowingOptions.from_kwargs(fine_error_scale_m=0.5), 4
            )
        return FormationTask(FormationOptions.from_kwargs(fine_error_scale_m=0.5), 4)

    a, b = make(), make()
    for t in (a, b):
        obs, _ = t.reset(seeds=np.arange(4))
    policy = AnalyticPolicy(a)
    for _ in range(25):  # messages received, errors settling
        act = policy.act(obs)
        obs, *_ = a.step(act)
        b.step(act)
    mask = np.array([True, False, True, False])
    rows, _ = a.reset_rows(np.array([11, 12]), mask)
    full, _ = b.reset(seeds=np.array([11, 12]), mask=mask)
    np.testing.assert_array_equal(rows, full[mask])
