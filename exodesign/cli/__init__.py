"""Command line interface: ``exodesign <command> ...``.

The CLI parses and prints; the work is done by the library. One module per
group of commands, each with a ``register(sub)`` that adds its sub-parsers;
``COMMAND_MODULES`` lists them in help order. Exit status: 0 ok, 1 an
infeasible design (the constraint named), 2 bad input (one line naming the
argument or the file and field), 3 an internal error.
"""

from __future__ import annotations

import argparse
import sys

from ..checks import InfeasibleDesignError
from . import export, fit, population, reference
from .reference import REFERENCE_DESIGN

__all__ = ["main", "build_parser", "REFERENCE_DESIGN", "COMMAND_MODULES"]

#: The command modules, in the order ``exodesign --help`` lists them.
COMMAND_MODULES = (fit, export, reference, population)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, as for every other bad input
        self.exit(2, f"exodesign: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    p = _Parser(prog="exodesign", description="Exo-Muscle design toolkit (SI inside; degrees at this CLI).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for mod in COMMAND_MODULES:
        mod.register(sub)
    return p


def main(argv=None) -> int:
    """Entry point of the ``exodesign`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InfeasibleDesignError as exc:
        print(f"exodesign: infeasible: {exc}", file=sys.stderr)
        return 1
    except (ValueError, TypeError, OSError) as exc:  # OSError: exists, not found, permission, a directory
        print(f"exodesign: error: {exc}".splitlines()[0], file=sys.stderr)
        return 2


