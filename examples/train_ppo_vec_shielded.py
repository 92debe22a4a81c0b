"""Train Stable-Baselines3's PPO behind the shield on a vector environment, and evaluate it raw
and shielded.

Each of the ``--envs`` sub-environments of SB3's ``make_vec_env`` runs behind its own preset
shield (``wrapper_class=shielded_env``, the preset chosen from the environment), so PPO explores
only the actions the shield lets through and pays ``--penalty`` on each step the shield changed
its action. Printed: the training steps with the collisions and interventions during training,
then the trained policy's evaluation on ``--eval-episodes`` episodes (other seeds), raw and
shielded: mean reward, collisions, interventions.

    python examples/train_ppo_vec_shielded.py [--env highway-fast-v0] [--steps 4096]
        [--envs 2] [--penalty 0.1] [--seed 0] [--eval-episodes 10] [--out ppo_shielded.zip]
"""

from __future__ import annotations

import argparse

import highway_env  # noqa: F401 - registers highway-env's ids
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

import shield.envs  # noqa: F401 - registers the reference environments
from shield.vector import shielded_env


class ShieldCounts(BaseCallback):
    """Steps, collisions and interventions seen through the VecEnv's infos."""

    def __init__(self) -> None:
        super().__init__()
        self.collisions = self.interventions = self.steps = 0

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            self.collisions += bool(info.get("crashed", info.get("collision", False)))
            self.interventions += bool(info["shield"].intervened) if "shield" in info else 0
            self.steps += 1
        return True


def evaluate(model: PPO, vec: VecEnv, episodes: int) -> dict[str, float]:
    """Mean episode reward, collisions per episode and the intervention rate over ``episodes``
    episodes of ``vec`` (a collision ends an episode)."""
    observation = vec.reset()
    rewards, totals = [], np.zeros(vec.num_envs)
    collisions = interventions = steps = 0
    while len(rewards) < episodes:
        actions, _ = model.predict(observation, deterministic=True)
        observation, reward, done, infos = vec.step(actions)
        totals += reward
        for i, info in enumerate(infos):
            steps += 1
            interventions += bool(info["shield"].intervened) if "shield" in info else 0
            if done[i]:
                collisions += bool(info.get("crashed", info.get("collision", False)))
                rewards.append(totals[i])
                totals[i] = 0.0
    return {"reward": float(np.mean(rewards)), "collisions": collisions / len(rewards),
            "interventions": interventions / steps}  # fmt: skip


def main() -> None:
    """Train, evaluate, save."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="highway-fast-v0")
    parser.add_argument("--steps", type=int, default=4096, help="training steps (4096)")
    parser.add_argument("--envs", type=int, default=2, help="sub-environments (2)")
    parser.add_argument("--penalty", type=float, default=0.1, help="intervention penalty")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--out", default="ppo_shielded.zip")
    args = parser.parse_args()
    shielded = {"intervention_penalty": args.penalty}
    vec = make_vec_env(args.env, n_envs=args.envs, seed=args.seed, wrapper_class=shielded_env,
                       wrapper_kwargs=shielded)  # fmt: skip
    model = PPO("MlpPolicy", vec, n_steps=max(64, args.steps // (4 * args.envs)), batch_size=64,
                seed=args.seed, device="cpu", verbose=0)  # fmt: skip
    counts = ShieldCounts()
    model.learn(total_timesteps=args.steps, callback=counts, progress_bar=True)
    rate = counts.interventions / max(counts.steps, 1)
    print(f"trained {counts.steps} steps behind the shield: {counts.collisions} collisions, "
          f"{counts.interventions} interventions ({rate:.1%})")  # fmt: skip
    model.save(args.out)
    seed = args.seed + 10_000  # evaluation seeds apart from training's
    for name, kwargs in (("raw", {}), ("shielded", {"wrapper_class": shielded_env})):
        vec = make_vec_env(args.env, n_envs=args.envs, seed=seed, **kwargs)
        result = evaluate(model, vec, args.eval_episodes)
        shares = f"{result['collisions']:.2f}, interventions {result['interventions']:.1%}"
        print(f"{name}: mean reward {result['reward']:.2f}, collisions per episode {shares}")
    print(f"model saved to {args.out}")


if __name__ == "__main__":
    main()
