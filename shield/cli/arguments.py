"""Arguments that several commands share: the run folder and what to do with a previous run."""

from __future__ import annotations

import argparse


def add_run_folder_arguments(parser: argparse.ArgumentParser, **out: object) -> None:
    """``--out``, and what to do when it holds a previous run (``--resume``/``--overwrite``)."""
    parser.add_argument("--out", **out)
    reuse = parser.add_mutually_exclusive_group()
    reuse.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out (the same arguments): its finished episodes are kept",
    )
    reuse.add_argument(
        "--overwrite", action="store_true", help="remove the previous run's files in --out first"
    )


def reuse_of(args: argparse.Namespace) -> str:
    """What ``--resume``/``--overwrite`` ask for a folder holding a previous run: ``resume``,
    ``overwrite`` or (neither) ``refuse``."""
    return "resume" if args.resume else "overwrite" if args.overwrite else "refuse"
