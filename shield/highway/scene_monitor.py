"""The validated scene barrier as a monitor of highway-env's meta-actions: each candidate's
margin is the barrier at the 25-number state it is predicted to lead to.

Prediction over one policy period: the ego's end-of-period ``s, d, speed, heading`` is the RSS
monitor's rollout of highway-env's controller law for the candidate
(:meth:`~shield.highway.monitor.HighwayRSSMonitor.rollout`); the other vehicles move at
**constant velocity** (``s + v_s T``, ``d + v_d T``), the motion the barrier's training
transitions show on average (the worst case is the RSS monitor's, which stays beside it). The
predicted state is :func:`~shield.highway.transitions.sbf_state`'s layout: the four others
nearest at the period's end, relative to the ego then.

Margin: ``B(x+)`` in barrier units (the training margin ``epsilon`` is 1 unit), ``>= 0`` safe:
the predicted state lies in the learned safe set, validated (not proven) to hold no collision
state. As one more monitor beside the others it can only remove candidates, never add one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controllers.highway.scene import Scene

from .monitor import CandidateMonitor, HighwayRSSMonitor, kernel_fits
from .pair_barrier import KERNEL_MAX_LAYERS, KERNEL_MAX_WIDTH
from .scene_barrier import MODEL, SceneBarrier, load_scene_barrier
from .transitions import sbf_states

try:
    from ._rss_margins import scene_margins as _compiled_scene_margins
except ImportError:  # built without a C compiler: the numpy path serves every call
    _compiled_scene_margins = None


def scene_evidence(barrier: SceneBarrier) -> dict[str, Any]:
    """What a run's report shows of the scene barrier: ``validated`` (never certified: its
    evidence is sampling and adversarial search), and per condition its samples, violations
    and bound ``ln(1/delta)/N``."""
    record = barrier.record
    conditions = {}
    for name, c in record["conditions"].items():
        bound = f"bound {c['bound']:.2g}" if c.get("bound") is not None else "no bound"
        conditions[name] = f"{c['violations']} violations in {c['samples']} samples, {bound}"
    return {
        "problem": "scene_barrier (25-number state)",
        "method": "sampling + adversarial search",
        "certified": False,
        "validated": record["status"] == "validated",
        "status": record["status"],
        "alpha": None,
        "epsilon": record["epsilon"],
        "delta": record["delta"],
        "conditions": conditions,
        "boxes": None,
        "recheck": None,
        "seconds": None,
    }


class HighwaySceneBarrierMonitor(CandidateMonitor):
    """The ``scene_barrier`` margin of every candidate meta-action (module docstring).

    Args:
        rss_monitor: the highway RSS monitor whose rollout of the ego's law it uses.
        model: the scene barrier file (:func:`~shield.highway.scene_barrier.load_scene_barrier`).
        compiled: use the compiled kernel (``_rss_margins.scene_margins``, the same
            computation as the numpy path, for networks of at most 8 layers 64 wide).
    """

    names = ("scene_barrier",)

    def __init__(
        self, rss_monitor: HighwayRSSMonitor, model: Path = MODEL, compiled: bool = True
    ) -> None:
        self.rss_monitor = rss_monitor
        self.barrier = load_scene_barrier(model)
        self.evidence = scene_evidence(self.barrier)
        self._flat_network = flat_network(self.barrier)
        usable = compiled and self._flat_network is not None
        self._kernel = _compiled_scene_margins if usable else None

    def predicted_states(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 25)``: the state each candidate leads to at the end of the policy period (in
        numpy: with the barrier, the reference the compiled kernel is tested against, and the
        fallback where it was not built)."""
        scene = Scene.from_state(state)
        candidates = np.asarray(candidates).reshape(-1)
        end = self.rss_monitor.rollout(scene, candidates)[-1]  # (4, N): s, d, speed, heading
        egos = np.stack([end[0], end[1], end[2] * np.cos(end[3]), end[2] * np.sin(end[3])], 1)
        moved = scene.others[:, :4].copy()
        moved[:, :2] += scene.others[:, 2:4] * scene.policy_dt
        return sbf_states(egos, moved)

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 1)``: ``B`` at each candidate's predicted state (barrier units, ``>= 0``
        safe); in numpy the candidates go through the network in one batch."""
        candidates = np.asarray(candidates).reshape(-1)
        state = np.ascontiguousarray(state, dtype=float)
        if self._kernel is None or not kernel_fits(state, len(candidates)):
            return self._margins_python(state, candidates)
        margins = np.empty((len(candidates), 1))
        rss = self.rss_monitor
        self._kernel(state, rss._kinds(candidates), rss._rss(state[0])[3], self._flat_network,
                     margins)  # fmt: skip
        return np.minimum(margins, self.barrier.cap, out=margins)  # the kernel's is uncapped

    def _margins_python(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The margins in numpy (see :meth:`candidate_margins`)."""
        return self.barrier(self.predicted_states(state, candidates))[:, None]


def flat_network(barrier: SceneBarrier) -> np.ndarray | None:
    """The barrier's network as the compiled kernel reads it, its input normalisation folded
    into the first layer (layers, each layer's outputs and inputs, then each layer's weights,
    outputs by inputs, and biases), or None when the kernel cannot hold it."""
    (w0, b0), rest = barrier.layers[0], barrier.layers[1:]
    first = (w0 / barrier.scale[:, None], b0 - (barrier.mean / barrier.scale) @ w0)
    layers = [first, *rest]
    if len(layers) > KERNEL_MAX_LAYERS or max(w.shape[1] for w, _ in layers) > KERNEL_MAX_WIDTH:
        return None
    parts = [np.array([len(layers), *[n for w, _ in layers for n in w.shape[::-1]]], dtype=float)]
    for w, b in layers:
        parts += [np.ascontiguousarray(w.T, dtype=float).ravel(), np.asarray(b, dtype=float)]
    return np.concatenate(parts)
