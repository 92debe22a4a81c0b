"""Collect highway-env transitions: policies drive ``highway-fast-v0`` at several traffic
densities, unshielded, and every step goes to an ``.npz`` file (SBF-DRL's 25-number state
before and after, the meta-action, the true scenes, the collision and RSS labels; layout:
:mod:`shield.highway.dataset`, read back with ``load_transitions``).

    python examples/collect_highway_data.py [--policies random aggressive dqn idm]
        [--densities 1.0 1.5] [--episodes 10] [--max-steps 30] [--seed 0]
        [--out highway_transitions.npz]

The same arguments give the same arrays. About 40 steps a second on one core.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from shield.highway.collection import POLICIES, collect
from shield.highway.dataset import save_transitions


def positive(text: str) -> int:
    """An integer of at least 1, for argparse."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def main(argv: list[str] | None = None) -> None:
    """Parse the arguments, collect with a progress bar of the episodes, write the file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", choices=POLICIES, default=list(POLICIES))
    parser.add_argument("--densities", nargs="+", type=float, default=[1.0, 1.5],
                        help="vehicles_density values (1.0 1.5)")  # fmt: skip
    parser.add_argument("--episodes", type=positive, default=10, help="per policy and density (10)")
    parser.add_argument(
        "--max-steps", type=positive, default=30, help="steps per episode at most (30)"
    )
    parser.add_argument("--seed", type=int, default=0, help="episode i resets with seed + i (0)")
    parser.add_argument("--out", type=Path, default=Path("highway_transitions.npz"))
    args = parser.parse_args(argv)
    console = Console()
    total = len(args.policies) * len(args.densities) * args.episodes
    columns = (TextColumn("episodes"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console) as progress:
        task = progress.add_task("episodes", total=total)
        arrays = collect(
            args.policies, args.densities, args.episodes, args.max_steps, args.seed,
            on_episode=lambda: progress.advance(task),
        )  # fmt: skip
    path = save_transitions(args.out, arrays)
    console.print(
        f"{len(arrays['state'])} transitions of {total} episodes: "
        f"{int(arrays['collision'].sum())} collisions, "
        f"{int(arrays['rss_dangerous'].sum())} RSS-dangerous; "
        f"{path} ({path.stat().st_size / 1024:.1f} KiB)"
    )


if __name__ == "__main__":
    main()
