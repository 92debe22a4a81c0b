"""The certification methods by name: ``sampling`` only validates (a search for counterexamples:
evidence, not proof); ``bounds`` (branch and bound over sound bounds) and ``sos`` (sum of
squares) are sound, and only they certify."""

METHODS = ("sampling", "bounds", "sos")
SOUND_METHODS = ("bounds", "sos")
