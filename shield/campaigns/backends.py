"""Where a campaign's episodes run: this machine's process pool (``local``) or Ray (``ray``).

A task is one cell's episodes, ``(cell, episodes, max_steps, indices)``, and its result the rows
of :func:`~shield.campaigns.rows.cell_rows`. Both backends hand each finished task's rows to the
caller as they arrive, and stop every running task on an interruption or an error.

- :class:`LocalBackend`: the process pool of ``shield eval`` (spawned workers that die with
  this process), one episode per task; with one worker, in this process.
- :class:`RayBackend`: Ray tasks of :data:`RAY_CHUNK` episodes each (fewer round trips than one
  per episode). Without an address, ``ray.init`` starts a Ray on this machine with ``workers``
  CPUs and stops it at the end; with one (``host:port``, or ``auto`` for the cluster this
  machine belongs to) it joins that cluster, whose every node must have barrier-shield
  installed (the same version). Ray is an optional extra: ``pip install -e ".[ray]"``.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable, Sequence
from typing import Protocol

from shield.evaluation.pool import check_workers, run_in_pool

from .plan import Cell
from .rows import cell_rows

Task = tuple[Cell, int, int, list[int]]
Collect = Callable[[list[dict]], None]
BACKENDS = ("local", "ray")
RAY_CHUNK = 4  # episodes per Ray task
RAY_IN_FLIGHT_PER_CPU = 2  # Ray tasks queued per CPU of the cluster
RAY_OBJECT_STORE_BYTES = 256 * 2**20  # a local Ray's object store: rows are small
RAY_INSTALL = (
    'Ray is not installed: pip install -e ".[ray]" in a clone of barrier-shield, or '
    'pip install "ray>=2.9"'
)


class Backend(Protocol):
    """Runs a campaign's tasks (see the module docstring); ``chunk``: episodes per task."""

    name: str
    chunk: int

    def run(self, tasks: Sequence[Task], collect: Collect) -> None:
        """Run every task; ``collect(rows)`` as each finishes."""
        ...


def plan_tasks(
    backend: Backend, cells: Sequence[Cell], episodes: int, max_steps: int,
    todo: Callable[[Cell], list[int]],
) -> list[Task]:  # fmt: skip
    """The tasks of the episodes ``todo(cell)`` of each cell, in grid order, ``backend.chunk``
    episodes of one cell each."""
    tasks = []
    for cell in cells:
        indices = todo(cell)
        for start in range(0, len(indices), backend.chunk):
            tasks.append((cell, episodes, max_steps, indices[start : start + backend.chunk]))
    return tasks


class LocalBackend:
    """This machine's process pool of ``workers`` processes (see the module docstring)."""

    name = "local"
    chunk = 1  # episode per task

    def __init__(self, workers: int = 1) -> None:
        check_workers(workers)
        self.workers = workers

    def run(self, tasks: Sequence[Task], collect: Collect) -> None:
        """Run the tasks in the pool, or in this process with one worker."""
        if self.workers == 1 or len(tasks) <= 1:
            for task in tasks:
                collect(cell_rows(*task))
            return
        run_in_pool(cell_rows, tasks, self.workers, lambda _, rows: collect(rows))


class RayBackend:
    """Ray tasks on a local Ray or a cluster (see the module docstring).

    Raises:
        ValueError: Ray is not installed (saying how to install it), or ``workers`` is out of
            range for a local Ray.
    """

    name = "ray"
    chunk = RAY_CHUNK

    def __init__(self, workers: int = 1, address: str | None = None) -> None:
        try:
            import ray  # noqa: F401
        except ModuleNotFoundError as exc:
            raise ValueError(f"--backend ray: {RAY_INSTALL}") from exc
        if address is None:
            check_workers(workers)
        self.workers, self.address = workers, address

    def run(self, tasks: Sequence[Task], collect: Collect) -> None:
        """Run the tasks as Ray tasks, :data:`RAY_IN_FLIGHT_PER_CPU` per CPU queued at a time;
        a Ray this call started is stopped at the end."""
        import ray

        started = not ray.is_initialized()
        if started:
            options = {"address": self.address} if self.address else {
                "num_cpus": self.workers, "object_store_memory": RAY_OBJECT_STORE_BYTES,
                "include_dashboard": False,
            }  # fmt: skip
            ray.init(logging_level=logging.WARNING, **options)
        try:
            cpus = int(ray.cluster_resources().get("CPU", 1))
            remote = ray.remote(num_cpus=1, max_retries=0)(cell_rows)
            queue = iter(tasks)
            pending = [
                remote.remote(*t) for t in itertools.islice(queue, RAY_IN_FLIGHT_PER_CPU * cpus)
            ]
            try:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    collect(ray.get(done[0]))
                    pending += [remote.remote(*t) for t in itertools.islice(queue, 1)]
            except BaseException:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise
        finally:
            if started:
                ray.shutdown()


def make_backend(name: str, workers: int = 1, address: str | None = None) -> Backend:
    """The backend called ``name`` (``local`` or ``ray``).

    Raises:
        ValueError: an unknown name, an address for the local backend, or as the backends do.
    """
    if name == "local":
        if address is not None:
            raise ValueError("--address joins a Ray cluster; use it with --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address)
    raise ValueError(f"unknown backend {name!r}; backends: {', '.join(BACKENDS)}")
