"""The compiled small-QP kernel (``_smallqp``, built from C at install when a compiler exists).

``filter_hard`` solves the hard-mode CBF-QP exactly (a Goldfarb–Idnani dual active set in the
metric of H) for up to 16 inputs and 256 rows including bounds, in one call without allocation.
"""

from __future__ import annotations

from collections.abc import Callable

try:
    from ._smallqp import filter_hard as _filter_hard
    from ._smallqp import filter_hard_batch as _filter_hard_batch
except ImportError:  # built without a C compiler: DAQP serves every call
    _filter_hard = _filter_hard_batch = None

KERNEL_UNCHANGED = 0
KERNEL_OPTIMAL = 1
KERNEL_INFEASIBLE = -1
KERNEL_NONFINITE = -2
KERNEL_NUMERICAL = -3
KERNEL_TOO_LARGE = -4


def kernel_available() -> bool:
    """Whether the compiled kernel was built (otherwise the default backend is DAQP)."""
    return _filter_hard is not None


def filter_hard_function() -> Callable[..., int] | None:
    """The kernel's ``filter_hard(R, lb, ub, u_nom, A, b, u_out, margins_out, tol) -> code``."""
    return _filter_hard


def filter_hard_batch_function() -> Callable[..., None] | None:
    """The batched kernel ``filter_hard_batch(R, lb, ub, U, A, b, U_out, M_out, codes, tol)``."""
    return _filter_hard_batch
