"""The rows of the throughput benchmark (:mod:`baselines.throughput`): how each env, task
and peer is built and stepped.

Every builder returns a :class:`Case`, a built and reset env whose ``step(i)`` makes step ``i``
with random actions precomputed up front (``N_ACTION_BATCHES`` batches cycled) and says when
a reset is due; a row that cannot run here raises :class:`Unavailable`, whose message is the
status printed in the table. Peers: PettingZoo MPE ``simple_spread`` (``mpe2``) and VMAS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

N_ACTION_BATCHES = 64
#: vehicles per formation of the per-agent cost rows (``n_followers`` = these minus 1)
PER_AGENT_FLEETS = (3, 9, 17, 33)
SINGLE_ID = "auv_envs/PipelineFollowing-v0"
PEER_GROUPS = ("mpe", "mpe_discrete", "vmas")


class Unavailable(Exception):
    """A row that cannot run here; its message is the status printed in the table."""


@dataclass
class Case:
    """A built, reset env: ``step(i)`` makes step ``i`` and returns True when a reset is due."""

    step: Callable[[int], bool]
    vehicles: int
    reset: Callable[[], Any] | None = None
    close: Callable[[], Any] | None = None
    note: str = ""
    i: int = 0  #: steps made so far (indexes the precomputed actions)


def _short(e: BaseException, n: int = 90) -> str:
    text = f"{type(e).__name__}: {e}".splitlines()[0]
    return text if len(text) <= n else text[: n - 3] + "..."


def _uniform(rng: np.random.Generator, low, high, shape, dtype) -> np.ndarray:
    """``N_ACTION_BATCHES`` random action batches of ``shape`` in [low, high]."""
    low = np.broadcast_to(np.asarray(low, dtype=float), shape)
    high = np.broadcast_to(np.asarray(high, dtype=float), shape)
    a = rng.uniform(low, high, size=(N_ACTION_BATCHES, *shape))
    return a.astype(dtype)


def _cycling_case(step_fn, acts, vehicles: int, close=None, note: str = "") -> Case:
    """A Case stepping ``step_fn`` with the precomputed ``acts`` in turn, never asking the
    timer for a reset (vector envs reset inside their step; tasks and VMAS run on)."""

    def step(i: int) -> bool:
        step_fn(acts[i % N_ACTION_BATCHES])
        return False

    return Case(step, vehicles, close=close, note=note)


def build_single(unwrapped: bool) -> Case:
    import gymnasium as gym

    import auv_envs  # noqa: F401 - registers the env ids

    env = gym.make(SINGLE_ID)
    target = env.unwrapped if unwrapped else env
    env.action_space.seed(0)
    acts = [env.action_space.sample() for _ in range(N_ACTION_BATCHES)]
    target.reset(seed=0)

    def step(i: int) -> bool:
        _, _, term, trunc, _ = target.step(acts[i % N_ACTION_BATCHES])
        return term or trunc

    note = "no wrappers" if unwrapped else " > ".join(_wrapper_chain(env))
    return Case(step, 1, reset=target.reset, close=env.close, note=note)


def _wrapper_chain(env) -> list[str]:
    names = []
    while hasattr(env, "env"):
        names.append(type(env).__name__)
        env = env.env
    return names


def _parallel_case(env, note: str) -> Case:
    """A PettingZoo ParallelEnv stepped with precomputed random action dicts (seeded spaces)."""
    env.reset(seed=0)
    agents = list(env.possible_agents)
    for k, a in enumerate(agents):
        env.action_space(a).seed(k)
    acts = [{a: env.action_space(a).sample() for a in agents} for _ in range(N_ACTION_BATCHES)]

    def step(i: int) -> bool:
        env.step(acts[i % N_ACTION_BATCHES])
        return not env.agents

    return Case(step, len(agents), reset=env.reset, close=env.close, note=note)


def build_parallel() -> Case:
    from auv_envs import formation_v0

    return _parallel_case(formation_v0.parallel_env(), "dict actions")


def build_gym_vector(n: int) -> Case:
    import gymnasium as gym

    import auv_envs  # noqa: F401

    try:
        env = gym.make_vec(SINGLE_ID, num_envs=n, vectorization_mode="vector_entry_point")
    except gym.error.Error as e:
        raise Unavailable(f"unavailable ({_short(e)})") from e
    space = env.action_space
    acts = _uniform(np.random.default_rng(0), space.low, space.high, space.shape, space.dtype)
    env.reset(seed=0)
    return _cycling_case(env.step, acts, n, close=env.close, note=type(env.unwrapped).__name__)


def _formation_vehicles_per_scenario() -> int:
    from auv_envs.tasks.options import FormationOptions

    return FormationOptions.from_kwargs().sim.n_vehicles


def build_formation_vector(n: int) -> Case:
    from auv_envs.vector.formation_vector import FormationVectorEnv

    env = FormationVectorEnv(n)
    shape = _formation_action_shape(env, n)
    space = env.action_space
    acts = _uniform(np.random.default_rng(0), space.low, space.high, shape, np.float32)
    _reset(env, 0)
    return _cycling_case(env.step, acts, shape[0] * shape[1], close=getattr(env, "close", None))


#: the option rows: the configurations the learning runs use, next to the default (keyword
#: options of ``formation_v0``)
OPTION_CONFIGS: dict[str, dict[str, Any]] = {
    "default": {},
    "micromodem": {"channel": "micromodem"},
    "nanomodem": {"channel": "nanomodem"},
    "leader failure": {"leader_failure_time": 100.0},
    "gilbert_elliott": {"channel": {"loss_model": "gilbert_elliott"}},
}
#: scenarios of the option rows' vector env (fewer when ``--sizes`` stays below)
OPTION_ENVS = 1024


def build_option(env_kind: str, option: str, n: int, fused: bool = True) -> Case:
    """``formation_v0.vector_env(n, **OPTION_CONFIGS[option])`` (``env_kind`` "vector") or
    ``formation_v0.parallel_env(...)`` ("parallel"); ``fused=False`` forces the task's
    stage-by-stage step (``use_fused_step``) and an airtime channel's NumPy step
    (``use_kernel``): the same values by the path the modems and the leader failure took
    before they were compiled, to compare the two."""
    from auv_envs import formation_v0

    kw = OPTION_CONFIGS[option]
    env = formation_v0.vector_env(n, **kw) if env_kind == "vector" else formation_v0.parallel_env(
        **kw)  # fmt: skip
    task = env.task
    task.use_fused_step = fused
    task._fused = None  # decided again at the next step
    note = "fused step"
    if not fused:
        note = "stage-by-stage step"
        ch = task.sim.channel
        if ch is not None and ch.airtime_mode:
            ch.use_kernel = False
            note += ", NumPy airtime channel"
    if env_kind == "parallel":
        return _parallel_case(env, f"dict actions; {note}")
    shape = _formation_action_shape(env, n)
    space = env.action_space
    acts = _uniform(np.random.default_rng(0), space.low, space.high, shape, np.float32)
    _reset(env, 0)
    return _cycling_case(env.step, acts, shape[0] * shape[1], close=getattr(env, "close", None),
                         note=note)  # fmt: skip


def build_formation_fleet(n: int, vehicles: int) -> Case:
    """FormationVectorEnv of ``n`` scenarios of ``vehicles`` AUVs on the straight pipeline (so
    that any fleet width fits: the default lanes alternate 7 m apart), the per-agent cost rows."""
    from auv_envs.vector.formation_vector import FormationVectorEnv

    env = FormationVectorEnv(n, n_followers=vehicles - 1, pipeline="straight")
    space = env.action_space
    acts = _uniform(np.random.default_rng(0), space.low, space.high, space.shape, np.float32)
    env.reset(seed=0)
    return _cycling_case(env.step, acts, n * env.n_agents, close=env.close,
                         note="pipeline='straight'")  # fmt: skip


def with_threads(build: Callable[[], Case], threads: int | None) -> Case:
    """``build()`` timed with ``threads`` Numba threads (None: all of them, as by default)."""
    try:
        import numba
    except ImportError as e:
        raise Unavailable("unavailable (needs numba)") from e
    before = numba.get_num_threads()
    n = numba.config.NUMBA_NUM_THREADS if threads is None else threads
    numba.set_num_threads(n)
    try:
        case = build()
    except BaseException:
        numba.set_num_threads(before)
        raise
    close = case.close

    def restore() -> None:
        try:
            if close is not None:
                close()
        finally:
            numba.set_num_threads(before)

    case.close = restore
    case.note = (f"{case.note}; " if case.note else "") + f"numba.set_num_threads({n})"
    return case


def numba_threads() -> int:
    """Threads a Numba prange kernel may use here (1 without Numba)."""
    try:
        import numba
    except ImportError:
        return 1
    return int(numba.config.NUMBA_NUM_THREADS)


def _formation_action_shape(env, n: int) -> tuple[int, int, int]:
    shape = tuple(getattr(getattr(env, "action_space", None), "shape", None) or ())
    if len(shape) == 3 and shape[0] == n:
        return shape
    task = getattr(env, "task", None)
    if task is not None:
        return (n, task.n_agents, task.act_dim)
    raise Unavailable("unavailable (cannot infer the action shape (N, n_agents, act_dim))")


def _reset(env, seed: int):
    try:
        return env.reset(seed=seed)
    except TypeError:
        return env.reset()


def build_task(kind: str, n: int) -> Case:
    from auv_envs.tasks import FormationTask, PipelineFollowingTask
    from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions

    if kind == "formation":
        task = FormationTask(FormationOptions.from_kwargs(), num_envs=n)
    else:
        task = PipelineFollowingTask(PipelineFollowingOptions.from_kwargs(), num_envs=n)
    task.reset(seeds=np.arange(n))
    shape = (n, task.n_agents, task.act_dim)
    acts = _uniform(np.random.default_rng(0), -1.0, 1.0, shape, np.float32)
    return _cycling_case(task.step, acts, n * task.n_agents, note="no adapter, no auto-reset")


def build_fused(kind: str, n: int, dynamics_only: bool = False) -> Case:
    from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions
    from baselines.fused_reference import HAVE_NUMBA, FusedReference

    if not HAVE_NUMBA:
        raise Unavailable("unavailable (needs numba)")
    options = FormationOptions if kind == "formation" else PipelineFollowingOptions
    ref = FusedReference(options.from_kwargs().sim, n)

    if dynamics_only:
        ref.step()  # commands of the controller at the start, then held

    def step(i: int) -> bool:
        ref.step()
        return False

    def step_dynamics(i: int) -> bool:
        ref.step_dynamics_only()
        return False

    par = "prange" if ref.parallel else "serial"
    if dynamics_only:
        note = f"kernels.step_{'parallel' if ref.parallel else 'serial'}, commands held"
        return Case(step_dynamics, ref.n_vehicles_total, note=note)
    return Case(step, ref.n_vehicles_total, note=f"one kernel ({par})")


#: MPE simple_spread in mpe2, newest first: ``simple_spread_v4`` from mpe2 1.2 on,
#: ``simple_spread_v3`` before (same scenario and arguments)
MPE_SPREAD_MODULES = ("simple_spread_v4", "simple_spread_v3")


def import_simple_spread():
    """mpe2's ``simple_spread`` module, whichever version name this mpe2 has (``ImportError``
    naming both when neither exists)."""
    import importlib

    import mpe2  # noqa: F401 - ModuleNotFoundError when mpe2 is not installed at all

    for name in MPE_SPREAD_MODULES:
        try:
            return importlib.import_module(f"mpe2.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"mpe2.{name}":
                raise
    raise ImportError(f"mpe2 has none of {list(MPE_SPREAD_MODULES)}")


def build_mpe(continuous: bool) -> Case:
    module = import_simple_spread()
    env = module.parallel_env(N=3, continuous_actions=continuous)
    name = module.__name__.rsplit(".", 1)[-1]
    return _parallel_case(env, f"{name}, {'continuous' if continuous else 'discrete'} actions")


def build_vmas(num_envs: int) -> Case:
    import torch
    import vmas

    env = vmas.make_env(
        scenario="simple_spread",
        num_envs=num_envs,
        device="cpu",
        continuous_actions=True,
        n_agents=3,
        seed=0,
    )
    env.reset()
    gen = torch.Generator().manual_seed(0)
    spaces = list(env.action_space)
    acts = []
    for _ in range(N_ACTION_BATCHES):
        batch = []
        for sp in spaces:
            low = torch.as_tensor(sp.low, dtype=torch.float32)
            high = torch.as_tensor(sp.high, dtype=torch.float32)
            u = torch.rand((num_envs, *sp.shape), generator=gen)
            batch.append(low + (high - low) * u)
        acts.append(batch)
    note = f"torch cpu, {torch.get_num_threads()} threads"
    return _cycling_case(env.step, acts, num_envs * len(spaces), note=note)
