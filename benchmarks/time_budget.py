"""Does ``--time-limit`` hold? The learner loop's wall-clock time against its limit.

The loop decides by counts; its time limit is only a safety stop, checked between epochs, between
batches of boxes and between SOS solves. This script runs problems on which the limit is hit
(the bounds method on hi_ord_4 and hi_ord_6, which branch and bound cannot prove: the loop runs
until the stop) for several limits and seeds, and prints per limit the median and p99 of the
elapsed learner-plus-verifier time over the limit (target: at most 1.10), how often the stop was
hit. Torch is imported before the first run (its import is not the loop's time); the
fresh-sample re-check runs after the verdict and is reported apart (none here: nothing is
certified).

    python benchmarks/time_budget.py [--limits 5 20 60] [--seeds 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from rich.console import Console
from rich.progress import track
from rich.table import Table

from verifiers.certify.certificate import certify
from verifiers.certify.problems.catalogue import problem

PROBLEMS = ("hi_ord_4", "hi_ord_6")


def main() -> None:
    """Run every (problem, limit, seed) and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limits", type=float, nargs="+", default=[5.0, 20.0, 60.0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    import verifiers.certify.cegis  # noqa: F401  (torch's import is not the loop's time)

    jobs = [(name, limit, seed) for limit in args.limits for name in PROBLEMS
            for seed in range(args.seeds)]  # fmt: skip
    rows: dict[float, list[tuple[float, bool]]] = {}
    for name, limit, seed in track(jobs, description=f"{len(jobs)} runs"):
        began = time.perf_counter()
        data = certify(problem(name), "bounds", seed=seed, time_limit=limit, recheck_samples=0)
        elapsed = time.perf_counter() - began
        rows.setdefault(limit, []).append((elapsed / limit, bool(data["time_limit_hit"])))
    table = Table(title=f"time limit against elapsed time: {len(jobs)} runs on {PROBLEMS}")
    for column in ("limit s", "runs", "stop hit", "elapsed / limit median", "p99 (slowest)"):
        table.add_column(column, justify="right")
    for limit, results in rows.items():
        ratios = np.array([r for r, _ in results])
        table.add_row(f"{limit:g}", str(len(results)), str(sum(hit for _, hit in results)),
                      f"{np.median(ratios):.3f}", f"{np.percentile(ratios, 99):.3f}")  # fmt: skip
    Console().print(table)


if __name__ == "__main__":
    main()
