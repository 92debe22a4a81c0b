"""A certificate checked when it is loaded, not believed.

:func:`check_certificate` takes a certificate's JSON data (:mod:`verifiers.certify.certificate`)
and trusts none of its verdicts:

1. the types, strictly: ``format`` exact, ``certified`` the boolean ``true``, every number
   finite, the barrier's shapes those of the problem's state;
2. the problem, when the caller poses one (the environment a shield guards): the certificate's
   problem must be the same system (field, inputs and disturbances with their boxes, domain
   and its faces, held input, initial and unsafe sets), whatever its name;
3. the proof, redone: a ``bounds`` certificate by branch and bound (a box budget, so the re-proof
   ends in bounded work whatever the file says); an ``sos`` certificate from its stored Gram
   matrices with numpy alone (:mod:`verifiers.certify.sos.conditions`), no solver; a
   ``sampling`` one (accepted only when asked for) by a fresh sampling search.

A certificate that fails any step is refused with a :class:`CertificateError` that names the
step, the condition and, where the proof found one, the point that refutes it. A verdict is
remembered for the exact content checked (a hash of the certificate, the posed problem and the
options), so a process that builds many shields from one file proves it once.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.bounds.barrier_models import (
    BoundedBarrier,
    NetworkBarrier,
    PolynomialBarrier,
)
from verifiers.certify.bounds.branch_and_bound import prove_barrier
from verifiers.certify.bounds.network import ACTIVATIONS, MLP
from verifiers.certify.problems.files import problem_from_data, problem_to_data
from verifiers.certify.problems.problem import BarrierProblem

from .methods import METHODS, SOUND_METHODS
from .sampling import sampling_validate
from .threads import single_threaded

FORMAT = "barrier-shield certificate 1"  # the format string every certificate carries
LEARNED_CONDITIONS = ("initial", "unsafe", "flow")


class CertificateError(ValueError):
    """A certificate refused on load: the message names what failed and where."""


@dataclass(frozen=True)
class CheckedCertificate:
    """A certificate that passed :func:`check_certificate`.

    Attributes:
        problem: the problem it certifies (re-read from its data).
        barrier: the barrier ``B`` (``B >= 0`` safe).
        alpha: the flow condition's rate (1/s).
        epsilon: the strict margin on the initial and unsafe sets.
        method: ``bounds``, ``sos`` or (when allowed) ``sampling``.
        certified: proven by the re-proof (False only for an allowed sampling certificate).
        inside_domain: the re-proof showed ``{B >= 0}`` inside the domain.
    """

    problem: BarrierProblem
    barrier: BoundedBarrier
    alpha: float
    epsilon: float
    method: str
    certified: bool
    inside_domain: bool


def _number(value: Any, where: str, positive: bool = False, non_negative: bool = False) -> float:
    """A finite real (not a boolean, not a string), with its sign checked."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CertificateError(f"{where} must be a finite number, got {value!r}")
    if (positive and not value > 0) or (non_negative and not value >= 0):
        raise CertificateError(f"{where} must be {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def _matrix(value: Any, where: str, shape: tuple[int, ...]) -> np.ndarray:
    """A finite real array of the given shape (nested lists of numbers only)."""

    def numbers(item: Any) -> bool:
        if isinstance(item, list):
            return all(numbers(i) for i in item)
        return isinstance(item, (int, float)) and not isinstance(item, bool)

    if not numbers(value):
        raise CertificateError(f"{where} must be nested lists of numbers")
    array = np.asarray(value, dtype=float)
    if array.shape != shape or not np.isfinite(array).all():
        raise CertificateError(f"{where} must be finite numbers of shape {shape}, got shape "
                               f"{array.shape}")  # fmt: skip
    return array


def read_barrier(data: Any, dim: int) -> BoundedBarrier:
    """The barrier a certificate's ``barrier`` entry describes, checked strictly against a
    state of ``dim`` coordinates: a ``network`` (layers of finite weights and biases, the first
    taking ``dim`` inputs, the last giving one output) or a ``polynomial`` (``n_vars == dim``,
    exponent lists of ``dim`` non-negative integers, finite coefficients)."""
    if not isinstance(data, dict):
        raise CertificateError(f"the barrier must be a mapping, got {type(data).__name__}")
    kind = data.get("kind")
    if kind == "network":
        layers, activation = data.get("layers"), data.get("activation")
        if activation not in ACTIVATIONS or activation == "relu":
            raise CertificateError(f"barrier.activation must be tanh or softplus, got "
                                   f"{activation!r}")  # fmt: skip
        if not isinstance(layers, list) or not layers:
            raise CertificateError("barrier.layers must be a non-empty list")
        parsed, width = [], dim
        for i, layer in enumerate(layers):
            if not isinstance(layer, dict) or not isinstance(layer.get("bias"), list):
                raise CertificateError(f"barrier.layers[{i}] must hold a weight and a bias list")
            out = 1 if i == len(layers) - 1 else len(layer["bias"])
            weight = _matrix(layer.get("weight"), f"barrier.layers[{i}].weight", (out, width))
            bias = _matrix(layer["bias"], f"barrier.layers[{i}].bias", (out,))
            parsed.append((weight, bias))
            width = out
        return NetworkBarrier(MLP(tuple(parsed), activation))
    if kind == "polynomial":
        if data.get("n_vars") != dim or isinstance(data.get("n_vars"), bool):
            raise CertificateError(f"barrier.n_vars must be the problem's {dim} states, got "
                                   f"{data.get('n_vars')!r}")  # fmt: skip
        terms = data.get("terms")
        if not isinstance(terms, list):
            raise CertificateError("barrier.terms must be a list of [exponents, coefficient]")
        parsed_terms: dict[tuple[int, ...], float] = {}
        for k, term in enumerate(terms):
            where = f"barrier.terms[{k}]"
            if not (isinstance(term, list) and len(term) == 2 and isinstance(term[0], list)):
                raise CertificateError(f"{where} must be [exponents, coefficient]")
            exponents = term[0]
            if len(exponents) != dim or not all(
                    isinstance(e, int) and not isinstance(e, bool) and 0 <= e <= 64
                    for e in exponents):  # fmt: skip
                raise CertificateError(f"{where}: exponents must be {dim} integers in [0, 64]")
            key = tuple(exponents)
            if key in parsed_terms:
                raise CertificateError(f"{where}: the monomial {key} appears twice")
            parsed_terms[key] = _number(term[1], f"{where} coefficient")
        return PolynomialBarrier(Polynomial(dim, parsed_terms))
    raise CertificateError(f"unknown barrier kind {kind!r}: network or polynomial")


def _same_problem(stated: BarrierProblem, posed: BarrierProblem) -> None:
    """Refuse a certificate whose problem is not the posed one (names aside)."""
    mine, theirs = problem_to_data(stated), problem_to_data(posed)
    mine.pop("name"), theirs.pop("name")
    for key in sorted(set(mine) | set(theirs)):
        if mine.get(key) != theirs.get(key):
            raise CertificateError(
                f"the certificate is for another problem than {posed.name!r}: its {key} is "
                f"{mine.get(key)!r}, the environment's is {theirs.get(key)!r}"
            )


def _verdicts(data: dict[str, Any], allow_validated: bool) -> str:
    """The method, after the stated verdicts are checked for type and consistency."""
    method = data.get("method")
    if method not in METHODS:
        raise CertificateError(f"method must be one of {METHODS}, got {method!r}")
    certified, validated = data.get("certified"), data.get("validated", False)
    if not isinstance(certified, bool) or not isinstance(validated, bool):
        raise CertificateError(f"certified and validated must be true or false, got "
                               f"{certified!r} and {validated!r}")  # fmt: skip
    if certified and method not in SOUND_METHODS:
        raise CertificateError(f"a {method} certificate cannot be certified: only "
                               f"{SOUND_METHODS} prove")  # fmt: skip
    if not certified and not (allow_validated and validated):
        raise CertificateError(
            "the certificate's barrier was not certified (proven by bounds or SOS); pass "
            "allow_validated=True to use one that sampling only validated"
        )
    conditions = data.get("conditions")
    if not isinstance(conditions, dict):
        raise CertificateError("conditions must be a mapping")
    if certified:
        for name, entry in conditions.items():
            status = entry.get("status") if isinstance(entry, dict) else None
            if name != "inside_domain" and not name.startswith("inside_domain[") and \
                    status != "proven":  # fmt: skip
                raise CertificateError(f"the certificate says certified, but its condition "
                                       f"{name!r} is {status!r}")  # fmt: skip
    recheck = data.get("recheck")
    if isinstance(recheck, dict) and any(recheck.get("violations", {}).values()):
        raise CertificateError(f"its fresh-sample re-check found violations: "
                               f"{recheck['violations']}")  # fmt: skip
    return method


def _reprove_bounds(
    problem: BarrierProblem, barrier: BoundedBarrier, alpha: float, epsilon: float,
    max_boxes: int,
) -> bool:  # fmt: skip
    """Branch and bound again; ``CertificateError`` naming the first condition not proven."""
    proofs = prove_barrier(problem, barrier, alpha, epsilon, max_boxes=max_boxes)
    held = ("held",) if problem.held_input is not None else ()
    for name in LEARNED_CONDITIONS + held:
        proof = proofs.get(name)
        if proof is None or not proof.proven:
            where = ("" if proof is None or proof.counterexample is None
                     else f" at x = {np.round(proof.counterexample, 6).tolist()}")  # fmt: skip
            status = "not reached" if proof is None else proof.status
            raise CertificateError(f"the re-proof of condition {name!r} failed: {status}{where} "
                                   f"(branch and bound, {max_boxes:,} boxes)")  # fmt: skip
    return proofs["inside_domain"].proven


def _sos_grams(data: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    stored = (data.get("sos") or {}).get("grams")
    if not isinstance(stored, dict) or not stored:
        raise CertificateError("an sos certificate must store its Gram matrices (sos.grams): "
                               "remake it with this version")  # fmt: skip
    grams = {}
    for name, entry in stored.items():
        if not (isinstance(entry, dict) and isinstance(entry.get("basis"), list)
                and isinstance(entry.get("matrix"), list)):  # fmt: skip
            raise CertificateError(f"sos.grams[{name!r}] must hold a basis and a matrix")
        grams[name] = (entry["basis"], entry["matrix"])
    return grams


def _reprove_sos(
    problem: BarrierProblem, barrier: BoundedBarrier, alpha: float, epsilon: float,
    data: dict[str, Any],
) -> bool:  # fmt: skip
    """The numpy-only re-check of every stored Gram matrix; ``CertificateError`` naming the
    first constraint not proven."""
    from verifiers.certify.sos.conditions import (
        barrier_conditions,
        face_conditions,
        recheck_conditions,
    )

    if not isinstance(barrier, PolynomialBarrier):
        raise CertificateError("an sos certificate's barrier must be a polynomial")
    grams = _sos_grams(data)
    try:
        conditions = barrier_conditions(problem, barrier.polynomial, alpha, epsilon)
    except ValueError as error:
        raise CertificateError(f"an sos certificate for this problem: {error}") from None
    for check in recheck_conditions(conditions, grams, problem.dim):
        if not check.proven:
            raise CertificateError(
                f"the SOS re-check of {check.name!r} failed: lambda_min {check.min_eigenvalue:.3g}"
                f" does not exceed the residual {check.residual:.3g}"
            )
    faces = face_conditions(problem, barrier.polynomial)
    if not all(name in grams for name, _, _ in faces):
        return False
    return all(c.proven for c in recheck_conditions(faces, grams, problem.dim))


_PROVEN: dict[str, CheckedCertificate] = {}  # content hash -> verdict (module docstring)


def check_certificate(
    data: Any,
    problem: BarrierProblem | None = None,
    allow_validated: bool = False,
    require_invariant: bool = False,
    max_boxes: int = 400_000,
    resample: int = 20_000,
    controlled: bool = False,
) -> CheckedCertificate:
    """Check a certificate's data (module docstring) and return what it proves.

    Args:
        problem: the problem the caller poses (None: any problem the certificate states).
        allow_validated: accept a certificate that sampling only validated (re-searched with
            ``resample`` fresh samples per condition; it proves nothing).
        require_invariant: refuse a certificate that does not prove ``{B >= 0}`` inside the
            domain (then the guarantee would end where trajectories leave it).
        max_boxes: the branch and bound's box budget per condition for the re-proof.
        resample: the fresh samples per condition that re-search a validated barrier.
        controlled: refuse a problem without inputs (a shield needs a control-affine one).
    """
    try:
        posed = problem_to_data(problem) if problem is not None else None
        content = json.dumps([data, posed, allow_validated, require_invariant, max_boxes,
                              resample, controlled], sort_keys=True)  # fmt: skip
        key = hashlib.sha256(content.encode()).hexdigest()
    except (TypeError, ValueError):
        key = None  # not JSON data: checked (and refused) below, never remembered
    if key in _PROVEN:
        return _PROVEN[key]
    checked = _check(data, problem, allow_validated, require_invariant, max_boxes, resample,
                     controlled)  # fmt: skip
    if key is not None:
        _PROVEN[key] = checked
    return checked


@single_threaded()
def _check(
    data: Any,
    problem: BarrierProblem | None,
    allow_validated: bool,
    require_invariant: bool,
    max_boxes: int,
    resample: int,
    controlled: bool,
) -> CheckedCertificate:
    if not isinstance(data, dict):
        raise CertificateError(f"a certificate is a JSON object, got {type(data).__name__}")
    if "certificates" in data:
        raise CertificateError("this file holds several certificates (shield verify --method "
                               "all): pass one of its 'certificates'")  # fmt: skip
    if data.get("format") != FORMAT:
        raise CertificateError(f"not a certificate of format {FORMAT!r}: {data.get('format')!r}")
    method = _verdicts(data, allow_validated)
    missing = {"problem", "barrier", "alpha", "epsilon"} - set(data)
    if missing:
        raise CertificateError(f"the certificate lacks {sorted(missing)}")
    try:
        stated = problem_from_data(data["problem"])
    except (ValueError, TypeError, KeyError) as error:
        raise CertificateError(f"the certificate's problem: {error}") from None
    if problem is not None:
        _same_problem(stated, problem)
    if controlled and stated.input_box is None:
        raise CertificateError(f"problem {stated.name!r} has no inputs: a shield needs a "
                               "control-affine problem (inputs and input_box)")  # fmt: skip
    barrier = read_barrier(data["barrier"], stated.dim)
    alpha = _number(data["alpha"], "alpha", non_negative=True)
    epsilon = _number(data["epsilon"], "epsilon", positive=method in SOUND_METHODS,
                      non_negative=True)  # fmt: skip
    if method == "bounds" and data["certified"]:
        inside = _reprove_bounds(stated, barrier, alpha, epsilon, max_boxes)
    elif method == "sos" and data["certified"]:
        inside = _reprove_sos(stated, barrier, alpha, epsilon, data)
    else:
        seed = data.get("seed", 0)
        rng = np.random.default_rng(seed if isinstance(seed, int) else 0)
        report = sampling_validate(stated, barrier, barrier.gradient, rng, resample, epsilon,
                                   alpha)  # fmt: skip
        bad = [n for n, c in report.conditions.items() if not c.holds]
        if bad:
            raise CertificateError(f"a fresh sampling search refutes the validated barrier on "
                                   f"{bad}")  # fmt: skip
        inside = False
    if require_invariant and not inside:
        raise CertificateError(
            "the certificate does not prove {B >= 0} inside the domain (inside_domain), so its "
            "guarantee ends where trajectories leave the domain; pass require_invariant=False "
            "to accept it"
        )
    return CheckedCertificate(stated, barrier, alpha, epsilon, method, data["certified"], inside)
