"""The learned meta-controller against the rule-based one, in the same shield on the same seeds.

Shield: ``highway-learned`` (RSS monitor and certified pair barrier) in ``switch`` style on
``highway-fast-v0``, switched either by the rule (:class:`~shield.runtime.meta_controller.
MetaController`, to the SC when a margin is below 0, back after two steps with every margin
>= 0.5 m) or by the learned meta-controller (``controllers/models/meta_controller.npz``,
:mod:`shield.highway.meta_controller`). ACs: the shipped DQN and the aggressive driver. Episode
``i`` resets the traffic and seeds the policy with ``seed + i``, the same for every row.

Printed per row, over N episodes: collisions (episodes that crashed), the fraction of steps the
SC drove, the number of switches per episode (changes of who drives, the shield's own overrides
included), the mean speed (m/s), and the shield's decision latency per step, median and p99 (µs).

    python benchmarks/meta_controller.py [--episodes 50] [--seed 0] [--model PATH]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import torch

from shield.highway.collection import ENV_ID, make_policy
from shield.highway.meta_controller import DEFAULT_MODEL, load_meta_controller
from shield.highway.presets import build_highway
from shield.runtime.wrapper import ShieldWrapper


def run(policy_name: str, model: Path | None, episodes: int, seed: int) -> dict[str, float]:
    """One row: the shield switched by the rule (``model`` None) or by the learned MC."""
    env = gym.make(ENV_ID)
    shield, adapter = build_highway(env, "highway-learned", "switch")
    if model is not None:
        shield.switching = load_meta_controller(model)
    wrapped = ShieldWrapper(env, shield, adapter)
    policy = make_policy(policy_name, env)
    crashes, sc_steps, steps, switches, speeds, latencies = 0, 0, 0, [], [], []
    for i in range(episodes):
        policy.seed(seed + i)
        observation, _ = wrapped.reset(seed=seed + i)
        modes, done = [], False
        while not done:
            observation, _, terminated, truncated, info = wrapped.step(policy(observation))
            decision = info["shield"]
            modes.append(decision.mode.value)
            speeds.append(info["speed"])
            latencies.append(decision.latency_s)
            done = terminated or truncated
        crashes += bool(info["crashed"])
        sc_steps += modes.count("SC")
        steps += len(modes)
        switches.append(sum(a != b for a, b in zip(["AC", *modes], modes, strict=False)))
    env.close()
    micro = np.array(latencies) * 1e6
    return {
        "collisions": crashes, "sc": sc_steps / steps, "switches": float(np.mean(switches)),
        "speed": float(np.mean(speeds)), "median": float(np.median(micro)),
        "p99": float(np.percentile(micro, 99)),
    }  # fmt: skip


def main() -> None:
    """Run every row and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL)
    parser.add_argument("--policies", nargs="+", default=["dqn", "aggressive"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"highway-learned, switch style, {ENV_ID}, N = {args.episodes} episodes per row")
    header = (
        f"{'AC':<11}{'meta-controller':<17}{'collisions':>11}{'SC steps':>10}"
        f"{'switches/ep':>13}{'speed m/s':>11}{'latency median / p99 µs':>26}"
    )
    print(header)
    for name in args.policies:
        for label, model in (("rule-based", None), ("learned", args.model)):
            row = run(name, model, args.episodes, args.seed)
            print(
                f"{name:<11}{label:<17}{row['collisions']:>11d}{row['sc']:>10.1%}"
                f"{row['switches']:>13.2f}{row['speed']:>11.2f}"
                f"{row['median']:>16.0f} / {row['p99']:.0f}"
            )


if __name__ == "__main__":
    main()
