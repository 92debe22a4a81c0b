"""A campaign's table: one row per episode, the cell's parameters beside every episode metric.

:func:`cell_rows` is what a worker runs (in the process pool or as a Ray task): episodes of one
cell, each reduced to its row where it ran, so that only rows travel back. A row's columns, in
order, are :data:`COLUMNS`; every value but the :data:`MEASURED` ones (latencies, wall time) is
the same for a seed whichever backend, worker or worker count ran it.

Columns: ``cell`` (the cell's index), ``env`` (its label), ``env_id``, ``env_config`` (the
``gymnasium.make`` arguments as JSON), ``density`` (the environment's ``vehicles_density`` as it
ran, for highway-env; null elsewhere), ``policy``, ``shield`` (``none``, ``auto`` or a preset),
``preset`` (the preset the shield was built from, or that judged a ``none`` cell's actions),
``style``, ``first_seed``, ``episode`` (its index in the cell), ``seed``, ``outcome``, then the
episode metrics of :data:`shield.reports.metrics.EPISODE_METRICS` (units there), then
``latency_median_us`` and ``latency_p99_us`` (the shield's decision latency over the episode's
steps, µs) and ``episode_seconds`` (the episode's wall-clock time in its worker, s: what a
campaign costs).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from shield.evaluation.runner import episode_runner
from shield.reports.metrics import EPISODE_METRICS, episode_metrics

from .plan import Cell

MEASURED = ("latency_median_us", "latency_p99_us", "episode_seconds")  # so not reproducible
PARAMETERS = {
    "cell": "int",
    "env": "str",
    "env_id": "str",
    "env_config": "str",
    "density": "float",
    "policy": "str",
    "shield": "str",
    "preset": "str",
    "style": "str",
    "first_seed": "int",
    "episode": "int",
    "seed": "int",
    "outcome": "str",
}
METRIC_TYPES = {
    "length": "int",
    "collision": "bool",
    "ego_at_fault": "bool",
    "lane_changes": "int",
    "faults": "int",
    "success": "bool",
}  # every other metric is a float
COLUMNS: dict[str, str] = {
    **PARAMETERS,
    **{name: METRIC_TYPES.get(name, "float") for name in EPISODE_METRICS},
    **dict.fromkeys(MEASURED, "float"),
}


def cell_rows(cell: Cell, episodes: int, max_steps: int, indices: Sequence[int]) -> list[dict]:
    """The rows of episodes ``indices`` of ``cell`` (a campaign of ``episodes`` per cell and
    ``max_steps`` per episode), run in this process by its kept
    :func:`~shield.evaluation.runner.episode_runner`."""
    config = cell.eval_config(episodes, max_steps)
    runner = episode_runner(config, shielded=cell.run == "shielded")
    density = getattr(runner.env.unwrapped, "config", {}).get("vehicles_density")
    parameters = {
        "cell": cell.index,
        "env": cell.env,
        "env_id": cell.env_id,
        "env_config": json.dumps(cell.env_kwargs, sort_keys=True),
        "density": None if density is None else float(density),
        "policy": cell.policy,
        "shield": cell.shield,
        "preset": runner.preset_name(),
        "style": cell.style,
        "first_seed": cell.seed,
    }
    rows = []
    for index in indices:
        start = time.perf_counter()
        record = runner.run(cell.run, index)
        rows.append(episode_row(parameters, record, time.perf_counter() - start))
    return rows


def episode_row(parameters: dict[str, Any], record: dict, seconds_taken: float) -> dict:
    """The row of one episode record (:mod:`shield.evaluation.recorder`) of a cell with
    ``parameters``, which took ``seconds_taken`` of wall-clock time to run."""
    seconds = record["summary"].get("step_seconds")
    latencies = np.array(
        [v for v in record["columns"].get("latency_s", []) if v is not None], dtype=float
    )
    row = {
        **parameters,
        "episode": record["episode"],
        "seed": record["seed"],
        "outcome": str(record["summary"].get("outcome") or "unknown"),
        **episode_metrics(record, seconds),
        "latency_median_us": float(np.median(latencies) * 1e6) if latencies.size else None,
        "latency_p99_us": float(np.percentile(latencies, 99) * 1e6) if latencies.size else None,
        "episode_seconds": seconds_taken,
    }
    return {column: row.get(column) for column in COLUMNS}
