"""Accuracy maps of the repair against the exact design (issue 6, item 1).

One factor at a time around the paper's case (Lyu et al. 2017, section 7): 12 sections, a band of 6
defective ones (4-9), l / l0 = 3.5, the paper's density (``points_per_part="density"``: m =
m_min + 0.15 (m_max - m_min) on the part carrying the defect, m = 21 at l / l0 = 3.5), 1 µm CMM
noise, a pressure-side defect, on every preset (``compressor``, ``turbine``, ``fan``):

``ratio``       l / l0 in {2, 3, 4, 6, 8} (l = the pressure side's length at mid-span; m follows
                the density criterion, so it grows with l / l0 as the paper prescribes);
``points``      m = f * m_min on the defect part of every section, f in {0.5, 0.75, 1, 1.15, 1.5,
                2, 3, 4} (f = 1: m_min, f = 2: m_max, f = 4: 2 m_max), the other parts at the same
                spacing (the simulated CMM's floors: 7 points on an edge, 5 on a side). Each
                section is planned on its own lengths, as ``synth.cmm.plan_section`` does (inside
                the window f = 1 + fraction gives the library's counts exactly);
``defective``   1..10 defective sections, a band centred in 14 sections (2+ intact each side);
``spacing``     6, 10, 16, 24 sections over the span, the defect fixed in height (the heights of
                sections 4-9 of the 12-section case), so a denser layout also has more defective
                sections (2, 4, 6, 10);
``noise``       0, 1, 5 µm.

Error: the normal deviation of each repaired section curve (4000 samples) from the exact design
section at its height, over the damaged stretch (the defect's mask on the design; in the section
plane, as in ``bench_repair._gap_error``); "max" is the worst over the band, "rms" the RMS pooled
over the band's sections (mm). For the headline case also the lofted surface against the exact
design: the in-plane distance of every sample of the loft (``evaluation.sample_surface``, 400 round
each row, a row every 0.5 mm) from the exact design section at its height, inside the damaged patch
(rows between the first and last defective section, design foot in the defect) and outside it (the
intact surface and the sound part of the repaired sections).

Writes ``bench/results/sweeps.json`` and ``bench/results/sweep_<factor>.png`` (``--quick``:
compressor only, two values per factor, into ``bench/results/quick/``) and prints a table.
Run: ``.venv/bin/python bench/bench_sweeps.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass, replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402

from bladerepair.density import point_bounds  # noqa: E402
from bladerepair.evaluation import sample_surface  # noqa: E402
from bladerepair.io.measurement import read_measurements, write_measurements  # noqa: E402
from bladerepair.repair import repair_blade  # noqa: E402
from bladerepair.surface import loft  # noqa: E402
from bladerepair.synth import Defect, measure, preset  # noqa: E402
from bladerepair.synth.cmm import MIN_EDGE_POINTS, MIN_SIDE_POINTS  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PRESETS = ("compressor", "turbine", "fan")
#: The paper's layout: the defect's l0 and height range are taken from it.
PAPER_SECTIONS, PAPER_BAND = 12, (4, 9)
PAPER_MAX_ERROR = 0.025  # mm, Lyu et al. 2017, section 7
GOAL_MAX_ERROR = 0.005   # mm, issue 4
SAMPLES = 4000


def code_state() -> dict:
    """Git HEAD, whether src/ has uncommitted changes, and the newest src/ file time: the source
    is being changed while benchmarks run, so each result says which code it measured."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    src = root / "src" / "bladerepair"
    newest = max(src.rglob("*.py"), key=lambda f: f.stat().st_mtime)
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, text=True,
                              capture_output=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "src"], cwd=root, text=True,
                                    capture_output=True).stdout.strip())
    except OSError:
        head, dirty = None, None
    return {"git_head": head, "src_uncommitted_changes": dirty,
            "src_newest_file": str(newest.relative_to(root)),
            "src_newest_mtime": time.strftime("%Y-%m-%d %H:%M:%S",
                                              time.localtime(newest.stat().st_mtime))}


def write_results(doc: dict, path: Path, t_start: float, *, also: str = "") -> None:
    """Stamp a bench's result document (run time, load average, the code it ended on), write it
    as JSON and say so: the one ending of every bench that records its code state."""
    doc["seconds"] = time.perf_counter() - t_start
    doc["load_average_end"] = list(os.getloadavg())
    doc["code_end"] = code_state()
    path.write_text(json.dumps(doc, indent=1, default=float))
    print(f"\nwrote {path}{also} in {doc['seconds']:.0f} s")


# --- the cases ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One simulated measurement of a damaged blade."""

    preset: str = "compressor"
    side: str = "pressure"
    n_sections: int = PAPER_SECTIONS
    n_defective: int | None = 6                  # a band centred in the layout
    defect_heights: tuple[float, float] | None = None  # instead: the defect's height range (mm)
    ratio: float = 3.5                           # l / l0 on a side
    m_factor: float | None = None                # None: the library's density plan
    noise: float = 0.001
    seed: int = 0


def band_of(n_sections: int, n_defective: int) -> tuple[int, int]:
    """Ids (1-based, inclusive) of a band of ``n_defective`` sections centred in ``n_sections``;
    (4, 9) for the paper's 6 of 12."""
    first = (n_sections - n_defective) // 2 + 1
    return first, first + n_defective - 1


#: Width of a leading-edge erosion (mm), as in bench_deformation.py (l / l0 does not apply there).
LE_WIDTH = {"compressor": 3.0, "turbine": 6.0, "fan": 6.0}


def defect_width(blade, side: str, ratio: float) -> float:
    """l0: the mid-span side length over ``ratio`` (12-section layout, as bench_repair); for a
    leading-edge erosion :data:`LE_WIDTH`."""
    if side == "leading_edge":
        return LE_WIDTH[blade.name]
    mid = blade.section(float(blade.heights(PAPER_SECTIONS)[PAPER_SECTIONS // 2]))
    return mid.part_length(side) / ratio


def make_defect(case: Case, blade) -> Defect:
    width = defect_width(blade, case.side, case.ratio)
    if case.defect_heights is not None:
        return Defect(case.side, center=0.5, width=width, heights=case.defect_heights)
    return Defect(case.side, center=0.5, width=width,
                  sections=band_of(case.n_sections, case.n_defective))


def paper_defect_heights(blade) -> tuple[float, float]:
    h = blade.heights(PAPER_SECTIONS)
    return float(h[PAPER_BAND[0] - 1]), float(h[PAPER_BAND[1] - 1])


def _counts(section, defect: Defect, factor: float) -> dict[str, int]:
    """Points per part with m = factor * m_min on the defect part (the CMM plan's rule otherwise:
    the same spacing on the other parts, floors on edges and sides)."""
    ref = "suction" if defect.side.value == "leading_edge" else defect.side.value
    lengths = {n: section.part_length(n) for n in section.part_names}
    bounds = point_bounds(lengths[ref], defect.width, degree=5)
    m = round(factor * bounds.m_min)
    if factor >= 1.0:
        m = max(m, bounds.m_min_int)
    if factor <= 2.0:
        m = min(m, bounds.m_max_int)
    m = max(m, 3)
    spacing = lengths[ref] / (m - 1)
    counts = {}
    for name, length in lengths.items():
        least = MIN_EDGE_POINTS if name.endswith("edge") else MIN_SIDE_POINTS
        counts[name] = m if name == ref else max(round(length / spacing) + 1, least)
    return counts


def simulate(case: Case, path: Path):
    """Measure the case's blade into ``path``; (blade, defect, heights, plan info)."""
    blade = preset(case.preset)
    heights = blade.heights(case.n_sections)
    defect = make_defect(case, blade)
    ids = np.arange(1, case.n_sections + 1)
    if case.m_factor is None:
        sim = measure(blade, heights, points_per_part="density", defect=defect, noise=case.noise,
                      rng=case.seed)
        sid, pts, status = sim.section_ids, sim.points, list(sim.status)
    else:
        parts = []
        for k, (i, h) in enumerate(zip(ids, heights, strict=True)):
            section = blade.section(float(h))
            hit = defect.applies(float(h), int(i))
            s = measure(blade, [h], points_per_part=_counts(section, defect, case.m_factor),
                        defect=defect if hit else None, noise=case.noise,
                        rng=1000 * case.seed + k, section_ids=[int(i)])
            parts.append(s)
        sid = np.concatenate([s.section_ids for s in parts])
        pts = np.concatenate([s.points for s in parts])
        status = [x for s in parts for x in s.status]
    write_measurements(path, sid, pts, status=status)
    mid = blade.section(float(heights[len(heights) // 2]))
    ref = "suction" if case.side == "leading_edge" else case.side
    bounds = point_bounds(mid.part_length(ref), defect.width, degree=5)
    counts = _counts(mid, defect, case.m_factor if case.m_factor is not None else 1.15)
    info = {"l0": defect.width, "l_over_l0": mid.part_length(ref) / defect.width,
            "m_min": bounds.m_min, "m_max": bounds.m_max, "m_mid_section": counts[ref],
            "spacing_mm": float(np.diff(heights).mean()) if len(heights) > 1 else None,
            "n_points": int(len(pts))}
    if case.m_factor is None:  # the library's own plan at mid-span
        plan = sim.plans[len(heights) // 2]
        info["m_mid_section"] = int(plan.counts[ref])
    return blade, defect, heights, info


def gap_error(blade, defect, height, curve_points) -> tuple[float, float]:
    """Max and RMS |deviation| (mm) of curve samples whose design foot lies in the defect
    (the error measure of bench_repair)."""
    design = blade.section(height)
    s, dist = design.project(curve_points)
    d = np.abs(dist[defect.mask(design, s)])
    if d.size == 0:
        return float("nan"), float("nan")
    return float(d.max()), float(np.sqrt(np.mean(d**2)))


def band_errors(blade, defect, sections) -> dict:
    """Worst max and pooled RMS of ``gap_error`` over (height, (N, 2) curve samples) pairs."""
    rows = [gap_error(blade, defect, h, p) for h, p in sections]
    rows = [r for r in rows if np.isfinite(r[0])]
    if not rows:
        return {"max": None, "rms": None, "per_section_max": []}
    return {"max": max(r[0] for r in rows),
            "rms": float(np.sqrt(np.mean([r[1] ** 2 for r in rows]))),
            "per_section_max": [r[0] for r in rows]}


def read_case(case: Case, tmp: Path):
    path = tmp / f"{case.preset}.csv"
    blade, defect, heights, info = simulate(case, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = read_measurements(path)
    return blade, defect, heights, info, m


def surface_errors(blade, defect, result, heights) -> dict:
    """Loft of the repaired sections against the exact design, inside and outside the patch."""
    surface = loft([r.section for r in result.sections], result.frame)
    pts, (_, v) = sample_surface(surface, n_u=400)
    uv, _ = result.frame.to_plane(pts)
    band = [r.height for r in result.sections if r.status == "repaired"]
    lo, hi = min(band), max(band)
    dist = np.empty(len(v))
    inside = np.zeros(len(v), bool)
    for h in np.unique(v):
        rows = np.flatnonzero(v == h)
        design = blade.section(float(np.clip(h, *blade.span)))
        s, d = design.project(uv[rows])
        dist[rows] = np.abs(d)
        if lo - 1e-9 <= h <= hi + 1e-9:
            inside[rows] = defect.mask(design, s)

    def stats(mask):
        d = dist[mask]
        return {"max": float(d.max()), "rms": float(np.sqrt(np.mean(d**2))), "n_points": int(d.size)}

    return {"inside_patch": stats(inside), "outside_patch": stats(~inside), "whole": stats(inside | ~inside),
            "n_u_loft": int(surface.control_points.shape[0])}


def run_case(case: Case, *, surface=False, **repair_options) -> dict:
    out = {"case": asdict(case), "repair_options": repair_options}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            blade, defect, heights, info, m = read_case(case, Path(tmp))
        except Exception as exc:  # a case the simulator refuses (e.g. too wide a defect)
            out["error"] = f"simulate: {type(exc).__name__}: {exc}"
            return out
    out.update(info)
    out["n_defective"] = int(sum(s == "defective" for s in m.status))
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        result = repair_blade(m, **repair_options)
    except Exception as exc:
        out["error"] = f"repair: {type(exc).__name__}: {exc}"
        return out
    out["seconds"], out["cpu_seconds"] = time.perf_counter() - t0, time.process_time() - c0
    out["errors"] = band_errors(blade, defect, [(r.height, r.section.sample(SAMPLES))
                                                for r in result.repaired])
    unc = [r.uncertainty for r in result.repaired if r.uncertainty is not None]
    out["uncertainty_max"] = max(unc) if unc else None
    if surface:
        out["surface"] = surface_errors(blade, defect, result, heights)
    return out


# --- the sweeps -----------------------------------------------------------------------------

FACTORS = {
    "ratio": ("l / l0", [2, 3, 4, 6, 8]),
    "points": ("m / m_min on the defect part", [0.5, 0.75, 1.0, 1.15, 1.5, 2.0, 3.0, 4.0]),
    "defective": ("defective sections (of 14)", list(range(1, 11))),
    "spacing": ("sections over the span", [6, 10, 16, 24]),
    "noise": ("CMM noise (µm)", [0.0, 1.0, 5.0]),
}


def case_for(factor: str, value, name: str) -> Case:
    base = Case(preset=name)
    if factor == "ratio":
        return replace(base, ratio=float(value))
    if factor == "points":
        return replace(base, m_factor=float(value))
    if factor == "defective":
        return replace(base, n_sections=14, n_defective=int(value))
    if factor == "spacing":
        return replace(base, n_sections=int(value), n_defective=None,
                       defect_heights=paper_defect_heights(preset(name)))
    if factor == "noise":
        return replace(base, noise=float(value) * 1e-3)
    raise ValueError(factor)


def _um(x):
    return "  fail" if x is None else f"{x * 1000:6.1f}"


def plot(results: dict, out_dir: Path, presets) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    colours = dict(zip(PRESETS, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for factor, (label, _) in FACTORS.items():
        rows = results["sweeps"].get(factor)
        if not rows:
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for name in presets:
            pts = [(r["x"], r["errors"]["max"], r["errors"]["rms"]) for r in rows
                   if r["case"]["preset"] == name and r.get("errors", {}).get("max") is not None]
            if not pts:
                continue
            x, mx, rms = (np.array(a, dtype=float) for a in zip(*pts, strict=True))
            ax.plot(x, mx * 1000, "o-", color=colours[name], label=f"{name} max")
            ax.plot(x, rms * 1000, "s--", color=colours[name], alpha=0.7, label=f"{name} RMS")
            failed = [r["x"] for r in rows if r["case"]["preset"] == name and "error" in r]
            if failed:
                ax.plot(failed, [PAPER_MAX_ERROR * 1000] * len(failed), "x", color=colours[name],
                        ms=10, label=f"{name} failed")
        ax.axhline(PAPER_MAX_ERROR * 1000, color="k", lw=0.8, ls=":", label="paper 25 µm")
        ax.axhline(GOAL_MAX_ERROR * 1000, color="grey", lw=0.8, ls="-.", label="goal 5 µm")
        if factor == "points":
            for xv in (1.0, 2.0):
                ax.axvline(xv, color="grey", lw=0.6)
            ax.text(1.5, 0.98, "criterion window", ha="center", va="top", fontsize=8,
                    transform=ax.get_xaxis_transform())
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("deviation in the damaged stretch (µm)")
        ax.set_title(f"repair accuracy vs {label}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        path = out_dir / f"sweep_{factor}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(str(path))
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="compressor only, 2 values per factor")
    args = ap.parse_args(argv)
    presets = ("compressor",) if args.quick else PRESETS
    out_dir = RESULTS / "quick" if args.quick else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results = {"units": "mm", "quick": args.quick, "machine": platform.platform(),
               "python": platform.python_version(),
               "load_average_start": list(os.getloadavg()), "code_start": code_state(),
               "baseline": asdict(Case()),
               "error_measure": "in-plane distance of repaired section curves from the exact design "
                                "section, over the damaged stretch; max = worst section, rms pooled",
               "headline": {}, "sweeps": {}}

    print("headline case: 12 sections, 4-9 defective, l/l0 = 3.5, paper density, 1 µm, pressure")
    print(f"{'preset':<11}{'max':>7}{'rms':>7}  {'loft in':>8}{'loft out':>9}{'rms out':>8}"
          f"{'whole':>7}   (µm)")
    for name in presets:
        r = run_case(Case(preset=name), surface=True)
        results["headline"][name] = r
        if "error" in r:
            print(f"{name:<11} failed: {r['error']}")
            continue
        s = r["surface"]
        print(f"{name:<11}{_um(r['errors']['max'])}{_um(r['errors']['rms'])}  "
              f"{_um(s['inside_patch']['max']):>8}{_um(s['outside_patch']['max']):>9}"
              f"{_um(s['outside_patch']['rms']):>8}{_um(s['whole']['max']):>7}", flush=True)

    for factor, (label, values) in FACTORS.items():
        if args.quick:
            values = [values[0], values[-1]]
        rows = []
        print(f"\n{factor}: {label}   max / rms in the damaged stretch (µm)")
        print(f"{'value':>8}" + "".join(f"{n:>18}" for n in presets) + f"{'(m_mid)':>10}")
        for value in values:
            line = f"{value:>8g}"
            extra = ""
            for name in presets:
                r = run_case(case_for(factor, value, name))
                r["x"] = value
                rows.append(r)
                if "error" in r:
                    line += f"{'failed':>18}"
                else:
                    line += f"{_um(r['errors']['max'])} /{_um(r['errors']['rms'])}    "
                    extra += f" {r['m_mid_section']}"
            print(line + extra, flush=True)
        results["sweeps"][factor] = rows
        failed = [(r["case"]["preset"], r["x"], r["error"]) for r in rows if "error" in r]
        for f in failed:
            print(f"   failed {f[0]} at {f[1]}: {f[2][:160]}")

    results["figures"] = plot(results, out_dir, presets)
    write_results(results, out_dir / "sweeps.json", t_start,
                  also=f" and {len(results['figures'])} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
