"""The learned meta-controller for the ``highway-learned`` shield, and the ``highway-learned-mc``
preset that uses it.

Its input (:class:`~shield.runtime.learned_switching.SwitchingInputs`): SBF-DRL's 25-number state
(:func:`~shield.highway.transitions.sbf_state`; presence, then ``x, y`` in m, ``vx, vy`` in m/s,
the others relative to the ego) divided by :data:`FEATURE_SCALE`; the margins of the AC's
action under the four monitors of ``highway-learned`` (:data:`MARGIN_NAMES`, metres, >= 0 safe)
clipped to +-:data:`MARGIN_CLIP` m; and the mode. The shipped file,
``controllers/models/meta_controller.npz``, is ``examples/train_meta_controller.py``'s output
with its defaults (trained in ``switch`` style, :mod:`~shield.highway.meta_env`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

from controllers.highway.scene import Scene
from shield.runtime.core import InterventionStyle, ShieldBase
from shield.runtime.learned_switching import LearnedMetaController, SwitchingInputs
from shield.runtime.multi_agent import MultiAgentShield

from .adapter import HighwayAdapter
from .multi_agent import agent_scene
from .presets import build_highway
from .transitions import STATE_VEHICLES, sbf_state

DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "controllers/models/meta_controller.npz"
MARGIN_NAMES = ("rss_ahead", "rss_behind", "road", "pair_barrier")
MARGIN_CLIP = 10.0  # m
FEATURE_SCALE = np.tile([1.0, 100.0, 10.0, 30.0, 5.0], STATE_VEHICLES)
"""Per feature of :func:`~shield.highway.transitions.sbf_state`: presence 1, ``x`` 100 m,
``y`` 10 m, ``vx`` 30 m/s, ``vy`` 5 m/s."""
INPUTS = SwitchingInputs(FEATURE_SCALE, MARGIN_NAMES, MARGIN_CLIP)


def highway_features(state: np.ndarray) -> np.ndarray:
    """The 25-number SBF-DRL state of the shield's state (the flat scene)."""
    return sbf_state(Scene.from_state(state))


def load_meta_controller(
    path: str | Path = DEFAULT_MODEL,
    features: Callable[[np.ndarray], np.ndarray] = highway_features,
) -> LearnedMetaController:
    """The learned meta-controller saved at ``path`` (default: the shipped one), reading the
    shield's state with ``features`` (default: the highway scene's 25 numbers; one AV's of a
    joint state for several); ``ValueError`` when the file is not one for ``highway-learned``'s
    monitors."""
    controller = LearnedMetaController.load(path, features)
    if controller.inputs.margin_names != MARGIN_NAMES or controller.inputs.feature_scale.shape != (
        FEATURE_SCALE.size,
    ):
        raise ValueError(
            f"{path} decides on {list(controller.inputs.margin_names)} and "
            f"{controller.inputs.feature_scale.size} features; highway-learned gives "
            f"{list(MARGIN_NAMES)} and {FEATURE_SCALE.size}"
        )
    return controller


def build_learned_mc(env: gym.Env, style: InterventionStyle) -> tuple[ShieldBase, HighwayAdapter]:
    """``highway-learned-mc``: ``highway-learned`` with the shipped learned meta-controller."""
    if style == "filter":
        raise ValueError(
            "highway-learned-mc switches between the policy and the safety controller; use "
            "style 'switch' (as it was trained) or 'hybrid', not 'filter'"
        )
    shield, adapter = build_highway(env, "highway-learned", style)
    if isinstance(shield, MultiAgentShield):  # several AVs: each its own, on its own scene
        for i, own in enumerate(shield.shields):
            own.switching = load_meta_controller(features=lambda joint, i=i: highway_features(
                agent_scene(joint, i)))  # fmt: skip
    else:
        shield.switching = load_meta_controller()
    return shield, adapter
