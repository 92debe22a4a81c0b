"""Per-step overhead of the shield around a cheap environment, beside the peer libraries.

The environment is :class:`shield.envs.SingleIntegratorObstacles` (a velocity-controlled point,
three discs, Box actions, ``dt = 0.1`` s). A goal-seeking policy with noise drives it, so the
filter is active on many steps. For every shield, each episode is run wrapped and then replayed
raw from the same seed with the actions the wrapped run executed, so both visit the same
states; the overhead of a step is its wrapped time minus its raw time (paired). Printed: the
median and p99 overhead (µs) and the ratio of each peer's median to ours, measured in the same
process.

Shields: ours (``ShieldWrapper`` with the ``integrator-obstacles`` preset, style ``filter``
for the comparison, ``hybrid`` too), and, in their own virtual environments (their jax pins
conflict), ``run-time-assurance``'s explicit ASIF and ``cbfpy`` (elastiqp and qpax backends),
each inside a minimal ``gymnasium.Wrapper`` that filters the action before ``env.step``, as a
user would integrate it. Every peer row is measured in the peer's venv beside a fresh
measurement of ours there. Peer venvs (see ``benchmarks/peers/*.py`` for the installs)::

    python benchmarks/wrapper_overhead.py [--episodes 20] \\
        [--rta-python /tmp/venv/rta/bin/python] [--cbfpy-python /tmp/venv/cbfpy/bin/python]

``--vector [N]`` measures instead the vector shield (:mod:`shield.vector`) over a
``SyncVectorEnv`` of N sub-environments (8): per sub-environment step, the overhead of the
``ShieldVectorWrapper`` (its Box corrections solved in one batch from 16 sub-environments on,
``shield.runtime.vector.BATCH_MIN``) and of a ``ShieldWrapper``
inside each sub-environment, against one ``ShieldWrapper`` on one environment::

    python benchmarks/wrapper_overhead.py --vector 8 [--episodes 20]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false")

import gymnasium as gym
import numpy as np

from shield.envs.integrators import SingleIntegratorObstacles
from shield.presets.integrators import GAIN, integrator_obstacles
from shield.runtime.wrapper import ShieldWrapper

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
STEPS = 200


class FilterWrapper(gym.Wrapper):
    """A peer's filter ``(state, action) -> action`` applied before ``env.step``."""

    def __init__(self, env: gym.Env, solve: Callable[[np.ndarray, np.ndarray], np.ndarray]):
        super().__init__(env)
        self.solve = solve
        self._state = np.zeros(2)
        self.executed = np.zeros(2)

    def reset(self, **kwargs):
        """Reset and keep the state (the observation)."""
        observation, info = self.env.reset(**kwargs)
        self._state = observation
        return observation, info

    def step(self, action):
        """Filter, then step."""
        self.executed = np.clip(self.solve(self._state, np.asarray(action)), -1.0, 1.0)
        observation, reward, terminated, truncated, info = self.env.step(self.executed)
        self._state = observation
        return observation, reward, terminated, truncated, info


def policy(observation: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Full speed at the goal (5, 0), with noise: it keeps running into the discs."""
    heading = np.array([5.0, 0.0]) - observation
    action = heading / max(np.linalg.norm(heading), 1e-9) + rng.normal(scale=0.4, size=2)
    return np.clip(action, -1.0, 1.0)


def paired_overheads(
    wrap: Callable[[gym.Env], gym.Env],
    executed: Callable[[gym.Env, dict], np.ndarray],
    episode: int,
) -> tuple[list[int], int]:
    """Per-step (wrapped - raw) nanoseconds of one episode, and the steps where the shield
    changed the action."""
    rng = np.random.default_rng(episode)
    wrapped = wrap(SingleIntegratorObstacles(max_steps=STEPS))
    observation, _ = wrapped.reset(seed=episode)
    times, actions, changed = [], [], 0
    for _ in range(STEPS):
        action = policy(observation, rng)
        start = time.perf_counter_ns()
        observation, _, terminated, truncated, info = wrapped.step(action)
        times.append(time.perf_counter_ns() - start)
        actions.append(executed(wrapped, info))
        changed += not np.array_equal(actions[-1], action)
        if terminated or truncated:
            break
    raw = SingleIntegratorObstacles(max_steps=STEPS)
    raw.reset(seed=episode)
    overheads = []
    for t, action in enumerate(actions):
        start = time.perf_counter_ns()
        raw.step(action)
        overheads.append(times[t] - (time.perf_counter_ns() - start))
    return overheads, changed


def ours(style: str) -> tuple[Callable, Callable]:
    """Our ShieldWrapper (the preset), and how to read what it executed."""
    return (
        lambda env: ShieldWrapper(env, integrator_obstacles(env, style)),
        lambda env, info: info["shield"].executed,
    )


def peer(make_solve: Callable[[], Callable]) -> tuple[Callable, Callable]:
    """A peer filter inside FilterWrapper (built once, reused by every episode)."""
    solve = make_solve()
    return (lambda env: FilterWrapper(env, solve), lambda env, info: env.executed)


def make_peer(name: str) -> Callable[[], Callable]:
    """The constructor of a peer filter, on the env's obstacles and our class-K gain."""
    obstacles = SingleIntegratorObstacles().obstacles
    if name == "rta":
        from peers.rta_peer import make_rta_filter

        return lambda: make_rta_filter(obstacles, alpha=GAIN, bound=1.0)
    from peers.cbfpy_peer import make_cbfpy_obstacle_filter

    backend = name.split(":")[1]
    return lambda: make_cbfpy_obstacle_filter(obstacles, alpha=GAIN, bound=1.0, backend=backend)


def measure(names: list[str], episodes: int) -> list[dict]:
    """Rows ``{shield, median_us, p99_us, steps, changed}``; ours first, then the peers. The
    shields take turns episode by episode, so that drifts of the machine touch them alike."""
    makers = {"ours, filter": ours("filter"), "ours, hybrid": ours("hybrid")}
    makers.update({name: peer(make_peer(name)) for name in names})
    for wrap, executed in makers.values():  # warm up
        paired_overheads(wrap, executed, episodes)
    overheads: dict[str, list[int]] = {name: [] for name in makers}
    changed = dict.fromkeys(makers, 0)
    for episode in range(episodes):
        for name, (wrap, executed) in makers.items():
            values, count = paired_overheads(wrap, executed, episode)
            overheads[name] += values
            changed[name] += count
    return [
        {
            "shield": name,
            "median_us": float(np.median(values) / 1e3),
            "p99_us": float(np.percentile(values, 99) / 1e3),
            "steps": len(values),
            "changed": changed[name],
        }
        for name, values in overheads.items()
    ]


def vector_overheads(kind: str, count: int, episode: int) -> list[float]:
    """Per-sub-environment-step (wrapped - raw) nanoseconds of one run of ``STEPS`` vector steps
    of ``count`` sub-environments: ``vector``, a ShieldVectorWrapper over a SyncVectorEnv;
    ``inside``, a ShieldWrapper inside each sub-environment of a SyncVectorEnv. The raw run
    replays the batches the sub-environments executed, from the same seeds."""
    from gymnasium.vector import SyncVectorEnv

    from shield.runtime.vector import ShieldVectorWrapper

    def plain() -> gym.Env:
        return SingleIntegratorObstacles(max_steps=STEPS // 4)

    def shielded() -> gym.Env:
        env = plain()
        return ShieldWrapper(env, integrator_obstacles(env, "hybrid"))

    if kind == "vector":
        env = ShieldVectorWrapper(SyncVectorEnv([plain] * count),
                                  lambda: integrator_obstacles(plain(), "hybrid"))  # fmt: skip
    else:
        env = SyncVectorEnv([shielded] * count)
    rng = np.random.default_rng(episode)
    seeds = [episode * count + i for i in range(count)]
    observation, _ = env.reset(seed=seeds)
    times, batches = [], []
    for _ in range(STEPS):
        actions = np.stack([policy(row, rng) for row in observation])
        start = time.perf_counter_ns()
        observation, _, _, _, info = env.step(actions)
        times.append(time.perf_counter_ns() - start)
        decisions = info.get("shield", [None] * count)
        batches.append(np.stack([
            actions[i] if decisions[i] is None else np.clip(decisions[i].executed, -1.0, 1.0)
            for i in range(count)
        ]))  # fmt: skip
    raw = SyncVectorEnv([plain] * count)
    raw.reset(seed=seeds)
    overheads = []
    for t, batch in enumerate(batches):
        start = time.perf_counter_ns()
        raw.step(batch)
        overheads.append((times[t] - (time.perf_counter_ns() - start)) / count)
    return overheads


def measure_vector(count: int, episodes: int) -> list[dict]:
    """Rows ``{shield, median_us, p99_us, steps}``: one ShieldWrapper (hybrid) per step, and per
    sub-environment step the ShieldVectorWrapper and a ShieldWrapper inside each
    sub-environment, taking turns run by run."""
    single_wrap, single_executed = ours("hybrid")
    paired_overheads(single_wrap, single_executed, episodes)  # warm up
    vector_overheads("vector", count, episodes)
    vector_overheads("inside", count, episodes)
    values: dict[str, list[float]] = {"ShieldWrapper, one env": [],
                                      f"ShieldVectorWrapper, {count} envs": [],
                                      f"ShieldWrapper inside each of {count} envs": []}  # fmt: skip
    names = list(values)
    for episode in range(episodes):
        values[names[0]] += paired_overheads(single_wrap, single_executed, episode)[0]
        values[names[1]] += vector_overheads("vector", count, episode)
        values[names[2]] += vector_overheads("inside", count, episode)
    return [
        {"shield": name, "median_us": float(np.median(v) / 1e3),
         "p99_us": float(np.percentile(v, 99) / 1e3), "steps": len(v)}
        for name, v in values.items()
    ]  # fmt: skip


def print_vector(count: int, episodes: int) -> None:
    """The --vector table: per sub-environment step, against one ShieldWrapper."""
    from rich.console import Console
    from rich.table import Table

    rows = measure_vector(count, episodes)
    table = Table(title=f"Per-step overhead per sub-environment, hybrid style, {count} envs "
                        "(wrapped minus raw, paired)")  # fmt: skip
    for column in ("shield", "median µs", "p99 µs", "× one ShieldWrapper", "steps"):
        table.add_column(column, justify="left" if column == "shield" else "right")
    base = rows[0]["median_us"]
    for row in rows:
        table.add_row(row["shield"], f"{row['median_us']:.1f}", f"{row['p99_us']:.1f}",
                      f"{row['median_us'] / base:.2f}", str(row["steps"]))  # fmt: skip
    Console().print(table)
    print(f"{episodes} runs of {STEPS} vector steps; a vector step's overhead is divided by the "
          "number of sub-environments; SyncVectorEnv, NEXT_STEP autoreset")  # fmt: skip


def main() -> None:
    """Measure here, then in each peer venv; print one table per environment."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per shield (20)")
    parser.add_argument("--rta-python", default="/tmp/venv/rta/bin/python")
    parser.add_argument("--cbfpy-python", default="/tmp/venv/cbfpy/bin/python")
    parser.add_argument("--peers", nargs="*", help=argparse.SUPPRESS)  # in a peer venv
    parser.add_argument("--vector", type=int, nargs="?", const=8, metavar="N",
                        help="the vector wrapper over N sub-environments (8) instead")  # fmt: skip
    args = parser.parse_args()
    if args.vector:
        print_vector(args.vector, args.episodes)
        return
    if args.peers is not None:
        print(json.dumps(measure(args.peers, args.episodes)))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console()
    groups = [("this venv", measure([], args.episodes))]
    for python, peers in (
        (args.rta_python, ["rta"]),
        (args.cbfpy_python, ["cbfpy:elastiqp", "cbfpy:qpax"]),
    ):
        if not Path(python).exists():
            console.print(f"[yellow]skipping {peers}: no interpreter at {python}")
            continue
        with console.status(f"measuring {', '.join(peers)} in {python}..."):
            out = subprocess.run(
                [python, __file__, "--episodes", str(args.episodes), "--peers", *peers],
                capture_output=True,
                text=True,
            )
        if out.returncode:
            console.print(f"[red]{peers} failed:\n{out.stderr[-2000:]}")
            continue
        groups.append((Path(python).parents[1].name, json.loads(out.stdout.splitlines()[-1])))
    table = Table(title="Per-step overhead of the shield (wrapped minus raw, paired steps)")
    for column in ("venv", "shield", "median µs", "p99 µs", "× ours", "steps", "changed"):
        table.add_column(column, justify="left" if column in ("venv", "shield") else "right")
    for where, rows in groups:
        base = rows[0]["median_us"]
        for row in rows:
            table.add_row(
                where,
                row["shield"],
                f"{row['median_us']:.1f}",
                f"{row['p99_us']:.1f}",
                f"{row['median_us'] / base:.2f}",
                str(row["steps"]),
                str(row["changed"]),
            )
    console.print(table)
    console.print(
        f"{args.episodes} episodes of at most {STEPS} steps per shield; × ours: the median "
        "against ours (filter) in the same venv; changed: steps whose action the shield changed"
    )


if __name__ == "__main__":
    main()
