"""Independent benchmark jobs in worker processes, results in the order of the jobs.

:func:`ordered_map` calls ``work(state, job)`` for every job, either in this process
(``workers <= 1``) or in ``workers`` spawned processes, each of which builds its own ``state``
once with ``init(*init_args)`` (so that nothing unpicklable, such as the lambdas of a policy
list, has to cross a process boundary) and runs the jobs handed to it one at a time. The
results come back in the order of ``jobs`` whatever the order the workers finish them, so a
job's result does not depend on the number of workers as long as ``work`` is deterministic
(every job of :mod:`baselines.benchmark` seeds its own episodes and builds its own task and
policy). Each worker limits NumPy's, Numba's and torch's threads to one, so that the workers
do not contend for the cores (the results do not depend on the thread count: a batched step
treats every env alike whatever the threads).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

__all__ = ["default_workers", "ordered_map"]

#: the thread-count variables each worker sets before it imports NumPy, Numba or torch
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS")  # fmt: skip

_STATE: Any = None
_WORK: Callable[[Any, Any], Any] | None = None


def default_workers() -> int:
    """The CPUs this process may run on (``os.sched_getaffinity``; ``os.cpu_count`` where that
    is unavailable), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _init_worker(init: Callable[..., Any], init_args: tuple, work: Callable[[Any, Any], Any]):
    global _STATE, _WORK
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    _STATE, _WORK = init(*init_args), work


def _run_one(job: Any) -> Any:
    assert _WORK is not None
    return _WORK(_STATE, job)


def ordered_map(
    work: Callable[[Any, Any], Any],
    jobs: Sequence[Any],
    init: Callable[..., Any],
    init_args: tuple = (),
    workers: int = 1,
    state: Any = None,
) -> Iterator[Any]:
    """``work(state, job)`` for every job of ``jobs``, yielded in the order of ``jobs``.

    Args:
        work: a module-level function (picklable by name) of ``(state, job)``.
        jobs: picklable job descriptions.
        init: a module-level function building a worker's ``state`` from ``init_args``.
        init_args: picklable arguments of ``init``.
        workers: processes (>= 1); 1 runs every job here, with ``state`` (built with ``init``
            when None), and never more workers than jobs are started.
        state: this process's state for ``workers == 1`` (e.g. the caller's policy list).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    workers = min(workers, len(jobs))
    if workers <= 1:
        if state is None:
            state = init(*init_args)
        for job in jobs:
            yield work(state, job)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("spawn")  # no fork: the parent may hold Numba / torch threads
    # (a worker that dies, e.g. in init, raises BrokenProcessPool here instead of hanging)
    with ProcessPoolExecutor(workers, ctx, _init_worker, (init, init_args, work)) as pool:
        yield from pool.map(_run_one, jobs)
