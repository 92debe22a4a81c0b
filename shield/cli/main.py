"""The ``shield`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .verify import add_verify_parser


def _acc_demo(args: argparse.Namespace) -> int:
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


def _error(message: str) -> None:
    """A misuse message on stderr, unwrapped."""
    print(message, file=sys.stderr)


def _summary_table(report: dict, title: str):
    """The terminal table of a report's summary, one column per run."""
    from rich.table import Table

    from shield.reports.report import format_cell

    table = Table(title=title)
    table.add_column("metric")
    for run in report["runs"]:
        table.add_column(run, justify="right")
    for key in next(iter(report["summary"].values())):
        table.add_row(key, *[format_cell(report["summary"][run][key]) for run in report["runs"]])
    return table


def _evaluate_and_report(config, runs: tuple[str, ...], workers: int, out: str, title: str) -> int:
    """Run the episodes with progress bars, write the reports, print the summary table."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from shield.evaluation.runner import run_evaluation
    from shield.reports.report import write_reports

    console = Console()
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console) as progress:
        bars = {run: progress.add_task(f"{run} episodes", total=config.episodes) for run in runs}
        try:
            run_evaluation(
                config, out, runs, workers, on_episode=lambda run, _: progress.advance(bars[run])
            )
        except (ValueError, FileNotFoundError, ImportError) as exc:
            progress.stop()
            _error(f"shield: {exc}")
            return 2
    with console.status("writing the reports..."):
        report = write_reports(out)
    console.print(_summary_table(report, title))
    console.print(f"reports written to {out}/report.{{json,md,html}}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from shield.evaluation.runner import EvalConfig

    runs = ("raw",) if args.no_shield else ("raw", "shielded") if args.compare else ("shielded",)
    try:
        config = EvalConfig(
            env_id=args.env,
            policy=args.policy,
            episodes=args.episodes,
            seed=args.seed,
            preset=args.preset,
            style=args.style,
            max_steps=args.max_steps,
        )
    except ValueError as exc:
        _error(f"shield eval: {exc}")
        return 2
    return _evaluate_and_report(
        config, runs, args.workers, args.out, f"{args.env}, policy {args.policy}"
    )


def _demo(args: argparse.Namespace) -> int:
    if args.acc:
        return _acc_demo(args)
    from shield.evaluation.runner import EvalConfig

    config = EvalConfig("highway-fast-v0", "highway-dqn", episodes=args.episodes, seed=args.seed)
    title = (
        f"highway-fast-v0: the shipped DQN, {args.episodes} episodes raw and shielded "
        "(RSS shield of the meta-actions)"
    )
    return _evaluate_and_report(config, ("raw", "shielded"), args.workers, args.out, title)


def _report(args: argparse.Namespace) -> int:
    from rich.console import Console

    from shield.reports.report import write_reports

    console = Console()
    try:
        report = write_reports(args.dir)
    except (FileNotFoundError, ValueError) as exc:
        _error(f"shield report: {exc}")
        return 2
    config = report["config"]
    console.print(_summary_table(report, f"{config.get('env_id')}, policy {config.get('policy')}"))
    console.print(f"reports written to {args.dir}/report.{{json,md,html}}")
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
        help="run the built-in demo: the shipped DQN on highway-env, raw and shielded",
        description=(
            "The DQN that ships with barrier-shield drives highway-fast-v0 for N episodes "
            "alone and N behind the RSS shield (same seeds); prints the comparison and writes "
            "the safety-violation report (report.html). Needs no download. --acc runs the "
            "adaptive cruise control demo of the CBF-QP filter instead."
        ),
    )
    demo.add_argument("--episodes", type=int, default=20, help="episodes per run (20)")
    demo.add_argument("--seed", type=int, default=0, help="seed of the first episode (0)")
    demo.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    demo.add_argument("--out", default="shield-demo", help="report folder (shield-demo)")
    demo.add_argument("--acc", action="store_true", help="the ACC CBF-QP demo instead")
    demo.add_argument("--duration", type=float, default=30.0, help="ACC: simulated seconds")
    demo.add_argument("--dt", type=float, default=0.02, help="ACC: integration step in s")
    demo.add_argument("--plot", metavar="PNG", help="ACC: also save h(t) and u(t) to a PNG")
    demo.set_defaults(handler=_demo)

    evaluate = commands.add_parser(
        "eval",
        help="run a policy's episodes raw and/or shielded and write the safety-violation report",
        description=(
            "Runs N episodes of a policy on an environment, shielded (default), raw "
            "(--no-shield) or both (--compare), in a process pool; writes the JSONL logs, "
            "report.json, report.md and report.html into --out and prints a summary. For a "
            "given seed the results are the same whatever the worker count."
        ),
    )
    evaluate.add_argument(
        "--env", required=True, help="Gymnasium id, e.g. barrier_shield/IntegratorObstacles-v0"
    )
    evaluate.add_argument(
        "--policy",
        required=True,
        help="random | module.path:callable | sb3:ALGO:path.zip | torch:path.pt",
    )
    evaluate.add_argument("--episodes", type=int, default=10, help="episodes per run (10)")
    evaluate.add_argument("--seed", type=int, default=0, help="seed of the first episode (0)")
    which = evaluate.add_mutually_exclusive_group()
    which.add_argument("--no-shield", action="store_true", help="only the raw policy")
    which.add_argument("--compare", action="store_true", help="raw and shielded, side by side")
    evaluate.add_argument("--preset", help="shield preset (default: chosen from the env)")
    evaluate.add_argument(
        "--style",
        choices=("filter", "switch", "hybrid"),
        default="hybrid",
        help="intervention style (hybrid)",
    )
    evaluate.add_argument("--workers", type=int, default=1, help="worker processes (1)")
    evaluate.add_argument("--max-steps", type=int, default=1000, help="step cap per episode")
    evaluate.add_argument("--out", required=True, help="folder for the logs and reports")
    evaluate.set_defaults(handler=_eval)

    report = commands.add_parser(
        "report",
        help="render the reports of an evaluation folder again from its JSONL logs",
        description="Reads DIR/raw.jsonl and/or DIR/shielded.jsonl and writes the reports.",
    )
    report.add_argument("dir", help="the folder `shield eval --out` wrote")
    report.set_defaults(handler=_report)
    add_verify_parser(commands)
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
