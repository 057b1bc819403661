"""Ship a trained run as a pretrained model: agents/pretrained/NAME/, loadable by name.

``python -m train.ship --run runs/ppo_pipeline_s1 --name ppo_pipeline [--which best]
[--description TEXT] [--episodes 4]`` copies into ``agents/pretrained/NAME/`` (layout:
``agents/pretrained/README.md``):

* ``model.zip``: the run's best model (``best_model.zip``, chosen on the validation episodes;
  ``--which last``: the final ``model.zip``), at most 5 MB;
* ``vecnormalize.pkl``: its observation statistics, for a run with ``normalize_observation``;
* ``config.yaml``, ``eval.json`` (the run's test evaluation: last, best and the analytic law),
  ``best.json`` and ``seed`` (the training seed, one line);
* ``evaluation.json``: the shipped model re-evaluated now on ``--episodes`` test episodes
  (seeds ``eval.test_seed + i`` of the config) with the package versions; re-running that
  evaluation (:func:`evaluate_shipped`) reproduces it (``tests/test_pretrained.py``);

Safety first: before anything is written, the model flies every validation episode (seeds
``eval.seed + i``, ``eval.episodes`` of them) and every test episode (``eval.test_seed + i``,
``eval.test_episodes``) of its config (:func:`unsafe_episodes`); if any of them collides,
grounds or loses a vehicle, nothing ships and the ``ValueError`` names those episodes (split,
seed, what happened). Then it flies every scenario of the benchmark config (``--benchmark``,
default ``baselines/configs/benchmark.yaml``: both splits, the scenarios the model's env kind
flies, each scenario's own episodes and seeds; ``--benchmark-episodes`` caps the episodes per
scenario) with the same rule (:func:`unsafe_benchmark_episodes`): a model that collides, grounds
or loses a vehicle on any benchmark episode does not ship either.

A MAPPO run (``train.train_mappo``: ``trainer: mappo`` in its ``config.yaml``) ships the same
way: its chosen actors (``best_policy.pt``, or ``policy.pt`` with ``--which last``) become
``policy.pt`` of the shipped folder (no ``model.zip``), its registry entry says ``algo: MAPPO``
and ``kind: formation`` (the whole fleet), and it is evaluated and checked on the formation
episodes like any formation model. Its layout is fixed to its fleet size: a benchmark scenario
whose fleet (or vehicle model) differs is not flown, and the command names each such scenario.

It then adds ``NAME`` to ``agents/pretrained/registry.yaml`` with the description, the env kind,
the algorithm, the seed, the step count and the evaluation figures. An existing ``NAME`` is
replaced only with ``--overwrite``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.config_files import load_yaml, save_yaml
from train.config import EVAL_DEFAULTS, json_safe, package_versions

__all__ = [
    "MAX_MODEL_BYTES",
    "UnsafeModelError",
    "env_kind_of",
    "evaluate_shipped",
    "is_mappo_config",
    "unsafe_benchmark_episodes",
    "unsafe_episodes",
    "main",
    "reevaluate",
    "save_registry",
    "ship",
]

MAX_MODEL_BYTES = 5 * 1024 * 1024
#: the benchmark whose episodes a shipped model must fly safely (``--benchmark``)
BENCHMARK_CONFIG = Path(__file__).resolve().parents[1] / "baselines" / "configs" / "benchmark.yaml"
#: figures of the evaluation copied into the registry
REGISTRY_METRICS = ("mean_abs_y_e_m", "steady_abs_y_e_m", "mean_abs_delta_s_m", "bits_per_s",
                    "fleet_bits_per_s", "mean_return", "lost_frac", "failed_frac")  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m train.ship",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--run", type=Path, required=True,
                   help="training run folder (train_sb3 or train_mappo --out)")  # fmt: skip
    p.add_argument("--name", required=True, help="shipped name (letters, digits, _ . -)")
    p.add_argument("--which", choices=("best", "last"), default="best",
                   help="the best model on the validation episodes, or the final one")  # fmt: skip
    p.add_argument("--description", default=None,
                   help="one line for registry.yaml (default: algorithm and env kind)")  # fmt: skip
    p.add_argument("--episodes", type=int, default=4,
                   help="test episodes of the shipped evaluation (evaluation.json)")  # fmt: skip
    p.add_argument("--benchmark", type=Path, default=BENCHMARK_CONFIG,
                   help="benchmark config whose episodes (both splits) the model must fly "
                   "safely")  # fmt: skip
    p.add_argument("--benchmark-episodes", type=int, default=None,
                   help="at most this many episodes per benchmark scenario (default: each "
                   "scenario's own)")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace a shipped NAME")
    p.add_argument("--dest", type=Path, default=None,
                   help="pretrained folder (default: the package's agents/pretrained)")  # fmt: skip
    return p.parse_args(argv)


def is_mappo_config(cfg: dict[str, Any]) -> bool:
    """Whether a run's config is a ``train.train_mappo`` one (``trainer: mappo``)."""
    return isinstance(cfg, dict) and cfg.get("trainer") == "mappo"


def env_kind_of(cfg: dict[str, Any]) -> str:
    """The env kind (``baselines.env_factory``) a run's model is evaluated on: its config's
    ``env.kind``; ``formation`` (the whole fleet) for a MAPPO run."""
    return "formation" if is_mappo_config(cfg) else cfg["env"]["kind"]


def _versions(cfg: dict[str, Any]) -> dict[str, str]:
    """The package versions an evaluation of the run's model depends on."""
    if is_mappo_config(cfg):
        return package_versions("torch", "torchrl", "tensordict")
    return package_versions("stable_baselines3", "torch")


def _metrics(cfg: dict[str, Any], task, policy, seeds) -> dict[str, Any]:
    """The figures of merit of ``policy`` as its trainer computes them (the returns: the agents
    it learns; a MAPPO fleet's: the followers', as in its ``eval.json``)."""
    if is_mappo_config(cfg):
        from train.train_mappo import _metrics as mappo_metrics

        return mappo_metrics(task, policy, seeds)
    from train.train_sb3 import policy_metrics

    return policy_metrics(cfg, task, policy, seeds)


def evaluate_shipped(folder: Path, episodes: int | None = None) -> dict[str, Any]:
    """Evaluate the model of ``folder`` (a shipped model or a run) on the test episodes of its
    config (``episodes`` of them from ``eval.test_seed``; default: as in its
    ``evaluation.json``); returns its metrics (``baselines.evaluation.episode_metrics``)."""
    import torch

    from agents.trained import TrainedPolicy  # loads leader_gate and MAPPO models too
    from baselines.env_factory import make_eval_task

    folder = Path(folder)
    cfg = load_yaml(folder / "config.yaml")
    if episodes is None:
        episodes = int(json.loads((folder / "evaluation.json").read_text())["episodes"])
    ev, env = cfg["eval"], cfg["env"]
    torch.set_num_threads(1)
    task = make_eval_task(env_kind_of(cfg), episodes, {**env["options"], **ev["options"]})
    policy = TrainedPolicy.load(folder, task)
    return _metrics(cfg, task, policy, int(ev["test_seed"]) + np.arange(episodes))


#: per-step failure flags of a rollout (baselines.evaluation.Rollout) and their names
_FAILURES = (
    ("collision", "collision"),
    ("grounded", "grounding"),
    ("lost_vehicle", "lost vehicle"),
)


class UnsafeModelError(ValueError):
    """A model that collided, grounded or lost a vehicle in some evaluation episode
    (``episodes``: one line per such episode) is not shipped."""

    def __init__(self, run: Path, episodes: list[str]):
        self.episodes = list(episodes)
        super().__init__(
            f"refusing to ship {run}: its model collided, grounded or lost a vehicle in "
            f"{len(episodes)} validation, test or benchmark episode(s): {'; '.join(episodes)}"
        )


def episode_failures(ro) -> list[list[str]]:
    """Per episode of the rollout ``ro``: the failures (``collision``, ``grounding``, ``lost
    vehicle``) that happened at a recorded step, in that order (empty: a safe episode)."""
    from baselines.evaluation import ever_flagged

    out: list[list[str]] = [[] for _ in range(ro.lengths.shape[0])]
    for attr, label in _FAILURES:
        ever = ever_flagged(getattr(ro, attr), ro.active)
        if ever is None:
            continue
        for e in np.flatnonzero(ever):
            out[e].append(label)
    for e in np.flatnonzero(ro.lost):  # the episode ended in a failure (also without flags)
        if not out[e]:
            out[e].append("lost vehicle")
    return out


def unsafe_episodes(model_path: Path) -> list[str]:
    """Fly the model ``model_path`` (``model.zip`` / ``best_model.zip`` of a run, a MAPPO run's
    ``policy.pt`` / ``best_policy.pt``; its ``config.yaml`` beside it) on every validation and
    test episode of its config; one line
    per episode that collided, grounded or lost a vehicle (``"test episode seed 50003:
    collision"``), empty when all were safe."""
    import torch

    from agents.trained import TrainedPolicy
    from baselines.env_factory import make_eval_task
    from baselines.evaluation import run_episodes

    model_path = Path(model_path)
    cfg = load_yaml(model_path.parent / "config.yaml")
    ev, env = {**EVAL_DEFAULTS, **cfg["eval"]}, cfg["env"]
    n_test = ev.get("test_episodes") or ev["episodes"]
    torch.set_num_threads(1)
    bad: list[str] = []
    for split, first, n in (("validation", ev["seed"], ev["episodes"]),
                            ("test", ev["test_seed"], n_test)):  # fmt: skip
        n = int(n)
        task = make_eval_task(env_kind_of(cfg), n, {**env["options"], **ev["options"]})
        seeds = int(first) + np.arange(n)
        ro = run_episodes(task, TrainedPolicy.load(model_path, task), seeds)
        for seed, what in zip(seeds, episode_failures(ro), strict=True):
            if what:
                bad.append(f"{split} episode seed {int(seed)}: {', '.join(what)}")
    return bad


def _check_benchmark_args(config: Path, max_episodes: int | None) -> None:
    """``ValueError`` / ``FileNotFoundError`` for a bad ``--benchmark`` or
    ``--benchmark-episodes``, before any episode is flown."""
    from baselines.benchmark import resolve_config

    if max_episodes is not None and (
        isinstance(max_episodes, bool) or not isinstance(max_episodes, int) or max_episodes < 1
    ):
        raise ValueError(f"--benchmark-episodes must be an integer >= 1, got {max_episodes!r}")
    if not config.is_file():
        raise FileNotFoundError(f"--benchmark: no benchmark config at {config}")
    resolve_config({**load_yaml(config), "runs": []})


def unsafe_benchmark_episodes(
    model_path: Path,
    config: Path = BENCHMARK_CONFIG,
    max_episodes: int | None = None,
    skipped: list[str] | None = None,
) -> list[str]:
    """Fly the model ``model_path`` (a run's ``model.zip`` / ``best_model.zip``, its
    ``config.yaml`` beside it) on every scenario of the benchmark ``config`` that its env kind
    flies (both splits; the benchmark's seeds, episode ``i`` from ``seed + i``; at most
    ``max_episodes`` per scenario when given) with the options the benchmark gives it; one line
    per episode that collided, grounded or lost a vehicle (``"benchmark formation_micromodem
    (heldout) episode seed 20003: collision"``), empty when all were safe. A scenario whose
    observation or action space the model does not fit is not flown (as in the benchmark; a MAPPO
    fleet's on a scenario of another fleet size): ``skipped``, when given, receives one line per
    such scenario (``"formation_4_followers (heldout): observation/action space mismatch:
    ..."``)."""
    import torch

    from baselines.benchmark import policy_specs, resolve_config
    from baselines.env_factory import make_task
    from baselines.evaluation import run_episodes

    _check_benchmark_args(Path(config), max_episodes)
    raw = load_yaml(Path(config))
    raw = {**raw, "runs": [str(model_path)], "variants": [], "current_aware_variants": [],
           "baselines": False, "tuned": False}  # fmt: skip
    cfg = resolve_config(raw)
    (spec,) = policy_specs(cfg)
    torch.set_num_threads(1)
    bad: list[str] = []
    for sc in cfg["scenarios"]:
        if not spec.flies(sc):
            continue
        n = sc["episodes"] if max_episodes is None else min(sc["episodes"], max_episodes)
        task = make_task(sc["env"], n, {**sc["options"], **spec.options})
        try:
            policy = spec.make(task)
        except ValueError as e:  # its spaces do not fit this scenario: the benchmark skips it too
            if skipped is not None:
                skipped.append(f"{sc['name']} ({sc['split']}): {e}")
            continue
        seeds = cfg["seed"] + np.arange(n)
        for seed, what in zip(seeds, episode_failures(run_episodes(task, policy, seeds)),
                              strict=True):  # fmt: skip
            if what:
                bad.append(f"benchmark {sc['name']} ({sc['split']}) episode seed {int(seed)}: "
                           f"{', '.join(what)}")  # fmt: skip
    return bad


def _read_registry(path: Path) -> dict[str, Any]:
    """The registry's entries (an absent or empty file: none); ``ValueError`` if it is not a
    mapping."""
    if not path.is_file():
        return {}
    import yaml

    data = yaml.safe_load(path.read_text())
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path} must map model names to entries, got {type(data).__name__}")
    return data


def ship(run: Path, name: str, which: str = "best", description: str | None = None,
         episodes: int = 4,
         overwrite: bool = False, dest: Path | None = None,
         benchmark: Path | None = BENCHMARK_CONFIG,
         benchmark_episodes: int | None = None,
         log: Callable[[str], None] | None = None) -> Path:  # fmt: skip
    """Copy the run into ``dest/NAME`` and register it (module docstring); returns the folder.
    ``benchmark``: the benchmark config whose episodes the model must fly safely (None: only
    the run's own validation and test episodes). ``log``: receives one line per benchmark
    scenario the model cannot fly (its spaces or fleet size differ)."""
    from agents.mappo_policy import BEST_FILE, LAST_FILE
    from agents.shipped import _NAME, PRETRAINED_DIR, shipped_model_file
    from agents.trained import obs_stats_path

    run = Path(run)
    dest = Path(dest) if dest is not None else PRETRAINED_DIR
    if not _NAME.fullmatch(name) or name.startswith("."):
        raise ValueError(
            f"--name must be letters, digits, '_', '.', '-' and not start with '.', got {name!r}"
        )
    if which not in ("best", "last"):
        raise ValueError(f"--which must be 'best' or 'last', got {which!r}")
    mappo = (run / "config.yaml").is_file() and is_mappo_config(load_yaml(run / "config.yaml"))
    if mappo:
        src, shipped_as = run / (BEST_FILE if which == "best" else LAST_FILE), LAST_FILE
    else:
        src, shipped_as = run / ("best_model.zip" if which == "best" else "model.zip"), "model.zip"
    trainer = "train_mappo" if mappo else "train_sb3"
    for need in (src, run / "config.yaml", run / "eval.json"):
        if not need.is_file():
            raise FileNotFoundError(f"{need} is missing: is {run} a finished {trainer} run?")
    if src.stat().st_size > MAX_MODEL_BYTES:
        raise ValueError(
            f"{src} is {src.stat().st_size / 2**20:.1f} MB; shipped models are <= 5 MB"
        )
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    folder = dest / name
    if folder.exists() and not overwrite:
        raise ValueError(f"{folder} exists: --overwrite replaces it")
    registry_path = dest / "registry.yaml"
    registry = _read_registry(registry_path)  # before anything is written
    if benchmark is not None:
        _check_benchmark_args(Path(benchmark), benchmark_episodes)
    if folder.exists() and shipped_model_file(folder) is None:
        raise ValueError(
            f"{folder} exists and is not a shipped model (no model.zip or policy.pt): not replaced"
        )
    unsafe = unsafe_episodes(src)
    if not unsafe and benchmark is not None:
        skipped: list[str] = []
        unsafe = unsafe_benchmark_episodes(src, benchmark, benchmark_episodes, skipped)
        for line in skipped if log is not None else ():
            log(f"benchmark scenario not flown: {line}")
    if unsafe:
        raise UnsafeModelError(run, unsafe)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    shutil.copyfile(src, folder / shipped_as)
    stats = obs_stats_path(src)
    if not mappo and stats.is_file():  # observation statistics of a normalize_observation run
        shutil.copyfile(stats, obs_stats_path(folder / "model.zip"))
    for f in ("config.yaml", "eval.json", "best.json"):
        if (run / f).is_file():
            shutil.copyfile(run / f, folder / f)
    cfg = load_yaml(run / "config.yaml")
    (folder / "seed").write_text(f"{int(cfg['seed'])}\n")
    metrics = evaluate_shipped(folder, episodes)
    evaluation = {
        "episodes": episodes,
        "seeds": (int(cfg["eval"]["test_seed"]) + np.arange(episodes)).tolist(),
        "model": which,
        "metrics": metrics,
        "versions": _versions(cfg),
    }
    (folder / "evaluation.json").write_text(json.dumps(json_safe(evaluation), indent=2))
    best = json.loads((run / "best.json").read_text()) if (run / "best.json").is_file() else {}
    last = json.loads((run / "eval.json").read_text())
    if mappo:  # env steps of the fleet (one per env and step)
        steps = best.get("env_steps") if which == "best" else None
        steps = (last.get("last") or {}).get("env_steps") if steps is None else steps
    else:
        steps = best.get("timesteps") if which == "best" else None
        steps = last.get("timesteps") if steps is None else steps
    kind = env_kind_of(cfg)
    registry[name] = json_safe(
        {
            "description": description or f"{cfg['algo']['name']} on {kind}",
            "kind": kind,
            "algo": cfg["algo"]["name"],
            "seed": int(cfg["seed"]),
            "timesteps": steps,
            "model": which,
            "test_episodes": episodes,
            "test": {k: metrics[k] for k in REGISTRY_METRICS if k in metrics},
        }
    )
    save_registry(registry, registry_path)
    return folder


def save_registry(registry: dict[str, Any], path: Path) -> None:
    """Write the registry's entries (sorted by name) to ``path``, keeping its comment header."""
    header = ""
    if path.is_file():
        lines = path.read_text().splitlines(keepends=True)
        header = "".join(line for line in lines if line.startswith("#"))
    save_yaml(dict(sorted(registry.items())), path)
    path.write_text(header + path.read_text())


def reevaluate(name: str, dest: Path | None = None) -> dict[str, tuple[Any, Any]]:
    """Re-evaluate the shipped model ``dest/NAME`` on the test episodes of its
    ``evaluation.json`` (after a change of the simulator or of the metrics) and rewrite its
    ``evaluation.json`` (metrics, package versions) and its registry figures; returns
    ``{metric: (old, new)}`` of the metrics whose value changed (or that are new)."""
    from agents.trained import PRETRAINED_DIR

    dest = Path(dest) if dest is not None else PRETRAINED_DIR
    folder = dest / name
    path = folder / "evaluation.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: is {name!r} a shipped model in {dest}?")
    evaluation = json.loads(path.read_text())
    old = evaluation["metrics"]
    new = json_safe(evaluate_shipped(folder, int(evaluation["episodes"])))
    changed = {k: (old.get(k), v) for k, v in new.items() if old.get(k) != v}
    evaluation["metrics"] = new
    evaluation["versions"] = _versions(load_yaml(folder / "config.yaml"))
    path.write_text(json.dumps(json_safe(evaluation), indent=2))
    registry_path = dest / "registry.yaml"
    registry = _read_registry(registry_path)
    if name in registry:
        registry[name]["test"] = {k: new[k] for k in REGISTRY_METRICS if k in new}
        save_registry(registry, registry_path)
    return changed


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.dest is not None:
        check_out_dir(args.dest, "--dest")
    folder = ship(args.run, args.name, args.which, args.description, args.episodes,
                  args.overwrite, args.dest, args.benchmark,
                  args.benchmark_episodes, log=print)  # fmt: skip
    how = args.name if args.dest is None else str(folder)
    loader = "MAPPOPolicy" if (folder / "policy.pt").is_file() else "TrainedPolicy"
    print(f"shipped {args.run} as {folder} ({loader}.load({how!r}, env))")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
