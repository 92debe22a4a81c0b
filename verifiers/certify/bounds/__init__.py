"""Sound bounds and the proofs built on them: :mod:`~verifiers.certify.bounds.network` (an MLP
and its interval and CROWN-style linear bounds, of its value, gradient and Hessian),
:mod:`~verifiers.certify.bounds.barrier_models` (network and polynomial barriers with sound
bounds over boxes) and :mod:`~verifiers.certify.bounds.branch_and_bound` (every barrier
condition proven box by box, or refuted with a counterexample).

May import: :mod:`verifiers.certify.algebra`, :mod:`verifiers.certify.problems`.
"""
