"""For users' property-based test suites: hypothesis strategies and shield assertions.

    from hypothesis import given
    from shield.testing import adversarial_action_sequences, assert_never_violates

    @given(actions=adversarial_action_sequences(env.action_space, length=60))
    def test_my_shield(actions):
        assert_never_violates(make_shield(), make_env(), actions)

The pytest plugin (:mod:`shield.testing.plugin`, registered automatically) also offers the
assertion as the ``never_violates`` fixture.

Modules: :mod:`~shield.testing.strategies` (the hypothesis strategies, which need hypothesis:
the ``[test]`` extra), :mod:`~shield.testing.assertions` (:func:`assert_never_violates`),
:mod:`~shield.testing.plugin` (the pytest plugin). The names below are imported from their
modules when first used, so that importing the package (as pytest does for the plugin) needs no
hypothesis. May import: :mod:`shield.runtime`, :mod:`shield.evaluation`.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "actions": "strategies",
    "adversarial_action_sequences": "strategies",
    "assert_never_violates": "assertions",
    "states_in_box": "strategies",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    """The public names, imported from their modules on first use."""
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
