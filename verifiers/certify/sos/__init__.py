"""Sum of squares: :mod:`~verifiers.certify.sos.program` (SOS programs over cvxpy in the shape of
Drake's MathematicalProgram: decision polynomials, Gram matrices, the S-procedure) and
:mod:`~verifiers.certify.sos.synthesis` (polynomial barriers synthesised or verified by SOS, every
solve re-proven from its numbers).

May import: :mod:`verifiers.certify.algebra`, :mod:`verifiers.certify.problems`,
:mod:`verifiers.certify.sampling`.
"""
