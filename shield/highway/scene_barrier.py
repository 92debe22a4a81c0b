"""The learned scene barrier ``B`` over SBF-DRL's 25-number state, evaluated in numpy, and its
file (``controllers/models/scene_barrier.npz``), checked on loading.

``B`` is a tanh MLP capped from above, ``B = min(MLP, cap)`` (no torch needed to evaluate it):
``B >= 0`` is the learned safe set, ``B < 0`` the unsafe side, in barrier units (the training
margin ``epsilon`` is 1 unit, and the cap is ``epsilon``). The cap changes no sign, so not the
set; it makes the discrete-time decrease condition ``B(x+) >= (1 - gamma) B(x)`` speak of the
approach to the boundary only: without it, a step from deep inside the safe set (``B = 2.4``,
say) to well inside it (``B = 0.9``) would break the condition though nothing came near
``B = 0``. Its input is :func:`scene_features` of the state
(:func:`~shield.highway.transitions.sbf_state`), normalised by the mean and scale stored in the
file.

The file is an ``.npz`` of float64 arrays, read with ``allow_pickle=False``: ``mean`` and
``scale`` ``(25,)``, ``cap`` (0-d, ``> 0``, ``inf`` for none), then ``weight_0, bias_0, ...,
weight_{L-1}, bias_{L-1}`` (``weight_i`` ``(n_i, n_{i+1})``, ``n_0 = 25``, ``n_L = 1``), and
``record`` (a 0-d str: the JSON validation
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

from controllers.highway.scene import RANGE
from shield.files import load_arrays, save_arrays

from .transitions import STATE_FEATURES, STATE_SIZE, STATE_VEHICLES

MODEL = Path(__file__).resolve().parents[2] / "controllers/models/scene_barrier.npz"
MAX_BYTES = 2 * 1024 * 1024  # the shipped file stays under 2 MB
STATUSES = ("validated", "not validated")
RECORD_KEYS = ("status", "delta", "conditions", "seeds", "data", "epsilon", "gamma", "training")


def scene_features(states: np.ndarray) -> np.ndarray:
    """``(N, 25)``: the states with every absent vehicle's row (presence 0) read as a vehicle
    :data:`~controllers.highway.scene.RANGE` m ahead at the ego's speed (``x = RANGE``, the rest
    0, presence kept 0), so that "nobody there" is never "someone at the ego's position"."""
    features = np.array(states, dtype=float).reshape(-1, STATE_VEHICLES, len(STATE_FEATURES))
    absent = features[:, :, 0] < 0.5
    features[absent, 1:] = 0.0
    features[absent, 1] = RANGE
    return features.reshape(-1, STATE_SIZE)


class SceneBarrier:
    """The scene barrier as numpy arrays: ``B(states)`` for ``(N, 25)`` states, ``(N,)`` values
    (barrier units, ``>= 0`` the learned safe set).

    Args:
        mean, scale: ``(25,)`` input normalisation (``scale > 0``).
        layers: ``[(weight, bias), ...]``, tanh between them, linear output of width 1.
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
        """The network's value before the cap, ``(N,)``: of the same sign as ``B``, and not flat
        where ``B`` is (an adversarial search climbs it)."""
        z = (scene_features(states) - self.mean) / self.scale
        for w, b in self.layers[:-1]:
            z = np.tanh(z @ w + b)
        w, b = self.layers[-1]
        return (z @ w + b)[:, 0]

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
    """``ValueError`` unless the arrays chain ``25 -> ... -> 1`` and are finite, scale > 0."""
    if mean.shape != (STATE_SIZE,) or scale.shape != (STATE_SIZE,):
        raise ValueError(f"'mean' and 'scale' must have shape ({STATE_SIZE},)")
    if not (np.isfinite(scale).all() and (scale > 0).all()):
        raise ValueError("'scale' must be finite and positive")
    width = STATE_SIZE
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
