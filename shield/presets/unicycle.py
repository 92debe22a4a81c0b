"""The preset of the unicycle reference environment: ``unicycle-learned-barrier``, the shield
that the shipped certified learned barrier guards."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np

from shield.runtime.core import InterventionStyle, Shield, ShieldBase
from shield.runtime.discrete import DiscreteShield


def unicycle_learned_barrier(env: gym.Env, style: InterventionStyle = "hybrid") -> ShieldBase:
    """The shield of :class:`~shield.envs.unicycle.UnicycleObstacle`: the shipped certified
    learned barrier (``controllers/models/unicycle_barrier.json``, made by
    ``examples/learn_unicycle_barrier.py``), its CBF row for Box actions and its discrete-time
    check for Discrete ones; the safety controller is the barrier's best input. The
    certificate's summary is the shield's evidence."""
    from shield.envs.unicycle import CERTIFICATE, DISCRETE_ACTIONS, nearest_discrete_action
    from shield.runtime.learned_barrier import (
        LearnedBarrierMonitor,
        best_input_controller,
        certificate_summary,
        discrete_learned_monitor,
        load_certified_barrier,
    )
    from shield.runtime.monitors import Monitor

    certificate = json.loads(CERTIFICATE.read_text())
    posed = env.unwrapped.problem  # the shield guards this problem, and no other
    # ... and its {B >= 0} must be proven inside the domain, where the guarantee holds
    problem, barrier, alpha = load_certified_barrier(certificate, problem=posed,
                                                     require_invariant=True)  # fmt: skip
    best = best_input_controller(problem, barrier)
    space = env.action_space
    shield: ShieldBase
    if isinstance(space, gym.spaces.Box):
        monitor: Monitor = LearnedBarrierMonitor(problem, barrier, alpha)
        shield = Shield([monitor], best, space.low, space.high, style=style)
    else:
        monitor = discrete_learned_monitor(problem, barrier, DISCRETE_ACTIONS, env.unwrapped.dt)

        def nearest(state: np.ndarray) -> int:
            return nearest_discrete_action(best(state))

        shield = DiscreteShield([monitor], nearest, space, style=style)
    shield.evidence = [certificate_summary(certificate)]
    return shield
