"""A dynamic unicycle drives to a goal past circular obstacles; high-order CBFs keep it clear.

Saves a PNG of every obstacle's h(t), and of u(t) beside u_nom(t).

    python examples/unicycle.py [--out unicycle.png]
"""

from __future__ import annotations

import argparse

import numpy as np

from controllers.nominal import unicycle_go_to
from shield.reports.plots import plot_run
from verifiers import FilterConfig, SafetyFilter
from verifiers.cbf.simulation import closed_loop
from verifiers.systems import CircularObstacle, obstacle_barriers, unicycle_system


def main() -> None:
    """Run the filtered and raw unicycle loops and plot them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="unicycle.png", help="PNG to write (unicycle.png)")
    parser.add_argument("--duration", type=float, default=12.0, help="simulated seconds (12)")
    args = parser.parse_args()

    system = unicycle_system()
    obstacles = [
        CircularObstacle(2.0, 0.1, 0.6),
        CircularObstacle(4.0, -0.5, 0.5),
        CircularObstacle(3.2, 1.0, 0.4),
    ]
    safety_filter = SafetyFilter(
        system,
        obstacle_barriers(system, obstacles, class_k=(2.0, 2.0)),
        # Weighting acceleration changes 10x more than turn-rate changes makes the filter steer
        # around an obstacle rather than brake to a stop in front of it (the CBF-QP deadlock).
        FilterConfig(n_inputs=2, weight=[10.0, 1.0], lower=[-2.0, -3.0], upper=[2.0, 3.0]),
    )
    goal = np.array([6.0, 0.0])
    x0 = np.array([-0.5, 0.0, 0.0, 0.5])  # px, py (m), heading (rad), speed (m/s)
    dt = 0.02
    steps = int(args.duration / dt)

    def nominal(x: np.ndarray) -> np.ndarray:
        return unicycle_go_to(x, goal, cruise_speed=1.5)

    filtered = closed_loop(system, x0, nominal, dt, steps, safety_filter, hold="continuous")
    raw = closed_loop(system, x0, nominal, dt, steps, monitor=safety_filter)
    print(f"minimum h with the filter: {filtered.min_barrier:.4f} m^2")
    print(f"minimum h without it:      {raw.min_barrier:.4f} m^2")
    print(f"distance to the goal at the end: {np.hypot(*(filtered.states[-1, :2] - goal)):.3f} m")
    path = plot_run(
        filtered,
        args.out,
        safety_filter.names,
        ["acceleration (m/s^2)", "turn rate (rad/s)"],
        title="Unicycle: obstacle barriers (HOCBF) and inputs",
        raw=raw,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
