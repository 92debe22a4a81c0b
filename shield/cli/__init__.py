"""The ``shield`` command: :mod:`~shield.cli.main` (the parser and ``demo``, ``eval``,
``report``), :mod:`~shield.cli.verify` (``shield verify``) and :mod:`~shield.cli.acc_demo` (the
adaptive-cruise-control demo of the CBF-QP filter, ``shield demo --acc``).

May import: every other room of :mod:`shield`; none of them imports it.
"""
