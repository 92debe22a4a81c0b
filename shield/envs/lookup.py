"""Environment ids: a Gymnasium id resolved to its registered spec, registering the reference
environments and highway-env's (when it is installed) on the way."""

from __future__ import annotations

import importlib

import gymnasium as gym

from . import REGISTERED


def env_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The registered spec of ``env_id``, registering the reference envs (and highway-env's,
    when it is installed) first. An id ``module:Env-v0`` imports ``module`` first (where a user
    registers their own environments), as Gymnasium does.

    Raises:
        ValueError: an id Gymnasium does not know (or cannot read, or whose module does not
            import), with the reference ids.
    """
    module, _, name = env_id.rpartition(":")  # Gymnasium's "module:Env-v0" imports module first
    try:
        if module:
            _import_env_module(module)
        try:
            return gym.spec(name)
        except gym.error.Error:
            import highway_env  # noqa: F401 - registers highway-env's ids

            return gym.spec(name)
    except (gym.error.Error, ImportError, ValueError) as exc:
        raise ValueError(
            f"unknown environment {env_id!r} ({exc}); the reference environments are "
            f"{sorted(REGISTERED)}, and highway-env's ids need `pip install highway-env`"
        ) from exc


def _import_env_module(name: str) -> None:
    """Import the module of a ``module:Env-v0`` id; any failure of it is a ``ValueError``."""
    try:
        importlib.import_module(name)
    except Exception as exc:
        raise ValueError(f"importing {name!r} failed: {type(exc).__name__}: {exc}") from exc
