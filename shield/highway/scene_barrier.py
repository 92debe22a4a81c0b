"""The learned scene barrier ``B`` over SBF-DRL's 25-number state, evaluated in numpy, and its
file (``controllers/models/scene_barrier.npz``), checked on loading.

``B`` is the least of one learned pair term over the vehicles of the state, capped from above:
``B(x) = min(cap, min_i phi(f_i(x)))``, ``i`` over the present vehicles (rows 1 to 4), and
``B = cap`` with none. ``phi`` is a tanh MLP (no torch needed to evaluate it), the same for
every vehicle, of the pair's :data:`PAIR_FEATURES` (:func:`pair_features`: the ego's velocity,
the vehicle's position and velocity relative to it, and its box gaps). The scene decomposes
into ego-vehicle pairs as RSS's situation does (a scene is RSS-safe when every pair is), so
``B`` is unchanged by the order of the rows, and a vehicle more can only lower it.

``B >= 0`` is the learned safe set, ``B < 0`` the unsafe side, in barrier units (the training
margin ``epsilon`` is 1 unit, and the cap is ``epsilon``). The cap changes no sign, so not the
set; it makes the discrete-time decrease condition ``B(x+) >= (1 - gamma) B(x)`` speak of the
approach to the boundary only: without it, a step from deep inside the safe set (``B = 2.4``,
say) to well inside it (``B = 0.9``) would break the condition though nothing came near
``B = 0``. The pair features are normalised by the mean and scale stored in the file.

The file is an ``.npz`` of float64 arrays, read with ``allow_pickle=False``: ``mean`` and
``scale`` ``(9,)`` (of the pair features), ``cap`` (0-d, ``> 0``, ``inf`` for none), then
``weight_0, bias_0, ..., weight_{L-1}, bias_{L-1}`` (``weight_i`` ``(n_i, n_{i+1})``,
``n_0 = 9``, ``n_L = 1``: ``phi``), and ``record`` (a 0-d str: the JSON validation
record of :mod:`~shield.highway.scene_validation`, with the training configuration). The
barrier is **validated** by sampling and adversarial search, never proven: sound methods do not
reach 25 dimensions.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shield.files import load_arrays, save_arrays

from .transitions import STATE_FEATURES, STATE_VEHICLES

MODEL = Path(__file__).resolve().parents[2] / "controllers/models/scene_barrier.npz"
MAX_BYTES = 2 * 1024 * 1024  # the shipped file stays under 2 MB
STATUSES = ("validated", "not validated")
RECORD_KEYS = ("status", "delta", "conditions", "seeds", "data", "epsilon", "gamma", "training")


PAIR_FEATURES = ("ego_vx", "ego_vy", "x", "y", "vx", "vy", "gap_x", "gap_y", "separation")
"""What ``phi`` reads of one ego-vehicle pair (m, m/s; the state's frame and signs,
:mod:`~shield.highway.transitions`): the ego's ``vx, vy``; the vehicle's ``x, y, vx, vy``
relative to the ego; its box gaps along and across the lane, ``|x| - 5`` and ``|y| - 2`` (the
overlap box :data:`OVERLAP`; < 0 where the centres are within it
along, across); and the boxes' ``separation``, the larger of the two (< 0 exactly when the
boxes overlap)."""
OVERLAP = (5.0, 2.0)  # m: highway-env's vehicles are 5 m long and 2 m wide


def pair_features(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(features, present)`` of ``(N, 25)`` states (or one ``(25,)``): ``(N, 4, 9)``, the
    :data:`PAIR_FEATURES` of the ego with each of rows 1 to 4, and ``(N, 4)`` bool, whether
    that row's vehicle is present (presence ``>= 0.5``); an absent row's features are
    computed from its zeros and never used."""
    rows = np.asarray(states, dtype=float).reshape(-1, STATE_VEHICLES, len(STATE_FEATURES))
    ego, others = rows[:, 0], rows[:, 1:]
    features = np.empty((len(rows), STATE_VEHICLES - 1, len(PAIR_FEATURES)))
    features[:, :, 0:2] = ego[:, None, 3:5]
    features[:, :, 2:6] = others[:, :, 1:5]
    features[:, :, 6] = np.abs(others[:, :, 1]) - OVERLAP[0]
    features[:, :, 7] = np.abs(others[:, :, 2]) - OVERLAP[1]
    features[:, :, 8] = np.maximum(features[:, :, 6], features[:, :, 7])
    return features, others[:, :, 0] >= 0.5


class SceneBarrier:
    """The scene barrier as numpy arrays: ``B(states)`` for ``(N, 25)`` states, ``(N,)`` values
    (barrier units, ``>= 0`` the learned safe set; module docstring).

    Args:
        mean, scale: ``(9,)`` normalisation of the pair features (``scale > 0``).
        layers: ``phi``'s ``[(weight, bias), ...]``, tanh between them, linear output of
            width 1.
        record: the validation record (JSON-ready dict, :mod:`~shield.highway.scene_validation`).
        cap: the cap (barrier units, ``> 0``; ``inf``: none).
    """

    def __init__(
        self,
        mean: np.ndarray,
        scale: np.ndarray,
        layers: Sequence[tuple[np.ndarray, np.ndarray]],
        record: dict[str, Any],
        cap: float = np.inf,
    ) -> None:
        if not float(cap) > 0:  # NaN too
            raise ValueError(f"the cap must be > 0 (inf for none), got {cap}")
        self.cap = float(cap)
        self.mean = np.asarray(mean, dtype=float)
        self.scale = np.asarray(scale, dtype=float)
        self.layers = [(np.asarray(w, dtype=float), np.asarray(b, dtype=float)) for w, b in layers]
        self.record = record
        _check_network(self.mean, self.scale, self.layers)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """``B`` of ``(N, 25)`` states (or one ``(25,)``): ``(N,)``; one matmul per layer."""
        return np.minimum(self.uncapped(states), self.cap)

    def uncapped(self, states: np.ndarray) -> np.ndarray:
        """The least pair term before the cap, ``(N,)`` (``inf`` with no vehicle): of the same
        sign as ``B``, and not flat where ``B`` is (an adversarial search climbs it)."""
        values, present = self.pair_values(states)
        return np.where(present, values, np.inf).min(axis=1)

    def pair_values(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(values, present)``: ``phi`` of each ego-vehicle pair, ``(N, 4)`` (barrier units;
        an absent row's value means nothing), and which rows are present (:func:`pair_features`);
        one matmul per layer for all pairs."""
        features, present = pair_features(states)
        z = (features - self.mean) / self.scale
        for w, b in self.layers[:-1]:
            z = np.tanh(z @ w + b)
        w, b = self.layers[-1]
        return (z @ w + b)[..., 0], present

    @property
    def status(self) -> str:
        """``validated`` or ``not validated`` (the record's verdict; never more than that)."""
        return self.record["status"]

    def arrays(self) -> dict[str, np.ndarray]:
        """The file's arrays (module docstring)."""
        arrays = {"mean": self.mean, "scale": self.scale, "cap": np.array(self.cap)}
        for i, (w, b) in enumerate(self.layers):
            arrays[f"weight_{i}"], arrays[f"bias_{i}"] = w, b
        arrays["record"] = np.array(json.dumps(self.record, sort_keys=True))
        return arrays


def save_scene_barrier(path: str | Path, barrier: SceneBarrier) -> Path:
    """Write ``barrier`` to ``path`` as a compressed ``.npz`` without pickles, atomically
    (:func:`shield.files.save_arrays`); ``ValueError`` when it would exceed :data:`MAX_BYTES`.
    Returns the path."""
    try:
        return save_arrays(path, barrier.arrays(), MAX_BYTES)
    except ValueError as exc:
        raise ValueError(f"the scene barrier is too large ({exc}): use fewer or narrower "
                         "hidden layers") from None  # fmt: skip


def load_scene_barrier(path: str | Path = MODEL) -> SceneBarrier:
    """The scene barrier of the file at ``path``, checked: plain float64 arrays of the layout
    of the module docstring, finite, ``scale > 0``, and a record with :data:`RECORD_KEYS` whose
    status is one of :data:`STATUSES`.

    Raises:
        ValueError: naming the file and what is wrong with it (a pickle, a missing or
            unexpected array, a shape, a NaN, the record).
        FileNotFoundError: there is no file at ``path``.
    """
    try:
        arrays = load_arrays(path, MAX_BYTES)
    except ValueError as exc:
        raise ValueError(
            f"{path}: not a scene barrier .npz of plain arrays ({exc}); make it with "
            "examples/train_scene_barrier.py"
        ) from None
    try:
        return _from_arrays(arrays)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _from_arrays(arrays: dict[str, np.ndarray]) -> SceneBarrier:
    """The barrier of a file's arrays; ``ValueError`` saying which array does not fit."""
    count = sum(1 for key in arrays if key.startswith("weight_"))
    expected = {"mean", "scale", "cap", "record", *(f"{k}_{i}" for i in range(count)
                                             for k in ("weight", "bias"))}  # fmt: skip
    if set(arrays) != expected or count < 1:
        raise ValueError(
            f"arrays {sorted(arrays)}, expected mean, scale, cap, record and weight_i/bias_i "
            "pairs numbered from 0"
        )
    for key, array in arrays.items():
        if key != "record" and array.dtype != np.float64:
            raise ValueError(f"{key!r} has dtype {array.dtype}, expected float64")
    record_array = arrays["record"]
    if record_array.dtype.kind != "U" or record_array.ndim != 0:
        raise ValueError("'record' must be a 0-d str array (the JSON validation record)")
    try:
        record = json.loads(str(record_array))
    except json.JSONDecodeError as exc:
        raise ValueError(f"'record' is not JSON ({exc})") from None
    if not isinstance(record, dict) or any(key not in record for key in RECORD_KEYS):
        raise ValueError(f"'record' must be a JSON object with the keys {', '.join(RECORD_KEYS)}")
    if record["status"] not in STATUSES:
        raise ValueError(f"'record' status {record['status']!r} is none of {STATUSES}")
    if arrays["cap"].ndim != 0 or not arrays["cap"] > 0:
        raise ValueError(f"'cap' must be a 0-d number > 0 (inf for none), got {arrays['cap']}")
    layers = [(arrays[f"weight_{i}"], arrays[f"bias_{i}"]) for i in range(count)]
    return SceneBarrier(arrays["mean"], arrays["scale"], layers, record, float(arrays["cap"]))


def _check_network(mean: np.ndarray, scale: np.ndarray, layers: list) -> None:
    """``ValueError`` unless the arrays chain ``9 -> ... -> 1`` and are finite, scale > 0."""
    inputs = len(PAIR_FEATURES)
    if mean.shape != (inputs,) or scale.shape != (inputs,):
        raise ValueError(f"'mean' and 'scale' must have shape ({inputs},), one per pair feature")
    if not (np.isfinite(scale).all() and (scale > 0).all()):
        raise ValueError("'scale' must be finite and positive")
    width = inputs
    for i, (w, b) in enumerate(layers):
        if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
            raise ValueError(
                f"layer {i}: weight {w.shape} and bias {b.shape} do not take {width} inputs"
            )
        width = w.shape[1]
    if width != 1:
        raise ValueError(f"the last layer has {width} outputs, expected 1 (the barrier)")
    finite = [np.isfinite(a).all() for pair in layers for a in pair]
    if not (all(finite) and np.isfinite(mean).all()):
        raise ValueError("the weights hold NaN or inf")
