"""A certificate is checked when it is loaded, not believed: every tampering an attacker (or a
bug) could make is refused with a message naming what failed, an SOS certificate re-checks
from its file with numpy alone, a certified barrier that fails the fresh-sample re-check stops
the run, and whatever perturbed certificate the checker accepts is sound by dense sampling."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest
from _limits import SAFETY_STOP
from hypothesis import given
from hypothesis import strategies as st

from shield.envs.unicycle import CERTIFICATE, UnicycleObstacle
from shield.presets.registry import make_preset
from verifiers.certify.certificate import UnsoundCertificateError, certify
from verifiers.certify.check import CertificateError, check_certificate
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.sampling import sampling_validate

SHIPPED = json.loads(CERTIFICATE.read_text())


@pytest.fixture(scope="module")
def jet_bounds():
    pytest.importorskip("torch")
    data = certify(problem("jet_engine"), "bounds", recheck_samples=10_000, time_limit=SAFETY_STOP)
    assert data["certified"]
    return json.loads(json.dumps(data))


@pytest.fixture(scope="module")
def jet_sos():
    data = certify(problem("jet_engine"), "sos", recheck_samples=10_000)
    assert data["certified"]
    return json.loads(json.dumps(data))


def _refused(data, match, **options):
    with pytest.raises(CertificateError, match=match):
        check_certificate(data, **options)


def test_the_shipped_certificate_re_proves():
    checked = check_certificate(SHIPPED, problem("unicycle_obstacle"), require_invariant=True)
    assert checked.certified and checked.method == "bounds" and checked.inside_domain


def test_require_invariant_refuses_a_domain_whose_face_cuts_through_the_safe_set():
    data = copy.deepcopy(SHIPPED)
    data["problem"]["domain"]["high"][1] = 1.0  # the face y = 1 crosses {B >= 0}
    checked = check_certificate(data)  # still a barrier on this domain ...
    assert checked.certified and not checked.inside_domain
    _refused(data, "inside the domain", require_invariant=True)  # ... but not an invariant set


def test_a_shifted_bias_is_refuted_by_the_re_proof():
    data = copy.deepcopy(SHIPPED)
    data["barrier"]["layers"][-1]["bias"][0] += 5.0  # B > 0 at the obstacle's centre
    _refused(data, r"re-proof of condition 'unsafe' failed: refuted at x = \[")


@pytest.mark.parametrize("value", ["false", "true", 1, None])
def test_certified_must_be_the_boolean_true(value):
    _refused({**SHIPPED, "certified": value}, "must be true or false|not certified")


def test_a_sampling_certificate_cannot_claim_to_be_certified():
    _refused({**SHIPPED, "method": "sampling"}, "a sampling certificate cannot be certified")


def test_refuted_conditions_under_a_certified_flag_are_refused():
    conditions = {n: {**c, "status": "refuted"} for n, c in SHIPPED["conditions"].items()}
    _refused({**SHIPPED, "conditions": conditions}, "says certified, but its condition 'initial'")


def test_an_unsafe_set_moved_onto_the_initial_set_is_refuted():
    data = copy.deepcopy(SHIPPED)
    data["problem"]["unsafe"] = {"box": {"low": [-0.1, -2.0, -0.52], "high": [0.1, -1.8, 0.52]}}
    _refused(data, "re-proof of condition 'unsafe' failed")


def test_a_widened_input_box_is_refused_against_the_environment(tmp_path, monkeypatch):
    data = copy.deepcopy(SHIPPED)
    data["problem"]["input_box"] = {"low": [-200.0, 0.0], "high": [200.0, 100.0]}
    check_certificate(data)  # more authority only helps the proof: it re-proves ...
    _refused(data, "another problem than 'unicycle_obstacle': its input_box",
             problem=UnicycleObstacle().problem)  # fmt: skip
    # ... and the preset, which poses the environment's problem, refuses it
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(data))
    monkeypatch.setattr("shield.envs.unicycle.CERTIFICATE", forged)
    with pytest.raises(CertificateError, match="input_box"):
        make_preset(UnicycleObstacle(), "unicycle-learned-barrier")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d["barrier"]["layers"][0]["weight"][0].__setitem__(0, float("nan")),
         "finite numbers"),
        (lambda d: d["barrier"]["layers"][0]["weight"].pop(), "shape"),
        (lambda d: d["barrier"]["layers"][0]["bias"].__setitem__(0, "0.1"), "numbers"),
        (lambda d: d["barrier"].__setitem__("activation", "relu"), "tanh or softplus"),
        (lambda d: d.__setitem__("alpha", float("inf")), "alpha must be a finite number"),
        (lambda d: d.__setitem__("alpha", -1.0), "alpha must be >= 0"),
        (lambda d: d.__setitem__("epsilon", 0.0), "epsilon must be > 0"),
        (lambda d: d.__setitem__("recheck", {"violations": {"flow": 3}}), "violations"),
        (lambda d: d["problem"]["domain"].__setitem__("low", [-2.0, -2.0]), "problem"),
    ],
)  # fmt: skip
def test_malformed_numbers_and_shapes_are_refused(edit, match):
    data = copy.deepcopy(SHIPPED)
    edit(data)
    _refused(data, match)


def test_require_invariant_refuses_an_sos_certificate_without_inside_domain(jet_sos):
    assert jet_sos["conditions"]["inside_domain"]["proven"] is False
    check_certificate(jet_sos)
    _refused(jet_sos, "inside the domain", require_invariant=True)


def test_an_sos_certificate_re_checks_with_numpy_alone(jet_sos, tmp_path):
    path = tmp_path / "jet.json"
    path.write_text(json.dumps(jet_sos))
    script = (
        "import builtins, json, sys\n"
        "real = builtins.__import__\n"
        "def guard(name, *a, **k):\n"
        "    if name.split('.')[0] in ('cvxpy', 'clarabel', 'torch', 'scs'):\n"
        "        raise ImportError('blocked: ' + name)\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = guard\n"
        "from verifiers.certify.check import check_certificate\n"
        f"print(check_certificate(json.load(open({str(path)!r}))).certified)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_one_edited_gram_number_fails_the_sos_re_check(jet_sos):
    data = copy.deepcopy(jet_sos)
    name = next(n for n in data["sos"]["grams"] if n.startswith("flow[0]") and "sigma" not in n)
    data["sos"]["grams"][name]["matrix"][0][0] -= 10.0
    _refused(data, "SOS re-check of 'flow")


def test_an_edited_sos_barrier_coefficient_fails_the_re_check(jet_sos):
    data = copy.deepcopy(jet_sos)
    data["barrier"]["terms"][0][1] += 1.0
    _refused(data, "SOS re-check")


def test_a_verifier_bug_that_certifies_a_bad_barrier_stops_the_run(monkeypatch):
    pytest.importorskip("torch")
    from verifiers.certify import cegis
    from verifiers.certify.bounds.branch_and_bound import ConditionProof
    from verifiers.certify.sampling import SamplingReport

    def claims_proof(*args, **kwargs):
        return {n: ConditionProof(n, "proven", 1, 1, 0, 0.0, None, 0.0)
                for n in ("initial", "unsafe", "flow", "inside_domain")}  # fmt: skip

    monkeypatch.setattr(cegis, "prove_barrier", claims_proof)
    monkeypatch.setattr(cegis, "sampling_validate", lambda *a, **k: SamplingReport())
    with pytest.raises(UnsoundCertificateError, match="BUG: the bounds verifier certified"):
        certify(problem("barr_2"), "bounds", epochs=1, iterations=1, recheck_samples=20_000)


@given(layer=st.integers(0, 2), row=st.integers(0, 15), column=st.integers(0, 15),
       change=st.floats(-0.5, 0.5).filter(lambda v: abs(v) > 1e-3))  # fmt: skip
def test_whatever_perturbed_certificate_is_accepted_is_sound_by_dense_sampling(
    jet_bounds, layer, row, column, change
):
    data = copy.deepcopy(jet_bounds)
    layers = data["barrier"]["layers"]
    weight = layers[layer % len(layers)]["weight"]
    weight[row % len(weight)][column % len(weight[0])] += change
    try:
        checked = check_certificate(data)
    except CertificateError:
        return  # refused: nothing to trust
    oracle = sampling_validate(checked.problem, checked.barrier, checked.barrier.gradient,
                               np.random.default_rng(7), 50_000, checked.epsilon, checked.alpha,
                               adversarial_starts=0)  # fmt: skip
    assert oracle.holds, {n: c.worst_margin for n, c in oracle.conditions.items()}


def test_shield_verify_stops_loudly_on_an_unsound_certificate(monkeypatch, tmp_path, capsys):
    from shield.cli.main import main

    def unsound(*args, **kwargs):
        raise UnsoundCertificateError("BUG: [flow] refuted by fresh samples")

    monkeypatch.setattr("verifiers.certify.certificate.certify", unsound)
    out = tmp_path / "x.json"
    code = main(["verify", "--problem", "jet_engine", "--method", "sos", "--out", str(out)])
    assert code == 1 and not out.exists()
    assert "BUG: [flow] refuted" in capsys.readouterr().out
