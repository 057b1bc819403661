"""Throughput benchmark: environment steps and vehicle-steps per second, in one process.

Measured (every row with random actions precomputed up front, ``N_ACTION_BATCHES`` batches cycled,
and the cost of observations, rewards and infos included):

* ``single``: ``gymnasium.make("auv_envs/PipelineFollowing-v0")`` with its default wrappers;
  ``single_unwrapped``: its ``.unwrapped`` env;
* ``parallel``: ``formation_v0.parallel_env()`` (3 AUVs), whole ``step`` including its dicts;
* ``gym_vector``: ``gymnasium.make_vec("auv_envs/PipelineFollowing-v0", num_envs=N,
  vectorization_mode="vector_entry_point")`` at every N of ``--sizes``;
* ``formation_vector``: ``auv_envs.vector.formation_vector.FormationVectorEnv(N)`` at every N and
  at N such that the vehicles in all equal ``--total-vehicles`` (default: the largest size);
* ``tasks`` (reference): the batched tasks under those adapters (``FormationTask``,
  ``PipelineFollowingTask``) at ``--total-vehicles`` vehicles, no adapter, no auto-reset;
* peers in the same process (``--no-peers`` to leave them out; "skipped (not installed)" when
  not importable): ``mpe``: PettingZoo MPE ``simple_spread_v4.parallel_env(N=3,
  continuous_actions=True)`` from ``mpe2`` >= 1.2 (``simple_spread_v3`` in older mpe2; the row's
  note names the one used; ``mpe_discrete``: the same with discrete actions);
  ``vmas``: VMAS ``simple_spread`` (3 agents, continuous actions, torch device "cpu") with
  ``num_envs`` = every N of ``--sizes`` (3N agents in all) and with 3 * num_envs closest to
  ``--total-vehicles``;
* ``fused``: :mod:`baselines.fused_reference`, ONE Numba kernel doing dynamics + the
  path-following controller for ``--total-vehicles`` vehicles (the single-AUV scenario, and the
  formation's 3-AUV scenario), the bound a batched env can approach; and, to show what bounds
  that, the simulator's RK4 step kernel alone on the same vehicles (commands held);
* ``memory``: peak resident memory (``ru_maxrss``) of a fresh subprocess that builds the
  formation vector env with ``--memory-envs`` scenarios (default: the largest size), resets it
  and steps it 100 times (when that env cannot be imported, the bare ``FormationTask`` stands in,
  labelled as such);
* ``cores``: the two vector envs at ``--total-vehicles`` vehicles timed with
  ``numba.set_num_threads(1)`` and with all the Numba threads (the ``prange`` kernels run above
  ``auv_envs.core.kernels.PARALLEL_THRESHOLD`` vehicles per batch);
* ``per_agent``: FormationVectorEnv with 3, 9, 17 and 33 AUVs per formation (``n_followers``
  2 ... 32, on the straight pipeline so that every fleet's lanes fit) at ``--total-vehicles``
  vehicles in all: the cost per agent-step should not grow with the fleet;
* ``sb3``: SB3 PPO ``learn`` end to end (rollouts and updates) on the native SB3 vector env of
  PipelineFollowing-v0 (``--sb3-envs`` sub-envs, ``--sb3-steps`` env steps, default 10000 x
  ``--seconds``), timed after one untimed iteration: env steps per second of training.

Method: each row is built, reset and warmed up (JIT compilation, first steps) untimed, then timed
``--repeats`` times (default 3) for ``--seconds`` each with ``time.perf_counter`` around every
``step`` call; the median rate is reported. Envs without auto-reset (the single env, the parallel
env, MPE) are reset outside the timed region when their episode ends (the count is in the JSON);
the vector envs reset inside ``step`` (that is their semantics) and it is timed.

Shared machines: every row records how many cores *other* processes kept busy while it was timed
(``others``, from ``/proc/stat`` minus this process's CPU time); above ``--noise-cores`` the row
is timed again (``--retries``) and the least disturbed timing is kept, and ``--wait-quiet S``
waits up to S seconds for the other processes to go idle before each row. Rows and target checks
still disturbed are marked ("!", "repeat when quiet"). Multi-threaded rows (VMAS's torch
threads, the Numba ``prange`` kernels) are the ones a busy core slows down most.

Columns: ``calls/s`` = ``step`` calls per second; ``env-steps/s`` = calls/s x N (scenarios);
``veh-steps/s`` = calls/s x vehicles (agents) in all.

Then the target checks (the issue's): (a) ``parallel_env().step`` >= 6x MPE simple_spread (N=3,
continuous) steps/s; (b) the vector envs with ``--total-vehicles`` vehicles in all >= 3x VMAS
simple_spread with as many agents (agent-steps/s), and within 1.5x of the fused reference; (c)
memory < 1 GiB; (d) the cost per agent-step of FormationVectorEnv at 33 AUVs per formation
within 1.5x of that at 3 (``per_agent`` rows); and (e), for information, the speed-up of all
Numba threads over one (``cores`` rows).

Run: ``python -m baselines.throughput [--seconds 2] [--sizes 1,64,1024,8192] [--only a,b]
[--out results/throughput] [--no-peers]``.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import importlib.util
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import ArgumentParser, check_out_dir, run_main

DEFAULT_SIZES = (1, 64, 1024, 8192)
N_ACTION_BATCHES = 64
MEMORY_STEPS = 100
MEMORY_TARGET_MIB = 1024.0
#: vehicles per formation of the per-agent cost rows (``n_followers`` = these minus 1)
PER_AGENT_FLEETS = (3, 9, 17, 33)
#: the issue's targets: (a) parallel_env / MPE, (b) vector env / VMAS, fused / vector env,
#: (d) per-agent cost at the largest / the smallest fleet
TARGET_MPE, TARGET_VMAS, TARGET_FUSED, TARGET_PER_AGENT = 6.0, 3.0, 1.5, 1.5
#: rows timed while other processes kept more cores busy than this are marked in the table
NOISY_CORES = 0.15
SINGLE_ID = "auv_envs/PipelineFollowing-v0"

#: row groups, in run order (the names accepted by --only)
GROUPS = (
    "single",
    "single_unwrapped",
    "parallel",
    "mpe",
    "mpe_discrete",
    "gym_vector",
    "formation_vector",
    "tasks",
    "vmas",
    "fused",
    "cores",
    "per_agent",
    "sb3",
    "memory",
)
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


@dataclass
class Row:
    group: str
    name: str
    num_envs: int
    vehicles: int | None = None
    status: str = "ok"
    calls_per_s: float | None = None
    repeats: list[float] = field(default_factory=list)
    steps_timed: int = 0
    resets: int = 0
    build_s: float | None = None
    others_cpu: float | None = None  #: cores other processes kept busy while this was timed
    attempts: int = 0
    note: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def env_steps_per_s(self) -> float | None:
        return None if self.calls_per_s is None else self.calls_per_s * self.num_envs

    @property
    def vehicle_steps_per_s(self) -> float | None:
        if self.calls_per_s is None or self.vehicles is None:
            return None
        return self.calls_per_s * self.vehicles

    def to_dict(self) -> dict:
        d = asdict(self)
        d["env_steps_per_s"] = self.env_steps_per_s
        d["vehicle_steps_per_s"] = self.vehicle_steps_per_s
        return d


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------- timing
def cpu_snapshot() -> tuple[float, float, float] | None:
    """(CPU-seconds all CPUs were busy, CPU-seconds of this process, wall clock) or None.

    The difference of two snapshots tells how much CPU *other* processes used meanwhile: the
    benchmark shares the machine, and a row timed while another process held a core (this one
    or a worker thread's) is not a fair number.
    """
    try:
        with open("/proc/stat") as f:
            vals = [int(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    busy = (sum(vals) - vals[3] - vals[4]) / os.sysconf("SC_CLK_TCK")  # minus idle, iowait
    t = os.times()
    return busy, t.user + t.system, time.perf_counter()


def others_cpu(before, after) -> float | None:
    """Mean number of cores other processes kept busy between two :func:`cpu_snapshot`."""
    if before is None or after is None or after[2] <= before[2]:
        return None
    other = (after[0] - before[0]) - (after[1] - before[1])
    return max(0.0, other / (after[2] - before[2]))


def wait_until_quiet(max_wait_s: float, threshold: float, probe_s: float = 0.5) -> float | None:
    """Wait (at most ``max_wait_s``) until other processes keep at most ``threshold`` cores busy
    over ``probe_s``; returns the last reading (None when it cannot be read)."""
    t_end = time.perf_counter() + max_wait_s
    while True:
        before = cpu_snapshot()
        time.sleep(probe_s)
        noise = others_cpu(before, cpu_snapshot())
        if noise is None or noise <= threshold or time.perf_counter() >= t_end:
            return noise


@dataclass
class Timing:
    rate: float
    repeats: list[float]
    steps: int
    resets: int
    others_cpu: float | None


def warm_up(case: Case, seconds: float) -> None:
    """Untimed: at least 5 steps and min(0.5 s, seconds / 2) (JIT compilation, first steps)."""
    t_end = time.perf_counter() + min(0.5, 0.5 * seconds)
    n = 0
    while n < 5 or time.perf_counter() < t_end:
        if case.step(case.i) and case.reset is not None:
            case.reset()
        case.i += 1
        n += 1


def measure(case: Case, seconds: float, repeats: int, min_steps: int = 3) -> Timing:
    """Time ``repeats`` runs of ``seconds`` (``perf_counter`` around every step; resets untimed)."""
    rates, total, resets = [], 0, 0
    clock = time.perf_counter
    before = cpu_snapshot()
    for _ in range(repeats):
        n, busy = 0, 0.0
        t_stop = clock() + seconds
        while True:
            t0 = clock()
            done = case.step(case.i)
            t1 = clock()
            busy += t1 - t0
            case.i += 1
            n += 1
            if done and case.reset is not None:
                case.reset()
                resets += 1
            if n >= min_steps and t1 >= t_stop:
                break
        rates.append(n / busy)
        total += n
    noise = others_cpu(before, cpu_snapshot())
    return Timing(statistics.median(rates), rates, total, resets, noise)


def run_row(group: str, name: str, num_envs: int, build: Callable[[], Case], args) -> Row:
    """Build, measure and close one row; import errors and other failures become its status.

    When other processes used more than ``args.noise_cores`` cores during the timing, the row
    is timed again (``args.retries`` times at most, after ``args.retry_wait`` s) and the
    least disturbed timing is kept.
    """
    log(f"  {name} (N={num_envs}) ...")
    peer = group in PEER_GROUPS
    t0 = time.perf_counter()
    try:
        case = build()
    except Unavailable as e:
        return Row(group, name, num_envs, status=str(e))
    except ImportError as e:
        status = "skipped (not installed)" if peer else f"unavailable ({_short(e)})"
        return Row(group, name, num_envs, status=status)
    except Exception as e:  # noqa: BLE001 - a failing row must not stop the benchmark
        traceback.print_exc(file=sys.stderr)
        return Row(group, name, num_envs, status=f"unavailable ({_short(e)})")
    build_s = time.perf_counter() - t0
    attempts: list[Timing] = []
    try:
        warm_up(case, args.seconds)
        for attempt in range(args.retries + 1):
            if attempt:
                log(f"    others used {attempts[-1].others_cpu:.2f} cores: timing again")
                time.sleep(args.retry_wait)
            if args.wait_quiet > 0:
                wait_until_quiet(args.wait_quiet, args.noise_cores)
            attempts.append(measure(case, args.seconds, args.repeats))
            noise = attempts[-1].others_cpu
            if noise is None or noise <= args.noise_cores:
                break
    except Exception as e:  # noqa: BLE001
        traceback.print_exc(file=sys.stderr)
        return Row(group, name, num_envs, case.vehicles, status=f"failed ({_short(e)})")
    finally:
        if case.close is not None:
            try:
                case.close()
            except Exception:  # noqa: BLE001
                pass
    best = min(attempts, key=lambda t: t.others_cpu if t.others_cpu is not None else 0.0)
    row = Row(group, name, num_envs, case.vehicles, build_s=build_s, note=case.note)
    row.calls_per_s, row.repeats = best.rate, best.repeats
    row.steps_timed, row.resets, row.others_cpu = best.steps, best.resets, best.others_cpu
    row.attempts = len(attempts)
    row.extra["all_attempts"] = [asdict(t) for t in attempts]
    del case
    gc.collect()
    log(f"    {row.calls_per_s:,.1f} calls/s, {row.vehicle_steps_per_s:,.0f} veh-steps/s")
    return row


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


# ---------------------------------------------------------------------------------- our envs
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


def run_sb3(num_envs: int, steps: int) -> Row:
    """SB3 PPO training end to end on the native SB3 vector env of PipelineFollowing-v0:
    ``model.learn(steps)`` (rollouts and updates), timed after one untimed iteration (JIT,
    torch warm-up). ``calls/s``: vector-env steps per second of training (rollout steps of all
    ``num_envs`` sub-envs, the updates' time included); ``env-steps/s``: env steps per second."""
    name = "SB3 PPO learn, PipelineFollowingVecEnv"
    log(f"  {name} (N={num_envs}, {steps} steps) ...")
    try:
        import torch
        from stable_baselines3 import PPO

        from auv_envs.vector.sb3_vec import make_sb3_vec_env
    except ImportError as e:
        return Row("sb3", name, num_envs, status=f"skipped (not installed: {_short(e, 60)})")
    n_steps = 128
    per_iter = n_steps * num_envs
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a small MLP: threads only add overhead (and take the cores)
    try:
        venv = make_sb3_vec_env(num_envs)
        venv.seed(0)
        model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=256, n_epochs=4,
                    device="cpu", seed=0, verbose=0)  # fmt: skip
        model.learn(total_timesteps=per_iter)  # warm-up iteration, untimed
        iters = max(1, round(steps / per_iter))
        before = cpu_snapshot()
        t0 = time.perf_counter()
        model.learn(total_timesteps=iters * per_iter, reset_num_timesteps=False)
        elapsed = time.perf_counter() - t0
        noise = others_cpu(before, cpu_snapshot())
        venv.close()
    except Exception as e:  # noqa: BLE001 - a failing row must not stop the benchmark
        traceback.print_exc(file=sys.stderr)
        return Row("sb3", name, num_envs, status=f"failed ({_short(e)})")
    finally:
        torch.set_num_threads(threads)
    row = Row("sb3", name, num_envs, num_envs, others_cpu=noise, attempts=1)
    row.calls_per_s = iters * n_steps / elapsed  # vector-env steps (of N sub-envs) per second
    row.repeats = [row.calls_per_s]
    row.steps_timed = iters * per_iter
    row.note = (
        f"{iters} PPO iterations of n_steps={n_steps} x N, batch 256, 4 epochs, MlpPolicy, "
        "torch 1 thread; env-steps/s = training env steps/s"
    )
    log(f"    {row.env_steps_per_s:,.0f} training env-steps/s")
    return row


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


# ---------------------------------------------------------------------------------- peers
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


# ---------------------------------------------------------------------------------- memory
def memory_probe(kind: str, num_envs: int, steps: int = MEMORY_STEPS) -> dict | None:
    """Run in a fresh interpreter: build ``kind`` with ``num_envs`` scenarios, reset, step; print
    the peak resident set (``ru_maxrss``, MiB) at each stage as one JSON line.

    Linux keeps ``ru_maxrss`` across ``execve``, so a child started by a big process reports at
    least the parent's resident size at the fork. The probe therefore forks once more at its
    start and measures in that grandchild, whose count starts from this small interpreter (the
    address space's own high-water mark ``VmHWM`` is recorded as a cross-check).
    """
    import resource

    if hasattr(os, "fork"):
        pid = os.fork()
        if pid != 0:  # the intermediate process: wait and pass the status on
            _, status = os.waitpid(pid, 0)
            code = os.waitstatus_to_exitcode(status)
            if code != 0:
                raise SystemExit(code)
            return None
        try:
            memory_probe_here(kind, num_envs, steps, resource)
        except BaseException:  # noqa: BLE001 - report and leave with a failure status
            traceback.print_exc()
            sys.stdout.flush()
            os._exit(1)
        sys.stdout.flush()
        os._exit(0)
    return memory_probe_here(kind, num_envs, steps, resource)


def _vm_hwm_mib() -> float | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:  # pragma: no cover
        pass
    return None


def memory_probe_here(kind: str, num_envs: int, steps: int, resource) -> dict:
    def peak() -> float:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux

    out = {"kind": kind, "num_envs": num_envs, "steps": steps, "start_mib": peak()}
    if kind == "formation_vector":
        from auv_envs.vector.formation_vector import FormationVectorEnv

        out["imported_mib"] = peak()
        env = FormationVectorEnv(num_envs)
        _reset(env, 0)
        shape = _formation_action_shape(env, num_envs)
        step = env.step
    else:
        from auv_envs.tasks import FormationTask
        from auv_envs.tasks.options import FormationOptions

        out["imported_mib"] = peak()
        task = FormationTask(FormationOptions.from_kwargs(), num_envs=num_envs)
        task.reset(seeds=np.arange(num_envs))
        shape = (num_envs, task.n_agents, task.act_dim)
        step = task.step
    out["built_mib"] = peak()
    out["vehicles"] = shape[0] * shape[1]
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.0, 1.0, size=(4, *shape)).astype(np.float32)
    for i in range(steps):
        step(acts[i % 4])
    out["peak_mib"] = peak()
    out["vm_hwm_mib"] = _vm_hwm_mib()
    print("MEMORY_PROBE " + json.dumps(out), flush=True)
    return out


def run_memory(kind: str, num_envs: int, timeout_s: float = 600.0) -> Row:
    name = {
        "formation_vector": "FormationVectorEnv peak RSS",
        "formation_task": "ref: FormationTask peak RSS (stand-in)",
    }[kind]
    log(f"  {name} (N={num_envs}, fresh subprocess) ...")
    code = f"from baselines.throughput import memory_probe; memory_probe({kind!r}, {num_envs})"
    root = Path(__file__).resolve().parents[1]
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            cwd=root,
        )
    except subprocess.TimeoutExpired:
        return Row("memory", name, num_envs, status=f"failed (timeout {timeout_s:.0f} s)")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("MEMORY_PROBE ")]
    if proc.returncode != 0 or not lines:
        err = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        if "ModuleNotFoundError" in err or "ImportError" in err:
            return Row("memory", name, num_envs, status=f"unavailable ({err[:90]})")
        return Row("memory", name, num_envs, status=f"failed ({err[:90]})")
    data = json.loads(lines[-1][len("MEMORY_PROBE ") :])
    row = Row("memory", name, num_envs, data["vehicles"], extra=data)
    row.note = (
        f"{data['steps']} steps; after imports {data['imported_mib']:.0f} MiB, "
        f"built {data['built_mib']:.0f} MiB"
    )
    log(f"    peak {data['peak_mib']:.0f} MiB")
    return row


# ---------------------------------------------------------------------------------- machine
def machine_info() -> dict:
    info: dict[str, Any] = {
        "cpu_model": "unknown",
        "logical_cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }
    try:
        info["usable_cpus"] = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        info["usable_cpus"] = os.cpu_count()
    try:
        text = Path("/proc/cpuinfo").read_text()
        cores = set()
        phys = None
        for line in text.splitlines():
            key, _, value = line.partition(":")
            key, value = key.strip(), value.strip()
            if key == "model name" and info["cpu_model"] == "unknown":
                info["cpu_model"] = value
            elif key == "physical id":
                phys = value
            elif key == "core id":
                cores.add((phys, value))
        if cores:
            info["physical_cores"] = len(cores)
    except OSError:
        pass
    for pkg in ("numpy", "numba", "gymnasium", "pettingzoo", "mpe2", "vmas", "torch"):
        try:
            info[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            info[pkg] = None
    try:
        import numba

        info["numba_threads"] = numba.config.NUMBA_NUM_THREADS
    except ImportError:
        pass
    return info


def load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None


# ---------------------------------------------------------------------------------- report
def fmt_rate(x: float | None) -> str:
    if x is None:
        return "-"
    if x >= 1e6:
        return f"{x / 1e6:,.2f} M"
    if x >= 1e4:
        return f"{x / 1e3:,.1f} k"
    return f"{x:,.1f}"


def format_table(rows: list[Row]) -> str:
    head = (
        f"{'row':<40} {'N':>5} {'veh':>6} {'calls/s':>10} {'env-steps/s':>12} "
        f"{'veh-steps/s':>12} {'spread':>6} {'others':>6}  note"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        veh = "-" if r.vehicles is None else str(r.vehicles)
        lead = f"{r.name:<40} {r.num_envs:>5} {veh:>6}"
        if r.group == "memory":
            val = f"peak {r.extra['peak_mib']:.0f} MiB ({r.note})" if r.status == "ok" else r.status
            lines.append(f"{lead}  {val}")
            continue
        if r.status != "ok":
            lines.append(f"{lead}  {r.status}")
            continue
        spread = "-"
        if len(r.repeats) > 1 and r.calls_per_s:
            spread = f"{50 * (max(r.repeats) - min(r.repeats)) / r.calls_per_s:.0f}%"
        noise = "-" if r.others_cpu is None else f"{r.others_cpu:.2f}"
        if r.others_cpu is not None and r.others_cpu > NOISY_CORES:
            noise += "!"
        lines.append(
            f"{lead} {fmt_rate(r.calls_per_s):>10} {fmt_rate(r.env_steps_per_s):>12} "
            f"{fmt_rate(r.vehicle_steps_per_s):>12} {spread:>6} {noise:>6}  {r.note}"
        )
    lines.append(
        "spread: half the range of the repeats / median; others: cores that other processes "
        f"kept busy during the timing ('!' above {NOISY_CORES}: a disturbed number)"
    )
    return "\n".join(lines)


def _find(rows: list[Row], group: str, num_envs: int | None = None, name_has: str = ""):
    for r in rows:
        if r.group == group and r.status == "ok" and name_has in r.name:
            if num_envs is None or r.num_envs == num_envs:
                return r
    return None


def _check(
    label: str, value: float | None, target: float, higher: bool, why: str = "", used=()
) -> dict:
    if value is None:
        return {"label": label, "ratio": None, "target": target, "result": f"n/a ({why})"}
    ok = value >= target if higher else value <= target
    out = {"label": label, "ratio": value, "target": target, "result": "PASS" if ok else "MISS"}
    noisy = [r for r in used if r is not None and (r.others_cpu or 0.0) > NOISY_CORES]
    if noisy:
        worst = max(r.others_cpu for r in noisy)
        out["note"] = (
            f"timed while other processes kept up to {worst:.2f} cores busy: repeat when quiet"
        )
    return out


def target_checks(rows: list[Row], total: int, formation_n: int, vmas_n: int) -> list[dict]:
    checks = []
    par, mpe = _find(rows, "parallel"), _find(rows, "mpe")
    ratio = par.calls_per_s / mpe.calls_per_s if par and mpe else None
    checks.append(
        _check(
            "(a) formation_v0.parallel_env().step (3 AUVs) / MPE simple_spread N=3 (cont.) steps/s",
            ratio,
            TARGET_MPE,
            True,
            "needs rows parallel and mpe",
            (par, mpe),
        )
    )
    vmas = _find(rows, "vmas", vmas_n)
    for group, n, label, fused_kind in (
        ("gym_vector", total, "single-AUV make_vec", "single-AUV"),
        ("formation_vector", formation_n, "FormationVectorEnv", "formation"),
    ):
        row = _find(rows, group, n)
        fused = _find(rows, "fused", name_has=fused_kind)
        veh = row.vehicles if row else "?"
        va = vmas.vehicles if vmas else "?"
        r = row.vehicle_steps_per_s / vmas.vehicle_steps_per_s if row and vmas else None
        checks.append(
            _check(
                f"(b) {label} N={n} ({veh} veh) / VMAS simple_spread {va} agents, agent-steps/s",
                r,
                TARGET_VMAS,
                True,
                f"needs rows {group} N={n} and vmas N={vmas_n}",
                (row, vmas),
            )
        )
        r = fused.vehicle_steps_per_s / row.vehicle_steps_per_s if row and fused else None
        checks.append(
            _check(
                f"(b) fused reference ({fused_kind}, {fused.vehicles if fused else '?'} veh) / "
                f"{label} N={n}: slowdown",
                r,
                TARGET_FUSED,
                False,
                f"needs rows fused and {group} N={n}",
                (row, fused),
            )
        )
    fleets = [_find(rows, "per_agent", name_has=f" {v} AUVs") for v in PER_AGENT_FLEETS]
    ok = [r for r in fleets if r is not None and r.vehicle_steps_per_s]
    cost = None
    if len(ok) == len(PER_AGENT_FLEETS):
        cost = (1.0 / ok[-1].vehicle_steps_per_s) / (1.0 / ok[0].vehicle_steps_per_s)
    checks.append(
        _check(
            f"(d) FormationVectorEnv cost per agent-step, {PER_AGENT_FLEETS[-1]} / "
            f"{PER_AGENT_FLEETS[0]} AUVs per formation",
            cost,
            TARGET_PER_AGENT,
            False,
            "needs the per_agent rows",
            fleets,
        )
    )
    if ok:
        checks[-1]["per_agent_ns"] = {r.name.split()[1]: 1e9 / r.vehicle_steps_per_s for r in ok}
    mem = _find(rows, "memory", name_has="FormationVectorEnv")
    checks.append(
        _check(
            f"(c) FormationVectorEnv N={mem.num_envs if mem else '?'} peak RSS / 1 GiB",
            mem.extra["peak_mib"] / MEMORY_TARGET_MIB if mem else None,
            1.0,
            False,
            "needs row memory (FormationVectorEnv)",
        )
    )
    if mem:
        checks[-1]["peak_mib"] = mem.extra["peak_mib"]
    for label in ("make_vec PipelineFollowing-v0", "FormationVectorEnv"):
        one = _find(rows, "cores", name_has=f"{label}, 1 thread")
        many = [r for r in rows if r.group == "cores" and r.status == "ok"
                and r.name.startswith(f"{label}, ") and r is not one]  # fmt: skip
        if one is not None and many:
            speedup = many[0].calls_per_s / one.calls_per_s
            label_e = f"(e) {label}: {many[0].name.split(', ')[1]} / 1 thread, speed-up"
            c = _check(label_e, speedup, 1.0, True, "", (one, many[0]))
            c["result"] = "INFO"
            checks.append(c)
    if total != 8192:
        for c in checks[1:]:
            if "(c)" in c["label"]:
                continue
            c["size_note"] = f"measured at {total} vehicles, the target is stated at 8192"
    return checks


def format_checks(checks: list[dict]) -> str:
    lines = []
    for c in checks:
        ratio = "-" if c["ratio"] is None else f"{c['ratio']:.2f}x"
        extra = f" ({c['peak_mib']:.0f} MiB)" if "peak_mib" in c else ""
        if "per_agent_ns" in c:
            extra = " (" + ", ".join(f"{k} AUVs {v:,.0f} ns" for k, v in c["per_agent_ns"].items())
            extra += ")"
        sign = ">=" if "(a)" in c["label"] or "VMAS" in c["label"] or "(e)" in c["label"] else "<="
        lines.append(
            f"{c['result']:<5} {c['label']}: {ratio}{extra} (target {sign} {c['target']:g})"
        )
        for key in ("size_note", "note"):
            if key in c:
                lines.append(f"      note: {c[key]}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------- main
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.throughput",
        description="Steps/s and vehicle-steps/s of the auv_envs environments, their peers "
        "(MPE simple_spread, VMAS simple_spread) and a fused Numba reference, in one process; "
        "then the throughput and memory target checks.",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=2.0,
        help="duration of each timed repeat of a row (s, default 2.0)",
    )
    p.add_argument("--repeats", type=int, default=3, help="timed repeats per row (median, 3)")
    p.add_argument(
        "--sizes",
        type=_int_list,
        default=list(DEFAULT_SIZES),
        help="comma-separated numbers of vector envs N (default 1,64,1024,8192)",
    )
    p.add_argument(
        "--total-vehicles",
        type=int,
        default=None,
        help="vehicles (agents) in all for the equal-size rows, the fused reference and target "
        "(b) (default: the largest of --sizes)",
    )
    p.add_argument(
        "--memory-envs",
        type=int,
        default=None,
        help="scenarios of the formation vector env in the memory probe (default: largest size)",
    )
    p.add_argument(
        "--only",
        type=_name_list,
        default=None,
        help=f"comma-separated row groups to run, of: {', '.join(GROUPS)}",
    )
    p.add_argument("--no-peers", action="store_true", help="leave out MPE and VMAS")
    p.add_argument(
        "--sb3-steps",
        type=int,
        default=None,
        help="env steps of the timed SB3 PPO training (default 10000 x --seconds, at least "
        "2048: 20000 at the default --seconds 2)",
    )
    p.add_argument(
        "--sb3-envs", type=int, default=16, help="sub-envs of the SB3 PPO row (default 16)"
    )
    p.add_argument(
        "--noise-cores",
        type=float,
        default=0.15,
        help="time a row again when other processes kept more than this many cores busy "
        "meanwhile (default 0.15)",
    )
    p.add_argument(
        "--wait-quiet",
        type=float,
        default=0.0,
        help="before timing a row, wait up to this long (s) until other processes are idle "
        "(default 0: do not wait); for shared machines",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=None,
        help="extra timings of a disturbed row (default 2; 0 when --seconds < 0.5)",
    )
    p.add_argument(
        "--retry-wait",
        type=float,
        default=None,
        help="pause before timing again (s, default min(3, 2 x --seconds))",
    )
    p.add_argument("--out", type=Path, default=None, help="results folder (JSON + config)")
    args = p.parse_args(argv)
    if args.retries is None:
        args.retries = 2 if args.seconds >= 0.5 else 0
    if args.retry_wait is None:
        args.retry_wait = min(3.0, 2.0 * args.seconds)
    if not 0 < args.seconds < float("inf") or args.repeats < 1 or args.retries < 0:
        p.error("--seconds must be > 0, --repeats >= 1 and --retries >= 0")
    if any(n < 1 for n in args.sizes):
        p.error("--sizes must be positive integers")
    if args.total_vehicles is None:
        args.total_vehicles = max(args.sizes)
    if args.memory_envs is None:
        args.memory_envs = max(args.sizes)
    if args.sb3_steps is None:
        args.sb3_steps = max(2048, round(10000 * args.seconds))
    if args.sb3_steps < 1 or args.sb3_envs < 1:
        p.error("--sb3-steps and --sb3-envs must be >= 1")
    return args


def _int_list(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None


def _name_list(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    unknown = sorted(set(names) - set(GROUPS))
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown row group(s) {unknown}; known: {GROUPS}")
    return names


def plan(args: argparse.Namespace) -> tuple[list[tuple], int, int]:
    """The rows to run: (group, name, N, build) or (group, kind, N, None) for memory."""
    want = set(args.only or GROUPS)
    if args.no_peers:
        want -= set(PEER_GROUPS)
    total = args.total_vehicles
    per = _formation_vehicles_per_scenario()
    formation_n = max(1, round(total / per))
    vmas_n = max(1, round(total / 3))
    sizes = list(dict.fromkeys(args.sizes))
    rows: list[tuple] = []

    def add(group, name, n, build):
        if group in want:
            rows.append((group, name, n, build))

    add("single", f"gym.make({SINGLE_ID.split('/')[1]})", 1, lambda: build_single(False))
    add("single_unwrapped", "  .unwrapped", 1, lambda: build_single(True))
    add("parallel", "formation_v0.parallel_env() 3 AUVs", 1, build_parallel)
    add("mpe", "MPE simple_spread N=3 (mpe2)", 1, lambda: build_mpe(True))
    add("mpe_discrete", "MPE simple_spread N=3 discrete", 1, lambda: build_mpe(False))
    for n in sizes:
        add("gym_vector", "make_vec PipelineFollowing-v0", n, lambda n=n: build_gym_vector(n))
    for n in dict.fromkeys([*sizes, formation_n]):
        add("formation_vector", "FormationVectorEnv", n, lambda n=n: build_formation_vector(n))
    add("tasks", "ref: PipelineFollowingTask (layer 3)", total, lambda: build_task("single", total))
    add("tasks", "ref: FormationTask (layer 3)", formation_n,
        lambda: build_task("formation", formation_n))  # fmt: skip
    for n in dict.fromkeys([*sizes, vmas_n]):
        add("vmas", "VMAS simple_spread 3 agents (cpu)", n, lambda n=n: build_vmas(n))
    add("fused", "fused reference, single-AUV", total, lambda: build_fused("single", total))
    add("fused", "fused reference, formation", formation_n,
        lambda: build_fused("formation", formation_n))  # fmt: skip
    add("fused", "ref: RK4 dynamics kernel only, single", total,
        lambda: build_fused("single", total, dynamics_only=True))  # fmt: skip
    threads = numba_threads()
    for label, n, build in (
        ("make_vec PipelineFollowing-v0", total, build_gym_vector),
        ("FormationVectorEnv", formation_n, build_formation_vector),
    ):
        for k in dict.fromkeys((1, threads)):
            add("cores", f"{label}, {k} thread{'s' * (k > 1)}", n,
                lambda n=n, build=build, k=k: with_threads(lambda: build(n), k))  # fmt: skip
    for v in PER_AGENT_FLEETS:
        n = max(1, round(total / v))
        add("per_agent", f"FormationVectorEnv {v} AUVs/formation", n,
            lambda n=n, v=v: build_formation_fleet(n, v))  # fmt: skip
    add("sb3", "sb3", args.sb3_envs, None)
    add("memory", "formation_vector", args.memory_envs, None)
    return rows, formation_n, vmas_n


#: the module each peer row group imports
PEER_MODULES = {"mpe": "mpe2", "mpe_discrete": "mpe2", "vmas": "vmas"}


def check_args(args: argparse.Namespace) -> None:
    """What parsing cannot check: the output folder, and that peers asked for by name
    (``--only mpe``) are installed (without ``--only`` a missing peer is a skipped row)."""
    if args.out is not None:
        check_out_dir(args.out)
    for group in args.only or ():
        module = PEER_MODULES.get(group)
        if module is not None and importlib.util.find_spec(module) is None:
            raise ValueError(
                f"--only {group} needs the optional dependency {module!r}: "
                'pip install -e ".[peers]"'
            )


def main(argv: list[str] | None = None) -> int:
    """The command line (:func:`run` does the work); user mistakes raise (``python -m`` prints
    them through :func:`baselines.cli.run_main` as one ``error: ...`` line, exit status 2)."""
    args = parse_args(argv)
    check_args(args)
    run(args)
    return 0


def run(args: argparse.Namespace) -> dict:
    """Measure every row of ``args`` (:func:`parse_args`), print the table and the target
    checks, write ``--out``; returns the result (as in ``throughput.json``)."""
    command = shlex.join(getattr(sys, "orig_argv", [sys.executable, *sys.argv]))
    machine = machine_info()
    load_before = load_average()
    steps, formation_n, vmas_n = plan(args)
    log(f"throughput: {len(steps)} rows, {args.repeats} x {args.seconds:g} s each")
    rows: list[Row] = []
    t_start = time.perf_counter()
    for k, (group, name, n, build) in enumerate(steps, 1):
        log(f"[{k}/{len(steps)}] {group}")
        if group == "sb3":
            rows.append(run_sb3(n, args.sb3_steps))
        elif group == "memory":
            rows.append(run_memory(name, n))
            if rows[-1].status != "ok":  # the bare task as a stand-in, labelled as such
                rows.append(run_memory("formation_task", n))
        else:
            rows.append(run_row(group, name, n, build, args))
    elapsed = time.perf_counter() - t_start
    load_after = load_average()
    checks = target_checks(rows, args.total_vehicles, formation_n, vmas_n)

    print(f"command: {command}")
    print(
        f"machine: {machine['cpu_model']}, {machine['logical_cpus']} logical CPUs "
        f"({machine['usable_cpus']} usable, {machine.get('physical_cores', '?')} cores); "
        f"python {machine['python']}, numpy {machine['numpy']}, numba {machine['numba']} "
        f"({machine.get('numba_threads', '?')} threads), gymnasium {machine['gymnasium']}, "
        f"pettingzoo {machine['pettingzoo']}, mpe2 {machine['mpe2']}, vmas {machine['vmas']}, "
        f"torch {machine['torch']}"
    )
    print(f"load average before {load_before}, after {load_after}; run took {elapsed:.0f} s")
    print(
        f"method: median of {args.repeats} x {args.seconds:g} s after warm-up; random actions "
        f"precomputed ({N_ACTION_BATCHES} batches); rows without auto-reset are reset untimed"
    )
    print()
    print(format_table(rows))
    print()
    print("target checks:")
    print(format_checks(checks))
    if any(r.status == "skipped (not installed)" for r in rows):
        print('\nnote: peers skipped as not installed: pip install -e ".[peers]"')

    result = {
        "command": command,
        "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "machine": machine,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "elapsed_s": elapsed,
        "rows": [r.to_dict() for r in rows],
        "targets": checks,
    }
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "throughput.json").write_text(json.dumps(result, indent=2))
        (args.out / "config.json").write_text(json.dumps(result["config"], indent=2))
        print(f"\nresults: {args.out / 'throughput.json'}", flush=True)
    return result


if __name__ == "__main__":
    sys.exit(run_main(main))
