"""``bladerepair compare`` end to end on a small synthetic case with a planted bump.

The case (:func:`make_repair_folder`): the exact synthetic compressor blade at 7 section heights is
the design (``design.csv``, 2000 exact points a section, written by the synth module's writer).
The "repaired" surface is the loft of the same exact sections, built the same way, where the three
repaired sections (3, 4, 5) carry a bump: a cos^2 profile of amplitude A = 20 um, 10 mm wide,
along the outward normal on the suction side. ``points.csv`` has no measured points on the bump
(the gap). So the deviation is known: A at the repaired sections' heights, 0 at the intact ones,
and in between the span-wise cubic's response to the bump data (0, 0, A, A, A, 0, 0): up to
1.074 A between repaired sections and -0.31 A between the intact ones next to them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bladerepair.cli.main import main
from bladerepair.compare import compare_dir, load_design, project_onto_design
from bladerepair.io.measurement import write_design_sections
from bladerepair.section import Frame

AMPLITUDE = 0.02  # mm, the planted bump
HALF_WIDTH = 5.0  # mm of arc length
REPAIRED = (3, 4, 5)
N_SECTIONS = 7


def _row(sid, status, p):
    return f"{int(sid)},{status},{float(p[0])!r},{float(p[1])!r},{float(p[2])!r}"


def make_repair_folder(tmp: Path, *, amplitude: float = AMPLITUDE, write_step: bool = True):
    """A repair output folder (contract section 2) of the bumped synthetic blade, and its design.

    Returns (out_dir, design_csv, repaired_surface, heights).
    """
    from bladerepair.compare import loft_design_sections
    from bladerepair.synth import preset
    from bladerepair.synth.cmm import design_points

    out = tmp / "out"
    out.mkdir(parents=True, exist_ok=True)
    blade = preset("compressor")
    heights = blade.heights(N_SECTIONS)
    ids = np.arange(1, N_SECTIONS + 1)
    sections = blade.sections(heights)
    design_ids, design_pts = design_points(sections, ids, 2000)
    write_design_sections(tmp / "design.csv", design_ids, design_pts)

    rep_pts, sec_rows, pt_rows, summary_rows, json_sections = [], [], [], [], []
    for sid, sec, h in zip(ids, sections, heights, strict=True):
        status = "repaired" if sid in REPAIRED else "intact"
        s = sec.sample(2000)
        lo, hi = sec.part_ranges["suction"]
        centre = lo + 0.3 * (hi - lo)
        x = (s - centre) * sec.arc_length  # arc length from the bump's centre (mm)
        bump = np.where(np.abs(x) < HALF_WIDTH, np.cos(np.pi * x / (2 * HALF_WIDTH)) ** 2, 0.0)
        p2 = sec.point2d(s)
        if status == "repaired":
            p2 = p2 + amplitude * bump[:, None] * sec.normal2d(s)
        p3 = np.column_stack([p2, np.full(len(p2), h)])
        rep_pts.append(p3)
        sec_rows += [_row(sid, status, p) for p in p3[::5]]  # 400 points along the curve
        sm = sec.sample(60)
        if status == "repaired":
            sm = sm[np.abs((sm - centre) * sec.arc_length) >= HALF_WIDTH]
        pt_rows += [_row(sid, status, p) for p in sec.point(sm)]
        features = sec.features()
        summary_rows.append({
            "section": int(sid), "status": status, "height": float(h), "n_points": int(len(sm)),
            "reference": int(sid - 1) if status == "repaired" else None,
            "registration_rms": 0.0012 if status == "repaired" else None,
            "max_residual": 3e-9 if status == "repaired" else 0.0,
            "deformation_iterations": 2 if status == "repaired" else None,
            "uncertainty": 0.004 if status == "repaired" else None,
            "density": {"part": "suction", "l": 37.0, "l0": 2 * HALF_WIDTH, "m": 21,
                        "m_min": 18.5, "m_max": 36.0,
                        "verdict": "too few" if sid == 5 else "ok"} if status == "repaired" else None,
        })
        json_sections.append({
            "section": int(sid), "status": status, "height": float(h),
            "parts": [{"name": n} for n in ("leading_edge", "suction", "trailing_edge", "pressure")],
            "features": {"le_center": [*features.le_center, h], "te_center": [*features.te_center, h]},
        })
    (out / "sections.csv").write_text("section,status,x,y,z\n" + "\n".join(sec_rows) + "\n")
    (out / "points.csv").write_text("section,status,x,y,z\n" + "\n".join(pt_rows) + "\n")
    (out / "sections.json").write_text(json.dumps({"units": "mm", "sections": json_sections}))
    summary = {
        "units": "mm", "deformation_mode": "paper", "status_detected": False,
        "n_sections": N_SECTIONS, "n_repaired": len(REPAIRED),
        "messages": ["section 5: too few points on the suction side (test message)"],
        "sections": summary_rows,
        "timings": {"read": 0.01, "register+deform": 0.2, "loft": 0.3, "export": 0.1},
        "input": str(tmp / "measured.csv"), "n_points": len(pt_rows), "probe_radius": None,
    }
    (out / "summary.json").write_text(json.dumps(summary))
    surface = loft_design_sections(np.repeat(ids, 2000), np.concatenate(rep_pts),
                                   Frame.from_axis((0.0, 0.0, 1.0))).surface
    if write_step:
        from bladerepair.io.cad import write_step as _write_step

        _write_step(surface, out / "surface.step")
    return out, tmp / "design.csv", surface, heights


_SHARED: dict = {}


def compared_case(tmp_path_factory) -> dict:
    """The bumped case compared with its design once a session (test_report.py uses it too)."""
    if "case" not in _SHARED:
        tmp = tmp_path_factory.mktemp("compare")
        out, design, surface, heights = make_repair_folder(tmp)
        result = compare_dir(out, design)  # the surface from surface.step, figures and report
        _SHARED["case"] = {"tmp": tmp, "out": out, "design": design, "surface": surface,
                           "heights": heights, "result": result}
    return _SHARED["case"]


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return compared_case(tmp_path_factory)


def test_error_json_follows_the_contract(case):
    doc = json.loads((case["out"] / "error.json").read_text())
    assert doc["units"] == "mm"
    for key in ("all", "repaired"):
        assert {"max", "mean", "rms", "n_points"} <= set(doc[key])
        assert doc[key]["n_points"] > 0
        assert 0 <= doc[key]["mean"] <= doc[key]["rms"] <= doc[key]["max"]
    assert [s["section"] for s in doc["sections"]] == list(range(1, N_SECTIONS + 1))
    for s in doc["sections"]:
        assert {"section", "status", "max", "rms"} <= set(s)
        assert s["status"] == ("repaired" if s["section"] in REPAIRED else "intact")
    assert doc["all"]["n_points"] >= 50_000  # dense: 400 x ~250
    for name in ("error_map.png", "sections_overlay.png", "error_grid.npz", "report.html"):
        assert (case["out"] / name).is_file(), name


def test_recovers_the_planted_bump(case):
    doc = case["result"].document
    by_id = {s["section"]: s for s in doc["sections"]}
    for sid in REPAIRED:
        # At a section height both lofts pass through their sections (design points within
        # 5e-5 mm); the 400 samples of a row catch the bump's peak to 0.1 % (spacing 0.2 mm on
        # a 10 mm bump): 1e-4 mm.
        assert by_id[sid]["max"] == pytest.approx(AMPLITUDE, abs=1e-4)
        assert by_id[sid]["signed_max"] == pytest.approx(AMPLITUDE, abs=1e-4)
    for sid in set(by_id) - set(REPAIRED):
        assert by_id[sid]["max"] < 5e-6  # the same exact section in both lofts
    # Between sections: the span-wise not-a-knot cubic through (0, 0, A, A, A, 0, 0) peaks at
    # 1.074 A between the repaired sections and dips to -0.312 A next to them; the bump's centre
    # moves a little along the section from section to section, hence 3 %.
    from scipy.interpolate import make_interp_spline

    g = make_interp_spline(np.arange(N_SECTIONS), np.isin(np.arange(1, N_SECTIONS + 1), REPAIRED)
                           * 1.0, k=3)(np.linspace(0, N_SECTIONS - 1, 2001))
    assert doc["repaired"]["max"] == pytest.approx(g.max() * AMPLITUDE, rel=0.03)
    assert doc["all"]["max"] == pytest.approx(g.max() * AMPLITUDE, rel=0.03)
    assert doc["all"]["signed_min"] == pytest.approx(g.min() * AMPLITUDE, rel=0.05)
    # The repaired region holds the bump and little else: its rms far above the rest's.
    dev = case["result"].deviation
    outside = np.abs(dev.signed[~dev.repaired])
    assert doc["repaired"]["rms"] > 5 * math.sqrt(np.mean(outside**2))
    assert doc["n_fallback"] == 0


def test_repaired_region_is_the_gap_of_the_repaired_sections(case):
    region = case["result"].region
    doc = case["result"].document["repaired_region"]
    (band,) = doc["bands"]
    assert band["sections"] == list(REPAIRED)
    h = case["heights"]
    assert band["height_min"] == pytest.approx(0.5 * (h[1] + h[2]))
    assert band["height_max"] == pytest.approx(0.5 * (h[4] + h[5]))
    for gap in doc["gaps"]:
        # The bump is 10 mm wide; the gap runs to the nearest measured points either side
        # (60 points round a 70 mm section: up to 1.2 mm further on each side).
        assert 2 * HALF_WIDTH <= gap["length_mm"] <= 2 * HALF_WIDTH + 2.6
    assert not region.empty


def test_deviation_agrees_with_occ_projection(case):
    """Independent check: OCP's GeomAPI_ProjectPointOnSurf on the same design surface."""
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt, gp_Vec

    from bladerepair.io.cad import to_occ

    dev = case["result"].deviation
    design = case["result"].design.surface
    occ = to_occ(design)
    rng = np.random.default_rng(7)
    n_v, n_u = dev.shape
    rows = rng.integers(1, n_v - 1, 50)  # interior rows: feet are normal feet
    cols = rng.integers(0, n_u, 50)
    cols[:10] = np.argmax(np.abs(dev.signed[rows[:10]]), axis=1)  # include the bump's peak
    projector = GeomAPI_ProjectPointOnSurf()
    (u0, u1), (v0, v1) = design.domain_u, design.domain_v
    projector.Init(occ, u0, u1, v0, v1)  # once; then Perform per point (DEPENDENCIES.md)
    for j, i in zip(rows, cols, strict=True):
        q = dev.points[j, i]
        projector.Perform(gp_Pnt(*map(float, q)))
        assert projector.NbPoints() > 0
        distance = projector.LowerDistance()
        u, v = projector.LowerDistanceParameters()
        p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        occ.D1(u, v, p, du, dv)
        normal = du.Crossed(dv)
        side = (q[0] - p.X()) * normal.X() + (q[1] - p.Y()) * normal.Y() + (q[2] - p.Z()) * normal.Z()
        expected = math.copysign(distance, side) if distance > 1e-9 else 0.0
        # 1e-6 mm: the contract asks micrometres; both are closest-point solvers to ~1e-10.
        assert dev.signed[j, i] == pytest.approx(expected, abs=1e-6)


def test_step_design_gives_the_same_numbers(case, tmp_path):
    """The design as a STEP file (the lofted design written by io.cad) instead of the CSV."""
    from bladerepair.io.cad import write_step

    design = case["result"].design
    write_step(design.surface, tmp_path / "design.step")
    again = compare_dir(case["out"], tmp_path / "design.step", surface=case["surface"],
                        n_rows=60, figures=False, report=False)
    assert again.design.kind == "step"
    by_id = {s["section"]: s for s in again.document["sections"]}
    ref = {s["section"]: s for s in case["result"].document["sections"]}
    for sid in REPAIRED:
        assert by_id[sid]["max"] == pytest.approx(ref[sid]["max"], abs=1e-8)  # STEP keeps 17 digits


def test_vectorised_projection_matches_the_generic_one(case):
    """The row method of BladeSurface.project (compare's samples) against its generic method."""
    dev = case["result"].deviation
    design = case["result"].design.surface
    frame = Frame.from_axis((0.0, 0.0, 1.0))
    # The whole map (the row method that compare carried before missed the closest point by up
    # to 8e-9 mm here, 1e-4 mm at the demo blade's leading edge; the generic method seeds
    # independently, on a 3D grid).
    rows = np.arange(dev.shape[0])
    q = dev.points
    _, signed, n_fallback = project_onto_design(design, q, dev.heights[rows], frame)
    assert np.array_equal(signed, dev.signed)
    generic = design.project(q.reshape(-1, 3), method="generic")
    assert generic.n_generic == q.size // 3
    assert np.abs(signed - generic.signed_distance.reshape(signed.shape)).max() < 1e-9
    assert n_fallback == 0
    q = dev.points[[3, 40, 100, 180]]
    # the same samples in any order (the rows are found from the heights)
    order = np.random.default_rng(3).permutation(q.size // 3)
    shuffled = design.project(q.reshape(-1, 3)[order])
    assert shuffled.n_generic == 0
    assert np.abs(shuffled.signed_distance - dev.signed[[3, 40, 100, 180]].ravel()[order]).max() < 1e-12


def test_bad_design_path_exits_2_with_one_line(case, tmp_path, capsys):
    code = main(["compare", str(case["out"]), "--design", str(tmp_path / "missing.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "missing.csv" in err[0] and "no such file" in err[0]


def test_folder_without_repair_exits_2(tmp_path, case, capsys):
    (tmp_path / "empty").mkdir()
    code = main(["compare", str(tmp_path / "empty"), "--design", str(case["design"])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "run bladerepair repair first" in err[0]


@pytest.mark.parametrize("shift, words", [(3.0, "median"), (500.0, "does not overlap")])
def test_far_away_design_exits_2(case, tmp_path, capsys, shift, words):
    from bladerepair.io.measurement import read_design_sections

    ids, pts = read_design_sections(case["design"])
    write_design_sections(tmp_path / "far.csv", ids, pts + np.array([shift, 0.0, 0.0]))
    before = (case["out"] / "error.json").read_bytes()
    code = main(["compare", str(case["out"]), "--design", str(tmp_path / "far.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and words in err[0] and "far.csv" in err[0]
    assert (case["out"] / "error.json").read_bytes() == before  # nothing written


def test_load_design_rejects_unknown_suffix(tmp_path):
    (tmp_path / "design.txt").write_text("x")
    with pytest.raises(Exception, match="STEP"):
        load_design(tmp_path / "design.txt")


def test_cli_prints_a_summary(case, capsys):
    code = main(["compare", str(case["out"]), "--design", str(case["design"]), "--n-u", "64",
                 "--n-rows", "20", "--no-report"])
    out = capsys.readouterr().out
    assert code == 0
    assert "repaired region" in out and "whole surface" in out


def test_cli_quiet_prints_nothing_and_still_writes(case, capsys):
    (case["out"] / "error.json").unlink(missing_ok=True)
    code = main(["compare", str(case["out"]), "--design", str(case["design"]), "--n-u", "64",
                 "--n-rows", "20", "--no-report", "--quiet"])
    assert code == 0
    assert capsys.readouterr().out == ""
    assert (case["out"] / "error.json").is_file()
