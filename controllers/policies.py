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
import logging
import math
import os
import sys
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

    def mismatch(self, observation_space: gym.Space, action_space: gym.Space) -> str:
        """What makes the policy unfit for an environment with these spaces, as a phrase (its
        model was trained on other observations or actions), or "" when it fits or cannot tell
        (here: cannot tell)."""
        return ""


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

    def mismatch(self, observation_space: gym.Space, action_space: gym.Space) -> str:
        """Where the model's own spaces (saved with it) differ from the environment's."""
        problems = []
        for what, theirs, ours in (
            ("observations", getattr(self.model, "observation_space", None), observation_space),
            ("actions", getattr(self.model, "action_space", None), action_space),
        ):
            if theirs is not None and _space_shape(theirs) != _space_shape(ours):
                problems.append(f"the model's {what} are {theirs}, the environment's {ours}")
        return "; ".join(problems)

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

    def __init__(
        self,
        module: Any,
        action_space: gym.Space | None = None,
        input_shape: tuple[int, ...] | None = None,
        output_shape: tuple[int, ...] | None = None,
    ) -> None:
        self.module = module
        self.action_space = action_space
        self.input_shape, self.output_shape = input_shape, output_shape
        self.name = f"torch:{type(module).__name__}"

    @classmethod
    def from_program(cls, program: Any, action_space: gym.Space | None) -> TorchModulePolicy:
        """A ``torch.export`` program as a policy; the shapes it was exported with (its first
        input's and output's) are kept, to tell a policy of another environment."""
        inputs = list(program.graph_signature.user_inputs) or [None]
        shapes: dict[str, tuple[int, ...]] = {}
        for node in program.graph.nodes:
            value = node.meta.get("val")
            if node.op == "placeholder" and node.name == inputs[0] and value is not None:
                shapes["input"] = tuple(int(n) for n in value.shape)
            elif node.op == "output" and node.args and node.args[0]:
                first = node.args[0][0].meta.get("val")
                if first is not None and hasattr(first, "shape"):
                    shapes["output"] = tuple(int(n) for n in first.shape)
        return cls(program.module(), action_space, shapes.get("input"), shapes.get("output"))

    def mismatch(self, observation_space: gym.Space, action_space: gym.Space) -> str:
        """Where the shapes the program was exported with differ from the environment's: the
        observation's shape, and the output's (the Discrete space's n, or the Box's shape)."""
        problems = []
        if self.input_shape is not None and observation_space.shape not in (None, self.input_shape):
            problems.append(
                f"the program takes observations of shape {self.input_shape}, the environment "
                f"gives {observation_space.shape}"
            )
        discrete = isinstance(action_space, gym.spaces.Discrete)
        wanted = (int(action_space.n),) if discrete else action_space.shape
        if self.output_shape is not None and wanted not in (None, self.output_shape):
            problems.append(
                f"the program's output has shape {self.output_shape}, the environment's action "
                f"space is {action_space}"
            )
        return "; ".join(problems)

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


class PerAgentPolicy(PolicyAdapter):
    """One single-agent policy driving every agent of a Tuple action space: part ``i`` of the
    observation (a Tuple, as highway-env's MultiAgentObservation gives) -> agent ``i``'s action.

    Each agent decides on its own observation alone, as if it were the only one.
    """

    def __init__(self, policy: PolicyAdapter, agents: int) -> None:
        self.policy, self.agents = policy, int(agents)
        self.name = f"{policy.name} per agent"

    def _parts(self, observation: Any) -> list[Any]:
        parts = list(observation)
        if len(parts) != self.agents:
            raise ValueError(f"the observation has {len(parts)} parts, the policy {self.agents}")
        return parts

    def __call__(self, observation: Any) -> tuple:
        """Every agent's action, in order."""
        return tuple(self.policy(part) for part in self._parts(observation))

    def q_values(self, observation: Any) -> list[np.ndarray | None]:
        """Every agent's action values (None for an agent whose policy has none)."""
        return [self.policy.q_values(part) for part in self._parts(observation)]

    def seed(self, seed: int | None) -> None:
        """Seed the shared policy."""
        self.policy.seed(seed)

    def mismatch(self, observation_space: gym.Space, action_space: gym.Space) -> str:
        """The single-agent policy's mismatch with the first agent's spaces."""
        if not isinstance(observation_space, gym.spaces.Tuple):
            return f"a per-agent policy takes a Tuple observation, not {observation_space}"
        return self.policy.mismatch(observation_space.spaces[0], action_space.spaces[0])


_MODELS = Path(__file__).parent / "models"
SHIPPED = {
    "highway-dqn": _MODELS / "highway_dqn.pt2",
    "highway-dqn-sr": _MODELS / "highway_dqn_sr.pt2",
    "intersection-dqn": _MODELS / "intersection_dqn.pt2",
    "exit-dqn": _MODELS / "exit_dqn.pt2",
    "two-way-dqn": _MODELS / "two_way_dqn.pt2",
    "racetrack-sac": _MODELS / "racetrack_sac.pt2",
    "highway-sac": _MODELS / "highway_sac.pt2",
    "highway-sac-alone": _MODELS / "highway_sac_alone.pt2",
}
"""Policies that ship with barrier-shield, by name: ``highway-dqn`` is the DQN of
``examples/train_highway_dqn.py`` on highway-fast-v0 (Kinematics observation, meta-actions),
trained behind the shield; ``highway-dqn-sr`` the same DQN trained alone with a safety reward
(SBF-DRL's "SR" policy, ``--no-shield --safety-reward``). ``intersection-dqn``, ``exit-dqn`` and
``two-way-dqn`` are the same script's DQNs on those scenarios (``--env``, 20,000 steps behind
the scenario's preset), ``racetrack-sac`` the SAC of ``examples/train_sac_continuous.py`` on
racetrack-v0 as :data:`controllers.adversaries.RACETRACK` configures it (steering only, behind
``highway-continuous``): the scenario table's trained policies. ``highway-sac`` and
``highway-sac-alone`` are that script's SACs on highway-fast-v0 as
:data:`controllers.adversaries.HIGHWAY_CONTINUOUS` configures it (ContinuousAction, the lane
offsets observed), trained behind ``highway-continuous`` and alone. For a Tuple action space of
identical Discrete parts (several controlled vehicles) a shipped policy drives every agent
(:class:`PerAgentPolicy`)."""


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
    """A policy from a spec string (see the module docstring). A ``module.path:callable`` is
    imported with the current folder on the path first, as ``python -m`` has it.

    Raises:
        ValueError: for a spec of none of the known forms (with the forms listed), a module or
            attribute that is not there, or a model file that does not load.
        FileNotFoundError: for a model file that does not exist.
        ImportError: when a package the policy needs is not installed (``exc.name`` names it).
    """
    forms = (
        "random, highway-dqn, highway-dqn-sr, module.path:callable, sb3:ALGO:path.zip, "
        "torch:path.pt"
    )
    if spec == "random":
        return RandomPolicy(action_space, seed)
    if spec in SHIPPED:
        if _identical_parts(action_space):
            agent = _exported_program(SHIPPED[spec], action_space.spaces[0])
            return PerAgentPolicy(agent, len(action_space.spaces))
        return _exported_program(SHIPPED[spec], action_space)
    kind, _, rest = spec.partition(":")
    if kind == "sb3":
        algorithm, _, path = rest.partition(":")
        if not algorithm or not path:
            raise ValueError(
                f"an SB3 spec is sb3:ALGO:path.zip (e.g. sb3:DQN:model.zip), got {spec!r}"
            )
        return SB3Policy(_sb3_model(algorithm, path))
    if kind == "torch":
        return _exported_program(rest, action_space)
    if kind and rest:
        module = _policy_module(kind)
        if not hasattr(module, rest):
            raise ValueError(f"module {kind!r} has no attribute {rest!r}")
        function = getattr(module, rest)
        if not callable(function):
            raise ValueError(f"{spec!r} is a {type(function).__name__}, not a callable policy")
        return CallablePolicy(function, name=spec)
    raise ValueError(f"unknown policy spec {spec!r}; use one of: {forms}")


def _policy_module(name: str) -> Any:
    """The module of a ``module.path:callable`` spec, the current folder searched first."""
    folder = os.getcwd()
    if "" not in sys.path and folder not in sys.path:
        sys.path.insert(0, folder)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (name == exc.name or name.startswith(f"{exc.name}.")):
            raise ValueError(
                f"no policy module {name!r} in the current folder ({folder}) or on the Python path"
            ) from exc
        raise  # the policy module imports a package that is not installed
    except Exception as exc:
        raise ValueError(
            f"importing the policy module {name!r} failed: {type(exc).__name__}: {exc}"
        ) from exc


def _sb3_model(algorithm: str, path: str) -> Any:
    """The Stable-Baselines3 model of ``algorithm`` saved at ``path``."""
    _require_file(path)
    import stable_baselines3
    from stable_baselines3.common.base_class import BaseAlgorithm

    known = sorted(
        name
        for name in dir(stable_baselines3)
        if isinstance(getattr(stable_baselines3, name), type)
        and issubclass(getattr(stable_baselines3, name), BaseAlgorithm)
    )
    if algorithm not in known:
        raise ValueError(f"stable_baselines3 has no algorithm {algorithm!r}; it has {known}")
    try:
        return getattr(stable_baselines3, algorithm).load(path, device="cpu")
    except ImportError:
        raise
    except Exception as exc:
        raise ValueError(
            f"{path!r} does not load as a stable_baselines3 {algorithm} model "
            f"({type(exc).__name__}: {exc}); was it saved by another algorithm?"
        ) from exc


def _exported_program(path: str | Path, action_space: gym.Space) -> TorchModulePolicy:
    """The ``torch.export`` program saved at ``path``, as a policy."""
    _require_file(str(path))
    import torch

    exporter = logging.getLogger("torch.export")  # warns when the name does not end in .pt2
    level = exporter.level
    exporter.setLevel(logging.ERROR)
    try:
        program = torch.export.load(path)
    except Exception as exc:
        raise ValueError(
            f"{str(path)!r} does not load as a torch.export program (saved with "
            f"torch.export.save): {type(exc).__name__}: {exc}"
        ) from exc
    finally:
        exporter.setLevel(level)
    return TorchModulePolicy.from_program(program, action_space)


def _identical_parts(space: gym.Space) -> bool:
    """Whether ``space`` is a Tuple of one Discrete space repeated."""
    if not isinstance(space, gym.spaces.Tuple) or not space.spaces:
        return False
    first = space.spaces[0]
    return isinstance(first, gym.spaces.Discrete) and all(s == first for s in space.spaces)


def _require_file(path: str) -> None:
    if not Path(path).is_file():
        raise FileNotFoundError(f"no model file at {path!r}")


def _space_shape(space: gym.Space) -> tuple[str, Any]:
    """What must agree between a model's space and an environment's: its kind and shape (for a
    Discrete space its n)."""
    if isinstance(space, gym.spaces.Discrete):
        return "Discrete", int(space.n)
    return type(space).__name__, space.shape


def action_mismatch(action: Any, space: gym.Space) -> str:
    """Why ``action`` cannot be an action of ``space`` whatever its values (not numbers, the
    wrong size, a Discrete index out of range), or "". Bounds and dtypes are left to the
    shield: an out-of-bounds Box action is a fault it handles, not a sign of another env."""
    if isinstance(space, gym.spaces.Tuple):
        parts = len(space.spaces)
        sequence = isinstance(action, (tuple, list)) or getattr(action, "ndim", 0) > 0
        if not sequence or len(action) != parts:
            return f"{action!r:.60} is not one action for each of the {parts} parts of {space}"
        return "; ".join(
            p for a, s in zip(action, space.spaces, strict=True) if (p := action_mismatch(a, s))
        )
    try:
        values = np.asarray(action, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return f"{type(action).__name__} {action!r:.60} is not numbers"
    if isinstance(space, gym.spaces.Discrete):
        index = values.reshape(-1)[0] if values.size == 1 else math.nan
        if not (math.isfinite(index) and index == int(index)):
            return f"{action!r:.60} is not an index of {space}"
        if not space.start <= index < space.start + space.n:
            return f"action {int(index)} is not an index of {space}"
    elif isinstance(space, (gym.spaces.Box, gym.spaces.MultiDiscrete)) and values.size != int(
        np.prod(space.shape)
    ):
        return f"an action of shape {values.shape}; the environment's {space} takes {space.shape}"
    return ""
