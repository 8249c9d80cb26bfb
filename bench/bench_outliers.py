"""Benchmark of outlier detection (bladerepair.outliers): false positives on clean simulated blades and
detection of planted 0.05 mm outliers by where they sit (side, edge, edge/side join, gap end).

Run: ``.venv/bin/python bench/bench_outliers.py 0.001 0.002 0.005`` (probe noise in mm); prints the
table quoted in ``bladerepair.outliers``. Not in ``make bench`` (about a minute per noise level).
"""
import sys, time
import numpy as np
from bladerepair.io.measurement import Measurement
from bladerepair.outliers import find_outliers
from bladerepair.section import Frame, find_gaps
from bladerepair.synth import Defect, measure, preset
from bladerepair.synth.blade import PART_NAMES

FRAME = Frame.from_axis((0.0, 0.0, 1.0))
OUTLIER = 0.05


def jittered(blade, heights, counts, noise, rng, jitter):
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


def cases(rng, noise):
    from bladerepair.cli.demo import demo_case
    for name in ("compressor", "turbine", "fan"):
        blade, n_sections, defect = demo_case(name)
        mm = measure(blade, blade.heights(n_sections), points_per_part="density", defect=defect,
                     noise=noise, rng=rng)
        yield f"{name}/demo (12 sections, l/l0 = 3.5)", [
            (mm.points[mm.rows(s)], mm.surface_normals[mm.rows(s)], mm.part[mm.rows(s)],
             mm.plans[k].status) for k, s in enumerate(mm.ids)]
    for name in ("compressor", "turbine", "fan"):
        blade = preset(name)
        hs = blade.heights(6)
        mid = blade.section(hs[3])
        for side in ("pressure", "suction"):
            d = Defect(side, 0.5, mid.part_length(side) / 3.5, sections=(3, 4))
            mm = measure(blade, hs, points_per_part="density", defect=d, noise=noise, rng=rng)
            yield f"{name}/paper density, {side} defect", [
                (mm.points[mm.rows(s)], mm.surface_normals[mm.rows(s)], mm.part[mm.rows(s)],
                 mm.plans[k].status) for k, s in enumerate(mm.ids)]
        for side in (21, 40):
            for jit in (0.0, 0.25, 0.4):
                counts = {"leading_edge": 9, "suction": side, "trailing_edge": 9, "pressure": side}
                yield f"{name}/{side} a side, jitter {jit}", jittered(blade, hs, counts, noise, rng, jit)
        counts = {"leading_edge": 15, "suction": 30, "trailing_edge": 11, "pressure": 30}
        yield f"{name}/dense edges (15, 11), 30 a side, jitter 0.3", jittered(blade, hs, counts, noise, rng, 0.3)


def as_measurement(secs):
    heights = [float(p[0, 2]) for p, *_ in secs]
    rows, start = [], 2
    for p, *_ in secs:
        rows.append(np.arange(start, start + len(p)))
        start += len(p)
    return Measurement(path="synthetic", frame=FRAME, section_ids=np.arange(1, len(secs) + 1),
                       heights=heights, status=tuple(x[3] for x in secs),
                       points=tuple(p for p, *_ in secs), normals=(None,) * len(secs),
                       rows=tuple(rows))


def categories(p, part):
    m = len(p)
    change = part != np.roll(part, 1)
    join = change | np.roll(change, -1) | np.roll(change, 1)
    gap_end = np.zeros(m, bool)
    for i, j in find_gaps(p[:, :2]):
        gap_end[[i, j]] = True
    edge = (part == 0) | (part == 2)
    return np.where(gap_end, "gap end", np.where(join, "edge/side join", np.where(edge, "edge", "side")))


def run(noise, seed=11):
    rng = np.random.default_rng(seed)
    fp = clean = 0
    fp_where = {}
    fp_clean_run = [0]
    by_preset = {}
    det, planted = {}, {}
    t_total, n_blades = 0.0, 0
    for label, secs in cases(rng, noise):
        t0 = time.perf_counter()
        rep = find_outliers(as_measurement(secs))
        t_total += time.perf_counter() - t0
        n_blades += 1
        clean += sum(len(p) for p, *_ in secs)
        fp += len(rep.outliers)
        fp_clean_run[0] += len(rep.outliers)
        for o in rep.outliers:
            p, _, part, _ = secs[o.section_id - 1]
            c = categories(p, part)[o.index]
            fp_where[c] = fp_where.get(c, 0) + 1
        d0 = sum(det.values()); p0 = sum(planted.values())
        for offset in (0, 3, 6):
            planted_secs, truth = [], []
            for p, n, part, status in secs:
                idx = np.arange(offset, len(p), 9)
                sign = rng.choice([-1.0, 1.0], len(idx))
                q = p.copy()
                q[idx] += OUTLIER * sign[:, None] * n[idx]
                planted_secs.append((q, n, part, status))
                truth.append(idx)
            t0 = time.perf_counter()
            rep = find_outliers(as_measurement(planted_secs))
            t_total += time.perf_counter() - t0
            n_blades += 1
            found = {}
            for o in rep.outliers:
                found.setdefault(o.section_id - 1, set()).add(o.index)
            for s, ((p, n, part, _), idx) in enumerate(zip(secs, truth)):
                cat = categories(p, part)
                got = found.get(s, set())
                for i in idx:
                    planted[cat[i]] = planted.get(cat[i], 0) + 1
                    det[cat[i]] = det.get(cat[i], 0) + (i in got)
                    key = (label, cat[i]) if cat[i] == "edge" and label.startswith("compressor") else (label.split("/")[0], cat[i])
                    by_preset.setdefault(key, [0, 0]); by_preset[key][0] += (i in got); by_preset[key][1] += 1
                extra = got - set(idx.tolist())
                fp += len(extra)
                clean += len(p) - len(idx)
                for i in extra:
                    pass
                for i in extra:
                    fp_where["next to a planted one" if np.min(np.abs(idx - i)) <= 3 else cat[i]] = \
                        fp_where.get("next to a planted one" if np.min(np.abs(idx - i)) <= 3 else cat[i], 0) + 1
        if VERBOSE: print(f"   {label}: detected {sum(det.values()) - d0} / {sum(planted.values()) - p0}")
    print(f"noise {noise * 1e3:g} um: false positives {fp} of {clean} clean points ({fp_clean_run[0]} in the clean runs) {fp_where}; "
          f"{t_total / n_blades * 1e3:.0f} ms per 6-section blade")
    if VERBOSE:
        for key in sorted(by_preset):
            print("   ", key, by_preset[key])
    for c in sorted(planted):
        print(f"   detected {c:15s} {det[c]:4d} / {planted[c]:4d}  ({100 * det[c] / planted[c]:.1f} %)")


VERBOSE = False
if __name__ == "__main__":
    VERBOSE = "-v" in sys.argv
    sys.argv = [a for a in sys.argv if a != "-v"]
    for a in sys.argv[1:]:
        run(float(a))
