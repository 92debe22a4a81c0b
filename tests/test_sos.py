"""Sum of squares: the program finds Gram matrices of SOS polynomials, refuses polynomials that
are not SOS (negative somewhere, or non-negative but not SOS), its re-proof catches tampered
numbers, and the barrier synthesis certifies the polynomial benchmark problems with barriers
that hold on dense samples."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.sos.program import DecisionPolynomial, SOSProgram, monomials, s_procedure
from verifiers.certify.sos.synthesis import sos_certify

X, Y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)


def _sos_status(polynomial: Polynomial) -> tuple[str, SOSProgram]:
    program = SOSProgram(polynomial.n_vars)
    program.require_sos(DecisionPolynomial.of(polynomial), "p")
    return program.solve(), program


def test_monomials_are_every_exponent_up_to_the_degree():
    basis = monomials(3, 2)
    assert len(basis) == 10 and len(set(basis)) == 10
    assert all(sum(m) <= 2 for m in basis)
    assert monomials(2, 2, min_degree=2) == [(2, 0), (1, 1), (0, 2)]


@given(st.lists(st.floats(-2, 2), min_size=9, max_size=9), st.floats(0.01, 1.0))
def test_a_sum_of_squares_is_found_and_re_proven(entries, ridge):
    basis = monomials(2, 1)  # 1, x, y
    root = np.array(entries).reshape(3, 3)
    gram = root @ root.T + ridge * np.eye(3)
    terms: dict = {}
    for i, a in enumerate(basis):
        for j, b in enumerate(basis):
            key = tuple(p + q for p, q in zip(a, b, strict=True))
            terms[key] = terms.get(key, 0.0) + gram[i, j]
    status, program = _sos_status(Polynomial(2, terms))
    assert status == "optimal"
    assert all(check.proven for check in program.check())


@pytest.mark.parametrize(
    "polynomial",
    [
        -(X**2) - 1.0,  # negative everywhere
        X**2 - 2 * X * Y,  # indefinite
        X**4 * Y**2 + X**2 * Y**4 - 3 * X**2 * Y**2 + 1.0,  # Motzkin: >= 0 but not SOS
    ],
    ids=["negative", "indefinite", "motzkin"],
)
def test_a_polynomial_that_is_not_sos_is_refused(polynomial):
    status, program = _sos_status(polynomial)
    if status == "optimal":  # a solver may claim it: the re-proof must then refuse it
        assert not all(check.proven for check in program.check())
    else:
        assert status.startswith("infeasible") or status.startswith("solver_error")


def test_the_re_proof_catches_tampered_numbers():
    status, program = _sos_status((X - Y) ** 2 + 0.1 * X**2 + 0.5)
    assert status == "optimal" and all(c.proven for c in program.check())
    gram = program.sos[0].gram
    gram.value = gram.value + 0.1 * np.eye(len(gram.value))  # z'Qz no longer matches p
    assert not program.check()[0].proven


@pytest.mark.parametrize(("offset", "feasible"), [(0.5, True), (1.5, False)])
def test_the_s_procedure_proves_positivity_on_a_set_only(offset, feasible):
    x = Polynomial.variable(0, 1)
    program = SOSProgram(1)
    s_procedure(program, DecisionPolynomial.of(x - offset), [(x - 1.0) * (2.0 - x)], "p")
    status = program.solve()
    proven = status == "optimal" and all(c.proven for c in program.check())
    assert proven == feasible


def test_decision_polynomials_evaluate_like_their_values():
    program = SOSProgram(2)
    free = program.free_polynomial(2)
    expression = (free * (X + 2.0) - free.derivative(0) + 3.0) * 0.5
    free.coefficients.value = np.arange(1.0, 7.0)
    b = free.value()
    expected = (b * (X + 2.0) - b.derivative(0) + 3.0) * 0.5
    points = np.random.default_rng(0).normal(size=(20, 2))
    np.testing.assert_allclose(expression.value()(points), expected(points))


@pytest.mark.parametrize("name", ["jet_engine", "barr_3", "hi_ord_4"])
def test_synthesis_certifies_polynomial_problems_and_dense_samples_agree(name):
    system = problem(name)
    result = sos_certify(system, degrees=(2, 4), samples=5000)
    assert result.certified, result.attempts
    barrier = result.barrier
    rng = np.random.default_rng(1)
    assert (barrier(system.initial.sample(20_000, rng, system.domain)) >= result.epsilon).all()
    assert (barrier(system.unsafe.sample(20_000, rng, system.domain)) <= -result.epsilon).all()
    points = system.domain.sample(20_000, rng)
    gradient = np.stack([barrier.derivative(i)(points) for i in range(system.dim)], axis=1)
    flow = (gradient * system.field(points)).sum(axis=1) + result.alpha * barrier(points)
    assert flow.min() >= -1e-9


def test_a_wrong_barrier_is_not_certified_and_a_non_polynomial_field_is_refused():
    system = problem("jet_engine")
    good = sos_certify(system, degrees=(2,), samples=2000)
    assert good.certified
    assert not sos_certify(system, barrier=-good.barrier, samples=2000).certified
    with pytest.raises(ValueError, match="non-polynomial field"):
        sos_certify(problem("barr_2"))


def test_the_multipliers_make_each_remainder_non_negative_everywhere():
    """B - epsilon - sum sigma_j g_j is SOS, so non-negative on the whole plane (not only on the
    set), and every multiplier is itself non-negative."""
    system = problem("jet_engine")
    result = sos_certify(system, degrees=(2,), samples=2000)
    points = np.random.default_rng(3).uniform(-5, 5, size=(5000, 2))
    (conjunction,) = system.initial.description()
    remainder = result.barrier - result.epsilon
    for j, g in enumerate(conjunction):
        sigma = result.multipliers[f"initial[0]: sigma_{j}"]
        assert (sigma(points) >= -1e-9).all()
        remainder = remainder - sigma * g
    assert (remainder(points) >= -1e-9).all()
