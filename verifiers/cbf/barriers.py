"""Control barrier functions: ``h(x) >= 0`` is safe, and each barrier gives one linear row in u.

For a barrier of relative degree ``r`` (the first ``k`` with ``L_g L_f^(k-1) h`` not identically
zero) the high-order chain (Xiao & Belta) is

    psi_0 = h,    psi_i = L_f psi_(i-1) + alpha_i(psi_(i-1))    for i = 1 .. r-1,

and the condition ``L_f psi_(r-1) + L_g psi_(r-1) u + alpha_r(psi_(r-1)) >= 0`` is returned as the
row ``a·u <= b`` with ``a = -L_g psi_(r-1)`` and ``b = L_f psi_(r-1) + alpha_r(psi_(r-1))``. For
``r = 1`` this is the ordinary CBF condition. Every ``psi_i(x0) >= 0`` makes the set forward
invariant; :meth:`HighOrderCBF.initially_safe` checks that.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from .class_k import ClassK, as_class_k
from .dynamics import ControlAffineSystem
from .fast_eval import compile_sx

BarrierExpression = ca.SX | Callable


def _vanishes(expr: ca.SX, state: ca.SX, samples: np.ndarray) -> bool:
    """True when every entry of ``expr`` is structurally zero or exactly zero at every sample.

    Exact zero is the right test: a derivative that vanishes identically evaluates to 0.0 at
    every point, while one that merely is small (badly scaled units) must still count.
    """
    if all(expr[i].is_zero() for i in range(expr.numel())):
        return True
    fun = ca.Function("probe", [state], [expr])
    values = np.asarray(fun.map(samples.shape[0])(samples.T))
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        raise ValueError(
            "the barrier's derivatives are not finite at any sampled state; give a sample_box "
            "inside the domain where h and the dynamics are defined"
        )
    return bool(np.all(finite == 0.0))


def _default_samples(n: int, box: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    rng = np.random.default_rng(0)
    low, high = (np.full(n, -5.0), np.full(n, 5.0)) if box is None else box
    return rng.uniform(np.asarray(low, float), np.asarray(high, float), size=(64, n))


def relative_degree(
    system: ControlAffineSystem,
    h: ca.SX,
    sample_box: tuple[np.ndarray, np.ndarray] | None = None,
) -> int:
    """The relative degree of ``h`` along a symbolic system.

    ``L_g L_f^(k-1) h`` is taken as vanishing when it is structurally zero or zero at 64 points
    sampled in ``sample_box`` (default ``[-5, 5]^n``).

    Raises:
        ValueError: if ``L_g L_f^(k-1) h`` vanishes identically for every ``k <= n``: the input
            never reaches h, and no barrier condition on h can be enforced.
    """
    x, f, g = system.symbol, system.f_expr, system.g_expr
    samples = _default_samples(system.n, sample_box)
    phi = h
    for order in range(1, system.n + 1):
        gradient = ca.jacobian(phi, x)
        if not _vanishes(ca.mtimes(gradient, g), x, samples):
            return order
        phi = ca.mtimes(gradient, f)
    raise ValueError(
        f"L_g L_f^k h vanishes identically for every k < {system.n}: the input never affects h, "
        "so no barrier condition on it can be enforced. Check that h depends on the states the "
        "input drives."
    )


class HighOrderCBF:
    """A (high-order) control barrier function of any relative degree on a symbolic system.

    Args:
        system: a system built with :meth:`ControlAffineSystem.from_casadi`.
        h: the barrier, a casadi expression in ``system.symbol`` or a callable ``h(x)`` written
            with operations casadi accepts (indexing, arithmetic, ``casadi.sin``...). h >= 0 is
            safe.
        class_k: one class-K function (or positive gain) for every order, or a sequence of
            exactly ``r`` of them (``alpha_1 .. alpha_r``).
        name: the constraint's name in results and reports.
        sample_box: ``(low, high)`` where relative degree detection samples the state.
    """

    def __init__(
        self,
        system: ControlAffineSystem,
        h: BarrierExpression,
        class_k: ClassK | float | Sequence[ClassK | float] = 1.0,
        name: str = "h",
        sample_box: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if not system.is_symbolic:
            raise ValueError(
                f"{type(self).__name__} needs a symbolic system: build it with "
                "ControlAffineSystem.from_casadi, or use ControlBarrierFunction with a gradient"
            )
        x = system.symbol
        expr = ca.SX(h(x) if callable(h) else h)
        if expr.shape != (1, 1):
            raise ValueError(
                f"barrier {name!r} must be a scalar expression, got shape {expr.shape}"
            )
        self.system = system
        self.name = name
        self.expression = expr
        self.relative_degree = relative_degree(system, expr, sample_box)
        r = self.relative_degree
        if isinstance(class_k, Sequence) and not isinstance(class_k, str):
            if len(class_k) != r:
                raise ValueError(
                    f"barrier {name!r} has relative degree {r}: give one class-K function or {r}, "
                    f"not {len(class_k)}"
                )
            alphas = [as_class_k(a) for a in class_k]
        else:
            alphas = [as_class_k(class_k)] * r
        self.class_k = tuple(alphas)
        psi = [expr]
        for i in range(1, r):
            psi.append(ca.mtimes(ca.jacobian(psi[-1], x), system.f_expr) + alphas[i - 1](psi[-1]))
        gradient = ca.jacobian(psi[-1], x)
        lf = ca.mtimes(gradient, system.f_expr)
        lg = ca.mtimes(gradient, system.g_expr)
        self.psi_expressions = tuple(psi)
        self.row_outputs = (expr, -lg.T, lf + alphas[-1](psi[-1]))
        self._row = compile_sx(ca.Function(f"{name}_row", [x], list(self.row_outputs)))
        self._psi = compile_sx(ca.Function(f"{name}_psi", [x], [ca.vertcat(*psi)]))

    def value(self, x: np.ndarray) -> float:
        """``h(x)``, in the barrier's units."""
        return float(self._row(x)[0][0, 0])

    def psi(self, x: np.ndarray) -> np.ndarray:
        """The chain ``psi_0 .. psi_(r-1)`` at x, shape ``(r,)``."""
        return self._psi(x)[0].reshape(-1)

    def initially_safe(self, x: np.ndarray, tol: float = 0.0) -> bool:
        """Whether x lies in the invariant set ``{psi_i(x) >= -tol for all i}``."""
        return bool((self.psi(x) >= -tol).all())

    def row(self, x: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The row ``a·u <= b`` at x: returns ``(a (m,), b, h(x))``."""
        h, a, b = self._row(x)
        return a.reshape(-1), float(b[0, 0]), float(h[0, 0])


class ControlBarrierFunction(HighOrderCBF):
    """A relative-degree-1 CBF: the row is ``-L_g h · u <= L_f h + alpha(h)``.

    On a symbolic system only ``h`` is needed. On a numeric system also give ``gradient``
    (``x -> dh/dx``, shape ``(n,)``) and ``h`` as a numpy callable.

    Raises:
        ValueError: when ``L_g h`` vanishes identically (relative degree above 1); use
            :class:`HighOrderCBF` or :class:`ExponentialCBF` then.
    """

    def __init__(
        self,
        system: ControlAffineSystem,
        h: BarrierExpression,
        class_k: ClassK | float = 1.0,
        name: str = "h",
        gradient: Callable[[np.ndarray], np.ndarray] | None = None,
        sample_box: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if system.is_symbolic:
            super().__init__(system, h, class_k, name, sample_box)
            if self.relative_degree != 1:
                raise ValueError(
                    f"L_g h vanishes identically for barrier {name!r}: it has relative degree "
                    f"{self.relative_degree}, which a relative-degree-1 CBF cannot enforce. Use "
                    "HighOrderCBF or ExponentialCBF."
                )
            return
        if gradient is None or not callable(h):
            raise ValueError(
                "on a numeric system give h as a callable and its gradient (x -> dh/dx), "
                "or build the system with ControlAffineSystem.from_casadi"
            )
        self.system, self.name, self.expression = system, name, None
        self.class_k = (as_class_k(class_k),)
        self.relative_degree = 1
        self._h, self._gradient = h, gradient
        samples = _default_samples(system.n, sample_box)
        lg = np.array([gradient(s) @ system.g(s) for s in samples])
        if np.all(np.abs(lg) <= 1e-12 * max(1.0, float(np.abs(lg).max()))):
            raise ValueError(
                f"L_g h vanishes at every sampled state for barrier {name!r}: the input does not "
                "act on h through these dynamics (relative degree above 1)"
            )
        self._row = None

    def value(self, x: np.ndarray) -> float:
        """``h(x)``."""
        if self._row is None:
            return float(self._h(np.asarray(x, dtype=float)))
        return super().value(x)

    def psi(self, x: np.ndarray) -> np.ndarray:
        """``[h(x)]`` (the chain of a relative-degree-1 barrier)."""
        return np.array([self.value(x)])

    def row(self, x: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The row ``a·u <= b`` at x: returns ``(a (m,), b, h(x))``."""
        if self._row is not None:
            return super().row(x)
        x = np.asarray(x, dtype=float)
        h = float(self._h(x))
        grad = np.asarray(self._gradient(x), dtype=float)
        lf = float(grad @ self.system.f(x))
        lg = grad @ self.system.g(x)
        return -lg, lf + float(self.class_k[0](h)), h


class ExponentialCBF(HighOrderCBF):
    """Exponential CBF (Nguyen & Sreenath 2016): linear class-K gains from chosen poles.

    The condition ``L_f^r h + L_g L_f^(r-1) h u + K [h, ..., L_f^(r-1) h] >= 0`` with the
    characteristic polynomial ``(s + p_1) ... (s + p_r)`` is the high-order chain with
    ``alpha_i(s) = p_i s``. ``poles`` are the positive ``p_i`` (1/s), one per order.
    """

    def __init__(
        self,
        system: ControlAffineSystem,
        h: BarrierExpression,
        poles: Sequence[float],
        name: str = "h",
        sample_box: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if any(not p > 0 for p in poles):
            raise ValueError(f"poles must be positive (stable), got {list(poles)}")
        super().__init__(system, h, [float(p) for p in poles], name, sample_box)
