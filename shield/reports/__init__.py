"""What a run is shown as: :mod:`~shield.reports.report` (the safety-violation report,
``report.json``, ``report.md`` and a self-contained ``report.html``),
:mod:`~shield.reports.metrics` (the seed papers' per-episode metrics, summaries and violation
events, with the criticality measures), :mod:`~shield.reports.junit` (JUnit XML and
``--fail-on``) and :mod:`~shield.reports.plots` (closed-loop plots of h(t) and u(t)).

May import: :mod:`shield.evaluation` (the run logs and the runs' names), :mod:`shield.runtime`
(the tolerance of a violation), :mod:`shield.files`, :mod:`verifiers`, and :mod:`shield` itself
for the version the report names.
"""
