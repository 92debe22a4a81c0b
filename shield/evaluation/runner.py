"""Evaluation campaigns: episodes of a policy, raw and/or shielded, in a process pool.

Episode ``i`` of a run uses the seed ``seed + i`` for the environment's reset and the policy's
randomness, and builds nothing from earlier episodes, so its record is the same whichever
worker runs it and however many workers there are (only the measured latencies differ); what
highway-env's environments change process-wide (intersection-v0 its IDM vehicles' class
parameters) is put back before each highway-env episode
(:mod:`shield.highway.behavior_defaults`). Each
finished episode is appended to ``DIR/<run>.jsonl`` (flushed and fsynced) as it arrives; the
configuration goes to ``DIR/config.json`` (:mod:`~shield.evaluation.folder`: a folder holding a
previous run is refused, resumed or overwritten). Runs: ``shielded`` (the shield decides) and
``raw`` (the policy's action is executed; the shield still judges it, so the raw run's margins
and violations are measured by the same monitors).

Before any episode, the policy is checked against the environment: a policy whose model was
made for other spaces, or whose first action is not an action of this environment, is refused
(``ValueError``). A policy that raises is not refused: each step it raises in is a fault, the
shield's safety controller acts (the raw run's episode ends there), and the report counts them.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.policies import PolicyAdapter, action_mismatch, load_policy
from shield.files import atomic_write
from shield.highway.behavior_defaults import restore_behavior_defaults
from shield.presets.registry import has_preset, make_preset, preset_for
from shield.runtime.decision import collided
from shield.runtime.deployment import policy_preferences

from .environments import make_env, shown
from .folder import CONFIG, RUNS, Reuse, finished, log_path, prepare, remove
from .pool import check_workers, run_in_pool
from .recorder import EpisodeLog, EpisodeRecorder, json_safe

MAX_EPISODES = 1_000_000  # per run
MAX_STEPS = 1_000_000  # per episode (an episode's columns are held in memory until it ends)
MAX_SEED = 2**32 - 1  # the first episode's seed (a 32-bit seed, as numpy's legacy seeding takes)


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate.

    Attributes:
        env_id: a Gymnasium id (the reference envs are ``barrier_shield/...``; highway-env ids
            work when highway-env is installed).
        policy: a policy spec (``random``, ``module:callable``, ``sb3:ALGO:path.zip``,
            ``torch:path.pt``).
        episodes: episodes per run; seed: the first episode's seed.
        preset: the shield preset (None: chosen from the env); style: its intervention style.
        max_steps: a cap on each episode's steps (the env's own time limit applies too).
        env_kwargs: keyword arguments for ``gymnasium.make`` (highway-env's ``{"config":
            {...}}``; :func:`~shield.evaluation.environments.env_kwargs` makes them from an
            ``--env-config``), JSON data.
    """

    env_id: str
    policy: str
    episodes: int
    seed: int = 0
    preset: str | None = None
    style: str = "hybrid"
    max_steps: int = 1000
    env_kwargs: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, low, high in (("episodes", 1, MAX_EPISODES), ("max_steps", 1, MAX_STEPS),
                                ("seed", 0, MAX_SEED)):  # fmt: skip
            value = getattr(self, name)
            if not (
                isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
            ):
                raise ValueError(f"{name} must be an integer from {low} to {high:,}, got {value!r}")
        kwargs = self.env_kwargs
        if not (isinstance(kwargs, dict) and all(isinstance(k, str) for k in kwargs)):
            raise ValueError(f"env_kwargs must be a dict of named values, got {kwargs!r}")
        try:
            json.dumps(kwargs, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"env_kwargs must be JSON data (numbers, strings, lists, objects): "
                             f"{exc}") from exc  # fmt: skip

    def as_dict(self) -> dict:
        """The configuration as JSON-friendly data."""
        return asdict(self)


def step_seconds(env: gym.Env) -> float | None:
    """The simulated seconds per step: ``env.unwrapped.dt``, or highway-env's policy period."""
    base = env.unwrapped
    dt = getattr(base, "dt", None)
    if isinstance(dt, (int, float)):
        return float(dt)
    frequency = getattr(base, "config", {}).get("policy_frequency")
    return 1.0 / frequency if frequency else None


class EpisodeRunner:
    """One process's environment, policy and shield for a configuration (built once), and its
    episodes (:meth:`run`). ``shielded``: build the shield even when the environment has no
    preset and none is asked for (a raw run builds it only to judge the policy's actions)."""

    def __init__(self, config: EvalConfig, shielded: bool) -> None:
        self.config = config
        self.env = make_env(config.env_id, **config.env_kwargs)
        if shielded or config.preset is not None or has_preset(self.env):
            self.shield, self.adapter = make_preset(self.env, config.preset, config.style)
        else:
            self.shield = self.adapter = None  # a raw run of an env no preset knows
        self.policy: PolicyAdapter = load_policy(config.policy, self.env.action_space, config.seed)
        self.highway = type(self.env.unwrapped).__module__.startswith("highway_env.")

    def preset_name(self) -> str | None:
        """The preset the shield was built from (the configuration's, or the one chosen for
        the environment); None without a shield."""
        if self.shield is None:
            return None
        return self.config.preset or preset_for(self.env)

    def check_fits(self) -> None:
        """Refuse a policy made for another environment (see :func:`check_policy_fits`)."""
        check_policy_fits(self.config, self.env, self.policy)

    def _propose(self, observation: Any) -> tuple[Any, str, np.ndarray | None]:
        try:
            proposal, fault = self.policy(observation), ""
        except Exception as exc:
            return None, f"the policy raised {type(exc).__name__}: {exc}", None
        return proposal, fault, policy_preferences(self.policy, self.shield, observation)

    def run(self, run: str, index: int) -> dict:
        """Episode ``index`` of ``run`` (``raw`` or ``shielded``) as a record."""
        seed = self.config.seed + index
        env, shield = self.env, self.shield
        self.policy.seed(seed)
        if self.highway:  # what another environment of this process changed is put back
            restore_behavior_defaults()
        observation, info = env.reset(seed=seed)
        if shield is not None:
            shield.reset()
            state = self.adapter.state(env, observation, info)
        log = EpisodeLog(index, seed, run=run)
        outcome = "time limit"
        for _ in range(self.config.max_steps):
            proposal, fault, preferences = self._propose(observation)
            record: dict[str, Any] = {}
            if shield is not None:
                decision = shield.step(state, proposal, fault, preferences)
                record = decision.as_dict()
                record["state"] = state
            if run == "shielded":
                action = shield.env_action(decision.executed, env.action_space)
                before_step = getattr(self.adapter, "before_step", None)
                if before_step is not None:
                    before_step(env, decision)
            else:
                action = proposal
                record.update(
                    proposed=json_safe(proposal),
                    executed=json_safe(proposal),
                    executed_margins=record.get("margins", {}),
                    mode="AC",
                    event=None,
                    would_intervene=record.get("intervened", False),
                    intervened=False,
                )
                if fault:
                    log.step(record, fault=fault)
                    outcome = "policy fault"
                    break
            try:
                observation, reward, terminated, truncated, info = env.step(action)
            except Exception as exc:  # the env refused the action (a raw run's, say)
                log.step(record, fault=f"the environment failed: {type(exc).__name__}: {exc}")
                outcome = "environment error"
                break
            values = _step_values(reward, info)
            extra = getattr(self.adapter, "record", None)
            if extra is not None:  # e.g. the highway adapter's lane, TTC and fault
                values.update(extra(env, info))
            log.step(record, **values)
            if shield is not None:
                state = self.adapter.state(env, observation, info)
            if terminated or truncated:
                outcome = _outcome(info, terminated)
                break
        return log.finish(outcome=outcome, step_seconds=step_seconds(env))


def _step_values(reward: float, info: dict) -> dict:
    """The env's per-step values the metrics read (see :mod:`shield.reports.metrics`)."""
    values = {
        "reward": float(reward),
        "collision": collided(info),
    }
    for key, source in (
        ("speed", "speed"),
        ("route_completion", "route_completion"),
        ("lane", "lane_index"),
    ):
        if source in info:
            values[key] = info[source]
    success = _success(info)
    if success is not None:
        values["success"] = success
    return values


def _success(info: dict) -> bool | None:
    """Whether the episode's goal is reached, where the env says: ``success`` or
    ``is_success`` (exit-v0), or highway-env's arrival reward term (intersection-v0, whose info
    says it nowhere else); None where it has no goal."""
    for key in ("success", "is_success"):
        if key in info:
            return bool(info[key])
    rewards = info.get("rewards")
    if isinstance(rewards, dict):
        for key in ("arrived_reward", "arrived"):  # highway-env 1.10+ and before
            if key in rewards:
                return bool(rewards[key])
    return None


def _outcome(info: dict, terminated: bool) -> str:
    if collided(info):
        return "collision"
    if _success(info):
        return "success"
    if info.get("left_domain"):
        return "left domain"  # out of the region a certificate covers
    if terminated and _off_road(info):
        return "off road"
    return "terminated" if terminated else "time limit"


def _off_road(info: dict) -> bool:
    """Whether highway-env says the ego has left the road (its ``on_road`` reward term is 0:
    racetrack-v0 ends the episode there)."""
    rewards = info.get("rewards")
    return isinstance(rewards, dict) and rewards.get("on_road_reward", 1) == 0


def check_policy_fits(config: EvalConfig, env: gym.Env, policy: PolicyAdapter) -> None:
    """Refuse a policy made for another environment: its model's spaces differ from the
    environment's, or its action at the first step is no action of this environment (the
    environment is reset with the configuration's seed for it).

    Raises:
        ValueError: saying what does not fit, or that the environment cannot reset with its
            configuration.
    """
    problem = policy.mismatch(env.observation_space, env.action_space)
    if not problem:
        policy.seed(config.seed)
        try:
            observation, _ = env.reset(seed=config.seed)
        except Exception as exc:  # a configured value the environment cannot run with
            raise ValueError(
                f"{config.env_id} cannot reset with the configuration "
                f"{shown(config.env_kwargs)}: {type(exc).__name__}: {exc}"
            ) from exc
        try:
            action = policy(observation)
        except Exception:  # a policy that raises: a fault of each step, handled in the run
            return
        problem = action_mismatch(action, env.action_space)
    if problem:
        raise ValueError(
            f"the policy {config.policy!r} does not fit {config.env_id}: "
            f"{problem}; is it a policy for another environment?"
        )


RUNNERS_KEPT = 4  # per process: the configurations whose environments and shields stay built
_RUNNERS: OrderedDict[tuple[str, bool], EpisodeRunner] = OrderedDict()


def episode_runner(config: EvalConfig, shielded: bool) -> EpisodeRunner:
    """This process's :class:`EpisodeRunner` of ``config``, built on first use and kept for the
    next episodes (the :data:`RUNNERS_KEPT` most recently used configurations are kept)."""
    key = (json.dumps(config.as_dict(), sort_keys=True), shielded)
    runner = _RUNNERS.pop(key, None) or EpisodeRunner(config, shielded)
    _RUNNERS[key] = runner
    while len(_RUNNERS) > RUNNERS_KEPT:
        _RUNNERS.popitem(last=False)
    return runner


def _run_in_worker(config: EvalConfig, run: str, index: int) -> dict:
    return episode_runner(config, run == "shielded").run(run, index)


def run_evaluation(
    config: EvalConfig,
    out_dir: str | Path,
    runs: Sequence[str] = ("shielded",),
    workers: int = 1,
    on_episode: Callable[[str, dict], None] | None = None,
    reuse: Reuse = "overwrite",
) -> dict[str, list[dict]]:
    """Run every episode of every run; write ``config.json`` and one JSONL per run into
    ``out_dir``. Returns the records by run, in episode order.

    ``reuse`` says what to do with a folder that holds a previous run
    (:mod:`~shield.evaluation.folder`): ``refuse`` it, ``resume`` it (the same configuration:
    its finished episodes are kept, passed to ``on_episode`` first, and not run again), or
    ``overwrite`` it (its files are removed once the configuration is known to run).
    ``on_episode(run, record)`` is called with each finished episode as it arrives. On an
    interruption (``KeyboardInterrupt``) or an error the workers are stopped, the episodes
    finished so far stay in the logs, and the exception propagates.

    Raises:
        ValueError: for unknown runs, a worker count out of range, an unknown env, policy or preset,
            a policy of another environment, or a folder that cannot be used (see ``reuse``).
    """
    unknown = set(runs) - set(RUNS)
    if unknown or not runs:
        raise ValueError(f"runs must be among {RUNS}, got {list(runs)}")
    check_workers(workers)
    out = Path(out_dir)
    written = {"config": config.as_dict(), "runs": list(runs)}
    replaced = prepare(out, written, reuse)
    probe = EpisodeRunner(config, shielded="shielded" in runs)  # fail fast, here, on misuse
    probe.check_fits()
    remove(replaced)  # only now: a run refused above leaves the previous one as it was
    evidence = getattr(probe.shield, "evidence", []) if "shielded" in runs else []
    written.update(workers=workers, preset=probe.preset_name(), evidence=evidence)
    done = finished(out, runs, config.episodes) if reuse == "resume" else {r: [] for r in runs}
    atomic_write(out / CONFIG, json.dumps(written, indent=2))
    recorders = {run: EpisodeRecorder(log_path(out, run)) for run in runs}
    results: dict[str, list[dict]] = {run: [] for run in runs}
    skipped = {(run, record["episode"]) for run in runs for record in done[run]}
    tasks = [(run, i) for run in runs for i in range(config.episodes) if (run, i) not in skipped]

    def collect(run: str, record: dict, write: bool = True) -> None:
        if write:
            recorders[run].write(record)
        results[run].append(record)
        if on_episode is not None:
            on_episode(run, record)

    try:
        for run in runs:
            for record in done[run]:
                collect(run, record, write=False)
        if workers == 1 or len(tasks) <= 1:
            for run, index in tasks:
                collect(run, _run_in_worker(config, run, index))
        else:
            run_in_pool(
                _run_in_worker,
                [(config, run, index) for run, index in tasks],
                workers,
                lambda task, record: collect(task[1], record),
            )
    finally:
        for recorder in recorders.values():
            recorder.close()
    return {run: sorted(records, key=lambda r: r["episode"]) for run, records in results.items()}
