"""Accuracy of the repair against the exact design, with the three baselines (issue: the repair).

Cases: every synthetic preset, a defect across 6 consecutive sections (4-9 of 12), l/l0 = 3.5 and the
paper's density (m = 21 on the defective side), 1 µm CMM noise; pressure side, suction side and
across the leading edge (l0 = the suction side's length / 3.5, the nose at its middle); plus the
one-sided case, a band reaching the tip (sections 8-12), repaired from below only.

Error: the largest and RMS normal deviation of each repaired section curve from the exact design
section at its height, over the damaged stretch (the defect's mask on the design), in mm; then the
worst over the band. Baselines on the same measured points:

(a) ``copy``: the intact section below the band, registered (coarse + precise) to the damaged
    section's points and copied without deformation;
(b) ``own``: the damaged section's own points interpolated across the gap (closed quintic);
(c) ``skip``: the loft of the intact sections only, cut at the damaged section's height.

Beside them, ``floor``: the same section measured *whole* (the same blade simulated without the
defect, same density rule, noise and seed) and interpolated like an intact one. No repair can
be expected to beat it: it is the interpolation error of the measured density itself.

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
from bladerepair.section import find_gaps, fit_section  # noqa: E402
from bladerepair.surface import loft  # noqa: E402
from bladerepair.synth import Defect, preset, simulate_to_files
from bladerepair.synth.cmm import measure, plan_section  # noqa: E402

RESULTS = Path(__file__).parent / "results"
N_SECTIONS = 12


def _polyline_distance(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance of each point to the closed polyline ``vertices`` (nearest vertex's two segments)."""
    from scipy.spatial import cKDTree

    n = len(vertices)
    k = cKDTree(vertices).query(points)[1]
    best = np.full(len(points), np.inf)
    for a, b in ((k - 1) % n, k), (k, (k + 1) % n):
        pa, ab = vertices[a], vertices[b] - vertices[a]
        t = np.clip(np.einsum("ij,ij->i", points - pa, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        best = np.minimum(best, np.linalg.norm(points - pa - t[:, None] * ab, axis=1))
    return best


def _gap_error(blade, defect, height, curve_points) -> tuple[float, float]:
    """Max and RMS |deviation| (mm) between a curve and the design over the damaged stretch.

    Both ways: curve samples whose design foot lies in the defect, to the design; and design
    points in the defect, to the closed polyline through the curve samples (a curve that cuts
    across the gap has no samples there, and only this second half sees it). The polyline is
    within h^2 / 8R of the curve: under 1 nm at 4000 samples on the smallest edge radius.
    """
    design = blade.section(height)
    s, dist = design.project(curve_points)
    d = np.abs(dist[defect.mask(design, s)])
    lo, hi = defect.interval(design)
    along = np.mod(np.linspace(lo, hi, 400), design.arc_length)
    back = _polyline_distance(curve_points, design.point2d(design.s_at_arc_length(along)))
    d = np.concatenate([d, back])
    return float(d.max()), float(np.sqrt(np.mean(d**2)))


def _whole_fit(blade, defect, height, noise, seed, n=4000):
    """Samples of the section at ``height`` measured whole (no defect) with the counts the density
    rule gives it, interpolated like an intact section: the ``floor`` column."""
    counts, _, _ = plan_section(blade.section(height), points_per_part="density", defect=defect)
    sim = measure(blade, [height], points_per_part=counts, noise=noise, rng=seed)
    return fit_section(np.asarray(sim.points)[:, :2], height=height).sample(n)  # z-stacked: x, y


def run_case(name: str, side: str, band: tuple[int, int], *, noise=0.001, seed=0, mode=None):
    blade = preset(name)
    heights = blade.heights(N_SECTIONS)
    ref = "suction" if side == "leading_edge" else side  # the paper's l: the suction side
    width = blade.section(float(heights[N_SECTIONS // 2])).part_length(ref) / 3.5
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
    rows = {"method": [], "copy": [], "own": [], "skip": [], "floor": []}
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
        rows["floor"].append(_gap_error(blade, defect, rep.height,
                                        _whole_fit(blade, defect, rep.height, noise, seed)))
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
        for side in ("pressure", "suction", "leading_edge"):
            cases.append((name, side, (4, 9)))
        cases.append((name, "pressure", (8, 12)))  # one-sided: the band reaches the tip
    out = []
    print(f"{'preset':<11}{'side':<9}{'band':<7}{'method':>9}{'copy':>9}{'own':>9}{'skip':>9}{'floor':>9}"
          f"{'unc':>8}{'s':>6}   (max |dev| in the damaged stretch, µm)")
    for name, side, band in cases:
        r = run_case(name, side, band)
        out.append(r)
        e = r["errors"]
        print(f"{name:<11}{side:<9}{band[0]}-{band[1]:<5}"
              + "".join(f"{e[k]['max'] * 1000:>9.1f}" for k in ("method", "copy", "own", "skip", "floor"))
              + f"{r['uncertainty_max'] * 1000:>8.1f}{r['seconds']:>6.1f}")
        sys.stdout.flush()
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "repair.json").write_text(json.dumps({"units": "mm", "cases": out}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
