"""Campaigns: a grid of environments (with configurations), policies, shields and seeds, run on
this machine's process pool or on Ray, with one table row per episode and a report.

Modules: :mod:`~shield.campaigns.plan` (the campaign file and its cells),
:mod:`~shield.campaigns.rows` (an episode's row, and what a worker runs),
:mod:`~shield.campaigns.backends` (the process pool and Ray), :mod:`~shield.campaigns.results`
(the folder, the log, Parquet and CSV), :mod:`~shield.campaigns.summary` (per cell, with 95 %
intervals), :mod:`~shield.campaigns.report` (``report.md``, ``report.html``) and
:mod:`~shield.campaigns.run` (all of it in order).

May import: :mod:`shield.reports`, :mod:`shield.evaluation` and everything below them,
:mod:`controllers`, :mod:`verifiers`.
"""
