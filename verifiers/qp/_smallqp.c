/*
 * Small dense CBF-QP kernel: the exact minimiser of
 *
 *     min (u - u_nom)^T H (u - u_nom)   s.t.   A u <= b,   lb <= u <= ub
 *
 * for a handful of inputs, in one call from Python with no allocation.
 *
 * With H = L L^T and R = L^{-T}, the substitution u = u_nom + R w turns the problem into the
 * Euclidean projection of the origin onto {w : M w <= r}, M = G R, r = h - G u_nom, where G, h
 * stack the rows and the finite bounds. That projection is solved by the dual active-set method
 * of Goldfarb and Idnani (Math. Programming 27, 1983) specialised to an identity Hessian: start
 * from the unconstrained optimum w = 0, add the most violated row, take full or partial steps
 * that keep the multipliers non-negative, drop a row whose multiplier reaches zero. Each step
 * re-solves the small Gram system of the active normals by Cholesky (at most m rows active).
 *
 * Rounding: w can be far larger than u (u_nom far outside, H badly conditioned), so a row counts
 * as violated only beyond its tolerance plus the rounding of r_j - M_j w, and the answer is
 * refined in u-space on the final active set (one Newton step on the active equalities).
 *
 * Sign conventions: a row holds when its margin b_i - a_i u >= 0.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <float.h>
#include <math.h>
#include <string.h>

#define MAX_INPUTS 16
#define MAX_ROWS 256
/* A row joins the active set when violated by more than this (relative to max(1, |b|)) plus
 * rounding: far below the caller's feasibility tolerance, so that the answer is the exact
 * minimiser and not merely a point within tolerance (which, for a row with a tiny gradient, can
 * be far from it). The caller's tolerance is only used to check the final answer. */
#define ACTIVE_SET_TOL 1e-12

enum {
    KERNEL_UNCHANGED = 0,   /* u_nom already satisfies every row and bound: returned as is */
    KERNEL_OPTIMAL = 1,     /* solved: u_out is the minimiser */
    KERNEL_INFEASIBLE = -1, /* no input satisfies every row and bound */
    KERNEL_NONFINITE = -2,  /* NaN or inf in u_nom or A, or NaN in b */
    KERNEL_NUMERICAL = -3,  /* iteration limit, singular active set, or a violated answer */
    KERNEL_TOO_LARGE = -4   /* more inputs or rows than this kernel holds: use another solver */
};

static double dot(const double *x, const double *y, int n) {
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += x[i] * y[i];
    return s;
}

/* Solve (N N^T) y = rhs for the q active rows of M (indices act), by Cholesky. */
static int gram_solve(const double *M, int m, const int *act, int q, const double *rhs, double *y) {
    double C[MAX_INPUTS * MAX_INPUTS];
    for (int a = 0; a < q; ++a) {
        for (int c = 0; c <= a; ++c) {
            double s = dot(M + act[a] * m, M + act[c] * m, m);
            for (int e = 0; e < c; ++e) s -= C[a * q + e] * C[c * q + e];
            if (a == c) {
                if (s <= 1e-14 * dot(M + act[a] * m, M + act[a] * m, m)) return -1;
                C[a * q + a] = sqrt(s);
            } else {
                C[a * q + c] = s / C[c * q + c];
            }
        }
    }
    for (int a = 0; a < q; ++a) { /* forward: C z = rhs */
        double s = rhs[a];
        for (int e = 0; e < a; ++e) s -= C[a * q + e] * y[e];
        y[a] = s / C[a * q + a];
    }
    for (int a = q - 1; a >= 0; --a) { /* backward: C^T y = z */
        double s = y[a];
        for (int e = a + 1; e < q; ++e) s -= C[e * q + a] * y[e];
        y[a] = s / C[a * q + a];
    }
    return 0;
}

/*
 * Project the origin onto {w : M w <= r} (K rows of length m, row-major). A row violated by
 * more than tol[j] joins the active set. A row that cannot join (it depends on the active rows
 * and no multiplier can give way: the certificate of infeasibility) makes the problem
 * infeasible only when it is violated by more than loose[j], the caller's feasibility
 * tolerance; otherwise it is set aside as satisfied within tolerance (what DAQP's primal
 * tolerance does), which keeps knife-edge sets such as lb == ub from being declared empty by
 * rounding. Returns KERNEL_OPTIMAL, KERNEL_INFEASIBLE or KERNEL_NUMERICAL; on KERNEL_OPTIMAL
 * the active rows are act[0..*q-1].
 */
static int project(int m, int K, const double *M, const double *r, const double *tol,
                   const double *loose, const double *norm2, double *w, int *act, int *q_out) {
    double lam[MAX_INPUTS + 1], y[MAX_INPUTS], rr[MAX_INPUTS], z[MAX_INPUTS];
    double saved_w[MAX_INPUTS], saved_lam[MAX_INPUTS + 1];
    int saved_act[MAX_INPUTS + 1], saved_q;
    char is_active[MAX_ROWS], set_aside[MAX_ROWS];
    int q = 0;
    memset(is_active, 0, (size_t)K);
    memset(set_aside, 0, (size_t)K);
    for (int i = 0; i < m; ++i) w[i] = 0.0;
    for (int iteration = 0; iteration < 20 * K + 20; ++iteration) {
        int p = -1;
        double worst = 0.0, w_norm = sqrt(dot(w, w, m)), violation = 0.0, allowance = 0.0;
        for (int j = 0; j < K; ++j) {
            if (is_active[j] || set_aside[j]) continue;
            double s = r[j] - dot(M + j * m, w, m);
            double rounding = 64.0 * DBL_EPSILON * (fabs(r[j]) + sqrt(norm2[j]) * w_norm);
            if (s >= -(tol[j] + rounding)) continue;
            if (norm2[j] <= 0.0) { /* 0 <= r_j < 0 */
                if (s < -loose[j]) return KERNEL_INFEASIBLE;
                set_aside[j] = 1;
                continue;
            }
            double v = s / sqrt(norm2[j]);
            if (v < worst) { worst = v; p = j; violation = s; allowance = loose[j] + rounding; }
        }
        if (p < 0) {
            *q_out = q;
            return KERNEL_OPTIMAL;
        }
        const double *mp = M + p * m;
        double lam_p = 0.0;
        memcpy(saved_w, w, (size_t)m * sizeof(double));
        memcpy(saved_lam, lam, (size_t)q * sizeof(double));
        memcpy(saved_act, act, (size_t)q * sizeof(int));
        saved_q = q;
        for (int inner = 0;; ++inner) {
            if (inner > 4 * MAX_INPUTS + 4) return KERNEL_NUMERICAL;
            /* rr = (N N^T)^{-1} N m_p, z = -(m_p - N^T rr): the step direction in w */
            for (int a = 0; a < q; ++a) y[a] = dot(M + act[a] * m, mp, m);
            if (q > 0 && gram_solve(M, m, act, q, y, rr) != 0) return KERNEL_NUMERICAL;
            for (int i = 0; i < m; ++i) {
                double s = -mp[i];
                for (int a = 0; a < q; ++a) s += rr[a] * M[act[a] * m + i];
                z[i] = s;
            }
            /* |z|^2 > 0 unless m_p depends on the active rows; with m rows active the null space
             * is {0} and any z left is rounding, which must not become a (huge) primal step */
            double zz = q >= m ? 0.0 : -dot(z, mp, m);
            double t1 = INFINITY, t2 = INFINITY;
            int drop = -1;
            for (int a = 0; a < q; ++a) {
                if (rr[a] > 1e-14 && lam[a] / rr[a] < t1) { t1 = lam[a] / rr[a]; drop = a; }
            }
            if (zz > 1e-12 * norm2[p]) t2 = (dot(mp, w, m) - r[p]) / zz;
            double t = t1 < t2 ? t1 : t2;
            if (isinf(t)) {
                if (violation < -allowance) return KERNEL_INFEASIBLE;
                /* within the caller's tolerance: undo the partial steps, set the row aside */
                memcpy(w, saved_w, (size_t)m * sizeof(double));
                q = saved_q;
                memcpy(lam, saved_lam, (size_t)q * sizeof(double));
                memcpy(act, saved_act, (size_t)q * sizeof(int));
                memset(is_active, 0, (size_t)K);
                for (int a = 0; a < q; ++a) is_active[act[a]] = 1;
                set_aside[p] = 1;
                break;
            }
            if (!isinf(t2)) {
                for (int i = 0; i < m; ++i) w[i] += t * z[i];
            }
            for (int a = 0; a < q; ++a) lam[a] -= t * rr[a];
            lam_p += t;
            if (!isinf(t2) && t2 <= t1) { /* full step: m_p joins the active set */
                act[q] = p;
                lam[q] = lam_p;
                is_active[p] = 1;
                ++q;
                /* w is now the projection of the origin onto the active rows' affine set:
                 * recompute it (and the multipliers, lam = -y) from scratch, so that rounding
                 * accumulated over the steps does not build up */
                for (int a = 0; a < q; ++a) y[a] = r[act[a]];
                if (gram_solve(M, m, act, q, y, rr) == 0) {
                    for (int i = 0; i < m; ++i) {
                        double s = 0.0;
                        for (int a = 0; a < q; ++a) s += M[act[a] * m + i] * rr[a];
                        w[i] = s;
                    }
                    for (int a = 0; a < q; ++a) lam[a] = rr[a] < 0.0 ? -rr[a] : 0.0;
                }
                break;
            }
            /* partial step: the row whose multiplier reached zero leaves */
            is_active[act[drop]] = 0;
            for (int a = drop; a < q - 1; ++a) { act[a] = act[a + 1]; lam[a] = lam[a + 1]; }
            --q;
        }
        if (q > m) return KERNEL_NUMERICAL;
    }
    return KERNEL_NUMERICAL;
}

static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t expected, int writable) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0) return -1;
    if (view->itemsize != (Py_ssize_t)sizeof(double) || view->format == NULL ||
        strcmp(view->format, "d") != 0 || view->len != expected * (Py_ssize_t)sizeof(double)) {
        PyBuffer_Release(view);
        PyErr_SetString(PyExc_ValueError, "expected C-contiguous float64 arrays of the right size");
        return -1;
    }
    return 0;
}

/* One state: returns a KERNEL_* code; writes u (m,) and margins (k,). */
static int filter_one(int m, int k, const double *R, const double *lb, const double *ub,
                      const double *u_nom, const double *A, const double *b, double *u,
                      double *margins, double feas_tol) {
    double M[MAX_ROWS * MAX_INPUTS], G[MAX_ROWS * MAX_INPUTS], h[MAX_ROWS];
    double r[MAX_ROWS], tol[MAX_ROWS], loose[MAX_ROWS], norm2[MAX_ROWS], w[MAX_INPUTS];
    int act[MAX_INPUTS + 1], q = 0;
    int K = 0, feasible = 1;
    if (m > MAX_INPUTS || m < 1 || k + 2 * m > MAX_ROWS) return KERNEL_TOO_LARGE;
    for (int i = 0; i < m; ++i) {
        if (!isfinite(u_nom[i])) return KERNEL_NONFINITE;
        if (u_nom[i] < lb[i] || u_nom[i] > ub[i]) feasible = 0;
    }
    for (int j = 0; j < k; ++j) {
        const double *a = A + j * m;
        double row = 0.0;
        for (int i = 0; i < m; ++i) {
            if (!isfinite(a[i])) return KERNEL_NONFINITE;
            row += a[i] * u_nom[i];
        }
        if (isnan(b[j])) return KERNEL_NONFINITE;
        if (b[j] == -INFINITY) return KERNEL_INFEASIBLE;
        margins[j] = b[j] - row;
        if (margins[j] < 0.0) feasible = 0;
    }
    if (feasible) {
        memcpy(u, u_nom, (size_t)m * sizeof(double));
        return KERNEL_UNCHANGED;
    }
    /* rows in w-coordinates: M_j = g_j R, r_j = h_j - g_j u_nom */
    for (int j = 0; j < k; ++j) {
        if (isinf(b[j])) continue; /* b = +inf never binds */
        for (int c = 0; c < m; ++c) {
            double s = 0.0;
            for (int i = 0; i < m; ++i) s += A[j * m + i] * R[i * m + c];
            M[K * m + c] = s;
        }
        memcpy(G + K * m, A + j * m, (size_t)m * sizeof(double));
        h[K] = b[j];
        r[K] = margins[j];
        tol[K] = ACTIVE_SET_TOL * (fabs(b[j]) > 1.0 ? fabs(b[j]) : 1.0);
        loose[K] = feas_tol * (fabs(b[j]) > 1.0 ? fabs(b[j]) : 1.0);
        ++K;
    }
    for (int i = 0; i < m; ++i) {
        for (int side = 0; side < 2; ++side) {
            double bound = side == 0 ? ub[i] : lb[i];
            if (isinf(bound)) continue;
            double sign = side == 0 ? 1.0 : -1.0;
            for (int c = 0; c < m; ++c) {
                M[K * m + c] = sign * R[i * m + c];
                G[K * m + c] = c == i ? sign : 0.0;
            }
            h[K] = sign * bound;
            r[K] = sign * (bound - u_nom[i]);
            tol[K] = ACTIVE_SET_TOL * (fabs(bound) > 1.0 ? fabs(bound) : 1.0);
            loose[K] = feas_tol * (fabs(bound) > 1.0 ? fabs(bound) : 1.0);
            ++K;
        }
    }
    for (int j = 0; j < K; ++j) norm2[j] = dot(M + j * m, M + j * m, m);
    int code = project(m, K, M, r, tol, loose, norm2, w, act, &q);
    if (code != KERNEL_OPTIMAL) return code;
    for (int i = 0; i < m; ++i) {
        double s = u_nom[i];
        for (int c = 0; c < m; ++c) s += R[i * m + c] * w[c];
        u[i] = s;
    }
    /* refine in u-space: move u in the metric of H until the active rows hold with equality */
    for (int pass = 0; pass < 2 && q > 0; ++pass) {
        double residual[MAX_INPUTS], y[MAX_INPUTS];
        for (int a = 0; a < q; ++a) residual[a] = h[act[a]] - dot(G + act[a] * m, u, m);
        if (gram_solve(M, m, act, q, residual, y) != 0) break;
        for (int c = 0; c < m; ++c) {
            double dw = 0.0;
            for (int a = 0; a < q; ++a) dw += M[act[a] * m + c] * y[a];
            w[c] = dw;
        }
        for (int i = 0; i < m; ++i) u[i] += dot(R + i * m, w, m);
    }
    for (int i = 0; i < m; ++i) {
        if (u[i] < lb[i]) u[i] = lb[i];
        if (u[i] > ub[i]) u[i] = ub[i];
    }
    for (int j = 0; j < k; ++j) {
        double scale = fabs(b[j]) > 1.0 ? fabs(b[j]) : 1.0;
        margins[j] = b[j] - dot(A + j * m, u, m);
        if (!(margins[j] >= -feas_tol * scale)) return KERNEL_NUMERICAL;
    }
    return KERNEL_OPTIMAL;
}

static Py_ssize_t doubles_in(PyObject *obj) {
    Py_buffer probe;
    if (PyObject_GetBuffer(obj, &probe, PyBUF_SIMPLE) != 0) return -1;
    Py_ssize_t n = probe.len / (Py_ssize_t)sizeof(double);
    PyBuffer_Release(&probe);
    return n;
}

/* Acquire n buffers with the expected sizes (the last `outputs` writable); on failure release
 * what was taken and return -1 with a Python error set. */
static int acquire(PyObject **objs, Py_buffer *views, const Py_ssize_t *sizes, int n, int outputs) {
    for (int i = 0; i < n; ++i) {
        if (get_buffer(objs[i], &views[i], sizes[i], i >= n - outputs) != 0) {
            for (int j = 0; j < i; ++j) PyBuffer_Release(&views[j]);
            return -1;
        }
    }
    return 0;
}

static void release(Py_buffer *views, int n) {
    for (int i = 0; i < n; ++i) PyBuffer_Release(&views[i]);
}

static const char filter_hard_doc[] =
    "filter_hard(R, lb, ub, u_nom, A, b, u_out, margins_out, feasibility_tolerance) -> int\n\n"
    "Solve the hard-mode CBF-QP for m inputs and k rows. R = L^{-T} for the weight H = L L^T\n"
    "(m x m), lb/ub the box (+-inf for none), u_nom (m,), A (k, m), b (k,); writes the action\n"
    "into u_out (m,) and b - A u into margins_out (k,). Returns 0 (u_nom unchanged), 1 (solved),\n"
    "-1 (infeasible), -2 (non-finite input), -3 (numerical failure) or -4 (problem too large).";

static PyObject *filter_hard(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *objs[8];
    double feas_tol;
    if (!PyArg_ParseTuple(args, "OOOOOOOOd", &objs[0], &objs[1], &objs[2], &objs[3], &objs[4],
                          &objs[5], &objs[6], &objs[7], &feas_tol))
        return NULL;
    Py_ssize_t m = doubles_in(objs[1]);
    if (m < 0) return NULL;
    Py_ssize_t k = doubles_in(objs[5]);
    if (k < 0) return NULL;
    Py_ssize_t sizes[8] = {m * m, m, m, m, k * m, k, m, k};
    Py_buffer v[8];
    if (acquire(objs, v, sizes, 8, 2) != 0) return NULL;
    int code = filter_one((int)m, (int)k, v[0].buf, v[1].buf, v[2].buf, v[3].buf, v[4].buf,
                          v[5].buf, v[6].buf, v[7].buf, feas_tol);
    release(v, 8);
    return PyLong_FromLong(code);
}

static const char filter_hard_batch_doc[] =
    "filter_hard_batch(R, lb, ub, U, A, b, U_out, margins_out, codes_out, tol) -> None\n\n"
    "filter_hard for B states: U (B, m), A (B, k, m), b (B, k); writes U_out (B, m),\n"
    "margins_out (B, k) and one code per state into codes_out (B,) float64.";

static PyObject *filter_hard_batch(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *objs[9];
    double feas_tol;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOd", &objs[0], &objs[1], &objs[2], &objs[3], &objs[4],
                          &objs[5], &objs[6], &objs[7], &objs[8], &feas_tol))
        return NULL;
    Py_ssize_t m = doubles_in(objs[1]);
    if (m < 0) return NULL;
    Py_ssize_t B = doubles_in(objs[8]);
    if (B < 0) return NULL;
    Py_ssize_t bk = doubles_in(objs[5]);
    if (bk < 0) return NULL;
    Py_ssize_t k = B > 0 ? bk / B : 0;
    Py_ssize_t sizes[9] = {m * m, m, m, B * m, B * k * m, B * k, B * m, B * k, B};
    Py_buffer v[9];
    if (acquire(objs, v, sizes, 9, 3) != 0) return NULL;
    {
        const double *U = v[3].buf, *A = v[4].buf, *b = v[5].buf;
        double *U_out = v[6].buf, *margins = v[7].buf, *codes = v[8].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t s = 0; s < B; ++s) {
            codes[s] = filter_one((int)m, (int)k, v[0].buf, v[1].buf, v[2].buf, U + s * m,
                                  A + s * k * m, b + s * k, U_out + s * m, margins + s * k,
                                  feas_tol);
        }
        Py_END_ALLOW_THREADS
    }
    release(v, 9);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"filter_hard", filter_hard, METH_VARARGS, filter_hard_doc},
    {"filter_hard_batch", filter_hard_batch, METH_VARARGS, filter_hard_batch_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    .m_base = PyModuleDef_HEAD_INIT,
    .m_name = "_smallqp",
    .m_doc = "Small dense CBF-QP kernel (Goldfarb-Idnani dual active set, identity metric).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__smallqp(void) { return PyModule_Create(&module); }
