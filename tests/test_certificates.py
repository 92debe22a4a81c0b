"""Certificates and problem files: problems survive the round trip through data and YAML, a
certificate's barrier reloads to the same function, the re-check runs, ``shield verify`` prints
its table and writes the JSON, and misuse is refused with a message that says what to fix."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _limits import SAFETY_STOP

from shield.cli.main import main
from verifiers.certify.certificate import certify
from verifiers.certify.check import read_barrier
from verifiers.certify.problems.catalogue import PROBLEMS, problem
from verifiers.certify.problems.files import (
    load_problem,
    problem_from_data,
    problem_to_data,
    set_from_data,
)

PRAJNA_YAML = """
name: my_prajna
variables: [x, y]
field: ["y", "-x - y + x**3 / 3"]
domain: {low: [-3, -2], high: [2.5, 1]}
initial: {ball: {centre: [1.5, 0], radius: 0.5}}
unsafe:
  union:
    - {ball: {centre: [-1, -1], radius: 0.4}}
    - {polynomial: "0.01 - (x + 2.5)**2 - (y - 0.5)**2"}
"""


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_every_problem_survives_the_round_trip_through_data(name):
    original = problem(name)
    copy = problem_from_data(json.loads(json.dumps(problem_to_data(original))))
    points = original.domain.sample(2000, np.random.default_rng(0))
    np.testing.assert_allclose(copy.field(points), original.field(points), rtol=1e-12)
    for part in ("initial", "unsafe"):
        np.testing.assert_array_equal(getattr(copy, part).contains(points),
                                      getattr(original, part).contains(points))  # fmt: skip
    np.testing.assert_array_equal(copy.domain.low, original.domain.low)
    np.testing.assert_array_equal(copy.domain.high, original.domain.high)
    assert len(copy.inputs) == len(original.inputs)
    for mine, theirs in zip(copy.inputs, original.inputs, strict=True):
        np.testing.assert_allclose(mine(points), theirs(points), rtol=1e-12)
    if original.input_box is not None:
        np.testing.assert_array_equal(copy.input_box.low, original.input_box.low)
        np.testing.assert_array_equal(copy.input_box.high, original.input_box.high)


def test_a_yaml_problem_is_certified_like_a_shipped_one(tmp_path):
    path = tmp_path / "prajna.yaml"
    path.write_text(PRAJNA_YAML)
    system = load_problem(path)
    assert system.name == "my_prajna" and system.polynomial_field is not None
    data = certify(system, "sos", recheck_samples=20_000)
    assert data["certified"] and data["validated"] and data["recheck"]["holds"]
    barrier = read_barrier(json.loads(json.dumps(data))["barrier"], system.dim)
    points = system.unsafe.sample(2000, np.random.default_rng(1), system.domain)
    assert (barrier(points) <= -data["epsilon"]).all()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"cube": {}}, "unknown set kind"),
        ({"box": {"low": [0, 0]}}, "missing or malformed"),
        ({"polynomial": "sin(x)"}, "not a polynomial"),
        ({"box": {}, "ball": {}}, "one key"),
    ],
)
def test_malformed_sets_are_refused_with_a_reason(data, message):
    with pytest.raises(ValueError, match=message):
        set_from_data(data, ["x", "y"])


def test_a_problem_file_missing_fields_is_refused(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: broken\nvariables: [x]\n")
    with pytest.raises(ValueError, match="lacks"):
        load_problem(path)


def test_a_certificate_reloads_its_network_barrier_exactly():
    pytest.importorskip("torch")
    from verifiers.certify.cegis import synthesise

    data = certify(problem("jet_engine"), "bounds", recheck_samples=10_000, time_limit=SAFETY_STOP)
    assert data["certified"] and data["validated"]
    assert data["conditions"]["flow"]["status"] == "proven"
    assert data["recheck"]["violations"] == {"initial": 0, "unsafe": 0, "flow": 0}
    barrier = read_barrier(json.loads(json.dumps(data))["barrier"], 2)
    original = synthesise(
        problem("jet_engine"), method="bounds", seed=0, time_limit=SAFETY_STOP
    ).barrier  # same seed
    points = problem("jet_engine").domain.sample(100, np.random.default_rng(0))
    np.testing.assert_array_equal(barrier(points), original(points))
    np.testing.assert_array_equal(barrier.gradient(points), original.gradient(points))
    with pytest.raises(ValueError, match="unknown barrier kind"):
        read_barrier({"kind": "spline"}, 2)


def test_shield_verify_prints_the_table_and_writes_the_certificate(tmp_path, capsys):
    out = tmp_path / "jet.json"
    code = main(["verify", "--problem", "jet_engine", "--method", "sos",
                 "--recheck-samples", "10000", "--out", str(out)])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "jet_engine" in printed and "sos" in printed
    data = json.loads(out.read_text())
    assert data["method"] == "sos" and data["certified"] and data["problem"]["name"] == "jet_engine"


def test_shield_verify_refuses_an_unknown_problem(tmp_path, capsys):
    code = main(["verify", "--problem", "barr_9", "--out", str(tmp_path / "x.json")])
    assert code == 2 and "unknown problem" in capsys.readouterr().err


def test_shield_verify_fails_when_the_one_method_asked_for_does_not_apply(tmp_path):
    out = str(tmp_path / "x.json")
    assert main(["verify", "--problem", "barr_2", "--method", "sos", "--out", out]) == 1
    assert json.loads((tmp_path / "x.json").read_text())["applicable"] is False


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: x\nvariables: [x, y\n", "not valid YAML"),
        (PRAJNA_YAML.replace("high: [2.5, 1]", "top: [2.5, 1]"), "domain must be"),
        (PRAJNA_YAML.replace("[x, y]", "[x, pi]"), "variables must be identifiers"),
    ],
)
def test_broken_problem_files_are_refused_with_a_reason(tmp_path, capsys, text, message):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_problem(path)
    assert main(["verify", "--file", str(path), "--out", str(tmp_path / "x.json")]) == 2
    assert message.split()[0] in capsys.readouterr().err


def test_shield_verify_refuses_a_negative_time_limit(capsys):
    with pytest.raises(SystemExit):
        main(["verify", "--problem", "jet_engine", "--time-limit", "-5", "--out", "x.json"])
    assert "must be > 0" in capsys.readouterr().err


STEERED_POINT_YAML = """
name: steered_point
variables: [x, y]
field: ["0", "0"]
inputs: [["1", "0"], ["0", "1"]]
input_box: {low: [-1, -1], high: [1, 1]}
domain: {low: [-2, -2], high: [2, 2]}
initial: {box: {low: [-0.5, -0.5], high: [0.5, 0.5]}}
unsafe: {ball: {centre: [1.4, 1.4], radius: 0.3}}
"""


def test_shield_verify_require_invariant_proves_the_safe_set_inside_the_domain(tmp_path, capsys):
    path, out = tmp_path / "point.yaml", tmp_path / "point.json"
    path.write_text(STEERED_POINT_YAML)
    code = main(["verify", "--file", str(path), "--method", "bounds", "--require-invariant",
                 "--recheck-samples", "10000", "--time-limit", str(SAFETY_STOP),
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    assert "bounds: {B >= 0} inside the domain: proven" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["certified"] and data["conditions"]["inside_domain"]["status"] == "proven"


@pytest.mark.parametrize("method", ["sos", "sampling"])
def test_shield_verify_refuses_require_invariant_without_a_learned_proof(tmp_path, capsys, method):
    code = main(["verify", "--problem", "jet_engine", "--method", method, "--require-invariant",
                 "--out", str(tmp_path / "x.json")])  # fmt: skip
    assert code == 2 and "--method bounds or all" in capsys.readouterr().err
