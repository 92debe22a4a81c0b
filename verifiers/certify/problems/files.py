"""Problems and sets as data: JSON-ready dicts for certificates, and a user's own system in a
small YAML file, read into the same :class:`~verifiers.certify.problems.problem.BarrierProblem` as
the shipped ones.

A YAML problem file::

    name: my_system
    variables: [x, y]
    field: ["y", "-x - y + x**3 / 3"]          # x' = f(x), text in the expressions' grammar
    inputs: [["0", "1"]]                          # optional: g_j(x), one list per input ...
    input_box: {low: [-1], high: [1]}             # ... and the inputs' box
    disturbances: [["1", "0"]]                    # optional: h_j(x), worst case ...
    disturbance_box: {low: [-0.1], high: [0.1]}   # ... over this box
    faces: [[outside, outside], [closed, inside]] # optional: per variable, (low, high) kinds
    held_input: [-1]                              # optional: the safety controller's input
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

What is checked, each refusal a :class:`ProblemFileError` (a ``ValueError``) of one line that
names the file, the problem and the field (``field[1]``, ``domain.low[0]``,
``unsafe.union[0].ball.radius``):

- the file: a regular file of at most :data:`MAX_FILE_BYTES` bytes of UTF-8 YAML, of at most
  :data:`MAX_YAML_NODES` values nested at most :data:`MAX_YAML_DEPTH` levels, without aliases
  (``*name``: "billion laughs");
- the fields: the ones above and no others; ``name`` one line of at most 100 printable
  characters; 1 to :data:`MAX_VARIABLES` variables (identifiers, not ``pi``, the functions nor
  Python's keywords);
- numbers: ints or floats, finite (not ``.inf``, ``.nan``), not booleans (YAML's ``true`` is
  not 1) nor text (YAML reads ``1e-3`` as text: write ``1.0e-3``); every vector has one entry
  per variable (per input for ``input_box``, per disturbance for ``disturbance_box``);
  ``low <= high`` (``<`` for the domain); ``held_input`` inside ``input_box``; a radius
  ``> 0``; a half-space normal not zero;
- faces: one ``[low, high]`` pair per variable, each one of
  :data:`~verifiers.certify.problems.problem.FACE_KINDS`;
- expressions: the grammar and limits of :mod:`verifiers.certify.algebra.expressions` (a
  ``polynomial`` set's text must expand as a polynomial);
- sets: nested at most :data:`MAX_SET_DEPTH` levels, at most :data:`MAX_SET_PARTS` sets in
  all, unions and intersections of at least one set; the initial and unsafe sets must sample
  within the domain (what every method does first): an empty set, one outside the domain, or
  one that fills too little of its bounding box is refused here, not halfway through a run.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from verifiers.certify.algebra.expressions import (
    Expression,
    VectorField,
    check_variables,
    shorten,
)
from verifiers.certify.algebra.polynomial import Polynomial

from .problem import FACE_KINDS, BarrierProblem
from .sets import Ball, Box, Difference, HalfSpace, Intersection, PolynomialSet, StateSet, Union

MAX_FILE_BYTES = 100_000
MAX_YAML_NODES = 10_000
MAX_YAML_DEPTH = 64
MAX_VARIABLES = 100
MAX_SET_DEPTH = 16
MAX_SET_PARTS = 256
_FIELDS = (
    "name",
    "variables",
    "field",
    "domain",
    "initial",
    "unsafe",
    "inputs",
    "input_box",
    "disturbances",
    "disturbance_box",
    "faces",
    "held_input",
)
_REQUIRED = _FIELDS[:6]
_SET_KINDS = "box, ball, halfspace, polynomial, union, intersection or difference"
# the initial and unsafe sets must give this many points in this many batches (twice the rate
# the methods need: they draw 100 batches)
_CHECK_POINTS, _CHECK_TRIES = 1000, 50
_NUMERIC = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


class ProblemFileError(ValueError):
    """A problem file or a problem's data is wrong; the message (one line) says where and how
    (module docstring)."""


def polynomial_text(polynomial: Polynomial, variables: list[str]) -> str:
    """The polynomial in the expressions' grammar (coefficients exact: ``repr`` of floats), its
    terms in a fixed order (by exponents), so that equal polynomials have equal texts."""
    parts = []
    for exponents, coefficient in sorted(polynomial.terms.items()):
        factors = [repr(coefficient)]
        factors += [f"{v}**{k}" for v, k in zip(variables, exponents, strict=True) if k]
        parts.append("*".join(factors))
    return " + ".join(parts) if parts else "0"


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


def _describe(value: Any) -> str:
    """What a user wrote, for a message: the value (cut short) and its YAML type."""
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean; YAML's true and false are not numbers)"
    kind = {str: "text", dict: "a mapping", list: "a list", type(None): "nothing"}
    return f"{shorten(value, 40)} ({kind.get(type(value), type(value).__name__)})"


def _number(value: Any, where: str) -> float:
    """A finite int or float (not a boolean, not text)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        numeric = isinstance(value, str) and _NUMERIC.fullmatch(value.strip())
        hint = "; write it without quotes (1e-3 as 1.0e-3: YAML reads 1e-3 as text)"
        hint = hint if numeric else ""
        raise ValueError(f"{where}: must be a number, got {_describe(value)}{hint}")
    try:
        number = float(value)
    except OverflowError:
        raise ValueError(f"{where}: {shorten(value, 30)} is beyond the float range") from None
    if not math.isfinite(number):
        raise ValueError(f"{where}: must be a finite number, got {number}")
    return number


def _list(value: Any, where: str, length: int | None = None, what: str = "entries") -> list:
    """A list, of ``length`` entries when given."""
    if not isinstance(value, list):
        raise ValueError(f"{where}: must be a list, got {_describe(value)}")
    if length is not None and len(value) != length:
        raise ValueError(f"{where}: must have {length} {what}, got {len(value)}")
    return value


def _vector(
    value: Any, where: str, dim: int, what: str = "entries (one per variable)"
) -> np.ndarray:
    """A list of ``dim`` finite numbers."""
    entries = _list(value, where, dim, what)
    return np.array([_number(v, f"{where}[{i}]") for i, v in enumerate(entries)])


def _fields(value: Any, where: str, keys: tuple[str, ...]) -> dict:
    """A mapping with exactly ``keys``."""
    shape = "{" + ", ".join(f"{k}: ..." for k in keys) + "}"
    if not (isinstance(value, dict) and set(value) == set(keys)):
        got = f"the keys {sorted(map(str, value))}" if isinstance(value, dict) else _describe(value)
        raise ValueError(f"{where} must be {shape} (missing or malformed fields), got {got}")
    return value


def _box(value: Any, where: str, dim: int, what: str = "entries (one per variable)",
         strict: bool = False) -> Box:  # fmt: skip
    """``{low: [...], high: [...]}`` with ``low <= high`` (``<`` when ``strict``)."""
    data = _fields(value, where, ("low", "high"))
    low = _vector(data["low"], f"{where}.low", dim, what)
    high = _vector(data["high"], f"{where}.high", dim, what)
    for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
        if lo > hi or (strict and lo == hi):
            relation = "must be below" if strict else "must not be above"
            raise ValueError(f"{where}: low[{i}] = {lo:g} {relation} high[{i}] = {hi:g}")
    return Box(low, high)


def _text(value: Any, where: str) -> str:
    """An expression's text: a string, or a number written as one."""
    if isinstance(value, str):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        _number(value, where)
        return str(value) if isinstance(value, int) else repr(value)
    raise ValueError(f"{where}: must be an expression (text), got {_describe(value)}")


def _expression(value: Any, where: str, variables: list[str]) -> Expression:
    text = _text(value, where)
    try:
        return Expression(text, variables)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def _field(value: Any, where: str, variables: list[str]) -> VectorField:
    """One expression per variable."""
    entries = _list(value, where, len(variables), "expressions (one per variable)")
    return VectorField(tuple(_expression(v, f"{where}[{i}]", variables)
                             for i, v in enumerate(entries)))  # fmt: skip


class _SetReader:
    """Sets from data (module docstring), counting them against :data:`MAX_SET_PARTS`."""

    def __init__(self, variables: list[str]) -> None:
        self.variables, self.parts = variables, 0

    def read(self, data: Any, where: str, depth: int = 1) -> StateSet:
        self.parts += 1
        if depth > MAX_SET_DEPTH or self.parts > MAX_SET_PARTS:
            raise ValueError(f"{where}: sets nest more than {MAX_SET_DEPTH} levels deep or "
                             f"number more than {MAX_SET_PARTS}")  # fmt: skip
        if not (isinstance(data, dict) and len(data) == 1):
            raise ValueError(f"{where}: a set is a mapping with one key ({_SET_KINDS}), got "
                             f"{_describe(data)}")  # fmt: skip
        ((kind, value),) = data.items()
        here, dim = f"{where}.{kind}", len(self.variables)
        if kind == "box":
            return _box(value, here, dim)
        if kind == "ball":
            fields = _fields(value, here, ("centre", "radius"))
            radius = _number(fields["radius"], f"{here}.radius")
            if radius <= 0:
                raise ValueError(f"{here}.radius: must be > 0, got {radius:g}")
            return Ball(_vector(fields["centre"], f"{here}.centre", dim), radius)
        if kind == "halfspace":
            fields = _fields(value, here, ("normal", "offset"))
            normal = _vector(fields["normal"], f"{here}.normal", dim)
            if not normal.any():
                raise ValueError(f"{here}.normal: must not be zero")
            return HalfSpace(normal, _number(fields["offset"], f"{here}.offset"))
        if kind == "polynomial":
            expression = _expression(value, here, self.variables)
            try:
                return PolynomialSet(expression.polynomial())
            except ValueError as error:
                raise ValueError(f"{here}: {error}") from None
        if kind in ("union", "intersection"):
            entries = _list(value, here)
            if not entries:
                raise ValueError(f"{here}: needs at least one set")
            parts = tuple(self.read(p, f"{here}[{i}]", depth + 1) for i, p in enumerate(entries))
            if len(parts) == 1:
                return parts[0]
            return Union(parts) if kind == "union" else Intersection(parts)
        if kind == "difference":
            kept, removed = _list(value, here, 2, "sets ([kept, removed])")
            return Difference(self.read(kept, f"{here}[0]", depth + 1),
                              self.read(removed, f"{here}[1]", depth + 1))  # fmt: skip
        raise ValueError(f"{where}: unknown set kind {shorten(kind, 30)}: {_SET_KINDS}")


def set_from_data(data: Any, variables: list[str], where: str = "set") -> StateSet:
    """The set a dict describes (module docstring); ``ValueError`` naming what is wrong and
    where (``where``: the field's name, for the message)."""
    return _SetReader(list(variables)).read(data, where)


def _name(value: Any) -> str:
    """A problem's name: one line of at most 100 printable characters (a number is allowed)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = str(value)
    if not (isinstance(value, str) and 0 < len(value) <= 100 and value.isprintable()):
        raise ProblemFileError(f"name: must be one line of 1 to 100 printable characters, got "
                               f"{_describe(value)}")  # fmt: skip
    return value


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
    for key, columns, box in (
        ("inputs", problem.inputs, problem.input_box),
        ("disturbances", problem.disturbances, problem.disturbance_box),
    ):
        if box is not None:
            data[key] = [g.sources for g in columns]
            data[key[:-1] + "_box"] = {"low": box.low.tolist(), "high": box.high.tolist()}
    if problem.faces:
        data["faces"] = [list(pair) for pair in problem.faces]
    if problem.held_input is not None:
        data["held_input"] = [float(u) for u in problem.held_input]
    return data


def problem_from_data(data: Any) -> BarrierProblem:
    """The problem a dict describes (the YAML form of the module docstring), checked as the
    module docstring says; :class:`ProblemFileError` naming the problem and the field."""
    if not isinstance(data, dict):
        raise ProblemFileError(f"a problem is a mapping of {', '.join(_FIELDS)}, got "
                               f"{_describe(data)}")  # fmt: skip
    unknown = sorted(str(k) for k in data if k not in _FIELDS)
    if unknown:
        raise ProblemFileError(f"unknown field {shorten(unknown[0], 30)}: a problem has "
                               f"{', '.join(_FIELDS)}")  # fmt: skip
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise ProblemFileError(f"the problem lacks {missing}")
    name = _name(data["name"])
    try:
        parts = _problem_parts(data)
        problem = BarrierProblem(name, *parts)
    except ValueError as error:
        raise ProblemFileError(f"problem {name!r}: {error}") from None
    rng = np.random.default_rng(0)
    for where, region in (("initial", problem.initial), ("unsafe", problem.unsafe)):
        try:
            region.sample(_CHECK_POINTS, rng, problem.domain, _CHECK_TRIES)
        except ValueError as error:
            raise ProblemFileError(f"problem {name!r}: {where}: {error}") from None
    return problem


def _problem_parts(data: dict) -> tuple:
    """The problem's domain, sets, field, inputs and input box, checked (module docstring)."""
    entries = _list(data["variables"], "variables")
    if not 1 <= len(entries) <= MAX_VARIABLES:
        raise ValueError(f"variables: must list 1 to {MAX_VARIABLES} names, got {len(entries)}")
    try:
        variables = list(check_variables(entries))
    except ValueError as error:
        raise ValueError(f"variables: {error}") from None
    dim = len(variables)
    columns, boxes = [], []
    for key in ("inputs", "disturbances"):
        entries = _list(data.get(key, []), key)
        box = data.get(key[:-1] + "_box")
        if bool(entries) != (box is not None):
            raise ValueError(f"{key} and {key[:-1]}_box go together: give both, or neither")
        columns.append(tuple(_field(g, f"{key}[{j}]", variables) for j, g in enumerate(entries)))
        boxes.append(None if box is None else _box(box, f"{key[:-1]}_box", len(entries),
                                                    f"entries (one per {key[:-1]})"))  # fmt: skip
    reader = _SetReader(variables)
    return (
        _box(data["domain"], "domain", dim, strict=True),
        reader.read(data["initial"], "initial"),
        reader.read(data["unsafe"], "unsafe"),
        _field(data["field"], "field", variables),
        columns[0], boxes[0], columns[1], boxes[1],
        _faces(data.get("faces", []), dim),
        None if data.get("held_input") is None else tuple(
            _vector(data["held_input"], "held_input", len(columns[0]), "entries (one per input)")),
    )  # fmt: skip


def _faces(value: Any, dim: int) -> tuple[tuple[str, str], ...]:
    """The faces' kinds: empty, or a ``[low, high]`` pair of kinds per variable."""
    pairs = _list(value, "faces")
    if pairs and len(pairs) != dim:
        raise ValueError(f"faces: must give one [low, high] pair per variable ({dim}), got "
                         f"{len(pairs)}")  # fmt: skip
    result = []
    for i, pair in enumerate(pairs):
        if not (isinstance(pair, list) and len(pair) == 2
                and all(isinstance(k, str) and k in FACE_KINDS for k in pair)):  # fmt: skip
            raise ValueError(f"faces[{i}]: must be a [low, high] pair of {', '.join(FACE_KINDS)}, "
                             f"got {_describe(pair)}")  # fmt: skip
        result.append((pair[0], pair[1]))
    return tuple(result)


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's, where installed


def _yaml_data(text: str) -> Any:
    """The YAML's data, safely (no tags but YAML's own), after a pass over its events that
    refuses aliases (``*name``: expanded, a few lines can stand for billions of nodes), more
    than :data:`MAX_YAML_NODES` values and nesting deeper than :data:`MAX_YAML_DEPTH`;
    ``ValueError`` saying where."""
    depth = nodes = 0
    try:
        for event in yaml.parse(text, Loader=_LOADER):
            mark = event.start_mark
            where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "here"
            if isinstance(event, yaml.AliasEvent):
                raise ValueError(f"{where}: aliases (*name) are not allowed in a problem file")
            if isinstance(event, (yaml.ScalarEvent, yaml.CollectionStartEvent)):
                nodes += 1
                if nodes > MAX_YAML_NODES:
                    raise ValueError(f"{where}: more than {MAX_YAML_NODES} values")
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise ValueError(f"{where}: nested more than {MAX_YAML_DEPTH} levels deep")
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        return yaml.load(text, Loader=_LOADER)  # a SafeLoader: data only
    except yaml.YAMLError as error:
        raise ValueError(_yaml_error(error)) from None
    except ValueError as error:
        if "digits" in str(error):  # Python's limit on the digits of an int
            raise ValueError("a number has more than 4300 digits") from None
        raise


def _yaml_error(error: yaml.YAMLError) -> str:
    """A YAML error on one line: where, and what."""
    if isinstance(error, yaml.MarkedYAMLError) and error.problem_mark is not None:
        mark = error.problem_mark
        return f"line {mark.line + 1}, column {mark.column + 1}: {error.problem}"
    return " ".join(str(error).split())


def load_problem(path: str | Path) -> BarrierProblem:
    """A user's problem from a YAML file, checked (module docstring);
    :class:`ProblemFileError` naming the file, the problem and the field, ``OSError`` when the
    file cannot be read."""
    path = Path(path)
    if not path.exists():
        raise ProblemFileError(f"{path}: no such file")
    if not path.is_file():
        raise ProblemFileError(f"{path}: not a regular file")
    with open(path, "rb") as handle:
        raw = handle.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise ProblemFileError(f"{path}: larger than the limit of {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ProblemFileError(f"{path}: not UTF-8 text (byte {error.start})") from None
    try:
        data = _yaml_data(text)
    except ValueError as error:
        raise ProblemFileError(f"{path} is not valid YAML: {error}") from None
    if not isinstance(data, dict):
        raise ProblemFileError(f"{path}: a problem file is a YAML mapping")
    try:
        return problem_from_data(data)
    except ValueError as error:
        raise ProblemFileError(f"{path}: {error}") from None
