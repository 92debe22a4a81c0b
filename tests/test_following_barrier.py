"""The shipped certified barrier of the following pair: it re-proves on load, with
``inside_domain`` and the sampled-data condition (the held braking), its safe set lies inside
the exact viability kernel (dense sampling, the independent oracle) and holds at least 90 % of
it, and a tampered certificate is refused."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from shield.highway.presets import SAFETY_BRAKE
from verifiers.certify.check import CertificateError, check_certificate
from verifiers.certify.problems.coverage import coverage
from verifiers.certify.problems.following import (
    EGO_BRAKE,
    GAP_MIN,
    OTHER_BRAKE,
    following_pair,
    least_gap,
)

CERTIFICATE = Path(__file__).parents[1] / "controllers" / "models" / "following_barrier.json"
SHIPPED = json.loads(CERTIFICATE.read_text())


def in_kernel(x: np.ndarray) -> np.ndarray:
    return least_gap(*x.T, EGO_BRAKE, OTHER_BRAKE) >= GAP_MIN


def test_the_shipped_certificate_re_proves_with_the_sampled_data_condition():
    assert SHIPPED["certified"] and SHIPPED["method"] == "bounds"
    assert SHIPPED["recheck"]["samples"] >= 1_000_000 and SHIPPED["recheck"]["holds"]
    assert SHIPPED["sampled_data"]["status"] == "proven"
    assert SHIPPED["sampled_data"]["held_input"] == [-EGO_BRAKE]
    assert CERTIFICATE.stat().st_size < 2_000_000
    checked = check_certificate(SHIPPED, following_pair(), require_invariant=True)
    assert checked.certified and checked.inside_domain


def test_the_pair_problem_brakes_as_the_highway_shield_does():
    assert EGO_BRAKE == SAFETY_BRAKE


def test_its_safe_set_lies_inside_the_kernel_and_holds_most_of_it():
    barrier = check_certificate(SHIPPED, following_pair(), require_invariant=True).barrier
    measured = coverage(lambda x: barrier(x) >= 0, in_kernel, following_pair().domain, 50_000, 7)
    assert measured.outside == 0
    assert measured.interval[0] >= 0.9


def _tampered(change) -> dict:
    data = copy.deepcopy(SHIPPED)
    change(data)
    return data


def _raise_barrier(data: dict) -> None:  # B >= 0 reaches into the unsafe set
    data["barrier"]["layers"][-1]["bias"][0] += 5.0


def _weaker_other(data: dict) -> None:  # the other brakes at 4 m/s^2 at most
    data["problem"]["disturbance_box"]["low"] = [-4.0]


def _no_held_input(data: dict) -> None:
    data["problem"].pop("held_input")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_raise_barrier, "condition 'unsafe' failed"),
        (_weaker_other, "another problem"),
        (_no_held_input, "another problem"),
    ],
)
def test_a_tampered_pair_certificate_is_refused(change, message):
    with pytest.raises(CertificateError, match=message):
        check_certificate(_tampered(change), following_pair(), require_invariant=True)
