"""The torch learners and the learner-verifier loop: exported barriers evaluate as the torch
models do (values and autograd gradients), the losses vanish on a valid barrier and not on an
invalid one, and the loop certifies problems soundly, with counterexamples joining the data."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from _limits import SAFETY_STOP  # noqa: E402

from verifiers.certify.cegis import synthesise  # noqa: E402
from verifiers.certify.learner import (  # noqa: E402
    LossWeights,
    NetworkBarrierModel,
    PolynomialBarrierModel,
    barrier_losses,
)
from verifiers.certify.problems.catalogue import problem  # noqa: E402


@pytest.mark.parametrize("kind", ["network", "polynomial"])
@pytest.mark.parametrize("name", ["barr_2", "unicycle_obstacle"])
def test_the_exported_barrier_matches_the_model_and_its_autograd_gradient(kind, name):
    torch.manual_seed(0)
    system = problem(name)
    model = (NetworkBarrierModel(system, activation="softplus") if kind == "network"
             else PolynomialBarrierModel(system, degree=3))  # fmt: skip
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.3 * torch.randn_like(p))
    points = system.domain.sample(50, np.random.default_rng(1))
    x = torch.as_tensor(points, dtype=torch.float64).requires_grad_(True)
    value = model(x)
    (gradient,) = torch.autograd.grad(value.sum(), x)
    barrier = model.export()
    np.testing.assert_allclose(barrier(points), value.detach().numpy(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(barrier.gradient(points), gradient.numpy(), rtol=1e-7, atol=1e-8)


def test_the_losses_vanish_on_a_valid_barrier_and_not_on_its_negation():
    system = problem("jet_engine")
    model = PolynomialBarrierModel(system, degree=1)
    # B = -(z_x + z_y) / 2 with z = (x - 0.55) / 0.45: >= 0.11 on the initial box [0.1, 0.5]^2
    # and <= -0.33 on the unsafe box [0.7, 1]^2
    with torch.no_grad():
        model.coefficients.zero_()
        model.coefficients[1] = -0.5
        model.coefficients[2] = -0.5
    rng = np.random.default_rng(0)
    data = {
        "initial": system.initial.sample(500, rng, system.domain),
        "unsafe": system.unsafe.sample(500, rng, system.domain),
        "domain": system.domain.sample(1000, rng),
    }
    tensors = {k: torch.as_tensor(v) for k, v in data.items()}
    weights = LossWeights(margin=0.05, flow_margin=0.0, alpha=0.0)
    losses = barrier_losses(model, system, tensors, weights)
    assert float(losses["initial"].detach()) == 0 and float(losses["unsafe"].detach()) == 0
    with torch.no_grad():
        model.coefficients.mul_(-1)
    flipped = barrier_losses(model, system, tensors, weights)
    assert float(flipped["initial"].detach()) > 0 and float(flipped["unsafe"].detach()) > 0


@pytest.mark.parametrize(("level", "pull"), [(-0.1, 0.0), (0.05, -LossWeights().alpha)])
def test_below_zero_the_flow_loss_does_not_pull_the_barrier_up(level, pull):
    """A constant ``B`` (``grad B = 0``, as at an equilibrium) misses the flow margin everywhere:
    where ``B >= 0`` the loss raises ``B`` (its gradient in the constant is ``-alpha`` per
    sample), but in the belt below zero it asks the level sets' condition only and leaves ``B``
    alone (``alpha B`` would raise it towards ``flow_margin / alpha``, into the unsafe set)."""
    system = problem("barr_1")
    model = PolynomialBarrierModel(system, degree=1)
    with torch.no_grad():
        model.coefficients.zero_()
        model.coefficients[0] = level
    points = torch.as_tensor(system.domain.sample(1000, np.random.default_rng(0)))
    data = {"initial": points[:1], "unsafe": points[:1], "domain": points}
    losses = barrier_losses(model, system, data, LossWeights())
    assert float(losses["flow"].detach()) > 0
    (gradient,) = torch.autograd.grad(losses["flow"], model.coefficients)
    assert float(gradient[0]) == pytest.approx(pull * 1000 / 1001)


@pytest.mark.parametrize("name", ["jet_engine", "barr_2"])
def test_the_loop_certifies_a_network_barrier_by_bounds(name):
    system = problem(name)
    result = synthesise(system, kind="network", method="bounds", seed=0, time_limit=SAFETY_STOP)
    assert result.certified
    assert all(result.proofs[c].proven for c in ("initial", "unsafe", "flow"))
    # the certificate holds on fresh dense samples
    rng = np.random.default_rng(7)
    barrier = result.barrier
    assert (barrier(system.initial.sample(50_000, rng, system.domain)) >= result.epsilon).all()
    assert (barrier(system.unsafe.sample(50_000, rng, system.domain)) <= -result.epsilon).all()
    points = system.domain.sample(100_000, rng)
    values = barrier(points)
    margin = system.lie_derivative(barrier.gradient(points), points) + result.alpha * values
    assert (margin[values >= 0] >= 0).all()


@pytest.mark.parametrize("seed", [107, 108])
def test_barr_1_certifies_in_few_rounds(seed):
    """These seeds needed 6 rounds while the belt's ``alpha B`` pulled ``B`` up at the origin
    (an equilibrium on the unsafe set's boundary): the barrier's zero level stuck to it."""
    result = synthesise(problem("barr_1"), kind="network", method="bounds", seed=seed,
                        time_limit=SAFETY_STOP)  # fmt: skip
    assert result.certified and result.iterations <= 2


def test_the_loop_certifies_a_learned_polynomial_by_sos():
    result = synthesise(problem("jet_engine"), kind="polynomial", method="sos", seed=0,
                        degree=2, weights=LossWeights(alpha=0.0))  # fmt: skip
    assert result.certified and result.sos is not None and result.sos.certified


def test_counterexamples_join_the_data_until_the_loop_ends():
    """One epoch per round cannot learn barr_1: every round adds counterexamples."""
    result = synthesise(problem("barr_1"), kind="network", method="bounds", seed=0,
                        iterations=3, epochs=1, time_limit=30)  # fmt: skip
    assert not result.certified and result.iterations == 3
    assert result.counterexamples and {c for c, _ in result.counterexamples} <= {
        "initial", "unsafe", "flow"}  # fmt: skip


def test_misuse_is_refused():
    system = problem("jet_engine")
    with pytest.raises(ValueError, match="method must be one of"):
        synthesise(system, method="proof")
    with pytest.raises(ValueError, match="kind='polynomial'"):
        synthesise(system, kind="network", method="sos")
    with pytest.raises(ValueError, match="activation"):
        NetworkBarrierModel(system, activation="relu")


def test_the_face_samples_lie_on_the_domain_faces_and_train_b_negative_there():
    from verifiers.certify.cegis import _sample_data

    system = problem("barr_2")
    data = _sample_data(system, np.random.default_rng(0), 500, faces=True)
    on_face = np.isclose(data["faces"], system.domain.low) | np.isclose(
        data["faces"], system.domain.high)  # fmt: skip
    assert on_face.any(axis=1).all() and system.domain.contains(data["faces"]).all()
    assert "faces" not in _sample_data(system, np.random.default_rng(0), 500, faces=False)
    torch.manual_seed(0)
    model = NetworkBarrierModel(system)
    tensors = {k: torch.as_tensor(v) for k, v in data.items()}
    with torch.no_grad():
        model.network[-1].bias.fill_(10.0)  # B > 0 everywhere: the faces' loss is large
    assert float(barrier_losses(model, system, tensors, LossWeights())["faces"]) > 1.0
    with torch.no_grad():
        model.network[-1].bias.fill_(-10.0)  # B < -margin everywhere: it vanishes
    assert float(barrier_losses(model, system, tensors, LossWeights())["faces"]) == 0.0


def test_require_invariant_certifies_only_with_inside_domain_and_feeds_its_counterexample_back(
    monkeypatch,
):
    from verifiers.certify import cegis
    from verifiers.certify.bounds.branch_and_bound import ConditionProof

    system = problem("jet_engine")
    face_point = system.domain.low.copy()

    def proofs(*args, **kwargs):
        done = {n: ConditionProof(n, "proven", 1, 1, 0, 0.0, None, 0.0)
                for n in ("initial", "unsafe", "flow")}  # fmt: skip
        done["inside_domain"] = ConditionProof("inside_domain", "refuted", 0, 1, 0, np.inf,
                                               face_point, 0.0)  # fmt: skip
        return done

    monkeypatch.setattr(cegis, "prove_barrier", proofs)
    plain = synthesise(system, method="bounds", iterations=2, time_limit=SAFETY_STOP)
    assert plain.certified and plain.iterations == 1  # inside_domain is only reported
    strict = synthesise(system, method="bounds", iterations=6, time_limit=SAFETY_STOP,
                        require_invariant=True)  # fmt: skip
    assert not strict.certified and strict.iterations == 6
    assert ("inside_domain", face_point.tolist()) in strict.counterexamples
