"""CBF-QP filter latency: every backend, parametrised cvxpy and the peer library cbfpy.

For m inputs in {1, 2, 4} and k barrier rows in {1, 4, 10, 50}, a set of random feasible
problems (box bounds |u_i| <= 2, rows through a strictly interior point) is filtered with nominal
inputs that violate at least one row, so every call does real work. Each backend sees the same
(problem, u_nom) pairs. Prints median and p99 microseconds per call and the ratios of the
default backend against the alternatives, then the time to filter 10,000 states in one batch
(compiled kernel, vectorised numpy enumeration, and the same enumeration on torch tensors).

    python benchmarks/qp_latency.py [--problems 4] [--calls 150] [--no-cbfpy]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import track
from rich.table import Table

from verifiers.qp import CBFQPFilter, FilterConfig
from verifiers.qp.batch import BatchCBFQPFilter

sys.path.insert(0, str(Path(__file__).parent))
BOUND = 2.0


def make_problem(rng: np.random.Generator, m: int, k: int, calls: int):
    """One random problem and ``calls`` nominal inputs that each violate at least one row."""
    A = rng.normal(size=(k, m))
    interior = rng.uniform(-0.5, 0.5, m)
    b = A @ interior + rng.uniform(0.05, 0.5, k)
    nominals = []
    while len(nominals) < calls:
        u = interior + rng.normal(scale=1.0, size=m)
        if (A @ u > b).any():
            nominals.append(np.clip(u, -BOUND, BOUND))
    return A, b, nominals


def time_calls(solve, pairs) -> np.ndarray:
    """Microseconds per call of ``solve(u_nom, A, b)`` over the pairs (after one warm-up each)."""
    for u, A, b in pairs[:3]:
        solve(u, A, b)
    out = np.empty(len(pairs))
    clock = time.perf_counter_ns
    for i, (u, A, b) in enumerate(pairs):
        start = clock()
        solve(u, A, b)
        out[i] = clock() - start
    return out / 1e3


def _has_quadprog() -> bool:
    try:
        import quadprog  # noqa: F401
    except ImportError:
        return False
    return True


def our_solver(backend: str, m: int):
    """A filter call ``(u_nom, A, b) -> result`` on one of our backends."""
    qp = CBFQPFilter(FilterConfig(n_inputs=m, lower=-BOUND, upper=BOUND, backend=backend))
    return qp.solve


def cbfpy_times(problems, m: int, backend: str) -> np.ndarray | None:
    """cbfpy compiles one filter per problem (rows fixed), then is timed on the same u_nom."""
    try:
        from peers.cbfpy_peer import make_cbfpy_filter
    except ImportError:
        return None
    times = []
    for A, b, nominals in problems:
        try:
            solve = make_cbfpy_filter(
                np.eye(m), A, b, -BOUND * np.ones(m), BOUND * np.ones(m), backend=backend
            )
        except ImportError:
            return None
        times.append(time_calls(lambda u, _A, _b, f=solve: f(u), [(u, A, b) for u in nominals]))
    return np.concatenate(times)


def batch_times(m: int, k: int, size: int, repeats: int, rng: np.random.Generator, method: str):
    """Milliseconds to filter ``size`` random states (one problem each) in one batched call.

    ``method``: ``kernel`` (compiled, numpy arrays), ``enumeration`` (vectorised numpy) or
    ``torch`` (the vectorised enumeration on CPU tensors). None when torch is missing.
    """
    A = rng.normal(size=(size, k, m))
    interior = rng.uniform(-0.5, 0.5, size=(size, m))
    b = np.einsum("bkm,bm->bk", A, interior) + rng.uniform(0.05, 0.5, size=(size, k))
    u_nom = np.clip(interior + rng.normal(size=(size, m)), -BOUND, BOUND)
    batch = BatchCBFQPFilter(
        FilterConfig(n_inputs=m, lower=-BOUND, upper=BOUND), use_kernel=method == "kernel"
    )
    args = (u_nom, A, b, np.zeros(m))
    if method == "torch":
        try:
            import torch
        except ImportError:
            return None
        args = tuple(torch.as_tensor(a) for a in args)
    batch.solve(*args)
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        batch.solve(*args)
        out.append((time.perf_counter() - start) * 1e3)
    return np.array(out)


def main() -> None:
    """Run the latency table and the batch figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=4, help="random problems per (m, k)")
    parser.add_argument("--calls", type=int, default=150, help="nominal inputs per problem")
    parser.add_argument("--no-cbfpy", action="store_true", help="skip the cbfpy peer")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    console = Console()
    backends = ["auto", "closed_form", "daqp", "quadprog", "osqp", "cvxpy"]
    peers = [] if args.no_cbfpy else ["cbfpy-qpax", "cbfpy-elastiqp"]
    shapes = [(m, k) for m in (1, 2, 4) for k in (1, 4, 10, 50)]
    table = Table(title="CBF-QP filter latency per call (µs)")
    for column in ["m", "k", "backend", "median", "p99", "median / auto's", "calls"]:
        table.add_column(column, justify="right")
    for m, k in track(shapes, description="timing", console=console):
        problems = [make_problem(rng, m, k, args.calls) for _ in range(args.problems)]
        pairs = [(u, A, b) for A, b, nominals in problems for u in nominals]
        results: dict[str, np.ndarray] = {}
        for backend in backends:
            if backend == "quadprog" and not _has_quadprog():
                continue
            calls = pairs if backend != "cvxpy" else pairs[: max(50, len(pairs) // 4)]
            results[backend] = time_calls(our_solver(backend, m), calls)
        for peer in peers:
            times = cbfpy_times(problems, m, peer.split("-")[1])
            if times is not None:
                results[peer] = times
        auto = np.median(results["auto"])
        for name, t in results.items():
            table.add_row(
                str(m),
                str(k),
                name,
                f"{np.median(t):.1f}",
                f"{np.percentile(t, 99):.1f}",
                f"{np.median(t) / auto:.1f}x",
                str(len(t)),
            )
        table.add_section()
    console.print(table)
    console.print(
        f"Per (m, k): {args.problems} problems x {args.calls} nominal inputs, each violating a "
        "row (cvxpy on a quarter of them); bounds |u_i| <= 2 on every input; cbfpy compiles one "
        "filter per problem. 'median / auto's' is each backend's median over the default's."
    )
    batch = Table(title="Batched filtering of 10,000 states (ms per batch, 10 repeats)")
    for column in ["m", "k", "method", "median", "p99", "per state (µs)"]:
        batch.add_column(column, justify="right")
    for m, k in [(1, 1), (2, 4), (4, 10)]:
        for method in ("kernel", "enumeration", "torch"):
            t = batch_times(m, k, 10_000, 10, rng, method)
            if t is None:
                continue
            batch.add_row(
                str(m),
                str(k),
                method,
                f"{np.median(t):.1f}",
                f"{np.percentile(t, 99):.1f}",
                f"{np.median(t) * 1e3 / 10_000:.2f}",
            )
        batch.add_section()
    console.print(batch)


if __name__ == "__main__":
    main()
