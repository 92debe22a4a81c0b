"""The discrete-time barrier condition h(x[k+1]) >= (1 - gamma) h(x[k]) for sampled systems."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers import CBFQPFilter, DiscreteTimeBarrier, FilterConfig, SampledCBF
from verifiers.systems import ACCParameters, acc_system, double_integrator_system

DI = double_integrator_system()


@given(
    p=st.floats(-2, 2),
    v=st.floats(-2, 2),
    a=st.floats(-5, 5),
    a_ref=st.floats(-5, 5),
    gamma=st.floats(0.01, 1.0),
)
def test_sampled_row_is_exact_for_a_linear_system(p, v, a, a_ref, gamma):
    barrier = SampledCBF(DI, lambda x: 1.0 - x[0] - 0.3 * x[1], gamma, dt=0.05)
    x = np.array([p, v])
    row_a, row_b = barrier.row(x, np.array([a_ref]))
    expected = barrier.margin(x, np.array([a]))
    assert row_b - row_a @ np.array([a]) == pytest.approx(expected, abs=1e-9)
    x_next = DI.step(x, np.array([a]), 0.05)
    h = lambda s: 1.0 - s[0] - 0.3 * s[1]  # noqa: E731
    assert expected == pytest.approx(h(x_next) - (1 - gamma) * h(x), abs=1e-12)


@given(v=st.floats(0, 24), extra=st.floats(0, 40))
def test_sampled_acc_stays_safe_at_every_sample(v, extra):
    params = ACCParameters()
    system = acc_system(params)
    dt, gamma = 0.1, 0.05
    barrier = SampledCBF(system, lambda x: x[1] - params.time_headway * x[0], gamma, dt)
    qp = CBFQPFilter(
        FilterConfig(
            n_inputs=1,
            weight=1 / params.mass**2,
            lower=-params.force_bound,
            upper=params.force_bound,
        )
    )
    x = np.array([v, params.time_headway * v + max(0.0, 2.5 * (v - params.lead_speed)) + extra])
    worst = np.inf
    for _ in range(300):
        u_nom = np.array([params.rolling_resistance(x[0]) + params.mass * (24.0 - x[0])])
        a, b = barrier.row(x, u_nom)
        result = qp.solve(u_nom, a[None, :], np.array([b]))
        assert result.ok, result.message
        x = system.step(x, result.action, dt)
        worst = min(worst, barrier.value(x))
    assert worst >= -1e-6


def test_candidate_margins_check_each_action():
    barrier = DiscreteTimeBarrier(lambda x: 1.0 - x[0], gamma=0.5)
    x = np.array([0.0])
    next_states = np.array([[0.2], [0.5], [0.8]])
    np.testing.assert_allclose(barrier.candidate_margins(x, next_states), [0.3, 0.0, -0.3])
    assert barrier.margin(x, np.array([0.4])) == pytest.approx(0.1)


@pytest.mark.parametrize("gamma", [0.0, -0.1, 1.5])
def test_gamma_outside_zero_one_is_rejected(gamma):
    with pytest.raises(ValueError, match="gamma"):
        DiscreteTimeBarrier(lambda x: x[0], gamma)
