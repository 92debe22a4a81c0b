"""Barriers the verifiers can bound: a value, a gradient, and sound bounds of both over
batches of boxes. Two kinds: :class:`NetworkBarrier` (an MLP, see
:mod:`verifiers.certify.bounds.network`) and :class:`PolynomialBarrier`.

Shapes: points ``(N, n)``; values ``(N,)``; gradients ``(N, n)``; boxes as ``low, high`` arrays
``(N, n)``, their value bounds ``(N,)`` and gradient bounds ``(N, n)`` each.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from verifiers.certify.algebra.polynomial import Polynomial

from .network import MLP


class BoundedBarrier(ABC):
    """A differentiable barrier ``B`` (``B >= 0`` safe) with sound bounds over boxes."""

    n_inputs: int

    @abstractmethod
    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``B`` at points ``(N, n)``: ``(N,)``."""

    @abstractmethod
    def gradient(self, x: np.ndarray) -> np.ndarray:
        """``grad B`` at points: ``(N, n)``."""

    @abstractmethod
    def value_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``B`` over each box: lower and upper ``(N,)``."""

    @abstractmethod
    def gradient_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``grad B`` over each box: lower and upper ``(N, n)``."""

    @abstractmethod
    def hessian_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the Hessian of ``B`` over each box: lower and upper ``(N, n, n)``."""

    def value_and_gradient_bounds(
        self, low: np.ndarray, high: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """``(value lower, value upper, gradient lower, gradient upper)`` over the boxes."""
        return (*self.value_bounds(low, high), *self.gradient_bounds(low, high))

    @abstractmethod
    def describe(self) -> dict:
        """The barrier as JSON-ready data (kind and parameters)."""


@dataclass(frozen=True)
class NetworkBarrier(BoundedBarrier):
    """``B(x) = network(x)``, a one-output MLP with a differentiable activation; value bounds
    are CROWN-style (never looser than interval bounds), gradient bounds by intervals."""

    network: MLP

    def __post_init__(self) -> None:
        if self.network.n_outputs != 1 or self.network.activation == "relu":
            raise ValueError("a network barrier has one output and a differentiable "
                             "activation (tanh or softplus)")  # fmt: skip

    @property
    def n_inputs(self) -> int:  # type: ignore[override]
        """The state dimension."""
        return self.network.n_inputs

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.network(x)[:, 0]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self.network.gradient(x)

    def value_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = self.network.linear_bounds(np.atleast_2d(low), np.atleast_2d(high))
        return lower[:, 0], upper[:, 0]

    def gradient_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.network.gradient_bounds(np.atleast_2d(low), np.atleast_2d(high))

    def hessian_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.network.hessian_bounds(np.atleast_2d(low), np.atleast_2d(high))

    def value_and_gradient_bounds(
        self, low: np.ndarray, high: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """Both bounds from one interval pass through the network."""
        low, high = np.atleast_2d(low), np.atleast_2d(high)
        pre = self.network.pre_activations(low, high)
        lower, upper = self.network.linear_bounds(low, high, pre)
        return (lower[:, 0], upper[:, 0], *self.network.gradient_bounds(low, high, pre))

    def describe(self) -> dict:
        return {
            "kind": "network",
            "activation": self.network.activation,
            "layers": [{"weight": w.tolist(), "bias": b.tolist()} for w, b in self.network.layers],
        }


@dataclass(frozen=True)
class PolynomialBarrier(BoundedBarrier):
    """``B(x) = polynomial(x)``; bounds from the monomials' exact ranges, the value's also
    from the mean-value form ``B(c) + grad B(box) . (box - c)``, whichever is tighter."""

    polynomial: Polynomial

    @property
    def n_inputs(self) -> int:  # type: ignore[override]
        """The state dimension."""
        return self.polynomial.n_vars

    @cached_property
    def _gradient(self) -> list[Polynomial]:
        """The partial derivatives, taken once (the verifiers ask for them every batch)."""
        return [self.polynomial.derivative(i) for i in range(self.n_inputs)]

    @cached_property
    def _hessian(self) -> list[Polynomial]:
        """The second partial derivatives, row-major, taken once."""
        return [g.derivative(k) for g in self._gradient for k in range(self.n_inputs)]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.polynomial(x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1, self.n_inputs)
        return np.stack([g(x) for g in self._gradient], axis=1)

    def value_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.atleast_2d(low), np.atleast_2d(high)
        lower, upper = self.polynomial.interval(low, high)
        g_low, g_high = self.gradient_bounds(low, high)
        centre = 0.5 * (low + high)
        radius = np.nextafter(np.maximum(high - centre, centre - low), np.inf)  # holds the box
        c_low, c_high = self.polynomial.interval(centre, centre)
        reach = (np.maximum(np.abs(g_low), np.abs(g_high)) * radius).sum(axis=1)
        reach = reach * (1 + 1e-12) + 1e-300
        return np.maximum(lower, c_low - reach), np.minimum(upper, c_high + reach)

    def gradient_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.atleast_2d(low), np.atleast_2d(high)
        pairs = [g.interval(low, high) for g in self._gradient]
        return (np.stack([p[0] for p in pairs], axis=1),
                np.stack([p[1] for p in pairs], axis=1))  # fmt: skip

    def hessian_bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.atleast_2d(low), np.atleast_2d(high)
        n = self.n_inputs
        pairs = [h.interval(low, high) for h in self._hessian]
        return (np.stack([p[0] for p in pairs], axis=1).reshape(-1, n, n),
                np.stack([p[1] for p in pairs], axis=1).reshape(-1, n, n))  # fmt: skip

    def describe(self) -> dict:
        return {
            "kind": "polynomial",
            "n_vars": self.n_inputs,
            "terms": [[list(e), c] for e, c in self.polynomial.terms.items()],
        }
