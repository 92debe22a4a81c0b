"""The witness that no barrier exists: a trajectory of an autonomous problem from its initial
set into its unsafe set, without leaving the domain.

Every barrier certificate (:mod:`verifiers.certify.sampling`'s conditions) forbids such a
trajectory: ``B >= epsilon`` at its start, ``B`` never reaches zero along it inside the domain,
and ``B <= -epsilon`` at its end. So when simulation finds one, no method can succeed, and a
failed certification can say why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import BarrierProblem


@dataclass(frozen=True)
class UnsafeTrajectory:
    """A trajectory from the initial set into the unsafe set (module docstring).

    Attributes:
        start: its initial state ``(n,)``.
        end: the first state found in the unsafe set ``(n,)``.
        time: the seconds from start to end.
    """

    start: np.ndarray
    end: np.ndarray
    time: float

    def describe(self) -> str:
        """One line for a person."""
        return (f"the trajectory from x = {np.round(self.start, 4).tolist()} reaches the unsafe "
                f"set at t = {self.time:.2f} s, x = {np.round(self.end, 4).tolist()}, without "
                "leaving the domain: no barrier exists for this problem")  # fmt: skip


def unsafe_trajectory(
    problem: BarrierProblem,
    starts: int = 256,
    horizon: float = 10.0,
    dt: float = 0.02,
    seed: int = 0,
) -> UnsafeTrajectory | None:
    """Simulate ``starts`` uniform initial states (RK4, step ``dt`` s, at most ``horizon`` s,
    each until it leaves the domain) and return the first trajectory that enters the unsafe set,
    or None. Only autonomous problems: with inputs, one bad trajectory proves nothing."""
    if problem.inputs or problem.disturbances:
        raise ValueError(f"problem {problem.name!r} has inputs or disturbances: an unsafe "
                         "trajectory of one input does not show that no barrier "
                         "exists")  # fmt: skip
    if not (starts >= 1 and horizon > 0 and dt > 0):
        raise ValueError("need starts >= 1, horizon > 0 s and dt > 0 s")
    origin = problem.initial.sample(starts, np.random.default_rng(seed), problem.domain)
    x = origin.copy()
    alive = np.ones(len(x), dtype=bool)
    f = problem.field
    with np.errstate(all="ignore"):
        for step in range(1, int(np.ceil(horizon / dt)) + 1):
            k1 = f(x)
            k2 = f(x + 0.5 * dt * k1)
            k3 = f(x + 0.5 * dt * k2)
            k4 = f(x + dt * k3)
            x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            alive &= np.isfinite(x).all(axis=1) & problem.domain.contains(np.nan_to_num(x))
            if not alive.any():
                return None
            hit = np.flatnonzero(alive & problem.unsafe.contains(np.nan_to_num(x)))
            if len(hit):
                return UnsafeTrajectory(origin[hit[0]], x[hit[0]], step * dt)
    return None
