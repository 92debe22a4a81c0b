"""A system, its barriers and a CBF-QP: from a state and a nominal input to a safe input."""

from __future__ import annotations

import time
from collections.abc import Sequence

import casadi as ca
import numpy as np

from verifiers.qp import CBFQPFilter, FilterConfig, FilterResult, FilterStatus
from verifiers.qp.batch import BatchCBFQPFilter, BatchFilterResult

from .barriers import HighOrderCBF
from .dynamics import ControlAffineSystem
from .fast_eval import compile_sx


class SafetyFilter:
    """Filters a nominal input through every barrier of a system (one row per barrier).

    Symbolic barriers are evaluated by one compiled casadi function per step. ``config`` defaults
    to unit weight, no bounds and hard mode; its ``n_inputs`` must equal the system's.
    """

    def __init__(
        self,
        system: ControlAffineSystem,
        barriers: Sequence[HighOrderCBF],
        config: FilterConfig | None = None,
    ) -> None:
        if not barriers:
            raise ValueError("give at least one barrier")
        config = config or FilterConfig(n_inputs=system.m)
        if config.n_inputs != system.m:
            raise ValueError(f"config.n_inputs is {config.n_inputs}, the system has {system.m}")
        for barrier in barriers:
            if barrier.system is not system:
                raise ValueError(f"barrier {barrier.name!r} was built for another system")
        self.system = system
        self.barriers = tuple(barriers)
        self.names = tuple(b.name for b in barriers)
        self.qp = CBFQPFilter(config)
        self._batch: BatchCBFQPFilter | None = None
        self._stacked = None
        if all(getattr(b, "row_outputs", None) for b in barriers):
            h = ca.vertcat(*[b.row_outputs[0] for b in barriers])
            a = ca.horzcat(*[b.row_outputs[1] for b in barriers]).T
            rhs = ca.vertcat(*[b.row_outputs[2] for b in barriers])
            self._stacked = compile_sx(ca.Function("barrier_rows", [system.symbol], [h, a, rhs]))
            # the rows alone, A transposed so that its column-major values are A row by row
            self._rows_only = compile_sx(ca.Function("rows", [system.symbol], [a.T, rhs]))

    def rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A (k, m), b (k,), h (k,))`` at state x, one row per barrier."""
        if self._stacked is not None:
            h, A, b = self._stacked(x)
            return A, b.reshape(-1), h.reshape(-1)
        rows = [barrier.row(x) for barrier in self.barriers]
        return (
            np.array([r[0] for r in rows]),
            np.array([r[1] for r in rows]),
            np.array([r[2] for r in rows]),
        )

    def constraint_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A (k, m), b (k,))`` at state x: :meth:`rows` without ``h``, faster per call."""
        if self._stacked is None:
            return self.rows(x)[:2]
        a, b = self._rows_only.flat(x)
        return np.array(a, dtype=float).reshape(len(self.barriers), self.system.m), np.array(
            b, dtype=float
        )

    def rows_batch(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows for B states at once: ``(A (B, k, m), b (B, k), h (B, k))`` from ``(B, n)``."""
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != self.system.n:
            raise ValueError(f"states must have shape (B, {self.system.n}), got {states.shape}")
        if self._stacked is not None:
            h, A, b = self._stacked.batch(states.T)  # (k, 1, B), (k, m, B), (k, 1, B)
            return A.transpose(2, 0, 1), b[:, 0, :].T, h[:, 0, :].T
        rows = [self.rows(x) for x in states]
        return tuple(np.array([r[i] for r in rows]) for i in range(3))

    def filter_batch(
        self, states: np.ndarray, u_nom: np.ndarray, fallback: np.ndarray
    ) -> BatchFilterResult:
        """Filter B states at once (vector environments): ``states`` ``(B, n)``, ``u_nom``
        ``(B, m)``; ``fallback`` ``(B, m)`` or ``(m,)`` is the safety controller's input for
        states whose QP is infeasible or whose numbers are bad. Hard mode only."""
        if self._batch is None:
            self._batch = BatchCBFQPFilter(self.qp.config)
        states = np.asarray(states, dtype=float)
        A, b, _ = self.rows_batch(states)
        bad = ~np.isfinite(states).all(axis=1)
        if bad.any():  # a state with NaN or inf is a fault, whatever rows it happens to give
            A[bad] = np.nan
        return self._batch.solve(u_nom, A, b, fallback)

    def filter(
        self,
        x: np.ndarray,
        u_nom: np.ndarray,
        extra_A: np.ndarray | None = None,
        extra_b: np.ndarray | None = None,
    ) -> FilterResult:
        """The safe input for state x: the QP over the barrier rows plus any extra rows.

        The result's ``barrier_values`` are ``h(x)`` per barrier; margins and slack cover the
        barrier rows first, then the extra rows. A state with NaN or inf gives a FAULT result.
        """
        start = time.perf_counter()
        x = np.asarray(x, dtype=float)
        if x.shape != (self.system.n,):
            raise ValueError(f"x must have shape ({self.system.n},), got {x.shape}")
        if not np.isfinite(x).all():
            return FilterResult.failure(
                FilterStatus.FAULT, "the state contains NaN or inf", time.perf_counter() - start
            )
        A, b, h = self.rows(x)
        if extra_A is not None:
            A = np.vstack([A, np.asarray(extra_A, dtype=float)])
            b = np.concatenate([b, np.asarray(extra_b, dtype=float)])
        result = self.qp.solve(u_nom, A, b)
        return result.with_barrier_values(h, time.perf_counter() - start)
