"""Nominal (performance) controllers for the reference systems; they know nothing of safety."""

from __future__ import annotations

import numpy as np

from verifiers.systems.acc import ACCParameters

_ACC = ACCParameters()


def cruise_force(x: np.ndarray, params: ACCParameters = _ACC, gain: float = 1.0) -> np.ndarray:
    """ACC nominal wheel force (N): cancel rolling resistance, drive v to the desired speed.

    ``u = F_r(v) - m * gain * (v - v_desired)``, clipped to ``±0.3 m g``; ``gain`` in 1/s.
    """
    v = float(x[0])
    force = params.rolling_resistance(v) - params.mass * gain * (v - params.desired_speed)
    return np.array([np.clip(force, -params.force_bound, params.force_bound)])


def unicycle_go_to(
    x: np.ndarray,
    goal: np.ndarray,
    cruise_speed: float = 1.0,
    speed_gain: float = 1.0,
    heading_gain: float = 3.0,
) -> np.ndarray:
    """Unicycle ``(a, omega)`` that drives towards ``goal`` (m): speed and heading P-control.

    The speed target is ``min(cruise_speed, distance)`` (m/s) so the vehicle slows at the goal.
    """
    delta = np.asarray(goal, dtype=float) - x[:2]
    distance = float(np.hypot(*delta))
    heading_error = np.arctan2(delta[1], delta[0]) - x[2]
    heading_error = (heading_error + np.pi) % (2 * np.pi) - np.pi
    target_speed = min(cruise_speed, distance)
    return np.array([speed_gain * (target_speed - x[3]), heading_gain * heading_error])


def double_integrator_track(
    x: np.ndarray, target: float, position_gain: float = 1.0, damping_gain: float = 1.5
) -> np.ndarray:
    """PD acceleration (m/s^2) towards a target position (m), blind to the position limits."""
    return np.array([position_gain * (target - x[0]) - damping_gain * x[1]])
