"""What the subcommands share: the repair options (``repair`` and ``batch``), their checks, the
help formatter, and warnings printed one line each.

Not a subcommand (``main.COMMANDS`` does not list it).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import textwrap
import warnings

from bladerepair.deformation import DEFAULT_MODE, DeformMode
from bladerepair.errors import InputError

#: Most points per section in sections.csv: 1e5 a section is far beyond any CAD use; a typo
#: (an extra zero or two) should not write gigabytes.
MAX_SAMPLES = 100_000


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, but a paragraph of the description or epilog whose lines after the
    first are indented (``examples:`` and the command lines under it) is kept as written; the
    other paragraphs are filled to the terminal's width, never breaking a word at its hyphen
    (``arc-length``)."""

    def _fill_text(self, text, width, indent):
        paragraphs = []
        for paragraph in text.strip("\n").split("\n\n"):
            lines = paragraph.splitlines()
            if any(line[:1].isspace() for line in lines[1:]):
                paragraphs.append("\n".join(indent + line for line in lines))
            else:
                paragraphs.append(textwrap.fill(" ".join(paragraph.split()), width,
                                                initial_indent=indent, subsequent_indent=indent,
                                                break_on_hyphens=False))
        return "\n\n".join(paragraphs)


def add_repair_options(parser: argparse.ArgumentParser, *, every_file: bool = False) -> None:
    """The options of the repair itself: ``--samples`` ... ``--drop-outliers``.

    ``every_file``: the help says that the option applies to every file (``batch``).
    """
    every = " of every file" if every_file else ""
    parser.add_argument("--samples", type=int, default=400, metavar="N",
                        help="points per section in sections.csv (default 400)")
    parser.add_argument("--deform", choices=[m.value for m in DeformMode],
                        default=DEFAULT_MODE.value,
                        help=f"deformation mode of the register-and-deform chains (default "
                        f"{DEFAULT_MODE.value}; see README): bands at the tip or root, --one-way, "
                        "and a band whose gap fill fails; a band between intact sections is "
                        "filled from their height trend")
    parser.add_argument("--one-way", action="store_true",
                        help="repair each defective band from the section below it only (the "
                        "paper's register-and-deform chain), not from the height trend of the "
                        "intact sections on both sides; no uncertainty estimate")
    parser.add_argument("--stack-axis", default="0,0,1", metavar="X,Y,Z",
                        help=f"stacking axis{every}: sections are planes normal to it "
                        "(default 0,0,1)")
    parser.add_argument("--probe-radius", type=float, default=None, metavar="MM",
                        help=f"compensate this probe radius (mm) along the nx,ny,nz columns{every}")
    parser.add_argument("--no-surface", action="store_true",
                        help="write only the section files and the summary (no loft, "
                        "STEP/IGES/STL export or report)")
    parser.add_argument("--drop-outliers", action="store_true",
                        help=f"leave the gross outliers{every} (points 0.05 mm or more off the "
                        "curve through their neighbours, e.g. probe hits on debris) out of the "
                        "repair; without it they are only reported, one warning each with its line")


def repair_options(args) -> dict:
    """The keyword arguments of :func:`bladerepair.pipeline.run_repair` that
    :func:`add_repair_options` set, checked (``drop_outliers`` only when given)."""
    check_samples(args.samples)
    check_positive_length("--probe-radius", args.probe_radius)
    options = dict(samples=args.samples, mode=args.deform, two_way=not args.one_way,
                   stack_axis=args.stack_axis, probe_radius=args.probe_radius,
                   surface=not args.no_surface)
    if args.drop_outliers:
        options["drop_outliers"] = True
    return options


def check_samples(samples: int) -> None:
    """``--samples`` from 8 to :data:`MAX_SAMPLES`."""
    if samples < 8:
        raise InputError(f"--samples must be at least 8, got {samples}")
    if samples > MAX_SAMPLES:
        raise InputError(f"--samples must be at most {MAX_SAMPLES}, got {samples}")


def check_positive_length(option: str, value: float | None) -> None:
    """A length option (mm) is finite and positive, when given."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"{option} must be a positive length in mm, got {value:g}")


def print_warnings(command: str, texts) -> None:
    """Each warning as one line on stderr: ``bladerepair <command>: warning: <text>``."""
    for text in texts:
        print(f"bladerepair {command}: warning: {' '.join(str(text).split())}", file=sys.stderr)


def user_warnings(caught) -> list:
    """The messages of the recorded warnings meant for the user (bladerepair's
    :class:`UserWarning` subclasses; NumPy's RuntimeWarnings are not theirs to read)."""
    return [w.message for w in caught if issubclass(w.category, UserWarning)]


@contextlib.contextmanager
def warnings_printed(command: str):
    """Record the warnings of the block and print the user's one line each on leaving it, also
    when the block raises (a unit or outlier warning is often the reason of the error)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            print_warnings(command, user_warnings(caught))
