"""Safety mathematics and certificates. Knows no environment and imports nothing of ours.

Sign convention, stated once: a barrier ``h(x) >= 0`` is safe.
"""

from .barriers import ControlBarrierFunction, ExponentialCBF, HighOrderCBF, relative_degree
from .class_k import ClassK, as_class_k, linear, power
from .discrete import DiscreteTimeBarrier, SampledCBF, discrete_barrier_margin
from .dynamics import ControlAffineSystem
from .qp import CBFQPFilter, FilterConfig, FilterResult, FilterStatus
from .safety_filter import SafetyFilter

__all__ = [
    "CBFQPFilter",
    "ClassK",
    "ControlAffineSystem",
    "ControlBarrierFunction",
    "DiscreteTimeBarrier",
    "ExponentialCBF",
    "FilterConfig",
    "FilterResult",
    "FilterStatus",
    "HighOrderCBF",
    "SafetyFilter",
    "SampledCBF",
    "as_class_k",
    "discrete_barrier_margin",
    "linear",
    "power",
    "relative_degree",
]
