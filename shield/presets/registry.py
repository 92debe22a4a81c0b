"""Ready-made shields for known environments, by name; chosen automatically from the env.

A preset builds, for an environment instance, the shield and the state adapter that protect it:
``integrator-obstacles`` and ``integrator-agents`` (:mod:`shield.presets.integrators`),
``unicycle-learned-barrier`` (:mod:`shield.presets.unicycle`), ``highway-discrete``,
``highway-learned``, ``highway-learned-scene``, ``highway-learned-instead`` and
``highway-continuous`` (:mod:`shield.highway.presets`: highway-env with DiscreteMetaAction, the
same with the certified pair barrier, the same with the validated scene barrier as well, the
certified pair barrier in place of RSS's rule for the vehicles ahead, or ContinuousAction with
steering, on straight or curved roads), ``highway-junction`` (intersections and roundabouts), and
``highway-learned-mc`` (``highway-learned`` switched by the shipped learned meta-controller,
:mod:`shield.highway.meta_controller`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym

from shield.envs.integrators import MultiAgentIntegrators, SingleIntegratorObstacles
from shield.envs.unicycle import UnicycleObstacle
from shield.runtime.adapters import ObservationState, StateAdapter
from shield.runtime.core import STYLES, InterventionStyle, ShieldBase
from shield.runtime.meta_controller import SwitchingPolicy
from shield.runtime.multi_agent import MultiAgentShield

from .integrators import integrator_agents, integrator_obstacles
from .unicycle import unicycle_learned_barrier


@dataclass(frozen=True)
class Preset:
    """A ready-made shield: which environments it is for, and how to build it for one.

    Attributes:
        kind: what it is for, for messages ("SingleIntegratorObstacles", ...).
        matches: ``env -> bool``, whether it fits an environment.
        build: ``(env, style) -> (shield, state adapter)``.
    """

    kind: str
    matches: Callable[[gym.Env], bool]
    build: Callable[
        [gym.Env, InterventionStyle], tuple[ShieldBase | MultiAgentShield, StateAdapter]
    ]


def _observation_state(
    build: Callable[[gym.Env, InterventionStyle], ShieldBase | MultiAgentShield],
) -> Callable[[gym.Env, InterventionStyle], tuple[ShieldBase | MultiAgentShield, StateAdapter]]:
    return lambda env, style: (build(env, style), ObservationState())


def _is(kind: type) -> Callable[[gym.Env], bool]:
    return lambda env: isinstance(env.unwrapped, kind)


def _highway(name: str) -> Preset:
    """A highway-env preset, imported only when asked about (highway-env is slow to import).
    ``highway-learned-mc`` fits where ``highway-learned`` does."""

    def matches(env: gym.Env) -> bool:
        from shield.highway.presets import fits

        return fits(env, name.removesuffix("-mc"))

    def build(env: gym.Env, style: InterventionStyle):
        if name == "highway-learned-mc":
            from shield.highway.meta_controller import build_learned_mc

            return build_learned_mc(env, style)
        from shield.highway.presets import build_highway

        return build_highway(env, name, style)

    kind = (
        "highway-env (ContinuousAction)"
        if name == "highway-continuous"
        else "highway-env (DiscreteMetaAction)"
    )
    return Preset(kind, matches, build)


PRESETS: dict[str, Preset] = {
    "integrator-obstacles": Preset(
        "SingleIntegratorObstacles",
        _is(SingleIntegratorObstacles),
        _observation_state(integrator_obstacles),
    ),
    "integrator-agents": Preset(
        "MultiAgentIntegrators", _is(MultiAgentIntegrators), _observation_state(integrator_agents)
    ),
    "unicycle-learned-barrier": Preset(
        "UnicycleObstacle", _is(UnicycleObstacle), _observation_state(unicycle_learned_barrier)
    ),
    "highway-junction": _highway("highway-junction"),  # before highway-discrete: junctions
    "highway-discrete": _highway("highway-discrete"),
    "highway-continuous": _highway("highway-continuous"),
    "highway-learned": _highway("highway-learned"),  # after highway-discrete: never the default
    "highway-learned-mc": _highway("highway-learned-mc"),
    "highway-learned-scene": _highway("highway-learned-scene"),
    "highway-learned-instead": _highway("highway-learned-instead"),
}


def preset_for(env: gym.Env) -> str:
    """The preset name for ``env``; ``ValueError`` listing the presets when none fits."""
    name = next((n for n, preset in PRESETS.items() if preset.matches(env)), None)
    if name is None:
        raise ValueError(
            f"no preset knows {type(env.unwrapped).__name__}; presets: {sorted(PRESETS)}. "
            "Build a Shield for it (see the README), or pass --preset NAME"
        )
    return name


def chosen_preset(env: gym.Env, name: str | None = None) -> str:
    """The preset a shield of ``env`` is built from: ``name``, checked to fit ``env``, or (None)
    the one chosen for it. Builds nothing.

    Raises:
        ValueError: an unknown name, a preset for other environments, or none that fits.
    """
    name = name or preset_for(env)
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; presets: {sorted(PRESETS)}")
    preset = PRESETS[name]
    if not preset.matches(env):
        raise ValueError(
            f"preset {name!r} is for {preset.kind} environments, not "
            f"{type(env.unwrapped).__name__}; leave --preset out to choose one automatically"
        )
    return name


def make_preset(
    env: gym.Env,
    name: str | None = None,
    style: InterventionStyle = "hybrid",
    switching: SwitchingPolicy | None = None,
) -> tuple[ShieldBase | MultiAgentShield, StateAdapter]:
    """The shield and state adapter of preset ``name`` (default: chosen from ``env``).

    ``switching`` replaces the preset's switching policy (e.g. a
    :class:`~shield.runtime.learned_switching.LearnedMetaController`); it needs a single-agent
    preset in ``switch`` or ``hybrid`` style (``filter`` style does not switch).
    """
    name = chosen_preset(env, name)
    preset = PRESETS[name]
    if style not in STYLES:
        raise ValueError(f"style must be one of {STYLES}, got {style!r}")
    if switching is not None and not (
        callable(getattr(switching, "decide", None)) and callable(getattr(switching, "reset", None))
    ):
        raise TypeError("switching must be a switching policy, with reset() and decide(...)")
    if switching is not None and style == "filter":
        raise ValueError("style 'filter' does not switch; pass switching with 'switch' or 'hybrid'")
    shield, adapter = preset.build(env, style)
    if switching is not None:
        if isinstance(shield, MultiAgentShield):
            raise ValueError(f"preset {name!r} is multi-agent: give each agent's shield its own")
        shield.switching = switching
    return shield, adapter


def has_preset(env: gym.Env) -> bool:
    """Whether some preset knows ``env``."""
    return any(preset.matches(env) for preset in PRESETS.values())
