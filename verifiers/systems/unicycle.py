"""Dynamic unicycle with circular obstacles; position barriers of relative degree 2.

State ``x = (px, py, theta, v)`` (m, m, rad, m/s); input ``u = (a, omega)`` (m/s^2, rad/s):

    px' = v cos(theta),  py' = v sin(theta),  theta' = omega,  v' = a

Obstacle i (centre c_i, radius r_i, m): ``h_i(x) = |p - c_i|^2 - r_i^2 >= 0``. Its first derivative
does not contain u, so it needs a high-order (or exponential) CBF.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from verifiers.cbf.barriers import HighOrderCBF
from verifiers.cbf.class_k import ClassK
from verifiers.cbf.dynamics import ControlAffineSystem


@dataclass(frozen=True)
class CircularObstacle:
    """A disc to avoid: centre ``(x, y)`` and radius, in metres."""

    x: float
    y: float
    radius: float

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ValueError(f"obstacle radius must be positive, got {self.radius}")


def unicycle_system() -> ControlAffineSystem:
    """The dynamic unicycle as a symbolic control-affine system."""
    x = ca.SX.sym("x", 4)
    theta, v = x[2], x[3]
    f = ca.vertcat(v * ca.cos(theta), v * ca.sin(theta), 0.0, 0.0)
    g = ca.SX(4, 2)
    g[2, 1] = 1.0
    g[3, 0] = 1.0
    return ControlAffineSystem.from_casadi(
        x, f, g, name="unicycle", state_names=("px", "py", "theta", "v"), input_names=("a", "omega")
    )


def obstacle_barriers(
    system: ControlAffineSystem,
    obstacles: Sequence[CircularObstacle],
    class_k: ClassK | float | Sequence[ClassK | float] = (2.0, 2.0),
) -> list[HighOrderCBF]:
    """One relative-degree-2 barrier per obstacle (m^2)."""
    return [
        HighOrderCBF(
            system,
            lambda x, o=o: (x[0] - o.x) ** 2 + (x[1] - o.y) ** 2 - o.radius**2,
            class_k,
            name=f"obstacle_{i}",
        )
        for i, o in enumerate(obstacles)
    ]
