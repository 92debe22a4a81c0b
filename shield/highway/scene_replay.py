"""Recorded highway transitions rebuilt in highway-env, so that an adversarial search can move
the simulator's own state and step it: the successor of a perturbed state is the simulator's,
not a model's.

A transition of :mod:`~shield.highway.collection` is rebuilt by driving its episode again:
``highway-fast-v0`` reset at its density with its seed, the same policy seeded the same way,
up to the transition (:class:`Replay`); highway-env is deterministic for a seed, and
:func:`rebuild` checks every action and the scene it reaches against the recording. A copy of
the rebuilt simulator (:func:`step_copy`) steps the transition's meta-action with the pedal
released (the IDM baseline's commanded acceleration, :mod:`~shield.highway.actuator`, is not
part of the meta-action the monitors judge). A perturbed copy
(:func:`perturbed_copy`) moves the other vehicles within :data:`~controllers.highway.scene.RANGE`
along and across the lane and changes their speeds, and the ego's speed, in the simulator's
vehicles (the ego's target speed, a hidden state the 25 numbers do not show, stays). On
``highway-fast-v0``'s straight road the world's ``x, y`` are the lane's ``s, d``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.highway.scene import RANGE

from .actuator import command_acceleration
from .behavior_defaults import restore_behavior_defaults
from .collection import make_policy, traffic_env
from .dataset import scene_of
from .scene_reader import read_scene

_STEP = (1.0, 0.3, 0.5)  # m, m, m/s: one perturbation's scale along, across and in speed
_SCENE_TOLERANCE = 1e-6  # m, m/s: how closely a rebuilt scene must repeat the recorded one


@dataclass(frozen=True)
class Replay:
    """How to rebuild the simulator just before one recorded transition: the ``policy`` that
    drove it (:data:`~shield.highway.collection.POLICIES`), highway-env's ``vehicles_density``,
    the episode's reset ``seed`` and its meta-actions up to and including the transition's own
    (the last of ``actions``); ``scene`` is the recorded flat scene before the step, which the
    rebuilt one must repeat."""

    policy: str
    density: float
    seed: int
    actions: tuple[int, ...]
    scene: np.ndarray

    @property
    def action(self) -> int:
        """The transition's meta-action index."""
        return self.actions[-1]


def replays_of(arrays: Mapping[str, np.ndarray], rows: np.ndarray) -> tuple[Replay, ...]:
    """The :class:`Replay` of each of ``rows`` (indices or a boolean mask) of a transitions
    file's arrays (:mod:`~shield.highway.dataset`)."""
    indices = np.arange(len(arrays["action"]))[rows]
    replays = []
    episode, step = arrays["episode"], arrays["step"]
    for row in indices.tolist():
        same = (episode == episode[row]) & (step <= step[row])
        actions = arrays["action"][same][np.argsort(step[same], kind="stable")]
        replays.append(Replay(
            str(arrays["policies"][arrays["policy"][row]]), float(arrays["density"][row]),
            int(arrays["seed"][row]), tuple(int(a) for a in actions),
            scene_of(arrays["scene"][row]),
        ))  # fmt: skip
    return tuple(replays)


def rebuild(replay: Replay) -> Any:
    """The unwrapped highway-env environment in the state just before ``replay``'s transition;
    ``RuntimeError`` when its scene is not the recorded one (the episode did not repeat)."""
    env = traffic_env(replay.density)
    policy = make_policy(replay.policy, env)
    policy.seed(replay.seed)
    restore_behavior_defaults()  # another env in this process may have changed them
    observation, _ = env.reset(seed=replay.seed)
    for step, recorded in enumerate(replay.actions[:-1]):
        action = int(policy(observation))
        if action != recorded:
            _not_repeated(replay, f"step {step} chose {action}, the recording {recorded}")
        observation, *_ = env.step(action)
    scene = read_scene(env)
    if scene.shape != replay.scene.shape or not np.allclose(scene, replay.scene,
                                                            atol=_SCENE_TOLERANCE):  # fmt: skip
        _not_repeated(replay, f"the scene after {len(replay.actions) - 1} steps differs")
    return env.unwrapped


def _not_repeated(replay: Replay, what: str) -> None:
    raise RuntimeError(
        f"the {replay.policy} episode of seed {replay.seed} at density {replay.density} did not "
        f"repeat its recording ({what}): highway-env, the policy or the configuration differs "
        "from the one that collected the transitions"
    )


def _copy(env: Any) -> Any:
    """A deep copy of the unwrapped ``env`` with the ego's pedal released."""
    copied = copy.deepcopy(env)
    command_acceleration(copied.vehicle, None, 1.0 / copied.config["simulation_frequency"])
    return copied


def perturbed_copy(env: Any, rng: np.random.Generator, scale: float = 1.0) -> Any:
    """A deep copy of the unwrapped ``env`` with every other vehicle within ``RANGE`` of the ego
    moved by normal steps of ``scale`` times (1 m along, 0.3 m across, 0.5 m/s in speed, speed
    kept >= 0) and the ego's speed by ``scale`` times 0.5 m/s (>= 0); lanes re-assigned."""
    moved = _copy(env)
    ego = moved.vehicle
    for vehicle in moved.road.vehicles:
        if vehicle is not ego and abs(vehicle.position[0] - ego.position[0]) > RANGE:
            continue
        along, across, speed = rng.normal(size=3) * scale * np.array(_STEP)
        if vehicle is not ego:
            vehicle.position = vehicle.position + np.array([along, across])
        vehicle.speed = max(float(vehicle.speed) + speed, 0.0)
        vehicle.on_state_update()
    return moved


def step_copy(env: Any, action: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(scene, next_scene, crashed)``: the flat scenes of the unwrapped ``env`` and of a copy
    of it stepped by the meta-action ``action``, and whether the ego crashed in the step
    (``env`` itself is left as it was)."""
    scene = read_scene(env)
    stepped = _copy(env)
    stepped.step(action)
    return scene, read_scene(stepped), bool(stepped.vehicle.crashed)
