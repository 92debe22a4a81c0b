"""A campaign's summary: one row per cell, with 95 % confidence intervals.

Per cell: its parameters (``cell``, ``env``, ``density``, ``policy``, ``shield``, ``preset``,
``style``, ``first_seed``), ``episodes`` and ``steps`` finished, ``collisions`` and the
``collision_rate`` (a fraction of episodes) with its Wilson score interval
(``collision_low``, ``collision_high``); the same for ``ego_at_fault`` (over the episodes that
attribute it); ``mean_speed`` (m/s, the mean of the episodes' mean speeds) with its Student-t
interval (``speed_low``, ``speed_high``); ``mean_reward``, ``mean_length`` (steps),
``intervention_rate`` and ``time_in_sc`` (fractions of all the cell's steps), ``min_margin``
(the smallest executed margin), ``faults`` (steps), ``success_rate``; the criticality
measures of :mod:`shield.reports.metrics`: ``min_ttc`` and ``min_headway`` (s, the smallest),
``rss_dangerous_time`` (s, the mean over the episodes), ``max_required_deceleration`` (m/s²,
the largest); and
``latency_median_us``, the median over its episodes of each episode's median decision latency.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from verifiers.certify.problems.coverage import wilson_interval

CELL_PARAMETERS = ("cell", "env", "density", "policy", "shield", "preset", "style", "first_seed")
PARAMETER_TYPES = {"cell": "int", "first_seed": "int", "density": "float"}  # the rest: text
SUMMARY_COLUMNS: dict[str, str] = {
    **{name: PARAMETER_TYPES.get(name, "str") for name in CELL_PARAMETERS},
    "episodes": "int",
    "steps": "int",
    "collisions": "int",
    "collision_rate": "float",
    "collision_low": "float",
    "collision_high": "float",
    "ego_at_fault_rate": "float",
    "ego_at_fault_low": "float",
    "ego_at_fault_high": "float",
    "mean_speed": "float",
    "speed_low": "float",
    "speed_high": "float",
    "mean_reward": "float",
    "mean_length": "float",
    "intervention_rate": "float",
    "time_in_sc": "float",
    "min_margin": "float",
    "faults": "int",
    "success_rate": "float",
    "min_ttc": "float",
    "min_headway": "float",
    "rss_dangerous_time": "float",
    "max_required_deceleration": "float",
    "latency_median_us": "float",
}
CONFIDENCE = 0.95


def mean_interval(values: Sequence[float]) -> tuple[float | None, float | None, float | None]:
    """The mean of ``values`` and its :data:`CONFIDENCE` Student-t interval; the interval is
    None with fewer than two values, everything None with none."""
    data = np.asarray(values, dtype=float)
    if not data.size:
        return None, None, None
    mean = float(data.mean())
    if data.size < 2:
        return mean, None, None
    half = (
        stats.t.ppf(0.5 + CONFIDENCE / 2, data.size - 1) * data.std(ddof=1) / math.sqrt(data.size)
    )
    return mean, mean - float(half), mean + float(half)


def _rate(flags: Sequence[Any]) -> tuple[float | None, float | None, float | None]:
    known = [bool(f) for f in flags if f is not None]
    if not known:
        return None, None, None
    low, high = wilson_interval(sum(known), len(known))
    return sum(known) / len(known), low, high


def _present(rows: Sequence[Mapping[str, Any]], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r.get(key) is not None]


def summarize_cells(rows: Sequence[Mapping[str, Any]]) -> list[dict]:
    """One summary row per cell of ``rows`` (see the module docstring), in cell order."""
    by_cell: dict[int, list[Mapping[str, Any]]] = {}
    for row in rows:
        by_cell.setdefault(row["cell"], []).append(row)
    summary = []
    for cell in sorted(by_cell):
        group = by_cell[cell]
        steps = sum(r["length"] for r in group)

        def weighted(key: str, group=group, steps=steps) -> float | None:
            return sum(r[key] * r["length"] for r in group) / steps if steps else None

        collision, c_low, c_high = _rate([r["collision"] for r in group])
        fault, f_low, f_high = _rate([r["ego_at_fault"] for r in group])
        speed, s_low, s_high = mean_interval(_present(group, "mean_speed"))
        margins = _present(group, "min_margin")
        successes = _rate([r["success"] for r in group])[0]
        latencies = _present(group, "latency_median_us")
        summary.append(
            {
                **{name: group[0][name] for name in CELL_PARAMETERS},
                "episodes": len(group),
                "steps": steps,
                "collisions": sum(bool(r["collision"]) for r in group),
                "collision_rate": collision,
                "collision_low": c_low,
                "collision_high": c_high,
                "ego_at_fault_rate": fault,
                "ego_at_fault_low": f_low,
                "ego_at_fault_high": f_high,
                "mean_speed": speed,
                "speed_low": s_low,
                "speed_high": s_high,
                "mean_reward": mean_interval(_present(group, "reward"))[0],
                "mean_length": steps / len(group),
                "intervention_rate": weighted("intervention_rate"),
                "time_in_sc": weighted("time_in_sc"),
                "min_margin": min(margins) if margins else None,
                "faults": sum(r["faults"] for r in group),
                "success_rate": successes,
                "min_ttc": min(_present(group, "min_ttc"), default=None),
                "min_headway": min(_present(group, "min_headway"), default=None),
                "rss_dangerous_time": mean_interval(_present(group, "rss_dangerous_time"))[0],
                "max_required_deceleration": max(
                    _present(group, "max_required_deceleration"), default=None
                ),
                "latency_median_us": float(np.median(latencies)) if latencies else None,
            }
        )
    return summary
