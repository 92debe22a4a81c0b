"""Hostile and absurd inputs on the run side: the arguments of ``shield eval``, ``shield demo``
and ``shield report`` (absurd numbers, zero and negative counts, unknown names, bad paths),
policy spec strings (random text, ``:``-separated garbage, ``sb3:`` and ``torch:`` with missing
or wrong files) and report folders (empty, cut short, foreign JSON, binary files). Every case
ends in a correct result or a clear error: exit 2 (misuse) or 1 (a failed run) with one line on
stderr, never a traceback or an exception out of ``main``, never a hang.

Each case runs in-process in a fresh current folder (relative paths land there) under a hang
guard (:mod:`_hang_guard`: an alarm far above the real cost, not a timing test). Almost every
case fails before an episode runs; a case that would run is kept short (one episode of at most
three steps, one worker) and cases that would run long are discarded (:func:`runs_long`).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from _hang_guard import guard
from hypothesis import assume, event, given
from hypothesis import strategies as st

from shield.cli.main import build_parser, main
from shield.evaluation.runner import RUNS, EvalConfig, run_evaluation

GUARD_S = 120.0
ENV = "barrier_shield/IntegratorObstacles-v0"
PRESETS = ("highway-discrete", "unicycle-learned-barrier", "integrator-agents")  # not the env's
REQUIRED = ("--env", "--policy", "--out")
SHORT_RUN = 3  # the most episodes x steps a case may run (one worker)
ACC_STEPS = 500  # the most integration steps of an ACC demo case


@contextlib.contextmanager
def fresh_folder() -> Iterator[Path]:
    """A new empty folder as the current folder for the block; the path and folder restored."""
    before, path = os.getcwd(), sys.path[:]
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        try:
            yield Path(folder)
        finally:
            os.chdir(before)
            sys.path[:] = path


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``shield argv`` in-process under the hang guard: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with guard(GUARD_S), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exit_info:  # argparse's errors
            code = exit_info.code
    return code, out.getvalue(), err.getvalue()


def assert_clear(code: int, err: str) -> None:
    """A correct result (0) or a clear error: exit 1 or 2 with one line on stderr."""
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err, err
    if code:
        assert len(err.strip().splitlines()) == 1, err
        assert err.startswith("shield"), err


def runs_long(argv: list[str]) -> bool:
    """Whether ``argv`` parses and would run more than :data:`SHORT_RUN` episode steps, start
    worker processes, or drive the ACC demo for more than :data:`ACC_STEPS` steps (cases the
    suite cannot afford; they fail nothing by being left out)."""
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            args = build_parser().parse_args(argv)
    except SystemExit:
        return False
    if args.command == "demo" and args.acc:
        try:
            return round(args.duration / args.dt) > ACC_STEPS
        except (ZeroDivisionError, ValueError, OverflowError):
            return False
    if args.command not in ("demo", "eval"):
        return False
    steps = args.episodes * getattr(args, "max_steps", 40)  # a demo episode: up to 40 steps
    return args.workers > 1 or steps > SHORT_RUN or (args.command == "demo" and steps > 0)


def names_a_module(text: str) -> bool:
    """Whether the part of ``text`` before a ``:`` is an importable top-level module (importing
    an arbitrary one, found by chance, could do anything)."""
    head = text.partition(":")[0].partition(".")[0]
    if not head.isidentifier():
        return False
    try:
        return importlib.util.find_spec(head) is not None
    except (ImportError, ValueError):
        return False


garbage = st.text(
    st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=12
)  # fmt: skip  (argv holds no NUL)
absurd_ints = st.one_of(  # none a count a short run could take
    st.integers(max_value=0), st.integers(min_value=10**6 + 1), st.integers(min_value=10**30)
).map(str)
absurd_seeds = st.one_of(st.integers(max_value=-1), st.integers(min_value=2**32)).map(str)
not_ints = st.sampled_from(["", " ", "nan", "inf", "-inf", "1.5", "1e9", "0x1f", "one", "--", "²"])


def count(valid: str) -> st.SearchStrategy[str]:
    """A count argument: usually absurd, sometimes the small valid ``valid``."""
    return st.one_of(st.just(valid), absurd_ints, not_ints, garbage)


def policy_specs(folder: Path) -> st.SearchStrategy[str]:
    """Spec strings: known names, random text, ``:``-separated garbage, ``sb3:``/``torch:``
    with missing, empty, foreign or binary files and folders (made in ``folder``)."""
    files = {
        "missing.zip": None,
        "empty.zip": b"",
        "text.zip": b"not a zip",
        "binary.pt": bytes(range(256)),
        "folder.zip": "dir",
    }
    for name, content in files.items():
        if content == "dir":
            (folder / name).mkdir()
        elif content is not None:
            (folder / name).write_bytes(content)
    paths = st.sampled_from([*files, "", "/", "/sys/x.zip", "/proc/self/status"])
    algorithms = st.sampled_from(["DQN", "PPO", "SAC", "", "dqn", "BaseAlgorithm", "__class__"])
    return st.one_of(
        st.sampled_from(["random", "highway-dqn", "", ":", "::", "sb3", "sb3:", "torch:", "a:b"]),
        garbage.filter(lambda text: not names_a_module(text)),
        st.lists(garbage, min_size=2, max_size=4)
        .map(":".join)
        .filter(lambda text: not names_a_module(text)),
        st.builds(lambda a, p: f"sb3:{a}:{p}", algorithms, paths),
        st.builds(lambda a, p, rest: f"sb3:{a}:{p}:{rest}", algorithms, paths, garbage),
        paths.map(lambda p: f"torch:{p}"),
        st.sampled_from(["os:sep", "os:nothing_here", "..:f", ".x:f", "json.decoder:f", "json:"]),
    )


def out_paths(folder: Path) -> st.SearchStrategy[str]:
    """``--out`` values none of which can be used: unwritable, a file, below a file, a previous
    run's folder."""
    (folder / "a_file").write_text("")
    previous = folder / "previous"
    previous.mkdir()
    (previous / "config.json").write_text('{"config": {}, "runs": ["shielded"]}')
    (previous / "shielded.jsonl").write_text("")
    return st.sampled_from(["a_file", "a_file/run", "previous", "/sys/run", "/proc/x/run"])


def hostile_envs() -> st.SearchStrategy[str]:
    return st.one_of(
        st.sampled_from(["NoSuchEnv-v9", "", "barrier_shield/", "CartPole-v999", "a:b", ":"]),
        garbage.filter(lambda text: not names_a_module(text)),
    )


@st.composite
def eval_argv(draw: st.DrawFn, folder: Path) -> list[str]:
    """``shield eval`` arguments: a short valid run with up to three of its parts made
    hostile (none: the run itself)."""
    parts = {
        "--env": (st.sampled_from([ENV, "barrier_shield/IntegratorObstaclesDiscrete-v0"]),
                  hostile_envs()),
        "--policy": (st.just("random"), policy_specs(folder)),
        "--episodes": (st.just("1"), count("1")),
        "--max-steps": (st.just("2"), count("2")),
        "--workers": (st.just("1"), count("1")),
        "--seed": (st.integers(0, 2**32 - 1).map(str), st.one_of(absurd_seeds, not_ints, garbage)),
        "--preset": (st.just("integrator-obstacles"), st.one_of(st.sampled_from(PRESETS), garbage)),
        "--style": (st.sampled_from(["filter", "switch", "hybrid"]), garbage),
        "--out": (st.sampled_from(["run", "nested/run", ""]), out_paths(folder)),
    }  # fmt: skip
    fewest = 0 if draw(st.integers(0, 9)) == 0 else 1  # now and then the valid run itself
    hostile = draw(st.sets(st.sampled_from([*parts, "runs", "extra"]), min_size=fewest,
                           max_size=3))  # fmt: skip
    argv = ["eval"]
    for flag, (valid, bad) in parts.items():
        if flag not in hostile:
            argv += [flag, draw(valid)]
        elif flag not in REQUIRED or draw(st.booleans()):  # a required one may be left out
            argv += [flag, draw(bad)]
    if "runs" in hostile:
        argv += draw(st.sampled_from([["--no-shield", "--compare"], ["--resume", "--overwrite"]]))
    if "extra" in hostile:
        argv += draw(st.lists(garbage, min_size=1, max_size=2))
    return argv


@st.composite
def demo_argv(draw: st.DrawFn, folder: Path) -> list[str]:
    """``shield demo`` arguments: absurd counts and folders, or the ACC demo's seconds and plot
    (a valid highway demo runs too long to try here: :func:`runs_long`)."""
    argv = ["demo"]
    for flag, valid in (("--episodes", "1"), ("--workers", "1"), ("--seed", "0")):
        if draw(st.booleans()):
            argv += [flag, draw(count(valid))]
    if draw(st.booleans()):
        argv += ["--out", draw(out_paths(folder))]
    if draw(st.booleans()):
        argv.append("--acc")
        seconds = st.one_of(st.sampled_from(["0.1", "0.02"]), not_ints, absurd_ints, garbage)
        argv += ["--duration", draw(seconds), "--dt", draw(st.just("0.02") | seconds)]
        if draw(st.booleans()):
            argv += ["--plot", draw(st.sampled_from(["p.png", "a_file/p.png", "/sys/p.png", ""]))]
    return argv


SEEN = [  # the cases found by hand and by this suite, kept as they were
    ["eval", "--env", "a:b", "--policy", "random", "--out", "run"],  # gymnasium's module:Env
    ["eval", "--env", ":", "--policy", "random", "--out", "run"],
    ["eval", "--env", ENV, "--policy", "..:f", "--out", "run"],
    ["eval", "--env", ENV, "--policy", "os:sep", "--out", "run"],
    ["eval", "--env", ENV, "--policy", "sb3:DQN:", "--out", "run"],
    ["eval", "--env", ENV, "--policy", "random", "--episodes", "10000000000", "--out", "run"],
    ["eval", "--env", ENV, "--policy", "random", "--workers", "-3", "--out", "run"],
    ["eval", "--env", ENV, "--policy", "random", "--out", "/sys/run"],
    ["eval", "--env", ENV, "--policy", "random", "--out", "a_file"],
    ["eval", "--env", ENV, "--policy", "random", "--no-shield", "--compare", "--out", "run"],
    ["demo", "--episodes", "0"],
    ["demo", "--acc", "--dt", "nan"],
    ["demo", "--acc", "--duration", "1e300"],
    ["demo", "--acc", "--duration", "1500002", "--dt", "1000001"],  # RK4 past what it can take
    ["report", "a_file"],
    ["report", "nowhere"],
    ["shield"],
    [],
    ["eval", "--env", ENV, "--policy", "random", "--out", "run", "\r"],  # a line break in a value
    ["eval", "--env", "a\nb", "--policy", "random", "--out", "run"],
    ["report", "no\u2028where"],
]


@pytest.mark.parametrize("argv", SEEN, ids=[" ".join(a[:1] + a[2:4]) or "-" for a in SEEN])
def test_the_cases_seen_end_in_a_clear_error(argv):
    with fresh_folder() as folder:
        (folder / "a_file").write_text("")
        code, _, err = run_cli(argv)
        assert code == 2
        assert_clear(code, err)


@pytest.mark.parametrize("build", [eval_argv, demo_argv], ids=["eval", "demo"])
@given(data=st.data())
def test_hostile_run_arguments_end_in_a_result_or_a_clear_error(build, data):
    with fresh_folder() as folder:
        argv = data.draw(build(folder), label="argv")
        assume(not runs_long(argv))
        code, _, err = run_cli(argv)
        event(f"exit {code}")
        assert_clear(code, err)


@given(data=st.data())
def test_hostile_policy_specs_end_in_a_result_or_a_clear_error(data):
    with fresh_folder() as folder:
        spec = data.draw(policy_specs(folder), label="spec")
        code, _, err = run_cli(["eval", "--env", ENV, "--policy", spec, "--episodes", "1",
                                "--max-steps", "2", "--out", "run"])  # fmt: skip
        event(f"exit {code}")
        assert_clear(code, err)
        if code == 0:
            assert (folder / "run" / "report.json").exists()


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> dict[str, str]:
    """The files of a real two-episode run, to cut, mix and damage."""
    out = tmp_path_factory.mktemp("finished") / "run"
    run_evaluation(EvalConfig(ENV, "random", episodes=2, max_steps=2), out, RUNS)
    return {name: (out / name).read_text() for name in ("config.json", "raw.jsonl",
                                                         "shielded.jsonl")}  # fmt: skip


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | garbage,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(garbage, inner, max_size=3),
    max_leaves=8,
)


def replaced(data: dict, draw: st.DrawFn) -> dict:
    """``data`` with one entry (top level, or one of its ``columns``) replaced by any JSON."""
    if "columns" in data and draw(st.booleans()):
        column = draw(st.sampled_from(sorted(data["columns"])))
        pair = st.lists(json_values, min_size=2, max_size=2)  # as long as the real columns
        data["columns"][column] = draw(st.one_of(json_values, pair))
    else:
        data[draw(st.sampled_from(sorted(data)))] = draw(json_values)
    return data


@st.composite
def file_content(draw: st.DrawFn, name: str, real: str) -> bytes | None:
    """What a report folder may hold under a run file's name: nothing (None), the real file,
    nothing in it, a part of it, foreign JSON, binary, a real record with an entry replaced,
    or a folder (``b"/"``)."""
    choice = draw(st.sampled_from(["absent", "real", "empty", "cut", "foreign", "binary",
                                   "damaged", "folder"]))  # fmt: skip
    if choice in ("absent", "folder"):
        return None if choice == "absent" else b"/"
    if choice == "binary":
        return draw(st.binary(min_size=1, max_size=64))
    values = draw(st.lists(json_values, min_size=1, max_size=3))
    if choice == "damaged" and name == "config.json":
        text = json.dumps(replaced(json.loads(real), draw))
    elif choice == "damaged":
        *kept, last = real.splitlines(keepends=True)
        text = "".join(kept) + json.dumps(replaced(json.loads(last), draw)) + "\n"
    else:
        text = {
            "real": real,
            "empty": "",
            "cut": real[: draw(st.integers(0, max(0, len(real) - 1)))],
            "foreign": "\n".join(json.dumps(v) for v in values),
        }[choice]
    return text.encode()


@given(data=st.data())
def test_hostile_report_folders_end_in_a_report_or_a_clear_error(finished_run, data):
    with fresh_folder() as folder:
        out = folder / "run"
        out.mkdir()
        for name, real in finished_run.items():
            content = data.draw(file_content(name, real), label=name)
            if content == b"/":
                (out / name).mkdir()
            elif content is not None:
                (out / name).write_bytes(content)
        target = data.draw(st.sampled_from(["run", "run", "run", "missing", "run/raw.jsonl", ""]))
        code, _, err = run_cli(["report", target])
        event(f"exit {code}")
        assert_clear(code, err)
        if code == 0:
            report = json.loads((folder / (target or ".") / "report.json").read_text())
            assert report["completion"]["finished"] >= 1
