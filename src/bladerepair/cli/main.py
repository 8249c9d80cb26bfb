"""Entry point of the ``bladerepair`` command.

Each subcommand is a module of this package with ``add_parser(subparsers)`` and ``run(args) -> int``.
Exceptions become exit codes here and only here: bad input 2, internal error 1.
"""

from __future__ import annotations

import os

# One BLAS thread: the solves are small (a few hundred unknowns), where OpenBLAS threads cost more
# than they give (measured 10-15 ms against ~1 ms per periodic interpolation on a loaded machine).
# Set before NumPy is imported; a user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import sys  # noqa: E402

from bladerepair import __version__  # noqa: E402
from bladerepair.errors import BladeRepairError, InputError  # noqa: E402

#: subcommand name -> module under bladerepair.cli
COMMANDS = ("simulate", "plan", "repair", "compare", "demo", "batch")


class _Parser(argparse.ArgumentParser):
    """argparse with the contract's exit code 2 and a one-line message for bad arguments."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="bladerepair",
        description="Repair the 3D model of a damaged blade from CMM section measurements "
        "(Lyu et al. 2017). Units are mm.",
    )
    parser.add_argument("--version", action="version", version=f"bladerepair {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"bladerepair.cli.{name}")
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit code (0 ok, 1 internal error, 2 bad input)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except InputError as exc:
        print(f"bladerepair {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"bladerepair {args.command}: interrupted", file=sys.stderr)
        return 130
    except BladeRepairError as exc:
        print(f"bladerepair {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # an internal error: one line, and the traceback on request
        if os.environ.get("BLADEREPAIR_DEBUG"):
            raise
        print(
            f"bladerepair {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(set BLADEREPAIR_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
