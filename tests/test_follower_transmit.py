"""The followers' transmit gates masked (``follower_transmit=False``): the followers put 0 bits
on the channel whatever their gate says, the action space keeps its shape, a follower that has
taken the lead after a leader failure transmits; the training configs' follower env kinds mask
them by default; the compiled and the NumPy paths agree."""

from __future__ import annotations

import numpy as np
import pytest

from auv_envs import formation_v0
from auv_envs.tasks import kernels as tk
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions
from baselines.env_factory import make_eval_task
from baselines.env_options import check_env_options


def _bits(task: FormationTask, steps: int, gate: float) -> np.ndarray:
    """Bits each vehicle sent over ``steps`` steps with every gate at ``gate`` (E, V)."""
    task.reset(seeds=np.arange(task.num_envs))
    a = np.zeros((task.num_envs, task.n_agents, task.act_dim))
    a[..., 0] = 0.0  # cruise
    a[..., task.action_map.gate_index] = gate
    total = np.zeros((task.num_envs, task.n_agents))
    for _ in range(steps):
        *_, infos = task.step(a)
        total += infos["bits_sent"]
    return total


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_masked_followers_put_no_bits_on_the_channel(backend):
    opened = FormationTask(FormationOptions.from_kwargs(backend=backend), num_envs=2)
    masked = FormationTask(
        FormationOptions.from_kwargs(backend=backend, follower_transmit=False), num_envs=2
    )
    assert masked.act_dim == opened.act_dim == 3  # speed, yaw rate, gate: the shape is kept
    free, held = _bits(opened, 30, 1.0), _bits(masked, 30, 1.0)
    assert (free[:, 1:] > 0).all()  # without the mask the followers' gates are obeyed
    assert (held[:, 1:] == 0).all()
    np.testing.assert_array_equal(held[:, 0], free[:, 0])  # the leader's gate still counts
    assert (_bits(masked, 10, -1.0)[:, 0] == 0).all()  # ... closed as well as open


def test_mask_in_the_pettingzoo_env():
    env = formation_v0.parallel_env(follower_transmit=False)
    assert env.action_space("follower_1").shape == (3,)
    env.reset(seed=0)
    sent = dict.fromkeys(env.possible_agents, 0.0)
    for _ in range(20):
        acts = {a: np.array([0.3, 0.0, 1.0], dtype=np.float32) for a in env.agents}
        *_, infos = env.step(acts)
        for a in sent:
            sent[a] += float(infos[a]["bits_sent"])
    assert sent["leader_0"] > 0 and sent["follower_1"] == sent["follower_2"] == 0.0


def test_a_follower_that_takes_the_lead_transmits():
    """After a leader failure the lowest-numbered follower leads and sends, its gate shut."""
    task = FormationTask(
        FormationOptions.from_kwargs(
            follower_transmit=False, leader_failure_time=1.0, leader_timeout_s=2.0
        ),
        num_envs=1,
    )
    task.reset(seeds=np.array([0]))
    a = np.zeros((1, task.n_agents, task.act_dim))
    a[..., task.action_map.gate_index] = -1.0
    a[:, 0, task.action_map.gate_index] = 1.0
    bits, leaders = [], []
    for _ in range(60):
        *_, infos = task.step(a)
        bits.append(infos["bits_sent"][0].copy())
        leaders.append(int(task.leader[0]))
    bits, leaders = np.array(bits), np.array(leaders)
    assert (leaders[:5] == 0).all() and leaders[-1] == 1
    assert (bits[leaders == 0, 1:] == 0).all()
    # it sends from the step after the one whose end handed it the lead
    after = np.flatnonzero(leaders == 1)[1:]
    assert after.size > 20 and (bits[after, 1] > 0).all() and (bits[:, 2] == 0).all()
    assert (bits[leaders == 1, 0] == 0).all()  # the failed leader is silent


def test_mask_rejects_a_non_bool():
    with pytest.raises(TypeError, match="follower_transmit"):
        FormationOptions.from_kwargs(follower_transmit="no")


@pytest.mark.parametrize("kind", ["formation_follower", "formation_shared", "formation_residual"])
def test_follower_kinds_mask_by_default(kind):
    assert check_env_options(kind, {}).follower_transmit is False
    assert check_env_options(kind, {"follower_transmit": True}).follower_transmit is True
    task = make_eval_task(kind, 1, {})
    inner = getattr(task, "inner", task)
    assert inner.options.follower_transmit is False
    assert (_bits(inner, 10, 1.0)[:, 1:] == 0).all()


def test_other_kinds_and_scenarios_keep_the_gates():
    assert check_env_options("leader_gate", {}).follower_transmit is True
    assert make_eval_task("formation", 1, {}).options.follower_transmit is True
    assert FormationOptions().follower_transmit is True


def test_policy_options_carry_the_mask():
    from agents.trained import policy_options_of

    shared = {"env": {"kind": "formation_shared", "options": {"fine_error_scale_m": 0.5}}}
    assert policy_options_of(shared) == {"fine_error_scale_m": 0.5, "follower_transmit": False}
    opened = {"env": {"kind": "formation_residual", "options": {"follower_transmit": True}}}
    assert policy_options_of(opened) == {"follower_transmit": True}
    assert policy_options_of({"env": {"kind": "pipeline", "options": {}}}) == {}
    # a model whose followers were trained transmitting says so
    talking = {"env": {"kind": "formation_shared", "options": {"follower_transmit": True}}}
    assert policy_options_of(talking) == {"follower_transmit": True}


@pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize(
    "kw",
    [
        {
            "follower_transmit": False,
            "channel": {"loss_model": "bernoulli", "loss_probability": 0.3},
        },
        {"follower_transmit": False, "leader_failure_time": 1.0, "leader_timeout_s": 2.0},
        {"follower_transmit": False, "channel": "nanomodem", "n_followers": 3},
    ],
)
def test_fused_and_numpy_paths_agree_with_the_mask(kw):
    from conftest import assert_same
    from test_fused_step import _run

    fused, ft = _run("formation", 4, 120, True, **kw)
    ref, _ = _run("formation", 4, 120, False, **kw)
    numpy_ref, _ = _run("formation", 4, 120, False, backend="numpy", **kw)
    assert ft.options.follower_transmit is False
    sent = sum(s[4]["bits_sent"] for s in ref)
    assert sent[:, 0].sum() > 0
    for k, (x, y) in enumerate(zip(fused, ref, strict=True)):
        for i, (u, w) in enumerate(zip(x, y, strict=True)):
            assert_same(u, w, f"step {k} item {i}")
    for k, (x, y) in enumerate(zip(ref, numpy_ref, strict=True)):  # rewards, obs and bits
        np.testing.assert_allclose(x[0], y[0], rtol=1e-9, atol=1e-9, err_msg=f"obs {k}")
        np.testing.assert_array_equal(x[4]["bits_sent"], y[4]["bits_sent"], err_msg=f"{k}")


@pytest.mark.parametrize("kind", ["formation_follower", "formation_shared", "formation_residual"])
def test_training_envs_of_the_follower_kinds_are_masked(kind):
    pytest.importorskip("stable_baselines3")
    from baselines.env_factory import make_train_env

    venv = make_train_env(kind, 2, {"episode_length_s": 5.0}, 0)
    base = venv
    while not hasattr(base, "vector_env") and not hasattr(base, "task"):
        base = base.venv
    task = base.vector_env.task if hasattr(base, "vector_env") else base.task
    inner = getattr(task, "inner", task)
    assert inner.options.follower_transmit is False
    venv.reset()
    a = np.ones((venv.num_envs, venv.action_space.shape[0]), dtype=np.float32)
    sent = 0.0
    for _ in range(10):
        venv.step(a)
        sent += float(inner.sim.channel.bits_sent[:, 1:].sum())
    assert sent == 0.0
    venv.close()
