"""Tests of bladerepair.deformation: the modes of paper section 6 and their guarantees."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bladerepair import bspline as bs
from bladerepair.deformation import (
    DEFAULT_MODE,
    Correspondence,
    Deformation,
    DeformMode,
    Gamma,
    crowded_knots,
    deform,
    energy_matrix,
    foot_parameters,
    gamma_weights,
    insert_knots,
)
from bladerepair.errors import FitError, InputError
from bladerepair.registration import rotation_matrix
from bladerepair.tolerances import Tolerances

TOL = Tolerances().deformation  # 1e-4 mm: the requirement


def _airfoil(n=60, chord=40.0, thick=0.12, camber=0.06, twist=0.0):
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = -np.cos(th)
    half = thick * chord * 0.5 * np.sqrt(1 - x**2) * (1.2 - 0.4 * x)
    pts = np.c_[chord / 2 * x, camber * chord * (1 - x**2) - np.sign(np.sin(th)) * half]
    if 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]) < 0:
        pts = pts[::-1]
    return pts @ rotation_matrix(twist).T


REF = bs.interpolate_closed(_airfoil())
#: The "next section": thicker, more cambered, turned a little, densely known.
TARGET = bs.interpolate_closed(_airfoil(400, thick=0.125, camber=0.065, twist=0.004))


def _target_points(n=60, gap=(0.3, 0.42), noise=0.0, seed=0):
    """The target measured with the reference's plan (same angles), without the points in a gap."""
    q = _airfoil(n, thick=0.125, camber=0.065, twist=0.004)
    u = np.arange(n) / n
    q = q[(u < gap[0]) | (u >= gap[1])]
    if noise:
        q = q + np.random.default_rng(seed).normal(0, noise, q.shape)
    return q


def _max_distance(curve, points) -> float:
    return float(bs.project_points(curve, points).distance.max())


@pytest.mark.parametrize("mode", list(DeformMode))
def test_every_mode_passes_through_every_point_and_keeps_the_knots(mode):
    q = _target_points(noise=1e-3)
    out = deform(REF, q, mode=mode)
    assert isinstance(out, Deformation) and out.mode is mode
    assert _max_distance(out.curve, q) < TOL  # re-projected: the requirement, 0.1 µm
    assert out.max_residual < TOL
    assert np.array_equal(out.curve.t, REF.t) and out.curve.k == REF.k  # lofting relies on it
    assert out.displacement.shape == (bs.n_control_points(REF), 2)
    assert np.allclose(bs.control_points(out.curve), bs.control_points(REF) + out.displacement)


def test_direct_modes_are_exact_to_round_off():
    q = _target_points()
    for mode in (DeformMode.LEAST_NORM, DeformMode.SMOOTH):
        assert deform(REF, q, mode=mode).max_residual < 1e-11  # one linear solve


def test_points_already_on_the_curve_need_no_displacement():
    q = REF(np.arange(40) / 40)
    for mode in DeformMode:
        out = deform(REF, q, mode=mode)
        assert np.abs(out.displacement).max() < 1e-9


def test_paper_mode_with_basis_weights_is_kaczmarz_and_converges_to_least_norm():
    q = _target_points()
    tight = Tolerances(deformation=1e-11, deformation_max_iter=500)
    paper = deform(REF, q, mode="paper", gamma="basis", tol=tight)
    least = deform(REF, q, mode="least-norm")
    # Kaczmarz from zero converges to the least-norm solution (tested to 1e-8 mm)
    assert np.abs(paper.displacement - least.displacement).max() < 1e-8
    assert paper.iterations > 3  # linear convergence: more than the paper's 2-3 sweeps


def test_paper_single_update_is_the_least_norm_move_for_one_point():
    q = TARGET(np.array([0.37]))
    u = foot_parameters(REF, q, correspondence="closest")
    one = deform(REF, q, mode="paper", gamma="basis", correspondence="closest")
    assert one.iterations == 1  # one point: the update lands it exactly
    b = bs.basis_matrix(REF, u)
    v = q - b @ bs.control_points(REF)
    expected = b.T @ v / float((b @ b.T)[0, 0])  # N V / |N|^2
    assert np.allclose(one.displacement, expected, atol=1e-12)


def test_gamma_family_falls_with_distance_from_the_node():
    u = np.array([0.123, 0.5, 0.9])
    idx = bs.influencing_indices(REF, u)
    nodes = bs.greville_nodes(REF)[idx]
    dist = np.minimum(np.abs(u[:, None] - nodes), 1 - np.abs(u[:, None] - nodes))
    for law in (Gamma.HAT, Gamma.GAUSSIAN):
        w = gamma_weights(REF, u, idx, law)
        assert np.all(w >= 0) and np.all(w.max(axis=1) > 0)
        for row_w, row_d in zip(w, dist, strict=True):
            order = np.argsort(row_d)
            assert np.all(np.diff(row_w[order]) <= 1e-15)  # decreasing with the distance
    basis = gamma_weights(REF, u, idx, Gamma.BASIS)
    assert np.allclose(basis.sum(axis=1), 1.0)  # partition of unity
    custom = gamma_weights(REF, u, idx, lambda r: 1.0 / (1.0 + r))
    assert custom.shape == idx.shape


def test_least_norm_reverts_to_the_reference_in_a_wide_gap_smooth_does_not():
    """The physics of the modes: least-norm's displacement dies out inside the gap."""
    th = np.arange(60) / 60 * 2 * np.pi
    ellipse = bs.interpolate_closed(np.c_[20 * np.cos(th), 5 * np.sin(th)], th / (2 * np.pi))
    # the target: the ellipse moved outwards by a smooth offset; a gap of a quarter of it
    offset = 0.1 + 0.05 * np.cos(th)
    normal = np.c_[5 * np.cos(th), 20 * np.sin(th)]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    target = np.c_[20 * np.cos(th), 5 * np.sin(th)] + offset[:, None] * normal
    keep = (th < 0.2 * 2 * np.pi) | (th >= 0.45 * 2 * np.pi)
    mid = 19  # a point in the middle of the gap, 0.08 mm off the ellipse
    assert not keep[mid]
    errors = {}
    for mode in (DeformMode.LEAST_NORM, DeformMode.SMOOTH):
        out = deform(ellipse, target[keep], mode=mode)
        errors[mode] = _max_distance(out.curve, target[mid : mid + 1])
    assert errors[DeformMode.LEAST_NORM] > 0.5 * offset[mid]  # mostly back on the reference
    assert errors[DeformMode.SMOOTH] < 0.1 * offset[mid]  # the offset carried across (6 %)


def test_energy_matrix_integrates_the_bending_energy():
    th = np.arange(40) / 40 * 2 * np.pi
    circle = bs.interpolate_closed(np.c_[3 * np.cos(th), 3 * np.sin(th)], th / (2 * np.pi))
    c = bs.control_points(circle)
    for order in (2, 3):
        k_mat = energy_matrix(circle, order, uniform=False)
        exact = (2 * np.pi) ** (2 * order) * 9.0  # |p^(r)| = (2 pi)^r R on a uniform circle
        assert abs(np.trace(c.T @ k_mat @ c) / exact - 1) < 1e-6  # quintic vs circle: 1e-8
    # uniform knots: the knot-index energy is the u energy times h^(2r-1), h = 1/40
    k_index, k_u = energy_matrix(circle, 2), energy_matrix(circle, 2, uniform=False)
    assert np.allclose(k_index, k_u * (1 / 40) ** 3, rtol=1e-12, atol=1e-12 * np.abs(k_index).max())
    k_mat = energy_matrix(REF, 2)
    assert np.allclose(k_mat, k_mat.T)
    ev = np.linalg.eigvalsh(k_mat)
    assert ev[0] > -1e-9 * ev[-1] and ev[1] > 1e-9 * ev[-1]  # PSD, null space one-dimensional
    assert np.allclose(k_mat @ np.ones(len(k_mat)), 0.0, atol=1e-9 * ev[-1])  # the constants


def test_more_points_than_control_points_is_a_fit_error_that_says_what_to_do():
    # 90 points, 60 control points; 10 µm of noise, which no curve of the reference's space follows
    q = TARGET(np.arange(90) / 90) + np.random.default_rng(0).normal(0, 0.01, (90, 2))
    with pytest.raises(FitError, match="only 60 control points") as info:
        deform(REF, q, mode="smooth")
    assert "thin the measured points" in str(info.value)


def test_crowded_span_is_a_fit_error():
    # eight points in one knot span: only k + 1 = 6 control points move it
    t = REF.t
    u = np.concatenate([np.linspace(t[20], t[21], 10)[1:-1], np.arange(0, 1, 0.1)])
    q = TARGET(u) + [0.0, 0.05] + np.random.default_rng(0).normal(0, 0.01, (len(u), 2))
    with pytest.raises(FitError, match="knot span"):
        deform(REF, q, mode="least-norm", correspondence="closest")


def test_paper_mode_too_slow_raises_and_suggests_the_direct_modes():
    q = _target_points()
    with pytest.raises(FitError, match="--deform smooth"):
        deform(REF, q, mode="paper", max_sweeps=2)
    out = deform(REF, q, mode="paper", max_sweeps=2, check=False)  # for studies
    assert out.iterations == 2 and out.max_residual > TOL


def test_closest_correspondence_fails_where_an_edge_moved_by_its_radius():
    synth = pytest.importorskip("bladerepair.synth")
    blade = synth.preset("turbine")
    h = 25.0
    s1, s2 = blade.section(h), blade.section(h + 5.0)
    m = synth.measure(blade, [h, h + 5.0], points_per_part=dict(
        leading_edge=9, suction=21, trailing_edge=9, pressure=21), noise=0.0, rng=0)
    ref = bs.interpolate_closed(m.points[m.rows(1), :2][np.argsort(m.s[m.rows(1)])])
    q = m.points[m.rows(2), :2]
    # register crudely by the trailing-edge centres' midpoint; the shapes differ by 0.4 mm of chord
    f1, f2 = s1.features(), s2.features()
    from bladerepair.registration import register
    moved = register(ref, f1, q, f2).apply_curve(ref)
    with pytest.raises(FitError):
        deform(moved, q, correspondence=Correspondence.CLOSEST)
    out = deform(moved, q)  # the default, non-rigid correspondence
    assert out.max_residual < TOL
    dense = s2.point2d(np.arange(4000) / 4000)
    assert _max_distance(out.curve, dense) < 0.06  # the interpolation floor of this plan: ~35 µm


def test_synthetic_gap_smooth_beats_least_norm():
    """The bench in small: the default mode reproduces the design in the gap best."""
    synth = pytest.importorskip("bladerepair.synth")
    blade = synth.preset("compressor")
    h1, h2 = 28.0, 33.0
    section2 = blade.section(h2)
    width = section2.part_length("suction") / 3.5
    defect = synth.Defect("suction", 0.5, width, heights=(h2, h2))
    m = synth.measure(blade, [h1, h2], points_per_part="density", defect=defect, rng=1)
    ref = bs.interpolate_closed(m.points[m.rows(1), :2][np.argsort(m.s[m.rows(1)])])
    q = m.points[m.rows(2), :2]
    from bladerepair.registration import register
    moved = register(ref, m.sections[0].features(), q, section2.features()).apply_curve(ref)
    s = np.arange(20000) / 20000
    gap = section2.point2d(s[defect.mask(section2, s)])
    errors = {mode: _max_distance(deform(moved, q, mode=mode).curve, gap)
              for mode in (DeformMode.LEAST_NORM, DeformMode.SMOOTH)}
    assert DEFAULT_MODE is DeformMode.SMOOTH
    assert errors[DeformMode.SMOOTH] < 0.02  # bench: 2 µm (noise 1 µm)
    assert errors[DeformMode.LEAST_NORM] > 3 * errors[DeformMode.SMOOTH]


def test_result_is_frozen_and_input_untouched():
    q = _target_points()
    before = q.copy()
    c_before = REF.c.copy()
    out = deform(REF, q)
    assert np.array_equal(q, before) and np.array_equal(REF.c, c_before)
    with pytest.raises(ValueError):
        out.displacement[0, 0] = 1.0
    with pytest.raises(AttributeError):
        out.mode = DeformMode.PAPER


def test_bad_input_is_rejected():
    with pytest.raises(InputError, match="shape"):
        deform(REF, np.zeros((4, 3)))
    with pytest.raises(InputError, match="NaN"):
        deform(REF, np.full((4, 2), np.nan))
    with pytest.raises(ValueError):
        deform(REF, _target_points(), mode="bending")
    with pytest.raises(InputError, match="order"):
        energy_matrix(REF, 6)
    assert [m.value for m in DeformMode] == ["paper", "least-norm", "smooth"]  # the CLI's choices


@settings(max_examples=15, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-30, 30), st.floats(-30, 30),
       st.sampled_from(list(DeformMode)))
def test_property_deformation_commutes_with_rigid_motions(angle, tx, ty, mode):
    rotation, shift = rotation_matrix(angle), np.array([tx, ty])
    q = _target_points()
    moved_ref = bs.with_control_points(REF, bs.control_points(REF) @ rotation.T + shift)
    a = deform(REF, q, mode=mode)
    b = deform(moved_ref, q @ rotation.T + shift, mode=mode)
    u = np.linspace(0, 1, 200, endpoint=False)
    assert np.abs(b.curve(u) - (a.curve(u) @ rotation.T + shift)).max() < 1e-6


# --- the realistic setting: fitted noisy reference, density plan, chains -------------------------


def _realistic_step(name="turbine", side="suction", width=12.0, h1=20.0, dh=5.0, seed=0):
    """Reference = the intact section at h1 fitted from its noisy CMM points (as the pipeline
    does); target = the section dh higher, measured with the density plan, minus a defect."""
    synth = pytest.importorskip("bladerepair.synth")
    from bladerepair.features import point_features, section_features
    from bladerepair.registration import register
    from bladerepair.section import find_gaps, fit_section, order_points

    blade = synth.preset(name)
    h2 = h1 + dh
    defect = synth.Defect(side, 0.5, width, heights=(h2, h2))
    m = synth.measure(blade, [h1, h2], points_per_part="density", defect=defect, rng=seed)
    ref = fit_section(m.points[m.rows(1), :2], height=h1)
    q = m.points[m.rows(2), :2]
    q = q[order_points(q)]
    reg = register(ref.curve, section_features(ref), q, point_features(q, find_gaps(q)))
    section2 = blade.section(h2)
    s = np.arange(8000) / 8000
    return reg.apply_curve(ref.curve), q, section2.point2d(s[defect.mask(section2, s)])


def test_regression_tangential_sliding_does_not_bulge_the_gap():
    """The failure of the first smooth mode (turbine, suction defect 12 mm, 5 mm step): the feet
    of the non-rigid fit slide along the curve, differently on the two sides of the gap (in the
    CLI case +11 and -185 µm at its ends), and V = q - p(u) carried that tangential jump into a
    vector field interpolated across the curved gap, in a nearly square system (condition number
    5e9): here a 4.7 mm bulge (seed 1: 7 mm). Only the normal offsets are constraints now."""
    moved, q, gap = _realistic_step()
    out = deform(moved, q)
    assert out.max_residual < TOL
    assert _max_distance(out.curve, gap) < 0.025  # the paper's 25 µm
    assert _max_distance(out.curve, gap) < 0.010  # measured 6.4 µm


def test_smooth_refinement_meets_normal_constraints_whatever_the_tangential_weight(monkeypatch):
    """The soft tangential term only damps the sliding between steps: at the fixed point the feet
    are closest points, so the result does not depend on its weight."""
    import bladerepair.deformation as d

    moved, q, gap = _realistic_step(name="compressor", side="pressure", width=10.0, h1=30.0)
    curves = []
    for w in (0.3, 1.0, 3.0):
        monkeypatch.setattr(d, "_TANGENTIAL", w)
        out = deform(moved, q)
        assert out.max_residual < TOL
        curves.append(out.curve)
    u = np.linspace(0, 1, 3000, endpoint=False)
    assert max(_max_distance(c, curves[1](u)) for c in curves) < 2e-3  # µm-level, not the gap's


def test_denser_target_is_met_after_knot_insertion():
    """A section measured more densely than its reference (the fan's counts grow with the chord):
    exact knot insertion where the feet crowd a span leaves the curve as it is and gives the
    deformation the control points it needs; no FitError."""
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    ref = bs.interpolate_closed(np.c_[20 * np.cos(th), 4 * np.sin(th) + 2 * np.cos(th) ** 2])
    target = bs.interpolate_closed(np.c_[20.2 * np.cos(th), 4.1 * np.sin(th) + 2.05 * np.cos(th) ** 2])
    uq = np.sort(np.r_[np.linspace(0.0, 0.3, 25, endpoint=False), np.linspace(0.45, 1.0, 45, endpoint=False)])
    q = target(uq) + np.random.default_rng(0).normal(0, 1e-3, (len(uq), 2))
    assert len(q) > bs.n_control_points(ref)  # 70 points, 40 control points
    feet = foot_parameters(ref, q)
    refined = insert_knots(ref, crowded_knots(ref, q, u=feet))
    u = np.linspace(0, 1, 2000, endpoint=False)
    assert np.abs(refined(u) - ref(u)).max() < 1e-12  # the same curve, so the same feet
    assert len(crowded_knots(refined, q, u=feet)) == 0  # no span holds two feet any more
    out = deform(refined, q)
    assert out.max_residual < TOL
    assert np.array_equal(out.curve.t, refined.t)


@pytest.mark.parametrize(("name", "side", "width"), [("turbine", "suction", 12.0),
                                                     ("compressor", "leading_edge", 3.0)])
def test_regression_repair_blade_gap_error(tmp_path, name, side, width):
    """The pipeline in small (simulate -> read -> repair_blade), 7 sections 5 mm apart, three
    defective: in the gap the repaired sections are within the paper's 25 µm of the design
    (measured 3 and 5 µm; before: 200-290 µm on the turbine's up chain, 8.4 mm down, and 25-90 µm at
    the compressor's leading edge), every measured point on its curve."""
    synth = pytest.importorskip("bladerepair.synth")
    from bladerepair.io.measurement import read_measurements
    from bladerepair.repair import repair_blade

    blade = synth.preset(name)
    heights = 20.0 + 5.0 * np.arange(7)
    defect = synth.Defect(side, 0.5, width, sections=(3, 5))
    synth.simulate_to_files(tmp_path / "m.csv", blade=blade, heights=heights, defect=defect,
                            points_per_part="density", seed=0)
    result = repair_blade(read_measurements(tmp_path / "m.csv"))
    repaired = result.repaired
    assert [s.section_id for s in repaired] == [3, 4, 5]
    s = np.arange(8000) / 8000
    for rep in repaired:
        exact = blade.section(rep.height)
        gap = exact.point2d(s[defect.mask(exact, s)])
        assert _max_distance(rep.section.curve, gap) < 0.025
        assert _max_distance(rep.section.curve, rep.measured) < TOL
