"""Offline certification of barrier functions: learned or synthesised, then validated by
sampling and proven by sound bounds or sum of squares, and written down as certificates.

Rooms: :mod:`~verifiers.certify.algebra` (interval arithmetic, polynomials, fields as text and
their derivatives), :mod:`~verifiers.certify.problems` (state sets, barrier problems, the shipped
benchmark problems, problems as data and YAML), :mod:`~verifiers.certify.bounds` (the barrier
models with sound bounds, bound propagation through networks, branch and bound) and
:mod:`~verifiers.certify.sos` (sum-of-squares programs and polynomial barriers). Beside them:
:mod:`~verifiers.certify.sampling` (the sampling validator), :mod:`~verifiers.certify.learner`
(the torch learners), :mod:`~verifiers.certify.cegis` (the learner-verifier loop),
:mod:`~verifiers.certify.certificate` (certificates as data) and
:mod:`~verifiers.certify.methods` (the methods' names).

May import: nothing of ours outside :mod:`verifiers.certify`; the runtime mathematics
(:mod:`verifiers.cbf`, :mod:`verifiers.qp`, :mod:`verifiers.systems`, :mod:`verifiers.rss`)
imports nothing of it either. Only the learner and the loop need torch.
"""
