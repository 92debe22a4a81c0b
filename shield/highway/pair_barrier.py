"""The certified pair barrier as a monitor of highway-env's meta-actions: for each candidate, the
following pair of the ego and every vehicle ahead in lateral conflict after the candidate's
policy period, at the period's end, must lie in the certified ``{B >= 0}``
(:mod:`verifiers.certify.problems.following`).

Why that is enough. The certificate proves that from a pair state in ``{B >= 0}``, holding the
safety controller's braking (6 m/s^2) keeps ``B >= 0`` for all time against every braking of the
other (up to 6 m/s^2, RSS's ``brake_max`` of the others), so the ego never closes within
``GAP_MIN``. A candidate is judged at the end of its period: the ego's own path is the highway
RSS monitor's rollout of highway-env's controller law
(:meth:`~shield.highway.monitor.HighwayRSSMonitor.rollout`), and the other ends the period
anywhere between braking hardest and accelerating at its most. The pair problem is monotone in
the gap and in the other's speed (a larger gap or a faster other is never less safe), so every
state of that reachable set is at least as safe as its **worst corner**: the smallest gap and
the slowest other. The margin is ``B`` there; where the corner leaves the certified domain, the
monotonicity again decides: a gap beyond ``D_MAX`` or an other faster than ``V_MAX`` is clipped
to it, an ego slower than ``V_REST`` is safe with a gap of ``GAP_MIN`` (it stops within
0.52 m), and an ego faster than ``V_MAX`` is outside what the certificate covers (margin
``-1`` m). The certificate speaks of the time after the period only: during the period the
boxes must not meet, which RSS's overlap check says (``rss_ahead`` beside it, ``boxes_ahead``
in its place: :mod:`~shield.highway.learned_monitor`).

Which vehicles it judges: those ahead now that are in lateral conflict after the period in the
sense of RSS's end-of-period rule, that is whose RSS lateral situation margin at the period's end
is below zero (:meth:`~shield.highway.monitor.HighwayRSSMonitor.lateral_margins`: the lateral gap
between the boxes, the other anywhere its lateral worst case takes it, a merge into the ego's
target lane included, less RSS's lateral safe distance and the fluctuation margin ``mu``; where the
other may be where it is now, having ended its lane change at once, its lateral speed away from the
ego earns no credit), crossing traffic always. Why that is sound, under the shield's assumptions
(RSS's about the others, laterally as longitudinally). RSS composes a pair's safety as
longitudinally *or* laterally safe. A vehicle laterally safe at the period's end stays laterally
clear of the ego for as long as both respond as RSS assumes (each accelerating towards the other at
most at its ``lateral_accel_max`` for its response time, then braking its lateral speed at least at
its ``lateral_brake_min``, as the RSS monitor takes the ego's lane keeping to do, under the safety
controller's braking too): the boxes never touch across the lane and end at least ``mu`` apart
(``tests/test_highway_learned.py`` integrates that worst case from every end position, at rest and
at the other's lateral speed), so no longitudinal distance to it is needed, the certificate's
included; a vehicle that closes in faster breaks RSS's assumption and is the one responsible (RSS's
responsibility rule), as under ``highway-discrete``, whose ``rss_ahead`` rests on the same lateral
rule. A vehicle laterally unsafe at the period's end may come into lateral conflict at any later
time, so the certificate must hold for it from the period's end on; the pair's state (gap along the
lane, speeds) does not depend on where the vehicles are across the lane, so judging it as a
follower from then on, before it is in the ego's lane, is conservative. In sign, the margin per
vehicle is RSS's situation margin ``max(lon, lat)`` with the certificate as its longitudinal rule;
as a number, a vehicle out of lateral conflict is not judged (``RANGE``) and one in conflict has
its certificate margin.

Margins are in metres of gap: ``B`` divided by its typical slope along the gap near ``{B = 0}``
(:attr:`HighwayPairBarrierMonitor.metres_per_unit`); only their sign is proven, the scale
serves the meta-controller's hand-back threshold.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from controllers.highway.geometry import half_extents, worst_case_ahead
from controllers.highway.scene import RANGE, Scene
from shield.runtime.learned_barrier import certificate_summary, load_certified_barrier
from verifiers.certify.problems.following import (
    D_MAX,
    GAP_MIN,
    V_MAX,
    V_REST,
    following_pair,
)

from .monitor import CompiledCandidateMonitor, HighwayRSSMonitor

CERTIFICATE = Path(__file__).resolve().parents[2] / "controllers/models/following_barrier.json"
OUTSIDE = -1.0  # m, the margin of a pair the certificate does not cover (an ego above V_MAX)
KERNEL_MAX_WIDTH, KERNEL_MAX_LAYERS = 64, 8  # the tanh networks the compiled kernel holds
BOUND_CELL = (10.0, 2.0, 2.0)  # m, m/s, m/s: the bound table's cells (gap, ego and other speed)
BOUND_SLACK = 1e-6  # m, m/s: how far each cell's bound reaches past it, and below it (rounding)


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
        # the kernel's pair parameters, in its Q_ order
        pair = (self.other_brake, D_MAX, V_REST, V_MAX, GAP_MIN, OUTSIDE, self.metres_per_unit)
        self._pair_vector = np.array([*pair, RANGE], dtype=float)
        usable = compiled and self._flat_network is not None
        self._bound_table = _bound_table(self.barrier, self.metres_per_unit) if usable else None
        super().__init__(rss_monitor._kinds, self.kernel_parameters if usable else None)

    def _numpy_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 1)``: each candidate's least pair margin (m, ``>= 0`` safe; ``RANGE`` with no
        vehicle ahead in lateral conflict)."""
        return self._margins_python(state, candidates)

    def kernel_parameters(self, sim_dt: float) -> np.ndarray:
        """The compiled kernel's parameters for the pair barrier at simulation step ``sim_dt``
        (s): the RSS monitor's, the pair parameters, the flat network."""
        rss = self.rss_monitor._rss(sim_dt)[3]
        return np.concatenate([rss, self._pair_vector, self._bound_table, self._flat_network])

    def _margins_python(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The margins in numpy: the reference the compiled kernel is tested against, and the
        fallback where it was not built."""
        scene = Scene.from_state(state)
        margins = np.full((len(candidates), 1), RANGE)
        others = scene.others
        if not (others[:, 0] > 0).any():
            return margins
        rss = self.rss_monitor
        targets = rss.targets(scene, candidates)
        path = rss.rollout(scene, candidates, targets)  # (K+1, 4, N): s, d, speed, heading
        reach, ego_speed = path[-1, 0], np.maximum(path[-1, 2] * np.cos(path[-1, 3]), 0.0)
        period = scene.policy_dt
        # in lateral conflict after the period, (N, M): RSS's lateral margin at its end below 0
        conflict = (rss.lateral_margins(scene, path, targets) < 0) & (others[:, 0] > 0)[None]
        rows, vehicles = np.nonzero(conflict)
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


def _bound_table(barrier, metres_per_unit: float) -> np.ndarray:
    """The compiled kernel's bound table: the network's inputs (gap in ``[0, D_MAX]``, ego speed
    in ``[V_REST, V_MAX]``, other speed in ``[0, V_MAX]``) cut into cells of
    :data:`BOUND_CELL`, and per cell (row-major: gap, ego speed, other speed) a lower bound of the
    margin (m) the network gives in it: the barrier's value bounds over the cell widened by
    :data:`BOUND_SLACK`, less that slack. The layout: the three cell counts, the three steps,
    the bounds. The kernel spares the network a pair state whose bound is at least the
    candidate's margin already found, which it cannot lower."""
    steps, low = np.array(BOUND_CELL), np.array([0.0, V_REST, 0.0])
    counts = np.ceil((np.array([D_MAX, V_MAX, V_MAX]) - low) / steps).astype(int)
    cells = np.stack(np.meshgrid(*map(np.arange, counts), indexing="ij"), axis=-1).reshape(-1, 3)
    lower, _ = barrier.value_bounds(
        low + cells * steps - BOUND_SLACK, low + (cells + 1) * steps + BOUND_SLACK
    )
    return np.concatenate([counts, steps, lower * metres_per_unit - BOUND_SLACK])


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
