"""Benchmark adapter: the circular-obstacle CBF filter built with the peer library
``run-time-assurance`` (1.18.6, ACT3; pins ``jax<0.5``, tested with jax 0.4.38).

``make_rta_filter`` builds, for the velocity-controlled point ``p' = u`` in the plane,

    u = argmin |u - u_nom|^2  s.t.  2 (p - c_i).u + alpha h_i(p) >= 0,  |u_j| <= bound,
    h_i(p) = |p - c_i|^2 - r_i^2,

through the library's ordinary API, as its own zoo modules do:

* an ``ExplicitASIFModule`` subclass (the *explicit* active set invariance filter: one
  Nagumo/CBF row ``grad h(x) (f(x) + g(x) u) + alpha(h(x)) >= 0`` per constraint, written directly
  from the barrier; the *implicit* one instead checks a backup controller's trajectory), with
  ``state_transition_system`` ``f(p) = 0``, ``state_transition_input`` ``g(p) = I``,
  ``control_dim=2`` and ``control_bounds_low/high = -bound/+bound``;
* one ``ConstraintModule`` subclass per obstacle whose ``_compute`` is ``h_i`` (the library
  takes ``grad h`` by ``jax.grad`` and jit-compiles it), with
  ``PolynomialConstraintStrengthener([0, alpha])``, i.e. ``alpha(h) = alpha * h``;
* each call is ``rta.filter_control(p, step_size, u_nom)``, the library's public entry point:
  jitted constraint matrices, then ``quadprog.solve_qp`` (Goldfarb-Idnani dual active set, dense,
  exact to round-off) on ``min 1/2 |u|^2 - u_nom.u``, then ``np.clip`` to the bounds.

Caveats:

* The library uses a different class-K function when ``h < 0`` (by default ``10 * alpha(h)``
  and a ``bias_negative = -0.01``); we pass ``alpha_negative = alpha`` and ``bias_negative = 0``
  so that the rows are the stated ones everywhere (only matters for states inside an obstacle).
* Precision: jax defaults to float32; with ``x64=True`` (default) we set ``jax_enable_x64``
  (global, must happen before other jax arrays are made) so the rows are computed in float64
  (quadprog always runs in float64). With float32 rows the action is off by about 1e-7.
* Infeasible QP: the library warns (``SolverWarning``) and returns ``u_nom`` clipped to the
  bounds; it cannot happen here (``u = 0`` is feasible outside every obstacle).
* Each call also pays what every user of ``filter_control`` pays: numpy <-> jax transfers,
  jit dispatches, one ``float()`` read back per constraint for its logging
  (``constraint_values``), the ``intervening`` flag and the active-set bookkeeping.
* ``step_size`` is unused by the explicit ASIF (it is a static jit argument; keep it fixed).
* ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false`` and ``OPENBLAS_NUM_THREADS=1`` are set as
  defaults, which only take effect if jax/numpy were not imported before.

Install (its own venv; the lib and cbfpy need incompatible jax)::

    python -m venv /tmp/venv/rta
    /tmp/venv/rta/bin/pip install run-time-assurance
    /tmp/venv/rta/bin/pip install -e . rich
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Callable, Iterable

import numpy as np


def _circles(obstacles: Iterable) -> list[tuple[float, float, float]]:
    """``(x, y, r)`` tuples or objects with ``.x``, ``.y``, ``.radius`` -> float triples."""
    out = []
    for o in obstacles:
        x, y, r = (o.x, o.y, o.radius) if hasattr(o, "radius") else o
        out.append((float(x), float(y), float(r)))
    return out


def make_rta_filter(
    obstacles: Iterable,
    alpha: float = 1.0,
    bound: float = 1.0,
    *,
    x64: bool = True,
    step_size: float = 0.1,
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Return a warmed-up ``(p, u_nom) -> u`` filter by run-time-assurance's explicit ASIF."""
    for key, val in (
        ("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false"),
        ("OPENBLAS_NUM_THREADS", "1"),
    ):
        os.environ.setdefault(key, val)
    try:
        import jax
        import jax.numpy as jnp
        from run_time_assurance.constraint import (
            ConstraintModule,
            PolynomialConstraintStrengthener,
        )
        from run_time_assurance.rta import ExplicitASIFModule
    except ImportError as exc:
        raise ImportError(
            "make_rta_filter needs the peer library run-time-assurance (and jax<0.5): "
            "`pip install run-time-assurance` (in its own venv; it pins jax below 0.5)"
        ) from exc
    if x64:
        jax.config.update("jax_enable_x64", True)

    circles = _circles(obstacles)
    if not circles:
        raise ValueError("need at least one obstacle")
    alpha, bound = float(alpha), float(bound)

    class ObstacleConstraint(ConstraintModule):
        """``h(p) = |p - c|^2 - r^2 >= 0`` (outside the disc)."""

        def __init__(self, x: float, y: float, r: float) -> None:
            self.centre = jnp.array([x, y])
            self.radius = r
            strengthener = PolynomialConstraintStrengthener([0.0, alpha])
            super().__init__(alpha=strengthener, alpha_negative=strengthener, bias_negative=0.0)

        def _compute(self, state, params):
            d = state - self.centre
            return d @ d - self.radius**2

    class ObstacleASIF(ExplicitASIFModule):
        """Explicit ASIF for ``p' = u`` among the discs."""

        def __init__(self) -> None:
            super().__init__(
                control_dim=2,
                control_bounds_high=bound,
                control_bounds_low=-bound,
            )

        def _setup_constraints(self) -> OrderedDict:
            return OrderedDict(
                (f"obstacle_{i}", ObstacleConstraint(*c)) for i, c in enumerate(circles)
            )

        def state_transition_system(self, state):
            return jnp.zeros(2)

        def state_transition_input(self, state):
            return jnp.eye(2)

    rta = ObstacleASIF()

    def solve(p: np.ndarray, u_nom: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64)
        u_nom = np.asarray(u_nom, dtype=np.float64)
        return rta.filter_control(p, step_size, u_nom)

    # compile + warm up (a point far from all discs, nominal input at the corner)
    far = np.array([max(c[0] for c in circles) + 10.0, 0.0])
    solve(far, np.array([bound, bound]))
    return solve
