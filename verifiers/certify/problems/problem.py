"""A barrier-certificate problem: a system ``x' = f(x)`` (plus ``g(x) u`` with the input in a
box, and ``h(x) w`` with a disturbance in a box) with a domain, an initial set and an unsafe set.

A certificate ``B`` proves that no trajectory from the initial set reaches the unsafe set while
it stays in the domain, with this library's sign convention: ``B >= 0`` on the initial set
(safe), ``B < 0`` on the unsafe set, and ``B`` cannot decrease through zero along ``f``. FOSSIL
and others use the opposite sign; negate their barriers when comparing.

``field`` is ``f`` written as text (:class:`~verifiers.certify.algebra.expressions.VectorField`):
it evaluates on a batch of points ``(N, n) -> (N, n)``, bounds itself soundly on boxes (what the
bound propagation needs), and ``polynomial_field`` gives it as polynomials where it is
polynomial (what sum-of-squares methods need), else None.

Inputs are the controller's: the conditions hold for the best input in its box. Disturbances
are the world's: they hold for the worst disturbance in its box (another vehicle's braking).

The domain's faces. A certificate's guarantee holds while trajectories stay in the domain;
each face says what happens at it (:data:`FACE_KINDS`):

- ``outside`` (the default): ``{B >= 0}`` must be proven to stay off the face, so that
  trajectories from it never reach the face and the guarantee holds for all time;
- ``inside``: ``B >= 0`` must be proven on the whole face. For a coordinate beyond which the
  problem is only easier (a gap larger than the domain's), a state beyond the face is at least
  as safe as its projection onto the face, which is in ``{B >= 0}``;
- ``closed``: the problem states that the real system cannot cross it (a speed of zero or a
  speed limit), and that the inputs and disturbances it really has there lie in the boxes;
  nothing is proven on it;
- ``handover``: the problem states why a state that leaves through it is safe without the
  certificate (an ego slow enough to stop at once); nothing is proven on it.

``held_input``, when given, is the safety controller's input: the shield holds it over a
whole step (sampled data), so a certificate also proves the flow condition with the input held
there, against every disturbance: then holding it keeps ``B >= 0`` for any length of step.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial

from .sets import Box, StateSet

FACE_KINDS = ("outside", "inside", "closed", "handover")


@dataclass(frozen=True)
class BarrierProblem:
    """One barrier-certificate problem (see the module docstring).

    Attributes:
        name: its name (the shipped ones: :data:`~verifiers.certify.problems.catalogue.PROBLEMS`).
        domain: the box the certificate's conditions must hold on.
        initial, unsafe: the sets inside the domain.
        field: ``f`` as text, evaluated on points ``(N, n) -> (N, n)``, on boxes (sound
            bounds) and as polynomials where it is polynomial.
        inputs: for a control-affine system ``x' = f(x) + sum_j g_j(x) u_j``, the columns
            ``g_j`` (each a field of ``n`` expressions); empty for an autonomous system.
        input_box: the inputs' box ``u in [low, high]`` (required with ``inputs``).
        disturbances, disturbance_box: the same for disturbances ``w``, whose worst case the
            conditions hold against.
        faces: per coordinate, the kinds of its low and high faces (module docstring); empty:
            every face ``outside``.
        held_input: the safety controller's input held over a step (module docstring), inside
            ``input_box``; None when the shield does not hold one.
    """

    name: str
    domain: Box
    initial: StateSet
    unsafe: StateSet
    field: VectorField
    inputs: tuple[VectorField, ...] = ()
    input_box: Box | None = None
    disturbances: tuple[VectorField, ...] = ()
    disturbance_box: Box | None = None
    faces: tuple[tuple[str, str], ...] = ()
    held_input: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        dims = {self.domain.dim, self.initial.dim, self.unsafe.dim, self.field.dim}
        dims |= {g.dim for g in self.inputs + self.disturbances}
        for what, columns, box in (
            ("input", self.inputs, self.input_box),
            ("disturbance", self.disturbances, self.disturbance_box),
        ):
            if bool(columns) != (box is not None) or (box is not None and box.dim != len(columns)):
                raise ValueError(f"problem {self.name!r}: give one {what} column per coordinate "
                                 f"of {what}_box, or neither")  # fmt: skip
        if len(dims) != 1:
            raise ValueError(f"problem {self.name!r}: the domain, sets and field must share "
                             f"one dimension, got {sorted(dims)}")  # fmt: skip
        if self.faces and (
            len(self.faces) != self.dim
            or any(len(pair) != 2 or not set(pair) <= set(FACE_KINDS) for pair in self.faces)
        ):
            raise ValueError(
                f"problem {self.name!r}: faces must give (low, high) kinds for each "
                f"of the {self.dim} coordinates, each one of {FACE_KINDS}"
            )
        if self.held_input is not None and (
            self.input_box is None
            or len(self.held_input) != self.input_box.dim
            or not self.input_box.contains(np.asarray(self.held_input)[None])[0]
        ):
            raise ValueError(f"problem {self.name!r}: held_input must be one value per input, "
                             "inside input_box")  # fmt: skip

    @property
    def dim(self) -> int:
        """The state dimension."""
        return self.domain.dim

    def face_kind(self, axis: int, high: bool) -> str:
        """The kind of the low (``high=False``) or high face of coordinate ``axis``."""
        return self.faces[axis][int(high)] if self.faces else "outside"

    def input_bounds(self, held: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)``: the inputs' interval the conditions take the best input over, the
        input box, or with ``held`` the held input (a point: its best is itself)."""
        if self.input_box is None:
            return np.zeros(0), np.zeros(0)
        if held:
            point = np.asarray(self.held_input, dtype=float)
            return point, point
        return self.input_box.low, self.input_box.high

    def lie_derivative(self, gradient: np.ndarray, x: np.ndarray, held: bool = False) -> np.ndarray:
        """``grad B . f`` at points ``(N, n)``, plus for a control-affine system the best
        input's ``sum_j max(u_j grad B . g_j)`` over the input box (in closed form: each
        input at the end of its interval that helps; with ``held``, the held input instead),
        plus the worst disturbance's ``sum_j min(w_j grad B . h_j)`` over its box: ``(N,)``."""
        value = np.einsum("ij,ij->i", gradient, self.field(x))
        for g, lo, hi in zip(self.inputs, *self.input_bounds(held), strict=True):
            along = np.einsum("ij,ij->i", gradient, g(x))
            value = value + np.maximum(lo * along, hi * along)
        if self.disturbance_box is not None:
            for h, lo, hi in zip(self.disturbances, self.disturbance_box.low,
                                 self.disturbance_box.high, strict=True):  # fmt: skip
                along = np.einsum("ij,ij->i", gradient, h(x))
                value = value + np.minimum(lo * along, hi * along)
        return value

    def rate(
        self,
        state: np.ndarray,
        action: np.ndarray | None = None,
        disturbance: np.ndarray | None = None,
    ) -> np.ndarray:
        """``x' = f(x) + sum_j g_j(x) u_j + sum_j h_j(x) w_j`` at one state ``(n,)`` (no action
        or disturbance: their terms are left out)."""
        x = np.asarray(state, dtype=float).reshape(1, -1)
        value = self.field(x)[0]
        for columns, given in ((self.inputs, action), (self.disturbances, disturbance)):
            if given is not None and columns:
                u = np.asarray(given, dtype=float).reshape(-1)
                value = value + sum(g(x)[0] * u_j for g, u_j in zip(columns, u, strict=True))
        return value

    def step(
        self,
        state: np.ndarray,
        action: np.ndarray | None,
        dt: float,
        substeps: int = 4,
        disturbance: np.ndarray | None = None,
    ) -> np.ndarray:
        """The state after ``dt`` seconds with ``action`` (and ``disturbance``) held, by
        ``substeps`` RK4 steps."""
        h = dt / substeps
        x = np.asarray(state, dtype=float)
        for _ in range(substeps):
            k1 = self.rate(x, action, disturbance)
            k2 = self.rate(x + 0.5 * h * k1, action, disturbance)
            k3 = self.rate(x + 0.5 * h * k2, action, disturbance)
            k4 = self.rate(x + h * k3, action, disturbance)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    @cached_property
    def polynomial_field(self) -> tuple[Polynomial, ...] | None:
        """``f`` as one polynomial per coordinate, or None where it is not polynomial."""
        return self.field.polynomials()
