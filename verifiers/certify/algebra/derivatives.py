"""Symbolic derivatives of text expressions (:mod:`verifiers.certify.algebra.expressions`), for the
Jacobian of a field: the sum, product, quotient and power rules and the chain rule through ``exp``,
``sin``, ``cos`` and ``tanh``, on the expression's syntax tree, with zeros and ones folded so that
the results stay small. The result is text again, in the same grammar.
"""

from __future__ import annotations

import ast
from functools import lru_cache

import numpy as np

from .expressions import Expression, VectorField, interval_bounds

_ZERO, _ONE = ast.Constant(0.0), ast.Constant(1.0)


def _is(node: ast.AST, value: float) -> bool:
    return isinstance(node, ast.Constant) and float(node.value) == value


def _add(a: ast.expr, b: ast.expr) -> ast.expr:
    if _is(a, 0):
        return b
    return a if _is(b, 0) else ast.BinOp(a, ast.Add(), b)


def _sub(a: ast.expr, b: ast.expr) -> ast.expr:
    if _is(b, 0):
        return a
    return ast.UnaryOp(ast.USub(), b) if _is(a, 0) else ast.BinOp(a, ast.Sub(), b)


def _mul(a: ast.expr, b: ast.expr) -> ast.expr:
    if _is(a, 0) or _is(b, 0):
        return _ZERO
    if _is(a, 1):
        return b
    return a if _is(b, 1) else ast.BinOp(a, ast.Mult(), b)


def _call(name: str, argument: ast.expr) -> ast.expr:
    return ast.Call(ast.Name(name, ast.Load()), [argument], [])


def _derive(node: ast.expr, variable: str) -> ast.expr:
    """``d node / d variable`` as a tree."""
    if isinstance(node, ast.Constant):
        return _ZERO
    if isinstance(node, ast.Name):
        return _ONE if node.id == variable else _ZERO
    if isinstance(node, ast.UnaryOp):
        inner = _derive(node.operand, variable)
        return _sub(_ZERO, inner) if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp):
        left, right = node.left, node.right
        if isinstance(node.op, ast.Pow):
            k = int(right.value)  # type: ignore[attr-defined]
            if k == 0:
                return _ZERO
            lowered = left if k == 2 else ast.BinOp(left, ast.Pow(), ast.Constant(k - 1))
            return _mul(_mul(ast.Constant(float(k)), lowered if k > 1 else _ONE),
                        _derive(left, variable))  # fmt: skip
        d_left, d_right = _derive(left, variable), _derive(right, variable)
        if isinstance(node.op, ast.Add):
            return _add(d_left, d_right)
        if isinstance(node.op, ast.Sub):
            return _sub(d_left, d_right)
        if isinstance(node.op, ast.Mult):
            return _add(_mul(d_left, right), _mul(left, d_right))
        # quotient: (l' r - l r') / r^2
        numerator = _sub(_mul(d_left, right), _mul(left, d_right))
        if _is(numerator, 0):
            return _ZERO
        return ast.BinOp(numerator, ast.Div(), ast.BinOp(right, ast.Pow(), ast.Constant(2)))
    assert isinstance(node, ast.Call)  # the grammar allows nothing else
    argument = node.args[0]
    inner = _derive(argument, variable)
    if _is(inner, 0):
        return _ZERO
    name = node.func.id  # type: ignore[attr-defined]
    outer = {
        "exp": lambda: _call("exp", argument),
        "sin": lambda: _call("cos", argument),
        "cos": lambda: _sub(_ZERO, _call("sin", argument)),
        "tanh": lambda: _sub(_ONE, ast.BinOp(_call("tanh", argument), ast.Pow(), ast.Constant(2))),
    }[name]()
    return _mul(outer, inner)


def derivative(expression: Expression, variable: str) -> Expression:
    """``d expression / d variable``, an expression of the same variables."""
    if variable not in expression.variables:
        raise ValueError(f"unknown variable {variable!r}; variables are {expression.variables}")
    tree = _derive(expression._tree, variable)
    return Expression(ast.unparse(ast.fix_missing_locations(tree)), expression.variables)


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
