"""Exact geometry of the synthetic blades: closure, G1 joins, normals, arc length, features."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path

from bladerepair.errors import InputError
from bladerepair.synth import PART_NAMES, PRESETS, SyntheticBlade, preset

# joins are built by Newton's method to ~1e-15; the issue asks for G1 to 1e-9
G1_TOL = 1e-9


def _dense(section, n=20000):
    return section.point2d(section.sample(n))


def _circle_fit(points):
    """Algebraic (Kasa) circle fit: exact for points on a circle."""
    a = np.column_stack([points, np.ones(len(points))])
    b = -np.sum(points**2, axis=1)
    d, e, f = np.linalg.lstsq(a, b, rcond=None)[0]
    centre = -0.5 * np.array([d, e])
    return centre, float(np.sqrt(centre @ centre - f))


def test_presets_have_real_sizes():
    assert set(PRESETS) >= {"compressor", "turbine", "fan"}
    for name in PRESETS:
        blade = preset(name)
        assert 40.0 <= blade.span_length <= 300.0
        for h in np.linspace(*blade.span, 7):
            p = blade.parameters(h)
            assert 20.0 <= p.chord <= 80.0
    assert any(preset(n).parameters(preset(n).span[0]).le_aspect != 1.0 for n in PRESETS)


def test_presets_differ_in_character():
    def at(name, eta):
        b = preset(name)
        return b.parameters(b.hub_height + eta * b.span_length)

    twist = {n: at(n, 1).stagger_deg - at(n, 0).stagger_deg for n in PRESETS}
    assert twist["compressor"] >= 25 and twist["fan"] >= 45
    assert at("compressor", 0.5).thickness_ratio <= 0.06
    assert at("turbine", 0.5).camber_deg >= 90 and at("turbine", 0.5).thickness_ratio >= 0.15
    assert preset("fan").span_length >= 250 and abs(at("fan", 1).lean) >= 10


def test_closed_and_g1_at_the_four_joins(case):
    _, section = case
    for i, name in enumerate(PART_NAMES):
        nxt = PART_NAMES[(i + 1) % 4]
        end, start = section.evaluate_part(name, [1.0]), section.evaluate_part(nxt, [0.0])
        assert np.linalg.norm(end - start) < G1_TOL
        t_end = section.evaluate_part(name, [1.0], 1)
        t_start = section.evaluate_part(nxt, [0.0], 1)
        t_end /= np.linalg.norm(t_end)
        t_start /= np.linalg.norm(t_start)
        assert np.linalg.norm(t_end - t_start) < G1_TOL
    # the same through the global parameter, just either side of each join
    for s0, _ in section.part_ranges.values():
        left, right = np.nextafter(s0, -1.0) % 1.0, s0
        assert np.linalg.norm(section.point2d([left]) - section.point2d([right])) < G1_TOL
        assert np.linalg.norm(section.tangent2d([left]) - section.tangent2d([right])) < G1_TOL


def test_part_ranges_cover_the_curve_in_order(case):
    _, section = case
    ranges = [section.part_ranges[n] for n in PART_NAMES]
    assert ranges[0][0] == 0.0 and ranges[-1][1] == 1.0
    for (a0, a1), (b0, _) in zip(ranges, ranges[1:], strict=False):
        assert a0 < a1 == b0
    for name, (s0, s1) in section.part_ranges.items():
        # ranges are proportional to arc length
        assert s1 - s0 == pytest.approx(section.part_length(name) / section.arc_length, rel=1e-12)


def test_counter_clockwise_and_unit_outward_normals(case):
    _, section = case
    poly = _dense(section, 8000)
    x, y = poly.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # CCW: positive area
    s = np.random.default_rng(0).uniform(0, 1, 1500)
    n = section.normal2d(s)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-14)
    assert np.allclose(n @ np.zeros(2), 0.0)
    assert np.allclose(np.sum(n * section.tangent2d(s), axis=1), 0.0, atol=1e-14)
    path = Path(poly)
    p = section.point2d(s)
    # well below the smallest edge radius (0.15 mm), above the polygon's sag h^2 kappa / 8 < 4e-4
    eps = 2e-3
    assert not np.any(path.contains_points(p + eps * n))
    assert np.all(path.contains_points(p - eps * n))
    n3, p3 = section.normal(s), section.point(s)
    assert np.all(n3[:, 2] == 0.0) and np.all(p3[:, 2] == section.height)


def test_derivatives_match_finite_differences(case):
    _, section = case
    s = np.random.default_rng(1).uniform(0, 1, 500)
    # stay away from the joins, where the derivative's length jumps (s is G1, not C1)
    bounds = np.array([r[0] for r in section.part_ranges.values()] + [1.0])
    s = s[np.min(np.abs(s[:, None] - bounds[None, :]), axis=1) > 1e-4]
    h = 1e-6
    d1 = (section.evaluate(s + h) - section.evaluate(s - h)) / (2 * h)
    d2 = (section.evaluate(s + h, 1) - section.evaluate(s - h, 1)) / (2 * h)
    scale1 = np.max(np.linalg.norm(section.evaluate(s, 1), axis=1))
    scale2 = np.max(np.linalg.norm(section.evaluate(s, 2), axis=1))
    assert np.max(np.abs(d1 - section.evaluate(s, 1))) < 1e-6 * scale1
    assert np.max(np.abs(d2 - section.evaluate(s, 2))) < 1e-5 * scale2


def test_arc_length_and_its_inverse(case):
    _, section = case
    def chords(n):
        p = section.point2d(section.sample(n))
        return np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1)

    # chords fall short of the arc by h^3 kappa^2 / 24 each, O(h^2) in all: Richardson removes it
    fine = chords(40000)
    coarse = chords(20000).sum()
    # (curvature jumps at the G1 joins leave an O(h^3) remainder, ~1e-9 relative here)
    assert (4.0 * fine.sum() - coarse) / 3.0 == pytest.approx(section.arc_length, rel=1e-10)
    # equal arc-length spacing: chords differ from the arc step h by at most h^3 kappa^2 / 24
    step = fine
    h = section.arc_length / 40000
    kappa = np.max(np.abs(section.curvature(np.linspace(0, 1, 40000, endpoint=False))))
    assert np.ptp(step) < 1.01 * h**3 * kappa**2 / 24 + 1e-15
    assert np.max(np.abs(step - h)) < 1.01 * h**3 * kappa**2 / 24 + 1e-15
    lengths = np.random.default_rng(2).uniform(0, section.arc_length, 2000)
    back = section.arc_length_at(section.s_at_arc_length(lengths))
    assert np.max(np.abs(back - lengths)) < 1e-11
    total = sum(section.part_length(n) for n in PART_NAMES)
    assert total == pytest.approx(section.arc_length, rel=1e-14)
    for name, (s0, s1) in section.part_ranges.items():
        ends = section.part_s_at_arc_length(name, [0.0, section.part_length(name)])
        assert ends[0] == s0 and ends[1] == s1


def test_circular_edges_match_a_circle_fit(case):
    name, section = case
    f = section.features()
    for part, centre, radius in (("leading_edge", f.le_center, f.le_radius),
                                 ("trailing_edge", f.te_center, f.te_radius)):
        pts = section.evaluate_part(part, np.linspace(0, 1, 50))
        if preset(name).parameters(section.height).le_aspect == 1.0:
            fit_c, fit_r = _circle_fit(pts)
            # exact arc points: the fit recovers the circle to round-off
            assert np.linalg.norm(fit_c - centre) < 1e-9
            assert abs(fit_r - radius) < 1e-9
        else:
            axis = f.le_axis if part == "leading_edge" else f.te_axis
            a, b = f.le_semi_axes if part == "leading_edge" else f.te_semi_axes
            w = pts - centre
            u, v = w @ axis, w @ np.array([-axis[1], axis[0]])
            assert np.allclose((u / a) ** 2 + (v / b) ** 2, 1.0, atol=1e-12)
            assert b == radius and a > b
            assert (f.le_nose_radius if part == "leading_edge" else f.te_nose_radius) == pytest.approx(b * b / a)


def test_chord_and_stagger_match_dense_geometry(case):
    _, section = case
    f = section.features()
    d = f.le_center - f.te_center
    assert np.allclose(f.chord_direction, -d / np.linalg.norm(d), atol=1e-15)
    n = 50000
    proj = _dense(section, n) @ f.chord_direction
    # dense samples miss each extreme by at most kappa h^2 / 8 (h = perimeter / n)
    kappa = np.max(np.abs(section.curvature(np.linspace(0, 1, n, endpoint=False))))
    sag = kappa * (section.arc_length / n) ** 2 / 8
    assert np.ptp(proj) - 1e-12 <= f.chord_length <= np.ptp(proj) + 2 * sag + 1e-12
    assert f.stagger_deg == pytest.approx(np.degrees(np.arctan2(*f.chord_direction[::-1])), abs=1e-12)


def _shrinking_ball(poly, normals, rows):
    """Largest empty ball touching each polygon vertex poly[rows] from inside (vectorised)."""
    p, n = poly[rows], -normals[rows]
    w = poly[None, :, :] - p[:, None, :]  # (R, M, 2) from each touching vertex to every vertex
    along = np.einsum("rmk,rk->rm", w, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        limit = np.where(along > 1e-12, np.sum(w * w, axis=2) / (2.0 * along), np.inf)
    return limit.min(axis=1), p + limit.min(axis=1)[:, None] * n


def _brute_inscribed(section, n=20000):
    """Largest inscribed circle of a dense polygon by the shrinking-ball construction.

    Independent of the features: only dense points of the curve and their polygon normals. The
    ball touching vertex i from inside has radius min over other vertices q of
    |q - p_i|^2 / (2 n_i . (q - p_i)); the largest over i is the inscribed circle.
    """
    poly = _dense(section, n)
    chord = np.roll(poly, -1, axis=0) - np.roll(poly, 1, axis=0)
    normals = np.column_stack([chord[:, 1], -chord[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    coarse = np.arange(0, n, 40)
    radii = np.concatenate([_shrinking_ball(poly, normals, c)[0]
                            for c in np.array_split(coarse, 20)])
    best = coarse[np.argmax(radii)]
    fine = np.arange(best - 40, best + 41) % n
    radii, centres = _shrinking_ball(poly, normals, fine)
    return 2.0 * radii.max(), centres[np.argmax(radii)]


@pytest.mark.parametrize("name", PRESETS)
def test_max_thickness_matches_a_brute_force_inscribed_circle(name, sections):
    blade = preset(name)
    section = sections[(name, blade.hub_height + 0.5 * blade.span_length)]
    f = section.features()
    brute, centre = _brute_inscribed(section)
    # the discrete ball may overshoot between vertices by ~ h^2 / 8r < 1e-6 mm (h = perimeter/20000)
    assert f.max_thickness == pytest.approx(brute, abs=2e-6)
    # the maximum is flat along the camber, so its centre is ill-conditioned: compare clearances
    _, clearance = section.project(centre[None, :])
    assert -2.0 * clearance[0] <= f.max_thickness + 1e-12
    assert np.linalg.norm(f.max_thickness_center - centre) < 0.05 * f.max_thickness


def test_max_thickness_is_an_exact_inscribed_circle(case):
    _, section = case
    f = section.features()
    # the centre is max_thickness / 2 inside the exact curve, touching both sides
    _, dist = section.project(f.max_thickness_center[None, :])
    assert -dist[0] == pytest.approx(0.5 * f.max_thickness, rel=1e-9)
    contacts = f.max_thickness_contacts
    assert np.allclose(contacts.mean(axis=0), f.max_thickness_center, atol=1e-12)
    # a double normal: the diameter is normal to the curve at both contacts
    s, dist = section.project(contacts)
    assert np.max(np.abs(dist)) < 1e-12
    chord = (contacts[1] - contacts[0]) / f.max_thickness
    assert np.max(np.abs(section.tangent2d(s) @ chord)) < 1e-9
    # no point of the curve is nearer to the centre than the radius
    dense = _dense(section, 20000)
    assert np.min(np.linalg.norm(dense - f.max_thickness_center, axis=1)) >= 0.5 * f.max_thickness - 1e-12


def test_features_to_dict_has_the_contract_keys(case):
    _, section = case
    d = section.features().to_dict()
    assert set(d) == {"le_center", "le_radius", "te_center", "te_radius", "chord_length",
                      "chord_direction", "max_thickness", "max_thickness_center", "stagger_deg"}
    assert all(isinstance(v, float | list) for v in d.values())


def test_projection_recovers_planted_feet(case):
    _, section = case
    rng = np.random.default_rng(3)
    s0 = rng.uniform(0, 1, 2000)
    # offsets below the smallest radius of curvature keep the foot unique
    delta = rng.uniform(-0.1, 0.1, s0.size)
    x = section.point2d(s0) + delta[:, None] * section.normal2d(s0)
    s, dist = section.project(x)
    assert np.max(np.abs(dist - delta)) < 1e-11
    gap = np.abs((s - s0 + 0.5) % 1.0 - 0.5)
    assert np.max(gap * section.arc_length) < 1e-8
    s3, _ = section.project(np.column_stack([x, np.full(len(x), section.height)]))
    assert np.array_equal(s3, s)


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(PRESETS), eta=st.floats(0.0, 1.0), s=st.floats(0.0, 0.999999),
       delta=st.floats(-0.05, 0.05))
def test_projection_property(name, eta, s, delta):
    blade = preset(name)
    section = blade.section(blade.hub_height + eta * blade.span_length)
    x = section.point2d([s]) + delta * section.normal2d([s])
    _, dist = section.project(x)
    assert dist[0] == pytest.approx(delta, abs=1e-11)


def test_parameters_vary_smoothly_with_height():
    blade = preset("fan")
    h = np.linspace(*blade.span, 41)[1:-1]
    chords = np.array([blade.section(x).features().chord_length for x in h[::4]])
    assert np.all(np.abs(np.diff(chords, 2)) < 1.0)
    f0, f1 = blade.section(100.0).features(), blade.section(100.0 + 1e-6).features()
    assert abs(f1.chord_length - f0.chord_length) < 1e-5
    assert abs(f1.max_thickness - f0.max_thickness) < 1e-5


def test_bad_blade_and_height_raise_input_error():
    blade = preset("compressor")
    with pytest.raises(InputError, match="outside the span"):
        blade.section(blade.span[1] + 1.0)
    with pytest.raises(InputError, match="preset"):
        preset("propeller")
    with pytest.raises(InputError, match="le_radius"):
        SyntheticBlade(name="bad", hub_height=0.0, span_length=50.0, chord=40.0, stagger_deg=30.0,
                       camber_deg=30.0, thickness_ratio=0.05, thickness_position=0.4,
                       le_radius=5.0, te_radius=0.2, te_wedge_deg=6.0)
    with pytest.raises(InputError, match="span"):
        SyntheticBlade(name="bad", hub_height=0.0, span_length=-5.0, chord=40.0, stagger_deg=30.0,
                       camber_deg=30.0, thickness_ratio=0.05, thickness_position=0.4,
                       le_radius=0.3, te_radius=0.2, te_wedge_deg=6.0)


def test_sections_are_immutable(sections):
    section = next(iter(sections.values()))
    with pytest.raises(AttributeError):
        section.arc_length = 1.0
    with pytest.raises(TypeError):
        section.part_ranges["suction"] = (0.0, 1.0)
    f = section.features()
    with pytest.raises(ValueError):
        f.le_center[0] = 0.0
