"""The state adapter for highway-env: the scene each step, the report's per-step values, and the
safety controller's pedal."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from .actuator import command_acceleration
from .outcomes import positions, step_record
from .scene_reader import read_scene


class HighwayAdapter:
    """The state adapter for highway-env: the scene of the first controlled vehicle.

    With a safety ``controller`` that has ``acceleration(state)`` (see
    :mod:`controllers.highway.rule_based`), :meth:`before_step` commands that acceleration to the
    ego's actuators on the steps where the safety controller drives
    (:func:`~shield.highway.actuator.command_acceleration`); on the others it commands
    ``pedal(state)`` (m/s^2) where one is given (a cruise control, for a policy without a
    pedal), or releases them.
    """

    def __init__(
        self, controller: Any = None, pedal: Callable[[np.ndarray], float] | None = None
    ) -> None:
        self.controller = controller
        self.pedal = pedal
        self._state: np.ndarray | None = None
        self._before: dict[int, np.ndarray] | None = None

    def state(self, env: gym.Env, observation: Any, info: Any) -> np.ndarray:
        """The flat scene (layout: :mod:`controllers.highway.scene`)."""
        self._state = self._read(env)
        self._before = positions(env)
        return self._state

    def _read(self, env: gym.Env) -> np.ndarray:
        """The state this adapter gives: the first controlled vehicle's scene."""
        return read_scene(env)

    def record(self, env: gym.Env, info: Any) -> dict[str, Any]:
        """Per-step values for the report: lane, time to collision, collision fault (judged by
        the motion since the scene was last read, the step's start)."""
        return step_record(env, bool(info.get("crashed", False)), self._before)

    def before_step(self, env: gym.Env, decision: Any) -> None:
        """Hand the pedal to the safety controller when it drives this step, else to the
        cruise control ``pedal`` or release."""
        base = env.unwrapped
        sim_dt = 1.0 / base.config["simulation_frequency"]
        commanded = None
        if self._state is not None:
            if self.controller is not None and decision.mode.value == "SC":
                commanded = self.controller.acceleration(self._state)
            elif self.pedal is not None:
                commanded = self.pedal(self._state)
        command_acceleration(base.vehicle, commanded, sim_dt)
