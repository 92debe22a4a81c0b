"""Vector fields written once as text and evaluated three ways: on arrays (numpy), on
batches of boxes (sound intervals), and as polynomials where they are polynomial.

The grammar is Python's arithmetic: numbers, the state's variable names, ``pi``, ``+ - * /``,
``**`` with a non-negative integer exponent, and the functions ``exp``, ``sin``, ``cos`` and
``tanh``. Nothing else parses (no attribute access, no other calls), so a field read from a
user's YAML file is data, never code.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from .intervals import INTERVAL_OPS, Interval
from .polynomial import Polynomial

FUNCTIONS = ("exp", "sin", "cos", "tanh")
_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}


class NotPolynomial(ValueError):
    """The expression uses a function or divides by a non-constant."""


def _no_function(name: str) -> Callable[[Any], Any]:
    def refuse(_: Any) -> Any:
        raise NotPolynomial(f"{name} is not polynomial")

    return refuse


_POLYNOMIAL_OPS = SimpleNamespace(**{name: _no_function(name) for name in FUNCTIONS})


def _divide(left: Any, right: Any) -> Any:
    if isinstance(right, Polynomial):
        if right.degree or not right.terms:
            raise NotPolynomial("division by a non-constant polynomial")
        right = next(iter(right.terms.values()))
    return left * (1.0 / right) if isinstance(left, Polynomial) else left / right


class Expression:
    """One scalar expression of the named variables (module docstring).

    Args:
        source: the text, e.g. ``"exp(-x) + y - 1"``.
        variables: the names of the state's coordinates, in order.
    """

    def __init__(self, source: str, variables: Sequence[str]) -> None:
        self.source, self.variables = source, tuple(variables)
        try:
            tree = ast.parse(source.strip(), mode="eval")
        except SyntaxError as error:
            raise ValueError(f"cannot parse {source!r}: {error.msg}") from None
        self._tree = tree.body
        self._validate(self._tree)

    def _validate(self, node: ast.AST) -> None:
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.Pow):
                exponent = node.right
                if not (isinstance(exponent, ast.Constant) and isinstance(exponent.value, int)
                        and exponent.value >= 0):  # fmt: skip
                    raise ValueError(f"in {self.source!r}: ** needs a non-negative integer")
            elif type(node.op) not in _BINARY:
                raise ValueError(f"in {self.source!r}: operator {type(node.op).__name__} "
                                 "is not allowed")  # fmt: skip
            self._validate(node.left)
            self._validate(node.right)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            self._validate(node.operand)
        elif isinstance(node, ast.Call):
            if not (isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS
                    and len(node.args) == 1 and not node.keywords):  # fmt: skip
                raise ValueError(f"in {self.source!r}: calls must be one of {FUNCTIONS} "
                                 "with one argument")  # fmt: skip
            self._validate(node.args[0])
        elif isinstance(node, ast.Name):
            if node.id not in self.variables and node.id != "pi":
                raise ValueError(f"in {self.source!r}: unknown name {node.id!r}; variables "
                                 f"are {self.variables}")  # fmt: skip
        elif not (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))):
            raise ValueError(f"in {self.source!r}: {ast.dump(node)} is not allowed")

    def evaluate(self, columns: Sequence[Any], ops: Any) -> Any:
        """The value with ``columns[i]`` for variable ``i`` and the functions of ``ops``
        (``numpy``, :data:`~verifiers.certify.algebra.intervals.INTERVAL_OPS`, or polynomials')."""
        values = dict(zip(self.variables, columns, strict=True))
        return self._evaluate(self._tree, values, ops)

    def _evaluate(self, node: ast.AST, values: dict[str, Any], ops: Any) -> Any:
        if isinstance(node, ast.BinOp):
            left = self._evaluate(node.left, values, ops)
            if isinstance(node.op, ast.Pow):
                return left ** int(node.right.value)  # type: ignore[attr-defined]
            right = self._evaluate(node.right, values, ops)
            if isinstance(node.op, ast.Div):
                return _divide(left, right)
            return _BINARY[type(node.op)](left, right)
        if isinstance(node, ast.UnaryOp):
            operand = self._evaluate(node.operand, values, ops)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Call):
            return getattr(ops, node.func.id)(self._evaluate(node.args[0], values, ops))  # type: ignore[attr-defined]
        if isinstance(node, ast.Name):
            return math.pi if node.id == "pi" else values[node.id]
        return float(node.value)  # type: ignore[attr-defined]


def interval_bounds(
    expressions: Sequence[Expression], low: np.ndarray, high: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sound bounds of every expression over boxes ``(N, n)``: lower and upper ``(N, k)`` for
    ``k`` expressions."""
    low, high = np.atleast_2d(low), np.atleast_2d(high)
    columns = [Interval(low[:, i], high[:, i]) for i in range(low.shape[1])]
    values = [Interval.of(e.evaluate(columns, INTERVAL_OPS)) for e in expressions]
    shape = (len(low),)
    return (np.stack([np.broadcast_to(v.lo, shape) for v in values], axis=1),
            np.stack([np.broadcast_to(v.hi, shape) for v in values], axis=1))  # fmt: skip


@dataclass(frozen=True, eq=False)
class VectorField:
    """``x' = f(x)`` from one expression per coordinate (module docstring)."""

    expressions: tuple[Expression, ...]

    @classmethod
    def parse(cls, sources: Sequence[str], variables: Sequence[str]) -> VectorField:
        """One expression per variable, in the variables' order."""
        if len(sources) != len(variables) or len(set(variables)) != len(variables):
            raise ValueError(f"need one expression per distinct variable, got {len(sources)} "
                             f"for {list(variables)}")  # fmt: skip
        reserved = set(variables) & {"pi", *FUNCTIONS}
        if reserved or not all(str(v).isidentifier() for v in variables):
            raise ValueError(f"variables must be identifiers other than pi and {FUNCTIONS}, "
                             f"got {list(variables)}")  # fmt: skip
        return cls(tuple(Expression(s, variables) for s in sources))

    @property
    def dim(self) -> int:
        """The state dimension."""
        return len(self.expressions)

    @property
    def sources(self) -> list[str]:
        """The expressions' text."""
        return [e.source for e in self.expressions]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``f`` on points ``(N, n)``: ``(N, n)``."""
        x = np.asarray(x, dtype=float).reshape(-1, self.dim)
        columns = list(x.T)
        return np.stack(
            [np.broadcast_to(e.evaluate(columns, np), len(x)) for e in self.expressions], axis=1
        )

    def bounds(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sound bounds of ``f`` over boxes ``(N, n)``: lower and upper ``(N, n)``."""
        return interval_bounds(self.expressions, low, high)

    def polynomials(self) -> tuple[Polynomial, ...] | None:
        """``f`` as polynomials, or None where an expression is not polynomial."""
        variables = [Polynomial.variable(i, self.dim) for i in range(self.dim)]
        try:
            values = [e.evaluate(variables, _POLYNOMIAL_OPS) for e in self.expressions]
        except NotPolynomial:
            return None
        return tuple(
            v if isinstance(v, Polynomial) else Polynomial.constant(v, self.dim) for v in values
        )
