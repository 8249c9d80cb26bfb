"""Benchmark of the gross-outlier detector (:mod:`bladerepair.outliers`).

False positives on clean simulated blades, and detection of planted 0.05 mm outliers by where they
sit (side, edge, edge/side join, gap end), in two cases:

* **harsh**: an outlier at every 9th point of every section at once (so the neighbouring sections
  are contaminated at the same places), three offsets in turn;
* **sparse**: a few outliers per blade (3, at random points of random sections, the category of
  each drawn uniformly), 6 draws per blade.

Also the time per blade and of one 40-section blade (the paper's density, 10 defective sections),
the case ``bladerepair repair`` meets.

Detection is also split by where the section lies: with a cross-section prediction (two measured
sections on either side) or judged against its own points only (``OutlierReport.in_section_only``:
the two sections at each end); and by whether the report lists the point as one where a gross
outlier may not be found (``OutlierReport.unchecked``; the list of the clean blade, before any
outlier is planted: it says what the measurement lets the test see).

The same on **foreign blades** (``foreign`` in the JSON), the geometry of ``bench_foreign.py``
that no threshold was tuned on: NACA noses (not circles), uneven heights, positions jittered,
140 points a section plus 9 round each edge; 7 blades (intact with 11 and 7 sections; a
pressure, suction or leading-edge defect on sections 5-8; 21 sections with a pressure defect;
no extra edge points), :data:`FOREIGN_DRAWS` sparse draws each. There an edge is the 1.2 mm of
arc length either side of its extreme.

Run: ``.venv/bin/python bench/bench_outliers.py [-v] [--quick] [--noise 0.001 0.002 0.005]``
(probe noise in mm); prints the tables quoted in ``bladerepair.outliers`` and writes
``bench/results/outliers.json`` (``--quick``: the compressor only, 2 µm, into results/quick/).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from bladerepair.io.measurement import Measurement
from bladerepair.outliers import find_outliers
from bladerepair.section import Frame, find_gaps
from bladerepair.synth import Defect, measure, preset
from bladerepair.synth.blade import PART_NAMES

FRAME = Frame.from_axis((0.0, 0.0, 1.0))
OUTLIER = 0.05
#: Outliers per blade and draws per blade in the sparse case.
SPARSE_OUTLIERS = 3
SPARSE_DRAWS = 6
#: Sparse draws per foreign blade (7 blades: 378 outliers a noise level).
FOREIGN_DRAWS = 18
CATEGORIES = ("side", "edge", "edge/side join", "gap end")


def foreign_sections(rng, noise, *, sections=11, band=None, defect="pressure", edge_points=9,
                     points=140, mindist=0.05):
    """A foreign blade's sections (``bench_foreign``: NACA noses, uneven heights, jittered
    positions), as (points, normals, part, status) ordered round each section. Parts: within
    1.2 mm of arc length of an edge's extreme (where the extra edge points go) the edge, else the
    side; ``band`` (first, last 0-based index) is defective, ``defect`` as in ``bench_foreign``;
    the points where ``bench_foreign.probe_fractions`` puts them, ordered."""
    from bench_foreign import SPAN, defect_keep, probe_fractions, profile, resample

    jit = rng.uniform(-0.3, 0.3, sections) * (SPAN / (sections - 1))
    jit[[0, -1]] = 0.0
    out = []
    for i, z in enumerate(np.linspace(0.0, SPAN, sections) + jit):
        poly = profile(z)
        s, edges, length = probe_fractions(poly, z, rng, points=points, mindist=mindist,
                                           edge_points=edge_points)
        s = np.sort(np.mod(s, 1.0))
        xy = resample(poly, s)
        step = 1e-5
        t = resample(poly, s + step) - resample(poly, s - step)
        n2 = np.c_[t[:, 1], -t[:, 0]] / np.linalg.norm(t, axis=1)[:, None]  # outward, CCW
        # arc distance (mm) from each edge's extreme; the side between them by its order
        dist = np.abs((s[:, None] - edges[None] + 0.5) % 1.0 - 0.5) * length
        lo, hi = np.sort(edges)
        edge = 1.2 + 1e-9    # the outermost extra edge points lie at 1.2 mm: edge points too
        part = np.where(dist[:, 0] <= edge, 0, np.where(dist[:, 1] <= edge, 2,
                        np.where((s > lo) & (s < hi), 1, 3)))
        xy = xy + noise * rng.standard_normal(len(s))[:, None] * n2
        bad = band is not None and band[0] <= i <= band[1]
        keep = defect_keep(xy, z, defect) if bad else np.ones(len(s), bool)
        p = np.c_[xy, np.full(len(s), z)][keep]
        out.append((p, np.c_[n2, np.zeros(len(s))][keep], part[keep],
                    "defective" if bad else "intact"))
    return out


def foreign_cases(rng, noise):
    """(label, sections) of the foreign blades' configurations."""
    yield "foreign/intact, 11 sections", foreign_sections(rng, noise)
    for defect in ("pressure", "suction", "le"):
        yield (f"foreign/{defect} defect, sections 5-8",
               foreign_sections(rng, noise, band=(4, 7), defect=defect))
    yield ("foreign/21 sections, pressure defect 9-14",
           foreign_sections(rng, noise, sections=21, band=(8, 13)))
    yield "foreign/7 sections, intact", foreign_sections(rng, noise, sections=7)
    yield ("foreign/no edge points, 11 sections",
           foreign_sections(rng, noise, edge_points=0))


def jittered(blade, heights, counts, noise, rng, jitter):
    """Intact sections with ``counts`` points a part, positions jittered by ``jitter`` steps."""
    out = []
    for h in heights:
        sec = blade.section(float(h))
        ss = []
        for name in PART_NAMES:
            m = counts[name]
            k = np.arange(m - 1, dtype=float)
            if jitter:
                k[1:] += rng.uniform(-jitter, jitter, m - 2)
            ss.append(sec.part_s_at_arc_length(name, sec.part_length(name) * k / (m - 1)))
        s = np.concatenate(ss)
        n = sec.normal(s)
        p = sec.point(s) + noise * rng.standard_normal(len(s))[:, None] * n
        out.append((p, n, sec.part_index(s), "intact"))
    return out


def _from_simulation(mm):
    return [(mm.points[mm.rows(s)], mm.surface_normals[mm.rows(s)], mm.part[mm.rows(s)],
             mm.plans[k].status) for k, s in enumerate(mm.ids)]


PRESETS = ("compressor", "turbine", "fan")


def cases(rng, noise, presets=PRESETS):
    """(label, sections) of the 8 configurations of each preset (module notes of outliers.py)."""
    from bladerepair.cli.demo import demo_case

    if "foreign" in presets:
        yield from foreign_cases(rng, noise)
    presets = [p for p in presets if p != "foreign"]
    for name in presets:
        blade, n_sections, defect = demo_case(name)
        mm = measure(blade, blade.heights(n_sections), points_per_part="density", defect=defect,
                     noise=noise, rng=rng)
        yield f"{name}/demo (12 sections, l/l0 = 3.5)", _from_simulation(mm)
    for name in presets:
        blade = preset(name)
        hs = blade.heights(6)
        mid = blade.section(hs[3])
        for side in ("pressure", "suction"):
            d = Defect(side, 0.5, mid.part_length(side) / 3.5, sections=(3, 4))
            mm = measure(blade, hs, points_per_part="density", defect=d, noise=noise, rng=rng)
            yield f"{name}/paper density, {side} defect", _from_simulation(mm)
        for side in (21, 40):
            for jit in (0.0, 0.25, 0.4):
                counts = {"leading_edge": 9, "suction": side, "trailing_edge": 9,
                          "pressure": side}
                yield (f"{name}/{side} a side, jitter {jit}",
                       jittered(blade, hs, counts, noise, rng, jit))
        counts = {"leading_edge": 15, "suction": 30, "trailing_edge": 11, "pressure": 30}
        yield (f"{name}/dense edges (15, 11), 30 a side, jitter 0.3",
               jittered(blade, hs, counts, noise, rng, 0.3))


def as_measurement(secs):
    """The sections as a Measurement whose rows are lines of a file (header on line 1)."""
    heights = [float(p[0, 2]) for p, *_ in secs]
    rows, start = [], 2
    for p, *_ in secs:
        rows.append(np.arange(start, start + len(p)))
        start += len(p)
    return Measurement(path="synthetic", frame=FRAME, section_ids=np.arange(1, len(secs) + 1),
                       heights=heights, status=tuple(x[3] for x in secs),
                       points=tuple(p for p, *_ in secs), normals=(None,) * len(secs),
                       rows=tuple(rows))


def categories(p, part, status="defective"):
    """Where each point sits (file order): gap end, edge/side join, edge or side. An intact
    section has no gap ends (an evenly stepped sharp nose reads as a gap to ``find_gaps``)."""
    change = part != np.roll(part, 1)
    join = change | np.roll(change, -1) | np.roll(change, 1)
    gap_end = np.zeros(len(p), bool)
    for i, j in find_gaps(p[:, :2]) if status != "intact" else ():
        gap_end[[i, j]] = True
    edge = (part == 0) | (part == 2)
    return np.where(gap_end, "gap end",
                    np.where(join, "edge/side join", np.where(edge, "edge", "side")))


class Tally:
    """Found / planted per category and per (preset, category); flagged clean points."""

    def __init__(self):
        self.found = defaultdict(int)
        self.planted = defaultdict(int)
        self.by_preset = defaultdict(lambda: [0, 0])
        self.by_location = defaultdict(lambda: [0, 0])
        self.by_reach = defaultdict(lambda: [0, 0])
        self.clean = 0
        self.false = 0
        self.false_near = 0

    def add(self, preset_name, secs, truth, report, clean):
        got = defaultdict(set)
        for o in report.outliers:
            got[o.section_id - 1].add(o.index)
        alone = {sid - 1 for sid in report.in_section_only}
        # the points where the report of the clean blade says a gross outlier may not be found
        # (rows: header + 1)
        blind = defaultdict(set)
        start = np.cumsum([0] + [len(p) for p, *_ in secs])
        for u in clean.unchecked:
            blind[u.section_id - 1] = {r - 2 - start[u.section_id - 1] for r in u.rows}
        for s, ((p, _, part, status), idx) in enumerate(zip(secs, truth, strict=True)):
            cat = categories(p, part, status)
            where = "in-section only" if s in alone else "cross-checked"
            for i in idx:
                hit = i in got[s]
                reach = "unchecked" if i in blind[s] else "checked"
                self.by_reach[reach, cat[i]][0] += hit
                self.by_reach[reach, cat[i]][1] += 1
                self.planted[cat[i]] += 1
                self.found[cat[i]] += hit
                self.by_preset[preset_name, cat[i]][0] += hit
                self.by_preset[preset_name, cat[i]][1] += 1
                self.by_location[where, cat[i]][0] += hit
                self.by_location[where, cat[i]][1] += 1
            extra = got[s] - set(np.asarray(idx).tolist())
            self.clean += len(p) - len(idx)
            self.false += len(extra)
            self.false_near += sum(len(idx) > 0 and np.min(np.abs(np.asarray(idx) - i)) <= 3
                                   for i in extra)

    def lines(self, verbose):
        out = [f"      clean points flagged {self.false} of {self.clean} "
               f"({self.false_near} within 3 points of a planted one)"]
        for c in CATEGORIES:
            if self.planted[c]:
                out.append(f"      {c:15s} {self.found[c]:5d} / {self.planted[c]:5d}  "
                           f"({100 * self.found[c] / self.planted[c]:5.1f} %)")
        for (where, c), (f, n) in sorted(self.by_location.items()):
            out.append(f"        {where:16s} {c:15s} {f:4d} / {n:4d}  ({100 * f / n:5.1f} %)")
        for reach in ("checked", "unchecked"):
            f = sum(v[0] for (r, _), v in self.by_reach.items() if r == reach)
            n = sum(v[1] for (r, _), v in self.by_reach.items() if r == reach)
            by = ", ".join(f"{c} {v[0]}/{v[1]}" for (r, c), v in sorted(self.by_reach.items())
                           if r == reach)
            if n:
                out.append(f"        at {reach + ' points':16s} {f:4d} / {n:4d}  "
                           f"({100 * f / n:5.1f} %): {by}")
        if verbose:
            for (name, c), (f, n) in sorted(self.by_preset.items()):
                out.append(f"        {name:10s} {c:15s} {f:4d} / {n:4d}")
        return out

    def to_dict(self) -> dict:
        return {"found": dict(self.found), "planted": dict(self.planted),
                "by_location": {f"{w}/{c}": v for (w, c), v in sorted(self.by_location.items())},
                "by_preset": {f"{p}/{c}": v for (p, c), v in sorted(self.by_preset.items())},
                "by_reach": {f"{r}/{c}": v for (r, c), v in sorted(self.by_reach.items())},
                "clean_points": self.clean, "clean_flagged": self.false,
                "clean_flagged_within_3": self.false_near}


def _plant(secs, picks, rng):
    """Copies of the sections with the points ``picks[s]`` moved by OUTLIER along the normal."""
    out = []
    for (p, n, part, status), idx in zip(secs, picks, strict=True):
        q = p.copy()
        q[idx] += OUTLIER * rng.choice([-1.0, 1.0], len(idx))[:, None] * n[idx]
        out.append((q, n, part, status))
    return out


def _sparse_picks(secs, rng):
    """SPARSE_OUTLIERS points of random sections, at least 4 points apart within a section; each
    in a category drawn uniformly from those the blade has (gap ends are rare otherwise)."""
    cats = [categories(p, part, status) for p, _, part, status in secs]
    present = [c for c in CATEGORIES if any((x == c).any() for x in cats)]
    picks = [[] for _ in secs]
    while sum(map(len, picks)) < SPARSE_OUTLIERS:
        c = present[int(rng.integers(len(present)))]
        where = [(s, i) for s, x in enumerate(cats) for i in np.flatnonzero(x == c)]
        s, i = where[int(rng.integers(len(where)))]
        m = len(secs[s][0])
        if all(min(abs(i - j), m - abs(i - j)) >= 4 for j in picks[s]):
            picks[s].append(int(i))
    return [np.array(x, dtype=np.int64) for x in picks]


def _timed(measurement, clock):
    t0 = time.process_time()
    report = find_outliers(measurement)
    clock.append(time.process_time() - t0)
    return report


def run(noise, seed=11, verbose=False, presets=PRESETS, draws=SPARSE_DRAWS) -> dict:
    rng = np.random.default_rng(seed)
    clean_fp, clean_n, clean_where = 0, 0, defaultdict(int)
    clean_unchecked = 0
    harsh, sparse = Tally(), Tally()
    clock = []
    for label, secs in cases(rng, noise, presets):
        name = label.split("/")[0]
        f0, p0 = sum(harsh.found.values()), sum(harsh.planted.values())
        report = _timed(as_measurement(secs), clock)
        clean_n += sum(len(p) for p, *_ in secs)
        clean_fp += len(report.outliers)
        clean_unchecked += report.n_unchecked
        for o in report.outliers:
            p, _, part, status = secs[o.section_id - 1]
            clean_where[str(categories(p, part, status)[o.index])] += 1
        for offset in (0, 3, 6):
            picks = [np.arange(offset, len(p), 9) for p, *_ in secs]
            planted = _plant(secs, picks, rng)
            harsh.add(name, secs, picks, _timed(as_measurement(planted), clock), report)
        for _ in range(draws):
            picks = _sparse_picks(secs, rng)
            planted = _plant(secs, picks, rng)
            sparse.add(name, secs, picks, _timed(as_measurement(planted), clock), report)
        if verbose:
            print(f"    {label}: harsh {sum(harsh.found.values()) - f0} / "
                  f"{sum(harsh.planted.values()) - p0}")
    print(f"noise {noise * 1e3:g} um: clean blades: {clean_fp} of {clean_n} points flagged "
          f"{dict(clean_where)}; {clean_unchecked} unchecked (a gross outlier there may not be "
          f"found); {np.mean(clock) * 1e3:.0f} ms CPU per blade (6-12 sections)")
    print("   harsh (every 9th point of every section):")
    print("\n".join(harsh.lines(verbose)))
    print(f"   sparse ({SPARSE_OUTLIERS} per blade, {draws} draws per blade):")
    print("\n".join(sparse.lines(verbose)))
    return {"noise": noise, "seed": seed, "presets": list(presets), "sparse_draws": draws,
            "clean": {"points": clean_n, "flagged": clean_fp, "where": dict(clean_where),
                      "unchecked": clean_unchecked},
            "cpu_per_blade_s": float(np.mean(clock)), "harsh": harsh.to_dict(),
            "sparse": sparse.to_dict()}


def _foreign_run(noise, verbose):
    print(f"foreign blades (bench_foreign's geometry; {FOREIGN_DRAWS} sparse draws a blade):")
    return run(noise, seed=5, verbose=verbose, presets=("foreign",), draws=FOREIGN_DRAWS)


def time_40(name="compressor", repeat=5):
    """CPU time of find_outliers on 40 sections (10 defective), the paper's density."""
    blade = preset(name)
    hs = blade.heights(40)
    width = blade.section(float(hs[20])).part_length("pressure") / 3.5
    mm = measure(blade, hs, points_per_part="density",
                 defect=Defect("pressure", 0.5, width, sections=(16, 25)), noise=0.001, rng=0)
    m = as_measurement(_from_simulation(mm))
    clock = []
    for _ in range(repeat):
        report = _timed(m, clock)
    print(f"40 sections ({m.n_points} points, {name}): {min(clock):.3f} s CPU "
          f"(best of {repeat}), {len(report.outliers)} flagged")
    return {"preset": name, "n_points": int(m.n_points), "cpu_s_min": min(clock),
            "flagged": len(report.outliers)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--noise", type=float, nargs="+", default=None, help="probe noise (mm)")
    ap.add_argument("--quick", action="store_true", help="the compressor only, 2 µm")
    ap.add_argument("-v", action="store_true", help="detection per preset too")
    args = ap.parse_args(argv)
    here = Path(__file__).parent
    sys.path.insert(0, str(here))
    from bench_sweeps import code_state, write_results

    t_start = time.perf_counter()
    noises = args.noise or ([0.002] if args.quick else [0.001, 0.002, 0.005])
    presets = ("compressor",) if args.quick else PRESETS
    doc = {"units": "mm, s", "outlier": OUTLIER, "quick": args.quick, "code_start": code_state(),
           "runs": [run(n, verbose=args.v, presets=presets) for n in noises],
           "foreign": [] if args.quick else [_foreign_run(n, args.v) for n in noises],
           "time_40": time_40()}
    out = here / "results" / ("quick" if args.quick else "")
    out.mkdir(parents=True, exist_ok=True)
    write_results(doc, out / "outliers.json", t_start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
