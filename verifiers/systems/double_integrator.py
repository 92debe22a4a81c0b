"""Double integrator with position limits: ``p' = v``, ``v' = a``; keep ``p_min <= p <= p_max``.

State ``x = (p, v)`` (m, m/s), input a (m/s^2). The limits have relative degree 2 (the input acts
on p only through v), which a relative-degree-1 CBF cannot express; a high-order CBF can.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from verifiers.cbf.barriers import HighOrderCBF
from verifiers.cbf.class_k import ClassK
from verifiers.cbf.dynamics import ControlAffineSystem


def double_integrator_system() -> ControlAffineSystem:
    """The double integrator as a symbolic control-affine system."""
    x = ca.SX.sym("x", 2)
    return ControlAffineSystem.from_casadi(
        x,
        ca.vertcat(x[1], 0.0),
        ca.vertcat(0.0, 1.0),
        name="double_integrator",
        state_names=("p", "v"),
        input_names=("a",),
    )


def position_limit_barriers(
    system: ControlAffineSystem,
    p_min: float,
    p_max: float,
    class_k: ClassK | float | Sequence[ClassK | float] = (1.0, 1.0),
) -> list[HighOrderCBF]:
    """Barriers ``p_max - p >= 0`` and ``p - p_min >= 0`` (m), as high-order CBFs."""
    if not p_min < p_max:
        raise ValueError(f"p_min must be below p_max, got {p_min} >= {p_max}")
    return [
        HighOrderCBF(system, lambda x: p_max - x[0], class_k, name="upper_limit"),
        HighOrderCBF(system, lambda x: x[0] - p_min, class_k, name="lower_limit"),
    ]
