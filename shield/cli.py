"""The ``shield`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _demo(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from .acc_demo import plot_acc_demo, run_acc_demo, summary_rows

    console = Console()
    with console.status("running the ACC closed loop, raw and filtered..."):
        demo = run_acc_demo(duration_s=args.duration, dt=args.dt)
    table = Table(
        title="Adaptive cruise control (Ames et al. 2014): CBF-QP safety filter, 1.8 s headway"
    )
    table.add_column("metric")
    table.add_column("no filter", justify="right")
    table.add_column("CBF-QP filter", justify="right")
    for row in summary_rows(demo):
        table.add_row(*row)
    console.print(table)
    if args.plot:
        path = plot_acc_demo(demo, args.plot)
        console.print(f"plot written to {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``shield`` and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="shield",
        description="barrier-shield: a runtime safety shield for learned controllers.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    demo = commands.add_parser(
        "demo",
        help="run the built-in demo and print what the safety filter did",
        description=(
            "Adaptive cruise control behind a slower lead car: the nominal cruise controller "
            "alone, then through the CBF-QP filter enforcing a 1.8 s time headway. Prints a "
            "table comparing the two runs; needs no download."
        ),
    )
    demo.add_argument("--duration", type=float, default=30.0, help="simulated seconds (30)")
    demo.add_argument("--dt", type=float, default=0.02, help="integration step in s (0.02)")
    demo.add_argument("--plot", metavar="PNG", help="also save h(t) and u(t) to this PNG file")
    demo.set_defaults(handler=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``shield`` console script."""
    args = build_parser().parse_args(argv)
    if getattr(args, "duration", 1.0) <= 0 or getattr(args, "dt", 1.0) <= 0:
        print("shield: --duration and --dt must be positive", file=sys.stderr)
        return 2
    return args.handler(args)


if __name__ == "__main__":
    raise SystemExit(main())
