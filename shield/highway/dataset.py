"""The highway transitions file: an ``.npz`` of numpy arrays (no pickled objects), one row per
transition (:mod:`~shield.highway.transitions`), written atomically and validated on loading.

Per-transition arrays (``n`` rows; dtype, shape):

============== ========= ========= ======================================================
key            dtype     shape     meaning
============== ========= ========= ======================================================
state          float64   (n, 25)   SBF-DRL's state before the step (m, m/s; see
                                   :func:`~shield.highway.transitions.sbf_state`)
next_state     float64   (n, 25)   the same after the step
scene          float64   (n, W)    the true flat scene before the step
                                   (:mod:`controllers.highway.scene`), padded with NaN
                                   rows to the file's widest (:func:`scene_of` unpads)
next_scene     float64   (n, W)    the same after the step
action         int64     (n,)      the meta-action index (DiscreteMetaAction)
policy         int64     (n,)      index into ``policies``
density        float64   (n,)      highway-env's ``vehicles_density``
episode        int64     (n,)      the episode's number in the file (0, 1, ...)
step           int64     (n,)      the step's number in its episode (0, 1, ...)
seed           int64     (n,)      the seed the episode's reset (and policy) took
reward         float64   (n,)      highway-env's reward for the step
terminated     bool      (n,)      the env ended the episode (highway-env: a crash)
truncated      bool      (n,)      the episode was cut (time limit or ``max_steps``)
collision      bool      (n,)      the ego crashed during the step
rss_dangerous  bool      (n,)      RSS-dangerous with some vehicle before the step
rss_margin     float64   (n,)      the least RSS situation margin then (m, > 0 safe)
============== ========= ========= ======================================================

and ``policies`` (``(P,)`` str: the policies' names) and ``config`` (a 0-d str: JSON of what
the collection was asked for). Readers use :func:`load_transitions` (``allow_pickle=False``).
The archive's entries carry a fixed timestamp, so the same arrays give the same file bytes.

The test sample ``tests/data/highway_transitions_sample.npz`` was made by::

    python examples/collect_highway_data.py --policies aggressive dqn --densities 1.5 \\
        --episodes 2 --max-steps 10 --seed 3 --out tests/data/highway_transitions_sample.npz
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controllers.highway.scene import HEADER, ROW
from shield.files import load_arrays, save_arrays

from .transitions import STATE_SIZE

COLUMNS: dict[str, tuple[np.dtype, tuple[int | None, ...]]] = {
    "state": (np.dtype(np.float64), (STATE_SIZE,)),
    "next_state": (np.dtype(np.float64), (STATE_SIZE,)),
    "scene": (np.dtype(np.float64), (None,)),
    "next_scene": (np.dtype(np.float64), (None,)),
    "action": (np.dtype(np.int64), ()),
    "policy": (np.dtype(np.int64), ()),
    "density": (np.dtype(np.float64), ()),
    "episode": (np.dtype(np.int64), ()),
    "step": (np.dtype(np.int64), ()),
    "seed": (np.dtype(np.int64), ()),
    "reward": (np.dtype(np.float64), ()),
    "terminated": (np.dtype(np.bool_), ()),
    "truncated": (np.dtype(np.bool_), ()),
    "collision": (np.dtype(np.bool_), ()),
    "rss_dangerous": (np.dtype(np.bool_), ()),
    "rss_margin": (np.dtype(np.float64), ()),
}
"""Per-transition keys: dtype and the shape after the row axis (None: the scene width W)."""
KEYS = (*COLUMNS, "policies", "config")


def transition_arrays(
    records: Sequence[Mapping[str, Any]], policies: Sequence[str], config: Mapping[str, Any]
) -> dict[str, np.ndarray]:
    """The file's arrays from transition records (each with every key of :data:`COLUMNS`),
    scenes padded with NaN rows to the widest, checked as :func:`load_transitions` checks."""
    width = max((len(r[k]) for r in records for k in ("scene", "next_scene")), default=HEADER + ROW)
    arrays = {}
    for key, (dtype, shape) in COLUMNS.items():
        if shape == (None,):
            column = np.full((len(records), width), np.nan)
            for row, record in zip(column, records, strict=True):
                row[: len(record[key])] = record[key]
        else:
            column = np.array([r[key] for r in records], dtype=dtype).reshape(-1, *shape)
        arrays[key] = column
    arrays["policies"] = np.array(list(policies), dtype=str)
    arrays["config"] = np.array(json.dumps(dict(config), sort_keys=True))
    check_transitions(arrays)
    return arrays


def scene_of(padded: np.ndarray) -> np.ndarray:
    """One row of ``scene`` or ``next_scene`` as the flat scene it was (its NaN rows cut)."""
    padded = np.asarray(padded, dtype=float)
    return padded[~np.isnan(padded)]


def save_transitions(path: str | Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """Check ``arrays`` and write them to ``path`` as a compressed ``.npz``, atomically
    (:func:`shield.files.save_arrays`); returns the path."""
    check_transitions(arrays)
    return save_arrays(path, {key: arrays[key] for key in KEYS})


def load_transitions(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a transitions file, checked.

    Raises:
        ValueError: the file is no ``.npz`` of plain arrays, or a key is missing or unexpected,
            or an array has the wrong dtype or shape (the message names the file and the key).
        FileNotFoundError: there is no file at ``path``.
    """
    try:
        arrays = load_arrays(path)
        check_transitions(arrays)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return arrays


def check_transitions(arrays: Mapping[str, np.ndarray]) -> None:
    """Raise ``ValueError`` naming the first key whose array does not fit the layout of the
    module docstring (missing or unexpected keys, dtypes, shapes, policy indices, the scenes'
    widths and padding)."""
    missing = [key for key in KEYS if key not in arrays]
    unexpected = sorted(set(arrays) - set(KEYS))
    if missing:
        raise ValueError(f"missing keys {missing}")
    if unexpected:
        raise ValueError(f"unexpected keys {unexpected}")
    count = np.shape(arrays["state"])[:1]  # (n,), or () for an array with no rows
    for key, (dtype, shape) in COLUMNS.items():
        array = np.asarray(arrays[key])
        if array.dtype != dtype:
            raise ValueError(f"{key!r} has dtype {array.dtype}, expected {dtype}")
        width = array.shape[1] if shape == (None,) and array.ndim == 2 else None
        wanted = (*count, *(width if n is None else n for n in shape))
        if array.shape != wanted:
            raise ValueError(f"{key!r} has shape {array.shape}, expected {wanted}")
        if width is not None:
            _check_scenes(key, array)
    if np.shape(arrays["scene"]) != np.shape(arrays["next_scene"]):
        raise ValueError("'scene' and 'next_scene' are padded to different widths")
    for key, ndim in (("policies", 1), ("config", 0)):
        array = np.asarray(arrays[key])
        if array.dtype.kind != "U" or array.ndim != ndim:
            raise ValueError(
                f"{key!r} must be a {ndim}-d str array, got {array.dtype} {array.shape}"
            )
    policy = np.asarray(arrays["policy"])
    if policy.size and not (policy.min() >= 0 and policy.max() < len(arrays["policies"])):
        raise ValueError(f"'policy' holds indices outside the {len(arrays['policies'])} policies")


def _check_scenes(key: str, array: np.ndarray) -> None:
    """The scenes' width fits the layout, and NaN fills whole rows after the ego's only."""
    width = array.shape[1]
    if width < HEADER + ROW or (width - HEADER) % ROW:
        raise ValueError(f"{key!r} has width {width}, not {HEADER} + {ROW} * (1 + N)")
    rows = np.isnan(array[:, HEADER:]).reshape(len(array), -1, ROW)
    padded = rows.all(axis=2)
    whole = (padded | ~rows.any(axis=2)).all()
    trailing = (np.diff(padded.astype(int), axis=1) >= 0).all()
    if np.isnan(array[:, : HEADER + ROW]).any() or not (whole and trailing):
        raise ValueError(f"{key!r} holds NaN other than whole padding rows after the ego's")
