"""Safety mathematics and certificates. Knows no environment and imports nothing of ours.

Rooms: :mod:`verifiers.cbf` (the CBF mathematics that runs every step), :mod:`verifiers.qp` (the
CBF-QP filter and its backends), :mod:`verifiers.systems` (reference systems),
:mod:`verifiers.rss` (Responsibility-Sensitive Safety) and :mod:`verifiers.certify` (offline
certification of barriers). This package's own names are the CBF front door: systems, class-K
functions, barriers, the filter.

Sign convention, stated once: a barrier ``h(x) >= 0`` is safe.
"""

from verifiers.cbf.barriers import (
    ControlBarrierFunction,
    ExponentialCBF,
    HighOrderCBF,
    relative_degree,
)
from verifiers.cbf.class_k import ClassK, as_class_k, linear, power
from verifiers.cbf.discrete import DiscreteTimeBarrier, SampledCBF, discrete_barrier_margin
from verifiers.cbf.dynamics import ControlAffineSystem
from verifiers.cbf.safety_filter import SafetyFilter
from verifiers.qp import CBFQPFilter, FilterConfig, FilterResult, FilterStatus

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
