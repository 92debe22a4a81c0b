"""What the shield did in one step: the :class:`Decision` record, its Safety-Gymnasium cost
(:func:`step_cost`), and :class:`ShieldFault`."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .meta_controller import Mode, SwitchEvent


@dataclass(eq=False, slots=True)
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
    ``info`` carries decisions stays deterministic for Gymnasium's checker). A decision is a
    record: treat it as read-only (it is not frozen only because a frozen dataclass costs a
    microsecond per step to build).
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


VIOLATION_TOLERANCE = 1e-6  # a margin this little below zero is round-off (a QP's), no violation


def collided(info: Mapping[str, Any]) -> bool:
    """Whether a step's info reports a collision: ``info["collision"]`` (the reference
    environments') or highway-env's ``info["crashed"]``."""
    return bool(info.get("collision", info.get("crashed", False)))


def step_cost(decision: Decision | JointDecision, info: Mapping[str, Any]) -> float:
    """The Safety-Gymnasium cost of a step: 1.0 when what drove it broke a constraint (an
    executed margin below ``-VIOLATION_TOLERANCE``; an unknown margin, NaN, is not counted) or
    the environment reports a collision (:func:`collided`), else 0.0."""
    broken = any(m < -VIOLATION_TOLERANCE for m in decision.executed_margins.values())
    return 1.0 if broken or collided(info) else 0.0


class ShieldFault(RuntimeError):
    """A runtime fault, raised only with ``strict=True`` (otherwise recorded)."""


@dataclass(frozen=True, eq=False)
class JointDecision:
    """One step of a multi-agent shield: one :class:`Decision` per agent, in agent order.

    The joint record reads like a single decision: ``mode`` is SC when any agent's safety
    controller drives; ``intervened`` when any agent's action was changed; margins are keyed
    ``agent{i}.{constraint}``; ``executed`` is the tuple of the agents' executed actions.
    """

    agents: tuple[Decision, ...]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, JointDecision):
            return NotImplemented
        return self.agents == other.agents

    __hash__ = object.__hash__

    @property
    def mode(self) -> Mode:
        """SC when any agent's safety controller drives, else AC."""
        return Mode.SC if any(d.mode is Mode.SC for d in self.agents) else Mode.AC

    @property
    def executed(self) -> tuple[np.ndarray, ...]:
        """The agents' executed actions."""
        return tuple(d.executed for d in self.agents)

    @property
    def intervened(self) -> bool:
        """Whether the shield changed any agent's action."""
        return any(d.intervened for d in self.agents)

    @property
    def fault(self) -> str:
        """The agents' faults, ``agent {i}: ...``, joined by ``; `` ("" when none)."""
        return "; ".join(f"agent {i}: {d.fault}" for i, d in enumerate(self.agents) if d.fault)

    @property
    def margins(self) -> dict[str, float]:
        """The proposals' margins, keyed ``agent{i}.{constraint}``."""
        return _prefixed(d.margins for d in self.agents)

    @property
    def executed_margins(self) -> dict[str, float]:
        """The executed actions' margins, keyed ``agent{i}.{constraint}``."""
        return _prefixed(d.executed_margins for d in self.agents)

    @property
    def reason(self) -> str:
        """The agents' reasons, ``agent {i}: ...``, joined by ``; ``."""
        return "; ".join(f"agent {i}: {d.reason}" for i, d in enumerate(self.agents) if d.reason)

    def as_dict(self) -> dict:
        """The keys of :meth:`Decision.as_dict`, joint (per-agent values as lists), plus
        ``agent_modes``."""
        records = [d.as_dict() for d in self.agents]
        events = {r["event"] for r in records}
        return {
            "mode": self.mode.value,
            "event": next((e for e in ("FSC", "RSC") if e in events), None),
            "style": records[0]["style"],
            "proposed": [r["proposed"] for r in records],
            "executed": [r["executed"] for r in records],
            "margins": self.margins,
            "executed_margins": self.executed_margins,
            "solver_status": [r["solver_status"] for r in records],
            "fault": self.fault,
            "intervened": self.intervened,
            "latency_s": sum(r["latency_s"] for r in records),
            "reason": self.reason,
            "agent_modes": [r["mode"] for r in records],
        }


def _prefixed(per_agent) -> dict[str, float]:
    return {
        f"agent{i}.{name}": value
        for i, margins in enumerate(per_agent)
        for name, value in margins.items()
    }
