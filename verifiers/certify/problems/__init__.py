"""What a certificate is about: :mod:`~verifiers.certify.problems.sets` (boxes, balls,
half-spaces, polynomial sets and their combinations), :mod:`~verifiers.certify.problems.problem`
(:class:`~verifiers.certify.problems.problem.BarrierProblem`: a system with a domain, an initial
and an unsafe set), :mod:`~verifiers.certify.problems.catalogue` (the shipped benchmark problems,
by name) and :mod:`~verifiers.certify.problems.files` (problems as data, and a user's own in a
YAML file).

May import: :mod:`verifiers.certify.algebra`.
"""
