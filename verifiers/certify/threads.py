"""Thread counts for the certification's small models.

The learner's networks have tens of units and the verifiers' arrays a few thousand rows: a
thread pool costs more than it gains there, and on a busy machine the BLAS, OpenMP and torch
pools of every process fight over the cores (the learner ran five times slower with the default
pools on a loaded 2-core machine than with one thread). Every certification entry point runs
inside :func:`single_threaded`, so the CLI, the Python API and the benchmarks run alike without
an ``OMP_NUM_THREADS`` set by hand.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import threadpool_limits


@contextmanager
def single_threaded() -> Iterator[None]:
    """One thread for BLAS, OpenMP and (when it is loaded) torch inside the block; the previous
    counts are restored after it."""
    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    with threadpool_limits(limits=1):
        if torch is not None:
            torch.set_num_threads(1)
        try:
            yield
        finally:
            if torch is not None and before is not None:
                torch.set_num_threads(before)
