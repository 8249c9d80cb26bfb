"""Tests of bladerepair.io.cad: STEP and IGES through OpenCASCADE, binary STL."""

from __future__ import annotations

import numpy as np
import pytest

from bladerepair import bspline as bs
from bladerepair.errors import InputError
from bladerepair.io import cad
from bladerepair.surface import BladeSurface, loft_sections
from bladerepair.synth import preset

pytest.importorskip("OCP")

PARTS = ("leading_edge", "suction", "trailing_edge", "pressure")


def blade_loft(name="compressor", heights=(2.0, 10.0, 27.0, 43.0, 62.0), n_u=400):
    """A lofted synthetic blade (CMM-like points per part, joins from the exact parts)."""
    blade = preset(name)
    curves, joins = [], []
    for sec in blade.sections(heights):
        s, starts = [], []
        for part, m in zip(PARTS, (30, 60, 20, 60), strict=True):
            starts.append(sum(len(x) for x in s))
            s.append(sec.part_s_at_arc_length(part, sec.part_length(part) * np.arange(m) / m))
        pts = sec.point2d(np.concatenate(s))
        u = bs.parameterize(pts, closed=True)
        curves.append(bs.interpolate_closed(pts, u))
        joins.append(u[[starts[1], starts[2], starts[3], starts[0]]])
    return loft_sections(curves, heights, joins=joins, n_u=n_u)


@pytest.fixture(scope="module")
def surface():
    return blade_loft()


def occ_points(occ_surface, u, v):
    points = (occ_surface.Value(a, b) for a, b in zip(u, v, strict=True))
    return np.array([[p.X(), p.Y(), p.Z()] for p in points])


def sample(surface, n_u=300, n_v=40):
    u, v = surface.grid_parameters(n_u, n_v)
    u = np.minimum(u + 0.37 * (u[1] - u[0]), surface.domain_u[1])  # off the knots and the grid
    uu, vv = np.meshgrid(u, v)
    return uu.ravel(), vv.ravel()


# --- OCC conversion -----------------------------------------------------------------------------


@pytest.mark.parametrize("periodic", [True, False])
def test_occ_surface_is_the_same_surface(surface, periodic):
    s = surface if periodic else BladeSurface(
        np.r_[[0.0] * 6, np.linspace(0, 1, 12)[1:-1], [1.0] * 6], surface.knots_v, 5, 3,
        surface.control_points[:16], False)
    occ = cad.to_occ(s)
    assert occ.IsUPeriodic() == periodic and occ.NbUPoles() == s.control_points.shape[0]
    u, v = sample(s, 60, 9)
    assert np.abs(occ_points(occ, u, v) - s.evaluate(u, v)).max() < 1e-11  # same arithmetic
    back = cad.from_occ(occ)
    assert back.periodic_u == periodic
    # the periodic knots rebuilt from one period: equal to round-off
    assert np.abs(back.knots_u - s.knots_u).max() < 1e-15
    assert np.array_equal(back.control_points, s.control_points)


# --- STEP and IGES round trips ------------------------------------------------------------------


@pytest.mark.parametrize(("writer", "suffix", "tolerance"), [
    (cad.write_step, ".step", 1e-9),  # 17 digits: measured 2e-11 mm
    (cad.write_iges, ".igs", 1e-6),   # IGES keeps 10 digits: measured 2e-8 mm on a 40 mm blade
])
def test_round_trip_through_occ(surface, tmp_path, writer, suffix, tolerance):
    path = tmp_path / f"surface{suffix}"
    writer(surface, path)
    assert path.stat().st_size > 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left
    back = cad.read_surface(path)
    assert back.periodic_u and back.control_points.shape == surface.control_points.shape
    u, v = sample(surface)
    assert np.abs(back.evaluate(u, v) - surface.evaluate(u, v)).max() < tolerance
    # independently of from_occ: OCC's own evaluation of the face read back
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    shape = cad._read_shape(path)
    face = TopoDS.Face_s(TopExp_Explorer(shape, TopAbs_FACE).Current())
    occ = BRep_Tool.Surface_s(face)
    assert np.abs(occ_points(occ, u[::7], v[::7]) - surface.evaluate(u[::7], v[::7])).max() < tolerance


def test_step_and_iges_share_one_occ_face(surface, tmp_path):
    fresh = BladeSurface(surface.knots_u, surface.knots_v, surface.degree_u, surface.degree_v,
                         surface.control_points, surface.periodic_u)
    face = cad.to_occ_face(fresh)
    assert cad.to_occ_face(fresh) is face  # built once per surface
    cad.write_step(fresh, tmp_path / "a.step")
    cad.write_iges(fresh, tmp_path / "a.igs")
    assert cad.to_occ_face(fresh) is face
    u, v = sample(fresh, 50, 7)
    for name in ("a.step", "a.igs"):
        back = cad.read_surface(tmp_path / name)
        assert np.abs(back.evaluate(u, v) - fresh.evaluate(u, v)).max() < 1e-7


def test_writers_are_silent(surface, tmp_path, capfd):
    cad.write_step(surface, tmp_path / "a.step")
    cad.write_iges(surface, tmp_path / "a.igs")
    cad.read_surface(tmp_path / "a.step")
    cad.read_surface(tmp_path / "a.igs")
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_read_surface_reorients_a_reversed_surface(surface, tmp_path):
    cad.write_step(surface.reversed_u(), tmp_path / "reversed.step")
    back = cad.read_surface(tmp_path / "reversed.step")
    u, v = sample(surface, 50, 5)
    p = back.evaluate(u, v)
    # the same points, the normal out of the material again
    foot = surface.project(p)
    assert np.abs(foot.signed_distance).max() < 1e-9
    assert np.einsum("ij,ij->i", back.normal(u, v), surface.normal(foot.u, foot.v)).min() > 0.999


def test_clamped_surface_closed_round_u_still_wraps(surface, tmp_path):
    occ = cad.to_occ(surface)
    occ.SetUNotPeriodic()
    clamped = cad.from_occ(occ)
    assert not clamped.periodic_u and clamped.closed_u
    u, v = sample(surface, 80, 7)
    assert np.abs(clamped.evaluate(u, v) - surface.evaluate(u, v)).max() < 1e-9
    q = surface.evaluate(np.full(20, 1e-4), np.linspace(5, 60, 20))  # at the seam
    assert np.abs(clamped.project(q).signed_distance).max() < 1e-9


def test_writes_are_atomic_and_respect_protected_files(surface, tmp_path):
    target = tmp_path / "surface.step"
    target.write_text("old")
    with pytest.raises(InputError, match="refusing to overwrite"):
        cad.write_step(surface, target, protected=[target])
    assert target.read_text() == "old"
    with pytest.raises(InputError):
        cad.write_iges(surface, tmp_path / "missing" / "surface.igs")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["surface.step"]


def test_read_surface_rejects_bad_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        cad.read_surface(tmp_path / "none.step")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(InputError, match="not a STEP"):
        cad.read_surface(tmp_path / "x.txt")
    (tmp_path / "bad.step").write_text("ISO-10303-21;\nnonsense\n")
    with pytest.raises(InputError):
        cad.read_surface(tmp_path / "bad.step")


# --- STL ----------------------------------------------------------------------------------------


def read_binary_stl(path):
    data = path.read_bytes()
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    assert len(data) == 84 + 50 * n
    records = np.frombuffer(data, dtype=cad._STL_RECORD, count=n, offset=84)
    return data[:80], records["normal"].astype(float), records["vertices"].astype(float)


def test_stl_is_watertight_outward_and_within_its_chordal_tolerance(surface, tmp_path):
    tolerance = 1e-3
    mesh = cad.write_stl(surface, tmp_path / "surface.stl", chordal_tolerance=tolerance)
    assert mesh.closed and mesh.chordal_error <= tolerance
    header, normals, tri = read_binary_stl(tmp_path / "surface.stl")
    assert b"chordal tolerance" in header
    # watertight: merge equal float32 vertices; every directed edge once, its reverse once
    flat = tri.reshape(-1, 3)
    unique, index = np.unique(flat, axis=0, return_inverse=True)
    faces = index.reshape(-1, 3)
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys = directed[:, 0] * len(unique) + directed[:, 1]
    reverse = directed[:, 1] * len(unique) + directed[:, 0]
    assert len(np.unique(keys)) == len(keys)  # no edge used twice in one direction
    assert np.array_equal(np.sort(keys), np.sort(reverse))  # each edge has its twin
    n_edges = len(keys) // 2
    assert len(unique) - n_edges + len(faces) == 2  # Euler characteristic of a sphere
    # outward: positive enclosed volume, and the side triangles' normals agree with the surface's
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume > 0
    centroids = tri.mean(axis=1)
    pr = surface.project(centroids[: len(centroids) // 2])
    side = np.abs(pr.signed_distance) < 2 * tolerance
    dots = np.einsum("ij,ij->i", normals[: len(pr.u)][side], surface.normal(pr.u[side], pr.v[side]))
    assert dots.min() > 0.9
    # the chordal tolerance, measured independently: centroids and edge midpoints of the side
    n_side = 2 * (mesh.grid_shape[0] - 1) * mesh.grid_shape[1]
    v = mesh.vertices[mesh.triangles[:n_side]]
    probes = np.concatenate([v.mean(axis=1), 0.5 * (v[:, 0] + v[:, 1]), 0.5 * (v[:, 1] + v[:, 2])])
    assert np.abs(surface.project(probes).signed_distance).max() <= tolerance


def test_stl_of_an_open_surface_is_open(tmp_path):
    rng = np.random.default_rng(0)
    tu = np.r_[[0.0] * 4, [0.5], [1.0] * 4]
    tv = np.r_[[0.0] * 4, [1.0] * 4]
    cp = np.stack(np.meshgrid(np.linspace(0, 10, 5), np.linspace(0, 5, 4), indexing="ij"), -1)
    cp = np.concatenate([cp, rng.normal(scale=0.3, size=(5, 4, 1))], axis=-1)
    s = BladeSurface(tu, tv, 3, 3, cp, False)
    mesh = cad.write_stl(s, tmp_path / "patch.stl", chordal_tolerance=1e-3)
    assert not mesh.closed and mesh.chordal_error <= 1e-3
    assert len(mesh.triangles) == 2 * (mesh.grid_shape[0] - 1) * (mesh.grid_shape[1] - 1)


def test_ear_clipping_of_a_concave_polygon():
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    r = 1 + 0.4 * np.cos(5 * theta)  # a star: many reflex vertices
    poly = np.c_[r * np.cos(theta), r * np.sin(theta)]
    tri = cad._ear_clip(poly)
    assert len(tri) == len(poly) - 2
    p = poly[tri]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert np.all(area > 0)
    x, y = poly[:, 0], poly[:, 1]
    assert np.isclose(area.sum(), 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
