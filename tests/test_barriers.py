"""Barrier construction: relative degree, Lie derivatives, class-K validation, clear errors."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers import (
    ControlAffineSystem,
    ControlBarrierFunction,
    ExponentialCBF,
    HighOrderCBF,
    as_class_k,
    linear,
    power,
    relative_degree,
)
from verifiers.systems import (
    ACCParameters,
    CircularObstacle,
    acc_barrier,
    acc_system,
    double_integrator_system,
    obstacle_barriers,
    unicycle_system,
)

finite = st.floats(-5, 5, allow_nan=False)


def chain(n: int) -> ControlAffineSystem:
    x = ca.SX.sym("x", n)
    f = ca.vertcat(*[x[i + 1] for i in range(n - 1)], 0.0)
    g = ca.vertcat(*([0.0] * (n - 1)), 1.0)
    return ControlAffineSystem.from_casadi(x, f, g, name=f"chain{n}")


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_relative_degree_of_an_integrator_chain(n):
    system = chain(n)
    assert relative_degree(system, system.symbol[0]) == n
    assert HighOrderCBF(system, lambda x: 1.0 - x[0]).relative_degree == n


def test_reference_systems_have_the_expected_relative_degrees():
    assert acc_barrier(acc_system()).relative_degree == 1
    unicycle = unicycle_system()
    barriers = obstacle_barriers(unicycle, [CircularObstacle(1.0, 1.0, 0.5)])
    assert barriers[0].relative_degree == 2


def test_input_that_never_reaches_h_is_a_clear_error():
    x = ca.SX.sym("x", 2)  # x0 is driven by u; x1 is a decoupled, unactuated state
    system = ControlAffineSystem.from_casadi(x, ca.vertcat(0.0, -x[1]), ca.vertcat(1.0, 0.0))
    with pytest.raises(ValueError, match="vanishes identically"):
        HighOrderCBF(system, lambda s: 1.0 - s[1] ** 2)


def test_rel_degree_one_cbf_cannot_express_a_position_limit():
    system = double_integrator_system()
    with pytest.raises(ValueError, match=r"L_g h vanishes identically.*relative degree 2"):
        ControlBarrierFunction(system, lambda x: 1.0 - x[0])


def test_class_k_count_must_match_the_relative_degree():
    with pytest.raises(ValueError, match="relative degree 2"):
        HighOrderCBF(double_integrator_system(), lambda x: 1.0 - x[0], [1.0, 1.0, 1.0])


@pytest.mark.parametrize(
    ("alpha", "message"),
    [
        (lambda h: h + 1.0, "alpha\\(0\\) = 0"),
        (lambda h: -h, "strictly increasing"),
        (lambda h: h * h, "strictly increasing"),
        (lambda h: np.exp(h) - 1.0, "not finite"),
        (-1.0, "positive"),
        ("fast", "number or a callable"),
    ],
)
def test_invalid_class_k_functions_are_rejected(alpha, message):
    with pytest.raises((ValueError, TypeError), match=message):
        as_class_k(alpha)


def test_valid_class_k_functions_are_accepted():
    assert as_class_k(2.0)(3.0) == 6.0
    assert as_class_k(power(1.0, 3.0))(-2.0) == -8.0
    assert as_class_k(lambda h: h**3 + h)(1.0) == 2.0
    assert linear(0.5).name == "linear(0.5)"


def test_exponential_cbf_needs_positive_poles():
    with pytest.raises(ValueError, match="positive"):
        ExponentialCBF(double_integrator_system(), lambda x: 1.0 - x[0], [1.0, -2.0])


def _lie_by_finite_differences(system, h_fun, x, eps=1e-6):
    def grad(fun, point):
        return np.array(
            [(fun(point + eps * e) - fun(point - eps * e)) / (2 * eps) for e in np.eye(len(point))]
        )

    return grad(h_fun, x) @ system.f(x), grad(h_fun, x) @ system.g(x), grad


@given(
    px=finite,
    py=finite,
    theta=st.floats(-np.pi, np.pi),
    v=st.floats(-2, 2),
    a1=st.floats(0.1, 5),
    a2=st.floats(0.1, 5),
)
def test_hocbf_row_matches_finite_differences(px, py, theta, v, a1, a2):
    system = unicycle_system()
    obstacle = CircularObstacle(0.7, -0.3, 0.4)
    barrier = obstacle_barriers(system, [obstacle], (a1, a2))[0]
    x = np.array([px, py, theta, v])

    def h(s):
        return (s[0] - obstacle.x) ** 2 + (s[1] - obstacle.y) ** 2 - obstacle.radius**2

    lf_h, _, grad = _lie_by_finite_differences(system, h, x)

    def psi1(s):
        g = np.array([2 * (s[0] - obstacle.x), 2 * (s[1] - obstacle.y), 0, 0])
        return g @ system.f(s) + a1 * h(s)

    lf_psi1 = grad(psi1, x) @ system.f(x)
    lg_psi1 = grad(psi1, x) @ system.g(x)
    a, b, h_value = barrier.row(x)
    assert h_value == pytest.approx(h(x), abs=1e-9)
    np.testing.assert_allclose(barrier.psi(x), [h(x), lf_h + a1 * h(x)], atol=1e-5)
    np.testing.assert_allclose(a, -lg_psi1, atol=1e-4 * (1 + np.abs(lg_psi1).max()))
    assert b == pytest.approx(lf_psi1 + a2 * psi1(x), abs=1e-4 * (1 + abs(b)))


@given(v=st.floats(0, 40), z=st.floats(0, 200), gamma=st.floats(0.1, 5))
def test_numeric_and_symbolic_acc_barriers_agree(v, z, gamma):
    params = ACCParameters()
    symbolic_system = acc_system(params)
    numeric_system = ControlAffineSystem(
        symbolic_system.f, symbolic_system.g, 2, 1, name="acc-numeric"
    )
    symbolic = acc_barrier(symbolic_system, params, gamma)
    numeric = ControlBarrierFunction(
        numeric_system,
        lambda x: x[1] - params.time_headway * x[0],
        gamma,
        gradient=lambda x: np.array([-params.time_headway, 1.0]),
    )
    x = np.array([v, z])
    a_s, b_s, h_s = symbolic.row(x)
    a_n, b_n, h_n = numeric.row(x)
    np.testing.assert_allclose(a_s, a_n, rtol=1e-12)
    assert b_s == pytest.approx(b_n, rel=1e-12, abs=1e-12)
    assert h_s == pytest.approx(h_n)


def test_numeric_barrier_needs_a_gradient():
    params = ACCParameters()
    symbolic_system = acc_system(params)
    numeric_system = ControlAffineSystem(symbolic_system.f, symbolic_system.g, 2, 1)
    with pytest.raises(ValueError, match="gradient"):
        ControlBarrierFunction(numeric_system, lambda x: x[1] - 1.8 * x[0])


def test_acc_uses_the_published_parameters_and_dynamics():
    params = ACCParameters()
    assert (params.mass, params.f0, params.f1, params.f2) == (1650.0, 0.1, 5.0, 0.25)
    assert (params.lead_speed, params.desired_speed, params.gravity) == (13.89, 24.0, 9.81)
    assert params.force_bound == pytest.approx(0.3 * 1650 * 9.81)
    system = acc_system(params)
    x, u = np.array([20.0, 50.0]), np.array([1000.0])
    drag = 0.1 + 5.0 * 20.0 + 0.25 * 20.0**2
    np.testing.assert_allclose(system.xdot(x, u), [(1000.0 - drag) / 1650.0, 13.89 - 20.0])
    a, b, h = acc_barrier(system, params, 2.0).row(x)
    assert h == pytest.approx(50.0 - 1.8 * 20.0)
    # -L_g h u <= L_f h + alpha(h), with L_g h = -1.8 / m and L_f h = (v0 - v) + 1.8 F_r / m
    np.testing.assert_allclose(a, [1.8 / 1650.0])
    assert b == pytest.approx((13.89 - 20.0) + 1.8 * drag / 1650.0 + 2.0 * h)
