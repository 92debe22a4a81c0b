"""Control-affine systems ``x' = f(x) + g(x) u``, numeric or symbolic (casadi)."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from .fast_eval import compile_sx

VectorField = Callable[[np.ndarray], np.ndarray]


class ControlAffineSystem:
    """A control-affine system ``x' = f(x) + g(x) u`` with ``n`` states and ``m`` inputs.

    Build it from numpy callables (``f(x) -> (n,)``, ``g(x) -> (n, m)``) or, with
    :meth:`from_casadi`, from casadi expressions; the symbolic form is what lets barriers get
    their Lie derivatives automatically. Time is in seconds; units of x and u are the system's.
    """

    def __init__(
        self,
        f: VectorField,
        g: VectorField,
        state_dim: int,
        input_dim: int,
        name: str = "system",
        state_names: tuple[str, ...] | None = None,
        input_names: tuple[str, ...] | None = None,
    ) -> None:
        if state_dim < 1 or input_dim < 1:
            raise ValueError("state_dim and input_dim must be positive")
        self._f = f
        self._g = g
        self.n = state_dim
        self.m = input_dim
        self.name = name
        self.state_names = state_names or tuple(f"x{i}" for i in range(state_dim))
        self.input_names = input_names or tuple(f"u{i}" for i in range(input_dim))
        if len(self.state_names) != self.n or len(self.input_names) != self.m:
            raise ValueError("state_names and input_names must match the dimensions")
        self.symbol: ca.SX | None = None
        self.f_expr: ca.SX | None = None
        self.g_expr: ca.SX | None = None

    @classmethod
    def from_casadi(
        cls,
        state: ca.SX,
        f: ca.SX,
        g: ca.SX,
        name: str = "system",
        state_names: tuple[str, ...] | None = None,
        input_names: tuple[str, ...] | None = None,
    ) -> ControlAffineSystem:
        """Build from a casadi state symbol ``(n, 1)``, drift ``f`` ``(n, 1)``, ``g`` ``(n, m)``."""
        if not isinstance(state, ca.SX) or state.shape[1] != 1 or not state.is_symbolic():
            raise ValueError(
                "state must be a casadi SX column of pure symbols, e.g. SX.sym('x', n)"
            )
        n = state.shape[0]
        f, g = ca.SX(f), ca.SX(g)
        if f.shape != (n, 1):
            raise ValueError(f"f must have shape ({n}, 1), got {f.shape}")
        if g.shape[0] != n:
            raise ValueError(f"g must have {n} rows, got shape {g.shape}")
        m = g.shape[1]
        f_fun = compile_sx(ca.Function(f"{name}_f", [state], [f]))
        g_fun = compile_sx(ca.Function(f"{name}_g", [state], [g]))
        system = cls(
            lambda x: f_fun(x)[0].reshape(n),
            lambda x: g_fun(x)[0],
            n,
            m,
            name,
            state_names,
            input_names,
        )
        system.symbol, system.f_expr, system.g_expr = state, f, g
        u = ca.SX.sym("u", m)
        system._xdot = compile_sx(ca.Function(f"{name}_xdot", [state, u], [f + ca.mtimes(g, u)]))
        return system

    @property
    def is_symbolic(self) -> bool:
        """True when built from casadi expressions (Lie derivatives of any order available)."""
        return self.symbol is not None

    def f(self, x: np.ndarray) -> np.ndarray:
        """Drift ``f(x)``, shape ``(n,)``."""
        return self._f(np.asarray(x, dtype=float))

    def g(self, x: np.ndarray) -> np.ndarray:
        """Input matrix ``g(x)``, shape ``(n, m)``."""
        return self._g(np.asarray(x, dtype=float))

    def xdot(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state derivative ``f(x) + g(x) u``, shape ``(n,)``."""
        if self.is_symbolic:
            return self._xdot(x, u)[0].reshape(self.n)
        return self.f(x) + self.g(x) @ np.asarray(u, dtype=float)

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One RK4 step of length ``dt`` seconds with ``u`` held constant (zero-order hold)."""
        x = np.asarray(x, dtype=float)
        k1 = self.xdot(x, u)
        k2 = self.xdot(x + 0.5 * dt * k1, u)
        k3 = self.xdot(x + 0.5 * dt * k2, u)
        k4 = self.xdot(x + dt * k3, u)
        return x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
