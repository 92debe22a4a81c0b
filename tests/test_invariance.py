"""Forward invariance in closed loop: filtered runs stay safe; the same runs unfiltered do not.

The filtered runs use ``hold="continuous"`` (the feedback evaluated at every integrator stage),
the setting CBF invariance is proved in; sampled-data runs are covered in test_discrete.py.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from controllers.nominal import cruise_force, double_integrator_track, unicycle_go_to
from verifiers import FilterConfig, SafetyFilter
from verifiers.cbf.simulation import closed_loop
from verifiers.systems import (
    ACCParameters,
    CircularObstacle,
    acc_barrier,
    acc_system,
    double_integrator_system,
    obstacle_barriers,
    position_limit_barriers,
    unicycle_system,
)

PARAMS = ACCParameters()
ACC = acc_system(PARAMS)
ACC_GAIN = 0.5
ACC_FILTER = SafetyFilter(
    ACC,
    [acc_barrier(ACC, PARAMS, ACC_GAIN)],
    FilterConfig(
        n_inputs=1,
        weight=1.0 / PARAMS.mass**2,
        lower=-PARAMS.force_bound,
        upper=PARAMS.force_bound,
    ),
)


@given(v=st.floats(0.0, 24.0), extra_gap=st.floats(0.0, 60.0))
def test_acc_filter_keeps_the_headway(v, extra_gap):
    # Sampled safe states that the force bound can keep safe: h >= 0 and, where the ego is
    # faster than the lead, enough headway to brake (v - v_lead <= gamma h). Beyond that set the
    # CBF-QP with the +-0.3 m g bound is known to become infeasible (Ames et al. 2017).
    h0 = max(0.0, (v - PARAMS.lead_speed) / ACC_GAIN) + extra_gap
    x0 = np.array([v, PARAMS.time_headway * v + h0])
    run = closed_loop(
        ACC, x0, lambda x: cruise_force(x, PARAMS), 0.02, 1500, ACC_FILTER, hold="continuous"
    )
    assert run.min_barrier >= -1e-6
    assert (run.status != "infeasible").all()
    assert (np.abs(run.applied) <= PARAMS.force_bound + 1e-9).all()
    raw = closed_loop(ACC, x0, lambda x: cruise_force(x, PARAMS), 0.02, 1500, monitor=ACC_FILTER)
    assert raw.min_barrier < -1.0  # cruising at 24 m/s behind a 13.89 m/s lead closes the gap


UNICYCLE = unicycle_system()
OBSTACLES = [CircularObstacle(2.0, 0.1, 0.6), CircularObstacle(4.0, -0.5, 0.5)]
UNICYCLE_FILTER = SafetyFilter(
    UNICYCLE,
    obstacle_barriers(UNICYCLE, OBSTACLES, (2.0, 2.0)),
    FilterConfig(n_inputs=2, lower=[-2.0, -3.0], upper=[2.0, 3.0]),
)
GOAL = np.array([6.0, 0.0])


@given(
    y=st.floats(-0.25, 0.25),
    theta=st.floats(-0.3, 0.3),
    v=st.floats(0.0, 1.0),
)
def test_unicycle_filter_avoids_every_obstacle(y, theta, v):
    x0 = np.array([-0.5, y, theta, v])
    assert all(b.initially_safe(x0) for b in UNICYCLE_FILTER.barriers)

    def nominal(x):
        return unicycle_go_to(x, GOAL, cruise_speed=1.5)

    run = closed_loop(UNICYCLE, x0, nominal, 0.02, 450, UNICYCLE_FILTER, hold="continuous")
    assert run.min_barrier >= -1e-6
    assert (run.status != "infeasible").all()
    raw = closed_loop(UNICYCLE, x0, nominal, 0.02, 450, monitor=UNICYCLE_FILTER)
    assert raw.min_barrier < 0  # the straight line to the goal crosses the first obstacle


DOUBLE_INTEGRATOR = double_integrator_system()
LIMITS = (-1.0, 1.0)
DI_FILTER = SafetyFilter(
    DOUBLE_INTEGRATOR,
    position_limit_barriers(DOUBLE_INTEGRATOR, *LIMITS, (1.5, 1.5)),
    FilterConfig(n_inputs=1, lower=-5.0, upper=5.0),
)


@given(p=st.floats(-0.9, 0.9), v=st.floats(-1.0, 1.0), target=st.floats(1.5, 4.0))
def test_hocbf_keeps_the_double_integrator_within_its_position_limits(p, v, target):
    x0 = np.array([p, v])
    if not all(b.initially_safe(x0) for b in DI_FILTER.barriers):
        return  # outside the invariant set {psi_0 >= 0, psi_1 >= 0}: no guarantee is claimed
    run = closed_loop(
        DOUBLE_INTEGRATOR,
        x0,
        lambda x: double_integrator_track(x, target),
        0.02,
        500,
        DI_FILTER,
        hold="continuous",
    )
    assert run.min_barrier >= -1e-6
    assert run.states[:, 0].max() <= LIMITS[1] + 1e-6
    raw = closed_loop(
        DOUBLE_INTEGRATOR,
        x0,
        lambda x: double_integrator_track(x, target),
        0.01,
        1000,
        monitor=DI_FILTER,
    )
    assert raw.states[:, 0].max() > LIMITS[1]
