"""``shield verify``: certify a barrier for a shipped problem or a user's YAML problem, print
a table (one row per method) and write the certificate(s) as JSON.

Misuse is refused before any work, with exit code 2 and one line on stderr: arguments out of
range (``--seed`` 0 to 2**32 - 1, ``--time-limit`` > 0 up to a week, ``--recheck-samples`` 0 to
1e7), an unknown problem, a problem file that does not read (every error names the file, the
problem and the field: :mod:`verifiers.certify.problems.files`), or an ``--out`` that cannot be
written (a folder, under a file, a folder without write access), or ``--require-invariant``
with a method other than ``bounds`` or ``all``."""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from shield.files import atomic_write
from verifiers.certify.methods import METHODS
from verifiers.certify.problems.problem import BarrierProblem

from .messages import one_line

MAX_SEED = 2**32 - 1
MAX_TIME_LIMIT = 7 * 24 * 3600.0  # a week, in seconds
MAX_RECHECK_SAMPLES = 10_000_000  # per condition: their points are held in memory at once
COLUMNS = ("problem", "method", "certified", "validated", "learn s", "verify s", "size",
           "re-check")  # fmt: skip


def certificate_size(data: dict[str, Any]) -> str:
    """What the verifier worked through: boxes examined (bounds), the Gram sides (SOS), or the
    samples per condition (sampling)."""
    if data.get("sos"):
        sizes = data["sos"]["gram_sizes"]
        return f"{len(sizes)} Gram <= {max(sizes)}" if sizes else "-"
    boxes = sum(c.get("boxes_examined", 0) for c in data.get("conditions", {}).values())
    if boxes:
        return f"{boxes} boxes"
    sampling = data.get("sampling") or {}
    counts = [c["samples"] for c in sampling.get("conditions", {}).values()]
    return f"{counts[0]} pts" if counts else "-"


def certificate_row(data: dict[str, Any]) -> list[str]:
    """The table row of one certificate (:data:`COLUMNS`); the re-check column is the
    violations found over the fresh samples per condition."""
    recheck = data.get("recheck")
    checked = "-"
    if recheck:
        checked = f"{sum(recheck['violations'].values())}/{recheck['samples']:.0e}"
    timings = data["timings"]
    return [
        data["problem"]["name"], data["method"],
        "n/a" if not data.get("applicable", True) else "yes" if data["certified"] else "no",
        "yes" if data.get("validated") else "no", f"{timings['learner_seconds']:.2f}",
        f"{timings['verifier_seconds']:.2f}", certificate_size(data), checked,
    ]  # fmt: skip


def _succeeded(data: dict[str, Any], several: bool) -> bool:
    """Certified (sound methods) or validated (sampling); a method that does not apply to the
    problem counts as success only among several (``--method all``)."""
    if not data.get("applicable", True):
        return several
    return bool(data["validated"] if data["method"] == "sampling" else data["certified"])


def run_verify(args: argparse.Namespace) -> int:
    """The ``shield verify`` handler; 0 when every method asked for that applies to the
    problem succeeded (certified; for sampling, validated), 1 otherwise, 2 on misuse."""
    import sys

    from rich.console import Console
    from rich.table import Table

    from verifiers.certify.certificate import UnsoundCertificateError
    from verifiers.certify.problems.catalogue import problem
    from verifiers.certify.problems.files import load_problem
    from verifiers.certify.problems.trajectories import unsafe_trajectory

    try:
        if args.require_invariant and args.method not in ("bounds", "all"):
            raise ValueError(
                "--require-invariant is for the learned barrier: use it with "
                "--method bounds or all (sos reports inside_domain anyway)"
            )
        system = load_problem(args.file) if args.file else problem(args.problem)
        check_writable(args.out)
    except (ValueError, OSError) as exc:
        print(f"shield verify: {one_line(str(exc))}", file=sys.stderr)
        return 2
    console = Console()
    if not console.is_terminal:
        console = Console(width=110)  # a log or a pipe: room for the whole table
    try:
        certificates = _certify(system, args, console)
    except UnsoundCertificateError as error:
        console.print(str(error), style="bold red", markup=False)
        return 1
    table = Table(title=f"barrier certificates for {system.name} (seed {args.seed})")
    for column in COLUMNS:
        table.add_column(column, justify="left" if column in ("problem", "method") else "right")
    for data in certificates:
        table.add_row(*certificate_row(data))
    console.print(table)
    several = len(certificates) > 1
    failed = [c for c in certificates if not _succeeded(c, several)]
    for data in certificates:
        inside = data.get("conditions", {}).get("inside_domain")
        if data.get("certified") and inside:
            console.print(f"{data['method']}: {{B >= 0}} inside the domain: {inside['status']}",
                          markup=False)  # fmt: skip
        sampled = data.get("sampled_data")
        if data.get("certified") and sampled:
            console.print(f"{data['method']}: sampled data, {sampled['condition']}: "
                          f"{sampled['status']}", markup=False)  # fmt: skip
        if data.get("time_limit_hit"):
            console.print(f"{data['method']}: the time limit ({args.time_limit:g} s) was hit "
                          f"after {data.get('iterations', 0)} rounds; the verdict is the last "
                          "round's")  # fmt: skip
    if failed and not system.inputs and not system.disturbances:
        witness = unsafe_trajectory(system, seed=args.seed)
        if witness is not None:
            console.print(witness.describe())
            found = {"start": witness.start.tolist(), "end": witness.end.tolist(),
                     "time": witness.time}  # fmt: skip
            for data in failed:
                data["unsafe_trajectory"] = found
    payload = certificates[0] if len(certificates) == 1 else {"certificates": certificates}
    try:
        atomic_write(args.out, json.dumps(payload, indent=1))
    except OSError as error:
        print(f"shield verify: cannot write {args.out}: {error.strerror or error}", file=sys.stderr)
        return 2
    console.print(f"certificate written to {args.out}")
    return 1 if failed else 0


def _certify(system: BarrierProblem, args: argparse.Namespace, console: Any) -> list[dict]:
    """The certificates ``args.method`` asks for, with a status line that follows every stage
    (learner rounds, boxes bounded and open, SOS solves)."""
    from verifiers.certify.certificate import certify, certify_all

    with console.status(f"{system.name}: {args.method}...") as status:

        def show(text: str) -> None:
            status.update(f"{system.name} {args.method}: {text}")

        options = dict(seed=args.seed, time_limit=args.time_limit,
                       recheck_samples=args.recheck_samples, progress=show)  # fmt: skip
        if args.require_invariant:  # the learner's option (bounds, and all's shared learning)
            options["require_invariant"] = True
        if args.method == "all":
            return certify_all(system, **options)
        return [certify(system, args.method, **options)]


def check_writable(path: str) -> None:
    """``ValueError`` saying why a file cannot be written at ``path`` (before a run, not after):
    a folder, under a file, or in a folder this process cannot write in."""
    target = Path(path)
    if not path:
        raise ValueError("--out is empty: give the certificate's file name")
    if target.is_dir():
        raise ValueError(f"--out {one_line(path)!r} is a folder: give the certificate's file name")
    folder = target.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent  # atomic_write creates the missing folders
    if not folder.is_dir():
        raise ValueError(f"--out {one_line(path)!r}: {one_line(str(folder))!r} is not a folder")
    prefix = f".{target.name}." if folder == target.parent else ".shield-verify."
    try:
        handle, probe = tempfile.mkstemp(prefix=prefix, dir=folder)  # as atomic_write will
    except OSError as error:
        raise ValueError(f"--out {one_line(path)!r}: cannot write in "
                         f"{one_line(str(folder))!r} ({error.strerror})") from None  # fmt: skip
    os.close(handle)
    os.unlink(probe)


def _number(kind: type, low: float, high: float, low_included: bool = True) -> Any:
    """An argparse type: a finite number of ``kind`` in ``[low, high]`` (``(low, high]`` when
    ``low_included`` is False)."""
    name, show = ("an integer", "{:d}") if kind is int else ("a number", "{:g}")
    bounds = (f"{'>=' if low_included else '>'} {show.format(kind(low))} and <= "
              f"{show.format(kind(high))}")  # fmt: skip

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {name}, got {text!r}") from None
        if not (math.isfinite(value) and (value >= low if low_included else value > low)
                and value <= high):  # fmt: skip
            raise argparse.ArgumentTypeError(f"must be {bounds}, got {text!r}")
        return value

    return parse


def add_verify_parser(commands: Any) -> None:
    """Register ``verify`` on the subcommand parsers."""
    verify = commands.add_parser(
        "verify",
        help="certify a barrier function for a problem; print a table, write the certificate",
        description=(
            "Synthesises and checks a barrier certificate for a shipped problem (--problem) or "
            "a YAML problem file (--file): sos (polynomial barrier, sum of squares), bounds "
            "(learned network, branch and bound), sampling (learned network, counterexample "
            "search only) or all. Every certified barrier is re-checked with fresh samples."
        ),
    )
    source = verify.add_mutually_exclusive_group(required=True)
    source.add_argument("--problem", help="a shipped problem: barr_1 ... hi_ord_8")
    source.add_argument("--file", help="a YAML problem file (see verifiers.certify.problems.files)")
    verify.add_argument("--method", choices=(*METHODS, "all"),
                        default="all", help="the method (all)")  # fmt: skip
    verify.add_argument("--seed", type=_number(int, 0, MAX_SEED), default=0,
                        help="seed, 0 to 2**32 - 1 (0)")  # fmt: skip
    verify.add_argument("--time-limit", type=_number(float, 0, MAX_TIME_LIMIT, False),
                        default=60.0, help="seconds per method, > 0 (60)")  # fmt: skip
    verify.add_argument("--recheck-samples", type=_number(int, 0, MAX_RECHECK_SAMPLES),
                        default=1_000_000, help="fresh samples per condition to re-check, "
                        "0 (none) to 1e7 (1e6)")  # fmt: skip
    verify.add_argument("--require-invariant", action="store_true",
                        help="certify a learned barrier only if {B >= 0} is proven inside the "
                        "domain, so that its guarantee holds for all time (what a shield's "
                        "preset may require; bounds and all)")  # fmt: skip
    verify.add_argument("--out", required=True, help="the certificate's JSON file")
    verify.set_defaults(handler=run_verify)
