"""Driving safety on highway-env: the one adapter module family for this environment.

:mod:`~shield.highway.scene_reader` (the true scene from the simulator),
:mod:`~shield.highway.behavior_defaults` (highway-env's vehicle behaviours put back before each
episode: intersection-v0 changes them for the whole process),
:mod:`~shield.highway.adapter` (the state adapter), :mod:`~shield.highway.conflicts` (the road
network's conflict zones and the ones the ego's route meets) and :mod:`~shield.highway.junction`
(the yield rule over them, the monitor and adapter of ``highway-junction``),
:mod:`~shield.highway.actuator` (the safety controller's pedal override and the acceleration
cap), :mod:`~shield.highway.monitor` (the RSS monitor of the meta-actions, with its compiled
kernel), :mod:`~shield.highway.continuous` (the RSS monitor of
ContinuousAction), :mod:`~shield.highway.multi_agent` (several controlled vehicles),
:mod:`~shield.highway.outcomes` (lane, time to collision and fault for the report),
:mod:`~shield.highway.learned_monitor` (RSS and the certified pair barrier in one monitor, beside
or instead), :mod:`~shield.highway.presets` (``highway-discrete``, ``highway-junction``,
``highway-continuous``, ``highway-learned``...), and the data for
learning: :mod:`~shield.highway.situation` (the RSS situation of a scene as it stands),
:mod:`~shield.highway.transitions` (a step as a transition record, with SBF-DRL's 25-number
state), :mod:`~shield.highway.collection` (policies driving episodes into records) and
:mod:`~shield.highway.dataset` (the transitions ``.npz`` file, written and loaded); the scene
barrier over the 25-number state, validated and not certified:
:mod:`~shield.highway.scene_barrier` (its numpy evaluation and file),
:mod:`~shield.highway.scene_data` (the labelled sets), :mod:`~shield.highway.scene_learner`
(the torch learner), :mod:`~shield.highway.scene_validation` (sampling and adversarial search)
and :mod:`~shield.highway.scene_monitor` (the monitor of ``highway-learned-scene``).

May import: :mod:`shield.runtime`, :mod:`controllers`, :mod:`verifiers`.
"""
