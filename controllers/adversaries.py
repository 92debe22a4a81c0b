"""Adversarial baseline policies for highway-env's scenarios: what a shield must hold against.

They read nothing of the observation and act on highway-env's DiscreteMetaAction numbering:
with lateral and longitudinal actions (highway, merge, exit, two-way, roundabout) ``0``
LANE_LEFT, ``1`` IDLE, ``2`` LANE_RIGHT, ``3`` FASTER, ``4`` SLOWER; longitudinal only
(intersection-v0) ``0`` SLOWER, ``1`` IDLE, ``2`` FASTER. Random draws come from
``numpy.random``, which the evaluation seeds per episode. Use them as policy specs, e.g.
``shield eval --env two-way-v0 --policy controllers.adversaries:overtaker``.
"""

from __future__ import annotations

import numpy as np


def always_faster(observation: object) -> int:
    """FASTER at every step (the full meta-action set)."""
    return 3


def overtaker(observation: object) -> int:
    """Into the left lane and faster, half the time each: on two-way-v0 the left lane is the
    oncoming traffic's."""
    return 0 if np.random.random() < 0.5 else 3


def rushing_through(observation: object) -> int:
    """FASTER at every step, for a longitudinal-only action set (intersection-v0)."""
    return 2
