"""Command line: ``recalage modes | evaluate | sensors | run | demo | example``.

``main(argv) -> int`` is the testable entry point; the console script calls :func:`run`.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Sequence

from .. import __version__
from ..errors import RecalageError
from . import commands


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (exit 2), as every other bad input."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="recalage", description=(
        "Validate and update finite-element models against modal tests with the constitutive relation error."))
    p.add_argument("--version", action="version", version=f"recalage {__version__}")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for mod in commands.COMMANDS:
        mod.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input, 1 other failure)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) or a bad argument (2, one line on stderr)
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except RecalageError as exc:
        print(f"recalage {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a path the system refuses (missing, too long, no permission, disk full): one line
        print(f"recalage {args.command}: error: {os_error_text(exc)}", file=sys.stderr)
        return 2


def os_error_text(exc: OSError) -> str:
    """``FILE: reason`` of an OSError, the file name cut to 80 characters."""
    name = "" if exc.filename is None else str(exc.filename)
    name = name if len(name) <= 80 else name[:40] + "..." + name[-37:]
    reason = exc.strerror or str(exc)
    return f"{name}: {reason}" if name else reason


def run() -> None:  # pragma: no cover - console script
    sys.exit(main())


def print_json(obj) -> None:
    """One strict JSON object on stdout (InputError naming the key of a NaN or infinity)."""
    from ..report.export import strict_json

    sys.stdout.write(strict_json(obj, "--json output") + "\n")
