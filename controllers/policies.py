"""Policy adapters: anything that maps an observation to an action, behind one interface.

- a plain callable ``obs -> action``;
- a Stable-Baselines3 model (``model.predict``), with its Q-values where it has a Q-network
  (DQN), so that a discrete shield can pick the best safe action;
- a torch module (for Discrete spaces its output is read as action scores);
- spec strings for the command line: ``random``, a shipped policy by name (``highway-dqn``),
  ``module.path:callable``, ``sb3:ALGO:path.zip`` and ``torch:path.pt`` (a ``torch.export``
  program saved with ``torch.export.save``: it holds the graph as well as the weights, and
  loads without unpickling Python objects; an SB3 ``.zip`` holds cloudpickled objects, so load
  only your own).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np


class PolicyAdapter:
    """A policy as ``policy(observation) -> action``; ``q_values`` where the policy has them."""

    name: str = "policy"

    def __call__(self, observation: Any) -> Any:
        """The action for one observation."""
        raise NotImplementedError

    def q_values(self, observation: Any) -> np.ndarray | None:
        """Action values for Discrete spaces, or None when the policy has none."""
        return None

    def seed(self, seed: int | None) -> None:
        """Seed the policy's randomness, if it has any (here: none)."""


class CallablePolicy(PolicyAdapter):
    """A plain function ``obs -> action``."""

    def __init__(self, function: Callable[[Any], Any], name: str | None = None) -> None:
        if not callable(function):
            raise TypeError(f"a policy must be callable, got {type(function).__name__}")
        self.function = function
        self.name = name or getattr(function, "__name__", "callable")

    def __call__(self, observation: Any) -> Any:
        """``function(observation)``."""
        return self.function(observation)

    def seed(self, seed: int | None) -> None:
        """Seed the global generators a plain function may draw from (``random``,
        ``numpy.random``), so that its episodes are reproducible."""
        import random

        random.seed(seed)
        np.random.seed(None if seed is None else seed % 2**32)


class RandomPolicy(PolicyAdapter):
    """Uniformly random actions from the action space (seeded)."""

    name = "random"

    def __init__(self, action_space: gym.Space, seed: int | None = None) -> None:
        self.action_space = action_space
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        """Seed the action space's sampler."""
        self.action_space.seed(seed)

    def __call__(self, observation: Any) -> Any:
        """A random action."""
        return self.action_space.sample()


class SB3Policy(PolicyAdapter):
    """A Stable-Baselines3 model; deterministic actions by default."""

    def __init__(self, model: Any, deterministic: bool = True) -> None:
        if not hasattr(model, "predict"):
            raise TypeError("an SB3 policy needs a model with predict(observation)")
        self.model = model
        self.deterministic = deterministic
        self.name = f"sb3:{type(model).__name__}"

    def __call__(self, observation: Any) -> Any:
        """``model.predict(observation)[0]``."""
        return self.model.predict(observation, deterministic=self.deterministic)[0]

    def q_values(self, observation: Any) -> np.ndarray | None:
        """The Q-network's values for one observation (DQN-like models), else None."""
        q_net = getattr(getattr(self.model, "policy", None), "q_net", None)
        if q_net is None:
            return None
        import torch

        tensor, _ = self.model.policy.obs_to_tensor(observation)
        with torch.no_grad():
            return q_net(tensor).cpu().numpy().reshape(-1)


class TorchModulePolicy(PolicyAdapter):
    """A torch module ``obs (float32 tensor) -> output``; Discrete spaces take the argmax."""

    def __init__(self, module: Any, action_space: gym.Space | None = None) -> None:
        self.module = module
        self.action_space = action_space
        self.name = f"torch:{type(module).__name__}"

    def _output(self, observation: Any) -> np.ndarray:
        import torch

        with torch.no_grad():
            tensor = torch.as_tensor(np.asarray(observation, dtype=np.float32))
            return self.module(tensor).cpu().numpy()

    def __call__(self, observation: Any) -> Any:
        """The module's output, or its argmax for a Discrete action space."""
        output = self._output(observation)
        if isinstance(self.action_space, gym.spaces.Discrete):
            return int(np.argmax(output))
        return output

    def q_values(self, observation: Any) -> np.ndarray | None:
        """The outputs as action values, for Discrete spaces."""
        if isinstance(self.action_space, gym.spaces.Discrete):
            return self._output(observation).reshape(-1)
        return None


SHIPPED = {"highway-dqn": Path(__file__).parent / "models" / "highway_dqn.pt2"}
"""Policies that ship with barrier-shield, by name: ``highway-dqn`` is the DQN of
``examples/train_highway_dqn.py`` on highway-fast-v0 (Kinematics observation, meta-actions)."""


def as_policy(policy: Any, action_space: gym.Space | None = None) -> PolicyAdapter:
    """Wrap a callable, an SB3 model or a torch module as a :class:`PolicyAdapter`."""
    if isinstance(policy, PolicyAdapter):
        return policy
    if hasattr(policy, "predict") and hasattr(policy, "policy"):
        return SB3Policy(policy)
    try:
        import torch

        if isinstance(policy, torch.nn.Module):
            return TorchModulePolicy(policy, action_space)
    except ImportError:
        pass
    return CallablePolicy(policy)


def load_policy(spec: str, action_space: gym.Space, seed: int | None = None) -> PolicyAdapter:
    """A policy from a spec string (see the module docstring).

    Raises:
        ValueError: for a spec of none of the known forms, with the forms listed.
        FileNotFoundError: for a model file that does not exist.
    """
    forms = "random, highway-dqn, module.path:callable, sb3:ALGO:path.zip, torch:path.pt"
    if spec == "random":
        return RandomPolicy(action_space, seed)
    if spec in SHIPPED:
        import torch

        return TorchModulePolicy(torch.export.load(SHIPPED[spec]).module(), action_space)
    kind, _, rest = spec.partition(":")
    if kind == "sb3":
        algorithm, _, path = rest.partition(":")
        if not algorithm or not path:
            raise ValueError(
                f"an SB3 spec is sb3:ALGO:path.zip (e.g. sb3:DQN:model.zip), got {spec!r}"
            )
        _require_file(path)
        import stable_baselines3

        if not hasattr(stable_baselines3, algorithm):
            raise ValueError(f"stable_baselines3 has no algorithm {algorithm!r}")
        return SB3Policy(getattr(stable_baselines3, algorithm).load(path, device="cpu"))
    if kind == "torch":
        _require_file(rest)
        import torch

        return TorchModulePolicy(torch.export.load(rest).module(), action_space)
    if kind and rest:
        module = importlib.import_module(kind)
        if not hasattr(module, rest):
            raise ValueError(f"module {kind!r} has no attribute {rest!r}")
        return CallablePolicy(getattr(module, rest), name=spec)
    raise ValueError(f"unknown policy spec {spec!r}; use one of: {forms}")


def _require_file(path: str) -> None:
    if not Path(path).is_file():
        raise FileNotFoundError(f"no model file at {path!r}")
