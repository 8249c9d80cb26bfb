"""The measurement plan (paper section 4) and `bladerepair plan`."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as PolygonPath

from bladerepair.cli.main import main
from bladerepair.density import (
    MIN_EDGE_POINTS,
    MIN_SIDE_POINTS,
    as_part_sampler,
    measurement_plan,
    point_bounds,
)
from bladerepair.errors import InputError
from bladerepair.io.measurement import read_measurements
from bladerepair.section import Frame, fit_section
from bladerepair.synth import Defect, plan_section, preset, simulate_to_files
from bladerepair.synth.blade import PART_NAMES

#: Exact geometry: the plan's points are evaluations of the analytic curve; the projection that
#: finds them again is exact to ~1e-12 mm.
EXACT = 1e-9


def _on_part(section, s, name, tol=1e-9):
    """Mask of parameters s on a part of a synthetic section, both joins included."""
    s0, s1 = section.part_ranges[name]
    return np.mod(s - s0 + tol, 1.0) <= (s1 - s0) + 2 * tol


def _polygon(section, n=20000):
    return PolygonPath(section.point2d(section.sample(n)))


@pytest.fixture(scope="module")
def compressor():
    blade = preset("compressor")
    return blade, blade.sections(blade.heights(5))


@pytest.mark.parametrize("side", ["pressure", "suction", "leading_edge"])
def test_plan_on_preset_is_on_the_exact_curve(compressor, side):
    blade, sections = compressor
    width = 2.0 if side == "leading_edge" else 9.0
    plan = measurement_plan(sections, width, defect_side=side)
    ref_part = "suction" if side == "leading_edge" else side
    assert [s.section_id for s in plan.sections] == [1, 2, 3, 4, 5]
    for exact, planned in zip(sections, plan.sections, strict=True):
        assert planned.status == "intact"
        assert np.all(planned.points[:, 2] == exact.height)
        s, distance = exact.project(planned.points)
        assert np.max(np.abs(distance)) < EXACT
        # approach vectors: the exact outward unit normals, in the section plane
        assert np.allclose(np.linalg.norm(planned.normals, axis=1), 1.0, atol=1e-12)
        assert np.allclose(planned.normals, exact.normal(s), atol=1e-9)
        # the counts are those of the simulated CMM with the criterion
        counts, part, bounds = plan_section(exact, points_per_part="density",
                                            defect=Defect(side, 0.5, width, sections=(1, 5)))
        assert dict(planned.counts) == counts and part == ref_part == planned.defect_part
        assert planned.check.ok and planned.check.m == counts[ref_part]
        assert planned.check.bounds.length == pytest.approx(exact.part_length(ref_part), abs=1e-9)
        # equal arc-length spacing on every part, at least the floors on edges and sides
        for name in PART_NAMES:
            on = _on_part(exact, s, name)
            assert on.sum() == planned.counts[name]
            along = np.sort(np.mod(exact.arc_length_at(s[on]) - exact.arc_length_at(
                exact.part_ranges[name][0])[0] + 1e-9, exact.arc_length) - 1e-9)
            gaps = np.diff(along)
            assert np.allclose(gaps, planned.spacing[name], rtol=0, atol=1e-9)
            least = MIN_EDGE_POINTS if name.endswith("edge") else MIN_SIDE_POINTS
            assert planned.counts[name] >= least
        assert planned.n_points == sum(planned.counts.values()) - 4


def test_approach_vectors_point_out_of_the_material(compressor):
    blade, sections = compressor
    plan = measurement_plan(sections, 9.0, defect_side="pressure")
    eps = 1e-3  # mm; well below the thinnest trailing edge (0.3 mm) and above the polygon's sagitta
    for exact, planned in zip(sections, plan.sections, strict=True):
        polygon = _polygon(exact)
        p, n = planned.points[:, :2], planned.normals[:, :2]
        assert not polygon.contains_points(p + eps * n).any()
        assert polygon.contains_points(p - eps * n).all()
        assert np.all(planned.normals[:, 2] == 0.0)


def test_plan_in_another_frame():
    blade = preset("turbine")
    sections = blade.sections(blade.heights(3))
    frame = Frame.from_axis((1.0, 0.0, 0.0))
    plan = measurement_plan(sections, 10.0, defect_side="suction", frame=frame)
    base = measurement_plan(sections, 10.0, defect_side="suction")
    for a, b in zip(plan.sections, base.sections, strict=True):
        uv, h = frame.to_plane(a.points)
        assert np.allclose(uv, b.points[:, :2], atol=1e-12) and np.allclose(h, b.height)
        assert np.allclose(a.normals @ frame.axis, 0.0, atol=1e-15)


def test_plan_marks_defective_sections_and_checks_arguments(compressor):
    _, sections = compressor
    plan = measurement_plan(sections, 9.0, defective=[2, 3])
    assert [s.status for s in plan.sections] == ["intact", "defective", "defective", "intact",
                                                 "intact"]
    ids, points, normals, status = plan.rows()
    assert len(ids) == len(points) == len(normals) == len(status) == plan.n_points
    with pytest.raises(InputError, match="defective section 9"):
        measurement_plan(sections, 9.0, defective=[9])
    with pytest.raises(InputError, match="not below the length"):
        measurement_plan(sections, 40.0)
    with pytest.raises(InputError, match="positive"):
        measurement_plan(sections, 0.0)
    with pytest.raises(InputError, match="defect side"):
        measurement_plan(sections, 9.0, defect_side="trailing_edge")
    with pytest.raises(InputError, match="ascending"):
        measurement_plan(sections[::-1], 9.0)
    with pytest.raises(InputError, match="ascending"):
        measurement_plan(sections, 9.0, section_ids=[1, 2, 2, 3, 4])
    with pytest.raises(InputError, match="at least one"):
        measurement_plan([], 9.0)
    with pytest.raises(TypeError, match="reference section"):
        measurement_plan([object()], 9.0)


def test_plan_on_a_fitted_section_is_on_its_curve():
    blade = preset("compressor")
    h = 30.0
    exact = blade.section(h)
    pts = exact.point2d(np.concatenate([
        exact.part_s_at_arc_length(n, np.linspace(0, exact.part_length(n), c)[:-1])
        for n, c in zip(PART_NAMES, (9, 31, 9, 31), strict=True)]))
    fitted = fit_section(pts, height=h)
    plan = measurement_plan([fitted], 8.0, defect_side="pressure")
    planned = plan.sections[0]
    assert planned.part_names == fitted.part_names
    sampler = as_part_sampler(fitted)
    for name in fitted.part_names:
        assert sampler.part_length(name) == pytest.approx(fitted.part_length(name), rel=1e-7)
    proj = fitted.project(planned.points[:, :2])
    assert proj.distance.max() < EXACT
    assert np.allclose(planned.normals[:, :2], fitted.normal(proj.u), atol=1e-9)
    # equal spacing on the defect's side, by an independent arc length
    from bladerepair.bspline import arc_length

    k = planned.part_names.index("pressure")
    on = np.flatnonzero(planned.part == k)
    u = np.unwrap(proj.u[on] * 2 * np.pi) / (2 * np.pi)
    gaps = [arc_length(fitted.curve, a, b) for a, b in zip(u[:-1], u[1:], strict=True)]
    assert np.allclose(gaps, planned.spacing["pressure"], rtol=1e-6)
    polygon = PolygonPath(fitted.sample(20000))
    p, n = planned.points[:, :2], planned.normals[:, :2]
    assert not polygon.contains_points(p + 1e-3 * n).any()
    assert polygon.contains_points(p - 1e-3 * n).all()
    # the fitted reference follows the design to the interpolation error of 30 points a side
    _, distance = exact.project(planned.points)
    assert np.max(np.abs(distance)) < 0.01


# --- the command line --------------------------------------------------------------------------


def test_plan_cli_on_preset(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    code = main(["plan", "--preset", "compressor", "--sections", "4", "--defect-side", "pressure",
                 "--defect-width", "10", "--defective", "2:3", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "wrote" in printed and "plan.csv" in printed
    assert "m_min" in printed and "m_max" in printed and "spacing" in printed
    assert "within [" in printed
    m = read_measurements(out)
    assert m.has_status and m.has_normals
    assert m.status == ("intact", "defective", "defective", "intact")
    assert any("l0 = 10 mm" in c for c in m.comments)
    assert any(c.startswith("section 1: l = ") and "m in [" in c for c in m.comments)
    blade = preset("compressor")
    assert np.allclose(m.heights, blade.heights(4))
    for i in range(m.n_sections):
        exact = blade.section(m.heights[i])
        s, distance = exact.project(m.points[i])
        assert np.max(np.abs(distance)) < EXACT
        assert np.allclose(np.linalg.norm(m.normals[i], axis=1), 1.0, atol=1e-12)
        polygon = _polygon(exact)
        assert not polygon.contains_points(m.points[i][:, :2] + 1e-3 * m.normals[i][:, :2]).any()
        # the file obeys the window on the defect's side, judged on the exact geometry
        count = int(_on_part(exact, s, "pressure").sum())
        assert point_bounds(exact.part_length("pressure"), 10.0).verdict(count) == "ok"


def test_plan_cli_on_reference(tmp_path, capsys):
    ref = tmp_path / "ref.csv"
    simulate_to_files(ref, blade="turbine", n_sections=6, noise=0.0, points_per_part=25,
                      defect=Defect("suction", 0.5, 8.0, sections=(3, 4)), seed=1,
                      design=tmp_path / "design.csv")
    out = tmp_path / "plan.csv"
    code = main(["plan", "--reference", str(ref), "--defect-side", "suction", "--defect-width",
                 "8", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "left out" in printed and "sections 3, 4" in printed
    assert "reference as measured: 25 points on the suction side" in printed
    m = read_measurements(out)
    assert m.section_ids.tolist() == [1, 2, 5, 6]
    reference = read_measurements(ref)
    blade = preset("turbine")
    for i, sid in enumerate(m.section_ids):
        j = reference.index_of(int(sid))
        assert np.allclose(m.heights[i], reference.heights[j])
        fitted = fit_section(reference.points[j][:, :2], height=float(reference.heights[j]))
        assert fitted.project(m.points[i][:, :2]).distance.max() < EXACT
        _, distance = blade.section(m.heights[i]).project(m.points[i])
        # the fitted reference's own interpolation error (25 points a part; 0.04 mm measured)
        assert np.max(np.abs(distance)) < 0.1


def _one_line_error(capsys, argv) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors (unknown choice, exclusive options)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("bladerepair plan: error: ")
    return err


@pytest.mark.parametrize(("extra", "match"), [
    (["--defect-width", "0"], "--defect-width must be a positive"),
    (["--defect-width", "-2"], "--defect-width must be a positive"),
    (["--defect-width", "40"], "not below the length"),
    (["--defect-width", "10", "--fraction", "1.5"], "--fraction"),
    (["--defect-width", "10", "--defective", "12"], "defective section 12"),
    (["--defect-width", "10", "--defective", "x"], "--defective"),
    (["--defect-width", "10", "--sections", "0"], "--sections"),
    (["--defect-width", "10", "--heights", "30,20"], "increasing"),
    (["--defect-width", "10", "--probe-radius", "1"], "--reference only"),
])
def test_plan_cli_bad_input(tmp_path, capsys, extra, match):
    out = tmp_path / "plan.csv"
    argv = ["plan", "--preset", "compressor", "--defect-side", "pressure", *extra, "--out", str(out)]
    assert match in _one_line_error(capsys, argv)
    assert not out.exists()


def test_plan_cli_bad_sources(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    base = ["--defect-side", "pressure", "--defect-width", "10", "--out", str(out)]
    assert "no such file" in _one_line_error(capsys, ["plan", "--reference",
                                                      str(tmp_path / "missing.csv"), *base])
    assert "--preset must be one of" in _one_line_error(capsys, ["plan", "--preset", "rotor", *base])
    assert "invalid choice" in _one_line_error(capsys, ["plan", "--preset", "fan", "--defect-side",
                                                        "hub", "--defect-width", "3", "--out",
                                                        str(out)])
    assert "not allowed with" in _one_line_error(capsys, ["plan", "--preset", "fan", "--reference",
                                                          "x.csv", *base])
    ref = tmp_path / "ref.csv"
    simulate_to_files(ref, n_sections=3, points_per_part=20, design=tmp_path / "d.csv")
    assert "--preset only" in _one_line_error(capsys, ["plan", "--reference", str(ref),
                                                       "--sections", "3", *base])
    before = ref.read_bytes()
    assert "refusing to overwrite" in _one_line_error(capsys, ["plan", "--reference", str(ref),
                                                               "--defect-side", "pressure",
                                                               "--defect-width", "10", "--out",
                                                               str(ref)])
    assert ref.read_bytes() == before
    assert not out.exists()


def test_plan_cli_help_names_units(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "mm" in text and "--defect-width MM" in text and "[18, 36]" in text
