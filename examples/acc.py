"""Adaptive cruise control through the CBF-QP filter; saves a PNG of h(t) and u(t) beside u_nom(t).

python examples/acc.py [--out acc.png] [--duration 30]
"""

from __future__ import annotations

import argparse

from shield.cli.acc_demo import plot_acc_demo, run_acc_demo


def main() -> None:
    """Run the filtered and raw ACC loops and plot them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="acc.png", help="PNG to write (acc.png)")
    parser.add_argument("--duration", type=float, default=30.0, help="simulated seconds (30)")
    args = parser.parse_args()
    demo = run_acc_demo(duration_s=args.duration)
    print(f"minimum h with the filter: {demo.filtered.min_barrier:.4f} m")
    print(f"minimum h without it:      {demo.raw.min_barrier:.4f} m")
    path = plot_acc_demo(demo, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
