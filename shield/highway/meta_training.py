"""Double DQN for the learned meta-controller (SBF-DRL's Algorithm 1) on
:class:`~shield.highway.meta_env.MetaControlEnv`.

A replay buffer of transitions ``(x, choice, reward, x', done)`` whose rewards carry the
barrier-guided labels (:class:`~shield.highway.meta_env.RewardShaping`); epsilon-greedy
exploration falling linearly from ``epsilon_start`` to ``epsilon_end`` over the first
``exploration_fraction`` of the steps; after ``learning_starts`` steps, one gradient step per
environment step on a batch, with the double-Q target ``r + gamma (1 - done)
Q_target(x', argmax_a Q(x', a))`` (the online network picks, the target network evaluates) and
the Huber loss; the target network is copied from the online one every ``target_sync`` steps.
Counted in steps, never in time: the same configuration and seed give the same network
(one torch thread; episode ``i`` resets the traffic with ``seed * 100_003 + i``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from shield.runtime.learned_switching import QNetwork

from .meta_env import MetaControlEnv, RewardShaping

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True)
class TrainConfig:
    """The double DQN's settings (steps are environment steps, one MC decision each)."""

    steps: int = 8_000
    seed: int = 0
    hidden: tuple[int, ...] = (64, 64)
    gamma: float = 0.9
    learning_rate: float = 5e-4
    batch_size: int = 64
    buffer_size: int = 10_000
    learning_starts: int = 500
    target_sync: int = 200
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    exploration_fraction: float = 0.4
    policies: tuple[str, ...] = ("dqn", "aggressive")
    shaping: RewardShaping = field(default_factory=RewardShaping)

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "buffer_size", "target_sync"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        if not 0.0 < self.exploration_fraction <= 1.0:
            raise ValueError(
                f"exploration_fraction must be in (0, 1], got {self.exploration_fraction}"
            )
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden must list positive layer widths, got {self.hidden}")

    def epsilon(self, step: int) -> float:
        """The exploration rate at ``step``."""
        progress = min(1.0, step / (self.exploration_fraction * self.steps))
        return self.epsilon_start + progress * (self.epsilon_end - self.epsilon_start)


def q_module(n_inputs: int, hidden: tuple[int, ...]) -> torch.nn.Sequential:
    """The torch Q-network: ReLU layers of widths ``hidden``, then one value per choice."""
    import torch

    layers: list = []
    width = n_inputs
    for size in hidden:
        layers += [torch.nn.Linear(width, size), torch.nn.ReLU()]
        width = size
    layers.append(torch.nn.Linear(width, 3))
    return torch.nn.Sequential(*layers).double()


def to_network(module: torch.nn.Sequential) -> QNetwork:
    """The NumPy :class:`~shield.runtime.learned_switching.QNetwork` of a :func:`q_module`."""
    import torch

    linear = [layer for layer in module if isinstance(layer, torch.nn.Linear)]
    return QNetwork(
        tuple(layer.weight.detach().numpy().T.copy() for layer in linear),
        tuple(layer.bias.detach().numpy().copy() for layer in linear),
    )


class ReplayBuffer:
    """A ring buffer of transitions, sampled uniformly with the trainer's generator."""

    def __init__(self, size: int, n_inputs: int) -> None:
        self.x = np.zeros((size, n_inputs))
        self.next_x = np.zeros((size, n_inputs))
        self.choice = np.zeros(size, dtype=np.int64)
        self.reward = np.zeros(size)
        self.done = np.zeros(size)
        self.size, self.count = size, 0

    def add(
        self, x: np.ndarray, choice: int, reward: float, next_x: np.ndarray, done: bool
    ) -> None:
        """Store one transition (the oldest is overwritten when full)."""
        i = self.count % self.size
        self.x[i], self.choice[i], self.reward[i] = x, choice, reward
        self.next_x[i], self.done[i] = next_x, float(done)
        self.count += 1

    def sample(self, rng: np.random.Generator, batch: int) -> tuple[np.ndarray, ...]:
        """``batch`` transitions: inputs, choices, rewards, next inputs, done flags."""
        index = rng.integers(0, min(self.count, self.size), batch)
        return (
            self.x[index], self.choice[index], self.reward[index],
            self.next_x[index], self.done[index],
        )  # fmt: skip


@dataclass
class TrainStats:
    """What training saw: per episode the return, whether it crashed, its length."""

    returns: list[float] = field(default_factory=list)
    crashes: list[bool] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)


def train(
    config: TrainConfig,
    on_step: Callable[[int, TrainStats], None] | None = None,
    checkpoint: Callable[[int, QNetwork], None] | None = None,
    checkpoint_every: int = 0,
    env: MetaControlEnv | None = None,
) -> tuple[QNetwork, TrainStats]:
    """Train the meta-controller's network (module docstring).

    Args:
        config: the settings and the seed.
        on_step: called after every step with the steps done and the statistics (progress).
        checkpoint: called with the steps done and the network every ``checkpoint_every``
            steps (0: never).
        env: the environment (default: a new :class:`MetaControlEnv` of ``config``'s policies
            and shaping; closed at the end only when made here).
    """
    import torch

    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    own = env is None
    env = env or MetaControlEnv(config.policies, config.shaping)
    n_inputs = env.observation_space.shape[0]
    online = q_module(n_inputs, config.hidden)
    target = q_module(n_inputs, config.hidden)
    target.load_state_dict(online.state_dict())
    optimiser = torch.optim.Adam(online.parameters(), lr=config.learning_rate)
    buffer = ReplayBuffer(config.buffer_size, n_inputs)
    stats = TrainStats()
    episode, episode_return, length = 0, 0.0, 0
    x, _ = env.reset(seed=config.seed * 100_003)
    try:
        for step in range(1, config.steps + 1):
            if rng.random() < config.epsilon(step - 1):
                choice = int(rng.integers(0, 3))
            else:
                with torch.no_grad():
                    choice = int(online(torch.as_tensor(x)).argmax())
            next_x, reward, terminated, truncated, info = env.step(choice)
            buffer.add(x, choice, reward, next_x, terminated)  # a time limit is not an end
            episode_return += reward
            length += 1
            if terminated or truncated:
                stats.returns.append(episode_return)
                stats.crashes.append(info["crashed"])
                stats.lengths.append(length)
                episode, episode_return, length = episode + 1, 0.0, 0
                x, _ = env.reset(seed=config.seed * 100_003 + episode)
            else:
                x = next_x
            if step >= config.learning_starts:
                _gradient_step(online, target, optimiser, buffer, rng, config)
            if step % config.target_sync == 0:
                target.load_state_dict(online.state_dict())
            if checkpoint is not None and checkpoint_every and step % checkpoint_every == 0:
                checkpoint(step, to_network(online))
            if on_step is not None:
                on_step(step, stats)
    finally:
        if own:
            env.close()
    return to_network(online), stats


def _gradient_step(online, target, optimiser, buffer, rng, config: TrainConfig) -> None:
    """One double-DQN update on a batch (module docstring)."""
    import torch

    x, choice, reward, next_x, done = (
        torch.as_tensor(a) for a in buffer.sample(rng, config.batch_size)
    )
    with torch.no_grad():
        best = online(next_x).argmax(dim=1, keepdim=True)  # the online network picks
        value = target(next_x).gather(1, best).squeeze(1)  # the target network evaluates
        y = reward + config.gamma * (1.0 - done) * value
    q = online(x).gather(1, choice.unsqueeze(1)).squeeze(1)
    loss = torch.nn.functional.smooth_l1_loss(q, y)
    optimiser.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(online.parameters(), 10.0)
    optimiser.step()
