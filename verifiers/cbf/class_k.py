"""Extended class-K functions ``alpha``: continuous, strictly increasing, ``alpha(0) = 0``.

They appear in barrier conditions ``h' >= -alpha(h)``. Each works on floats, numpy arrays and
casadi expressions, so that high-order barriers can differentiate through them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

_CHECK_GRID = np.concatenate([-np.logspace(-6, 3, 60)[::-1], [0.0], np.logspace(-6, 3, 60)])


@dataclass(frozen=True)
class ClassK:
    """An extended class-K function with a name for reports; call it on h (barrier units)."""

    function: Callable
    name: str

    def __call__(self, h):
        """``alpha(h)``; h may be a float, a numpy array or a casadi expression."""
        return self.function(h)


def linear(gain: float) -> ClassK:
    """``alpha(h) = gain * h`` with ``gain > 0`` (units 1/s for a relative-degree-1 barrier)."""
    if not (np.isfinite(gain) and gain > 0):
        raise ValueError(f"a linear class-K gain must be positive and finite, got {gain}")
    return ClassK(lambda h: gain * h, f"linear({gain:g})")


def power(gain: float, exponent: float) -> ClassK:
    """``alpha(h) = gain * sign(h) |h|^exponent`` with ``gain > 0`` and ``exponent > 0``."""
    if not (gain > 0 and exponent > 0):
        raise ValueError(f"power class-K needs gain > 0 and exponent > 0, got {gain}, {exponent}")

    def alpha(h):
        if isinstance(h, (ca.SX, ca.MX, ca.DM)):
            return gain * ca.sign(h) * ca.fabs(h) ** exponent
        return gain * np.sign(h) * np.abs(h) ** exponent

    return ClassK(alpha, f"power({gain:g}, {exponent:g})")


def as_class_k(value: ClassK | float | Callable) -> ClassK:
    """Validate and wrap: a positive number means :func:`linear`; a callable is checked on a grid.

    Raises:
        ValueError: when ``alpha(0) != 0``, alpha is not strictly increasing on
            ``[-1000, 1000]``, or it returns non-finite values.
    """
    if isinstance(value, ClassK):
        candidate = value
    elif isinstance(value, (int, float, np.floating, np.integer)):
        return linear(float(value))
    elif callable(value):
        candidate = ClassK(value, getattr(value, "__name__", "user"))
    else:
        raise TypeError(f"a class-K function must be a number or a callable, got {type(value)}")
    try:
        with np.errstate(all="ignore"):
            values = np.array([float(candidate(float(h))) for h in _CHECK_GRID])
    except Exception as exc:
        raise ValueError(f"class-K function {candidate.name} failed on a float: {exc}") from exc
    if not np.isfinite(values).all():
        raise ValueError(f"class-K function {candidate.name} is not finite on [-1000, 1000]")
    if abs(values[len(values) // 2]) > 1e-12:
        raise ValueError(f"class-K function {candidate.name} must satisfy alpha(0) = 0")
    if not (np.diff(values) > 0).all():
        raise ValueError(f"class-K function {candidate.name} must be strictly increasing")
    return candidate
