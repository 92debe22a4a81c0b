"""The step: what runs every time the policy acts.

:mod:`~shield.runtime.core` (the step itself, and :class:`~shield.runtime.core.Shield` for Box
actions), :mod:`~shield.runtime.discrete` (Discrete and MultiDiscrete actions),
:mod:`~shield.runtime.multi_agent` (Tuple actions, agent by agent),
:mod:`~shield.runtime.monitors` (named margins and QP rows from barriers),
:mod:`~shield.runtime.learned_barrier` (a certified learned barrier as a monitor),
:mod:`~shield.runtime.meta_controller` (who drives: the learned controller or the safety
controller, by a rule), :mod:`~shield.runtime.learned_switching` (the same decided by a learned
Q-network), :mod:`~shield.runtime.decision` (the record of one step, and its cost),
:mod:`~shield.runtime.adapters` (where the state comes from), :mod:`~shield.runtime.wrapper`
(the Gymnasium wrapper), :mod:`~shield.runtime.vector` (the wrapper of vector environments) and
:mod:`~shield.runtime.deployment` (``ShieldedPolicy``).

May import: :mod:`controllers` (policy adapters), :mod:`verifiers`, and of :mod:`shield` only
:mod:`shield.files` (atomic writes).
"""
