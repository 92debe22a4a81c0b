"""The run log: one JSON line per episode, appended and flushed (and fsynced) as each one ends.

A run killed part-way keeps every finished episode: the file only ever grows by whole lines;
:func:`read_run_log` leaves out a final line cut short by the kill and says which line it was,
and a recorder opened on such a file (a resumed run) cuts that line off before appending. Per-step
values are stored as columns (one list per key), margins as one column per constraint; NaN and
inf become ``null``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shield.runtime.decision import Decision, JointDecision


def json_safe(value: Any) -> Any:
    """JSON-safe: numpy to Python, non-finite floats to None."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


class EpisodeLog:
    """One episode's record, built in memory: ``step()`` once per environment step, then
    ``finish()`` returns the record that :class:`EpisodeRecorder` writes as one line."""

    def __init__(self, episode: int, seed: int | None = None, **info: Any) -> None:
        self.record: dict[str, Any] = {
            "episode": episode,
            "seed": seed,
            "info": json_safe(info),
            "columns": {},
            "steps": 0,
        }

    def step(
        self, decision: Decision | JointDecision | Mapping[str, Any] | None = None, **values: Any
    ) -> None:
        """Record one step: the shield's decision (if any) and further values (reward, speed...)."""
        record = dict(decision.as_dict() if hasattr(decision, "as_dict") else decision or {})
        record.update(values)
        columns = self.record["columns"]
        steps = self.record["steps"]
        for key, value in record.items():
            if key in ("margins", "executed_margins") and isinstance(value, Mapping):
                for name, margin in value.items():
                    columns.setdefault(f"{key}.{name}", [None] * steps).append(json_safe(margin))
            else:
                columns.setdefault(key, [None] * steps).append(json_safe(value))
        self.record["steps"] = steps + 1
        for column in columns.values():  # keys missing at this step
            if len(column) < steps + 1:
                column.append(None)

    def finish(self, **summary: Any) -> dict[str, Any]:
        """The episode's record, with ``summary`` (outcome values) added."""
        return {**self.record, "summary": json_safe(summary)}


class EpisodeRecorder:
    """Appends one JSON line per finished episode to ``path`` (a ``.jsonl`` file).

    Use ``begin()``, then ``step()`` once per environment step, then ``end()``; or ``write()``
    a record built elsewhere (an :class:`EpisodeLog` from a worker process). As a context
    manager it closes the file. An episode that never reaches ``end()`` is not written.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("a", encoding="utf-8")
        _cut_partial_line(self._file)
        self._episode: EpisodeLog | None = None

    def begin(self, episode: int, seed: int | None = None, **info: Any) -> None:
        """Start episode number ``episode`` (its seed and any other information kept with it)."""
        self._episode = EpisodeLog(episode, seed, **info)

    def step(
        self, decision: Decision | JointDecision | Mapping[str, Any] | None = None, **values: Any
    ) -> None:
        """Record one step (see :meth:`EpisodeLog.step`)."""
        if self._episode is None:
            raise RuntimeError("call begin() before step()")
        self._episode.step(decision, **values)

    def end(self, **summary: Any) -> dict[str, Any]:
        """Finish the episode: write its line, flush it to disk, and return the record."""
        if self._episode is None:
            raise RuntimeError("call begin() before end()")
        record = self._episode.finish(**summary)
        self.write(record)
        self._episode = None
        return record

    def write(self, record: Mapping[str, Any]) -> None:
        """Append one finished episode's record as a line, flushed and fsynced."""
        self._file.write(json.dumps(json_safe(record), allow_nan=False) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file (an unfinished episode is dropped)."""
        self._file.close()

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _cut_partial_line(file) -> None:
    """Truncate a log opened for appending to its last whole line (a kill can leave a part)."""
    if file.seek(0, os.SEEK_END) == 0:
        return
    data = Path(file.name).read_bytes()
    if not data.endswith(b"\n"):
        file.truncate(data.rfind(b"\n") + 1)  # 0 when no line is whole
        file.seek(0, os.SEEK_END)


@dataclass(frozen=True)
class RunLog:
    """A run log as read.

    Attributes:
        episodes: the finished episodes' records, in file order.
        cut_line: the number (from 1) of a last line cut short by a kill, left out; None when
            the file ends with a whole record.
    """

    episodes: list[dict[str, Any]]
    cut_line: int | None


def read_run_log(path: str | Path) -> RunLog:
    """The finished episodes of a run log, and the last line cut short by a kill, if any.

    Raises:
        ValueError: naming the file, when it is not text (a binary file) or a line other than
            the last is not valid JSON (the file was damaged, or is not a run log).
    """
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{path} is not a run log of shield eval: byte {exc.start} is not text (UTF-8)"
        ) from exc
    lines = text.splitlines()
    episodes = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            episodes.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if number == len(lines):
                return RunLog(episodes, number)  # the write the run was killed in
            raise ValueError(f"{path}: line {number} is not valid JSON: {exc}") from exc
    return RunLog(episodes, None)


def read_episodes(path: str | Path) -> list[dict[str, Any]]:
    """Every finished episode in a run log; a last line cut short by a kill is left out
    (:func:`read_run_log` says which). Raises ``ValueError`` as :func:`read_run_log` does."""
    return read_run_log(path).episodes
