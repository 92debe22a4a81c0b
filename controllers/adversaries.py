"""Adversarial baseline policies for highway-env's scenarios: what a shield must hold against.

The meta-action ones read nothing of the observation and act on highway-env's
DiscreteMetaAction numbering: with lateral and longitudinal actions (highway, merge, exit,
two-way, roundabout) ``0`` LANE_LEFT, ``1`` IDLE, ``2`` LANE_RIGHT, ``3`` FASTER, ``4`` SLOWER;
longitudinal only (intersection-v0) ``0`` SLOWER, ``1`` IDLE, ``2`` FASTER. The racetrack ones
steer (steering-only ContinuousAction): :func:`swerving` blindly, :func:`track_follower` by the
ego's lane offsets in :data:`TRACK_OBSERVATION`, the observation of :data:`RACETRACK`, the
racetrack configuration they are run in. :data:`HIGHWAY_CONTINUOUS` is the highway-fast-v0
configuration the continuous policies are trained and evaluated in. Random draws come from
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


TRACK_OBSERVATION = {
    "type": "Kinematics",
    "features": ["presence", "lat_off", "ang_off", "x", "y", "vx", "vy"],
    "vehicles_count": 4,
    "normalize": False,
    "absolute": False,
}
"""A racetrack-v0 observation (a highway-env observation config) that :func:`track_follower`
reads and a learner can drive by: per row (the ego first, then the three nearest vehicles) its
presence, offset across its lane (m, > 0 to the right), heading relative to the lane (rad),
and position (m) and velocity (m/s), the others' relative to the ego."""
LANE_OBSERVATION = {
    "type": "Kinematics",
    "features": ["presence", "x", "y", "vx", "vy", "lat_off", "ang_off"],
    "vehicles_count": 5,
}
"""A highway-env observation config for continuous driving on straight roads: highway-env's
default Kinematics rows (presence, then position and velocity normalised, the others' relative
to the ego) with each vehicle's offset across its lane (m, > 0 to the right) and heading
relative to it (rad), unnormalised: what holding a lane's centre at speed needs."""
HIGHWAY_CONTINUOUS = {
    "action": {"type": "ContinuousAction"},
    "observation": LANE_OBSERVATION,
    "reward_speed_range": [10, 30],
}
"""highway-fast-v0 as the continuous policies are trained and evaluated in: acceleration and
steering, :data:`LANE_OBSERVATION`, and the speed reward rising from 10 m/s (highway-env's
default starts at 20 m/s, which leaves a policy no reason to drive at 10-20 m/s rather than
crawl where the shield leaves its steering alone)."""
RACETRACK = {"duration": 40, "other_vehicles": 3, "observation": TRACK_OBSERVATION}
"""racetrack-v0 as the scenario table and the trained racetrack policy have it: 40-second
episodes (the default is 300), 3 other vehicles, :data:`TRACK_OBSERVATION`."""


def track_follower(observation: np.ndarray) -> np.ndarray:
    """Steering-only ContinuousAction (racetrack-v0 with :data:`TRACK_OBSERVATION`): keep to the
    lane's centre, blind to traffic, so it runs into slower vehicles ahead. The wheel angle
    (rad, > 0 right) ``-0.15 lat - 0.8 heading``, normalised by the default range of pi/4."""
    rows = np.asarray(observation, dtype=float).reshape(-1, len(TRACK_OBSERVATION["features"]))
    lateral, heading = rows[0, 1], rows[0, 2]
    steering = -0.15 * lateral - 0.8 * heading
    return np.array([np.clip(steering / (np.pi / 4), -1.0, 1.0)])


def swerving(observation: object) -> np.ndarray:
    """Steering-only ContinuousAction: a hard right at every step (off the road, raw)."""
    return np.array([0.6])
