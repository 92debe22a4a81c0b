"""Sound verification of a barrier certificate by bound propagation and branch and bound.

Each condition (see :mod:`verifiers.certify.sampling`) is a margin that must be ``>= 0`` on a set.
Branch and bound starts from the set's bounding box within the domain and, batch by batch:
drops the boxes the set's sound classification puts outside it; proves the boxes on which a
sound lower bound of the margin is ``>= 0``; evaluates the margin at the centre of every other
box that lies in the set, a negative value being a counterexample that ends the search; and
bisects the rest across their longest side. A condition is proven when no box is left, refuted
at a counterexample, and undecided when the box budget or the time runs out.

Sound lower bounds of the margins over a box, from the barrier's value and gradient bounds and
the field's interval bounds:

- ``initial``: ``B - epsilon`` (lower bound of ``B``);
- ``unsafe``: ``-B - epsilon`` (upper bound of ``B``);
- ``flow``: ``grad B . f + alpha B`` (best input, worst disturbance) in interval arithmetic, on
  the domain where ``B >= 0``
  (boxes on which ``B < 0`` throughout are vacuous): with ``B >= epsilon > 0`` initially,
  ``B`` cannot reach zero, since on ``B >= 0`` it decays no faster than ``exp(-alpha t)``;
- ``held`` (a problem with a held input): ``flow`` with the input held there;
- ``inside_domain`` (optional, reported beside the certificate): ``-B`` on every ``outside``
  face of the domain, so that ``{B >= 0}`` lies inside it and the proof holds for all time, not
  only while trajectories stay in the domain, and ``B`` on every ``inside`` face (the other
  kinds are the problem's statements:
  :mod:`~verifiers.certify.problems.problem`); with no face of either kind it holds with
  nothing to prove.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from verifiers.certify.algebra.derivatives import jacobian_bounds
from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.intervals import Interval
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import OUT, Box, StateSet
from verifiers.certify.sampling import condition_margins

from .barrier_models import BoundedBarrier

LowerBound = Callable[[np.ndarray, np.ndarray], np.ndarray]
Margin = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ConditionProof:
    """The branch and bound of one condition.

    Attributes:
        name: the condition.
        status: ``proven``, ``refuted`` or ``undecided``.
        boxes_proven: the leaf boxes proven; boxes_examined: every box bounded.
        max_depth: the most bisections of a leaf box.
        smallest_lower_bound: the least lower bound among the proven boxes.
        counterexample: the point refuting the condition (status ``refuted``), else None.
        seconds: the time taken.
        time_limit_hit: the safety stop, not the box budget, left it ``undecided``.
    """

    name: str
    status: str
    boxes_proven: int
    boxes_examined: int
    max_depth: int
    smallest_lower_bound: float
    counterexample: np.ndarray | None
    seconds: float
    time_limit_hit: bool = False

    @property
    def proven(self) -> bool:
        """Every box was proven."""
        return self.status == "proven"


def _bisect(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both halves of every box across its longest side: ``(2N, n)`` lows and highs."""
    axis = np.argmax(high - low, axis=1)
    rows = np.arange(len(low))
    middle = 0.5 * (low[rows, axis] + high[rows, axis])
    first_high, second_low = high.copy(), low.copy()
    first_high[rows, axis] = middle
    second_low[rows, axis] = middle
    return np.vstack([low, second_low]), np.vstack([first_high, high])


def prove_condition(
    name: str,
    region: StateSet,
    start: Box,
    lower_bound: LowerBound,
    margin: Margin,
    max_boxes: int = 2_000_000,
    deadline: float | None = None,
    batch: int = 8192,
    progress: Callable[[str], None] | None = None,
) -> ConditionProof:
    """Branch and bound of ``margin >= 0`` on ``region`` from the box ``start`` (module
    docstring). The search is the same on any machine: it works in batches of boxes, in a
    fixed order, up to a box budget; the deadline is a safety stop that says it was hit.

    Args:
        lower_bound: ``(low, high) -> (N,)`` sound lower bounds of the margin on boxes
            (``inf`` on a box where the condition need not hold, such as ``B < 0`` for flow).
        margin: ``(N, n) -> (N,)`` the margin at points.
        max_boxes: the most boxes bounded before the search gives up (``undecided``).
        deadline: a ``time.perf_counter()`` value after which it stops (``undecided``,
            ``time_limit_hit``).
        progress: called after each batch with the boxes examined and open.
    """
    began = time.perf_counter()
    whole = region is start  # the region is the start box itself: no classification needed
    low, high = start.low[None].copy(), start.high[None].copy()
    depth = np.zeros(1, dtype=int)
    proven = examined = max_depth = 0
    smallest = np.inf
    while len(low):
        late = deadline is not None and time.perf_counter() > deadline
        if examined >= max_boxes or late:
            return ConditionProof(name, "undecided", proven, examined, max_depth, smallest,
                                  None, time.perf_counter() - began, late)  # fmt: skip
        if progress:
            progress(f"{name}: {examined:,} boxes bounded, {len(low):,} open")
        take = slice(0, batch)
        b_low, b_high, b_depth = low[take], high[take], depth[take]
        low, high, depth = low[batch:], high[batch:], depth[batch:]
        examined += len(b_low)
        if not whole:  # drop the boxes the region's classification puts outside it
            keep = region.classify_boxes(b_low, b_high) != OUT
            b_low, b_high, b_depth = b_low[keep], b_high[keep], b_depth[keep]
        if not len(b_low):
            continue
        bounds = lower_bound(b_low, b_high)
        done = bounds >= 0
        proven += int(done.sum())
        if done.any():
            smallest = min(smallest, float(bounds[done].min()))  # inf: vacuous boxes only
            max_depth = max(max_depth, int(b_depth[done].max()))
        b_low, b_high, b_depth = b_low[~done], b_high[~done], b_depth[~done]
        centres = 0.5 * (b_low + b_high)
        inside = region.contains(centres) if not whole else np.ones(len(centres), bool)
        values = margin(centres)
        bad = inside & (values < 0)
        if bad.any():
            worst = centres[bad][np.argmin(values[bad])]
            return ConditionProof(name, "refuted", proven, examined, max_depth, smallest,
                                  worst, time.perf_counter() - began)  # fmt: skip
        if len(b_low):
            split_low, split_high = _bisect(b_low, b_high)
            # depth-first: the children go before the other pending boxes, bounding memory
            low, high = np.vstack([split_low, low]), np.vstack([split_high, high])
            depth = np.concatenate([b_depth + 1, b_depth + 1, depth])
    return ConditionProof(name, "proven", proven, examined, max_depth,
                          smallest, None, time.perf_counter() - began)  # fmt: skip


def _dot(slopes: list[Interval], low: np.ndarray, high: np.ndarray) -> Interval:
    """``sum_i slope_i * [low_i, high_i]`` over boxes (columns of ``(N, n)`` bounds)."""
    total = Interval(np.zeros(len(low)))
    for i, slope in enumerate(slopes):
        total = total + slope * Interval(low[:, i], high[:, i])
    return total


def _interval_lie(
    phi: VectorField,
    weight: float,
    boxes: tuple[np.ndarray, np.ndarray],
    value: Interval,
    slopes: list[Interval],
) -> Interval:
    """An enclosure of ``L = grad B . phi + weight B`` over each box by interval products."""
    return value * weight + _dot(slopes, *phi.bounds(*boxes))


def _mean_value_lie(
    phi: VectorField,
    weight: float,
    boxes: tuple[np.ndarray, np.ndarray],
    value: Interval,
    slopes: list[Interval],
    hessian: tuple[np.ndarray, np.ndarray],
    centre: tuple[np.ndarray, Interval, list[Interval]],
) -> Interval:
    """The interval enclosure of ``L`` (:func:`_interval_lie`) intersected with the mean-value
    form ``L(c) + sum_k dL/dx_k (box) [-r_k, r_k]``, where
    ``dL/dx_k = sum_i H_ik phi_i + sum_i (grad B)_i d phi_i / d x_k + weight (grad B)_k``."""
    low, high = boxes
    n = len(slopes)
    phi_low, phi_high = phi.bounds(low, high)
    naive = value * weight + _dot(slopes, phi_low, phi_high)
    points, centre_value, centre_slopes = centre
    at_centre = centre_value * weight + _dot(centre_slopes, *phi.bounds(points, points))
    j_low, j_high = jacobian_bounds(phi, low, high)
    h_low, h_high = hessian
    radius = np.nextafter(np.maximum(high - points, points - low), np.inf)
    total = at_centre
    for k in range(n):
        rate = slopes[k] * weight
        for i in range(n):
            curvature = Interval(h_low[:, i, k], h_high[:, i, k])
            rate = rate + curvature * Interval(phi_low[:, i], phi_high[:, i])
            rate = rate + slopes[i] * Interval(j_low[:, i, k], j_high[:, i, k])
        total = total + rate * Interval(-radius[:, k], radius[:, k])
    return Interval(np.maximum(naive.lo, total.lo), np.minimum(naive.hi, total.hi))


def _flow_lower(
    problem: BarrierProblem,
    alpha: float,
    enclose: Callable[[VectorField, float], Interval],
    value: Interval,
    held: bool = False,
) -> np.ndarray:
    """The lower bound of ``L_f + alpha B`` plus each input's best term ``max(u_lo L_j,
    u_hi L_j)`` (``L_j = grad B . g_j``; with ``held``, the held input's ``u_j L_j``) plus each
    disturbance's worst term ``min(w_lo L_j, w_hi L_j)``, on the part of each box where
    ``B >= 0``, the only part where the condition binds, from an enclosure
    ``enclose(field, weight)`` of ``grad B . field + weight B`` and the barrier's ``value``
    over the boxes.

    The drift term is the larger of the joint enclosure with weight ``alpha`` (valid on the
    whole box) and ``L_f``'s enclosure plus ``alpha max(B_lo, 0)`` (valid where ``B >= 0``, and
    tighter on boxes across ``{B = 0}``); ``L_f`` is exactly ``0`` for a zero field. An input's
    best term is bounded below by the larger of its two lower bounds, and by ``0`` when ``u = 0``
    is in its interval; a disturbance's worst term by the smaller of its two. The terms' lower
    bounds are summed rounding down, and the sum is at least ``0`` where every term's is."""
    clamped = (Interval(np.maximum(value.lo, 0.0), np.inf) * alpha).lo
    if problem.field.is_zero:
        terms = [np.maximum(clamped, 0.0)]  # alpha max(B, 0) >= 0 where B >= 0
    else:
        drift = enclose(problem.field, alpha).lo
        if alpha > 0:
            separate = Interval(enclose(problem.field, 0.0).lo, np.inf) + Interval(clamped, np.inf)
            drift = np.maximum(drift, separate.lo)
        terms = [drift]
    # max(a, b) >= max(lower a, lower b); a held input is an interval of one point
    for g, u_low, u_high in zip(problem.inputs, *problem.input_bounds(held), strict=True):
        along = enclose(g, 0.0)
        best = np.maximum((along * u_low).lo, (along * u_high).lo)
        if u_low <= 0.0 <= u_high:  # u = 0 is allowed, and gives 0
            best = np.maximum(best, 0.0)
        terms.append(best)
    if problem.disturbance_box is not None:  # min(a, b) >= min(lower a, lower b)
        for h, w_low, w_high in zip(problem.disturbances, problem.disturbance_box.low,
                                    problem.disturbance_box.high, strict=True):  # fmt: skip
            along = enclose(h, 0.0)
            terms.append(np.minimum((along * w_low).lo, (along * w_high).lo))
    total = Interval(terms[0], np.inf)
    for term in terms[1:]:
        total = total + Interval(term, np.inf)  # rounded down
    return np.where(np.all(np.stack(terms) >= 0.0, axis=0), np.maximum(total.lo, 0.0), total.lo)


def flow_lower_bound(
    problem: BarrierProblem, barrier: BoundedBarrier, alpha: float, held: bool = False
) -> LowerBound:
    """Sound lower bounds of ``grad B . f + alpha B`` over boxes (plus the best input's term for
    a control-affine system, or with ``held`` the held input's, and the worst disturbance's,
    :func:`_flow_lower`): interval arithmetic first, and on the boxes it does not prove, the
    tighter mean-value form (:func:`_mean_value_lie`, whose Hessian bounds cost most of the
    time)."""

    def bound(low: np.ndarray, high: np.ndarray) -> np.ndarray:
        b_low, b_high, g_low, g_high = barrier.value_and_gradient_bounds(low, high)
        result = np.full(len(low), np.inf)
        # the condition binds where B >= 0 only (and NaN is not < 0)
        needed = np.flatnonzero(~(b_high < 0))
        if not len(needed):
            return result
        boxes = (low[needed], high[needed])
        value = Interval(b_low[needed], b_high[needed])
        slopes = [Interval(g_low[needed, i], g_high[needed, i]) for i in range(problem.dim)]
        naive = _flow_lower(problem, alpha, partial(_interval_lie, boxes=boxes, value=value,
                                                    slopes=slopes), value, held)  # fmt: skip
        result[needed] = naive
        open_ = naive < 0
        if not open_.any():
            return result
        picked = needed[open_]
        boxes = (low[picked], high[picked])
        value = Interval(b_low[picked], b_high[picked])
        slopes = [Interval(g_low[picked, i], g_high[picked, i]) for i in range(problem.dim)]
        points = 0.5 * (boxes[0] + boxes[1])
        c_low, c_high, cg_low, cg_high = barrier.value_and_gradient_bounds(points, points)
        centre = (points, Interval(c_low, c_high),
                  [Interval(cg_low[:, i], cg_high[:, i]) for i in range(problem.dim)])  # fmt: skip
        hessian = barrier.hessian_bounds(*boxes)
        tighter = partial(_mean_value_lie, boxes=boxes, value=value, slopes=slopes,
                          hessian=hessian, centre=centre)  # fmt: skip
        result[picked] = np.maximum(naive[open_], _flow_lower(problem, alpha, tighter, value, held))
        return result

    return bound


def _faces(problem: BarrierProblem) -> list[tuple[str, Box]]:
    """The domain's ``outside`` and ``inside`` faces (the ones with something to prove), each
    with its kind, as flat boxes."""
    domain = problem.domain
    faces = []
    for i in range(domain.dim):
        for high, end in ((False, domain.low[i]), (True, domain.high[i])):
            kind = problem.face_kind(i, high)
            if kind in ("outside", "inside"):
                low, top = domain.low.copy(), domain.high.copy()
                low[i] = top[i] = end
                faces.append((kind, Box(low, top)))
    return faces


def prove_barrier(
    problem: BarrierProblem,
    barrier: BoundedBarrier,
    alpha: float,
    epsilon: float,
    check_inside_domain: bool = True,
    max_boxes: int = 2_000_000,
    deadline: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, ConditionProof]:
    """Branch and bound of every condition (module docstring), each with the box budget
    ``max_boxes``; stops at the first condition that is not proven. ``deadline`` (a
    ``time.perf_counter()`` value) is a safety stop shared by all of them."""
    if alpha < 0 or epsilon <= 0:
        raise ValueError("the bounds method needs alpha >= 0 and epsilon > 0")

    def value_low(low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return barrier.value_bounds(low, high)[0]

    def value_high(low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return barrier.value_bounds(low, high)[1]

    margins = condition_margins(problem, barrier, barrier.gradient, epsilon, alpha)
    lower = {
        "initial": lambda lo, hi: value_low(lo, hi) - epsilon,
        "unsafe": lambda lo, hi: -value_high(lo, hi) - epsilon,
        "flow": flow_lower_bound(problem, barrier, alpha),
        "held": flow_lower_bound(problem, barrier, alpha, held=True),
    }
    domain = problem.domain
    proofs: dict[str, ConditionProof] = {}
    for name, (region, margin) in margins.items():
        start = domain if region is domain else region.bounded_region(domain)
        proofs[name] = prove_condition(name, region, start, lower[name], margin, max_boxes,
                                       deadline, progress=progress)  # fmt: skip
        if not proofs[name].proven:
            return proofs
    faces = _faces(problem)
    if check_inside_domain and not faces:
        proofs["inside_domain"] = ConditionProof("inside_domain", "proven", 0, 0, 0, np.inf,
                                                 None, 0.0)  # fmt: skip
    elif check_inside_domain:
        checks = {"outside": (lambda lo, hi: -value_high(lo, hi), lambda x: -barrier(x)),
                  "inside": (value_low, barrier)}  # fmt: skip
        face_proofs = [prove_condition("inside_domain", face, face, *checks[kind], max_boxes,
                                       deadline, progress=progress)
                       for kind, face in faces]  # fmt: skip
        worst = next((f for f in face_proofs if not f.proven), face_proofs[0])
        proofs["inside_domain"] = ConditionProof(
            "inside_domain", worst.status, sum(f.boxes_proven for f in face_proofs),
            sum(f.boxes_examined for f in face_proofs), max(f.max_depth for f in face_proofs),
            min(f.smallest_lower_bound for f in face_proofs), worst.counterexample,
            sum(f.seconds for f in face_proofs), any(f.time_limit_hit for f in face_proofs),
        )  # fmt: skip
    return proofs
