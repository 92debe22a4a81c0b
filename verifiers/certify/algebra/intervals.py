"""Sound interval arithmetic on batches of boxes: an :class:`Interval` is a pair of arrays
``lo <= hi`` (one entry per box), and every operation returns an interval that contains every
value the operation takes on the operands' intervals.

Rounding: every result is widened outwards by ``4`` ulps of its magnitude plus the smallest
normal float (numpy's ``+ - *`` are correctly rounded, and its ``exp``, ``sin``, ``cos`` and
``tanh`` err by less than that), so the enclosures hold in floating point. A division whose
denominator interval contains zero returns ``[-inf, inf]``.

The functions :func:`exp`, :func:`sin`, :func:`cos` and :func:`tanh` take intervals; with
:data:`INTERVAL_OPS` an expression written once evaluates on intervals as it does on arrays
with numpy (see :mod:`verifiers.certify.algebra.expressions`).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

_ULPS = 4 * np.finfo(float).eps
_TINY = np.finfo(float).tiny


def _widen(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Round outwards (module docstring); NaN (``0 * inf``) becomes the whole line."""
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, made the whole line below
        lo = lo - (_ULPS * np.abs(lo) + _TINY)
        hi = hi + (_ULPS * np.abs(hi) + _TINY)
    return np.where(np.isnan(lo), -np.inf, lo), np.where(np.isnan(hi), np.inf, hi)


class Interval:
    """``[lo, hi]`` elementwise over a batch (arrays of one shape, ``lo <= hi``)."""

    __array_priority__ = 1000  # numpy scalars and arrays defer to these operators

    def __init__(self, lo: np.ndarray | float, hi: np.ndarray | float | None = None) -> None:
        lo = np.asarray(lo, dtype=float)
        hi = lo if hi is None else np.asarray(hi, dtype=float)
        self.lo, self.hi = np.broadcast_arrays(lo, hi)

    @staticmethod
    def of(value: Interval | float | np.ndarray) -> Interval:
        """``value`` as an interval (a number or array: the point interval)."""
        return value if isinstance(value, Interval) else Interval(value)

    def __repr__(self) -> str:
        return f"Interval({self.lo!r}, {self.hi!r})"

    @property
    def width(self) -> np.ndarray:
        """``hi - lo``."""
        return self.hi - self.lo

    def __add__(self, other: Interval | float) -> Interval:
        other = self.of(other)
        return Interval(*_widen(self.lo + other.lo, self.hi + other.hi))

    __radd__ = __add__

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __sub__(self, other: Interval | float) -> Interval:
        return self + (-self.of(other))

    def __rsub__(self, other: float) -> Interval:
        return self.of(other) - self

    def __mul__(self, other: Interval | float) -> Interval:
        other = self.of(other)
        with np.errstate(invalid="ignore", over="ignore"):
            products = np.stack([self.lo * other.lo, self.lo * other.hi,
                                 self.hi * other.lo, self.hi * other.hi])  # fmt: skip
        # min and max propagate the NaN of 0 * inf, which the widening makes the whole line
        return Interval(*_widen(products.min(axis=0), products.max(axis=0)))

    __rmul__ = __mul__

    def reciprocal(self) -> Interval:
        """``1 / x``; the whole line where the interval contains zero."""
        straddles = (self.lo <= 0) & (self.hi >= 0)
        with np.errstate(divide="ignore", over="ignore"):
            lo = np.where(straddles, -np.inf, 1.0 / np.where(straddles, 1.0, self.hi))
            hi = np.where(straddles, np.inf, 1.0 / np.where(straddles, 1.0, self.lo))
        return Interval(*_widen(lo, hi))

    def __truediv__(self, other: Interval | float) -> Interval:
        return self * self.of(other).reciprocal()

    def __rtruediv__(self, other: float) -> Interval:
        return self.of(other) * self.reciprocal()

    def __pow__(self, power: int) -> Interval:
        """An integer power ``>= 0``, exact up to rounding (even powers reach 0 inside)."""
        if not (isinstance(power, (int, np.integer)) and power >= 0):
            raise ValueError(f"interval powers must be non-negative ints, got {power!r}")
        if power == 0:
            return Interval(np.ones_like(self.lo))
        a, b = self.lo**power, self.hi**power
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        if power % 2 == 0:
            lo = np.where((self.lo < 0) & (self.hi > 0), 0.0, lo)
        return Interval(*_widen(lo, hi))


def exp(x: Interval) -> Interval:
    """``e^x`` (monotone)."""
    return Interval(*_widen(np.exp(x.lo), np.exp(x.hi)))


def tanh(x: Interval) -> Interval:
    """``tanh x`` (monotone)."""
    return Interval(*_widen(np.tanh(x.lo), np.tanh(x.hi)))


def sin(x: Interval) -> Interval:
    """``sin x``: the ends' values, and ``+-1`` where a peak or trough lies inside."""
    two_pi = 2 * np.pi
    lo_value, hi_value = np.sin(x.lo), np.sin(x.hi)
    lo, hi = np.minimum(lo_value, hi_value), np.maximum(lo_value, hi_value)
    # the first peak (pi/2 + 2 k pi) and trough (-pi/2 + 2 k pi) at or after x.lo; the
    # comparisons are made a little generous so rounding in k never hides an extremum
    slack = 1e-12 * (1 + np.abs(x.lo))
    peak = 0.5 * np.pi + two_pi * np.ceil((x.lo - 0.5 * np.pi - slack) / two_pi)
    trough = -0.5 * np.pi + two_pi * np.ceil((x.lo + 0.5 * np.pi - slack) / two_pi)
    wide = x.width >= two_pi
    hi = np.where(wide | (peak <= x.hi + slack), 1.0, hi)
    lo = np.where(wide | (trough <= x.hi + slack), -1.0, lo)
    lo, hi = _widen(lo, hi)
    return Interval(np.maximum(lo, -1.0), np.minimum(hi, 1.0))


_HALF_PI = Interval(0.5 * np.pi, np.nextafter(0.5 * np.pi, np.inf))  # holds the real pi/2


def cos(x: Interval) -> Interval:
    """``cos x = sin(x + pi/2)``, with an enclosure of ``pi/2`` (its float is below it)."""
    return sin(x + _HALF_PI)


INTERVAL_OPS = SimpleNamespace(exp=exp, sin=sin, cos=cos, tanh=tanh)
