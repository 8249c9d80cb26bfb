"""``bladerepair repair MEASURED.csv --out DIR``: repair a measured blade (contract section 2)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from bladerepair.deformation import DEFAULT_MODE, DeformMode
from bladerepair.errors import InputError

#: Most points per section in sections.csv: 1e5 a section is far beyond any CAD use; a typo
#: (an extra zero or two) should not write gigabytes.
MAX_SAMPLES = 100_000


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "repair",
        help="repair a measured blade: sections, surface (STEP/IGES/STL), summary, report",
        description="Repair the defective sections of a CMM measurement file (contract section 1) "
        "by deforming their intact neighbours through the measured points, loft all sections and "
        "write sections.csv, sections.json, surface.step/.igs/.stl, summary.json and report.html "
        "into DIR. Units are mm.",
    )
    p.add_argument("measured", metavar="MEASURED.csv", help="the measurement file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    p.add_argument("--samples", type=int, default=400, metavar="N",
                   help="points per section in sections.csv (default 400)")
    p.add_argument("--deform", choices=[m.value for m in DeformMode], default=DEFAULT_MODE.value,
                   help=f"deformation mode (default {DEFAULT_MODE.value}; see README)")
    p.add_argument("--one-way", action="store_true",
                   help="repair each defective band from the section below it only, with no "
                   "downward pass and no uncertainty estimate")
    p.add_argument("--stack-axis", default="0,0,1", metavar="X,Y,Z",
                   help="stacking axis: sections are planes normal to it (default 0,0,1)")
    p.add_argument("--probe-radius", type=float, default=None, metavar="MM",
                   help="compensate this probe radius along the nx,ny,nz columns")
    p.add_argument("--no-surface", action="store_true",
                   help="write only the section files and the summary (no loft, export, report)")
    p.add_argument("--drop-outliers", action="store_true",
                   help="leave the gross outliers (points 0.05 mm or more off the curve through "
                   "their neighbours, e.g. probe hits on debris) out of the repair; without it they "
                   "are only reported, one warning each with its line")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary lines")
    p.set_defaults(run=run)


def print_warnings(command: str, texts) -> None:
    """Each warning as one line on stderr: ``bladerepair <command>: warning: <text>``."""
    for text in texts:
        print(f"bladerepair {command}: warning: {' '.join(str(text).split())}", file=sys.stderr)


def user_warnings(caught) -> list:
    """The messages of the recorded warnings meant for the user (bladerepair's
    :class:`UserWarning` subclasses; NumPy's RuntimeWarnings are not theirs to read)."""
    return [w.message for w in caught if issubclass(w.category, UserWarning)]


def run(args) -> int:
    from bladerepair.pipeline import run_repair

    if args.samples < 8:
        raise InputError(f"--samples must be at least 8, got {args.samples}")
    if args.samples > MAX_SAMPLES:
        raise InputError(f"--samples must be at most {MAX_SAMPLES}, got {args.samples}")
    # The warnings (reader, input checks) are printed one line each, also when the run then
    # fails: a unit or outlier warning is often the reason of the error that follows.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run = run_repair(
                Path(args.measured), Path(args.out),
                samples=args.samples, mode=args.deform, two_way=not args.one_way,
                stack_axis=args.stack_axis, probe_radius=args.probe_radius,
                surface=not args.no_surface, quiet=args.quiet, drop_outliers=args.drop_outliers,
            )
        finally:
            print_warnings("repair", user_warnings(caught))
    print_warnings("repair", [f"{args.measured}: {m}" for m in run.result.messages])
    return 0
