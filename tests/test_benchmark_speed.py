"""The benchmark's speed-ups measure what the plain path measures: episodes batched in one task
equal the same episodes one at a time, jobs in worker processes equal jobs in this process, and
the analytic policy's path-angle lookup equals the full lookup's, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import benchmark

SEEDS = np.array([20000, 20001, 20002])
SCENARIOS = [
    ("pipeline", {"pipeline": "random", "episode_length_s": 20.0, "position_noise_m": 8.0,
                  "heading_noise_rad": 0.5}),
    ("formation", {"episode_length_s": 20.0, "position_noise_m": 5.0, "heading_noise_rad": 0.5}),
    ("formation", {"episode_length_s": 20.0, "inspection_stops": {"per_100m": 5,
                   "duration_s": [3, 6], "speed_mps": 0.0}, "channel": "nanomodem"}),
]  # fmt: skip


def _policies(env: str):
    from agents import AnalyticPolicy, EventTriggerPolicy, ILOSPolicy

    out = {
        "analytic": lambda t: AnalyticPolicy(t, variant="feedforward"),
        "ilos": lambda t: ILOSPolicy(t, variant="feedforward"),
    }
    if env == "formation":
        out["event"] = lambda t: EventTriggerPolicy(t, variant="feedforward", threshold_m=0.05)
    return out


def _values(env, options, make, seeds):
    from baselines.evaluation import episode_metrics, episode_values, run_episodes

    task = benchmark.make_task(env, len(seeds), options)
    ro = run_episodes(task, make(task), seeds)
    agents = np.arange(1, task.n_agents) if env == "formation" else None
    return episode_values(ro, agents), episode_metrics(ro, agents)


@pytest.mark.parametrize("env, options", SCENARIOS)
def test_batched_episodes_equal_one_at_a_time(env, options):
    for name, make in _policies(env).items():
        batched, m_batch = _values(env, options, make, SEEDS)
        singles = [_values(env, options, make, SEEDS[i : i + 1]) for i in range(len(SEEDS))]
        for key, v in batched.items():
            one = np.concatenate([s[0][key] for s in singles])
            np.testing.assert_allclose(v, one, rtol=1e-9, atol=1e-12, err_msg=f"{name} {key}")
        assert m_batch["failed_frac"] == np.mean([s[1]["failed_frac"] for s in singles])


@pytest.mark.parametrize("run", ["ppo_formation_residual", "ppo_leader_gate"])
def test_batched_trained_episodes_equal_one_at_a_time(run):
    pytest.importorskip("stable_baselines3")
    env, options = SCENARIOS[1]
    cfg = benchmark.resolve_config({**TINY, "runs": [run], "baselines": False, "tuned": False})
    (spec,) = [s for s in benchmark.policy_specs(cfg) if s.trained]
    options = {**options, **spec.options}
    batched, _ = _values(env, options, spec.make, SEEDS[:2])
    singles = [_values(env, options, spec.make, SEEDS[i : i + 1])[0] for i in range(2)]
    for key, v in batched.items():
        one = np.concatenate([s[key] for s in singles])
        # the network runs in float32 on a batch of 2 or 1: round-off only
        np.testing.assert_allclose(v, one, rtol=1e-5, atol=1e-7, err_msg=key)


TINY = {
    "episodes": 2,
    "seed": 5,
    "runs": [],
    "scenarios": [
        {"name": "p", "env": "pipeline", "split": "train",
         "options": {"episode_length_s": 4.0, "position_noise_m": 3.0}},
        {"name": "f", "env": "formation", "split": "heldout",
         "options": {"episode_length_s": 4.0, "position_noise_m": 2.0}},
    ],
}  # fmt: skip


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def test_workers_give_the_same_rows_as_one_process():
    cfg = benchmark.resolve_config(TINY)
    one, ro_one, notes_one = benchmark.run(cfg, workers=1)
    two, ro_two, notes_two = benchmark.run(cfg, workers=2)
    assert notes_one == notes_two
    keys = lambda rows: [(r["scenario"], r["policy"]) for r in rows]  # noqa: E731
    assert keys(one) == keys(two)
    for a, b in zip(one, two, strict=True):
        assert set(a) == set(b)
        for k in a:
            if k != "wall_s":
                assert _same(a[k], b[k]), (a["scenario"], a["policy"], k, a[k], b[k])
    for name, pols in ro_one.items():
        for pol, ro in pols.items():
            np.testing.assert_array_equal(ro.delta_s, ro_two[name][pol].delta_s)


def test_workers_need_the_configs_own_policies():
    cfg = benchmark.resolve_config(TINY)
    specs = benchmark.policy_specs(cfg)[:1]
    with pytest.raises(ValueError, match="policy_specs of cfg"):
        benchmark.run(cfg, specs, workers=2)


def test_ordered_map_rejects_bad_workers():
    from baselines.job_pool import ordered_map

    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        list(ordered_map(lambda s, j: j, [1], lambda: None, workers=0))


def test_psi_at_equals_lookup_psi():
    from auv_envs.core.geometry import PathBank
    from auv_envs.core.pipelines import make_pipeline

    bank = PathBank([make_pipeline(n) for n in ("paper", "s_curve", "straight")])
    rng = np.random.default_rng(0)
    idx = rng.integers(0, 3, size=(50, 4))
    s = rng.uniform(-20.0, bank.lengths.max() + 20.0, size=(50, 4))  # beyond both ends too
    np.testing.assert_array_equal(bank.psi_at(idx, s), bank.lookup(idx, s).psi)


def test_deterministic_actions_equal_sb3_predict():
    """Every shipped SB3 model: the fast path gives SB3's ``predict`` numbers exactly, also
    after the model was put back in training mode (a MAPPO fleet, ``policy.pt``, has no SB3
    model)."""
    pytest.importorskip("stable_baselines3")
    import stable_baselines3 as sb3

    from agents.trained import (
        PRETRAINED_DIR,
        deterministic_actions,
        pretrained_names,
        resolve_run_paths,
    )

    rng = np.random.default_rng(1)
    sb3_models = [n for n in pretrained_names() if (PRETRAINED_DIR / n / "model.zip").is_file()]
    assert sb3_models
    for name in sb3_models:
        path, _ = resolve_run_paths(name)
        algo = sb3.PPO  # every shipped SB3 model is a PPO model
        model = algo.load(str(path), device="cpu")
        model.policy.set_training_mode(True)
        for n in (1, 5):
            obs = rng.normal(size=(n, *model.observation_space.shape)).astype(np.float32)
            for x in (obs, obs.astype(np.float64)):
                fast = deterministic_actions(model, x)
                assert not model.policy.training
                slow, _ = model.predict(x, deterministic=True)
                np.testing.assert_array_equal(fast, slow.reshape(fast.shape), err_msg=name)
