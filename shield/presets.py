"""Ready-made shields for known environments, by name; chosen automatically from the env.

A preset builds, for an environment instance, the shield and the state adapter that protect it.
``integrator-obstacles`` serves :class:`~shield.envs.SingleIntegratorObstacles` and
``integrator-agents`` :class:`~shield.envs.MultiAgentIntegrators`, for every action type they
have (Box: a CBF-QP on ``h = |p - c|^2 - r^2``; Discrete and MultiDiscrete: the discrete-time
condition on the predicted next position). Both safety controllers stop (velocity zero), which
keeps every barrier of a single integrator constant, so it is always safe. ``highway-discrete``
(:mod:`shield.highway.presets`) serves highway-env with DiscreteMetaAction.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from verifiers import ControlAffineSystem, DiscreteTimeBarrier, HighOrderCBF, SafetyFilter

from .adapters import ObservationState, StateAdapter
from .core import STYLES, InterventionStyle, Shield, ShieldBase
from .discrete import DiscreteShield
from .envs import MultiAgentIntegrators, SingleIntegratorObstacles, action_velocity
from .monitors import BarrierMonitor, DiscreteBarrierMonitor
from .multi_agent import MultiAgentShield
from .unicycle_env import UnicycleObstacle

GAIN = 1.0  # class-K gain of the continuous barriers, 1/s
GAMMA = 0.5  # the largest fraction of a discrete barrier lost per step

Barrier = tuple[str, Callable]  # (name, h(x) for numpy arrays or casadi symbols)


def _integrator_system(n_state: int, agent: int) -> ControlAffineSystem:
    """``x' = g u``: ``u`` is the velocity of the agent whose position is ``x[2a:2a+2]``."""
    import casadi as ca

    x = ca.SX.sym("x", n_state)
    g = ca.SX.zeros(n_state, 2)
    g[2 * agent, 0] = g[2 * agent + 1, 1] = 1.0
    return ControlAffineSystem.from_casadi(x, ca.SX.zeros(n_state, 1), g, "integrator")


def _agent_shield(
    space: gym.Space,
    barriers: list[Barrier],
    n_state: int,
    agent: int,
    dt: float,
    action_type: str,
    style: InterventionStyle,
    gain: float,
) -> ShieldBase:
    """One agent's shield: a CBF-QP for Box actions, candidate checks for discrete ones."""
    if isinstance(space, gym.spaces.Box):
        system = _integrator_system(n_state, agent)
        cbfs = [HighOrderCBF(system, h, gain, name=name) for name, h in barriers]
        monitor = BarrierMonitor(SafetyFilter(system, cbfs))
        return Shield([monitor], lambda state: np.zeros(2), space.low, space.high, style=style)

    def predict(state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        next_states = np.repeat(state[None], len(candidates), axis=0)
        next_states[:, 2 * agent : 2 * agent + 2] += dt * action_velocity(action_type, candidates)
        return next_states

    stay = 4 if isinstance(space, gym.spaces.Discrete) else np.array([1, 1])
    monitor = DiscreteBarrierMonitor(
        [DiscreteTimeBarrier(h, GAMMA, name=name, vectorised=True) for name, h in barriers],
        predict,
    )
    return DiscreteShield([monitor], lambda state: stay, space, style=style)


def _column(x, i: int):
    """Component ``i`` of one state (casadi or 1-D numpy) or of a batch ``(N, n)``."""
    return x[..., i] if isinstance(x, np.ndarray) else x[i]


def integrator_obstacles(env: gym.Env, style: InterventionStyle = "hybrid") -> ShieldBase:
    """The shield of :class:`~shield.envs.SingleIntegratorObstacles` (any action type)."""
    base = env.unwrapped
    barriers = [
        (
            f"obstacle_{i}",
            lambda x, o=o: (_column(x, 0) - o.x) ** 2 + (_column(x, 1) - o.y) ** 2 - o.radius**2,
        )
        for i, o in enumerate(base.obstacles)
    ]
    return _agent_shield(env.action_space, barriers, 2, 0, base.dt, base.action_type, style, GAIN)


def integrator_agents(env: gym.Env, style: InterventionStyle = "hybrid") -> MultiAgentShield:
    """The shield of :class:`~shield.envs.MultiAgentIntegrators`.

    Box actions: reciprocal barriers, each agent of a pair takes half the class-K term, so the
    pair's condition holds when both are shielded. Discrete actions: the agents are decided in
    order, each against the earlier agents' committed next positions.
    """
    base = env.unwrapped
    n, reach = base.n_agents, (2 * base.agent_radius) ** 2
    box = isinstance(env.action_space.spaces[0], gym.spaces.Box)

    def separation(i: int, j: int) -> Callable:
        return lambda x: (
            (_column(x, 2 * i) - _column(x, 2 * j)) ** 2
            + (_column(x, 2 * i + 1) - _column(x, 2 * j + 1)) ** 2
            - reach
        )

    shields = [
        _agent_shield(
            env.action_space.spaces[i],
            [(f"agent_{j}", separation(i, j)) for j in range(n) if j != i],
            2 * n,
            i,
            base.dt,
            base.action_type,
            style,
            GAIN / 2,
        )
        for i in range(n)
    ]
    if box:
        return MultiAgentShield(shields)

    def commit(state: np.ndarray, agent: int, executed: np.ndarray) -> np.ndarray:
        state = state.copy()
        state[2 * agent : 2 * agent + 2] += base.dt * action_velocity(base.action_type, executed)
        return state

    return MultiAgentShield(shields, commit)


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
    """A highway-env preset, imported only when asked about (highway-env is slow to import)."""

    def matches(env: gym.Env) -> bool:
        from .highway.presets import fits

        return fits(env, name)

    def build(env: gym.Env, style: InterventionStyle):
        from .highway.presets import build_highway

        return build_highway(env, name, style)

    kind = (
        "highway-env (DiscreteMetaAction)"
        if name == "highway-discrete"
        else "highway-env (ContinuousAction)"
    )
    return Preset(kind, matches, build)


def unicycle_learned_barrier(env: gym.Env, style: InterventionStyle = "hybrid") -> ShieldBase:
    """The shield of :class:`~shield.unicycle_env.UnicycleObstacle`: the shipped certified
    learned barrier (``controllers/models/unicycle_barrier.json``, made by
    ``examples/learn_unicycle_barrier.py``), its CBF row for Box actions and its discrete-time
    check for Discrete ones; the safety controller is the barrier's best input. The
    certificate's summary is the shield's evidence."""
    from .learned_barrier import (
        LearnedBarrierMonitor,
        best_input_controller,
        certificate_summary,
        discrete_learned_monitor,
        load_certified_barrier,
    )
    from .monitors import Monitor
    from .unicycle_env import CERTIFICATE, DISCRETE_TURN_RATES

    certificate = json.loads(CERTIFICATE.read_text())
    problem, barrier, alpha = load_certified_barrier(certificate)
    best = best_input_controller(problem, barrier)
    space = env.action_space
    shield: ShieldBase
    if isinstance(space, gym.spaces.Box):
        monitor: Monitor = LearnedBarrierMonitor(problem, barrier, alpha)
        shield = Shield([monitor], best, space.low, space.high, style=style)
    else:
        monitor = discrete_learned_monitor(problem, barrier, DISCRETE_TURN_RATES, env.unwrapped.dt)

        def nearest(state: np.ndarray) -> int:
            return int(np.argmin(np.abs(DISCRETE_TURN_RATES[:, 0] - best(state)[0])))

        shield = DiscreteShield([monitor], nearest, space, style=style)
    shield.evidence = [certificate_summary(certificate)]
    return shield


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
    "highway-discrete": _highway("highway-discrete"),
    "highway-continuous": _highway("highway-continuous"),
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


def make_preset(
    env: gym.Env, name: str | None = None, style: InterventionStyle = "hybrid"
) -> tuple[ShieldBase | MultiAgentShield, StateAdapter]:
    """The shield and state adapter of preset ``name`` (default: chosen from ``env``)."""
    name = name or preset_for(env)
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; presets: {sorted(PRESETS)}")
    preset = PRESETS[name]
    if not preset.matches(env):
        raise ValueError(
            f"preset {name!r} is for {preset.kind} environments, not "
            f"{type(env.unwrapped).__name__}; leave --preset out to choose one automatically"
        )
    if style not in STYLES:
        raise ValueError(f"style must be one of {STYLES}, got {style!r}")
    return preset.build(env, style)


def has_preset(env: gym.Env) -> bool:
    """Whether some preset knows ``env``."""
    return any(preset.matches(env) for preset in PRESETS.values())
