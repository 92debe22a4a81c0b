"""Sound output bounds of a multilayer perceptron over a box, by interval bound propagation.

An :class:`MLP` is the weights of ``y = W_L s(... s(W_1 x + b_1) ...) + b_L`` with a monotone
activation ``s`` (``tanh``, ``softplus`` or ``relu``) between the layers and none after the
last; it evaluates in numpy (no torch needed) and is read from a torch ``nn.Sequential`` of
``Linear`` and activation layers by :func:`MLP.from_torch`.

Interval propagation: an affine layer maps the box ``[l, u]`` (centre ``c``, radius ``r``) into
``[W c + b - |W| r, W c + b + |W| r]``, and a monotone activation maps an interval to the
interval of its ends, so every layer's output interval contains every value the layer takes on
the input box. The bounds are rounded outwards by a relative ``1e-12`` of the magnitudes, far
more than the float error of the products, so they stay sound in floating point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": np.tanh,
    "softplus": lambda z: np.logaddexp(0.0, z),
    "relu": lambda z: np.maximum(z, 0.0),
}


@dataclass(frozen=True)
class MLP:
    """Weights ``(W_i (out, in), b_i (out,))`` per layer and the activation's name."""

    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    activation: str = "tanh"

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}"
            )
        layers = tuple(
            (np.asarray(w, dtype=float), np.asarray(b, dtype=float).reshape(-1))
            for w, b in self.layers
        )
        if not layers:
            raise ValueError("an MLP needs at least one layer")
        for i, (w, b) in enumerate(layers):
            if w.ndim != 2 or w.shape[0] != b.size:
                raise ValueError(
                    f"layer {i}: W must be (out, in) and b (out,), got {w.shape}, {b.shape}"
                )
            if i and w.shape[1] != layers[i - 1][0].shape[0]:
                raise ValueError(f"layer {i} takes {w.shape[1]} inputs, the layer before gives "
                                 f"{layers[i - 1][0].shape[0]}")  # fmt: skip
        object.__setattr__(self, "layers", layers)

    @property
    def n_inputs(self) -> int:
        """The input dimension."""
        return self.layers[0][0].shape[1]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Outputs ``(N, out)`` for inputs ``(N, n_inputs)``."""
        z = np.asarray(x, dtype=float).reshape(-1, self.n_inputs)
        activate = ACTIVATIONS[self.activation]
        for i, (w, b) in enumerate(self.layers):
            z = z @ w.T + b
            if i + 1 < len(self.layers):
                z = activate(z)
        return z

    def interval(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sound bounds ``(lower, upper)`` of every output over the box (module docstring)."""
        lower = np.asarray(low, dtype=float).reshape(-1)
        upper = np.asarray(high, dtype=float).reshape(-1)
        if lower.shape != (self.n_inputs,) or (lower > upper).any():
            raise ValueError(f"the box must be {self.n_inputs} ordered intervals")
        activate = ACTIVATIONS[self.activation]
        for i, (w, b) in enumerate(self.layers):
            centre, radius = 0.5 * (lower + upper), 0.5 * (upper - lower)
            middle = w @ centre + b
            spread = np.abs(w) @ radius
            slack = 1e-12 * (np.abs(w) @ np.abs(centre) + spread + np.abs(b) + 1e-300)
            lower, upper = middle - spread - slack, middle + spread + slack
            if i + 1 < len(self.layers):  # monotone: the interval of the ends
                lower, upper = activate(lower), activate(upper)
        return lower, upper

    @classmethod
    def from_torch(cls, module: Any) -> MLP:
        """The weights of a torch ``nn.Sequential`` of ``Linear`` layers with one kind of
        activation (``Tanh``, ``Softplus`` with beta 1, or ``ReLU``) between them."""
        import torch

        layers, kinds = [], set()
        names = {torch.nn.Tanh: "tanh", torch.nn.Softplus: "softplus", torch.nn.ReLU: "relu"}
        for child in module:
            if isinstance(child, torch.nn.Linear):
                bias = child.bias if child.bias is not None else torch.zeros(child.out_features)
                layers.append((child.weight.detach().double().numpy(),
                               bias.detach().double().numpy()))  # fmt: skip
            elif type(child) in names:
                if isinstance(child, torch.nn.Softplus) and child.beta != 1:
                    raise ValueError("only Softplus with beta 1 is supported")
                kinds.add(names[type(child)])
            else:
                raise ValueError(f"unsupported layer {type(child).__name__}: Linear and one "
                                 "activation kind only")  # fmt: skip
        if len(kinds) > 1:
            raise ValueError(f"one activation kind only, got {sorted(kinds)}")
        return cls(tuple(layers), kinds.pop() if kinds else "tanh")
