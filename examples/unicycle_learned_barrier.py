"""A certified learned barrier shields a policy that steers at an obstacle.

The unicycle obstacle problem (barr_4's vehicle, its turn rate and speed the action) with the
barrier that ``examples/learn_unicycle_barrier.py`` learned and proved by branch and bound: the
``unicycle-learned-barrier`` preset turns it into a CBF row (Box actions) or a discrete-time
check (``--discrete``), with the barrier's best input as the safety controller. The adversarial
policy drives at the obstacle raw and shielded; the report (with the certificate) goes to
``--out``.

    python examples/unicycle_learned_barrier.py [--episodes 20] [--discrete] [--out DIR]
"""

from __future__ import annotations

import argparse

from rich.console import Console

from shield.evaluation.runner import EvalConfig, run_evaluation
from shield.reports.report import write_reports


def main() -> None:
    """Run the policy raw and shielded, write the report, print the collisions."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per run (20)")
    parser.add_argument("--discrete", action="store_true",
                        help="Discrete(6): three turn rates, moving or standing")  # fmt: skip
    parser.add_argument("--out", default="unicycle-learned-barrier", help="report folder")
    args = parser.parse_args()
    env = "barrier_shield/UnicycleObstacle" + ("Discrete" if args.discrete else "") + "-v0"
    policy = "shield.envs.unicycle:" + ("discrete_" if args.discrete else "") + "obstacle_seeker"
    console = Console()
    with console.status(f"{args.episodes} episodes raw and shielded..."):
        run_evaluation(EvalConfig(env, policy, episodes=args.episodes), args.out,
                       ("raw", "shielded"))  # fmt: skip
        report = write_reports(args.out)
    for run in ("raw", "shielded"):
        summary = report["summary"][run]
        rate = summary["intervention_rate"]
        console.print(f"{run:>8}: {summary['collisions']} collisions in {summary['episodes']} "
                      f"episodes, intervention rate {rate:.2f}")  # fmt: skip
    certificate = report["evidence"][0]
    verdict = "certified" if certificate["certified"] else "not certified"
    console.print(f"certificate: {certificate['problem']} by {certificate['method']}, "
                  f"{verdict}; report in {args.out}/report.html")  # fmt: skip


if __name__ == "__main__":
    main()
