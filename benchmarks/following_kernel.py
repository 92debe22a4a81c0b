"""How much of the exact safe set do the certified pair barrier and RSS keep? Shares of the
following pair's viability kernel.

The kernel (:mod:`verifiers.certify.problems.following`) is the largest set of states
``(gap, ego speed, other's speed)`` from which the ego, braking at ``EGO_BRAKE``, keeps the gap
above ``GAP_MIN`` whatever the other does, braking at up to ``OTHER_BRAKE``. On the pair
problem's domain, by uniform sampling (seeded), this prints for each candidate safe set the
share of the kernel's volume it holds, with its 95 % Wilson interval, and how many of its
samples lie outside the kernel (0 for a sound one):

- the certified barrier's ``{B >= 0}`` (``controllers/models/following_barrier.json``,
  re-proven on load);
- RSS's safe distance with its default parameters (1 s response at up to 3.5 m/s^2, then
  braking at 4), and with the highway shield's ego
  (:func:`shield.highway.monitor.highway_rss_parameters`: a response of one simulation step of
  ``highway-fast-v0``, 0.2 s, then braking at the safety brake); the front vehicle brakes at
  ``OTHER_BRAKE`` in both, and the gap kept is ``GAP_MIN``.

It draws a slice of the sets at a few speeds of the other (``--plot``).

    python benchmarks/following_kernel.py [--samples 1000000] [--seed 0] [--plot FILE]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from rich.console import Console
from rich.table import Table

from shield.highway.monitor import highway_rss_parameters
from verifiers.certify.check import check_certificate
from verifiers.certify.problems.coverage import coverage
from verifiers.certify.problems.following import (
    EGO_BRAKE,
    GAP_MIN,
    OTHER_BRAKE,
    following_pair,
    least_gap,
)
from verifiers.rss.distances import safe_distance_same_direction
from verifiers.rss.parameters import RSSParameters

CERTIFICATE = "controllers/models/following_barrier.json"
SIMULATION_STEP = 0.2  # s, highway-fast-v0's (5 Hz): the highway shield's response time


def in_kernel(x: np.ndarray) -> np.ndarray:
    """The states of the viability kernel."""
    return least_gap(x[:, 0], x[:, 1], x[:, 2], EGO_BRAKE, OTHER_BRAKE) >= GAP_MIN


def rss_safe_set(ego: RSSParameters) -> Callable[[np.ndarray], np.ndarray]:
    """The states whose gap is at least RSS's safe distance, for the ego's parameters."""
    front = RSSParameters(brake_max=OTHER_BRAKE)
    rear = replace(ego, min_longitudinal_distance=GAP_MIN)
    return lambda x: x[:, 0] >= safe_distance_same_direction(x[:, 2], x[:, 1], front, rear)


def candidates(certificate: str) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """Each compared safe set's membership, by name."""
    with open(certificate) as handle:
        checked = check_certificate(json.load(handle), following_pair(), require_invariant=True)
    barrier = checked.barrier
    return {
        "certified barrier {B >= 0}": lambda x: barrier(x) >= 0,
        "RSS, default parameters": rss_safe_set(RSSParameters()),
        "RSS, the highway shield's": rss_safe_set(
            highway_rss_parameters(SIMULATION_STEP, EGO_BRAKE)[0]
        ),
    }


def plot(sets: dict[str, Callable[[np.ndarray], np.ndarray]], path: str) -> None:
    """Slices ``gap x ego speed`` at three speeds of the other: each set's boundary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    domain = following_pair().domain
    gaps = np.linspace(domain.low[0], domain.high[0], 300)
    speeds = np.linspace(domain.low[1], domain.high[1], 200)
    grid_d, grid_v = np.meshgrid(gaps, speeds)
    figure, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    styles = ["tab:blue", "tab:orange", "tab:green"]
    for axis, other in zip(axes, (0.0, 15.0, 30.0), strict=True):
        points = np.stack([grid_d.ravel(), grid_v.ravel(), np.full(grid_d.size, other)], axis=1)
        axis.contourf(grid_d, grid_v, in_kernel(points).reshape(grid_d.shape), levels=[0.5, 1.5],
                      colors=["0.85"])  # fmt: skip
        for (name, member), colour in zip(sets.items(), styles, strict=True):
            inside = member(points).reshape(grid_d.shape).astype(float)
            axis.contour(grid_d, grid_v, inside, levels=[0.5], colors=[colour])
            axis.plot([], [], color=colour, label=name)
        axis.set_title(f"other at {other:g} m/s")
        axis.set_xlabel("gap d (m)")
    axes[0].set_ylabel("ego speed (m/s)")
    axes[0].fill([], [], color="0.85", label="viability kernel")
    axes[0].legend(loc="upper left", fontsize=8)
    figure.suptitle("The following pair: the kernel (grey) and each safe set's boundary")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main() -> None:
    """Measure and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--certificate", default=CERTIFICATE)
    parser.add_argument("--plot", default=None, help="write the slices to this PNG")
    args = parser.parse_args()
    console = Console()
    with console.status("re-proving the certificate..."):
        sets = candidates(args.certificate)
    domain = following_pair().domain
    table = Table(title=f"Shares of the following pair's viability kernel ({args.samples:,} "
                        f"uniform samples of the domain, seed {args.seed})")  # fmt: skip
    for column in ("safe set", "share of the kernel", "95 % interval", "samples outside it"):
        table.add_column(column, justify="left" if column == "safe set" else "right")
    for name, member in sets.items():
        measured = coverage(member, in_kernel, domain, args.samples, args.seed)
        low, high = measured.interval
        table.add_row(name, f"{measured.fraction:.1%}", f"{low:.1%} - {high:.1%}",
                      f"{measured.outside:,}")  # fmt: skip
    console.print(table)
    kernel = coverage(in_kernel, in_kernel, domain, args.samples, args.seed)
    (d_low, e_low, o_low), (d_high, e_high, o_high) = domain.low, domain.high
    console.print(f"the kernel holds {kernel.reference / args.samples:.1%} of the domain (gap "
                  f"{d_low:g}-{d_high:g} m, ego {e_low:g}-{e_high:g} m/s, other {o_low:g}-"
                  f"{o_high:g} m/s)")  # fmt: skip
    if args.plot:
        plot(sets, args.plot)
        console.print(f"slices written to {args.plot}")


if __name__ == "__main__":
    main()
