"""Every highway-env scenario, raw and behind the automatic preset, on the same seeds: the
scenario table of issue 14.

Per scenario (intersection-v0, roundabout-v0, merge-v0, exit-v0, two-way-v0, racetrack-v0 and
highway-fast-v0 for reference) and policy (random; the scenario's adversaries of
``controllers/adversaries.py`` and the aggressive driver; one trained policy: the shipped
highway DQN where its observation fits the scenario's, elsewhere the scenario's own shipped
policy, trained behind its preset), N episodes raw and N shielded, run as one ``shield
campaign`` per scenario on the process pool (``--out`` keeps each campaign's folder; a run that
stops resumes there). racetrack-v0 runs as :data:`controllers.adversaries.RACETRACK` configures
it (40 s episodes, 3 other vehicles). Printed per scenario and policy, raw -> shielded:
collision, ego-at-fault and off-road rates, the success rate where the env has a goal
(intersection-v0's arrival, exit-v0's exit lane), mean speed and the shielded/raw ratio, the
arrival ratio, the share of steps the shield changed the action and the decision latency (the
median of the episodes' medians, the p99 of their p99s). The targets: no ego-at-fault collision
shielded anywhere, and a shielded success rate of at least 90 % of the raw one where raw
succeeds.

    python benchmarks/scenario_table.py [--episodes 100] [--workers 2] [--out scenario-table]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from rich.console import Console
from rich.table import Table

from controllers.adversaries import RACETRACK
from shield.campaigns.backends import LocalBackend
from shield.campaigns.plan import campaign_from_dict
from shield.campaigns.run import run_campaign

ADVERSARIES = [
    "controllers.adversaries:always_faster",
    "controllers.adversaries:overtaker",
    "controllers.highway.rule_based:aggressive_driver",
]
SCENARIOS = {
    "intersection-v0": ["random", "controllers.adversaries:rushing_through", "intersection-dqn"],
    "roundabout-v0": ["random", *ADVERSARIES, "highway-dqn"],
    "merge-v0": ["random", *ADVERSARIES, "highway-dqn"],
    "exit-v0": ["random", *ADVERSARIES, "exit-dqn"],
    "two-way-v0": ["random", *ADVERSARIES, "two-way-dqn"],
    "racetrack-v0": [
        "random",
        "controllers.adversaries:track_follower",
        "controllers.adversaries:swerving",
        "racetrack-sac",
    ],
    "highway-fast-v0": ["random", *ADVERSARIES, "highway-dqn"],
}
"""The policies run in each scenario: the trained one is the scenario's shipped policy, or the
highway DQN where its 5 x 5 observation fits (roundabout-v0, merge-v0)."""
CONFIGS = {"racetrack-v0": RACETRACK}
"""The scenarios' configurations beyond highway-env's defaults."""


def _missing(value: float | None) -> bool:
    """No value: None or NaN (a summary's rate where the env gives none)."""
    return value is None or math.isnan(value)


def _rate(value: float | None) -> str:
    """A rate or ratio to two decimals, ``–`` where there is none."""
    return "–" if _missing(value) else f"{value:.2f}"


def _off_road(episodes: list[dict], policy: str, shield: str) -> str:
    """The share of a cell's episodes that ended off the road."""
    outcomes = [e["outcome"] for e in episodes if e["policy"] == policy and e["shield"] == shield]
    return _rate(np.mean([o == "off road" for o in outcomes]) if outcomes else None)


def _latency(episodes: list[dict], policy: str) -> str:
    """The shielded cell's decision latency: the median of its episodes' medians and the p99
    of their p99s (µs)."""
    rows = [e for e in episodes if e["policy"] == policy and e["shield"] == "auto"]
    medians = [e["latency_median_us"] for e in rows if e["latency_median_us"] is not None]
    tails = [e["latency_p99_us"] for e in rows if e["latency_p99_us"] is not None]
    if not medians:
        return "–"
    return f"{np.median(medians):.0f} / {np.percentile(tails, 99):.0f}"


def main() -> None:
    """Run every scenario's campaign and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="episodes per cell (100)")
    parser.add_argument("--workers", type=int, default=2, help="pool workers (2)")
    parser.add_argument("--out", default="scenario-table", help="campaign folders' parent")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    args = parser.parse_args()
    console = Console(width=200)
    table = Table(title=f"highway-env scenarios, raw -> shielded, {args.episodes} episodes a cell")
    for column in ("scenario", "policy", "preset", "collisions", "ego at fault", "off road",
                   "success", "speed m/s", "speed ratio", "success ratio", "interventions",
                   "latency µs (median / p99)"):  # fmt: skip
        table.add_column(column)
    misses = []
    for env_id in args.scenarios:
        env = {"id": env_id, "config": CONFIGS[env_id]} if env_id in CONFIGS else env_id
        campaign = campaign_from_dict({
            "name": f"scenario table: {env_id}", "episodes": args.episodes, "envs": [env],
            "policies": SCENARIOS[env_id], "shields": ["none", "auto"],
        })  # fmt: skip
        console.print(f"{env_id}: {len(campaign.cells)} cells x {args.episodes} episodes")
        summary = run_campaign(
            campaign, Path(args.out) / env_id, LocalBackend(args.workers), reuse="resume"
        )
        cells = {(row["policy"], row["shield"]): row for row in summary}
        episodes = pq.read_table(Path(args.out) / env_id / "episodes.parquet").to_pylist()
        for policy in SCENARIOS[env_id]:
            raw, shielded = cells[(policy, "none")], cells[(policy, "auto")]
            speed_ratio = shielded["mean_speed"] / raw["mean_speed"] if raw["mean_speed"] else None
            success_ratio = None
            if not _missing(raw["success_rate"]) and raw["success_rate"] > 0:
                success_ratio = shielded["success_rate"] / raw["success_rate"]
            if shielded["ego_at_fault_rate"] > 0:
                misses.append(f"{env_id} / {policy}: ego-at-fault collisions shielded")
            if success_ratio is not None and success_ratio < 0.9:
                misses.append(f"{env_id} / {policy}: success {success_ratio:.0%} of raw")
            table.add_row(
                env_id, policy.split(":")[-1], shielded["preset"],
                f"{_rate(raw['collision_rate'])} -> {_rate(shielded['collision_rate'])}",
                f"{_rate(raw['ego_at_fault_rate'])} -> {_rate(shielded['ego_at_fault_rate'])}",
                f"{_off_road(episodes, policy, 'none')} -> {_off_road(episodes, policy, 'auto')}",
                f"{_rate(raw['success_rate'])} -> {_rate(shielded['success_rate'])}",
                f"{raw['mean_speed']:.1f} -> {shielded['mean_speed']:.1f}",
                _rate(speed_ratio), _rate(success_ratio),
                _rate(shielded["intervention_rate"]),
                _latency(episodes, policy),
            )  # fmt: skip
    console.print(table)
    console.print("targets missed: " + ("; ".join(misses) if misses else "none"))


if __name__ == "__main__":
    main()
