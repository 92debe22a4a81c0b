"""RSS safe distances: closed forms, a worst-case simulation oracle, the ad-rss reference
implementation, and the danger-threshold rule."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from verifiers.rss import (
    PairState,
    ProperResponse,
    RSSConfig,
    RSSParameters,
    dangerous,
    safe_distance_opposite_direction,
    safe_distance_same_direction,
    safe_lateral_distance,
)

EGO, OTHER = RSSConfig().ego, RSSConfig().others


# ad-physics compares physical values to within 1e-3 (Distance.cPrecisionValue): around zero
# its branches (clip at zero, a vehicle at rest, no acceleration) go either way for values
# that small, so inputs are exactly zero or at least 1e-2 from it, and results within 1e-3 of
# zero on both sides count as equal
AD_PHYSICS_PRECISION = 1e-3


def numbers(low: float, high: float) -> st.SearchStrategy[float]:
    """Floats rounded to 1e-6 (ad-rss refuses subnormal numbers as out of its limits), and
    exactly zero within 1e-2 of it (see AD_PHYSICS_PRECISION)."""
    return st.floats(low, high).map(lambda x: 0.0 if abs(x) < 1e-2 else round(x, 6))


speeds = numbers(0.0, 40.0)
lateral_speeds = numbers(-2.0, 2.0)
parameters = st.builds(
    lambda rho, a, bc, extra1, extra2, la, lb, mu, cap: RSSParameters(
        rho, a, bc + extra1, bc + extra1 + extra2, bc, la, lb, mu, cap
    ),
    numbers(0.1, 3.0),
    numbers(0.0, 5.0),
    numbers(0.5, 4.0),
    numbers(0.0, 3.0),
    numbers(0.0, 4.0),
    numbers(0.0, 1.0),
    numbers(0.1, 2.0),
    numbers(0.0, 1.0),
    numbers(5.0, 60.0),
)


@given(v_front=speeds, v_rear=speeds, front=parameters, rear=parameters)
def test_same_direction_is_the_papers_formula_below_the_speed_cap(v_front, v_rear, front, rear):
    rho, a = rear.response_time, rear.accel_max
    assume(v_rear + a * rho <= rear.max_speed_on_acceleration)
    paper = (
        v_rear * rho
        + 0.5 * a * rho**2
        + (v_rear + rho * a) ** 2 / (2 * rear.brake_min)
        - v_front**2 / (2 * front.brake_max)
    )
    got = safe_distance_same_direction(v_front, v_rear, front, rear)
    assert np.isclose(got, max(paper, 0.0), rtol=1e-12, atol=1e-9)


def worst_case_min_gap(gap, v_front, v_rear, front, rear, dt=2e-4):
    """Simulate RSS's worst case: the rear vehicle accelerates (capped) for its response time,
    then brakes at brake_min; the front one brakes at brake_max. The smallest gap reached."""
    t_end = rear.response_time + (v_rear + rear.accel_max * rear.response_time) / rear.brake_min
    t = np.arange(0.0, t_end + dt, dt)
    cap = max(rear.max_speed_on_acceleration, v_rear)
    v_r = np.empty_like(t)
    speed = v_rear
    for i, ti in enumerate(t):  # piecewise: accelerate (capped), then brake to a stop
        v_r[i] = speed
        accel = rear.accel_max if ti < rear.response_time else -rear.brake_min
        speed = min(max(speed + accel * dt, 0.0), cap)
    x_r = np.concatenate([[0.0], np.cumsum(v_r[:-1] * dt)])
    v_f = np.maximum(v_front - front.brake_max * t, 0.0)
    x_f = gap + np.concatenate([[0.0], np.cumsum(v_f[:-1] * dt)])
    return float((x_f - x_r).min())


@given(v_front=speeds, v_rear=st.floats(1.0, 40.0))
def test_the_safe_distance_is_exactly_enough_in_the_worst_case(v_front, v_rear):
    front, rear = OTHER, EGO
    safe = float(safe_distance_same_direction(v_front, v_rear, front, rear))
    tolerance = 0.05 + 0.01 * safe  # the simulation's Euler error
    assert worst_case_min_gap(safe + tolerance, v_front, v_rear, front, rear) >= 0
    if safe > 2 * tolerance:
        assert worst_case_min_gap(safe - tolerance, v_front, v_rear, front, rear) < 0


@given(v=speeds, w=speeds, dv=st.floats(0.1, 5.0))
def test_safe_distances_grow_with_the_closing_speeds(v, w, dv):
    assert safe_distance_same_direction(v, w + dv, OTHER, EGO) >= safe_distance_same_direction(
        v, w, OTHER, EGO
    )
    assert safe_distance_same_direction(v + dv, w, OTHER, EGO) <= safe_distance_same_direction(
        v, w, OTHER, EGO
    )
    assert safe_distance_opposite_direction(v + dv, w, EGO, OTHER) > (
        safe_distance_opposite_direction(v, w, EGO, OTHER)
    )


@given(left=lateral_speeds, right=lateral_speeds, dv=st.floats(0.01, 1.0))
def test_the_lateral_distance_grows_as_the_pair_closes_in(left, right, dv):
    base = safe_lateral_distance(left, right, EGO, OTHER)
    assert safe_lateral_distance(left + dv, right, EGO, OTHER) >= base
    assert safe_lateral_distance(left, right - dv, EGO, OTHER) >= base
    assert base >= 0


def test_vectorised_calls_match_one_by_one():
    rng = np.random.default_rng(0)
    v_front, v_rear = rng.uniform(0, 40, 500), rng.uniform(0, 40, 500)
    batch = safe_distance_same_direction(v_front, v_rear, OTHER, EGO)
    single = [
        float(safe_distance_same_direction(f, r, OTHER, EGO))
        for f, r in zip(v_front, v_rear, strict=True)
    ]
    np.testing.assert_allclose(batch, single, rtol=1e-14, atol=0)  # SIMD sums round apart
    lat = safe_lateral_distance(rng.uniform(-2, 2, (4, 5)), 0.3, EGO, OTHER)
    assert lat.shape == (4, 5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(response_time=0.0), "response_time"),
        (dict(brake_min=9.0), "brake_min_correct <= brake_min <= brake_max"),
        (dict(brake_min_correct=-3.0), "positive"),
        (dict(lateral_fluctuation_margin=2.0), "lateral_fluctuation_margin"),
        (dict(accel_max=float("nan")), "finite"),
    ],
)
def test_bad_parameters_are_refused_with_the_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RSSParameters(**kwargs)


# -- the reference implementation ---------------------------------------------------------


def _ad_rss():
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import ad_rss
    except ImportError as exc:  # pragma: no cover - where the wheel cannot be installed
        pytest.skip(f"the ad-rss wheel is not installable here ({exc}); the oracle is skipped")
    return ad_rss


def _reference_state(ad, p: RSSParameters, v_lon: float, v_lat: float):
    """ad-rss's RelativeObjectState for one vehicle (its braking is signed: negative)."""
    P, W = ad.physics, ad.rss.world
    d = W.RssDynamics()
    d.alpha_lon.accel_max = P.Acceleration(p.accel_max)
    d.alpha_lon.brake_max = P.Acceleration(-p.brake_max)
    d.alpha_lon.brake_min = P.Acceleration(-p.brake_min)
    d.alpha_lon.brake_min_correct = P.Acceleration(-p.brake_min_correct)
    d.alpha_lat.accel_max = P.Acceleration(p.lateral_accel_max)
    d.alpha_lat.brake_min = P.Acceleration(-p.lateral_brake_min)
    d.lateral_fluctuation_margin = P.Distance(p.lateral_fluctuation_margin)
    d.response_time = P.Duration(p.response_time)
    d.max_speed_on_acceleration = P.Speed(p.max_speed_on_acceleration)
    d.min_longitudinal_safety_distance = P.Distance(p.min_longitudinal_distance)
    u = d.unstructured_settings  # validated even by the structured formulas
    u.pedestrian_turning_radius, u.drive_away_max_angle = P.Distance(2.0), P.Angle(2.4)
    u.vehicle_yaw_rate_change, u.vehicle_min_radius = P.AngularAcceleration(0.3), P.Distance(3.5)
    u.vehicle_trajectory_calculation_step = P.Duration(0.2)
    for name in (
        "vehicle_front_intermediate_yaw_rate_change_ratio_steps",
        "vehicle_continue_forward_intermediate_yaw_rate_change_ratio_steps",
        "pedestrian_continue_forward_intermediate_heading_change_ratio_steps",
        "pedestrian_front_intermediate_heading_change_ratio_steps",
    ):
        setattr(u, name, 3)
    u.vehicle_brake_intermediate_acceleration_steps = 1
    u.pedestrian_brake_intermediate_acceleration_steps = 3
    s = ad.rss.core.RelativeObjectState()
    s.object_type, s.dynamics = W.ObjectType.OtherVehicle, d
    velocity = s.structured_object_state.velocity
    velocity.speed_lon_min = velocity.speed_lon_max = P.Speed(v_lon)
    velocity.speed_lat_min = velocity.speed_lat_max = P.Speed(v_lat)
    s.structured_object_state.is_in_correct_lane = True
    s.structured_object_state.distance_to_enter_intersection = P.Distance(0.0)
    s.structured_object_state.distance_to_leave_intersection = P.Distance(1000.0)
    o = s.unstructured_object_state
    o.yaw, o.steering_angle, o.yaw_rate = P.Angle(0.0), P.Angle(0.0), P.AngularVelocity(0.0)
    o.dimension.length, o.dimension.width = P.Distance(4.0), P.Distance(2.0)
    o.center_point.x, o.center_point.y = P.Distance(0.0), P.Distance(0.0)
    o.speed_range.minimum = o.speed_range.maximum = P.Speed(float(np.hypot(v_lon, v_lat)))
    return s


def _reference(ad, function, first, second) -> float:
    out = ad.physics.Distance(0.0)
    assert function(first, second, out), "ad-rss refused the input"
    return float(out.toBaseType)


@given(v1=speeds, v2=speeds, lat1=lateral_speeds, lat2=lateral_speeds, p1=parameters, p2=parameters)
def test_every_formula_matches_the_ad_rss_reference_implementation(v1, v2, lat1, lat2, p1, p2):
    ad = _ad_rss()
    assume(p1.response_time <= 10 and p2.response_time <= 10)
    s1, s2 = _reference_state(ad, p1, v1, lat1), _reference_state(ad, p2, v2, lat2)
    structured = ad.rss.structured
    cases = [
        (
            safe_distance_same_direction(v1, v2, p1, p2),  # 1 leads, 2 follows
            _reference(ad, structured.calculateSafeLongitudinalDistanceSameDirection, s1, s2),
        ),
        (
            safe_distance_opposite_direction(v1, v2, p1, p2),  # 1 in its correct lane
            _reference(ad, structured.calculateSafeLongitudinalDistanceOppositeDirection, s1, s2),
        ),
        (
            safe_lateral_distance(lat1, lat2, p1, p2),  # 1 on the left
            _reference(ad, structured.calculateSafeLateralDistance, s1, s2),
        ),
    ]
    for ours, reference in cases:
        if abs(float(ours)) < AD_PHYSICS_PRECISION and abs(reference) < AD_PHYSICS_PRECISION:
            continue  # both zero to ad-physics, which cannot tell values within 1e-3 apart
        assert abs(float(ours) - reference) <= 1e-6 * max(1.0, abs(reference))


# -- dangerous situations and the proper response ------------------------------------------


@given(lon=st.floats(-50, 50), lat=st.floats(-3, 3))
def test_dangerous_needs_both_directions_unsafe(lon, lat):
    assert bool(dangerous(lon, lat)) == (lon <= 0 and lat <= 0)


def test_the_response_is_in_the_direction_that_was_safe_before_the_danger():
    rule = ProperResponse(EGO)
    # a car ahead in the next lane: longitudinally too close but laterally safe...
    assert rule.update([PairState("car", -5.0, 1.0, other_on_left=True)]).is_safe
    # ...drifts towards the ego: dangerous; lateral was the last to go, so respond laterally
    bounds = rule.update([PairState("car", -5.0, -0.2, other_on_left=True)])
    assert bounds.dangerous_ids == ("car",)
    assert bounds.longitudinal == (-EGO.brake_max, EGO.accel_max)
    assert (
        bounds.lateral_left == -EGO.lateral_brake_min
        and bounds.lateral_right == EGO.lateral_accel_max
    )
    # a car in the ego's lane closing in from far ahead: longitudinal went last: brake
    rule.reset()
    rule.update([PairState("lead", 10.0, -1.0, same_lane_overlap=True)])
    bounds = rule.update([PairState("lead", -1.0, -1.0, same_lane_overlap=True)])
    assert bounds.longitudinal == (-EGO.brake_max, -EGO.brake_min)
    assert bounds.lateral_left == bounds.lateral_right == EGO.lateral_accel_max


def test_a_car_first_seen_dangerous_in_the_ego_lane_is_a_longitudinal_conflict():
    bounds = ProperResponse(EGO).update([PairState("new", -1.0, -1.0, same_lane_overlap=True)])
    assert bounds.longitudinal[1] == -EGO.brake_min
    assert bounds.lateral_right == EGO.lateral_accel_max
    unknown = ProperResponse(EGO).update([PairState("new", -1.0, -1.0)])  # no history: both
    assert unknown.longitudinal[1] == -EGO.brake_min and unknown.lateral_right < 0


def test_a_vehicle_behind_asks_no_braking_and_oncoming_traffic_asks_brake_min_correct():
    behind = ProperResponse(EGO).update([PairState("tail", -1.0, -1.0, ego_behind=False)])
    assert behind.longitudinal[1] == EGO.accel_max and not behind.is_safe
    oncoming = ProperResponse(EGO).update([PairState("truck", -1.0, -1.0, opposite=True)])
    assert oncoming.longitudinal[1] == -EGO.brake_min_correct
