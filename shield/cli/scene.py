"""``shield scene-barrier``: print the validation record of the shipped scene barrier (or of
another file made by ``examples/train_scene_barrier.py``): per condition the held-out samples
``N``, the violations, the empirical rate and the bound ``ln(1/delta)/N``, and the adversarial
search. Its verdict is ``validated`` or ``not validated``: sampling is evidence, not a proof.

Exit codes: 0 validated, 1 not validated, 2 a file that is missing or does not load."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .messages import one_line

COLUMNS = ("condition", "samples N", "violations", "rate", "bound", "adversarial")


def condition_rows(record: dict[str, Any]) -> list[list[str]]:
    """One table row per condition of a validation record (:data:`COLUMNS`)."""
    rows = []
    for name, c in record["conditions"].items():
        search = c.get("adversarial")
        found = "-" if not search else f"{search['violations']} of {search['starts']} starts"
        rate = "-" if c["rate"] is None else f"{c['rate']:.4f}"
        bound = "none" if c["bound"] is None else f"{c['bound']:.2e}"
        rows.append([name, str(c["samples"]), str(c["violations"]), rate, bound, found])
    return rows


def run_scene_barrier(args: argparse.Namespace) -> int:
    """The ``shield scene-barrier`` handler (exit codes: the module docstring)."""
    from rich.console import Console
    from rich.table import Table

    from shield.highway.scene_barrier import MODEL, load_scene_barrier

    path = args.model or str(MODEL)
    try:
        barrier = load_scene_barrier(path)
    except (ValueError, OSError) as exc:
        print(f"shield scene-barrier: {one_line(str(exc))}", file=sys.stderr)
        return 2
    record = barrier.record
    console = Console(width=110)
    table = Table(title=f"scene barrier {path}: {record['status']} (delta {record['delta']})")
    for column in COLUMNS:
        table.add_column(column, justify="left" if column == "condition" else "right")
    for row in condition_rows(record):
        table.add_row(*row)
    console.print(table)
    console.print(record.get("statement", ""), markup=False)
    console.print(f"seeds {record['seeds']}; data {record['data'].get('training')} training, "
                  f"{record['data'].get('validation')} held out", markup=False)  # fmt: skip
    console.print(f"status: {record['status']}", markup=False)
    return 0 if record["status"] == "validated" else 1


def add_scene_parser(commands: Any) -> None:
    """Register ``scene-barrier`` on the subcommand parsers."""
    scene = commands.add_parser(
        "scene-barrier",
        help="print the scene barrier's validation record (validated by sampling, not proven)",
        description=(
            "Prints the validation record of the scene barrier over the 25-number state: per "
            "condition the held-out samples N, the violations, the rate and the bound "
            "ln(1/delta)/N, and the adversarial search. Sampling is evidence, not a proof: "
            "the verdict is validated or not validated."
        ),
    )
    scene.add_argument("--model", help="the barrier file (controllers/models/scene_barrier.npz)")
    scene.set_defaults(handler=run_scene_barrier)
