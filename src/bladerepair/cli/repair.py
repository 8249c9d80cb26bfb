"""``bladerepair repair MEASURED.csv --out DIR``: repair a measured blade (contract section 2)."""

from __future__ import annotations

from pathlib import Path

from bladerepair.cli.options import (  # noqa: F401  (print_warnings, user_warnings: their old home)
    MAX_SAMPLES,
    add_repair_options,
    print_warnings,
    repair_options,
    user_warnings,
    warnings_printed,
)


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
    add_repair_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary lines")
    p.set_defaults(run=run)


def run(args) -> int:
    from bladerepair.pipeline import run_repair

    options = repair_options(args)
    # The warnings (reader, input checks) are printed one line each, also when the run then
    # fails: a unit or outlier warning is often the reason of the error that follows.
    with warnings_printed("repair"):
        run = run_repair(Path(args.measured), Path(args.out), quiet=args.quiet, **options)
    print_warnings("repair", [*(f"{args.measured}: {m}" for m in run.result.messages),
                              *run.notes])
    return 0
