"""``train.train_rllib`` and ``agents.rllib_policy``: config validation, the env adapter and the
command line without Ray (these run in the main suite), and one tiny training iteration per
leader mode with checkpoint, load and an episode played by the loaded policies (these need
``pip install -e ".[rllib]"``; ``.ci/rllib_smoke.sh`` runs them in a venv of their own)."""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pytest
import yaml

from auv_envs import formation_v0
from train import train_rllib as tr

TINY_OPTIONS = {"max_cycles": 40}


def tiny_config(leader: str = "learned", **top) -> dict:
    """A config whose one iteration takes a few seconds (200 env steps, 0 remote runners)."""
    raw = {
        "trainer": "rllib",
        "env": {"leader": leader, "reward_scale": 0.01, "options": dict(TINY_OPTIONS)},
        "algo": {
            "name": "PPO",
            "hyperparameters": {
                "train_batch_size_per_learner": 200,
                "minibatch_size": 100,
                "num_epochs": 1,
                "vf_clip_param": 1000.0,
            },
            "model": {"fcnet_hiddens": [16, 16]},
        },
        "ray": {"num_env_runners": 0, "num_cpus": 1},
        "iterations": 1,
        "checkpoint_every": 0,
        "eval": {"episodes": 2},
    }
    raw.update(top)
    return raw


# ---------------------------------------------------------------------- without Ray
def test_shipped_config_resolves():
    cfg = tr.load_config(tr.CONFIG_DIR / "rllib_formation.yaml")
    assert cfg["trainer"] == "rllib"
    assert cfg["env"]["reward_scale"] == pytest.approx(0.01)
    # the fix for the value loss at the clip: a value clip well above RLlib's default of 10
    assert cfg["algo"]["hyperparameters"]["vf_clip_param"] > 10
    assert tr.module_ids(cfg) == ("leader", "follower")


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"iterationz": 3}, ["iterationz", "accepted"]),
        ({"env": {"leader": "robot"}}, ["env.leader", "analytic"]),
        ({"env": {"reward_scale": 0.0}}, ["env.reward_scale", "> 0"]),
        ({"env": {"options": {"pipelinez": "paper"}}}, ["env.options", "pipelinez"]),
        ({"algo": {"name": "SAC"}}, ["algo.name", "PPO"]),
        ({"algo": {"name": "PPO", "hyperparameters": {"lrr": 1.0}}}, ["lrr", "lr"]),
        (
            {
                "algo": {
                    "name": "PPO",
                    "hyperparameters": {"minibatch_size": 500, "train_batch_size_per_learner": 200},
                }
            },
            ["minibatch_size", "at most"],
        ),  # fmt: skip
        ({"ray": {"num_env_runners": -1}}, ["ray.num_env_runners", ">= 0"]),
        ({"ray": {"adress": "auto"}}, ["adress", "address"]),
        ({"trainer": "sb3"}, ["trainer", "rllib"]),
        ({"eval": {"episodes": -1}}, ["eval.episodes", ">= 0"]),
        ({"ray": {"sample_timeout_s": 0}}, ["ray.sample_timeout_s", "> 0"]),
        ({"ray": {"sample_timeout_s": "long"}}, ["ray.sample_timeout_s", "> 0"]),
        ({"ray": {"sample_timeout_s": float("inf")}}, ["ray.sample_timeout_s", "finite"]),
    ],
)
def test_bad_config_names_the_key(change, words):
    raw = tiny_config()
    raw.update(change)
    with pytest.raises(ValueError) as e:
        tr.resolve_config(raw)
    for w in words:
        assert w in str(e.value)


def test_command_line_mistake_is_one_line_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(tiny_config(env={"leader": "robot"})))
    out = tmp_path / "run"
    assert tr.main(["--config", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: env.leader")
    assert not out.exists()


def test_missing_ray_gives_the_install_command(tmp_path, capsys, monkeypatch):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(tiny_config()))
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ModuleNotFoundError
    monkeypatch.setitem(sys.modules, "ray.rllib", None)
    out = tmp_path / "run"
    assert tr.main(["--config", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'ray'" in err[0] and ".[rllib]" in err[0]
    assert not out.exists()


def test_help_needs_no_ray(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(SystemExit) as e:
        tr.parse_args(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "--address" in text and "--num-env-runners" in text


def test_usage_error_is_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert tr.main(["--out", str(out), "--iterations", "many"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "--iterations" in err[0]
    assert tr.main(["--out", str(out), "--iterations", "0"]) == 2
    assert "iterations must be an integer >= 1" in capsys.readouterr().err
    assert not out.exists()


def test_command_line_overrides():
    args = tr.parse_args(["--out", "x", "--address", "auto", "--num-env-runners", "4",
                          "--iterations", "7", "--seed", "3"])  # fmt: skip
    cfg = tr.load_config(tr.CONFIG_DIR / "rllib_formation.yaml", args)
    assert cfg["ray"]["address"] == "auto" and cfg["ray"]["num_env_runners"] == 4
    assert cfg["iterations"] == 7 and cfg["seed"] == 3


def test_set_overrides_like_train_sb3():
    args = tr.parse_args(["--out", "x", "--set", "ray.sample_timeout_s=300",
                          "--set", "algo.hyperparameters.lr=1e-4", "--set", "iterations=9",
                          "--set", "env.options.pipeline=s_curve", "--set", "algo.model={}",
                          "--iterations", "7"])  # fmt: skip
    cfg = tr.load_config(tr.CONFIG_DIR / "rllib_formation.yaml", args)
    assert cfg["ray"]["sample_timeout_s"] == 300.0
    assert cfg["algo"]["hyperparameters"]["lr"] == pytest.approx(1e-4)
    assert cfg["env"]["options"]["pipeline"] == "s_curve"
    assert cfg["algo"]["model"] == {}
    assert cfg["iterations"] == 7  # the dedicated flag is applied after --set
    assert tr.resolve_config(tiny_config())["ray"]["sample_timeout_s"] == 60.0  # RLlib's


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("iterationz=3", ["unknown key 'iterationz'", "iterations"]),
        ("ray.timeout=3", ["unknown key 'timeout' in 'ray'", "sample_timeout_s"]),
        ("ray.sample_timeout_s=0", ["ray.sample_timeout_s", "> 0"]),
        ("seed.x=1", ["'seed' is a value"]),
        ("ray.num_cpus.x=1", ["'ray.num_cpus' is a value"]),
        ("algo.hyperparameters.lrr=1", ["lrr", "accepted"]),
        ("nokey", ["KEY=VALUE"]),
    ],
)
def test_bad_set_is_one_error_line(tmp_path, capsys, override, words):
    out = tmp_path / "run"
    assert tr.main(["--out", str(out), "--set", override]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    for w in words:
        assert w in err[0], (w, err[0])
    assert not out.exists()


def test_an_iteration_without_samples_is_an_error():
    cfg = tr.resolve_config(tiny_config(ray={"sample_timeout_s": 30.0}))
    assert tr.check_sampled({"iteration": 1, "env_steps": 200.0}, None, cfg) == 200.0
    assert tr.check_sampled({"iteration": 2, "env_steps": 400.0}, 200.0, cfg) == 400.0
    for row, before in [({"iteration": 1, "env_steps": None}, None),
                        ({"iteration": 1, "env_steps": 0.0}, None),
                        ({"iteration": 3, "env_steps": 400.0}, 400.0)]:  # fmt: skip
        with pytest.raises(tr.NoSamplesError) as e:
            tr.check_sampled(row, before, cfg)
        text = str(e.value)
        assert f"iteration {row['iteration']} sampled no env steps" in text
        assert "ray.sample_timeout_s (30 s)" in text and "--set ray.sample_timeout_s=" in text
    assert issubclass(tr.NoSamplesError, ValueError)  # one error line through run_main


def test_training_stops_before_the_checkpoint_when_nothing_is_sampled(tmp_path, monkeypatch):
    """The training loop with a stand-in for Ray and RLlib whose iterations sample nothing (as
    RLlib's after its sample timeout): NoSamplesError, no checkpoint, no eval.json."""
    import types

    saved, stopped = [], []

    class Algo:
        def train(self):
            return {"env_runners": {"num_env_steps_sampled_lifetime": 0}}

        def save_to_path(self, path):
            saved.append(path)

        def stop(self):
            stopped.append(True)

    fake_ray = types.ModuleType("ray")
    fake_ray.is_initialized = lambda: True
    fake_ray.shutdown = lambda: None
    registry = types.ModuleType("ray.tune.registry")
    registry.register_env = lambda name, creator: None
    monkeypatch.setitem(sys.modules, "ray", fake_ray)
    monkeypatch.setitem(sys.modules, "ray.tune", types.ModuleType("ray.tune"))
    monkeypatch.setitem(sys.modules, "ray.tune.registry", registry)
    monkeypatch.setattr(
        tr, "build_algo_config", lambda cfg: types.SimpleNamespace(build_algo=lambda: Algo())
    )
    cfg = tr.resolve_config(tiny_config(iterations=3, checkpoint_every=1))
    with pytest.raises(tr.NoSamplesError, match="iteration 1 sampled no env steps"):
        tr.train(cfg, tmp_path / "run", log=lambda s: None)
    assert saved == [] and stopped == [True]
    assert not (tmp_path / "run" / "eval.json").exists()
    assert not (tmp_path / "run" / "checkpoint").exists()


def test_agents_exports_rllib_policy_lazily():
    import subprocess

    code = (
        "import sys, agents, agents.rllib_policy as m; "
        "assert agents.RLlibPolicy is m.RLlibPolicy and 'RLlibPolicy' in agents.__all__; "
        "assert 'ray' not in sys.modules and 'torch' not in sys.modules, 'imported eagerly'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_analytic_leader_adapter_exposes_followers_with_scaled_rewards():
    from agents import AnalyticPolicy

    scale = 0.25
    env = tr.RLlibFormationAdapter(TINY_OPTIONS, "analytic", "feedforward", scale)
    ref = formation_v0.parallel_env(**TINY_OPTIONS)
    ref_leader = AnalyticPolicy(ref, variant="feedforward")
    assert env.possible_agents == ["follower_1", "follower_2"]
    obs, _ = env.reset(seed=5)
    ref_obs, _ = ref.reset(seed=5)
    assert set(obs) == {"follower_1", "follower_2"}
    rng = np.random.default_rng(0)
    for _ in range(10):
        acts = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(acts)
        lead = ref_leader.act({"leader_0": ref_obs["leader_0"]})
        ref_obs, ref_rew, *_ = ref.step({**acts, **lead})
        for a in acts:
            np.testing.assert_array_equal(obs[a], ref_obs[a])
            assert rew[a] == pytest.approx(scale * ref_rew[a], rel=1e-12)
        assert set(term) == set(acts)


def test_module_mapping():
    assert tr.module_of("leader_0") == "leader"
    assert tr.module_of("follower_1") == tr.module_of("follower_7") == "follower"


def test_not_an_rllib_run(tmp_path):
    from agents.rllib_policy import is_rllib_run, resolve_rllib_run

    (tmp_path / "model.zip").write_bytes(b"")
    (tmp_path / "config.yaml").write_text("env: {kind: pipeline}\n")
    assert not is_rllib_run(tmp_path)
    with pytest.raises(FileNotFoundError, match="no RLlib checkpoint"):
        resolve_rllib_run(tmp_path)


# ---------------------------------------------------------------------- with Ray
@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.rllib")
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def learned_run(local_ray, tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib") / "learned"
    cfg = tr.resolve_config(tiny_config(checkpoint_every=1, iterations=2))
    tr.check_with_ray(cfg)
    result = tr.train(cfg, out, log=lambda s: None)
    return out, cfg, result


def test_training_writes_run_folder(learned_run, local_ray):
    out, cfg, result = learned_run
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved == cfg
    assert (out / "checkpoint" / "rllib_checkpoint.json").is_file()
    assert (out / "checkpoints" / "iter_000001" / "rllib_checkpoint.json").is_file()
    rows = list(csv.DictReader((out / "progress.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert float(rows[-1]["env_steps"]) >= 400  # 2 iterations x 200 env steps
    for m in ("leader", "follower"):
        assert float(rows[-1][f"{m}_vf_loss_unclipped"]) >= 0
    ev = json.loads((out / "eval.json").read_text())
    assert set(ev["policies"]) == {"trained", "analytic_paper", "analytic_feedforward"}
    assert ev["training"]["versions"]["ray"] == local_ray.__version__
    assert result["policies"]["trained"]["mean_length_s"] > 0


def test_loaded_policy_flies_an_episode(learned_run):
    from agents.rllib_policy import RLlibPolicy, is_rllib_run

    out, cfg, _ = learned_run
    assert is_rllib_run(out) and is_rllib_run(out / "checkpoints" / "iter_000001")
    env = formation_v0.parallel_env(**TINY_OPTIONS)
    policy = RLlibPolicy.load(out, env)
    obs, _ = env.reset(seed=1)
    policy.reset(seed=1)
    steps, first = 0, None
    while env.agents:
        acts = policy.act(obs)
        first = acts if first is None else first
        assert set(acts) == set(obs)
        for a in acts.values():
            assert a.shape == (3,) and np.all(np.abs(a) <= 1.0)
        obs, *_ = env.step(acts)
        steps += 1
    assert steps == TINY_OPTIONS["max_cycles"]
    # two distinct modules: the leader's and the followers' actions come from different nets
    assert not np.allclose(first["leader_0"], first["follower_1"])
    # batched task (the benchmark's path): the same actions as the dict form
    from baselines.env_factory import make_eval_task

    task = make_eval_task("formation", 2, TINY_OPTIONS)
    batch_policy = RLlibPolicy.load(out / "checkpoint", task)
    bobs, _ = task.reset(seeds=np.array([1, 2]))
    env_obs, _ = env.reset(seed=1)
    d = policy.act(env_obs)
    b = batch_policy.act(bobs)
    for i, name in enumerate(env.possible_agents):
        np.testing.assert_allclose(b[0, i], d[name], rtol=0, atol=1e-6)  # float32 nets


def test_checkpoints_restore_their_own_weights(learned_run):
    import torch

    from agents.rllib_policy import RLlibPolicy

    out, _, _ = learned_run
    env = formation_v0.parallel_env(**TINY_OPTIONS)
    final = RLlibPolicy.load(out, env).modules["follower"].state_dict()
    early = RLlibPolicy.load(out / "checkpoints" / "iter_000001", env).modules["follower"]
    # one more PPO update lies between the two checkpoints: some weight has changed
    changed = [k for k, v in early.state_dict().items() if not torch.equal(v, final[k])]
    assert changed


def test_wrong_fleet_is_refused(learned_run):
    from agents.rllib_policy import RLlibPolicy

    out, _, _ = learned_run
    env = formation_v0.parallel_env(n_followers=3, **TINY_OPTIONS)
    with pytest.raises(ValueError, match="observation space mismatch"):
        RLlibPolicy.load(out, env)


def test_analytic_leader_run(local_ray, tmp_path):
    from agents import AnalyticPolicy
    from agents.rllib_policy import RLlibPolicy

    cfg = tr.resolve_config(tiny_config("analytic", eval={"episodes": 0}))
    cfg["env"]["leader_variant"] = "feedforward"
    tr.train(cfg, tmp_path / "run", log=lambda s: None)
    leader_dir = tmp_path / "run" / "checkpoint" / "learner_group" / "learner" / "rl_module"
    assert sorted(p.name for p in leader_dir.iterdir() if p.is_dir()) == ["follower"]
    env = formation_v0.parallel_env(**TINY_OPTIONS)
    policy = RLlibPolicy.load(tmp_path / "run", env)
    analytic = AnalyticPolicy(env, variant="feedforward")
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        acts = policy.act(obs)
        np.testing.assert_array_equal(acts["leader_0"], analytic.act(obs)["leader_0"])
        obs, *_ = env.step(acts)


def test_checks_before_ray_starts(tmp_path):
    """A bad env option, an existing run and a dead cluster address are one-line errors
    raised before Ray starts or anything is written."""
    from train import train_rllib as tr

    cfg = {"env": {"options": {"pipeline": "nope"}}}
    with pytest.raises(ValueError, match=r"env.options: pipeline must be one of"):
        tr.check_env_builds(cfg)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("trainer: rllib\n")
    with pytest.raises(ValueError, match="--overwrite"):
        tr.check_fresh_run(run, overwrite=False)
    tr.check_fresh_run(run, overwrite=True)
    tr.check_fresh_run(tmp_path / "new", overwrite=False)
    with pytest.raises(ValueError, match="cannot reach the Ray cluster"):
        tr.check_address("127.0.0.1:1", timeout_s=2.0)  # a port nobody listens on
    tr.check_address(None)
    tr.check_address("auto")
