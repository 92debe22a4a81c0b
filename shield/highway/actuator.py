"""The safety controller's direct line to the ego's actuators (an emergency-braking override).

highway-env's meta-actions set target speeds, and SLOWER cannot go below the lowest one (20 m/s
by default), so a safety controller acting through the action space alone could not brake to a
stop. :func:`command_acceleration` makes the ego's longitudinal acceleration the commanded one
at every simulation step of the next policy period (its steering controller still keeps the
lane), as an AEB unit overrides a driver. ``None`` hands the pedal back.

Once installed (the highway adapter does it before the first step), the override also caps the
ego's acceleration at :data:`ACCELERATION_CAP`, whoever drives. highway-env's speed controller is
proportional to the gap to the target speed, so a meta-action from well below its target speed
commands 10-20 m/s^2: after a stop, FASTER takes the ego from 1 to 22 m/s in one second, past
anything that cuts in meanwhile. The cap is an actuator limit, as in any car; at highway speeds
it hardly binds (FASTER from 20 m/s ends its second at 24.07 m/s instead of 24.15), and the
monitors predict it.
"""

from __future__ import annotations

import types
from typing import Any

from .scene_reader import read_scene

ACCELERATION_CAP = 6.0
"""m/s^2, the most the shielded ego accelerates (highway-env's other vehicles are clipped to 6)."""
PEDAL_FLAG = "_barrier_shield_acceleration"  # the vehicle attribute holding the command
_STEP = "_barrier_shield_sim_dt"  # and the one holding the simulation step (s)


def _overridden_act(vehicle: Any, action: Any = None) -> None:
    """The vehicle's own ``act``, then the commanded acceleration in place of its own (braking
    stops at standstill), either capped at :data:`ACCELERATION_CAP`. Bound to the vehicle as a
    method, so that a deep copy of the environment binds it to the copied vehicle (a closure
    would keep driving the original)."""
    type(vehicle).act(vehicle, action)
    if vehicle.crashed:
        return
    commanded = getattr(vehicle, PEDAL_FLAG, None)
    if commanded is not None:
        if commanded < 0:  # brake to a stop, not into reverse
            commanded = max(commanded, -max(vehicle.speed, 0.0) / getattr(vehicle, _STEP))
        vehicle.action["acceleration"] = commanded
    vehicle.action["acceleration"] = min(vehicle.action["acceleration"], ACCELERATION_CAP)


def _install(vehicle: Any, sim_dt: float) -> None:
    """Make the vehicle's ``act`` apply a commanded acceleration, once."""
    setattr(vehicle, _STEP, float(sim_dt))
    if hasattr(vehicle, PEDAL_FLAG):
        return
    setattr(vehicle, PEDAL_FLAG, None)
    vehicle.act = types.MethodType(_overridden_act, vehicle)


def command_acceleration(vehicle: Any, acceleration: float | None, sim_dt: float) -> None:
    """Command ``acceleration`` (m/s^2, signed) for the next policy period, or release."""
    _install(vehicle, sim_dt)
    setattr(vehicle, PEDAL_FLAG, None if acceleration is None else float(acceleration))


def controller_action(env: Any, controller: Any) -> Any:
    """Drive with a safety controller alone, as a baseline: its action for the scene of the
    env's ego, with the pedal handed to it for the step when it commands an acceleration
    (:class:`~controllers.highway.rule_based.RSSBrake`,
    :class:`~controllers.highway.rule_based.IDMFollower`; a controller without ``acceleration``,
    such as the NMPC, acts through its action only)::

        action = controller_action(env, IDMFollower(env.unwrapped.action_type.actions))
        env.step(action)
    """
    state = read_scene(env)
    vehicle = env.unwrapped.vehicle
    sim_dt = 1.0 / env.unwrapped.config["simulation_frequency"]
    acceleration = getattr(controller, "acceleration", None)
    command_acceleration(vehicle, None if acceleration is None else acceleration(state), sim_dt)
    return controller(state)
