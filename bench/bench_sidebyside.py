"""Side by side, same run, same machine: ours against OCP (OpenCASCADE 7.9 through OCP) and geomdl
(pure Python) on the same inputs (issue 6, item 4).

1. **Interpolation** of a closed section through m exact points of the compressor section at
   mid-span (m = 50 .. 1000, the simulated CMM's layout: equal spacing per part, >= 9 on an edge): ours ``bspline.interpolate_closed`` (periodic
   quintic, centripetal) and ``section.fit_section`` (ordering of the parts, edges, the four-part
   section); OCP ``GeomAPI_Interpolate`` (periodic, with our centripetal parameters; it makes C2
   cubics, so the curve differs: degree 3) with the point array fill timed apart; geomdl
   ``fitting.interpolate_curve(degree=5, centripetal=True)`` (no periodic interpolation: an open
   clamped quintic through the points with the first repeated; only up to 400 points, its dense
   pure-Python solve is cubic in m). Agreement: each curve's largest distance from the exact
   design section (4000 samples), and OCP/geomdl against ours.
2. **Curve projection** of N points (N = 10 .. 1e5, within 0.05 mm of the section): ours
   ``bspline.project_points`` (vectorised; a new point set every repeat, since it remembers its
   last answers per curve; the curve's seed caches built beforehand) against ``GeomAPI_ProjectPointOnCurve`` point by point
   (``Init(P, C)`` per point as bench_projection does, and ``Init(C, a, b)`` once + ``Perform(P)``),
   on at most 2000 points, scaled per point. Agreement: max |distance difference|.
3. **Surface projection / error map**: the paper case's repaired loft sampled (the error map's
   points, ~1e5) against the design lofted from dense exact sections
   (``evaluation.design_from_sections``): ours ``evaluation.normal_deviation`` (the design's
   ``BladeSurface.project``, first call with its seed KD-tree and then cached) against
   ``GeomAPI_ProjectPointOnSurf`` on the design's OCC surface (``io.cad.to_occ``) point by point
   (per-point ``Init(P, S)``, default gradient algorithm, on 10 points; one ``Init(S, bounds,
   Extrema_ExtAlgo_Tree)`` + ``Perform(P)`` on 2000, its first point, which builds the tree,
   timed apart), scaled per point to the error map's count. Agreement: max | |ours| - OCP |.
4. **Evaluation** (where geomdl applies): 1e5 points of the surface and 1e5 of a section curve:
   ours (``BladeSurface.evaluate``, scipy ``BSpline``), OCP ``Value`` point by point, geomdl
   ``evaluate_list`` (periodic u unrolled into the equivalent non-periodic net), on subsets,
   scaled. Agreement: max |difference|.

Times are the median of 3 repeats of wall time per call (a call under 50 ms is looped within a
repeat, timeit-style, after one untimed warm-up call); the machine is shared (2 cores), so they
are noisy; CPU process_time beside. Writes ``bench/results/sidebyside.json`` and prints the ratios
(theirs / ours: > 1 means ours is faster). ``--quick``: fewer sizes and points, results/quick/.
Run: ``.venv/bin/python bench/bench_sidebyside.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from bladerepair import bspline  # noqa: E402
from bladerepair.evaluation import normal_deviation  # noqa: E402
from bladerepair.io.cad import to_occ  # noqa: E402
from bladerepair.section import fit_section  # noqa: E402
from bladerepair.synth import measure, preset  # noqa: E402
from bladerepair.synth.cmm import design_points  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def _sweeps():
    """bench_sweeps, whose code_state and write_results every bench shares (imported on use)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import bench_sweeps

    return bench_sweeps


def timed(fn, repeats=3, min_time=0.05):
    """(median wall, median CPU, last value) per call over ``repeats`` repeats; a repeat of a
    call shorter than ``min_time`` loops it (timeit-style) until the repeat lasts that long, so
    sub-millisecond calls are not lost in the noise of a loaded machine."""
    t0 = time.perf_counter()
    value = fn()  # also the loop count
    first = time.perf_counter() - t0
    loops = 1 if first >= min_time else min(1000, int(min_time / max(first, 1e-7)) + 1)
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(loops):
            value = fn()
        walls.append((time.perf_counter() - t0) / loops)
        cpus.append((time.process_time() - c0) / loops)
    return statistics.median(walls), statistics.median(cpus), value


# --- OCP helpers --------------------------------------------------------------------------------


def occ_curve(spline):
    """Our periodic 2D scipy BSpline as an OCC ``Geom_BSplineCurve`` in z = 0 (bench_projection's)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_projection import _occ_curve

    return _occ_curve(spline)


def occ_values(curve, u) -> np.ndarray:
    out = np.empty((len(u), 3))
    for i, x in enumerate(u):
        p = curve.Value(float(x))
        out[i] = (p.X(), p.Y(), p.Z())
    return out


def occ_interpolate(points, u, *, fill_only=False):
    from OCP.GeomAPI import GeomAPI_Interpolate
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_HArray1OfPnt
    from OCP.TColStd import TColStd_HArray1OfReal

    n = len(points)
    arr = TColgp_HArray1OfPnt(1, n)
    par = TColStd_HArray1OfReal(1, n + 1)  # periodic: n + 1 parameters, the last closes (u = 1)
    for i in range(n):
        arr.SetValue(i + 1, gp_Pnt(float(points[i, 0]), float(points[i, 1]), 0.0))
        par.SetValue(i + 1, float(u[i]))
    par.SetValue(n + 1, 1.0)
    if fill_only:
        return arr, par
    api = GeomAPI_Interpolate(arr, par, True, 1e-9)
    api.Perform()
    return api.Curve()


def occ_perform_only(arr, par):
    from OCP.GeomAPI import GeomAPI_Interpolate

    api = GeomAPI_Interpolate(arr, par, True, 1e-9)
    api.Perform()
    return api.Curve()


# --- 1. interpolation ---------------------------------------------------------------------------


def design_distance(section, pts2) -> float:
    return float(np.abs(section.project(pts2)[1]).max())


def bench_interpolation(sizes, geomdl_max, repeats) -> list:
    from geomdl import fitting

    blade = preset("compressor")
    h = float(blade.heights(12)[6])
    exact = blade.section(h)
    rows = []
    for target in sizes:
        # the CMM plan's layout (edges get points as they bend), about ``target`` points in all
        edges = max(9, target // 8)
        sides = max(5, (target - 2 * edges) // 2 + 2)
        plan = {"leading_edge": edges, "suction": sides, "trailing_edge": edges, "pressure": sides}
        pts = measure(blade, [h], points_per_part=plan, noise=0.0).points[:, :2]
        m = len(pts)
        u = bspline.parameterize(pts, closed=True, exponent=0.5)
        row = {"m": m, "plan": plan}
        w, c, ours = timed(lambda pts=pts, u=u: bspline.interpolate_closed(pts, u), repeats)
        uu = np.linspace(0, 1, 4000, endpoint=False)
        row["ours_closed"] = {"seconds": w, "cpu": c, "vs_design_mm": design_distance(exact, ours(uu))}
        try:
            w, c, sec = timed(lambda pts=pts: fit_section(pts, height=h), repeats)
            row["ours_fit_section"] = {"seconds": w, "cpu": c,
                                       "vs_design_mm": design_distance(exact, sec.sample(4000))}
        except Exception as exc:
            row["ours_fit_section"] = {"error": f"{type(exc).__name__}: {exc}", "seconds": None}
        w, c, occ = timed(lambda pts=pts, u=u: occ_interpolate(pts, u), repeats)
        wf, cf, (arr, par) = timed(lambda pts=pts, u=u: occ_interpolate(pts, u, fill_only=True),
                                   repeats)
        wp, cp, _ = timed(lambda arr=arr, par=par: occ_perform_only(arr, par), repeats)
        occ_pts = occ_values(occ, uu)[:, :2]
        row["occ"] = {"seconds": w, "cpu": c, "fill_seconds": wf, "perform_seconds": wp,
                      "degree": occ.Degree(), "vs_design_mm": design_distance(exact, occ_pts),
                      "vs_ours_mm": float(bspline.project_points(ours, occ_pts).distance.max())}
        row["occ"]["ratio"] = w / row["ours_closed"]["seconds"]
        row["occ"]["perform_ratio"] = wp / row["ours_closed"]["seconds"]
        if m <= geomdl_max:
            data = [list(map(float, q)) for q in np.vstack([pts, pts[:1]])]
            reps = repeats if m <= 200 else 1
            w, c, g = timed(lambda data=data: fitting.interpolate_curve(data, 5, centripetal=True),
                            reps)
            g_pts = np.array(g.evaluate_list(list(np.linspace(0.0, 1.0, 4000))))
            row["geomdl"] = {"seconds": w, "cpu": c, "repeats": reps, "degree": 5,
                             "vs_design_mm": design_distance(exact, g_pts),
                             "vs_ours_mm": float(bspline.project_points(ours, g_pts).distance.max()),
                             "ratio": w / row["ours_closed"]["seconds"]}
        rows.append(row)
    return rows


# --- 2. curve projection ------------------------------------------------------------------------


def bench_curve_projection(sizes, n_occ_max, repeats) -> list:
    from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve
    from OCP.gp import gp_Pnt

    blade = preset("compressor")
    h = float(blade.heights(12)[6])
    sec = fit_section(measure(blade, [h], noise=0.0).points[:, :2], height=h)
    curve = occ_curve(sec.curve)
    a, b = curve.FirstParameter(), curve.LastParameter()
    rng = np.random.default_rng(0)
    bspline.project_points(sec.curve, sec.sample(500))  # the curve's seed caches, built once
    rows = []
    for n in sizes:
        # a new point set every repeat: project_points remembers its last answers per curve
        sets = [sec.sample(n) + rng.normal(scale=0.05, size=(n, 2)) for _ in range(repeats)]
        walls, cpus = [], []
        for qs in sets:
            t0, c0 = time.perf_counter(), time.process_time()
            pr = bspline.project_points(sec.curve, qs)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        w = statistics.median(walls)
        q = sets[-1]
        k = min(n, n_occ_max)

        def per_point_init(q=q, k=k):
            proj = GeomAPI_ProjectPointOnCurve()
            d = np.empty(k)
            for i in range(k):
                proj.Init(gp_Pnt(float(q[i, 0]), float(q[i, 1]), 0.0), curve)
                d[i] = proj.LowerDistance() if proj.NbPoints() else np.nan
            return d

        def reuse(q=q, k=k):
            proj = GeomAPI_ProjectPointOnCurve()
            proj.Init(curve, a, b)
            d = np.empty(k)
            for i in range(k):
                proj.Perform(gp_Pnt(float(q[i, 0]), float(q[i, 1]), 0.0))
                d[i] = proj.LowerDistance() if proj.NbPoints() else np.nan
            return d

        w1, c1, d1 = timed(per_point_init, repeats if k <= 500 else 1)
        w2, c2, d2 = timed(reuse, repeats if k <= 500 else 1)
        scale = n / k
        rows.append({
            "n": n, "ours_seconds": w, "ours_cpu": statistics.median(cpus), "occ_points": k,
            "occ_init_per_point_cpu_scaled": c1 * scale, "occ_reuse_cpu_scaled": c2 * scale,
            "ratio_init_per_point_cpu": c1 * scale / max(statistics.median(cpus), 1e-9),
            "occ_init_per_point_seconds_scaled": w1 * scale, "occ_reuse_seconds_scaled": w2 * scale,
            "ratio_init_per_point": w1 * scale / w, "ratio_reuse": w2 * scale / w,
            "max_abs_difference_mm": float(np.nanmax(np.abs(np.r_[d1, d2] - np.r_[
                pr.distance[:k], pr.distance[:k]]))),
            "occ_misses": int(np.isnan(d1).sum() + np.isnan(d2).sum()),
        })
    return rows


# --- 3. surface projection / error map --------------------------------------------------------------


_CACHE: dict = {}


def _headline():
    """The paper case's repair, its loft, and the design as ``bladerepair compare`` loads it
    (dense exact sections, 2000 points each, lofted by ``compare.load_design``)."""
    if "headline" in _CACHE:
        return _CACHE["headline"]
    import tempfile

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_sweeps import Case, read_case
    from bladerepair.compare import load_design
    from bladerepair.io.measurement import write_design_sections
    from bladerepair.repair import repair_blade
    from bladerepair.surface import loft

    with tempfile.TemporaryDirectory() as tmp:
        blade, defect, heights, info, m = read_case(Case("compressor"), Path(tmp))
        result = repair_blade(m)
        repaired = loft([r.section for r in result.sections], result.frame)
        ids, pts = design_points(blade.sections(heights), np.arange(1, len(heights) + 1), 2000)
        write_design_sections(Path(tmp) / "design.csv", ids, pts)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            design = load_design(Path(tmp) / "design.csv", result.frame)
    _CACHE["headline"] = result, repaired, design
    return _CACHE["headline"]


def bench_surface_projection(n_target, n_occ, n_occ_grad, repeats) -> dict:
    import tempfile

    from OCP.Extrema import Extrema_ExtAlgo_Grad, Extrema_ExtAlgo_Tree
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from bladerepair.compare import compare_dir
    from bladerepair.io.sections import write_sections_csv
    from bladerepair.surface import BladeSurface

    result, repaired, design = _headline()
    dsurf = design.surface
    n_sections = len(result.sections)
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_speed import _n_u_for

    n_u = _n_u_for(n_target, n_sections)
    out = {"design_poles": list(dsurf.control_points.shape[:2]),
           "repaired_poles": list(repaired.control_points.shape[:2])}
    with tempfile.TemporaryDirectory() as tmp:
        write_sections_csv(Path(tmp) / "sections.csv", result, samples=400)
        runs = []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            cmp = compare_dir(tmp, design, surface=repaired, n_u=n_u, figures=False, report=False)
            runs.append((time.perf_counter() - t0, time.process_time() - c0, cmp.timings))
    q = cmp.deviation.points.reshape(-1, 3)
    mapped = np.abs(cmp.deviation.signed.ravel())
    out.update(n_points=int(len(q)),
               error_map_compare_dir_seconds=statistics.median(r[0] for r in runs),
               error_map_compare_dir_cpu=statistics.median(r[1] for r in runs),
               error_map_project_seconds=statistics.median(r[2].get("project", np.nan) for r in runs),
               error_map_sample_seconds=statistics.median(r[2].get("sample", np.nan) for r in runs))

    def fresh():  # a new surface object: its seed KD-tree is built again
        return BladeSurface(dsurf.knots_u, dsurf.knots_v, dsurf.degree_u, dsurf.degree_v,
                            dsurf.control_points, dsurf.periodic_u, dsurf.joins_u)

    t0, c0 = time.perf_counter(), time.process_time()
    d_cold = np.abs(normal_deviation(repaired, fresh(), q))
    out.update(generic_first_call_seconds=time.perf_counter() - t0,
               generic_first_call_cpu=time.process_time() - c0)
    w, c, d = timed(lambda: np.abs(normal_deviation(repaired, dsurf, q)), repeats)
    out.update(generic_cached_seconds=w, generic_cached_cpu=c,
               generic_vs_error_map_max_difference_mm=float(np.abs(d - mapped).max()),
               generic_cold_vs_cached_max_difference_mm=float(np.abs(d_cold - d).max()))

    occ = to_occ(dsurf)
    u0, u1, v0, v1 = occ.Bounds()
    rng = np.random.default_rng(1)
    pick = rng.choice(len(q), size=min(n_occ, len(q)), replace=False)

    def occ_run(algo, idx, per_point_init):
        """Distances of q[idx]; (distances, seconds of the first point, seconds of the rest):
        with one Init the Tree algorithm builds its tree at the first Perform."""
        res = np.empty(len(idx))
        pr = GeomAPI_ProjectPointOnSurf()
        if not per_point_init:
            pr.Init(occ, u0, u1, v0, v1, algo)
        t_first = 0.0
        t0 = time.perf_counter()
        for j, i in enumerate(idx):
            p = gp_Pnt(*map(float, q[i]))
            if per_point_init:
                pr.Init(p, occ, u0, u1, v0, v1, algo)
            else:
                pr.Perform(p)
            res[j] = pr.LowerDistance() if pr.NbPoints() else np.nan
            if j == 0:
                t_first = time.perf_counter() - t0
        return res, t_first, time.perf_counter() - t0 - t_first

    for label, algo, idx, per_point, reps in (
            ("occ_tree_reuse", Extrema_ExtAlgo_Tree, pick, False, repeats),
            ("occ_grad_init_per_point", Extrema_ExtAlgo_Grad, pick[:n_occ_grad], True, 1)):
        runs = [occ_run(algo, idx, per_point) for _ in range(reps)]
        first = statistics.median(r[1] for r in runs)
        rest = statistics.median(r[2] for r in runs)
        o = runs[-1][0]
        per_point_s = rest / max(len(idx) - 1, 1)
        scaled = first + per_point_s * (len(q) - 1)  # the first point carries the tree build
        out[label] = {"points": int(len(idx)), "repeats": reps, "first_point_seconds": first,
                      "per_point_ms": 1000 * per_point_s, "seconds_scaled": scaled,
                      "ratio_vs_error_map": scaled / out["error_map_compare_dir_seconds"],
                      "ratio_vs_generic_cached": scaled / out["generic_cached_seconds"],
                      "max_abs_difference_mm": float(np.nanmax(np.abs(o - mapped[idx]))),
                      "n_differ_over_1e-6_mm": int(np.sum(np.abs(o - mapped[idx]) > 1e-6)),
                      "n_occ_farther_over_1e-6_mm": int(np.sum(o - mapped[idx] > 1e-6)),
                      "misses": int(np.isnan(o).sum())}
    return out


# --- 4. evaluation ------------------------------------------------------------------------------


def geomdl_surface(surface):
    """The surface as a geomdl ``BSpline.Surface`` (periodic u unrolled: the first k_u rows of
    control points repeated, scipy's extended knot vector)."""
    from geomdl import BSpline

    cp = np.asarray(surface.control_points)
    ku = surface.degree_u
    if surface.periodic_u:
        cp = np.concatenate([cp, cp[:ku]], axis=0)
    s = BSpline.Surface(normalize_kv=False)
    s.degree_u, s.degree_v = ku, surface.degree_v
    s.ctrlpts_size_u, s.ctrlpts_size_v = cp.shape[0], cp.shape[1]
    s.ctrlpts = cp.reshape(-1, 3).tolist()
    s.knotvector_u = list(map(float, surface.knots_u))
    s.knotvector_v = list(map(float, surface.knots_v))
    return s


def geomdl_curve(spline):
    from geomdl import BSpline

    n = bspline.n_control_points(spline)
    c = spline.c[: n + spline.k]
    crv = BSpline.Curve(normalize_kv=False)
    crv.degree = spline.k
    crv.ctrlpts = c.tolist()
    crv.knotvector = list(map(float, spline.t[: len(c) + spline.k + 1]))
    return crv


def bench_evaluation(n, n_sub, repeats) -> dict:
    _, repaired, _ = _headline()
    rng = np.random.default_rng(2)
    (ua, ub), (va, vb) = repaired.domain_u, repaired.domain_v
    u, v = rng.uniform(ua, ub, n), rng.uniform(va, vb, n)
    w, c, ours = timed(lambda: repaired.evaluate(u, v), repeats)
    occ = to_occ(repaired)
    k = min(n, n_sub)

    def occ_eval():
        out = np.empty((k, 3))
        for i in range(k):
            p = occ.Value(float(u[i]), float(v[i]))
            out[i] = (p.X(), p.Y(), p.Z())
        return out

    wo, co, o = timed(occ_eval, repeats)
    g = geomdl_surface(repaired)
    kg = min(k, max(200, n_sub // 10))
    wg, cg, gv = timed(lambda: np.array(g.evaluate_list(list(zip(u[:kg].tolist(), v[:kg].tolist(),
                                                                  strict=True)))), repeats)
    surface = {"n": n, "ours_seconds": w, "ours_cpu": c,
               "occ_points": k, "occ_seconds_scaled": wo * n / k, "occ_ratio": wo * n / k / w,
               "occ_max_difference_mm": float(np.abs(o - ours[:k]).max()),
               "geomdl_points": kg, "geomdl_seconds_scaled": wg * n / kg,
               "geomdl_ratio": wg * n / kg / w,
               "geomdl_max_difference_mm": float(np.abs(gv - ours[:kg]).max())}
    # a section curve
    blade = preset("compressor")
    h = float(blade.heights(12)[6])
    sec = fit_section(measure(blade, [h], noise=0.0).points[:, :2], height=h)
    t = rng.uniform(0.0, 1.0, n)
    w, c, ours = timed(lambda: sec.curve(t), repeats)
    oc = occ_curve(sec.curve)
    wo, co, o = timed(lambda: occ_values(oc, t[:k]), repeats)
    gc = geomdl_curve(sec.curve)
    wg, cg, gv = timed(lambda: np.array(gc.evaluate_list(t[:kg].tolist())), repeats)
    curve = {"n": n, "ours_seconds": w, "ours_cpu": c,
             "occ_points": k, "occ_seconds_scaled": wo * n / k, "occ_ratio": wo * n / k / w,
             "occ_max_difference_mm": float(np.abs(o[:, :2] - ours[:k]).max()),
             "geomdl_points": kg, "geomdl_seconds_scaled": wg * n / kg,
             "geomdl_ratio": wg * n / kg / w,
             "geomdl_max_difference_mm": float(np.abs(gv - ours[:kg]).max())}
    return {"surface": surface, "curve": curve}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    q = args.quick
    repeats = 3
    out_dir = RESULTS / "quick" if q else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    doc = {"units": "s, mm", "quick": q, "machine": platform.platform(),
           "python": platform.python_version(), "load_average_start": list(os.getloadavg()),
           "note": "median of 3 repeats (wall) on a shared 2-core machine with other jobs "
                   "running; ratios are theirs / ours (> 1: ours faster); OCP and geomdl run on "
                   "subsets and are scaled per point", "code_start": _sweeps().code_state()}
    import geomdl
    import OCP

    doc["versions"] = {"geomdl": geomdl.__version__, "OCP": getattr(OCP, "__version__", "7.9"),
                       "numpy": np.__version__}

    print("1. interpolation of a closed section (s; vs design = largest distance, µm)")
    sizes = (50, 200) if q else (50, 100, 200, 400, 1000)
    doc["interpolation"] = rows = bench_interpolation(sizes, 200 if q else 400, repeats)
    print(f"{'m':>6}{'ours':>9}{'fit_sec':>9}{'OCP':>9}{'perform':>9}{'geomdl':>9}"
          f"{'OCP/ours':>9}{'gdl/ours':>9}  {'ours':>6}{'OCP(3)':>7}{'geomdl':>7}{'OCP-ours':>9}")
    for r in rows:
        g = r.get("geomdl")
        fs = r["ours_fit_section"]["seconds"]
        print(f"{r['m']:>6}{r['ours_closed']['seconds']:>9.4f}{(fs or float('nan')):>9.4f}"
              f"{r['occ']['seconds']:>9.4f}{r['occ']['perform_seconds']:>9.4f}"
              f"{(g['seconds'] if g else float('nan')):>9.4f}{r['occ']['ratio']:>9.2f}"
              f"{(g['ratio'] if g else float('nan')):>9.2f}  "
              f"{r['ours_closed']['vs_design_mm'] * 1e3:>6.2f}{r['occ']['vs_design_mm'] * 1e3:>7.2f}"
              f"{(g['vs_design_mm'] * 1e3 if g else float('nan')):>7.2f}"
              f"{r['occ']['vs_ours_mm'] * 1e3:>9.2f}", flush=True)

    print("\n2. curve projection (s for N points; OCP point by point, scaled)")
    sizes = (10, 1000, 10_000) if q else (10, 100, 1000, 10_000, 100_000)
    doc["curve_projection"] = rows = bench_curve_projection(sizes, 300 if q else 2000, repeats)
    print(f"{'N':>8}{'ours':>10}{'OCP Init':>10}{'OCP reuse':>10}{'ratio':>8}{'ratio re':>9}"
          f"{'max|diff| mm':>13}")
    for r in rows:
        print(f"{r['n']:>8}{r['ours_seconds']:>10.4f}{r['occ_init_per_point_seconds_scaled']:>10.4f}"
              f"{r['occ_reuse_seconds_scaled']:>10.4f}{r['ratio_init_per_point']:>8.1f}"
              f"{r['ratio_reuse']:>9.1f}{r['max_abs_difference_mm']:>13.1e}", flush=True)

    print("\n3. surface projection: error map of the repaired loft against the design")
    doc["surface_projection"] = s = bench_surface_projection(
        20_000 if q else 100_000, 40 if q else 2000, 2 if q else 10, repeats)
    print(f"  {s['n_points']} points, design {s['design_poles']} poles: error map (compare_dir) "
          f"{s['error_map_compare_dir_seconds']:.2f} s (project {s['error_map_project_seconds']:.2f}"
          f" s); BladeSurface.project first call {s['generic_first_call_seconds']:.2f} s, cached "
          f"{s['generic_cached_seconds']:.2f} s (max |diff| to the map "
          f"{s['generic_vs_error_map_max_difference_mm']:.1e} mm)")
    for k in ("occ_tree_reuse", "occ_grad_init_per_point"):
        r = s[k]
        print(f"  OCP {k} ({r['points']} points; first {r['first_point_seconds'] * 1e3:.1f} ms, "
              f"then {r['per_point_ms']:.2f} ms a point): "
              f"{r['seconds_scaled']:.0f} s scaled, x{r['ratio_vs_error_map']:.0f} the error map, "
              f"x{r['ratio_vs_generic_cached']:.0f} BladeSurface.project; max |diff| "
              f"{r['max_abs_difference_mm']:.1e} mm ({r['n_differ_over_1e-6_mm']} points differ "
              f"> 1e-6 mm, OCP farther at {r['n_occ_farther_over_1e-6_mm']}), misses "
              f"{r['misses']}", flush=True)

    print("\n4. evaluation")
    doc["evaluation"] = e = bench_evaluation(20_000 if q else 100_000, 2000 if q else 10_000,
                                             repeats)
    for name, r in e.items():
        print(f"  {name} at {r['n']} points: ours {r['ours_seconds']:.4f} s; OCP Value "
              f"{r['occ_seconds_scaled']:.3f} s (x{r['occ_ratio']:.0f}, max |diff| "
              f"{r['occ_max_difference_mm']:.1e} mm); geomdl {r['geomdl_seconds_scaled']:.2f} s "
              f"(x{r['geomdl_ratio']:.0f}, max |diff| {r['geomdl_max_difference_mm']:.1e} mm)")

    _sweeps().write_results(doc, out_dir / "sidebyside.json", t_start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
