"""``bladerepair demo``: the main job on an embedded synthetic blade (contract section 4).

Simulates a CMM measurement of a twisted compressor blade with a surface defect across six sections,
repairs it, lofts and exports the surface, compares it with the known design and prints a summary.
"""

from __future__ import annotations

import time
from pathlib import Path

#: The paper's reported accuracy (largest error in the repaired region, mm; Lyu et al. 2017, sec. 7).
PAPER_MAX_ERROR = 0.025


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="simulate, repair and compare an embedded synthetic blade",
        description="Run the whole job on an embedded default: a synthetic twisted blade with a "
        "surface defect across several sections, measured by a simulated CMM (1 µm noise), repaired, "
        "lofted, exported and compared with its exact design. Writes measured.csv, "
        "measured_design.csv and every repair and compare output into DIR, and prints a summary.",
    )
    p.add_argument("--out", default="out/demo", metavar="DIR", help="output folder (default out/demo)")
    p.add_argument("--preset", default="compressor", choices=("compressor", "turbine", "fan"),
                   help="synthetic blade (default compressor)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the simulated CMM (default 0)")
    p.set_defaults(run=run)


def demo_case(preset: str):
    """The embedded default: blade, section count, and the defect (about l/l0 = 3.5, paper sec. 7)."""
    from bladerepair.synth import Defect
    from bladerepair.synth import preset as make_blade

    blade = make_blade(preset)
    n_sections = 12
    heights = blade.heights(n_sections)
    side = "pressure"
    # l0 from the side length at mid-span so that l / l0 is the paper's 3.5.
    mid = blade.section(float(heights[n_sections // 2]))
    width = mid.part_length(side) / 3.5
    defect = Defect(side, center=0.5, width=width, sections=(4, 9))
    return blade, n_sections, defect


def run(args) -> int:
    from bladerepair.cli.options import print_warnings, warnings_printed
    from bladerepair.compare import compare_dir
    from bladerepair.pipeline import run_repair
    from bladerepair.synth import simulate_to_files

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stage: dict[str, float] = {}
    t0 = time.perf_counter()
    blade, n_sections, defect = demo_case(args.preset)
    files = simulate_to_files(out / "measured.csv", blade=blade, n_sections=n_sections,
                              defect=defect, points_per_part="density", seed=args.seed)
    stage["simulate"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # The first imports of OpenCASCADE and matplotlib (about 1.5 s together here) on their own
    # line, not in the times of the export and the first figure.
    try:
        from bladerepair.io.cad import _occ

        _occ()
    except ImportError:
        pass
    import bladerepair.report.figures  # noqa: F401

    stage["imports (OCC, matplotlib)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # No report.html from the repair: compare writes it, with the error map, right after.
    with warnings_printed("demo"):
        run = run_repair(files.measurement_path, out, quiet=False, report=False)
    print_warnings("demo", run.notes)
    stage["repair (all stages)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    comparison = compare_dir(out, files.design_path, surface=run.surface)
    stage["compare"] = time.perf_counter() - t0
    parts = comparison.timings
    for name in ("design", "project", "error_map", "overlay", "report"):
        if name in parts:
            stage[f"  compare: {name}"] = parts[name]

    doc = comparison.document
    rep, whole = doc["repaired"], doc["all"]
    print(f"bladerepair demo: {args.preset} blade, {n_sections} sections, defect on the "
          f"{defect.side} side of sections 4-9, l0 = {defect.width:.2f} mm, 1 µm CMM noise")
    print(f"outputs in {out}/ (report.html, error_map.png, surface.step, ...)\n")
    print(f"{'normal deviation from the design (mm)':<40}{'max':>10}{'mean':>10}{'rms':>10}")
    for name, s in (("repaired region", rep), ("whole surface", whole)):
        print(f"{name:<40}{s['max']:>10.4f}{s['mean']:>10.4f}{s['rms']:>10.4f}")
    verdict = "below" if rep["max"] < PAPER_MAX_ERROR else "ABOVE"
    print(f"\nlargest error in the repaired region: {rep['max'] * 1000:.1f} µm, {verdict} the "
          f"{PAPER_MAX_ERROR * 1000:.0f} µm reported by the paper (Lyu et al. 2017)\n")
    print(f"{'stage':<28}{'seconds':>10}")
    for name, sec in {**run.timings, **stage}.items():
        print(f"{name:<28}{sec:>10.3f}")
    total = sum(sec for name, sec in stage.items() if not name.startswith(" "))
    print(f"{'total':<28}{total:>10.3f}")
    return 0
