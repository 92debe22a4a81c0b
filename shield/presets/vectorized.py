"""Preset shields for many environments at once: one environment behind its preset (for
Stable-Baselines3's ``make_vec_env(..., wrapper_class=shielded_env)``), and a Gymnasium vector
environment behind a preset shield per sub-environment (:func:`make_shielded_vec_env`)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode

from shield.envs.lookup import env_spec
from shield.runtime.core import InterventionStyle
from shield.runtime.vector import SafetyStateLink, ShieldVectorWrapper
from shield.runtime.wrapper import ShieldWrapper

from .registry import make_preset


def shielded_env(
    env: gym.Env,
    preset: str | None = None,
    style: InterventionStyle = "hybrid",
    intervention_penalty: float = 0.0,
    cost: bool = False,
) -> ShieldWrapper:
    """``env`` behind the shield of ``preset`` (None: chosen from the environment), as a
    :class:`~shield.runtime.wrapper.ShieldWrapper`. Its signature fits SB3's ``wrapper_class``
    (``make_vec_env(id, n_envs, wrapper_class=shielded_env, wrapper_kwargs={"preset": ...})``):
    each sub-environment gets its own shield. ``cost``: Safety-Gymnasium's ``info["cost"]``.

    Raises:
        ValueError: no preset fits the environment, or as :func:`make_preset` does.
    """
    shield, adapter = make_preset(env, preset, style)
    return ShieldWrapper(env, shield, adapter, intervention_penalty, cost)


def make_shielded_vec_env(
    env_id: str,
    num_envs: int,
    preset: str | None = None,
    style: InterventionStyle = "hybrid",
    vectorization_mode: str = "sync",
    autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP,
    env_kwargs: dict[str, Any] | None = None,
    intervention_penalty: float = 0.0,
    cost: bool = False,
) -> ShieldVectorWrapper:
    """``num_envs`` copies of ``env_id`` (``gymnasium.make_vec``, ``sync`` or ``async``) behind
    a :class:`~shield.runtime.vector.ShieldVectorWrapper` with the preset's shield for each.

    With ``sync`` the shields and adapters are built on the sub-environments themselves; with
    ``async`` the shields are built here on one environment of the same configuration, and each
    sub-environment runs its preset's state adapter inside a
    :class:`~shield.runtime.vector.SafetyStateLink` (each worker builds the whole preset for it,
    once: the adapter's safety controller is part of it). ``cost``: Safety-Gymnasium's
    ``info["cost"]``.

    Raises:
        ValueError: an unknown id or preset, a preset that does not fit the environment, or as
            :class:`~shield.runtime.vector.ShieldVectorWrapper` does.
    """
    kwargs = dict(env_kwargs or {})
    name = env_spec(env_id).id
    options = {"autoreset_mode": autoreset_mode}
    if vectorization_mode == "sync":
        envs = gym.make_vec(name, num_envs, "sync", vector_kwargs=options, **kwargs)
        built = [make_preset(env, preset, style) for env in envs.unwrapped.envs]
        return ShieldVectorWrapper(envs, [b[0] for b in built], [b[1] for b in built],
                                   intervention_penalty, cost)  # fmt: skip
    if vectorization_mode != "async":
        raise ValueError(
            f"vectorization_mode must be 'sync' or 'async', got {vectorization_mode!r}"
        )
    reference = gym.make(name, **kwargs)
    shields = [make_preset(reference, preset, style)[0] for _ in range(num_envs)]
    reference.close()
    envs = gym.make_vec(name, num_envs, "async", vector_kwargs=options,
                        wrappers=[lambda env: _linked(env, preset, style)], **kwargs)  # fmt: skip
    return ShieldVectorWrapper(envs, shields, intervention_penalty=intervention_penalty, cost=cost)


def _linked(env: gym.Env, preset: str | None, style: InterventionStyle) -> SafetyStateLink:
    """A sub-environment with its preset's state adapter running inside it."""
    return SafetyStateLink(env, make_preset(env, preset, style)[1])
