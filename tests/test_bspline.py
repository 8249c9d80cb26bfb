"""Tests of bladerepair.bspline: interpolation, nodes, basis, projection, arc length."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from bladerepair import bspline as bs


def _ellipse_points(n, seed=0, a=3.0, b=1.0):
    th = np.sort(np.random.default_rng(seed).uniform(0, 2 * np.pi, n))
    return np.c_[a * np.cos(th), b * np.sin(th)]


def test_open_interpolation_meets_points_and_end_conditions():
    rng = np.random.default_rng(3)
    pts = np.cumsum(rng.uniform(0.5, 1.5, (21, 2)), axis=0)
    u = bs.parameterize(pts, closed=False)
    d1a, d2a, d1b, d2b = rng.normal(size=(4, 2)) * 10
    s = bs.interpolate(pts, u, start=(d1a, d2a), end=(d1b, d2b))
    assert s.k == 5 and len(s.c) == len(pts) + 4  # paper: n + 1 = m + k - 1 control points
    assert np.abs(s(u) - pts).max() < 1e-12  # exact data: round-off only
    # end derivatives: error grows with m (ill-conditioning of the collocation), 1e-8 is ample
    assert np.allclose(s(0.0, 1), d1a, atol=1e-8) and np.allclose(s(0.0, 2), d2a, atol=1e-8)
    assert np.allclose(s(1.0, 1), d1b, atol=1e-8) and np.allclose(s(1.0, 2), d2b, atol=1e-8)


def test_open_interpolation_in_3d():
    pts = np.c_[np.linspace(0, 1, 8), np.sin(np.linspace(0, 1, 8)), np.linspace(0, 2, 8) ** 2]
    s = bs.interpolate(pts, start=(np.ones(3), np.zeros(3)), end=(np.ones(3), np.zeros(3)))
    assert np.abs(s(bs.parameterize(pts, closed=False)) - pts).max() < 1e-12


def test_closed_interpolation_is_periodic_and_c4():
    pts = _ellipse_points(40)
    s = bs.interpolate_closed(pts)
    u = bs.parameterize(pts, closed=True)
    assert np.abs(s(u) - pts).max() < 1e-12
    assert bs.n_control_points(s) == len(pts)
    for nu in range(5):
        assert np.allclose(s(0.0, nu), s(1.0 - 1e-15, nu), atol=1e-6 * 10**nu)


def test_parameterize_exponents():
    pts = np.array([[0.0, 0], [1, 0], [5, 0]])
    assert np.allclose(bs.parameterize(pts, closed=False, exponent=1.0), [0, 0.2, 1])
    assert np.allclose(bs.parameterize(pts, closed=False, exponent=0.0), [0, 0.5, 1])


def test_basis_matrix_reproduces_curve_and_derivatives():
    s = bs.interpolate_closed(_ellipse_points(30))
    u = np.random.default_rng(0).uniform(0, 1, 200)
    c = bs.control_points(s)
    for nu in range(3):
        assert np.abs(bs.basis_matrix(s, u, nu) @ c - s(u, nu)).max() < 1e-9 * 10**nu
    B = bs.basis_matrix(s, u)
    assert np.allclose(B.sum(axis=1), 1.0)  # partition of unity


def test_influencing_indices_cover_nonzero_basis():
    for s in (bs.interpolate_closed(_ellipse_points(25)),
              bs.interpolate(_ellipse_points(12)[:, ::-1], start=([1, 0], [0, 0]), end=([1, 0], [0, 0]))):
        a, b = bs.domain(s)
        u = np.random.default_rng(1).uniform(a, b, 300)
        B = bs.basis_matrix(s, u)
        idx = bs.influencing_indices(s, u)
        assert idx.shape == (300, 6)
        for row, cols in zip(B, idx, strict=True):
            assert set(np.flatnonzero(np.abs(row) > 1e-14)) <= set(cols)


def test_greville_nodes_open():
    s = bs.interpolate(np.c_[np.arange(7.0), np.zeros(7)], np.linspace(0, 1, 7),
                       start=([6, 0], [0, 0]), end=([6, 0], [0, 0]))
    t = s.t
    expected = [t[i + 1:i + 6].mean() for i in range(len(s.c))]
    assert np.allclose(bs.greville_nodes(s), expected)
    # for a straight line with linear parameterisation, control points sit at their nodes
    assert np.allclose(s.c[:, 0] / 6, bs.greville_nodes(s), atol=1e-9)


def test_projection_matches_brute_force():
    s = bs.interpolate_closed(_ellipse_points(60, a=20, b=0.8))  # thin, edge curvature ~ 600x sides
    q = np.random.default_rng(2).normal(size=(3000, 2)) * [15, 2]
    pr = bs.project_points(s, q)
    dense_u = np.linspace(0, 1, 400_001)
    d_brute, i = cKDTree(s(dense_u)).query(q)
    # brute force over-estimates by at most the sampling's sagitta (< 1e-6 here)
    assert np.all(pr.distance <= d_brute + 1e-12)
    assert np.all(d_brute - pr.distance < 1e-5)
    assert np.allclose(np.linalg.norm(pr.foot - q, axis=1), pr.distance)


def test_projection_window_restricts_feet():
    s = bs.interpolate_closed(_ellipse_points(40))
    q = np.random.default_rng(4).normal(size=(200, 2)) * 3
    pr = bs.project_points(s, q, window=(0.9, 1.2))
    inside = (pr.u >= 0.9 - 1e-12) | (pr.u <= 0.2 + 1e-12)
    assert inside.all()


def test_arc_length_of_circle_and_equal_sampling():
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    s = bs.interpolate_closed(np.c_[np.cos(th), np.sin(th)] * 10)
    assert abs(bs.arc_length(s) - 20 * np.pi) < 1e-6  # quintic through 64 points: 1e-8 relative
    u, p = bs.sample_arc_length(s, 37)
    seg = [bs.arc_length(s, u[i], u[i + 1]) for i in range(36)]
    assert np.abs(np.array(seg) - bs.arc_length(s) / 37).max() < 1e-7
    assert np.allclose(p, s(u))


def test_with_control_points_keeps_knots():
    s = bs.interpolate_closed(_ellipse_points(20))
    c = bs.control_points(s) + 1.0
    s2 = bs.with_control_points(s, c)
    assert np.array_equal(s2.t, s.t)
    u = np.linspace(0, 1, 50, endpoint=False)
    assert np.allclose(s2(u), s(u) + 1.0)  # affine invariance (paper Eq. 9)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="shape"):
        bs.interpolate(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="NaN"):
        bs.interpolate_closed(np.full((10, 2), np.nan))


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 40), st.integers(0, 10_000))
def test_property_interpolation_through_random_points(m, seed):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(0.2, 2.0, (m, 2)) * rng.choice([-1, 1], (m, 2)), axis=0)
    pts[:, 0] = np.cumsum(rng.uniform(0.2, 2.0, m))  # keep points apart
    d = rng.normal(size=(4, 2))
    s = bs.interpolate(pts, start=(d[0], d[1]), end=(d[2], d[3]))
    u = bs.parameterize(pts, closed=False)
    scale = max(1.0, np.abs(pts).max())
    assert np.abs(s(u) - pts).max() < 1e-9 * scale
    assert np.allclose(s(0.0, 1), d[0], atol=1e-6) and np.allclose(s(1.0, 2), d[3], atol=1e-5)


def test_derivative_evaluation_matches_scipy_for_any_orders():
    closed = bs.interpolate_closed(_ellipse_points(30))
    pts = np.cumsum(np.random.default_rng(5).uniform(0.5, 1.5, (12, 2)), axis=0)
    open_ = bs.interpolate(pts, start=([1, 0], [0, 1]), end=([1, 1], [0, 0]))
    u = np.random.default_rng(6).uniform(-0.1, 1.1, 300)
    for s in (closed, open_):
        x = np.mod(u, 1.0) if bs.is_closed(s) else u
        for nus in [(1,), (1, 2), (0, 1, 2), (2, 0), (0, 1, 2, 3, 4, 5, 6), (4, 7)]:
            got = bs._evaluate(s, x, nus)
            for g, nu in zip(got, nus, strict=True):
                assert np.allclose(g, s(x, nu), rtol=1e-11, atol=1e-9 * 10**nu), nus


def test_arc_length_table_on_open_curve_with_empty_spans():
    pts = np.c_[np.linspace(0, 4, 9), np.sin(np.linspace(0, 4, 9))]
    s = bs.interpolate(pts, start=([2, 1], [0, 0]), end=([2, -1], [0, 0]))  # clamped: k empty spans
    u, cum = bs.arc_length_table(s)
    x = np.linspace(0, 1, 200_001)
    dense = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(s(x), axis=0), axis=1))])
    assert np.abs(cum - np.interp(u, x, dense)).max() < 1e-8
    assert abs(bs.arc_length(s) - dense[-1]) < 1e-6  # 8 nodes a whole span: less accurate


def test_closed_interpolant_is_scipys_periodic_spline():
    from scipy.interpolate import make_interp_spline

    pts = _ellipse_points(47, seed=3)
    u = bs.parameterize(pts, closed=True)
    ours = bs.interpolate_closed(pts, u)
    ref = make_interp_spline(np.append(u, 1.0), np.vstack([pts, pts[:1]]), k=5, bc_type="periodic")
    assert np.array_equal(ours.t, ref.t)
    assert np.abs(ours.c - ref.c).max() < 1e-11


def test_repeated_projection_direct_and_tree_seeds_agree():
    pts = _ellipse_points(50, a=20, b=0.8)
    q = np.random.default_rng(7).normal(size=(400, 2)) * [15, 2]
    first = [bs.project_points(bs.interpolate_closed(pts), p) for p in (q[:3], q)]
    s = bs.interpolate_closed(pts)
    bs.project_points(s, q[3:])  # a first projection of many points: direct
    tree = bs.project_points(s, q)  # repeated and many points: the curve's KD-tree
    small = bs.project_points(s, q[:3])  # few points: direct again
    assert np.allclose(tree.u, first[1].u, atol=1e-12) and np.allclose(small.u, first[0].u, atol=1e-12)


def test_power_basis_values_and_truncated_powers():
    s = bs.interpolate(np.c_[np.linspace(0, 1, 12), np.sin(np.linspace(0, 3, 12))])
    t, k = s.t, s.k
    span = np.flatnonzero(t[k:-k - 1] < t[k + 1:-k]) + k  # the non-empty spans
    full = bs._power_basis(t, k, span)
    # the first power coefficients are the same numbers whatever the number asked for
    assert np.array_equal(bs._power_basis(t, k, span, 1), full[:, :1])
    assert np.array_equal(bs._power_basis(t, k, span, 3), full[:, :3])
    # the polynomials are scipy's basis functions on each span
    h = np.linspace(0, 1, 7)
    x = t[span][:, None] + (t[span + 1] - t[span])[:, None] * h[None, :]
    ours = np.einsum("rps,hp->srh", full, h[:, None] ** np.arange(k + 1))
    design = bs.BSpline.design_matrix(np.minimum(x.ravel(), t[-k - 1]), t, k).toarray()
    cols = span[:, None] - k + np.arange(k + 1)
    ref = design.reshape(len(span), len(h), -1)[np.arange(len(span))[:, None], :, cols]
    assert np.abs(ours - ref).max() < 1e-14


def test_blocked_nearest_sample_is_the_nearest():
    rng = np.random.default_rng(11)
    th = np.linspace(0, 2 * np.pi, 9601)
    samples = np.c_[(40 + 4 * np.sin(7 * th)) * np.cos(th) + 300, 25 * np.sin(th) - 120]
    q = np.vstack([samples[rng.integers(0, 9601, 60)] + rng.normal(scale=sc, size=(60, 2))
                   for sc in (0.0, 1e-7, 0.3, 30.0, 1e4)])
    terms = bs._brute_terms(samples)
    assert terms[3] is not None  # blocks
    got = bs._nearest_brute(terms, q)
    d2 = ((samples[None] - q[:, None]) ** 2).sum(axis=2)
    rows = np.arange(len(q))
    assert np.all(d2[rows, got] <= d2.min(axis=1) * (1 + 1e-12) + 1e-18)
    assert np.array_equal(got, bs._nearest_brute(terms[:3] + (None,), q))  # all compared


def test_seed_samples_are_the_curve():
    s = bs.interpolate_closed(_ellipse_points(50))
    for window in (None, (0.9, 1.2)):
        seeds = bs._seeds(s, 16, window)
        assert np.abs(seeds.samples - s(bs._wrap(s, seeds.dense))).max() < 1e-13


def test_curve_stack_evaluates_as_each_curve_alone():
    # bs._CurveStack evaluates many closed curves at once: as _evaluate of each, to round-off,
    # parameters wrapped, a row of parameters per curve or a curve per parameter
    rng = np.random.default_rng(3)
    curves = []
    for n in (12, 30, 57):
        phi = np.sort(rng.uniform(0, 2 * np.pi, n))
        p = np.c_[(3 + np.cos(3 * phi)) * np.cos(phi), (2 + 0.5 * np.sin(2 * phi)) * np.sin(phi)]
        curves.append(bs.interpolate_closed(p, bs.parameterize(p, closed=True, exponent=0.5)))
    stack = bs._CurveStack(curves)
    rows = rng.uniform(-0.5, 1.5, (3, 200))
    which, x = rng.integers(3, size=500), rng.uniform(-0.5, 1.5, 500)
    by_row = stack(rows, nus=(0, 1, 2))
    by_point = stack(x, which, nus=(0, 2, 6))  # 6: beyond the degree, zero
    assert by_row.shape == (3, 3, 200, 2) and by_point.shape == (3, 500, 2)
    for s, curve in enumerate(curves):
        for got, at, nus in ((by_row[:, s], rows[s], (0, 1, 2)),
                             (by_point[:, which == s], x[which == s], (0, 2, 6))):
            want = bs._evaluate(curve, at, nus)
            size = np.abs(want).max(axis=(1, 2), keepdims=True)
            assert np.all(np.abs(got - want) <= 1e-12 * np.maximum(size, 1.0))
    assert not by_point[2].any()
