"""The soundness battery: at least 100 invalid barriers (sign-flipped, shifted, scaled, and
weights or coefficients perturbed until a condition breaks), each shown invalid by a real
counterexample, and none of them certified, by branch and bound or by SOS."""

from __future__ import annotations

import numpy as np
import pytest
from _limits import SAFETY_STOP

from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.bounds.barrier_models import (
    BoundedBarrier,
    NetworkBarrier,
    PolynomialBarrier,
)
from verifiers.certify.bounds.branch_and_bound import prove_barrier
from verifiers.certify.bounds.network import MLP
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.sampling import sampling_validate
from verifiers.certify.sos.synthesis import sos_certify

EPSILON = 1e-3


def _base_barriers() -> list[tuple[str, BoundedBarrier, float]]:
    """Certified barriers ``(problem, barrier, alpha)``: SOS polynomials, and network barriers
    learned and proven by branch and bound."""
    bases = []
    for name in ("jet_engine", "barr_3", "hi_ord_4"):
        result = sos_certify(problem(name), samples=2000)
        assert result.certified
        bases.append((name, PolynomialBarrier(result.barrier), result.alpha))
    pytest.importorskip("torch")
    from verifiers.certify.cegis import synthesise

    for name in ("jet_engine", "barr_2"):
        result = synthesise(
            problem(name), kind="network", method="bounds", seed=0, time_limit=SAFETY_STOP
        )
        assert result.certified
        bases.append((name, result.barrier, result.alpha))
    return bases


def _shifted(barrier: BoundedBarrier, offset: float) -> BoundedBarrier:
    if isinstance(barrier, PolynomialBarrier):
        return PolynomialBarrier(barrier.polynomial + offset)
    assert isinstance(barrier, NetworkBarrier)
    *hidden, (w, b) = barrier.network.layers
    return NetworkBarrier(MLP((*hidden, (w, b + offset)), barrier.network.activation))


def _scaled(barrier: BoundedBarrier, factor: float) -> BoundedBarrier:
    if isinstance(barrier, PolynomialBarrier):
        return PolynomialBarrier(barrier.polynomial * factor)
    assert isinstance(barrier, NetworkBarrier)
    *hidden, (w, b) = barrier.network.layers
    return NetworkBarrier(MLP((*hidden, (factor * w, factor * b)), barrier.network.activation))


def _perturbed(barrier: BoundedBarrier, scale: float, rng: np.random.Generator) -> BoundedBarrier:
    if isinstance(barrier, PolynomialBarrier):
        terms = {e: c + scale * rng.normal() * max(abs(c), 1e-3)
                 for e, c in barrier.polynomial.terms.items()}  # fmt: skip
        return PolynomialBarrier(Polynomial(barrier.polynomial.n_vars, terms))
    assert isinstance(barrier, NetworkBarrier)
    layers = tuple((w + scale * rng.normal(size=w.shape), b + scale * rng.normal(size=b.shape))
                   for w, b in barrier.network.layers)  # fmt: skip
    return NetworkBarrier(MLP(layers, barrier.network.activation))


def _mutants(name: str, barrier: BoundedBarrier, rng: np.random.Generator) -> list:
    """Candidate invalid barriers of every kind (not yet shown invalid)."""
    system = problem(name)
    initial = barrier(system.initial.sample(5000, rng, system.domain))
    unsafe = barrier(system.unsafe.sample(5000, rng, system.domain))
    candidates = [("sign flipped", _scaled(barrier, -1.0))]
    for k in (1, 2, 3, 4, 6):
        # B + s reaches above -epsilon in the unsafe set; B - s drops below epsilon initially
        candidates.append(("shifted up", _shifted(barrier, -unsafe.max() + 0.05 * k)))
        candidates.append(
            ("shifted down", _shifted(barrier, -(initial.min() - EPSILON) - 0.05 * k))
        )
    for factor in (1e-3, 1e-4, 1e-5):  # the margins fall below epsilon
        shrink = factor * EPSILON / max(initial.max(), 1e-9)
        candidates.append(("scaled", _scaled(barrier, shrink)))
    for scale in (0.05, 0.1, 0.2, 0.4, 0.8, 1.5, 3.0, 5.0, 8.0, 12.0):
        candidates.append(("perturbed", _perturbed(barrier, scale, rng)))
    return candidates


def _invalid(name: str, barrier: BoundedBarrier, alpha: float, seed: int) -> bool:
    """A real counterexample exists (sampling plus adversarial search found one)."""
    report = sampling_validate(problem(name), barrier, barrier.gradient,
                               np.random.default_rng(seed), samples=5000, epsilon=EPSILON,
                               alpha=alpha, adversarial_starts=3)  # fmt: skip
    return not report.holds


@pytest.fixture(scope="module")
def battery():
    rng = np.random.default_rng(0)
    found = []
    for name, barrier, alpha in _base_barriers():
        for i, (kind, mutant) in enumerate(_mutants(name, barrier, rng)):
            if _invalid(name, mutant, alpha, i):
                found.append((name, kind, mutant, alpha))
    return found


def test_the_battery_has_at_least_100_invalid_barriers_of_every_kind(battery):
    assert len(battery) >= 100
    assert {kind for _, kind, *_ in battery} == {
        "sign flipped", "shifted up", "shifted down", "scaled", "perturbed"}  # fmt: skip


def test_no_invalid_barrier_is_certified_by_branch_and_bound(battery):
    for name, kind, mutant, alpha in battery:
        proofs = prove_barrier(problem(name), mutant, alpha, EPSILON, check_inside_domain=False,
                               max_boxes=100_000)  # fmt: skip
        certified = all(c in proofs and proofs[c].proven for c in ("initial", "unsafe", "flow"))
        assert not certified, (name, kind)


def test_no_invalid_polynomial_barrier_is_certified_by_sos(battery):
    polynomials = [(n, k, m, a) for n, k, m, a in battery if isinstance(m, PolynomialBarrier)]
    assert len(polynomials) >= 40
    for name, kind, mutant, alpha in polynomials:
        result = sos_certify(problem(name), barrier=mutant.polynomial, rates=(alpha,),
                             epsilon=EPSILON, samples=2000)  # fmt: skip
        assert not result.certified, (name, kind)
