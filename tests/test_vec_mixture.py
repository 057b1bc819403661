"""env.mixture: env configurations side by side as one SB3 VecEnv (baselines.vec_mixture)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from baselines.env_factory import make_train_env  # noqa: E402
from baselines.vec_mixture import ConcatVecEnv, check_mixture, split_counts  # noqa: E402
from train.config import resolve_config  # noqa: E402

SHORT = {"episode_length_s": 2.0}
CURRENT = {"current": {"speed_mps": 0.3, "direction_rad": 1.0}}


@pytest.mark.parametrize(
    ("total", "shares"), [(10, [1, 1]), (7, [2, 1, 1]), (3, [100, 1, 1]), (16, [0.5, 0.25, 0.25])]
)
def test_split_counts_sums_to_the_total_and_follows_the_shares(total, shares):
    counts = split_counts(total, shares)
    assert sum(counts) == total and min(counts) >= 1
    exact = 1 + (total - len(shares)) * np.asarray(shares) / sum(shares)
    assert np.all(np.abs(np.asarray(counts) - exact) < 1.0)


def test_split_counts_needs_one_env_per_entry():
    with pytest.raises(ValueError, match=r"num_envs \(2\).*3"):
        split_counts(2, [1, 1, 1])


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ([], "non-empty list"),
        ({"share": 1}, "non-empty list"),
        ([3], r"mixture\[0\] must be a mapping"),
        ([{"share": 0}], r"mixture\[0\]\.share must be a number > 0"),
        ([{}, {"share": -1}], r"mixture\[1\]\.share"),
        ([{"share": True}], "share"),
        ([{"share": "2"}], "share"),
        ([{"share": float("nan")}], "share"),
        ([{"share": float("inf")}], "finite"),
        ([{"weight": 1}], r"unknown key\(s\) \['weight'\]"),
        ([{"options": [1]}], r"options must be a mapping"),
    ],
)
def test_bad_mixture_entries_are_named(raw, match):
    with pytest.raises(ValueError, match=match):
        check_mixture(raw)


def _step_all(venv, actions):
    venv.step_async(actions)
    return venv.step_wait()


def test_a_mixture_is_its_parts_side_by_side():
    """Sub-env i of the whole is seeded seed + i: the mixture's first part equals a VecEnv of
    its options seeded seed, its second one seeded seed + (the first part's size); observations,
    rewards, dones and infos (episode ends included) match step for step."""
    mix = [{"share": 3, "options": {}}, {"share": 1, "options": CURRENT}]
    whole = make_train_env("pipeline", 4, SHORT, seed=7, mixture=mix)
    assert isinstance(whole, ConcatVecEnv) and whole.counts == [3, 1]
    a = make_train_env("pipeline", 3, SHORT, seed=7)
    b = make_train_env("pipeline", 1, {**SHORT, **CURRENT}, seed=10)
    np.testing.assert_array_equal(whole.reset(), np.concatenate([a.reset(), b.reset()]))
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(25):  # past the 2 s episode end (dt 0.1 s)
        act = rng.uniform(-1, 1, (4, whole.action_space.shape[0])).astype(np.float32)
        obs, rew, done, infos = _step_all(whole, act)
        oa, ra, da, ia = _step_all(a, act[:3])
        ob, rb, db, ib = _step_all(b, act[3:])
        np.testing.assert_array_equal(obs, np.concatenate([oa, ob]))
        np.testing.assert_array_equal(rew, np.concatenate([ra, rb]))
        np.testing.assert_array_equal(done, np.concatenate([da, db]))
        assert [set(i) for i in infos] == [set(i) for i in ia + ib]
        ended += int(done.sum())
    assert ended >= 4
    assert whole.seed(3) == a.seed(3) + b.seed(6)
    assert len(whole.get_attr("render_mode")) == 4
    assert whole.get_attr("render_mode", [3]) == b.get_attr("render_mode", [0])
    with pytest.raises(ValueError, match="4 rows"):
        whole.step_async(np.zeros((3, whole.action_space.shape[0])))


def test_parts_with_other_spaces_are_refused():
    """A fleet-size mixture whose observation grows with the fleet names the entry; with the
    leader-only observation the same mixture trains one follower policy on 2 and 4 followers
    (2 + 4 slots)."""
    mix = [{"options": {}}, {"options": {"n_followers": 4}}]
    with pytest.raises(ValueError, match=r"env.mixture\[1\] gives another observation_space"):
        make_train_env("formation_shared", 2, SHORT, seed=0, mixture=mix)
    fleet = make_train_env(
        "formation_residual", 2, {**SHORT, "observed_senders": "leader"}, seed=0, mixture=mix
    )
    assert fleet.counts == [2, 4] and fleet.num_envs == 6
    obs = fleet.reset()
    assert obs.shape == (6, fleet.observation_space.shape[0])
    obs, rew, done, infos = _step_all(fleet, np.zeros((6, fleet.action_space.shape[0])))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew)) and len(infos) == 6


def _cfg(**env_extra):
    return {
        "env": {"kind": "pipeline", "options": dict(SHORT), **env_extra},
        "algo": {"name": "PPO"},
        "num_envs": 4,
    }


def test_the_config_checks_each_entry():
    ok = resolve_config(_cfg(mixture=[{"share": 2, "options": CURRENT}, {}]))
    assert ok["env"]["mixture"] == [
        {"share": 2.0, "options": CURRENT},
        {"share": 1.0, "options": {}},
    ]
    with pytest.raises(ValueError, match=r"env.mixture\[1\].options"):
        resolve_config(_cfg(mixture=[{}, {"options": {"episode_length_s": -1.0}}]))
    residual = [{"options": {"residual": {"scale": 0.1}}}]
    bad = {**_cfg(), "env": {"kind": "pipeline_residual", "options": dict(SHORT),
                             "mixture": residual}}  # fmt: skip
    with pytest.raises(ValueError, match=r"env.mixture\[0\].options.residual"):
        resolve_config(bad)
    with pytest.raises(ValueError, match="at least the number of env.mixture entries"):
        resolve_config({**_cfg(mixture=[{}, {}, {}]), "num_envs": 2})
    with pytest.raises(ValueError, match="pretrain.*mixture"):
        resolve_config({**_cfg(mixture=[{}]), "pretrain": {"steps": 10}})


def test_training_on_a_mixture_runs_and_saves_it(tmp_path):
    from test_train import tiny_config, train_tiny

    mix = [{"share": 1, "options": {}}, {"share": 1, "options": CURRENT}]
    run = train_tiny(tmp_path, "mix", tiny_config("pipeline", mixture=mix))
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["env"]["mixture"] == [{"share": 1.0, "options": {}},
                                       {"share": 1.0, "options": CURRENT}]  # fmt: skip
    ev = json.loads((run / "eval.json").read_text())
    assert ev["timesteps"] >= 512 and (run / "best_model.zip").is_file()
