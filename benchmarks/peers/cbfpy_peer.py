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
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np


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
            "make_cbfpy_filter needs the peer library cbfpy (and jax): `pip install cbfpy` "
            "(add `cbfpy[elastiqp]` for the elastiqp backend)"
        ) from exc
    jax.config.update("jax_enable_x64", True)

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
                relax_qp=backend != "qpax",
                cbf_relaxation_penalty=penalty,
                control_relaxation_penalty=penalty,
                solver_tol=tol,
                backend=backend,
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
