"""The following pair: an ego behind another vehicle in its lane, and the exact largest set of
states from which the ego can always avoid it.

State: the gap ``d`` (m, from the ego's front bumper to the other's rear bumper, ``> 0`` apart),
the ego's speed ``v_e`` and the other's speed ``v_o`` (m/s, ``>= 0``, along the lane). Worst
case, as RSS assumes: the other brakes at its hardest, ``other_brake`` (m/s^2, a positive
magnitude), to a stop, and stays stopped. The ego brakes at up to ``ego_brake``.

The viability kernel. Braking hardest puts the ego, at every moment, at the least distance it
can have travelled, and the other's hardest braking puts it at the least distance it can have
travelled; so the ego can keep the gap positive against every behaviour of the other exactly
when the gap stays positive with both braking hardest from now on. That gap,
``g(t) = d + s_o(t) - s_e(t)`` with ``s(t) = v t - b t^2 / 2`` up to the stop ``v / b`` and
``v^2 / (2 b)`` after it, is piecewise quadratic, and its least value
(:func:`least_gap`) is the least of:

- ``g(0) = d``;
- while both move, where their speeds meet, ``t* = (v_e - v_o) / (b_e - b_o)`` (when
  ``b_e != b_o`` and ``0 < t* < min(v_e / b_e, v_o / b_o)``);
- the moments each stops, ``v_e / b_e`` and ``v_o / b_o``: after the first stop only one moves,
  so the gap is monotone there (rising if the ego stopped first, falling to the ego's stop if the
  other did), and constant once both have stopped.

In the kernel: ``least_gap >= 0`` (``>= GAP_MIN`` for the kernel of keeping that gap).

The barrier problem (:func:`following_pair`) poses the same pair for the learner and the
verifiers: state ``(d, v_e, v_o)``, ``d' = v_o - v_e``, the ego's acceleration as the input and
the other's as a disturbance, braking at up to ``OTHER_BRAKE`` (the highway shield's RSS
``brake_max`` of the others) or coasting. Its faces, and why each is sound:

- ``d = 0`` (outside): inside the unsafe set ``d <= GAP_MIN``;
- ``d = D_MAX`` (inside): ``B >= 0`` is proven on it. The problem is monotone in the gap and
  in the other's speed: a state with a larger gap or a faster other, braking at most as hard,
  keeps the other ahead of where it would be from the smaller one, so it is at least as safe.
  A trajectory that leaves beyond ``D_MAX`` is therefore safe as long as its projection onto
  the face, which is in ``{B >= 0}``, is;
- ``v_e = V_REST`` (handover): below it the ego, braking, stops within
  ``V_REST^2 / (2 EGO_BRAKE)`` m, less than ``GAP_MIN``; a stopped ego is never hit, since the
  other does not reverse. (At ``v_e = 0`` no barrier condition can be proven by intervals: the
  stopped ego cannot brake, and the other's speed changes ``B`` while the gap does not.)
- ``v_e = V_MAX`` (closed): the ego is not driven faster (highway-env's highest target speed
  is 30 m/s), and the held input brakes;
- ``v_o = 0`` and ``v_o = V_MAX`` (closed): the other never reverses (at ``v_o = 0`` its real
  acceleration, ``>= 0``, is covered by the box's coasting end), and the disturbance never
  speeds it up; an other that really accelerates, or drives faster than ``V_MAX``, is covered
  by the monotonicity above (evaluate ``B`` at its speed clipped to ``V_MAX``).

The shield holds braking at ``EGO_BRAKE`` (``held_input``), so the certificate proves that
holding it keeps ``B >= 0`` for any length of step, against every braking of the other.
"""

from __future__ import annotations

import numpy as np

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial

from .problem import BarrierProblem
from .sets import Box, PolynomialSet

ArrayLike = float | np.ndarray

EGO_BRAKE = 6.0  # m/s^2, the shield's safety brake (shield.highway.presets.SAFETY_BRAKE)
EGO_ACCEL = 5.0  # m/s^2, the most the ego's input may accelerate
OTHER_BRAKE = 6.0  # m/s^2, the hardest the other may brake: the highway shield's others.brake_max
# (highway-env's IDM vehicles clip their acceleration to +-6 m/s^2)
GAP_MIN = 1.0  # m, the gap (bumper to bumper) kept: below it is unsafe
V_REST = 2.5  # m/s, below it the ego, braking, stops within V_REST^2 / (2 EGO_BRAKE) m
V_MAX = 32.0  # m/s, the speeds' bound (highway-env's ego drives at most 30)
D_MAX = 100.0  # m, more than GAP_MIN + V_MAX^2 / (2 EGO_BRAKE): the face d = D_MAX is all safe


def braking_travel(v: ArrayLike, brake: float, t: ArrayLike) -> np.ndarray:
    """The distance (m) a vehicle at ``v >= 0`` m/s covers in ``t >= 0`` s braking at
    ``brake > 0`` m/s^2 to a stop (and standing after it)."""
    v, t = np.asarray(v, dtype=float), np.asarray(t, dtype=float)
    moving = np.minimum(t, v / brake)
    return v * moving - 0.5 * brake * moving**2


def gap_while_braking(
    d: ArrayLike, v_e: ArrayLike, v_o: ArrayLike, ego_brake: float, other_brake: float,
    t: ArrayLike,
) -> np.ndarray:  # fmt: skip
    """The gap (m) after ``t`` s with both vehicles braking hardest from now on."""
    return (np.asarray(d, dtype=float) + braking_travel(v_o, other_brake, t)
            - braking_travel(v_e, ego_brake, t))  # fmt: skip


def least_gap(
    d: ArrayLike, v_e: ArrayLike, v_o: ArrayLike, ego_brake: float, other_brake: float
) -> np.ndarray:
    """The least gap (m) over all time with both vehicles braking hardest from now on (module
    docstring): ``>= 0`` exactly on the viability kernel. Vectorised over states; braking
    magnitudes in m/s^2, positive."""
    if not (ego_brake > 0 and other_brake > 0):
        raise ValueError(f"braking magnitudes must be > 0 m/s^2, got {ego_brake}, {other_brake}")
    d, v_e, v_o = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (d, v_e, v_o)))
    if (v_e < 0).any() or (v_o < 0).any():
        raise ValueError("speeds must be >= 0 m/s (along the lane)")
    stops = (v_e / ego_brake, v_o / other_brake)
    candidates = [d, *(gap_while_braking(d, v_e, v_o, ego_brake, other_brake, t) for t in stops)]
    if ego_brake != other_brake:
        meet = (v_e - v_o) / (ego_brake - other_brake)
        inside = (meet > 0) & (meet < np.minimum(*stops))
        at_meet = gap_while_braking(d, v_e, v_o, ego_brake, other_brake, np.where(inside, meet, 0))
        candidates.append(np.where(inside, at_meet, np.inf))
    return np.min(np.stack(candidates), axis=0)


def following_pair() -> BarrierProblem:
    """The following pair as a barrier problem (module docstring): domain ``d in [0, D_MAX]``
    m, ``v_e in [V_REST, V_MAX]``, ``v_o in [0, V_MAX]`` m/s; unsafe ``d <= GAP_MIN``; initial
    the states 0.3 s of the ego's travel beyond 4 m that keep 4 m with the ego braking at 5.5
    m/s^2 and the other at 6.5, both to a stop: ``d >= 4 + 0.3 v_e`` and ``d >= 4 + v_e^2 / 11
    - v_o^2 / 13``. With ``OTHER_BRAKE >= EGO_BRAKE`` the least gap is the smaller of the gap
    now and the gap once both have stopped, so this set lies inside the kernel (91 % of its
    volume on the domain), and the barrier must hold at least that much of it. (The headway
    term leaves the barrier room to rise where both brake alike: with equal brakes the gap
    between two vehicles at one speed stays constant, and the kernel's edge there is tight.)"""
    names = ["d", "v_e", "v_o"]
    domain = Box([0.0, V_REST, 0.0], [D_MAX, V_MAX, V_MAX])
    d, v_e, v_o = (Polynomial.variable(i, 3) for i in range(3))
    return BarrierProblem(
        "following_pair",
        domain,
        PolynomialSet(d - 4.0 - 0.3 * v_e)
        & PolynomialSet(d - 4.0 - v_e**2 * (1 / 11) + v_o**2 * (1 / 13)),
        Box([0.0, V_REST, 0.0], [GAP_MIN, V_MAX, V_MAX]),
        VectorField.parse(["v_o - v_e", "0", "0"], names),
        (VectorField.parse(["0", "1", "0"], names),),
        Box([-EGO_BRAKE], [EGO_ACCEL]),
        (VectorField.parse(["0", "0", "1"], names),),
        Box([-OTHER_BRAKE], [0.0]),
        (("outside", "inside"), ("handover", "closed"), ("closed", "closed")),
        (-EGO_BRAKE,),
    )
