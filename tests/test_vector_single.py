"""Native Gymnasium vector env and SB3 VecEnv of the single-AUV tasks vs N single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers.vector import DictInfoToList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv, VecMonitor

import auv_envs  # noqa: F401  (registers the envs)
from auv_envs.vector import FormationFollowerVectorEnv, PipelineFollowingVectorEnv
from auv_envs.vector.sb3_vec import PipelineFollowingVecEnv, make_sb3_vec_env

SINGLE = "auv_envs/PipelineFollowing-v0"
FOLLOWER = "auv_envs/FormationFollower-v0"
#: short episodes: truncation after 8 s, some vehicles lost (5 m) under random actions
SHORT = dict(episode_length_s=8.0, lost_distance_m=5.0)
#: a 40 m pipeline, start at 30 m: the target reaches the end (termination) before the time limit
TINY = dict(episode_length_s=20.0, pipeline=[[0.0, 0.0], [40.0, 0.0]], start_arc_length_m=30.0)


def make_vec(env_id=SINGLE, n=4, **kw):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def singles(env_id=SINGLE, n=4, **kw):
    return [gym.make(env_id, disable_env_checker=True, **kw).unwrapped for _ in range(n)]


def assert_info_row(vinfo: dict, k: int, info: dict) -> None:
    """Row ``k`` of a vector info equals the single env's ``info`` (same keys, exact values)."""
    public = {key for key in vinfo if not key.startswith("_") and not key.startswith("final_")}
    present = {key for key in public if vinfo[f"_{key}"][k]}  # Gymnasium's per-key masks
    assert present == set(info)
    for key, v in info.items():
        assert vinfo[f"_{key}"][k]
        assert np.ndim(vinfo[key]) == 1 and np.ndim(v) == 0, key  # flat: one number per key
        assert vinfo[key][k] == v, key


def run_pair(venv, envs, steps, seed, same_step=False, action_scale=1.2):
    """Step the vector env and the single envs side by side; single envs auto-reset as
    SyncVectorEnv does in the vector env's mode. Returns (#terminated, #truncated)."""
    n = len(envs)
    obs, info = venv.reset(seed=seed)
    for k, e in enumerate(envs):
        so, si = e.reset(seed=seed + k)
        assert np.array_equal(obs[k], so)
        assert_info_row(info, k, si)
    rng = np.random.default_rng(seed)
    pending = [False] * n
    n_term = n_trunc = 0
    for _ in range(steps):
        a = rng.uniform(-action_scale, action_scale, (n, venv.single_action_space.shape[0]))
        a = a.astype(np.float32)
        obs, rew, term, trunc, info = venv.step(a)
        assert obs.shape == venv.observation_space.shape and obs.dtype == np.float64
        assert rew.dtype == np.float64 and term.dtype == bool and trunc.dtype == bool
        for k, e in enumerate(envs):
            if pending[k]:  # NEXT_STEP: this step is the reset
                so, si = e.reset()
                sr, ste, str_ = 0.0, False, False
            else:
                so, sr, ste, str_, si = e.step(a[k])
            if same_step and (ste or str_):
                assert info["_final_obs"][k] and info["_final_info"][k]
                assert np.array_equal(info["final_obs"][k], so)
                assert_info_row(info["final_info"], k, si)
                so, si = e.reset()
            elif same_step and "_final_obs" in info:
                assert not info["_final_obs"][k] and info["final_obs"][k] is None
            pending[k] = (ste or str_) and not same_step
            assert np.array_equal(obs[k], so)
            assert rew[k] == sr and term[k] == ste and trunc[k] == str_
            assert_info_row(info, k, si)
        n_term += int(term.sum())
        n_trunc += int(trunc.sum())
    return n_term, n_trunc


# --------------------------------------------------------------------------- gymnasium


@pytest.mark.parametrize("env_id, cls", [(SINGLE, PipelineFollowingVectorEnv),
                                         (FOLLOWER, FormationFollowerVectorEnv)])  # fmt: skip
def test_make_vec_native_class_and_spaces(env_id, cls):
    venv = make_vec(env_id, n=3, episode_length_s=5.0)
    single = gym.make(env_id, episode_length_s=5.0).unwrapped
    assert type(venv) is cls and isinstance(venv, gym.vector.VectorEnv)
    assert venv.num_envs == 3
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == batch_space(single.observation_space, 3)
    assert venv.action_space == batch_space(single.action_space, 3)
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    venv.close()
    assert venv.closed


@pytest.mark.parametrize("pipeline", ["s_curve", "random"])
def test_vector_equals_single_envs_bitwise_next_step(pipeline):
    kw = dict(SHORT, pipeline=pipeline)
    n_term, n_trunc = run_pair(make_vec(n=5, **kw), singles(n=5, **kw), 300, seed=11)
    assert n_term > 0 and n_trunc > 0  # both kinds of episode end, then autoresets, happened


def test_vector_equals_single_envs_reaching_the_end():
    n_term, _ = run_pair(make_vec(n=3, **TINY), singles(n=3, **TINY), 200, seed=2)
    assert n_term > 0


def test_vector_equals_single_envs_same_step():
    venv = make_vec(n=5, autoreset_mode="same_step", **SHORT)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    n_term, n_trunc = run_pair(venv, singles(n=5, **SHORT), 250, seed=11, same_step=True)
    assert n_term > 0 and n_trunc > 0


def test_formation_follower_vector_equals_single_envs():
    kw = dict(episode_length_s=3.0)
    _, n_trunc = run_pair(make_vec(FOLLOWER, n=3, **kw), singles(FOLLOWER, n=3, **kw), 70, seed=4)
    assert n_trunc > 0


def _same(a, b) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b)
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y)
    else:  # NaN == NaN: coverage fractions are NaN while nothing was inspected
        nan_ok = np.asarray(a).dtype.kind == "f"
        assert np.array_equal(a, b, equal_nan=nan_ok), (a, b)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_same_as_sync_vector_env_through_dict_info_to_list(mode):
    """Gymnasium's own SyncVectorEnv over single envs: same arrays and the same info format."""
    kw = dict(episode_length_s=1.0)
    native = DictInfoToList(make_vec(n=2, autoreset_mode=mode, **kw))
    sync = gym.make_vec(SINGLE, 2, "sync", vector_kwargs=dict(autoreset_mode=mode), **kw)
    sync = DictInfoToList(sync)
    _same(native.reset(seed=1), sync.reset(seed=1))
    rng = np.random.default_rng(0)
    for _ in range(25):  # two episode ends each
        a = rng.uniform(-1, 1, (2, 2))
        _same(native.step(a), sync.step(a))


def test_next_step_end_returns_final_obs_then_reset_obs_with_zero_reward():
    kw = dict(episode_length_s=1.0)  # 10 steps
    venv, (e,) = make_vec(n=2, **kw), singles(n=1, **kw)
    venv.reset(seed=[7, 8])
    e.reset(seed=7)
    a = np.full((2, 2), 0.3)
    for t in range(10):
        obs, rew, term, trunc, _ = venv.step(a)
        final, r, *_ = e.step(a[0])
        assert trunc.all() == (t == 9) and not term.any()
    assert np.array_equal(obs[0], final) and rew[0] == r  # the end step: final obs and reward
    obs, rew, term, trunc, info = venv.step(a)
    reset_obs, reset_info = e.reset()
    assert np.array_equal(obs[0], reset_obs) and not np.array_equal(obs[0], final)
    assert np.array_equal(rew, [0.0, 0.0]) and not term.any() and not trunc.any()
    assert_info_row(info, 0, reset_info)
    obs, rew, *_ = venv.step(a)  # and it goes on from the reset state
    assert np.array_equal(obs[0], e.step(a[0])[0]) and rew[0] != 0.0


def test_seeding_per_env_and_continuation():
    n = 3
    a, b = make_vec(n=n), make_vec(n=n)
    oa, _ = a.reset(seed=[4, None, 6])
    ob, _ = b.reset(seed=[4, 9, 6])
    assert np.array_equal(oa[[0, 2]], ob[[0, 2]]) and not np.array_equal(oa[1], ob[1])
    c = make_vec(n=5)  # the position in (and size of) the batch does not matter
    oc, _ = c.reset(seed=[1, 1, 1, 6, 1])
    assert np.array_equal(oc[3], oa[2])
    # reset(seed=None) after a seeded reset continues each sub-env's own generator
    e = singles(n=1)[0]
    e.reset(seed=6)
    first_draw = e.reset()[0]
    assert np.array_equal(a.reset()[0][2], first_draw)
    assert np.array_equal(c.reset()[0][3], first_draw)
    o1, _ = make_vec(n=n).reset(seed=3)
    o2, _ = make_vec(n=n).reset(seed=[3, 4, 5])
    assert np.array_equal(o1, o2)


def test_disabled_mode_needs_reset_mask():
    kw = dict(episode_length_s=0.3)  # 3 steps
    venv = make_vec(n=3, autoreset_mode=AutoresetMode.DISABLED, **kw)
    ref = make_vec(n=3, **kw)
    venv.reset(seed=0)
    ref.reset(seed=0)
    a = np.zeros((3, 2))
    for _ in range(3):
        _, _, _, trunc, _ = venv.step(a)
        ref.step(a)
    assert trunc.all()
    with pytest.raises(RuntimeError, match="reset_mask"):
        venv.step(a)
    mask = np.array([True, False, True])
    obs, info = venv.reset(options={"reset_mask": mask})
    assert np.array_equal(info["_lost"], mask)
    assert np.array_equal(info["_reward_term_cross_track"], mask)
    with pytest.raises(RuntimeError, match=r"\[1\]"):
        venv.step(a)
    obs, info = venv.reset(options={"reset_mask": ~mask})
    r_obs, *_ = ref.step(a)  # NEXT_STEP: reset of all three, seeds drawn the same way
    assert np.array_equal(obs, r_obs)


def test_action_validation_and_clipping():
    venv = make_vec(n=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        venv.step(np.zeros(2))
    with pytest.raises(ValueError, match=r"sub-env 1, component 0"):
        venv.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    a, b = make_vec(n=2), make_vec(n=2)
    a.reset(seed=1)
    b.reset(seed=1)
    big = np.array([[3.0, -7.0], [0.5, 2.0]])
    assert np.array_equal(a.step(big)[0], b.step(np.clip(big, -1, 1))[0])


def test_render_rgb_array_env_0():
    venv = make_vec(n=2, render_mode="rgb_array", episode_length_s=1.0)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2)))
    frame = venv.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    venv.close()
    assert make_vec(n=2).render() is None


# --------------------------------------------------------------------------- SB3


def test_sb3_vec_env_sanity():
    venv = VecCheckNan(make_sb3_vec_env(4, **SHORT), raise_exception=True)
    assert isinstance(venv.unwrapped, VecEnv) and venv.num_envs == 4
    single = gym.make(SINGLE, **SHORT).unwrapped
    assert venv.observation_space == single.observation_space
    assert venv.action_space == single.action_space
    obs = venv.reset()
    assert obs.shape == (4, 21) and obs.dtype == np.float64
    assert all(venv.observation_space.contains(o) for o in obs)
    assert len(venv.reset_infos) == 4
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(120):
        obs, rew, done, infos = venv.step(rng.uniform(-1, 1, (4, 2)).astype(np.float32))
        assert obs.shape == (4, 21) and rew.shape == (4,) and rew.dtype == np.float32
        assert done.dtype == bool and len(infos) == 4
        assert all(venv.observation_space.contains(o) for o in obs)
        for i, info in enumerate(infos):
            assert isinstance(info["cross_track_error"], float)
            assert ("terminal_observation" in info) == done[i]
            if done[i]:
                assert venv.observation_space.contains(info["terminal_observation"])
                assert info["episode"]["l"] > 0
        n_done += int(done.sum())
    assert n_done > 0
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2)))


def _sb3_vs_singles(kw, seed, steps, n=3):
    """SB3 VecEnv vs DummyVecEnv-style stepping of single envs; returns (#term, #trunc)."""
    venv = PipelineFollowingVecEnv(n, **kw)
    assert venv.seed(seed) == [seed + i for i in range(n)]
    obs = venv.reset()
    envs = singles(n=n, **kw)
    for k, e in enumerate(envs):
        assert np.array_equal(obs[k], e.reset(seed=seed + k)[0])
    rng = np.random.default_rng(seed)
    ret = np.zeros(n)
    length = np.zeros(n, dtype=int)
    n_term = n_trunc = 0
    for _ in range(steps):
        a = rng.uniform(-1.2, 1.2, (n, 2)).astype(np.float32)
        obs, rew, done, infos = venv.step(a)
        for k, e in enumerate(envs):
            so, sr, ste, str_, si = e.step(a[k])
            ret[k] += sr
            length[k] += 1
            assert rew[k] == np.float32(sr) and done[k] == (ste or str_)
            assert infos[k]["cross_track_error"] == si["cross_track_error"]
            if done[k]:
                info = infos[k]
                assert np.array_equal(info["terminal_observation"], so)
                assert info["TimeLimit.truncated"] == (str_ and not ste)
                assert info["lost"] == si["lost"]
                assert info["episode"]["r"] == ret[k] and info["episode"]["l"] == length[k]
                so, si = e.reset()
                assert venv.reset_infos[k]["heading_error"] == si["heading_error"]
                ret[k], length[k] = 0.0, 0
                n_term += ste
                n_trunc += str_ and not ste
            else:
                assert "TimeLimit.truncated" not in infos[k]
            assert np.array_equal(obs[k], so)
    return n_term, n_trunc


def test_sb3_terminal_observation_and_time_limit_truncated():
    n_term, n_trunc = _sb3_vs_singles(SHORT, seed=21, steps=250)
    assert n_term > 0 and n_trunc > 0  # lost vehicles (no TimeLimit) and time limits
    n_term, n_trunc = _sb3_vs_singles(TINY, seed=3, steps=150)
    assert n_term > 0 and n_trunc == 0  # reached the end of the pipeline: not a time limit


def test_sb3_attributes_methods_and_wrappers():
    venv = make_sb3_vec_env(3, episode_length_s=5.0, info_keys=("speed", "lost"))
    assert venv.get_attr("render_mode") == [None] * 3
    assert venv.get_attr("max_steps", indices=[0, 2]) == [50, 50]  # from the task
    assert venv.env_is_wrapped(Monitor) == [True] * 3
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit, indices=1) == [False]
    venv.set_attr("foo", 1)
    assert venv.get_attr("foo") == [1, 1, 1]
    with pytest.raises(ValueError, match="all"):
        venv.set_attr("foo", 2, indices=[0])
    venv.reset()
    states = venv.env_method("state")
    assert len(states) == 3 and states[0].shape == (3, venv.task.state_dim)
    _, _, _, infos = venv.step(np.zeros((3, 2)))
    assert set(infos[0]) == {"speed", "lost"} and infos[0]["lost"] is False
    with pytest.raises(ValueError, match="available"):
        make_sb3_vec_env(2, info_keys=("nope",)).reset()
    with pytest.warns(UserWarning, match="Monitor"):  # episode stats are built in already
        mon = VecMonitor(make_sb3_vec_env(2, episode_length_s=0.5))
    mon.reset()
    for _ in range(5):
        *_, infos = mon.step(np.zeros((2, 2)))
    assert infos[0]["episode"]["l"] == 5


def test_sb3_ppo_learns_a_few_steps():
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a tiny net: threads only add overhead
    try:
        _ppo_run()
    finally:
        torch.set_num_threads(threads)


def _ppo_run():
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env(4, episode_length_s=20.0)
    venv.seed(0)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=256,
        batch_size=256,
        n_epochs=2,
        policy_kwargs=dict(net_arch=[16]),
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    assert len(model.ep_info_buffer) > 0  # episode stats without a VecMonitor


@pytest.mark.parametrize("kind", ["single", "formation"])
def test_reset_rows_reusing_the_buffers_gives_the_same_values(kind) -> None:
    """``reset_rows(..., reuse_buffers=True)`` (the vector envs' auto-reset) writes the reset
    envs' observables into the current buffer in place, the same values as the default (a
    copy), and the next steps agree bit for bit; the default leaves the infos handed out by
    the last step unchanged."""
    from auv_envs.tasks.formation import FormationTask
    from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions
    from auv_envs.tasks.pipeline_following import PipelineFollowingTask

    def make():
        if kind == "single":
            return PipelineFollowingTask(PipelineFollowingOptions.from_kwargs(), num_envs=6)
        return FormationTask(FormationOptions.from_kwargs(), num_envs=6)

    tasks = [make(), make()]
    rng = np.random.default_rng(4)
    for t in tasks:
        t.reset(seeds=np.arange(6))
    if not tasks[0].compiled_rewards:
        pytest.skip("needs numba")
    mask = np.array([True, False, False, True, False, True])
    for k in range(4):
        a = rng.uniform(-1, 1, tasks[0]._action_shape)
        outs = [t.step(a) for t in tasks]
        held = outs[0][4]["cross_track_error"].copy()
        buf = tasks[1].sim._obs_buffer
        r0 = tasks[0].reset_rows(np.arange(3) + 10 * k, mask)
        r1 = tasks[1].reset_rows(np.arange(3) + 10 * k, mask, reuse_buffers=True)
        assert tasks[1].sim._obs_buffer is buf and tasks[0].sim._obs_buffer is not buf
        np.testing.assert_array_equal(outs[0][4]["cross_track_error"], held)  # untouched
        np.testing.assert_array_equal(r0[0], r1[0])
        for key in ("cross_track_error", "speed", "lost"):
            np.testing.assert_array_equal(r0[1][key], r1[1][key])
        np.testing.assert_array_equal(tasks[0].sim._obs_buffer, tasks[1].sim._obs_buffer)
        for x, y in zip(outs[0][:4], outs[1][:4], strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kind", ["single", "formation"])
def test_reset_rows_reusing_the_last_arrays_gives_the_same_values(kind) -> None:
    """``reset_rows(..., reuse_buffers=True)`` writes the reset envs' ``last_delta_s`` and
    ``last_slot_xyz`` in place, and with ``reuse_terms=True`` their reward terms into
    ``last_terms`` in place: the same values as the copies of the default, the next steps bit
    for bit; without ``reuse_terms`` the reward terms handed out by the last step stay."""
    from auv_envs.tasks.formation import FormationTask
    from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions
    from auv_envs.tasks.pipeline_following import PipelineFollowingTask

    def make():
        if kind == "single":
            return PipelineFollowingTask(PipelineFollowingOptions.from_kwargs(), num_envs=6)
        return FormationTask(FormationOptions.from_kwargs(), num_envs=6)

    tasks = [make(), make(), make()]
    rng = np.random.default_rng(5)
    for t in tasks:
        t.reset(seeds=np.arange(6))
    if not tasks[0].compiled_rewards:
        pytest.skip("needs numba")
    mask = np.array([False, True, False, True, True, False])
    for k in range(4):
        a = rng.uniform(-1, 1, tasks[0]._action_shape)
        outs = [t.step(a) for t in tasks]
        terms = {n: v.copy() for n, v in outs[1][4]["reward_terms"].items()}
        held = [(t.last_delta_s, t.last_slot_xyz, t.last_terms) for t in tasks]
        seeds = np.arange(3) + 20 * k
        r0 = tasks[0].reset_rows(seeds, mask)
        r1 = tasks[1].reset_rows(seeds, mask, reuse_buffers=True)
        r2 = tasks[2].reset_rows(seeds, mask, reuse_buffers=True, reuse_terms=True)
        assert all(x is not y for x, y in zip(held[0], (tasks[0].last_delta_s,
                   tasks[0].last_slot_xyz, tasks[0].last_terms), strict=True))  # fmt: skip
        assert tasks[1].last_delta_s is held[1][0] and tasks[1].last_slot_xyz is held[1][1]
        assert tasks[1].last_terms is not held[1][2]
        for n, v in terms.items():  # reward terms of the last step: untouched
            np.testing.assert_array_equal(outs[1][4]["reward_terms"][n], v)
        assert tasks[2].last_terms is held[2][2] and tasks[2].last_delta_s is held[2][0]
        for r in (r1, r2):
            np.testing.assert_array_equal(r0[0], r[0])
            for key in ("formation_error", "slot_distance", "lost"):
                np.testing.assert_array_equal(r0[1][key], r[1][key])
        for t in tasks[1:]:
            for name in ("last_delta_s", "last_slot_xyz", "last_terms"):
                np.testing.assert_array_equal(getattr(tasks[0], name), getattr(t, name))
        for x, y, z in zip(outs[0][:4], outs[1][:4], outs[2][:4], strict=True):
            np.testing.assert_array_equal(x, y)
            np.testing.assert_array_equal(x, z)


def test_put_rows_and_select_rows_by_indices_equal_the_masked_forms() -> None:
    """The flat-info row helpers write / keep the rows by their indices: the values of the
    masked assignment and of ``np.where(mask, v, 0)``, NaN, -0.0 and bools included."""
    from auv_envs.vector.gym_vector import put_rows, select_rows

    rng = np.random.default_rng(9)
    n = 300
    src = {"a": rng.normal(size=n), "b": rng.random(n) < 0.5, "c": np.full(n, -0.0)}
    src["a"][::7] = np.nan
    mask = rng.random(n) < 0.1
    got = select_rows(src, mask)
    for k, v in src.items():
        want = np.where(mask, v, v.dtype.type(0))
        assert got[k].dtype == want.dtype and got[k].tobytes() == want.tobytes()
        assert got[k] is not v
    rows = {k: v[mask][::-1].copy() for k, v in src.items()}
    a = {k: v.copy() for k, v in src.items()}
    b = {k: v.copy() for k, v in src.items()}
    put_rows(a, rows, mask)
    put_rows(b, rows, np.flatnonzero(mask))
    for k, v in src.items():
        want = v.copy()
        want[mask] = rows[k]
        assert a[k].tobytes() == want.tobytes() and b[k].tobytes() == want.tobytes()


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_returned_arrays_are_not_overwritten_by_later_steps(mode) -> None:
    """Every array a step returns (obs, rewards, flags, infos, final infos) keeps its values
    through the next steps and their auto-resets."""
    venv = make_vec(n=3, autoreset_mode=mode, episode_length_s=0.5)
    venv.reset(seed=[1, 2, 3])
    rng = np.random.default_rng(2)
    held = []
    for _ in range(12):
        out = venv.step(rng.uniform(-1, 1, (3, 2)))
        arrays = list(out[:4]) + [v for v in out[4].values() if isinstance(v, np.ndarray)]
        arrays += [v for v in out[4].get("final_info", {}).values() if isinstance(v, np.ndarray)]
        held.append([(x, x.copy()) for x in arrays if x.dtype != object])
    if mode is AutoresetMode.SAME_STEP:
        assert len(held[4]) > len(held[0])  # final infos were returned
    for step in held:
        for x, kept in step:
            assert x.tobytes() == kept.tobytes()
