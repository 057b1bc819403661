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
* ``options``: ``formation_v0.vector_env(N)`` (N = 1024, or the largest of ``--sizes`` below
  it) and ``formation_v0.parallel_env()`` in the configurations the learning runs use, side by
  side with the default: ``channel="micromodem"``, ``"nanomodem"``, ``leader_failure_time=100``
  and ``channel={"loss_model": "gilbert_elliott"}``; each also with the task's stage-by-stage
  step forced (``task.use_fused_step = False``) and an airtime channel on its NumPy step
  (``channel.use_kernel = False``), rows named ``unfused``: the same values by the path the
  modems and the leader failure took before they were compiled;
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

Then the target checks: (a) ``parallel_env().step`` >= 6x MPE simple_spread (N=3,
continuous) steps/s; (b) the vector envs with ``--total-vehicles`` vehicles in all at least VMAS
simple_spread with as many agents (agent-steps/s), and within 1.5x of the fused reference; (c)
memory < 1 GiB; (d) the cost per agent-step of FormationVectorEnv at 33 AUVs per formation
within 1.5x of that at 3 (``per_agent`` rows); (f) each option row within 1.2x of the
default's rate on the same env (``options`` rows); and (e), for information, the speed-up of all
Numba threads over one (``cores`` rows).

Run: ``python -m baselines.throughput [--seconds 2] [--sizes 1,64,1024,8192] [--only a,b]
[--out results/throughput] [--no-peers]``.

Code: the rows (how each env, task and peer is built and stepped) are in
:mod:`baselines.throughput_cases`, the timing, SB3, memory and machine records in
:mod:`baselines.throughput_measure`, the table and the target checks in
:mod:`baselines.throughput_report`; this module is the command line (:func:`plan` turns the
arguments into rows, :func:`run` runs them) and re-exports their names.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import json
import shlex
import sys
import time
from pathlib import Path

from baselines.cli import ArgumentParser, check_out_dir, run_main
from baselines.throughput_cases import (
    MPE_SPREAD_MODULES,
    N_ACTION_BATCHES,
    OPTION_CONFIGS,
    OPTION_ENVS,
    PEER_GROUPS,
    PER_AGENT_FLEETS,
    SINGLE_ID,
    Case,
    Unavailable,
    _formation_vehicles_per_scenario,
    build_formation_fleet,
    build_formation_vector,
    build_fused,
    build_gym_vector,
    build_mpe,
    build_option,
    build_parallel,
    build_single,
    build_task,
    build_vmas,
    import_simple_spread,
    numba_threads,
    with_threads,
)
from baselines.throughput_measure import (
    MEMORY_STEPS,
    Row,
    Timing,
    cpu_snapshot,
    load_average,
    log,
    machine_info,
    measure,
    memory_probe,
    memory_probe_here,
    others_cpu,
    run_memory,
    run_row,
    run_sb3,
    wait_until_quiet,
    warm_up,
)
from baselines.throughput_report import (
    MEMORY_TARGET_MIB,
    NOISY_CORES,
    TARGET_FUSED,
    TARGET_MPE,
    TARGET_PER_AGENT,
    TARGET_VMAS,
    fmt_rate,
    format_checks,
    format_table,
    target_checks,
)

__all__ = [
    "DEFAULT_SIZES",
    "GROUPS",
    "MEMORY_STEPS",
    "MEMORY_TARGET_MIB",
    "MPE_SPREAD_MODULES",
    "NOISY_CORES",
    "N_ACTION_BATCHES",
    "OPTION_CONFIGS",
    "OPTION_ENVS",
    "PEER_GROUPS",
    "PEER_MODULES",
    "PER_AGENT_FLEETS",
    "SINGLE_ID",
    "TARGET_FUSED",
    "TARGET_MPE",
    "TARGET_PER_AGENT",
    "TARGET_VMAS",
    "Case",
    "Row",
    "Timing",
    "Unavailable",
    "build_formation_fleet",
    "build_formation_vector",
    "build_fused",
    "build_gym_vector",
    "build_mpe",
    "build_option",
    "build_parallel",
    "build_single",
    "build_task",
    "build_vmas",
    "check_args",
    "cpu_snapshot",
    "fmt_rate",
    "format_checks",
    "format_table",
    "import_simple_spread",
    "load_average",
    "log",
    "machine_info",
    "main",
    "measure",
    "memory_probe",
    "memory_probe_here",
    "numba_threads",
    "others_cpu",
    "parse_args",
    "plan",
    "run",
    "run_memory",
    "run_row",
    "run_sb3",
    "target_checks",
    "wait_until_quiet",
    "warm_up",
    "with_threads",
]

DEFAULT_SIZES = (1, 64, 1024, 8192)

#: row groups, in run order (the names accepted by --only)
GROUPS = (
    "single",
    "single_unwrapped",
    "parallel",
    "mpe",
    "mpe_discrete",
    "gym_vector",
    "formation_vector",
    "options",
    "tasks",
    "vmas",
    "fused",
    "cores",
    "per_agent",
    "sb3",
    "memory",
)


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
    n_opt = min(OPTION_ENVS, max(sizes))
    for env_kind, n, label in (("vector", n_opt, "vector_env"), ("parallel", 1, "parallel_env")):
        for option in OPTION_CONFIGS:
            for fused in (True, False):
                name = f"{label}, {option}{'' if fused else ', unfused'}"
                add("options", name, n, lambda k=env_kind, n=n, o=option, f=fused:
                    build_option(k, o, n, f))  # fmt: skip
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
