"""The run folder: the files an evaluation writes, and what a new run may do with a folder that
holds a previous run's.

A run folder holds ``config.json`` (the configuration), one log per run (``raw.jsonl``,
``shielded.jsonl``) and the reports (``report.json``, ``report.md``, ``report.html``). A folder
holding any of them is refused unless the new run resumes it (the same configuration: the
finished episodes are kept and skipped) or overwrites it (every one of those files is removed
first), so that no report ever mixes two runs. Other files in the folder are left alone.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from .recorder import read_episodes

RUNS = ("raw", "shielded")
CONFIG = "config.json"
REPORTS = ("report.json", "report.md", "report.html")
Reuse = Literal["refuse", "resume", "overwrite"]
REUSES = ("refuse", "resume", "overwrite")


def log_path(out: Path, run: str) -> Path:
    """The JSONL log of ``run`` in the folder ``out``."""
    return out / f"{run}.jsonl"


def previous_run(out: Path) -> list[Path]:
    """The files of a previous run in ``out`` (configuration, logs, reports) that exist."""
    names = (CONFIG, *(log_path(out, run).name for run in RUNS), *REPORTS)
    return [out / name for name in names if (out / name).exists()]


def read_config(out: Path, name: str = CONFIG) -> dict:
    """The configuration file ``name`` of the folder (``{}`` when there is none).

    Raises:
        ValueError: naming the file, when it is not a JSON object (a foreign or damaged file).
    """
    path = out / name
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not the JSON configuration shield eval writes: {exc}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("config", {}), dict):
        raise ValueError(f"{path} is not the configuration shield eval writes (not an object)")
    return data


Differences = Callable[[Mapping[str, Any], Mapping[str, Any]], list[str]]


def prepare(
    out: Path,
    written: Mapping[str, Any],
    reuse: Reuse,
    files: Sequence[str] | None = None,
    config: str = CONFIG,
    differences: Differences | None = None,
) -> list[Path]:
    """Check that ``out`` can take the run described by ``written`` (the content of its
    configuration file ``config``): create it, check that it can be written into, and check a
    previous run there against ``reuse`` (``refuse``, ``resume`` or ``overwrite``). Returns the
    previous run's files that ``overwrite`` removes (:func:`remove`, once the new run is known
    to start), else ``[]``.

    ``files``: the names of a run's files (default: an evaluation's, :func:`previous_run`);
    ``differences(stored, written)``: what differs between the stored configuration and this
    one, as ``key: there -> here`` lines (default: an evaluation's ``config`` and runs).

    Raises:
        ValueError: ``out`` is a file or cannot be written into; it holds a previous run and
            ``reuse`` is ``refuse``; or ``reuse`` is ``resume`` and its configuration differs.
    """
    if reuse not in REUSES:
        raise ValueError(f"reuse must be one of {REUSES}, got {reuse!r}")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder; give a folder's path")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write into --out {out}: {exc.strerror or exc}") from exc
    if files is None:
        previous = previous_run(out)
    else:
        previous = [out / name for name in files if (out / name).exists()]
    if not previous:
        return []
    if reuse == "refuse":
        raise ValueError(
            f"--out {out} holds a previous run ({', '.join(p.name for p in previous)}); pass "
            "--resume to continue it, --overwrite to replace it, or choose another --out"
        )
    if reuse == "overwrite":
        return previous
    differ = (differences or _differences)(
        read_config(out, config), json.loads(json.dumps(dict(written)))
    )
    if differ:
        raise ValueError(
            f"cannot resume {out}: its run had another configuration ({'; '.join(differ)}); "
            "pass --overwrite to replace it, or choose another --out"
        )
    return []


def remove(paths: Sequence[Path]) -> None:
    """Remove a previous run's files (those :func:`prepare` returned for ``overwrite``)."""
    for path in paths:
        path.unlink(missing_ok=True)


def _differences(stored: Mapping[str, Any], written: Mapping[str, Any]) -> list[str]:
    """``key: there -> here`` for each configuration entry (and the runs) that differ."""
    if not stored:
        return ["no config.json there"]
    there, here = dict(stored.get("config", {})), dict(written["config"])
    there["runs"], here["runs"] = stored.get("runs"), written["runs"]
    return [
        f"{key} {there.get(key)!r} there, {here.get(key)!r} here"
        for key in sorted(there.keys() | here.keys())
        if there.get(key) != here.get(key)
    ]


def finished(out: Path, runs: Sequence[str], episodes: int) -> dict[str, list[dict]]:
    """The records of the episodes already finished in ``out``, by run (for a resumed run):
    each episode index below ``episodes`` once, in order."""
    records: dict[str, list[dict]] = {}
    for run in runs:
        path = log_path(out, run)
        by_index = {}
        for record in read_episodes(path) if path.exists() else []:
            index = record.get("episode") if isinstance(record, dict) else None
            if isinstance(index, int) and 0 <= index < episodes:
                by_index.setdefault(index, record)
        records[run] = [by_index[i] for i in sorted(by_index)]
    return records
