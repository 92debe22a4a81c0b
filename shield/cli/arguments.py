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


def add_ci_arguments(parser: argparse.ArgumentParser) -> None:
    """``--junit FILE``, ``--fail-on collision|violation`` and ``--rss-dangerous-max S``: the
    verdict in the form a CI server reads (:mod:`shield.reports.junit`)."""
    parser.add_argument(
        "--junit", metavar="FILE",
        help="also write JUnit XML: a test suite per run, a test case per episode and criterion",
    )  # fmt: skip
    parser.add_argument(
        "--fail-on", choices=("collision", "violation"),
        help="exit with 1 when the shielded run (else the raw one) has a collision, or fails any "
        "criterion (collision, ego at fault, RSS-dangerous time, fault)",
    )  # fmt: skip
    parser.add_argument(
        "--rss-dangerous-max", type=float, default=0.0, metavar="S",
        help="the RSS-dangerous time an episode may spend, s (0)",
    )  # fmt: skip
