"""The certified pair barrier as a monitor of highway-env's meta-actions: for each candidate, the
following pair of the ego and every vehicle ahead in lateral conflict, at the end of the
candidate's policy period, must lie in the certified ``{B >= 0}``
(:mod:`verifiers.certify.problems.following`).

Why that is enough. The certificate proves that from a pair state in ``{B >= 0}``, holding the
safety controller's braking (6 m/s^2) keeps ``B >= 0`` for all time against every braking of the
other (up to 8 m/s^2), so the ego never closes within ``GAP_MIN``. A candidate is judged at the
end of its period: the ego's own path is the highway RSS monitor's rollout of highway-env's
controller law (:meth:`~shield.highway.monitor.HighwayRSSMonitor.rollout`), and the other ends
the period anywhere between braking hardest and accelerating at its most. The pair problem is
monotone in the gap and in the other's speed (a larger gap or a faster other is never less
safe), so every state of that reachable set is at least as safe as its **worst corner**: the
smallest gap and the slowest other. The margin is ``B`` there; where the corner leaves the
certified domain, the monotonicity again decides: a gap beyond ``D_MAX`` or an other faster than
``V_MAX`` is clipped to it, an ego slower than ``V_REST`` is safe with a gap of ``GAP_MIN``
(it stops within 0.52 m), and an ego faster than ``V_MAX`` is outside what the certificate
covers (margin ``-1`` m). During the period itself, the RSS monitor beside it checks that the
boxes never overlap.

Lateral conflict: the other's span across the lane, over the period (where its lateral speed
takes it), comes within the lateral fluctuation margin of the ego's span over its path, or the
other is crossing traffic. Margins are in metres of gap: ``B`` divided by its typical slope
along the gap near ``{B = 0}`` (:attr:`HighwayPairBarrierMonitor.metres_per_unit`); only their
sign is proven, the scale serves the meta-controller's hand-back threshold.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from controllers.highway.geometry import CROSSING_HEADING, half_extents, worst_case_ahead
from controllers.highway.scene import RANGE, Scene
from shield.runtime.learned_barrier import certificate_summary, load_certified_barrier
from verifiers.certify.problems.following import (
    D_MAX,
    GAP_MIN,
    V_MAX,
    V_REST,
    following_pair,
)

from .monitor import CompiledCandidateMonitor, HighwayRSSMonitor, highway_rss_parameters

CERTIFICATE = Path(__file__).resolve().parents[2] / "controllers/models/following_barrier.json"
OUTSIDE = -1.0  # m, the margin of a pair the certificate does not cover (an ego above V_MAX)
KERNEL_MAX_WIDTH, KERNEL_MAX_LAYERS = 64, 8  # the tanh networks the compiled kernel holds


class HighwayPairBarrierMonitor(CompiledCandidateMonitor):
    """The ``pair_barrier`` margin of every candidate meta-action (module docstring).

    Args:
        rss_monitor: the highway RSS monitor whose rollout of the ego's law it uses.
        certificate: the certified pair barrier's JSON file, re-proven on load.
        compiled: use the compiled kernel (``_rss_margins.margins``, the same computation as
            the numpy path, for tanh networks of at most 8 layers 64 wide).
    """

    names = ("pair_barrier",)

    def __init__(
        self,
        rss_monitor: HighwayRSSMonitor,
        certificate: Path = CERTIFICATE,
        compiled: bool = True,
    ) -> None:
        data = json.loads(Path(certificate).read_text())
        _, self.barrier, _ = load_certified_barrier(data, problem=following_pair(),
                                                    require_invariant=True)  # fmt: skip
        self.network = self.barrier.network  # the MLP, evaluated directly (the hot path)
        self.evidence = certificate_summary(data)
        self.rss_monitor = rss_monitor
        self.metres_per_unit = _metres_per_unit(self.barrier)
        self.other_brake = -float(following_pair().disturbance_box.low[0])  # m/s^2, > 0
        self._flat_network = _flat_network(self.network)
        self._parameters: dict[float, np.ndarray] = {}
        usable = compiled and self._flat_network is not None
        super().__init__(rss_monitor._kinds, self.kernel_parameters if usable else None)

    def _numpy_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 1)``: each candidate's least pair margin (m, ``>= 0`` safe; ``RANGE`` with no
        vehicle ahead in lateral conflict)."""
        return self._margins_python(state, candidates)

    def kernel_parameters(self, sim_dt: float) -> np.ndarray:
        """The compiled kernel's parameters for the pair barrier at simulation step ``sim_dt``
        (s): the RSS monitor's, the pair parameters, the flat network."""
        rss = self.rss_monitor._rss(sim_dt)[3]
        return np.concatenate([rss, self._pair_parameters(sim_dt), self._flat_network])

    def _pair_parameters(self, sim_dt: float) -> np.ndarray:
        """The compiled kernel's pair parameter vector (its ``Q_`` order)."""
        if sim_dt not in self._parameters:
            ego_p, _, others_p = highway_rss_parameters(sim_dt, self.rss_monitor.safety_brake)
            mu = 0.5 * (ego_p.lateral_fluctuation_margin + others_p.lateral_fluctuation_margin)
            self._parameters[sim_dt] = np.array([
                self.other_brake, D_MAX, V_REST, V_MAX, GAP_MIN, OUTSIDE, self.metres_per_unit,
                mu, RANGE, CROSSING_HEADING,
            ], dtype=float)  # fmt: skip
        return self._parameters[sim_dt]

    def _margins_python(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The margins in numpy: the reference the compiled kernel is tested against, and the
        fallback where it was not built."""
        scene = Scene.from_state(state)
        margins = np.full((len(candidates), 1), RANGE)
        others = scene.others[scene.others[:, 0] > 0]
        if not len(others):
            return margins
        path = self.rss_monitor.rollout(scene, candidates)  # (K+1, 4, N): s, d, speed, heading
        reach, ego_speed = path[-1, 0], np.maximum(path[-1, 2] * np.cos(path[-1, 3]), 0.0)
        e_across = half_extents(scene.ego[5], scene.ego[6], path[:, 3])[1]  # (K+1, N)
        e_low, e_high = (path[:, 1] - e_across).min(axis=0), (path[:, 1] + e_across).max(axis=0)
        period = scene.policy_dt
        ego_p, _, others_p = highway_rss_parameters(scene.sim_dt, self.rss_monitor.safety_brake)
        # lateral conflict over the period, (N, M): the spans across the lane come within mu
        o_d = others[:, 1]
        moved = o_d + others[:, 3] * period
        o_across = half_extents(others[:, 5], others[:, 6], others[:, 4])[1]
        o_low, o_high = np.minimum(o_d, moved) - o_across, np.maximum(o_d, moved) + o_across
        mu = 0.5 * (ego_p.lateral_fluctuation_margin + others_p.lateral_fluctuation_margin)
        apart = np.maximum(o_low[None] - e_high[:, None], e_low[:, None] - o_high[None]) > mu
        rows, vehicles = np.nonzero(~apart | (np.abs(others[:, 4]) > CROSSING_HEADING)[None])
        if not len(rows):
            return margins
        pairs = others[vehicles]  # one row per (candidate, vehicle) in conflict
        ends = worst_case_ahead(pairs[:, 0], np.maximum(pairs[:, 2], 0.0), self.other_brake,
                                np.array([period]))  # fmt: skip
        # the least gap, bumper to bumper, at the end of the period
        e_along = half_extents(scene.ego[5], scene.ego[6], path[-1, 3, rows])[0]
        o_along = half_extents(pairs[:, 5], pairs[:, 6], pairs[:, 4])[0]
        gap = ends[0][0] - reach[rows] - (e_along + o_along)
        values = self._pair_margins(gap, ego_speed[rows], ends[1][0])
        np.minimum.at(margins[:, 0], rows, values)
        return margins

    def _pair_margins(
        self, gap: np.ndarray, ego_speed: np.ndarray, other_speed: np.ndarray
    ) -> np.ndarray:
        """The margins (m) of pair states ``(K,)`` at their worst corner (module docstring)."""
        points = np.stack([np.clip(gap, 0.0, D_MAX), np.clip(ego_speed, V_REST, V_MAX),
                           np.minimum(other_speed, V_MAX)], axis=1)  # fmt: skip
        value = self.network(points)[:, 0] * self.metres_per_unit
        value = np.where(gap < 0.0, np.minimum(value, gap), value)  # below the domain: unsafe
        value = np.where(ego_speed < V_REST, gap - GAP_MIN, value)  # the handover: it stops
        return np.where(ego_speed > V_MAX, OUTSIDE, value)


def _metres_per_unit(barrier) -> float:
    """The reciprocal of ``dB/dd``'s median over domain samples near ``{B = 0}`` (fixed seed):
    ``B`` times it is about the gap (m) beyond the barrier's zero."""
    points = following_pair().domain.sample(20_000, np.random.default_rng(0))
    near = np.abs(barrier(points)) < 0.1
    slope = float(np.median(barrier.gradient(points[near])[:, 0]))
    if not slope > 0:
        raise ValueError("the pair barrier does not grow with the gap near its zero")
    return 1.0 / slope


def _flat_network(network) -> np.ndarray | None:
    """The network as the compiled kernel reads it (layers, each layer's shape, then weights
    and biases), or None when the kernel cannot hold it."""
    shapes = [w.shape for w, _ in network.layers]
    if (network.activation != "tanh" or len(shapes) > KERNEL_MAX_LAYERS
            or max(rows for rows, _ in shapes) > KERNEL_MAX_WIDTH):  # fmt: skip
        return None
    parts = [np.array([len(shapes), *[n for shape in shapes for n in shape]], dtype=float)]
    for w, b in network.layers:
        parts += [np.ascontiguousarray(w, dtype=float).ravel(), np.asarray(b, dtype=float)]
    return np.concatenate(parts)
