"""Tests of bladerepair.surface: the B-spline surface, lofting, projection."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import NdBSpline, make_interp_spline
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from bladerepair import bspline as bs
from bladerepair.errors import InputError
from bladerepair.section import Frame
from bladerepair.surface import BladeSurface, loft, loft_residuals, loft_sections, resample_sections
from bladerepair.synth import preset

PARTS = ("leading_edge", "suction", "trailing_edge", "pressure")


# --- helpers ------------------------------------------------------------------------------------


def ellipse_design(h):
    """An analytic design: an ellipse that grows, thins and turns with height (mm)."""
    a, b = 20.0 + 0.1 * h, 3.0 - 0.02 * h
    angle = np.deg2rad(0.5 * h + 0.004 * h**2)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    centre = np.array([0.02 * h, -0.01 * h])

    def point(theta):
        return np.c_[a * np.cos(theta), b * np.sin(theta)] @ rot.T + centre

    return point


def ellipse_distance(h, points2):
    """Exact distance of 2D points from the design ellipse at height h (mm): the nearest of 2048
    angles, then Newton on the angle (to round-off; no interpolant in between)."""
    a, b = 20.0 + 0.1 * h, 3.0 - 0.02 * h
    angle = np.deg2rad(0.5 * h + 0.004 * h**2)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    x, y = ((np.asarray(points2, dtype=float) - np.array([0.02 * h, -0.01 * h])) @ rot).T
    grid = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    t = np.concatenate([grid[np.argmin((a * np.cos(grid)[None, :] - x[i:i + 512, None]) ** 2
                                       + (b * np.sin(grid)[None, :] - y[i:i + 512, None]) ** 2,
                                       axis=1)] for i in range(0, len(x), 512)])
    for _ in range(30):  # d/dt |e(t) - q|^2 / 2 = 0
        c, s = np.cos(t), np.sin(t)
        g = (a * c - x) * (-a * s) + (b * s - y) * (b * c)
        dg = a * a * s * s + b * b * c * c - (a * c - x) * a * c - (b * s - y) * b * s
        step = -g / np.where(dg > 0, dg, a * a * s * s + b * b * c * c)
        t = t + np.clip(step, -np.pi / 1024, np.pi / 1024)
        if np.abs(step).max() < 1e-15:
            break
    return np.hypot(a * np.cos(t) - x, b * np.sin(t) - y)


def test_ellipse_distance_is_exact():
    h = 23.0
    design = ellipse_design(h)
    theta = np.random.default_rng(0).uniform(0, 2 * np.pi, 500)
    on = design(theta)
    assert ellipse_distance(h, on).max() < 1e-12
    # off along the normal by less than the smallest radius of curvature (0.4 mm): the offset
    tangent = design(theta + 1e-6) - design(theta - 1e-6)
    normal = np.c_[tangent[:, 1], -tangent[:, 0]] / np.linalg.norm(tangent, axis=1)[:, None]
    offset = np.random.default_rng(1).uniform(-0.1, 0.1, 500)
    assert np.abs(ellipse_distance(h, on + offset[:, None] * normal) - np.abs(offset)).max() < 1e-9


def ellipse_curve(h, m=200):
    return bs.interpolate_closed(ellipse_design(h)(np.linspace(0, 2 * np.pi, m, endpoint=False)))


def synth_curve(section, per_part=(30, 60, 20, 60)):
    """A closed quintic through CMM-like points of an exact section, and its joins."""
    s, starts = [], []
    for name, m in zip(PARTS, per_part, strict=True):
        starts.append(sum(len(x) for x in s))
        s.append(section.part_s_at_arc_length(name, section.part_length(name) * np.arange(m) / m))
    pts = section.point2d(np.concatenate(s))
    u = bs.parameterize(pts, closed=True)
    # Section.joins order: LE -> suction, suction -> TE, TE -> pressure, pressure -> LE
    return bs.interpolate_closed(pts, u), u[[starts[1], starts[2], starts[3], starts[0]]]


def random_surface(rng, periodic=True, n_u=14, n_v=6, ku=5, kv=3):
    if periodic:
        t = np.sort(rng.uniform(0, 1, n_u - 1))
        inner = np.concatenate([[0.0], t])
        tu = np.concatenate([inner[-ku:] - 1, inner, inner[: ku + 1] + 1])
    else:
        tu = np.r_[[0.0] * (ku + 1), np.sort(rng.uniform(0, 1, n_u - ku - 1)), [1.0] * (ku + 1)]
    tv = np.r_[[0.0] * (kv + 1), np.sort(rng.uniform(0, 5, n_v - kv - 1)), [5.0] * (kv + 1)]
    cp = rng.normal(size=(n_u, n_v, 3))
    return BladeSurface(tu, tv, ku, kv, cp, periodic)


# --- the surface --------------------------------------------------------------------------------


@pytest.mark.parametrize("periodic", [True, False])
def test_evaluation_matches_ndbspline(periodic):
    s = random_surface(np.random.default_rng(1), periodic)
    pad = np.concatenate([s.control_points, s.control_points[:5]]) if periodic else s.control_points
    reference = NdBSpline((s.knots_u, s.knots_v), pad, (5, 3))
    rng = np.random.default_rng(2)
    u, v = rng.uniform(*s.domain_u, 500), rng.uniform(*s.domain_v, 500)
    for du in range(3):
        for dv in range(3):
            expected = reference(np.c_[u, v], nu=(du, dv))
            scale = max(1.0, np.abs(expected).max())
            # two ways of summing the same products: round-off relative to the magnitudes
            assert np.abs(s.evaluate(u, v, du, dv) - expected).max() < 1e-10 * scale


@pytest.mark.parametrize("periodic", [True, False])
def test_grid_derivatives_match_the_pointwise_ones(periodic):
    s = random_surface(np.random.default_rng(5), periodic)
    rng = np.random.default_rng(6)
    u, v = np.sort(rng.uniform(*s.domain_u, 37)), np.sort(rng.uniform(*s.domain_v, 11))
    uu, vv = np.meshgrid(u, v)
    for order in (0, 1, 2):
        grid = s.grid_derivatives(u, v, order)
        assert grid.shape == (order + 1, order + 1, 11, 37, 3)
        point = s.derivatives(uu.ravel(), vv.ravel(), order)
        for a in range(order + 1):
            for b in range(order + 1):
                ref = point[a, b].reshape(11, 37, 3)
                assert np.abs(grid[a, b] - ref).max() < 1e-12 * max(1.0, np.abs(ref).max())


def test_height_map_finds_the_axis_of_a_loft_and_only_of_a_loft():
    heights = [0.0, 10.0, 20.0, 30.0]
    curves = [ellipse_curve(h) for h in heights]
    a, b = loft_sections(curves, heights, n_u=128).height_map()
    assert np.allclose(a, [0, 0, 1], atol=1e-12) and abs(b) < 1e-9
    along_x = loft_sections(curves, heights, Frame.from_axis((1.0, 0.0, 0.0)), n_u=128)
    a, b = along_x.height_map()
    assert np.allclose(a, [1, 0, 0], atol=1e-12)
    rot = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    a, b = along_x.transformed(rot, [5.0, -7.0, 1.0]).height_map()
    assert np.allclose(a, rot @ [1, 0, 0], atol=1e-12)
    assert random_surface(np.random.default_rng(7), True).height_map() is None


def test_periodic_surface_wraps_u_and_is_c4_at_the_seam():
    s = random_surface(np.random.default_rng(3), True)
    v = np.linspace(0, 5, 7)
    assert np.allclose(s.evaluate(np.full(7, 0.3), v), s.evaluate(np.full(7, 2.3), v), atol=1e-12)
    d0 = s.derivatives(np.zeros(7), v, 4)
    d1 = s.derivatives(np.full(7, 1 - 1e-13), v, 4)
    for a in range(5):
        assert np.allclose(d0[a, 0], d1[a, 0], atol=1e-6 * 10**a * np.abs(d0[a, 0]).max())


def test_grid_evaluation_matches_pointwise():
    s = random_surface(np.random.default_rng(4), True)
    u, v = s.grid_parameters(31, 9)
    uu, vv = np.meshgrid(u, v)
    grid = s.sample_grid(31, 9)
    assert grid.shape == (9, 31, 3)
    assert np.abs(grid - s.evaluate(uu.ravel(), vv.ravel()).reshape(9, 31, 3)).max() < 1e-12


def test_surface_is_immutable_and_copies_its_inputs():
    rng = np.random.default_rng(5)
    s = random_surface(rng, True)
    cp = np.array(s.control_points)
    s2 = BladeSurface(s.knots_u, s.knots_v, 5, 3, cp, True)
    cp[0, 0] = 99.0  # the caller's array is theirs
    assert s2.control_points[0, 0, 0] != 99.0
    with pytest.raises(ValueError):
        s2.control_points[0, 0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s2.degree_u = 3


def test_surface_validation_names_the_problem():
    s = random_surface(np.random.default_rng(6), True)
    with pytest.raises(ValueError, match="knots_u must have"):
        BladeSurface(s.knots_u[:-1], s.knots_v, 5, 3, s.control_points, True)
    with pytest.raises(ValueError, match="control_points must have shape"):
        BladeSurface(s.knots_u, s.knots_v, 5, 3, s.control_points[..., :2], True)
    with pytest.raises(ValueError, match="non-decreasing"):
        BladeSurface(s.knots_u, s.knots_v[::-1], 5, 3, s.control_points, True)


def test_reversed_swapped_and_transformed_surfaces():
    rng = np.random.default_rng(7)
    s = random_surface(rng, True)
    u, v = rng.uniform(0, 1, 200), rng.uniform(0, 5, 200)
    r = s.reversed_u()
    assert np.abs(r.evaluate(1 - u, v) - s.evaluate(u, v)).max() < 1e-12
    assert np.abs(r.normal(1 - u, v) + s.normal(u, v)).max() < 1e-9
    c = random_surface(rng, False)
    w = c.swapped_uv()
    assert np.abs(w.evaluate(v, u) - c.evaluate(u, v)).max() < 1e-12
    rot = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    moved = s.transformed(rot, [1.0, 2.0, 3.0])
    assert np.abs(moved.evaluate(u, v) - (s.evaluate(u, v) @ rot.T + [1, 2, 3])).max() < 1e-12


# --- lofting ------------------------------------------------------------------------------------


def _between_error(surf, heights, fractions=(0.25, 0.5, 0.75)):
    """Largest distance of the surface's plane sections between the given heights from the exact
    design's sections at the same heights."""
    worst = 0.0
    for h in np.concatenate([heights[:-1] + f * np.diff(heights) for f in fractions]):
        p = surf.evaluate(np.linspace(0, 1, 4000, endpoint=False), h)
        assert np.abs(p[:, 2] - h).max() < 1e-10  # iso-curves v = h are plane sections
        worst = max(worst, ellipse_distance(h, p[:, :2]).max())  # exact
    return worst


def test_loft_of_analytic_sections_is_accurate_at_and_between_sections():
    """5 unevenly spaced sections over 60 mm; the design is known between them too."""
    heights = np.array([0.0, 8.0, 25.0, 41.0, 60.0])
    curves = [ellipse_curve(h) for h in heights]
    surf = loft_sections(curves, heights)
    # at the sections: the goal is 1 µm; the automatic n_u stops below 2.5e-4 mm
    assert loft_residuals(surf, curves, heights).max() < 2.5e-4
    # ... measured independently: dense points of each curve projected onto the surface in 3D
    for c, h in zip(curves, heights, strict=True):
        q = np.c_[c(np.linspace(0, 1, 3000, endpoint=False)), np.full(3000, h)]
        assert np.abs(surf.project(q).signed_distance).max() < 2.5e-4
    # Between the sections, against the exact design at the same height: the span-wise cubic's
    # error with gaps of up to 19 mm, largest at the 0.12-0.45 mm tip radii (measured 0.017 mm;
    # lofting by theta, the design's own parameter, gives 0.008 at even 15 mm gaps).
    assert _between_error(surf, heights) < 0.03


def test_loft_between_sections_converges_as_the_fourth_power_of_the_spacing():
    """No wiggle: between the sections the loft converges to the design like a cubic does."""
    errors = []
    for n in (9, 17):
        heights = np.linspace(0.0, 60.0, n)
        surf = loft_sections([ellipse_curve(h) for h in heights], heights, n_u=400)  # ~1e-8 mm
        errors.append(_between_error(surf, heights, fractions=(0.5,)))
    # halving the spacing: 16x for h^4 (measured 6.3e-4 -> 4.5e-5 mm, 14x); a wiggle or a
    # correspondence that slides from section to section would converge as h^2 or not at all
    assert errors[0] / errors[1] > 8


def test_loft_of_a_synthetic_blade_lines_up_the_parts_and_does_not_wiggle():
    blade = preset("compressor")
    heights = np.array([2.0, 10.0, 27.0, 43.0, 62.0])
    sections = blade.sections(heights)
    fits = [synth_curve(s) for s in sections]
    curves, joins = [c for c, _ in fits], [j for _, j in fits]
    surf = loft_sections(curves, heights, joins=joins)
    assert loft_residuals(surf, curves, heights).max() < 2.5e-4  # the automatic n_u's goal
    # the part boundaries are the same u all up the span
    for c, j, h in zip(curves, joins, heights, strict=True):
        assert np.abs(surf.evaluate(surf.joins_u, h)[:, :2] - c(j)).max() < 1e-9
    u = np.linspace(0, 1, 4000, endpoint=False)
    fit_error = max(np.abs(s.project(c(u))[1]).max() for s, c in zip(sections, curves, strict=True))
    between = [blade.section(h).project(surf.evaluate(u, h))[1]
               for h in heights[:-1] + 0.5 * np.diff(heights)]
    # Between the sections the loft is as far from the design as the section curves themselves are
    # at the sections (their interpolation error at the edges, ~5e-3 mm), plus the span-wise error.
    assert fit_error < 1e-2
    assert max(np.abs(d).max() for d in between) < fit_error + 2e-3


def test_loft_of_fitted_sections():
    """Sections from ``section.fit_section`` (their curve, height and joins) loft the same way;
    with ``correspondence="joins"`` their part boundaries are iso-u lines."""
    from bladerepair.section import fit_section
    from bladerepair.synth import measure

    blade = preset("turbine")
    heights = np.array([8.0, 20.0, 33.0, 52.0])
    m = measure(blade, heights, noise=0.0, rng=0)
    sections = [fit_section(m.surface_points[m.section_ids == i][:, :2], height=h)
                for i, h in zip(m.ids, heights, strict=True)]
    for how in ("noses", "joins"):
        surf = loft(sections, n_u=400, correspondence=how)
        assert loft_residuals(surf, [s.curve for s in sections], heights).max() < 1e-3
    for s in sections:
        assert np.abs(surf.evaluate(surf.joins_u, s.height)[:, :2] - s.evaluate(s.joins)).max() < 1e-9


def test_loft_of_sections_needs_their_parts_in_one_order():
    from types import SimpleNamespace

    c = ellipse_curve(0.0)
    joins = np.array([0.1, 0.4, 0.6, 0.9])
    a = SimpleNamespace(curve=c, height=0.0, joins=joins,
                        part_names=("leading_edge", "suction", "trailing_edge", "pressure"))
    b = SimpleNamespace(curve=c, height=5.0, joins=joins,
                        part_names=("leading_edge", "pressure", "trailing_edge", "suction"))
    c3 = SimpleNamespace(**{**vars(a), "height": 10.0})
    with pytest.raises(InputError, match=r"the section at height 5 mm names its parts leading_edge, "
                       r"pressure, trailing_edge, suction round the section, the other 2 "
                       r"leading_edge, suction, trailing_edge, pressure: "):
        loft([a, b, c3], n_u=64)
    same = SimpleNamespace(**{**vars(b), "part_names": a.part_names})
    assert loft([a, same], n_u=64, correspondence="joins").joins_u.shape == (4,)


def test_compatible_knots_and_heights_along_v():
    heights = [0.0, 15.0, 30.0]
    surf = loft_sections([ellipse_curve(h, m=40 + 10 * i) for i, h in enumerate(heights)], heights,
                         n_u=128)
    assert surf.periodic_u and surf.degree_u == 5
    assert surf.degree_v == 2  # three sections: quadratic span-wise
    assert surf.control_points.shape == (128, 3, 3)
    assert surf.domain_v == (0.0, 30.0)
    # the control points of each section row lie in its plane
    u = np.linspace(0, 1, 50)
    for h in heights:
        assert np.abs(surf.evaluate(u, h)[:, 2] - h).max() < 1e-12


def test_degree_v_and_frame():
    heights = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]
    curves = [ellipse_curve(h) for h in heights]
    frame = Frame.from_axis((1.0, 0.0, 0.0))
    surf = loft_sections(curves, heights, frame, degree_v=5, n_u=256)
    assert surf.degree_v == 5
    uv, h = frame.to_plane(surf.evaluate(np.linspace(0, 1, 40), 25.0))
    assert np.abs(h - 25.0).max() < 1e-10
    assert ellipse_distance(25.0, uv).max() < 1e-3
    # the outward normal points away from the section's centre in its plane
    u = np.linspace(0, 1, 40, endpoint=False)
    p, n = surf.evaluate(u, 25.0), surf.normal(u, 25.0)
    centre = p.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", p - centre, n) > 0)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shifts=st.lists(st.integers(0, 199), min_size=3, max_size=3))
def test_loft_does_not_depend_on_where_each_section_starts(shifts):
    """Reparameterisation invariance: the sections' data rolled (their curves start elsewhere)."""
    heights = [0.0, 20.0, 40.0]
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    base, rolled = [], []
    for h, k in zip(heights, shifts, strict=True):
        pts = ellipse_design(h)(theta)
        c = bs.interpolate_closed(pts)
        base.append((c, np.array([0.1, 0.4, 0.6, 0.9])))
        c2 = bs.interpolate_closed(np.roll(pts, -k, axis=0))
        # the same curve from another start: u shifts by the parameter of the new first point
        u0 = bs.parameterize(pts, closed=True)[k]
        rolled.append((c2, np.mod(np.array([0.1, 0.4, 0.6, 0.9]) - u0, 1.0)))
    s1 = loft_sections([c for c, _ in base], heights, joins=[j for _, j in base], n_u=160)
    s2 = loft_sections([c for c, _ in rolled], heights, joins=[j for _, j in rolled], n_u=160)
    u, v = s1.grid_parameters(300, 9)
    # the arc-length tables are integrated on each curve's own parameter: agreement to ~1e-7 mm
    assert np.abs(s1.evaluate_grid(u, v) - s2.evaluate_grid(u, v)).max() < 1e-6


def test_resampling_puts_the_seam_mid_trailing_edge_and_follows_curvature():
    blade = preset("compressor")
    sec = blade.section(30.0)
    c, j = synth_curve(sec)
    samples, starts = resample_sections([c], n_u=400, joins=[j])
    assert samples.shape == (1, 400, 2)
    te = sec.part_ranges["trailing_edge"]
    mid = sec.point2d([0.5 * (te[0] + te[1])])[0]
    assert np.linalg.norm(samples[0, 0] - mid) < 2e-3  # the middle of the TE arc (by the measure)
    counts = np.diff(np.r_[np.sort(starts), 400 + np.sort(starts)[0]])
    # the edges, 1.5 % of the length each, get ~1/8 of the points each (half the turning is theirs)
    assert counts.min() > 30


def test_multi_column_interpolation_is_scipys():
    """The loft's solves for all columns at once are make_interp_spline's, column by column."""
    from bladerepair.surface import _interp_periodic, _interp_span

    rng = np.random.default_rng(12)
    theta = np.sort(rng.uniform(0, 2 * np.pi, 300))
    pts = np.concatenate([ellipse_design(h)(theta) for h in (0.0, 17.0, 41.0)], axis=1)  # 6 columns
    u = bs.parameterize(pts[:, :2], closed=True, exponent=1.0)
    x, y = np.append(u, 1.0), np.vstack([pts, pts[:1]])
    ours = _interp_periodic(x, y)
    ref = make_interp_spline(x, y, k=5, bc_type="periodic")
    assert np.array_equal(ours.t, ref.t) and ours.c.shape == ref.c.shape
    assert np.abs(ours.c - ref.c).max() < 1e-11 * np.abs(ref.c).max()
    assert ours.extrapolate == "periodic"
    h = np.array([0.0, 4.0, 13.0, 20.0, 31.0, 40.0])
    values = rng.normal(size=(6, 50))
    for k in (1, 2, 3):
        t, c = _interp_span(h, values, k)
        ref = make_interp_spline(h, values, k=k)
        assert np.array_equal(t, ref.t) and np.abs(c - ref.c).max() < 1e-12 * np.abs(ref.c).max()


def test_loft_residuals_from_the_correspondence_are_the_generic_ones():
    from bladerepair.surface import _loft, _loft_residuals_near

    blade = preset("compressor")
    heights = np.array([2.0, 20.0, 41.0, 62.0])
    fits = [synth_curve(sec) for sec in blade.sections(heights)]
    curves, joins = [c for c, _ in fits], [j for _, j in fits]
    for n_u in (160, 400):
        surf, params, u = _loft(curves, heights, None, joins=joins, starts=None, n_u=n_u,
                                degree_v=3, exponent=1.0)
        frame = Frame.from_axis((0.0, 0.0, 1.0))
        near = _loft_residuals_near(surf, curves, heights, frame, params, u)
        generic = loft_residuals(surf, curves, heights, frame)
        assert np.abs(near - generic).max() < 1e-12


def test_loft_rejects_bad_input():
    c = ellipse_curve(0.0)
    with pytest.raises(InputError, match="at least 2"):
        loft_sections([c], [0.0])
    with pytest.raises(InputError, match="strictly increasing"):
        loft_sections([c, c], [1.0, 1.0])
    cw = bs.interpolate_closed(ellipse_design(0.0)(np.linspace(0, 2 * np.pi, 60, endpoint=False))[::-1])
    with pytest.raises(InputError, match="clockwise"):
        loft_sections([c, cw], [0.0, 1.0], n_u=64)
    open_curve = make_interp_spline(np.linspace(0, 1, 10), np.random.default_rng(0).normal(size=(10, 2)))
    with pytest.raises(InputError, match="closed"):
        loft_sections([c, open_curve], [0.0, 1.0])
    with pytest.raises(InputError, match="joins"):
        loft_sections([c, c], [0.0, 1.0], joins=[[0.1, 0.2, 0.3, 0.4]], n_u=64)


def test_loft_does_not_modify_its_inputs():
    curves = [ellipse_curve(h) for h in (0.0, 10.0)]
    before = [c.c.copy() for c in curves]
    heights = np.array([0.0, 10.0])
    joins = [np.array([0.1, 0.4, 0.6, 0.9])] * 2
    loft_sections(curves, heights, joins=joins, n_u=64)
    assert all(np.array_equal(c.c, b) for c, b in zip(curves, before, strict=True))
    assert np.array_equal(heights, [0.0, 10.0]) and np.array_equal(joins[0], [0.1, 0.4, 0.6, 0.9])


# --- projection ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def blade_surface():
    heights = np.array([0.0, 12.0, 30.0, 45.0, 60.0])
    return loft_sections([ellipse_curve(h) for h in heights], heights)


@pytest.fixture(scope="module")
def brute_force(blade_surface):
    """Nearest-point search on an 8000 x 601 grid of the surface (the grid's own error is up to
    ~0.05 mm, its spacing), for the brute-force comparisons."""
    gu, gv = np.linspace(0, 1, 8000, endpoint=False), np.linspace(0, 60, 601)
    tree = cKDTree(blade_surface.evaluate_grid(gu, gv).reshape(-1, 3))
    return lambda q: tree.query(q)[0]


def test_projection_recovers_planted_offsets(blade_surface):
    s = blade_surface
    rng = np.random.default_rng(8)
    u, v = rng.uniform(0, 1, 20000), rng.uniform(0, 60, 20000)
    # offsets below the smallest edge radius (0.12 mm), where the closest point is the planted one
    offset = rng.uniform(-0.05, 0.05, 20000)
    q = s.evaluate(u, v) + s.normal(u, v) * offset[:, None]
    pr = s.project(q)
    assert np.abs(pr.signed_distance - offset).max() < 1e-9
    assert np.abs(pr.foot - s.evaluate(u, v)).max() < 1e-7
    uu, vv, foot, dist = pr  # unpacks
    assert uu is pr.u and dist is pr.signed_distance


def test_projection_is_never_worse_than_a_brute_force_search(blade_surface, brute_force):
    s = blade_surface
    rng = np.random.default_rng(9)
    u, v = rng.uniform(0, 1, 20000), rng.uniform(-2, 62, 20000)
    # Up to ~0.08 mm away: farther from a 0.12 mm tip radius than its radius, the distance has
    # several local minima round the tip, and 1 point in 2e4 at 0.3 mm takes the wrong one.
    q = s.evaluate(u, np.clip(v, 0, 60)) + rng.normal(scale=0.02, size=(20000, 3))
    q[:, 2] += np.where(v < 0, v, np.where(v > 60, v - 60, 0))  # beyond the ends too
    pr = s.project(q)
    assert pr.n_generic == len(q)  # 2e4 heights: not rows, the generic method
    # the grid's own error is up to ~0.05 mm (its spacing): ours must never be worse than it
    assert np.all(np.abs(pr.signed_distance) <= brute_force(q) + 1e-9)


def test_row_projection_is_never_worse_than_a_brute_force_search(blade_surface, brute_force):
    """Points in rows of one height each (compare's samples): the row method, seeded on the plane
    section at each row's height, against brute force and against the generic method."""
    s = blade_surface
    assert s.height_map() is not None  # v = z
    rng = np.random.default_rng(11)
    heights = np.r_[-1.5, rng.uniform(0, 60, 78), 61.5]  # beyond the ends too
    u = rng.uniform(0, 1, (len(heights), 250))
    rows = s.evaluate(u.ravel(), np.repeat(np.clip(heights, 0, 60), 250))
    q = np.c_[rows[:, :2] + rng.normal(scale=0.02, size=(len(rows), 2)), np.repeat(heights, 250)]
    pr = s.project(q)
    assert pr.n_generic == 0  # all by rows, all converged
    with pytest.raises(ValueError, match="rows"):
        s.project(q[1000:1300] + rng.normal(scale=1e-3, size=(300, 3)), method="rows")  # 300 heights
    assert np.all(np.abs(pr.signed_distance) <= brute_force(q) + 1e-9)
    generic = s.project(q, method="generic")
    assert generic.n_generic == len(q)
    assert np.abs(pr.signed_distance - generic.signed_distance).max() < 1e-9
    assert np.abs(pr.foot - generic.foot).max() < 1e-6


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(angles=st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
       shift=st.lists(st.floats(-100, 100), min_size=3, max_size=3))
def test_projection_distances_are_invariant_under_rigid_motion(blade_surface, angles, shift):
    s = blade_surface
    rng = np.random.default_rng(10)
    u, v = rng.uniform(0, 1, 500), rng.uniform(0, 60, 500)
    q = s.evaluate(u, v) + s.normal(u, v) * rng.uniform(-0.05, 0.05, 500)[:, None]
    rot = Rotation.from_euler("xyz", angles).as_matrix()
    moved = s.transformed(rot, shift)
    d0 = s.project(q).signed_distance
    d1 = moved.project(q @ rot.T + np.asarray(shift)).signed_distance
    assert np.abs(d0 - d1).max() < 1e-9


def test_loft_through_the_noses_follows_a_filled_leading_edge():
    """A leading-edge defect on the fan, 6 sections 47 mm apart: the filled sections' joins are
    not where the intact sections' are, and the loft through the joins was 266 µm off the exact
    design between the sections; through the noses (the default) 28 µm."""
    import tempfile
    from pathlib import Path

    from bladerepair.io.measurement import read_measurements
    from bladerepair.repair import repair_blade
    from bladerepair.synth import Defect, simulate_to_files

    blade = preset("fan")
    heights = blade.heights(6)
    width = blade.section(float(heights[2])).part_length("suction") / 3.5
    with tempfile.TemporaryDirectory() as tmp:
        files = simulate_to_files(Path(tmp) / "m.csv", blade=blade, n_sections=6,
                                  defect=Defect("leading_edge", 0.5, width, sections=(3, 4)),
                                  points_per_part="density", noise=0.001, seed=0)
        result = repair_blade(read_measurements(files.measurement_path))
    sections = [rep.section for rep in result.sections]

    def worst(surf):
        out = 0.0
        for h in 0.5 * (heights[1:] + heights[:-1]):
            iso = surf.iso_v(float(h))
            p2 = result.frame.to_plane(iso(np.linspace(*bs.domain(iso), 3000,
                                                       endpoint=False)))[0]
            out = max(out, float(np.abs(blade.section(float(h)).project(p2)[1]).max()))
        return out

    assert worst(loft(sections, result.frame)) < 0.04
    assert worst(loft(sections, result.frame, correspondence="joins")) > 0.1  # the old way


def test_the_part_order_refusal_names_the_file_s_section_ids_when_given():
    from types import SimpleNamespace

    c = ellipse_curve(0.0)
    joins = np.array([0.1, 0.4, 0.6, 0.9])
    a = SimpleNamespace(curve=c, height=0.0, joins=joins,
                        part_names=("leading_edge", "suction", "trailing_edge", "pressure"))
    b = SimpleNamespace(**{**vars(a), "height": 5.0,
                           "part_names": ("leading_edge", "pressure", "trailing_edge", "suction")})
    with pytest.raises(InputError, match=r"^section 7 names its parts leading_edge, pressure"):
        loft([a, b, SimpleNamespace(**{**vars(a), "height": 10.0})], n_u=64,
             section_ids=[6, 7, 8])
