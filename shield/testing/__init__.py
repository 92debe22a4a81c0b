"""For users' property-based test suites: hypothesis strategies and shield assertions.

    from hypothesis import given
    from shield.testing import adversarial_action_sequences, assert_never_violates

    @given(actions=adversarial_action_sequences(env.action_space, length=60))
    def test_my_shield(actions):
        assert_never_violates(make_shield(), make_env(), actions)

The pytest plugin (:mod:`shield.testing.plugin`, registered automatically) also offers the
assertion as the ``never_violates`` fixture.

Modules: :mod:`~shield.testing.strategies` (the hypothesis strategies),
:mod:`~shield.testing.assertions` (:func:`assert_never_violates`), :mod:`~shield.testing.plugin`
(the pytest plugin). May import: :mod:`shield.runtime`, :mod:`shield.evaluation`.
"""

from shield.testing.assertions import assert_never_violates
from shield.testing.strategies import actions, adversarial_action_sequences, states_in_box

__all__ = ["actions", "adversarial_action_sequences", "assert_never_violates", "states_in_box"]
