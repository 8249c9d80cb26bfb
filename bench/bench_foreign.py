"""The CLI on foreign blades: geometry no one tuned the method for (not from ``bladerepair.synth``).

Each blade: NACA 4-digit thickness on a circular-arc camber, so the nose is the NACA sqrt(x) nose
(its curvature varies along the edge: not a circle); a round trailing edge (the thickness cut
where it falls to 1.2 % of chord, closed by a semicircle of that radius) or, ``te="blunt"``, the
NACA open TE (flat, two corners); chord, thickness, camber, stagger, sweep and lean varying with
height. Section heights evenly spaced with +-30 % jitter; CMM points evenly spaced in arc length
with jitter, plus 9 points round each edge; Gaussian noise; rows shuffled. A defect on a band of
sections removes the pressure side's 35-60 % of chord, the suction side's 30-60 %, or the leading
edge's first 5 %. The design: 81 dense sections (1500 points each) as CSV.

Per case the bench writes measured.csv and design.csv to a temp dir and runs, as a user would,
``bladerepair repair measured.csv --out out --quiet`` then ``bladerepair compare out --design
design.csv``, and records the exit codes (and error line), the warnings by kind (no outliers are
planted: every "gross outlier" is a false alarm), out/error.json's repaired-region and
whole-surface max / RMS and each repaired section's ``gap_max`` (µm), and each command's wall and
CPU seconds. Cases: pressure / suction / LE defect x 1, 2, 5 µm noise x seeds 1-3 (11 sections,
band 5-8, no near-coincident extra points), plus 7 and 21 sections, the blunt TE (outside the
method: recorded as it comes), near-coincident points, a band at the tip (sections 9-11) and at
the root (1-3), a dense scan (1120 points a section, 2 µm), 140 points with no extra edge
points (an evenly stepping CMM program) and a thin trailing edge (radius 0.5 % of the chord,
0.2-0.28 mm: 2-3 of the 9 edge points round it; seeds 1-2), and 5 sections with only the root
and the tip intact (100 mm apart). Writes ``bench/results/foreign.json``
(``--quick``: the 3 defects at 2 µm, seed 1, into ``bench/results/quick/``), prints a table.
Run: ``.venv/bin/python bench/bench_foreign.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_sweeps import RESULTS, code_state, write_results  # noqa: E402

SPAN = 100.0          # mm
TE_RADIUS = 0.012     # of chord, the round TE
THIN_TE_RADIUS = 0.005  # of chord, ``te="thin"``: 0.2-0.28 mm, 2-3 of the 9 edge points round it
DEFECTS = ("pressure", "suction", "le")

# --- the blade --------------------------------------------------------------------------------


def params(z: float) -> dict:
    """Chord (mm), thickness / chord, camber and stagger (rad), sweep and lean (mm) at height z."""
    f = z / SPAN
    return dict(chord=55 - 15 * f, t=0.10 - 0.045 * f, camber=np.radians(40 - 25 * f),
                stagger=np.radians(25 + 30 * f), sweep=3.0 * f**2, lean=-2.0 * f)


def _rotation(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


def profile(z: float, te: str = "round", n: int = 4000) -> np.ndarray:
    """The section at height z as a dense closed polyline (mm, counter-clockwise, not repeated).

    Parameters
    ----------
    z : float
        Height (mm).
    te : {"round", "thin", "blunt"}
        Trailing edge: a semicircle of :data:`TE_RADIUS` (``"thin"``: :data:`THIN_TE_RADIUS`),
        or the NACA open (flat) TE.
    n : int
        Chord stations (cosine spacing, dense at both edges).
    """
    p = params(z)
    x = 0.5 * (1 - np.cos(np.linspace(0, np.pi, n)))
    k4 = -0.1015 if te == "blunt" else -0.1036  # open TE; closed, the TE circle cuts it
    yt = 5 * p["t"] * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3
                       + k4 * x**4)
    R = 0.5 / np.sin(p["camber"] / 2)  # the camber arc, through (0, 0) and (1, 0)
    yc = -R * np.cos(p["camber"] / 2) + R * np.cos(np.arcsin((x - 0.5) / R))
    slope = -(x - 0.5) / np.sqrt(R**2 - (x - 0.5) ** 2)
    nrm = np.column_stack([-slope, np.ones_like(x)]) / np.sqrt(1 + slope**2)[:, None]
    cam = np.column_stack([x, yc])
    if te in ("round", "thin"):
        cut = np.flatnonzero(yt >= (TE_RADIUS if te == "round" else THIN_TE_RADIUS))[-1]
        up = cam[: cut + 1] + yt[: cut + 1, None] * nrm[: cut + 1]
        lo = cam[: cut + 1] - yt[: cut + 1, None] * nrm[: cut + 1]
        # semicircle round the camber point `cut`, radius yt[cut], from the upper to the lower side
        ang = np.arctan2(nrm[cut, 1], nrm[cut, 0]) - np.linspace(0, np.pi, 200)[1:-1]
        te_pts = (cam[cut] + yt[cut] * np.column_stack([np.cos(ang), np.sin(ang)]))[::-1]
    else:
        up, lo = cam + yt[:, None] * nrm, cam - yt[:, None] * nrm
        te_pts = np.linspace(lo[-1], up[-1], 30)[1:-1]
    pts = np.vstack([lo[1:], te_pts, up[::-1][:-1]])  # lower LE->TE, the TE, upper TE->LE
    pts = (pts - [0.45, 0.0]) * p["chord"] @ _rotation(p["stagger"]).T + [p["sweep"], p["lean"]]
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    return pts[::-1] if area < 0 else pts


def resample(poly: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at the fractions ``s`` (mod 1) of the closed polyline's arc length from vertex 0."""
    closed = np.vstack([poly, poly[:1]])
    cum = np.r_[0, np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))]
    ss = np.mod(s, 1.0) * cum[-1]
    return np.column_stack([np.interp(ss, cum, closed[:, 0]), np.interp(ss, cum, closed[:, 1])])


def probe_fractions(poly, z, rng, *, points, mindist, edge_points=9):
    """Where a CMM program probes the closed polyline ``poly`` of the section at z, as fractions
    of its arc length from vertex 0: ``points`` evenly (jittered by +-35 % of a step, random
    start), then ``edge_points`` more over +-1.2 mm round each edge (the extremes along the
    stagger direction; those within ``mindist`` of a point already taken dropped). Returns the
    fractions (regular ones first, sorted), the edges' fractions (2,) and the arc length."""
    s = np.sort(np.mod(np.arange(points) / points + rng.uniform(-0.35, 0.35, points) / points
                       + rng.uniform(), 1.0))
    seg = np.linalg.norm(np.diff(np.vstack([poly, poly[:1]]), axis=0), axis=1)
    length = np.sum(seg)
    s_vertex = np.r_[0, np.cumsum(seg)] / length
    g = params(z)["stagger"]
    along = poly @ [np.cos(g), np.sin(g)]
    s_edges = s_vertex[[np.argmin(along), np.argmax(along)]]
    extra = (s_edges[:, None] + np.linspace(-1.2, 1.2, edge_points) / length).ravel()
    if mindist > 0 and extra.size:
        both = resample(poly, np.concatenate([s, extra]))
        near = np.linalg.norm(both[points:, None] - both[None, :points], axis=2).min(axis=1)
        extra = extra[near > mindist]
    return np.concatenate([s, extra]), s_edges, length


def measure_section(z, rng, *, te, points, noise, mindist, edge_points=9) -> np.ndarray:
    """CMM points (x, y) of the section at z (:func:`probe_fractions`), noise."""
    poly = profile(z, te)
    s, _, _ = probe_fractions(poly, z, rng, points=points, mindist=mindist,
                              edge_points=edge_points)
    pts = resample(poly, s)
    return pts + rng.normal(0, noise, pts.shape)


def defect_keep(pts: np.ndarray, z: float, defect: str) -> np.ndarray:
    """Mask of the points a defect leaves, judged in the section's unit-chord, unrotated frame."""
    p = params(z)
    loc = ((pts - [p["sweep"], p["lean"]]) @ _rotation(p["stagger"])) / p["chord"] + [0.45, 0.0]
    R = 0.5 / np.sin(p["camber"] / 2)
    yc = -R * np.cos(p["camber"] / 2) + np.sqrt(np.maximum(R**2 - (loc[:, 0] - 0.5) ** 2, 0))
    lower, x = loc[:, 1] < yc, loc[:, 0]
    if defect == "pressure":
        return ~(lower & (x > 0.35) & (x < 0.6))
    if defect == "suction":
        return ~(~lower & (x > 0.3) & (x < 0.6))
    return x > 0.05


def make_blade(out: Path, *, te="round", defect="pressure", sections=11, seed=0, noise=0.001,
               points=140, band=(4, 7), mindist=0.0, edge_points=9) -> dict:
    """Write ``out/measured.csv`` (shuffled rows section,status,x,y,z) and ``out/design.csv``.

    ``band``: first and last 0-based index of the defective sections (``defect="none"``: none).
    Returns the section heights, the defective section ids (1-based) and the row count.
    """
    rng = np.random.default_rng(seed)
    jit = rng.uniform(-0.3, 0.3, sections) * (SPAN / (sections - 1))
    jit[[0, -1]] = 0.0
    heights = np.unique(np.round(np.linspace(0.0, SPAN, sections) + jit, 3))
    blocks, defective = [], []
    for i, z in enumerate(heights):
        pts = measure_section(z, rng, te=te, points=points, noise=noise, mindist=mindist,
                              edge_points=edge_points)
        bad = defect != "none" and band[0] <= i <= band[1]
        if bad:
            pts = pts[defect_keep(pts, z, defect)]
            defective.append(i + 1)
        block = np.empty((len(pts), 5), dtype=object)
        block[:, 0], block[:, 1] = i + 1, "defective" if bad else "intact"
        block[:, 2:4], block[:, 4] = pts, z
        blocks.append(block)
    rows = np.vstack(blocks)[rng.permutation(sum(map(len, blocks)))]
    with (out / "measured.csv").open("w") as f:
        f.write(f"# foreign blade: NACA 4-digit thickness, circular-arc camber, te={te}\n"
                "section,status,x,y,z\n")
        np.savetxt(f, rows, fmt="%d,%s,%.6f,%.6f,%.6f")
    u = np.arange(1500) / 1500
    design = np.vstack([np.column_stack([np.full(len(u), j), resample(profile(z, te), u),
                                         np.full(len(u), z)])
                        for j, z in enumerate(np.linspace(0, SPAN, 81))])
    with (out / "design.csv").open("w") as f:
        f.write("section,x,y,z\n")
        np.savetxt(f, design, fmt="%d,%.7f,%.7f,%.6f")
    return {"heights": heights.tolist(), "defective_sections": defective, "rows": len(rows)}


# --- the bench --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One foreign blade: :func:`make_blade`'s options."""

    defect: str
    noise: float
    seed: int = 1
    sections: int = 11
    band: tuple[int, int] = (4, 7)
    te: str = "round"
    mindist: float = 0.05
    points: int = 140
    edge_points: int = 9
    tag: str = "grid"

    @property
    def name(self) -> str:
        extra = "" if self.tag == "grid" else f" {self.tag}"
        return f"{self.defect} {self.noise * 1e3:g}um s{self.seed}{extra}"


def cases(quick: bool) -> list[Case]:
    """The grid (defect x noise x seed) and the extras; ``quick``: 3 defects, 2 µm, seed 1."""
    if quick:
        return [Case(d, 0.002) for d in DEFECTS]
    grid = [Case(d, n, s) for d in DEFECTS for n in (0.001, 0.002, 0.005) for s in (1, 2, 3)]
    return grid + [Case("pressure", 0.002, sections=7, band=(2, 4), tag="7 sections"),
                   Case("pressure", 0.002, sections=21, band=(8, 13), tag="21 sections"),
                   Case("pressure", 0.001, te="blunt", tag="blunt TE"),
                   Case("pressure", 0.005, mindist=0.0, tag="near-coincident")] + [
        Case(d, 0.002, s, band=(8, 10), tag="tip band") for d in DEFECTS for s in (1, 2)] + [
        Case(d, 0.002, 1, band=(0, 2), tag="root band") for d in DEFECTS] + [
        Case(d, 0.002, 1, points=1120, tag="1120 points") for d in DEFECTS] + [
        Case(d, 0.002, 1, edge_points=0, tag="no edge points") for d in DEFECTS] + [
        Case(d, 0.002, s, te="thin", tag="thin TE") for d in DEFECTS for s in (1, 2)] + [
        Case(d, 0.002, 1, sections=5, band=(1, 3), tag="5 sections") for d in DEFECTS]


def cli() -> list[str]:
    """The console script beside this python, else its module; ``--help`` must run."""
    script = Path(sys.executable).parent / "bladerepair"
    module = [sys.executable, "-m", "bladerepair.cli.main"]  # no bladerepair/__main__.py
    for cmd in ([[str(script)]] if script.exists() else []) + [module]:
        if subprocess.run([*cmd, "--help"], capture_output=True).returncode == 0:
            return cmd
    raise SystemExit("bench_foreign: no working bladerepair command")


def run(cmd: list[str], cwd: Path) -> dict:
    """Run a command; exit code, stdout and stderr lines, wall and CPU (children) seconds."""
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=900,
                           env=dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg"))
    except subprocess.TimeoutExpired:
        p = subprocess.CompletedProcess(cmd, -9, "", "timed out after 900 s")
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return {"rc": p.returncode, "stdout": p.stdout.splitlines(), "stderr": p.stderr.splitlines(),
            "wall_s": time.perf_counter() - t0, "cpu_s": cpu}


WARNING = re.compile(r"^bladerepair \w+: warning: (?:[^:]*\.csv: )?(?:line \d+: )?(.*)$")


def warnings_of(res: dict) -> dict:
    """Warnings by kind; the false gross outliers counted apart with the sections they are in."""
    kinds, outlier_sections, n_outliers = Counter(), set(), 0
    for line in res["stderr"]:
        m = WARNING.match(line)
        if not m:
            continue
        text = m.group(1)
        if "gross outlier" in text:
            n_outliers += 1
            outlier_sections.update(int(s) for s in re.findall(r"section (\d+)", text)[:1])
            continue
        kind = next((k for k in ("too many", "too few", "probed twice") if k in text), None)
        kinds[kind or re.sub(r"^section \d+: ", "", text)[:60]] += 1
    return {"false_outliers": n_outliers, "outlier_sections": sorted(outlier_sections),
            "other": dict(kinds)}


def error_line(res: dict) -> str | None:
    """The last stderr line that is not a warning: the error of a failed command."""
    if res["rc"] == 0:
        return None
    lines = [x for x in res["stderr"] if x.strip() and not WARNING.match(x)]
    return lines[-1] if lines else f"exit code {res['rc']}, no message"


def um(x):
    return None if x is None else 1e3 * x


def run_case(case: Case, bladerepair: list[str]) -> dict:
    """Generate, repair, compare; the record of one case (errors in µm)."""
    row = {"name": case.name, **asdict(case)}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        row["blade"] = make_blade(tmp, te=case.te, defect=case.defect, sections=case.sections,
                                  seed=case.seed, noise=case.noise, band=case.band,
                                  mindist=case.mindist, points=case.points,
                                  edge_points=case.edge_points)
        rep = run([*bladerepair, "repair", "measured.csv", "--out", "out", "--quiet"], tmp)
        row["repair"] = {"rc": rep["rc"], "error": error_line(rep), "wall_s": rep["wall_s"],
                         "cpu_s": rep["cpu_s"], **warnings_of(rep)}
        if rep["rc"] != 0:
            return row
        cmp = run([*bladerepair, "compare", "out", "--design", "design.csv"], tmp)
        row["compare"] = {"rc": cmp["rc"], "error": error_line(cmp), "wall_s": cmp["wall_s"],
                          "cpu_s": cmp["cpu_s"], "warnings": warnings_of(cmp)["other"]}
        if cmp["rc"] != 0:
            return row
        doc = json.loads((tmp / "out" / "error.json").read_text())
    row["errors"] = {
        "repaired_max": um(doc["repaired"]["max"]), "repaired_rms": um(doc["repaired"]["rms"]),
        "all_max": um(doc["all"]["max"]), "all_rms": um(doc["all"]["rms"]),
        "gap_max": {str(s["section"]): um(s.get("gap_max")) for s in doc["sections"]
                    if s.get("status") == "repaired"}}
    return row


def failed(row: dict) -> bool:
    return "errors" not in row


def print_row(row: dict) -> None:
    r = row["repair"]
    n_other = sum(r["other"].values())
    head = (f"{row['name']:<32}{r['rc']:>3}{r['false_outliers']:>5}/{len(r['outlier_sections']):<3}"
            f"{n_other:>5}")
    if failed(row):
        print(f"{head}   FAILED: {(r['error'] or row['compare']['error'])[:110]}", flush=True)
        return
    e = row["errors"]
    gaps = [g for g in e["gap_max"].values() if g is not None]

    def f(x):
        return f"{'n/a':>7}" if x is None else f"{x:>7.1f}"

    print(f"{head}{f(e['repaired_max'])}{f(e['repaired_rms'])}{f(e['all_max'])}{f(e['all_rms'])}"
          f"{f(max(gaps) if gaps else None)}{r['wall_s']:>7.1f}{row['compare']['wall_s']:>7.1f}",
          flush=True)


def summarise(rows: list[dict]) -> list[dict]:
    """By defect x noise over the grid's seeds: median / max of the repaired-region max error (µm),
    failures, false outlier warnings (and the cases with any)."""
    out = []
    for (d, n) in dict.fromkeys((r["defect"], r["noise"]) for r in rows if r["tag"] == "grid"):
        grp = [r for r in rows if r["tag"] == "grid" and (r["defect"], r["noise"]) == (d, n)]
        err = [r["errors"]["repaired_max"] for r in grp
               if not failed(r) and r["errors"]["repaired_max"] is not None]
        outl = [r["repair"]["false_outliers"] for r in grp]
        out.append({"defect": d, "noise": n, "cases": len(grp),
                    "repaired_max_median": float(np.median(err)) if err else None,
                    "repaired_max_max": max(err) if err else None,
                    "failures": sum(map(failed, grp)), "false_outliers": sum(outl),
                    "cases_with_false_outliers": sum(o > 0 for o in outl)})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the 3 defects at 2 µm, seed 1")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    code_start = code_state()
    bladerepair = cli()
    where = subprocess.run([sys.executable, "-c", "import bladerepair; print(bladerepair.__file__)"],
                           capture_output=True, text=True).stdout.strip()
    print(f"{' '.join(bladerepair)} (imports {where})")
    print(f"{'case':<32}{'rc':>3}{'outl/sec':>9}{'warn':>5}{'repMax':>7}{'repRMS':>7}{'allMax':>7}"
          f"{'allRMS':>7}{'gapMax':>7}{'t_rep':>7}{'t_cmp':>7}   (µm, s)")
    rows = []
    for case in cases(args.quick):
        rows.append(run_case(case, bladerepair))
        print_row(rows[-1])
    summary = summarise(rows)
    print(f"\n{'defect':<10}{'noise':>6}{'median':>8}{'max':>8}{'fail':>6}{'outl':>6}{'(cases)':>8}"
          "   (repaired-region max error, µm; false outlier warnings)")
    for s in summary:
        med, mx = s["repaired_max_median"], s["repaired_max_max"]
        print(f"{s['defect']:<10}{s['noise'] * 1e3:>4g}um"
              + (f"{med:>8.1f}{mx:>8.1f}" if med is not None else f"{'-':>8}{'-':>8}")
              + f"{s['failures']:>6}{s['false_outliers']:>6}{s['cases_with_false_outliers']:>8}")
    out_dir = RESULTS / "quick" if args.quick else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = {"units": {"errors": "µm", "noise": "mm", "time": "s"}, "quick": args.quick,
           "command": bladerepair, "imports": where, "cases": rows, "summary": summary,
           "code_start": code_start}
    write_results(doc, out_dir / "foreign.json", t_start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
