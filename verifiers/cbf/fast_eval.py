"""Fast numeric evaluation of casadi SX functions, by translating them to Python source.

Calling a casadi ``Function`` from Python costs about 20 µs whatever its size; the barrier rows
and dynamics of a control loop are a few dozen scalar operations. :func:`compile_sx` walks the
function's instruction list once and emits straight-line Python over floats (and, for batches,
over numpy arrays), which evaluates in a few microseconds. Where a float operation raises (a
domain error, a division by zero), the call is answered by casadi itself, with IEEE inf/NaN,
so bad numbers surface as faults downstream rather than as exceptions in the loop.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.special import erf as _np_erf


def _scalar_sign(a: float) -> float:
    if a != a:
        return a  # NaN stays NaN, as in casadi
    return float((a > 0) - (a < 0))


def _scalar_fmin(a: float, b: float) -> float:
    """C's fmin: a NaN argument loses to a number."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a <= b else b


def _scalar_fmax(a: float, b: float) -> float:
    """C's fmax: a NaN argument loses to a number."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


def _scalar_pow(a: float, b: float) -> float:
    return math.pow(a, b)


_UNARY = {
    ca.OP_NEG: "(-{0})",
    ca.OP_EXP: "exp({0})",
    ca.OP_LOG: "log({0})",
    ca.OP_SQRT: "sqrt({0})",
    ca.OP_SQ: "({0}*{0})",
    ca.OP_TWICE: "(2.0*{0})",
    ca.OP_SIN: "sin({0})",
    ca.OP_COS: "cos({0})",
    ca.OP_TAN: "tan({0})",
    ca.OP_ASIN: "asin({0})",
    ca.OP_ACOS: "acos({0})",
    ca.OP_ATAN: "atan({0})",
    ca.OP_FLOOR: "floor({0})",
    ca.OP_CEIL: "ceil({0})",
    ca.OP_FABS: "fabs({0})",
    ca.OP_SIGN: "sign({0})",
    ca.OP_ERF: "erf({0})",
    ca.OP_INV: "(1.0/{0})",
    ca.OP_SINH: "sinh({0})",
    ca.OP_COSH: "cosh({0})",
    ca.OP_TANH: "tanh({0})",
    ca.OP_ASINH: "asinh({0})",
    ca.OP_ACOSH: "acosh({0})",
    ca.OP_ATANH: "atanh({0})",
    ca.OP_NOT: "lnot({0})",
    ca.OP_ASSIGN: "{0}",
}
_BINARY = {
    ca.OP_ADD: "({0}+{1})",
    ca.OP_SUB: "({0}-{1})",
    ca.OP_MUL: "({0}*{1})",
    ca.OP_DIV: "({0}/{1})",
    ca.OP_POW: "pow_({0},{1})",
    ca.OP_CONSTPOW: "pow_({0},{1})",
    ca.OP_LT: "lt({0},{1})",
    ca.OP_LE: "le({0},{1})",
    ca.OP_EQ: "eq({0},{1})",
    ca.OP_NE: "ne({0},{1})",
    ca.OP_AND: "land({0},{1})",
    ca.OP_OR: "lor({0},{1})",
    ca.OP_FMOD: "fmod({0},{1})",
    ca.OP_COPYSIGN: "copysign({0},{1})",
    ca.OP_IF_ELSE_ZERO: "if_else_zero({0},{1})",
    ca.OP_FMIN: "fmin({0},{1})",
    ca.OP_FMAX: "fmax({0},{1})",
    ca.OP_ATAN2: "atan2({0},{1})",
}

_SCALAR_NAMESPACE = {
    **{
        name: getattr(math, name)
        for name in (
            "exp",
            "log",
            "sqrt",
            "sin",
            "cos",
            "tan",
            "asin",
            "acos",
            "atan",
            "fabs",
            "erf",
            "sinh",
            "cosh",
            "tanh",
            "asinh",
            "acosh",
            "atanh",
            "fmod",
            "copysign",
            "atan2",
        )
    },
    "floor": lambda a: float(math.floor(a)),
    "ceil": lambda a: float(math.ceil(a)),
    "sign": _scalar_sign,
    "pow_": _scalar_pow,
    "lt": lambda a, b: float(a < b),
    "le": lambda a, b: float(a <= b),
    "eq": lambda a, b: float(a == b),
    "ne": lambda a, b: float(a != b),
    "land": lambda a, b: float(bool(a) and bool(b)),
    "lor": lambda a, b: float(bool(a) or bool(b)),
    "lnot": lambda a: float(not a),
    "if_else_zero": lambda c, x: x if c else 0.0,
    "fmin": _scalar_fmin,
    "fmax": _scalar_fmax,
}
_ARRAY_NAMESPACE = {
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
    "floor": np.floor,
    "ceil": np.ceil,
    "fabs": np.abs,
    "erf": _np_erf,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "asinh": np.arcsinh,
    "acosh": np.arccosh,
    "atanh": np.arctanh,
    "fmod": np.fmod,
    "copysign": np.copysign,
    "atan2": np.arctan2,
    "sign": np.sign,
    "pow_": np.power,
    "lt": lambda a, b: np.less(a, b) * 1.0,
    "le": lambda a, b: np.less_equal(a, b) * 1.0,
    "eq": lambda a, b: np.equal(a, b) * 1.0,
    "ne": lambda a, b: np.not_equal(a, b) * 1.0,
    "land": lambda a, b: np.logical_and(a, b) * 1.0,
    "lor": lambda a, b: np.logical_or(a, b) * 1.0,
    "lnot": lambda a: np.logical_not(a) * 1.0,
    "if_else_zero": lambda c, x: np.where(c != 0, x, 0.0),
    "fmin": np.fmin,
    "fmax": np.fmax,
}


class CompiledFunction:
    """A casadi SX function evaluated as generated Python; outputs are dense numpy arrays.

    ``f(*inputs)`` takes one flat array per casadi input (column-major, as casadi stores them)
    and returns one array per output with the casadi shape. ``f.batch(*inputs)`` takes inputs
    with a trailing batch axis ``(numel, B)`` and returns outputs ``(*shape, B)``.
    """

    def __init__(self, function: ca.Function) -> None:
        if not function.is_a("SXFunction"):
            raise TypeError("only casadi SX functions can be compiled to Python")
        inputs = [ca.SX.sym(f"i{i}", function.sparsity_in(i)) for i in range(function.n_in())]
        outputs = [ca.densify(o) for o in function.call(inputs)]
        dense = ca.Function(function.name() + "_dense", inputs, outputs)
        self.casadi_function = dense
        self.input_sizes = [dense.numel_in(i) for i in range(dense.n_in())]
        self.output_shapes = [dense.size_out(i) for i in range(dense.n_out())]
        self.source = _translate(dense)
        scalar_ns = dict(_SCALAR_NAMESPACE)
        exec(self.source, scalar_ns)  # the generated code only references the namespace above
        array_ns = dict(_ARRAY_NAMESPACE)
        exec(self.source, array_ns)
        self._scalar = scalar_ns["evaluate"]
        self._array = array_ns["evaluate"]

    def flat(self, *inputs: np.ndarray) -> list:
        """Evaluate at one point; each output as a flat sequence of floats, column-major."""
        flat = [
            x.tolist() if type(x) is np.ndarray and x.ndim == 1 else _flat_list(x) for x in inputs
        ]
        try:
            return self._scalar(*flat)
        except (ValueError, ZeroDivisionError, OverflowError):
            outputs = self.casadi_function.call([np.asarray(x, dtype=float) for x in inputs])
            return [np.asarray(v).reshape(-1, order="F") for v in outputs]

    def __call__(self, *inputs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Evaluate at one point; returns dense arrays with the casadi output shapes."""
        return tuple(
            np.array(v, dtype=float).reshape(shape[::-1]).T
            for v, shape in zip(self.flat(*inputs), self.output_shapes, strict=True)
        )

    def batch(self, *inputs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Evaluate at B points at once: inputs ``(numel, B)``, outputs ``(rows, cols, B)``."""
        arrays = [np.asarray(x, dtype=float) for x in inputs]
        size = arrays[0].shape[-1]
        with np.errstate(all="ignore"):
            values = self._array(*arrays)
        results = []
        for v, (rows, cols) in zip(values, self.output_shapes, strict=True):
            stacked = np.stack([np.broadcast_to(np.asarray(e, dtype=float), (size,)) for e in v])
            results.append(stacked.reshape(cols, rows, size).transpose(1, 0, 2))
        return tuple(results)


def _flat_list(x) -> list[float]:
    return np.asarray(x, dtype=float).reshape(-1, order="F").tolist()


def _translate(function: ca.Function) -> str:
    """Straight-line Python source for a dense SX function, named ``evaluate``."""
    args = [f"in{i}" for i in range(function.n_in())]
    lines = [f"def evaluate({', '.join(args)}):"]
    outputs = {i: [None] * function.numel_out(i) for i in range(function.n_out())}
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        ins = function.instruction_input(k)
        out = function.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"    w{out[0]} = in{ins[0]}[{ins[1]}]")
        elif op == ca.OP_OUTPUT:  # work variables are reused: copy the value out now
            name = outputs[out[0]][out[1]] = f"out{out[0]}_{out[1]}"
            lines.append(f"    {name} = w{ins[0]}")
        elif op == ca.OP_CONST:
            lines.append(f"    w{out[0]} = {float(function.instruction_constant(k))!r}")
        elif op in _UNARY:
            lines.append(f"    w{out[0]} = {_UNARY[op].format(f'w{ins[0]}')}")
        elif op in _BINARY:
            lines.append(f"    w{out[0]} = {_BINARY[op].format(f'w{ins[0]}', f'w{ins[1]}')}")
        else:
            raise NotImplementedError(f"casadi operation {op} cannot be compiled to Python")
    values = ", ".join("[" + ", ".join(v or "0.0" for v in outputs[i]) + "]" for i in outputs)
    lines.append(f"    return ({values},)")
    return "\n".join(lines).replace("inf", "float('inf')").replace("nan", "float('nan')")


def compile_sx(function: ca.Function) -> CompiledFunction:
    """Compile a casadi SX function for fast evaluation (see :class:`CompiledFunction`)."""
    return CompiledFunction(function)
