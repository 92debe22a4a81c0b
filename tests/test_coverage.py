"""Coverage of a reference set by sampling: the Wilson interval against its formula and its
bounds, nested boxes' volume ratio found, and RSS's safe set inside the following pair's
viability kernel (none of its samples outside) covering part of it."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.problems.coverage import coverage, wilson_interval
from verifiers.certify.problems.following import least_gap
from verifiers.certify.problems.sets import Box
from verifiers.rss.distances import safe_distance_same_direction
from verifiers.rss.parameters import RSSParameters


@given(st.integers(0, 500), st.integers(0, 500))
def test_the_wilson_interval_holds_the_estimate_within_zero_and_one(successes, extra):
    trials = successes + extra
    low, high = wilson_interval(successes, trials)
    assert 0.0 <= low <= high <= 1.0
    if trials:
        assert low <= successes / trials <= high


def test_the_wilson_interval_matches_its_formula_on_known_cases():
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(3, 2)


def test_coverage_of_nested_boxes_finds_their_volume_ratio():
    box = Box([0.0, 0.0], [1.0, 1.0])
    outer = Box([0.0, 0.0], [0.8, 1.0]).contains  # 80 % of the box
    inner = Box([0.0, 0.0], [0.4, 1.0]).contains  # half of the outer one
    found = coverage(inner, outer, box, 20_000, seed=3)
    low, high = found.interval
    assert low <= 0.5 <= high and found.outside == 0
    assert coverage(outer, inner, box, 20_000, seed=3).outside > 0


def test_rss_safe_set_covers_part_of_the_kernel_and_never_leaves_it():
    rear, front = RSSParameters(brake_max=8.0), RSSParameters(brake_max=8.0)
    box = Box([0.0, 0.0, 0.0], [100.0, 30.0, 30.0])  # gap m, ego and other speed m/s

    def rss_safe(x):
        return x[:, 0] >= safe_distance_same_direction(x[:, 2], x[:, 1], front, rear)

    def kernel(x):
        return least_gap(x[:, 0], x[:, 1], x[:, 2], 8.0, 8.0) >= 0

    found = coverage(rss_safe, kernel, box, 20_000, seed=0)
    assert found.outside == 0  # RSS's follower is more cautious than braking hardest
    assert 0.3 < found.fraction < 1.0
