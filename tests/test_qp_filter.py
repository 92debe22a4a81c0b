"""The CBF-QP filter: exactness against a reference solver, invariants, infeasibility, faults."""

from __future__ import annotations

import numpy as np
import pytest
from _qp_problems import assert_optimal, problem_shapes, random_problem, reference_solve
from hypothesis import given
from hypothesis import strategies as st

from verifiers.qp import CBFQPFilter, FilterConfig, FilterStatus

BACKENDS = ["auto", "smallqp", "closed_form", "daqp", "quadprog", "osqp", "cvxpy"]


def make_filter(p, backend="auto", mode="hard", **kwargs) -> CBFQPFilter:
    config = FilterConfig(
        n_inputs=p.H.shape[0],
        weight=p.H,
        lower=p.lower,
        upper=p.upper,
        backend=backend,
        mode=mode,
        **kwargs,
    )
    return CBFQPFilter(config)


@pytest.mark.parametrize("backend", BACKENDS)
@given(shape=problem_shapes)
def test_feasible_problems_are_solved_exactly(backend, shape):
    seed, m, k = shape
    p = random_problem(seed, m, k)
    qp = make_filter(p, backend)
    result = qp.solve(p.u_nom, p.A, p.b)
    assert result.status is FilterStatus.OPTIMAL, result.message
    assert (result.margins >= -qp.config.row_tolerances(p.b)).all()  # the runtime's tolerance
    u = result.action
    assert np.isfinite(u).all()
    if k:
        assert (p.A @ u <= p.b + 1e-7).all()
    assert (u >= p.lower - 1e-7).all() and (u <= p.upper + 1e-7).all()
    reference = reference_solve(p)
    assert reference is not None
    assert_optimal(p, u, reference)
    np.testing.assert_allclose(result.margins, p.b - p.A @ u, atol=1e-12)
    assert (result.slack == 0).all()


@given(shape=problem_shapes)
def test_safe_nominal_input_comes_back_unchanged(shape):
    seed, m, k = shape
    p = random_problem(seed, m, k)
    inside = np.clip(p.u_nom, p.lower, p.upper)
    p.b = np.maximum(p.b, p.A @ inside + 0.01)
    result = make_filter(p).solve(inside, p.A, p.b)
    assert result.status is FilterStatus.OPTIMAL
    assert result.backend == "unchanged"
    assert np.array_equal(result.action, inside)


@pytest.mark.parametrize("backend", BACKENDS)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), k=st.integers(1, 8))
def test_infeasible_problems_are_always_flagged(backend, seed, m, k):
    p = random_problem(seed, m, k, feasible=False)
    result = make_filter(p, backend).solve(p.u_nom, p.A, p.b)
    assert result.status is FilterStatus.INFEASIBLE
    assert result.action is None and not result.ok
    assert result.message


@pytest.mark.parametrize("backend", BACKENDS)
def test_row_against_the_box_is_infeasible(backend):
    config = FilterConfig(n_inputs=2, lower=-1.0, upper=1.0, backend=backend)
    result = CBFQPFilter(config).solve(np.zeros(2), np.array([[1.0, 0.0]]), np.array([-2.0]))
    assert result.status is FilterStatus.INFEASIBLE and result.action is None


@pytest.mark.parametrize("backend", ["auto", "daqp", "quadprog", "osqp", "cvxpy"])
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), k=st.integers(1, 8))
def test_soft_mode_matches_reference_and_reports_slack(backend, seed, m, k):
    p = random_problem(seed, m, k, feasible=False)
    penalties = (10.0, 1.0)
    f = make_filter(
        p, backend, mode="soft", slack_linear=penalties[0], slack_quadratic=penalties[1]
    )
    result = f.solve(p.u_nom, p.A, p.b)
    assert result.status is FilterStatus.RELAXED
    assert (result.slack >= 0).all() and result.slack.max() > 1e-6
    # slack is the violation beyond the filter's feasibility tolerance (1e-8 relative)
    violation = np.maximum(p.A @ result.action - p.b, 0)
    np.testing.assert_allclose(result.slack, violation, atol=1e-8 * max(1.0, np.abs(p.b).max()))
    reference = reference_solve(p, soft=penalties)
    np.testing.assert_allclose(result.action, reference, atol=1e-5)


@given(shape=problem_shapes)
def test_soft_mode_on_feasible_problems_needs_no_slack(shape):
    seed, m, k = shape
    p = random_problem(seed, m, k)
    hard = make_filter(p).solve(p.u_nom, p.A, p.b)
    soft = make_filter(p, mode="soft", slack_linear=1e6).solve(p.u_nom, p.A, p.b)
    assert soft.status is FilterStatus.OPTIMAL
    np.testing.assert_allclose(soft.action, hard.action, atol=1e-7)


@pytest.mark.parametrize("where", ["u_nom", "A", "b"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_is_a_fault_never_an_action(where, bad):
    p = random_problem(3, 2, 3)
    u_nom, A, b = p.u_nom.copy(), p.A.copy(), p.b.copy()
    {"u_nom": u_nom, "A": A, "b": b}[where].flat[0] = bad
    result = make_filter(p).solve(u_nom, A, b)
    if where == "b" and bad == np.inf:  # a row that never binds is legitimate
        assert result.status is FilterStatus.OPTIMAL
        assert np.isfinite(result.action).all()
    else:
        assert result.status in (FilterStatus.FAULT, FilterStatus.INFEASIBLE)
        assert result.action is None and result.message


def test_wrong_shapes_raise_clear_errors():
    f = CBFQPFilter(FilterConfig(n_inputs=2))
    with pytest.raises(ValueError, match=r"u_nom must have shape \(2,\)"):
        f.solve(np.zeros(3), np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ValueError, match=r"A must have shape \(k, 2\)"):
        f.solve(np.zeros(2), np.zeros((1, 3)), np.zeros(1))
    with pytest.raises(ValueError, match=r"b must have shape \(1,\)"):
        f.solve(np.zeros(2), np.zeros((1, 2)), np.zeros(2))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(weight=[[1.0, 2.0], [2.0, 1.0]]), "positive definite"),
        (dict(weight=[[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (dict(lower=[0.0, 1.0], upper=[1.0, 0.0]), "exceeds"),
        (dict(backend="gurobi"), "unknown backend"),
        (dict(mode="medium"), "mode must be"),
        (dict(lower=[0.0, 0.0, 0.0]), "shape"),
        (dict(slack_quadratic=0.0), "slack_quadratic"),
    ],
)
def test_bad_configuration_is_rejected_when_built(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FilterConfig(n_inputs=2, **kwargs)


def test_no_rows_gives_the_box_projection_in_the_weighted_metric():
    f = CBFQPFilter(FilterConfig(n_inputs=2, lower=-1.0, upper=1.0))
    result = f.solve(np.array([3.0, 0.5]))
    np.testing.assert_allclose(result.action, [1.0, 0.5], atol=1e-12)
    assert result.action[0] <= 1.0


def test_compiled_kernel_is_built_where_ci_runs():
    import os

    from verifiers.qp.kernel import kernel_available

    if os.environ.get("CI") and not kernel_available():
        pytest.fail("the compiled small-QP kernel was not built: the C extension failed to compile")
    if not kernel_available():
        pytest.skip("the compiled small-QP kernel is not built here (no C compiler at install)")


def test_default_backend_reports_which_solver_answered():
    p = random_problem(5, 2, 4)
    result = make_filter(p).solve(p.u_nom + 5.0, p.A, p.b)
    assert result.backend in ("smallqp", "daqp", "closed_form")


@pytest.mark.parametrize(
    ("weight", "lower", "upper", "u_nom", "A", "b", "expected"),
    [
        # an input fixed by lb == ub under a badly conditioned H, no rows: always feasible
        (
            [[9129.43, -5998.864], [-5998.864, 3943.23]],
            [0.5, -8.8],
            [0.5, 1.8],
            [11533.0, -6744.0],
            np.zeros((0, 2)),
            np.zeros(0),
            [0.5, -8.8],
        ),
        # u_nom far outside the box: the w-coordinates are huge and rounding must not bite
        (
            [[10968.352, 6489.079], [6489.079, 3840.408]],
            [-1.7, -5.6],
            [7.4, 0.2],
            [-11965.0, 661.0],
            [[1.61, -0.77]],
            [0.64],
            [-1.7, -4.385714285714286],
        ),
    ],
)
def test_badly_conditioned_problems_found_by_review(weight, lower, upper, u_nom, A, b, expected):
    for backend in ("auto", "daqp"):
        config = FilterConfig(n_inputs=2, weight=weight, lower=lower, upper=upper, backend=backend)
        result = CBFQPFilter(config).solve(np.array(u_nom), np.array(A), np.array(b))
        assert result.status is FilterStatus.OPTIMAL, (backend, result.message)
        np.testing.assert_allclose(result.action, expected, atol=1e-7)


def test_a_row_with_a_tiny_gradient_is_solved_exactly():
    # |a| = 1e-6: a point within the feasibility tolerance of the row can be far from the optimum
    config = FilterConfig(n_inputs=1, lower=-1e4, upper=1e4)
    result = CBFQPFilter(config).solve(np.array([5000.0]), np.array([[1e-6]]), np.array([1e-3]))
    np.testing.assert_allclose(result.action, [1000.0], rtol=1e-9)
