"""Adapters to training frameworks that are optional dependencies (imported on use only).

* :mod:`auv_envs.integrations.benchmarl`: the formation as a BenchMARL task
  (``pip install benchmarl``; see ``docs/torchrl.md``).

* :mod:`auv_envs.integrations.torchrl_env`: ``make_torchrl_env(env_id, num_envs)``, TorchRL's
  ``GymWrapper`` over the native vector env with an autoreset mode it accepts and float32
  observations.

TorchRL itself needs no adapter otherwise:
``torchrl.envs.PettingZooWrapper(env=formation_v0.parallel_env())``,
``torchrl.envs.GymEnv("auv_envs/PipelineFollowing-v0")`` and ``GymWrapper`` over the native
vector env work as they are (``docs/torchrl.md``).
"""
