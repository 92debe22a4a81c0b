"""Closed-loop simulation of a control-affine system, with or without a safety filter."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .dynamics import ControlAffineSystem
from .safety_filter import SafetyFilter


@dataclass(frozen=True)
class Trajectory:
    """A sampled closed-loop run; step ``i`` spans ``[t[i], t[i] + dt)``.

    Attributes:
        t: ``(N,)`` step start times (s). states: ``(N + 1, n)``, the last one after the final step.
        nominal: ``(N, m)`` inputs the nominal controller asked for. applied: ``(N, m)`` inputs
            actually applied. barrier_values: ``(N + 1, k)`` every barrier's h at every state
            (empty ``k = 0`` without a filter). status: ``(N,)`` filter status per step
            (``"unfiltered"`` without a filter). fallback_used: ``(N,)`` whether the fallback
            (safety) controller acted because the filter gave no action (at the step's start, or
            at any integrator stage with ``hold="continuous"``).
    """

    t: np.ndarray
    states: np.ndarray
    nominal: np.ndarray
    applied: np.ndarray
    barrier_values: np.ndarray
    status: np.ndarray
    fallback_used: np.ndarray

    @property
    def min_barrier(self) -> float:
        """The lowest barrier value over the run (inf without barriers)."""
        return float(self.barrier_values.min()) if self.barrier_values.size else np.inf


def closed_loop(
    system: ControlAffineSystem,
    x0: np.ndarray,
    nominal: Callable[[np.ndarray], np.ndarray],
    dt: float,
    steps: int,
    safety_filter: SafetyFilter | None = None,
    fallback: Callable[[np.ndarray], np.ndarray] | None = None,
    monitor: SafetyFilter | None = None,
    hold: Literal["zoh", "continuous"] = "zoh",
) -> Trajectory:
    """Run ``steps`` RK4 steps of ``dt`` seconds from ``x0``.

    With ``safety_filter`` each nominal input is filtered; when the filter gives no action
    (infeasible or fault) ``fallback(x)`` acts, and without a fallback the run raises, since
    applying the nominal input would be unsafe. ``monitor`` (default: the filter) only supplies
    the barrier values that are recorded, so that an unfiltered run can be measured too.

    ``hold="zoh"`` applies each step's input for the whole step (a sampled controller: the
    continuous-time barrier condition then holds only at the samples, and h can dip by O(dt)
    between them). ``hold="continuous"`` evaluates the feedback at every RK4 stage, which
    approximates the continuous closed loop ``x' = f(x) + g(x) k(x)`` that CBF invariance is
    stated for; the recorded input is the one at the step's start.
    """
    monitor = monitor or safety_filter
    if hold not in ("zoh", "continuous"):
        raise ValueError(f"hold must be 'zoh' or 'continuous', got {hold!r}")

    def feedback(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, str, bool]:
        u_nom = np.asarray(nominal(x), dtype=float)
        if safety_filter is None:
            return u_nom, u_nom, "unfiltered", False
        result = safety_filter.filter(x, u_nom)
        if result.ok:
            return u_nom, result.action, result.status.value, False
        if fallback is None:
            raise RuntimeError(f"the filter gave no action ({result.message}) and no fallback")
        return u_nom, np.asarray(fallback(x), dtype=float), result.status.value, True

    stage_fell_back = [False]

    def closed_loop_rhs(x: np.ndarray) -> np.ndarray:
        _, u, _, fell_back = feedback(x)
        stage_fell_back[0] |= fell_back
        return system.xdot(x, u)

    x = np.asarray(x0, dtype=float)
    states, nominals, applied, values, status, used = [x], [], [], [], [], []
    for _ in range(steps):
        u_nom, u, label, fell_back = feedback(x)
        if monitor is not None:
            values.append(monitor.rows(x)[2])
        nominals.append(u_nom)
        applied.append(u)
        status.append(label)
        used.append(fell_back)
        if hold == "zoh":
            x = system.step(x, u, dt)
        else:
            stage_fell_back[0] = False
            k1 = system.xdot(x, u)
            k2 = closed_loop_rhs(x + 0.5 * dt * k1)
            k3 = closed_loop_rhs(x + 0.5 * dt * k2)
            k4 = closed_loop_rhs(x + dt * k3)
            x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            used[-1] |= stage_fell_back[0]
        states.append(x)
    if monitor is not None:
        values.append(monitor.rows(x)[2])
    k = len(monitor.barriers) if monitor is not None else 0
    return Trajectory(
        t=np.arange(steps) * dt,
        states=np.array(states),
        nominal=np.array(nominals).reshape(steps, system.m),
        applied=np.array(applied).reshape(steps, system.m),
        barrier_values=np.array(values).reshape(-1, k) if k else np.zeros((0, 0)),
        status=np.array(status),
        fallback_used=np.array(used),
    )
