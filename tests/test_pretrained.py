"""The shipped models of agents/pretrained/: they load by name, run, and reproduce their
saved evaluation; train.ship writes that layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents import TrainedPolicy  # noqa: E402
from agents.trained import (  # noqa: E402
    PRETRAINED_DIR,
    pretrained_names,
    shipped_model_file,
    withdrawn_models,
)
from baselines.env_factory import make_eval_task  # noqa: E402
from baselines.evaluation import run_episodes  # noqa: E402
from train import ship as ship_mod  # noqa: E402

SHIPPED = pretrained_names()
#: what the issue asks to ship: a single-AUV model, a residual one, shared followers, a gate
REQUIRED_KINDS = {"pipeline", "pipeline_residual", "formation_residual", "leader_gate"}


def _config(name: str) -> dict:
    return yaml.safe_load((PRETRAINED_DIR / name / "config.yaml").read_text())


def _needs_extras(name: str) -> None:
    """Skip when the shipped model ``name`` needs an optional package that is missing (a MAPPO
    fleet: torchrl)."""
    if ship_mod.is_mappo_config(_config(name)):
        pytest.importorskip("torchrl")


def _mappo_names() -> list[str]:
    return [name for name in SHIPPED if ship_mod.is_mappo_config(_config(name))]


def test_registry_lists_exactly_the_shipped_folders():
    registry = yaml.safe_load((PRETRAINED_DIR / "registry.yaml").read_text()) or {}
    withdrawn = withdrawn_models()
    assert set(registry) - set(withdrawn) == set(SHIPPED)
    kinds = {registry[name]["kind"] for name in SHIPPED}
    assert REQUIRED_KINDS <= kinds, f"missing shipped kinds {REQUIRED_KINDS - kinds}"


@pytest.mark.parametrize("name", sorted(withdrawn_models()))
def test_a_withdrawn_model_names_its_replacement(name):
    """A withdrawn model has no folder; loading it by name says why it went and which shipped
    model replaces it."""
    gone = withdrawn_models()[name]
    assert not (PRETRAINED_DIR / name).exists()
    assert gone["replaced_by"] in SHIPPED and gone["reason"]
    task = make_eval_task("formation_shared", 1, {"episode_length_s": 1.0})
    with pytest.raises(FileNotFoundError, match=f"withdrawn.*{gone['replaced_by']}"):
        TrainedPolicy.load(name, task)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_files(name):
    folder = PRETRAINED_DIR / name
    assert shipped_model_file(folder).stat().st_size <= ship_mod.MAX_MODEL_BYTES
    cfg = _config(name)
    assert int((folder / "seed").read_text()) == cfg["seed"]
    ev = json.loads((folder / "evaluation.json").read_text())
    assert "auv_envs" in ev["versions"] and ev["episodes"] >= 1
    assert json.loads((folder / "eval.json").read_text())["training"]["wall_time_s"] <= 15 * 60


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_runs_one_deterministic_episode(name):
    _needs_extras(name)
    cfg = _config(name)
    kind = ship_mod.env_kind_of(cfg)
    opts = {**cfg["env"]["options"], "episode_length_s": 20.0}
    runs = []
    for _ in range(2):
        task = make_eval_task(kind, 1, opts)
        policy = TrainedPolicy.load(name, task)
        ro = run_episodes(task, policy, np.array([123]))
        assert np.isfinite(ro.y_e).all() and not ro.lost.any()
        runs.append(ro)
    np.testing.assert_array_equal(runs[0].y_e, runs[1].y_e)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_reproduces_its_evaluation(name):
    _needs_extras(name)
    saved = json.loads((PRETRAINED_DIR / name / "evaluation.json").read_text())
    again = ship_mod.evaluate_shipped(PRETRAINED_DIR / name)
    for key, value in saved["metrics"].items():
        if isinstance(value, float) and np.isfinite(value):
            assert again[key] == pytest.approx(value, rel=1e-6, abs=1e-9), key


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_is_safe_on_its_validation_and_test_episodes(name):
    """What train.ship checks before it ships, held by every shipped model: no validation or
    test episode of its config collides, grounds or loses a vehicle."""
    _needs_extras(name)
    assert ship_mod.unsafe_episodes(shipped_model_file(PRETRAINED_DIR / name)) == []


@pytest.mark.parametrize("name", _mappo_names())
def test_a_shipped_mappo_fleet_loads_by_name_everywhere(name):
    """A shipped MAPPO fleet (registry algo MAPPO) loads by name as MAPPOPolicy, through
    TrainedPolicy.load and as the benchmark's --runs NAME, all acting alike."""
    pytest.importorskip("torchrl")
    from agents.mappo_policy import MAPPOPolicy
    from baselines.benchmark import policy_specs

    registry = yaml.safe_load((PRETRAINED_DIR / "registry.yaml").read_text())
    assert registry[name]["algo"] == "MAPPO" and registry[name]["kind"] == "formation"
    task = make_eval_task("formation", 2, {**_config(name)["env"]["options"],
                                           "episode_length_s": 5.0})  # fmt: skip
    obs, _ = task.reset(seeds=np.array([3, 4]))
    (spec,) = policy_specs({"variants": [], "runs": [name], "baselines": False,
                            "tuned": False, "device": "cpu"})  # fmt: skip
    assert spec.name == name and spec.trained
    acts = []
    for policy in (MAPPOPolicy.load(name, task), TrainedPolicy.load(name, task), spec.make(task)):
        assert isinstance(policy, MAPPOPolicy)
        policy.reset(seed=3)
        acts.append(policy.act(obs))
    np.testing.assert_array_equal(acts[0], acts[1])
    np.testing.assert_array_equal(acts[0], acts[2])


def _benchmark(tmp_path: Path, position_noise_m: float) -> Path:
    """A two-scenario benchmark config: a short single-AUV scenario (held out) with the given
    start noise, and a formation one that a single-AUV model does not fly."""
    cfg = {
        "episodes": 2,
        "seed": 20000,
        "scenarios": [
            {"name": "short_pipe", "env": "pipeline", "split": "heldout",
             "options": {"episode_length_s": 3.0, "position_noise_m": position_noise_m}},
            {"name": "short_formation", "env": "formation", "split": "train", "episodes": 1,
             "options": {"episode_length_s": 3.0}},
        ],
    }  # fmt: skip
    path = tmp_path / f"bench_{position_noise_m:g}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_ship_writes_the_layout(tmp_path):
    """train.ship on a tiny run: the folder, the registry entry, the reproducible evaluation."""
    from test_train import tiny_config, train_tiny

    run = train_tiny(tmp_path, "tiny", tiny_config("pipeline"))
    dest = tmp_path / "pretrained"
    dest.mkdir()
    (dest / "registry.yaml").write_text("# header kept\n{}\n")
    folder = ship_mod.ship(run, "tiny_ppo", description="a test", episodes=2, dest=dest,
                           benchmark=_benchmark(tmp_path, 1.0))  # fmt: skip
    for f in ("model.zip", "config.yaml", "eval.json", "best.json", "seed", "evaluation.json"):
        assert (folder / f).is_file(), f
    text = (dest / "registry.yaml").read_text()
    assert text.startswith("# header kept")
    entry = yaml.safe_load(text)["tiny_ppo"]
    assert entry["kind"] == "pipeline" and entry["description"] == "a test"
    best = json.loads((run / "best.json").read_text())
    assert entry["timesteps"] == best["timesteps"] and entry["model"] == "best"
    assert (folder / "model.zip").read_bytes() == (run / "best_model.zip").read_bytes()
    saved = json.loads((folder / "evaluation.json").read_text())
    again = ship_mod.evaluate_shipped(folder)
    assert again["mean_abs_y_e_m"] == pytest.approx(saved["metrics"]["mean_abs_y_e_m"], rel=1e-9)
    with pytest.raises(ValueError, match="exists"):
        ship_mod.ship(run, "tiny_ppo", episodes=2, dest=dest, benchmark=None)
    for bad in ("bad name!", ".", "..", ".hidden"):
        with pytest.raises(ValueError, match="--name"):
            ship_mod.ship(run, bad, episodes=2, dest=dest, overwrite=True, benchmark=None)
    assert (dest / "tiny_ppo" / "model.zip").is_file()  # nothing above or beside it was touched
    (dest / "stray").mkdir()
    with pytest.raises(ValueError, match="no model.zip"):
        ship_mod.ship(run, "stray", episodes=2, dest=dest, overwrite=True, benchmark=None)
    # an empty registry file is an empty registry; a broken one stops before anything is written
    (dest / "registry.yaml").write_text("")
    ship_mod.ship(run, "again", episodes=1, dest=dest, benchmark=None)
    assert set(yaml.safe_load((dest / "registry.yaml").read_text())) == {"again"}
    (dest / "registry.yaml").write_text("- a list\n")
    with pytest.raises(ValueError, match="registry"):
        ship_mod.ship(run, "third", episodes=1, dest=dest, benchmark=None)
    assert not (dest / "third").exists()
    with pytest.raises(FileNotFoundError, match="missing"):
        ship_mod.ship(Path(tmp_path / "nothing"), "x", dest=dest)


def test_reevaluate_rewrites_the_evaluation_and_the_registry(tmp_path):
    """train.ship.reevaluate on a copy of a shipped model whose saved figures were tampered
    with: it reports the changed metric, restores it in evaluation.json and the registry."""
    import shutil

    name = "ppo_pipeline"
    shutil.copytree(PRETRAINED_DIR / name, tmp_path / name)
    path = tmp_path / name / "evaluation.json"
    evaluation = json.loads(path.read_text())
    true = evaluation["metrics"]["mean_abs_y_e_m"]
    evaluation["metrics"]["mean_abs_y_e_m"] = 99.0
    path.write_text(json.dumps(evaluation))
    (tmp_path / "registry.yaml").write_text("# header\n" + yaml.safe_dump({name: {"test": {}}}))
    changed = ship_mod.reevaluate(name, dest=tmp_path)
    assert changed["mean_abs_y_e_m"][0] == 99.0
    assert changed["mean_abs_y_e_m"][1] == pytest.approx(true, rel=1e-6)
    again = json.loads(path.read_text())["metrics"]["mean_abs_y_e_m"]
    assert again == pytest.approx(true, rel=1e-6)
    text = (tmp_path / "registry.yaml").read_text()
    assert text.startswith("# header")
    assert yaml.safe_load(text)[name]["test"]["mean_abs_y_e_m"] == pytest.approx(true, rel=1e-6)
    with pytest.raises(FileNotFoundError, match="not_shipped"):
        ship_mod.reevaluate("not_shipped", dest=tmp_path)


def test_ship_refuses_a_model_that_loses_a_vehicle(tmp_path):
    """A run whose validation and test episodes lose the vehicle (its config's start noise
    raised far beyond the lost distance) is not shipped: the error names the episodes, nothing is
    written; the same run with its own config ships (the check is what refuses)."""
    import shutil

    from test_train import tiny_config, train_tiny

    run = train_tiny(tmp_path, "tiny", tiny_config("pipeline"))
    assert ship_mod.unsafe_episodes(run / "best_model.zip") == []
    unsafe = tmp_path / "unsafe"
    shutil.copytree(run, unsafe)
    cfg = yaml.safe_load((unsafe / "config.yaml").read_text())
    cfg["eval"]["options"]["position_noise_m"] = 5000.0  # starts far beyond lost_distance_m
    (unsafe / "config.yaml").write_text(yaml.safe_dump(cfg))
    dest = tmp_path / "pretrained"
    dest.mkdir()
    with pytest.raises(ship_mod.UnsafeModelError, match="refusing to ship") as err:
        ship_mod.ship(unsafe, "unsafe_ppo", episodes=1, dest=dest, benchmark=None)
    n_val, n_test = cfg["eval"]["episodes"], cfg["eval"]["test_episodes"]
    assert len(err.value.episodes) == n_val + n_test
    assert err.value.episodes[0] == f"validation episode seed {cfg['eval']['seed']}: lost vehicle"
    assert f"test episode seed {cfg['eval']['test_seed']}: lost vehicle" in str(err.value)
    assert not (dest / "unsafe_ppo").exists() and not (dest / "registry.yaml").exists()
    ship_mod.ship(run, "safe_ppo", episodes=1, dest=dest, benchmark=None)
    assert (dest / "safe_ppo" / "model.zip").is_file()


def test_ship_refuses_a_model_that_loses_a_vehicle_on_a_benchmark_episode(tmp_path):
    """A model safe on its own validation and test episodes is still not shipped when a
    benchmark scenario (here a held-out one with starts far beyond the lost distance) loses its
    vehicle: the error names the scenario, its split and each episode's seed; a formation
    scenario is not flown by a single-AUV model; --benchmark-episodes caps the episodes and is
    checked before anything flies."""
    from test_train import tiny_config, train_tiny

    run = train_tiny(tmp_path, "tiny", tiny_config("pipeline"))
    model = run / "best_model.zip"
    unsafe_bench = _benchmark(tmp_path, 5000.0)
    assert ship_mod.unsafe_episodes(model) == []
    assert ship_mod.unsafe_benchmark_episodes(model, _benchmark(tmp_path, 1.0)) == []
    bad = ship_mod.unsafe_benchmark_episodes(model, unsafe_bench)
    assert bad == [f"benchmark short_pipe (heldout) episode seed {20000 + i}: lost vehicle"
                   for i in range(2)]  # fmt: skip
    assert len(ship_mod.unsafe_benchmark_episodes(model, unsafe_bench, max_episodes=1)) == 1
    dest = tmp_path / "pretrained"
    dest.mkdir()
    with pytest.raises(ship_mod.UnsafeModelError, match="short_pipe"):
        ship_mod.ship(run, "bench_unsafe", episodes=1, dest=dest, benchmark=unsafe_bench)
    assert not (dest / "bench_unsafe").exists() and not (dest / "registry.yaml").exists()
    for n in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="--benchmark-episodes"):
            ship_mod.ship(run, "x", dest=dest, benchmark=unsafe_bench, benchmark_episodes=n)
    with pytest.raises(FileNotFoundError, match="--benchmark"):
        ship_mod.ship(run, "x", dest=dest, benchmark=tmp_path / "missing.yaml")


def test_episode_failures_names_each_failure_of_each_episode():
    """episode_failures reads the rollout's per-step flags, only at recorded steps."""
    from types import SimpleNamespace

    T, E, V = 4, 3, 2
    flags = {k: np.zeros((T, E, V), dtype=bool) for k in ("collision", "grounded", "lost_vehicle")}
    active = np.ones((T, E), dtype=bool)
    active[2:, 2] = False  # episode 2 ended after 2 steps
    flags["collision"][1, 0, 1] = True
    flags["grounded"][3, 0, 0] = True
    flags["lost_vehicle"][3, 2, 0] = True  # after episode 2's end: not recorded
    ro = SimpleNamespace(**flags, active=active, lengths=np.array([4, 4, 2]),
                         lost=np.zeros(E, dtype=bool))  # fmt: skip
    assert ship_mod.episode_failures(ro) == [["collision", "grounding"], [], []]
    ro.lost = np.array([False, True, False])  # failed without a per-step flag
    assert ship_mod.episode_failures(ro)[1] == ["lost vehicle"]


def test_the_force_level_model_flies_the_dynamic_vehicle_only():
    """ppo_pipeline_dynamic_residual acts on the surge and sway forces and the yaw moment (3
    normalised commands) of vehicle_model="dynamic"; a kinematic env (2 commands) is refused."""
    name = "ppo_pipeline_dynamic_residual"
    cfg = _config(name)
    assert cfg["env"]["options"]["vehicle_model"] == "dynamic"
    opts = {**cfg["env"]["options"], "episode_length_s": 10.0}
    task = make_eval_task(cfg["env"]["kind"], 2, opts)
    policy = TrainedPolicy.load(name, task)
    obs, _ = task.reset(seeds=[5, 6])
    a = policy.act(obs)
    assert a.shape == (2, 1, 3) and np.all(np.abs(a) <= 1.0)
    kinematic = make_eval_task(cfg["env"]["kind"], 1, {**opts, "vehicle_model": "kinematic"})
    with pytest.raises(ValueError, match="space"):
        TrainedPolicy.load(name, kinematic)
