"""Benchmark adapter: a fixed linear QP filter built with the peer library ``cbfpy`` (0.1.0).

``make_cbfpy_filter`` solves ``min (u-u_nom)' H (u-u_nom)  s.t.  A u <= b,  lb <= u <= ub``
through cbfpy's ordinary API (``CBFConfig`` subclass -> ``CBF.from_config`` -> jitted
``CBF.safety_filter(z, u_des)``).  Mapping, with ``k`` rows of ``A`` and ``m`` inputs:

* state ``z`` in R^k, barriers ``h_1(z) = z``, ``alpha(h) = h`` (c = 1), evaluated at ``z0 = 0``;
* ``f(z) = f0 = b - c*z0 = b`` and ``g(z) = -A`` (both constant), so cbfpy's row
  ``Lfh + Lgh u + alpha(h) >= 0`` is exactly ``A u <= b``;
* cost: cbfpy minimises ``0.5 u'P u + q'u``; we override ``P = 2 Hs``, ``q = -2 Hs u_nom``
  (``Hs`` = symmetric part of ``H``), i.e. exactly the requested cost up to a constant;
* bounds go to cbfpy's ``u_min``/``u_max`` when all are finite; otherwise the finite ones are
  appended as extra barrier rows (cbfpy puts every bound into the QP, and +-inf breaks it).

Caveats: ``backend="qpax"`` (cbfpy's default, also for ``None``) runs with ``relax_qp=False``,
a hard-constrained primal-dual interior-point QP (qpax, at most 30 iterations as cbfpy calls it;
an infeasible problem is not reported, the returned u is just the last iterate).
``backend="elastiqp"`` has no hard form in cbfpy: it always solves the l1-relaxed QP, exact
only while every multiplier is below the penalty (``penalty``, default 1e6 for all rows).
JAX runs in float64 (``jax_enable_x64``, required by elastiqp); ``JAX_ENABLE_X64``,
``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false`` and ``OPENBLAS_NUM_THREADS=1`` are set as
defaults, which only take effect if jax was not imported before.  Each call pays the numpy
<-> jax transfer and jit dispatch, as a cbfpy user would.

``make_cbfpy_obstacle_filter`` is the circular-obstacle filter of the wrapper benchmark, built
the way cbfpy's docs build a system: a ``CBFConfig`` with ``n = m = 2``, ``f(p) = 0``,
``g(p) = I``, ``h_1(p) = |p - c_i|^2 - r_i^2`` (one entry per disc; cbfpy takes ``Lgh`` by
``jax.jvp``), ``alpha(h) = alpha * h``, ``u_min/u_max = -bound/+bound`` and the default cost
``|u - u_des|^2``; each call is ``cbf.safety_filter(p, u_nom)``. Same backend caveats as above
(default ``backend="elastiqp"``, l1-relaxed with penalty 1e6, tol 1e-8).

Install (its own venv; cbfpy's elastiqp extra needs jax >= 0.9.1)::

    python -m venv /tmp/venv/cbfpy
    /tmp/venv/cbfpy/bin/pip install "cbfpy[elastiqp]"
    /tmp/venv/cbfpy/bin/pip install -e . rich
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable

import numpy as np


def _import_cbfpy(caller: str):
    """Set the env defaults, import jax + cbfpy (float64) -> ``(jax.numpy, CBF, CBFConfig)``."""
    for key, val in (
        ("JAX_ENABLE_X64", "1"),
        ("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false"),
        ("OPENBLAS_NUM_THREADS", "1"),
    ):
        os.environ.setdefault(key, val)
    try:
        import jax
        import jax.numpy as jnp
        from cbfpy import CBF, CBFConfig
    except ImportError as exc:
        raise ImportError(
            f"{caller} needs the peer library cbfpy (and jax): `pip install cbfpy` "
            "(add `cbfpy[elastiqp]` for the elastiqp backend)"
        ) from exc
    jax.config.update("jax_enable_x64", True)
    return jnp, CBF, CBFConfig


def _solver_options(backend: str, tol: float, penalty: float) -> dict:
    """CBFConfig solver kwargs: qpax hard (``relax_qp=False``), elastiqp l1-relaxed."""
    return {
        "relax_qp": backend != "qpax",
        "cbf_relaxation_penalty": penalty,
        "control_relaxation_penalty": penalty,
        "solver_tol": tol,
        "backend": backend,
    }


def make_cbfpy_filter(
    H: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    backend: str | None = None,
    *,
    tol: float = 1e-8,
    penalty: float = 1e6,
) -> Callable[[np.ndarray], np.ndarray]:
    """Return a jit-compiled, warmed-up ``u_nom -> u`` filter solved by cbfpy (see module doc)."""
    jnp, CBF, CBFConfig = _import_cbfpy("make_cbfpy_filter")
    backend = backend or "qpax"
    H = np.atleast_2d(np.asarray(H, dtype=float))
    m = H.shape[0]
    A = np.asarray(A, dtype=float).reshape(-1, m)
    b = np.asarray(b, dtype=float).reshape(-1)
    lb = np.broadcast_to(np.asarray(lb, dtype=float), (m,))
    ub = np.broadcast_to(np.asarray(ub, dtype=float), (m,))
    u_min = u_max = None
    if np.all(np.isfinite(lb)) and np.all(np.isfinite(ub)) and A.shape[0] > 0:
        u_min, u_max = lb, ub
    else:  # fold the finite bounds into barrier rows
        eye = np.eye(m)
        fu, fl = np.isfinite(ub), np.isfinite(lb)
        A = np.vstack([A, eye[fu], -eye[fl]])
        b = np.concatenate([b, ub[fu], -lb[fl]])
    k = A.shape[0]
    if k == 0:
        raise ValueError("cbfpy needs at least one constraint row (A row or finite bound)")

    c = 1.0
    z0 = np.zeros(k)
    f0 = jnp.asarray(b - c * z0)
    g0 = jnp.asarray(-A)
    P0 = jnp.asarray(H + H.T)  # = 2 * sym(H)

    class _LinearQPConfig(CBFConfig):
        def __init__(self) -> None:
            super().__init__(
                n=k,
                m=m,
                u_min=u_min,
                u_max=u_max,
                **_solver_options(backend, tol, penalty),
            )

        def f(self, z):
            return f0

        def g(self, z):
            return g0

        def h_1(self, z):
            return z

        def alpha(self, h):
            return c * h

        def P(self, z, u_des):
            return P0

        def q(self, z, u_des):
            return -P0 @ u_des

    cbf = CBF.from_config(_LinearQPConfig())
    z0j = jnp.asarray(z0)

    def solve(u_nom: np.ndarray) -> np.ndarray:
        return np.asarray(cbf.safety_filter(z0j, np.asarray(u_nom, dtype=np.float64)))

    solve(np.zeros(m))  # compile + warm up
    return solve


def make_cbfpy_obstacle_filter(
    obstacles: Iterable,
    alpha: float = 1.0,
    bound: float = 1.0,
    backend: str = "elastiqp",
    *,
    tol: float = 1e-8,
    penalty: float = 1e6,
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Return a warmed-up ``(p, u_nom) -> u`` filter for ``p' = u`` among discs (module doc).

    ``obstacles``: ``(x, y, r)`` triples or objects with ``.x``, ``.y``, ``.radius``.
    """
    jnp, CBF, CBFConfig = _import_cbfpy("make_cbfpy_obstacle_filter")
    circles = np.array(
        [(o.x, o.y, o.radius) if hasattr(o, "radius") else tuple(o) for o in obstacles],
        dtype=float,
    ).reshape(-1, 3)
    if circles.shape[0] == 0:
        raise ValueError("need at least one obstacle")
    centres = jnp.asarray(circles[:, :2])
    radii_sq = jnp.asarray(circles[:, 2] ** 2)
    alpha, bound = float(alpha), float(bound)

    class ObstacleConfig(CBFConfig):
        def __init__(self) -> None:
            super().__init__(
                n=2,
                m=2,
                u_min=np.full(2, -bound),
                u_max=np.full(2, bound),
                **_solver_options(backend, tol, penalty),
            )

        def f(self, z):
            return jnp.zeros(2)

        def g(self, z):
            return jnp.eye(2)

        def h_1(self, z):
            return jnp.sum((z - centres) ** 2, axis=1) - radii_sq

        def alpha(self, h):
            return alpha * h

    cbf = CBF.from_config(ObstacleConfig())

    def solve(p: np.ndarray, u_nom: np.ndarray) -> np.ndarray:
        return np.asarray(
            cbf.safety_filter(np.asarray(p, dtype=np.float64), np.asarray(u_nom, dtype=np.float64))
        )

    solve(np.array([circles[:, 0].max() + 10.0, 0.0]), np.full(2, bound))  # compile + warm up
    return solve
