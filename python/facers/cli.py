"""The ``facers`` command line. Each subcommand is a small function over the public API."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from . import __version__
from .errors import FacersError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``facers``."""
    parser = argparse.ArgumentParser(
        prog="facers",
        description="Three photos of a person to a textured, animatable 3D head.",
    )
    parser.add_argument("--version", action="version", version=f"facers {__version__}")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        return int(handler(args) or 0)
    except FacersError as exc:
        print(f"facers: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
