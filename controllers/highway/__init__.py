"""The highway's safety state and the controllers that read it.

:mod:`~controllers.highway.scene` (the scene data type: the ego and its neighbours in lane
coordinates, as one flat array), :mod:`~controllers.highway.geometry` (box spans, lateral
conflict, the worst case of a vehicle ahead), :mod:`~controllers.highway.rule_based` (RSS
braking, IDM following, lane keeping, an aggressive baseline) and
:mod:`~controllers.highway.nmpc` (the casadi NMPC safety controller of ContinuousAction).

May import: :mod:`verifiers`. Never :mod:`shield`: the simulator is read by the highway adapter
(:mod:`shield.highway`), which hands these controllers the scene.
"""
