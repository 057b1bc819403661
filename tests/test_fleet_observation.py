"""``observed_senders="leader"`` and ``"lead"``: shared observations whose size does not grow
with the fleet.

With ``"leader"`` the shared part holds the leader's message block and the own lane only; with
``"lead"`` the block of the vehicle the follower coordinates with by the takeover rule, its
index, the relative lane and a flag for leading itself. One follower policy flies fleets of 2,
4 and 6 followers; the NumPy reference, the compiled builder and the fused step give them bit for
bit; the analytic law reads them as it reads the default layout (with ``"lead"`` also through a
leader failure)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_same

import auv_envs  # noqa: F401
from agents import AnalyticPolicy
from auv_envs import formation_v0
from auv_envs.core.message_age import AGE_BOUND, AGE_SCALE
from auv_envs.core.messages import predicted_s1
from auv_envs.tasks import kernels as tk
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.fused import FusedStep
from auv_envs.tasks.observations import LEAD_BLOCK, LEADER_LANE_SCALE_M
from auv_envs.tasks.options import FormationFollowerOptions, FormationOptions

SHARED = ("msg_0", "age_0", "never_0", "lane_d", "lane_l0")


def _task(n_followers: int, n_envs: int = 3, **kw) -> FormationTask:
    kw.setdefault("max_cycles", 70)
    opts = FormationOptions.from_kwargs(
        n_followers=n_followers, position_noise_m=1.0, heading_noise_rad=0.2, **kw
    )
    return FormationTask(opts, n_envs)


@pytest.mark.parametrize(("mode", "shared"), [("leader", SHARED), ("lead", LEAD_BLOCK)])
def test_observation_size_does_not_depend_on_the_fleet(mode, shared):
    dims, bounds = set(), set()
    for n in (2, 4, 6):
        lay = _task(n, 1, observed_senders=mode, fine_error_scale_m=0.5).layout
        assert lay.names[lay.shared_start : lay.shared_start + len(shared)] == shared
        assert lay.n_message_slots == 1 and lay.lane_scale_m == LEADER_LANE_SCALE_M
        dims.add(lay.dim)
        bounds.add((tuple(lay.low), tuple(lay.high)))
    assert len(dims) == 1 and len(bounds) == 1
    # the default keeps one block per other vehicle: it grows with the fleet
    assert len({_task(n, 1).layout.dim for n in (2, 4, 6)}) == 3


@pytest.mark.parametrize("make", [
    lambda: FormationOptions.from_kwargs(observed_senders="nearest"),
    lambda: FormationFollowerOptions.from_kwargs(observed_senders=1),
    lambda: formation_v0.parallel_env(observed_senders="Leader"),
    lambda: gym.make("auv_envs/FormationFollower-v0", observed_senders="neighbours"),
])  # fmt: skip
def test_bad_value_is_named(make):
    words = r"observed_senders must be (one of \('all', 'leader', 'lead'\)|a string)"
    with pytest.raises(ValueError, match=words):
        make()


def _fly(task: FormationTask, steps: int, seed: int = 3):
    """Per step copies of (obs, rewards, terminated, truncated, infos) under random actions,
    ended episodes reset (the same draws for every task of the same fleet)."""
    rng = np.random.default_rng(seed)
    E = task.num_envs
    out = [task.reset(seeds=np.arange(E))[0].copy()]
    for k in range(steps):
        a = rng.uniform(-1.2, 1.2, (E, task.n_agents, task.act_dim))
        step = task.step(a)
        out.append(tuple(_copy(x) for x in step))
        done = step[2] | step[3]
        if done.any():
            task.reset_rows(1000 + k + np.arange(int(done.sum())), done)
    return out


def _copy(x):
    if isinstance(x, dict):
        return {k: _copy(v) for k, v in x.items()}
    return np.array(x, copy=True)


CASES = [
    {"n_followers": 2},
    {"n_followers": 4, "channel": "nanomodem", "transmit_gate": True, "fine_error_scale_m": 0.5},
    {"n_followers": 6, "channel": {"preset": "nanomodem", "timestamped": True}},
    {"n_followers": 2, "message_mode": "learned", "broadcast_period_s": 1.0},
    {"n_followers": 4, "leader_failure_time": 1.0, "leader_timeout_s": 2.0},
]
#: "lead" besides: followers that transmit at random (gates), so that blocks of followers, lost
#: and found again, are chosen; a rate message's extra block
LEAD_CASES = [
    {"n_followers": 4, "transmit_gate": True, "leader_failure_time": 1.0,
     "leader_timeout_s": 2.0, "fine_error_scale_m": 0.5},
    {"n_followers": 6, "leader_failure_time": 1.0, "leader_timeout_s": 3.0,
     "leader_failure_mode": "silent", "channel": "nanomodem", "transmit_gate": True},
    {"n_followers": 4, "message_mode": "arc_length_rate", "transmit_gate": True,
     "leader_failure_time": 1.0, "leader_timeout_s": 2.0, "fine_error_scale_m": 0.5},
]  # fmt: skip


@pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize(
    ("mode", "kw"), [("leader", c) for c in CASES] + [("lead", c) for c in CASES[1:2] + LEAD_CASES]
)
def test_numpy_compiled_and_fused_paths_agree_bit_for_bit(mode, kw):
    kw = {**kw, "observed_senders": mode}
    n = kw.pop("n_followers")
    fused = _task(n, **kw)
    staged = _task(n, **kw)
    staged.use_fused_step = False
    ref = _task(n, backend="numpy", **kw)
    ref.use_fused_step = False
    ref.sim.channel.use_kernel = False
    runs = [_fly(t, 120) for t in (fused, staged, ref)]
    fusable = kw.get("message_mode", "arc_length") != "arc_length_rate"  # one value a packet
    assert isinstance(fused._fused, FusedStep) == fusable and staged._fused is None
    assert ref.sim.backend == "numpy" and not ref.layout._use_kernel
    assert any(bool(s[2].any() or s[3].any()) for s in runs[2][1:]), "no episode ended"
    for other in runs[:2]:
        for k, (x, y) in enumerate(zip(other, runs[2], strict=True)):
            for i, (u, w) in enumerate(zip(x, y, strict=True) if k else [(x, y)]):
                assert_same(u, w, f"step {k} item {i}")


def test_leader_block_is_the_default_layouts_first_block():
    """Observations only: the same episode under both layouts; the leader-only block equals the
    default layout's block from the leader (slot 0), the lanes are rescaled, and the leader's
    own row says it never heard from itself."""
    kw = {"channel": {"timestamped": True}, "fine_error_scale_m": 0.5}
    full, lead = _task(4, **kw), _task(4, observed_senders="leader", **kw)
    a_runs, b_runs = _fly(full, 60), _fly(lead, 60)
    fl, ll = full.layout, lead.layout
    f0, l0 = fl.shared_start, ll.shared_start
    heard, fresh = 0, True  # fresh: no episode has ended yet (time = k dt everywhere)
    for k, (a, b) in enumerate(zip(a_runs, b_runs, strict=True)):
        oa, ob = (a, b) if k == 0 else (a[0], b[0])
        np.testing.assert_array_equal(oa[..., :f0], ob[..., :l0])  # the own part
        np.testing.assert_array_equal(oa[..., fl._fine_start :], ob[..., ll._fine_start :])
        np.testing.assert_array_equal(oa[:, 1:, f0 : f0 + 3], ob[:, 1:, l0 : l0 + 3])
        lane = oa[..., f0 + 3 * fl.n_message_slots :][..., :2] * fl.lane_scale_m
        np.testing.assert_array_equal(lane, ob[..., l0 + 3 : l0 + 5] * ll.lane_scale_m)
        np.testing.assert_array_equal(ob[:, 0, l0], 0.0)  # the leader hears nothing of itself
        np.testing.assert_array_equal(ob[:, 0, l0 + 2], 1.0)
        heard += int((ob[:, 1:, l0 + 2] == 0.0).sum())
        if fresh:  # the leader's own age: the time since the start
            t = k * lead.sim.config.dt_s
            np.testing.assert_allclose(ob[:, 0, l0 + 1], t / AGE_SCALE, rtol=1e-12)
        fresh = fresh and (k == 0 or not (b[2].any() or b[3].any()))
    assert heard > 0, "nothing was ever received"
    with pytest.raises(ValueError, match="holds no message from vehicle 1"):
        ll.message_slot(2, 1)
    assert ll.message_slot(3, 0) == l0 and fl.message_slot(3, 0) == f0


@pytest.mark.parametrize("n_followers", [2, 6])
def test_analytic_law_flies_the_same_episode_from_either_layout(n_followers):
    """The analytic law coordinates with the leader's block in both layouts: without a leader
    failure its actions, and so the episodes, are the same."""
    kw = {"channel": "nanomodem", "max_cycles": 150}
    tasks = [_task(n_followers, 2, **kw), _task(n_followers, 2, observed_senders="leader", **kw)]
    pols = [AnalyticPolicy(t, variant="feedforward") for t in tasks]
    obs = [t.reset(seeds=[5, 6])[0] for t in tasks]
    for _ in range(150):
        acts = [p.act(o) for p, o in zip(pols, obs, strict=True)]
        np.testing.assert_array_equal(acts[0], acts[1])
        steps = [t.step(a) for t, a in zip(tasks, acts, strict=True)]
        obs = [s[0] for s in steps]
        np.testing.assert_array_equal(steps[0][1], steps[1][1])
        if steps[0][2].any() or steps[0][3].any():
            break
    np.testing.assert_array_equal(tasks[0].sim.state, tasks[1].sim.state)


def test_follower_env_takes_the_option():
    shapes = set()
    for n in (2, 4, 6):
        env = gym.make("auv_envs/FormationFollower-v0", n_followers=n, observed_senders="leader")
        obs, _ = env.reset(seed=0)
        shapes.add(obs.shape)
        assert env.observation_space.contains(obs)
        env.close()
    assert len(shapes) == 1


@pytest.mark.parametrize("n_followers", [2, 4])
def test_leader_only_observation_with_a_rate_message(n_followers):
    """observed_senders="leader" with a two-value message: one extra block (the leader's rate),
    whatever the fleet; it holds the rate the leader sent."""
    from auv_envs.tasks import FormationTask
    from auv_envs.tasks.options import FormationOptions

    opts = FormationOptions.from_kwargs(
        n_followers=n_followers, observed_senders="leader", message_mode="arc_length_rate",
        episode_length_s=5.0,
    )  # fmt: skip
    task = FormationTask(opts, num_envs=2)
    lay = task.layout
    plain = FormationTask(
        FormationOptions.from_kwargs(
            n_followers=n_followers, observed_senders="leader", episode_length_s=5.0
        ),
        num_envs=2,
    )
    assert lay.dim == plain.layout.dim + 1 and lay.n_message_slots == 1
    task.reset(seeds=np.array([3, 4]))
    act = np.zeros((2, task.n_agents, task.act_dim))
    act[..., task.action_map.gate_index] = 1.0  # every vehicle's gate open: the leader sends
    for _ in range(20):
        obs = task.step(act)[0]
    rate = obs[:, 1:, lay.extra_slot(0, 1)] * lay.scale[lay.extra_slot(0, 1)]
    assert np.all(np.isfinite(rate)) and np.all(np.abs(rate) > 0.0)


def _brute_force_lead(ref: np.ndarray, t: float, timeout: float) -> list[int]:
    """The takeover rule as stated, receiver by receiver (ref ``(S, R)``: the age reference of
    every link, -inf if never): the lowest-numbered vehicle below it whose observed age (the
    time since the start when never heard) is under the timeout, a never-heard follower
    counting as alive; else the receiver itself."""
    V = ref.shape[0]
    out = []
    for i in range(V):
        lead = i
        for k in range(i):
            never = ref[k, i] == -np.inf
            age = min(max(t - (0.0 if never else ref[k, i]), 0.0), AGE_BOUND * AGE_SCALE)
            if age < timeout or (never and k > 0):
                lead = k
                break
        out.append(lead)
    return out


@pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")
def test_lead_block_on_synthetic_channel_states():
    """Every pattern of heard, silent and never-heard senders: the NumPy reference and the
    compiled builder choose the rule's vehicle and write the same block."""
    task = _task(6, 64, observed_senders="lead", leader_timeout_s=10.0)
    task.reset(seeds=np.arange(64))
    sim, lay = task.sim, task.layout
    ch = sim.channel
    rng = np.random.default_rng(0)
    E, V = 64, 7
    t = rng.uniform(0.0, 90.0, E)
    t[:8] = 5.0  # before the timeout: a leader never heard is still alive
    age = rng.choice([0.3, 9.999, 10.0, 10.001, 30.0, 70.0], (E, V, V))
    ref = t[:, None, None] - age
    ref[rng.random((E, V, V)) < 0.3] = -np.inf
    ch.last_rx_time_s[...] = ref
    ch.last_value[...] = rng.uniform(-600.0, 600.0, (E, V, V))
    sim.time_s = t
    lane = np.broadcast_to(lay._lane, (E, V, 2))
    numpy_part = lay._shared_lead(sim, lane)
    out = np.full((E, V, lay._fine_start), np.nan)
    lay.write_lead(ref, ch.last_value, t, out)
    compiled = out[..., lay.shared_start :]
    assert_same(compiled, numpy_part, "lead block")
    lead = lay.lead_of(out)
    for e in range(E):
        assert lead[e].tolist() == _brute_force_lead(ref[e], t[e], 10.0), e
    assert set(np.unique(lead[:, 3:])) >= {0, 1, 2, 3}  # every kind of choice occurs
    i = np.arange(V)
    own = lead == i
    e_idx = np.arange(E)[:, None]
    heard = ~own & (ref[e_idx, lead, i] > -np.inf)
    blk = compiled
    np.testing.assert_array_equal(blk[..., 3], own)
    np.testing.assert_array_equal(blk[own][:, [0, 2]], np.tile([0.0, 1.0], (own.sum(), 1)))
    np.testing.assert_array_equal(
        blk[heard][:, 0], np.clip(ch.last_value[e_idx, lead, i][heard] / lay.arc_scale_m, -1, 1)
    )
    rel = (lay._lane[None, :, :] - lay._lane[lead]) * lay.lane_scale_m
    np.testing.assert_allclose(blk[..., 5:7] * lay.lane_scale_m, rel, atol=1e-12)


def test_lead_block_is_the_default_layouts_block_of_the_chosen_vehicle():
    """Observations only: the same episode (random gates: followers heard, then silent) under
    ``"all"`` and ``"lead"``. The chosen vehicle is the one the analytic law picks from the
    default layout; its block there is the lead block; the lead gap is measured to it."""
    kw = {"transmit_gate": True, "leader_failure_time": 1.0, "leader_timeout_s": 2.0,
          "fine_error_scale_m": 0.5, "max_cycles": 200}  # fmt: skip
    full, lead = _task(4, **kw), _task(4, observed_senders="lead", **kw)
    core = AnalyticPolicy(full, variant="feedforward").core
    a_runs, b_runs = _fly(full, 100), _fly(lead, 100)
    fl, ll = full.layout, lead.layout
    f0, l0 = fl.shared_start, ll.shared_start
    E, V = full.num_envs, full.n_agents
    who = np.tile(np.arange(V), E)
    chosen = set()
    for k, (a, b) in enumerate(zip(a_runs, b_runs, strict=True)):
        oa, ob = (a, b) if k == 0 else (a[0], b[0])
        np.testing.assert_array_equal(oa[..., :f0], ob[..., :l0])  # the own part
        np.testing.assert_array_equal(oa[..., fl._fine_start :][..., :3],
                                      ob[..., ll._fine_start :][..., :3])  # fmt: skip
        pick, *_ = core._leading_vehicle(oa.reshape(E * V, -1), who)
        pick = pick.reshape(E, V)
        np.testing.assert_array_equal(ll.lead_of(ob), pick)
        own = pick == np.arange(V)
        np.testing.assert_array_equal(ob[..., l0 + 3], own)
        for e in range(E):
            for i in range(V):
                j = pick[e, i]
                chosen.add((i, j))
                if j != i:  # slot j of receiver i > j holds sender j in the default layout
                    blk = oa[e, i, f0 + 3 * j : f0 + 3 * j + 3]
                    np.testing.assert_array_equal(ob[e, i, l0 : l0 + 3], blk)
        # the lead gap: to the chosen vehicle's message, dead-reckoned over its age
        value = ob[..., l0] * ll.arc_scale_m
        age = ob[..., l0 + 1] * AGE_SCALE
        s1 = predicted_s1(("s_1",), value, None, age, ll.leader_speed)
        l0m = lead.sim.along_track_offsets
        sigma = core.own_sigma(ob[..., ll.index["s"]].reshape(-1) * ll.arc_scale_m, who)
        g = s1 - (l0m[None, :] - l0m[pick]) - sigma.reshape(E, V)
        g = np.where(own | (ob[..., l0 + 2] > 0.5), 0.0, g)
        heard = ~own & (ob[..., l0 + 2] < 0.5) & (age < 16.0)
        np.testing.assert_allclose(np.tanh(g / 0.5)[heard], ob[..., -1][heard], atol=1e-6)
    assert {(2, 1), (3, 1), (1, 1), (2, 0)} <= chosen, chosen
    with pytest.raises(ValueError, match="lead_index says whose it is"):
        ll.message_slot(2, 1)


@pytest.mark.parametrize("n_followers", [2, 4])
def test_analytic_law_flies_the_same_leader_failure_from_the_lead_layout(n_followers):
    """The leader stops at 20 s; after the 10 s timeout follower 1 leads and the others follow
    it. From the ``"lead"`` layout the analytic law does exactly what it does from the default
    one (the same actions, so the same episode); from the leader-only one it does not (there
    every follower leads itself)."""
    kw = {"leader_failure_time": 20.0, "leader_failure_mode": "stop", "max_cycles": 450}
    modes = ("all", "lead", "leader")
    tasks = [_task(n_followers, 2, observed_senders=m, **kw) for m in modes]
    pols = [AnalyticPolicy(t, variant="feedforward") for t in tasks]
    obs = [t.reset(seeds=[5, 6])[0] for t in tasks]
    lay = tasks[1].layout
    differ, followed = False, False
    for _ in range(450):
        acts = [p.act(o) for p, o in zip(pols, obs, strict=True)]
        np.testing.assert_array_equal(acts[0], acts[1])
        differ = differ or not np.array_equal(acts[0], acts[2])
        steps = [t.step(a) for t, a in zip(tasks, acts, strict=True)]
        obs = [s[0] for s in steps]
        np.testing.assert_array_equal(steps[0][1], steps[1][1])
        followed = followed or bool((lay.lead_of(obs[1])[:, 2:] == 1).all())
        if steps[0][2].any() or steps[0][3].any():
            break
    np.testing.assert_array_equal(tasks[0].sim.state, tasks[1].sim.state)
    assert (tasks[0].leader == 1).all(), "no takeover"
    assert followed, "the followers never coordinated with follower 1"
    assert differ, "the leader-only layout flew the same"
