"""``shield verify``: certify a barrier for a shipped problem or a user's YAML problem, print
a table (one row per method) and write the certificate(s) as JSON."""

from __future__ import annotations

import argparse
import json
from typing import Any

from shield.files import atomic_write
from verifiers.certify.methods import METHODS
from verifiers.certify.problems.problem import BarrierProblem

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
        system = load_problem(args.file) if args.file else problem(args.problem)
    except (ValueError, OSError) as exc:
        print(f"shield verify: {exc}", file=sys.stderr)
        return 2
    console = Console()
    if not console.is_terminal:
        console = Console(width=110)  # a log or a pipe: room for the whole table
    try:
        certificates = _certify(system, args, console)
    except UnsoundCertificateError as error:
        console.print(f"[bold red]{error}[/]")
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
        if data.get("time_limit_hit"):
            console.print(f"{data['method']}: the time limit ({args.time_limit:g} s) was hit "
                          f"after {data.get('iterations', 0)} rounds; the verdict is the last "
                          "round's")  # fmt: skip
    if failed and not system.inputs:
        witness = unsafe_trajectory(system, seed=args.seed)
        if witness is not None:
            console.print(witness.describe())
            found = {"start": witness.start.tolist(), "end": witness.end.tolist(),
                     "time": witness.time}  # fmt: skip
            for data in failed:
                data["unsafe_trajectory"] = found
    payload = certificates[0] if len(certificates) == 1 else {"certificates": certificates}
    atomic_write(args.out, json.dumps(payload, indent=1))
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
        if args.method == "all":
            return certify_all(system, **options)
        return [certify(system, args.method, **options)]


def _positive(kind: type, zero: bool = False) -> Any:
    """An argparse type: a number of ``kind`` above zero (or at least zero)."""

    def parse(text: str) -> Any:
        value = kind(text)
        if value < 0 or (value == 0 and not zero):
            raise argparse.ArgumentTypeError(f"must be {'>= 0' if zero else '> 0'}, got {text}")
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
    verify.add_argument("--seed", type=int, default=0, help="seed (0)")
    verify.add_argument("--time-limit", type=_positive(float), default=60.0,
                        help="seconds per method (60)")  # fmt: skip
    verify.add_argument("--recheck-samples", type=_positive(int, zero=True), default=1_000_000,
                        help="fresh samples per condition to re-check (1e6; 0: none)")  # fmt: skip
    verify.add_argument("--out", required=True, help="the certificate's JSON file")
    verify.set_defaults(handler=run_verify)
