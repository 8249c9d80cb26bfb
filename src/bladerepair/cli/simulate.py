"""`bladerepair simulate`: measure a synthetic blade with a simulated CMM.

Writes the measurement file of the contract (section 1) and, beside it, the exact design as dense
sections (``section,x,y,z``) for ``bladerepair compare --design``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from bladerepair.cli.options import HelpFormatter, check_positive_length
from bladerepair.errors import InputError
from bladerepair.synth import PRESETS, Defect, preset, simulate_to_files
from bladerepair.synth.cmm import DEFAULT_DENSITY_FRACTION, DEFAULT_POINTS_PER_PART

#: Limits of the simulated measurement: a CMM measures a blade in tens of sections of tens to
#: hundreds of points; beyond these a typo (an extra zero, a width in µm) would run for minutes and
#: write gigabytes.
MAX_SECTIONS = 500
MAX_POINTS_PER_PART = 1000
MAX_POINTS_PER_SECTION = 4000
MAX_DESIGN_POINTS = 100_000
#: Largest probe noise accepted (mm): a CMM's is micrometres; 1 mm is no longer a measurement.
MAX_NOISE = 1.0

_EXAMPLE = """\
examples:
  bladerepair simulate --preset compressor --sections 11 --out blade.csv
  bladerepair simulate --preset turbine --sections 9 --defect-side suction \\
      --defect-sections 4:6 --defect-width 12 --density --out damaged.csv
  bladerepair simulate --preset fan --heights 40,80,120 --probe-radius 1 --out fan.csv
"""


def add_parser(subparsers) -> None:
    default_counts = ", ".join(f"{k} {v}" for k, v in DEFAULT_POINTS_PER_PART.items())
    p = subparsers.add_parser(
        "simulate",
        help="measure a synthetic blade with a simulated CMM (writes a measurement CSV)",
        description="Measure a synthetic twisted blade (exact geometry) with a simulated CMM: "
        "points at equal arc-length spacing along the four parts of each section (leading edge, "
        "suction side, trailing edge, pressure side), Gaussian probe noise along the normal, no "
        "points where the defect is. Writes the measurement file (section,status,x,y,z"
        "[,nx,ny,nz]) and the design as dense exact sections. All lengths in mm. The same "
        "arguments give the same files.",
        epilog=_EXAMPLE,
        formatter_class=HelpFormatter,
    )
    p.add_argument("--preset", default="compressor", metavar="NAME",
                   help=f"synthetic blade: {', '.join(PRESETS)} (default compressor)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--sections", type=int, default=None, metavar="N",
                       help="number of sections, evenly spaced over the span without hub and tip "
                       "(default 11)")
    where.add_argument("--heights", default=None, metavar="H1,H2,...",
                       help="section heights in mm, comma-separated, increasing, inside the span")
    p.add_argument("--defect-side", default=None, metavar="SIDE",
                   help="put a defect on: pressure, suction or leading_edge (default: no defect)")
    p.add_argument("--defect-sections", default=None, metavar="A:B",
                   help="ids of the first and last defective section, 1-based, inclusive")
    p.add_argument("--defect-width", type=float, default=None, metavar="MM",
                   help="width l0 of the defect along each section, mm of arc length")
    p.add_argument("--defect-center", type=float, default=0.5, metavar="FRACTION",
                   help="defect centre as a fraction 0..1 of the side from its leading-edge end; on "
                   "the leading edge 0.5 is the nose (default 0.5)")
    counts = p.add_mutually_exclusive_group()
    counts.add_argument("--points-per-part", type=int, default=None, metavar="N",
                        help="points on every part, both joins counted (default with no defect: "
                        f"{default_counts}; with a defect: --density)")
    counts.add_argument("--density", action="store_true",
                        help="take the point counts from the paper's density criterion "
                        "m_max/2 <= m <= 2kl/l0 + 1 (k = 5) on the defect's side (needs a defect)")
    p.add_argument("--density-fraction", type=float, default=DEFAULT_DENSITY_FRACTION,
                   metavar="F",
                   help=f"where m lies in [m_min, m_max], 0..1 (default {DEFAULT_DENSITY_FRACTION}; "
                   "the paper's l/l0 = 3.5 then gives its m = 21)")
    p.add_argument("--noise", type=float, default=0.001, metavar="MM",
                   help="standard deviation of the Gaussian probe noise along the normal, mm "
                   "(default 0.001, the paper's 1 um)")
    p.add_argument("--probe-radius", type=float, default=None, metavar="MM",
                   help="write probe centres (surface + radius along the outward normal) and the "
                   "approach vectors nx,ny,nz (default: surface points, no normals)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--no-status", action="store_true",
                   help="leave out the status column (the repair then finds defective sections)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="measurement file to write")
    p.add_argument("--design", default=None, metavar="FILE.csv",
                   help="design sections file to write (default: <out stem>_design.csv beside it)")
    p.add_argument("--design-points", type=int, default=2000, metavar="N",
                   help="design points per section, >= 2000 (default 2000)")
    p.set_defaults(run=run)


def _parse_heights(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--heights must be comma-separated numbers in mm, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise InputError(f"--heights must be comma-separated finite numbers in mm, got {text!r}")
    if len(values) > MAX_SECTIONS:
        raise InputError(f"--heights gives {len(values)} sections, more than {MAX_SECTIONS}; a blade "
                         "is measured in tens of sections")
    if any(b <= a for a, b in zip(values, values[1:], strict=False)):
        raise InputError(f"--heights must be strictly increasing (ascending section id = "
                         f"ascending height), got {text!r}")
    return values


def preset_heights(args, *, min_sections: int):
    """The blade of ``--preset`` and its section heights from ``--heights`` or ``--sections``.

    Shared by ``simulate`` and ``plan``; bad values raise :class:`InputError` naming the option.
    """
    if args.preset not in PRESETS:
        raise InputError(f"--preset must be one of {', '.join(PRESETS)}, got {args.preset!r}")
    blade = preset(args.preset)
    if args.heights is not None:
        heights = _parse_heights(args.heights)
        lo, hi = blade.span
        outside = [h for h in heights if not lo <= h <= hi]
        if outside:
            raise InputError(f"--heights: {outside[0]:g} mm is outside the span [{lo:g}, {hi:g}] mm "
                             f"of the {args.preset} blade")
        return blade, heights
    n = 11 if args.sections is None else args.sections
    if n < min_sections:
        raise InputError(f"--sections must be at least {min_sections}, got {n}")
    if n > MAX_SECTIONS:
        raise InputError(f"--sections must be at most {MAX_SECTIONS}, got {n}; a blade is measured "
                         "in tens of sections")
    return blade, blade.heights(n)


def _parse_range(text: str, n_sections: int) -> tuple[int, int]:
    parts = text.split(":")
    try:
        if len(parts) == 1:
            first = last = int(parts[0])
        elif len(parts) == 2:
            first, last = int(parts[0]), int(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise InputError(f"--defect-sections must be A:B (section ids), got {text!r}") from None
    if not (1 <= first <= last <= n_sections):
        raise InputError(f"--defect-sections {text} must satisfy 1 <= A <= B <= {n_sections} "
                         "(the number of sections)")
    if first == 1 and last == n_sections:
        raise InputError(f"--defect-sections {text} leaves no intact section to start the "
                         "repair from")
    return first, last


def _defect(args, n_sections: int) -> Defect | None:
    given = [name for name, value in (("--defect-sections", args.defect_sections),
                                      ("--defect-width", args.defect_width)) if value is not None]
    if args.defect_side is None:
        if given:
            raise InputError(f"{given[0]} needs --defect-side")
        return None
    if args.defect_side not in ("pressure", "suction", "leading_edge"):
        raise InputError(f"--defect-side must be pressure, suction or leading_edge, got "
                         f"{args.defect_side!r}")
    if args.defect_sections is None:
        raise InputError("--defect-side needs --defect-sections A:B")
    if args.defect_width is None:
        raise InputError("--defect-side needs --defect-width MM")
    check_positive_length("--defect-width", args.defect_width)
    if not (math.isfinite(args.defect_center) and 0 <= args.defect_center <= 1):
        raise InputError(f"--defect-center must be a fraction in [0, 1], got {args.defect_center:g}")
    return Defect(args.defect_side, args.defect_center, args.defect_width,
                  sections=_parse_range(args.defect_sections, n_sections))


def _check_density_counts(blade, heights, defect, fraction: float) -> None:
    """Refuse a defect so narrow that the density criterion asks for an absurd point count
    (m_max = 2kl/l0 + 1 grows without bound as l0 shrinks)."""
    from bladerepair.synth import plan_section

    section = blade.section(float(heights[len(heights) // 2]))
    counts, part, _ = plan_section(section, points_per_part="density", defect=defect,
                                   density_fraction=fraction)
    total = sum(counts.values())
    if total > MAX_POINTS_PER_SECTION:
        raise InputError(
            f"--defect-width {defect.width:g} mm: the density criterion asks for {counts[part]} "
            f"points on the {part} side ({total} a section, more than {MAX_POINTS_PER_SECTION}); "
            "give the defect's width along the section in mm (typically 1 to 30), or "
            "--points-per-part")


def run(args) -> int:
    blade, heights = preset_heights(args, min_sections=2)
    if not (math.isfinite(args.noise) and 0 <= args.noise <= MAX_NOISE):
        raise InputError(f"--noise must be a standard deviation in mm, from 0 to {MAX_NOISE:g} (a "
                         f"CMM's is about 0.001), got {args.noise:g}")
    if args.seed < 0:
        raise InputError(f"--seed must be a whole number >= 0, got {args.seed}")
    check_positive_length("--probe-radius", args.probe_radius)
    if args.points_per_part is not None and not 2 <= args.points_per_part <= MAX_POINTS_PER_PART:
        raise InputError(f"--points-per-part must be from 2 to {MAX_POINTS_PER_PART}, got "
                         f"{args.points_per_part}")
    if not (math.isfinite(args.density_fraction) and 0 <= args.density_fraction <= 1):
        raise InputError(f"--density-fraction must be in [0, 1], got {args.density_fraction:g}")
    if not 2000 <= args.design_points <= MAX_DESIGN_POINTS:
        raise InputError(f"--design-points must be from 2000 to {MAX_DESIGN_POINTS}, got "
                         f"{args.design_points}")
    defect = _defect(args, len(heights))
    if args.density and defect is None:
        raise InputError("--density needs a defect (--defect-side, --defect-sections, "
                         "--defect-width): the criterion is set by its width l0")
    points = "density" if args.density else args.points_per_part
    if defect is not None and points in (None, "density"):
        _check_density_counts(blade, heights, defect, args.density_fraction)
    for option, value in (("--out", args.out), ("--design", args.design)):
        if value is not None and Path(value).is_dir():
            raise InputError(f"{option} {value}: is a folder; give the name of the CSV file to "
                             "write, e.g. blade.csv")
    if args.design is not None and Path(args.design).resolve() == Path(args.out).resolve():
        raise InputError(f"--design must differ from --out, got {args.design!r} for both")
    result = simulate_to_files(
        args.out, blade=blade, heights=heights, defect=defect, points_per_part=points,
        density_fraction=args.density_fraction, noise=args.noise, probe_radius=args.probe_radius,
        seed=args.seed, design=args.design, design_points_per_section=args.design_points,
        write_status=not args.no_status,
    )
    m = result.measurement
    n_def = sum(p.defective for p in m.plans)
    print(f"wrote {result.measurement_path} ({len(m.ids)} sections, {len(m.points)} points, "
          f"{n_def} defective) and {result.design_path} (design, {args.design_points} points "
          "per section)", file=sys.stdout)
    return 0
