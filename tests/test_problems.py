"""The shipped barrier problems: the sets as the table gives them, the fields against their
closed forms, and simulated trajectories from the initial sets that never reach the unsafe sets
inside the domain (the problems are safe: a typo in the data would show here)."""

from __future__ import annotations

import numpy as np
import pytest

from verifiers.certify.problems.catalogue import PROBLEMS, problem


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_the_sets_lie_in_the_domain_and_apart(name):
    p = problem(name)
    rng = np.random.default_rng(0)
    initial = p.initial.sample(500, rng, p.domain)
    unsafe = p.unsafe.sample(500, rng, p.domain)
    assert p.domain.contains(initial).all() and p.domain.contains(unsafe).all()
    assert not p.unsafe.contains(initial).any()
    assert not p.initial.contains(unsafe).any()
    values = p.field(p.domain.sample(200, rng))
    assert values.shape == (200, p.dim) and np.isfinite(values).all()


CLOSED_FORMS = {
    "barr_1": lambda x, y: (y + 2 * x * y, -x + 2 * x**2 - y**2),
    "barr_2": lambda x, y: (np.exp(-x) + y - 1, -(np.sin(x) ** 2)),
    "barr_3": lambda x, y: (y, -x - y + x**3 / 3),
    "jet_engine": lambda x, y: (-y - 1.5 * x**2 - 0.5 * x**3, x),
}


@pytest.mark.parametrize("name", sorted(CLOSED_FORMS))
def test_the_planar_fields_are_the_tables(name):
    p = problem(name)
    points = p.domain.sample(100, np.random.default_rng(1))
    expected = np.stack(CLOSED_FORMS[name](points[:, 0], points[:, 1]), axis=1)
    np.testing.assert_allclose(p.field(points), expected, rtol=1e-12, atol=1e-12)


def test_the_obstacle_field_and_the_high_order_chains_are_the_tables():
    s = np.array([[0.3, -1.2, 0.4]])
    x, y, phi = s[0]
    turn = -np.sin(phi) + 3 * (x * np.sin(phi) + y * np.cos(phi)) / (0.5 + x**2 + y**2)
    np.testing.assert_allclose(problem("barr_4").field(s), [[np.sin(phi), np.cos(phi), turn]])
    tails = {4: [576, 2400, 4180, 3980], 6: [576, 2400, 4180, 3980, 2273, 800],
             8: [576, 2400, 4180, 3980, 2273, 800, 170, 20]}  # fmt: skip
    for n, tail in tails.items():
        point = np.arange(1, n + 1, dtype=float)[None] / n
        expected = [*point[0, 1:], -np.dot(tail, point[0])]
        np.testing.assert_allclose(problem(f"hi_ord_{n}").field(point), [expected])


@pytest.mark.parametrize("name", ["barr_1", "barr_2", "barr_3", "barr_4", "jet_engine"])
def test_trajectories_from_the_initial_set_never_reach_the_unsafe_set(name):
    p = problem(name)
    x = p.initial.sample(200, np.random.default_rng(2), p.domain)
    alive = np.ones(len(x), dtype=bool)
    dt = 0.005
    for _ in range(1000):  # 5 s of RK4, each trajectory until it leaves the domain
        k1 = p.field(x)
        k2 = p.field(x + 0.5 * dt * k1)
        k3 = p.field(x + 0.5 * dt * k2)
        k4 = p.field(x + dt * k3)
        x = np.where(alive[:, None], x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), x)
        alive &= p.domain.contains(x)
        assert not (alive & p.unsafe.contains(x)).any()
        if not alive.any():
            break


def test_an_unknown_problem_lists_the_known_ones():
    with pytest.raises(ValueError, match="barr_1"):
        problem("barr_9")
