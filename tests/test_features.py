"""Tests of bladerepair.features against exact designs.

Tolerances, and why (measured values in brackets, noise-free synthetic CMM, default plan 9/31/9/31):

* edge centre and radius, exact points: 1e-9 mm. The edge's points lie exactly on the design's
  circle or ellipse, and the fit reproduces it to round-off [< 2e-10 mm]; with 1 µm probe noise,
  5 µm for a circle [<= 1.6 µm], and for the fan's elliptical edges 60 µm for the centre [<= 31 µm:
  the centre of an elongated ellipse seen over half its outline is poorly conditioned] and 5 µm for
  the semi-axis across the edge [<= 2.7 µm].
* chord direction: exact with the centres (1e-9). Chord length: 5 µm, the interpolated curve's
  deviation at the two extremes along the chord [<= 2.8 µm].
* maximum thickness: 2 µm, twice the curve's deviation at the contacts on the sides [<= 0.05 µm];
  its centre 10 µm [<= 1.9 µm]: at a maximum the radius is flat along the camber, so the centre's
  position along it is the ill-conditioned part (with 1 µm noise it moves by up to 0.2 mm while
  the thickness and its direction stay within µm and arc-seconds); its direction 1e-4 rad.
* area: 3e-4 relative, perimeter x mean deviation of the curve [<= 1.4e-4]; centroid 5 µm.
* maximum-thickness direction with noise or a gap: 0.02 rad. The direction is normal to the
  camber where the circle sits, so it turns with the centre's ill-conditioned position along a
  curved camber (0.2 mm on a 25 mm camber radius: 8e-3 rad) [<= 1.2e-2 rad]; ample for the coarse
  registration it serves, which the precise step refines.
"""

from __future__ import annotations

import doctest
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bladerepair import bspline
from bladerepair import features as features_module
from bladerepair.errors import InputError
from bladerepair.features import Features, noses, point_features, section_features
from bladerepair.section import find_gaps, fit_section, order_points
from bladerepair.synth import Defect, measure, preset

sys.path.insert(0, str(Path(__file__).parent))
from naca import naca_sides  # noqa: E402
from test_section import SHAPES, BentEllipse  # noqa: E402  (the analytic sections)

PRESETS = ("compressor", "turbine", "fan")


def angle_between(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.arctan2(abs(a[0] * b[1] - a[1] * b[0]), a @ b))


def exact_area_centroid(exact, n=200000):
    p = exact.point2d(exact.sample(n))
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = cross.sum() / 2
    centroid = np.array([((p[:, 0] + q[:, 0]) * cross).sum(), ((p[:, 1] + q[:, 1]) * cross).sum()])
    return area, centroid / (6 * area)


@pytest.fixture(scope="module")
def fitted():
    """{(preset, noise): [(Section, SyntheticSection, Features)]} over 3 heights."""
    out = {}
    for name in PRESETS:
        blade = preset(name)
        heights = blade.heights(3)
        for noise in (0.0, 0.001):
            m = measure(blade, heights, noise=noise, rng=1)
            rows = []
            for k, sid in enumerate(m.ids):
                sec = fit_section(m.points[m.rows(sid)][:, :2], height=heights[k])
                rows.append((sec, m.sections[k], section_features(sec)))
            out[name, noise] = rows
    return out


@pytest.mark.parametrize("name", PRESETS)
def test_features_match_the_design_exactly(fitted, name):
    for _, exact, f in fitted[name, 0.0]:
        ex = exact.features()
        assert f.le_shape == f.te_shape == ("ellipse" if name == "fan" else "circle")
        assert np.linalg.norm(f.le_center - ex.le_center) < 1e-9
        assert abs(f.le_radius - ex.le_radius) < 1e-9
        assert np.linalg.norm(f.te_center - ex.te_center) < 1e-9
        assert abs(f.te_radius - ex.te_radius) < 1e-9
        assert angle_between(f.chord_direction, ex.chord_direction) < 1e-9
        assert abs(f.stagger_deg - ex.stagger_deg) < 1e-7
        assert abs(f.chord_length - ex.chord_length) < 5e-3
        assert abs(f.max_thickness - ex.max_thickness) < 2e-3
        assert np.linalg.norm(f.max_thickness_center - ex.max_thickness_center) < 10e-3
        contacts = ex.max_thickness_contacts  # (suction, pressure)
        assert angle_between(f.max_thickness_direction, contacts[0] - contacts[1]) < 1e-4
        assert f.max_thickness_direction @ (contacts[0] - contacts[1]) > 0  # pressure -> suction
        area, centroid = exact_area_centroid(exact)
        assert f.area == pytest.approx(area, rel=3e-4)
        assert np.linalg.norm(f.centroid - centroid) < 5e-3


@pytest.mark.parametrize("name", PRESETS)
def test_features_with_one_micron_noise(fitted, name):
    for _, exact, f in fitted[name, 0.001]:
        ex = exact.features()
        centre_tol = 60e-3 if name == "fan" else 5e-3
        assert np.linalg.norm(f.le_center - ex.le_center) < centre_tol
        assert np.linalg.norm(f.te_center - ex.te_center) < centre_tol
        assert abs(f.le_radius - ex.le_radius) < 5e-3 and abs(f.te_radius - ex.te_radius) < 5e-3
        assert abs(f.chord_length - ex.chord_length) < 5e-3
        assert angle_between(f.chord_direction, ex.chord_direction) < 2e-4  # [<= 1.1e-4 rad]
        assert abs(f.max_thickness - ex.max_thickness) < 3e-3
        contacts = ex.max_thickness_contacts
        assert angle_between(f.max_thickness_direction, contacts[0] - contacts[1]) < 0.02


def test_features_of_the_analytic_disc_airfoil():
    # the union of discs along a camber arc: exact circles, and the largest inscribed circle is
    # the largest disc, centred on the camber line -- an independent check of the definitions
    for name in ("compressor", "turbine_100deg", "thick", "staggered"):
        shape = SHAPES[name]
        sec = fit_section(shape.cmm(40, 9, 9))
        f = section_features(sec)
        le = shape._tf(shape.le_c)[0]
        te = shape._tf(shape.te_c)[0]
        assert np.linalg.norm(f.le_center - le) < 1e-9 and abs(f.le_radius - shape.r_le) < 1e-9
        assert np.linalg.norm(f.te_center - te) < 1e-9 and abs(f.te_radius - shape.r_te) < 1e-9
        d = (te - le) / np.linalg.norm(te - le)
        proj = shape.dense(40000) @ d
        assert abs(f.chord_length - np.ptp(proj)) < 5e-3
        assert abs(f.max_thickness - shape.max_thickness) < 5e-3
        assert np.linalg.norm(f.max_thickness_center - shape.max_center) < 0.05
        # the camber line: from near O1 to near O2, on the design's camber arc
        c = f.camber_line
        assert c.shape == (65, 2)
        assert np.linalg.norm(c[0] - le) < 2 * shape.r_le and np.linalg.norm(c[-1] - te) < 2 * shape.r_te
        arc = shape._tf(shape.camber(np.linspace(0, shape.length, 20001))[0])
        gap = np.min(np.linalg.norm(c[:, None] - arc[None], axis=2), axis=1)
        assert gap[3:-3].max() < 0.02  # the medial axis is the camber (to the curve's deviation)


def test_camber_line_is_equidistant_from_the_sides(fitted):
    for sec, _, f in fitted["turbine", 0.0]:
        c = f.camber_line[5:-5]
        ds = sec.project(c, part="suction").distance
        dp = sec.project(c, part="pressure").distance
        assert np.abs(ds - dp).max() < 1e-3 * ds.max()
        assert np.all(np.diff(np.linalg.norm(c - f.le_center, axis=1)) > 0)  # runs LE -> TE


def test_elliptical_edges_are_features_not_guesses():
    shape = BentEllipse()
    f = section_features(fit_section(shape.cmm(120)))
    assert f.le_shape == "ellipse" or f.le_shape == "circle"
    assert f.max_thickness == pytest.approx(shape.H * (1 - shape.taper * 0.5) * 1.0, rel=0.25)
    assert f.chord_length == pytest.approx(50.0, rel=0.05)


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("side, centre, fraction", [
    ("suction", 0.5, 0.4), ("pressure", 0.3, 0.4), ("suction", 0.85, 0.3), ("leading_edge", 0.5, None),
])
def test_point_features_of_defective_sections(name, side, centre, fraction):
    blade = preset(name)
    heights = blade.heights(3)
    exact = blade.section(heights[1])
    width = fraction * exact.part_length(side) if fraction else 2.5 * exact.part_length(side)
    defect = Defect(side, centre, width, sections=(2, 2))
    m = measure(blade, heights, noise=0.0, rng=0, defect=defect)
    pts = m.points[m.rows(2)][:, :2]
    ordered = pts[order_points(pts)]
    gaps = find_gaps(ordered)
    f = point_features(ordered, gaps)
    ex = exact.features()
    # what must be missing
    assert f.area is None and f.centroid is None and f.camber_line is None
    if side == "leading_edge":
        assert f.le_center is None and f.chord_length is None and f.chord_direction is None
    if side == "suction" and centre == 0.85:
        assert f.te_center is None  # 30 % of the suction side from 85 %: reaches the TE arc
    # whatever is given is right: never a guess
    if f.le_center is not None:
        assert np.linalg.norm(f.le_center - ex.le_center) < 1e-8 and abs(f.le_radius - ex.le_radius) < 1e-8
    if f.te_center is not None:
        assert np.linalg.norm(f.te_center - ex.te_center) < 1e-8 and abs(f.te_radius - ex.te_radius) < 1e-8
    if f.chord_direction is not None:
        assert angle_between(f.chord_direction, ex.chord_direction) < 1e-9
    if f.chord_length is not None:
        assert abs(f.chord_length - ex.chord_length) < 10e-3  # the bridge rings a little [<= 5 µm]
    if f.max_thickness is not None:
        assert abs(f.max_thickness - ex.max_thickness) < 5e-3  # [<= 3.8 µm]
        contacts = ex.max_thickness_contacts
        assert angle_between(f.max_thickness_direction, contacts[0] - contacts[1]) < 0.02
    # at least one direction pair for the coarse registration (paper 5.1, step 3)
    assert f.chord_direction is not None or f.max_thickness_direction is not None


def test_point_features_of_an_intact_section_agree_with_section_features(fitted):
    sec, exact, f = fitted["compressor", 0.0][1]
    g = point_features(sec.points)
    for key in ("le_radius", "te_radius", "chord_length", "max_thickness", "area"):
        assert getattr(g, key) == pytest.approx(getattr(f, key), rel=1e-9, abs=1e-9)


def test_section_features_with_gaps_given():
    sec = fit_section(SHAPES["compressor"].cmm(30, 9, 9))
    le = sec.part_indices("leading_edge")
    f = section_features(sec, gaps=[(int(le[0]), int(le[1]))])
    assert f.le_center is None and f.area is None and f.te_center is not None


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(angle=st.floats(-np.pi, np.pi), dx=st.floats(-300, 300), dy=st.floats(-300, 300))
def test_features_are_equivariant_under_rigid_motion(angle, dx, dy):
    shape = SHAPES["turbine_100deg"]
    pts = shape.cmm(20, 9, 7)
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    T = np.array([dx, dy])
    a = section_features(fit_section(pts))
    b = section_features(fit_section(pts @ R.T + T))
    for key in ("le_center", "te_center", "max_thickness_center", "centroid"):
        assert np.linalg.norm(getattr(b, key) - (getattr(a, key) @ R.T + T)) < 1e-6
    for key in ("chord_direction", "max_thickness_direction"):
        assert np.linalg.norm(getattr(b, key) - getattr(a, key) @ R.T) < 1e-7
    for key in ("le_radius", "te_radius", "chord_length", "max_thickness", "area"):
        assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-8)
    assert np.cos(np.radians(b.stagger_deg)) == pytest.approx(
        np.cos(np.radians(a.stagger_deg) + angle), abs=1e-7)


def test_to_dict_is_json_ready_with_the_contract_names(fitted):
    f = fitted["fan", 0.0][0][2]
    d = f.to_dict()
    contract = ("le_center", "le_radius", "te_center", "te_radius", "chord_length",
                "chord_direction", "max_thickness", "max_thickness_center", "stagger_deg")
    assert all(k in d for k in contract)
    json.dumps(d)
    assert isinstance(d["le_center"], list) and len(d["le_center"]) == 2
    empty = Features().to_dict()
    assert all(v is None for v in empty.values())
    json.dumps(empty)


def test_features_are_immutable(fitted):
    f = fitted["turbine", 0.0][0][2]
    with pytest.raises(ValueError):
        f.le_center[0] = 1.0
    with pytest.raises(AttributeError):
        f.le_radius = 1.0


def test_inputs_are_checked():
    with pytest.raises(InputError):
        section_features(np.zeros((10, 2)))
    with pytest.raises(InputError):
        point_features(np.zeros((5, 2)))


def test_inputs_are_not_modified(fitted):
    sec = fitted["compressor", 0.0][0][0]
    pts = sec.points.copy()
    pts.flags.writeable = True
    before = pts.copy()
    point_features(pts)
    assert np.array_equal(pts, before)
    c_before = np.array(sec.curve.c)
    section_features(sec)
    assert np.array_equal(sec.curve.c, c_before)


def test_curve_area_matches_its_polygon(fitted):
    sec, _, f = fitted["turbine", 0.0][2]
    p = sec.evaluate(np.linspace(0, 1, 200000, endpoint=False))
    q = np.roll(p, -1, axis=0)
    assert f.area == pytest.approx(0.5 * np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]), rel=1e-8)
    assert bspline.arc_length(sec.curve) == pytest.approx(sec.length)


def _full_disc_scan(curve, u, q, uq):
    """``features._tangent_discs`` without its pruning: every (contact, sample) pair."""
    p, n = features_module._inward(curve, u)
    d = q[None, :, :] - p[:, None, :]
    rho = features_module._disc_radii(d[..., 0], d[..., 1], n[:, None, 0], n[:, None, 1])
    j = np.argmin(rho, axis=1)
    rows, nq = np.arange(len(u)), len(q)
    r0, r1, r2 = rho[rows, (j - 1) % nq], rho[rows, j], rho[rows, (j + 1) % nq]
    with np.errstate(invalid="ignore"):
        curv = r0 - 2 * r1 + r2
        ok = np.isfinite(curv) & (curv > 0)
        shift = np.where(ok, 0.5 * (r0 - r2) / np.where(ok, curv, 1.0), 0.0)
        radius = np.where(ok, r1 - 0.25 * (r0 - r2) * shift, r1)
    return radius, p + radius[:, None] * n, np.mod(uq[j] + shift * (uq[1] - uq[0]), 1.0)


def test_pruned_disc_scan_is_the_full_scan(fitted):
    # the pruning only skips samples that provably cannot be a contact's minimum: the same
    # discs, bit for bit, as the scan over all 65 x 1024 pairs (noisy sections, contacts all
    # round the section, where the discs are small near the edges and none exist at concave
    # stretches, included)
    uq = features_module._SCAN_U
    u = np.linspace(0.0, 1.0, features_module._SCAN_CONTACTS, endpoint=False)
    for rows in fitted.values():
        for sec, _, _ in rows:
            q = bspline._evaluate(sec.curve, uq)[0]
            got = features_module._tangent_discs([sec.curve], u[None], q[None], uq)
            for a, b in zip(got, _full_disc_scan(sec.curve, u, q, uq), strict=True):
                assert np.array_equal(a[0], b)


def test_features_of_many_sections_are_those_of_each(fitted):
    # the batched features (disc scans in chunks, extents side by side, each Newton iteration
    # stopping on its own) are, bit for bit, those of each section alone
    sections = [sec for rows in fitted.values() for sec, _, _ in rows]
    together = features_module._features(sections, [[]] * len(sections))
    for sec, f in zip(sections, together, strict=True):
        alone = features_module._features([sec], [[]])[0]
        for key in Features.KEYS:
            a, b = getattr(f, key), getattr(alone, key)
            assert (a is None and b is None) or np.array_equal(a, b), key
    fresh = [fit_section(sec.points, height=sec.height) for sec in sections[:4]]
    listed = features_module.sections_features(fresh + fresh[:1])
    assert listed[4] is listed[0] is section_features(fresh[0])  # kept with the section


def test_registrable_is_whether_point_features_can_register(fitted):
    # the input check's shortcut (the thickness only when an edge is missing) against the
    # features it stands for, on sections with gaps here and there
    rng = np.random.default_rng(5)
    for name in PRESETS:
        for sec, _, _ in fitted[name, 0.001]:
            pts = sec.points
            for _ in range(8):
                start, width = rng.integers(len(pts)), rng.integers(3, len(pts) // 2)
                keep = np.ones(len(pts), bool)
                keep[(start + np.arange(width)) % len(pts)] = False
                ordered = pts[keep][order_points(pts[keep])]
                gaps = find_gaps(ordered)
                t = features_module._camber_coordinates(ordered, features_module._spine(ordered))[0]
                got, = features_module._registrables([ordered], [gaps], [t])
                try:
                    f = features_module._point_features(ordered, gaps, t)
                except Exception as exc:  # the same failure from the shortcut
                    assert isinstance(got, type(exc))
                    continue
                usable = (f.le_center is not None and f.te_center is not None
                          or f.chord_direction is not None
                          or f.max_thickness_direction is not None)
                assert got == usable


def test_docstring_examples():
    failures, _ = doctest.testmod(features_module)
    assert failures == 0


def _naca_blunt(n_side: int, t: float, chord: float = 50.0) -> np.ndarray:
    """Ordered points of a NACA 4-digit section (thickness t, 4 % parabolic camber) with the open,
    flat trailing edge (two corners), cosine-spaced: its sqrt(x) nose is no circle, and its
    trailing edge no arc."""
    lower, upper = naca_sides(0.5 * (1 - np.cos(np.linspace(0, np.pi, n_side))), t)
    lower, upper = lower[1:], upper[::-1][:-1]
    face = np.linspace(lower[-1], upper[0], 4)[1:-1]
    return chord * np.vstack([[[0.0, 0.0]], lower, face, upper])


@pytest.mark.parametrize(("n_side", "t"), [(30, 0.12), (30, 0.14), (40, 0.10)])
def test_noses_are_the_tips_when_an_edge_circle_is_no_edge(n_side, t):
    # a blunt trailing edge's conic is fitted to its corners: the chord O1 -> O2 pointed off the
    # tips' direction, and a nose came out on a side (at x = 2.5 and 34.6 mm of 50, say), which
    # twisted the loft through such sections by millimetres; the tips' direction serves there
    sec = fit_section(_naca_blunt(n_side, t))
    tips = sec.curve(np.array(noses(sec)))
    assert sorted(np.round(tips[:, 0] / 50.0).tolist()) == [0.0, 1.0]
    assert np.abs(tips[:, 0] - 25.0).min() > 24.5
