"""State sets: samples lie in their set, outer covers hold every sample, and the box
classification the covers rest on is sound (checked against dense sampling of each box), box by
box and in batches."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.problems.sets import IN, OUT, Ball, Box, HalfSpace, PolynomialSet

DOMAIN = Box([-2.0, -2.0], [2.0, 2.0])
X, Y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)


def reference_sets():
    """The kinds of set, and their combinations, in the plane."""
    disc = Ball([-0.5, 0.5], 0.4)
    square = Box([0.0, 1.0], [1.0, 2.0])
    below = HalfSpace([1.0, 1.0], 0.0)
    return {
        "box": square,
        "ball": disc,
        "half-space": below,
        "union": disc | square,
        "intersection": below & Ball([0.0, 0.0], 1.0),
        "difference": Box([-1.0, -1.0], [1.0, 1.0]) - disc,
        "polynomial": PolynomialSet(-(X + Y**2)),  # barr_1's unsafe set x + y^2 <= 0
        "union of differences": (Box([-1.0, -1.0], [1.0, 1.0]) - disc) | (square - disc),
    }


SETS = reference_sets()


@pytest.mark.parametrize("name", SETS)
def test_samples_lie_in_the_set_and_the_domain(name):
    points = SETS[name].sample(500, np.random.default_rng(0), DOMAIN)
    assert points.shape == (500, 2)
    assert SETS[name].contains(points).all()
    assert DOMAIN.contains(points).all()


@pytest.mark.parametrize("name", SETS)
def test_the_outer_cover_holds_every_sample(name):
    boxes = SETS[name].cover(DOMAIN, depth=6)
    points = SETS[name].sample(2000, np.random.default_rng(1), DOMAIN)
    inside = np.any([box.contains(points) for box in boxes], axis=0)
    assert inside.all()


@given(
    st.sampled_from(sorted(SETS)),
    st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    st.tuples(st.floats(0.01, 1.5), st.floats(0.01, 1.5)),
)
def test_the_classification_of_a_box_is_sound(name, corner, size):
    box = Box(np.array(corner), np.array(corner) + np.array(size))
    place = SETS[name].classify(box)
    grid = np.stack(np.meshgrid(*[np.linspace(lo, hi, 15) for lo, hi in zip(box.low, box.high,
                                  strict=True)]), axis=-1).reshape(-1, 2)  # fmt: skip
    inside = SETS[name].contains(grid)
    if place == "in":
        assert inside.all()
    elif place == "out":
        assert not inside.any()


@given(st.sampled_from(sorted(SETS)), st.integers(0, 2**32 - 1))
def test_the_batched_classification_is_the_box_by_box_one(name, seed):
    """``classify_boxes`` (what branch and bound uses) against ``classify`` of each box, and
    both against dense samples (the sound-classification test above, for a batch)."""
    rng = np.random.default_rng(seed)
    low = rng.uniform(-2, 2, size=(40, 2))
    high = low + rng.uniform(0.0, 1.5, size=(40, 2))  # flat boxes (faces) too
    high[:5, 0] = low[:5, 0]
    codes = SETS[name].classify_boxes(low, high)
    places = [SETS[name].classify(Box(lo, hi)) for lo, hi in zip(low, high, strict=True)]
    assert [("out", "partial", "in")[c] for c in codes] == places
    for lo, hi, code in zip(low, high, codes, strict=True):
        inside = SETS[name].contains(rng.uniform(lo, hi, size=(200, 2)))
        assert (code != IN or inside.all()) and (code != OUT or not inside.any())


def test_a_ball_is_sampled_uniformly():
    ball = Ball(np.zeros(3), 2.0)
    points = ball.sample(20_000, np.random.default_rng(2))
    assert ball.contains(points).all()
    inner = (np.linalg.norm(points, axis=1) <= 1.0).mean()  # volume fraction (1/2)^3
    assert abs(inner - 0.125) < 0.01


@given(st.floats(0.1, 1.9), st.integers(0, 2**32 - 1))
def test_a_union_samples_uniformly_however_its_parts_overlap(overlap, seed):
    """Parts drawn by volume, a point of two parts kept half the time: the share of samples in
    the overlap is the overlap's share of the union's area."""
    union = Box([0.0, 0.0], [2.0, 1.0]) | Box([2.0 - overlap, 0.0], [4.0 - overlap, 1.0])
    points = union.sample(40_000, np.random.default_rng(seed))
    inside = (points[:, 0] >= 2.0 - overlap) & (points[:, 0] <= 2.0)
    assert union.contains(points).all()
    assert abs(inside.mean() - overlap / (4.0 - overlap)) < 0.015


def test_a_union_of_far_apart_small_parts_samples_each_part():
    union = Ball([-9.0, -9.0], 0.01) | Ball([9.0, 9.0], 0.02) | Box([0.0, 0.0], [0.01, 0.01])
    points = union.sample(20_000, np.random.default_rng(0), Box([-10, -10], [10, 10]))
    areas = np.array([np.pi * 0.01**2, np.pi * 0.02**2, 0.01**2])
    assert union.contains(points).all()
    # the balls' areas are estimated from 1024 draws each: a few percent
    assert abs((points[:, 0] > 5).mean() - areas[1] / areas.sum()) < 0.03


def test_misuse_says_what_is_wrong():
    with pytest.raises(ValueError, match="unbounded"):
        HalfSpace([1.0, 0.0], 0.0).sample(10, np.random.default_rng(0))
    with pytest.raises(ValueError, match="low <= high"):
        Box([1.0], [0.0])
    with pytest.raises(ValueError, match="one dimension"):
        Ball([0.0], 1.0) | Ball([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="shape"):
        Ball([0.0, 0.0], 1.0).contains(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="fell in"):
        (Ball([0.0, 0.0], 1.0) & Ball([5.0, 5.0], 1.0)).sample(10, np.random.default_rng(0))


def described(description, points: np.ndarray) -> np.ndarray:
    """Whether each point satisfies every polynomial of some conjunction."""
    return np.any([np.all([g(points) >= 0 for g in conj], axis=0) for conj in description], axis=0)


@pytest.mark.parametrize("name", SETS)
def test_the_polynomial_description_is_the_set(name):
    """Off the boundary (a null set for random points), the description holds exactly where the
    set does; a difference is described by its closure, the same off the boundary."""
    points = np.random.default_rng(3).uniform(-2, 2, size=(5000, 2))
    np.testing.assert_array_equal(described(SETS[name].description(), points),
                                  SETS[name].contains(points))  # fmt: skip
