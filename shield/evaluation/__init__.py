"""Evaluation runs: :mod:`~shield.evaluation.runner` (episodes of a policy, raw and shielded, in a
process pool, with the same results for a seed whatever the number of workers),
:mod:`~shield.evaluation.environments` (environments by id, and their ``--env-config``),
:mod:`~shield.evaluation.pool` (the process pool), :mod:`~shield.evaluation.workers` (the pool's
workers: one thread, deaf to Ctrl-C, dead with their parent), :mod:`~shield.evaluation.folder`
(the run folder's files, and a reused folder refused, resumed or overwritten) and
:mod:`~shield.evaluation.recorder` (the run log: one JSON line per episode, appended and flushed
as it ends).

May import: :mod:`shield.runtime`, :mod:`shield.presets`, :mod:`shield.envs`, :mod:`shield.files`,
:mod:`controllers`, :mod:`verifiers`.
"""
