"""Evaluation campaigns: episodes of a policy, raw and/or shielded, in a process pool.

Episode ``i`` of a run uses the seed ``seed + i`` for the environment's reset and the policy's
randomness, and builds nothing from earlier episodes, so its record is the same whichever
worker runs it and however many workers there are (only the measured latencies differ). Each
finished episode is appended to ``DIR/<run>.jsonl`` (flushed and fsynced) as it arrives; the
configuration goes to ``DIR/config.json``. Runs: ``shielded`` (the shield decides) and ``raw``
(the policy's action is executed; the shield still judges it, so the raw run's margins and
violations are measured by the same monitors).
"""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.policies import PolicyAdapter, load_policy
from shield.files import atomic_write
from shield.presets.registry import has_preset, make_preset
from shield.runtime.deployment import policy_preferences

from .recorder import EpisodeLog, EpisodeRecorder, json_safe

RUNS = ("raw", "shielded")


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
        env_kwargs: keyword arguments for ``gymnasium.make``.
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
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")

    def as_dict(self) -> dict:
        """The configuration as JSON-friendly data."""
        return asdict(self)


def make_env(env_id: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make(env_id)``, registering the reference envs (and highway-env's, when it is
    installed) first; an unknown id raises ``ValueError`` with the reference ids."""
    from shield import envs

    try:
        return gym.make(env_id, **kwargs)
    except gym.error.Error as first:
        try:
            import highway_env  # noqa: F401 - registers highway-env's ids

            return gym.make(env_id, **kwargs)
        except (ImportError, gym.error.Error):
            raise ValueError(
                f"unknown environment {env_id!r} ({first}); the reference environments are "
                f"{sorted(envs.REGISTERED)}, and highway-env's ids need `pip install highway-env`"
            ) from first


def step_seconds(env: gym.Env) -> float | None:
    """The simulated seconds per step: ``env.unwrapped.dt``, or highway-env's policy period."""
    base = env.unwrapped
    dt = getattr(base, "dt", None)
    if isinstance(dt, (int, float)):
        return float(dt)
    frequency = getattr(base, "config", {}).get("policy_frequency")
    return 1.0 / frequency if frequency else None


class _Episodes:
    """One process's environment, policy and shield for a configuration (built once)."""

    def __init__(self, config: EvalConfig, shielded: bool) -> None:
        self.config = config
        self.env = make_env(config.env_id, **config.env_kwargs)
        if shielded or config.preset is not None or has_preset(self.env):
            self.shield, self.adapter = make_preset(self.env, config.preset, config.style)
        else:
            self.shield = self.adapter = None  # a raw run of an env no preset knows
        self.policy: PolicyAdapter = load_policy(config.policy, self.env.action_space, config.seed)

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
            observation, reward, terminated, truncated, info = env.step(action)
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
        "collision": bool(info.get("collision", info.get("crashed", False))),
    }
    for key, source in (
        ("speed", "speed"),
        ("success", "success"),
        ("success", "is_success"),
        ("route_completion", "route_completion"),
        ("lane", "lane_index"),
    ):
        if source in info and key not in values:
            values[key] = info[source]
    return values


def _outcome(info: dict, terminated: bool) -> str:
    if bool(info.get("collision", info.get("crashed", False))):
        return "collision"
    if info.get("success", info.get("is_success")):
        return "success"
    if info.get("left_domain"):
        return "left domain"  # out of the region a certificate covers
    return "terminated" if terminated else "time limit"


_WORKER: dict[tuple[str, bool], _Episodes] = {}


def _one_thread_per_worker() -> None:
    """Pool initializer: the workers are the parallelism, so each computes on one thread (torch
    and BLAS would otherwise start a thread per core in every worker and spin against each
    other); a thread count the user set in the environment is kept."""
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(variable, "1")


def _run_in_worker(config: EvalConfig, run: str, index: int) -> dict:
    key = (json.dumps(config.as_dict(), sort_keys=True), run == "shielded")
    if key not in _WORKER:
        _WORKER[key] = _Episodes(config, shielded=run == "shielded")
    return _WORKER[key].run(run, index)


def run_evaluation(
    config: EvalConfig,
    out_dir: str | Path,
    runs: Sequence[str] = ("shielded",),
    workers: int = 1,
    on_episode: Callable[[str, dict], None] | None = None,
) -> dict[str, list[dict]]:
    """Run every episode of every run; write ``config.json`` and one JSONL per run into
    ``out_dir`` (earlier logs there are replaced). Returns the records by run, in episode order.

    Raises:
        ValueError: for unknown runs, a worker count below 1, an unknown env, policy or preset.
    """
    unknown = set(runs) - set(RUNS)
    if unknown or not runs:
        raise ValueError(f"runs must be among {RUNS}, got {list(runs)}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    probe = _Episodes(config, shielded="shielded" in runs)  # fail fast, here, on misuse
    evidence = getattr(probe.shield, "evidence", []) if "shielded" in runs else []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {"config": config.as_dict(), "runs": list(runs), "workers": workers,
               "evidence": evidence}  # fmt: skip
    atomic_write(out / "config.json", json.dumps(written, indent=2))
    recorders = {}
    for run in runs:
        (out / f"{run}.jsonl").unlink(missing_ok=True)
        recorders[run] = EpisodeRecorder(out / f"{run}.jsonl")
    results: dict[str, list[dict]] = {run: [] for run in runs}
    tasks = [(run, index) for run in runs for index in range(config.episodes)]

    def collect(run: str, record: dict) -> None:
        recorders[run].write(record)
        results[run].append(record)
        if on_episode is not None:
            on_episode(run, record)

    try:
        if workers == 1:
            for run, index in tasks:
                collect(run, _run_in_worker(config, run, index))
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(
                workers, mp_context=context, initializer=_one_thread_per_worker
            ) as pool:
                futures = {pool.submit(_run_in_worker, config, *task): task for task in tasks}
                try:
                    for future in as_completed(futures):
                        collect(futures[future][0], future.result())
                except BaseException:
                    pool.shutdown(cancel_futures=True)  # the finished episodes are kept
                    raise
    finally:
        for recorder in recorders.values():
            recorder.close()
    return {run: sorted(records, key=lambda r: r["episode"]) for run, records in results.items()}
