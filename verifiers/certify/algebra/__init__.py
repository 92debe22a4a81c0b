"""The algebra certificates are written in: :mod:`~verifiers.certify.algebra.intervals` (sound
interval arithmetic on batches of boxes), :mod:`~verifiers.certify.algebra.polynomial`
(polynomials in several variables), :mod:`~verifiers.certify.algebra.expressions` (fields
written once as text, evaluated on arrays, on boxes and as polynomials) and
:mod:`~verifiers.certify.algebra.derivatives` (their symbolic Jacobians).

May import: nothing of ours outside this room.
"""
