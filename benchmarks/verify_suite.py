"""Barrier certificate suite: every shipped problem x method x seed.

For each problem and method (``sampling``, ``bounds``, ``sos``) and seed, runs
``verifiers.certify.certificate.certify`` (60 s per run) and prints: success rate, the median and
p99 (the slowest, with 5 seeds) of the total time to a certificate, the median learner and verifier
time, the verifier's work (boxes examined, or SDP Gram blocks), the fresh-sample re-check's
violations (10^6 samples per condition by default), and the published reference figure beside our
median with the ratio, all measured in this run. Targets: barr_1 to barr_4 and the jet engine
certified soundly (bounds or SOS) in at most 60 s each at 100 % over the suite's seeds (0-4) and
over 10 fresh ones (``--seeds 100-109``); hi_ord_8 certified in at most 60 s. The certificates are
written to ``--out``. The library sets its own thread counts (one thread for its small models),
so the suite runs as the CLI and the Python API do.

Reference figures (other machines; for scale only): FOSSIL 2.0 barr_1 7.11 s and barr_3
29.35 s (mean, 100 % success); PRoTECT's SOS: jet engine 0.18 s, hi_ord_4 1.30 s, hi_ord_6
17.0 s, hi_ord_8 172 s.

    python benchmarks/verify_suite.py [--seeds 5 | --seeds 100-109] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from shield.cli.verify import certificate_size
from shield.files import atomic_write
from verifiers.certify.methods import METHODS
from verifiers.certify.problems.catalogue import PROBLEMS

REFERENCES = {  # (tool, seconds)
    ("barr_1", "bounds"): ("FOSSIL 2.0", 7.11),
    ("barr_3", "bounds"): ("FOSSIL 2.0", 29.35),
    ("jet_engine", "sos"): ("PRoTECT", 0.18),
    ("hi_ord_4", "sos"): ("PRoTECT", 1.30),
    ("hi_ord_6", "sos"): ("PRoTECT", 17.0),
    ("hi_ord_8", "sos"): ("PRoTECT", 172.0),
}
BENCHMARK_PROBLEMS = ("barr_1", "barr_2", "barr_3", "barr_4", "jet_engine",
                      "hi_ord_4", "hi_ord_6", "hi_ord_8")  # fmt: skip


def seed_list(text: str) -> list[int]:
    """``N`` (seeds 0 to N-1), ``A-B`` (A to B) or ``A,B,...``."""
    try:
        if "-" in text:
            first, last = (int(part) for part in text.split("-"))
            seeds = list(range(first, last + 1))
        elif "," in text:
            seeds = [int(part) for part in text.split(",")]
        else:
            seeds = list(range(int(text)))
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"seeds are N, A-B or A,B,... (non-negative), got {text}")
    return seeds


def run_one(name: str, method: str, seed: int, time_limit: float, recheck: int) -> dict:
    """One certificate (in a worker process)."""
    from verifiers.certify.certificate import certify
    from verifiers.certify.problems.catalogue import problem

    return certify(problem(name), method, seed=seed, time_limit=time_limit,
                   recheck_samples=recheck)  # fmt: skip


def summarise(name: str, method: str, runs: list[dict]) -> list[str]:
    """The table row of one problem and method over its seeds."""
    applicable = [r for r in runs if r.get("applicable", True)]
    if not applicable:
        return [name, method, "n/a", "", "", "", "", "", "", ""]
    # sampling proves nothing: its successes are the barriers it validated
    key = "validated" if method == "sampling" else "certified"
    certified = [r for r in applicable if r[key]]
    totals = np.array([r["timings"]["total_seconds"] for r in certified]) if certified else None
    learner = np.median([r["timings"]["learner_seconds"] for r in applicable])
    verifier = np.median([r["timings"]["verifier_seconds"] for r in applicable])
    violations = sum(sum(r["recheck"]["violations"].values()) for r in certified if "recheck" in r)
    reference = REFERENCES.get((name, method))
    ratio = ""
    if reference and totals is not None:
        ratio = f"{reference[0]} {reference[1]:g} s ({np.median(totals) / reference[1]:.2f}x)"
    return [
        name, method,
        f"{len(certified)}/{len(applicable)}",
        "-" if totals is None else f"{np.median(totals):.2f}",
        "-" if totals is None else f"{np.percentile(totals, 99):.2f}",
        f"{learner:.2f}", f"{verifier:.2f}",
        certificate_size(next(r for r in applicable if r["seed"] == min(
            x["seed"] for x in applicable))),
        f"{violations}" if certified else "-",
        ratio,
    ]  # fmt: skip


def main() -> None:
    """Run the suite and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_list, default=seed_list("5"),
                        help="N (0 to N-1), A-B or A,B,... (5)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--problems", nargs="*", default=list(BENCHMARK_PROBLEMS),
                        choices=sorted(PROBLEMS))  # fmt: skip
    parser.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--recheck-samples", type=int, default=1_000_000)
    parser.add_argument("--out", default="runs/verify")
    args = parser.parse_args()
    jobs = [(p, m, s) for p in args.problems for m in args.methods for s in args.seeds]
    results: dict[tuple[str, str], list[dict]] = {}
    console = Console(width=160)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())  # fmt: skip
    with Progress(*columns, console=console) as progress, ProcessPoolExecutor(args.workers) as pool:
        task = progress.add_task("certificates", total=len(jobs))
        futures = {pool.submit(run_one, p, m, s, args.time_limit, args.recheck_samples):
                   (p, m, s) for p, m, s in jobs}  # fmt: skip
        for future in as_completed(futures):
            name, method, seed = futures[future]
            data = future.result()
            results.setdefault((name, method), []).append(data)
            atomic_write(Path(args.out) / f"{name}-{method}-{seed}.json", json.dumps(data))
            progress.advance(task)
    table = Table(title=f"barrier certificates: {len(jobs)} runs, seeds {args.seeds}, "
                        f"{args.time_limit:g} s limit, {args.workers} workers")  # fmt: skip
    for column in ("problem", "method", "certified*", "median s", "p99 s", "learner s",
                   "verifier s", "work (seed 0)", "re-check violations", "reference"):  # fmt: skip
        table.add_column(column)
    for name in args.problems:
        for method in args.methods:
            table.add_row(*summarise(name, method, results[(name, method)]))
    console.print(table)
    console.print("* for sampling: validated (no counterexample found), which proves nothing; "
                  "the re-check counts the violations fresh samples find anyway")  # fmt: skip
    for name in args.problems:
        sound = [r for m in args.methods for r in results[(name, m)] if r["certified"]]
        seeds = {r["seed"] for r in sound}
        fastest = min((r["timings"]["total_seconds"] for r in sound), default=float("nan"))
        console.print(f"{name}: certified soundly for {len(seeds)}/{len(args.seeds)} seeds "
                      f"(fastest {fastest:.2f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
