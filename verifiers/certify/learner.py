"""Learned barrier functions (torch): an MLP (tanh or softplus) or a polynomial over a monomial
basis, trained by losses on samples of the problem's sets.

Both models read the state normalised to the domain (``(x - centre) / half-width``, so every
coordinate lies in ``[-1, 1]``) and export to the verifiers' barriers with the normalisation folded
in: the MLP into its first layer (:class:`~verifiers.certify.bounds.barrier_models.NetworkBarrier`),
the polynomial by substitution
(:class:`~verifiers.certify.bounds.barrier_models.PolynomialBarrier`).

Losses, each a mean hinge (``relu``) over its samples, with margins larger than the ones the
certificate states so that the verifiers have room (``B >= 0`` safe):

- initial: ``B >= margin``; unsafe: ``B <= -margin``; faces (when the data has points on the
  domain's ``outside`` faces, to keep ``{B >= 0}`` inside the domain): ``B <= -margin``, and on
  its ``inside`` faces ``B >= margin``;
- flow: ``grad B . f + best input + alpha max(B, 0) >= flow_margin`` on domain samples where
  ``B >= -belt``, with the best input of a control-affine system in closed form (or the held
  input, where the problem has one) and the worst disturbance. Where
  ``B >= 0`` it is the condition; the belt trains a little beyond: at a sample where
  ``B = b < 0`` it is the condition of the barrier ``B - b`` at its zero (``grad B . f``: the
  level set through the sample is not left). With ``alpha B`` there, an equilibrium in the belt
  (``f = 0``) would ask ``B >= flow_margin / alpha`` and pull ``B`` up, against the unsafe loss
  when the equilibrium lies on the unsafe set's boundary (barr_1's origin).

The field is evaluated from its text with torch, so gradients flow through it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial, monomials
from verifiers.certify.bounds.barrier_models import NetworkBarrier, PolynomialBarrier
from verifiers.certify.bounds.network import MLP
from verifiers.certify.problems.problem import BarrierProblem

ACTIVATION_MODULES = {"tanh": torch.nn.Tanh, "softplus": torch.nn.Softplus}


class _Normalised(torch.nn.Module):
    """Holds the domain's centre and half-widths."""

    def __init__(self, problem: BarrierProblem) -> None:
        super().__init__()
        domain = problem.domain
        centre = 0.5 * (domain.low + domain.high)
        half = 0.5 * (domain.high - domain.low)
        self.register_buffer("centre", torch.as_tensor(centre, dtype=torch.float64))
        self.register_buffer("width", torch.as_tensor(np.maximum(half, 1e-12), dtype=torch.float64))

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        """``(x - centre) / half-width``."""
        return (x - self.centre) / self.width


class NetworkBarrierModel(_Normalised):
    """``B(x) = MLP((x - c) / h)``, hidden layers of the given widths and activation."""

    def __init__(
        self, problem: BarrierProblem, hidden: tuple[int, ...] = (16, 16), activation: str = "tanh"
    ) -> None:
        super().__init__(problem)
        if activation not in ACTIVATION_MODULES or not hidden:
            raise ValueError(f"activation must be one of {sorted(ACTIVATION_MODULES)} and "
                             "hidden at least one width")  # fmt: skip
        layers: list[torch.nn.Module] = []
        width = problem.dim
        for size in hidden:
            layers += [torch.nn.Linear(width, size), ACTIVATION_MODULES[activation]()]
            width = size
        layers.append(torch.nn.Linear(width, 1))
        self.network = torch.nn.Sequential(*layers).double()
        self.activation = activation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``B`` at points ``(N, n)``: ``(N,)``."""
        return self.network(self.normalise(x))[:, 0]

    def export(self) -> NetworkBarrier:
        """The network in raw coordinates, for the verifiers."""
        mlp = MLP.from_torch(self.network)
        (w, b), rest = mlp.layers[0], mlp.layers[1:]
        half, centre = self.width.numpy(), self.centre.numpy()
        first = (w / half, b - (w / half) @ centre)
        return NetworkBarrier(MLP((first, *rest), mlp.activation))


class PolynomialBarrierModel(_Normalised):
    """``B(x) = sum_k c_k m_k((x - c) / h)`` over the monomials of degree at most ``degree``."""

    def __init__(self, problem: BarrierProblem, degree: int = 4) -> None:
        super().__init__(problem)
        if degree < 1:
            raise ValueError("a polynomial barrier needs degree >= 1")
        self.basis = monomials(problem.dim, degree)
        self.exponents = torch.tensor(self.basis, dtype=torch.float64)
        self.coefficients = torch.nn.Parameter(torch.zeros(len(self.basis), dtype=torch.float64))
        with torch.no_grad():
            self.coefficients[0] = 0.1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``B`` at points ``(N, n)``: ``(N,)``."""
        z = self.normalise(x)
        features = torch.prod(z[:, None, :] ** self.exponents[None], dim=2)
        return features @ self.coefficients

    def export(self) -> PolynomialBarrier:
        """The polynomial in raw coordinates, for the verifiers (SOS or bounds)."""
        n = len(self.basis[0])
        scaled = [
            (Polynomial.variable(i, n) - float(self.centre[i])) * (1.0 / float(self.width[i]))
            for i in range(n)
        ]
        total = Polynomial.constant(0.0, n)
        for exponents, c in zip(self.basis, self.coefficients.detach().tolist(), strict=True):
            term = Polynomial.constant(c, n)
            for variable, k in zip(scaled, exponents, strict=True):
                if k:
                    term = term * variable**k
            total = total + term
        return PolynomialBarrier(total)


def _torch_field(field: VectorField, x: torch.Tensor) -> torch.Tensor:
    columns = list(x.T)
    values = [e.evaluate(columns, torch) for e in field.expressions]
    return torch.stack([torch.as_tensor(v, dtype=x.dtype).expand(len(x)) for v in values], dim=1)


def lie_derivative_torch(
    problem: BarrierProblem, gradient: torch.Tensor, x: torch.Tensor, held: bool = False
) -> torch.Tensor:
    """The torch counterpart of :meth:`BarrierProblem.lie_derivative` (differentiable)."""
    value = (gradient * _torch_field(problem.field, x)).sum(dim=1)
    for g, lo, hi in zip(problem.inputs, *problem.input_bounds(held), strict=True):
        along = (gradient * _torch_field(g, x)).sum(dim=1)
        value = value + torch.maximum(float(lo) * along, float(hi) * along)
    if problem.disturbance_box is not None:
        for h, lo, hi in zip(problem.disturbances, problem.disturbance_box.low,
                             problem.disturbance_box.high, strict=True):  # fmt: skip
            along = (gradient * _torch_field(h, x)).sum(dim=1)
            value = value + torch.minimum(float(lo) * along, float(hi) * along)
    return value


@dataclass(frozen=True)
class LossWeights:
    """The losses' margins and the flow condition's rate (module docstring).

    Attributes:
        margin: the initial and unsafe margins trained for.
        flow_margin: the flow margin trained for.
        alpha: the class-K rate (1/s, >= 0).
        belt: how far below zero the flow condition is trained (on the level sets there).
    """

    margin: float = 0.05
    flow_margin: float = 0.02
    alpha: float = 0.2
    belt: float = 0.2


def barrier_losses(
    model: torch.nn.Module,
    problem: BarrierProblem,
    data: dict[str, torch.Tensor],
    weights: LossWeights,
) -> dict[str, torch.Tensor]:
    """The losses on ``data`` (``initial``, ``unsafe``, ``domain`` and, optionally, ``faces``
    points, on the ``outside`` faces, and ``inside_faces`` points). With a held input the flow
    is trained with it held (the stronger condition: it implies the best input's)."""
    initial = torch.relu(weights.margin - model(data["initial"])).mean()
    unsafe = torch.relu(model(data["unsafe"]) + weights.margin).mean()
    faces = {}
    if len(data.get("faces", ())):
        faces["faces"] = torch.relu(model(data["faces"]) + weights.margin).mean()
    if len(data.get("inside_faces", ())):
        faces["inside_faces"] = torch.relu(weights.margin - model(data["inside_faces"])).mean()
    x = data["domain"].clone().requires_grad_(True)
    value = model(x)
    (gradient,) = torch.autograd.grad(value.sum(), x, create_graph=True)
    # alpha max(B, 0): below zero, the condition of the level set through the sample (above)
    lie = lie_derivative_torch(problem, gradient, x, held=problem.held_input is not None)
    flow_margin = lie + weights.alpha * torch.relu(value)
    relevant = (value.detach() >= -weights.belt).double()
    flow = (torch.relu(weights.flow_margin - flow_margin) * relevant).sum() / (relevant.sum() + 1.0)
    return {"initial": initial, "unsafe": unsafe, "flow": flow, **faces}


@dataclass(frozen=True)
class TrainingResult:
    """The training's end: the final total loss, the epochs run, and whether the deadline
    stopped it before its epochs were done."""

    loss: float
    epochs: int
    stopped: bool


def train(
    model: torch.nn.Module,
    problem: BarrierProblem,
    data: dict[str, torch.Tensor],
    weights: LossWeights,
    epochs: int = 500,
    learning_rate: float = 1e-2,
    deadline: float | None = None,
) -> TrainingResult:
    """Full-batch Adam on the summed losses, for ``epochs`` steps (fewer only when the loss
    reaches zero, or at the safety stop ``deadline``, a ``time.perf_counter()`` value)."""
    optimiser = torch.optim.Adam(model.parameters(), lr=learning_rate)
    total = torch.tensor(0.0)
    for epoch in range(epochs):
        if deadline is not None and time.perf_counter() > deadline:
            return TrainingResult(float(total.detach()), epoch, True)
        optimiser.zero_grad()
        losses = barrier_losses(model, problem, data, weights)
        total = sum(losses.values())
        if float(total.detach()) == 0.0:
            return TrainingResult(0.0, epoch, False)
        total.backward()
        optimiser.step()
    return TrainingResult(float(total.detach()), epochs, False)


def make_model(problem: BarrierProblem, kind: str, **options) -> torch.nn.Module:
    """A ``network`` or ``polynomial`` barrier model for the problem."""
    if kind == "network":
        return NetworkBarrierModel(problem, **options)
    if kind == "polynomial":
        return PolynomialBarrierModel(problem, **options)
    raise ValueError(f"kind must be 'network' or 'polynomial', got {kind!r}")
