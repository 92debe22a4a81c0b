"""Sound bounds of a multilayer perceptron and of its gradient over boxes: interval bound
propagation, and CROWN-style linear bounds.

An :class:`MLP` is the weights of ``y = W_L s(... s(W_1 x + b_1) ...) + b_L`` with a monotone
activation ``s`` (``tanh``, ``softplus`` or ``relu``) between the layers and none after the
last; it evaluates in numpy (no torch needed) and is read from a torch ``nn.Sequential`` of
``Linear`` and activation layers by :func:`MLP.from_torch`.

Interval propagation: an affine layer maps the box ``[l, u]`` (centre ``c``, radius ``r``) into
``[W c + b - |W| r, W c + b + |W| r]``, and a monotone activation maps an interval to the
interval of its ends, so every layer's output interval contains every value the layer takes on
the input box. The bounds are rounded outwards by a relative ``1e-12`` of the magnitudes, far
more than the float error of the products, so they stay sound in floating point.

Linear (CROWN-style) bounds: on each neuron's pre-activation interval ``[l, u]`` the activation
lies between two lines of its chord's slope ``k``, ``k z + c_l <= s(z) <= k z + c_u``, the
offsets being the extremes of ``s(z) - k z`` over the ends and the critical points inside
(where ``s'(z) = k``, and kinks); the output's lower bound is carried back through the network
as a linear function of the input, choosing the lower line where its coefficient is positive
and the upper one where negative, and that function is then bounded over the box.

Gradient bounds: ``grad y = W_1' D_1 W_2' ... D_(L-1) w_L`` with ``D_i`` the activation's
derivative at the pre-activations, bounded on their intervals and multiplied as intervals.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import expit

from verifiers.certify.algebra.intervals import Interval


def _softplus(z: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, z)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return expit(z)  # accurate to a few ulps also where the neuron saturates


@dataclass(frozen=True)
class Activation:
    """A monotone activation: its function, its derivative, bounds of the derivative on
    intervals, and the points where its derivative equals a slope ``k`` (with its kinks):
    the candidates for the extremes of ``s(z) - k z`` on an interval."""

    function: Callable[[np.ndarray], np.ndarray]
    derivative: Callable[[np.ndarray], np.ndarray] | None
    derivative_bounds: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None
    critical: Callable[[np.ndarray], list[np.ndarray]]
    second_derivative_bounds: (
        Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None
    ) = None


def _tanh_derivative(z: np.ndarray) -> np.ndarray:
    """``sech^2 z = 4 e^(-2|z|) / (1 + e^(-2|z|))^2``: no cancellation where ``tanh`` saturates
    (``1 - tanh^2`` would round to 0 there)."""
    decay = np.exp(-2.0 * np.abs(z))
    return 4.0 * decay / (1.0 + decay) ** 2


def _derivative_outward(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Round derivative bounds outwards by a relative ``1e-12`` (the formulas err by a few
    ulps), keeping them non-negative (the activations are monotone)."""
    tiny = np.finfo(float).tiny
    return np.maximum(lower * (1 - 1e-12) - tiny, 0.0), upper * (1 + 1e-12) + tiny


def _tanh_critical(k: np.ndarray) -> list[np.ndarray]:
    root = np.arctanh(np.sqrt(np.clip(1.0 - k, 0.0, 1.0 - 1e-16)))
    return [root, -root]


def _widen_both(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Round bounds of either sign outwards by a relative ``1e-12``."""
    tiny = np.finfo(float).tiny
    return lower - 1e-12 * np.abs(lower) - tiny, upper + 1e-12 * np.abs(upper) + tiny


_TANH_INFLECTION = float(np.arctanh(1 / np.sqrt(3)))  # where tanh'' has its extremes


def _tanh_second(z: np.ndarray) -> np.ndarray:
    """``tanh'' = -2 tanh sech^2``."""
    return -2.0 * np.tanh(z) * _tanh_derivative(z)


def _tanh_second_bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extremes of ``tanh''`` over ``[lo, hi]``: the ends and the critical points inside."""
    values = [_tanh_second(lo), _tanh_second(hi)]
    for z in (-_TANH_INFLECTION, _TANH_INFLECTION):
        inside = (lo <= z) & (z <= hi)
        values.append(np.where(inside, _tanh_second(np.full_like(lo, z)), np.nan))
    stacked = np.stack(values)
    return _widen_both(np.nanmin(stacked, axis=0), np.nanmax(stacked, axis=0))


def _softplus_second(z: np.ndarray) -> np.ndarray:
    """``softplus'' = sigma(z) sigma(-z)``, largest (1/4) at 0, falling away from it."""
    return expit(z) * expit(-z)


ACTIVATIONS: dict[str, Activation] = {
    "tanh": Activation(
        np.tanh,
        _tanh_derivative,
        lambda lo, hi: _derivative_outward(
            np.minimum(_tanh_derivative(lo), _tanh_derivative(hi)),
            _tanh_derivative(np.clip(0.0, lo, hi)),
        ),
        _tanh_critical,
        _tanh_second_bounds,
    ),
    "softplus": Activation(
        _softplus,
        _sigmoid,
        lambda lo, hi: _derivative_outward(_sigmoid(lo), _sigmoid(hi)),
        lambda k: [np.log(np.clip(k, 1e-300, None)) - np.log1p(-np.clip(k, None, 1 - 1e-16))],
        lambda lo, hi: _widen_both(
            np.minimum(_softplus_second(lo), _softplus_second(hi)),
            _softplus_second(np.clip(0.0, lo, hi)),
        ),
    ),
    # relu has no derivative at 0, so no gradient bounds (a barrier must be differentiable)
    "relu": Activation(lambda z: np.maximum(z, 0.0), None, None, lambda k: [np.zeros_like(k)]),
}


def _outward(lower: np.ndarray, upper: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, ...]:
    """Round a pair of bounds outwards by a relative ``1e-12`` of ``scale`` (far more than the
    float error of the products and sums that made them)."""
    slack = 1e-12 * (scale + 1e-300)
    return lower - slack, upper + slack


def _expand(values: Interval, axes: int) -> Interval:
    """``values`` with ``axes`` trailing axes of length one (to broadcast)."""
    index = (..., *([None] * axes))
    return Interval(values.lo[index], values.hi[index])


def _outer(jacobian: Interval) -> Interval:
    """``J[..., i] * J[..., j]`` for every ``i, j``: shape ``(..., n, n)``."""
    return Interval(jacobian.lo[..., :, None], jacobian.hi[..., :, None]) * Interval(
        jacobian.lo[..., None, :], jacobian.hi[..., None, :]
    )


def _exact_product(spec: str, weights: np.ndarray, values: Interval) -> Interval:
    """``einsum(spec, W, x)`` for exact ``W`` and interval ``x``: centre and radius, rounded
    outwards by a relative ``1e-12`` of the magnitudes."""
    centre, radius = _centre_radius(values.lo, values.hi)
    middle = np.einsum(spec, weights, centre)
    spread = np.einsum(spec, np.abs(weights), radius)
    scale = np.einsum(spec, np.abs(weights), np.abs(centre)) + spread
    return Interval(*_outward(middle - spread, middle + spread, scale))


def _boxes(low: np.ndarray, high: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Boxes as ``(N, n)`` arrays, and whether one box ``(n,)`` was given."""
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    single = low.ndim == 1
    low, high = np.atleast_2d(low), np.atleast_2d(high)
    if low.shape != high.shape or low.shape[1] != n or (low > high).any():
        raise ValueError(f"boxes must be ordered intervals of shape ({n},) or (N, {n})")
    return low, high, single


def _centre_radius(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box's (rounded) centre and a radius rounded up so that ``[c - r, c + r]`` holds the
    whole box despite the centre's rounding."""
    centre = 0.5 * (lower + upper)
    radius = np.nextafter(np.maximum(upper - centre, centre - lower), np.inf)
    return centre, radius


def _affine_interval(
    w: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``W x + b`` for ``x`` in the boxes ``(N, in)``: ``(N, out)`` each."""
    centre, radius = _centre_radius(lower, upper)
    middle = centre @ w.T + b
    spread = radius @ np.abs(w).T
    return _outward(middle - spread, middle + spread,
                    np.abs(centre) @ np.abs(w).T + spread + np.abs(b))  # fmt: skip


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

    @property
    def n_outputs(self) -> int:
        """The output dimension."""
        return self.layers[-1][0].shape[0]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Outputs ``(N, out)`` for inputs ``(N, n_inputs)``."""
        z = np.asarray(x, dtype=float).reshape(-1, self.n_inputs)
        activate = ACTIVATIONS[self.activation].function
        for i, (w, b) in enumerate(self.layers):
            z = z @ w.T + b
            if i + 1 < len(self.layers):
                z = activate(z)
        return z

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """``d output / d x`` of a one-output network: ``(N, n_inputs)``."""
        derivative = self._differentiable()
        z = np.asarray(x, dtype=float).reshape(-1, self.n_inputs)
        slopes = []
        for w, b in self.layers[:-1]:
            z = z @ w.T + b
            slopes.append(derivative(z))
            z = ACTIVATIONS[self.activation].function(z)
        g = np.broadcast_to(self.layers[-1][0][0], (len(z), self.layers[-1][0].shape[1]))
        for (w, _), slope in zip(self.layers[-2::-1], slopes[::-1], strict=True):
            g = (g * slope) @ w
        return g

    def _differentiable(self) -> Callable[[np.ndarray], np.ndarray]:
        derivative = ACTIVATIONS[self.activation].derivative
        if derivative is None or self.n_outputs != 1:
            raise ValueError("gradients need one output and a differentiable activation "
                             f"(tanh or softplus), not {self.activation!r}")  # fmt: skip
        return derivative

    def pre_activations(self, low: np.ndarray, high: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        """Interval bounds of every layer's pre-activation ``(N, width)`` over the boxes
        ``(N, n)`` (what :meth:`linear_bounds` and :meth:`gradient_bounds` can share)."""
        activate = ACTIVATIONS[self.activation].function
        bounds, lower, upper = [], low, high
        for i, (w, b) in enumerate(self.layers):
            lower, upper = _affine_interval(w, b, lower, upper)
            bounds.append((lower, upper))
            if i + 1 < len(self.layers):  # monotone: the interval of the ends
                lower, upper = activate(lower), activate(upper)
        return bounds

    def interval(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interval bounds ``(lower, upper)`` of every output over the box ``(n,)`` (shape
        ``(out,)``) or the boxes ``(N, n)`` (shape ``(N, out)``); see the module docstring."""
        low, high, single = _boxes(low, high, self.n_inputs)
        lower, upper = self.pre_activations(low, high)[-1]
        return (lower[0], upper[0]) if single else (lower, upper)

    def linear_bounds(
        self, low: np.ndarray, high: np.ndarray, pre: list | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """CROWN-style bounds ``(lower, upper)`` of every output over the boxes (shapes as
        :meth:`interval`): every activation is bounded between two parallel lines of its
        chord's slope on its pre-activation interval (``pre``: :meth:`pre_activations`, when
        already computed), the linear bounds are carried back to the
        input, and there bounded over the box; the result is intersected with the interval
        bounds, so it is never looser."""
        low, high, single = _boxes(low, high, self.n_inputs)
        pre = pre if pre is not None else self.pre_activations(low, high)
        lines = [self._relaxation(lo, hi) for lo, hi in pre[:-1]]
        w_last, b_last = self.layers[-1]
        results = []
        for sign in (1.0, -1.0):  # the lower bound of the output, then of its negation
            coefficients = np.broadcast_to(sign * w_last, (len(low), *w_last.shape))
            constant = np.broadcast_to(sign * b_last, (len(low), w_last.shape[0])).copy()
            scale = np.abs(constant)
            for (w, b), (slope, offset_low, offset_high) in zip(
                self.layers[-2::-1], lines[::-1], strict=True
            ):
                # a = s(z) >= slope z + offset_low where the coefficient is positive, else
                # <= slope z + offset_high; then z = W x + b
                offsets = np.where(coefficients > 0, offset_low[:, None, :],
                                   offset_high[:, None, :])  # fmt: skip
                products = coefficients * offsets
                terms = products.sum(axis=2)
                coefficients = coefficients * slope[:, None, :]
                terms = terms + coefficients @ b
                constant = constant + terms
                # the magnitudes summed, not the sums: the slack must outgrow any cancellation
                scale = scale + np.abs(products).sum(axis=2) + np.abs(coefficients) @ np.abs(b)
                coefficients = coefficients @ w
            centre, radius = _centre_radius(low, high)
            reach = np.einsum("koi,ki->ko", np.abs(coefficients), radius)
            middle = np.einsum("koi,ki->ko", coefficients, centre)
            bound = constant + middle - reach
            magnitude = np.einsum("koi,ki->ko", np.abs(coefficients), np.abs(centre)) + reach
            slack = 1e-12 * (scale + magnitude + 1e-300) * (len(self.layers) + 1)
            results.append(bound - slack)
        lower, upper = results[0], -results[1]
        ibp_lower, ibp_upper = pre[-1]
        lower, upper = np.maximum(lower, ibp_lower), np.minimum(upper, ibp_upper)
        return (lower[0], upper[0]) if single else (lower, upper)

    def _relaxation(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        """Per neuron: the chord's slope ``k`` and offsets ``c_l <= s(z) - k z <= c_u`` on
        ``[lo, hi]`` (the extremes over the ends and the critical points inside)."""
        activation = ACTIVATIONS[self.activation]
        s = activation.function
        width = hi - lo
        narrow = width < 1e-9
        with np.errstate(invalid="ignore", divide="ignore"):
            chord = (s(hi) - s(lo)) / np.where(narrow, 1.0, width)
        middle = 0.5 * (lo + hi)
        derivative = activation.derivative or (lambda z: (z > 0).astype(float))
        slope = np.where(narrow, derivative(middle), chord)
        candidates = [lo, hi, *activation.critical(slope)]
        gaps = []
        for z in candidates:
            inside = (z >= lo) & (z <= hi)
            gaps.append(np.where(inside, s(np.clip(z, lo, hi)) - slope * np.clip(z, lo, hi),
                                 np.nan))  # fmt: skip
        gaps = np.stack(gaps)
        offset_low, offset_high = np.nanmin(gaps, axis=0), np.nanmax(gaps, axis=0)
        scale = np.abs(s(lo)) + np.abs(s(hi)) + np.abs(slope) * (np.abs(lo) + np.abs(hi))
        offset_low, offset_high = _outward(offset_low, offset_high, scale)
        return slope, offset_low, offset_high

    def gradient_bounds(
        self, low: np.ndarray, high: np.ndarray, pre: list | None = None
    ) -> tuple[np.ndarray, ...]:
        """Interval bounds ``(lower, upper)`` of the gradient of a one-output network over the
        boxes ``(N, n)``: ``(N, n)`` each. The chain rule's factors are the exact weights and
        the activations' derivative bounds on the pre-activation intervals, multiplied as
        intervals from the output back."""
        self._differentiable()
        bounds_of = ACTIVATIONS[self.activation].derivative_bounds
        low, high, _ = _boxes(low, high, self.n_inputs)
        pre = pre if pre is not None else self.pre_activations(low, high)
        w_last = self.layers[-1][0][0]
        g_low = np.broadcast_to(w_last, (len(low), w_last.size))
        g_high = g_low
        for (w, _), (z_low, z_high) in zip(self.layers[-2::-1], pre[-2::-1], strict=True):
            d_low, d_high = bounds_of(z_low, z_high)
            products = np.stack([g_low * d_low, g_low * d_high, g_high * d_low, g_high * d_high])
            p_low, p_high = products.min(axis=0), products.max(axis=0)
            g_low, g_high = _affine_interval(w.T, np.zeros(w.shape[1]), p_low, p_high)
        return g_low, g_high

    def hessian_bounds(
        self, low: np.ndarray, high: np.ndarray, pre: list | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Interval bounds of the Hessian of a one-output network over the boxes ``(N, n)``:
        ``(N, n, n)`` each, by forward-mode second-order propagation: through ``a = s(z)``,
        ``J_a = s'(z) J_z`` and ``H_a = s''(z) J_z J_z' + s'(z) H_z``, the activation's
        derivatives bounded on the pre-activation intervals; through ``z = W a + b``, exact
        weights times intervals."""
        self._differentiable()
        activation = ACTIVATIONS[self.activation]
        low, high, _ = _boxes(low, high, self.n_inputs)
        pre = pre if pre is not None else self.pre_activations(low, high)
        w_first = self.layers[0][0]
        n = self.n_inputs
        jacobian = Interval(np.broadcast_to(w_first, (len(low), *w_first.shape)))
        hessian = Interval(np.zeros((len(low), w_first.shape[0], n, n)))
        for (w, _), (z_low, z_high) in zip(self.layers[1:], pre[:-1], strict=True):
            slope = Interval(*activation.derivative_bounds(z_low, z_high))
            curve = Interval(*activation.second_derivative_bounds(z_low, z_high))
            outer = _outer(jacobian)
            hessian = _expand(curve, 2) * outer + _expand(slope, 2) * hessian
            jacobian = _expand(slope, 1) * jacobian
            jacobian = _exact_product("oh,khn->kon", w, jacobian)
            hessian = _exact_product("oh,khij->koij", w, hessian)
        return hessian.lo[:, 0], hessian.hi[:, 0]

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
