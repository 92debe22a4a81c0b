"""Train the learned meta-controller that ships with barrier-shield (SBF-DRL's Algorithm 1).

A double DQN over {keep, FSC, RSC} (:mod:`shield.highway.meta_training`) learns when to hand
control from the shipped DQN (and, every other episode, the aggressive driver) to the safety
controller and back, inside the ``highway-learned`` shield in ``switch`` style on
``highway-fast-v0`` (:mod:`shield.highway.meta_env`: barrier-guided rewards). The network is
saved as a NumPy ``.npz`` (no pickles, with a digest), ``controllers/models/meta_controller.npz``
by default; checkpoints go to ``--checkpoints`` every ``--checkpoint-every`` steps. The shipped
file is this script's output with its defaults (8,000 steps, seed 0; about 13 minutes on one
core).

    python examples/train_meta_controller.py [--steps 8000] [--seed 0] [--out PATH] \
        [--checkpoints DIR] [--checkpoint-every 2000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from shield.highway.meta_controller import DEFAULT_MODEL, INPUTS
from shield.highway.meta_training import TrainConfig, TrainStats, train
from shield.runtime.learned_switching import save_network


def main() -> None:
    """Train, save, print what training saw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=TrainConfig.steps, help="(8000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_MODEL)
    parser.add_argument("--checkpoints", type=Path, default=None, help="folder (none: no saves)")
    parser.add_argument("--checkpoint-every", type=int, default=2000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = TrainConfig(steps=args.steps, seed=args.seed)

    def save_checkpoint(step: int, network) -> None:
        save_network(args.checkpoints / f"meta_controller_{step}.npz", network, INPUTS)

    columns = (
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.fields[status]}"), TimeRemainingColumn(),
    )  # fmt: skip
    start = time.perf_counter()
    with Progress(*columns) as progress:
        task = progress.add_task("training", total=config.steps, status="")

        def on_step(step: int, stats: TrainStats) -> None:
            if step % 50 == 0 or step == config.steps:
                recent = stats.returns[-20:]
                status = f"episodes {len(stats.returns)}" + (
                    f", return (last 20) {np.mean(recent):.1f}" if recent else ""
                )
                progress.update(task, completed=step, status=status)

        network, stats = train(
            config,
            on_step=on_step,
            checkpoint=save_checkpoint if args.checkpoints else None,
            checkpoint_every=args.checkpoint_every,
        )
    path = save_network(args.out, network, INPUTS)
    print(
        f"trained {config.steps} steps ({len(stats.returns)} episodes) in "
        f"{time.perf_counter() - start:.0f} s; saved {path} ({path.stat().st_size} B)"
    )
    last = slice(-50, None)
    print(
        f"last 50 training episodes: mean return {np.mean(stats.returns[last]):.2f}, "
        f"crashes {sum(stats.crashes[last])}"
    )


if __name__ == "__main__":
    main()
