"""Problems and sets as data: JSON-ready dicts for certificates, and a user's own system in a
small YAML file, read into the same :class:`~verifiers.certify.problems.problem.BarrierProblem` as
the shipped ones.

A YAML problem file::

    name: my_system
    variables: [x, y]
    field: ["y", "-x - y + x**3 / 3"]          # x' = f(x), text in the expressions' grammar
    inputs: [["0", "1"]]                          # optional: g_j(x), one list per input ...
    input_box: {low: [-1], high: [1]}             # ... and the inputs' box
    domain: {low: [-3, -2], high: [2.5, 1]}
    initial: {ball: {centre: [1.5, 0], radius: 0.5}}
    unsafe:
      union:
        - {box: {low: [-3, -2], high: [-2, -1]}}
        - {polynomial: "0.16 - (x + 1)**2 - (y + 1)**2"}   # the set where it is >= 0

(``barr_3``'s system with an input on ``y'`` and an unsafe box added: ``--method bounds``
certifies it, as controlled problems take; ``examples/problems/`` holds complete files that
``shield verify`` certifies.)

Sets: ``box`` (``low``, ``high``), ``ball`` (``centre``, ``radius``), ``halfspace``
(``normal . x <= offset``), ``polynomial`` (text, the set where it is ``>= 0``), and
``union`` / ``intersection`` (lists) and ``difference`` (``[kept, removed]``) of them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial

from .problem import BarrierProblem
from .sets import Ball, Box, Difference, HalfSpace, Intersection, PolynomialSet, StateSet, Union


def polynomial_text(polynomial: Polynomial, variables: list[str]) -> str:
    """The polynomial in the expressions' grammar (coefficients exact: ``repr`` of floats), its
    terms in a fixed order (by exponents), so that equal polynomials have equal texts."""
    parts = []
    for exponents, coefficient in sorted(polynomial.terms.items()):
        factors = [repr(coefficient)]
        factors += [f"{v}**{k}" for v, k in zip(variables, exponents, strict=True) if k]
        parts.append("*".join(factors))
    return " + ".join(parts) if parts else "0"


def _parse_polynomial(text: str, variables: list[str]) -> Polynomial:
    # a field of n copies, since a field's polynomials have one variable per coordinate
    polynomials = VectorField.parse([text] * len(variables), variables).polynomials()
    if polynomials is None:
        raise ValueError(f"the set's text {text!r} is not a polynomial")
    return polynomials[0]


def set_to_data(region: StateSet, variables: list[str]) -> dict[str, Any]:
    """The set as a JSON-ready dict (the YAML form of the module docstring)."""
    if isinstance(region, Box):
        return {"box": {"low": region.low.tolist(), "high": region.high.tolist()}}
    if isinstance(region, Ball):
        return {"ball": {"centre": region.centre.tolist(), "radius": region.radius}}
    if isinstance(region, HalfSpace):
        return {"halfspace": {"normal": region.normal.tolist(), "offset": region.offset}}
    if isinstance(region, PolynomialSet):
        return {"polynomial": polynomial_text(region.polynomial, variables)}
    if isinstance(region, Union):
        return {"union": [set_to_data(p, variables) for p in region.parts]}
    if isinstance(region, Intersection):
        return {"intersection": [set_to_data(p, variables) for p in region.parts]}
    if isinstance(region, Difference):
        return {"difference": [set_to_data(region.kept, variables),
                               set_to_data(region.removed, variables)]}  # fmt: skip
    raise ValueError(f"cannot write a {type(region).__name__} as data")


def set_from_data(data: Any, variables: list[str]) -> StateSet:
    """The set a dict describes (module docstring); ``ValueError`` naming what is wrong."""
    if not (isinstance(data, dict) and len(data) == 1):
        raise ValueError(f"a set is a mapping with one key (box, ball, halfspace, polynomial, "
                         f"union, intersection, difference), got {data!r}")  # fmt: skip
    ((kind, value),) = data.items()
    try:
        if kind == "box":
            return Box(value["low"], value["high"])
        if kind == "ball":
            return Ball(value["centre"], value["radius"])
        if kind == "halfspace":
            return HalfSpace(value["normal"], value["offset"])
        if kind == "polynomial":
            return PolynomialSet(_parse_polynomial(str(value), variables))
        if kind in ("union", "intersection"):
            parts = tuple(set_from_data(p, variables) for p in value)
            return Union(parts) if kind == "union" else Intersection(parts)
        if kind == "difference":
            if not (isinstance(value, list) and len(value) == 2):
                raise ValueError(f"a difference is [kept, removed], got {value!r}")
            kept, removed = value
            return Difference(set_from_data(kept, variables), set_from_data(removed, variables))
    except (KeyError, TypeError) as error:
        raise ValueError(
            f"set {kind!r}: missing or malformed field ({error}) in {value!r}"
        ) from None
    raise ValueError(f"unknown set kind {kind!r}: box, ball, halfspace, polynomial, union, "
                     "intersection or difference")  # fmt: skip


def problem_to_data(problem: BarrierProblem) -> dict[str, Any]:
    """The problem as a JSON-ready dict (the YAML form)."""
    variables = list(problem.field.expressions[0].variables)
    data: dict[str, Any] = {
        "name": problem.name,
        "variables": variables,
        "field": problem.field.sources,
        "domain": {"low": problem.domain.low.tolist(), "high": problem.domain.high.tolist()},
        "initial": set_to_data(problem.initial, variables),
        "unsafe": set_to_data(problem.unsafe, variables),
    }
    if problem.input_box is not None:
        data["inputs"] = [g.sources for g in problem.inputs]
        data["input_box"] = {"low": problem.input_box.low.tolist(),
                             "high": problem.input_box.high.tolist()}  # fmt: skip
    return data


def problem_from_data(data: dict[str, Any]) -> BarrierProblem:
    """The problem a dict describes (the YAML form of the module docstring)."""
    missing = {"name", "variables", "field", "domain", "initial", "unsafe"} - set(data)
    if missing:
        raise ValueError(f"the problem lacks {sorted(missing)}")
    variables = [str(v) for v in data["variables"]]
    inputs = tuple(VectorField.parse(g, variables) for g in data.get("inputs", ()))
    return BarrierProblem(
        str(data["name"]),
        _box(data["domain"], "domain"),
        set_from_data(data["initial"], variables),
        set_from_data(data["unsafe"], variables),
        VectorField.parse([str(s) for s in data["field"]], variables),
        inputs,
        _box(data["input_box"], "input_box") if data.get("input_box") is not None else None,
    )


def _box(data: Any, field: str) -> Box:
    """``{low: [...], high: [...]}`` as a Box; ``ValueError`` naming the field otherwise."""
    if not (isinstance(data, dict) and {"low", "high"} <= set(data)):
        raise ValueError(f"{field} must be {{low: [...], high: [...]}}, got {data!r}")
    return Box(data["low"], data["high"])


def load_problem(path: str | Path) -> BarrierProblem:
    """A user's problem from a YAML file (module docstring)."""
    with open(path, encoding="utf-8") as handle:
        try:
            data = yaml.safe_load(handle)
        except yaml.YAMLError as error:
            raise ValueError(f"{path} is not valid YAML: {error}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a problem file is a YAML mapping")
    return problem_from_data(data)
