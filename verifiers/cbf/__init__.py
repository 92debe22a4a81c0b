"""The control-barrier-function mathematics that runs every step.

:mod:`~verifiers.cbf.dynamics` (control-affine systems ``x' = f(x) + g(x) u``, numeric or
casadi), :mod:`~verifiers.cbf.class_k` (extended class-K functions),
:mod:`~verifiers.cbf.barriers` (CBFs and high-order CBFs, with automatic Lie derivatives),
:mod:`~verifiers.cbf.discrete` (discrete-time and sampled-data barriers),
:mod:`~verifiers.cbf.safety_filter` (a system, its barriers and the CBF-QP as one filter),
:mod:`~verifiers.cbf.simulation` (closed loops, filtered or not) and
:mod:`~verifiers.cbf.fast_eval` (casadi functions compiled to Python for the control loop).

May import: :mod:`verifiers.qp` (the filter's QP). Nothing else of ours: no certification, no
environment.
"""
