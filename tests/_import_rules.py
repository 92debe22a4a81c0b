"""Check the architecture's import rules on the packages under a folder; run as a script.

    python tests/_import_rules.py ROOT

``ROOT`` holds ``pyproject.toml`` and the packages ``shield``, ``controllers`` and ``verifiers``.
Two checks, on the import graph grimp reads from the source (function-level imports included):

- import-linter's contracts in ``ROOT/pyproject.toml`` (the one-way rule, the rooms' layers,
  no cycles between siblings);
- no cycle through any import at all: for every module ``m`` and every module ``d`` it imports,
  ``d`` must not reach ``m`` again. This also catches a package's ``__init__`` and one of its own
  modules importing each other, which the sibling contract does not look at.

Prints what is broken and exits 1, or exits 0 when every rule holds. Run it in a fresh
interpreter whose path starts at ``ROOT`` so that ``ROOT``'s copy of the packages is the one read.
"""

from __future__ import annotations

import sys
from pathlib import Path

import grimp
from importlinter.cli import lint_imports

PACKAGES = ("shield", "controllers", "verifiers")


def cycles(graph: grimp.ImportGraph) -> list[str]:
    """Every import ``m -> d`` whose target reaches ``m`` again, with the chain back."""
    found = []
    for module in sorted(graph.modules):
        for imported in sorted(graph.find_modules_directly_imported_by(module)):
            back = graph.find_shortest_chain(importer=imported, imported=module)
            if back:
                found.append(" -> ".join((module, *back)))
    return found


def main(root: Path) -> int:
    """Run both checks on the packages under ``root``; 0 when every rule holds."""
    contracts_hold = lint_imports(str(root / "pyproject.toml"), no_cache=True, no_logo=True) == 0
    loops = cycles(grimp.build_graph(*PACKAGES, cache_dir=None))
    for loop in loops:
        print(f"import cycle: {loop}")
    return 0 if contracts_hold and not loops else 1


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
