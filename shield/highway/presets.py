"""The highway-env presets: the RSS shield of the meta-actions, with its adapter and its SC.

``highway-discrete`` fits any highway-env environment whose action type is DiscreteMetaAction
(highway-v0, highway-fast-v0, merge-v0, roundabout-v0, ...): a
:class:`~shield.runtime.discrete.DiscreteShield` over
:class:`~shield.highway.monitor.HighwayRSSMonitor`, the
:class:`~controllers.highway.rule_based.RSSFollower` safety controller (the largest pedal whose
margins hold, else braking at 6 m/s^2, in lane) and the
:class:`~shield.highway.adapter.HighwayAdapter` that gives it the pedal. Switching: the SC takes
over when no meta-action is safe, and hands back after two calm policy steps with every margin at
least 0.5 m.

``highway-junction`` fits the DiscreteMetaAction environments whose road has conflict zones
(intersection-v0, roundabout-v0: crossing or merging lanes), and is chosen for them: the same
shield with the conflict-zone yield rule beside RSS (:mod:`~shield.highway.junction`).

``highway-continuous`` fits highway-env's ContinuousAction with steering (with or without the
pedal; straight and curved roads, racetrack-v0 among them): the CBF-QP over
:class:`~shield.highway.continuous.HighwayContinuousMonitor` on the road state of
:mod:`~shield.highway.curved_road`, the NMPC safety controller; where the policy only steers,
the monitor's cruise control drives the pedal and the SC the steering and the pedal
(:class:`~controllers.highway.steering_only.SteeringOnly`).

``highway-learned`` (DiscreteMetaAction; with several controlled vehicles each AV has its own,
on its own scene, as under ``highway-discrete``) adds the certified pair barrier
(:class:`~shield.highway.pair_barrier.HighwayPairBarrierMonitor`) beside the RSS monitor: a
meta-action is safe when both hold. Its certificate is re-proven when the preset is built, and
is the shield's evidence. The two are one monitor
(:class:`~shield.highway.learned_monitor.HighwayLearnedMonitor`), their margins from one
compiled call.

``highway-learned-instead`` (where ``highway-learned`` fits) puts the certified pair barrier in
place of RSS's rule for the vehicles ahead: margins ``pair_barrier``, ``boxes_ahead`` (the boxes
never meet during the period), ``rss_behind`` and ``road``
(:mod:`~shield.highway.learned_monitor` says what replaces what, and why the rest stays). The
safety controller's braking is judged by the same margins.

``highway-learned-scene`` adds a third monitor to ``highway-learned``: the scene barrier over the
25-number state (:class:`~shield.highway.scene_monitor.HighwaySceneBarrierMonitor`), validated by
sampling and adversarial search, not certified. As one more monitor it can only make the shield
more cautious (it removes candidates, never adds one); its margin is logged with the others and
its validation record joins the evidence.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from controllers.highway.nmpc import HighwayNMPC
from controllers.highway.rule_based import LaneKeepingBrake, RSSFollower
from controllers.highway.steering_only import SteeringOnly
from shield.runtime.core import InterventionStyle, Shield
from shield.runtime.discrete import DiscreteShield
from shield.runtime.meta_controller import MetaController, SwitchingConfig
from shield.runtime.multi_agent import MultiAgentShield

from .adapter import HighwayAdapter
from .continuous import HighwayContinuousMonitor
from .curved_road import RoadStateAdapter
from .junction import ConflictZoneMonitor, JunctionAdapter, has_conflicts
from .learned_monitor import HighwayLearnedMonitor, Mode
from .monitor import PEDALS, HighwayRSSMonitor
from .multi_agent import AgentController, AgentMonitor, MultiAgentHighwayAdapter, commit_rollout
from .pair_barrier import HighwayPairBarrierMonitor
from .scene_monitor import HighwaySceneBarrierMonitor
from .situation import SAFETY_BRAKE

CONTINUOUS_BRAKE = 5.0  # m/s^2, the same for ContinuousAction (its default range is +-5)
LEARNED: dict[str, Mode] = {
    "highway-learned": "beside",
    "highway-learned-scene": "beside",
    "highway-learned-instead": "instead",
}
"""The presets with the certified pair barrier, and how it joins RSS."""


def _action_type(env: gym.Env):
    try:
        from highway_env.envs.common.abstract import AbstractEnv
    except ImportError:
        return None
    base = env.unwrapped
    return base.action_type if isinstance(base, AbstractEnv) else None


def fits(env: gym.Env, name: str) -> bool:
    """Whether preset ``name`` fits ``env`` (by its action type)."""
    from highway_env.envs.common.action import (
        ContinuousAction,
        DiscreteMetaAction,
        MultiAgentAction,
    )

    action_type = _action_type(env)
    if name == "highway-junction":
        return type(action_type) is DiscreteMetaAction and has_conflicts(env)
    if name in LEARNED or name == "highway-discrete":
        if isinstance(action_type, MultiAgentAction):
            return all(isinstance(t, DiscreteMetaAction) for t in action_type.agents_action_types)
        return isinstance(action_type, DiscreteMetaAction)
    if name == "highway-continuous":
        return (
            type(action_type) is ContinuousAction
            and action_type.lateral
            and not action_type.dynamical
        )
    return False


def build_highway(env: gym.Env, name: str, style: InterventionStyle):
    """The shield and adapter of a highway preset."""
    if name == "highway-continuous":
        return _build_continuous(env, style)
    action_type = env.unwrapped.action_type
    if name == "highway-junction":
        return _build_junction(env, style)
    if hasattr(action_type, "agents_action_types"):
        return _build_multi_agent(env, style, name)
    monitors = vehicle_monitors(HighwayRSSMonitor(action_type.actions, SAFETY_BRAKE), name)
    controller = _follower(action_type.actions, monitors)
    shield = _discrete_shield(monitors, controller, env.action_space, style)
    if name in LEARNED:
        shield.evidence = [m.evidence for m in monitors]
    return shield, HighwayAdapter(controller)


def vehicle_monitors(rss: HighwayRSSMonitor, name: str) -> list:
    """One vehicle's monitors under preset ``name``, on its own scene: ``highway-discrete``,
    the RSS monitor; ``highway-learned``, RSS and the certified pair barrier, both required (one
    monitor); ``highway-learned-scene``, the validated scene barrier as well;
    ``highway-learned-instead``, the pair barrier in place of RSS's rule ahead."""
    if name not in LEARNED:
        return [rss]
    monitors = [HighwayLearnedMonitor(rss, HighwayPairBarrierMonitor(rss), LEARNED[name])]
    if name == "highway-learned-scene":
        monitors.append(HighwaySceneBarrierMonitor(rss))
    return monitors


def _follower(action_names, monitors: list) -> RSSFollower:
    """The safety controller of a vehicle's meta-actions: the RSS follower, its braking and its
    pedal judged by the same monitors as the meta-actions."""
    if len(monitors) == 1:
        braking, pedal = monitors[0].braking_margins, monitors[0].pedal_margins
    else:

        def braking(state: np.ndarray) -> np.ndarray:
            return np.concatenate([m.braking_margins(state) for m in monitors])

        def pedal(state: np.ndarray) -> np.ndarray:
            return np.concatenate([m.pedal_margins(state) for m in monitors], axis=1)

    return RSSFollower(action_names, SAFETY_BRAKE, braking, PEDALS, pedal)


def _discrete_shield(monitors, controller, space: gym.Space, style: InterventionStyle):
    """One vehicle's shield of the meta-actions (switching back after two calm steps with
    every margin >= 0.5 m)."""
    return DiscreteShield(
        monitors,
        controller,
        space,
        style=style,
        switching=MetaController(SwitchingConfig(0.0, 0.5, 2)),
        emergency_action=controller.action,
    )


def _build_multi_agent(env: gym.Env, style: InterventionStyle, name: str):
    """A preset for several AVs: one shield per AV with its own monitors
    (:func:`vehicle_monitors`, on its own scene), decided in order, with the earlier AVs' lane
    changes committed (:mod:`shield.highway.multi_agent`)."""
    types = env.unwrapped.action_type.agents_action_types
    controllers, shields = [], []
    for i, (action_type, space) in enumerate(zip(types, env.action_space.spaces, strict=True)):
        monitors = vehicle_monitors(HighwayRSSMonitor(action_type.actions, SAFETY_BRAKE), name)
        controller = AgentController(_follower(action_type.actions, monitors), i)
        controllers.append(controller)
        agent_monitors = [AgentMonitor(m, i) for m in monitors]
        shields.append(_discrete_shield(agent_monitors, controller, space, style))
    commit = commit_rollout(HighwayRSSMonitor(types[0].actions, SAFETY_BRAKE))
    shield = MultiAgentShield(shields, commit)
    if name in LEARNED:
        shield.evidence = [m.evidence for m in monitors]
    return shield, MultiAgentHighwayAdapter(controllers)


def _build_junction(env: gym.Env, style: InterventionStyle):
    """``highway-junction``: the RSS monitor on the scene and the conflict-zone yield rule
    (:mod:`~shield.highway.junction`), the follower judged by both."""
    action_type = env.unwrapped.action_type
    rss = HighwayRSSMonitor(action_type.actions, SAFETY_BRAKE, crossing_by_zones=True)
    monitors = [AgentMonitor(rss, 0), ConflictZoneMonitor(rss)]
    controller = _follower(action_type.actions, monitors)
    return _discrete_shield(monitors, controller, env.action_space, style), JunctionAdapter(
        controller
    )


def _build_continuous(env: gym.Env, style: InterventionStyle):
    """``highway-continuous``: the CBF-QP over the continuous RSS monitor on the road state
    (curved roads included), the NMPC SC; where the policy only steers, the SC's acceleration
    and the monitor's cruise control drive the pedal."""
    action_type = env.unwrapped.action_type
    accel, steer = tuple(action_type.acceleration_range), tuple(action_type.steering_range)
    brake = min(CONTINUOUS_BRAKE, -accel[0])
    longitudinal = bool(action_type.longitudinal)
    monitor = HighwayContinuousMonitor(accel, steer, brake, longitudinal)
    fallback = LaneKeepingBrake(accel, steer, brake)
    nmpc = HighwayNMPC(accel, steer, brake, fallback=fallback)
    controller, emergency, adapter = nmpc, fallback.emergency_action, RoadStateAdapter()
    if not longitudinal:
        controller = SteeringOnly(nmpc, accel, brake)
        emergency = fallback.emergency_action[1:]
        adapter = RoadStateAdapter(controller, monitor.pedal)
    size = len(emergency)
    shield = Shield(
        [monitor],
        controller,
        -np.ones(size),
        np.ones(size),
        style=style,
        switching=MetaController(SwitchingConfig(0.0, 0.0, 2)),
        emergency_action=emergency,
    )
    return shield, adapter
