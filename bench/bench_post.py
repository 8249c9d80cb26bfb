"""Speed of the post-repair stages: loft, export, design, error map, figures, report (issue 6).

Two blades: the demo's (``bladerepair demo``: compressor, 12 sections, pressure-side defect on
4-9, l / l0 = 3.5, the paper's density, 1 µm noise) and a 40-section one (the same blade and
defect width, the defect across the 10 middle sections 16-25). For each, the measurement is
simulated and repaired once (``pipeline.run_repair``; the repair itself is not timed here), then
every stage below is timed ``--repeats`` times (default 3), each on fresh objects (a new
``BladeSurface`` from the same arrays, so that nothing cached by an earlier repeat is reused):

``loft``            ``surface.loft`` of the final sections
``step``, ``iges``, ``stl``   ``io.cad.write_step`` / ``write_iges`` / ``write_stl``, each alone
``export``          the three in a row on one surface, as ``pipeline.run_repair`` writes them
``design``          ``compare.load_design`` of the design CSV (2000 exact points a section, lofted)
``error_map``       ``compare.sample_deviation`` at about 1e5 samples (400 round x ~250 rows):
                    sample, project onto the design, repaired region; the design already loaded
``fig_error_map``, ``fig_overlay``   build and PNG-encode ``error_map.png`` / ``sections_overlay.png``
``report_repair``   ``report.write_report`` before a comparison (the repair's report.html: the
                    repaired-sections figure and the 3D view from the surface)
``report_compare``  ``report.write_report`` after it (figures read from the folder)
``compare``         ``compare.compare_dir`` from the design CSV, figures and report included

Then ``bladerepair demo`` end to end, ``--repeats`` times in a subprocess: its wall and CPU time
(child rusage) and the sum of its printed stage times (the demo without Python's start and the
package imports), with and without its line for the first imports of OpenCASCADE and matplotlib
(an older demo without that line pays them inside its export and compare stages). OpenCASCADE's
first import is also timed once in this process (``import_ocp``).

Median of the repeats, CPU (``time.process_time``) and wall (``time.perf_counter``). The machine
is shared (2 cores, other engineers' jobs): compare CPU times; the load average is recorded.
``OPENBLAS_NUM_THREADS=1`` as the CLI sets it. Writes ``bench/results/post.json`` (or ``--out``)
and prints a table. ``--label`` names the run; run it with ``PYTHONPATH`` at another source
tree to time that one (only public functions are called).

Run: ``.venv/bin/python bench/bench_post.py [--repeats 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

HERE = Path(__file__).parent
RESULTS = HERE / "results"


def _fresh(surface):
    """The same surface as a new object (nothing cached on it)."""
    from bladerepair.surface import BladeSurface

    return BladeSurface(surface.knots_u, surface.knots_v, surface.degree_u, surface.degree_v,
                        surface.control_points, surface.periodic_u, surface.joins_u)


def _timed(fn, repeats: int, setup=None) -> dict:
    cpu, wall = [], []
    value = None
    for _ in range(repeats):
        arg = setup() if setup is not None else None
        c0, w0 = time.process_time(), time.perf_counter()
        value = fn(arg) if setup is not None else fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return {"cpu_s": statistics.median(cpu), "wall_s": statistics.median(wall),
            "cpu_min_s": min(cpu), "wall_min_s": min(wall), "repeats": repeats, "_value": value}


def _case(n_sections: int):
    """Blade, section count, defect: the demo's, or 40 sections with the defect on the middle 10."""
    from bladerepair.cli.demo import demo_case
    from bladerepair.synth import Defect

    blade, n_demo, defect = demo_case("compressor")
    if n_sections == n_demo:
        return blade, n_demo, defect
    lo = n_sections // 2 - 4
    return blade, n_sections, Defect(defect.side, center=defect.center, width=defect.width,
                                     sections=(lo, lo + 9))


def bench_blade(name: str, n_sections: int, repeats: int, work: Path) -> dict:

    from bladerepair import compare as cmp
    from bladerepair.io import cad
    from bladerepair.pipeline import run_repair
    from bladerepair.report import figures as figs
    from bladerepair.report import write_report
    from bladerepair.report.outputs import Unrolling, read_outputs, repaired_region
    from bladerepair.surface import loft
    from bladerepair.synth import simulate_to_files

    blade, n, defect = _case(n_sections)
    out = work / name
    out.mkdir(parents=True)
    files = simulate_to_files(out / "measured.csv", blade=blade, n_sections=n, defect=defect,
                              points_per_part="density", seed=0)
    run = run_repair(files.measurement_path, out, report=False)
    result, surface = run.result, run.surface
    sections = [rep.section for rep in result.sections]
    stages: dict[str, dict] = {}
    stages["loft"] = _timed(lambda: loft(sections, result.frame), repeats)
    exp = work / f"{name}_export"
    exp.mkdir()
    for stage, writer, fname in (("step", cad.write_step, "s.step"), ("iges", cad.write_iges, "s.igs"),
                                 ("stl", cad.write_stl, "s.stl")):
        stages[stage] = _timed(lambda s, w=writer, f=fname: w(s, exp / f), repeats,
                               setup=lambda: _fresh(surface))

    def export(s):
        for writer, fname in ((cad.write_step, "s.step"), (cad.write_iges, "s.igs"),
                              (cad.write_stl, "s.stl")):
            writer(s, exp / fname)

    stages["export"] = _timed(export, repeats, setup=lambda: _fresh(surface))
    outputs = read_outputs(out, surface=surface, need_summary=True)
    timed = _timed(lambda: cmp.load_design(files.design_path, outputs.frame), repeats)
    design = timed.pop("_value")
    stages["design"] = timed
    unrolling = Unrolling.of(outputs)
    region = repaired_region(outputs, unrolling)

    def error_map(d):
        return cmp.sample_deviation(outputs, d, region=region, unrolling=unrolling)

    timed = _timed(error_map, repeats, setup=lambda: cmp.DesignSurface(
        _fresh(design.surface), design.kind, design.path, design.fit, design.n_sections,
        design.heights))
    dev = timed.pop("_value")
    timed["n_points"] = int(dev.signed.size)
    timed["n_fallback"] = int(dev.n_fallback)
    stages["error_map"] = timed
    stages["fig_error_map"] = _timed(
        lambda: figs.png_bytes(figs.error_map_figure(dev, region, outputs)), repeats)
    stages["fig_overlay"] = _timed(
        lambda: figs.png_bytes(figs.sections_overlay_figure(dev, region, outputs)), repeats)
    before = work / f"{name}_report"
    shutil.copytree(out, before)
    stages["report_repair"] = _timed(lambda: write_report(before, surface=surface), repeats)
    comparison = cmp.compare_dir(out, files.design_path, surface=surface)
    stages["report_compare"] = _timed(lambda: write_report(out, surface=surface), repeats)
    stages["compare"] = _timed(lambda s: cmp.compare_dir(out, files.design_path, surface=s),
                               repeats, setup=lambda: _fresh(surface))
    for st in stages.values():
        st.pop("_value", None)
    doc = comparison.document
    return {"sections": n, "defect_sections": list(defect.sections),
            "surface_poles": list(surface.control_points.shape[:2]),
            "design_poles": list(design.surface.control_points.shape[:2]),
            "repair_timings_s": {k: round(v, 4) for k, v in run.timings.items()},
            "error": {"repaired_max": doc["repaired"]["max"], "all_max": doc["all"]["max"],
                      "n_points": doc["all"]["n_points"], "n_fallback": doc["n_fallback"]},
            "stages": stages, "files_kb": {p.name: round(p.stat().st_size / 1024, 1)
                                           for p in sorted(out.iterdir()) if p.is_file()}}


def bench_demo(repeats: int, work: Path) -> dict:
    exe = Path(sys.executable).with_name("bladerepair")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bladerepair.cli.main"]
    walls, cpus, totals, bare = [], [], [], []
    for i in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        proc = subprocess.run([*cmd, "demo", "--out", str(work / f"demo{i}")], capture_output=True,
                              text=True, env=dict(os.environ), check=True)
        walls.append(time.perf_counter() - w0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        table = proc.stdout[proc.stdout.rindex("seconds\n"):]  # after the stage table's header
        stage_lines = re.findall(r"^(\S.*?)\s+([0-9.]+)$", table, re.M)
        stage_times = {k.strip(): float(v) for k, v in stage_lines}
        totals.append(stage_times.pop("total", None) or sum(
            v for k, v in stage_times.items() if k in ("simulate", "imports (OCC, matplotlib)",
                                                       "repair (all stages)", "compare")))
        bare.append(totals[-1] - stage_times.get("imports (OCC, matplotlib)", 0.0))
        last = stage_times
    return {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus),
            "stages_total_s": statistics.median(totals),
            "stages_total_without_imports_line_s": statistics.median(bare), "repeats": repeats,
            "last_stage_times_s": last}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="the demo blade only, no demo runs")
    ap.add_argument("--label", default="current")
    ap.add_argument("--out", type=Path, default=RESULTS / "post.json")
    args = ap.parse_args()

    import numpy as np  # noqa: F401  (imported before the timers)

    import bladerepair

    work = Path(tempfile.mkdtemp(prefix="bench_post_"))
    try:
        t0 = time.process_time()
        w0 = time.perf_counter()
        from bladerepair.io.cad import _occ

        _occ()
        import_ocp = {"cpu_s": time.process_time() - t0, "wall_s": time.perf_counter() - w0}
        blades = {"demo_12": bench_blade("demo_12", 12, args.repeats, work)}
        if not args.quick:
            blades["blade_40"] = bench_blade("blade_40", 40, args.repeats, work)
        demo = None if args.quick else bench_demo(args.repeats, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    doc = {"label": args.label, "source": str(Path(bladerepair.__file__).parent),
           "machine": {"cpus": os.cpu_count(), "load_average_end": os.getloadavg(),
                       "python": platform.python_version(),
                       "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")},
           "import_ocp": import_ocp, "blades": blades, "demo": demo}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")

    print(f"post-repair stages ({args.label}), median of {args.repeats}, seconds (CPU / wall)")
    names = list(blades)
    print(f"{'stage':<16}" + "".join(f"{n:>22}" for n in names))
    for stage in blades[names[0]]["stages"]:
        row = f"{stage:<16}"
        for n in names:
            st = blades[n]["stages"].get(stage)
            row += f"{st['cpu_s']:>11.3f} /{st['wall_s']:>8.3f}" if st else f"{'':>22}"
        print(row)
    for n in names:
        em = blades[n]["stages"]["error_map"]
        print(f"{n}: error map at {em['n_points']} points: {em['cpu_s']:.3f} s CPU, "
              f"{em['wall_s']:.3f} s wall ({em['n_fallback']} points by the generic method)")
    print(f"OpenCASCADE first import: {import_ocp['cpu_s']:.3f} s CPU / {import_ocp['wall_s']:.3f} s wall")
    if demo:
        print(f"bladerepair demo: {demo['stages_total_s']:.2f} s (its printed stages, without "
              f"Python's start and the package imports; "
              f"{demo['stages_total_without_imports_line_s']:.2f} s without its OCC/matplotlib "
              f"import line); process {demo['wall_s']:.2f} s wall, {demo['cpu_s']:.2f} s CPU")
    print(f"load average at the end: {doc['machine']['load_average_end']}; written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
