"""The shipped example problem: the README's YAML block is the ``examples/problems/`` file, sum
of squares certifies it, and simulated trajectories from its initial set never reach its unsafe
set (an independent check that the example is safe, which also finds the unsafe one that the
README used to show)."""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.certificate import certify
from verifiers.certify.problems.catalogue import problem as shipped_problem
from verifiers.certify.problems.files import load_problem, problem_from_data, problem_to_data
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import Ball

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "problems" / "damped_duffing.yaml"


@functools.cache
def readme_problem() -> BarrierProblem:
    blocks = re.findall(r"```yaml\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert len(blocks) == 1, "the README shows one YAML problem"
    return problem_from_data(yaml.safe_load(blocks[0]))


def test_the_readme_example_is_the_shipped_file():
    assert problem_to_data(readme_problem()) == problem_to_data(load_problem(EXAMPLE))
    assert "examples/problems/damped_duffing.yaml" in (ROOT / "README.md").read_text()


def test_the_example_is_certified_by_sum_of_squares():
    data = certify(load_problem(EXAMPLE), "sos", recheck_samples=20_000)
    assert data["certified"] and data["validated"] and data["recheck"]["holds"]


def first_unsafe_time(problem: BarrierProblem, state: np.ndarray, horizon: float, dt: float):
    """The first time (s) the RK4 trajectory from ``state`` is in the unsafe set, or None."""
    for k in range(round(horizon / dt) + 1):
        if problem.unsafe.contains(state[None])[0]:
            return k * dt
        state = problem.step(state, None, dt)
    return None


initial_points = st.tuples(st.floats(-np.pi, np.pi), st.floats(0, 1 - 1e-9)).map(
    lambda polar: np.array([np.cos(polar[0]), np.sin(polar[0])]) * np.sqrt(polar[1])
)  # a point of the unit disc, uniform in area


@given(offset=initial_points)
def test_no_trajectory_from_the_initial_set_reaches_the_unsafe_set(offset):
    problem = readme_problem()
    start = problem.initial.centre + problem.initial.radius * offset
    assert problem.initial.contains(start[None])[0]
    assert first_unsafe_time(problem, start, horizon=15.0, dt=0.1) is None


def test_the_simulation_finds_the_unsafe_example_unsafe():
    # the example the README showed before: barr_3 with a disc around its stable origin unsafe
    barr_3 = shipped_problem("barr_3")
    old_example = dataclasses.replace(barr_3, unsafe=barr_3.unsafe | Ball([0.0, 0.0], 0.1))
    reached = first_unsafe_time(old_example, np.array([1.5, 0.0]), horizon=15.0, dt=0.1)
    assert reached == pytest.approx(6.75, abs=0.25)  # from (1.5, 0), as the issue found
