"""What chooses actions: safety controllers and learned or nominal controllers.

:mod:`~controllers.nominal` (nominal controllers of the reference systems),
:mod:`~controllers.policies` (policy adapters: callables, Stable-Baselines3 models, torch
modules, spec strings), :mod:`~controllers.adversaries` (adversarial baseline policies for
highway-env's scenarios) and :mod:`controllers.highway` (the highway's safety state and its
controllers); ``models/`` holds the shipped model files.

May import: :mod:`verifiers`. Never :mod:`shield`.
"""
