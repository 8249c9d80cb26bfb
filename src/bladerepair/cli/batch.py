"""``bladerepair batch JOBS --out OUT``: repair every measurement file of a folder (contract
section 5)."""

from __future__ import annotations

import sys
from pathlib import Path

from bladerepair.cli.options import (
    HelpFormatter,
    add_repair_options,
    repair_options,
)
from bladerepair.errors import InputError

_EXAMPLE = """\
examples:
  bladerepair batch incoming/ --out repaired/ --workers 4
  bladerepair batch incoming/ --out repaired/ --scheduler tcp://10.0.0.5:8786 --no-surface

OUT/fleet.csv has one row per file: file,status,sections,repaired,seconds,error (status ok or
failed; error the one-line message of a failed file). Exit code 0 when every file was repaired,
1 when any failed, 2 for bad arguments (JOBS missing, not a folder, or without *.csv files).
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "batch",
        help="repair every measurement file (*.csv) of a folder, each into OUT/<file stem>/",
        description="Repair every measurement file (*.csv at the top of the folder JOBS; contract "
        "section 1) as 'bladerepair repair' does, each into OUT/<file stem>/, with a progress bar, "
        "and write OUT/fleet.csv with one row per file. A file that fails does not stop the "
        "others. Units are mm.",
        epilog=_EXAMPLE,
        formatter_class=HelpFormatter,
    )
    p.add_argument("jobs", metavar="JOBS", help="folder of measurement files (*.csv)")
    p.add_argument("--out", required=True, metavar="OUT",
                   help="output folder (created if needed; may be inside JOBS)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1, metavar="N",
                       help="repair N files at once in local processes (default 1: one after "
                       "the other, in this process)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the jobs on an existing Dask distributed cluster, e.g. "
                       "tcp://host:8786 (needs pip install 'bladerepair[dask]'; the workers must "
                       "see JOBS and OUT under the same paths)")
    add_repair_options(p, every_file=True)
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar; print only the closing line")
    p.set_defaults(run=run)


def run(args) -> int:
    from bladerepair import batch
    from bladerepair.io.measurement import parse_axis

    options = repair_options(args)
    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    parse_axis(args.stack_axis)  # a bad axis is the same for every file: say so once
    rows = batch.run_batch(args.jobs, args.out, workers=args.workers, scheduler=args.scheduler,
                           job=batch.run_one, progress=not args.quiet, repair_options=options)
    failed = [r for r in rows if not r.ok]
    if not args.quiet:
        for r in rows:
            for note in r.notes:
                print(f"{r.file}: {note}", file=sys.stderr)
    fleet = Path(args.out) / batch.FLEET_NAME
    repaired = sum(r.repaired or 0 for r in rows)
    print(f"batch: {len(rows) - len(failed)} of {len(rows)} files repaired ({repaired} sections), "
          f"{len(failed)} failed; wrote {fleet}")
    return 1 if failed else 0
