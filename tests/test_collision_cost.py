"""The formation training configs price a failure (collision, grounding, lost vehicle) above what
ending the episode early saves: more than the per-step terms of a whole episode flown by the
analytic law from the config's starts, and more than their discounted sum at the worst step a
flying follower meets, so that colliding is never a shortcut."""

from __future__ import annotations

import numpy as np
import pytest

from agents import AnalyticPolicy
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions
from baselines.env_options import split_residual
from train.config import CONFIG_DIR, load_config

FORMATION_CONFIGS = sorted(p.name for p in CONFIG_DIR.glob("ppo_formation_*.yaml"))
#: the worst per-step reward of a flying follower measured (a follower that does not steer, 5 m
#: starts: -111 per step before it is lost); the discounted sum of the steps to come is at most
#: this over 1 - gamma
WORST_STEP = -111.0


def _formation_task(cfg: dict, n: int) -> FormationTask:
    options, _ = split_residual(cfg["env"]["kind"], cfg["env"]["options"])
    options = {k: v for k, v in options.items() if k not in ("learner", "reference_variant")}
    return FormationTask(FormationOptions.from_kwargs(**options), n)


def _episode_penalties(task: FormationTask, seeds: np.ndarray) -> np.ndarray:
    """Per follower and episode, the sum of the weighted per-step terms but the failure term,
    flown by the analytic law (the episodes do not fail)."""
    policy = AnalyticPolicy(task)
    obs, _ = task.reset(seeds=seeds)
    w_fail = task.options.reward_weights.failure
    total = np.zeros((len(seeds), task.n_agents))
    alive = np.ones(len(seeds), dtype=bool)
    while alive.any():
        obs, r, term, trunc, infos = task.step(policy.act(obs))
        assert not (infos["collision"] | infos["lost"] | infos["grounded"]).any()
        total[alive] += (r - w_fail * infos["reward_terms"]["failure"])[alive]
        alive &= ~(term | trunc)
    return total[:, 1:]


def _entries(cfg: dict) -> list[dict]:
    """The config's env options, or those of each entry of its env.mixture."""
    base = cfg["env"]["options"]
    mixture = cfg["env"].get("mixture") or [{"options": {}}]
    return [{**cfg, "env": {**cfg["env"], "options": {**base, **e["options"]}}} for e in mixture]


@pytest.mark.parametrize("name", FORMATION_CONFIGS)
def test_a_failure_costs_more_than_the_episode_it_ends(name):
    cfg = load_config(CONFIG_DIR / name)
    gamma = float(cfg["algo"]["hyperparameters"].get("gamma", 0.99))
    for entry in _entries(cfg):  # every fleet size and channel a mixture trains on
        task = _formation_task(entry, 4)
        failure = task.options.reward_weights.failure
        assert failure >= -WORST_STEP / (1.0 - gamma), "the discounted steps to come cost more"
        penalties = _episode_penalties(task, 50_000 + np.arange(4))
        assert penalties.min() < 0
        assert failure > -penalties.min(), f"a whole episode costs {-penalties.min():.0f}"


def test_the_env_default_is_a_shortcut():
    """Why the configs raise it: at the env's default weight (100) a follower that ends the
    episode at its start saves more than the failure costs (kept for the shipped models)."""
    task = FormationTask(
        FormationOptions.from_kwargs(
            pipeline="paper", episode_length_s=120.0, position_noise_m=5.0,
            heading_noise_rad=0.5, speed_noise_mps=0.1,
        ),
        2,
    )  # fmt: skip
    assert task.options.reward_weights.failure == 100.0
    assert (-_episode_penalties(task, np.arange(2)) > 100.0).all()
