"""`bladerepair plan`: where a CMM operator should probe, by the point-density criterion.

For a reference geometry (a synthetic preset, or the intact sections of a measurement file) and an
estimate of the defect's width, writes the points to probe on each section, with their approach
vectors, as a measurement file (contract section 1, with ``nx,ny,nz``), and prints the criterion's
window per section (Lyu et al. 2017, section 4).
"""

from __future__ import annotations

import math
from pathlib import Path

from bladerepair.cli.options import HelpFormatter, check_positive_length
from bladerepair.density import (
    DEFAULT_FRACTION,
    DEFECT_SIDES,
    MIN_EDGE_POINTS,
    MIN_SIDE_POINTS,
    MeasurementPlan,
    criterion_part,
    density_check,
    measurement_plan,
)
from bladerepair.errors import BladeRepairError, InputError

_EXAMPLE = f"""\
examples:
  bladerepair plan --preset compressor --sections 11 --defect-side pressure \\
      --defect-width 10 --out plan.csv
  bladerepair plan --reference blade_12345.csv --defect-side leading_edge \\
      --defect-width 2.5 --defective 4:6 --out plan.csv

The criterion (k = 5, the quintic's degree): on the part of length l that carries a defect of
width l0, take m points at equal spacing with m_max / 2 <= m <= m_max = 2 k l / l0 + 1; the
paper's l / l0 = 3.5 gives m in [18, 36], and it takes 21. A leading-edge defect is judged on
the suction side (the paper's l). Every other part gets the same spacing, at least
{MIN_EDGE_POINTS} points on an edge arc and {MIN_SIDE_POINTS} on a side.
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan a CMM measurement by the point-density criterion (writes the points to probe)",
        description="Write the points a CMM operator should probe on each section of a blade, "
        "with their approach vectors (outward unit normals), so that a defect of the given "
        "width can be repaired: the point-density criterion of Lyu et al. (2017), section 4. The "
        "reference geometry is a synthetic preset or the intact sections of a measurement file. "
        "The plan is a measurement file (section,status,x,y,z,nx,ny,nz): surface points at equal "
        "arc-length spacing on each part, counter-clockwise from the start of the leading edge. "
        "All lengths in mm.",
        epilog=_EXAMPLE,
        formatter_class=HelpFormatter,
    )
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", default=None, metavar="NAME",
                        help="reference: a synthetic blade (compressor, turbine or fan)")
    source.add_argument("--reference", default=None, metavar="MEASURED.csv",
                        help="reference: a measurement file (contract section 1); its intact "
                        "sections give the geometry, ids and heights of the plan")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--sections", type=int, default=None, metavar="N",
                       help="with --preset: number of sections, evenly spaced over the span "
                       "without hub and tip (default 11)")
    where.add_argument("--heights", default=None, metavar="H1,H2,...",
                       help="with --preset: section heights in mm, comma-separated, increasing")
    p.add_argument("--defect-side", required=True, choices=DEFECT_SIDES,
                   help="the part that carries the (expected) defect")
    p.add_argument("--defect-width", required=True, type=float, metavar="MM",
                   help="estimated width l0 of the defect along a section, mm of arc length; "
                   "> 0 and below the length of the side it is judged on")
    p.add_argument("--fraction", type=float, default=DEFAULT_FRACTION, metavar="F",
                   help=f"where m lies in [m_min, m_max], 0..1 (default {DEFAULT_FRACTION:g}: the "
                   "paper's m = 21 in [18, 36]; low in the window leaves room for a defect wider "
                   "than estimated)")
    p.add_argument("--defective", default=None, metavar="IDS",
                   help="mark these section ids 'defective' in the plan's status column, e.g. "
                   "4:6 or 3,5 (default: every section 'intact', nothing is known yet)")
    p.add_argument("--stack-axis", default="0,0,1", metavar="X,Y,Z",
                   help="with --reference: its stacking axis (default 0,0,1)")
    p.add_argument("--probe-radius", type=float, default=None, metavar="MM",
                   help="with --reference: its points are probe centres of this radius, "
                   "compensated along its nx,ny,nz")
    p.add_argument("--out", required=True, metavar="PLAN.csv", help="the plan file to write")
    p.add_argument("--quiet", action="store_true", help="print only the line naming the file")
    p.set_defaults(run=run)


def parse_ids(text: str, option: str = "--defective") -> list[int]:
    """Section ids from ``"4:6"``, ``"3,5"`` or ``"1,4:6"`` (ranges inclusive)."""
    ids: list[int] = []
    try:
        for item in (t.strip() for t in text.split(",")):
            if not item:
                continue
            if ":" in item:
                a, b = item.split(":")
                first, last = int(a), int(b)
                if last < first:
                    raise ValueError
                ids.extend(range(first, last + 1))
            else:
                ids.append(int(item))
    except ValueError:
        raise InputError(f"{option} must be section ids like 4:6 or 3,5, got {text!r}") from None
    if not ids:
        raise InputError(f"{option} must name at least one section id, got {text!r}")
    return sorted(set(ids))


def _from_preset(args):
    from bladerepair.cli.simulate import preset_heights

    blade, heights = preset_heights(args, min_sections=1)
    sections = blade.sections(heights)
    source = [f"reference: synthetic blade {blade.name!r} ({blade.description})",
              "units: mm; stacking axis +z; section plane z = height"]
    return sections, list(range(1, len(sections) + 1)), None, source, [], None, []


def _from_reference(args):
    """Fit the intact sections of the reference file: (sections, ids, frame, comments, notes,
    measured counts on the criterion's part per section, ids left out)."""
    from bladerepair.io.measurement import read_measurements
    from bladerepair.section import fit_section, order_points

    path = Path(args.reference)
    measurement = read_measurements(path, stack_axis=args.stack_axis)
    if args.probe_radius is not None:
        measurement = measurement.compensated(args.probe_radius)
    frame = measurement.frame
    planar = [frame.to_plane(p)[0] for p in measurement.points]
    ids = [int(i) for i in measurement.section_ids]
    notes = []
    if measurement.has_status:
        intact = [s == "intact" for s in measurement.status]
    else:
        # the repair's own rule, so that plan and repair agree on which sections are sound
        from bladerepair.repair import detect_defective

        ordered = []
        for sid, uv in zip(ids, planar, strict=True):
            try:
                ordered.append(uv[order_points(uv)])
            except BladeRepairError as exc:
                raise InputError(f"{path}: section {sid}: cannot order its points round the "
                                 f"section ({exc})") from None
        intact = [not d for d in detect_defective(ordered)]
        notes.append("no status column: sections with a gap their neighbours do not have are "
                     "taken as defective")
    left_out = [sid for sid, ok in zip(ids, intact, strict=True) if not ok]
    if left_out:
        notes.append("left out (defective in the reference, no complete geometry): section"
                     f"{'s' if len(left_out) > 1 else ''} {', '.join(map(str, left_out))}")
    keep = [i for i, ok in enumerate(intact) if ok]
    if not keep:
        raise InputError(f"{path}: no intact section to take the geometry from")
    sections = []
    for i in keep:
        try:
            sections.append(fit_section(planar[i], height=float(measurement.heights[i])))
        except BladeRepairError as exc:
            raise InputError(f"{path}: section {ids[i]}: cannot fit the reference section "
                             f"({exc})") from None
    axis = ",".join(f"{v:.6g}" for v in frame.axis)
    source = [f"reference: measurement file {path} ({len(keep)} intact sections fitted with "
              "closed quintic B-splines)",
              f"units: mm; stacking axis {axis}"]
    measured = [len(s.part_indices(criterion_part(args.defect_side))) for s in sections]
    return sections, [ids[i] for i in keep], frame, source, notes, measured, left_out


def _table(plan: MeasurementPlan, measured_counts) -> list[str]:
    lines = []
    width = plan.defect_width
    for k, s in enumerate(plan.sections):
        b = s.check.bounds
        lines.append(f"section {s.section_id} (height {s.height:g} mm, {s.status}): "
                     f"{s.n_points} points")
        lines.append(f"  {'part':<14} {'l (mm)':>9} {'l0 (mm)':>8} {'m_min':>6} {'m_max':>6} "
                     f"{'m':>4} {'spacing (mm)':>12}")
        for name in s.part_names:
            star = name == s.defect_part
            l0 = f"{width:8.3g}" if star else f"{'-':>8}"
            lo = f"{b.m_min:6.1f}" if star else f"{'-':>6}"
            hi = f"{b.m_max:6.1f}" if star else f"{'-':>6}"
            lines.append(f"  {name + (' *' if star else ''):<14} {s.lengths[name]:9.3f} {l0} {lo} "
                         f"{hi} {s.counts[name]:4d} {s.spacing[name]:12.4f}")
        lines.append(f"  plan: {s.check.message}")
        if measured_counts is not None:
            ref = density_check(b.length, width, measured_counts[k], plan.degree,
                                part=s.defect_part)
            lines.append(f"  reference as measured: {ref.message}")
    return lines


def _check_width(sections, ids, defect_side: str, width: float) -> None:
    """Refuse, before planning, a width whose criterion asks for more points on one side than a
    whole section may have (the plan itself would take minutes)."""
    from bladerepair.cli.simulate import MAX_POINTS_PER_SECTION
    from bladerepair.density import point_bounds

    part = criterion_part(defect_side)
    for sid, section in zip(ids, sections, strict=True):
        length = section.part_length(part)
        if not 0 < width < length:
            return  # measurement_plan says what is wrong with it
        least = point_bounds(length, width).m_min_int
        if least > MAX_POINTS_PER_SECTION // 4:
            raise InputError(
                f"--defect-width {width:g} mm: the density criterion asks for at least {least} "
                f"points on the {part} side of section {sid} (more than "
                f"{MAX_POINTS_PER_SECTION // 4}); give the defect's width along the section in mm "
                "(typically 1 to 30)")


def _check_size(plan: MeasurementPlan, width: float) -> None:
    """Refuse a plan with an absurd point count: m_max = 2kl/l0 + 1 grows without bound as the
    defect width l0 shrinks (a width in µm, or a typo)."""
    from bladerepair.cli.simulate import MAX_POINTS_PER_SECTION

    worst = max(plan.sections, key=lambda s: s.n_points)
    if worst.n_points > MAX_POINTS_PER_SECTION:
        raise InputError(
            f"--defect-width {width:g} mm: the density criterion asks for {worst.check.m} points on "
            f"the {worst.defect_part} side of section {worst.section_id} ({worst.n_points} a "
            f"section, more than {MAX_POINTS_PER_SECTION}); give the defect's width along the "
            "section in mm (typically 1 to 30)")


def run(args) -> int:
    from bladerepair.io.measurement import write_measurements

    if args.preset is None and (args.sections is not None or args.heights is not None):
        raise InputError("--sections and --heights apply to --preset only; with --reference the "
                         "file's intact sections are planned")
    if args.preset is not None and (args.probe_radius is not None or args.stack_axis != "0,0,1"):
        raise InputError("--probe-radius and --stack-axis apply to --reference only")
    check_positive_length("--defect-width", args.defect_width)
    if not (math.isfinite(args.fraction) and 0 <= args.fraction <= 1):
        raise InputError(f"--fraction must be in [0, 1] (0 = m_min, 1 = m_max), got "
                         f"{args.fraction:g}")
    check_positive_length("--probe-radius", args.probe_radius)
    defective = parse_ids(args.defective) if args.defective is not None else []
    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise InputError(f"--out {out}: is a folder; give the plan file's name, e.g. plan.csv")
    if args.reference is not None:
        ref_path = Path(args.reference)
        if not ref_path.is_file():
            raise InputError(f"--reference {ref_path}: no such file")
        sections, ids, frame, source, notes, measured, left_out = _from_reference(args)
        protected = [ref_path]
    else:
        sections, ids, frame, source, notes, measured, left_out = _from_preset(args)
        protected = []
    clash = sorted(set(defective) & set(left_out))
    if clash:
        raise InputError(f"--defective: section {clash[0]} is defective in the reference file and "
                         "is left out of the plan (only its intact sections give a geometry)")
    _check_width(sections, ids, args.defect_side, args.defect_width)
    plan = measurement_plan(sections, args.defect_width, defect_side=args.defect_side,
                            fraction=args.fraction, section_ids=ids, defective=defective,
                            frame=frame)
    _check_size(plan, args.defect_width)

    part = plan.defect_part
    lo = min(s.check.bounds.m_min_int for s in plan.sections)
    hi = max(s.check.bounds.m_max_int for s in plan.sections)
    judged = "" if part == args.defect_side else f" (judged on the {part} side)"
    head = [
        "bladerepair plan: points to probe, by the point-density criterion of Lyu et al. (2017), "
        "section 4",
        *source,
        f"defect: {args.defect_side}{judged}, estimated width l0 = {args.defect_width:g} mm; "
        f"degree k = {plan.degree}; fraction {args.fraction:g} of the way from m_min to m_max",
        f"criterion on the {part} side: m_max / 2 <= m <= m_max = 2 k l / l0 + 1; windows "
        f"[{lo}, {hi}] over the sections",
        *(f"section {s.section_id}: l = {s.check.bounds.length:.4f} mm, m in "
          f"[{s.check.bounds.m_min_int}, {s.check.bounds.m_max_int}], m = {s.check.m}, spacing "
          f"{s.spacing[part]:.4f} mm" for s in plan.sections),
        f"other parts: the same spacing, at least {MIN_EDGE_POINTS} points on an edge arc and "
        f"{MIN_SIDE_POINTS} on a side",
        "x,y,z: surface points, counter-clockwise from the start of the leading edge; nx,ny,nz: "
        "approach vectors (outward unit normals)",
        *notes,
    ]
    ids_rows, points, normals, status = plan.rows()
    write_measurements(out, ids_rows, points, status=list(status), normals=normals, comments=head,
                       protected=protected)
    if not args.quiet:
        print("\n".join(head[1:len(source) + 3] + notes + _table(plan, measured)))
    print(f"wrote {out} ({len(plan.sections)} sections, {plan.n_points} points, "
          f"m in [{lo}, {hi}] on the {part} side)")
    return 0
