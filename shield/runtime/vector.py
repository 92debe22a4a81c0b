"""``ShieldVectorWrapper``: the shield over a Gymnasium vector environment (``SyncVectorEnv``,
``AsyncVectorEnv``), one shield per sub-environment, deciding the batch of actions each step.

For Box actions the CBF-QP corrections of the whole batch are solved in one call of the batched
filter (:class:`~verifiers.qp.batch.BatchCBFQPFilter`, its compiled kernel) when there are at
least :data:`BATCH_MIN` of them (below that, one compiled call per shield is faster) and the
shields use the default QP backend without a time budget (the batch then gives each shield the
answer its own filter would, bit for bit); each
sub-environment's shield then decides (switching, dwell time, the safety controller) on its own
row of it, as it would alone. Other action kinds are shielded sub-environment by
sub-environment.

The safety state of each sub-environment comes from:

- its observation row and info (an :class:`~shield.runtime.adapters.ObservationState`, the
  default), in either vector environment;
- its environment object, for adapters that read the simulator (highway-env's), where the
  sub-environments are in this process (``SyncVectorEnv``);
- :class:`SafetyStateLink`, a wrapper inside each sub-environment (``AsyncVectorEnv``, whose
  sub-environments live in other processes): it runs the adapter there and sends the state back
  in the step's info, and applies the adapter's ``before_step`` (e.g. the safety controller's
  pedal) with the decision this wrapper sends it before the step.

Autoreset (``env.metadata["autoreset_mode"]``): with ``NEXT_STEP`` a sub-environment that ended
is reset by the next ``step`` (its action then is ignored, so no decision is made for it) and its
shield is reset with it; with ``SAME_STEP`` its shield is reset on the step it ends (the
returned observation is the new episode's). Other modes are refused. ``reset`` resets the
shields of the sub-environments it resets (all, or those of ``options["reset_mask"]``).

``info["shield"]`` is an object array of the step's :class:`~shield.runtime.decision.Decision`
per sub-environment, ``info["_shield"]`` its mask (False where no decision was made), as the
vector environments' own info entries are.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv, VectorWrapper

from verifiers.qp.batch import BatchCBFQPFilter
from verifiers.qp.kernel import filter_hard_batch_function
from verifiers.qp.result import FilterResult, FilterStatus

from .adapters import ObservationState, StateAdapter
from .core import Assessment, Shield, ShieldBase
from .decision import Decision, step_cost

STATE_KEY = "shield_state"  # the info entry SafetyStateLink sends the safety state in
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
_STATUS = {status.value: status for status in FilterStatus}
# the fewest QPs solved as one batch: a batch call costs about 70-100 µs before its first state,
# then under 1 µs a state; one compiled call about 4 µs (measured on 2 cores), so below about 16
# states each shield solves its own
BATCH_MIN = 16
T = TypeVar("T")


@dataclass(frozen=True)
class LinkedState:
    """A sub-environment's safety state as :class:`SafetyStateLink` sends it (wrapped, since a
    vector environment stacks array entries of its infos, which need one shape)."""

    values: Any


class SafetyStateLink(gym.Wrapper):
    """Inside a sub-environment: its safety state (by ``adapter``) in ``info["shield_state"]``
    after every reset and step, and the adapter's ``before_step`` applied with the decision that
    :class:`ShieldVectorWrapper` sets (``set_attr("shield_decision", ...)``) before each step.

    Use it in the sub-environments' factories with the adapter of the shield's preset (it holds
    the safety controller that takes the pedal), e.g. ``gym.make_vec(id, n,
    vectorization_mode="async", wrappers=[lambda env: SafetyStateLink(env, make_preset(env)[1])])``,
    or through :func:`shield.vector.make_shielded_vec_env`.
    """

    def __init__(self, env: gym.Env, adapter: StateAdapter) -> None:
        super().__init__(env)
        self.adapter = adapter
        self.shield_decision: Decision | None = None

    def reset(self, **kwargs: Any):
        """Reset, and add the safety state to the info."""
        observation, info = self.env.reset(**kwargs)
        self.shield_decision = None
        state = LinkedState(self.adapter.state(self.env, observation, info))
        return observation, {**info, STATE_KEY: state}

    def step(self, action):
        """Apply ``before_step`` for the decision set, step, and add the safety state."""
        before_step = getattr(self.adapter, "before_step", None)
        if before_step is not None and self.shield_decision is not None:
            before_step(self.env, self.shield_decision)
        self.shield_decision = None
        observation, reward, terminated, truncated, info = self.env.step(action)
        state = LinkedState(self.adapter.state(self.env, observation, info))
        return observation, reward, terminated, truncated, {**info, STATE_KEY: state}


def _per_env(given: Sequence[T] | Callable[[], T], count: int, name: str, kind: type) -> list[T]:
    """One item per sub-environment: the sequence given (of ``count`` distinct objects), or
    ``count`` calls of a function that makes one.

    Raises:
        ValueError: a single item (``kind``), a count other than ``count``, or one object given
            for two sub-environments (they would share its state).
    """
    if isinstance(given, kind) or not (isinstance(given, Sequence) or callable(given)):
        raise ValueError(
            f"{name}: one {type(given).__name__} given for {count} sub-environments; give a list "
            "with one per sub-environment, or a function that makes one"
        )
    items = list(given) if isinstance(given, Sequence) else [given() for _ in range(count)]
    if len(items) != count:
        raise ValueError(f"{name}: {len(items)} given for {count} sub-environments; give one "
                         "per sub-environment, or a function that makes one")  # fmt: skip
    if len({id(item) for item in items}) != count:
        raise ValueError(f"{name}: the same object is given for two sub-environments, which "
                         "would share its state; give one each")  # fmt: skip
    return items


def _has_link(env: VectorEnv) -> bool:
    """Whether every sub-environment carries a :class:`SafetyStateLink` (asked through
    ``has_wrapper_attr``: a missing attribute would end an ``AsyncVectorEnv``'s worker)."""
    return all(env.call("has_wrapper_attr", "shield_decision"))


class ShieldVectorWrapper(VectorWrapper):
    """The shield of every sub-environment of a vector environment (see the module docstring).

    Args:
        env: a ``SyncVectorEnv`` or ``AsyncVectorEnv`` (or a wrapper of one) in ``NEXT_STEP``
            or ``SAME_STEP`` autoreset mode.
        shields: one shield per sub-environment, or a function that makes one (called once per
            sub-environment); each is checked against the single action space.
        adapters: one state adapter per sub-environment, or a function that makes one (default:
            the observation is the state). Ignored where the sub-environments carry a
            :class:`SafetyStateLink` (its adapter runs there).
        intervention_penalty: subtracted from the reward of a sub-environment's step where its
            shield changed the action (>= 0).
        cost: put each step's Safety-Gymnasium cost in ``info["cost"]`` (with its mask
            ``info["_cost"]``; :func:`~shield.runtime.decision.step_cost`).

    Raises:
        ValueError: an autoreset mode other than ``NEXT_STEP``/``SAME_STEP``, a count of shields
            or adapters other than the sub-environments', a negative penalty, or an
            ``AsyncVectorEnv`` whose adapters read the environment object without a
            :class:`SafetyStateLink` in its sub-environments.
    """

    def __init__(
        self,
        env: VectorEnv,
        shields: Sequence[ShieldBase] | Callable[[], ShieldBase],
        adapters: Sequence[StateAdapter] | Callable[[], StateAdapter] | None = None,
        intervention_penalty: float = 0.0,
        cost: bool = False,
    ) -> None:
        super().__init__(env)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        mode = AutoresetMode(mode) if isinstance(mode, str) else mode
        if mode not in MODES:
            raise ValueError(
                f"ShieldVectorWrapper supports the autoreset modes NEXT_STEP and SAME_STEP, not "
                f"{getattr(mode, 'name', mode)}: with {getattr(mode, 'name', mode)} it cannot "
                "know when a sub-environment starts a new episode; make the vector environment "
                "with autoreset_mode=AutoresetMode.NEXT_STEP (the default) or SAME_STEP"
            )
        if not intervention_penalty >= 0:
            raise ValueError(f"intervention_penalty must be >= 0, got {intervention_penalty}")
        if isinstance(self.single_action_space, gym.spaces.Tuple):
            raise ValueError(
                "ShieldVectorWrapper shields Box, Discrete and MultiDiscrete actions; for a Tuple "
                "(multi-agent) space wrap each sub-environment in a ShieldWrapper instead"
            )
        self.autoreset_mode = mode
        self.shields = _per_env(shields, self.num_envs, "shields", ShieldBase)
        for shield in self.shields:
            shield.check_space(self.single_action_space)
        self.linked = _has_link(env)
        self.adapters = _per_env(adapters or ObservationState, self.num_envs, "adapters",
                                 ObservationState)  # fmt: skip
        base = env.unwrapped
        self._sub_envs = list(base.envs) if isinstance(base, SyncVectorEnv) else None
        if (
            not self.linked
            and self._sub_envs is None
            and not all(isinstance(a, ObservationState) for a in self.adapters)
        ):
            raise ValueError(
                "the sub-environments of this vector environment run in other processes, so an "
                "adapter that reads the environment cannot run here: wrap each sub-environment "
                "in shield.vector.SafetyStateLink(env, adapter) (gym.make_vec(..., wrappers=[...]) "
                "or shield.vector.make_shielded_vec_env), or use a SyncVectorEnv"
            )
        self.intervention_penalty = float(intervention_penalty)
        self.cost = bool(cost)
        self._batch = self._batch_filters()
        self._states: list[Any] = [None] * self.num_envs
        self._pending_reset = np.zeros(self.num_envs, dtype=bool)  # NEXT_STEP: reset next step

    def _batch_filters(self) -> list[BatchCBFQPFilter | None]:
        """Per sub-environment, the batched filter that solves its shield's QP, one per distinct
        QP configuration; None for the shields a batch would not decide for exactly as they
        decide alone: other action kinds or styles, soft mode, a backend other than ``auto``, a
        time budget (a batch's time is no one shield's), or no compiled kernel."""
        filters: dict[tuple, BatchCBFQPFilter] = {}
        per_env: list[BatchCBFQPFilter | None] = []
        for shield in self.shields:
            config = getattr(getattr(shield, "qp", None), "config", None)
            if not (
                isinstance(shield, Shield) and shield.style in ("filter", "hybrid")
                and config.mode == "hard" and config.backend == "auto"
                and shield.time_budget_s is None and filter_hard_batch_function() is not None
            ):  # fmt: skip
                per_env.append(None)
                continue
            key = _config_key(config)
            if key not in filters:
                filters[key] = BatchCBFQPFilter(config)
            per_env.append(filters[key])
        return per_env

    def _state(self, i: int, observation: Any, info: dict) -> Any:
        """Sub-environment ``i``'s safety state after a reset or a step."""
        if self.linked:
            return info[STATE_KEY][i].values
        sub_env = self._sub_envs[i] if self._sub_envs is not None else None
        return self.adapters[i].state(sub_env, observation[i], self._step_info(info, i, False))

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset the sub-environments (all, or ``options["reset_mask"]``'s) and their shields."""
        mask = (options or {}).get("reset_mask")  # read first: the vector env pops it
        observation, info = self.env.reset(seed=seed, options=options)
        reset = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, bool)
        for i in np.flatnonzero(reset):
            self.shields[i].reset()
            self._states[i] = self._state(i, observation, info)
            self._pending_reset[i] = False
        return observation, info

    def step(self, actions):
        """Shield each sub-environment's action, step the batch with the executed actions."""
        count = self.num_envs
        deciding = ~self._pending_reset
        decisions: list[Decision | None] = [None] * count
        assessments = self._batch_assessments(actions, deciding)
        executed = []
        for i in range(count):
            if not deciding[i]:  # NEXT_STEP: this step resets sub-environment i; its action
                executed.append(actions[i])  # is ignored
                continue
            shield = self.shields[i]
            decisions[i] = shield.step(self._states[i], actions[i], assessment=assessments[i])
            executed.append(shield.env_action(decisions[i].executed, self.single_action_space))
        self._before_step(decisions)
        batch = np.stack([np.asarray(a) for a in executed]).astype(self.action_space.dtype)
        observation, reward, terminated, truncated, info = self.env.step(batch)
        reward = np.array(reward, dtype=float, copy=True)
        if self.intervention_penalty:
            for i, decision in enumerate(decisions):
                if decision is not None and decision.intervened:
                    reward[i] -= self.intervention_penalty
        ended = np.logical_or(terminated, truncated)
        for i in range(count):
            if not deciding[i] or (ended[i] and self.autoreset_mode is AutoresetMode.SAME_STEP):
                self.shields[i].reset()  # a new episode starts here
            self._states[i] = self._state(i, observation, info)
        self._pending_reset = ended if self.autoreset_mode is AutoresetMode.NEXT_STEP else (
            np.zeros(count, dtype=bool))  # fmt: skip
        info = dict(info)
        info["shield"] = np.empty(count, dtype=object)
        info["shield"][:] = decisions
        info["_shield"] = deciding.copy()
        if self.cost:
            info["cost"] = np.zeros(count)
            info["_cost"] = deciding.copy()
            for i in np.flatnonzero(deciding):
                info["cost"][i] = step_cost(decisions[i], self._step_info(info, i, ended[i]))
        return observation, reward, terminated, truncated, info

    def _step_info(self, info: dict, i: int, ended: bool) -> dict:
        """Sub-environment ``i``'s info of the step it just took: with ``SAME_STEP`` the info of
        an episode that ended is under ``final_info`` (the top level is the new episode's)."""
        if ended and self.autoreset_mode is AutoresetMode.SAME_STEP and "final_info" in info:
            info = info["final_info"]
        row = {}
        for key, value in info.items():
            if not key.startswith("_") and isinstance(value, np.ndarray):
                mask = info.get(f"_{key}")
                if mask is None or mask[i]:
                    row[key] = value[i]
        return row

    def _before_step(self, decisions: list[Decision | None]) -> None:
        """The adapters' ``before_step`` (the safety controller's pedal) for this step."""
        if self.linked:
            self.env.set_attr("shield_decision", decisions)
            return
        if self._sub_envs is None:
            return
        for i, decision in enumerate(decisions):
            before_step = getattr(self.adapters[i], "before_step", None)
            if before_step is not None and decision is not None:
                before_step(self._sub_envs[i], decision)

    def _batch_assessments(self, actions: Any, deciding: np.ndarray) -> list[Assessment | None]:
        """The Box shields' assessments of this step, their QPs solved in one batch per
        configuration; None where a shield assesses on its own (another action kind or style,
        a state, proposal or row its own step will find at fault)."""
        found: list[Assessment | None] = [None] * self.num_envs
        batched = [i for i in np.flatnonzero(deciding) if self._batch[i] is not None]
        if len(batched) < BATCH_MIN:  # too few to batch: each shield's own step assesses
            return found
        groups: dict[int, tuple[BatchCBFQPFilter, list]] = {}
        for i in batched:
            batch = self._batch[i]
            shield = self.shields[i]
            try:
                action = shield.validate_action(actions[i])
                A, b = shield.rows(np.asarray(self._states[i], dtype=float))
            except Exception:  # the shield's own step finds and records it
                continue
            groups.setdefault(id(batch), (batch, []))[1].append((i, action, A, b))
        for batch, members in groups.values():
            for same in _same_shape(members):
                if len(same) >= BATCH_MIN:
                    self._solve(batch, same, found)
        return found

    def _solve(self, batch: BatchCBFQPFilter, members: list, found: list) -> None:
        u_nom = np.stack([m[1] for m in members])
        A = np.stack([m[2] for m in members])
        b = np.stack([m[3] for m in members])
        result = batch.solve(u_nom, A, b, u_nom)
        share = result.solve_time_s / len(members)
        ok, statuses = result.ok.tolist(), result.status.tolist()
        for row, (i, action, A_i, b_i) in enumerate(members):
            status = _STATUS[statuses[row]]
            if ok[row]:
                candidate = result.actions[row].copy()
                backend = "unchanged" if candidate.tolist() == action.tolist() else "batch"
                margins = result.margins[row].copy()
                slack = np.zeros(len(b_i))
                single = FilterResult(candidate, status, slack, margins, None, share, backend)
            else:
                reason = "non-finite numbers" if status is FilterStatus.FAULT else "no input fits"
                single = FilterResult.failure(status, reason, share, "batch")
            found[i] = self.shields[i].assessment(A_i, b_i, action, single)


def _config_key(config: Any) -> tuple:
    """A QP configuration's exact identity: each field, arrays by their bytes (their repr rounds
    to 8 digits)."""
    return tuple(
        (f.name, np.asarray(v).tobytes() if isinstance(v, np.ndarray) else repr(v))
        for f in fields(config)
        for v in (getattr(config, f.name),)
    )


def _same_shape(members: list) -> list[list]:
    """The members grouped by the shape of their rows (a batch needs one shape)."""
    by_shape: dict[tuple, list] = {}
    for member in members:
        by_shape.setdefault(member[2].shape, []).append(member)
    return list(by_shape.values())
