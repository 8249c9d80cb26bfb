"""Faulty measurements and bad command-line input (issue 7, parts 2 and 5): each gets one line
naming the file, the line or section, and the fix; a refusal exits 2 and writes nothing; a
warning is one line on stderr and is recorded in summary.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bladerepair.checks import (
    INCH_CHORD,
    METRE_CHORD,
    check_measurement,
    curve_crossing,
    span_limit,
)
from bladerepair.cli.main import main
from bladerepair.errors import InputError
from bladerepair.io.measurement import InputWarning, read_measurements, write_measurements
from bladerepair.synth import Defect, measure, preset

OUTLIER = 0.05  # mm


def _write(path, sim, points=None, *, status=True):
    write_measurements(path, sim.section_ids, sim.points if points is None else points,
                       status=list(sim.status) if status else None)
    return path


def _intact(n=4, *, seed=0, name="compressor", counts=None):
    """A small all-intact blade: the repair is only the interpolation (fast)."""
    blade = preset(name)
    return measure(blade, blade.heights(n), points_per_part=counts, rng=seed)


def _mid_row(sim, section_id, part):
    rows = sim.rows(section_id)
    on = rows[sim.part[rows] == part]
    return int(on[len(on) // 2])


def _stderr_lines(capsys):
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def _refused(capsys, argv, *words):
    """Run the CLI; assert exit 2, one stderr line holding ``words``; return the line."""
    code = main(argv)
    err = _stderr_lines(capsys)
    assert code == 2, err
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    for w in words:
        assert w in err[0], err[0]
    return err[0]


# --- outliers through the command line ----------------------------------------------------------


@pytest.fixture(scope="module")
def outlier_file(tmp_path_factory):
    sim = _intact(seed=1)
    row = _mid_row(sim, 2, 1)
    pts = sim.points.copy()
    pts[row] += OUTLIER * sim.surface_normals[row]
    path = _write(tmp_path_factory.mktemp("outlier") / "measured.csv", sim, pts)
    return path, row + 2, pts[row]  # the file has no comments: data row k is on line k + 2


def test_outlier_is_a_warning_with_its_line(outlier_file, tmp_path, capsys):
    path, line, _ = outlier_file
    code = main(["repair", str(path), "--out", str(tmp_path / "out"), "--no-surface", "--quiet"])
    err = _stderr_lines(capsys)
    assert code == 0
    # the outlier, then (after the run) the note on the points the test could not check
    assert len(err) == 2 and "outlier check:" in err[1], err
    assert err[0].startswith(f"bladerepair repair: warning: {path}: line {line}: section 2: ")
    assert "--drop-outliers" in err[0]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [o["line"] for o in summary["outliers"]["outliers"]] == [line]
    assert summary["outliers"]["dropped"] is False
    assert any(f"line {line}:" in w for w in summary["warnings"])
    used = np.loadtxt(tmp_path / "out" / "points.csv", delimiter=",", skiprows=1,
                      usecols=(2, 3, 4))
    assert len(used) == len(path.read_text().splitlines()) - 1  # every point used


def test_drop_outliers_leaves_the_point_out(outlier_file, tmp_path, capsys):
    path, line, point = outlier_file
    before = path.read_bytes()
    code = main(["repair", str(path), "--out", str(tmp_path / "out"), "--no-surface", "--quiet",
                 "--drop-outliers"])
    err = _stderr_lines(capsys)
    assert code == 0
    assert len(err) == 2 and f"line {line}:" in err[0] and "left out of the repair" in err[0]
    assert "outlier check:" in err[1]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["outliers"]["dropped"] is True
    assert summary["sections"][1]["n_points"] == summary["sections"][0]["n_points"] - 1
    used = np.loadtxt(tmp_path / "out" / "points.csv", delimiter=",", skiprows=1,
                      usecols=(2, 3, 4))
    assert np.min(np.linalg.norm(used - point, axis=1)) > 1e-3  # not among the points used
    assert path.read_bytes() == before  # the input is never modified


def test_batch_passes_drop_outliers_through(outlier_file, tmp_path, capsys):
    path, line, _ = outlier_file
    jobs = tmp_path / "jobs"
    jobs.mkdir()
    (jobs / "blade.csv").write_bytes(path.read_bytes())
    code = main(["batch", str(jobs), "--out", str(tmp_path / "fleet"), "--no-surface", "--quiet",
                 "--drop-outliers"])
    capsys.readouterr()
    assert code == 0
    summary = json.loads((tmp_path / "fleet" / "blade" / "summary.json").read_text())
    assert summary["outliers"]["dropped"] is True
    assert [o["line"] for o in summary["outliers"]["outliers"]] == [line]


# --- reversed, self-intersecting, single, all defective -----------------------------------------


def test_reversed_sections_simply_work(tmp_path):
    # rows clockwise (reversed) in one section and shuffled in another: the same repair
    from bladerepair.pipeline import run_repair

    sim = _intact(seed=2)
    order = np.arange(len(sim.points))
    r2, r3 = sim.rows(2), sim.rows(3)
    order[r2] = r2[::-1]
    order[r3] = np.random.default_rng(0).permutation(r3)
    a = _write(tmp_path / "ccw.csv", sim)
    write_measurements(tmp_path / "cw.csv", sim.section_ids[order], sim.points[order],
                       status=list(sim.status[order]))
    for name in ("ccw", "cw"):
        run_repair(tmp_path / f"{name}.csv", tmp_path / name, surface=False, report=False)
    ccw = np.loadtxt(tmp_path / "ccw" / "sections.csv", delimiter=",", skiprows=1, usecols=(2, 3, 4))
    cw = np.loadtxt(tmp_path / "cw" / "sections.csv", delimiter=",", skiprows=1, usecols=(2, 3, 4))
    # the same curves through the same points, sampled from the same start: to round-off
    np.testing.assert_allclose(cw, ccw, atol=1e-9)
    assert a.exists()


def test_self_intersecting_section_is_refused(tmp_path, capsys):
    # a point 0.2 mm inside a 0.45 mm thick trailing edge probed with 5 points: the polygon of the
    # points is simple, the quintic through them loops
    blade = preset("compressor")
    counts = {"leading_edge": 7, "suction": 12, "trailing_edge": 5, "pressure": 12}
    sim = measure(blade, [30.0, 40.0, 50.0, 60.0], points_per_part=counts, rng=0)
    rows = sim.rows(4)
    row = int(rows[sim.part[rows] == 2][2])
    pts = sim.points.copy()
    pts[row] -= 0.2 * sim.surface_normals[row]
    path = _write(tmp_path / "crossed.csv", sim, pts)
    out = tmp_path / "out"
    code = main(["repair", str(path), "--out", str(out), "--no-surface", "--quiet"])
    err = _stderr_lines(capsys)
    assert code == 2
    assert err[-1].startswith(f"bladerepair repair: error: {path}: section 4: ")
    assert "crosses itself" in err[-1]
    assert str(row + 2) in err[-1].split("by lines ")[1].split(":")[0].split(" and ")
    assert all(" warning: " in e for e in err[:-1])
    assert not out.exists() or not any(out.iterdir())  # nothing written


def test_curve_crossing_finds_a_loop_and_not_a_simple_curve():
    from bladerepair.bspline import interpolate_closed

    t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    assert curve_crossing(interpolate_closed(np.c_[3 * np.cos(t), np.sin(t)])) is None
    eight = interpolate_closed(np.c_[np.sin(t), 0.5 * np.sin(2 * t)])
    assert np.allclose(curve_crossing(eight), (0.0, 0.0), atol=1e-6)


def test_the_crossing_sweep_misses_no_crossing_pair():
    # curve_crossing decides by a sweep over the edges' extents: its candidates must hold every
    # pair that crosses (all pairs tested), on scattered polygons, with ties and axis-parallel
    # edges too, and leave few on a blade's polygon
    from bladerepair.section import _crossing_pairs, _overlapping_pairs, fit_section

    sim = _intact(2)
    curve = fit_section(sim.points[sim.rows(sim.section_ids[0])][:, :2]).curve
    blade = curve(np.linspace(0, 1, 2000, endpoint=False))
    assert len(_overlapping_pairs(blade, np.roll(blade, -1, axis=0))[0]) < 20
    rng = np.random.default_rng(2)
    for p in (blade, rng.normal(size=(300, 2)), rng.normal(size=(300, 2)) * [0.1, 3.0],
              np.round(rng.normal(size=(300, 2)) * 3)):
        q = np.roll(p, -1, axis=0)
        i, j, cross = _crossing_pairs(p, q, *np.triu_indices(len(p), 1))
        a, b = _overlapping_pairs(p, q)
        swept = set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist(), strict=True))
        assert len(swept) == len(a)  # each pair once
        assert set(zip(i[cross].tolist(), j[cross].tolist(), strict=True)) <= swept


def test_single_section_is_refused(tmp_path, capsys):
    sim = _intact(2, seed=3)
    keep = sim.section_ids == 1
    path = tmp_path / "one.csv"
    write_measurements(path, sim.section_ids[keep], sim.points[keep])
    _refused(capsys, ["repair", str(path), "--out", str(tmp_path / "out")],
             str(path), "only one section", "section 1")
    assert not (tmp_path / "out").exists()


def test_every_section_defective_is_refused(tmp_path, capsys):
    sim = _intact(3, seed=4)
    path = tmp_path / "all.csv"
    write_measurements(path, sim.section_ids, sim.points, status=["defective"] * len(sim.points))
    _refused(capsys, ["repair", str(path), "--out", str(tmp_path / "out")],
             str(path), "every section is defective", "intact section is needed")


# --- defects the method cannot repair ------------------------------------------------------------


def _one_side_only(tmp_path, side_points, section=2, n_sections=3):
    """``section`` (of ``n_sections``) defective with only its suction side measured: no edge,
    no thickness."""
    blade = preset("compressor")
    counts = {"leading_edge": 9, "suction": side_points, "trailing_edge": 9, "pressure": 21}
    sim = measure(blade, blade.heights(n_sections), points_per_part=counts, rng=5)
    rows = sim.rows(section)
    drop = rows[sim.part[rows] != 1]
    keep = np.setdiff1d(np.arange(len(sim.points)), drop)
    status = np.where(sim.section_ids == section, "defective", "intact")
    path = tmp_path / "one_side.csv"
    write_measurements(path, sim.section_ids[keep], sim.points[keep], status=list(status[keep]))
    return path


def test_defective_section_without_usable_feature_is_refused(tmp_path, capsys):
    path = _one_side_only(tmp_path, 12)  # sparse: the gap is within reach, the features are not
    _refused(capsys, ["repair", str(path), "--out", str(tmp_path / "out")],
             str(path), "section 2", "no usable feature", "not repaired")


def test_defect_wider_than_the_deformation_can_span_is_refused(tmp_path, capsys):
    # the tip section, repaired from the one intact section below (the deformation alone: no
    # height trend to extrapolate); 0.9 mm spacing: 2 x 2k spans reach 18 mm, the gap is 32 mm
    path = _one_side_only(tmp_path, 40, section=2, n_sections=2)
    line = _refused(capsys, ["repair", str(path), "--out", str(tmp_path / "out")],
                    str(path), "section 2", "deformation can span", "bladerepair plan")
    width, limit = (float(w.split()[0]) for w in
                    (line.split("at least ")[1], line.split("more than the ")[1]))
    assert width > limit


def test_span_limit_is_twice_the_papers_reach():
    # the paper's example: l = 35 mm measured with m = 21 (spacing 1.75) spans 2k spans = 17.5 mm
    # from one side; m_max = 2kl/l0 + 1 = 21 at l0 = 17.5
    assert span_limit(35.0 / 20) == pytest.approx(2 * 17.5)


def test_too_wide_for_the_criterion_is_a_warning_with_the_counts(tmp_path):
    # measured with the paper's density for a 9 mm defect, the defect is 14 mm: warn, repair
    from bladerepair.pipeline import run_repair
    from bladerepair.synth import plan_section

    blade = preset("compressor")
    heights = blade.heights(5)
    mid = blade.section(heights[2])
    counts, _, _ = plan_section(mid, points_per_part="density",
                                defect=Defect("pressure", 0.5, 9.0, sections=(5, 5)))
    sim = measure(blade, heights, points_per_part=counts,
                  defect=Defect("pressure", 0.5, 14.0, sections=(5, 5)), rng=6)
    path = _write(tmp_path / "wide.csv", sim)
    run = run_repair(path, tmp_path / "out", surface=False, report=False)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    too_many = [w for w in summary["warnings"] if "too many" in w]
    assert too_many and all("take " in w for w in too_many)
    assert tuple(summary["warnings"]) == run.warnings


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


# --- units ------------------------------------------------------------------------------------


@pytest.mark.parametrize("scale, unit, factor", [(1e-3, "metres", "1000"),
                                                 (1 / 25.4, "inches", "25.4"),
                                                 (1.0, None, None)])
def test_units_that_look_wrong_are_a_warning(tmp_path, scale, unit, factor):
    sim = _intact(3, seed=7)
    path = tmp_path / "scaled.csv"
    write_measurements(path, sim.section_ids, sim.points * scale)
    measurement = read_measurements(path)
    with pytest.warns(InputWarning) if unit else _no_raise() as record:
        _, checks = check_measurement(measurement)
    units = [w for w in checks.warnings if "looks like it is in" in w]
    if unit is None:
        assert units == [] and checks.chord > INCH_CHORD
    else:
        assert len(units) == 1 and unit in units[0] and factor in units[0]
        assert units[0].startswith(f"{path}: ")
        assert checks.chord < (METRE_CHORD if unit == "metres" else INCH_CHORD)
        assert any(str(w.message) == units[0] for w in record)


def test_dropping_outliers_that_leave_too_few_points_is_refused(tmp_path):
    from bladerepair.outliers import Outlier, OutlierReport, without_outliers

    sim = _intact(3, seed=8)
    m = read_measurements(_write(tmp_path / "m.csv", sim))
    report = OutlierReport(tuple(Outlier(3, k, int(m.rows[2][k]), 0.1, 0.025)
                                 for k in range(len(m.points[2]) - 5)), 0.001, m.n_points,
                           m.n_points)
    with pytest.raises(InputError, match=r"section 3: dropping its \d+ outliers leaves 5 points"):
        without_outliers(m, report)


# --- compare, plan, simulate: bad arguments --------------------------------------------------------


@pytest.mark.parametrize("make, words", [
    (lambda d: d / "missing.csv", ["missing.csv", "no such file"]),
    (lambda d: (d / "folder.csv").mkdir() or d / "folder.csv", ["folder.csv", "is a folder"]),
    (lambda d: (d / "bad.csv").write_text("section,x,y\n1,2,3\n") and d / "bad.csv",
     ["bad.csv: line 1", "missing required column 'z'"]),
    (lambda d: (d / "design.txt").write_text("x") and d / "design.txt",
     ["design.txt", "expected a STEP"]),
])
def test_compare_bad_design_is_refused_before_the_folder_is_read(tmp_path, capsys, make, words):
    # the folder is empty: the design is checked first, so its problem is the one reported
    design = make(tmp_path)
    (tmp_path / "empty").mkdir()
    _refused(capsys, ["compare", str(tmp_path / "empty"), "--design", str(design)],
             "bladerepair compare: error: --design" if "line 1" not in words[0] else "error:",
             *words)


def test_compare_refuses_a_design_far_over_part_of_the_blade(tmp_path):
    # a design whose top section is 3 mm off: close in the median, millimetres off over a third
    # of the blade (the measurement file itself, given as the design, now compares correctly)
    from bladerepair.compare import FAR_MEDIAN, compare_dir
    from bladerepair.pipeline import run_repair
    from bladerepair.surface import loft

    sim = _intact(4, seed=9)
    path = _write(tmp_path / "measured.csv", sim, status=False)
    run = run_repair(path, tmp_path / "out", surface=False, report=False)
    surface = loft([rep.section for rep in run.result.sections], run.result.frame)
    moved = sim.points.copy()
    moved[sim.rows(int(sim.section_ids[-1])), 0] += 3.0
    design = _write(tmp_path / "design.csv", sim, moved, status=False)
    with pytest.raises(InputError, match=r"design\.csv: the design lies more than 1 mm .* over "
                                         r"more than 5 % of it"):
        compare_dir(tmp_path / "out", design, surface=surface, n_u=64, n_rows=20, figures=False,
                    report=False)
    assert FAR_MEDIAN == 1.0
    assert not (tmp_path / "out" / "error.json").exists()


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--sections", "100000"], ["--sections", "at most 500"]),
    (["simulate", "--noise", "10"], ["--noise", "from 0 to 1"]),
    (["simulate", "--seed", "-5"], ["--seed", ">= 0"]),
    (["simulate", "--points-per-part", "100000"], ["--points-per-part", "from 2 to 1000"]),
    (["simulate", "--design-points", "10000000"], ["--design-points", "from 2000 to 100000"]),
    (["simulate", "--heights", "10,5"], ["--heights", "strictly increasing"]),
    (["simulate", "--defect-side", "pressure", "--defect-sections", "2:3", "--defect-width",
      "0.001"], ["--defect-width 0.001 mm", "points on the pressure side"]),
    (["plan", "--preset", "compressor", "--defect-side", "pressure", "--defect-width", "0.001"],
     ["--defect-width 0.001 mm", "at least", "pressure side"]),
    (["plan", "--preset", "compressor", "--defect-side", "pressure", "--defect-width", "10",
      "--sections", "100000"], ["--sections", "at most 500"]),
])
def test_simulate_and_plan_bad_numbers(tmp_path, capsys, argv, words):
    out = tmp_path / "out.csv"
    _refused(capsys, [*argv, "--out", str(out)], *words)
    assert not out.exists()


def test_simulate_out_folder_is_refused(tmp_path, capsys):
    _refused(capsys, ["simulate", "--out", str(tmp_path)], "--out", "is a folder")


def test_compare_bad_numbers(tmp_path, capsys):
    _refused(capsys, ["compare", str(tmp_path), "--design", "d.csv", "--n-u", "100000"],
             "--n-u", "from 16 to 2000")
    _refused(capsys, ["compare", str(tmp_path), "--design", "d.csv", "--n-rows", "1"],
             "--n-rows", "from 2 to 2000")


def test_repair_bad_samples(tmp_path, capsys):
    _refused(capsys, ["repair", "m.csv", "--out", str(tmp_path / "o"), "--samples", "1000000000"],
             "--samples", "at most 100000")
    assert not (tmp_path / "o").exists()
