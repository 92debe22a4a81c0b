"""The architecture's import rules (README, Layout): imports point one way, ``shield ->
controllers -> verifiers``; the rooms inside ``shield`` and ``verifiers`` are layered; and no two
modules import each other, directly or through others. ``tests/_import_rules.py`` checks them
with import-linter's contracts (``pyproject.toml``) and a cycle search over the import graph.

The planted cases copy the tree, break one rule in the copy and require the check to fail
naming what broke, so that the rules are known to bite.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECK = Path(__file__).with_name("_import_rules.py")
PACKAGES = ("shield", "controllers", "verifiers")


def run_check(root: Path) -> tuple[int, str]:
    """The check's exit status and report on the packages under ``root`` (a fresh interpreter
    whose path starts at ``root``, so that ``root``'s copy is the one read)."""
    proc = subprocess.run(
        [sys.executable, str(CHECK), str(root)],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    return proc.returncode, proc.stdout + proc.stderr


def test_the_tree_keeps_the_import_rules():
    status, report = run_check(ROOT)
    assert status == 0, report


PLANTED = {
    "verifiers imports shield": (
        "verifiers/cbf/class_k.py",
        "import shield.runtime.core",
        ["verifiers is not allowed to import shield"],
    ),
    "controllers imports shield, in a function": (
        "controllers/highway/scene.py",
        "def _planted():\n    from shield.highway import scene_reader\n",
        ["controllers is not allowed to import shield"],
    ),
    "a lower room of shield imports a higher one": (
        "shield/runtime/monitors.py",
        "from shield.presets import registry",
        ["shield.runtime is not allowed to import shield.presets"],
    ),
    "the QP imports the CBF mathematics above it": (
        "verifiers/qp/result.py",
        "from verifiers.cbf import class_k",
        ["verifiers.qp is not allowed to import verifiers.cbf"],
    ),
    "the runtime mathematics imports certification": (
        "verifiers/rss/distances.py",
        "from verifiers.certify import methods",
        ["verifiers.rss is not allowed to import verifiers.certify"],
    ),
    "certification imports the runtime mathematics": (
        "verifiers/certify/sampling.py",
        "from verifiers.cbf import dynamics",
        ["verifiers.certify is not allowed to import verifiers.cbf"],
    ),
    "two modules import each other, one of them in a function": (
        "shield/runtime/decision.py",
        "def _planted():\n    from shield.runtime import core\n",
        ["import cycle: shield.runtime.core -> shield.runtime.decision -> shield.runtime.core"],
    ),
    "a package and one of its modules import each other": (
        "verifiers/qp/filter.py",
        "from verifiers.qp import FilterConfig",
        ["import cycle: verifiers.qp -> verifiers.qp.filter -> verifiers.qp"],
    ),
}


@pytest.mark.parametrize("case", list(PLANTED))
def test_a_planted_violation_is_caught(case, tmp_path):
    path, planted, expected = PLANTED[case]
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package,
            tmp_path / package,
            ignore=shutil.ignore_patterns("__pycache__", "*.so", "models"),
        )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / path, "a") as module:
        module.write(f"\n\n{planted}\n")
    status, report = run_check(tmp_path)
    assert status == 1, report
    for fragment in expected:
        assert fragment in report, report
