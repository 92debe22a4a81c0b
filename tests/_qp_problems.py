"""Random QP instances and an independent reference solve (Clarabel through cvxpy)."""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from hypothesis import strategies as st


@dataclass
class Problem:
    """``min (u - u_nom)^T H (u - u_nom)`` s.t. ``A u <= b``, ``lower <= u <= upper``."""

    H: np.ndarray
    u_nom: np.ndarray
    A: np.ndarray
    b: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def random_problem(seed: int, m: int, k: int, feasible: bool = True, bounded: bool = True):
    """A well-conditioned random instance; feasible ones contain a strictly interior point."""
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.normal(size=(m, m)))[0]
    H = Q @ np.diag(rng.uniform(0.2, 5.0, m)) @ Q.T
    H = 0.5 * (H + H.T)
    if bounded:
        half = rng.uniform(0.5, 3.0, m)
        centre = rng.uniform(-1.0, 1.0, m)
        lower, upper = centre - half, centre + half
        # some bounds absent
        lower[rng.random(m) < 0.2] = -np.inf
        upper[rng.random(m) < 0.2] = np.inf
    else:
        lower, upper = np.full(m, -np.inf), np.full(m, np.inf)
    inner_lo = np.where(np.isfinite(lower), lower, -2.0)
    inner_hi = np.where(np.isfinite(upper), upper, 2.0)
    interior = inner_lo + (inner_hi - inner_lo) * rng.uniform(0.2, 0.8, m)
    A = rng.normal(size=(k, m))
    b = A @ interior + rng.uniform(0.05, 1.0, k)
    if not feasible and k >= 1:
        # a row that contradicts row 0 by a clear margin
        A = np.vstack([A, -A[0]])
        b = np.concatenate([b, [-b[0] - rng.uniform(0.1, 1.0)]])
    u_nom = interior + rng.normal(scale=rng.uniform(0.5, 3.0), size=m)
    return Problem(H, u_nom, A, b, lower, upper)


problem_shapes = st.tuples(st.integers(0, 2**32 - 1), st.integers(1, 4), st.integers(0, 10))


def reference_solve(p: Problem, soft: tuple[float, float] | None = None) -> np.ndarray | None:
    """The minimiser from Clarabel at tight tolerances, or None when it reports infeasible.

    An interior-point answer is accurate in the objective but can be off by ~1e-6 in u along a
    nearly flat direction, so in hard mode it is polished as OSQP does: the rows and bounds that
    Clarabel reports active (positive dual) are solved as equalities of the KKT system, and the
    polished point is kept when it is primal feasible with non-negative multipliers.
    """
    m, k = p.H.shape[0], p.A.shape[0]
    u = cp.Variable(m)
    cost = cp.quad_form(u - p.u_nom, cp.psd_wrap(p.H))
    constraints = []
    if soft is None:
        if k:
            constraints.append(p.A @ u <= p.b)
    else:
        s = cp.Variable(k, nonneg=True)
        cost = cost + soft[0] * cp.sum(s) + soft[1] * cp.sum_squares(s)
        constraints.append(p.A @ u - s <= p.b)
    fin_lo, fin_hi = np.isfinite(p.lower), np.isfinite(p.upper)
    if fin_lo.any():
        constraints.append(u[fin_lo] >= p.lower[fin_lo])
    if fin_hi.any():
        constraints.append(u[fin_hi] <= p.upper[fin_hi])
    problem = cp.Problem(cp.Minimize(cost), constraints)
    tight = dict(tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11, max_iter=400)
    # Clarabel 0.11 was seen to cycle to its iteration limit on a 1-D instance whose nominal
    # input is feasible; shorter steps, or no equilibration, let it converge
    for extra in ({}, {"max_step_fraction": 0.9}, {"equilibrate_enable": False}):
        try:
            problem.solve(solver=cp.CLARABEL, **tight, **extra)
        except cp.error.SolverError:
            continue
        if problem.status in (cp.OPTIMAL, cp.INFEASIBLE):
            break
    if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return None
    assert problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE), problem.status
    u_ipm = np.asarray(u.value)
    if soft is not None:
        return u_ipm
    return _polished(p, u_ipm)


def _polished(p: Problem, u_ipm: np.ndarray) -> np.ndarray:
    m = p.H.shape[0]
    eye = np.eye(m)
    G = np.vstack([p.A, eye[np.isfinite(p.upper)], -eye[np.isfinite(p.lower)]])
    h = np.concatenate([p.b, p.upper[np.isfinite(p.upper)], -p.lower[np.isfinite(p.lower)]])
    active = np.flatnonzero(h - G @ u_ipm < 1e-6)
    if active.size > m:
        return u_ipm
    C = G[active]
    kkt = np.block([[2 * p.H, C.T], [C, np.zeros((active.size, active.size))]])
    rhs = np.concatenate([2 * p.H @ p.u_nom, h[active]])
    try:
        solution = np.linalg.solve(kkt, rhs)
    except np.linalg.LinAlgError:
        return u_ipm
    u_kkt, multipliers = solution[:m], solution[m:]
    if (multipliers >= -1e-9).all() and (G @ u_kkt <= h + 1e-9).all():
        return u_kkt
    return u_ipm


def assert_optimal(p: Problem, u: np.ndarray, reference: np.ndarray, tol: float = 1e-7) -> None:
    """``u`` is the minimiser: feasible, its cost no worse than the reference's, and a KKT
    certificate exists (non-negative multipliers on the active constraints, found by NNLS, make
    the gradient vanish). For a strictly convex QP that is optimality, exactly."""
    from scipy.optimize import nnls

    eye = np.eye(u.size)
    up, lo = np.isfinite(p.upper), np.isfinite(p.lower)
    G = np.vstack([p.A, eye[up], -eye[lo]])
    h = np.concatenate([p.b, p.upper[up], -p.lower[lo]])
    assert (G @ u <= h + tol * np.maximum(1.0, np.abs(h))).all(), "infeasible"

    def cost(v: np.ndarray) -> float:
        return float((v - p.u_nom) @ p.H @ (v - p.u_nom))

    assert cost(u) <= cost(reference) + tol * max(1.0, cost(reference)), "costlier than reference"
    gradient = 2 * p.H @ (u - p.u_nom)
    active = np.flatnonzero(h - G @ u < 1e-7 * np.maximum(1.0, np.abs(h)))
    if active.size:
        _, residual = nnls(G[active].T, -gradient)
    else:
        residual = float(np.linalg.norm(gradient))
    assert residual <= 1e-6 * max(1.0, float(np.linalg.norm(gradient))), f"KKT residual {residual}"
