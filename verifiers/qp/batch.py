"""Batched CBF-QP filtering: many states at once, vectorised over the batch with numpy.

For small problems (few inputs, few rows) the exact solution is found by enumerating active sets:
in the metric of ``H`` (``H = L L^T``, ``w = L^T (u - u_nom)``) the QP is the projection of the
origin onto the polyhedron ``{w : M w <= r}``. For each candidate active set ``S`` of at most ``m``
linearly independent rows the KKT system gives ``w = -M_S^T lam`` with
``lam = -(M_S M_S^T)^{-1} r_S``; the candidate is the optimum when ``lam >= 0`` and every row holds.
The optimum of a strictly convex QP is unique and always has such an active set, so a state with
no valid candidate is infeasible. Candidates are tried by increasing size and only for the states
not yet solved, so a batch of mostly-safe states costs little more than one matrix product.

When the number of candidate sets exceeds ``max_active_sets`` the batch falls back to a loop of
single exact solves (DAQP).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from itertools import combinations
from math import comb

import numpy as np

from .config import FilterConfig
from .filter import CBFQPFilter
from .result import FilterStatus


@dataclass(frozen=True)
class BatchFilterResult:
    """Results for a batch of ``B`` states.

    Attributes:
        actions: ``(B, m)``; the filtered input where ``ok`` and the caller's ``fallback`` input
            (the safety controller's) elsewhere. Never NaN, never the nominal input of a failed
            state.
        ok: ``(B,)`` bool, whether the QP was solved for that state.
        status: ``(B,)`` string array of :class:`FilterStatus` values (compare with ``==``).
        margins: ``(B, k)``, ``b - A u`` for the returned actions.
        solve_time_s: wall time of the whole batch, seconds.
        method: ``"enumeration"`` or ``"loop"``.
    """

    actions: np.ndarray
    ok: np.ndarray
    status: np.ndarray
    margins: np.ndarray
    solve_time_s: float
    method: str


class BatchCBFQPFilter:
    """The hard-mode CBF-QP of :class:`FilterConfig`, solved for a batch of states at once."""

    def __init__(self, config: FilterConfig, max_active_sets: int = 2048) -> None:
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
        self._subsets: dict[tuple[int, int], np.ndarray] = {}

    def _candidate_count(self, K: int) -> int:
        return sum(comb(K, s) for s in range(1, min(self.m, K) + 1))

    def _subsets_of(self, K: int, size: int) -> np.ndarray:
        key = (K, size)
        if key not in self._subsets:
            self._subsets[key] = np.array(list(combinations(range(K), size)), dtype=np.intp)
        return self._subsets[key]

    def solve(
        self,
        u_nom: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        fallback: np.ndarray,
    ) -> BatchFilterResult:
        """Filter ``u_nom`` ``(B, m)`` through rows ``A`` ``(B, k, m)``, ``b`` ``(B, k)``.

        ``fallback`` ``(B, m)`` or ``(m,)`` is what a state gets when its QP is infeasible or its
        numbers are not finite: the safety controller's action.
        """
        start = time.perf_counter()
        u_nom, A, b = (np.asarray(v, dtype=float) for v in (u_nom, A, b))
        B, m = u_nom.shape[0], self.m
        if u_nom.shape != (B, m) or A.ndim != 3 or A.shape[0] != B or A.shape[2] != m:
            raise ValueError(
                f"expected u_nom (B, {m}) and A (B, k, {m}); got {u_nom.shape}, {A.shape}"
            )
        if b.shape != A.shape[:2]:
            raise ValueError(f"b must have shape {A.shape[:2]}, got {b.shape}")
        fallback = np.broadcast_to(np.asarray(fallback, dtype=float), (B, m))
        finite = (
            np.isfinite(u_nom).all(axis=1)
            & np.isfinite(A).all(axis=(1, 2))
            & ~np.isnan(b).any(axis=1)
        )
        A_given, b_given = A, b
        if not finite.all():  # states with bad numbers are solved as zeros, then given the fallback
            u_nom = np.where(finite[:, None], u_nom, 0.0)
            A = np.where(finite[:, None, None], A, 0.0)
            b = np.where(finite[:, None], b, 0.0)
        G = np.concatenate([A, np.broadcast_to(self._box_G, (B, *self._box_G.shape))], axis=1)
        h = np.concatenate([b, np.broadcast_to(self._box_h, (B, self._box_h.size))], axis=1)
        if self._candidate_count(G.shape[1]) <= self.max_active_sets:
            u, solved = self._enumerate(u_nom, G, h, finite)
            method = "enumeration"
        else:
            u, solved = self._loop(u_nom, A, b, finite)
            method = "loop"
        u = np.clip(u, self.config.lower_bounds, self.config.upper_bounds)
        margins = b - np.einsum("bkm,bm->bk", A, u)
        tolerance = self.config.feasibility_tolerance * np.maximum(1.0, np.abs(b))
        ok = solved & finite & (margins >= -tolerance).all(axis=1)
        status = np.where(ok, FilterStatus.OPTIMAL.value, FilterStatus.INFEASIBLE.value)
        status[~finite] = FilterStatus.FAULT.value
        actions = np.where(ok[:, None], u, fallback)
        with np.errstate(invalid="ignore"):
            margins = b_given - np.einsum("bkm,bm->bk", A_given, actions)
        return BatchFilterResult(actions, ok, status, margins, time.perf_counter() - start, method)

    def _stage_rows(self, stage: int, K: int, p: np.ndarray) -> np.ndarray | None:
        """Candidate active sets of one stage, ``(S, size, T)`` or ``(S, size, 1)``.

        None past the last stage.

        Stage 0 is each state's most violated row ``p`` alone, stage 1 the pairs ``(p, j)``, stage
        ``n >= 2`` every set of ``n`` rows (``n <= m``).
        """
        if stage == 0:
            return p[None, None, :]
        if stage == 1:
            if self.m < 2 or K < 2:
                return None
            others = np.broadcast_to(np.arange(K)[:, None], (K, p.size))
            return np.stack([np.broadcast_to(p, (K, p.size)), others], axis=1)
        if stage > min(self.m, K):
            return None
        return self._subsets_of(K, stage)[:, :, None]

    def _enumerate(
        self, u_nom: np.ndarray, G: np.ndarray, h: np.ndarray, finite: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Active-set enumeration, arrays laid out with the batch axis last (contiguous).

        Each state's most violated row ``p`` (largest distance from the unconstrained optimum to
        its half-space) is tried first: a single active row must be ``p``, since its projection is
        at distance ``d_p`` and every feasible point is at least ``d_j`` away for every row ``j``.
        Pairs containing ``p`` come next, then every set of each size for the states left over.
        """
        B, K, m = G.shape
        r = (h - (G @ u_nom[:, :, None])[..., 0]).T  # (K, B)
        tol = self.config.feasibility_tolerance * np.maximum(1.0, np.abs(h.T))
        tol[~np.isfinite(tol)] = 0.0
        bound = r + tol
        w = np.zeros((m, B))
        solved = (bound >= 0).all(axis=0)
        todo = np.flatnonzero(~solved & finite)
        if todo.size == 0:
            return u_nom, solved
        Gt = G[todo].transpose(1, 2, 0)  # (K, m, T)
        L = self._L_inv_T
        M = np.stack([sum(Gt[:, j] * L[j, i] for j in range(m)) for i in range(m)], axis=1)
        Q = sum(M[:, None, i] * M[None, :, i] for i in range(m))  # row Gram matrix, (K, K, T)
        rt, bt = r[:, todo], bound[:, todo]
        diag = np.sqrt(np.maximum(Q[np.arange(K), np.arange(K)], 1e-300))
        p = np.argmax(-rt / diag, axis=0)
        stage = 0
        while (rows_of := self._stage_rows(stage, K, p)) is not None:
            stage += 1
            lam, regular, values = _candidates(Q, rt, rows_of)
            valid = regular & (lam >= -1e-12).all(axis=1) & (values <= bt[None]).all(axis=1)
            found = valid.any(axis=0)
            hit = np.flatnonzero(found)
            pick = np.argmax(valid[:, hit], axis=0)
            chosen = np.broadcast_to(rows_of, (*rows_of.shape[:2], todo.size))[pick, :, hit]
            lam_hit = lam[pick, :, hit]  # (F, size)
            w[:, todo[hit]] = -sum(
                lam_hit[:, s] * M[chosen[:, s], :, hit].T for s in range(chosen.shape[1])
            )
            solved[todo[hit]] = True
            keep = ~found
            if not keep.any():
                break
            todo, M, Q, rt, bt, p = (
                todo[keep],
                M[..., keep],
                Q[..., keep],
                rt[:, keep],
                bt[:, keep],
                p[keep],
            )
        return u_nom + (self._L_inv_T @ w).T, solved

    def _loop(
        self, u_nom: np.ndarray, A: np.ndarray, b: np.ndarray, finite: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        u = np.zeros_like(u_nom)
        solved = np.zeros(u_nom.shape[0], dtype=bool)
        for i in np.flatnonzero(finite):
            result = self._single.solve(u_nom[i], A[i], b[i])
            if result.ok:
                u[i], solved[i] = result.action, True
        return u, solved


def _candidates(
    Q: np.ndarray, r: np.ndarray, rows_of: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """KKT multipliers and row values of candidate active sets.

    ``Q`` ``(K, K, T)`` is the Gram matrix of the rows (in the metric of H), ``r`` ``(K, T)`` the
    right-hand sides at the unconstrained optimum, ``rows_of`` ``(S, size, T)`` or ``(S, size, 1)``
    the sets. For a set ``S`` the multipliers are ``lam = -(Q_SS)^{-1} r_S`` and the candidate's row
    values ``M w = -Q[:, S] lam``. Returns ``lam`` ``(S, size, T)``, a mask ``(S, T)`` of sets with
    linearly independent rows and finite right-hand sides, and the values ``(S, K, T)``.
    """
    _, size, width = rows_of.shape
    T = Q.shape[2]
    cols = np.arange(T) if width > 1 else slice(None)
    rows = [rows_of[:, a] if width > 1 else rows_of[:, a, 0] for a in range(size)]

    def entry(a: int, b: int) -> np.ndarray:  # (S, T)
        return Q[rows[a], rows[b], cols] if width > 1 else Q[rows[a], rows[b]]

    def row_block(a: int) -> np.ndarray:  # (S, K, T)
        return Q[rows[a], :, cols].transpose(0, 2, 1) if width > 1 else Q[rows[a]]

    def rhs(a: int) -> np.ndarray:  # (S, T)
        return r[rows[a], cols] if width > 1 else r[rows[a]]

    rS = np.stack([rhs(a) for a in range(size)], axis=1)  # (S, size, T)
    finite = np.isfinite(rS).all(axis=1)
    rS = np.where(finite[:, None], rS, 0.0)
    if size == 1:
        q = entry(0, 0)
        regular = (q > 1e-12) & finite
        lam = (-rS[:, 0] / np.where(regular, q, 1.0))[:, None]
    elif size == 2:
        a, c, d = entry(0, 0), entry(0, 1), entry(1, 1)
        det = a * d - c * c
        regular = (det > 1e-10 * a * d) & finite
        inv_det = 1.0 / np.where(regular, det, 1.0)
        ri, rj = rS[:, 0], rS[:, 1]
        lam = np.stack([(c * rj - d * ri) * inv_det, (c * ri - a * rj) * inv_det], axis=1)
    else:
        gram = np.stack([np.stack([entry(a, b) for b in range(size)], -1) for a in range(size)], -2)
        gram = np.moveaxis(gram, 1, 1)  # (S, T, size, size)
        sign, logdet = np.linalg.slogdet(gram)
        log_diag = np.log(np.einsum("stii->sti", gram).clip(1e-300)).sum(axis=2)
        regular = (sign > 0) & (logdet - log_diag > np.log(1e-10)) & finite
        gram = np.where(regular[..., None, None], gram, np.eye(size))
        lam = -np.linalg.solve(gram, np.moveaxis(rS, 1, -1)[..., None])[..., 0]  # (S, T, size)
        lam = np.moveaxis(lam, -1, 1)
    values = -lam[:, 0, None, :] * row_block(0)
    for a in range(1, size):
        values -= lam[:, a, None, :] * row_block(a)
    return lam, regular, values
