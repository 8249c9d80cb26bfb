"""Tests of bladerepair.evaluation: normal deviation and error statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from bladerepair import bspline as bs
from bladerepair.evaluation import (
    ErrorStats,
    design_from_sections,
    error_stats,
    normal_deviation,
    repaired_region,
    sample_surface,
)
from bladerepair.surface import loft_sections
from bladerepair.synth import preset

PARTS = ("leading_edge", "suction", "trailing_edge", "pressure")


def blade_curves(blade, heights, bump=0.0):
    """Closed quintics through CMM-like points of exact sections (and their joins); ``bump``
    pushes the middle of the suction side out by that much (mm), a planted repair error."""
    curves, joins = [], []
    for sec in blade.sections(heights):
        s, starts = [], []
        for part, m in zip(PARTS, (30, 60, 20, 60), strict=True):
            starts.append(sum(len(x) for x in s))
            s.append(sec.part_s_at_arc_length(part, sec.part_length(part) * np.arange(m) / m))
        s = np.concatenate(s)
        pts = sec.point2d(s)
        if bump:
            lo, hi = sec.part_ranges["suction"]
            t = np.clip((s - lo) / (hi - lo), 0, 1)
            pts = pts + bump * (np.sin(np.pi * t) ** 4)[:, None] * sec.normal2d(s)
        u = bs.parameterize(pts, closed=True)
        curves.append(bs.interpolate_closed(pts, u))
        joins.append(u[[starts[1], starts[2], starts[3], starts[0]]])
    return curves, joins


@pytest.fixture(scope="module")
def pair():
    """A design (9 sections) and a 'repaired' blade (5 sections, one with a 20 µm bump)."""
    blade = preset("compressor")
    design_h = np.linspace(0.0, 70.0, 9)
    design = loft_sections(*blade_curves(blade, design_h)[:1], design_h,
                           joins=blade_curves(blade, design_h)[1], n_u=600)
    heights = np.array([2.0, 17.0, 35.0, 52.0, 68.0])
    curves, joins = blade_curves(blade, heights)
    bumped, bumped_joins = blade_curves(blade, heights[2:3], bump=0.02)
    curves[2], joins[2] = bumped[0], bumped_joins[0]
    repaired = loft_sections(curves, heights, joins=joins, n_u=600)
    return blade, design, repaired, heights


# --- statistics ---------------------------------------------------------------------------------


def test_error_stats():
    d = np.array([0.003, -0.004, 0.0, 0.012])
    s = error_stats(d)
    assert s == ErrorStats(0.012, 0.019 / 4, math.sqrt((9e-6 + 16e-6 + 144e-6) / 4), 4)
    m = error_stats(d, mask=[True, True, False, False])
    assert m.max == 0.004 and m.n_points == 2 and np.isclose(m.mean, 0.0035)
    empty = error_stats(d, mask=np.zeros(4, bool))
    assert empty.n_points == 0 and math.isnan(empty.max)
    assert empty.to_dict() == {"max": None, "mean": None, "rms": None, "n_points": 0}
    assert error_stats(d).to_dict()["n_points"] == 4
    with pytest.raises(ValueError, match="mask"):
        error_stats(d, mask=[True])


def test_repaired_region():
    heights = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    v = np.linspace(-1, 41, 85)
    mask = repaired_region(v, heights, [False, True, True, False, False])
    assert np.array_equal(mask, (v >= 5.0) & (v <= 25.0))
    assert np.array_equal(repaired_region(v, heights, [False] * 5), np.zeros(85, bool))
    assert np.array_equal(repaired_region(v, heights, [True, False, False, False, True]),
                          (v <= 5.0) | (v >= 35.0))


def test_sample_surface(pair):
    _, design, _, _ = pair
    points, (u, v) = sample_surface(design, 100)
    assert points.shape == (len(u), 3) and len(np.unique(u)) == 100
    assert np.isclose(v.min(), 0.0) and np.isclose(v.max(), 70.0) and len(np.unique(v)) == 141
    assert np.abs(points - design.evaluate(u, v)).max() < 1e-12


# --- the deviation ------------------------------------------------------------------------------


def test_deviation_sign_is_positive_outside_the_material():
    theta = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    ring = np.c_[3 * np.cos(theta), np.sin(theta)]
    design = loft_sections([bs.interpolate_closed(ring)] * 2, [0.0, 5.0], n_u=160)
    fat = loft_sections([bs.interpolate_closed(ring * 1.01)] * 2, [0.0, 5.0], n_u=160)
    thin = loft_sections([bs.interpolate_closed(ring * 0.99)] * 2, [0.0, 5.0], n_u=160)
    assert normal_deviation(fat, design).min() > 0
    assert normal_deviation(thin, design).max() < 0


def test_deviation_recovers_the_planted_bump(pair):
    blade, design, repaired, heights = pair
    points, (u, v) = sample_surface(repaired, 400)
    dev = normal_deviation(repaired, design, points)
    at = np.abs(v - heights[2]) < 1e-9
    # the 20 µm bump on the suction side of the middle section, outward (material added); the
    # rest is the sections' interpolation error (~5 µm at the edges) and the loft's
    assert 0.017 < dev[at].max() < 0.023
    quiet = np.abs(v - heights[2]) > 25
    assert np.abs(dev[quiet]).max() < 0.01


def test_deviation_agrees_with_occ_projection(pair, tmp_path):
    """The independent check: OCC's GeomAPI_ProjectPointOnSurf on the design read from STEP."""
    pytest.importorskip("OCP")
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt, gp_Vec
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from bladerepair.io import cad

    _, design, repaired, _ = pair
    cad.write_step(design, tmp_path / "design.step")
    shape = cad._read_shape(tmp_path / "design.step")
    face = TopoDS.Face_s(TopExp_Explorer(shape, TopAbs_FACE).Current())
    occ = BRep_Tool.Surface_s(face)
    u0, u1, v0, v1 = occ.Bounds()
    projector = GeomAPI_ProjectPointOnSurf()
    projector.Init(occ, u0, u1, v0, v1)
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, 1, 300), rng.uniform(1.0, 69.0, 300)
    points = repaired.evaluate(u, v)
    ours = normal_deviation(repaired, cad.read_surface(tmp_path / "design.step"), points)
    theirs = np.empty(len(points))
    for i, p in enumerate(points):
        projector.Perform(gp_Pnt(*p))
        a, b = projector.LowerDistanceParameters()
        foot, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        occ.D1(a, b, foot, du, dv)
        n = du.Crossed(dv)
        side = (p[0] - foot.X()) * n.X() + (p[1] - foot.Y()) * n.Y() + (p[2] - foot.Z()) * n.Z()
        theirs[i] = math.copysign(projector.LowerDistance(), side)
    assert np.abs(ours - theirs).max() < 1e-6


def test_deviation_from_a_design_file_equals_the_deviation_from_the_surface(pair, tmp_path):
    pytest.importorskip("OCP")
    from bladerepair.io import cad

    _, design, repaired, _ = pair
    points, _ = sample_surface(repaired, 200, 30)
    direct = normal_deviation(repaired, design, points)
    for name, writer in (("d.step", cad.write_step), ("d.igs", cad.write_iges)):
        writer(design, tmp_path / name)
        from_file = normal_deviation(repaired, cad.read_surface(tmp_path / name), points)
        assert np.abs(from_file - direct).max() < 1e-6  # IGES: 10 digits


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(angles=st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
       shift=st.lists(st.floats(-500, 500), min_size=3, max_size=3))
def test_deviation_is_unchanged_by_a_rigid_motion_of_everything(pair, angles, shift):
    _, design, repaired, _ = pair
    rot = Rotation.from_euler("zyx", angles).as_matrix()
    points, _ = sample_surface(repaired, 60, 12)
    d0 = normal_deviation(repaired, design, points)
    d1 = normal_deviation(repaired.transformed(rot, shift), design.transformed(rot, shift),
                          points @ rot.T + np.asarray(shift))
    assert np.abs(d0 - d1).max() < 1e-9


def test_design_from_dense_sections_is_close_to_the_exact_design():
    """A ``section,x,y,z`` design: dense sections every 5 mm, starting anywhere, either way round."""
    blade = preset("compressor")
    heights = np.arange(0.0, 70.1, 5.0)
    rng = np.random.default_rng(1)
    sections, curves = [], []
    for sec in blade.sections(heights):
        pts = sec.point(sec.sample(1000))
        curves.append(bs.interpolate_closed(pts[:, :2]))
        pts = np.roll(pts, rng.integers(1000), axis=0)
        sections.append(pts[::-1] if rng.random() < 0.5 else pts)
    design = design_from_sections(sections)
    u = np.linspace(0, 1, 3000, endpoint=False)
    fit = max(np.abs(s.project(c(u))[1]).max() for s, c in zip(blade.sections(heights), curves,
                                                               strict=True))
    at = max(np.abs(blade.section(h).project(design.evaluate(u, h))[1]).max() for h in heights)
    mid = heights[:-1] + 2.5
    between = max(np.abs(blade.section(h).project(design.evaluate(u, h))[1]).max() for h in mid)
    # At the sections the design is as good as the interpolation of its points (1000 at equal arc
    # length: 7e-4 mm at the joins of the 0.15-0.25 mm edge arcs, measured) ...
    assert fit < 1e-3 and at < fit + 1e-4
    # ... and between them the span-wise cubic on 5 mm spacing adds little (measured: nothing).
    assert between < at + 2e-4


def test_deviation_needs_a_projectable_design(pair):
    _, _, repaired, _ = pair
    with pytest.raises(TypeError, match="read_surface"):
        normal_deviation(repaired, object(), np.zeros((1, 3)))
