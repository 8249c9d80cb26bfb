"""Method comparison on the same cases (issue 6, item 2).

Cases: every preset x a pressure-side, suction-side and leading-edge defect, on the paper's layout
(12 sections, 4-9 defective, l / l0 = 3.5 on a side; a leading-edge erosion 3 / 6 / 6 mm wide as
in bench_deformation; the paper's density, 1 µm noise; ``bench_sweeps.Case``). Methods, each a
call of :func:`bladerepair.repair.repair_blade` on the same measurement:

``loft``              the default: ``prior="loft"`` (gaps filled from the height trend of 2 + 2
                      intact sections, then interpolated); the deformation mode does not change
                      its sections when intact sections bound the band (the chains only give
                      the uncertainty), so it is run once, with the default mode;
``<mode> 2-way``      ``prior="chains"``: chains from the intact section below (upwards) and above
                      (downwards), blended by height, deformed once more; mode in paper,
                      least-norm, smooth;
``<mode> 1-way``      ``two_way=False``: the chain from below only (the paper's section 7);
``paper@1µm ...``     the paper mode with ``Tolerances(deformation=1e-3)``: at the default 0.1 µm
                      its Kaczmarz-like sweeps do not converge and ``deform`` raises (FitError),
                      at the CMM's 1 µm they stop, so its accuracy can be measured.

Baselines on the same measured points (as bench_repair): ``copy`` (the intact section below,
registered to the damaged points, not deformed), ``own`` (the damaged section's own points
interpolated across the gap), ``skip`` (the loft of the intact sections, cut at the height), and
``floor``: the same section measured intact (all its planned points, same noise level) and fitted
with ``fit_section``, the limit of measuring and interpolating.

Error: ``bench_sweeps.gap_error`` (largest and RMS in-plane deviation from the exact design over
the damaged stretch), worst / pooled over the band. A method that raises is recorded as failed with
its message. Writes ``bench/results/methods.json``, ``bench/results/methods.png`` (grouped bars,
log y) and prints the table. ``--quick``: the compressor's pressure case, into results/quick/.
Run: ``.venv/bin/python bench/bench_methods.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

from bench_sweeps import (  # noqa: E402
    GOAL_MAX_ERROR,
    PAPER_MAX_ERROR,
    PRESETS,
    RESULTS,
    SAMPLES,
    Case,
    band_errors,
    code_state,
    read_case,
    write_results,
)
from bladerepair import bspline  # noqa: E402
from bladerepair.features import point_features, section_features  # noqa: E402
from bladerepair.registration import register  # noqa: E402
from bladerepair.repair import repair_blade  # noqa: E402
from bladerepair.section import find_gaps, fit_section, order_points  # noqa: E402
from bladerepair.surface import loft  # noqa: E402
from bladerepair.synth import measure  # noqa: E402
from bladerepair.synth.cmm import plan_section  # noqa: E402
from bladerepair.tolerances import Tolerances  # noqa: E402

SIDES = ("pressure", "suction", "leading_edge")
RELAXED = Tolerances(deformation=1e-3)
MODES = ("paper", "least-norm", "smooth")
METHODS = {
    "loft": dict(prior="loft"),  # the default
    **{f"{m} 2-way": dict(mode=m, prior="chains", two_way=True) for m in MODES},
    **{f"{m} 1-way": dict(mode=m, two_way=False) for m in MODES},
    # the paper's sweeps stop short of the 0.1 µm tolerance (FitError); at 1 µm (the CMM noise)
    # they converge, so their accuracy can be shown
    "paper@1µm 2-way": dict(mode="paper", prior="chains", two_way=True, tol=RELAXED),
    "paper@1µm 1-way": dict(mode="paper", two_way=False, tol=RELAXED),
}
BASELINES = ("copy", "own", "skip", "floor")


def baselines(blade, defect, result, case: Case) -> dict:
    """The bench_repair baselines and the intact-measurement floor on one repair's sections."""
    reps = result.sections
    intact = [r for r in reps if r.status == "intact"]
    band = [r for r in reps if r.status == "repaired"]
    below = max((r for r in intact if r.section_id < band[0].section_id),
                key=lambda r: r.section_id)
    skip = loft([r.section for r in intact], result.frame)
    u = np.linspace(0.0, 1.0, SAMPLES, endpoint=False)
    rows = {k: [] for k in BASELINES}
    for rep in band:
        pts = rep.measured
        reg = register(below.section.curve, section_features(below.section), pts,
                       point_features(pts, find_gaps(pts)))
        rows["copy"].append((rep.height, reg.apply_curve(below.section.curve)(u)))
        rows["own"].append((rep.height, bspline.interpolate_closed(pts)(u)))
        iso = skip.iso_v(rep.height)
        uu = np.linspace(*bspline.domain(iso), SAMPLES, endpoint=False)
        rows["skip"].append((rep.height, result.frame.to_plane(iso(uu))[0]))
        section = blade.section(rep.height)
        counts, _, _ = plan_section(section, points_per_part="density", defect=defect)
        whole = measure(blade, [rep.height], points_per_part=counts, noise=case.noise,
                        rng=case.seed + rep.section_id).points[:, :2]
        fit = fit_section(whole[order_points(whole)], height=rep.height)
        rows["floor"].append((rep.height, fit.sample(SAMPLES)))
    return {k: band_errors(blade, defect, v) for k, v in rows.items()}


def _options(options: dict) -> dict:
    return {k: (f"deformation={v.deformation:g} mm" if isinstance(v, Tolerances) else v)
            for k, v in options.items()}


def run_case(case: Case, methods=METHODS) -> dict:
    out = {"preset": case.preset, "side": case.side, "methods": {}}
    with tempfile.TemporaryDirectory() as tmp:
        blade, defect, heights, info, m = read_case(case, Path(tmp))
    out.update(info)
    first = None
    for name, options in methods.items():
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            result = repair_blade(m, **options)
        except Exception as exc:
            out["methods"][name] = {"error": f"{type(exc).__name__}: {exc}",
                                    "options": _options(options)}
            continue
        row = band_errors(blade, defect, [(r.height, r.section.sample(SAMPLES))
                                          for r in result.repaired])
        row.update(options=_options(options), seconds=time.perf_counter() - t0,
                   cpu_seconds=time.process_time() - c0)
        out["methods"][name] = row
        first = first or result
    if first is not None:
        t0 = time.perf_counter()
        out["methods"].update(baselines(blade, defect, first, case))
        out["baseline_seconds"] = time.perf_counter() - t0
    return out


COLOURS = {
    "loft": "black",
    "paper 2-way": "#b2182b", "paper 1-way": "#ef8a62",
    "paper@1µm 2-way": "#d6604d", "paper@1µm 1-way": "#fddbc7",
    "least-norm 2-way": "#1b7837", "least-norm 1-way": "#a6dba0",
    "smooth 2-way": "#2166ac", "smooth 1-way": "#92c5de",
    "copy": "#8c510a", "own": "#d8b365", "skip": "#bababa", "floor": "#404040",
}


def plot(cases: list, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(METHODS) + list(BASELINES)
    fig, ax = plt.subplots(figsize=(max(8.0, 1.5 * len(cases) + 4), 5.0))
    width = 0.85 / len(names)
    vals = [r["max"] for c in cases for r in c["methods"].values() if r.get("max")]
    bottom = 0.5 * min(vals) * 1000 if vals else 1.0
    for j, name in enumerate(names):
        x, y, fails = [], [], []
        for i, c in enumerate(cases):
            r = c["methods"].get(name, {})
            xi = i - 0.425 + (j + 0.5) * width
            if r.get("max") is not None:
                x.append(xi)
                y.append(r["max"] * 1000)
            else:
                fails.append(xi)
        colour = COLOURS.get(name, "grey")
        ax.bar(x, y, width, color=colour, edgecolor="k", linewidth=0.3, label=name)
        if fails:  # a failed method: a red cross at the foot of its slot
            ax.plot(fails, [bottom * 1.2] * len(fails), "x", color="red", ms=5, mew=1.5)
    ax.plot([], [], "x", color="red", label="failed (raised)")
    ax.axhline(PAPER_MAX_ERROR * 1000, color="k", lw=0.8, ls=":", label="paper 25 µm")
    ax.axhline(GOAL_MAX_ERROR * 1000, color="grey", lw=0.8, ls="-.", label="goal 5 µm")
    ax.set_yscale("log")
    ax.set_ylim(bottom=bottom)
    ax.set_xticks(range(len(cases)))
    ax.set_xticklabels([f"{c['preset']}\n{c['side'].replace('_', ' ')}" for c in cases], fontsize=8)
    ax.set_ylabel("largest deviation in the damaged stretch (µm)")
    ax.set_title("repair methods and baselines, 12 sections, 4-9 defective, 1 µm noise")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the compressor pressure case only")
    args = ap.parse_args(argv)
    cases = ([Case("compressor", "pressure")] if args.quick else
             [Case(name, side) for name in PRESETS for side in SIDES])
    out_dir = RESULTS / "quick" if args.quick else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    code_start = code_state()
    names = list(METHODS) + list(BASELINES)
    rows = []
    for case in cases:
        rows.append(run_case(case))
        print(f"  {case.preset} {case.side}: done ({time.perf_counter() - t_start:.0f} s)", flush=True)
    short = {"compressor": "comp", "turbine": "turb", "fan": "fan",
             "pressure": "PS", "suction": "SS", "leading_edge": "LE"}
    heads = [f"{short[r['preset']]} {short[r['side']]}" for r in rows]
    for key, scale, fmt in (("max", 1000, ".1f"), ("rms", 1000, ".2f")):
        print(f"\n{key} deviation in the damaged stretch (µm); fail = the method raised")
        print(f"{'method':<18}" + "".join(f"{h:>9}" for h in heads))
        for n in names:
            cells = "".join(f"{'fail':>9}" if r["methods"][n].get(key) is None
                            else f"{r['methods'][n][key] * scale:>9{fmt}}" for r in rows)
            print(f"{n:<18}" + cells)
    print("\nfailures:")
    for r in rows:
        for n, m in r["methods"].items():
            if "error" in m:
                print(f"  {r['preset']} {r['side']} {n}: {m['error'][:200]}")
    # how often each method is best, and its worst case
    summary = {}
    for n in names:
        vals = [r["methods"][n].get("max") for r in rows]
        ok = [v for v in vals if v is not None]
        summary[n] = {"failed": len(vals) - len(ok), "worst": max(ok) if ok else None,
                      "median": float(np.median(ok)) if ok else None}
    print("\n" + f"{'method':<18}{'failed':>7}{'median':>9}{'worst':>9}  (µm)")
    for n, s in summary.items():
        print(f"{n:<18}{s['failed']:>7}"
              + (f"{s['median'] * 1000:>9.1f}{s['worst'] * 1000:>9.1f}" if s["worst"] else ""))
    doc = {"units": "mm", "quick": args.quick, "machine": platform.platform(),
           "methods": {n: _options(o) for n, o in METHODS.items()}, "baselines": list(BASELINES),
           "cases": rows, "summary": summary, "code_start": code_start}
    plot(rows, out_dir / "methods.png")
    write_results(doc, out_dir / "methods.json", t_start, also=" and methods.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
