"""A two-axis ContinuousAction safety controller for an env whose action is the steering alone.

racetrack-v0's ContinuousAction has ``longitudinal: False``: the policy only steers, and the
ego's acceleration is 0 unless something else commands it. :class:`SteeringOnly` splits a
controller of ``(u_a, u_s)`` (the NMPC, the lane-keeping brake) into the env's action, ``[u_s]``,
and the acceleration it wants, which the highway adapter commands to the ego's actuators while
the safety controller drives (:mod:`shield.highway.actuator`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class SteeringOnly:
    """``controller``'s steering as the action, its acceleration as the pedal.

    Args:
        controller: ``state -> (u_a, u_s)`` in ``[-1, 1]^2``.
        acceleration_range: m/s^2, the map of ``u_a = -1, 1``.
        brake: m/s^2 (positive), the pedal when ``controller`` fails.
    """

    def __init__(
        self,
        controller: Callable[[np.ndarray], np.ndarray],
        acceleration_range: tuple[float, float],
        brake: float,
    ) -> None:
        self.controller = controller
        self.acceleration_range = tuple(float(v) for v in acceleration_range)
        self.brake = float(brake)
        self._last: tuple[bytes, np.ndarray] | None = None

    def reset(self) -> None:
        """A new episode: forget the last state's actions, and reset ``controller`` where it
        keeps a state of its own (the NMPC's warm start)."""
        self._last = None
        reset = getattr(self.controller, "reset", None)
        if callable(reset):
            reset()

    def _both(self, state: np.ndarray) -> np.ndarray:
        """The controller's ``(u_a, u_s)`` at ``state``, computed once per state."""
        key = np.asarray(state, dtype=float).tobytes()
        if self._last is None or self._last[0] != key:
            self._last = (key, np.asarray(self.controller(state), dtype=float).reshape(2))
        return self._last[1]

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """The action ``[u_s]``."""
        return self._both(state)[1:]

    def acceleration(self, state: np.ndarray) -> float:
        """The acceleration (m/s^2) the controller wants; braking at ``brake`` if it fails."""
        try:
            u_a = float(self._both(state)[0])
        except Exception:  # a failing SC must still brake, never crash the loop
            return -self.brake
        low, high = self.acceleration_range
        return low + (np.clip(u_a, -1.0, 1.0) + 1.0) * (high - low) / 2.0
