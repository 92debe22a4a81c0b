"""Batched CBF-QP filtering: many states at once, vectorised over the batch.

numpy batches go through the compiled kernel (:mod:`verifiers.qp.kernel`) state by state in C
where it was built. Otherwise, and for torch tensors (CPU or GPU), the vectorised active-set
enumeration below runs; its code is written once against the array API (``array_api_compat``),
and results come back in the library the inputs came in.

For small problems (few inputs, few rows) the exact solution is found by enumerating active sets:
in the metric of ``H`` (``H = L L^T``, ``w = L^T (u - u_nom)``) the QP is the projection of the
origin onto the polyhedron ``{w : M w <= r}``. For each candidate active set ``S`` of at most ``m``
linearly independent rows the KKT system gives ``w = -M_S^T lam`` with
``lam = -(M_S M_S^T)^{-1} r_S``; the candidate is the optimum when ``lam >= 0`` and every row holds.
The optimum of a strictly convex QP is unique and always has such an active set, so a state with
no valid candidate is infeasible; that verdict is confirmed by an exact single solve (DAQP), since
rounding on nearly degenerate pairs can push the right candidate past the tolerance. Candidates
are tried by increasing size and only for the states not yet solved, so a batch of mostly-safe
states costs little more than one matrix product.

When the number of candidate sets exceeds ``max_active_sets`` the batch falls back to a loop of
single exact solves (DAQP).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from itertools import combinations
from math import comb
from typing import Any

import numpy as np
from array_api_compat import array_namespace, device, is_numpy_namespace, to_device

from .config import FilterConfig
from .filter import CBFQPFilter
from .kernel import (
    KERNEL_INFEASIBLE,
    KERNEL_NONFINITE,
    KERNEL_NUMERICAL,
    KERNEL_TOO_LARGE,
    filter_hard_batch_function,
)
from .result import FilterStatus

_ACTIVE_SET_TOL = 1e-12
_ROUNDING = 64 * float(np.finfo(float).eps)


@dataclass(frozen=True)
class BatchFilterResult:
    """Results for a batch of ``B`` states (arrays of the inputs' library: numpy or torch).

    Attributes:
        actions: ``(B, m)``; the filtered input where ``ok`` and the caller's ``fallback`` input
            (the safety controller's) elsewhere. Never NaN, never the nominal input of a failed
            state.
        ok: ``(B,)`` bool, whether the QP was solved for that state.
        status: ``(B,)`` numpy string array of :class:`FilterStatus` values (compare with ``==``).
        margins: ``(B, k)``, ``b - A u`` for the returned actions.
        solve_time_s: wall time of the whole batch, seconds.
        method: ``"kernel"``, ``"enumeration"`` or ``"loop"``.
    """

    actions: Any
    ok: Any
    status: np.ndarray
    margins: Any
    solve_time_s: float
    method: str


class BatchCBFQPFilter:
    """The hard-mode CBF-QP of :class:`FilterConfig`, solved for a batch of states at once."""

    def __init__(
        self, config: FilterConfig, max_active_sets: int = 2048, use_kernel: bool = True
    ) -> None:
        if config.mode != "hard":
            raise ValueError(
                "batched filtering supports mode='hard' only; use CBFQPFilter per state for soft"
            )
        self.config = config
        self.m = config.n_inputs
        self.max_active_sets = max_active_sets
        self._L_inv_T = np.linalg.inv(np.linalg.cholesky(config.H)).T
        lb, ub = config.lower_bounds, config.upper_bounds
        eye = np.eye(self.m)
        self._box_G = np.vstack([eye[np.isfinite(ub)], -eye[np.isfinite(lb)]])
        self._box_h = np.concatenate([ub[np.isfinite(ub)], -lb[np.isfinite(lb)]])
        self._single = CBFQPFilter(config)
        self._daqp = CBFQPFilter(replace(config, backend="daqp"))
        self._subsets: dict[tuple[int, int], np.ndarray] = {}
        self._kernel = filter_hard_batch_function() if use_kernel else None
        self._R = np.ascontiguousarray(self._L_inv_T)
        self._lb = np.ascontiguousarray(config.lower_bounds)
        self._ub = np.ascontiguousarray(config.upper_bounds)

    def _solve_with_kernel(self, start, u_nom, A, b, fallback, finite) -> BatchFilterResult:
        """Every state through the compiled kernel; DAQP answers what it cannot, and confirms
        every infeasible verdict."""
        B, k = A.shape[0], A.shape[1]
        u = np.empty_like(u_nom)
        margins = np.empty((B, k))
        codes = np.empty(B)
        self._kernel(
            self._R,
            self._lb,
            self._ub,
            np.ascontiguousarray(u_nom),
            np.ascontiguousarray(A),
            np.ascontiguousarray(b),
            u,
            margins,
            codes,
            self.config.feasibility_tolerance,
        )
        ok = codes >= 0
        status = np.where(ok, FilterStatus.OPTIMAL.value, FilterStatus.INFEASIBLE.value)
        status[codes == KERNEL_NONFINITE] = FilterStatus.FAULT.value
        unanswered = (codes == KERNEL_NUMERICAL) | (codes == KERNEL_TOO_LARGE)
        for i in np.flatnonzero(unanswered | (codes == KERNEL_INFEASIBLE)):  # DAQP confirms
            result = self._daqp.solve(u_nom[i], A[i], b[i])
            status[i] = result.status.value
            if result.ok:
                u[i], margins[i], ok[i] = result.action, result.margins, True
        status[~finite] = FilterStatus.FAULT.value
        actions = np.where(ok[:, None], u, fallback)
        if not ok.all():
            with np.errstate(invalid="ignore"):
                margins[~ok] = b[~ok] - (A[~ok] @ actions[~ok][:, :, None])[..., 0]
        return BatchFilterResult(
            actions, ok, status, margins, time.perf_counter() - start, "kernel"
        )

    def _candidate_count(self, K: int) -> int:
        return sum(comb(K, s) for s in range(1, min(self.m, K) + 1))

    def _subsets_of(self, K: int, size: int) -> np.ndarray:
        key = (K, size)
        if key not in self._subsets:
            self._subsets[key] = np.array(list(combinations(range(K), size)), dtype=np.int64)
        return self._subsets[key]

    def solve(self, u_nom: Any, A: Any, b: Any, fallback: Any) -> BatchFilterResult:
        """Filter ``u_nom`` ``(B, m)`` through rows ``A`` ``(B, k, m)``, ``b`` ``(B, k)``.

        ``fallback`` ``(B, m)`` or ``(m,)`` is what a state gets when its QP is infeasible or its
        numbers are not finite: the safety controller's action. numpy arrays or torch tensors.
        """
        start = time.perf_counter()
        xp = array_namespace(u_nom, A, b)
        where = device(u_nom)
        u_nom, A, b = (xp.asarray(v, dtype=xp.float64, device=where) for v in (u_nom, A, b))
        B, m = u_nom.shape[0], self.m
        if u_nom.shape != (B, m) or A.ndim != 3 or A.shape[0] != B or A.shape[2] != m:
            raise ValueError(
                f"expected u_nom (B, {m}) and A (B, k, {m}); got {u_nom.shape}, {A.shape}"
            )
        if b.shape != A.shape[:2]:
            raise ValueError(f"b must have shape {A.shape[:2]}, got {b.shape}")
        fallback = xp.broadcast_to(xp.asarray(fallback, dtype=xp.float64, device=where), (B, m))
        finite = (
            xp.all(xp.isfinite(u_nom), axis=1)
            & xp.all(xp.isfinite(xp.reshape(A, (B, -1))), axis=1)
            & ~xp.any(xp.isnan(b), axis=1)
        )
        if is_numpy_namespace(xp) and self._kernel is not None:
            return self._solve_with_kernel(start, u_nom, A, b, fallback, finite)
        A_given, b_given = A, b
        if not bool(xp.all(finite)):  # bad states are solved as zeros, then given the fallback
            u_nom = xp.where(finite[:, None], u_nom, 0.0)
            A = xp.where(finite[:, None, None], A, 0.0)
            b = xp.where(finite[:, None], b, 0.0)
        box_G = xp.asarray(self._box_G, dtype=xp.float64, device=where)
        box_h = xp.asarray(self._box_h, dtype=xp.float64, device=where)
        G = xp.concat([A, xp.broadcast_to(box_G, (B, *box_G.shape))], axis=1)
        h = xp.concat([b, xp.broadcast_to(box_h, (B, box_h.shape[0]))], axis=1)
        if self._candidate_count(G.shape[1]) <= self.max_active_sets:
            u, solved = self._enumerate(xp, u_nom, G, h, finite)
            method = "enumeration"
            doubtful = xp.nonzero(finite & ~solved)[0]
            if doubtful.shape[0]:  # confirm every "infeasible" by an exact single solve: near
                # degenerate pairs (large multipliers) can round past the enumeration's tolerance
                u_exact, solved_exact = self._loop(
                    xp, u_nom[doubtful], A[doubtful], b[doubtful], finite[doubtful]
                )
                u[doubtful] = xp.where(solved_exact[:, None], u_exact, u[doubtful])
                solved[doubtful] = solved_exact
        else:
            u, solved = self._loop(xp, u_nom, A, b, finite)
            method = "loop"
        lower = xp.asarray(self.config.lower_bounds, dtype=xp.float64, device=where)
        upper = xp.asarray(self.config.upper_bounds, dtype=xp.float64, device=where)
        u = xp.clip(u, lower, upper)
        margins = b - (A @ u[:, :, None])[..., 0]
        abs_b = xp.abs(b)
        tolerance = self.config.feasibility_tolerance * xp.where(abs_b > 1.0, abs_b, 1.0)
        ok = solved & finite & xp.all(margins >= -tolerance, axis=1)
        ok_host = np.asarray(to_device(ok, "cpu")) if not is_numpy_namespace(xp) else ok
        status = np.where(ok_host, FilterStatus.OPTIMAL.value, FilterStatus.INFEASIBLE.value)
        finite_host = np.asarray(to_device(finite, "cpu")) if not is_numpy_namespace(xp) else finite
        status[~finite_host] = FilterStatus.FAULT.value
        actions = xp.where(ok[:, None], u, fallback)
        with np.errstate(invalid="ignore"):
            margins = b_given - (A_given @ actions[:, :, None])[..., 0]
        return BatchFilterResult(actions, ok, status, margins, time.perf_counter() - start, method)

    def _stage_rows(self, xp, stage: int, K: int, p):
        """Candidate active sets of one stage, ``(S, size, T)`` or ``(S, size, 1)``.

        None past the last stage. Stage 0 is each state's most violated row ``p`` alone, stage 1
        the pairs ``(p, j)``, stage ``n >= 2`` every set of ``n`` rows (``n <= m``).
        """
        if stage == 0:
            return p[None, None, :]
        if stage == 1:
            if self.m < 2 or K < 2:
                return None
            T = p.shape[0]
            others = xp.broadcast_to(xp.arange(K, device=device(p))[:, None], (K, T))
            return xp.stack([xp.broadcast_to(p[None, :], (K, T)), others], axis=1)
        if stage > min(self.m, K):
            return None
        return xp.asarray(self._subsets_of(K, stage), device=device(p))[:, :, None]

    def _enumerate(self, xp, u_nom, G, h, finite):
        """Active-set enumeration, arrays laid out with the batch axis last (contiguous).

        Each state's most violated row ``p`` (largest distance from the unconstrained optimum to
        its half-space) is tried first: a single active row must be ``p``, since its projection is
        at distance ``d_p`` and every feasible point is at least ``d_j`` away for every row ``j``.
        Pairs containing ``p`` come next, then every set of each size for the states left over.
        """
        B, K, m = G.shape
        r = xp.permute_dims(h - (G @ u_nom[:, :, None])[..., 0], (1, 0))  # (K, B)
        abs_h = xp.abs(h)
        # rows count as violated beyond 1e-12 relative (plus rounding, below), far inside the
        # feasibility tolerance, so that the answer is the exact minimiser (as in the kernel)
        tol = _ACTIVE_SET_TOL * xp.where(abs_h > 1.0, abs_h, 1.0)
        tol = xp.permute_dims(xp.where(xp.isfinite(tol), tol, 0.0), (1, 0))
        bound = r + tol
        w = xp.zeros((m, B), dtype=xp.float64, device=device(G))
        solved = xp.all(bound >= 0, axis=0)
        todo = xp.nonzero(~solved & finite)[0]
        if todo.shape[0] == 0:
            return u_nom, solved
        Gt = xp.permute_dims(G[todo, ...], (1, 2, 0))  # (K, m, T)
        L = self._L_inv_T.tolist()
        M = xp.stack([sum(Gt[:, j] * L[j][i] for j in range(m)) for i in range(m)], axis=1)
        Q = sum(M[:, None, i] * M[None, :, i] for i in range(m))  # row Gram matrix, (K, K, T)
        rt, bt = r[:, todo], bound[:, todo]
        diagonal = Q[xp.arange(K), xp.arange(K)]
        p = xp.argmax(-rt / xp.sqrt(xp.where(diagonal > 1e-300, diagonal, 1e-300)), axis=0)
        stage = 0
        while (rows_of := self._stage_rows(xp, stage, K, p)) is not None:
            stage += 1
            lam, regular, values, w_norm = _candidates(xp, Q, rt, rows_of)
            row_norm = xp.sqrt(Q[xp.arange(K), xp.arange(K)])  # (K, T)
            rounding = _ROUNDING * (
                xp.abs(rt)[None, ...] + row_norm[None, ...] * w_norm[:, None, :]
            )
            valid = (
                regular
                & xp.all(lam >= -1e-12, axis=1)
                & xp.all(values <= bt[None, ...] + rounding, axis=1)
            )
            found = xp.any(valid, axis=0)
            hit = xp.nonzero(found)[0]
            pick = xp.argmax(xp.astype(valid[:, hit], xp.int8), axis=0)
            size = rows_of.shape[1]
            chosen = xp.broadcast_to(rows_of, (rows_of.shape[0], size, todo.shape[0]))
            chosen = chosen[pick, :, hit]  # (F, size): the chosen active rows
            lam_hit = lam[pick, :, hit]  # (F, size)
            w[:, todo[hit]] = -sum(
                lam_hit[:, s] * xp.permute_dims(M[chosen[:, s], :, hit], (1, 0))
                for s in range(size)
            )
            solved[todo[hit]] = True
            keep = ~found
            if not bool(xp.any(keep)):
                break
            todo, M, Q, p = todo[keep], M[..., keep], Q[..., keep], p[keep]
            rt, bt = rt[:, keep], bt[:, keep]
        L_inv_T = xp.asarray(self._L_inv_T, dtype=xp.float64, device=device(G))
        return u_nom + xp.permute_dims(L_inv_T @ w, (1, 0)), solved

    def _loop(self, xp, u_nom, A, b, finite):
        """One exact single-state solve per state (numpy); results converted back."""
        host = [np.asarray(to_device(v, "cpu")) for v in (u_nom, A, b, finite)]
        u = np.zeros_like(host[0])
        solved = np.zeros(host[0].shape[0], dtype=bool)
        for i in np.flatnonzero(host[3]):
            result = self._single.solve(host[0][i], host[1][i], host[2][i])
            if result.ok:
                u[i], solved[i] = result.action, True
        where = device(u_nom)
        return xp.asarray(u, device=where), xp.asarray(solved, device=where)


def _candidates(xp, Q, r, rows_of):
    """KKT multipliers and row values of candidate active sets.

    ``Q`` ``(K, K, T)`` is the Gram matrix of the rows (in the metric of H), ``r`` ``(K, T)`` the
    right-hand sides at the unconstrained optimum, ``rows_of`` ``(S, size, T)`` or ``(S, size, 1)``
    the sets. For a set ``S`` the multipliers are ``lam = -(Q_SS)^{-1} r_S`` and the candidate's row
    values ``M w = -Q[:, S] lam``. Returns ``lam`` ``(S, size, T)``, a mask ``(S, T)`` of sets with
    linearly independent rows and finite right-hand sides, the values ``(S, K, T)``, and each
    candidate's distance from the start ``|w| = sqrt(-lam . r_S)`` ``(S, T)``.
    """
    _, size, width = rows_of.shape
    T = Q.shape[2]
    per_state = width > 1
    cols = xp.arange(T, device=device(Q))
    rows = [rows_of[:, a] if per_state else rows_of[:, a, 0] for a in range(size)]

    def entry(a: int, b: int):  # (S, T)
        return Q[rows[a], rows[b], cols] if per_state else Q[rows[a], rows[b]]

    def row_block(a: int):  # (S, K, T)
        return xp.permute_dims(Q[rows[a], :, cols], (0, 2, 1)) if per_state else Q[rows[a]]

    def rhs(a: int):  # (S, T)
        return r[rows[a], cols] if per_state else r[rows[a]]

    rS = xp.stack([rhs(a) for a in range(size)], axis=1)  # (S, size, T)
    finite = xp.all(xp.isfinite(rS), axis=1)
    rS = xp.where(finite[:, None, :], rS, 0.0)
    if size == 1:
        q = entry(0, 0)
        regular = (q > 0.0) & finite
        lam = (-rS[:, 0] / xp.where(regular, q, 1.0))[:, None]
    elif size == 2:
        a, c, d = entry(0, 0), entry(0, 1), entry(1, 1)
        det = a * d - c * c
        regular = (det > 1e-10 * a * d) & finite
        inv_det = 1.0 / xp.where(regular, det, 1.0)
        ri, rj = rS[:, 0], rS[:, 1]
        lam = xp.stack([(c * rj - d * ri) * inv_det, (c * ri - a * rj) * inv_det], axis=1)
    else:
        gram = xp.stack(
            [xp.stack([entry(a, b) for b in range(size)], axis=-1) for a in range(size)], axis=-2
        )  # (S, T, size, size)
        sign, logdet = xp.linalg.slogdet(gram)
        log_diag = xp.sum(xp.log(xp.clip(xp.linalg.diagonal(gram), 1e-300, None)), axis=2)
        regular = (sign > 0) & (logdet - log_diag > float(np.log(1e-10))) & finite
        eye = xp.eye(size, dtype=xp.float64, device=device(Q))
        gram = xp.where(regular[..., None, None], gram, eye)
        rhs_t = xp.permute_dims(rS, (0, 2, 1))[..., None]  # (S, T, size, 1)
        lam = xp.permute_dims(-xp.linalg.solve(gram, rhs_t)[..., 0], (0, 2, 1))
    values = -lam[:, 0, None, :] * row_block(0)
    for a in range(1, size):
        values = values - lam[:, a, None, :] * row_block(a)
    w_squared = -xp.sum(lam * rS, axis=1)
    return lam, regular, values, xp.sqrt(xp.where(w_squared > 0.0, w_squared, 0.0))
