"""``shield campaign FILE``: a grid of environments, policies, shields and seeds, run on the
process pool or on Ray, with a progress bar; the tables and the report written into ``--out``.

Exit codes: 0 done; 2 misuse (a bad campaign file, folder or backend); 130 interrupted (the
finished episodes are kept and reported; ``--resume`` runs the rest).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .arguments import add_run_folder_arguments, reuse_of
from .messages import UsageError, one_line


def _progress(console):
    """A progress bar with the episodes done, their rate and the time left."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class Rate(ProgressColumn):
        """Episodes per second over the run so far."""

        def render(self, task) -> Text:
            speed = task.finished_speed or task.speed
            return Text("– ep/s" if speed is None else f"{speed:.2f} ep/s")

    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), Rate(),
        TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(), console=console,
    )  # fmt: skip


def run_campaign_command(args: argparse.Namespace) -> int:
    """The ``shield campaign`` handler (exit codes: the module docstring)."""
    from rich.console import Console

    from shield.campaigns.backends import make_backend
    from shield.campaigns.plan import read_campaign
    from shield.campaigns.run import run_campaign, write_outputs

    try:
        campaign = read_campaign(args.file)
        backend = make_backend(args.backend, args.workers, args.address)
    except ValueError as exc:
        raise UsageError(f"shield campaign: {exc}") from exc
    console = Console()
    progress = _progress(console)
    bar: dict[str, Any] = {}

    def start(planned: int, finished: int) -> None:
        bar["task"] = progress.add_task("episodes", total=planned, completed=finished)

    try:
        with progress:
            summary = run_campaign(
                campaign, args.out, backend, reuse_of(args), on_start=start,
                on_rows=lambda rows: progress.advance(bar["task"], len(rows)),
            )  # fmt: skip
    except KeyboardInterrupt:
        try:
            write_outputs(args.out)
        except (FileNotFoundError, ValueError, OSError):
            print("shield campaign: interrupted before any episode finished", file=sys.stderr)
            return 130
        print(
            f"shield campaign: interrupted; the finished episodes are reported in {args.out} "
            "(the same command with --resume runs the rest)",
            file=sys.stderr,
        )
        return 130
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(f"shield campaign: {one_line(str(exc))}") from exc
    _print_summary(console, campaign.name, summary)
    console.print(f"tables and report written to {args.out}/ (report.html, episodes.parquet)")
    return 0


TERMINAL = ("env", "policy", "shield", "episodes", "collision_rate", "mean_speed",
            "intervention_rate")  # fmt: skip


def _print_summary(console, name: str, summary: list[dict]) -> None:
    from rich.table import Table

    from shield.campaigns.report import SHOWN
    from shield.reports.document import format_cell

    table = Table(title=f"campaign {name}")
    keys = [k for k in SHOWN if k[0] in TERMINAL]
    for _, title in keys:
        table.add_column(title, justify="left" if title in ("env", "policy", "shield") else "right")
    for row in summary:
        shown = {**row, "policy": row["policy"].rpartition(":")[2]}
        table.add_row(*[format_cell(shown[key]) for key, _ in keys])
    console.print(table)


def add_campaign_parser(commands: Any) -> None:
    """Register ``campaign`` on the subcommand parsers."""
    parser = commands.add_parser(
        "campaign",
        help="run a grid of environments, policies, shields and seeds; tables and a report",
        description=(
            "Runs every cell of the campaign file's grid (environments with their configs x "
            "policies x shields, including none, x seeds; N episodes each) on this machine's "
            "process pool or on Ray, logging each episode as it ends; writes episodes.parquet "
            "and .csv (one row per episode), summary.csv and .json (per cell, with 95 % "
            "intervals) and report.html into --out. For a given seed the rows are the same "
            "whichever backend and worker count (latencies aside); --resume skips the finished "
            "episodes. The file's format is in the README (and shield.campaigns.plan)."
        ),
    )
    parser.add_argument("file", help="the campaign file (YAML or JSON)")
    parser.add_argument(
        "--backend", choices=("local", "ray"), default="local",
        help="local: this machine's process pool (default); ray: Ray tasks, on a local Ray "
        "or, with --address, a cluster (pip install -e \".[ray]\")",
    )  # fmt: skip
    parser.add_argument(
        "--address",
        help="the Ray cluster to join (host:port of its head, or auto); without it a local Ray "
        "is started with --workers CPUs",
    )
    parser.add_argument("--workers", type=int, default=2, help="worker processes or CPUs (2)")
    add_run_folder_arguments(parser, required=True, help="folder for the tables and the report")
    parser.set_defaults(handler=run_campaign_command)
