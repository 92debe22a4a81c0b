"""Symbolic derivatives of text expressions (:mod:`verifiers.certify.algebra.expressions`), for the
Jacobian of a field: the sum, product, quotient and power rules and the chain rule through ``exp``,
``sin``, ``cos`` and ``tanh``, on the expression's tree, with zeros and ones folded so that the
results stay small. The tree is walked without recursion, and a derivative shares the sub-trees
of its expression (a product of ``k`` factors has a derivative of ``O(k)`` nodes, not
``O(k^2)``); its text (``source``) is written in the same grammar when asked for.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .expressions import Expression, Node, VectorField, interval_bounds, number, walk

_ZERO, _ONE = number(0.0), number(1.0)


def _is(node: Node, value: float) -> bool:
    return node.kind == "number" and node.value == value


def _add(a: Node, b: Node) -> Node:
    if _is(a, 0):
        return b
    return a if _is(b, 0) else Node("+", (a, b))


def _sub(a: Node, b: Node) -> Node:
    if _is(b, 0):
        return a
    return Node("neg", (b,)) if _is(a, 0) else Node("-", (a, b))


def _mul(a: Node, b: Node) -> Node:
    if _is(a, 0) or _is(b, 0):
        return _ZERO
    if _is(a, 1):
        return b
    return a if _is(b, 1) else Node("*", (a, b))


def _rule(node: Node, d: list[Node], index: int) -> Node:
    """``d node`` from the derivatives ``d`` of its operands (``index``: the variable's)."""
    kind, args = node.kind, node.args
    if kind == "number":
        return _ZERO
    if kind == "name":
        return _ONE if node.index == index else _ZERO
    if kind == "neg":
        return _sub(_ZERO, d[0])
    if kind == "+":
        return _add(d[0], d[1])
    if kind == "-":
        return _sub(d[0], d[1])
    if kind == "*":
        return _add(_mul(d[0], args[1]), _mul(args[0], d[1]))
    if kind == "/":
        if args[1].kind == "number":
            return _ZERO if _is(d[0], 0) else Node("/", (d[0], args[1]))
        numerator = _sub(_mul(d[0], args[1]), _mul(args[0], d[1]))  # (l' r - l r') / r^2
        return (
            _ZERO if _is(numerator, 0) else Node("/", (numerator, Node("**", (args[1],), power=2)))
        )
    if kind == "**":
        k = node.power
        if k == 0:
            return _ZERO
        lowered = args[0] if k == 2 else Node("**", (args[0],), power=k - 1)
        return _mul(_mul(number(k), lowered if k > 1 else _ONE), d[0])
    if _is(d[0], 0):
        return _ZERO
    argument = args[0]
    outer = {
        "exp": lambda: Node("exp", (argument,)),
        "sin": lambda: Node("cos", (argument,)),
        "cos": lambda: _sub(_ZERO, Node("sin", (argument,))),
        "tanh": lambda: _sub(_ONE, Node("**", (Node("tanh", (argument,)),), power=2)),
    }[kind]()
    return _mul(outer, d[0])


def derivative(expression: Expression, variable: str) -> Expression:
    """``d expression / d variable``, an expression of the same variables."""
    if variable not in expression.variables:
        raise ValueError(f"unknown variable {variable!r}; variables are {expression.variables}")
    index = expression.variables.index(variable)
    derivatives: dict[int, Node] = {}
    for node in walk(expression.tree):
        derivatives[id(node)] = _rule(node, [derivatives[id(a)] for a in node.args], index)
    return Expression.from_tree(derivatives[id(expression.tree)], expression.variables)


@lru_cache(maxsize=64)
def jacobian(field: VectorField) -> tuple[Expression, ...]:
    """The Jacobian ``d f_i / d x_k`` as ``n * n`` expressions, row-major (a field is held by
    identity, so the derivatives are taken once per field)."""
    variables = field.expressions[0].variables
    return tuple(derivative(e, v) for e in field.expressions for v in variables)


def jacobian_bounds(
    field: VectorField, low: np.ndarray, high: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sound bounds of the Jacobian over boxes ``(N, n)``: lower and upper ``(N, n, n)``."""
    n = field.dim
    lower, upper = interval_bounds(jacobian(field), low, high)
    return lower.reshape(-1, n, n), upper.reshape(-1, n, n)
