"""Interval bound propagation through MLPs: the bounds contain every sampled output on the box
(random networks of every activation), tighten as the box shrinks, and match torch's forward."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.bounds.network import MLP


def random_mlp(sizes, rng, activation):
    """Gaussian weights scaled by 1/sqrt(fan-in), Gaussian biases."""
    return MLP(
        tuple(
            (rng.normal(size=(out, inp)) / np.sqrt(inp), rng.normal(size=out))
            for inp, out in pairwise(sizes)
        ),
        activation,
    )


@given(
    st.integers(0, 10_000),
    st.sampled_from(["tanh", "softplus", "relu"]),
    st.lists(st.integers(1, 12), min_size=1, max_size=3),
    st.floats(0.0, 2.0),
)
def test_the_bounds_contain_every_output_on_the_box(seed, activation, hidden, width):
    rng = np.random.default_rng(seed)
    net = random_mlp([3, *hidden, 2], rng, activation)
    centre = rng.uniform(-2, 2, size=3)
    low, high = centre - width / 2, centre + width / 2
    lower, upper = net.interval(low, high)
    corners = np.array(np.meshgrid(*zip(low, high, strict=True))).reshape(3, -1).T
    points = np.vstack([rng.uniform(low, high, size=(500, 3)), corners])
    values = net(points)
    assert (values >= lower).all() and (values <= upper).all()


def test_the_bounds_tighten_to_the_value_as_the_box_shrinks():
    net = random_mlp([2, 16, 16, 1], np.random.default_rng(0), "tanh")
    point = np.array([0.3, -0.7])
    widths = [1.0, 0.1, 0.01, 0.001]
    gaps = [np.subtract(*net.interval(point - w, point + w)[::-1])[0] for w in widths]
    assert all(a > b for a, b in pairwise(gaps))
    lower, upper = net.interval(point, point)
    assert lower[0] <= net(point)[0, 0] <= upper[0] and upper[0] - lower[0] < 1e-9


def test_a_torch_network_is_read_and_evaluated_alike():
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    module = torch.nn.Sequential(
        torch.nn.Linear(2, 8), torch.nn.Softplus(), torch.nn.Linear(8, 8), torch.nn.Softplus(),
        torch.nn.Linear(8, 1),
    )  # fmt: skip
    net = MLP.from_torch(module)
    points = np.random.default_rng(1).uniform(-2, 2, size=(50, 2))
    with torch.no_grad():
        expected = module(torch.as_tensor(points, dtype=torch.float32)).double().numpy()
    np.testing.assert_allclose(net(points), expected, rtol=1e-5, atol=1e-6)
    assert net.activation == "softplus"


def test_misuse_says_what_is_wrong():
    with pytest.raises(ValueError, match="activation"):
        MLP(((np.ones((1, 1)), np.zeros(1)),), "sigmoid")
    with pytest.raises(ValueError, match="takes 3 inputs"):
        MLP(((np.ones((2, 1)), np.zeros(2)), (np.ones((1, 3)), np.zeros(1))))
    with pytest.raises(ValueError, match="ordered"):
        MLP(((np.ones((1, 2)), np.zeros(1)),)).interval([1.0, 0.0], [0.0, 0.0])
