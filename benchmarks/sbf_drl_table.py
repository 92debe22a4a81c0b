"""The SBF-DRL table on highway-fast-v0: five safety mechanisms on the same learned policy, and
the paper's two sweeps (traffic density, number of controlled AVs).

The mechanisms of SBF-DRL's single-AV table (Peng et al. 2026), as this library has them:

- **SR**: safety by reward only, no shield: ``highway-dqn-sr``, the DQN trained alone with
  :class:`~shield.highway.safety_reward.SafetyRewardWrapper`.
- **DRL**: no mechanism: the shipped DQN ``highway-dqn`` raw.
- **SF**: the safety filter: the shipped DQN behind ``highway-discrete`` in ``filter`` style
  (every step the best safe meta-action by the DQN's Q-values; the SC only when none is safe).
- **RSS**: the rule-based switch over RSS margins: ``highway-discrete`` in ``switch`` style
  (the SC takes over when the DQN's action is unsafe, hands back after two calm steps).
- **MC**: the learned meta-controller over the learned barriers: ``highway-learned-mc``
  (the RSS monitor and the certified pair barrier, switching decided by the double-DQN meta
  controller of ``examples/train_meta_controller.py``, the shield's hard rules above it).

Each row: cumulative reward (highway-env's, per episode), collision rate, episode length (policy
steps), mean speed (m/s) and distance (m), over the same seeds. A cell whose report folder
holds finished episodes of the same configuration resumes from them (so an interrupted run, or
one extended to more methods, repeats no episode). The density sweep runs DRL, RSS and MC at
``vehicles_density`` 1.0, 1.5, 2.0 and 2.5; the AV sweep runs them with 1 to 4 controlled
vehicles (one: the density sweep's point 1.0; more: MultiAgentAction of meta-actions, the DQN
driving each AV on its own observation, a collision being any AV crashing; under MC every AV has
its own monitors and its own copy of the meta-controller, on its own scene). The paper's
figures are printed beside ours: they come from another set-up (their GAT-MDDQN policy, their
traffic, their episode length), so only the shape compares.

    python benchmarks/sbf_drl_table.py [--episodes 200] [--sweep-episodes 50] [--workers 2]
        [--out runs/sbf_drl] [--plots docs] [--skip-sweeps | --skip-table] [--methods ...]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from shield.evaluation.runner import EvalConfig, run_evaluation
from shield.files import atomic_write
from shield.reports.report import write_reports

ENV_ID = "highway-fast-v0"


@dataclass(frozen=True)
class Method:
    """One safety mechanism: the policy, and the shield it runs behind (None: raw)."""

    policy: str
    preset: str | None = None
    style: str = "hybrid"


METHODS = {
    "SR": Method("highway-dqn-sr"),
    "DRL": Method("highway-dqn"),
    "SF": Method("highway-dqn", "highway-discrete", "filter"),
    "RSS": Method("highway-dqn", "highway-discrete", "switch"),
    "MC": Method("highway-dqn", "highway-learned-mc", "switch"),
}
SWEEP_METHODS = ("DRL", "RSS", "MC")
DENSITIES = (1.0, 1.5, 2.0, 2.5)
AV_COUNTS = (1, 2, 3, 4)

PAPER_TABLE = {  # SEEDS.md: cumulative reward, collision rate %, length, speed m/s, distance m
    "SR": (636.81, 6.7, 38.48, 23.62, 919),
    "DRL": (654.90, 5.6, 38.92, 23.93, 932),
    "SF": (657.92, 4.4, 39.14, 23.89, 935),
    "RSS": (663.98, 2.0, 39.47, 23.76, 938),
    "MC": (667.91, 1.8, 39.56, 23.80, 942),
}
PAPER_SWEEPS = {  # SEEDS.md: collision rates % of MDDQN / GAT-MDDQN / GAT-MDDQN-MC, in its order
    "multi-AV": ((4.6, 5.5, 0.1), (5.7, 8.6, 0.1), (21.2, 15.5, 1.2), (36.7, 15.6, 1.1),
                 (57.0, 10.9, 1.6), (62.6, 5.6, 1.8)),
    "density": ((46.7, 0.2, 0.0), (53.6, 1.1, 0.3), (62.6, 5.6, 1.8), (69.1, 15.5, 2.6),
                (57.9, 31.2, 1.7), (60.9, 36.1, 1.8)),
}  # fmt: skip


@dataclass
class Cell:
    """One evaluation: a method at one traffic setting; ``summary`` once run."""

    method: str
    env_kwargs: dict
    folder: Path
    summary: dict = field(default_factory=dict)


def multi_agent_config(avs: int) -> dict:
    """highway-env's config for ``avs`` controlled vehicles with meta-actions."""
    return {
        "controlled_vehicles": avs,
        "action": {"type": "MultiAgentAction", "action_config": {"type": "DiscreteMetaAction"}},
        "observation": {
            "type": "MultiAgentObservation",
            "observation_config": {"type": "Kinematics"},
        },
    }


def any_av_collision_rate(folder: Path, run: str) -> float:
    """The fraction of episodes in which some AV crashed (``avs_crashed`` > 0 at some step; with
    one AV, which records no ``avs_crashed``, its ``collision``)."""
    rows = [json.loads(line) for line in (folder / f"{run}.jsonl").read_text().splitlines()]
    crashed = [
        any((v or 0) > 0 for v in columns.get("avs_crashed", columns["collision"]))
        for columns in (row["columns"] for row in rows)
    ]
    return float(np.mean(crashed)) if crashed else 0.0


def run_cell(cell: Cell, episodes: int, seed: int, workers: int, advance) -> None:
    """Evaluate one cell and keep its summary (with ``any_av_collision_rate`` added)."""
    method = METHODS[cell.method]
    run = "raw" if method.preset is None else "shielded"
    config = EvalConfig(ENV_ID, method.policy, episodes, seed, preset=method.preset,
                        style=method.style, env_kwargs=cell.env_kwargs)  # fmt: skip
    run_evaluation(config, cell.folder, (run,), workers, on_episode=lambda *_: advance(),
                   reuse="resume")  # fmt: skip
    summary = dict(write_reports(cell.folder)["summary"][run])
    summary["any_av_collision_rate"] = any_av_collision_rate(cell.folder, run)
    cell.summary = summary


def main_table(cells: list[Cell], console: Console) -> None:
    """The single-AV table, ours and the paper's."""
    table = Table(title=f"{ENV_ID}, default traffic: the SBF-DRL mechanisms (ours | paper's)")
    for column in ("method", "episodes", "cumulative reward", "collision rate", "length",
                   "mean speed m/s", "distance m", "time in SC", "paper: reward", "collision",
                   "length", "speed", "distance"):  # fmt: skip
        table.add_column(column, justify="left" if column == "method" else "right")
    for cell in cells:
        s, paper = cell.summary, PAPER_TABLE[cell.method]
        table.add_row(
            cell.method, str(s["episodes"]), f"{s['mean_reward']:.2f}",
            f"{100 * s['collision_rate']:.1f} %", f"{s['mean_length']:.2f}",
            f"{s['mean_speed']:.2f}", f"{s['mean_distance']:.0f}",
            "–" if METHODS[cell.method].preset is None else f"{100 * s['time_in_sc']:.1f} %",
            f"{paper[0]:.2f}", f"{paper[1]:.1f} %", f"{paper[2]:.2f}", f"{paper[3]:.2f}",
            f"{paper[4]}",
        )  # fmt: skip
    console.print(table)


def sweep_table(title: str, levels, cells: dict, key: str, paper, console: Console) -> None:
    """A sweep's collision rates per method and level, then the paper's rows."""
    table = Table(title=title)
    table.add_column("level", justify="left")
    methods = sorted({m for m, _ in cells}, key=SWEEP_METHODS.index)
    for method in methods:
        table.add_column(f"{method} collisions (ego at fault)", justify="right")
        table.add_column(f"{method} speed", justify="right")
    for level in levels:
        row = [str(level)]
        for method in methods:
            cell = cells.get((method, level))
            if cell is None:
                row += ["–", "–"]
                continue
            s = cell.summary
            rates = f"{100 * s[key]:.1f} % ({100 * s['ego_at_fault_rate']:.1f} %)"
            row += [rates, f"{s['mean_speed']:.1f}"]
        table.add_row(*row)
    console.print(table)
    rows = "; ".join(" / ".join(f"{v:g}" for v in row) for row in paper)
    console.print(f"paper (MDDQN / GAT-MDDQN / GAT-MDDQN-MC collision %, its six rows in its "
                  f"order; another set-up): {rows}")  # fmt: skip


def plot_sweep(path: Path, xlabel: str, levels, cells: dict, key: str) -> None:
    """Collision rate against the swept level, one line per method; written atomically."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 4))
    for method in sorted({m for m, _ in cells}, key=SWEEP_METHODS.index):
        points = [level for level in levels if (method, level) in cells]
        rates = [100 * cells[method, level].summary[key] for level in points]
        episodes = cells[method, points[0]].summary["episodes"]
        axis.plot(points, rates, marker="o", label=f"{method} ({episodes} episodes per point)")
    axis.set_xlabel(xlabel)
    axis.set_ylabel("collision rate (%)")
    axis.set_xticks(list(levels))
    axis.grid(alpha=0.3)
    axis.legend()
    axis.set_title(f"{ENV_ID}: collision rate against {xlabel}")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    plt.close(figure)
    atomic_write(path, buffer.getvalue())


def main() -> None:
    """Run the table and the sweeps; print them; plot the sweeps."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes per method (200)")
    parser.add_argument("--sweep-episodes", type=int, default=50, help="per sweep point (50)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/sbf_drl"), help="report folders")
    parser.add_argument("--plots", type=Path, default=Path("docs"), help="folder for the plots")
    parser.add_argument("--skip-sweeps", action="store_true", help="the single-AV table only")
    parser.add_argument("--skip-table", action="store_true", help="the sweeps only")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    args = parser.parse_args()
    swept = [m for m in SWEEP_METHODS if m in args.methods]
    console = Console(width=170)
    table = [Cell(name, {}, args.out / f"table__{name}") for name in args.methods]
    density = {(m, level): Cell(m, {"config": {"vehicles_density": level}},
                                args.out / f"density_{level:g}__{m}")
               for m in swept for level in DENSITIES}  # fmt: skip
    several = {(m, n): Cell(m, {"config": multi_agent_config(n)}, args.out / f"avs_{n}__{m}")
               for m in swept for n in AV_COUNTS[1:]}  # fmt: skip
    # one AV at the default traffic is the density sweep's first point (1.0, highway-fast-v0's
    # own vehicles_density): the same episodes, run once
    avs = {**{(m, 1): density[m, DENSITIES[0]] for m in swept}, **several}
    jobs = [] if args.skip_table else [(cell, args.episodes) for cell in table]
    if not args.skip_sweeps:
        jobs += [(cell, args.sweep_episodes) for cell in [*density.values(), *several.values()]]
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())  # fmt: skip
    with Progress(*columns, console=console) as progress:
        task = progress.add_task("episodes", total=sum(n for _, n in jobs))
        for cell, episodes in jobs:
            progress.update(task, description=f"{cell.folder.name}")
            run_cell(cell, episodes, args.seed, args.workers, lambda: progress.advance(task))
    if not args.skip_table:
        main_table(table, console)
    if not args.skip_sweeps:
        sweep_table("vehicles_density sweep (one AV)", DENSITIES, density, "collision_rate",
                    PAPER_SWEEPS["density"], console)  # fmt: skip
        sweep_table("controlled AVs sweep (default traffic; any AV crashing)", AV_COUNTS, avs,
                    "any_av_collision_rate", PAPER_SWEEPS["multi-AV"], console)  # fmt: skip
        plot_sweep(args.plots / "sbf_drl_density.png", "vehicles_density", DENSITIES, density,
                   "collision_rate")  # fmt: skip
        plot_sweep(args.plots / "sbf_drl_avs.png", "controlled AVs", AV_COUNTS, avs,
                   "any_av_collision_rate")  # fmt: skip
    console.print(f"{args.episodes} episodes per table row, {args.sweep_episodes} per sweep "
                  f"point, seeds from {args.seed}; reports in {args.out}/; ego at fault: the first "
                  "AV's collision, attributed as RSS does")  # fmt: skip


if __name__ == "__main__":
    main()
