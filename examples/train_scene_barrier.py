"""Learn the scene barrier over SBF-DRL's 25-number state and validate it on held-out episodes:
writes ``controllers/models/scene_barrier.npz`` (weights and the validation record;
:mod:`shield.highway.scene_barrier`). Validated by sampling and adversarial search, not
certified: sound methods do not reach 25 dimensions.

    python examples/train_scene_barrier.py [--episodes 48] [--validation-episodes 6]
        [--max-steps 30] [--seed 0] [--epochs 1500] [--rounds 0] [--round-epochs 300]
        [--data more.npz ...] [--out controllers/models/scene_barrier.npz]

Training episodes reset with ``seed + i``, validation episodes with ``seed + 10000 + i``, the
validation's adversarial search draws from ``seed + 20000`` and the refinement round ``r``'s
searches (on the training sets) from ``seed + 30000 + r``: the same arguments give the same
file. The training safe states are augmented with 5 perturbed copies and 5 contracted copies (a
vehicle moved towards the ego) of every safe scene that stay safe (relabelled by RSS;
:func:`shield.highway.scene_data.scene_sets`); the held-out ones are not. After the first
``--epochs``, ``--rounds`` of counterexample-guided refinement
(:mod:`shield.highway.scene_refinement`) add what the searches find on the training sets and
train ``--round-epochs`` more each.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from collect_highway_data import positive  # this folder's: the script's own path comes first
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from shield.highway.collection import POLICIES, collect
from shield.highway.dataset import load_transitions
from shield.highway.monitor import HighwayRSSMonitor
from shield.highway.presets import SAFETY_BRAKE
from shield.highway.scene_barrier import MODEL, SceneBarrier, save_scene_barrier
from shield.highway.scene_data import merge_sets, scene_sets
from shield.highway.scene_learner import SceneTraining, train_scene_barrier
from shield.highway.scene_refinement import RefinementSettings, refine_scene_barrier
from shield.highway.scene_validation import ValidationSettings, validate_scene_barrier

VALIDATION_OFFSET, SEARCH_OFFSET, REFINEMENT_OFFSET = 10_000, 20_000, 30_000
PERTURBED = 5  # perturbed copies of every training safe scene, relabelled (scene_sets)
CONTRACTED = 5  # copies with a vehicle moved towards the ego, relabelled (scene_sets)
ACTIONS = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}


def main(argv: list[str] | None = None) -> None:
    """Collect, train, validate and write the barrier, with progress bars."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", choices=POLICIES, default=list(POLICIES))
    parser.add_argument("--densities", nargs="+", type=float, default=[1.0, 1.5])
    parser.add_argument("--episodes", type=positive, default=48, help="training, per policy "
                        "and density (48)")  # fmt: skip
    parser.add_argument("--validation-episodes", type=positive, default=6, help="held out (6)")
    parser.add_argument("--max-steps", type=positive, default=30, help="per episode (30)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epochs", type=positive, default=SceneTraining().epochs)
    parser.add_argument("--rounds", type=int, default=RefinementSettings().rounds,
                        help="refinement rounds (0)")  # fmt: skip
    parser.add_argument("--round-epochs", type=positive, default=RefinementSettings().epochs,
                        help="epochs per refinement round (300)")  # fmt: skip
    parser.add_argument("--delta", type=float, default=ValidationSettings().delta)
    parser.add_argument("--data", nargs="*", type=Path, default=[],
                        help="transitions files to train on as well")  # fmt: skip
    parser.add_argument("--out", type=Path, default=MODEL)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    console = Console()
    monitor = HighwayRSSMonitor(ACTIONS, SAFETY_BRAKE)
    rng = np.random.default_rng(args.seed)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())  # fmt: skip
    per_run = len(args.policies) * len(args.densities)
    with Progress(*columns, console=console) as progress:
        runs = {}
        for name, episodes, seed in (("training", args.episodes, args.seed),
                                     ("validation", args.validation_episodes,
                                      args.seed + VALIDATION_OFFSET)):  # fmt: skip
            task = progress.add_task(f"{name} episodes", total=per_run * episodes)
            runs[name] = collect(args.policies, args.densities, episodes, args.max_steps, seed,
                                 on_episode=lambda task=task: progress.advance(task))  # fmt: skip
        files = [runs["training"], *map(load_transitions, args.data)]
        training = merge_sets([scene_sets(a, monitor, rng, PERTURBED, contracted=CONTRACTED)
                               for a in files])  # fmt: skip
        held_out = scene_sets(runs["validation"], monitor, np.random.default_rng(args.seed + 1))
        settings = SceneTraining(epochs=args.epochs)
        task = progress.add_task("training epochs", total=settings.epochs)
        barrier, _ = train_scene_barrier(training, settings, args.seed,
                                         lambda *_: progress.advance(task))  # fmt: skip
        refinement = RefinementSettings(rounds=args.rounds, epochs=args.round_epochs)
        task = progress.add_task("refinement rounds", total=refinement.rounds)

        def on_round(round_: int, summaries: dict) -> None:
            found = ", ".join(f"{n} {s['violations']}" for n, s in summaries.items())
            progress.console.print(f"round {round_}: the searches found {found}")
            progress.advance(task)

        barrier, _ = refine_scene_barrier(barrier, training, settings, refinement,
                                          args.seed + REFINEMENT_OFFSET, SAFETY_BRAKE,
                                          on_round)  # fmt: skip
        with console.status("validating: held-out samples and the adversarial search..."):
            validation = validate_scene_barrier(
                barrier, held_out, settings.gamma, ValidationSettings(delta=args.delta),
                args.seed + SEARCH_OFFSET, SAFETY_BRAKE,
            )  # fmt: skip
    record = {
        **barrier.record, **validation,
        "seeds": {"training": args.seed, "validation": args.seed + VALIDATION_OFFSET,
                  "search": args.seed + SEARCH_OFFSET,
                  "refinement": args.seed + REFINEMENT_OFFSET},
        "data": {"training": training.counts(), "validation": held_out.counts(),
                 "episodes": {"training": per_run * args.episodes,
                              "validation": per_run * args.validation_episodes},
                 "policies": list(args.policies), "densities": list(args.densities),
                 "max_steps": args.max_steps, "files": [str(p) for p in args.data]},
    }  # fmt: skip
    path = save_scene_barrier(args.out, SceneBarrier(barrier.mean, barrier.scale, barrier.layers,
                                                     record, barrier.cap))  # fmt: skip
    for name, c in record["conditions"].items():
        found = c["adversarial"]["violations"]
        bound = "none" if c["bound"] is None else f"{c['bound']:.2e}"
        console.print(
            f"{name}: {c['violations']} violations in {c['samples']} samples "
            f"(rate {c['rate']:.4f}), bound {bound}, adversarial violations {found}"
        )
    console.print(f"status: {record['status']} (delta {args.delta:g}); {path} "
                  f"({path.stat().st_size / 1024:.1f} KiB)")  # fmt: skip


if __name__ == "__main__":
    main()
