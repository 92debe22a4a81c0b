"""Highway safety campaign: random, aggressive and the shipped DQN, raw and shielded.

Each policy drives ``highway-fast-v0`` for N episodes raw and N shielded by each preset
(``highway-discrete``, ``highway-learned`` with the certified pair barrier beside RSS, and on
request ``highway-learned-scene`` with the validated scene barrier as well and
``highway-learned-instead`` with the pair barrier in place of RSS's rule ahead; same seeds), at the
default traffic and at ``vehicles_density`` 1.5. Prints, per policy and run:
episodes, collision rate, ego-at-fault collision rate, mean speed, intervention rate, and the
shield's decision latency (median and p99 µs, measured in the same run; with 20 vehicles on the
road), then each shielded/raw speed ratio. Targets: no ego-at-fault collision shielded; a
shielded collision rate of at most 0.5 % for every policy; the shielded DQN at least 90 % of the
raw DQN's mean speed; median latency at most 100 µs; ``highway-learned`` at least as fast as
``highway-discrete``.

    python benchmarks/highway_safety.py [--episodes 200] [--workers 2] [--out runs/highway]
        [--presets highway-discrete highway-learned highway-learned-scene highway-learned-instead]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from shield.evaluation.runner import EvalConfig, run_evaluation
from shield.reports.report import write_reports

POLICIES = {
    "random": "random",
    "aggressive": "controllers.highway.rule_based:aggressive_driver",
    "DQN (shipped)": "highway-dqn",
}
PRESETS = ("highway-discrete", "highway-learned")  # the default campaign
CHOICES = (*PRESETS, "highway-learned-scene", "highway-learned-instead")
DENSITIES = {"default traffic": {}, "vehicles_density 1.5": {"config": {"vehicles_density": 1.5}}}


def percent(value: float | None) -> str:
    """A rate as a percentage."""
    return "–" if value is None else f"{100 * value:.2f} %"


def number(value: float | None, digits: int = 1) -> str:
    """A number, or a dash."""
    return "–" if value is None else f"{value:.{digits}f}"


def main() -> None:
    """Run every campaign, print one table per traffic setting."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes per run (200)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/highway"), help="report folders")
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), choices=CHOICES)
    args = parser.parse_args()
    console = Console(width=150)
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    reports = {}
    with Progress(*columns, console=console) as progress:
        for density, env_kwargs in DENSITIES.items():
            for name, spec in POLICIES.items():
                task = progress.add_task(f"{density}: {name}",
                                         total=(1 + len(args.presets)) * args.episodes)  # fmt: skip
                for k, preset in enumerate(args.presets):
                    config = EvalConfig("highway-fast-v0", spec, args.episodes, args.seed,
                                        preset=preset, env_kwargs=env_kwargs)  # fmt: skip
                    folder = (args.out / f"{density.replace(' ', '_')}__"
                              f"{name.split()[0].lower()}__{preset}")  # fmt: skip
                    run_evaluation(
                        config, folder, ("raw", "shielded") if k == 0 else ("shielded",),
                        args.workers,
                        on_episode=lambda run, record, task=task: progress.advance(task),
                    )  # fmt: skip
                    reports[density, name, preset] = write_reports(folder)
    for density in DENSITIES:
        table = Table(title=f"highway-fast-v0, {density}: raw against shielded")
        for column in ("policy", "run", "episodes", "collisions", "ego at fault", "mean speed m/s",
                       "interventions", "latency median µs", "latency p99 µs"):  # fmt: skip
            table.add_column(column, justify="left" if column in ("policy", "run") else "right")
        for name in POLICIES:
            raw = reports[density, name, args.presets[0]]["summary"]["raw"]
            rows = [("raw", raw)] + [
                (preset, reports[density, name, preset]["summary"]["shielded"])
                for preset in args.presets
            ]
            for run, s in rows:
                shielded = run != "raw"
                table.add_row(
                    name, run, str(s["episodes"]), percent(s["collision_rate"]),
                    percent(s["ego_at_fault_rate"]), number(s["mean_speed"]),
                    percent(s["intervention_rate"]) if shielded else "–",
                    number(s["latency_median_us"]) if shielded else "–",
                    number(s["latency_p99_us"]) if shielded else "–",
                )  # fmt: skip
            for run, s in rows[1:]:
                ratio = s["mean_speed"] / raw["mean_speed"]
                table.add_row(name, f"speed {run}/raw", "", "", "", f"{100 * ratio:.1f} %")
        console.print(table)
    console.print(f"{args.episodes} episodes per policy and run; reports in {args.out}/")


if __name__ == "__main__":
    main()
