"""Run Python in a subprocess as if some packages were not installed.

    subprocess.run(python_without(["torch"], "from shield.cli.main import main; ..."), ...)

A finder placed first on ``sys.meta_path`` refuses the named top-level packages (and their
submodules) with the ``ModuleNotFoundError`` a missing package raises, before anything else is
imported; the interpreter runs this worktree's code (``PYTHONPATH`` from :func:`worktree_env`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_BLOCKER = """
import sys

class _NotInstalled:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None

sys.meta_path.insert(0, _NotInstalled())
"""


def python_without(blocked: Sequence[str], code: str) -> list[str]:
    """The argv of ``python -c code`` with the packages ``blocked`` unimportable."""
    return [sys.executable, "-c", _BLOCKER.format(blocked=set(blocked)) + code]


def worktree_env(**extra: str) -> dict[str, str]:
    """The environment for a subprocess that imports this worktree's packages (first on its
    path), without the pytest variables of the run that starts it."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return {**env, **extra}
