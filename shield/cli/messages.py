"""The command line's messages: one line each, whatever the user typed."""

from __future__ import annotations

import argparse
from typing import NoReturn


class UsageError(Exception):
    """A command that cannot run as given; its message is the one line printed on stderr
    (exit code 2)."""


def one_line(text: str) -> str:
    """``text`` as one printable line: line breaks and other control characters (a user's
    path or spec may hold any) written as their escapes."""
    return "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text
    )


class OneLineParser(argparse.ArgumentParser):
    """argparse, with its errors in one line on stderr (not the usage block); exit code 2. Its
    subcommands' parsers are of this class too (argparse makes them of the parent's class)."""

    def error(self, message: str) -> NoReturn:
        """Print the error in one line and exit with 2 (``SystemExit``, as argparse does)."""
        self.exit(2, f"{self.prog}: {one_line(message)} (see {self.prog} --help)\n")
