"""The shield's step for continuous (Box) actions: monitors, the CBF-QP, the meta-controller.

One step, as data (DESIGN.md): the learned controller (AC) proposes an action; every monitor
gives its rows ``a·u <= b`` and the proposal's margins; then, by intervention style,

- ``filter``: the QP corrects the proposal minimally every step; the safety controller (SC)
  acts on the steps where no correction exists;
- ``switch`` (simplex): the proposal passes untouched while the meta-controller keeps the AC in
  charge, and the SC acts otherwise;
- ``hybrid``: the QP corrects the proposal, and the meta-controller hands control to the SC
  when no correction exists (and back after its dwell time).

Faults (NaN or inf in the state or the proposal, a proposal of the wrong shape or outside the
action bounds, a monitor or solver error) never let the proposal through: they are recorded in
the decision and the SC acts. ``strict=True`` re-raises them instead, for debugging.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from verifiers import CBFQPFilter, FilterConfig

from .meta_controller import MetaController, Mode, SwitchEvent, SwitchingPolicy
from .monitors import Monitor

InterventionStyle = Literal["filter", "switch", "hybrid"]
STYLES = ("filter", "switch", "hybrid")


@dataclass(frozen=True, eq=False)
class Decision:
    """What the shield did in one step (the ``info["shield"]`` record).

    Attributes:
        mode: who drove (``AC`` or ``SC``); event: ``FSC``/``RSC`` when the mode changed.
        style: the intervention style. proposed: the AC's action as given (None if unusable).
        executed: the action sent to the environment (always finite, within the bounds).
        margins: per constraint, the proposal's margin (>= 0 safe; NaN when not computable).
        executed_margins: per constraint, the executed action's margin.
        solver_status: the QP's status, or ``"not_run"``. fault: what went wrong, or "".
        intervened: whether ``executed`` differs from ``proposed``. latency_s: seconds.
        reason: why the mode is what it is (the meta-controller's reason, or the fault).

    Two decisions are equal when everything but the latency is (so that an environment whose
    ``info`` carries decisions stays deterministic for Gymnasium's checker).
    """

    mode: Mode
    event: SwitchEvent | None
    style: str
    proposed: np.ndarray | None
    executed: np.ndarray
    margins: dict[str, float]
    executed_margins: dict[str, float]
    solver_status: str
    fault: str
    intervened: bool
    latency_s: float
    reason: str

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Decision):
            return NotImplemented
        mine, theirs = self.as_dict(), other.as_dict()
        del mine["latency_s"], theirs["latency_s"]
        return json.dumps(mine, default=str) == json.dumps(theirs, default=str)

    __hash__ = object.__hash__

    def as_dict(self) -> dict:
        """A flat, JSON-friendly dict with the same keys (arrays as lists)."""
        return {
            "mode": self.mode.value,
            "event": None if self.event is None else self.event.value,
            "style": self.style,
            "proposed": None if self.proposed is None else self.proposed.tolist(),
            "executed": self.executed.tolist(),
            "margins": self.margins,
            "executed_margins": self.executed_margins,
            "solver_status": self.solver_status,
            "fault": self.fault,
            "intervened": self.intervened,
            "latency_s": self.latency_s,
            "reason": self.reason,
        }


class ShieldFault(RuntimeError):
    """A runtime fault, raised only with ``strict=True`` (otherwise recorded)."""


class Shield:
    """Decides, each step, the action that is executed (see the module docstring).

    Args:
        monitors: continuous monitors (with rows); their constraint names must be distinct.
        safety_controller: ``state -> action``, the SC; it must always be able to act. Its
            action is clipped to the bounds; if it raises or returns NaN, ``emergency_action``
            is used, and without one the step raises (nothing safe is left to do).
        action_low, action_high: the action bounds (also the QP's box), shape ``(m,)``.
        style: ``"filter"``, ``"switch"`` or ``"hybrid"``.
        filter_config: the QP's configuration; its bounds default to the action bounds.
        switching: the switching policy (default: the rule-based :class:`MetaController`).
        emergency_action: the last resort when the SC itself fails.
        strict: re-raise faults as :class:`ShieldFault` instead of recording them.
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
    ) -> None:
        if style not in STYLES:
            raise ValueError(f"style must be one of {STYLES}, got {style!r}")
        if not monitors:
            raise ValueError("give at least one monitor")
        names = [name for monitor in monitors for name in monitor.names]
        if len(set(names)) != len(names):
            raise ValueError(f"constraint names must be distinct across monitors, got {names}")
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
        self.monitors = tuple(monitors)
        self.names = tuple(names)
        self.safety_controller = safety_controller
        self.style = style
        self.qp = CBFQPFilter(config)
        self.switching = switching or MetaController()
        self.emergency_action = (
            None if emergency_action is None else np.asarray(emergency_action, dtype=float)
        )
        self.strict = strict

    def reset(self) -> None:
        """Start an episode: the AC drives."""
        self.switching.reset()

    def _named_or_nan(self, values: np.ndarray | None) -> dict[str, float]:
        """Margins by constraint name; NaN for every constraint when they could not be computed."""
        if values is None:
            return dict.fromkeys(self.names, float("nan"))
        return dict(zip(self.names, (float(v) for v in values), strict=True))

    def _fault(self, message: str) -> str:
        if self.strict:
            raise ShieldFault(message)
        return message

    def _check_proposal(self, proposed: object) -> tuple[np.ndarray | None, str]:
        try:
            action = np.asarray(proposed, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            return None, self._fault(f"the proposed action is not numeric: {exc}")
        if action.shape != (self.m,):
            return None, self._fault(
                f"the proposed action has shape {action.shape}, not ({self.m},)"
            )
        if not np.isfinite(action).all():
            return action, self._fault("the proposed action contains NaN or inf")
        if (action < self.low).any() or (action > self.high).any():
            return action, self._fault("the proposed action is outside the action bounds")
        return action, ""

    def _rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows = [monitor.rows(state) for monitor in self.monitors]
        return np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows])

    def safety_action(self, state: np.ndarray) -> tuple[np.ndarray, str]:
        """The SC's action, clipped to the bounds, and a fault message if it failed."""
        try:
            action = np.asarray(self.safety_controller(state), dtype=float).reshape(self.m)
            if not np.isfinite(action).all():
                raise ValueError("it returned NaN or inf")
            return np.clip(action, self.low, self.high), ""
        except Exception as exc:
            message = f"the safety controller failed: {type(exc).__name__}: {exc}"
            if self.emergency_action is None or self.strict:
                raise ShieldFault(message) from exc
            return np.clip(self.emergency_action, self.low, self.high), message

    def step(self, state: np.ndarray, proposed: object, policy_fault: str = "") -> Decision:
        """The executed action for ``state`` given the AC's ``proposed`` action.

        ``policy_fault`` reports a failure the caller saw while asking the AC (it raised): the
        step is then a fault and the SC acts.
        """
        start = time.perf_counter()
        state = np.asarray(state, dtype=float)
        if policy_fault:
            action, fault = None, self._fault(policy_fault)
        else:
            action, fault = self._check_proposal(proposed)
        if not fault and not np.isfinite(state).all():
            fault = self._fault("the state contains NaN or inf")
        A = b = None
        if not fault:
            try:
                A, b = self._rows(state)
                if not (np.isfinite(A).all() and not np.isnan(b).any()):
                    raise ValueError("the monitors' rows contain NaN or inf")
            except Exception as exc:
                if self.strict:
                    raise ShieldFault(f"a monitor failed: {exc}") from exc
                fault, A, b = f"a monitor failed: {type(exc).__name__}: {exc}", None, None
        proposed_margins = None if A is None else b - A @ action
        solver_status, candidate, candidate_margins = "not_run", None, None
        if not fault and self.style in ("filter", "hybrid"):
            result = self.qp.solve(action, A, b)
            solver_status = result.status.value
            candidate, candidate_margins = result.action, result.margins
            if result.status.value == "fault":
                fault = self._fault(f"the filter failed: {result.message}")
        if self.style == "filter":  # corrects every step; the SC acts only without a correction
            mode = Mode.AC if (candidate is not None and not fault) else Mode.SC
            event, reason = None, ""
        else:
            judged = candidate_margins if candidate is not None else proposed_margins
            verdict = self.switching.decide(
                self._named_or_nan(judged),
                correction_exists=self.style == "switch" or candidate is not None,
                fault=bool(fault),
            )
            mode, event, reason = verdict.mode, verdict.event, verdict.reason
        if mode is Mode.AC and self.style == "switch":
            executed, executed_margins = action, proposed_margins
        elif mode is Mode.AC:
            executed, executed_margins = candidate, candidate_margins
        else:
            executed, sc_fault = self.safety_action(state)
            executed_margins = None if A is None else b - A @ executed
            fault = "; ".join(f for f in (fault, sc_fault) if f)
            reason = reason or fault or "no safe correction"
        intervened = action is None or not np.array_equal(executed, action)
        return Decision(
            mode,
            event,
            self.style,
            action,
            executed,
            self._named_or_nan(proposed_margins),
            self._named_or_nan(executed_margins),
            solver_status,
            fault,
            intervened,
            time.perf_counter() - start,
            reason,
        )
