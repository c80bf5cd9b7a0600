"""The ``workbench`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds an :mod:`argparse` parser whose ``func``
default takes the parsed arguments and returns an exit status. Errors a user can
cause (:class:`~workbench.errors.WorkbenchError`) are printed without a traceback
and give exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from workbench import __version__
from workbench.errors import WorkbenchError

__all__ = ["main", "build_parser", "COMMAND_MODULES"]

#: Subcommand modules of :mod:`workbench.cli`, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "synth",
    "datasets",
    "evaluate",
    "layout",
    "detector",
    "label",
    "reproduce",
    "sim",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="workbench",
        description="Scene analysis for indoor robot navigation: data, layout, ACF, sim.",
    )
    parser.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"workbench.cli.{name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 user error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except WorkbenchError as e:
        print(f"workbench {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"workbench {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
