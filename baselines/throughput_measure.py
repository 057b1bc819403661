"""How the throughput benchmark (:mod:`baselines.throughput`) times a row and what it records.

A :class:`~baselines.throughput_cases.Case` is warmed up untimed, then timed ``repeats`` times
for ``seconds`` each with ``time.perf_counter`` around every ``step`` call (the median rate
is kept, :func:`run_row`); every row records how many cores *other* processes kept busy
meanwhile (``/proc/stat`` minus this process's CPU time). Also: SB3 PPO ``learn`` end to end
(:func:`run_sb3`), the peak resident memory of a fresh subprocess (:func:`run_memory`) and
the machine the numbers came from (:func:`machine_info`). Results are :class:`Row` records.
"""

from __future__ import annotations

import gc
import importlib.metadata
import importlib.util
import json
import os
import platform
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

from baselines.throughput_cases import (
    PEER_GROUPS,
    Case,
    Unavailable,
    _formation_action_shape,
    _reset,
    _short,
)

MEMORY_STEPS = 100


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
