"""pytest plugin: the ``never_violates`` fixture (registered through the ``pytest11`` entry
point, so a suite that installed barrier-shield has it without configuration)."""

from __future__ import annotations

import pytest

from .assertions import assert_never_violates


@pytest.fixture(scope="session")
def never_violates():
    """:func:`shield.testing.assert_never_violates`, as a (stateless, session-wide) fixture."""
    return assert_never_violates
