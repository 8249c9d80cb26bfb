"""Benchmark of the defect repair in the realistic pipeline: simulate -> read -> repair_blade.

Every case is a synthetic blade (``bladerepair.synth`` presets) measured by the simulated CMM with
the paper's density criterion (``--density``: the part carrying the defect gets m = m_min + 0.15
(m_max - m_min) points, the other parts the same spacing, so the counts change by 1-2 from section
to section with the part lengths), written to a measurement file, read back and repaired by
:func:`bladerepair.repair.repair_blade`: intact sections fitted from their noisy points, defective
ones registered and deformed in chains from the intact sections below and above, each repaired
section the reference of the next, finished per ``prior``. Reported per case, in micrometres, the
largest distance of the exact design from the repaired curves:

``gap``
    over the damaged stretch (``Defect.mask`` on the design), worst section of the band;
``outside``
    over the rest of the defective sections (the interpolation limit of the measured points);
``resid``
    the largest distance of a measured point from its repaired curve (the requirement: 0.1 µm);
``up`` / ``down``
    ``gap`` of the two chains alone (the paper's method, one neighbour each), worst section.

Variants (``--variants``): ``loft`` (default ``prior="loft"``: gaps filled from the loft through the
intact sections either side, then interpolated), ``chains`` (``prior="chains"``: the chains
blended by height and deformed). The case set: three presets x three defect sides (suction,
pressure, leading edge) at 3, 5 and 10 mm spacing with 3 defective sections and 1 µm noise, and at
5 mm with 1 or 6 defective sections and with 0 or 5 µm noise. The band sits in the middle of the
span, with two intact sections on each side where the span allows (``sides`` column: ``2+2``,
``1+1``, or ``1+0`` for a band at the tip or root).

Run: ``.venv/bin/python bench/bench_deformation.py [--quick] [--variants loft,chains]``; writes
``bench/results/deformation.json`` and prints the table and, per variant, the median and worst
gap error (all cases, and the cases with two intact sections each side).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from bladerepair import bspline
from bladerepair.errors import BladeRepairError
from bladerepair.io.measurement import read_measurements
from bladerepair.repair import repair_blade
from bladerepair.section import find_gaps, fit_section, order_points
from bladerepair.synth import Defect, preset, simulate_to_files

#: Defect width per preset and side (mm): the paper's l / l0 = 3.5 on a side; a leading-edge
#: erosion about twice the edge arc.
WIDTH = {
    ("compressor", "suction"): 9.0, ("compressor", "pressure"): 9.0,
    ("compressor", "leading_edge"): 3.0,
    ("turbine", "suction"): 15.0, ("turbine", "pressure"): 12.0, ("turbine", "leading_edge"): 6.0,
    ("fan", "suction"): 18.0, ("fan", "pressure"): 18.0, ("fan", "leading_edge"): 6.0,
}
PRESETS = ("compressor", "turbine", "fan")
SIDES = ("suction", "pressure", "leading_edge")
MAX_SECTIONS = 14


def case_set(quick: bool) -> list[dict]:
    """The cases: (preset, side, spacing dh, defective sections, noise)."""
    out = []
    steps = (5.0,) if quick else (3.0, 5.0, 10.0)
    for dh in steps:
        for name in PRESETS:
            for side in SIDES:
                out.append(dict(preset=name, side=side, dh=dh, n_defective=3, noise=0.001))
    if not quick:
        for n_def, noise in ((1, 0.001), (6, 0.001), (3, 0.0), (3, 0.005)):
            for name in PRESETS:
                for side in SIDES:
                    out.append(dict(preset=name, side=side, dh=5.0, n_defective=n_def, noise=noise))
    return out


def _heights(blade, dh: float, n_def: int) -> tuple[np.ndarray, tuple[int, int]]:
    """Section heights dh apart round the middle of the span, and the defective ids (1-based)."""
    lo, hi = blade.span
    n = min(int(math.floor(0.9 * (hi - lo) / dh)) + 1, max(MAX_SECTIONS, n_def + 4))
    heights = 0.5 * (lo + hi) + dh * (np.arange(n) - (n - 1) / 2)
    first = max(1, (n - n_def) // 2 + 1)
    return heights, (first, min(n, first + n_def - 1))


def _errors(blade, defect, height, curve, points) -> tuple[float, float, float]:
    """(gap, outside, residual) in µm of one repaired section against the exact design."""
    section = blade.section(height)
    s = np.arange(8000) / 8000
    dist = bspline.project_points(curve, section.point2d(s)).distance
    in_gap = defect.mask(section, s)
    resid = bspline.project_points(curve, points).distance.max()
    return 1e3 * float(dist[in_gap].max()), 1e3 * float(dist[~in_gap].max()), 1e3 * float(resid)


def _chain_gaps(m, blade, defect) -> dict:
    """The paper's chains alone (no blend): worst gap error of the up and the down chain."""
    from bladerepair.features import point_features
    from bladerepair.repair import _chain
    from bladerepair.tolerances import Tolerances

    uv = [m.frame.to_plane(p)[0] for p in m.points]
    ordered = [u[order_points(u)] for u in uv]
    gaps = [tuple(find_gaps(o)) for o in ordered]
    band = [i for i, s in enumerate(m.status) if s == "defective"]
    out = {}
    for label, ref, idx in (("up", band[0] - 1, band), ("down", band[-1] + 1, band[::-1])):
        if not 0 <= ref < len(ordered):
            out[label] = None
            continue
        try:
            start = fit_section(ordered[ref], height=float(m.heights[ref]))
            res = _chain(start, [ordered[b] for b in idx],
                         [point_features(ordered[b], gaps[b]) for b in idx],
                         mode="smooth", tol=Tolerances())
            out[label] = max(_errors(blade, defect, float(m.heights[b]), sec.curve, ordered[b])[0]
                             for b, (sec, _, _) in zip(idx, res, strict=True))
        except (BladeRepairError, np.linalg.LinAlgError) as exc:
            out[label] = None
            out[f"{label}_error"] = str(exc)[:120]
    return out


def run_case(spec: dict, variants, *, chains: bool) -> dict:
    blade = preset(spec["preset"])
    heights, ids = _heights(blade, spec["dh"], spec["n_defective"])
    defect = Defect(spec["side"], 0.5, WIDTH[(spec["preset"], spec["side"])], sections=ids)
    row = dict(spec, sections=len(heights), defective=list(ids), results={})
    below = ids[0] - 1
    above = len(heights) - ids[1]
    row["sides"] = f"{min(below, 2)}+{min(above, 2)}" if below and above else "1+0"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.csv"
        simulate_to_files(path, blade=blade, heights=heights, defect=defect,
                          points_per_part="density", noise=spec["noise"], seed=1)
        m = read_measurements(path)
    for variant in variants:
        t0 = time.perf_counter()
        try:
            res = repair_blade(m, prior=variant)
            errs = [_errors(blade, defect, s.height, s.section.curve, s.measured)
                    for s in res.sections if s.status == "repaired"]
            row["results"][variant] = dict(
                gap_um=max(e[0] for e in errs), outside_um=max(e[1] for e in errs),
                resid_um=max(e[2] for e in errs), per_section_gap_um=[e[0] for e in errs])
        except (BladeRepairError, np.linalg.LinAlgError) as exc:
            row["results"][variant] = dict(gap_um=None, outside_um=None, resid_um=None,
                                           error=str(exc)[:160])
        row["results"][variant]["seconds"] = time.perf_counter() - t0
    if chains:
        row["chains"] = _chain_gaps(m, blade, defect)
    return row


def _fmt(x, width=7) -> str:
    if x is None:
        return f"{'fail':>{width}}"
    return f"{x:{width}.1f}" if x < 1e5 else f"{x:{width}.1e}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 mm spacing only, 9 cases")
    parser.add_argument("--variants", default="loft,chains")
    parser.add_argument("--no-chains", action="store_true", help="skip the single-chain columns")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "deformation.json"))
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    variants = tuple(args.variants.split(","))
    rows = []
    head = (f"{'preset':10s} {'side':12s} {'dh':>4s} {'n':>2s} {'noise':>5s} {'sides':5s} "
            + " ".join(f"{v + ' gap':>11s} {'outside':>7s} {'resid':>7s}" for v in variants)
            + ("" if args.no_chains else f" {'up':>7s} {'down':>7s}"))
    print(head)
    print("-" * len(head))
    for spec in case_set(args.quick):
        r = run_case(spec, variants, chains=not args.no_chains)
        rows.append(r)
        line = (f"{r['preset']:10s} {r['side']:12s} {r['dh']:4g} {r['n_defective']:2d} "
                f"{1e3 * r['noise']:5.1f} {r['sides']:5s} ")
        for v in variants:
            res = r["results"][v]
            line += f" {_fmt(res['gap_um'], 10)} {_fmt(res['outside_um'])} "
            line += f"{res['resid_um']:7.1g}" if res["resid_um"] is not None else f"{'-':>7s}"
        if not args.no_chains:
            line += f" {_fmt(r['chains']['up'])} {_fmt(r['chains']['down'])}"
        print(line, flush=True)
    print()
    summary = {}
    for v in variants:
        for label, sel in (("all", rows), ("2+2", [r for r in rows if r["sides"] == "2+2"])):
            gaps = [r["results"][v]["gap_um"] for r in sel]
            finite = [g for g in gaps if g is not None]
            summary[f"{v} {label}"] = dict(
                cases=len(sel), failed=len(gaps) - len(finite),
                median_gap_um=float(np.median(finite)) if finite else None,
                worst_gap_um=max(finite) if finite else None,
                worst_resid_um=max((r["results"][v]["resid_um"] or 0.0) for r in sel) if sel else None)
    print(f"{'variant':16s} {'cases':>5s} {'failed':>6s} {'median gap':>11s} {'worst gap':>10s} "
          f"{'worst resid':>11s}   (µm)")
    for key, s in summary.items():
        print(f"{key:16s} {s['cases']:5d} {s['failed']:6d} {_fmt(s['median_gap_um'], 11)} "
              f"{_fmt(s['worst_gap_um'], 10)} {s['worst_resid_um']:11.2g}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(cases=rows, summary=summary), indent=1))
    print(f"\nwritten {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
