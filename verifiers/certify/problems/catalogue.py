"""The barrier-certificate benchmark problems shipped with the library (FOSSIL's and
PRoTECT's), by name: ``problem("barr_2")``. Each is a
:class:`~verifiers.certify.problems.problem.BarrierProblem` (sign convention there).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from verifiers.certify.algebra.expressions import VectorField, shorten
from verifiers.certify.algebra.polynomial import Polynomial

from .following import following_pair
from .problem import BarrierProblem
from .sets import Ball, Box, PolynomialSet


def _variables(n: int) -> list[Polynomial]:
    return [Polynomial.variable(i, n) for i in range(n)]


def _darboux() -> BarrierProblem:
    x, y = _variables(2)
    return BarrierProblem(
        "barr_1",
        Box([-2.0, -2.0], [2.0, 2.0]),
        Box([0.0, 1.0], [1.0, 2.0]),
        PolynomialSet(-(x + y**2)),  # x + y^2 <= 0
        VectorField.parse(["y + 2*x*y", "-x + 2*x**2 - y**2"], "xy"),
    )


def _barr_2() -> BarrierProblem:
    return BarrierProblem(
        "barr_2",
        Box([-2.0, -2.0], [2.0, 2.0]),
        Ball([-0.5, 0.5], 0.4),
        Ball([0.7, -0.7], 0.3),
        VectorField.parse(["exp(-x) + y - 1", "-sin(x)**2"], "xy"),
    )


def _prajna() -> BarrierProblem:
    return BarrierProblem(
        "barr_3",
        Box([-3.0, -2.0], [2.5, 1.0]),
        Ball([1.5, 0.0], 0.5),
        Ball([-1.0, -1.0], 0.4),
        VectorField.parse(["y", "-x - y + x**3 / 3"], "xy"),
    )


def _obstacle() -> BarrierProblem:
    x, y, _ = _variables(3)
    turn = "-sin(phi) + 3 * (x * sin(phi) + y * cos(phi)) / (0.5 + x**2 + y**2)"
    return BarrierProblem(
        "barr_4",
        Box([-2.0, -2.0, -1.57], [2.0, 2.0, 1.57]),
        Box([-0.1, -2.0, -0.52], [0.1, -1.8, 0.52]),
        # x^2 + y^2 <= 0.04, within its bounding box (so that it samples efficiently)
        PolynomialSet(0.04 - x**2 - y**2) & Box([-0.2, -0.2, -1.57], [0.2, 0.2, 1.57]),
        VectorField.parse(["sin(phi)", "cos(phi)", turn], ["x", "y", "phi"]),
    )


def _jet_engine() -> BarrierProblem:
    return BarrierProblem(
        "jet_engine",
        Box([0.1, 0.1], [1.0, 1.0]),
        Box([0.1, 0.1], [0.5, 0.5]),
        Box([0.7, 0.7], [1.0, 1.0]),
        VectorField.parse(["-y - 1.5*x**2 - 0.5*x**3", "x"], "xy"),
    )


def _high_order(coefficients: tuple[float, ...]) -> BarrierProblem:
    """The chain ``x_i' = x_(i+1)``, ``x_(n-1)' = -sum_k a_k x_k`` (``coefficients`` from
    ``x_0`` up)."""
    n = len(coefficients)
    names = [f"x{i}" for i in range(n)]
    last = " ".join(f"- {a:g} * x{k}" for k, a in enumerate(coefficients))
    return BarrierProblem(
        f"hi_ord_{n}",
        Box(np.full(n, -2.2), np.full(n, 2.2)),
        Box(np.full(n, 0.9), np.full(n, 1.1)),
        Box(np.full(n, -2.2), np.full(n, -1.8)),
        VectorField.parse([*names[1:], last], names),
    )


def _unicycle_obstacle() -> BarrierProblem:
    """barr_4's vehicle and obstacle, steered: the inputs are its turn rate (``|u_1| <= 2``
    rad/s) and its speed along its heading (``0 <= u_2 <= 1`` m/s), so that it can stop. The
    initial set is the road around the obstacle that the barrier must keep open (at headings
    within ``0.52`` rad of +y): a ring of four boxes, before (``-2 <= y <= -0.8``), beside
    (``0.6 <= |x| <= 1.2``) and behind it (``0.8 <= y <= 2``), ``|x| <= 1.2``; the domain reaches
    ``0.5`` m or more beyond it on every side, so that it holds an invariant set away from its
    faces."""
    obstacle = _obstacle()
    names = ["x", "y", "phi"]
    heading = (-0.52, 0.52)
    turn = VectorField.parse(["0", "0", "1"], names)  # phi' = u_1
    ahead = VectorField.parse(["sin(phi)", "cos(phi)", "0"], names)  # (x, y)' = u_2 (heading)

    def road(x: tuple[float, float], y: tuple[float, float]) -> Box:
        return Box([x[0], y[0], heading[0]], [x[1], y[1], heading[1]])

    return BarrierProblem(
        "unicycle_obstacle",
        Box([-2.0, -2.5, -1.57], [2.0, 2.5, 1.57]),
        road((-1.2, 1.2), (-2.0, -0.8))
        | road((-1.2, -0.6), (-2.0, 2.0))
        | road((0.6, 1.2), (-2.0, 2.0))
        | road((-1.2, 1.2), (0.8, 2.0)),
        obstacle.unsafe,
        VectorField.parse(["0", "0", "0"], names),
        (turn, ahead),
        Box([-2.0, 0.0], [2.0, 1.0]),
    )


PROBLEMS: dict[str, Callable[[], BarrierProblem]] = {
    "barr_1": _darboux,
    "barr_2": _barr_2,
    "barr_3": _prajna,
    "barr_4": _obstacle,
    "unicycle_obstacle": _unicycle_obstacle,
    "following_pair": following_pair,
    "jet_engine": _jet_engine,
    "hi_ord_4": lambda: _high_order((576.0, 2400.0, 4180.0, 3980.0)),
    "hi_ord_6": lambda: _high_order((576.0, 2400.0, 4180.0, 3980.0, 2273.0, 800.0)),
    "hi_ord_8": lambda: _high_order((576.0, 2400.0, 4180.0, 3980.0, 2273.0, 800.0, 170.0, 20.0)),
}


def problem(name: str) -> BarrierProblem:
    """The shipped problem ``name``; ``ValueError`` listing the names otherwise."""
    if name not in PROBLEMS:
        raise ValueError(f"unknown problem {shorten(name, 40)}; problems: {sorted(PROBLEMS)}")
    return PROBLEMS[name]()
