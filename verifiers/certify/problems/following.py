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

In the kernel: ``least_gap >= 0``.
"""

from __future__ import annotations

import numpy as np

ArrayLike = float | np.ndarray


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
