"""The process pool that runs an evaluation's episodes: spawned workers (nothing of the parent's
state leaks into them), a bounded queue, results collected as they finish, and every worker
stopped at once on an interruption or an error."""

from __future__ import annotations

import itertools
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from .workers import init_worker, sigint_ignored

IN_FLIGHT_PER_WORKER = 2  # tasks queued per worker at a time
WORKERS_PER_CORE = 4  # more only slow a run down: each worker holds its own env and policy


def check_workers(workers: object) -> None:
    """Refuse a worker count that is not an integer from 1 to :data:`WORKERS_PER_CORE` per core
    (``ValueError``, saying so)."""
    most = WORKERS_PER_CORE * (os.cpu_count() or 1)
    if isinstance(workers, bool) or not (isinstance(workers, int) and 1 <= workers <= most):
        raise ValueError(
            f"workers must be an integer from 1 to {most} ({WORKERS_PER_CORE} per core: each "
            f"holds its own environment and policy), got {workers!r}"
        )


def run_in_pool(
    function: Callable[..., Any],
    tasks: Sequence[tuple],
    workers: int,
    collect: Callable[[tuple, Any], None],
) -> None:
    """``function(*task)`` for every task in a pool of ``workers`` processes; ``collect(task,
    result)`` in this process as each one finishes. ``function`` must be importable by name (a
    module's top-level function), its arguments and results picklable.

    At most :data:`IN_FLIGHT_PER_WORKER` tasks per worker are queued at a time, in order. The
    workers are started with SIGINT ignored (:func:`~shield.evaluation.workers.sigint_ignored`)
    so that a Ctrl-C reaches only this process, and die with it
    (:func:`~shield.evaluation.workers.init_worker`). On any exception (an interruption, a task
    that raised, an error in ``collect``) the queued tasks are cancelled and the workers stopped
    at once (their running tasks are lost; the finished ones have been collected), and the
    exception propagates.
    """
    context = multiprocessing.get_context("spawn")
    queue = iter(tasks)
    futures: dict[Future, tuple] = {}

    def submit(pool: ProcessPoolExecutor, count: int) -> None:
        for task in itertools.islice(queue, count):
            futures[pool.submit(function, *task)] = task

    with sigint_ignored():  # the pool starts its workers as the first tasks are queued
        pool = ProcessPoolExecutor(
            min(workers, len(tasks)), mp_context=context, initializer=init_worker,
            initargs=(os.getpid(),),
        )  # fmt: skip
        submit(pool, IN_FLIGHT_PER_WORKER * workers)
    with pool:
        try:
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    task = futures.pop(future)
                    collect(task, future.result())
                submit(pool, len(done))
        except BaseException:
            for process in list(pool._processes.values()):  # the pool has no public terminate
                process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
