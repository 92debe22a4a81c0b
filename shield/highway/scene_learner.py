"""Learning the scene barrier (:mod:`~shield.highway.scene_barrier`) with torch, from the
labelled sets of :mod:`~shield.highway.scene_data`, by hinge losses on its three conditions
(``B = min(U, epsilon)`` in barrier units, ``U`` the network, capped as the barrier is; each
loss is 0 exactly where its condition holds with the margin). The safe and collision losses take
``U`` itself (the same hinge as on ``B``, since the cap is ``epsilon``, but with a gradient where
``U`` is above the cap: a collision state there must still be pushed down); the decrease loss
takes ``B``:

- ``safe``: ``mean(relu(epsilon - B(x)))`` over the safe states (``B >= epsilon``);
- ``unsafe``: ``mean(relu(epsilon + B(x)))`` over the collision states (``B <= -epsilon``);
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

from .scene_barrier import SceneBarrier, scene_features
from .scene_data import SceneSets

if TYPE_CHECKING:
    import torch

LOSSES = ("safe", "unsafe", "decrease")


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
    """The three hinge losses of the module docstring, from the barrier's values on the safe
    states, the collision states and the transitions' states before and after (an empty set's
    loss is 0)."""
    import torch

    def mean(values: torch.Tensor) -> torch.Tensor:
        return values.mean() if values.numel() else values.sum()

    return {
        "safe": mean(torch.relu(epsilon - b_safe)),
        "unsafe": mean(torch.relu(epsilon + b_unsafe)),
        "decrease": mean(torch.relu((1 - gamma) * b_before - b_after)),
    }


def normalisation(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of the states' features (:func:`scene_features`), the scale 1 where a
    feature does not vary (the ego's presence and position)."""
    features = scene_features(states)
    scale = features.std(axis=0)
    return features.mean(axis=0), np.where(scale > 1e-6, scale, 1.0)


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
    widths = [everything.shape[1], *settings.hidden, 1]
    network = barrier_network(widths, seed)
    if start is None:
        mean, scale = normalisation(everything)
    else:
        mean, scale = start.mean, start.scale
        load_layers(network, start, widths)
    inputs = {
        name: torch.from_numpy((scene_features(states) - mean) / scale)
        for name, states in (("safe", sets.safe), ("unsafe", sets.unsafe),
                             ("before", sets.before), ("after", sets.after))
    }  # fmt: skip
    optimiser = torch.optim.Adam(
        network.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )
    final: dict[str, float] = {}
    for epoch in range(settings.epochs):
        values = {name: network(x)[:, 0] for name, x in inputs.items()}
        capped = {name: values[name].clamp(max=settings.epsilon) for name in ("before", "after")}
        losses = hinge_losses(values["safe"], values["unsafe"], capped["before"],
                              capped["after"], settings.epsilon, settings.gamma)  # fmt: skip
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
