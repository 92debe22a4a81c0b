"""Batched filtering agrees with the single-state filter, state by state."""

from __future__ import annotations

import numpy as np
import pytest
from _qp_problems import random_problem
from hypothesis import given
from hypothesis import strategies as st

from verifiers.qp import CBFQPFilter, FilterConfig, FilterStatus
from verifiers.qp.batch import BatchCBFQPFilter


def _batch(seed: int, m: int, k: int, size: int, infeasible_every: int = 0):
    rng = np.random.default_rng(seed)
    base = random_problem(seed, m, k)
    A = rng.normal(size=(size, k, m))
    interior = rng.uniform(-0.5, 0.5, size=(size, m)) * 0.2 + np.clip(0, base.lower, base.upper)
    b = np.einsum("bkm,bm->bk", A, interior) + rng.uniform(0.01, 1.0, size=(size, k))
    u_nom = interior + rng.normal(scale=2.0, size=(size, m))
    if infeasible_every and k >= 2:
        A[::infeasible_every, 1] = -A[::infeasible_every, 0]
        b[::infeasible_every, 1] = -b[::infeasible_every, 0] - 0.5
    config = FilterConfig(n_inputs=m, weight=base.H, lower=base.lower, upper=base.upper)
    return config, u_nom, A, b


@pytest.mark.parametrize("use_kernel", [True, False], ids=["kernel", "enumeration"])
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 3), k=st.integers(1, 6))
def test_batch_matches_single_solves(use_kernel, seed, m, k):
    config, u_nom, A, b = _batch(seed, m, k, size=40, infeasible_every=7)
    fallback = np.full(m, 0.123)
    result = BatchCBFQPFilter(config, use_kernel=use_kernel).solve(u_nom, A, b, fallback)
    single = CBFQPFilter(
        FilterConfig(
            n_inputs=m,
            weight=config.H,
            lower=config.lower_bounds,
            upper=config.upper_bounds,
            backend="daqp",
        )
    )
    for i in range(len(u_nom)):
        expected = single.solve(u_nom[i], A[i], b[i])
        assert result.ok[i] == expected.ok, (i, expected.message)
        if expected.ok:
            np.testing.assert_allclose(result.actions[i], expected.action, atol=1e-8)
            assert result.status[i] == FilterStatus.OPTIMAL
        else:
            np.testing.assert_array_equal(result.actions[i], fallback)
            assert result.status[i] == FilterStatus.INFEASIBLE
    assert np.isfinite(result.actions).all()


@pytest.mark.parametrize("use_kernel", [True, False], ids=["kernel", "enumeration"])
def test_non_finite_states_get_the_fallback_and_a_fault(use_kernel):
    config, u_nom, A, b = _batch(1, 2, 3, size=10)
    u_nom[2, 0] = np.nan
    A[5, 1, 1] = np.inf
    batch = BatchCBFQPFilter(config, use_kernel=use_kernel)
    result = batch.solve(u_nom, A, b, fallback=np.zeros((10, 2)))
    assert not result.ok[2] and not result.ok[5]
    assert result.status[2] == FilterStatus.FAULT and result.status[5] == FilterStatus.FAULT
    np.testing.assert_array_equal(result.actions[[2, 5]], 0.0)
    assert result.ok[[0, 1, 3, 4, 6, 7, 8, 9]].all()


def test_large_problems_fall_back_to_a_loop_with_the_same_answers():
    config, u_nom, A, b = _batch(2, 4, 12, size=6)
    enumerated = BatchCBFQPFilter(config, use_kernel=False).solve(u_nom, A, b, np.zeros(4))
    looped = BatchCBFQPFilter(config, max_active_sets=1, use_kernel=False).solve(
        u_nom, A, b, np.zeros(4)
    )
    assert looped.method == "loop"
    np.testing.assert_allclose(enumerated.actions, looped.actions, atol=1e-8)


def test_soft_mode_is_refused_with_a_reason():
    with pytest.raises(ValueError, match="hard"):
        BatchCBFQPFilter(FilterConfig(n_inputs=2, mode="soft"))


def test_torch_tensors_give_the_same_answers_as_numpy():
    torch = pytest.importorskip("torch")
    config, u_nom, A, b = _batch(4, 2, 4, size=300, infeasible_every=9)
    batch = BatchCBFQPFilter(config)
    expected = batch.solve(u_nom, A, b, np.zeros(2))
    assert expected.method in ("kernel", "enumeration")
    result = batch.solve(
        torch.tensor(u_nom), torch.tensor(A), torch.tensor(b), torch.zeros(2, dtype=torch.float64)
    )
    assert isinstance(result.actions, torch.Tensor) and result.actions.dtype == torch.float64
    np.testing.assert_allclose(result.actions.numpy(), expected.actions, atol=1e-10)
    np.testing.assert_array_equal(result.ok.numpy(), expected.ok)
    np.testing.assert_array_equal(result.status, expected.status)
    assert not expected.ok.all()  # the infeasible states took the fallback


@given(seed=st.integers(0, 2**32 - 1))
def test_safety_filter_batch_matches_its_single_state_filter(seed):
    from verifiers import SafetyFilter
    from verifiers.systems import CircularObstacle, obstacle_barriers, unicycle_system

    system = unicycle_system()
    barriers = obstacle_barriers(
        system, [CircularObstacle(1.0, 0.0, 0.5), CircularObstacle(-1.0, 1.0, 0.3)]
    )
    safety_filter = SafetyFilter(
        system, barriers, FilterConfig(n_inputs=2, lower=[-2.0, -3.0], upper=[2.0, 3.0])
    )
    rng = np.random.default_rng(seed)
    states = np.column_stack(
        [rng.uniform(-3, 3, (50, 2)), rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1, 2, 50)]
    )
    u_nom = rng.normal(scale=2.0, size=(50, 2))
    fallback = np.array([-2.0, 0.0])
    batch = safety_filter.filter_batch(states, u_nom, fallback)
    for i in range(50):
        single = safety_filter.filter(states[i], u_nom[i])
        batch_rows = safety_filter.rows_batch(states[i : i + 1])
        for batched, single_row in zip(batch_rows, safety_filter.rows(states[i]), strict=True):
            np.testing.assert_allclose(batched[0], single_row, atol=1e-12)
        assert batch.ok[i] == single.ok
        expected = single.action if single.ok else fallback
        np.testing.assert_allclose(batch.actions[i], expected, atol=1e-9)


@pytest.mark.parametrize("use_kernel", [True, False], ids=["kernel", "enumeration"])
def test_rows_with_tiny_gradients_are_not_taken_for_degenerate(use_kernel):
    config = FilterConfig(n_inputs=2, lower=-2.0, upper=2.0)
    A = np.array([[[1e-7, 0.0]]])
    result = BatchCBFQPFilter(config, use_kernel=use_kernel).solve(
        np.array([[1.5, 0.0]]), A, np.array([[1e-7]]), np.zeros(2)
    )
    assert result.ok[0]
    np.testing.assert_allclose(result.actions[0], [1.0, 0.0], atol=1e-9)


def test_a_state_with_inf_is_a_fault_in_batches_too():
    from verifiers import SafetyFilter
    from verifiers.systems import ACCParameters, acc_barrier, acc_system

    params = ACCParameters()
    system = acc_system(params)
    safety_filter = SafetyFilter(
        system,
        [acc_barrier(system, params)],
        FilterConfig(n_inputs=1, lower=-params.force_bound, upper=params.force_bound),
    )
    states = np.array([[20.0, np.inf], [20.0, 50.0]])
    result = safety_filter.filter_batch(states, np.full((2, 1), 4000.0), np.array([-4855.0]))
    assert safety_filter.filter(states[0], np.array([4000.0])).status is FilterStatus.FAULT
    assert not result.ok[0] and result.status[0] == FilterStatus.FAULT
    np.testing.assert_array_equal(result.actions[0], [-4855.0])
    assert result.ok[1]
