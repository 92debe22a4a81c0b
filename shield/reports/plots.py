"""Plots of closed-loop runs: barrier values h(t), and applied input u(t) beside u_nom(t)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from shield.files import atomic_write, figure_png
from verifiers.cbf.simulation import Trajectory


def plot_run(
    run: Trajectory,
    path: str | Path,
    barrier_names: Sequence[str],
    input_names: Sequence[str],
    title: str = "",
    raw: Trajectory | None = None,
) -> Path:
    """Save a PNG with h(t) per barrier (top) and u(t) beside u_nom(t) per input (below).

    ``raw``, when given, is the unfiltered run from the same start, drawn dashed in the top
    panel. The file is written atomically (a temporary file renamed into place).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = run.applied.shape[1]
    fig, axes = plt.subplots(1 + m, 1, figsize=(8, 2.6 * (1 + m)), sharex=True)
    t_states = np.arange(run.states.shape[0]) * (run.t[1] - run.t[0] if len(run.t) > 1 else 1.0)
    ax = axes[0]
    for i, name in enumerate(barrier_names):
        ax.plot(t_states, run.barrier_values[:, i], label=f"{name} (filtered)")
        if raw is not None:
            ax.plot(t_states, raw.barrier_values[:, i], "--", label=f"{name} (no filter)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("h(x)  (>= 0 safe)")
    ax.legend(loc="best", fontsize=8)
    intervened = np.abs(run.applied - run.nominal).max(axis=1) > 1e-9
    for j in range(m):
        ax = axes[1 + j]
        ax.plot(run.t, run.nominal[:, j], color="tab:gray", label=f"{input_names[j]} nominal")
        ax.plot(run.t, run.applied[:, j], color="tab:blue", label=f"{input_names[j]} applied")
        if intervened.any():
            low, high = ax.get_ylim()
            ax.fill_between(
                run.t,
                low,
                high,
                where=intervened,
                color="tab:orange",
                alpha=0.15,
                label="filter intervened",
            )
            ax.set_ylim(low, high)
        ax.set_ylabel(input_names[j])
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return atomic_write(path, figure_png(fig))
