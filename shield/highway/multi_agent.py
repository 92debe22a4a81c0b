"""Several controlled vehicles (AVs) on highway-env: ``controlled_vehicles > 1`` with a
MultiAgentAction of DiscreteMetaAction, the action a Tuple with one meta-action per AV.

Every AV has its own RSS shield (:class:`~shield.highway.monitor.HighwayRSSMonitor` on its own
scene) inside a :class:`~shield.runtime.multi_agent.MultiAgentShield`, decided in AV order. The
joint state holds every AV's scene (:func:`read_joint_scene`); in AV ``j``'s scene the other AVs
take the rows right after its own, in AV order. The commit model (:func:`commit_rollout`) tells
the later AVs what an earlier one was cleared to do: AV ``i``'s executed meta-action is rolled out
with its own controller law, and its row in every later AV's scene is adjusted so that the later
AVs' monitors, which draw the others' worst-case envelopes, see it wherever that path takes it (a
lane change: anywhere between its lane and its target lane over the step); so no two AVs are cleared
into the same gap.

Layout of the joint state: ``[n, len_0, ..., len_{n-1}, scene_0, ..., scene_{n-1}]``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from controllers.highway.scene import HEADER, ROW, Scene

from .actuator import command_acceleration
from .adapter import HighwayAdapter
from .monitor import CandidateMonitor, HighwayRSSMonitor, highway_rss_parameters
from .scene_reader import read_scene


def read_joint_scene(env: gym.Env) -> np.ndarray:
    """Every controlled vehicle's scene, in the joint layout (see the module docstring)."""
    avs = list(env.unwrapped.controlled_vehicles)
    scenes = [read_scene(env, av, first=avs) for av in avs]
    return np.concatenate([[len(avs)], [len(s) for s in scenes], *scenes]).astype(float)


def agent_scene(joint: np.ndarray, agent: int) -> np.ndarray:
    """AV ``agent``'s scene (a view of the joint state); ``ValueError`` on a bad layout."""
    joint = np.asarray(joint, dtype=float)
    n = int(joint[0]) if joint.size else 0
    if not (n >= 1 and joint.size > n and 0 <= agent < n):
        raise ValueError(f"not a joint highway scene with an agent {agent}")
    lengths = joint[1 : 1 + n].astype(int)
    start = 1 + n + int(lengths[:agent].sum())
    if start + lengths[agent] > joint.size:
        raise ValueError("the joint highway scene is shorter than its lengths say")
    return joint[start : start + lengths[agent]]


class AgentMonitor(CandidateMonitor):
    """One AV's view of the joint state: ``monitor`` on AV ``agent``'s scene (its braking and
    pedal margins too, as :class:`~shield.highway.monitor.CandidateMonitor` derives them)."""

    def __init__(self, monitor: CandidateMonitor, agent: int) -> None:
        self.monitor, self.agent = monitor, agent
        self.names = monitor.names

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The AV's candidates' margins (see :class:`HighwayRSSMonitor`)."""
        return self.monitor.candidate_margins(agent_scene(state, self.agent), candidates)


class AgentController:
    """A highway safety controller (``__call__`` and ``acceleration`` on one scene) on AV
    ``agent``'s scene of the joint state."""

    def __init__(self, controller: Any, agent: int) -> None:
        self.controller, self.agent = controller, agent
        self.action = controller.action  # its constant meta-action, the emergency action
        if hasattr(controller, "maneuver_margins"):
            self.maneuver_margins = lambda state: controller.maneuver_margins(
                agent_scene(state, agent)
            )

    def __call__(self, state: np.ndarray) -> Any:
        """The controller's meta-action for the AV."""
        return self.controller(agent_scene(state, self.agent))

    def acceleration(self, state: np.ndarray) -> float:
        """The controller's commanded acceleration for the AV (m/s^2)."""
        return self.controller.acceleration(agent_scene(state, self.agent))


def commit_rollout(monitor: HighwayRSSMonitor) -> Any:
    """The commit model ``(joint, i, executed) -> joint`` (see the module docstring): AV ``i``'s
    executed meta-action is rolled out with ``monitor`` (its own controller law), and its row in
    every later AV's scene is set so that the worst-case envelope the later AV's monitor draws
    around it holds that path. Across the lane: a lateral speed whose sweep reaches the path at
    every step. Along it: a speed low enough (for an AV ahead, braking at the others' worst) or
    high enough (behind, speeding up at their worst) that the envelope still contains the path.
    """

    def commit(joint: np.ndarray, i: int, executed: np.ndarray) -> np.ndarray:
        joint = np.array(joint, dtype=float)
        own = Scene.from_state(agent_scene(joint, i))
        path = monitor.rollout(own, np.array([int(executed)]))[:, :, 0]  # (K+1, 4)
        t = np.arange(1, path.shape[0]) * own.sim_dt
        moved_s, moved_d = path[1:, 0] - path[0, 0], path[1:, 1] - path[0, 1]
        rss = highway_rss_parameters(own.sim_dt, monitor.safety_brake)[2]  # the others'

        # the sweep [d, d + v_d t] must reach the path: the steepest slope, on the side it goes
        slopes = moved_d / t
        lateral = float(slopes.max() if moved_d[-1] >= 0 else slopes.min())
        slowest = float(np.min((moved_s + 0.5 * rss.brake_max * t**2) / t))
        fastest = float(np.max((moved_s - 0.5 * rss.accel_max * t**2) / t))
        for j in range(i + 1, int(joint[0])):
            scene = agent_scene(joint, j)  # a view: written in place
            row = HEADER + ROW * (1 + i)  # AV i's row in AV j's scene
            if abs(lateral) > abs(scene[row + 3]):
                scene[row + 3] = lateral
            if scene[row] > 0:  # ahead of AV j: the braking envelope must stay behind the path
                scene[row + 2] = min(scene[row + 2], slowest)
            else:  # behind: the speeding-up envelope must stay ahead of it
                scene[row + 2] = max(scene[row + 2], fastest)
            scene[HEADER - 1] = i + 1  # known_intents: AVs 0..i, the first i + 1 rows
        return joint

    return commit


class MultiAgentHighwayAdapter(HighwayAdapter):
    """The state adapter for several AVs: the joint scene; each AV's pedal to its safety
    controller on the steps where it drives (as :class:`~shield.highway.adapter.HighwayAdapter`
    does for one)."""

    def __init__(self, controllers: list[AgentController]) -> None:
        super().__init__()
        self.controllers = controllers

    def _read(self, env: gym.Env) -> np.ndarray:
        """The joint scene."""
        return read_joint_scene(env)

    def record(self, env: gym.Env, info: Any) -> dict[str, Any]:
        """The first AV's per-step values, and how many AVs have crashed."""
        record = super().record(env, info)
        record["avs_crashed"] = sum(bool(v.crashed) for v in env.unwrapped.controlled_vehicles)
        return record

    def before_step(self, env: gym.Env, decision: Any) -> None:
        """Hand each AV's pedal to its safety controller when it drives this step."""
        base = env.unwrapped
        sim_dt = 1.0 / base.config["simulation_frequency"]
        for av, agent, controller in zip(
            base.controlled_vehicles, decision.agents, self.controllers, strict=True
        ):
            commanded = None
            if agent.mode.value == "SC" and self._state is not None:
                commanded = controller.acceleration(self._state)
            command_acceleration(av, commanded, sim_dt)
