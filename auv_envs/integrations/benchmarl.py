"""The formation (``formation_v0``) as a BenchMARL task (MAPPO, IPPO, MADDPG, ... on it).

Usage (``pip install benchmarl``; BenchMARL 1.5 pins ``torchrl < 0.12``, see ``docs/torchrl.md``)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from auv_envs.integrations.benchmarl import formation_task

    task = formation_task(episode_length_s=60.0)  # keyword options of formation_v0.parallel_env
    cfg = ExperimentConfig.get_from_yaml()
    cfg.loggers = ["csv"]  # the default ["csv", "wandb"] needs wandb installed
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_frames = 300_000
    mlp = MlpConfig.get_from_yaml()
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=mlp,
               critic_model_config=mlp, seed=0, config=cfg).run()

(``docs/torchrl.md`` has a short version of it that the tests run.)

The task builds ``torchrl.envs.PettingZooWrapper(env=formation_v0.parallel_env(**options))`` with
continuous actions, the global state (``parallel_env().state()``, for MAPPO's centralised critic)
and the per-agent infos (flat numbers, see ``docs/torchrl.md``). Agent groups (one policy per
group, its parameters shared by the group's agents):

* ``groups="by_role"`` (default): ``leader`` (``leader_0``) and ``follower`` (``follower_1``,
  ``follower_2``, ...): a leader policy and one policy shared by the followers;
* ``groups="one_group"``: ``agents``, all of them (one shared policy; the observation tells the
  agents apart by its lane offset entries).

``info_keys`` (default ``None``: all) restricts the per-agent infos TorchRL records (``()``: none,
the fastest: see :class:`InfoSubset`).

Float64 observations and state are cast to float32 (``DoubleToFloat``, BenchMARL's models are
float32). Evaluation rollouts last ``max_steps``, the episode's step count
(``episode_length_s / dt_s``, or ``max_cycles``). No rendering (``has_render`` is False). No
YAML file: BenchMARL's ``Task.get_from_yaml`` looks in its own package, so build the task with
:func:`formation_task`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from benchmarl.environments.common import Task
from benchmarl.environments.pettingzoo.common import PettingZooClass
from pettingzoo.utils.wrappers import BaseParallelWrapper
from torchrl.envs import DoubleToFloat, EnvBase, PettingZooWrapper, Transform
from torchrl.envs.utils import MarlGroupMapType

from auv_envs import formation_v0

__all__ = ["AuvFormationClass", "AuvTask", "GROUPS", "InfoSubset", "formation_task"]

#: accepted values of the ``groups`` entry of the task config
GROUPS = ("by_role", "one_group")


class InfoSubset(BaseParallelWrapper):
    """``formation_v0.parallel_env`` passing on only the per-agent infos named in ``keys``.

    TorchRL's ``PettingZooWrapper`` turns every info value into a tensor at every step; with
    all of them (about 35 per agent) that is about half of its step time, so a training run that
    logs none of them can drop them (``info_keys=()``). ``ValueError`` for a key the env's infos
    do not have (the accepted ones are listed)."""

    def __init__(self, env, keys):
        super().__init__(env)
        self.keys = tuple(keys)
        _, infos = env.reset(seed=0)
        known = infos[env.possible_agents[0]]
        bad = [k for k in self.keys if k not in known]
        if bad:
            raise ValueError(f"info_keys {bad} are not infos of the env; accepted: {sorted(known)}")

    def _subset(self, infos: dict) -> dict:
        return {a: {k: row[k] for k in self.keys} for a, row in infos.items()}

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return obs, self._subset(infos)

    def step(self, actions):
        *out, infos = self.env.step(actions)
        return (*out, self._subset(infos))


def _split_config(config: dict[str, Any]) -> tuple[str, tuple[str, ...] | None, dict[str, Any]]:
    """(groups, info keys, env options) of a task config; ``ValueError`` for an unknown
    ``groups``."""
    options = dict(config)
    groups = options.pop("groups", "by_role")
    info_keys = options.pop("info_keys", None)
    if groups not in GROUPS:
        raise ValueError(f"groups must be one of {GROUPS}, got {groups!r}")
    if info_keys is not None:
        if isinstance(info_keys, str):
            raise ValueError(f"info_keys must be None or a sequence of names, got {info_keys!r}")
        info_keys = tuple(info_keys)
    return groups, info_keys, options


def _make_parallel_env(info_keys: tuple[str, ...] | None, options: dict[str, Any]):
    env = formation_v0.parallel_env(**options)
    return env if info_keys is None else InfoSubset(env, info_keys)


class AuvFormationClass(PettingZooClass):
    """BenchMARL ``TaskClass`` of ``formation_v0`` (module docstring); ``config`` holds the
    keyword options of ``formation_v0.parallel_env`` and optionally ``groups``."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("formation_v0 has continuous actions only (continuous_actions=True)")
        groups, info_keys, options = _split_config(self.config)
        _make_parallel_env(info_keys, options)  # bad options fail here, not in a worker
        group_map = MarlGroupMapType.ALL_IN_ONE_GROUP if groups == "one_group" else None

        def make() -> EnvBase:
            return PettingZooWrapper(
                env=_make_parallel_env(info_keys, options),
                return_state=True,
                group_map=group_map,
                use_mask=False,
                categorical_actions=False,
                seed=seed,
                device=device,
            )

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        task = env._env.unwrapped.task  # the parallel env's batched task
        return int(task.max_steps)

    def get_env_transforms(self, env: EnvBase) -> list[Transform]:
        """The observations and the state are float64 (the env's ``Box`` dtype); BenchMARL's
        models are float32: cast every float64 entry."""
        return [DoubleToFloat()]

    @staticmethod
    def env_name() -> str:
        return "auv_envs"


class AuvTask(Task):
    """BenchMARL's enum of this package's tasks: ``AuvTask.FORMATION.get_task(config={...})``."""

    FORMATION = None

    @staticmethod
    def associated_class():
        return AuvFormationClass


def formation_task(
    groups: str = "by_role", info_keys: Sequence[str] | None = None, **options: Any
) -> AuvFormationClass:
    """The formation task for a BenchMARL ``Experiment``: ``groups`` (``"by_role"``: a leader
    group and a follower group; ``"one_group"``), ``info_keys`` (the per-agent infos TorchRL
    records: ``None`` all, ``()`` none, see :class:`InfoSubset`) and the keyword ``options`` of
    ``formation_v0.parallel_env``; all checked now (a bad option raises here)."""
    config = {"groups": groups, "info_keys": info_keys, **options}
    _make_parallel_env(*_split_config(config)[1:])
    return AuvTask.FORMATION.get_task(config=config)
