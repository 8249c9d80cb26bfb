"""Speed per stage, scaling, memory, and the speed targets (issue 6, item 3).

The realistic blade: the compressor preset, 40 sections, a pressure-side defect across the 10 in
the middle (16-25), l / l0 = 3.5, the paper's density (m = 21 on the pressure side; every part at
that spacing), 1 µm noise. Stages, each timed around the public functions:

``read``          ``io.measurement.read_measurements``
``order``         ordering round the section + gaps (``repair_blade``'s own ``timings["order"]``)
``interpolate``   ``section.fit_section`` of the intact sections (order of the parts, split, fit)
``features``      ``features.section_features`` / ``point_features`` called by the driver
``register``      ``registration.register`` (coarse + precise)
``deform``        ``deformation.deform`` + knot insertion (``crowded_knots``, ``insert_knots``)
``prior``         the height prior and the gap fill (``_band_prior``, ``_loft_fill``)
``repair_rest``   the rest of ``repair_blade`` (density check, gap intervals, uncertainty)
``write``         sections.csv, sections.json, points.csv (``pipeline``'s writers)
``loft``          ``surface.loft``
``step``, ``iges``, ``stl``   ``io.cad.write_step`` / ``write_iges`` / ``write_stl``
``design_load``   ``compare.load_design`` of the design CSV (dense exact sections, lofted)
``error_map``     ``compare.compare_dir`` without figures, the design already loaded (sample +
                  project + region at ~1e5 samples); on the realistic blade also ``compare``
                  (the whole ``compare_dir`` from the design CSV) and ``compare_with_figures``
                  (the error map and overlay PNGs included), once each.

``repair_blade`` reports only ``order``, ``interpolate``, ``register+deform`` and ``density``, so
the bench wraps the driver's module-level names (``bladerepair.repair.register`` etc.) with timers
(the outermost wrapped call owns the time; nothing is counted twice). This is a bench-side
workaround: the API has no finer timings.

Each configuration runs in its own subprocess (``--worker``) so that ``ru_maxrss`` is that
configuration's: a timing pass repeated ``--repeats`` times (median and min of wall time,
median of ``time.process_time``), then one pass under ``tracemalloc`` (peak of Python allocations
per stage, numpy's buffers included) with ``ru_maxrss`` read after every stage. Scaling: the
number of sections (10, 20, 40, 80; a quarter of them defective, centred) at the paper's density,
and the points per section (0.5x, 1x, 2x, 4x the paper's count on every part) at 40 sections;
a log-log slope (exponent) per stage. Targets (reported, not asserted): the repair read ->
sections.json (``pipeline.run_repair(surface=False, report=False)``) < 0.5 s, in the worker after
a pass and in a fresh process (``fresh_process_repair``: every cache empty, as in the command);
``bladerepair demo``
< 10 s without the first import; the error map at 1e5 points < 1 s; no stage superlinear in the
number of sections. And the repair with OpenBLAS left to its default threads (the Python API does
not set ``OPENBLAS_NUM_THREADS``; the CLI does).

The machine is shared (2 cores, other jobs running): wall times are noisy; CPU times and the load
average are recorded beside them. Writes ``bench/results/speed.json``. ``--quick``: 10 and 20
sections, 1x and 2x points, one repeat, no demo repeats; into results/quick/.
Run: ``.venv/bin/python bench/bench_speed.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

HERE = Path(__file__).parent
RESULTS = HERE / "results"
PAPER_M_FACTOR = 1.15  # m = 1.15 m_min = 21 at l / l0 = 3.5, the paper's count
TARGETS = {"repair_to_sections_json_s": 0.5, "demo_without_import_s": 10.0,
           "error_map_1e5_s": 1.0, "max_section_exponent": 1.0}
REPAIR_STAGES = ("order", "interpolate", "features", "register", "deform", "prior", "repair_rest")


# --- the worker: one configuration in this process ---------------------------------------------


class _Timers:
    """Wrap module attributes with timers; the outermost wrapped call owns the elapsed time."""

    def __init__(self):
        self.total: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self.depth = 0
        self.saved = []

    def wrap(self, module, name: str, stage: str) -> bool:
        original = getattr(module, name, None)
        if original is None:  # the driver changed: that name is not used any more
            return False

        def timed(*args, **kwargs):
            if self.depth:
                return original(*args, **kwargs)
            self.depth += 1
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.total[stage] = self.total.get(stage, 0.0) + time.perf_counter() - t0
                self.cpu[stage] = self.cpu.get(stage, 0.0) + time.process_time() - c0
                self.depth -= 1

        self.saved.append((module, name, original))
        setattr(module, name, timed)
        return True

    def restore(self):
        for module, name, original in reversed(self.saved):
            setattr(module, name, original)


_WRAPPED: list = []


def _timed_repair(measurement):
    import bladerepair.repair as rp

    timers = _Timers()
    wrapped = []
    for name, stage in (("fit_section", "interpolate"), ("section_features", "features"),
                        ("point_features", "features"), ("_point_features", "features"),
                        ("_section_features", "features"), ("sections_features", "features"),
                        ("_fit_ordered", "interpolate"), ("_fit_ordered_sections", "interpolate"),
                        ("register", "register"),
                        ("deform", "deform"), ("crowded_knots", "deform"),
                        ("insert_knots", "deform"), ("_band_prior", "prior"),
                        ("_loft_fill", "prior")):
        if timers.wrap(rp, name, stage):
            wrapped.append(name)
    _WRAPPED[:] = wrapped
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        result = rp.repair_blade(measurement)
        total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        timers.restore()
    inner = [s for s in REPAIR_STAGES if s not in ("order", "repair_rest")]
    stages = {s: timers.total.get(s, 0.0) for s in inner}
    cpu = {s: timers.cpu.get(s, 0.0) for s in inner}
    stages["order"] = result.timings["order"]
    stages["repair_rest"] = total - sum(stages.values())
    cpu["repair_rest"] = total_cpu - sum(cpu.values())  # includes order (no CPU time for it)
    return result, stages, cpu


def _case(n_sections: int, factor: float):
    sys.path.insert(0, str(HERE))
    from bench_sweeps import Case, band_of  # noqa: F401

    n_def = max(1, n_sections // 4)
    return Case(preset="compressor", n_sections=n_sections, n_defective=n_def,
                m_factor=PAPER_M_FACTOR * factor)


def _n_u_for(n_points: int, n_sections: int, n_rows: int = 250) -> int:
    """n_u such that compare's grid (rows: every section height and >= 8 per interval, see
    ``compare._row_heights``) has about ``n_points`` samples."""
    import math

    n_sub = max(8, math.ceil((n_rows - 1) / max(n_sections - 1, 1)))
    rows = (n_sections - 1) * n_sub + 1
    return max(16, round(n_points / rows))


def _prepare(case, work: Path) -> dict:
    """Simulate the measurement and write the design (dense exact sections, as ``bladerepair
    simulate`` writes them); the simulation is timed once."""
    sys.path.insert(0, str(HERE))
    import numpy as np

    from bench_sweeps import simulate
    from bladerepair.io.measurement import write_design_sections
    from bladerepair.synth import preset
    from bladerepair.synth.cmm import design_points

    work.mkdir(parents=True, exist_ok=True)
    t0, c0 = time.perf_counter(), time.process_time()
    simulate(case, work / "measured.csv")
    timing = {"simulate": time.perf_counter() - t0, "simulate_cpu": time.process_time() - c0}
    blade = preset(case.preset)
    heights = blade.heights(case.n_sections)
    ids, pts = design_points(blade.sections(heights), np.arange(1, len(heights) + 1), 2000)
    write_design_sections(work / "design.csv", ids, pts)
    return timing


def one_pass(case, work: Path, out: Path, *, memory: bool, extras: bool, first: bool) -> dict:
    """Every stage once; wall and CPU seconds (tracemalloc peak with ``memory``) and ru_maxrss
    after each stage. ``extras``: also the pipeline target ``run_repair(surface=False,
    report=False)`` and, in the ``first`` pass only, the whole compare (design CSV included) and
    the compare with figures."""
    from bladerepair import section as section_module
    from bladerepair.compare import compare_dir, load_design
    from bladerepair.io.cad import write_iges, write_step, write_stl

    section_module._ORDER_CACHE.clear()  # every pass orders its sections, as a fresh run does
    from bladerepair.io.measurement import read_measurements
    from bladerepair.io.sections import sections_document, write_json, write_sections_csv
    from bladerepair.pipeline import run_repair, write_measured_points
    from bladerepair.surface import loft

    wall, cpu, peak, rss = {}, {}, {}, {}
    state = {}

    def stage(name, fn):
        if memory:
            tracemalloc.reset_peak()
        t0, c0 = time.perf_counter(), time.process_time()
        value = fn()
        wall[name], cpu[name] = time.perf_counter() - t0, time.process_time() - c0
        if memory:
            peak[name] = tracemalloc.get_traced_memory()[1]
        rss[name] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        return value

    out.mkdir(parents=True, exist_ok=True)
    path = work / "measured.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = stage("read", lambda: read_measurements(path))
    result, rstages, rcpu = stage("repair_blade", lambda: _timed_repair(m))
    wall.update(rstages)
    cpu.update(rcpu)

    def write():
        write_sections_csv(out / "sections.csv", result, samples=400)
        write_json(out / "sections.json", sections_document(result))
        write_measured_points(out / "points.csv", result)

    stage("write", write)
    surf = stage("loft", lambda: loft([r.section for r in result.sections], result.frame))
    stage("step", lambda: write_step(surf, out / "surface.step"))
    stage("iges", lambda: write_iges(surf, out / "surface.igs"))
    stage("stl", lambda: write_stl(surf, out / "surface.stl"))
    n_u = _n_u_for(100_000, case.n_sections)
    design = stage("design_load", lambda: load_design(work / "design.csv", result.frame))
    em = stage("error_map", lambda: compare_dir(out, design, surface=surf, n_u=n_u,
                                                figures=False, report=False))
    state["n_map_points"] = int(em.deviation.signed.size)
    state["error_map_inner"] = dict(em.timings)
    if extras and first:
        cmp = stage("compare", lambda: compare_dir(out, work / "design.csv", surface=surf,
                                                   n_u=n_u, figures=False, report=False))
        state["compare_inner"] = dict(cmp.timings)
        full = stage("compare_with_figures", lambda: compare_dir(
            out, design, surface=surf, n_u=n_u, figures=True, report=False))
        state["figure_inner"] = {k: full.timings.get(k) for k in ("error_map", "overlay")}
    if extras:
        run = stage("run_repair_no_export", lambda: run_repair(
            path, work / "target", surface=False, report=False))
        state["run_repair_timings"] = dict(run.timings)
    res = {"wall": wall, "cpu": cpu, "maxrss_after": rss, "state": state,
           "n_points": int(sum(len(p) for p in m.points)), "n_sections": int(m.n_sections),
           "n_defective": int(sum(s == "defective" for s in m.status)),
           "points_per_section": float(sum(len(p) for p in m.points) / m.n_sections),
           "loft_n_u": int(surf.control_points.shape[0])}
    if memory:
        res["tracemalloc_peak"] = peak
    return res


def worker(spec: dict) -> dict:
    case = _case(spec["n_sections"], spec["factor"])
    extras = bool(spec.get("extras"))
    passes = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        prep = _prepare(case, work)
        for r in range(spec["repeats"]):
            passes.append(one_pass(case, work, work / f"out{r}", memory=False, extras=extras,
                                   first=r == 0))
        mem = None
        if spec.get("tracemalloc"):
            tracemalloc.start()
            mem = one_pass(case, work, work / "mem", memory=True, extras=False, first=False)
            tracemalloc.stop()
    keys = passes[0]["wall"].keys()

    def every(kind, k):
        return [p[kind][k] for p in passes if k in p[kind]]

    out = {k: passes[0][k] for k in ("n_points", "n_sections", "n_defective",
                                      "points_per_section", "loft_n_u")}
    out.update(spec=spec, prepare=prep,
               wall_median={k: statistics.median(every("wall", k)) for k in keys},
               wall_min={k: min(every("wall", k)) for k in keys},
               cpu_median={k: statistics.median(every("cpu", k)) for k in passes[0]["cpu"]},
               wall_all={k: every("wall", k) for k in keys},
               tracemalloc_peak_bytes=None if mem is None else mem["tracemalloc_peak"],
               maxrss_after_stage_bytes=passes[0]["maxrss_after"],
               maxrss_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
               state=passes[0]["state"], wrapped_driver_names=list(_WRAPPED))
    return out


# --- the orchestrator -----------------------------------------------------------------------------


def run_worker(spec: dict, env=None, timeout=1200) -> dict:
    with tempfile.NamedTemporaryFile("r", suffix=".json", delete=False) as fh:
        result_path = fh.name
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec),
           "--result", result_path]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    try:
        if proc.returncode != 0:
            return {"spec": spec, "error": proc.stderr[-2000:]}
        out = json.loads(Path(result_path).read_text())
    finally:
        Path(result_path).unlink(missing_ok=True)
    out["subprocess_seconds"] = time.perf_counter() - t0
    return out


_DEMO = r"""
import json, sys, time, tempfile
t0 = time.perf_counter(); c0 = time.process_time()
import bladerepair.cli.main as cli
import bladerepair.compare, bladerepair.pipeline, bladerepair.synth, bladerepair.io.cad
import bladerepair.report, bladerepair.report.figures, matplotlib.pyplot
import OCP.STEPControl, OCP.IGESControl, OCP.Geom
t1 = time.perf_counter(); c1 = time.process_time()
import io, contextlib
buf = io.StringIO()
with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(buf):
    rc = cli.main(["demo", "--out", tmp])
t2 = time.perf_counter(); c2 = time.process_time()
print(json.dumps({"import_s": t1 - t0, "import_cpu_s": c1 - c0, "run_s": t2 - t1,
                  "run_cpu_s": c2 - c1, "rc": rc, "stdout": buf.getvalue()}))
"""

_IMPORT = r"""
import json, time
t0 = time.perf_counter()
import bladerepair.cli.main
t1 = time.perf_counter()
import bladerepair.compare, bladerepair.pipeline, bladerepair.synth, bladerepair.io.cad
import bladerepair.report, bladerepair.report.figures, matplotlib.pyplot
import OCP.STEPControl, OCP.IGESControl, OCP.Geom
t2 = time.perf_counter()
print(json.dumps({"import_cli_s": t1 - t0, "import_all_s": t2 - t0}))
"""


def demo_times(repeats: int, from_outside: bool = True) -> dict:
    """``bladerepair demo``: (a) inside a subprocess, the imports the demo needs (CLI, compare,
    pipeline, report, matplotlib, OCP) timed apart from the run; (b) the console script from
    outside, wall, minus the same imports timed in a bare ``python -c`` (the CLI imports the
    heavy modules lazily, so the CLI import alone is not the first import)."""
    env = dict(os.environ)
    inside, outside, imports = [], [], []
    exe = Path(sys.executable).parent / "bladerepair"
    for _ in range(repeats):
        p = subprocess.run([sys.executable, "-c", _DEMO], capture_output=True, text=True, env=env)
        if p.returncode == 0:
            inside.append(json.loads(p.stdout.strip().splitlines()[-1]))
        else:
            inside.append({"error": p.stderr[-1500:]})
        if not from_outside:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            q = subprocess.run([str(exe), "demo", "--out", tmp], capture_output=True, text=True,
                               env=env)
            outside.append({"wall_s": time.perf_counter() - t0, "rc": q.returncode,
                            "stdout_tail": q.stdout[-1500:]})
        r = subprocess.run([sys.executable, "-c", _IMPORT], capture_output=True, text=True, env=env)
        imports.append(json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0
                       else {"error": r.stderr[-500:]})
    ok = [d for d in inside if "run_s" in d]
    out = {"inside": [{k: v for k, v in d.items() if k != "stdout"} for d in inside],
           "outside": outside, "imports": imports,
           "demo_stdout": ok[0]["stdout"] if ok else None}
    if ok:
        out["run_s_median"] = statistics.median(d["run_s"] for d in ok)
        out["run_cpu_s_median"] = statistics.median(d["run_cpu_s"] for d in ok)
        out["import_s_median"] = statistics.median(d["import_s"] for d in ok)
    good = [d["wall_s"] for d in outside if d["rc"] == 0]
    all_imports = [d["import_all_s"] for d in imports if "import_all_s" in d]
    if good and all_imports:
        out["outside_wall_s_median"] = statistics.median(good)
        out["import_all_s_median"] = statistics.median(all_imports)
        out["outside_minus_import_s"] = statistics.median(good) - statistics.median(all_imports)
    return out


_BLAS = r"""
import json, os, sys, time, warnings
sys.path.insert(0, %r)
from pathlib import Path
import tempfile
from bench_sweeps import Case, read_case
from bladerepair.repair import repair_blade
with tempfile.TemporaryDirectory() as tmp:
    blade, defect, heights, info, m = read_case(Case(), Path(tmp))
t0 = time.perf_counter(); c0 = time.process_time()
repair_blade(m)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                  "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")}))
"""


_FRESH = r"""
import json, sys, time
from pathlib import Path
import bladerepair.checks, bladerepair.io.sections, bladerepair.outliers  # noqa: F401 (imports apart)
from bladerepair.pipeline import run_repair
t0, c0 = time.perf_counter(), time.process_time()
run = run_repair(Path(sys.argv[1]), Path(sys.argv[2]), surface=False, report=False)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                  "stages": run.timings}))
"""


def fresh_process_repair(repeats: int, n_sections: int) -> dict:
    """``bladerepair repair --no-surface`` as a user runs it: one ``run_repair(surface=False,
    report=False)`` in a fresh process (the imports done and timed apart), so that every cache
    (orderings, knot tables, curve seeds) starts empty, as in the command; the same measurement
    file ``repeats`` times. The worker's ``run_repair_no_export`` stage instead follows a whole
    pass in the same process."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        _prepare(_case(n_sections, 1.0), work)
        for _ in range(repeats):
            p = subprocess.run([sys.executable, "-c", _FRESH, str(work / "measured.csv"),
                                str(work / "out")], capture_output=True, text=True)
            runs.append(json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0
                        else {"error": p.stderr[-1000:]})
    ok = [r for r in runs if "cpu_s" in r]
    summary = {k: (min(r[k] for r in ok), statistics.median(r[k] for r in ok))
               for k in ("wall_s", "cpu_s")} if ok else {}
    return {"runs": runs, **{f"{k}_min": v[0] for k, v in summary.items()},
            **{f"{k}_median": v[1] for k, v in summary.items()}}


def blas_threads(repeats: int = 3) -> dict:
    """The paper's 12-section repair through the Python API, OpenBLAS threads left to their
    default (all cores) vs 1, alternating, ``repeats`` each; medians."""
    runs = {"default": [], "1": []}
    for _ in range(repeats):
        for label in runs:
            env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
            if label == "1":
                env["OPENBLAS_NUM_THREADS"] = "1"
            p = subprocess.run([sys.executable, "-c", _BLAS % str(HERE)], capture_output=True,
                               text=True, env=env)
            runs[label].append(json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0
                               else {"error": p.stderr[-1000:]})
    out = {}
    for label, rs in runs.items():
        ok = [r for r in rs if "wall_s" in r]
        out[label] = {"runs": rs, **({"wall_s": statistics.median(r["wall_s"] for r in ok),
                                     "cpu_s": statistics.median(r["cpu_s"] for r in ok)}
                                    if ok else {})}
    return out


def _sweeps():
    """bench_sweeps, whose code_state and write_results every bench shares (imported on use)."""
    sys.path.insert(0, str(HERE))
    import bench_sweeps

    return bench_sweeps


def slope(x, y) -> float | None:
    import numpy as np

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (y > 0) & np.isfinite(y)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


SCALED = ("read", *REPAIR_STAGES, "repair_blade", "write", "loft", "step", "iges", "stl",
          "design_load", "error_map")


def _f(x, fmt=".3f"):
    return "     nan" if x is None else format(x, fmt)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        Path(args.result).write_text(json.dumps(worker(json.loads(args.worker))))
        return 0

    repeats = args.repeats or (1 if args.quick else 3)
    sections = (6, 10) if args.quick else (10, 20, 40, 80)
    factors = (1.0, 2.0) if args.quick else (0.5, 1.0, 2.0, 4.0)
    head_sections = 6 if args.quick else 40      # the realistic blade (targets, memory)
    points_sections = 6 if args.quick else 20    # the points-per-section scaling
    out_dir = RESULTS / "quick" if args.quick else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    doc = {"units": "s, bytes", "quick": args.quick, "repeats": repeats,
           "machine": platform.platform(), "python": platform.python_version(),
           "cpu_count": os.cpu_count(), "load_average_start": list(os.getloadavg()),
           "note": "shared 2-core machine with other jobs running: wall times are noisy (median "
                   "of repeats; min and CPU process_time recorded beside); maxrss is per "
                   "configuration subprocess (ru_maxrss after each stage of the first pass); "
                   "tracemalloc per stage on the realistic blade only (it slows a pass ~3x)",
           "realistic_blade": {"preset": "compressor", "n_sections": head_sections,
                               "n_defective": head_sections // 4, "m_factor": PAPER_M_FACTOR},
           "points_scaling_sections": points_sections,
           "targets": TARGETS, "configs": [], "code_start": _sweeps().code_state()}

    specs = [{"n_sections": n, "factor": 1.0, "repeats": repeats,
              "extras": n == head_sections, "tracemalloc": n == head_sections} for n in sections]
    specs += [{"n_sections": points_sections, "factor": f, "repeats": repeats}
              for f in factors if f != 1.0 or points_sections not in sections]
    for spec in specs:
        t0 = time.perf_counter()
        r = run_worker(spec)
        doc["configs"].append(r)
        if "error" in r:
            print(f"config {spec}: failed\n{r['error']}", flush=True)
        else:
            w, c = r["wall_median"], r["cpu_median"]
            print(f"config {spec['n_sections']:>3} sections x{spec['factor']:<4g}"
                  f"({r['points_per_section']:.0f} points/section): repair_blade "
                  f"{w['repair_blade']:.2f} s ({c['repair_blade']:.2f} CPU), peak RSS "
                  f"{r['maxrss_bytes'] / 2**20:.0f} MiB  [{time.perf_counter() - t0:.0f} s]",
                  flush=True)

    ok = [c for c in doc["configs"] if "error" not in c]
    by_sections = sorted((c for c in ok if c["spec"]["factor"] == 1.0
                          and c["spec"]["n_sections"] in sections),
                         key=lambda c: c["spec"]["n_sections"])
    by_points = sorted((c for c in ok if c["spec"]["n_sections"] == points_sections),
                       key=lambda c: c["spec"]["factor"])

    def exps(rows, x, key):
        return {s: slope([c[x] for c in rows], [c[key].get(s, 0.0) for c in rows]) for s in SCALED}

    doc["exponents"] = {
        "vs_sections": exps(by_sections, "n_sections", "wall_median"),
        "vs_sections_cpu": exps(by_sections, "n_sections", "cpu_median"),
        "vs_points_per_section": exps(by_points, "points_per_section", "wall_median"),
        "vs_points_per_section_cpu": exps(by_points, "points_per_section", "cpu_median"),
    }
    e = doc["exponents"]
    head = next((c for c in by_sections if c["spec"]["n_sections"] == head_sections), None)
    print(f"\nper stage, {head_sections} sections ({head_sections // 4} defective), paper density: median wall "
          "and CPU (s), tracemalloc peak (MiB); log-log exponent vs sections and vs points per "
          f"section (at {points_sections} sections), wall / CPU")
    print(f"{'stage':<14}{'wall':>8}{'cpu':>8}{'peak':>8}{'expS':>7}{'expS c':>7}{'expm':>7}"
          f"{'expm c':>7}")
    for s in SCALED:
        if head is None:
            break
        pk = (head["tracemalloc_peak_bytes"] or {}).get(s)
        print(f"{s:<14}{head['wall_median'][s]:>8.3f}{_f(head['cpu_median'].get(s)):>8}"
              f"{_f(None if pk is None else pk / 2**20, '.1f'):>8}"
              + "".join(f"{_f(e[k][s], '.2f'):>7}" for k in ("vs_sections", "vs_sections_cpu",
                                                             "vs_points_per_section",
                                                             "vs_points_per_section_cpu")))
    print(f"\n{'config':<16}{'pts/sec':>8}" + "".join(f"{s:>9}" for s in (
        "read", "repair", "write", "loft", "export", "design", "map", "RSS MiB")))
    for c in ok:
        w = c["wall_median"]
        print(f"{str(c['n_sections']) + ' sec x' + format(c['spec']['factor'], 'g'):<16}"
              f"{c['points_per_section']:>8.0f}{w['read']:>9.3f}{w['repair_blade']:>9.2f}"
              f"{w['write']:>9.2f}{w['loft']:>9.2f}{w['step'] + w['iges'] + w['stl']:>9.2f}"
              f"{w['design_load']:>9.2f}{w['error_map']:>9.2f}{c['maxrss_bytes'] / 2**20:>9.0f}")

    print("\nOpenBLAS threads (12-section repair via the Python API, median of 3):", flush=True)
    doc["blas_threads"] = None if args.quick else blas_threads()
    for k, v in (doc["blas_threads"] or {}).items():
        print(f"  OPENBLAS_NUM_THREADS={k}: " + (f"{v['wall_s']:.2f} s wall, {v['cpu_s']:.2f} s "
                                                "CPU" if "wall_s" in v else "failed"))
    print(f"run_repair (no surface) in a fresh process, {head_sections} sections ...", flush=True)
    doc["fresh_process_repair"] = fresh_process_repair(3 if args.quick else 9, head_sections)
    print("demo ...", flush=True)
    doc["demo"] = demo_times(1, from_outside=False) if args.quick else demo_times(repeats)

    t = {}
    if head is not None:
        w, c = head["wall_median"], head["cpu_median"]
        t["repair_to_sections_json_s"] = w["run_repair_no_export"]
        t["repair_to_sections_json_cpu_s"] = c["run_repair_no_export"]
        t["read_repair_write_sum_s"] = w["read"] + w["repair_blade"] + w["write"]
        t["error_map_1e5_s"] = w["error_map"]
        t["error_map_1e5_cpu_s"] = c["error_map"]
        t["error_map_points"] = head["state"]["n_map_points"]
        t["compare_whole_s"] = w["compare"]
        t["compare_with_figures_s"] = w["compare_with_figures"]
        t["tracemalloc_peak_max_mib"] = max(head["tracemalloc_peak_bytes"].values()) / 2**20
        t["maxrss_mib"] = head["maxrss_bytes"] / 2**20
    fresh = doc["fresh_process_repair"]
    t["repair_fresh_process_cpu_s_min"] = fresh.get("cpu_s_min")
    t["repair_fresh_process_cpu_s_median"] = fresh.get("cpu_s_median")
    t["repair_fresh_process_wall_s_min"] = fresh.get("wall_s_min")
    d = doc["demo"]
    t["demo_without_import_s"] = d.get("run_s_median")
    t["demo_outside_minus_import_s"] = d.get("outside_minus_import_s")
    superlinear = {s: x for s, x in e["vs_sections"].items() if x is not None and x > 1.15}
    superlinear_cpu = {s: x for s, x in e["vs_sections_cpu"].items() if x is not None and x > 1.15}
    t["stages_superlinear_in_sections_wall"] = superlinear
    t["stages_superlinear_in_sections_cpu"] = superlinear_cpu
    doc["target_values"] = t

    def below(key, limit):
        return None if t.get(key) is None else bool(t[key] < limit)

    doc["targets_met"] = {
        "repair_to_sections_json_lt_0.5s": below("repair_to_sections_json_s", 0.5),
        "demo_without_import_lt_10s": below("demo_without_import_s", 10.0),
        "error_map_1e5_lt_1s": below("error_map_1e5_s", 1.0),
        "no_stage_superlinear_in_sections": not superlinear_cpu,
    }
    print("\ntargets (reported, not asserted):")
    if head is not None:
        print(f"  repair read -> sections.json, {head_sections} sections: "
              f"{t['repair_to_sections_json_s']:.2f} s wall ({t['repair_to_sections_json_cpu_s']:.2f}"
              " s CPU), target < 0.5 s")
        if t["repair_fresh_process_cpu_s_min"] is not None:
            print(f"  the same in a fresh process (the command): "
                  f"{t['repair_fresh_process_cpu_s_min']:.2f} s CPU min, "
                  f"{t['repair_fresh_process_cpu_s_median']:.2f} median "
                  f"({t['repair_fresh_process_wall_s_min']:.2f} s wall min)")
        print(f"  error map at {t['error_map_points']} points: {t['error_map_1e5_s']:.2f} s wall "
              f"({t['error_map_1e5_cpu_s']:.2f} s CPU), target < 1 s")
        print(f"  peak memory: tracemalloc {t['tracemalloc_peak_max_mib']:.0f} MiB (largest stage), "
              f"maxrss {t['maxrss_mib']:.0f} MiB")
    if "run_s_median" in d:
        print(f"  demo without import: {d['run_s_median']:.1f} s wall ({d['run_cpu_s_median']:.1f} "
              f"s CPU; the imports {d['import_s_median']:.1f} s); the console script from outside "
              f"{_f(d.get('outside_wall_s_median'), '.1f')} s minus the same imports in a bare "
              f"python: {_f(d.get('outside_minus_import_s'), '.1f')} s; target < 10 s")
    else:
        print(f"  demo failed: {d['inside'][0].get('error', '')[-400:]}")
    print(f"  stages superlinear in sections (exponent > 1.15): wall {superlinear or 'none'}, "
          f"CPU {superlinear_cpu or 'none'}")
    _sweeps().write_results(doc, out_dir / "speed.json", t_start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
