"""The envs' per-agent infos and action intake against their specification, value by value.

``formation_v0.parallel_env`` and ``PipelineFollowing-v0`` build each agent's flat info dict from
the task's batched infos (``auv_envs.envs._common.infos_per_agent``); here every key, its order,
its type and its value (bit for bit) are rebuilt independently from the batched infos the task
returned, over whole episodes that end (coverage values), with a leader failure (``leader_agent``
changes) and a lossy channel. Actions of any real dtype, layout or container give the same step
as float64 arrays.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import auv_envs  # noqa: F401
from auv_envs import formation_v0
from auv_envs.tasks.coverage import SUMMARY_KEYS

FLAGS = ("lost", "grounded", "collision", "is_leader", "failed")


def _expected(batched: dict, term_names, single: bool, leader=None) -> list[dict]:
    """Each agent's info dict of env 0 as documented: the float infos in the task's order, the
    reward terms, the coverage (0 unless the episode ended; NaN as 0), the flags, then
    ``leader_agent``."""
    skip = {"reward", "reward_terms", "coverage", "reached_end"}
    if single:
        skip |= {"formation_error", "slot_distance"}
    keys = [k for k, v in batched.items() if k not in skip and np.ndim(v) == 2]
    V = batched["lost"].shape[1]
    cov = batched.get("coverage")
    out = []
    for v in range(V):
        row = {k: np.float64(batched[k][0, v]) for k in keys if k not in FLAGS}
        for name in term_names:
            row["reward_term_" + name] = np.float64(batched["reward_terms"][name][0, v])
        for k in SUMMARY_KEYS:
            x = 0.0 if cov is None else float(cov[k][0])
            row["coverage_" + k] = np.float64(0.0 if np.isnan(x) else x)
        row.update({k: np.bool_(batched[k][0, v]) for k in keys if k in FLAGS})
        if leader is not None:
            row["leader_agent"] = np.int64(leader)
        out.append(row)
    return out


def _same(got: dict, want: dict) -> None:
    assert list(got) == list(want)
    for k, w in want.items():
        g = got[k]
        assert type(g) is type(w), (k, type(g), type(w))
        assert g.tobytes() == w.tobytes(), (k, g, w)


def _recording(task) -> list:
    """Wrap ``task.step`` / ``task.reset`` to keep the batched infos they return."""
    seen = []
    step, reset = task.step, task.reset

    def rec_step(*a, **k):
        out = step(*a, **k)
        infos = out[4]
        if "reward_terms" not in infos:  # (reward_term_infos off) the terms the task keeps
            names, terms = task.term_names, task.last_terms
            infos = dict(infos, reward_terms={n: terms[..., j] for j, n in enumerate(names)})
        seen.append(infos)
        return out

    def rec_reset(*a, **k):
        out = reset(*a, **k)
        seen.append(out[1])
        return out

    task.step, task.reset = rec_step, rec_reset
    return seen


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(episode_length_s=6.0),
        dict(episode_length_s=8.0, leader_failure_time=1.0, leader_timeout_s=3.0),
        dict(episode_length_s=6.0, channel="micromodem"),
        dict(max_cycles=40, channel={"loss_model": "gilbert_elliott"}, obs_dtype="float32"),
    ],
)
def test_parallel_env_infos_follow_the_task(kwargs):
    env = formation_v0.parallel_env(**kwargs)
    seen = _recording(env.task)
    rng = np.random.default_rng(0)
    _, infos = env.reset(seed=1)
    names = env.possible_agents
    history, ended, leaders = [], 0, set()
    for _ in range(200):
        want = _expected(seen[-1], env.task.term_names, False, env.task.leader[0])
        for a, w in zip(names, want, strict=True):
            _same(infos[a], w)
        history.append((infos, copy.deepcopy(infos)))
        leaders.add(int(infos[names[0]]["leader_agent"]))
        acts = {a: rng.uniform(-1.2, 1.2, env.action_space(a).shape) for a in env.agents}
        _, _, term, trunc, infos = env.step(acts)
        if not env.agents:
            ended += 1
            assert infos[names[0]]["coverage_inspected_m"] > 0.0
            want = _expected(seen[-1], env.task.term_names, False, env.task.leader[0])
            for a, w in zip(names, want, strict=True):
                _same(infos[a], w)
            _, infos = env.reset()
    assert ended >= 1
    if "leader_failure_time" in kwargs:
        assert leaders == {0, 1}  # the takeover shows in leader_agent
    # the dicts handed out earlier were never changed by later steps
    for given, snapshot in history:
        for a in names:
            _same(given[a], snapshot[a])


def test_gym_env_infos_follow_the_task():
    env = gym.make("auv_envs/PipelineFollowing-v0", max_cycles=30).unwrapped
    seen = _recording(env.task)
    _, info = env.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(70):
        _same(info, _expected(seen[-1], env.task.term_names, True)[0])
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        if term or trunc:
            _same(info, _expected(seen[-1], env.task.term_names, True)[0])
            assert info["coverage_inspected_m"] > 0.0
            _, info = env.reset()


def test_actions_of_any_real_dtype_and_layout_step_alike():
    """Float arrays (any precision, strided), integer and bool arrays and nested lists give
    the step of their float64 values; bad shapes are named by agent as before."""
    ref = formation_v0.parallel_env(max_cycles=20)
    ref.reset(seed=3)
    names = ref.possible_agents
    base = np.array([[0.25, -0.5, 1.0], [1.5, 0.125, -1.0], [-2.0, 0.75, 0.5]])
    variants = [
        {a: base[i] for i, a in enumerate(names)},
        {a: base[i].astype(np.float32) for i, a in enumerate(names)},
        {a: base[i].astype(np.float16) for i, a in enumerate(names)},
        {a: base[i].astype(np.longdouble) for i, a in enumerate(names)},
        {a: np.repeat(base[i], 2)[::2] for i, a in enumerate(names)},  # strided views
        {a: base[i].tolist() for i, a in enumerate(names)},
        {a: (base[i] > 0).astype(int) for i, a in enumerate(names)},
        {a: base[i] > 0 for i, a in enumerate(names)},
    ]
    for acts in variants:
        as64 = {a: np.asarray(x).astype(np.float64) for a, x in acts.items()}
        e1 = formation_v0.parallel_env(max_cycles=20)
        e2 = formation_v0.parallel_env(max_cycles=20)
        e1.reset(seed=3)
        e2.reset(seed=3)
        for _ in range(3):
            o1, r1, *_ = e1.step(acts)
            o2, r2, *_ = e2.step(as64)
            assert all(o1[a].tobytes() == o2[a].tobytes() for a in names)
            assert r1 == r2
    env = formation_v0.parallel_env(max_cycles=20)
    env.reset(seed=3)
    for bad in (np.zeros(2, np.float32), np.zeros((1, 3)), np.float64(0.5)):
        with pytest.raises(ValueError, match="action of 'follower_1' must have shape"):
            env.step({a: base[i] if a != "follower_1" else bad for i, a in enumerate(names)})
    nan = np.array([0.0, np.nan, 0.0], dtype=np.float32)
    with pytest.raises(ValueError, match="non-finite.*follower_2"):
        env.step({a: base[i] if a != "follower_2" else nan for i, a in enumerate(names)})


@pytest.mark.parametrize("fused", [True, False])
def test_reward_term_infos_off_leaves_out_only_the_term_views(fused):
    """A task's ``reward_term_infos`` off (as the parallel env sets it): the step's infos are
    the same keys, order and values without ``"reward_terms"``; the terms stay in
    ``task.last_terms``. On the fused and the stage-by-stage step alike."""
    from auv_envs.tasks.formation import FormationTask
    from auv_envs.tasks.options import FormationOptions

    assert formation_v0.parallel_env().task.reward_term_infos is False
    assert gym.make("auv_envs/PipelineFollowing-v0").unwrapped.task.reward_term_infos is False
    runs = []
    for on in (True, False):
        task = FormationTask(FormationOptions.from_kwargs(max_cycles=30), num_envs=2)
        task.use_fused_step, task.reward_term_infos = fused, on
        task.reset(seeds=np.arange(2))
        rng = np.random.default_rng(2)
        runs.append([(task.step(rng.uniform(-1.2, 1.2, task._action_shape))[4],
                      task.last_terms) for _ in range(40)])  # fmt: skip
    for (full, t_on), (lean, t_off) in zip(*runs, strict=True):
        assert "reward_terms" in full and "reward_terms" not in lean
        assert list(lean) == [k for k in full if k != "reward_terms"]
        for k, v in lean.items():
            if isinstance(v, dict):
                for q in v:
                    assert v[q].tobytes() == full[k][q].tobytes()
            else:
                assert v.dtype == full[k].dtype and v.tobytes() == full[k].tobytes(), k
        assert t_on.tobytes() == t_off.tobytes()
        for j, term in enumerate(full["reward_terms"].values()):
            assert term.tobytes() == t_off[..., j].tobytes()


@pytest.mark.parametrize(
    "make",
    [
        lambda: formation_v0.parallel_env(episode_length_s=6.0),
        lambda: formation_v0.parallel_env(
            episode_length_s=8.0, leader_failure_time=1.0, leader_timeout_s=3.0
        ),
        lambda: gym.make("auv_envs/PipelineFollowing-v0", max_cycles=30).unwrapped,
    ],
    ids=["formation", "leader_failure", "single"],
)
def test_info_block_is_the_infos_and_gives_the_same_agent_infos(make):
    """The fused serial step writes the per-agent infos into one block (``task.last_info_block``)
    whose columns the batched infos view; the adapters' per-agent dicts read from it equal,
    key for key, type for type and bit for bit, those put together from the infos' arrays."""
    from auv_envs.envs._common import infos_per_agent

    env = make()
    task = env.task
    seen, step = [], task.step

    def rec_step(*a, **k):
        out = step(*a, **k)
        seen.append(out[4])
        return out

    task.step = rec_step
    names = list(getattr(env, "possible_agents", task.agent_names))
    idx = tuple(range(len(names)))
    env.reset(seed=3)
    rng = np.random.default_rng(4)
    ended = steps = 0
    while ended < 2 and steps < 400:
        if hasattr(env, "possible_agents"):
            acts = {a: rng.uniform(-1.2, 1.2, env.action_space(a).shape) for a in env.agents}
            done = not env.step(acts) or not env.agents
        else:
            out = env.step(rng.uniform(-1, 1, env.action_space.shape))
            done = out[2] or out[3]
        steps += 1
        infos, block = seen[-1], task.last_info_block
        assert block is not None and block.infos is infos
        for k in block.float_keys:
            assert np.shares_memory(infos[k], block.floats), k
        for k in block.flag_keys:
            assert np.shares_memory(infos[k], block.flags), k
        extra = {"leader_agent": np.int64(task.leader[0])} if len(names) > 1 else None
        args = (infos, task.term_names, task.last_terms, names, idx)
        fast = infos_per_agent(*args, extra=extra, block=block)
        slow = infos_per_agent(*args, extra=extra)
        for a in names:
            _same(fast[a], slow[a])
        if done:
            ended += 1
            assert fast[names[0]]["coverage_inspected_m"] > 0.0
            env.reset()
    assert ended == 2
