"""The analytic controllers on a bank of pipelines: each env flies its own pipeline's laws."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agents import AnalyticPolicy
from agents.event_trigger import EventTriggerPolicy
from agents.ilos import ILOSCore
from agents.lapierre import LapierreCore
from auv_envs import formation_v0
from auv_envs.control.analytic import AnalyticCore, pipeline_index_source
from auv_envs.tasks import FormationOptions, FormationTask

BANK = {"kind": "random_curvature", "count": 3, "seed": 4}


def _on_pipeline(options, table):
    """``options`` with the one pipeline ``table`` (what a per-pipeline core is built on)."""
    return dataclasses.replace(options, sim=options.sim.replace(pipeline=table, pipelines=None))


CORES = {
    "paper": lambda o, t, **kw: AnalyticCore(o, t.layout, t.action_map, "paper", **kw),
    "current_aware": lambda o, t, **kw: AnalyticCore(
        o, t.layout, t.action_map, "feedforward", path_variant="current_aware", **kw
    ),
    "ilos": lambda o, t, **kw: ILOSCore(o, t.layout, t.action_map, "feedforward", **kw),
    "lapierre": lambda o, t, **kw: LapierreCore(o, t.layout, t.action_map, "feedforward", **kw),
}


@pytest.mark.parametrize("speed", [1.0, 1.3])
@pytest.mark.parametrize("law", list(CORES))
def test_each_env_flies_the_core_of_its_own_pipeline_bit_for_bit(law, speed):
    """Five envs on a bank of three: every env's actions (and the stateful laws' states) are
    those of a core built on its pipeline alone, across resets that change its pipeline. At
    1 m/s every pipeline's v_max is the paper's 1.5 m/s (one core flies them all); at 1.3 m/s
    it follows each pipeline's tightest bend (a core per v_max)."""
    E = 5
    opts = FormationOptions.from_kwargs(
        pipeline=BANK, start_arc_length_m="random", leader_speed_mps=speed,
        current={"speed_mps": 0.1, "direction_rad": 1.0},
    )  # fmt: skip
    task = FormationTask(opts, E)
    make = CORES[law]
    core = make(opts, task, pipeline_index_source=pipeline_index_source(task))
    assert core.n_pipelines == 3
    assert (core._groups is None) == (speed == 1.0)
    obs, _ = task.reset(seeds=np.arange(E))
    refs = [make(_on_pipeline(opts, task.sim.pipelines[p]), task) for p in task.sim.pipeline_index]
    first = task.sim.pipeline_index.copy()
    changed = np.zeros(E, dtype=bool)
    for k in range(90):
        if k in (30, 60):  # new episodes for some envs, on other pipelines
            mask = np.arange(E) % 2 == (k // 30) % 2
            seeds = 100 * k + np.flatnonzero(mask)
            task.reset_rows(seeds, mask)
            obs = task.layout.build(task.sim)
            core.reset(envs=mask)
            for e in np.flatnonzero(mask):
                refs[e] = make(_on_pipeline(opts, task.sim.pipelines[task.sim.pipeline_index[e]]),
                               task)  # fmt: skip
            changed |= task.sim.pipeline_index != first
        a = core.act(obs)
        for e in range(E):
            np.testing.assert_array_equal(a[e], refs[e].act(obs[e : e + 1])[0], f"{k} env {e}")
            for name in core._state_names:
                held = getattr(core, name)
                if held is not None:
                    np.testing.assert_array_equal(held[e], getattr(refs[e], name)[0])
        ref_ds = np.concatenate([r.delta_s(obs[e : e + 1]) for e, r in enumerate(refs)])
        np.testing.assert_array_equal(core.delta_s(obs)[:, 1:], ref_ds[:, 1:])
        obs, *_ = task.step(a)
    assert len(np.unique(task.sim.pipeline_index)) > 1 and changed.any()


def test_a_bank_needs_the_pipeline_index_and_checks_it():
    opts = FormationOptions.from_kwargs(pipeline="random")
    task = FormationTask(opts, 2)
    with pytest.raises(ValueError, match="pipeline_index_source"):
        AnalyticCore(opts, task.layout, task.action_map)
    obs, _ = task.reset(seeds=np.arange(2))
    for bad in (np.array([0, 5]), np.array([0]), np.array([0.5, 1.0]), np.zeros((2, 1))):
        core = AnalyticCore(opts, task.layout, task.action_map,
                            pipeline_index_source=lambda bad=bad: bad)  # fmt: skip
        with pytest.raises(ValueError, match=r"pipeline_index_source must return \(2,\)"):
            core.act(obs)


def test_a_list_of_one_pipeline_is_that_pipeline():
    one = FormationOptions.from_kwargs(pipelines=["s_curve"])
    ref = FormationOptions.from_kwargs(pipeline="s_curve")
    task = FormationTask(one, 3)
    obs, _ = task.reset(seeds=np.arange(3))
    a = AnalyticCore(one, task.layout, task.action_map).act(obs)
    np.testing.assert_array_equal(a, AnalyticCore(ref, task.layout, task.action_map).act(obs))


def _fly(policy, env, seed: int):
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    collided, ds = False, None
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs))
        collided |= any(bool(infos[a]["collision"]) for a in infos)
        ds = [infos[a]["formation_error"] for a in env.possible_agents[1:]]
    return collided, np.abs(ds)


@pytest.mark.parametrize("pipeline", ["random", BANK])
def test_formation_v0_keeps_the_formation_on_a_bank(pipeline):
    """AnalyticPolicy flies formation_v0 on named pipelines drawn per episode and on a random
    curvature bank: no collision, |Delta s| small at the end, on more than one pipeline."""
    kw = {"start": {"positions_m": None}} if pipeline == "random" else {}
    env = formation_v0.parallel_env(pipeline=pipeline, episode_length_s=150.0, **kw)
    policy = AnalyticPolicy(env, variant="feedforward")
    flown = set()
    for seed in range(3):
        collided, ds = _fly(policy, env, seed)
        flown.add(int(env.task.sim.pipeline_index[0]))
        assert not collided
        assert ds.max() < 0.1, (seed, ds)
    assert len(flown) > 1


def test_event_trigger_policy_flies_a_bank():
    """The event-triggered broadcast reads each env's generalised along-path length on its own
    pipeline: its actions equal the policy built on that env's pipeline alone."""
    opts = FormationOptions.from_kwargs(pipeline=BANK, start_arc_length_m="random")
    task = FormationTask(opts, 3)
    policy = EventTriggerPolicy(task)
    obs, _ = task.reset(seeds=np.arange(3))
    refs = []
    for e in range(3):
        one = FormationTask(_on_pipeline(opts, task.sim.pipelines[task.sim.pipeline_index[e]]), 1)
        refs.append(EventTriggerPolicy(one))
    for _ in range(40):
        a = policy.act(obs)
        for e in range(3):
            np.testing.assert_array_equal(a[e], refs[e].act(obs[e : e + 1])[0])
        obs, *_ = task.step(a)


@pytest.mark.parametrize("kind", ["formation_follower", "formation_shared", "formation_residual"])
def test_training_env_kinds_build_and_step_on_a_bank(kind):
    pytest.importorskip("stable_baselines3")
    from baselines.env_factory import make_train_env

    opts = {"pipeline": BANK, "start_arc_length_m": "random", "episode_length_s": 3.0}
    venv = make_train_env(kind, 4, opts, 0)
    venv.reset()
    a = np.zeros((venv.num_envs, venv.action_space.shape[0]), dtype=np.float32)
    for _ in range(40):  # past the auto-resets of the 3 s episodes
        obs, rew, done, _ = venv.step(a)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
    venv.close()


@pytest.mark.parametrize("kind", ["formation_shared", "formation_residual"])
def test_a_formation_kind_trains_and_evaluates_on_a_bank(kind, tmp_path):
    """A few hundred PPO steps on a bank, with the evaluation (the analytic baselines, the
    residual base) on the bank too."""
    pytest.importorskip("stable_baselines3")
    import yaml

    from train import train_sb3

    bank = {"pipeline": BANK, "start_arc_length_m": "random"}
    cfg = {
        "env": {"kind": kind, "options": {"episode_length_s": 4.0, **bank}},
        "algo": {
            "name": "PPO",
            "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
            "policy_kwargs": {"net_arch": [8]},
        },
        "tensorboard": False,
        "eval": {"episodes": 2, "every_steps": 256, "options": {"episode_length_s": 3.0, **bank}},
    }
    path = tmp_path / "bank.yaml"
    path.write_text(yaml.safe_dump(cfg))
    argv = ["--config", str(path), "--out", str(tmp_path / "out"), "--total-timesteps", "256",
            "--num-envs", "2", "--no-progress-bar"]  # fmt: skip
    assert train_sb3.main(argv) == 0
    assert (tmp_path / "out" / "model.zip").exists()
