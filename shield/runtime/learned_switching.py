"""A learned switching policy: SBF-DRL's meta-controller, a Q-network over {keep, FSC, RSC}.

Each step the network scores three choices from one input vector (:class:`SwitchingInputs`):
the environment's features divided by their scales, then the margins of what the AC would
execute (>= 0 safe, in the constraints' units, metres for the highway monitors) clipped to
``[-margin_clip, margin_clip]`` and divided by ``margin_clip``, then ``1`` when the SC drives
(``0`` when the AC does). The greedy choice is applied (:func:`next_mode`): ``KEEP`` stays in the
current mode, ``FSC`` goes to (or stays in) the SC, ``RSC`` returns to (or stays with) the AC.

No guarantee rests on the network. A fault or a step without a safe correction goes to the SC
before the network is asked, as the rule-based :class:`~.meta_controller.MetaController` does,
and the shield itself never executes an AC action the monitors reject, whatever the policy
decides (:mod:`~.core`). A network that cannot be evaluated (a feature function that fails,
non-finite inputs or outputs) hands control to the SC too: the control loop never crashes on it.

The file (:meth:`LearnedMetaController.save`, :func:`load_network`) is a NumPy ``.npz`` read with
``allow_pickle=False``: the input layout, the layers' weights and a SHA-256 digest of all of it;
every shape and value is checked on load, and a file modified after it was written is refused.
Inference is NumPy only (no torch at run time).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

from shield.files import load_arrays, save_arrays

from .meta_controller import Mode, SwitchDecision, SwitchEvent, _lowest

FORMAT = "barrier-shield learned meta-controller v1"
MAX_FILE_BYTES = 2_000_000
_AC, _SC, _FSC, _RSC = Mode.AC, Mode.SC, SwitchEvent.FSC, SwitchEvent.RSC


class Choice(IntEnum):
    """The meta-controller's actions, in the network's output order."""

    KEEP = 0
    FSC = 1
    RSC = 2


def next_mode(mode: Mode, choice: int) -> tuple[Mode, SwitchEvent | None]:
    """The mode after ``choice`` (a :class:`Choice`) in ``mode``, and the switch it makes."""
    if choice == Choice.FSC and mode is _AC:
        return _SC, _FSC
    if choice == Choice.RSC and mode is _SC:
        return _AC, _RSC
    return mode, None


@dataclass(frozen=True)
class SwitchingInputs:
    """The layout of the network's input (module docstring).

    Attributes:
        feature_scale: ``(n,)``, positive; feature ``i`` enters divided by it (its units).
        margin_names: the constraints whose margins enter, in this order (the shield's names).
        margin_clip: positive, in the margins' units; they enter clipped to ``+-margin_clip``
            and divided by it (NaN as ``-margin_clip``: unsafe).
    """

    feature_scale: np.ndarray
    margin_names: tuple[str, ...]
    margin_clip: float

    def __post_init__(self) -> None:
        scale = np.asarray(self.feature_scale, dtype=float)
        if scale.ndim != 1 or not scale.size or not (np.isfinite(scale) & (scale > 0)).all():
            raise ValueError("feature_scale must be a non-empty 1-D array of positive numbers")
        names = tuple(str(name) for name in self.margin_names)
        if not names or len(set(names)) != len(names):
            raise ValueError(f"margin_names must be distinct and not empty, got {names}")
        if not (math.isfinite(self.margin_clip) and self.margin_clip > 0):
            raise ValueError(f"margin_clip must be a positive number, got {self.margin_clip}")
        object.__setattr__(self, "feature_scale", scale)
        object.__setattr__(self, "margin_names", names)
        object.__setattr__(self, "margin_clip", float(self.margin_clip))

    @property
    def size(self) -> int:
        """The input's length: features, margins, the mode."""
        return self.feature_scale.size + len(self.margin_names) + 1

    def vector(self, features: np.ndarray, margins: Mapping[str, float], mode: Mode) -> np.ndarray:
        """The network's input; ``ValueError`` when the features have the wrong length or the
        margins are not those of :attr:`margin_names`."""
        features = np.asarray(features, dtype=float).reshape(-1)
        if features.shape != self.feature_scale.shape:
            raise ValueError(
                f"the features have {features.size} numbers, the network takes "
                f"{self.feature_scale.size}"
            )
        try:
            values = [float(margins[name]) for name in self.margin_names]
        except KeyError as exc:
            raise ValueError(
                f"the network decides on the margins {list(self.margin_names)}, the shield "
                f"gives {list(margins)}; use a meta-controller trained for this shield's monitors"
            ) from exc
        clip = self.margin_clip  # a handful of numbers: plain Python is faster than numpy here
        tail = [min(max(v, -clip), clip) / clip if v == v else -1.0 for v in values]
        tail.append(float(mode is _SC))
        return np.concatenate([features / self.feature_scale, tail])


@dataclass(frozen=True)
class QNetwork:
    """A ReLU multilayer perceptron: ``x -> W_k^T relu(... relu(W_0^T x + b_0) ...) + b_k``.

    Attributes:
        weights: per layer, ``(inputs, outputs)`` float arrays, each layer's outputs the next's
            inputs; the last has one output per :class:`Choice`.
        biases: per layer, ``(outputs,)``.
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        weights = tuple(np.asarray(w, dtype=float) for w in self.weights)
        biases = tuple(np.asarray(b, dtype=float) for b in self.biases)
        if not weights or len(weights) != len(biases):
            raise ValueError(
                f"give one bias per layer and at least one layer, got {len(weights)} weight "
                f"matrices and {len(biases)} biases"
            )
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[1],):
                raise ValueError(
                    f"layer {i}: weights {w.shape} and bias {b.shape} do not fit; expected "
                    f"(inputs, outputs) and (outputs,)"
                )
            if i and w.shape[0] != weights[i - 1].shape[1]:
                raise ValueError(
                    f"layer {i} takes {w.shape[0]} inputs, layer {i - 1} gives "
                    f"{weights[i - 1].shape[1]}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {i} holds NaN or inf")
        if weights[-1].shape[1] != len(Choice):
            raise ValueError(
                f"the last layer gives {weights[-1].shape[1]} values, one per choice "
                f"({', '.join(c.name for c in Choice)}) is needed"
            )
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "biases", biases)

    @property
    def n_inputs(self) -> int:
        """The input's length."""
        return self.weights[0].shape[0]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The values of the choices, ``(3,)`` (or ``(N, 3)`` for a batch ``(N, inputs)``)."""
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w + b
            if i < last:
                x = np.maximum(x, 0.0)
        return x


class ChoiceSwitching:
    """A switching policy that applies one :class:`Choice` per step (:func:`next_mode`); what
    chooses is :meth:`choose`, which subclasses define. A fault, or a step without a safe
    correction, goes to the SC before :meth:`choose` is asked; a :meth:`choose` that raises
    sends the step to the SC too (the reason says why)."""

    def __init__(self) -> None:
        self.mode = _AC
        self._state: np.ndarray | None = None

    def reset(self) -> None:
        """Start an episode: the AC drives."""
        self.mode = _AC
        self._state = None

    def observe(self, state: np.ndarray) -> None:
        """Keep this step's state (the shield's array) for :meth:`choose`."""
        self._state = state

    def choose(self, margins: Mapping[str, float]) -> Choice:
        """This step's choice, from :attr:`mode`, the observed state and the margins."""
        raise NotImplementedError

    def decide(
        self, margins: Mapping[str, float], correction_exists: bool = True, fault: bool = False
    ) -> SwitchDecision:
        """This step's mode from the margins of what the AC would execute (>= 0 safe)."""
        lowest, _ = _lowest(margins)
        if fault or not correction_exists:
            return self._to_sc("fault" if fault else "no safe correction", lowest)
        try:
            choice = self.choose(margins)
        except Exception as exc:  # a runtime fault of the policy: the SC drives, nothing crashes
            return self._to_sc(f"the meta-controller failed: {type(exc).__name__}: {exc}", lowest)
        finally:
            self._state = None
        mode, event = next_mode(self.mode, choice)
        self.mode = mode
        return SwitchDecision(mode, event, f"chose {Choice(choice).name}", 0, lowest)

    def _to_sc(self, reason: str, lowest: float) -> SwitchDecision:
        self.mode, event = next_mode(self.mode, Choice.FSC)
        return SwitchDecision(_SC, event, reason, 0, lowest)


class LearnedMetaController(ChoiceSwitching):
    """The learned switching policy (module docstring): the greedy choice of a Q-network; a
    :class:`~.meta_controller.SwitchingPolicy` with ``observe``.

    Args:
        network: its input length must be ``inputs.size``.
        inputs: the input layout.
        features: ``state -> features``, the shield's state (the adapter's array) to the raw
            features that :attr:`SwitchingInputs.feature_scale` scales.
    """

    def __init__(
        self,
        network: QNetwork,
        inputs: SwitchingInputs,
        features: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        if network.n_inputs != inputs.size:
            raise ValueError(
                f"the network takes {network.n_inputs} inputs, the layout gives {inputs.size} "
                f"({inputs.feature_scale.size} features, {len(inputs.margin_names)} margins, "
                f"the mode)"
            )
        if not callable(features):
            raise TypeError("features must be a callable state -> features")
        super().__init__()
        self.network, self.inputs, self.features = network, inputs, features

    def values(self, margins: Mapping[str, float]) -> np.ndarray:
        """The network's values of the choices at the observed state, ``(3,)``."""
        if self._state is None:
            raise ValueError("no state observed this step: the shield calls observe(state) first")
        return self.network(self.inputs.vector(self.features(self._state), margins, self.mode))

    def choose(self, margins: Mapping[str, float]) -> Choice:
        """The choice of highest value; ``ValueError`` if the values are not finite."""
        values = self.values(margins).tolist()
        if not math.isfinite(sum(values)):
            raise ValueError("the network's values are not finite")
        return Choice(values.index(max(values)))  # the first best, as argmax

    def save(self, path: str | Path) -> Path:
        """Write the network and its input layout to ``path`` (``.npz``, atomically)."""
        return save_network(path, self.network, self.inputs)

    @classmethod
    def load(
        cls, path: str | Path, features: Callable[[np.ndarray], np.ndarray]
    ) -> LearnedMetaController:
        """The meta-controller saved at ``path`` (:func:`load_network`), with ``features``."""
        network, inputs = load_network(path)
        return cls(network, inputs, features)


def _arrays(network: QNetwork, inputs: SwitchingInputs) -> dict[str, np.ndarray]:
    arrays = {
        "format": np.array(FORMAT),
        "feature_scale": inputs.feature_scale,
        "margin_names": np.array(inputs.margin_names),
        "margin_clip": np.array(inputs.margin_clip),
    }
    for i, (w, b) in enumerate(zip(network.weights, network.biases, strict=True)):
        arrays[f"weight_{i}"], arrays[f"bias_{i}"] = w, b
    return arrays


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over the arrays' names, dtypes, shapes and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def save_network(path: str | Path, network: QNetwork, inputs: SwitchingInputs) -> Path:
    """Write ``network`` and ``inputs`` to ``path`` as an ``.npz`` with their digest
    (:func:`shield.files.save_arrays`)."""
    if network.n_inputs != inputs.size:
        raise ValueError(f"the network takes {network.n_inputs} inputs, the layout {inputs.size}")
    arrays = _arrays(network, inputs)
    return save_arrays(path, {**arrays, "digest": np.array(_digest(arrays))}, MAX_FILE_BYTES)


def load_network(path: str | Path) -> tuple[QNetwork, SwitchingInputs]:
    """The network and input layout saved at ``path`` by :func:`save_network`.

    Raises:
        FileNotFoundError: no file there.
        ValueError: the file is over 2 MB, not an ``.npz``, holds pickled objects, lacks or adds
            entries, fails its digest (modified after it was written), or holds shapes or values
            that do not fit (each message says which).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no meta-controller file at {path}")
    try:
        arrays = load_arrays(path, MAX_FILE_BYTES)
    except ValueError as exc:
        raise ValueError(
            f"{path} is not a meta-controller file (an .npz of at most 2 MB without pickled "
            f"objects): {exc}"
        ) from exc
    if str(arrays.get("format", "")) != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT!r} file; write it with save_network")
    layers = sum(1 for name in arrays if name.startswith("weight_"))
    expected = {"format", "feature_scale", "margin_names", "margin_clip", "digest"}
    expected |= {f"{kind}_{i}" for i in range(layers) for kind in ("weight", "bias")}
    if set(arrays) != expected:
        missing, extra = sorted(expected - set(arrays)), sorted(set(arrays) - expected)
        raise ValueError(f"{path}: entries missing {missing}, unexpected {extra}")
    digest = arrays.pop("digest")
    if digest.shape != () or str(digest) != _digest(arrays):
        raise ValueError(
            f"{path} fails its digest: it was modified after it was written; train or copy it again"
        )
    for name, array in arrays.items():
        kind = "U" if name in ("format", "margin_names") else "f"
        if array.dtype.kind != kind:
            raise ValueError(f"{path}: {name} has dtype {array.dtype}, expected kind {kind!r}")
    if arrays["margin_names"].ndim != 1 or arrays["margin_clip"].shape != ():
        raise ValueError(f"{path}: margin_names must be 1-D and margin_clip a scalar")
    try:
        inputs = SwitchingInputs(
            arrays["feature_scale"],
            tuple(arrays["margin_names"].tolist()),
            float(arrays["margin_clip"]),
        )
        network = QNetwork(
            tuple(arrays[f"weight_{i}"] for i in range(layers)),
            tuple(arrays[f"bias_{i}"] for i in range(layers)),
        )
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
    if network.n_inputs != inputs.size:
        raise ValueError(
            f"{path}: the network takes {network.n_inputs} inputs, the layout gives {inputs.size}"
        )
    return network, inputs
