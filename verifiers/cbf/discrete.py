"""Discrete-time barrier condition for sampled systems: ``h(x[k+1]) >= (1 - gamma) h(x[k])``.

With ``0 < gamma <= 1`` this keeps ``{h >= 0}`` invariant at the sampling instants: ``h`` may
decay by at most the fraction ``gamma`` per step. Discrete actions are checked candidate by
candidate on their predicted next states; continuous inputs get a linear row from the
first-order expansion of ``h`` along the Euler step (exact for affine ``h``).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from .dynamics import ControlAffineSystem
from .fast_eval import compile_sx


def discrete_barrier_margin(
    h_now: float | np.ndarray, h_next: float | np.ndarray, gamma: float
) -> float | np.ndarray:
    """``h(x[k+1]) - (1 - gamma) h(x[k])``; ``>= 0`` means the condition holds (barrier units)."""
    return h_next - (1.0 - gamma) * h_now


def _check_gamma(gamma: float) -> float:
    if not (0.0 < gamma <= 1.0):
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    return float(gamma)


class DiscreteTimeBarrier:
    """The discrete-time condition for a barrier ``h`` (numpy callable, h >= 0 safe).

    Args:
        h: ``x -> h(x)``; vectorised callables (``(N, n) -> (N,)``) are used as such when
            ``vectorised=True``.
        gamma: the largest fraction of ``h`` that may be lost per step, in ``(0, 1]``.
    """

    def __init__(
        self,
        h: Callable[[np.ndarray], float | np.ndarray],
        gamma: float,
        name: str = "h",
        vectorised: bool = False,
    ) -> None:
        self.h = h
        self.gamma = _check_gamma(gamma)
        self.name = name
        self.vectorised = vectorised

    def _values(self, states: np.ndarray) -> np.ndarray:
        if self.vectorised:
            return np.asarray(self.h(states), dtype=float).reshape(len(states))
        return np.array([float(self.h(s)) for s in states])

    def margin(self, x: np.ndarray, x_next: np.ndarray) -> float:
        """Margin of one transition; ``>= 0`` is safe."""
        return float(discrete_barrier_margin(float(self.h(x)), float(self.h(x_next)), self.gamma))

    def candidate_margins(self, x: np.ndarray, next_states: np.ndarray) -> np.ndarray:
        """Margins for the predicted next states of N candidate actions: ``(N, n) -> (N,)``."""
        next_states = np.asarray(next_states, dtype=float)
        return discrete_barrier_margin(float(self.h(x)), self._values(next_states), self.gamma)


class SampledCBF:
    """The discrete-time condition on a sampled control-affine system (zero-order hold ``dt`` s).

    ``h`` is a casadi expression (or callable on the state symbol) of a symbolic system. The next
    state ``x⁺(x, u)`` is the system's own RK4 step, built symbolically, so :meth:`margin` is
    exact for the simulated system and :meth:`row` linearises ``h(x⁺(x, u))`` in u around
    ``u_ref``: ``h(x⁺(u)) ≈ h(x⁺(u_ref)) + J (u - u_ref)``. The row is exact whenever
    ``h(x⁺)`` is affine in u (linear systems with affine h, the ACC barrier up to the
    rolling-resistance curvature).
    """

    def __init__(
        self, system: ControlAffineSystem, h, gamma: float, dt: float, name: str = "h"
    ) -> None:
        if not system.is_symbolic:
            raise ValueError("SampledCBF needs a system built with ControlAffineSystem.from_casadi")
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt}")
        x = system.symbol
        expr = ca.SX(h(x) if callable(h) else h)
        if expr.shape != (1, 1):
            raise ValueError(f"barrier {name!r} must be a scalar expression, got {expr.shape}")
        self.system, self.gamma, self.dt, self.name = system, _check_gamma(gamma), float(dt), name
        u = ca.SX.sym("u", system.m)
        x_next = _rk4_expression(system, x, u, self.dt)
        h_next = ca.substitute(expr, x, x_next)
        self._h = compile_sx(ca.Function(f"{name}_h", [x], [expr]))
        self._next = compile_sx(
            ca.Function(f"{name}_next", [x, u], [expr, h_next, ca.jacobian(h_next, u)])
        )

    def value(self, x: np.ndarray) -> float:
        """``h(x)``."""
        return float(self._h(x)[0][0, 0])

    def margin(self, x: np.ndarray, u: np.ndarray) -> float:
        """``h(x[k+1]) - (1 - gamma) h(x[k])`` for input u held over the step; ``>= 0`` is safe."""
        h_now, h_next, _ = self._next(x, u)
        return float(discrete_barrier_margin(h_now[0, 0], h_next[0, 0], self.gamma))

    def row(self, x: np.ndarray, u_ref: np.ndarray) -> tuple[np.ndarray, float]:
        """The linearised condition as ``(a (m,), b)`` with ``a·u <= b``."""
        u_ref = np.asarray(u_ref, dtype=float)
        h_now, h_next, jacobian = self._next(x, u_ref)
        J = jacobian.reshape(-1)
        b = float(h_next[0, 0]) - float(J @ u_ref) - (1.0 - self.gamma) * float(h_now[0, 0])
        return -J, b


def _rk4_expression(system: ControlAffineSystem, x: ca.SX, u: ca.SX, dt: float) -> ca.SX:
    """The symbolic RK4 step of ``x' = f(x) + g(x) u`` with u held (matches ``system.step``)."""

    def xdot(state: ca.SX) -> ca.SX:
        f = ca.substitute(system.f_expr, x, state)
        g = ca.substitute(system.g_expr, x, state)
        return f + ca.mtimes(g, u)

    k1 = xdot(x)
    k2 = xdot(x + 0.5 * dt * k1)
    k3 = xdot(x + 0.5 * dt * k2)
    k4 = xdot(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
