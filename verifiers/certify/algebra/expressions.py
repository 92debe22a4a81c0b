"""Vector fields written once as text and evaluated three ways: on arrays (numpy or torch), on
batches of boxes (sound intervals), and as polynomials where they are polynomial.

The grammar is a subset of Python's arithmetic, read by a parser of its own (never Python's):
numbers (``2``, ``0.5``, ``1e-3``), the state's variable names, ``pi``, ``+ - * /``, unary
``+ -``, ``**`` with a non-negative integer literal exponent (``x**3``, ``(x + y)**2``; not
``x**y``, ``x**-1`` nor ``x**2**3``), parentheses, and the functions ``exp``, ``sin``, ``cos``
and ``tanh`` of one argument. Nothing else parses (no attribute access, no other calls, no
``True``), so a field read from a user's YAML file is data, never code. Variable names are
identifiers other than ``pi``, the functions and Python's keywords (``True``, ``None``,
``lambda``, ...).

Limits, so that reading any text ends quickly and a refusal says why (:class:`ValueError`):

- :data:`MAX_LENGTH` characters per expression;
- :data:`MAX_NODES` numbers, names, operators and calls;
- :data:`MAX_DEPTH` levels of nested parentheses and calls (a long flat sum or product is not
  deep: evaluation, derivatives and expansion walk the tree without recursion);
- exponents up to :data:`MAX_EXPONENT`;
- expanded as a polynomial (SOS methods, polynomial sets): total degree up to
  :data:`MAX_DEGREE`, and at most :data:`MAX_EXPANSION_WORK` term products in the expansion;
  beyond either, the expression counts as not polynomial (:class:`NotPolynomial`, saying why).

Constants are folded when the text is read: every sub-expression without a variable is
evaluated once, as a float (what numpy and torch see) and as an interval that holds its real
value (what the sound bounds see, e.g. ``pi`` and ``exp(1)``). A constant that overflows or is
not finite, and a division by a constant that is zero (or whose enclosure contains zero), is
refused with a message naming the sub-expression.
"""

from __future__ import annotations

import keyword
import math
import operator
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from .intervals import INTERVAL_OPS, Interval
from .polynomial import Polynomial

FUNCTIONS = ("exp", "sin", "cos", "tanh")
MAX_LENGTH = 10_000
MAX_NODES = 2_000
MAX_DEPTH = 50
MAX_EXPONENT = 100
MAX_DEGREE = 100
MAX_EXPANSION_WORK = 100_000
_MAX_NAME = 64  # characters of a variable's name

_BINARY: dict[str, Callable[[Any, Any], Any]] = {
    "+": operator.add,
    "-": operator.sub,
    "*": operator.mul,
    "/": operator.truediv,
}
_FLOAT_OPS = SimpleNamespace(exp=math.exp, sin=math.sin, cos=math.cos, tanh=math.tanh)
_NAME = re.compile(r"[^\W\d]\w*")
_TOKEN = re.compile(
    r"(?P<space>\s+)|(?P<number>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    rf"|(?P<name>{_NAME.pattern})|(?P<operator>\*\*|[-+*/(),])"
)
# a sub-expression's precedence in text: sums, products, signs, powers, atoms
_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2, "neg": 3, "**": 4}
_PI_ENCLOSURE = (math.pi, math.nextafter(math.pi, math.inf))  # the float pi is below the real


class NotPolynomial(ValueError):
    """The expression uses a function, divides by a non-constant, or is too large to expand
    (module docstring); the message says which."""


def shorten(value: object, width: int = 60) -> str:
    """``repr(value)`` (one line: a string's newlines escaped), cut to ``width`` characters."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


@dataclass(frozen=True, eq=False)
class Node:
    """One node of an expression's tree.

    Attributes:
        kind: ``"number"``, ``"name"``, ``"+" "-" "*" "/"``, ``"neg"``, ``"**"``, or a function
            of :data:`FUNCTIONS`.
        args: the operands (none for numbers and names).
        value: a number's float value.
        low, high: a number's enclosure of its real value (``low <= value <= high``).
        index: a name's variable index.
        power: the exponent of ``**``.
    """

    kind: str
    args: tuple[Node, ...] = ()
    value: float = 0.0
    low: float = 0.0
    high: float = 0.0
    index: int = 0
    power: int = 0


def number(value: float, low: float | None = None, high: float | None = None) -> Node:
    """A number node, its enclosure the point ``value`` unless given."""
    value = float(value)
    return Node("number", value=value, low=value if low is None else low,
                high=value if high is None else high)  # fmt: skip


def walk(root: Node) -> Iterator[Node]:
    """Every distinct node below and including ``root``, each after its operands (iterative:
    a deep tree needs no recursion; a node shared by several parents comes once)."""
    seen: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, expanded = stack.pop()
        if id(node) in seen:
            continue
        if expanded:
            seen.add(id(node))
            yield node
        else:
            stack.append((node, True))
            stack.extend((a, False) for a in reversed(node.args) if id(a) not in seen)


def check_variables(variables: Sequence[str]) -> tuple[str, ...]:
    """The variables as a tuple; ``ValueError`` unless they are distinct identifiers of at most
    64 characters other than ``pi``, the functions and Python's keywords."""
    names = tuple(variables)
    reserved = {"pi", *FUNCTIONS}
    bad = [
        v
        for v in names
        if not (
            isinstance(v, str)
            and 0 < len(v) <= _MAX_NAME
            and v.isidentifier()
            and _NAME.fullmatch(v)
            and not keyword.iskeyword(v)
            and v not in reserved
        )
    ]
    if bad:
        raise ValueError(f"variables must be identifiers of at most {_MAX_NAME} characters "
                         f"other than pi, {', '.join(FUNCTIONS)} and Python's keywords (True, "
                         f"None, ...), got {shorten(bad[0])}")  # fmt: skip
    if len(set(names)) != len(names):
        raise ValueError(f"the variables must be distinct, got {shorten(list(names))}")
    return names


class _Parser:
    """Recursive descent over the tokens (the module docstring's grammar): sums of products of
    signed powers of atoms. Recursion happens only at parentheses and calls, at most
    :data:`MAX_DEPTH` deep."""

    def __init__(self, source: str, variables: tuple[str, ...]) -> None:
        self.source, self.variables = source, variables
        self.tokens: list[tuple[str, str, int, int]] = []  # kind, text, start, end
        self.read, self.at, self.nodes, self.depth = 0, 0, 0, 0

    def ready(self) -> bool:
        """Whether a token is left at ``self.at`` (read lazily: the leftmost error is told)."""
        while len(self.tokens) <= self.at and self.read < len(self.source):
            match = _TOKEN.match(self.source, self.read)
            if match is None:
                self.fail(f"{self.source[self.read]!r} at character {self.read} is not allowed")
            if match.lastgroup != "space":
                self.tokens.append((match.lastgroup, match.group(), self.read, match.end()))
            self.read = match.end()
        return self.at < len(self.tokens)

    def fail(self, reason: str) -> None:
        raise ValueError(f"cannot parse {shorten(self.source)}: {reason}")

    def refuse(self, reason: str) -> None:
        raise ValueError(f"in {shorten(self.source)}: {reason}")

    def peek(self) -> str | None:
        return self.tokens[self.at][1] if self.ready() else None

    def take(self, expected: str = "a number, a name or '('") -> tuple[str, str, int, int]:
        if not self.ready():
            self.fail(f"the text ends where {expected} should be")
        token = self.tokens[self.at]
        self.at += 1
        return token

    def start(self) -> int:
        return self.tokens[self.at][2] if self.ready() else len(self.source)

    def end(self) -> int:
        return self.tokens[self.at - 1][3]

    def parse(self) -> Node:
        if not self.ready():
            self.fail("the expression is empty")
        node = self.sum()
        if self.ready():
            _, text, start, _ = self.tokens[self.at]
            self.fail(f"{text!r} at character {start} is not allowed here (an operator "
                      "missing, or one this grammar lacks)")  # fmt: skip
        return node

    def chain(self, operators: tuple[str, str], operand: Callable[[], Node]) -> Node:
        """Operands joined by left-associative ``operators``, in a loop (not nested)."""
        start, node = self.start(), operand()
        while self.peek() in operators:
            kind = self.take()[1]
            node = self.make(kind, (node, operand()), start)
        return node

    def sum(self) -> Node:
        return self.chain(("+", "-"), self.product)

    def product(self) -> Node:
        return self.chain(("*", "/"), self.signed)

    def signed(self) -> Node:
        start, negative = self.start(), False
        while self.peek() in ("+", "-"):
            negative ^= self.take()[1] == "-"
        node = self.power()
        return self.make("neg", (node,), start) if negative else node

    def power(self) -> Node:
        start, node = self.start(), self.atom()
        if self.peek() == "**":
            self.take()
            node = self.make("**", (node,), start, self.exponent())
            if self.peek() == "**":
                self.fail("a**b**c is not allowed: give each ** one integer exponent, e.g. "
                          "(a**b)**c")  # fmt: skip
        return node

    def exponent(self) -> int:
        kind, text, _, _ = self.take("an exponent")
        if text == "(":
            kind, text, _, _ = self.take("an exponent")
            if self.peek() != ")":
                self.fail("** needs a non-negative integer exponent, e.g. x**2")
            self.take()
        if kind != "number" or not text.isdigit():
            self.fail(f"** needs a non-negative integer exponent, e.g. x**2, got {text!r}")
        if len(text) > 6 or int(text) > MAX_EXPONENT:
            self.refuse(f"the exponent {shorten(text, 20)} is above the limit of {MAX_EXPONENT}")
        return int(text)

    def atom(self) -> Node:
        kind, text, start, _ = self.take()
        if kind == "number":
            value = float(text)
            if not math.isfinite(value):
                self.refuse(f"the number {shorten(text, 20)} is beyond the float range")
            return self.make("number", (), start, value=value)
        if kind == "name" and self.peek() == "(":
            if text not in FUNCTIONS:
                self.fail(f"calls must be one of {FUNCTIONS} with one argument, got "
                          f"{shorten(text, 20)}(...)")  # fmt: skip
            self.take()
            argument = self.nested()
            if self.peek() == ",":
                self.fail(f"calls must be one of {FUNCTIONS} with one argument")
            self.close(start)
            return self.make(text, (argument,), start)
        if kind == "name":
            if text == "pi":
                return self.make("pi", (), start)
            if text not in self.variables:
                self.fail(f"unknown name {shorten(text, 20)}; variables are "
                          f"{shorten(self.variables)}")  # fmt: skip
            return self.make("name", (), start, index=self.variables.index(text))
        if text == "(":
            node = self.nested()
            self.close(start)
            return node
        self.fail(f"{text!r} at character {start} is not allowed here")
        raise AssertionError  # fail raised

    def close(self, opened: int) -> None:
        if self.peek() != ")":
            found = "the end" if self.peek() is None else repr(self.peek())
            self.fail(f"the '(' at character {opened} is not closed: found {found} where ')' "
                      "should be")  # fmt: skip
        self.take()

    def nested(self) -> Node:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.refuse(f"parentheses and calls nest deeper than the limit of {MAX_DEPTH}")
        node = self.sum()
        self.depth -= 1
        return node

    def make(self, kind: str, args: tuple[Node, ...], start: int, power: int = 0,
             value: float = 0.0, index: int = 0) -> Node:  # fmt: skip
        self.nodes += 1
        if self.nodes > MAX_NODES:
            self.refuse(f"more than {MAX_NODES} numbers, names and operations: split the "
                        "expression or simplify it")  # fmt: skip
        if kind == "number":
            return number(value)
        if kind == "pi":
            return number(math.pi, *_PI_ENCLOSURE)
        if kind == "name":
            return Node("name", index=index)
        if all(a.kind == "number" for a in args):
            try:
                return _fold(kind, args, power)
            except _Unfoldable as error:
                self.refuse(f"the constant {shorten(self.source[start : self.end()], 40)} {error}")
        divisor = args[-1]
        if kind == "/" and divisor.kind == "number" and divisor.low <= 0 <= divisor.high:
            self.refuse(f"{shorten(self.source[start : self.end()], 40)} divides by zero (or by "
                        "a constant too close to zero to bound)")  # fmt: skip
        return Node(kind, args, power=power)


def _apply(kind: str, operands: Sequence[Any], power: int, functions: Any) -> Any:
    """One operation of a node on its operands' values (``functions``: exp, sin, cos, tanh)."""
    if kind in _BINARY:
        return _BINARY[kind](*operands)
    if kind == "neg":
        return -operands[0]
    if kind == "**":
        return operands[0] ** power
    return getattr(functions, kind)(operands[0])


class _Unfoldable(ArithmeticError):
    """A constant that cannot be folded; the message says why."""


def _fold(kind: str, args: tuple[Node, ...], power: int) -> Node:
    """The number a constant operation gives: its float and an enclosure of its real value;
    :class:`_Unfoldable` when it divides by zero or is not finite."""
    try:
        value = _apply(kind, [a.value for a in args], power, _FLOAT_OPS)
    except ZeroDivisionError:
        raise _Unfoldable("divides by zero") from None
    except OverflowError:
        value = math.inf
    with np.errstate(all="ignore"):
        enclosure = _apply(kind, [Interval(a.low, a.high) for a in args], power, INTERVAL_OPS)
    low, high = float(enclosure.lo), float(enclosure.hi)
    if not (math.isfinite(value) and math.isfinite(low) and math.isfinite(high)):
        raise _Unfoldable("overflows (or divides by a constant too close to zero)")
    return number(value, min(low, value), max(high, value))


class Expression:
    """One scalar expression of the named variables (module docstring).

    Args:
        source: the text, e.g. ``"exp(-x) + y - 1"``.
        variables: the names of the state's coordinates, in order.

    Raises ``ValueError`` (one line, naming what is wrong) for text outside the grammar or its
    limits.

    Attributes:
        variables: the variables' names, in order.
        source: the text (:func:`tree_text` of the tree for one built by :meth:`from_tree`).
        tree: the parsed tree (:class:`Node`), constants folded.
    """

    def __init__(self, source: str, variables: Sequence[str]) -> None:
        if not isinstance(source, str):
            raise ValueError(f"an expression is text, got {type(source).__name__}")
        if len(source) > MAX_LENGTH:
            raise ValueError(f"an expression of {len(source)} characters is longer than the "
                             f"limit of {MAX_LENGTH}")  # fmt: skip
        self.variables = check_variables(variables)
        self._source: str | None = source
        self._set_tree(_Parser(source, self.variables).parse())

    @classmethod
    def from_tree(cls, tree: Node, variables: Sequence[str]) -> Expression:
        """An expression built from a tree (e.g. a derivative), without the text limits."""
        expression = cls.__new__(cls)
        expression.variables, expression._source = check_variables(variables), None
        expression._set_tree(tree)
        return expression

    @property
    def source(self) -> str:
        """The text: as written, or for a tree built otherwise, :func:`tree_text`."""
        if self._source is None:
            self._source = tree_text(self.tree, self.variables)
        return self._source

    def _set_tree(self, tree: Node) -> None:
        self.tree = tree
        order = list(walk(tree))
        slot = {id(node): k for k, node in enumerate(order)}
        self._program = [(node, tuple(slot[id(a)] for a in node.args)) for node in order]

    def evaluate(self, columns: Sequence[Any], ops: Any) -> Any:
        """The value with ``columns[i]`` for variable ``i`` and the functions of ``ops``
        (``numpy``, ``torch``, or :data:`~verifiers.certify.algebra.intervals.INTERVAL_OPS`:
        then the constants are their enclosures)."""
        if len(columns) != len(self.variables):
            raise ValueError(f"{len(columns)} columns for the variables {self.variables}")
        on_intervals = ops is INTERVAL_OPS
        values: list[Any] = []
        for node, args in self._program:
            kind = node.kind
            if kind == "number":
                exact = node.low == node.high
                value = node.value if exact or not on_intervals else Interval(node.low, node.high)
            elif kind == "name":
                value = columns[node.index]
            else:
                value = _apply(kind, [values[k] for k in args], node.power, ops)
            values.append(value)
        return values[-1]

    def polynomial(self) -> Polynomial:
        """The expression expanded as a polynomial of its variables; :class:`NotPolynomial`
        saying why when it is not one (a function, a division by a non-constant) or is too
        large to expand (module docstring)."""
        try:
            value = _expand(self._program, len(self.variables))
        except NotPolynomial as error:
            raise NotPolynomial(f"{shorten(self.source)} is not a polynomial: {error}") from None
        except (ValueError, OverflowError, ZeroDivisionError):  # a coefficient overflowed
            raise NotPolynomial(f"{shorten(self.source)} is not a polynomial: its coefficients "
                                "overflow") from None  # fmt: skip
        return (
            value
            if isinstance(value, Polynomial)
            else Polynomial.constant(value, len(self.variables))
        )


def _size(value: Polynomial | float) -> tuple[int, int]:
    """``(terms, degree)`` of a polynomial or a number."""
    return (len(value.terms), value.degree) if isinstance(value, Polynomial) else (1, 0)


def _expand(program: list[tuple[Node, tuple[int, ...]]], n_vars: int) -> Polynomial | float:
    """The program run on polynomials, within :data:`MAX_DEGREE` and
    :data:`MAX_EXPANSION_WORK` (``NotPolynomial`` beyond them)."""
    work = 0

    def multiply(a: Polynomial | float, b: Polynomial | float) -> Polynomial | float:
        nonlocal work
        (terms_a, degree_a), (terms_b, degree_b) = _size(a), _size(b)
        if degree_a + degree_b > MAX_DEGREE:
            raise NotPolynomial(f"its degree is above the limit of {MAX_DEGREE}")
        work += terms_a * terms_b
        if work > MAX_EXPANSION_WORK:
            raise NotPolynomial(f"expanding it takes more than {MAX_EXPANSION_WORK} term "
                                "products")  # fmt: skip
        return a * b

    values: list[Polynomial | float] = []
    for node, args in program:
        kind = node.kind
        if kind == "number":
            value: Polynomial | float = node.value
        elif kind == "name":
            value = Polynomial.variable(node.index, n_vars)
        elif kind in ("+", "-"):
            value = _BINARY[kind](values[args[0]], values[args[1]])
        elif kind == "*":
            value = multiply(values[args[0]], values[args[1]])
        elif kind == "/":
            divisor = values[args[1]]
            if isinstance(divisor, Polynomial):
                if divisor.degree or not divisor.terms:
                    raise NotPolynomial("it divides by a non-constant")
                divisor = next(iter(divisor.terms.values()))
            value = multiply(values[args[0]], 1.0 / divisor)
        elif kind == "neg":
            value = -values[args[0]]
        elif kind == "**":
            base, value = values[args[0]], 1.0
            if _size(base)[1] * node.power > MAX_DEGREE:
                raise NotPolynomial(f"its degree is above the limit of {MAX_DEGREE}")
            for _ in range(node.power):
                value = multiply(value, base)
        else:
            raise NotPolynomial(f"{kind} is a function")
        values.append(value)
    return values[-1]


def tree_text(root: Node, variables: tuple[str, ...]) -> str:
    """The tree as text in the expressions' grammar (parentheses where precedence needs them)."""
    written: dict[int, tuple[str, int]] = {}  # id -> (text, precedence)

    def operand(node: Node, at_least: int) -> str:
        words, precedence = written[id(node)]
        return words if precedence >= at_least else f"({words})"

    for node in walk(root):
        kind = node.kind
        if kind == "number":
            entry = (repr(node.value), 3 if node.value < 0 else 5)
        elif kind == "name":
            entry = (variables[node.index], 5)
        elif kind in ("+", "-", "*", "/"):
            level = _PRECEDENCE[kind]  # left-associative: the right operand binds tighter
            entry = (f"{operand(node.args[0], level)} {kind} {operand(node.args[1], level + 1)}",
                     level)  # fmt: skip
        elif kind == "neg":
            entry = (f"-{operand(node.args[0], 3)}", 3)
        elif kind == "**":
            entry = (f"{operand(node.args[0], 5)}**{node.power}", 4)
        else:
            entry = (f"{kind}({written[id(node.args[0])][0]})", 5)
        written[id(node)] = entry
    return written[id(root)][0]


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
        variables = check_variables(variables)
        if len(sources) != len(variables):
            raise ValueError(f"need one expression per distinct variable, got {len(sources)} "
                             f"for {len(variables)} variables")  # fmt: skip
        return cls(tuple(Expression(s, variables) for s in sources))

    @property
    def dim(self) -> int:
        """The state dimension."""
        return len(self.expressions)

    @property
    def sources(self) -> list[str]:
        """The expressions' text."""
        return [e.source for e in self.expressions]

    @property
    def is_zero(self) -> bool:
        """Every coordinate is the exact constant ``0`` (after folding)."""
        return all(e.tree.kind == "number" and e.tree.low == e.tree.high == 0.0
                   for e in self.expressions)  # fmt: skip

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
        """``f`` as polynomials, or None where an expression is not polynomial (or too large to
        expand: :meth:`Expression.polynomial`)."""
        try:
            return tuple(e.polynomial() for e in self.expressions)
        except NotPolynomial:
            return None
