"""A certified learned barrier as a shield monitor, and the safety controller it implies.

The barrier ``B`` (``B >= 0`` safe) comes from a certificate (:mod:`verifiers.certify.certificate`)
of a control-affine problem ``x' = f(x) + sum_j g_j(x) u_j`` with inputs in a box. Continuous
actions get the CBF row of the certified condition, from the barrier's gradient (the chain rule
through the network, equal to torch's autograd and needing no torch at run time):

    grad B . f + alpha B + (grad B . g) u >= 0,   the row  a u <= b  with
    a = -(grad B . g_j)_j,  b = grad B . f + alpha B   (units of B per second);

discrete actions get the discrete-time check ``B(x+) - (1 - gamma) B(x) >= 0`` on the state
each candidate leads to, predicted by the problem's own dynamics over one step. The safety
controller is the certificate's best input in closed form: each input at the end of its
interval where ``grad B . g_j`` says it raises ``B`` fastest.

What the certificate covers: the continuous-time condition on the problem's domain. An action
held for a sampling period, and the one-step discrete check, are not proven by it (nothing is
proven between samples); and the guarantee ends where the state leaves the domain, unless the
certificate's ``inside_domain`` condition is proven (then ``{B >= 0}`` lies inside it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from verifiers import DiscreteTimeBarrier
from verifiers.certify.bounds.barrier_models import BoundedBarrier
from verifiers.certify.check import check_certificate
from verifiers.certify.problems.problem import BarrierProblem

from .monitors import DiscreteBarrierMonitor


def load_certified_barrier(
    certificate: dict[str, Any],
    allow_validated: bool = False,
    problem: BarrierProblem | None = None,
    require_invariant: bool = False,
) -> tuple[BarrierProblem, BoundedBarrier, float]:
    """``(problem, barrier, alpha)`` of a certificate, re-proven on load
    (:func:`verifiers.certify.check.check_certificate`: strict types, the proof redone).

    Args:
        problem: the problem the environment poses; a certificate of another problem is refused.
        allow_validated: accept a barrier that sampling only validated.
        require_invariant: refuse a certificate that does not prove ``{B >= 0}`` inside the
            domain.

    Raises :class:`~verifiers.certify.check.CertificateError` (a ``ValueError``) naming what
    failed, a problem without inputs (nothing to shield) included."""
    checked = check_certificate(certificate, problem, allow_validated, require_invariant,
                                controlled=True)  # fmt: skip
    return checked.problem, checked.barrier, checked.alpha


def _input_columns(problem: BarrierProblem, state: np.ndarray) -> np.ndarray:
    """``g(x)`` as ``(n, m)``."""
    x = state.reshape(1, -1)
    return np.stack([g(x)[0] for g in problem.inputs], axis=1)


class LearnedBarrierMonitor:
    """A learned barrier for continuous actions: two constraints, ``name`` the certified CBF
    condition (module docstring, units of ``B`` per second) and ``name_value`` the margin
    ``B(x)`` itself (a row ``0 u <= B(x)``: it never binds inside the certified set, and outside
    it no action passes, so the safety controller drives)."""

    def __init__(
        self,
        problem: BarrierProblem,
        barrier: BoundedBarrier,
        alpha: float,
        name: str = "learned_barrier",
    ) -> None:
        if problem.input_box is None:
            raise ValueError("a learned barrier monitor needs a problem with inputs")
        if barrier.n_inputs != problem.dim or not alpha >= 0:
            raise ValueError(
                f"need a barrier of the problem's {problem.dim} states and alpha >= 0 (1/s), "
                f"got {barrier.n_inputs} states, alpha {alpha}"
            )
        self.problem, self.barrier, self.alpha = problem, barrier, float(alpha)
        self.names = (name, f"{name}_value")

    def rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A (2, m), b (2,))``: the margins ``b - A u`` of the CBF condition and of
        ``B(x)``."""
        x = np.asarray(state, dtype=float).reshape(1, -1)
        gradient = self.barrier.gradient(x)[0]
        drift = float(gradient @ self.problem.field(x)[0])
        along = gradient @ _input_columns(self.problem, x[0])
        value = float(self.barrier(x)[0])
        rows = np.vstack([-along, np.zeros_like(along)])
        return rows, np.array([drift + self.alpha * value, value])

    def margins(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """``b - A u`` for the action ``u``."""
        A, b = self.rows(state)
        return b - A @ np.asarray(action, dtype=float).reshape(-1)


def best_input_controller(
    problem: BarrierProblem, barrier: BoundedBarrier
) -> Callable[[np.ndarray], np.ndarray]:
    """The safety controller ``x -> u``: each input at the end of its box that raises ``B``
    (the closed-form maximiser of ``grad B . g u``), the middle where ``grad B . g_j = 0``."""
    if problem.input_box is None:
        raise ValueError("a best-input controller needs a problem with inputs")
    low, high = problem.input_box.low, problem.input_box.high

    def control(state: np.ndarray) -> np.ndarray:
        x = np.asarray(state, dtype=float).reshape(1, -1)
        along = barrier.gradient(x)[0] @ _input_columns(problem, x[0])
        if not np.isfinite(along).all():  # the shield records the fault; its fallback acts
            raise ValueError(f"the barrier's gradient is not finite at {x[0]}")
        return np.where(along > 0, high, np.where(along < 0, low, 0.5 * (low + high)))

    return control


def discrete_learned_monitor(
    problem: BarrierProblem,
    barrier: BoundedBarrier,
    inputs: np.ndarray,
    dt: float,
    gamma: float = 0.5,
    name: str = "learned_barrier",
) -> DiscreteBarrierMonitor:
    """The discrete-time check for discrete actions: candidate ``k`` holds the input
    ``inputs[k]`` for ``dt`` s (RK4 on the problem's dynamics); constraints ``name``
    (``B(x+) - (1 - gamma) B(x)``) and ``name_value`` (the margin ``B(x+)`` itself)."""
    inputs = np.asarray(inputs, dtype=float).reshape(len(inputs), -1)
    box = problem.input_box
    if box is None or inputs.shape[1] != box.dim or not box.contains(inputs).all() or dt <= 0:
        raise ValueError("the discrete inputs must be rows of the problem's inputs inside its "
                         "input_box, and dt > 0 s")  # fmt: skip

    def predict(state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        chosen = inputs[np.asarray(candidates, dtype=int).reshape(-1)]
        return np.stack([problem.step(state, u, dt) for u in chosen])

    def value(x: np.ndarray) -> np.ndarray | float:  # one state (a float) or a batch
        values = barrier(np.atleast_2d(x))
        return values if np.ndim(x) == 2 else float(values[0])

    check = DiscreteTimeBarrier(value, gamma, name=name, vectorised=True)
    after = DiscreteTimeBarrier(value, 1.0, name=f"{name}_value", vectorised=True)  # B(x+)
    return DiscreteBarrierMonitor([check, after], predict)


def certificate_summary(certificate: dict[str, Any]) -> dict[str, Any]:
    """What a run's report shows of a certificate: problem, method, soundness, rate, margin,
    the verifier's work and the re-check."""
    conditions = certificate.get("conditions", {})
    return {
        "problem": certificate["problem"]["name"],
        "method": certificate["method"],
        "certified": certificate["certified"],
        "validated": certificate.get("validated", False),
        "alpha": certificate.get("alpha"),
        "epsilon": certificate.get("epsilon"),
        "conditions": {
            n: c.get("status", "proven" if c.get("proven") else "not proven")
            for n, c in conditions.items()
        },
        "boxes": sum(c.get("boxes_examined", 0) for c in conditions.values()),
        "recheck": certificate.get("recheck"),
        "seconds": certificate.get("timings", {}).get("total_seconds"),
    }
