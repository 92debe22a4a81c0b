"""The presets of the integrator reference environments: ``integrator-obstacles`` for
:class:`~shield.envs.integrators.SingleIntegratorObstacles` and ``integrator-agents`` for
:class:`~shield.envs.integrators.MultiAgentIntegrators`, for every action type they have (Box: a
CBF-QP on ``h = |p - c|^2 - r^2``; Discrete and MultiDiscrete: the discrete-time condition on
the predicted next position). Both safety controllers stop (velocity zero), which keeps every
barrier of a single integrator constant, so it is always safe.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from shield.envs.integrators import action_velocity
from shield.runtime.core import InterventionStyle, Shield, ShieldBase
from shield.runtime.discrete import DiscreteShield
from shield.runtime.monitors import BarrierMonitor, DiscreteBarrierMonitor
from shield.runtime.multi_agent import MultiAgentShield
from verifiers import ControlAffineSystem, DiscreteTimeBarrier, HighOrderCBF, SafetyFilter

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
    """The shield of :class:`~shield.envs.integrators.SingleIntegratorObstacles` (all actions)."""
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
    """The shield of :class:`~shield.envs.integrators.MultiAgentIntegrators`.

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
