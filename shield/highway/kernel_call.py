"""The compiled highway kernel's call (``_rss_margins.margins``), planned once per candidate set.

A :class:`KernelCall` gives the margins of fixed candidates at any scene: the kernel's fixed
arguments (the candidates' meta-action kinds, which margins in which columns, the monitors'
parameter vectors, the pair barrier's network) are packed into one plan when the scene's
simulation and policy steps are first seen, so that a decision costs the kernel one call with
the scene, the plan and the output. The kernel itself refuses a plan made for other steps (and
a state that is no contiguous float64 buffer); the call then plans again, or, where the kernel
cannot hold the scene (:func:`kernel_fits`), answers by its numpy fallback.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

try:
    from ._rss_margins import margins as compiled_margins
except ImportError:  # built without a C compiler: the numpy paths serve every call
    compiled_margins = None

KERNEL_MAX_STEPS = 255  # simulation steps per policy step the compiled kernel holds
KERNEL_MAX_CANDIDATES = 64  # candidates per call the compiled kernel holds
COMPUTED = ("rss_ahead", "rss_behind", "road", "boxes_ahead", "pair_barrier")
"""The margins the kernel computes, in its order (its ``C_`` enumeration)."""


def kernel_fits(state: np.ndarray, candidates: int) -> bool:
    """Whether the compiled kernels hold a call: at most :data:`KERNEL_MAX_CANDIDATES`
    candidates and :data:`KERNEL_MAX_STEPS` simulation steps per policy step."""
    sim_dt, policy_dt = float(state[0]), float(state[1])
    return (
        candidates <= KERNEL_MAX_CANDIDATES
        and sim_dt > 0
        and round(policy_dt / sim_dt) <= KERNEL_MAX_STEPS
    )


class KernelCall:
    """``state -> (N, k)``: the margins ``names`` (m, ``>= 0`` safe) of N fixed candidates.

    Args:
        names: the margins asked for, in the output's column order (each one of
            :data:`COMPUTED`).
        kinds: the candidates' meta-action kinds (``monitor.ACTION_KINDS`` numbers, float64).
        parameters: ``sim_dt -> vector``: the kernel's parameters for that simulation step (s),
            then, when ``pair_barrier`` is asked for, the pair parameters and the flat network.
        fallback: ``state -> (N, k)``, the same margins in numpy, where the kernel cannot serve.
    """

    def __init__(
        self,
        names: Sequence[str],
        kinds: np.ndarray,
        parameters: Callable[[float], np.ndarray],
        fallback: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        self._head = np.array(
            [len(kinds), *[names.index(n) if n in names else -1 for n in COMPUTED], *kinds],
            dtype=float,
        )
        self._shape = (len(kinds), len(names))
        self._parameters, self._fallback = parameters, fallback
        self._plan: np.ndarray | None = None

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """The margins at ``state`` (the flat highway scene)."""
        out = np.empty(self._shape)
        plan = self._plan
        if plan is not None and compiled_margins(state, plan, out):
            return out
        state = np.ascontiguousarray(state, dtype=float)
        if not kernel_fits(state, self._shape[0]):
            return self._fallback(state)
        sim_dt, policy_dt = float(state[0]), float(state[1])
        self._plan = np.concatenate([[sim_dt, policy_dt], self._head, self._parameters(sim_dt)])
        compiled_margins(state, self._plan, out)  # the plan is this state's: it serves
        return out
