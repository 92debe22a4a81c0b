"""Safety mathematics and certificates. Knows no environment and imports nothing of ours.

Rooms: :mod:`verifiers.cbf` (the CBF mathematics that runs every step), :mod:`verifiers.qp` (the
CBF-QP filter and its backends), :mod:`verifiers.systems` (reference systems),
:mod:`verifiers.rss` (Responsibility-Sensitive Safety) and :mod:`verifiers.certify` (offline
certification of barriers). This package's own names are the CBF front door: systems, class-K
functions, barriers, the filter.

Sign convention, stated once: a barrier ``h(x) >= 0`` is safe.
"""

import importlib
from typing import Any

# the front door's names and the modules they live in, imported on first use, so that the
# rooms that need no solver (the certificates' re-check, the RSS rules) import without cvxpy
_EXPORTS = {
    "CBFQPFilter": "verifiers.qp",
    "ClassK": "verifiers.cbf.class_k",
    "ControlAffineSystem": "verifiers.cbf.dynamics",
    "ControlBarrierFunction": "verifiers.cbf.barriers",
    "DiscreteTimeBarrier": "verifiers.cbf.discrete",
    "ExponentialCBF": "verifiers.cbf.barriers",
    "FilterConfig": "verifiers.qp",
    "FilterResult": "verifiers.qp",
    "FilterStatus": "verifiers.qp",
    "HighOrderCBF": "verifiers.cbf.barriers",
    "SafetyFilter": "verifiers.cbf.safety_filter",
    "SampledCBF": "verifiers.cbf.discrete",
    "as_class_k": "verifiers.cbf.class_k",
    "discrete_barrier_margin": "verifiers.cbf.discrete",
    "linear": "verifiers.cbf.class_k",
    "power": "verifiers.cbf.class_k",
    "relative_degree": "verifiers.cbf.barriers",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """The front door's name ``name``, imported from its module on first use."""
    if name not in _EXPORTS:
        raise AttributeError(f"module 'verifiers' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
