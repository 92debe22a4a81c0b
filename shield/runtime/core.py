"""The shield's step: monitors, a correction, the meta-controller; and the shield for Box actions.

One step, as data (DESIGN.md): the learned controller (AC) proposes an action; every monitor
gives the proposal's margins (and, for continuous actions, its rows ``a·u <= b``); then, by
intervention style,

- ``filter``: the proposal is corrected minimally every step (the CBF-QP for Box actions, the
  best safe candidate for discrete ones); the safety controller (SC) acts on the steps where no
  correction exists;
- ``switch`` (simplex): the proposal passes untouched while the meta-controller keeps the AC in
  charge, and the SC acts otherwise;
- ``hybrid``: the proposal is corrected, and the meta-controller hands control to the SC when no
  correction exists (and back after its dwell time, :data:`~.meta_controller.HYBRID_SWITCHING`).

The switching policy judges margins with the QP solver's tolerance (an optimal answer's
round-off below 0 is satisfied: :func:`~.monitors.judged_margins`); the decision records them as
computed. The hard rules stand above the switching policy, whatever it is (a learned one may hand
control to the SC earlier or back later, never past them): the AC acts only on a step without a
fault, with a correction (``hybrid``), and whose action to execute (the proposal in ``switch``
style, the correction in ``hybrid``) has every judged margin ``>= 0``; otherwise the SC acts. A
switching policy with an ``observe(state)`` method is shown the state before each decision
(:class:`~.meta_controller.SwitchingPolicy`).

Faults (NaN or inf in the state or the proposal, a proposal of the wrong shape or outside the action
space, a monitor or solver error, an assessment over its time budget) never let the proposal
through: they are recorded in the decision and the SC acts. ``strict=True`` re-raises them instead,
for debugging. :class:`ShieldBase` holds this step; its subclasses say how a proposal is checked and
corrected (:class:`Shield` here, :class:`~shield.runtime.discrete.DiscreteShield` for Discrete and
MultiDiscrete actions).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from verifiers import CBFQPFilter, FilterConfig
from verifiers.qp import FilterResult, FilterStatus

from .decision import Decision, ShieldFault
from .meta_controller import HYBRID_SWITCHING, MetaController, Mode, SwitchingPolicy
from .monitors import Monitor, judged_margins

try:
    from ._finite import all_finite as _compiled_all_finite
except ImportError:  # built without a C compiler: numpy's dot product tests every state
    _compiled_all_finite = None

InterventionStyle = Literal["filter", "switch", "hybrid"]
_AC, _SC = Mode.AC, Mode.SC  # an enum member lookup costs a descriptor call
_SATISFIED = (0.0).__le__  # margin -> whether it is >= 0 (False for NaN)
_FLOAT = np.dtype(float)
STYLES = ("filter", "switch", "hybrid")


@dataclass(slots=True)
class Assessment:
    """A proposal judged by the monitors, and its correction.

    Attributes:
        proposed_margins: per constraint (monitor order), the proposal's margins.
        candidate: the corrected action, or None (none exists, or the style does not correct).
        candidate_margins: the correction's margins (None without one).
        solver_status: the correction's status (``optimal``, ``infeasible``, ... or
            ``not_run``).
        fault: a failure of the correction, or "".
        margins_of: ``action -> margins`` for any other action at this state (the SC's).
        tolerances: ``() -> tolerances``, per constraint (or one for all), how far below 0 a
            margin still counts as satisfied, in the constraint's units
            (:func:`~.monitors.judged_margins`): the QP solver's row tolerances for Box
            shields, 0 for discrete ones. Called only when some margin is negative.
    """

    proposed_margins: np.ndarray
    candidate: np.ndarray | None
    candidate_margins: np.ndarray | None
    solver_status: str
    fault: str
    margins_of: Callable[[np.ndarray], np.ndarray]
    tolerances: Callable[[], np.ndarray | float] = lambda: 0.0


def as_state(state: object) -> tuple[np.ndarray, str]:
    """The state as a flat float array, and a fault message if it is not numbers or not finite
    (the array is then NaN and must not be used)."""
    try:
        array = (
            state
            if type(state) is np.ndarray and state.dtype is _FLOAT
            else np.asarray(state, dtype=float)
        )
    except (TypeError, ValueError, OverflowError) as exc:
        return np.array([np.nan]), f"the state is not an array of numbers: {exc}"
    if not all_finite(array):
        return array, "the state contains NaN or inf"
    return array, ""


def all_finite(values: np.ndarray) -> bool:
    """Whether every entry is finite (the sum of the squares is: entries beyond 1e154 count as
    not); compiled for C-contiguous float64 arrays where built, else one dot product."""
    if _compiled_all_finite is not None and (finite := _compiled_all_finite(values)) is not None:
        return finite
    flat = values.ravel()
    return math.isfinite(flat.dot(flat))


class ShieldBase:
    """The step shared by every action kind (see the module docstring).

    Args:
        monitors: their constraint names must be distinct.
        safety_controller: ``state -> action``, the SC; it must always be able to act. If it
            raises or returns an invalid action, ``emergency_action`` acts, or else the SC's
            last good action is held (see :meth:`safety_action`).
        style: ``"filter"``, ``"switch"`` or ``"hybrid"``.
        switching: the switching policy (default: the rule-based :class:`MetaController`, with
            :data:`~.meta_controller.HYBRID_SWITCHING` in ``hybrid`` style).
        emergency_action: the last resort when the SC itself fails (validated at construction).
        strict: re-raise faults as :class:`ShieldFault` instead of recording them.
        time_budget_s: seconds the monitors and the correction may take per step; a step over
            budget is a fault (its late answer is discarded and the SC acts). None: no budget.

    Attributes:
        evidence: summaries of the certificates the monitors rest on (empty unless a preset or
            the user adds them), shown in the run's report.
    """

    def __init__(
        self,
        monitors: Sequence[Monitor],
        safety_controller: Callable[[np.ndarray], Any],
        style: InterventionStyle = "hybrid",
        switching: SwitchingPolicy | None = None,
        emergency_action: Any = None,
        strict: bool = False,
        time_budget_s: float | None = None,
    ) -> None:
        if style not in STYLES:
            raise ValueError(f"style must be one of {STYLES}, got {style!r}")
        if not monitors:
            raise ValueError("give at least one monitor")
        names = [name for monitor in monitors for name in monitor.names]
        if len(set(names)) != len(names):
            raise ValueError(f"constraint names must be distinct across monitors, got {names}")
        if time_budget_s is not None and not time_budget_s > 0:
            raise ValueError(f"time_budget_s must be positive seconds or None, got {time_budget_s}")
        if not callable(safety_controller):
            raise TypeError("safety_controller must be a callable state -> action")
        self.monitors = tuple(monitors)
        self.names = tuple(names)
        self.safety_controller = safety_controller
        self.style = style
        self.switching = switching or MetaController(
            HYBRID_SWITCHING if style == "hybrid" else None
        )
        self.emergency_action = emergency_action
        self.strict = strict
        self.time_budget_s = time_budget_s
        self._held: np.ndarray | None = None
        self._emergency: np.ndarray | None = None
        self.evidence: list[dict] = []

    # What each action kind provides.
    def validate_action(self, action: object) -> np.ndarray:
        """``action`` in this shield's array form; ``ValueError`` saying what is wrong if not."""
        raise NotImplementedError

    def assess(
        self, state: np.ndarray, action: np.ndarray, preferences: np.ndarray | None
    ) -> Assessment:
        """Judge ``action`` at ``state`` and correct it (when the style corrects)."""
        raise NotImplementedError

    def check_space(self, space: gym.Space) -> None:
        """Raise ``TypeError``/``ValueError`` when ``space`` is not the action space shielded."""
        raise NotImplementedError

    def env_action(self, executed: np.ndarray, space: gym.Space) -> Any:
        """The executed action in ``space``'s own form (dtype, int), for ``env.step``."""
        raise NotImplementedError

    def checked_safety_action(self, action: object) -> np.ndarray:
        """The SC's (or the emergency) action as executed; ``ValueError`` if it is unusable.
        Here: it must be a valid action (:meth:`validate_action`)."""
        return self.validate_action(action)

    # The step.
    def reset(self) -> None:
        """Start an episode: the AC drives (and no SC action is held), and a safety controller
        that keeps a state between steps (one with a ``reset()``, as the NMPC's warm start)
        forgets it, so that an episode's decisions never depend on the episodes before it."""
        self.switching.reset()
        self._held = None
        reset = getattr(self.safety_controller, "reset", None)
        if callable(reset):
            reset()

    def _check_emergency_action(self) -> None:
        """Validate the emergency action once, at construction (misuse is a ``ValueError``)."""
        if self.emergency_action is not None:
            try:
                self._emergency = self.checked_safety_action(self.emergency_action)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"emergency_action is not a usable action: {exc}") from exc

    def _named_or_nan(self, values: np.ndarray | None) -> dict[str, float]:
        """Margins by constraint name; NaN for every constraint when they could not be computed."""
        if values is None:
            return dict.fromkeys(self.names, float("nan"))
        return dict(zip(self.names, values.tolist(), strict=True))

    def _fault(self, message: str) -> str:
        if self.strict:
            raise ShieldFault(message)
        return message

    def _check_proposal(self, proposed: object) -> tuple[np.ndarray | None, str]:
        try:
            return self.validate_action(proposed), ""
        except (TypeError, ValueError, OverflowError) as exc:
            fault = self._fault(f"the proposed action is invalid: {exc}")
            try:  # kept for the record, when it is numbers at all
                return np.asarray(proposed, dtype=float), fault
            except (TypeError, ValueError, OverflowError):
                return None, fault

    def safety_action(self, state: np.ndarray) -> tuple[np.ndarray, str]:
        """The SC's action and a fault message if it failed.

        When the SC fails, the emergency action acts; without one, the SC's last good action
        of this episode is held. Only when neither exists (the SC fails on the episode's first
        step and no emergency action was given) does the step raise :class:`ShieldFault`:
        nothing known to be safe is left to do.
        """
        try:
            action = self.checked_safety_action(self.safety_controller(state))
        except Exception as exc:
            message = f"the safety controller failed: {type(exc).__name__}: {exc}"
            if self.strict or (self.emergency_action is None and self._held is None):
                raise ShieldFault(message) from exc
            if self._emergency is not None:
                return self._emergency, message
            return self._held, f"{message}; its last action is held"
        self._held = action
        return action, ""

    def _safety_margins(
        self,
        state: np.ndarray,
        executed: np.ndarray,
        assessment: Assessment | None,
        unknown: dict[str, float],
    ) -> dict[str, float]:
        """The margins of what drives while the SC acts: its maneuver's, when it reaches past
        the action space and says what they are (``maneuver_margins(state)``, in the shield's
        constraint order), else its action's; ``unknown`` when neither can be computed."""
        maneuver = getattr(self.safety_controller, "maneuver_margins", None)
        if maneuver is not None:
            try:
                return self._named_or_nan(np.asarray(maneuver(state), dtype=float).reshape(-1))
            except Exception:  # the record only: the SC's action already stands
                return self._named_or_nan(None)
        return (
            unknown if assessment is None else self._named_or_nan(assessment.margins_of(executed))
        )

    def _assess_guarded(
        self, state: np.ndarray, action: np.ndarray, preferences: np.ndarray | None
    ) -> tuple[Assessment | None, str]:
        """The assessment, or None and the fault (monitor error, solver fault, over budget)."""
        start = time.perf_counter() if self.time_budget_s is not None else 0.0
        try:
            assessment = self.assess(state, action, preferences)
        except ShieldFault:
            raise
        except Exception as exc:
            if self.strict:
                raise ShieldFault(f"a monitor failed: {exc}") from exc
            return None, f"a monitor failed: {type(exc).__name__}: {exc}"
        if self.time_budget_s is not None and (
            (elapsed := time.perf_counter() - start) > self.time_budget_s
        ):
            return None, self._fault(
                f"the assessment took {elapsed * 1e3:.3g} ms, over its budget of "
                f"{self.time_budget_s * 1e3:.3g} ms"
            )
        if assessment.fault:
            return assessment, self._fault(assessment.fault)
        return assessment, ""

    def _judged(
        self,
        assessment: Assessment | None,
        candidate: np.ndarray | None,
        proposed_named: dict[str, float],
        candidate_named: dict[str, float] | None,
    ) -> dict[str, float]:
        """The margins the switching policy decides on: the correction's when there is one,
        else the proposal's, judged with the assessment's tolerances (round-off below 0 is 0)."""
        if candidate is None:
            recorded = proposed_named
            margins = None if assessment is None else assessment.proposed_margins
        else:
            recorded, margins = candidate_named, assessment.candidate_margins
        if margins is None or all(map(_SATISFIED, recorded.values())):
            return recorded  # no assessment (NaN margins), or nothing to judge
        return self._named_or_nan(judged_margins(margins, assessment.tolerances()))

    def step(
        self,
        state: np.ndarray,
        proposed: object,
        policy_fault: str = "",
        preferences: np.ndarray | None = None,
        assessment: Assessment | None = None,
    ) -> Decision:
        """The executed action for ``state`` given the AC's ``proposed`` action.

        ``policy_fault`` reports a failure the caller saw while asking the AC (it raised): the
        step is then a fault and the SC acts. ``preferences`` (discrete shields) scores the
        candidate actions, higher preferred (e.g. the policy's Q-values). ``assessment``: the
        proposal's assessment at this state made elsewhere (a batch's, by
        :class:`~shield.runtime.vector.ShieldVectorWrapper`), used in place of :meth:`assess`
        (its fault, if any, is this step's; the time budget is not applied to it).
        """
        start = time.perf_counter()
        state, state_fault = as_state(state)
        if policy_fault:
            action, fault = None, self._fault(policy_fault)
        else:
            action, fault = self._check_proposal(proposed)
        if not fault and state_fault:
            fault = self._fault(state_fault)
        if fault:
            assessment = None
        elif assessment is None:
            assessment, fault = self._assess_guarded(state, action, preferences)
        elif assessment.fault:
            fault = self._fault(assessment.fault)
        named = self._named_or_nan
        if assessment is None:
            proposed_named = named(None)
            candidate, candidate_named, solver_status = None, proposed_named, "not_run"
        else:
            proposed_named = named(assessment.proposed_margins)
            candidate = None if fault else assessment.candidate
            if candidate is None:
                candidate_named = None
            elif assessment.candidate_margins is assessment.proposed_margins:  # the proposal
                candidate_named = proposed_named
            else:
                candidate_named = named(assessment.candidate_margins)
            solver_status = assessment.solver_status
        if self.style == "filter":  # corrects every step; the SC acts only without a correction
            mode = _AC if candidate is not None else _SC
            event, reason = None, ""
        else:
            switching = self.switching
            rule_based = type(switching) is MetaController  # fast paths below: the rule's
            observe = None if rule_based else getattr(switching, "observe", None)
            if observe is not None:  # a policy that decides on the state too (a learned one)
                try:
                    observe(state)
                except Exception as exc:
                    message = f"the switching policy failed: {type(exc).__name__}: {exc}"
                    fault = fault or self._fault(message)
            judged = self._judged(assessment, candidate, proposed_named, candidate_named)
            verdict = switching.decide(
                judged,
                correction_exists=self.style == "switch" or candidate is not None,
                fault=bool(fault),
            )
            mode, event, reason = verdict.mode, verdict.event, verdict.reason
            if mode is _AC and (fault or (candidate is None and self.style != "switch")):
                # a switching policy (a learned one, say) may not hand control to the AC here
                mode, event = _SC, None
                reason = f"{fault or 'no safe correction'} (overriding the switching policy)"
            elif (
                mode is _AC
                and not (rule_based and switching.config.switch_threshold >= 0.0)
                and not all(map(_SATISFIED, judged.values()))
            ):
                # nor execute an AC action the monitors reject (NaN is rejected); the rule with a
                # threshold >= 0 never does (it hands the AC a step only when its lowest judged
                # margin, NaN counted -inf, is at least the threshold), so it is not re-checked
                mode, event = _SC, None
                reason = "the AC's action fails a monitor (overriding the switching policy)"
        if mode is _AC and self.style == "switch":
            executed, executed_named = action, proposed_named
        elif mode is _AC:
            executed, executed_named = candidate, candidate_named
        else:
            executed, sc_fault = self.safety_action(state)
            executed_named = self._safety_margins(state, executed, assessment, proposed_named)
            if sc_fault:
                fault = f"{fault}; {sc_fault}" if fault else sc_fault
            reason = reason or fault or "no safe correction"
        intervened = executed is not action and (
            action is None or executed.shape != action.shape or executed.tolist() != action.tolist()
        )
        return Decision(
            mode,
            event,
            self.style,
            action,
            executed,
            proposed_named,
            executed_named,
            solver_status,
            fault,
            intervened,
            time.perf_counter() - start,
            reason,
        )


class Shield(ShieldBase):
    """The shield for continuous (Box) actions: the CBF-QP corrects the proposal.

    Args:
        monitors: continuous monitors (with rows).
        safety_controller: ``state -> action``; its action is clipped to the bounds.
        action_low, action_high: the action bounds (also the QP's box), shape ``(m,)``.
        filter_config: the QP's configuration; its bounds default to the action bounds.
        The other arguments are those of :class:`ShieldBase`.
    """

    def __init__(
        self,
        monitors: Sequence[Monitor],
        safety_controller: Callable[[np.ndarray], np.ndarray],
        action_low: np.ndarray,
        action_high: np.ndarray,
        style: InterventionStyle = "hybrid",
        filter_config: FilterConfig | None = None,
        switching: SwitchingPolicy | None = None,
        emergency_action: np.ndarray | None = None,
        strict: bool = False,
        time_budget_s: float | None = None,
    ) -> None:
        self.low = np.asarray(action_low, dtype=float).reshape(-1)
        self.high = np.asarray(action_high, dtype=float).reshape(-1)
        if self.low.shape != self.high.shape or (self.low > self.high).any():
            raise ValueError("action_low and action_high must have one shape and low <= high")
        self.m = self.low.size
        config = filter_config or FilterConfig(n_inputs=self.m, lower=self.low, upper=self.high)
        if config.n_inputs != self.m:
            raise ValueError(
                f"filter_config.n_inputs is {config.n_inputs}, the action has {self.m}"
            )
        super().__init__(
            monitors, safety_controller, style, switching, emergency_action, strict, time_budget_s
        )
        self.qp = CBFQPFilter(config)
        if (
            style == "hybrid"
            and isinstance(self.switching, MetaController)
            and self.switching.config.recovery_threshold > 0
        ):
            raise ValueError(
                f"in hybrid style the hand-back judges the QP's minimal correction, which holds "
                f"the rows it corrects at margin 0, so recovery_threshold "
                f"{self.switching.config.recovery_threshold:g} > 0 could never be met while the "
                f"policy pushes against a constraint; use recovery_threshold <= 0 (the dwell "
                f"time is the hysteresis, as in HYBRID_SWITCHING) or style='switch'"
            )
        self._low, self._high = self.low.tolist(), self.high.tolist()
        self._check_emergency_action()

    def validate_action(self, action: object) -> np.ndarray:
        """A float array of shape ``(m,)``, finite and within the bounds."""
        if type(action) is not np.ndarray or action.dtype != np.float64:
            action = np.asarray(action, dtype=float)
        if action.shape != (self.m,):
            action = action.reshape(-1)
            if action.shape != (self.m,):
                raise ValueError(f"it has shape {action.shape}, not ({self.m},)")
        for value, low, high in zip(action.tolist(), self._low, self._high, strict=True):
            if not low <= value <= high or value - value != 0.0:  # NaN fails both, inf the 2nd
                if not np.isfinite(action).all():
                    raise ValueError("it contains NaN or inf")
                raise ValueError("it is outside the action bounds")
        return action

    def checked_safety_action(self, action: object) -> np.ndarray:
        """The SC's (or the emergency) action clipped to the bounds; NaN or inf is refused."""
        action = np.asarray(action, dtype=float).reshape(self.m)
        if not all_finite(action):
            raise ValueError("it contains NaN or inf")
        return np.minimum(np.maximum(action, self.low), self.high)

    def _rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(self.monitors) == 1:
            A, b = self.monitors[0].rows(state)
        else:
            rows = [monitor.rows(state) for monitor in self.monitors]
            A, b = np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows])
        if not all_finite(A) or math.isnan(b.dot(b)):  # b = +inf is a row that never binds
            raise ValueError("the monitors' rows contain NaN or inf")
        return A, b

    def rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The monitors' rows ``A u <= b`` at ``state``, stacked in monitor order.

        Raises:
            ValueError: a row holds NaN or inf (``b = +inf`` excepted: a row that never binds).
        """
        return self._rows(state)

    def assess(
        self, state: np.ndarray, action: np.ndarray, preferences: np.ndarray | None = None
    ) -> Assessment:
        """The rows' margins of the proposal, and its QP correction (filter, hybrid)."""
        A, b = self._rows(state)
        if self.style not in ("filter", "hybrid"):
            return self.assessment(A, b, action)
        try:
            result = self.qp.solve(action, A, b)
        except Exception as exc:  # a solver error is a fault of this step, not a crash
            result = FilterResult.failure(FilterStatus.FAULT, f"{type(exc).__name__}: {exc}", 0)
        return self.assessment(A, b, action, result)

    def assessment(
        self, A: np.ndarray, b: np.ndarray, action: np.ndarray, result: FilterResult | None = None
    ) -> Assessment:
        """The assessment of ``action`` under the rows ``A u <= b``, with the QP's ``result``
        as its correction (None: no correction, as in ``switch`` style)."""
        assessment = Assessment(
            None, None, None, "not_run", "", lambda u: b - A @ u,
            lambda: self.qp.config.row_tolerances(b),
        )  # fmt: skip
        if result is not None:
            assessment.solver_status = result.status.value
            assessment.candidate, assessment.candidate_margins = result.action, result.margins
            if result.status is FilterStatus.FAULT:
                assessment.fault = f"the filter failed: {result.message}"
            elif result.backend == "unchanged":  # the proposal itself: its margins are known
                assessment.proposed_margins = result.margins
        if assessment.proposed_margins is None:
            assessment.proposed_margins = b - A @ action
        return assessment

    def check_space(self, space: gym.Space) -> None:
        """A Box of shape ``(m,)``."""
        if not isinstance(space, gym.spaces.Box):
            raise TypeError(
                f"Shield shields Box action spaces, got {type(space).__name__}; use "
                "DiscreteShield for Discrete/MultiDiscrete and MultiAgentShield for Tuple"
            )
        if space.shape != (self.m,):
            raise ValueError(f"the action space has shape {space.shape}, the shield ({self.m},)")

    def env_action(self, executed: np.ndarray, space: gym.Space) -> np.ndarray:
        """The action in the Box's dtype, clipped to its bounds."""
        return np.minimum(np.maximum(executed.astype(space.dtype), space.low), space.high)
