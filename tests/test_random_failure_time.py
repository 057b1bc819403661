"""``leader_failure_time=[lo, hi]``: each episode's leader failure time drawn at reset.

Drawn uniformly in ``[lo, hi]`` from the env's own stream (after the mission profile), so an
episode is a function of its seed and a batch reproduces the single envs; the leader fails at
the first step that starts at or after it, as with a fixed time. The fused and NumPy paths are
compared in ``tests/test_fused_step.py``."""

from __future__ import annotations

import numpy as np
import pytest

from auv_envs import formation_v0
from auv_envs.core.validation import OptionTypeError
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions

N = 64
RANGE = dict(leader_failure_time=[1.0, 4.0], leader_timeout_s=2.0, max_cycles=60)


def _task(n=N, **kw):
    return FormationTask(FormationOptions.from_kwargs(**kw), num_envs=n)


def test_draws_a_time_per_episode_in_the_range():
    task = _task(**RANGE)
    task.reset(seeds=np.arange(N))
    t = task.leader_failure_time_s
    assert t.shape == (N,) and np.all((t >= 1.0) & (t <= 4.0))
    assert np.unique(t).size == N and t.min() < 1.5 and t.max() > 3.5  # spread over the range
    task.reset(seeds=np.arange(N) + N)  # a new episode draws anew
    assert not np.any(task.leader_failure_time_s == t)
    mask = np.zeros(N, dtype=bool)
    mask[:5] = True
    before = task.leader_failure_time_s
    task.reset_rows(np.arange(5) + 999, mask)  # an auto-reset redraws only its rows
    after = task.leader_failure_time_s
    assert np.all(after[:5] != before[:5]) and np.array_equal(after[5:], before[5:])


def test_same_seed_same_time_and_batch_equals_single_envs():
    a, b = _task(**RANGE), _task(n=1, **RANGE)
    a.reset(seeds=np.arange(N) * 3)
    again = _task(**RANGE)
    again.reset(seeds=np.arange(N) * 3)
    np.testing.assert_array_equal(a.leader_failure_time_s, again.leader_failure_time_s)
    for e in (0, 17, 63):
        b.reset(seeds=np.array([3 * e]))
        assert b.leader_failure_time_s[0] == a.leader_failure_time_s[e]


def test_the_leader_fails_at_its_drawn_time():
    task = _task(n=8, **RANGE)
    task.reset(seeds=np.arange(8))
    t_fail = task.leader_failure_time_s
    dt = task.dt_s
    first = np.full(8, np.nan)
    for k in range(50):
        _, _, _, _, infos = task.step(np.zeros((8, task.n_agents, task.act_dim)))
        now = infos["failed"][:, 0] & np.isnan(first)
        first[now] = k * dt  # the start of the step in which it failed
    # the first step that starts at or after the drawn time
    np.testing.assert_allclose(first, np.ceil(t_fail / dt - 1e-9) * dt, atol=1e-9)


def test_a_fixed_time_draws_nothing_and_is_every_envs_time():
    fixed, none = _task(leader_failure_time=2.0), _task()
    fixed.reset(seeds=np.arange(N))
    none.reset(seeds=np.arange(N))
    np.testing.assert_array_equal(fixed.sim.rng.counters, none.sim.rng.counters)
    np.testing.assert_array_equal(fixed.leader_failure_time_s, 2.0)
    assert none.leader_failure_time_s is None
    ranged = _task(leader_failure_time=[2.0, 2.0])  # a one-point range: the same time
    ranged.reset(seeds=np.arange(N))
    np.testing.assert_array_equal(ranged.leader_failure_time_s, 2.0)
    np.testing.assert_array_equal(ranged.sim.rng.counters, none.sim.rng.counters + 1)


def test_drawn_after_the_mission_profile():
    """The mission profile's draws are those of a run without the failure range."""
    stops = {"inspection_stops": {"per_100m": 5, "duration_s": [1, 3]}}
    with_range, without = _task(**stops, **RANGE), _task(**stops)
    with_range.reset(seeds=np.arange(N))
    without.reset(seeds=np.arange(N))
    np.testing.assert_array_equal(with_range.leader_speed_now(), without.leader_speed_now())
    for k in range(5):
        t = np.full(N, 10.0 * k)
        np.testing.assert_array_equal(with_range.mission.speed_at(t), without.mission.speed_at(t))


def test_through_the_pettingzoo_env():
    env = formation_v0.parallel_env(pipeline="straight", leader_failure_time=[0.5, 1.0],
                                    leader_timeout_s=2.0)  # fmt: skip
    env.reset(seed=4)
    t = env.unwrapped.task.leader_failure_time_s[0]
    assert 0.5 <= t <= 1.0
    a = {name: np.zeros(env.action_space(name).shape, np.float32) for name in env.agents}
    for _ in range(12):
        _, _, _, _, infos = env.step(a)
    assert infos["leader_0"]["failed"]


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ([3.0, 1.0], ValueError, r"lo <= hi"),
        ([0.0, 400.0], ValueError, r"leader_failure_time\[1\] must be in \[0.0, 300.0\] s"),
        ([-1.0, 2.0], ValueError, r"leader_failure_time\[0\] must be in"),
        ([1.0, 2.0, 3.0], OptionTypeError, r"leader_failure_time must be None, a time"),
        ([1.0, "2"], OptionTypeError, r"leader_failure_time\[1\]"),
        ({"lo": 1.0}, OptionTypeError, r"leader_failure_time"),
    ],
)
def test_bad_ranges_are_refused(value, error, match):
    with pytest.raises(error, match=match):
        FormationOptions.from_kwargs(leader_failure_time=value)


def test_range_is_kept_as_a_tuple_and_checked_against_the_episode():
    opts = FormationOptions.from_kwargs(leader_failure_time=np.array([1, 5]))
    assert opts.leader_failure_time == (1.0, 5.0) == opts.leader_failure_range_s
    assert FormationOptions.from_kwargs(leader_failure_time=5).leader_failure_range_s is None
    with pytest.raises(ValueError, match="episode_length_s"):
        FormationOptions.from_kwargs(leader_failure_time=[1.0, 20.0], max_cycles=100)  # 10 s
