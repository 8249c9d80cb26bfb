"""Benchmark of the deformation modes: which one fills a defect gap closest to the design?

For each synthetic preset and height step dh, the reference is the intact section at h1, measured
by the simulated CMM and interpolated (closed quintic); the target is the exact section at
h2 = h1 + dh, measured with the same plan (the paper's density criterion, l / l0 = 3.5: 21 points
on the defective side, 1 µm noise) minus the points in a gap of width l0 at the middle of the
suction or pressure side. The reference is registered to the target's points (coarse from the
exact O1, O2 of both sections, then precise) and deformed through them by every mode. Reported,
in micrometres: the largest distance of the exact target from the repaired curve inside the gap
(``gap``) and outside it (``outside``), the largest residual at the measured points after
re-projection (``resid``), the sweeps (paper mode), the time, and ``floor``, the error of the
same plan interpolated without a gap (what no deformation can beat outside the gap).

Run: ``.venv/bin/python bench/bench_deformation.py [--quick]``; writes
``bench/results/deformation.json`` and prints the table and, per mode, the median and worst gap
error over all cases.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from bladerepair import bspline
from bladerepair.deformation import Correspondence, DeformMode, Gamma, deform
from bladerepair.errors import BladeRepairError
from bladerepair.registration import register
from bladerepair.synth import Defect, measure, preset
from bladerepair.tolerances import Tolerances

#: The variants measured: label -> keyword arguments of ``deform``.
VARIANTS: dict[str, dict] = {
    "paper basis": dict(mode=DeformMode.PAPER, gamma=Gamma.BASIS),
    "paper basis reproj": dict(mode=DeformMode.PAPER, gamma=Gamma.BASIS, reproject=True),
    "paper basis 3 sweeps": dict(mode=DeformMode.PAPER, gamma=Gamma.BASIS, max_sweeps=3),
    "paper hat": dict(mode=DeformMode.PAPER, gamma=Gamma.HAT),
    "paper gaussian": dict(mode=DeformMode.PAPER, gamma=Gamma.GAUSSIAN),
    "least-norm": dict(mode=DeformMode.LEAST_NORM),
    "smooth r2": dict(mode=DeformMode.SMOOTH, energy_order=2),
    "smooth r3": dict(mode=DeformMode.SMOOTH, energy_order=3),
    "smooth r2 closest": dict(mode=DeformMode.SMOOTH, correspondence=Correspondence.CLOSEST),
    "least-norm closest": dict(mode=DeformMode.LEAST_NORM, correspondence=Correspondence.CLOSEST),
}
QUICK = ("paper basis", "least-norm", "smooth r2", "smooth r3", "smooth r2 closest")


class _Features:
    """Duck-typed features for the coarse registration: the exact edge centres."""

    def __init__(self, f):
        self.le_center = f.le_center
        self.te_center = f.te_center
        self.chord_direction = f.chord_direction
        self.max_thickness_direction = None
        self.centroid = None


def _case(name: str, dh: float, side: str, seed: int, labels) -> dict:
    blade = preset(name)
    lo, hi = blade.span
    h1 = lo + 0.4 * (hi - lo)
    h2 = h1 + dh
    section2 = blade.section(h2)
    width = section2.part_length(side) / 3.5
    defect = Defect(side, 0.5, width, heights=(h2, h2))
    m = measure(blade, [h1, h2], points_per_part="density", defect=defect, rng=seed)
    ref_rows, tgt_rows = m.rows(1), m.rows(2)
    ref_pts = m.points[ref_rows, :2][np.argsort(m.s[ref_rows])]
    q = m.points[tgt_rows, :2]
    reference = bspline.interpolate_closed(ref_pts)
    # the floor: the target's plan, all points, no noise
    full = measure(blade, [h2], points_per_part=m.plans[1].counts, noise=0.0)
    floor_curve = bspline.interpolate_closed(full.points[np.argsort(full.s), :2])

    s = np.arange(20000) / 20000
    exact = section2.point2d(s)
    in_gap = defect.mask(section2, s)
    floor = bspline.project_points(floor_curve, exact).distance

    f1, f2 = m.sections[0].features(), section2.features()
    reg = register(reference, _Features(f1), q, _Features(f2), tol=Tolerances())
    moved = reg.apply_curve(reference)
    base = bspline.project_points(moved, exact).distance
    row = dict(
        preset=name, dh=dh, side=side, seed=seed, n_points=int(len(q)),
        n_control=int(bspline.n_control_points(reference)), gap_width=float(width),
        n_gap=int(m.plans[1].n_removed), registration_rms_um=1e3 * reg.rms,
        registration_iterations=reg.iterations,
        floor_um=1e3 * float(floor.max()), registered_gap_um=1e3 * float(base[in_gap].max()),
        modes={},
    )
    for label in labels:
        kwargs = VARIANTS[label]
        t0 = time.perf_counter()
        try:
            out = deform(moved, q, check=False, **kwargs)
            err = bspline.project_points(out.curve, exact).distance
            ok = bool(out.max_residual < Tolerances().deformation)
            result = dict(
                gap_um=1e3 * float(err[in_gap].max()),
                outside_um=1e3 * float(err[~in_gap].max()),
                resid_um=1e3 * out.max_residual,
                iterations=out.iterations,
                ok=ok,
                knots_kept=bool(np.array_equal(out.curve.t, reference.t)),
            )
        except (BladeRepairError, np.linalg.LinAlgError, FloatingPointError) as exc:
            result = dict(gap_um=math.inf, outside_um=math.inf, resid_um=math.inf,
                          iterations=0, ok=False, error=str(exc)[:120])
        result["seconds"] = time.perf_counter() - t0
        for key in ("gap_um", "outside_um", "resid_um"):
            if not math.isfinite(result[key]):
                result[key] = None  # JSON has no inf
        row["modes"][label] = result
    return row


def _fmt(x, width=8) -> str:
    if x is None:
        return f"{'fail':>{width}}"
    return f"{x:{width}.1f}" if x < 1e5 else f"{x:{width}.1e}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases and modes")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "deformation.json"))
    args = parser.parse_args(argv)
    np.seterr(all="ignore")  # the diverging paper laws overflow on purpose
    labels = QUICK if args.quick else tuple(VARIANTS)
    steps = (5.0,) if args.quick else (3.0, 5.0, 10.0)
    sides = ("suction",) if args.quick else ("suction", "pressure")
    rows = []
    for name in ("compressor", "turbine", "fan"):
        for dh in steps:
            for side in sides:
                rows.append(_case(name, dh, side, seed=1, labels=labels))
                r = rows[-1]
                print(f"# {name} dh={dh:g} {side}: N={r['n_points']} n_c={r['n_control']} "
                      f"gap={r['gap_width']:.2f} mm ({r['n_gap']} points) floor={r['floor_um']:.1f} "
                      f"registered-only gap={r['registered_gap_um']:.1f} µm", file=sys.stderr)

    head = f"{'preset':10s} {'dh':>4s} {'side':8s} {'mode':22s} {'gap':>8s} {'outside':>8s} {'resid':>8s} {'iter':>5s} {'ms':>7s}"
    print(head)
    print("-" * len(head))
    for r in rows:
        for label, res in r["modes"].items():
            print(f"{r['preset']:10s} {r['dh']:4g} {r['side']:8s} {label:22s} {_fmt(res['gap_um'])} "
                  f"{_fmt(res['outside_um'])} {_fmt(res['resid_um'])} {res['iterations']:5d} "
                  f"{1e3 * res['seconds']:7.1f}")
    print()
    print(f"{'mode':22s} {'median gap':>11s} {'worst gap':>10s} {'met tol':>8s}   (µm, over {len(rows)} cases)")
    summary = {}
    for label in labels:
        gaps = [r["modes"][label]["gap_um"] for r in rows]
        met = sum(r["modes"][label]["ok"] for r in rows)
        finite = [g for g in gaps if g is not None]
        med = float(np.median(finite)) if finite else None
        worst = max(finite) if len(finite) == len(gaps) else None
        summary[label] = dict(median_gap_um=med, worst_gap_um=worst, met_tolerance=met, cases=len(rows))
        print(f"{label:22s} {_fmt(med, 11)} {_fmt(worst, 10)} {met:4d}/{len(rows)}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(cases=rows, summary=summary), indent=1))
    print(f"\nwritten {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
