"""The learned transmit gate: its features, its training env, its safety rules, its policy."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents import EventTriggerPolicy  # noqa: E402
from agents.gate_env import LeaderGateVecEnv  # noqa: E402
from agents.learned_gate import (  # noqa: E402
    GATE_FEATURES,
    GateSpec,
    LearnedGatePolicy,
    gate_cost,
)
from baselines.env_factory import make_eval_task  # noqa: E402
from baselines.evaluation import episode_metrics, run_episodes  # noqa: E402

BUDGET = {"channel": {"message_bits": 32, "bandwidth_bps": 32.0, "bucket_capacity_bits": 32.0}}
SHORT = {"episode_length_s": 30.0, **BUDGET}


class ConstantModel:
    """A stand-in SB3 model that always chooses ``action`` (0: stay silent, 1: send)."""

    def __init__(self, action: int):
        from gymnasium import spaces

        self.action = action
        self.observation_space = spaces.Box(-1, 1, shape=(len(GATE_FEATURES),), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.seen: list[np.ndarray] = []

    def predict(self, obs, deterministic=True):
        self.seen.append(np.array(obs))
        return np.full(len(obs), self.action), None


def _config(**gate) -> dict:
    return {"env": {"kind": "leader_gate", "gate": gate, "options": dict(SHORT)}}


def _rollout(policy_of, episodes: int = 2):
    task = make_eval_task("leader_gate", episodes, SHORT)
    policy = policy_of(task)
    return episode_metrics(run_episodes(task, policy, 100 + np.arange(episodes)), np.arange(1, 3))


def test_silent_gate_sends_only_the_first_message_and_the_heartbeats():
    m = _rollout(lambda t: LearnedGatePolicy(ConstantModel(0), t, _config(max_interval_s=5.0)))
    # 300 steps of 0.1 s: the first message at t = 0, then at 5, 10, ..., 25 s: 6 of 32 bits
    assert m["bits_per_s"] == pytest.approx(6 * 32 / 30.0)
    assert m["lost_frac"] == 0.0


def test_eager_gate_sends_what_the_budget_allows():
    m = _rollout(lambda t: LearnedGatePolicy(ConstantModel(1), t, _config()))
    # a 32-bit bucket refilled at 32 bit/s: one message a second (plus the full bucket at t=0)
    assert 31.0 <= m["bits_per_s"] <= 33.1


def test_a_threshold_model_is_the_event_trigger():
    """A model that sends when |error| > 5 cm (feature error_fine = tanh(e / 5 cm) beyond
    tanh(1)) flies exactly as analytic_event with that threshold."""

    class Threshold(ConstantModel):
        def predict(self, obs, deterministic=True):
            return (np.abs(obs[:, 1]) > np.tanh(1.0) + 1e-6).astype(int), None

    m = _rollout(lambda t: LearnedGatePolicy(Threshold(0), t, _config(max_interval_s=5.0)))
    e = _rollout(lambda t: EventTriggerPolicy(t, threshold_m=0.05, max_interval_s=5.0))
    assert m["bits_per_s"] == pytest.approx(e["bits_per_s"], rel=0.05)
    assert m["mean_abs_delta_s_m"] == pytest.approx(e["mean_abs_delta_s_m"], rel=0.02)


def test_features_are_bounded_and_named():
    model = ConstantModel(0)
    _rollout(lambda t: LearnedGatePolicy(model, t, _config()))
    f = np.concatenate(model.seen)
    assert f.shape[1] == len(GATE_FEATURES) and np.isfinite(f).all()
    assert (np.abs(f) <= 1.0).all()
    since = f[:, GATE_FEATURES.index("since")]
    assert since.min() >= 0.0 and since.max() <= 1.0


@pytest.mark.parametrize("objective", ["information", "formation"])
def test_vec_env_reward_and_seeding(objective):
    spec = GateSpec(formation_weight=10.0, bits_weight=0.5, objective=objective)
    key = "abs_prediction_error_m" if objective == "information" else "mean_abs_delta_s_m"
    venv = LeaderGateVecEnv(3, spec, **SHORT)
    venv.seed(7)
    obs = venv.reset()
    assert obs.shape == (3, len(GATE_FEATURES)) and obs.dtype == np.float32
    dt = venv.task.dt_s
    rewards, infos = [], []
    for k in range(400):  # 30 s episodes: some end and are reset in the same step
        o, r, done, info = venv.step(np.full(3, k % 2))
        rewards.append(r)
        infos.append(info)
        for i in range(3):
            expect = -10.0 * info[i][key] - 0.5 * info[i]["bits_sent"] / (32.0 * dt)
            assert r[i] == pytest.approx(expect, rel=1e-5, abs=1e-6)
    # the prediction error is 0 right after a message, and grows while the leader is silent
    err = np.array([[d["abs_prediction_error_m"] for d in step] for step in infos])
    bits = np.array([[d["bits_sent"] for d in step] for step in infos])
    assert (err >= 0).all() and err[bits == 0].max() > err[bits > 0].max()
    ended = [d for step in infos for d in step if "episode" in d]
    assert ended and all("terminal_observation" in d for d in ended)
    venv2 = LeaderGateVecEnv(3, spec, **SHORT)
    venv2.seed(7)
    np.testing.assert_array_equal(venv2.reset(), obs)
    with pytest.raises(ValueError, match="actions"):
        venv2.step(np.array([0, 2, 1]))


def test_gate_cost_matches_the_mean_reward():
    cfg = _config(formation_weight=10.0, bits_weight=0.5)
    metrics = {"mean_abs_delta_s_m": 0.2, "bits_per_s": 8.0}
    assert gate_cost(cfg, metrics) == pytest.approx(10.0 * 0.2 + 0.5 * 8.0 / 32.0)


@pytest.mark.parametrize(
    "raw, words",
    [({"bits_weight": -1.0}, "bits_weight"), ({"variant": "fast"}, "variant"),
     ({"budget": 3}, "unknown env.gate keys"), ({"formation_weight": "x"}, "formation_weight")],
)  # fmt: skip
def test_bad_gate_spec_is_named(raw, words):
    with pytest.raises((ValueError, TypeError), match=words):
        GateSpec.from_mapping(raw)


def test_wrong_model_is_refused():
    from gymnasium import spaces

    model = ConstantModel(0)
    model.action_space = spaces.Box(-1, 1, shape=(1,))
    task = make_eval_task("leader_gate", 1, SHORT)
    with pytest.raises(ValueError, match="Discrete"):
        LearnedGatePolicy(model, task, _config())


def test_gate_model_refuses_envs_without_a_whole_formation():
    import gymnasium as gym

    import auv_envs  # noqa: F401

    for env_id in ("auv_envs/PipelineFollowing-v0", "auv_envs/FormationFollower-v0"):
        with pytest.raises(ValueError, match="whole formation"):
            LearnedGatePolicy(ConstantModel(0), gym.make(env_id), _config())


def test_heartbeat_beyond_the_takeover_timeout_is_refused_in_the_config():
    from train.config import resolve_config

    raw = {"env": {"kind": "leader_gate", "gate": {"max_interval_s": 50.0}, "options": {}},
           "algo": {"name": "PPO"}}  # fmt: skip
    with pytest.raises(ValueError, match="env.gate.max_interval_s"):
        resolve_config(raw)


# a leader flying its mission at 0.5 m/s after 10 s (nominal 1 m/s), the rate message
RATE = {
    "episode_length_s": 40.0,
    "speed_schedule": [[0.0, 1.0], [10.0, 0.5]],
    "message_mode": "arc_length_rate",
    "randomize_start": False,
    "channel": {"message_bits": 32, "bandwidth_bps": 64.0, "bucket_capacity_bits": 64.0},
}


def test_gate_env_predicts_with_the_sent_rate():
    """With ``arc_length_rate`` the gate's prediction error is the followers' (s_1 + rate
    age): a silent gate's error stays small while the leader flies steadily at 0.5 m/s,
    where the paper's prediction (s_1 + v_1^d age) drifts at 0.5 m/s between heartbeats."""
    errs = {}
    for mode in ("arc_length", "arc_length_rate"):
        venv = LeaderGateVecEnv(1, GateSpec(max_interval_s=5.0), **{**RATE, "message_mode": mode})
        venv.seed(3)
        venv.reset()
        e = [venv.step(np.zeros(1, dtype=int))[3][0]["abs_prediction_error_m"] for _ in range(399)]
        errs[mode] = np.array(e[250:])  # 25-40 s: settled at the slow speed
    assert errs["arc_length"].max() > 1.5  # 0.5 m/s x up to 5 s between heartbeats
    assert errs["arc_length_rate"].max() < 0.1 * errs["arc_length"].max()


def test_a_threshold_gate_on_the_rate_message_is_the_rate_event_trigger():
    """The learned gate mirrors the followers' rate-based prediction exactly as
    analytic_event does on the same message: a 5 cm threshold model flies the same episodes."""

    class Threshold(ConstantModel):
        def predict(self, obs, deterministic=True):
            return (np.abs(obs[:, 1]) > np.tanh(1.0) + 1e-6).astype(int), None

    def rollout(policy_of):
        task = make_eval_task("leader_gate", 2, RATE)
        m = episode_metrics(run_episodes(task, policy_of(task), 100 + np.arange(2)),
                            np.arange(1, 3))  # fmt: skip
        return m

    cfg = {"env": {"kind": "leader_gate", "gate": {"max_interval_s": 5.0}, "options": RATE}}
    m = rollout(lambda t: LearnedGatePolicy(Threshold(0), t, cfg))
    e = rollout(lambda t: EventTriggerPolicy(t, threshold_m=0.05, max_interval_s=5.0))
    assert m["bits_per_s"] == pytest.approx(e["bits_per_s"], rel=1e-9)
    assert m["mean_abs_delta_s_m"] == pytest.approx(e["mean_abs_delta_s_m"], rel=1e-9)
