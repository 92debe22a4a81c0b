"""Hostile and absurd inputs: everything a user writes on the problem side (an expression, a YAML
problem file, the arguments of ``shield verify``) ends in a correct result or a clear error, a
``ValueError`` of one line (for the command line: exit code 2 and one line on stderr), never
another exception, a traceback or a hang. Hypothesis generates the inputs from the grammars,
valid and then mutated or absurd; the cases issue 11 found are spelled out first.

Every in-process case runs under a hang guard (an alarm); the command line also runs in a
subprocess with a timeout. Neither is a timing test: the bounds are far above the real cost.
"""

from __future__ import annotations

import contextlib
import io
import keyword
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from _hang_guard import guard
from hypothesis import given
from hypothesis import strategies as st
from test_certificates import PRAJNA_YAML as VALID_YAML

from shield.cli.main import main
from verifiers.certify.algebra.expressions import (
    FUNCTIONS,
    MAX_NODES,
    Expression,
    NotPolynomial,
    VectorField,
    interval_bounds,
)
from verifiers.certify.methods import METHODS
from verifiers.certify.problems.catalogue import PROBLEMS
from verifiers.certify.problems.files import load_problem
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import Ball, Box, Intersection

GUARD_SECONDS = 30.0  # far above any case's cost, even on a loaded machine
NAMES = ("x", "y", "z", "theta", "v_1")


def assert_clear(error: BaseException) -> str:
    """``error`` is a ValueError with a message of one line; the message."""
    assert isinstance(error, ValueError), f"{type(error).__name__}: {error}"
    message = str(error)
    assert message and "\n" not in message and len(message) < 1000, message
    return message


def outcome(call: Callable[[], Any]) -> Any:
    """The result of ``call``, or its clear error (asserted), within the guard."""
    with guard(GUARD_SECONDS):
        try:
            return call()
        except Exception as error:
            assert_clear(error)
            return error


def load_text(path: Path, text: str | bytes) -> Any:
    """Write the problem file and load it: a problem, or the clear error."""
    path.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
    return outcome(lambda: load_problem(path))


# -- the cases issue 11 found ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("+".join(["x"] * 10_000), "longer than the limit"),
        ("x" + "*x" * (MAX_NODES // 2 + 1), f"more than {MAX_NODES}"),
        ("(" * 500 + "x" + ")" * 500, "nest deeper"),
        ("10**400 * x", "exponent '400' is above the limit"),
        ("x**100000000", "exponent '100000000' is above the limit"),
        ("2**1000000", "above the limit"),
        ("x/0", "divides by zero"),
        ("x / (1 - 1)", "divides by zero"),
        ("x / sin(pi)", "divides by zero"),
        ("1e308 * 10 * x", "overflows"),
        ("exp(1000) * x", "overflows"),
        ("1e999 * x", "beyond the float range"),
        ("True * x", "unknown name 'True'"),
        ("x**2**3", "a**b**c"),
        ("x if y else 1", "not allowed"),
        ("().__class__", "not allowed"),
    ],
)
def test_the_absurd_fields_issue_11_found_are_refused_naming_the_field(tmp_path, source, message):
    text = VALID_YAML.replace('"-x - y + x**3 / 3"', repr(source).replace("'", '"'))
    error = load_text(tmp_path / "p.yaml", text)
    assert isinstance(error, ValueError), "accepted"
    assert message in str(error) and "field[1]" in str(error) and "my_prajna" in str(error)
    assert str(tmp_path / "p.yaml") in str(error)


def test_long_sign_chains_and_folded_constants_give_the_right_values():
    with pytest.raises(ValueError, match="longer than the limit"):
        Expression("+".join(["x"] * 50_000), ["x"])
    x = np.linspace(-2, 2, 11)
    field = VectorField.parse(["-" * 5000 + "x", "sin(2.0)*x + exp(1) - pi"], ["x", "y"])
    values = field(np.stack([x, x], axis=1))
    np.testing.assert_array_equal(values[:, 0], x)  # an even number of minus signs
    np.testing.assert_allclose(values[:, 1], math.sin(2.0) * x + math.e - math.pi, rtol=1e-12)
    lower, upper = field.bounds(np.array([[0.5, 0.5]]), np.array([[0.5, 0.5]]))
    exact = math.sin(2.0) * 0.5 + math.e - math.pi
    assert lower[0, 1] <= exact <= upper[0, 1] and upper[0, 1] - lower[0, 1] < 1e-12
    assert field.polynomials() is not None  # constants fold: still a polynomial


def test_polynomials_too_large_to_expand_are_not_polynomial_and_say_why():
    for source, reason in [("((x + y)**20)**20", "degree"),
                           ("*".join(["(x + y + 1)"] * 60), "term products")]:  # fmt: skip
        expression = Expression(source, ["x", "y"])
        with guard(GUARD_SECONDS), pytest.raises(NotPolynomial, match=reason):
            expression.polynomial()
        assert VectorField((expression, expression)).polynomials() is None


@pytest.mark.parametrize("name", [*keyword.kwlist, "pi", *FUNCTIONS])
def test_keywords_and_reserved_names_are_refused_as_variables(tmp_path, name):
    with pytest.raises(ValueError, match="keywords"):
        VectorField.parse(["x", "x"], ["x", name])
    error = load_text(tmp_path / "p.yaml", VALID_YAML.replace("[x, y]", f"[x, '{name}']"))
    assert "variables" in str(error) and "keywords" in str(error)


@pytest.mark.parametrize(
    ("old", "new", "where", "message"),
    [
        ("radius: 0.5", "radius: .inf", "initial.ball.radius", "finite"),
        ("high: [2.5, 1]", "high: [2.5, .nan]", "domain.high[1]", "finite"),
        ("radius: 0.5", "radius: true", "initial.ball.radius", "boolean"),
        ("radius: 0.5", "radius: '0.5'", "initial.ball.radius", "without quotes"),
        ("radius: 0.5", "radius: 1e-3", "initial.ball.radius", "1.0e-3"),
        ("low: [-3, -2]", "low: [-3]", "domain.low", "2 entries"),
        ("low: [-3, -2]", "low: [3, -2]", "domain", "low[0] = 3 must be below high[0] = 2.5"),
        ("radius: 0.4", "radius: -0.4", "unsafe.union[0].ball.radius", "> 0"),
        ("centre: [-1, -1]", "centre: [-1, -1, 0]", "unsafe.union[0].ball.centre", "2 entries"),
        ("[x, y]", "[x, x]", "variables", "distinct"),
        ("[x, y]", "[]", "variables", "1 to 100"),
        ("name: my_prajna", 'name: "two\\nlines"', "name", "one line"),
        ("initial:", "intial:", "unknown field 'intial'", "a problem has"),
        ('"0.01 - (x + 2.5)**2', '"sin(x) - (x + 2.5)**2', "unsafe.union[1].polynomial",
         "not a polynomial"),
        ("centre: [1.5, 0]", "centre: [15, 0]", "initial", "outside the domain"),
        ('"y", ', '"y", "x", ', "field", "2 expressions"),
        ('"y", ', "[y], ", "field[0]", "must be an expression"),
    ],
)  # fmt: skip
def test_absurd_numbers_and_shapes_are_refused_naming_the_field(tmp_path, old, new, where, message):
    assert old in VALID_YAML
    error = load_text(tmp_path / "p.yaml", VALID_YAML.replace(old, new, 1))
    assert isinstance(error, ValueError), "accepted"
    assert where in str(error) and message in str(error), str(error)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a: &a [1, 2]\nb: [*a, *a]\n" + VALID_YAML, "aliases"),
        (VALID_YAML + "deep: " + "[" * 70 + "]" * 70 + "\n", "nested more than"),
        (VALID_YAML + "many: [" + "1, " * 10_001 + "1]\n", "more than 10000 values"),
        (VALID_YAML + "#" + "x" * 100_000 + "\n", "larger than the limit"),
        (VALID_YAML.replace("radius: 0.5", "radius: 1" + "0" * 5000), "4300 digits"),
        (VALID_YAML.replace("radius: 0.5", "radius: !!python/object:os.system ls"), "YAML"),
        ("[1, 2]", "a YAML mapping"),
        ("name: x\nvariables: [x, y\n", "not valid YAML"),
        (b"name: \xff\xfe", "not UTF-8"),
    ],
)
def test_hostile_yaml_is_refused_quickly(tmp_path, text, message):
    error = load_text(tmp_path / "p.yaml", text)
    assert isinstance(error, ValueError) and message in str(error), str(error)


def test_deeply_nested_and_sprawling_sets_are_refused(tmp_path):
    ball = "{ball: {centre: [1.5, 0], radius: 0.5}}"
    deep = VALID_YAML.replace(
        f"initial: {ball}", "initial:" + "".join("\n" + "  " * k + "union:" + "\n" + "  " * k
                                                 + "- " for k in range(1, 20)) + ball)  # fmt: skip
    assert "nest more than 16" in str(load_text(tmp_path / "p.yaml", deep))
    wide = VALID_YAML.replace(
        f"initial: {ball}", f"initial: {{union: [{', '.join([ball] * 300)}]}}"
    )
    assert "number more than 256" in str(load_text(tmp_path / "p.yaml", wide))


def test_a_union_of_slivers_samples_each_part_deterministically(tmp_path):
    # two balls filling about 1e-6 of their bounding box: rejection alone finds nothing
    sliver = "{union: [{ball: {centre: [-2.9, -1.9], radius: 0.001}}, " \
             "{ball: {centre: [2.4, 0.9], radius: 0.001}}]}"  # fmt: skip
    text = VALID_YAML.replace("initial: {ball: {centre: [1.5, 0], radius: 0.5}}",
                              f"initial: {sliver}")  # fmt: skip
    problem = load_text(tmp_path / "p.yaml", text)
    assert isinstance(problem, BarrierProblem)
    points = problem.initial.sample(20_000, np.random.default_rng(3), problem.domain)
    again = problem.initial.sample(20_000, np.random.default_rng(3), problem.domain)
    np.testing.assert_array_equal(points, again)
    assert problem.initial.contains(points).all() and problem.domain.contains(points).all()
    assert abs((points[:, 0] < 0).mean() - 0.5) < 0.02  # equal volumes, equal shares


def test_a_set_that_cannot_be_sampled_says_why_and_how_to_fix_it():
    empty = Intersection((Ball([0.0, 0.0], 1.0), Ball([3.0, 3.0], 1.0)))
    with pytest.raises(ValueError, match="fills too little") as error:
        empty.sample(100, np.random.default_rng(0), Box([-5, -5], [5, 5]))
    assert_clear(error.value)
    assert "Intersection" in str(error.value) and "union of parts" in str(error.value)


# -- expressions: any text ---------------------------------------------------------------------

TOKENS = ["x", "y", "pi", "sin", "exp", "tanh", "cos", "(", ")", "+", "-", "*", "/", "**", ",",
          ".", "e", "0", "1", "2.5", "1e308", "1e-320", "True", "None", "lambda", "__import__",
          "[", "]", "'", '"', ":", "=", "@", "%", "//", " ", "\n", "\t", "é", "\x00",
          "٣"]  # fmt: skip
texts = st.one_of(
    st.lists(st.sampled_from(TOKENS), max_size=60).map("".join),
    st.text(max_size=120),
    st.tuples(
        st.sampled_from(["(", "sin(", "-", "x+", "x*", "(x+y)**3*", "-(", "exp("]),
        st.integers(0, 3000),
    ).map(lambda t: t[0] * t[1] + "x" + ")" * (t[1] * t[0].count("("))),
)


@given(texts)
def test_any_text_gives_an_expression_or_a_clear_error(text):
    result = outcome(lambda: Expression(text, ["x", "y"]))
    if isinstance(result, Expression):
        with guard(GUARD_SECONDS), np.errstate(all="ignore"):
            value = result.evaluate([np.array([0.5]), np.array([-1.5])], np)
            assert np.shape(value) in ((), (1,))
            outcome(result.polynomial)


def expressions(variables: tuple[str, ...]) -> st.SearchStrategy[str]:
    """Text in the grammar over ``variables``: numbers, names, operators, powers, calls."""
    leaves = st.one_of(
        st.sampled_from([*variables, "pi"]),
        st.integers(0, 20).map(str),
        st.floats(0, 10).map(repr),
    )

    def extend(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            st.tuples(inner, st.sampled_from("+-*/"), inner).map(lambda t: f"({' '.join(t)})"),
            st.tuples(st.sampled_from(["-", "+", "- -"]), inner).map("".join),
            st.tuples(inner, st.integers(0, 4)).map(lambda t: f"({t[0]})**{t[1]}"),
            st.tuples(st.sampled_from(FUNCTIONS), inner).map(lambda t: f"{t[0]}({t[1]})"),
        )  # fmt: skip

    return st.recursive(leaves, extend, max_leaves=12)


def python_value(text: str, point: dict[str, float]) -> float | None:
    """The text as Python evaluates it (the grammar is a subset of Python's), or None."""
    scope = {"__builtins__": {}, "pi": math.pi, **{f: getattr(math, f) for f in FUNCTIONS}}
    try:
        return float(eval(text, scope, point))  # text of the grammar above: arithmetic only
    except (ZeroDivisionError, OverflowError, ValueError):
        return None


@given(expressions(("x", "y")), st.integers(0, 2**32 - 1))
def test_generated_expressions_evaluate_as_python_does_and_bound_soundly(text, seed):
    result = outcome(lambda: Expression(text, ["x", "y"]))
    if not isinstance(result, Expression):
        return  # a constant that overflows or divides by zero: refused, clearly
    rng = np.random.default_rng(seed)
    points = rng.uniform(-2, 2, size=(8, 2))
    with guard(GUARD_SECONDS), np.errstate(all="ignore"):
        values = np.broadcast_to(result.evaluate(list(points.T), np), len(points))
        lower, upper = interval_bounds([result], points, points)
        for k, point in enumerate(points):
            expected = python_value(text, {"x": point[0], "y": point[1]})
            if expected is None or not (
                np.isfinite(expected) and np.isfinite(upper[k, 0] - lower[k, 0])
            ):
                continue
            slack = 1e-6 * (1 + abs(expected)) + 2 * (upper[k, 0] - lower[k, 0])
            assert abs(values[k] - expected) <= slack, (text, point, values[k], expected)
        low = points.min(axis=0)
        box_values = np.broadcast_to(
            result.evaluate(list(rng.uniform(low, low + 0.3, size=(200, 2)).T), np), 200
        )
        lo, hi = interval_bounds([result], low[None], (low + 0.3)[None])
        finite = box_values[np.isfinite(box_values)]
        assert ((finite >= lo[0, 0]) & (finite <= hi[0, 0])).all(), text
        polynomial = outcome(result.polynomial)
        if not isinstance(polynomial, Exception):
            scale = sum(abs(c) * 2.0 ** sum(e) for e, c in polynomial.terms.items())
            ok = np.isfinite(values)
            np.testing.assert_allclose(polynomial(points)[ok], values[ok], rtol=1e-7,
                                       atol=1e-9 * (1 + scale))  # fmt: skip


# -- problem files: generated, then mutated ----------------------------------------------------


def box_data(low: list[float], widths: list[float]) -> dict[str, Any]:
    """A box set as YAML data."""
    return {"box": {"low": low, "high": [a + w for a, w in zip(low, widths, strict=True)]}}


@st.composite
def problem_data(draw: st.DrawFn) -> dict[str, Any]:
    """A problem as YAML data from the file grammar: well formed, not always sensible (sets may
    miss the domain or be empty)."""
    names = tuple(draw(st.lists(st.sampled_from(NAMES), min_size=1, max_size=3, unique=True)))
    n = len(names)
    vector = st.lists(st.floats(-6, 6), min_size=n, max_size=n)
    widths = st.lists(st.floats(0, 3), min_size=n, max_size=n)
    leaf = st.one_of(
        st.builds(lambda c, r: {"ball": {"centre": c, "radius": r}}, vector, st.floats(0.05, 3)),
        st.builds(box_data, vector, widths),
        st.builds(lambda v, o: {"halfspace": {"normal": v, "offset": o}}, vector,
                  st.floats(-3, 3)),
        expressions(names).map(lambda t: {"polynomial": t}),
    )  # fmt: skip
    sets = st.recursive(leaf, lambda inner: st.one_of(
        st.lists(inner, min_size=1, max_size=3).map(lambda p: {"union": p}),
        st.lists(inner, min_size=1, max_size=3).map(lambda p: {"intersection": p}),
        st.tuples(inner, inner).map(lambda p: {"difference": list(p)}),
    ), max_leaves=4)  # fmt: skip
    low = draw(st.lists(st.floats(-5, 0), min_size=n, max_size=n))
    spans = draw(st.lists(st.floats(0.5, 5), min_size=n, max_size=n))
    high = [a + w for a, w in zip(low, spans, strict=True)]
    data = {
        "name": draw(st.text(min_size=1, max_size=30)),
        "variables": list(names),
        "field": draw(st.lists(expressions(names), min_size=n, max_size=n)),
        "domain": {"low": low, "high": high},
        "initial": draw(sets),
        "unsafe": draw(sets),
    }
    if draw(st.booleans()):
        data["inputs"] = [draw(st.lists(expressions(names), min_size=n, max_size=n))]
        data["input_box"] = {"low": [-1.0], "high": [1.0]}
    return data


def paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path of keys and indices into nested dicts and lists."""
    found = [prefix]
    if isinstance(data, dict):
        for key, value in data.items():
            found += paths(value, (*prefix, key))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            found += paths(value, (*prefix, index))
    return found


def nested(depth: int) -> Any:
    value: Any = 1.0
    for _ in range(depth):
        value = [value]
    return value


ABSURD = [None, True, False, "", "   ", "x", "1e-3", "zz(", "x" * 20_000, -1, 0, -0.0, 1e308,
          float("inf"), float("-inf"), float("nan"), 10**400, [], {}, [1.0] * 200, {"a": 1},
          {"union": []}, {"box": None}, nested(80), "-" * 5000 + "x", "x**100000000", "x/0",
          "sin(2.0)*x", "True", "((x+y)**20)**20", "exp(exp(exp(x)))", "\x00",
          "é" * 50]  # fmt: skip


def replace(data: Any, path: tuple, value: Any) -> Any:
    """A copy of ``data`` with the value at ``path`` replaced (the whole for the empty path)."""
    if not path:
        return value
    copy = dict(data) if isinstance(data, dict) else list(data)
    copy[path[0]] = replace(data[path[0]], path[1:], value)
    return copy


def check_problem(result: Any) -> None:
    """A loaded problem is usable: its sets sample inside the domain, its field evaluates."""
    if isinstance(result, Exception):
        return
    assert isinstance(result, BarrierProblem)
    with guard(GUARD_SECONDS), np.errstate(all="ignore"):
        rng = np.random.default_rng(0)
        for region in (result.initial, result.unsafe):
            points = region.sample(200, rng, result.domain)
            assert region.contains(points).all() and result.domain.contains(points).all()
        assert result.field(result.domain.sample(20, rng)).shape == (20, result.dim)


@given(problem_data())
def test_generated_problem_files_load_or_are_refused_clearly(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("problem") / "p.yaml"
    check_problem(load_text(path, yaml.safe_dump(data, allow_unicode=True)))


@given(problem_data(), st.data())
def test_mutated_problem_files_load_or_are_refused_clearly(tmp_path_factory, data, draw):
    target = draw.draw(st.sampled_from(paths(data)), label="path")
    value = draw.draw(st.sampled_from(ABSURD) | expressions(NAMES) | st.text(max_size=40))
    mutated = replace(data, target, value)
    if draw.draw(st.booleans(), label="an unknown field too") and isinstance(mutated, dict):
        mutated = {**mutated, draw.draw(st.sampled_from(["intial", "Name", "1"])): 1}
    path = tmp_path_factory.mktemp("problem") / "p.yaml"
    check_problem(load_text(path, yaml.safe_dump(mutated, allow_unicode=True)))


EDITS = st.lists(st.tuples(st.floats(0, 1), st.sampled_from(["cut", "insert", "repeat"]),
                           st.text(alphabet=":[]{}&*!|>-#'\"\n\t ,.x0e", max_size=8)),
                 min_size=1, max_size=4)  # fmt: skip


@given(problem_data(), EDITS, st.booleans())
def test_edited_problem_text_loads_or_is_refused_clearly(tmp_path_factory, data, edits, binary):
    text = yaml.safe_dump(data, allow_unicode=True)
    for where, edit, payload in edits:
        at = int(where * len(text))
        if edit == "cut":
            text = text[:at] + text[at + len(payload) + 1 :]
        elif edit == "insert":
            text = text[:at] + payload + text[at:]
        else:
            text = text[:at] + text[at : at + 40] * 3 + text[at:]
    raw = text.encode("utf-8")
    if binary:
        raw = raw[: len(raw) // 2] + b"\xc3\x28" + raw[len(raw) // 2 :]
    check_problem(load_text(tmp_path_factory.mktemp("problem") / "p.yaml", raw))


# -- shield verify's arguments -----------------------------------------------------------------


@pytest.fixture(scope="module")
def cli_files(tmp_path_factory) -> dict[str, str]:
    """Paths for the command line: problem files good and bad, folders, unwritable places."""
    root = tmp_path_factory.mktemp("cli")
    (root / "good.yaml").write_text(VALID_YAML)
    (root / "hang.yaml").write_text(VALID_YAML.replace('"y", ', '"x**100000000", '))
    (root / "deep.yaml").write_text(
        VALID_YAML.replace('"y", ', '"' + "(" * 500 + "y" + ")" * 500 + '", ')
    )
    (root / "laughs.yaml").write_text("a: &a [1]\nb: [*a, *a]\n" + VALID_YAML)
    (root / "binary.yaml").write_bytes(b"\xff\xfe\x00")
    (root / "a_file").write_text("x")
    (root / "folder").mkdir()
    names = ("good.yaml", "hang.yaml", "deep.yaml", "laughs.yaml", "binary.yaml", "a_file",
             "folder", "missing.yaml", "a_file/c.json")  # fmt: skip
    return {name: str(root / name) for name in names} | {"out": str(root / "out" / "c.json")}


BAD_ARGUMENTS = {
    "--seed": ["-1", "4294967296", "1e3", "nan", "", "x", "9" * 5000, "0x10"],
    "--time-limit": ["0", "-5", "nan", "inf", "-inf", "1e400", "x", "", "1e9"],
    "--recheck-samples": ["-1", "1e6", "10000001", "nan", "x", "1.5", "99999999999999999999"],
    "--method": ["", "SOS", "all ", "x" * 100, "bounds;rm"],
    "--problem": ["", "barr_9", "x" * 10_000, "../../etc/passwd", "jet_engine\n", "\u00e9"],
    "--file": ["hang.yaml", "deep.yaml", "laughs.yaml", "binary.yaml", "a_file", "folder",
               "missing.yaml", "/dev/zero", "/dev/null"],
    "--out": ["folder", "a_file/c.json", "/proc/no/c.json", "", "/"],
}  # fmt: skip
GOOD_ARGUMENTS = {"--seed": ["0", "7"], "--time-limit": ["0.5", "1e-3"], "--method": [*METHODS],
                  "--recheck-samples": ["0"], "--problem": sorted(PROBLEMS)[:3],
                  "--file": ["good.yaml"], "--out": ["out"]}  # fmt: skip


@given(st.data())
def test_shield_verify_refuses_absurd_arguments_in_one_line(cli_files, data):
    bad = data.draw(st.sets(st.sampled_from(sorted(BAD_ARGUMENTS)), min_size=1), label="bad")
    argv = ["verify"]
    source = data.draw(st.sampled_from(["--problem", "--file"]), label="source")
    for option in sorted(GOOD_ARGUMENTS):
        if option in ("--problem", "--file") and option != source and option not in bad:
            continue
        values = BAD_ARGUMENTS[option] if option in bad else GOOD_ARGUMENTS[option]
        value = data.draw(st.sampled_from(values), label=option)
        argv += [option, cli_files.get(value, value)]
    err = io.StringIO()
    quiet = contextlib.redirect_stdout(io.StringIO())
    with guard(GUARD_SECONDS), contextlib.redirect_stderr(err), quiet:
        try:
            code = main(argv)
        except SystemExit as exit_info:
            code = exit_info.code
    message = err.getvalue()
    assert code == 2, (argv, message)
    assert message.count("\n") == 1 and "Traceback" not in message, message
    assert not Path(cli_files["out"]).exists()


def shield_verify(*arguments: str) -> subprocess.CompletedProcess:
    """``shield verify`` in a subprocess, with a timeout as the hang guard."""
    return subprocess.run([sys.executable, "-m", "shield.cli.main", "verify", *arguments],
                          capture_output=True, text=True, timeout=120)  # fmt: skip


def test_shield_verify_in_a_subprocess_fails_fast_in_one_line(cli_files):
    for arguments in (["--file", cli_files["hang.yaml"], "--out", cli_files["out"]],
                      ["--problem", "jet_engine", "--seed", "nan", "--out", cli_files["out"]],
                      ["--problem", "jet_engine", "--out", cli_files["folder"]]):  # fmt: skip
        run = shield_verify(*arguments)
        assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
        assert "Traceback" not in run.stderr and run.stderr.startswith("shield verify: ")
    assert not Path(cli_files["out"]).exists()
