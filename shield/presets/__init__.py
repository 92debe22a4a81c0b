"""Ready-made shields for known environments, by name and chosen from the environment:
:mod:`~shield.presets.registry` (``make_preset``, ``preset_for``: every preset by name),
:mod:`~shield.presets.integrators` and :mod:`~shield.presets.unicycle` (the reference
environments' shields), :mod:`~shield.presets.vectorized` (preset shields over many
environments: SB3's ``wrapper_class``, a shielded vector environment); the highway-env presets
live in :mod:`shield.highway.presets`.

May import: :mod:`shield.runtime`, :mod:`shield.envs`, :mod:`shield.highway`, :mod:`controllers`,
:mod:`verifiers`.
"""
