"""A per-case hang guard for in-process tests: an alarm that ends a block running far too long.

Not a timing test: the bound is far above any case's real cost, there only so that a case that
would hang fails instead of stopping the suite.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any


class Hang(BaseException):
    """A case ran past its guard (a BaseException, so that no ``except Exception`` under test
    takes it for an error of its own)."""


@contextlib.contextmanager
def guard(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in the block once it has run ``seconds`` (main thread only: elsewhere
    the block runs unguarded)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def alarm(*_: Any) -> None:
        raise Hang(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
