"""The ``uascollab`` command line: a thin layer over importable functions.

Each command group lives in :mod:`uascollab.commands` as a module with a
``register(subparsers)`` function that adds its sub-command(s) and sets
``func`` on the parsed namespace. ``func(args)`` returns the exit code.

Exit codes: 0 success, 1 a check found a problem (for example an unsafe net),
2 bad input or an impossible request (any :class:`~uascollab.errors.UascollabError`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from uascollab import __version__
from uascollab.errors import UascollabError

#: Command modules under :mod:`uascollab.commands`, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "run",
    "validate",
    "scenario",
    "map",
    "petri",
    "intent_eval",
    "compare",
    "sweep",
    "bench",
    "fleet",
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit with code 2 and a one-line hint."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the full argument parser with every available command."""
    parser = _Parser(
        prog="uascollab",
        description="Safe human-UAS collaboration: plan, simulate and check.",
    )
    parser.add_argument("--version", action="version", version=f"uascollab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"uascollab.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"uascollab.commands.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed)
        return int(exc.code) if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        code = int(args.func(args))
    except UascollabError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
