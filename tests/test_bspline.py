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
