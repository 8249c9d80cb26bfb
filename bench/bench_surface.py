"""Benchmark of lofting, projection and CAD export; writes bench/results/surface.json.

Run: ``.venv/bin/python bench/bench_surface.py`` (about a minute on 2 cores).

Measured, on the synthetic blades (``bladerepair.synth``), whose design is known between the
sections too:

* loft accuracy at the sections (two-sided Hausdorff distance to the section curves) and between
  them (against the exact design), against n_u, and the automatic n_u;
* the span-wise degree (1, 3, 5) on 5 unevenly spaced sections over 60 mm and on 9;
* the resampling choices: turning weight (arc length only vs half turning) and parameterisation
  (chord length vs centripetal);
* projection of 1e5 points (first call with the seed KD-tree, then cached);
* STEP / IGES write, read and round-trip deviation; STL triangle counts and measured chordal
  error; the design lofted from dense design sections.
"""

from __future__ import annotations

import platform
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from bladerepair import bspline as bs
from bladerepair.evaluation import design_from_sections
from bladerepair.io.atomic import atomic_write_json, json_safe
from bladerepair.section import fit_section
from bladerepair.surface import loft, loft_residuals, resample_sections
from bladerepair.synth import measure, preset

RESULTS = Path(__file__).parent / "results" / "surface.json"
U = np.linspace(0.0, 1.0, 4000, endpoint=False)


def timed(f, *args, **kwargs):
    t = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - t


def measured_sections(name, fractions=(0.05, 0.17, 0.43, 0.69, 0.95)):
    """Sections fitted (``section.fit_section``) to noise-free CMM points (the default plan)."""
    blade = preset(name)
    h0, h1 = blade.span
    heights = h0 + (h1 - h0) * np.asarray(fractions)
    m = measure(blade, heights, noise=0.0, rng=0)
    sections = [fit_section(m.surface_points[m.section_ids == i][:, :2], height=h)
                for i, h in zip(m.ids, heights, strict=True)]
    return blade, heights, sections


def design_error(blade, surface, heights):
    return float(max(np.abs(blade.section(h).project(surface.evaluate(U, h))[1]).max()
                     for h in heights))


def midway(heights, fractions=(0.25, 0.5, 0.75)):
    return np.concatenate([heights[:-1] + f * np.diff(heights) for f in fractions])


def bench_loft():
    out = {}
    for name in ("compressor", "turbine", "fan"):
        blade, heights, sections = measured_sections(name)
        curves = [s.curve for s in sections]
        fit = design_error(blade, loft(sections, n_u=2048), heights)
        rows = []
        for n_u in (200, 400, 800, 1600):
            surf, dt = timed(loft, sections, n_u=n_u)
            rows.append({"n_u": n_u, "seconds": dt,
                         "at_sections": float(loft_residuals(surf, curves, heights).max()),
                         "between_vs_design": design_error(blade, surf, midway(heights))})
        surf, dt = timed(loft, sections)
        out[name] = {
            "heights": heights.tolist(),
            "section_curves_vs_design": fit,
            "by_n_u": rows,
            "automatic": {"n_u": int(surf.control_points.shape[0]), "seconds": dt,
                          "at_sections": float(loft_residuals(surf, curves, heights).max()),
                          "between_vs_design": design_error(blade, surf, midway(heights))},
        }
    return out


def bench_degree_v():
    out = {}
    blade = preset("compressor")
    for label, heights in (("5 uneven over 60 mm", np.array([2.0, 10.0, 27.0, 43.0, 62.0])),
                           ("9 even over 64 mm", np.linspace(2.0, 66.0, 9))):
        sections = [fit_section(p, height=h) for p, h in _planned_points(blade, heights)]
        row = {}
        for kv in (1, 3, 5):
            if kv >= len(heights):
                continue
            surf = loft(sections, degree_v=kv, n_u=800)
            row[f"degree_{kv}"] = design_error(blade, surf, midway(heights))
        row["at_sections"] = design_error(blade, loft(sections, n_u=800), heights)
        out[label] = row
    return out


def _planned_points(blade, heights):
    m = measure(blade, heights, noise=0.0, rng=0)
    return [(m.surface_points[m.section_ids == i][:, :2], h)
            for i, h in zip(m.ids, heights, strict=True)]


def bench_resampling():
    """n_u needed for 1e-4 mm, by turning weight and parameterisation (CMM-planned sections)."""
    blade, heights, sections = measured_sections("fan")
    curves = [s.curve for s in sections]
    joins = [s.joins for s in sections]
    out = {}
    for w in (0.0, 0.5):
        for exponent in (1.0, 0.5):
            row = {}
            for n_u in (400, 800, 1600):
                samples, starts = resample_sections(curves, n_u=n_u, joins=joins, turning_weight=w)
                u = np.mean([bs.parameterize(p, closed=True, exponent=exponent) for p in samples],
                            axis=0)
                u[0] = 0.0
                worst = 0.0
                for c, p in zip(curves, samples, strict=True):
                    fit = bs.interpolate_closed(p, u)
                    worst = max(worst, float(bs.project_points(
                        c, fit(np.linspace(0, 1, 8 * n_u, endpoint=False))).distance.max()))
                row[str(n_u)] = worst
            out[f"turning_weight={w}, exponent={exponent}"] = row
    return out


def bench_projection():
    blade, heights, sections = measured_sections("compressor")
    surf = loft(sections)
    rng = np.random.default_rng(0)
    n = 100_000
    u, v = rng.uniform(0, 1, n), rng.uniform(heights[0], heights[-1], n)
    offset = rng.uniform(-0.05, 0.05, n)
    q = surf.evaluate(u, v) + surf.normal(u, v) * offset[:, None]
    c0 = time.process_time()
    first, t1 = timed(surf.project, q)
    c1 = time.process_time()
    _, t2 = timed(surf.project, q)
    c2 = time.process_time()
    _, t3 = timed(surf.derivatives, u, v, 2)
    # CPU seconds too: the wall time swings with other work on a shared 2-core machine
    return {"points": n, "first_call_seconds": t1, "first_call_cpu_seconds": c1 - c0,
            "cached_seconds": t2, "cached_cpu_seconds": c2 - c1,
            "derivatives_order2_seconds": t3,
            "max_error_vs_planted_mm": float(np.abs(first.signed_distance - offset).max())}


def bench_export():
    from bladerepair.io import cad

    out = {}
    blade, heights, sections = measured_sections("compressor")
    surf = loft(sections)
    uu, vv = surf.grid_parameters(500, 60)
    ref = surf.evaluate_grid(uu, vv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cad.write_step(surf, tmp / "warmup.step")  # OCP import and first use
        for name, writer in (("step", cad.write_step), ("iges", cad.write_iges)):
            path = tmp / f"surface.{name}"
            _, tw = timed(writer, surf, path)
            back, tr = timed(cad.read_surface, path)
            out[name] = {"write_seconds": tw, "read_seconds": tr, "bytes": path.stat().st_size,
                         "round_trip_max_mm": float(np.abs(back.evaluate_grid(uu, vv) - ref).max())}
        for tol in (1e-2, 1e-3):
            mesh, ts = timed(cad.write_stl, surf, tmp / "surface.stl", chordal_tolerance=tol)
            out[f"stl_{tol:g}"] = {"seconds": ts, "triangles": len(mesh.triangles),
                                   "grid": list(mesh.grid_shape), "closed": mesh.closed,
                                   "chordal_error_mm": mesh.chordal_error,
                                   "bytes": (tmp / "surface.stl").stat().st_size}
    out["poles"] = list(surf.control_points.shape[:2])
    return out


def bench_design_sections():
    blade = preset("compressor")
    heights = np.arange(0.0, 70.1, 5.0)
    out = {}
    for m in (400, 1000):
        sections = [s.point(s.sample(m)) for s in blade.sections(heights)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            design, dt = timed(design_from_sections, sections)
        out[f"{m} points a section, every 5 mm"] = {
            "seconds": dt, "n_u": int(design.control_points.shape[0]),
            "at_sections": design_error(blade, design, heights),
            "between": design_error(blade, design, heights[:-1] + 2.5)}
    return out


def main() -> dict:
    results = {"machine": platform.platform(), "python": platform.python_version()}
    for key, f in (("loft", bench_loft), ("degree_v", bench_degree_v),
                   ("resampling", bench_resampling), ("projection", bench_projection),
                   ("export", bench_export), ("design_from_sections", bench_design_sections)):
        results[key], dt = timed(f)
        print(f"{key}: {dt:.1f} s")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(RESULTS, json_safe(results))
    print(f"wrote {RESULTS}")
    return results


if __name__ == "__main__":
    main()
