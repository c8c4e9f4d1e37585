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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="recalage", description=(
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
    args = parser.parse_args(argv)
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
    except FileNotFoundError as exc:
        print(f"recalage {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def run() -> None:  # pragma: no cover - console script
    sys.exit(main())


def print_json(obj) -> None:
    """One JSON object on stdout."""
    sys.stdout.write(json.dumps(obj) + "\n")
