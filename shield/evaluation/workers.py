"""The evaluation's worker processes: one thread each, deaf to Ctrl-C, and dead with their parent.

A process pool's workers wait on a queue whose writing end they hold themselves, so a parent
killed outright (``kill -9``, the OOM killer) would leave them running, re-parented, for good.
:func:`init_worker` (the pool's initializer) ties each worker's life to the parent's: on Linux
the kernel sends it SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere a
thread watches for the parent's exit. A worker whose parent dies while it is still starting
(importing) exits as soon as the initializer runs. Ctrl-C reaches the whole process group at a
terminal; the workers ignore it (from their start: :func:`sigint_ignored`) and the parent ends
the run (it stops the workers and keeps what finished).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCH_PERIOD_S = 0.5


def init_worker(parent_pid: int) -> None:
    """Pool initializer: one compute thread, SIGINT ignored, and death with ``parent_pid``.

    The workers are the parallelism, so each computes on one thread (torch and BLAS would
    otherwise start a thread per core in every worker and spin against each other); a thread
    count the user set in the environment is kept.
    """
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(variable, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)


@contextmanager
def sigint_ignored() -> Iterator[None]:
    """SIGINT ignored in this process for the block (in the main thread; elsewhere nothing is
    changed): the processes started in it begin with SIGINT ignored (an ignored signal stays
    ignored across ``exec``, and Python then installs no KeyboardInterrupt handler), so that a
    Ctrl-C while they import cannot interrupt them before :func:`init_worker` runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def die_with_parent(parent_pid: int) -> None:
    """End this process when the process ``parent_pid`` (its parent) ends.

    Linux: the parent-death signal (SIGKILL), then a check that the parent had not already
    gone before it was set (a re-parented process would never receive it). Elsewhere: a daemon
    thread that polls the parent's id every :data:`WATCH_PERIOD_S` seconds.
    """
    if sys.platform.startswith("linux") and _set_parent_death_signal(signal.SIGKILL):
        if os.getppid() != parent_pid:
            os._exit(1)
        return
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _set_parent_death_signal(signum: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, signum)``; whether it took."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(WATCH_PERIOD_S)
    os._exit(1)
