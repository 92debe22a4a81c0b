"""Who drives: the learned controller (AC) or the safety controller (SC).

The rule-based :class:`MetaController` is a two-state machine with hysteresis (SBF-DRL's meta
controller, as a rule):

- **FSC** (switch to SC) at once, when the AC's proposed action has a margin below
  ``switch_threshold``, when no safe correction of it exists, or when the step had a fault;
- **RSC** (return to AC) only after every margin of the AC's proposals has stayed at or above
  ``recovery_threshold`` (with a correction available and no fault) for ``dwell_steps``
  consecutive steps, so that control does not chatter between the two.

Margins are in each constraint's own units, ``>= 0`` safe, and those of what the AC would
execute, also while the SC drives: they say whether handing control back would be safe. In
``switch`` style that is the AC's proposal; in ``hybrid`` style its correction, when one exists.
The shield judges them with the solver's tolerance first
(:func:`~shield.runtime.monitors.judged_margins`): a margin of round-off size below zero arrives
here as 0, satisfied, so that an optimal QP answer never hands over on its own rounding.

The hand-back must be reachable from the SC's own resting states, or a shield that stopped would
stay stopped. In ``hybrid`` style the correction is the QP's minimal one, and it holds every row
it corrects at margin exactly 0: a ``recovery_threshold`` above 0 could then be met only while the
filter is idle, that is, never while the AC pushes against a constraint. So a hybrid shield hands
back by :data:`HYBRID_SWITCHING`, whose recovery threshold is the switch threshold, 0: control
returns after ``dwell_steps`` steps in which a correction exists and satisfies every row (the
hysteresis is the dwell time). Wherever the SC's action keeps every row satisfied (its job), that
action is itself a feasible point of the QP, so a correction exists and every such step is calm:
control returns ``dwell_steps`` steps after the SC has brought the system to rest. In ``switch``
style the AC's own action is executed once it returns, so the margin band of
:class:`SwitchingConfig`'s defaults guards the return, and it is reached as soon as the AC
proposes an action with that much room. A learned switching policy (SBF-DRL's DDQN meta
controller) takes this rule's place through the :class:`SwitchingPolicy` protocol.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Protocol


class Mode(str, Enum):
    """Who drives: ``AC`` the learned (advanced) controller, ``SC`` the safety controller."""

    AC = "AC"
    SC = "SC"


class SwitchEvent(str, Enum):
    """A change of mode: ``FSC`` hands control to the SC, ``RSC`` returns it to the AC."""

    FSC = "FSC"
    RSC = "RSC"


@dataclass(frozen=True)
class SwitchingConfig:
    """Thresholds of the rule, in margin units (>= 0 safe), and the dwell time in steps.

    ``recovery_threshold >= switch_threshold`` gives the hysteresis band; ``dwell_steps >= 1``.
    The margins compared are the shield's judged margins (round-off below 0 judged 0, see the
    module docstring). The defaults suit ``switch`` style; ``hybrid`` takes
    :data:`HYBRID_SWITCHING`.
    """

    switch_threshold: float = 0.0
    recovery_threshold: float = 0.5
    dwell_steps: int = 10

    def __post_init__(self) -> None:
        if not (math.isfinite(self.switch_threshold) and math.isfinite(self.recovery_threshold)):
            raise ValueError("switch_threshold and recovery_threshold must be finite numbers")
        if self.recovery_threshold < self.switch_threshold:
            raise ValueError(
                f"recovery_threshold ({self.recovery_threshold}) must be at least "
                f"switch_threshold ({self.switch_threshold}), or control would chatter"
            )
        if not (isinstance(self.dwell_steps, int) and self.dwell_steps >= 1):
            raise ValueError(f"dwell_steps must be a positive integer, got {self.dwell_steps!r}")


HYBRID_SWITCHING = SwitchingConfig(switch_threshold=0.0, recovery_threshold=0.0, dwell_steps=10)
"""The rule of ``hybrid`` shields: to the SC when no correction exists (or it fails a row, or a
fault), back after 10 steps in which a correction exists and satisfies every row (see the
module docstring for why its recovery threshold is 0)."""


@dataclass(slots=True)
class SwitchDecision:
    """One step's decision.

    Attributes:
        mode: who drives this step.
        event: the switch this step made, or None.
        reason: why (the constraint under the threshold, "no safe correction", "fault", ...).
        calm_steps: consecutive steps, so far, that would allow a return to AC (SC mode only).
        lowest_margin: the smallest margin decided on (``-inf`` if one was NaN).
    """

    mode: Mode
    event: SwitchEvent | None
    reason: str
    calm_steps: int
    lowest_margin: float


class SwitchingPolicy(Protocol):
    """What decides the mode each step; the rule below or a learned policy.

    A policy that decides on the state as well (a learned one,
    :class:`~shield.runtime.learned_switching.LearnedMetaController`) also defines
    ``observe(state)``: the shield then calls it with the step's state (the float array the
    adapter gave) just before :meth:`decide`. The rule-based :class:`MetaController` has no
    ``observe`` and is called as before. Whatever the policy decides, the shield's hard rules
    stand above it (:mod:`shield.runtime.core`): no action the monitors reject is executed.
    """

    def reset(self) -> None:
        """Start an episode (in AC)."""

    def decide(
        self, margins: Mapping[str, float], correction_exists: bool = True, fault: bool = False
    ) -> SwitchDecision:
        """Decide this step's mode from the AC proposal's margins."""


_AC, _SC, _FSC, _RSC = Mode.AC, Mode.SC, SwitchEvent.FSC, SwitchEvent.RSC  # enum lookups cost


def _lowest(margins: Mapping[str, float]) -> tuple[float, str]:
    """The smallest margin and its constraint; a NaN margin counts as ``-inf`` (unsafe)."""
    lowest, name = math.inf, ""
    for key, value in margins.items():
        value = -math.inf if value != value else float(value)
        if value < lowest:
            lowest, name = value, key
    return lowest, name


class MetaController:
    """The rule-based switching policy (see the module docstring)."""

    def __init__(self, config: SwitchingConfig | None = None) -> None:
        self.config = config or SwitchingConfig()
        self.mode = _AC
        self._calm = 0

    def reset(self) -> None:
        """Start an episode: the AC drives."""
        self.mode = _AC
        self._calm = 0

    def decide(
        self, margins: Mapping[str, float], correction_exists: bool = True, fault: bool = False
    ) -> SwitchDecision:
        """Decide this step's mode.

        Args:
            margins: per constraint, the judged margin of what the AC would execute (its
                proposal, or in ``hybrid`` style its correction), >= 0 safe.
            correction_exists: whether a safe correction of the AC's action exists this step
                (in ``filter`` style: the QP was feasible).
            fault: whether this step had a fault (bad input, policy error, solver failure).
        """
        lowest, name = _lowest(margins)
        config = self.config
        if self.mode is _AC:
            if fault:
                return self._switch(_SC, _FSC, "fault", lowest)
            if not correction_exists:
                return self._switch(_SC, _FSC, "no safe correction", lowest)
            if lowest < config.switch_threshold:
                reason = f"{name} margin {lowest:.3g} < {config.switch_threshold:g}"
                return self._switch(_SC, _FSC, reason, lowest)
            return SwitchDecision(_AC, None, "", 0, lowest)
        calm = not fault and correction_exists and lowest >= config.recovery_threshold
        self._calm = self._calm + 1 if calm else 0
        if self._calm >= config.dwell_steps:
            reason = f"every margin >= {config.recovery_threshold:g} for {self._calm} steps"
            return self._switch(_AC, _RSC, reason, lowest)
        reason = f"recovering: {self._calm} of {config.dwell_steps} calm steps"
        return SwitchDecision(_SC, None, reason, self._calm, lowest)

    def _switch(self, mode: Mode, event: SwitchEvent, reason: str, lowest: float) -> SwitchDecision:
        calm = self._calm
        self.mode = mode
        self._calm = 0
        return SwitchDecision(mode, event, reason, calm, lowest)
