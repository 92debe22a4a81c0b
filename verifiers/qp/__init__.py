"""The CBF-QP safety filter: :mod:`~verifiers.qp.config` (its configuration, validated once),
:mod:`~verifiers.qp.filter` (one state), :mod:`~verifiers.qp.batch` (many states at once, numpy or
torch), :mod:`~verifiers.qp.result` (what a call returns), :mod:`~verifiers.qp.backends` (the
small-QP solvers behind one interface) and :mod:`~verifiers.qp.kernel` (the compiled kernel).

May import: nothing of ours outside :mod:`verifiers.qp`.
"""

from .config import BACKEND_NAMES, FilterConfig
from .filter import CBFQPFilter
from .result import FilterResult, FilterStatus

__all__ = ["BACKEND_NAMES", "CBFQPFilter", "FilterConfig", "FilterResult", "FilterStatus"]
