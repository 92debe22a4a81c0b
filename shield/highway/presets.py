"""The highway-env presets: the RSS shield of the meta-actions, with its adapter and its SC.

``highway-discrete`` fits any highway-env environment whose action type is DiscreteMetaAction
(highway-v0, highway-fast-v0, merge-v0, roundabout-v0, ...): a
:class:`~shield.discrete.DiscreteShield` over :class:`~shield.highway.monitor.HighwayRSSMonitor`,
the :class:`~controllers.highway.RSSBrake` safety controller (6 m/s^2, in lane) and the
:class:`~shield.highway.scene.HighwayAdapter` that gives it the pedal. Switching: the SC takes
over when no meta-action is safe, and hands back after two calm policy steps with every margin
at least 0.5 m.
"""

from __future__ import annotations

import gymnasium as gym

from controllers.highway import RSSBrake

from ..core import InterventionStyle
from ..discrete import DiscreteShield
from ..meta_controller import MetaController, SwitchingConfig
from .monitor import HighwayRSSMonitor
from .scene import HighwayAdapter

SAFETY_BRAKE = 6.0  # m/s^2, the safety controller's deceleration


def _action_type(env: gym.Env):
    try:
        from highway_env.envs.common.abstract import AbstractEnv
    except ImportError:
        return None
    base = env.unwrapped
    return base.action_type if isinstance(base, AbstractEnv) else None


def fits(env: gym.Env, name: str) -> bool:
    """Whether preset ``name`` fits ``env`` (by its action type)."""
    from highway_env.envs.common.action import DiscreteMetaAction

    action_type = _action_type(env)
    if name == "highway-discrete":
        return isinstance(action_type, DiscreteMetaAction)
    return False


def build_highway(env: gym.Env, name: str, style: InterventionStyle):
    """The shield and adapter of a highway preset."""
    names = env.unwrapped.action_type.actions
    controller = RSSBrake(names, SAFETY_BRAKE)
    shield = DiscreteShield(
        [HighwayRSSMonitor(names, SAFETY_BRAKE)],
        controller,
        env.action_space,
        style=style,
        switching=MetaController(SwitchingConfig(0.0, 0.5, 2)),
        emergency_action=controller.action,
    )
    return shield, HighwayAdapter(controller)
