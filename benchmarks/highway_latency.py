"""Decision latency of the highway presets, measured as ``shield eval`` measures it.

The shipped DQN drives ``highway-fast-v0`` behind each preset (one worker, the same seeds), in
rounds that alternate the presets so that each sees the same load. Printed per preset: the
median and p99 (µs) of the shield's decision latency over every step of every round (each
decision between two highway-env steps, as in ``shield eval``: the shield's code and data are
then out of the caches), and the 1-minute load average before and after. Target: a median of
at most 100 µs.

    python benchmarks/highway_latency.py [--episodes 20] [--rounds 2] [--seed 0]
        [--presets highway-discrete highway-learned highway-learned-instead]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from shield.evaluation.runner import EvalConfig, run_evaluation

PRESETS = ("highway-discrete", "highway-learned", "highway-learned-instead")


def main() -> None:
    """Run the rounds, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per preset a round")
    parser.add_argument("--rounds", type=int, default=2, help="rounds over the presets (2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), choices=PRESETS)
    args = parser.parse_args()
    latencies: dict[str, list[float]] = {preset: [] for preset in args.presets}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as folder:
        for round_ in range(args.rounds):
            for preset in args.presets:
                config = EvalConfig("highway-fast-v0", "highway-dqn", args.episodes, args.seed,
                                    preset=preset)  # fmt: skip
                records = run_evaluation(config, Path(folder) / f"{round_}-{preset}")
                for record in records["shielded"]:
                    latencies[preset] += record["columns"]["latency_s"]
    load_after = os.getloadavg()[0]
    title = (f"decision latency, highway-fast-v0, shipped DQN, {args.rounds} rounds of "
             f"{args.episodes} episodes, load {load_before:.2f} -> {load_after:.2f}")  # fmt: skip
    table = Table(title=title)
    for column in ("preset", "decisions", "median µs", "p99 µs"):
        table.add_column(column, justify="left" if column == "preset" else "right")
    for preset, values in latencies.items():
        micro = 1e6 * np.array(values)
        table.add_row(preset, str(micro.size), f"{np.median(micro):.1f}",
                      f"{np.percentile(micro, 99):.1f}")  # fmt: skip
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
