"""Safety mathematics and certificates. Knows no environment and imports nothing of ours.

Sign convention, stated once: a barrier ``h(x) >= 0`` is safe.
"""

from .barriers import ControlBarrierFunction, ExponentialCBF, HighOrderCBF, relative_degree
from .class_k import ClassK, as_class_k, linear, power
from .dynamics import ControlAffineSystem
from .qp import CBFQPFilter, FilterConfig, FilterResult, FilterStatus
from .safety_filter import SafetyFilter

__all__ = [
    "CBFQPFilter",
    "ClassK",
    "ControlAffineSystem",
    "ControlBarrierFunction",
    "ExponentialCBF",
    "FilterConfig",
    "FilterResult",
    "FilterStatus",
    "HighOrderCBF",
    "SafetyFilter",
    "as_class_k",
    "linear",
    "power",
    "relative_degree",
]
