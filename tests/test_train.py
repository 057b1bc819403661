"""train.train_sb3 end to end (tiny budgets), its config checks, and agents.TrainedPolicy."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import auv_envs  # noqa: F401
from auv_envs import formation_v0

pytest.importorskip("stable_baselines3")

from agents.trained import TrainedPolicy  # noqa: E402
from baselines.cli import run_main  # noqa: E402
from train import train_sb3  # noqa: E402
from train.config import apply_overrides, resolve_config, resolve_device  # noqa: E402

HAVE_TB = importlib.util.find_spec("tensorboard") is not None

ROOT = Path(__file__).resolve().parents[1]
TINY_ALGO = {
    "name": "PPO",
    "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "policy_kwargs": {"net_arch": [8], "activation_fn": "tanh"},
}
SHORT = {"episode_length_s": 4.0}


def tiny_config(kind: str, **env_extra) -> dict:
    return {
        "env": {"kind": kind, "options": dict(SHORT), **env_extra},
        "algo": TINY_ALGO,
        "normalize_reward": True,
        "tensorboard": HAVE_TB,
        "checkpoint_every_steps": 256,
        "eval": {"episodes": 2, "every_steps": 256, "options": {"episode_length_s": 3.0}},
    }


def train_tiny(tmp: Path, name: str, cfg: dict) -> Path:
    cfg_path = tmp / f"{name}.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    out = tmp / name
    rc = train_sb3.main(
        ["--config", str(cfg_path), "--out", str(out), "--total-timesteps", "512",
         "--num-envs", "4", "--no-progress-bar"]
    )  # fmt: skip
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("runs")
    return {
        "pipeline": train_tiny(tmp, "pipeline", tiny_config("pipeline")),
        "formation_shared": train_tiny(
            tmp, "shared", tiny_config("formation_shared", leader_variant="feedforward")
        ),
        "formation_follower": train_tiny(tmp, "follower", tiny_config("formation_follower")),
        "leader_gate": train_tiny(
            tmp, "gate", tiny_config("leader_gate", gate={"bits_weight": 0.2})
        ),
        "mirror": train_tiny(tmp, "mirror", tiny_config("formation_shared", mirror_lanes=True)),
    }


@pytest.mark.parametrize("kind", ["pipeline", "formation_shared", "formation_follower",
                                  "leader_gate"])  # fmt: skip
def test_train_writes_its_outputs(runs, kind):
    out = runs[kind]
    for name in ("model.zip", "best_model.zip", "best.json", "config.yaml", "eval.json",
                 "train_log.csv", "learning_curve.png"):  # fmt: skip
        assert (out / name).is_file(), name
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["total_timesteps"] == 512 and cfg["num_envs"] == 4 and cfg["device"] == "cpu"
    assert cfg["env"]["kind"] == kind
    result = json.loads((out / "eval.json").read_text())
    refs = {"analytic_paper", "analytic_feedforward"}
    if kind == "leader_gate":
        refs = {"analytic_feedforward", "analytic_event"}
    assert set(result["policies"]) == {"trained", "trained_best"} | refs
    # the test episodes are held out from the validation episodes that chose the best model
    assert result["timesteps"] >= 512 and result["seeds"] == [50000, 50001]
    assert result["validation_seeds"] == [10000, 10001]
    best = json.loads((out / "best.json").read_text())
    select = {"pipeline": "mean_abs_y_e_m", "leader_gate": "gate_cost"}.get(
        kind, "mean_abs_delta_s_m"
    )
    assert best["select"] == select == cfg["eval"]["select"]
    rows = list(csv.DictReader((out / "eval_log.csv").open()))
    costs = [(float(r["lost_frac"]), float(r[select])) for r in rows]
    # every 256 steps plus the final model: the best loses fewest episodes, then has the
    # smallest selection metric
    assert len(rows) >= 2 and best["value"] == pytest.approx(min(costs)[1])
    assert int(rows[costs.index(min(costs))]["timesteps"]) == best["timesteps"]
    if kind == "leader_gate":
        assert np.isfinite(result["policies"]["trained"]["gate_cost"])
    for m in result["policies"].values():
        assert np.isfinite(m["mean_return"]) and m["mean_abs_y_e_m"] >= 0
        if kind != "pipeline":
            assert m["mean_abs_delta_s_m"] is not None and m["mean_abs_delta_s_m"] >= 0
        else:
            assert m["mean_abs_delta_s_m"] is None
    rows = (out / "train_log.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,episode,env,return,length")
    assert len(rows) > 1  # 4 s episodes: several finished within 512 steps
    assert len((out / "eval_log.csv").read_text().splitlines()) >= 2


def test_trained_policy_on_gym_envs(runs):
    env = gym.make("auv_envs/PipelineFollowing-v0", **SHORT)
    policy = TrainedPolicy.load(runs["pipeline"], env)
    obs, _ = env.reset(seed=3)
    policy.reset(seed=3)
    a = policy.act(obs)
    assert a.shape == env.action_space.shape and np.isfinite(a).all()
    assert env.action_space.contains(a.astype(np.float32))
    assert np.array_equal(a, policy.act(obs))  # deterministic
    batch = policy.act(np.stack([obs, obs, obs]))
    assert batch.shape == (3, 2) and np.allclose(batch[0], a)
    for _ in range(5):
        obs, *_ = env.step(policy.act(obs))
    from auv_envs.vector import make_sb3_vec_env

    venv = make_sb3_vec_env(3, **SHORT)
    acts = TrainedPolicy.load(runs["pipeline"] / "model.zip", venv).act(venv.reset())
    assert acts.shape == (3, 2) and np.abs(acts).max() <= 1.0


def test_trained_policy_on_pettingzoo_formation(runs):
    env = formation_v0.parallel_env(**SHORT)
    policy = TrainedPolicy.load(runs["formation_shared"], env)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    steps = 0
    while env.agents and steps < 20:
        acts = policy.act(obs)
        assert isinstance(acts, dict) and set(acts) == set(obs)
        for agent, a in acts.items():
            assert np.isfinite(a).all()
            assert env.action_space(agent).contains(a.astype(np.float32))
        obs, *_ = env.step(acts)
        steps += 1
    # the leader is the analytic controller (feedforward, per the run's config)
    from agents import AnalyticPolicy

    obs, _ = env.reset(seed=0)
    ref = AnalyticPolicy(env, variant="feedforward").act({"leader_0": obs["leader_0"]})
    assert np.allclose(policy.act(obs)["leader_0"], ref["leader_0"])
    # AEC: one agent at a time
    aec = formation_v0.env(**SHORT)
    pol = TrainedPolicy.load(runs["formation_shared"], aec)
    aec.reset(seed=1)
    agent = aec.agent_selection
    out = pol.act({agent: aec.observe(agent)})
    assert list(out) == [agent]


def test_follower_model_drives_its_learner_only(runs):
    """A formation_follower model flies follower_1; the others fly the analytic law of its
    reference_variant (feedforward by default), as in training."""
    from agents import AnalyticPolicy

    env = formation_v0.parallel_env(**SHORT)
    policy = TrainedPolicy.load(runs["formation_follower"], env)
    obs, _ = env.reset(seed=2)
    acts = policy.act(obs)
    ref = AnalyticPolicy(env, variant="feedforward").act(obs)
    assert np.allclose(acts["leader_0"], ref["leader_0"])
    assert np.allclose(acts["follower_2"], ref["follower_2"])
    mine = policy.predict(obs["follower_1"])
    assert np.array_equal(acts["follower_1"], mine)
    gym_env = gym.make("auv_envs/FormationFollower-v0", **SHORT)
    o, _ = gym_env.reset(seed=2)
    assert TrainedPolicy.load(runs["formation_follower"], gym_env).act(o).shape == (3,)


def test_trained_policy_on_a_batched_task(runs):
    from baselines.env_factory import make_eval_task

    task = make_eval_task("formation", 3, SHORT)
    policy = TrainedPolicy.load(runs["formation_shared"], task)
    obs, _ = task.reset(seeds=np.arange(3))
    a = policy.act(obs)
    assert a.shape == (3, task.n_agents, task.act_dim) and np.isfinite(a).all()


def test_mismatched_env_raises_a_clear_error(runs):
    with pytest.raises(ValueError, match="drives one vehicle"):
        TrainedPolicy.load(runs["pipeline"], formation_v0.parallel_env(**SHORT))
    dyn = gym.make("auv_envs/PipelineFollowing-v0", vehicle_model="dynamic", **SHORT)
    with pytest.raises(ValueError, match="action space mismatch"):
        TrainedPolicy.load(runs["pipeline"], dyn)
    with pytest.raises(ValueError, match="drives followers of a formation"):
        TrainedPolicy.load(runs["formation_shared"], gym.make("auv_envs/PipelineFollowing-v0"))
    with pytest.raises(ValueError, match="drives one AUV on auv_envs/PipelineFollowing-v0"):
        TrainedPolicy.load(runs["pipeline"], gym.make("auv_envs/FormationFollower-v0", **SHORT))
    lost = gym.make("auv_envs/PipelineFollowing-v0", lost_distance_m=20.0)
    with pytest.raises(ValueError, match=r"s_e.*y_e"):
        TrainedPolicy.load(runs["pipeline"], lost)


def test_other_observation_options_of_the_same_shape_are_refused(runs):
    """A curvature preview at other distances (same count: same observation shape) gives other
    features: refused, naming the option and the model's value."""
    from auv_envs.tasks.options import DEFAULT_PREVIEW_M

    other = tuple(2.0 * d for d in DEFAULT_PREVIEW_M)
    env = gym.make("auv_envs/PipelineFollowing-v0", curvature_preview_m=other, **SHORT)
    with pytest.raises(ValueError, match=r"curvature_preview_m=\("):
        TrainedPolicy.load(runs["pipeline"], env)
    same = gym.make("auv_envs/PipelineFollowing-v0", curvature_preview_m=DEFAULT_PREVIEW_M, **SHORT)
    assert TrainedPolicy.load(runs["pipeline"], same).act(same.reset(seed=0)[0]).shape == (2,)


def test_missing_run_files(tmp_path, runs):
    with pytest.raises(FileNotFoundError, match="no trained model"):
        TrainedPolicy.load(tmp_path, gym.make("auv_envs/PipelineFollowing-v0"))
    (tmp_path / "model.zip").write_bytes((runs["pipeline"] / "model.zip").read_bytes())
    with pytest.raises(FileNotFoundError, match="config.yaml"):
        TrainedPolicy.load(tmp_path, gym.make("auv_envs/PipelineFollowing-v0"))


@pytest.mark.parametrize(
    "change, words",
    [
        ({"learning_rat": 1}, ["learning_rat"]),
        (
            {"env": {"kind": "pipeline", "options": {"episode_len": 3}}},
            ["env.options", "episode_len"],
        ),
        ({"env": {"kind": "swimming"}}, ["env.kind", "swimming"]),
        (
            {"algo": {"name": "PPO", "hyperparameters": {"n_stepz": 3}}},
            ["hyperparameters", "n_stepz"],
        ),
        ({"algo": {"name": "PPO", "policy_kwargs": {"net": [3]}}}, ["policy_kwargs", "net"]),
        ({"algo": {"name": "DQN"}}, ["algo.name", "DQN"]),
        ({"eval": {"episods": 3}}, ["eval", "episods"]),
        ({"env": {"kind": "pipeline", "leader_variant": "paper"}}, ["leader_variant"]),
        (
            {"env": {"kind": "pipeline", "options": {"residual": {"scale": 0.2}}}},
            ["env.options.residual", "pipeline_residual"],
        ),
        (
            {"env": {"kind": "pipeline_residual", "options": {"residual": {"scale": -1}}}},
            ["residual.scale"],
        ),
        (
            {"env": {"kind": "pipeline_residual"}, "eval": {"options": {"residual": {}}}},
            ["eval.options.residual"],
        ),
        ({"env": {"kind": "pipeline_residual", "leader_variant": "paper"}}, ["leader_variant"]),
    ],
)
def test_bad_config_keys_are_named(change, words):
    cfg = {**tiny_config("pipeline"), **change}
    with pytest.raises(ValueError) as e:
        resolve_config(cfg)
    for w in words:
        assert w in str(e.value)


def test_bad_config_file_exits_with_a_message(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**tiny_config("pipeline"), "algo": {"name": "PPO", "gama": 1}}))
    assert run_main(train_sb3.main, ["--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "gama" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_shipped_configs_resolve():
    from train.config import CONFIG_DIR, load_config

    names = {p.name for p in CONFIG_DIR.glob("*.yaml")}
    assert {"ppo_pipeline.yaml", "ppo_pipeline_dynamic.yaml", "ppo_formation_follower.yaml",
            "ppo_formation_shared.yaml", "ppo_pipeline_dynamic_residual.yaml"} <= names  # fmt: skip
    for name in sorted(names):
        if yaml.safe_load((CONFIG_DIR / name).read_text()).get("trainer") in ("rllib", "mappo"):
            continue  # train.train_rllib's and train.train_mappo's configs have their own keys
        cfg = load_config(CONFIG_DIR / name)
        assert cfg["device"] == "cpu" and cfg["tensorboard"] is True
        assert cfg["checkpoint_every_steps"] > 0


def test_help_and_lazy_imports():
    proc = subprocess.run(
        [sys.executable, "-m", "train.train_sb3", "--help"],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for option in ("--config", "--out", "--total-timesteps", "--seed", "--num-envs", "--device"):
        assert option in proc.stdout
    code = (
        "import sys, agents, agents.trained, train.train_sb3; "
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules; "
        "assert agents.TrainedPolicy is agents.trained.TrainedPolicy"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr


# ------------------------------------------------------------------ TensorBoard, checkpoints
@pytest.mark.skipif(not HAVE_TB, reason="tensorboard not installed")
def test_tensorboard_logs_losses_and_env_terms(runs):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from auv_envs.tasks.options import PipelineFollowingOptions

    ea = EventAccumulator(str(runs["pipeline"] / "tensorboard"))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    for tag in ("train/approx_kl", "train/entropy_loss", "train/value_loss", "train/loss",
                "rollout/ep_rew_mean", "env/reward_term/cross_track", "env/reward_term/speed",
                "env/abs_cross_track_error_m", "eval/mean_return"):  # fmt: skip
        assert tag in tags, tag
    abs_y = [e.value for e in ea.Scalars("env/abs_cross_track_error_m")]
    term = [e.value for e in ea.Scalars("env/reward_term/cross_track")]
    assert len(abs_y) >= 2 and all(v > 0 for v in abs_y)
    # the logged term is the weighted contribution: -w |y_e| for the same steps
    w = dict(zip(*_weights(PipelineFollowingOptions), strict=True))["cross_track"]
    np.testing.assert_allclose(term, -w * np.asarray(abs_y), rtol=1e-5)


def _weights(options_cls):
    rw = options_cls.from_kwargs(**SHORT).reward_weights
    return rw.term_names(), rw.vector()


def test_mirror_lanes_model_acts_through_the_reflection(runs):
    from agents.mirror import LaneMirror

    env = formation_v0.parallel_env(**SHORT)
    policy = TrainedPolicy.load(runs["mirror"], env)
    assert policy.mirror is not None
    obs, _ = env.reset(seed=3)
    mirror = LaneMirror.of_task(env.unwrapped.task)
    acts = policy.act(obs)
    for k, name in ((1, "follower_1"), (2, "follower_2")):
        seen = mirror.observations(np.asarray(obs[name])[None], [k])
        expect = mirror.actions(policy.predict(seen), [k])[0]
        np.testing.assert_allclose(acts[name], expect, atol=1e-6)  # float32 batching
    left = np.flatnonzero(mirror.flip)
    assert left.size == 1 and not np.allclose(
        acts[env.possible_agents[left[0]]],
        policy.predict(np.asarray(obs[env.possible_agents[left[0]]])[None])[0],
    )
    with pytest.raises(ValueError, match="mirror_lanes"):
        resolve_config({**tiny_config("pipeline", mirror_lanes=True)})


def test_select_metric_must_exist_for_the_kind():
    with pytest.raises(ValueError, match="eval.select"):
        resolve_config({**tiny_config("pipeline"), "eval": {"select": "mean_abs_delta_s_m"}})
    with pytest.raises(ValueError, match="eval.select"):
        resolve_config({**tiny_config("formation_shared"), "eval": {"select": "gate_cost"}})
    cfg = resolve_config({**tiny_config("formation_shared"), "eval": {"select": "mean_return"}})
    assert cfg["eval"]["select"] == "mean_return"


def test_a_model_that_loses_vehicles_is_never_the_best():
    from train.callbacks import PeriodicEvalCallback

    base = {"mean_return": 0.0, "mean_abs_y_e_m": 1.0}
    results = iter([
        {**base, "mean_abs_delta_s_m": 5.0, "lost_frac": 0.0},
        {**base, "mean_abs_delta_s_m": 0.5, "lost_frac": 0.5},  # short lost episodes
        {**base, "mean_abs_delta_s_m": 4.0, "lost_frac": 0.0},
    ])  # fmt: skip
    kept = []
    cb = PeriodicEvalCallback(Path("/dev/null"), 1, lambda m: next(results), log=lambda s: None,
                              select="mean_abs_delta_s_m",
                              on_best=lambda m, metrics: kept.append(metrics))  # fmt: skip

    class Model:
        num_timesteps = 0
        logger = type("Logger", (), {"record": lambda *a: None, "dump": lambda *a: None})()

    cb.model = Model()
    cb.path = Path(tempfile.mkdtemp()) / "eval_log.csv"
    for _ in range(3):
        cb.evaluate_now()
    assert [m["mean_abs_delta_s_m"] for m in kept] == [5.0, 4.0]


def test_checkpoints_written(runs):
    ckpts = sorted(p.name for p in (runs["pipeline"] / "checkpoints").glob("model_*.zip"))
    steps = sorted(int(n[6:-4]) for n in ckpts)
    assert steps[0] == 256 and steps[-1] == 512  # every 256 steps, and the final state
    assert (runs["pipeline"] / "checkpoints" / "vecnormalize_512.pkl").is_file()


def _cli(argv: list[str]) -> int:
    return run_main(train_sb3.main, argv)


def test_overrides_resume_and_device(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({**tiny_config("pipeline"), "checkpoint_every_steps": 128}))
    out = tmp_path / "run"
    base = ["--out", str(out), "--no-progress-bar"]
    argv = [*base, "--config", str(cfg), "--total-timesteps", "256", "--num-envs", "4",
            "--set", "algo.hyperparameters.n_steps=16", "--set", "eval.every_steps=0",
            "--device", "auto"]  # fmt: skip
    assert _cli(argv) == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["algo"]["hyperparameters"]["n_steps"] == 16  # the override, as run
    assert saved["eval"]["every_steps"] == 0
    assert saved["device"] == resolve_device("auto")  # what it ran on, not "auto"
    rows1 = (out / "train_log.csv").read_text().splitlines()
    # a second run into the same folder must not silently replace it
    capsys.readouterr()
    assert _cli(argv) == 2
    assert "--resume" in capsys.readouterr().err
    # resume: the step counter continues from the newest checkpoint (256)
    assert _cli([*base, "--resume", "--seed", "3"]) == 2  # the run's config is kept
    assert "cannot change ['seed']" in capsys.readouterr().err
    assert _cli([*base, "--resume"]) == 2  # already at total_timesteps
    assert "--total-timesteps" in capsys.readouterr().err
    assert _cli([*base, "--resume", "--total-timesteps", "512"]) == 0
    result = json.loads((out / "eval.json").read_text())
    assert result["timesteps"] == 512 and result["training"]["resumed_from_steps"] == 256
    assert yaml.safe_load((out / "config.yaml").read_text())["total_timesteps"] == 512
    rows2 = (out / "train_log.csv").read_text().splitlines()
    assert rows2[: len(rows1)] == rows1 and len(rows2) > len(rows1)  # appended
    episodes = [int(r.split(",")[1]) for r in rows2[1:]]
    assert episodes == list(range(1, len(episodes) + 1))
    assert max(int(r.split(",")[0]) for r in rows2[1:]) > 256
    steps = {int(p.name[6:-4]) for p in (out / "checkpoints").glob("model_*.zip")}
    assert {128, 256, 384, 512} <= steps
    if HAVE_TB:
        assert len(list((out / "tensorboard").glob("events.out.tfevents.*"))) == 2


def test_sac_resume_restores_the_replay_buffer(tmp_path):
    import pickle

    cfg = {
        "env": {"kind": "pipeline", "options": dict(SHORT)},
        "algo": {
            "name": "SAC",
            "hyperparameters": {"buffer_size": 1000, "learning_starts": 40, "batch_size": 16},
            "policy_kwargs": {"net_arch": [8]},
        },  # fmt: skip
        "tensorboard": False,
        "checkpoint_every_steps": 0,
        "eval": {"episodes": 1, "options": {"episode_length_s": 2.0}},
    }
    path = tmp_path / "sac.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "sac"
    base = ["--out", str(out), "--no-progress-bar"]
    assert _cli([*base, "--config", str(path), "--total-timesteps", "100", "--num-envs", "2"]) == 0
    assert (out / "checkpoints" / "replay_buffer_100.pkl").is_file()
    assert _cli([*base, "--resume", "--total-timesteps", "160"]) == 0
    files = sorted(p.name for p in (out / "checkpoints").glob("replay_buffer_*.pkl"))
    assert files == ["replay_buffer_160.pkl"]  # only the latest kept
    buffer = pickle.loads((out / "checkpoints" / files[0]).read_bytes())
    assert buffer.pos == 160 // 2  # 50 rows from the first session + 30 after resuming


def test_apply_overrides():
    raw = tiny_config("pipeline")
    cfg = apply_overrides(
        raw,
        [
            "algo.hyperparameters.n_steps=512",
            "env.options.dt_s=0.2",
            "seed=7",
            "algo.policy_kwargs.net_arch=[16, 16]",
            "env.options.current.speed_mps=0.3",
            "env.options.current.direction_rad=0.5",
            "tensorboard=false",
        ],
    )
    assert cfg["algo"]["hyperparameters"]["n_steps"] == 512
    assert cfg["env"]["options"]["dt_s"] == 0.2 and cfg["seed"] == 7
    assert cfg["algo"]["policy_kwargs"]["net_arch"] == [16, 16]
    assert cfg["env"]["options"]["current"] == {"speed_mps": 0.3, "direction_rad": 0.5}
    assert cfg["tensorboard"] is False
    assert raw["algo"]["hyperparameters"]["n_steps"] == 32  # the input is not modified
    assert resolve_config(cfg)["algo"]["hyperparameters"]["n_steps"] == 512


@pytest.mark.parametrize(
    "override, words",
    [
        ("algos.name=SAC", ["unknown key 'algos'", "accepted", "'algo'"]),
        ("algo.hyperparams.n_steps=3", ["unknown key 'hyperparams'", "'hyperparameters'"]),
        ("seed.value=3", ["'seed' is a value"]),
        ("env.kind.x=3", ["'env.kind' is a value"]),
        ("n_steps", ["KEY=VALUE"]),
        ("env.options.pipeline.x=1", ["'env.options.pipeline' holds 'straight'"]),
        ("algo.hyperparameters.n_steps=[1", ["unreadable value"]),
    ],
)
def test_bad_overrides_are_named(override, words):
    raw = tiny_config("pipeline")
    raw["env"]["options"]["pipeline"] = "straight"
    with pytest.raises(ValueError) as e:
        apply_overrides(raw, [override])
    for w in words:
        assert w in str(e.value)


def test_unknown_deep_override_names_the_accepted_keys():
    cfg = apply_overrides(tiny_config("pipeline"), ["algo.hyperparameters.n_stepz=3"])
    with pytest.raises(ValueError, match=r"n_stepz.*accepted.*n_steps"):
        resolve_config(cfg)


def test_missing_device_is_an_error(tmp_path, capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(tiny_config("pipeline")))
    out = tmp_path / "o"
    assert _cli(["--config", str(cfg), "--out", str(out), "--device", "cuda"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: device 'cuda' is not available") and "available: cpu" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    with pytest.raises(ValueError, match="not a torch device name"):
        resolve_device("gpu")
    assert resolve_device("auto") == "cpu" and resolve_device("cpu") == "cpu"


def test_rejected_hyperparameter_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(tiny_config("pipeline")))
    out = tmp_path / "o"
    argv = ["--config", str(cfg), "--out", str(out), "--set", "algo.hyperparameters.batch_size=1"]
    assert _cli(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: algo.hyperparameters") and "batch_size" in err
    assert not out.exists()


def test_residual_kinds_resolve_with_defaults():
    cfg = resolve_config({**tiny_config("formation_residual")})
    assert cfg["env"]["leader_variant"] == "paper"  # as formation_shared
    assert "residual" not in cfg["env"]["options"]  # defaults of agents.residual apply
    cfg = resolve_config(
        {**tiny_config("pipeline_residual"), "env": {"kind": "pipeline_residual",
         "options": {**SHORT, "residual": {"path_variant": "current_aware"}}}}
    )  # fmt: skip
    assert cfg["env"]["options"]["residual"] == {"path_variant": "current_aware"}


def test_observation_normalisation_is_saved_and_applied(tmp_path):
    cfg = tiny_config("pipeline")
    cfg["normalize_observation"] = True
    out = train_tiny(tmp_path, "norm", cfg)
    for name in ("vecnormalize.pkl", "best_vecnormalize.pkl"):
        assert (out / name).is_file(), name
    env = gym.make("auv_envs/PipelineFollowing-v0", **SHORT)
    obs, _ = env.reset(seed=5)
    last = TrainedPolicy.load(out, env)
    best = TrainedPolicy.load(out / "best_model.zip", env)
    assert last.obs_normalizer is not None and best.obs_normalizer is not None
    # the statistics are applied: the raw observation gives another action
    raw, _ = last.model.predict(obs[None], deterministic=True)
    normed, _ = last.model.predict(last.obs_normalizer.normalize_obs(obs[None]), deterministic=True)
    np.testing.assert_allclose(last.act(obs), np.clip(normed[0], -1, 1), rtol=1e-6)
    assert not np.allclose(raw, normed)
    (out / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="vecnormalize.pkl"):
        TrainedPolicy.load(out, env)


def _config_files() -> list[str]:
    from train.config import CONFIG_DIR

    out = []
    for p in sorted(CONFIG_DIR.glob("*.yaml")):
        if yaml.safe_load(p.read_text()).get("trainer") not in ("rllib", "mappo"):
            out.append(p.name)  # train.train_rllib's and train.train_mappo's have their own
    return out


@pytest.mark.parametrize("name", _config_files())
def test_every_shipped_config_trains_and_evaluates(tmp_path, name):
    """Each config of train/configs, as shipped but for the budget: a few hundred steps, the
    periodic evaluation, the best model and the final test evaluation."""
    from train.config import CONFIG_DIR

    raw = yaml.safe_load((CONFIG_DIR / name).read_text())
    algo = raw["algo"]["name"].upper()
    small = ["algo.hyperparameters.batch_size=32"]
    if algo == "PPO":
        small += ["algo.hyperparameters.n_steps=64", "algo.hyperparameters.n_epochs=1"]
    else:
        small += ["algo.hyperparameters.learning_starts=64"]
    sets = small + ["env.options.episode_length_s=5.0", "eval.every_steps=128",
                    "eval.test_episodes=1", "checkpoint_every_steps=0",
                    "tensorboard=false"]  # fmt: skip
    if raw.get("pretrain") is not None:  # a small warm start: 256 expert steps, one epoch
        sets += ["pretrain.steps=256", "pretrain.epochs=1", "pretrain.holdout_envs=1",
                 "pretrain.dagger_steps=64"]  # fmt: skip
    n_envs = 2
    mixture = raw["env"].get("mixture")
    if mixture:  # one scenario per entry; failure times inside the 5 s episodes
        n_envs = max(n_envs, len(mixture))
        for entry in mixture:
            if "leader_failure_time" in entry.get("options", {}):
                entry["options"]["leader_failure_time"] = [1.0, 4.0]
        sets.append(f"env.mixture={json.dumps(mixture)}")
    argv = ["--config", str(CONFIG_DIR / name), "--out", str(tmp_path / "run"),
            "--total-timesteps", "256", "--num-envs", str(n_envs), "--eval-episodes", "1",
            "--no-progress-bar"]  # fmt: skip
    for s in sets:
        argv += ["--set", s]
    assert train_sb3.main(argv) == 0
    result = json.loads((tmp_path / "run" / "eval.json").read_text())
    assert {"trained", "trained_best"} <= set(result["policies"])
    for m in result["policies"].values():
        assert np.isfinite(m["mean_return"])
    policy = TrainedPolicy.load(tmp_path / "run", make_eval_task_for(result))
    assert policy is not None


def make_eval_task_for(result: dict):
    from baselines.env_factory import make_eval_task

    return make_eval_task(result["kind"], 1, result["eval_options"])


# ------------------------------------------------------------------ the budget and the last logs
def test_rounded_budget():
    assert train_sb3.rounded_budget(20_000, 0, 2048, 1) == (20_480, 10)
    assert train_sb3.rounded_budget(20_000, 0, 1024, 8) == (24_576, 3)
    assert train_sb3.rounded_budget(4096, 0, 2048, 1) == (4096, 2)
    assert train_sb3.rounded_budget(100, 0, 32, 4) == (128, 1)
    assert train_sb3.rounded_budget(1000, 512, 32, 4) == (1024, 4)  # resumed at 512


@pytest.mark.skipif(not HAVE_TB, reason="tensorboard not installed")
def test_short_run_says_the_rounded_budget_and_logs_everything(tmp_path, capsys):
    """One rollout (100 steps round up to 128 = 32 x 4): the update's losses and the final
    evaluation reach TensorBoard (SB3 writes its logs before each update, so without a flush at
    the end a one-rollout run has none), and the final eval/* equal eval_log.csv's last row."""
    import csv

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cfg = tiny_config("pipeline")
    cfg["eval"] = {**cfg["eval"], "every_steps": 0}
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    argv = ["--config", str(cfg_path), "--out", str(out), "--set", "total_timesteps=100",
            "--num-envs", "4", "--no-progress-bar"]  # fmt: skip
    assert train_sb3.main(argv) == 0
    stdout = capsys.readouterr().out
    line = "total_timesteps 100 rounds up to 128 (1 rollouts of 32 x 4 envs)"
    assert line in stdout, stdout
    ea = EventAccumulator(str(out / "tensorboard"))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    for tag in ("train/value_loss", "train/approx_kl", "eval/mean_return", "eval/mean_abs_y_e_m"):
        assert tag in tags, (tag, sorted(tags))
    (final,) = ea.Scalars("eval/mean_return")
    assert final.step == 128
    with (out / "eval_log.csv").open() as f:
        last = list(csv.DictReader(f))[-1]
    assert int(last["timesteps"]) == 128
    assert final.value == pytest.approx(float(last["mean_return"]), rel=1e-6)


def test_a_whole_number_of_rollouts_says_nothing():
    class Model:
        n_steps, n_envs = 32, 4

    assert train_sb3.budget_note({"total_timesteps": 256}, Model(), 0) is None
    assert "rounds up to 384" in train_sb3.budget_note({"total_timesteps": 257}, Model(), 0)
