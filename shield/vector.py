"""Vector environments behind the shield: :class:`ShieldVectorWrapper` (one shield per
sub-environment of a ``SyncVectorEnv`` or ``AsyncVectorEnv``, the Box corrections solved in one
batch), :class:`SafetyStateLink` (the state adapter inside each sub-environment of an
``AsyncVectorEnv``), :func:`make_shielded_vec_env` (a vector environment behind its preset's
shields) and :func:`shielded_env` (one environment behind its preset: SB3's ``make_vec_env``
``wrapper_class``).

The wrapper lives in :mod:`shield.runtime.vector`, the preset helpers in
:mod:`shield.presets.vectorized`; this module gathers them under one name.
"""

from shield.presets.vectorized import make_shielded_vec_env, shielded_env
from shield.runtime.vector import SafetyStateLink, ShieldVectorWrapper

__all__ = ["SafetyStateLink", "ShieldVectorWrapper", "make_shielded_vec_env", "shielded_env"]
