"""Learning the scene barrier (:mod:`~shield.highway.scene_barrier`) with torch, from the
labelled sets of :mod:`~shield.highway.scene_data`, by hinge losses on its three conditions
(``B = min(U, epsilon)`` in barrier units, ``U`` the network, capped as the barrier is; each
loss is 0 exactly where its condition holds with the margin). ``U`` is the least pair term
``min_i phi_i``. The safe and collision losses take the pair terms and ``U`` themselves (the same
hinges as on ``B``, since the cap is ``epsilon``, but with a gradient where ``U`` is above the
cap: a collision state there must still be pushed down); the decrease loss takes ``B``:

- ``safe``: ``mean(relu(epsilon - phi_i(x)))`` over every vehicle ``i`` of the safe states
  (``B >= epsilon`` exactly when every pair term is: the hinge on each pushes up every pair
  that falls short, not only the least);
- ``unsafe``: ``mean(relu(epsilon + min_j phi_j(x)))`` over the collision states, ``j`` over
  the vehicles whose box overlaps the ego's (every collision state has one): 0 exactly where one
  of them has ``phi_j <= -epsilon``, which makes ``B <= -epsilon``. The least over every vehicle
  would be ``B`` itself, but its gradient would then go to whichever pair is lowest, often a
  vehicle the safe states share (a collision state is a safe one with its nearest vehicle moved
  onto the ego), pulling that pair down while the safe hinge pushes it up;
- ``decrease``: ``mean(relu((1 - gamma) B(x) - B(x+)))`` over the allowed transitions, the
  discrete-time barrier condition ``B(x+) >= (1 - gamma) B(x)`` (``0 < gamma <= 1``), which
  keeps ``{B >= 0}`` invariant along them.

Full-batch Adam over a fixed number of epochs (never a clock), deterministic for a seed on one
thread. torch is imported inside the functions: the rest of the library needs
none of it. Training can go on from a barrier (``start``), as the counterexample rounds of
:mod:`~shield.highway.scene_refinement` do.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .scene_barrier import PAIR_FEATURES, SceneBarrier, pair_features
from .scene_data import SceneSets

if TYPE_CHECKING:
    import torch

LOSSES = ("safe", "unsafe", "decrease")
ABSENT = 1e6  # barrier units: U of a state with no vehicle in training (numpy's is inf)


@dataclass(frozen=True)
class SceneTraining:
    """The learner's settings: ``hidden`` layer widths (tanh), ``epochs`` of full-batch Adam at
    ``learning_rate`` with L2 ``weight_decay`` (>= 0), the margin ``epsilon`` (barrier units,
    > 0) and the decrease rate ``gamma`` (``0 < gamma <= 1``, per policy step)."""

    hidden: tuple[int, ...] = (32, 32)
    epochs: int = 1500
    learning_rate: float = 3e-3
    weight_decay: float = 1e-4
    epsilon: float = 1.0
    gamma: float = 0.5

    def __post_init__(self) -> None:
        if not (self.hidden and all(int(n) >= 1 for n in self.hidden)):
            raise ValueError(f"hidden must hold positive layer widths, got {self.hidden}")
        if not (self.epochs >= 1 and self.learning_rate > 0 and self.epsilon > 0
                and self.weight_decay >= 0):  # fmt: skip
            raise ValueError("need epochs >= 1, learning_rate > 0, epsilon > 0, weight_decay >= 0")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")

    def as_dict(self) -> dict[str, Any]:
        """The settings as JSON-ready values."""
        return {**asdict(self), "hidden": list(self.hidden)}


def hinge_losses(
    b_safe: torch.Tensor,
    b_unsafe: torch.Tensor,
    b_before: torch.Tensor,
    b_after: torch.Tensor,
    epsilon: float,
    gamma: float,
) -> dict[str, torch.Tensor]:
    """The three hinge losses of the module docstring, from the pair terms of the safe states
    (``b_safe``, one value per present vehicle), the least overlapping pair's on the collision
    states (``b_unsafe``) and the barrier's on the transitions' states before and after (an empty
    set's loss is 0)."""
    import torch

    def mean(values: torch.Tensor) -> torch.Tensor:
        return values.mean() if values.numel() else values.sum()

    return {
        "safe": mean(torch.relu(epsilon - b_safe)),
        "unsafe": mean(torch.relu(epsilon + b_unsafe)),
        "decrease": mean(torch.relu((1 - gamma) * b_before - b_after)),
    }


def normalisation(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of the pair features (:func:`pair_features`) of the states' present
    vehicles, the scale 1 where a feature does not vary."""
    features, present = pair_features(states)
    scale = features[present].std(axis=0)
    return features[present].mean(axis=0), np.where(scale > 1e-6, scale, 1.0)


def least_pair(
    network: torch.nn.Sequential, features: torch.Tensor, present: torch.Tensor
) -> torch.Tensor:
    """``U`` of states from their normalised pair features ``(N, 4, 9)`` and presence
    ``(N, 4)``: the least pair term over the present vehicles, :data:`ABSENT` with none (so
    that the capped ``B`` is the cap there, as in numpy, and no gradient flows through it)."""
    return network(features)[..., 0].masked_fill(~present, ABSENT).min(dim=1).values


def barrier_network(widths: list[int], seed: int) -> torch.nn.Sequential:
    """A tanh MLP ``widths[0] -> ... -> widths[-1]`` with torch's default initialisation drawn
    from ``seed``."""
    import torch

    torch.manual_seed(seed)
    layers: list[torch.nn.Module] = []
    for i, (n_in, n_out) in enumerate(itertools.pairwise(widths)):
        layers.append(torch.nn.Linear(n_in, n_out, dtype=torch.float64))
        if i < len(widths) - 2:
            layers.append(torch.nn.Tanh())
    return torch.nn.Sequential(*layers)


def load_layers(network: torch.nn.Sequential, barrier: SceneBarrier, widths: list[int]) -> None:
    """Set ``network``'s weights to ``barrier``'s; ``ValueError`` when its layer widths are not
    ``widths``."""
    import torch

    have = [barrier.layers[0][0].shape[0], *(w.shape[1] for w, _ in barrier.layers)]
    if have != widths:
        raise ValueError(f"the starting barrier's layer widths are {have}, the training's {widths}")
    linear = [m for m in network if hasattr(m, "weight")]
    with torch.no_grad():
        for module, (weight, bias) in zip(linear, barrier.layers, strict=True):
            module.weight.copy_(torch.from_numpy(weight.T))
            module.bias.copy_(torch.from_numpy(bias))


def to_scene_barrier(
    network: torch.nn.Sequential,
    mean: np.ndarray,
    scale: np.ndarray,
    record: dict[str, Any],
    cap: float = np.inf,
) -> SceneBarrier:
    """The numpy barrier of a trained network (the normalisation applied before it, ``cap``
    after it)."""
    linear = [m for m in network if hasattr(m, "weight")]
    layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) for m in linear]
    return SceneBarrier(mean, scale, layers, record, cap)


def train_scene_barrier(
    sets: SceneSets,
    settings: SceneTraining,
    seed: int,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
    start: SceneBarrier | None = None,
) -> tuple[SceneBarrier, dict[str, float]]:
    """Train on ``sets``; returns the barrier (its record holds the settings and the final
    losses, status ``not validated`` until :mod:`~shield.highway.scene_validation` judges it)
    and the final losses. ``on_epoch(epoch, losses)`` is called after every epoch. With
    ``start``, training goes on from its weights and normalisation (its hidden widths must be
    ``settings.hidden``); otherwise from torch's initialisation drawn from ``seed``."""
    import torch

    if not (len(sets.safe) and len(sets.unsafe)):
        raise ValueError(
            f"the scene barrier needs safe and collision states, got {sets.counts()}: "
            "collect more episodes (more policies or densities)"
        )
    everything = np.vstack([sets.safe, sets.unsafe, sets.before, sets.after])
    widths = [len(PAIR_FEATURES), *settings.hidden, 1]
    network = barrier_network(widths, seed)
    if start is None:
        mean, scale = normalisation(everything)
    else:
        mean, scale = start.mean, start.scale
        load_layers(network, start, widths)
    inputs = {}
    for name in ("safe", "unsafe", "before", "after"):
        features, present = pair_features(getattr(sets, name))
        if name == "unsafe":  # the pairs whose boxes overlap (separation < 0)
            present &= features[..., PAIR_FEATURES.index("separation")] < 0
        inputs[name] = (torch.from_numpy((features - mean) / scale), torch.from_numpy(present))
    optimiser = torch.optim.Adam(
        network.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )
    final: dict[str, float] = {}
    for epoch in range(settings.epochs):
        features, present = inputs["safe"]
        pairs_safe = network(features)[..., 0][present]
        least = {name: least_pair(network, *inputs[name]) for name in ("unsafe", "before", "after")}
        capped = {name: least[name].clamp(max=settings.epsilon) for name in ("before", "after")}
        losses = hinge_losses(pairs_safe, least["unsafe"], capped["before"], capped["after"],
                              settings.epsilon, settings.gamma)  # fmt: skip
        total = sum(losses.values())
        optimiser.zero_grad()
        total.backward()
        optimiser.step()
        final = {name: float(loss.detach()) for name, loss in losses.items()}
        if on_epoch is not None:
            on_epoch(epoch, final)
    record = {
        "status": "not validated", "delta": None, "conditions": {}, "seeds": {"training": seed},
        "data": sets.counts(), "epsilon": settings.epsilon, "gamma": settings.gamma,
        "training": {**settings.as_dict(), "final_losses": final},
    }  # fmt: skip
    return to_scene_barrier(network, mean, scale, record, settings.epsilon), final
