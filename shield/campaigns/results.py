"""A campaign's folder: the plan, the episode log, and the tables written from it.

- ``campaign.json``: the campaign as planned (every cell); a resumed campaign must be the same.
- ``episodes.jsonl``: one row per finished episode (:mod:`~shield.campaigns.rows`), appended,
  flushed and fsynced as it arrives; a kill loses no finished episode, and a last line cut
  short by it is dropped on resume.
- ``episodes.parquet`` and ``episodes.csv``: the rows in grid order (cell, then episode), each
  episode once; ``summary.csv`` and ``summary.json``: one row per cell
  (:mod:`~shield.campaigns.summary`); ``report.md`` and ``report.html``
  (:mod:`~shield.campaigns.report`). All are written atomically from the log, so they are the
  same for a resumed campaign as for an uninterrupted one, but for the measured columns (the
  latencies and the episodes' wall time).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from shield.evaluation.recorder import read_run_log
from shield.files import atomic_write

from .rows import COLUMNS

PLAN = "campaign.json"
LOG = "episodes.jsonl"
TABLES = ("episodes.parquet", "episodes.csv", "summary.csv", "summary.json")
REPORTS = ("report.md", "report.html")
FILES = (PLAN, LOG, *TABLES, *REPORTS)
ARROW_TYPES = {"int": "int64", "float": "float64", "str": "string", "bool": "bool_"}


def plan_differences(stored: Mapping[str, Any], written: Mapping[str, Any]) -> list[str]:
    """What differs between a folder's ``campaign.json`` and this campaign (at most five cells
    named), for the message of a refused resume."""
    if not stored:
        return [f"no {PLAN} there"]
    there, here = stored.get("campaign", {}), written["campaign"]
    lines = [
        f"{key} {there.get(key)!r} there, {here.get(key)!r} here"
        for key in ("name", "episodes", "max_steps")
        if there.get(key) != here.get(key)
    ]
    cells_there, cells_here = there.get("cells", []), here["cells"]
    if len(cells_there) != len(cells_here):
        lines.append(f"{len(cells_there)} cells there, {len(cells_here)} here")
    changed = [i for i, (a, b) in enumerate(zip(cells_there, cells_here, strict=False)) if a != b]
    lines += [f"cell {i} {cells_there[i]} there, {cells_here[i]} here" for i in changed[:5]]
    return lines


def finished_rows(out: Path, cells: int, episodes: int) -> tuple[list[dict], int | None]:
    """The rows already in the folder's log (a resumed campaign): each ``(cell, episode)`` of
    the grid once, the first logged; and the number of a last line cut short by a kill."""
    path = out / LOG
    if not path.exists():
        return [], None
    log = read_run_log(path)
    rows: dict[tuple[int, int], dict] = {}
    for number, row in enumerate(log.episodes, start=1):
        if not isinstance(row, dict) or set(row) != set(COLUMNS):
            raise ValueError(f"{path}: line {number} is not a row of shield campaign")
        key = (row["cell"], row["episode"])
        if all(isinstance(k, int) for k in key) and 0 <= key[0] < cells and 0 <= key[1] < episodes:
            rows.setdefault(key, row)
    return [rows[key] for key in sorted(rows)], log.cut_line


def write_episode_tables(out: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """``episodes.parquet`` and ``episodes.csv`` of ``rows`` (already in grid order)."""
    atomic_write(out / "episodes.parquet", parquet_bytes(rows, COLUMNS))
    atomic_write(out / "episodes.csv", csv_text(rows, list(COLUMNS)))


def parquet_bytes(rows: Sequence[Mapping[str, Any]], columns: Mapping[str, str]) -> bytes:
    """``rows`` as a Parquet file, one typed column per entry of ``columns`` (name -> ``int``,
    ``float``, ``str`` or ``bool``; nulls where a row has None)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema([(name, getattr(pa, ARROW_TYPES[kind])()) for name, kind in columns.items()])
    table = pa.Table.from_pylist([dict(row) for row in rows], schema=schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def csv_text(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """``rows`` as CSV with a header; None is an empty field, booleans ``true``/``false``, floats
    in full precision (``repr``)."""

    def field(value: Any) -> Any:
        if value is None:
            return ""
        if isinstance(value, bool):
            return "true" if value else "false"
        return repr(value) if isinstance(value, float) else value

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([field(row.get(column)) for column in columns])
    return buffer.getvalue()
