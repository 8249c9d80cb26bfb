"""`bladerepair compare DIR --design DESIGN`: the repaired surface against its design (contract 3).

Writes ``DIR/error.json``, ``DIR/error_map.png``, ``DIR/sections_overlay.png``,
``DIR/error_grid.npz`` and re-writes ``DIR/report.html`` with the error parts
(:func:`bladerepair.compare.compare_dir`), then prints a short summary.
"""

from __future__ import annotations

import sys

from bladerepair.cli.options import HelpFormatter, warnings_printed
from bladerepair.errors import InputError

#: Largest --n-u and --n-rows: 2000 x 2000 samples (4e6 points) already take minutes and
#: gigabytes; a typo should not.
MAX_SAMPLES_U = 2000
MAX_ROWS = 2000

_EXAMPLE = """\
examples:
  bladerepair compare out/blade --design blade_design.csv
  bladerepair compare out/blade --design blade.step --n-u 600
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "compare",
        help="normal deviation of the repaired surface from the design (error.json, error map)",
        description="Compare the repaired surface in DIR (written by 'bladerepair repair') with "
        "the design: the normal deviation of the repaired surface from the design, signed "
        "positive outside the design's material, over the whole surface and over the repaired "
        "region. Writes DIR/error.json, DIR/error_map.png (the unrolled surface coloured by the "
        "deviation in µm), DIR/sections_overlay.png and re-writes DIR/report.html. Units mm.",
        epilog=_EXAMPLE,
        formatter_class=HelpFormatter,
    )
    p.add_argument("dir", metavar="DIR", help="output folder of 'bladerepair repair'")
    p.add_argument("--design", required=True, metavar="DESIGN",
                   help="the designed blade: a STEP (.step/.stp) or IGES (.igs/.iges) file, or a "
                   "CSV section,x,y,z of dense design sections")
    p.add_argument("--n-u", type=int, default=400, metavar="N",
                   help="samples round each row of the repaired surface (default 400)")
    p.add_argument("--n-rows", type=int, default=250, metavar="N",
                   help="rows of samples up the span, about (default 250; every section height "
                   "is a row)")
    p.add_argument("--no-report", action="store_true", help="do not re-write report.html")
    p.add_argument("--quiet", action="store_true",
                   help="no summary lines (warnings and errors are still printed)")
    p.set_defaults(run=run)


def run(args) -> int:
    from bladerepair.compare import compare_dir

    if not 16 <= args.n_u <= MAX_SAMPLES_U:
        raise InputError(f"--n-u must be from 16 to {MAX_SAMPLES_U}, got {args.n_u}")
    if not 2 <= args.n_rows <= MAX_ROWS:
        raise InputError(f"--n-rows must be from 2 to {MAX_ROWS}, got {args.n_rows}")
    with warnings_printed("compare"):  # one line each, also before an error
        result = compare_dir(args.dir, args.design, n_u=args.n_u, n_rows=args.n_rows,
                             report=not args.no_report)
    if args.quiet:
        return 0
    doc = result.document

    def um(x):
        return "   n/a" if x is None else f"{x * 1000:6.1f}"

    rep, whole = doc["repaired"], doc["all"]
    out = sys.stdout
    print(f"compared {args.dir} with {args.design}: {whole['n_points']} samples "
          f"({doc['n_u']} x {doc['n_v']}), {result.timings.get('total', 0.0):.2f} s", file=out)
    print("                      max    RMS   (µm, normal deviation)", file=out)
    print(f"  repaired region  {um(rep['max'])} {um(rep['rms'])}   ({rep['n_points']} samples)",
          file=out)
    print(f"  whole surface    {um(whole['max'])} {um(whole['rms'])}", file=out)
    worst = sorted((s for s in doc["sections"] if s.get("status") == "repaired"
                    and s.get("max") is not None), key=lambda s: -s["max"])[:3]
    for s in worst:
        print(f"  section {s['section']:<4}     {um(s['max'])} {um(s['rms'])}", file=out)
    print("wrote " + ", ".join(p.name for p in result.files), file=out)
    return 0
