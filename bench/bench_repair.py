"""Accuracy of the repair against the exact design, with the three baselines (issue: the repair).

Cases: every synthetic preset, a defect across 6 consecutive sections (4-9 of 12), l/l0 = 3.5 and the
paper's density (m = 21 on the defective side), 1 µm CMM noise; pressure and suction side; plus the
one-sided case, a band reaching the tip (sections 8-12), repaired from below only.

Error: the largest and RMS normal deviation of each repaired section curve from the exact design
section at its height, over the damaged stretch (the defect's mask on the design), in mm; then the
worst over the band. Baselines on the same measured points:

(a) ``copy``: the intact section below the band, registered (coarse + precise) to the damaged
    section's points and copied without deformation;
(b) ``own``: the damaged section's own points interpolated across the gap (closed quintic);
(c) ``skip``: the loft of the intact sections only, cut at the damaged section's height.

Writes ``bench/results/repair.json`` and prints a table. Run: ``python bench/bench_repair.py``.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from bladerepair import bspline  # noqa: E402
from bladerepair.features import point_features, section_features  # noqa: E402
from bladerepair.io.measurement import read_measurements  # noqa: E402
from bladerepair.registration import register  # noqa: E402
from bladerepair.repair import repair_blade  # noqa: E402
from bladerepair.section import find_gaps  # noqa: E402
from bladerepair.surface import loft  # noqa: E402
from bladerepair.synth import Defect, preset, simulate_to_files  # noqa: E402

RESULTS = Path(__file__).parent / "results"
N_SECTIONS = 12


def _gap_error(blade, defect, height, curve_points) -> tuple[float, float]:
    """Max and RMS |deviation| (mm) of curve samples whose design foot lies in the defect."""
    design = blade.section(height)
    s, dist = design.project(curve_points)
    inside = defect.mask(design, s)
    d = np.abs(dist[inside])
    return float(d.max()), float(np.sqrt(np.mean(d**2)))


def run_case(name: str, side: str, band: tuple[int, int], *, noise=0.001, seed=0, mode=None):
    blade = preset(name)
    heights = blade.heights(N_SECTIONS)
    width = blade.section(float(heights[N_SECTIONS // 2])).part_length(side) / 3.5
    defect = Defect(side, center=0.5, width=width, sections=band)
    with tempfile.TemporaryDirectory() as tmp:
        files = simulate_to_files(Path(tmp) / "m.csv", blade=blade, n_sections=N_SECTIONS,
                                  defect=defect, points_per_part="density", noise=noise, seed=seed)
        m = read_measurements(files.measurement_path)
    t0 = time.perf_counter()
    result = repair_blade(m, **({} if mode is None else {"mode": mode}))
    seconds = time.perf_counter() - t0
    reps = result.sections
    intact = [r for r in reps if r.status == "intact"]
    below = max((r for r in intact if r.section_id < band[0]), key=lambda r: r.section_id)
    skip = loft([r.section for r in intact], result.frame)
    rows = {"method": [], "copy": [], "own": [], "skip": []}
    for rep in result.repaired:
        n = 4000
        rows["method"].append(_gap_error(blade, defect, rep.height, rep.section.sample(n)))
        pts = rep.measured
        reg = register(below.section.curve, section_features(below.section), pts,
                       point_features(pts, find_gaps(pts)))
        copy = reg.apply_curve(below.section.curve)
        u = np.linspace(0, 1, n, endpoint=False)
        rows["copy"].append(_gap_error(blade, defect, rep.height, copy(u)))
        own = bspline.interpolate_closed(pts)
        rows["own"].append(_gap_error(blade, defect, rep.height, own(u)))
        iso = skip.iso_v(rep.height)
        uu = np.linspace(*bspline.domain(iso), n, endpoint=False)
        pts3 = iso(uu)
        rows["skip"].append(_gap_error(blade, defect, rep.height,
                                       result.frame.to_plane(pts3)[0]))
    summary = {k: {"max": max(v[0] for v in vals), "rms": float(np.sqrt(np.mean([v[1] ** 2 for v in vals])))}
               for k, vals in rows.items()}
    return {"preset": name, "side": side, "band": list(band), "noise": noise,
            "l0": width, "seconds": seconds, "errors": summary,
            "uncertainty_max": max((r.uncertainty or 0.0) for r in result.repaired)}


def main() -> int:
    cases = []
    for name in ("compressor", "turbine", "fan"):
        for side in ("pressure", "suction"):
            cases.append((name, side, (4, 9)))
        cases.append((name, "pressure", (8, 12)))  # one-sided: the band reaches the tip
    out = []
    print(f"{'preset':<11}{'side':<9}{'band':<7}{'method':>9}{'copy':>9}{'own':>9}{'skip':>9}"
          f"{'unc':>8}{'s':>6}   (max |dev| in the damaged stretch, µm)")
    for name, side, band in cases:
        r = run_case(name, side, band)
        out.append(r)
        e = r["errors"]
        print(f"{name:<11}{side:<9}{band[0]}-{band[1]:<5}"
              + "".join(f"{e[k]['max'] * 1000:>9.1f}" for k in ("method", "copy", "own", "skip"))
              + f"{r['uncertainty_max'] * 1000:>8.1f}{r['seconds']:>6.1f}")
        sys.stdout.flush()
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "repair.json").write_text(json.dumps({"units": "mm", "cases": out}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
