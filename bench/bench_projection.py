"""Closest-point projection onto a section curve: 1e5 points, ours (vectorised) against OCP.

Ours: KD-tree seeds on a dense sampling, then safeguarded Newton, all points at once
(``bladerepair.bspline.project_points``). OCP: ``GeomAPI_ProjectPointOnCurve`` called point by point
from Python on the same curve, on a subset (it is ~1e3 times slower), scaled to 1e5.
Writes ``bench/results/projection.json``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from bladerepair import bspline  # noqa: E402
from bladerepair.section import fit_section  # noqa: E402
from bladerepair.synth import measure, preset  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def _occ_curve(spline):
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array1OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    n = bspline.n_control_points(spline)
    c = spline.c[: n + spline.k]  # periodic: OCC wants the unpadded poles with periodic=True
    poles = TColgp_Array1OfPnt(1, n)
    for i in range(n):
        poles.SetValue(i + 1, gp_Pnt(float(c[i, 0]), float(c[i, 1]), 0.0))
    a, b = bspline.domain(spline)
    t = spline.t
    inner = t[(t >= a - 1e-15) & (t <= b + 1e-15)]
    knots, mult = np.unique(inner, return_counts=True)
    kn = TColStd_Array1OfReal(1, len(knots))
    mu = TColStd_Array1OfInteger(1, len(knots))
    for i, (kv, m) in enumerate(zip(knots, mult, strict=True)):
        kn.SetValue(i + 1, float(kv))
        mu.SetValue(i + 1, int(m))
    return Geom_BSplineCurve(poles, kn, mu, spline.k, True)


def main() -> int:
    blade = preset("compressor")
    h = float(blade.heights(5)[2])
    sim = measure(blade, [h], noise=0.0)
    sec = fit_section(sim.points[:, :2], height=h)
    rng = np.random.default_rng(0)
    q = sec.sample(100_000) + rng.normal(scale=0.05, size=(100_000, 2))
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        pr = bspline.project_points(sec.curve, q)
        best = min(best, time.perf_counter() - t0)
    out = {"n_points": len(q), "ours_seconds": best}
    try:
        from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve
        from OCP.gp import gp_Pnt

        curve = _occ_curve(sec.curve)
        n_occ = 2000
        t0 = time.perf_counter()
        d_occ = np.empty(n_occ)
        proj = GeomAPI_ProjectPointOnCurve()
        for i in range(n_occ):
            proj.Init(gp_Pnt(float(q[i, 0]), float(q[i, 1]), 0.0), curve)
            d_occ[i] = proj.LowerDistance() if proj.NbPoints() else np.nan
        occ = (time.perf_counter() - t0) * len(q) / n_occ
        out.update(occ_seconds_scaled=occ, ratio=occ / best,
                   max_abs_difference_mm=float(np.nanmax(np.abs(d_occ - pr.distance[:n_occ]))))
    except ImportError:
        out["occ_seconds_scaled"] = None
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "projection.json").write_text(json.dumps(out, indent=2))
    print(f"projection of {len(q)} points: ours {best:.3f} s"
          + (f", OCP point by point {out['occ_seconds_scaled']:.1f} s (x{out['ratio']:.0f}),"
             f" max |difference| {out['max_abs_difference_mm']:.1e} mm"
             if out.get("occ_seconds_scaled") else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
