"""highway-env's vehicle behaviours as their module defines them, put back before each episode.

intersection-v0 sets class attributes of its other vehicles' type when it resets (highway-env
1.12: ``IDMVehicle.DISTANCE_WANTED = 7``, ``COMFORT_ACC_MAX = 6``, ``COMFORT_ACC_MIN = -3``), for
the whole process: every environment made in that process afterwards drives its IDM vehicles so.
An evaluation worker that runs several environments in turn (a campaign's cells) would then give
an episode a result that depends on what the worker ran before. :func:`restore_behavior_defaults`
puts back the values ``highway_env.vehicle.behavior`` defines, read once from a fresh execution of
its source (so that values changed before the first call do not count as defaults).
"""

from __future__ import annotations

import functools
import importlib.util
from typing import Any

BEHAVIOR = "highway_env.vehicle.behavior"


@functools.cache
def _defaults() -> dict[str, dict[str, Any]]:
    """Per class of the behaviour module, its upper-case class attributes as the source defines
    them (a fresh module object; ``sys.modules`` is left alone)."""
    spec = importlib.util.find_spec(BEHAVIOR)
    fresh = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fresh)
    return {
        name: {key: value for key, value in vars(cls).items() if key.isupper()}
        for name, cls in vars(fresh).items()
        if isinstance(cls, type) and cls.__module__ == BEHAVIOR
    }


def restore_behavior_defaults() -> None:
    """Put the behaviour classes' upper-case class attributes back to their defaults, and remove
    those an environment added to a class that inherits them."""
    behavior = importlib.import_module(BEHAVIOR)
    for name, values in _defaults().items():
        cls = getattr(behavior, name, None)
        if cls is None:
            continue
        for key in [k for k in vars(cls) if k.isupper() and k not in values]:
            delattr(cls, key)
        for key, value in values.items():
            setattr(cls, key, value)
