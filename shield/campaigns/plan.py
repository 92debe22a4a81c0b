"""A campaign file, read and checked, and its grid of cells.

A campaign is a YAML (or JSON) file::

    name: density sweep          # optional, for the report's title
    episodes: 20                 # per cell
    max_steps: 1000              # optional cap on each episode's steps (1000)
    seeds: [0]                   # optional: each cell's first seed; episode i of a cell
                                 #   with seed s runs seed s + i ([0])
    envs:                        # an id, or an id with highway-env's config (or
      - highway-fast-v0          #   gymnasium.make's keyword arguments) and a label
      - id: highway-fast-v0
        label: dense
        config: {vehicles_density: 1.5}
    policies: [random, highway-dqn, controllers.highway.rule_based:aggressive_driver]
    shields:                     # none (the raw policy), auto (the env's preset), a preset,
      - none                     #   or {preset: NAME, style: STYLE}
      - highway-discrete
      - {preset: highway-learned, style: switch}
    styles: [hybrid]             # optional: the styles of shields that name none ([hybrid])

The grid is every environment x policy x shield (x style) x seed, in that order; each cell runs
``episodes`` episodes. A ``none`` cell runs the policy's own actions (the env's preset, when it
has one, still judges them, so its margins and violations are measured by the same monitors). For
a given seed every cell's episodes are the same whichever backend and worker count runs them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from shield.evaluation.environments import MAX_CONFIG_BYTES, env_kwargs
from shield.evaluation.runner import MAX_EPISODES, MAX_SEED, MAX_STEPS, EvalConfig
from shield.presets.registry import PRESETS
from shield.runtime.core import STYLES

NO_SHIELD = "none"
AUTOMATIC = "auto"
MAX_CELLS = 100_000
KEYS = ("name", "episodes", "max_steps", "seeds", "envs", "policies", "shields", "styles")


@dataclass(frozen=True)
class Cell:
    """One cell of the grid: what runs, ``episodes`` times.

    Attributes:
        index: its place in the grid (from 0).
        env: the environment's label (its id, or the label the file gives).
        env_id: the Gymnasium id; env_kwargs: ``gymnasium.make``'s keyword arguments.
        policy: the policy spec.
        shield: ``none``, ``auto`` or a preset name; style: its intervention style (None for
            ``none``).
        seed: the first episode's seed.
    """

    index: int
    env: str
    env_id: str
    env_kwargs: dict
    policy: str
    shield: str
    style: str | None
    seed: int

    @property
    def run(self) -> str:
        """``raw`` for a ``none`` cell, else ``shielded``."""
        return "raw" if self.shield == NO_SHIELD else "shielded"

    def eval_config(self, episodes: int, max_steps: int) -> EvalConfig:
        """The evaluation configuration whose episodes are this cell's."""
        preset = None if self.shield in (NO_SHIELD, AUTOMATIC) else self.shield
        return EvalConfig(
            self.env_id, self.policy, episodes, self.seed, preset, self.style or "hybrid",
            max_steps, self.env_kwargs,
        )  # fmt: skip


@dataclass(frozen=True)
class Campaign:
    """A campaign's grid and what each cell runs (see the module docstring)."""

    name: str
    episodes: int
    max_steps: int
    cells: tuple[Cell, ...]

    def config(self, cell: Cell) -> EvalConfig:
        """The evaluation configuration of ``cell``."""
        return cell.eval_config(self.episodes, self.max_steps)

    def as_dict(self) -> dict:
        """The campaign as JSON data (what a resumed campaign is compared with)."""
        return {
            "name": self.name,
            "episodes": self.episodes,
            "max_steps": self.max_steps,
            "cells": [asdict(cell) for cell in self.cells],
        }


def read_campaign(path: str | Path) -> Campaign:
    """The campaign of a YAML or JSON file.

    Raises:
        ValueError: naming the file and what is wrong in it.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no campaign file at {path}")
    if path.stat().st_size > MAX_CONFIG_BYTES:
        raise ValueError(f"{path} is larger than {MAX_CONFIG_BYTES:,} bytes")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ValueError(f"{path} is not a YAML or JSON campaign: {exc}") from exc
    try:
        return campaign_from_dict(data, default_name=path.stem)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def campaign_from_dict(data: Any, default_name: str = "campaign") -> Campaign:
    """The campaign of a file's content (see the module docstring).

    Raises:
        ValueError: saying which entry is wrong and what it should be.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a campaign is a mapping of {', '.join(KEYS)}")
    unknown = sorted(set(map(str, data)) - set(KEYS))
    if unknown:
        raise ValueError(f"unknown entries {unknown}; a campaign has {', '.join(KEYS)}")
    for key in ("episodes", "envs", "policies", "shields"):
        if key not in data:
            raise ValueError(f"the entry {key!r} is missing")
    episodes = _integer(data["episodes"], "episodes", 1, MAX_EPISODES)
    max_steps = _integer(data.get("max_steps", 1000), "max_steps", 1, MAX_STEPS)
    seeds = [_integer(s, "a seed", 0, MAX_SEED) for s in _list(data.get("seeds", [0]), "seeds")]
    styles = [_style(s) for s in _list(data.get("styles", ["hybrid"]), "styles")]
    envs = [_env(entry) for entry in _list(data["envs"], "envs")]
    policies = [_text(p, "a policy") for p in _list(data["policies"], "policies")]
    shields = [s for entry in _list(data["shields"], "shields") for s in _shield(entry, styles)]
    for name, values in (("envs", [e[0] for e in envs]), ("policies", policies),
                         ("seeds", seeds), ("shields", shields)):  # fmt: skip
        repeated = sorted({str(v) for v in values if values.count(v) > 1})
        if repeated:
            raise ValueError(f"{name} holds {repeated} more than once (give envs distinct labels)")
    count = len(envs) * len(policies) * len(shields) * len(seeds)
    if count > MAX_CELLS:
        raise ValueError(f"the grid has {count:,} cells, more than {MAX_CELLS:,}")
    cells = []
    for label, env_id, kwargs in envs:
        for policy in policies:
            for shield, style in shields:
                for seed in seeds:
                    cells.append(Cell(len(cells), label, env_id, kwargs, policy, shield, style,
                                      seed))  # fmt: skip
    name = _text(data.get("name", default_name), "name")
    campaign = Campaign(name, episodes, max_steps, tuple(cells))
    for cell in cells:
        campaign.config(cell)  # EvalConfig's own checks (JSON-safe configs, ...)
    return campaign


def _list(value: Any, name: str) -> list:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{name} must be a non-empty list, got {json.dumps(value, default=str)}")
    return value


def _integer(value: Any, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer from {low} to {high:,}, got {value!r}")
    return value


def _text(value: Any, name: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    return value


def _style(value: Any) -> str:
    if value not in STYLES:
        raise ValueError(f"a style is one of {', '.join(STYLES)}, got {value!r}")
    return value


def _env(entry: Any) -> tuple[str, str, dict]:
    """``(label, id, gymnasium.make keyword arguments)`` of an ``envs`` entry."""
    if isinstance(entry, str):
        return entry, entry, env_kwargs(entry, {})
    if not isinstance(entry, Mapping) or "id" not in entry:
        raise ValueError(f"an env is an id or a mapping with an 'id', got {entry!r}")
    extra = sorted(set(map(str, entry)) - {"id", "label", "config"})
    if extra:
        raise ValueError(f"an env entry has id, label and config, not {extra}")
    env_id = _text(entry["id"], "an env's id")
    config = entry.get("config", {})
    if not isinstance(config, Mapping):
        raise ValueError(f"the config of {env_id} must be a mapping, got {config!r}")
    kwargs = env_kwargs(env_id, config)
    label = entry.get("label") or (
        env_id if not config else f"{env_id} {json.dumps(dict(config), sort_keys=True)}"
    )
    return _text(label, "an env's label"), env_id, kwargs


def _shield(entry: Any, styles: Sequence[str]) -> list[tuple[str, str | None]]:
    """The ``(shield, style)`` pairs of a ``shields`` entry."""
    if entry is None or entry is False:
        entry = NO_SHIELD  # YAML reads a bare `none` as a string, `null`/`no` as these
    if isinstance(entry, Mapping):
        extra = sorted(set(map(str, entry)) - {"preset", "style"})
        if extra or "preset" not in entry:
            raise ValueError(f"a shield mapping has a preset and a style, got {dict(entry)!r}")
        name, chosen = _preset(entry["preset"]), [_style(entry.get("style", "hybrid"))]
    else:
        name, chosen = _preset(entry), list(styles)
    if name == NO_SHIELD:
        return [(NO_SHIELD, None)]
    return [(name, style) for style in chosen]


def _preset(value: Any) -> str:
    if value in (NO_SHIELD, AUTOMATIC) or value in PRESETS:
        return value
    raise ValueError(
        f"unknown shield {value!r}; a shield is {NO_SHIELD}, {AUTOMATIC} or a preset: "
        f"{', '.join(sorted(PRESETS))}"
    )
