"""Campaign throughput: episodes per second on the process pool and on a local Ray, against the
worker count, and what Ray costs per episode.

One campaign cell (``highway-fast-v0``, the shipped DQN behind ``highway-discrete``, full
30-step episodes), N episodes, run by each backend with 1 and 2 workers in turn in this one run.
Printed per backend and worker count: the start-up (a local Ray's ``ray.init``; the pool starts
inside its run), the wall-clock time of the run, episodes per second and the ratio to the pool
with one worker, the median and p99 of an episode's own time in its worker, and the overhead per
episode, ``wall x workers / N - mean episode time``: the seconds per episode that a worker spends
on anything but the episode (building the env and shield once, queues, serialisation). The rows
of every run are checked to be the same (latencies aside).

    python benchmarks/campaign_throughput.py [--episodes 40] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import ray
from rich.console import Console
from rich.table import Table

from shield.campaigns.backends import LocalBackend, RayBackend, plan_tasks
from shield.campaigns.plan import campaign_from_dict
from shield.campaigns.rows import MEASURED


def run(backend, campaign) -> tuple[float, list[dict]]:
    """The wall-clock seconds of running every episode of the campaign, and the rows."""
    rows: list[dict] = []
    tasks = plan_tasks(backend, campaign.cells, campaign.episodes, campaign.max_steps,
                       lambda cell: list(range(campaign.episodes)))  # fmt: skip
    start = time.perf_counter()
    backend.run(tasks, rows.extend)
    return time.perf_counter() - start, sorted(rows, key=lambda r: r["episode"])


def main() -> None:
    """Run every backend and worker count, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40, help="episodes per run (40)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    campaign = campaign_from_dict({
        "name": "throughput", "episodes": args.episodes, "envs": ["highway-fast-v0"],
        "policies": ["highway-dqn"], "shields": ["highway-discrete"],
    })  # fmt: skip
    results = []
    for workers in args.workers:
        wall, rows = run(LocalBackend(workers), campaign)
        results.append(("pool", workers, 0.0, wall, rows))
        start = time.perf_counter()
        ray.init(num_cpus=workers, include_dashboard=False, logging_level="WARNING")
        startup = time.perf_counter() - start
        try:
            wall, rows = run(RayBackend(workers), campaign)
        finally:
            ray.shutdown()
        results.append(("ray", workers, startup, wall, rows))
    reference = [{k: v for k, v in r.items() if k not in MEASURED} for r in results[0][4]]
    for *_, rows in results:
        assert [{k: v for k, v in r.items() if k not in MEASURED} for r in rows] == reference
    base = args.episodes / results[0][3]
    table = Table(title=f"campaign throughput: highway-fast-v0, highway-dqn behind "
                        f"highway-discrete, {args.episodes} episodes per run")  # fmt: skip
    for column in ("backend", "workers", "start-up s", "wall s", "episodes/s", "x pool-1",
                   "episode median s", "episode p99 s", "overhead s/episode"):  # fmt: skip
        table.add_column(column, justify="left" if column == "backend" else "right")
    for name, workers, startup, wall, rows in results:
        seconds = np.array([r["episode_seconds"] for r in rows])
        rate = args.episodes / wall
        overhead = wall * workers / args.episodes - seconds.mean()
        table.add_row(name, str(workers), f"{startup:.1f}", f"{wall:.1f}", f"{rate:.2f}",
                      f"{rate / base:.2f}", f"{np.median(seconds):.3f}",
                      f"{np.percentile(seconds, 99):.3f}", f"{overhead:.3f}")  # fmt: skip
    console = Console(width=140)
    console.print(table)
    steps = sum(r["length"] for r in results[0][4])
    console.print(f"{steps} steps per run; the rows of every run are the same (latencies aside)")


if __name__ == "__main__":
    main()
