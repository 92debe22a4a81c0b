"""pytest plugin: the ``never_violates`` fixture (registered through the ``pytest11`` entry
point, so a suite that installed barrier-shield has it without configuration).

pytest loads this module in every test run of the environment barrier-shield is installed in,
whatever the project: it imports nothing at load time beyond pytest (the assertion is imported
when the fixture is first used), so a missing optional dependency (hypothesis, without the
``[test]`` extra) cannot break other projects' test runs.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def never_violates():
    """:func:`shield.testing.assert_never_violates`, as a (stateless, session-wide) fixture."""
    from .assertions import assert_never_violates

    return assert_never_violates
