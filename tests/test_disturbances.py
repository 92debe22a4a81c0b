"""Disturbances, held inputs and face kinds in barrier problems: the Lie derivative's best input
and worst disturbance against a brute-force search over the boxes, torch against numpy, the
branch and bound's lower bounds against samples, the faces' proofs, and the problem file's
round trip and refusals."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.bounds.barrier_models import NetworkBarrier, PolynomialBarrier
from verifiers.certify.bounds.branch_and_bound import flow_lower_bound, prove_barrier
from verifiers.certify.bounds.network import MLP
from verifiers.certify.learner import lie_derivative_torch
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.problems.files import problem_from_data, problem_to_data
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import Box
from verifiers.certify.sampling import condition_margins

PAIR = problem("following_pair")


def _network(seed: int) -> NetworkBarrier:
    rng = np.random.default_rng(seed)
    layers = tuple((rng.normal(size=(o, i)) / np.sqrt(i), rng.normal(size=o))
                   for i, o in itertools.pairwise([3, 10, 10, 1]))  # fmt: skip
    scale = np.diag(1.0 / (PAIR.domain.high - PAIR.domain.low))
    first, *rest = layers
    return NetworkBarrier(MLP(((first[0] @ scale, first[1]), *rest), "tanh"))


@given(st.integers(0, 10_000))
def test_the_lie_derivative_takes_the_best_input_and_the_worst_disturbance(seed):
    rng = np.random.default_rng(seed)
    x = PAIR.domain.sample(50, rng)
    gradient = rng.normal(size=(50, 3))
    inputs = np.linspace(PAIR.input_box.low[0], PAIR.input_box.high[0], 23)
    disturbances = np.linspace(PAIR.disturbance_box.low[0], PAIR.disturbance_box.high[0], 17)
    drift, g, h = PAIR.field(x), PAIR.inputs[0](x), PAIR.disturbances[0](x)
    # rates[i, j, k]: grad B . x' at point i with input j and disturbance k
    rates = np.einsum("id,ijkd->ijk", gradient, drift[:, None, None]
                      + g[:, None, None] * inputs[None, :, None, None]
                      + h[:, None, None] * disturbances[None, None, :, None])  # fmt: skip
    one = PAIR.rate(x[0], [inputs[3]], [disturbances[2]])  # the problem's own rate, once
    assert np.isclose(rates[0, 3, 2], gradient[0] @ one)
    best_of_worst = rates.min(axis=2).max(axis=1)  # the grid holds both ends of each box
    np.testing.assert_allclose(PAIR.lie_derivative(gradient, x), best_of_worst, atol=1e-9)
    held = rates[:, 0].min(axis=1)  # inputs[0] is the held braking
    assert PAIR.held_input == (inputs[0],)
    np.testing.assert_allclose(PAIR.lie_derivative(gradient, x, held=True), held, atol=1e-9)


@given(st.integers(0, 10_000), st.booleans())
def test_the_torch_lie_derivative_is_the_numpy_one(seed, held):
    rng = np.random.default_rng(seed)
    x, gradient = PAIR.domain.sample(40, rng), rng.normal(size=(40, 3))
    mine = lie_derivative_torch(PAIR, torch.as_tensor(gradient), torch.as_tensor(x), held)
    np.testing.assert_allclose(mine.numpy(), PAIR.lie_derivative(gradient, x, held), atol=1e-9)


@given(st.integers(0, 10_000), st.floats(0.01, 0.5), st.booleans())
def test_the_flow_lower_bounds_hold_against_the_worst_disturbance(seed, width, held):
    rng = np.random.default_rng(seed)
    barrier = _network(seed)
    span = PAIR.domain.high - PAIR.domain.low
    low = rng.uniform(PAIR.domain.low, PAIR.domain.high - width * span, size=(4, 3))
    high = low + width * span
    bound = flow_lower_bound(PAIR, barrier, 0.3, held=held)(low, high)
    for k in range(4):
        points = rng.uniform(low[k], high[k], size=(300, 3))
        values = barrier(points)
        margin = PAIR.lie_derivative(barrier.gradient(points), points, held) + 0.3 * values
        assert (margin[values >= 0] >= bound[k]).all()


def test_the_held_condition_is_searched_and_proven_beside_the_flow():
    margins = condition_margins(PAIR, _network(0), _network(0).gradient, 1e-3, 0.2)
    assert set(margins) == {"initial", "unsafe", "flow", "held"}
    # B = d - 1.5 - v_e^2 / 10 + v_o^2 / 20: holding 6 m/s^2 raises it whatever the other
    # does (braking at up to 8 m/s^2, it stops within v_o^2 / 16 m); on a smaller domain, with
    # sets it separates
    d, v_e, v_o = (Polynomial.variable(i, 3) for i in range(3))
    barrier = PolynomialBarrier(d - 1.5 - v_e**2 * (1 / 10) + v_o**2 * (1 / 20))
    posed = replace(PAIR, domain=Box([0.0, 2.0, 0.0], [30.0, 20.0, 20.0]),
                    initial=Box([25.0, 2.0, 0.0], [30.0, 12.0, 20.0]),
                    unsafe=Box([0.0, 2.0, 0.0], [1.0, 20.0, 1.0]))  # fmt: skip
    proofs = prove_barrier(posed, barrier, 0.0, 1e-3, max_boxes=100_000)
    assert proofs["held"].proven and proofs["flow"].proven
    harder = replace(posed, disturbance_box=Box([-11.0], [0.0]))  # brakes harder than 10
    refuted = prove_barrier(harder, barrier, 0.0, 1e-3, max_boxes=100_000)
    assert refuted["flow"].status == "refuted" and "held" not in refuted
    point = refuted["flow"].counterexample[None]
    assert barrier(point)[0] >= 0 and harder.lie_derivative(barrier.gradient(point), point)[0] < 0


def _still_square(faces: tuple) -> BarrierProblem:
    """Nothing moves on the unit square; initial near ``x = 1``, unsafe near ``x = 0``."""
    return BarrierProblem("still", Box([0.0, 0.0], [1.0, 1.0]), Box([0.8, 0.0], [1.0, 0.2]),
                          Box([0.0, 0.0], [0.2, 1.0]), VectorField.parse(["0", "0"], "xy"),
                          faces=faces)  # fmt: skip


@pytest.mark.parametrize(
    ("high_x", "proven"), [("inside", False), ("closed", True), ("handover", True)]
)
def test_an_inside_face_needs_the_barrier_non_negative_on_all_of_it(high_x, proven):
    x, y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)
    barrier = PolynomialBarrier(x - 0.5 - 3.0 * y**2)  # negative at (1, 1)
    system = _still_square((("outside", high_x), ("closed", "closed")))
    proofs = prove_barrier(system, barrier, 0.0, 1e-3, max_boxes=5000)
    assert proofs["flow"].proven and proofs["inside_domain"].proven == proven
    if not proven:
        point = proofs["inside_domain"].counterexample
        assert point[0] == 1.0 and barrier(point[None])[0] < 0
    # B = x - 1/2 meets the outside face y = 1 (where x >= 1/2): refuted there
    outside = prove_barrier(
        _still_square((("outside", "closed"), ("closed", "outside"))),
        PolynomialBarrier(x - 0.5 + 0.0 * y),
        0.0,
        1e-3,
        max_boxes=5000,
    )
    point = outside["inside_domain"].counterexample
    assert outside["inside_domain"].status == "refuted" and point[1] == 1.0 and point[0] >= 0.5


def test_a_problem_with_nothing_to_prove_on_its_faces_holds_inside_domain():
    x = Polynomial.variable(0, 2)
    system = _still_square((("closed", "closed"), ("closed", "closed")))
    proofs = prove_barrier(system, PolynomialBarrier(x - 0.5 + 0.0 * Polynomial.variable(1, 2)),
                           0.0, 1e-3)  # fmt: skip
    assert proofs["inside_domain"].proven and proofs["inside_domain"].boxes_examined == 0


def test_the_problem_file_keeps_disturbances_faces_and_the_held_input():
    data = problem_to_data(PAIR)
    assert problem_to_data(problem_from_data(data)) == data
    assert data["faces"][1] == ["handover", "closed"] and data["held_input"] == [-6.0]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"faces": [["outside", "open"], ["closed", "closed"], ["closed", "closed"]]}, "faces[0]"),
        ({"faces": [["outside", "inside"]]}, "one [low, high] pair per variable"),
        ({"held_input": [-9.0]}, "held_input must be one value per input, inside input_box"),
        ({"held_input": [-6.0, 0.0]}, "held_input"),
        ({"disturbance_box": None}, "disturbances and disturbance_box go together"),
    ],
)
def test_a_malformed_problem_is_refused_saying_which_field(change, message):
    data = {**problem_to_data(PAIR), **change}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        problem_from_data(data)
