"""The adaptive-cruise-control demo: the CBF-QP filter on Ames et al.'s ACC, raw and filtered."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.nominal import cruise_force
from shield.reports.plots import plot_run
from verifiers import FilterConfig, SafetyFilter
from verifiers.cbf.simulation import Trajectory, closed_loop
from verifiers.systems import ACCParameters, acc_barrier, acc_system


@dataclass(frozen=True)
class ACCDemo:
    """Both runs of the demo and the pieces that made them."""

    params: ACCParameters
    safety_filter: SafetyFilter
    filtered: Trajectory
    raw: Trajectory
    latencies_s: np.ndarray


def run_acc_demo(
    duration_s: float = 30.0,
    dt: float = 0.02,
    initial_speed: float = 20.0,
    initial_gap: float = 100.0,
    gamma: float = 0.5,
) -> ACCDemo:
    """Drive the cruise controller (24 m/s target) behind a 13.89 m/s lead, with and without the
    filter enforcing the 1.8 s headway ``h = z - 1.8 v >= 0``. Speeds m/s, gap m, time s."""
    params = ACCParameters()
    system = acc_system(params)
    safety_filter = SafetyFilter(
        system,
        [acc_barrier(system, params, gamma)],
        FilterConfig(
            n_inputs=1,
            weight=1.0 / params.mass**2,  # cost in (m/s^2)^2: force deviation over mass
            lower=-params.force_bound,
            upper=params.force_bound,
        ),
    )
    x0 = np.array([initial_speed, initial_gap])
    steps = round(duration_s / dt)

    def nominal(x: np.ndarray) -> np.ndarray:
        return cruise_force(x, params)

    filtered = closed_loop(system, x0, nominal, dt, steps, safety_filter, hold="continuous")
    raw = closed_loop(system, x0, nominal, dt, steps, monitor=safety_filter)
    latencies = np.array(
        [safety_filter.filter(x, nominal(x)).solve_time_s for x in filtered.states[:-1]]
    )
    return ACCDemo(params, safety_filter, filtered, raw, latencies)


def plot_acc_demo(demo: ACCDemo, path: str | Path) -> Path:
    """Save the demo's PNG: h(t) with and without the filter, wheel force u(t) beside u_nom(t)."""
    return plot_run(
        demo.filtered,
        path,
        demo.safety_filter.names,
        ["wheel force (N)"],
        title="ACC: headway barrier h = z - 1.8 v, and wheel force",
        raw=demo.raw,
    )


def summary_rows(demo: ACCDemo) -> list[tuple[str, str, str]]:
    """(metric, without filter, with filter) rows for the terminal table."""
    f, r = demo.filtered, demo.raw
    headway = demo.params.time_headway

    def first(run: Trajectory, bad: np.ndarray) -> str:
        index = np.flatnonzero(bad)
        return f"at {index[0] * (run.t[1] - run.t[0]):.2f} s" if index.size else "never"

    intervened = np.abs(f.applied - f.nominal)[:, 0] > 1e-9
    return [
        ("minimum h = z - 1.8 v (m)", f"{r.min_barrier:.3f}", f"{f.min_barrier:.3f}"),
        (
            f"headway below {headway} s",
            first(r, r.barrier_values[:, 0] < 0),
            first(f, f.barrier_values[:, 0] < 0),
        ),
        ("collision (gap z <= 0)", first(r, r.states[:, 1] <= 0), first(f, f.states[:, 1] <= 0)),
        ("minimum gap z (m)", f"{r.states[:, 1].min():.2f}", f"{f.states[:, 1].min():.2f}"),
        ("final speed (m/s)", f"{r.states[-1, 0]:.2f}", f"{f.states[-1, 0]:.2f}"),
        ("steps the filter changed u", "-", f"{intervened.sum()} / {len(intervened)}"),
        (
            "largest correction |u - u_nom| (N)",
            "-",
            f"{np.abs(f.applied - f.nominal).max():.1f}",
        ),
        ("solver status", "-", ", ".join(f"{s}: {n}" for s, n in _counts(f.status))),
        (
            "filter call latency median / p99 (us)",
            "-",
            f"{np.median(demo.latencies_s) * 1e6:.1f} / "
            f"{np.percentile(demo.latencies_s, 99) * 1e6:.1f}",
        ),
    ]


def _counts(values: np.ndarray) -> list[tuple[str, int]]:
    labels, counts = np.unique(values, return_counts=True)
    return list(zip(labels.tolist(), counts.tolist(), strict=True))
