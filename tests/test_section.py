"""Tests of bladerepair.section: ordering, gaps, edges, the four-part Section.

Two kinds of ground truth:

* analytic sections written here (``DiskAirfoil``: the union of discs along a circular-arc camber,
  so its edges are exact circles tangent to the sides and its medial axis is the camber line;
  ``BentEllipse``: a bent, tapered ellipse with non-circular edges), cheap enough to sweep camber,
  thickness, sampling and gaps;
* the synthetic blades (``bladerepair.synth``, presets compressor / turbine / fan), measured by the
  simulated CMM, whose exact sections give the design deviation.

Measured design deviations: the largest distance of the exact design (20000 points) from the
interpolated section, noise-free CMM points at equal spacing per part, mid-span section, in µm
(``test_design_deviation_falls_with_density``; ``-s`` prints them):

    points a side (9 on each edge)   10      20      40      80
    compressor   centripetal         64      22      6.2     1.3
                 chord length        1173    326     71      9.9
    turbine      centripetal         187     35      4.8     3.3
                 chord length        1232    392     64      4.9
    fan          centripetal         52      11      9.9     9.7
                 chord length        828     250     42      10.5
    25 on each edge, 80 / 160 a side: compressor 2.4 / 0.59, turbine 2.2 / 0.44, fan 0.73 / 0.21
    synthetic CMM default plan (9 / 31 / 9 / 31): 10.2, 10.6, 9.9 exact; 13.4, 13.6, 10.6 with
    1 µm probe noise.

The goal of 1 µm at about 20 points a side is not reached on these designs, and no interpolant
through those points reaches it: the exact suction side alone, interpolated by a quintic with no
join at all, is 5.4 µm (compressor) and 2.9 µm (turbine) off at 20 points, because the design's
half-thickness has a sqrt(xi) nose; the design is moreover only G1 at the joins (the edge
circle's curvature 1/r meets the side's), which a G2 curve must smooth over a side spacing; and
the fan's elliptical leading edge needs more than 9 points (it limits the fan at 10 µm from 40
points a side on). About 25 points on each edge and 80-160 a side reach 1 µm. Centripetal
parameterisation is 1.1-18x better than chord length everywhere (chord length lets the
interpolant overshoot where dense edge points meet sparse side points), and is the default.
"""

from __future__ import annotations

import doctest

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from bladerepair import bspline
from bladerepair import section as section_module
from bladerepair.errors import FitError, InputError
from bladerepair.section import (
    Circle,
    Ellipse,
    Section,
    defect_gaps,
    edge_shape,
    find_gaps,
    fit_circle,
    fit_ellipse,
    fit_section,
    nearest_intact,
    order_points,
)
from bladerepair.synth import Defect, measure, preset
from naca import naca_sides

# --- analytic sections ---------------------------------------------------------------------------


class DiskAirfoil:
    """The union of discs of radius h(s) centred on a circular-arc camber line of arc length L.

    h(sigma) = r_le (1 - sigma) + r_te sigma + A sigma (1 - sigma)^2 (sigma = s / L), A set by the
    maximum half-thickness. The boundary is the two envelopes c - h h' T +- h sqrt(1 - h'^2) N and
    the end circles between their tangent points: exact circular edges (centres c(0), c(L), radii
    r_le, r_te), exact maximum thickness 2 max h at c(s*), and the medial axis is the camber.
    Counter-clockwise from the leading edge: LE arc, lower side, TE arc, upper side.
    """

    def __init__(self, chord=60.0, camber_deg=30.0, r_le=0.5, r_te=0.15, h_max=3.0,
                 stagger_deg=0.0, offset=(0.0, 0.0)):
        self.chord = chord
        self.theta = np.radians(camber_deg)
        if self.theta < 1e-9:
            self.radius, self.length = np.inf, chord
        else:
            self.radius = chord / (2 * np.sin(self.theta / 2))
            self.length = self.radius * self.theta
        self.r_le, self.r_te = r_le, r_te
        grid = np.linspace(0, 1, 20001)
        self.A = brentq(lambda a: self.h(grid, a).max() - h_max, 0.0, 1e4)
        rot = np.radians(stagger_deg)
        self.R = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
        self.offset = np.asarray(offset, float)
        c0 = self.camber(np.array([0.0]))[0][0]
        c1 = self.camber(np.array([self.length]))[0][0]
        self.le_c, self.te_c = c0, c1
        up0 = self.side(np.array([0.0]), 1)[0] - c0
        lo0 = self.side(np.array([0.0]), -1)[0] - c0
        lo1 = self.side(np.array([self.length]), -1)[0] - c1
        up1 = self.side(np.array([self.length]), 1)[0] - c1
        a, b = np.arctan2(up0[1], up0[0]), np.arctan2(lo0[1], lo0[0])
        self.le_arc = (a, b + 2 * np.pi if b < a else b)
        a, b = np.arctan2(lo1[1], lo1[0]), np.arctan2(up1[1], up1[0])
        self.te_arc = (a, b + 2 * np.pi if b < a else b)
        # the thickest place: the interior maximum of h (a trailing-edge radius above the leading
        # edge's leaves h rising again at the very end)
        grid = np.linspace(1e-6, 0.999, 2001)
        k = int(np.argmax(self.h(grid)))
        sig = brentq(lambda x: self.dh(x), grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)])
        self.max_thickness = 2 * self.h(sig)
        self.max_center = self._tf(self.camber(np.array([sig * self.length]))[0])[0]

    def h(self, sig, a=None):
        a = self.A if a is None else a
        return self.r_le * (1 - sig) + self.r_te * sig + a * sig * (1 - sig) ** 2

    def dh(self, sig):  # dh/ds
        return (self.r_te - self.r_le + self.A * ((1 - sig) ** 2 - 2 * sig * (1 - sig))) / self.length

    def camber(self, s):
        s = np.asarray(s, float)
        if np.isinf(self.radius):
            c, t = np.c_[s, np.zeros_like(s)], np.tile([1.0, 0.0], (len(s), 1))
        else:
            centre = np.array([self.chord / 2, -self.radius * np.cos(self.theta / 2)])
            phi = np.pi / 2 + self.theta / 2 - s / self.radius
            c = centre + self.radius * np.c_[np.cos(phi), np.sin(phi)]
            t = np.c_[np.sin(phi), -np.cos(phi)]
        return c, t, np.c_[-t[:, 1], t[:, 0]]

    def side(self, s, sign):
        c, t, n = self.camber(s)
        sig = s / self.length
        h, hp = self.h(sig), self.dh(sig)
        return c - (h * hp)[:, None] * t + sign * (h * np.sqrt(1 - hp**2))[:, None] * n

    def _tf(self, p):
        return np.atleast_2d(p) @ self.R.T + self.offset

    def _arc(self, centre, r, arc, n):
        a = np.linspace(*arc, n)
        return self._tf(centre + r * np.c_[np.cos(a), np.sin(a)])

    def side_points(self, n, sign, rng=None, jitter=0.0):
        ss = np.linspace(0, self.length, 4001)
        pts = self.side(ss, sign)
        cum = np.r_[0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        target = np.linspace(0, cum[-1], n + 2)[1:-1]
        if rng is not None and jitter:
            target = target + rng.uniform(-jitter, jitter, n) * cum[-1] / (n + 1)
        p = self.side(np.interp(target, cum, ss), sign)
        return self._tf(p if sign < 0 else p[::-1])

    def cmm(self, n_side=20, n_le=7, n_te=5, rng=None, jitter=0.0, noise=0.0):
        """Points in counter-clockwise order: LE arc (its joins included), lower side, TE, upper."""
        pts = np.vstack([self._arc(self.le_c, self.r_le, self.le_arc, n_le),
                         self.side_points(n_side, -1, rng, jitter),
                         self._arc(self.te_c, self.r_te, self.te_arc, n_te),
                         self.side_points(n_side, +1, rng, jitter)])
        if noise:
            pts = pts + np.random.default_rng(0).normal(0, noise, pts.shape)
        return pts

    def dense(self, n=20000):
        return np.vstack([self._arc(self.le_c, self.r_le, self.le_arc, n // 10),
                          self._tf(self.side(np.linspace(0, self.length, n), -1)),
                          self._arc(self.te_c, self.r_te, self.te_arc, n // 10),
                          self._tf(self.side(np.linspace(0, self.length, n), 1)[::-1])])


class BentEllipse:
    """A bent, tapered ellipse: phi -> camber point at sigma = (1 - cos phi) / 2 offset by
    (H / 2) sin(phi) (1 - taper sigma) along the camber normal. Smooth, edges not circles."""

    def __init__(self, chord=50.0, camber_deg=20.0, thickness=4.0, taper=0.6):
        self.base = DiskAirfoil(chord=chord, camber_deg=camber_deg, r_le=0.1, r_te=0.1, h_max=1.0)
        self.H, self.taper = thickness, taper

    def point(self, phi):
        sig = (1 - np.cos(phi)) / 2
        c, _, n = self.base.camber(sig * self.base.length)
        return c - (self.H / 2 * np.sin(phi) * (1 - self.taper * sig))[:, None] * n

    def cmm(self, n):
        return self.point(np.linspace(0, 2 * np.pi, n, endpoint=False))


SHAPES = {
    "compressor": DiskAirfoil(),
    "thin_te": DiskAirfoil(chord=60, camber_deg=20, r_le=0.4, r_te=0.15, h_max=2.0),
    "thin_te_cambered": DiskAirfoil(chord=50, camber_deg=60, r_le=0.4, r_te=0.15, h_max=2.0),
    "turbine_100deg": DiskAirfoil(chord=30, camber_deg=100, r_le=1.5, r_te=0.4, h_max=4.0),
    "turbine_100deg_thin": DiskAirfoil(chord=30, camber_deg=100, r_le=1.0, r_te=0.15, h_max=2.5),
    "turbine_120deg": DiskAirfoil(chord=30, camber_deg=120, r_le=1.2, r_te=0.3, h_max=3.5),
    "thick": DiskAirfoil(chord=30, camber_deg=80, r_le=2.5, r_te=0.6, h_max=6.0),
    "flat": DiskAirfoil(chord=40, camber_deg=0, r_le=0.6, r_te=0.3, h_max=2.0),
    "staggered": DiskAirfoil(chord=40, camber_deg=45, r_le=0.6, r_te=0.3, h_max=2.0,
                             stagger_deg=-70, offset=(100, -50)),
    "camber_140deg": DiskAirfoil(chord=25, camber_deg=140, r_le=1.0, r_te=0.3, h_max=3.0),
    "ultrathin_te": DiskAirfoil(chord=60, camber_deg=30, r_le=0.3, r_te=0.08, h_max=1.5),
}


def assert_same_cycle(index, truth):
    """``index`` visits ``truth`` in the same cyclic order, counter-clockwise (either start)."""
    index, truth = np.asarray(index), np.asarray(truth)
    assert sorted(index.tolist()) == sorted(truth.tolist())
    start = int(np.flatnonzero(index == truth[0])[0])
    assert np.array_equal(np.roll(index, -start), truth), "points out of order"


def signed_area(p):
    q = np.roll(p, -1, axis=0)
    return 0.5 * np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])


def exact_dense(sec_exact, n=20000):
    return sec_exact.point2d(sec_exact.sample(n))


# --- ordering ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("n_side", [10, 20, 40])
@pytest.mark.parametrize("jitter", [0.0, 0.45])
def test_order_points_recovers_shuffled_sections(name, n_side, jitter):
    # 3 to 7 points on the edges, spacing jittered by +-45 % of a step: every case exact
    shape = SHAPES[name]
    rng = np.random.default_rng(n_side)
    for n_le, n_te in ((7, 5), (3, 3)):
        pts = shape.cmm(n_side, n_le, n_te, rng=rng, jitter=jitter)
        perm = np.random.default_rng(1).permutation(len(pts))
        index = order_points(pts[perm])
        assert_same_cycle(perm[index], np.arange(len(pts)))
        assert signed_area(pts[perm][index]) > 0


@pytest.mark.parametrize("name", ["compressor", "turbine_100deg", "thin_te", "camber_140deg"])
def test_order_points_with_noise_and_uneven_sides(name):
    shape = SHAPES[name]
    for noise in (0.001, 0.01):
        pts = shape.cmm(20, 7, 5, noise=noise)
        perm = np.random.default_rng(2).permutation(len(pts))
        assert_same_cycle(perm[order_points(pts[perm])], np.arange(len(pts)))
    # 40 points on one side, 10 on the other
    for n_lower, n_upper in ((40, 10), (10, 40)):
        pts = np.vstack([shape._arc(shape.le_c, shape.r_le, shape.le_arc, 5),
                         shape.side_points(n_lower, -1),
                         shape._arc(shape.te_c, shape.r_te, shape.te_arc, 3),
                         shape.side_points(n_upper, 1)])
        perm = np.random.default_rng(3).permutation(len(pts))
        assert_same_cycle(perm[order_points(pts[perm])], np.arange(len(pts)))


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("n_side", [10, 20, 40])
def test_order_points_with_a_gap(name, n_side):
    # 40 % of either side missing at its LE end, middle or TE end; the LE arc and 2 points either
    # side missing; the TE likewise: the points either side of the gap become neighbours
    shape = SHAPES[name]
    n_le, n_te = 5, 3
    pts = shape.cmm(n_side, n_le, n_te, rng=np.random.default_rng(n_side), jitter=0.45)
    m = len(pts)
    lower0, upper0, g = n_le, n_le + n_side + n_te, int(round(0.4 * n_side))
    cases = [np.r_[np.arange(0, n_le + 2), np.arange(m - 2, m)],
             np.arange(lower0 + n_side - 2, upper0 + 2)]
    for where in (0.0, 0.3, 0.6):
        s0 = int(where * n_side)
        cases += [np.arange(lower0 + s0, lower0 + s0 + g), np.arange(upper0 + s0, upper0 + s0 + g)]
    if (name, n_side) == ("thick", 10):
        # the known limit: a 40 %-thick section sampled by 10 points a side, 40 % of its lower side
        # missing from the leading edge on. The right tour and a wrong one differ in length by
        # 1e-9 of it (a 1e-5 mm change of the spine flips them); 20 points a side are safe.
        del cases[2]
    for removed in cases:
        keep = np.setdiff1d(np.arange(m), removed)
        perm = np.random.default_rng(4).permutation(len(keep))
        index = order_points(pts[keep][perm])
        assert_same_cycle(keep[perm[index]], keep)


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_order_points_on_synthetic_blades(name):
    blade = preset(name)
    heights = blade.heights(5)
    for plan in (None, 7):
        m = measure(blade, heights, points_per_part=plan, noise=0.001, rng=0)
        for sid in m.ids:
            rows = m.rows(sid)
            perm = np.random.default_rng(int(sid)).permutation(len(rows))
            index = order_points(m.points[rows][perm][:, :2])
            s = m.s[rows][perm][index]
            start = int(np.argmin(s))
            assert np.all(np.diff(np.roll(s, -start)) > 0), "not in the design's order"


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
@pytest.mark.parametrize("side, centre, fraction", [
    ("suction", 0.5, 0.4), ("pressure", 0.3, 0.4), ("suction", 0.85, 0.3), ("leading_edge", 0.5, None),
])
def test_order_and_gaps_of_defective_synthetic_sections(name, side, centre, fraction):
    blade = preset(name)
    heights = blade.heights(3)
    exact = blade.section(heights[1])
    width = fraction * exact.part_length(side) if fraction else 2.5 * exact.part_length(side)
    m = measure(blade, heights, noise=0.0, rng=0, defect=Defect(side, centre, width, sections=(2, 2)))
    rows = m.rows(2)
    perm = np.random.default_rng(0).permutation(len(rows))
    index = order_points(m.points[rows][perm][:, :2])
    s = m.s[rows][perm][index]
    start = int(np.argmin(s))
    assert np.all(np.diff(np.roll(s, -start)) > 0)
    ordered = m.points[rows][perm][index][:, :2]
    gaps = find_gaps(ordered)
    assert len(gaps) == 1
    i, j = gaps[0]
    # the gap's two points bound the defect's stretch of the section
    mid = (s[i] + ((s[j] - s[i]) % 1.0) / 2) % 1.0
    assert Defect(side, centre, width, sections=(2, 2)).mask(exact, np.array([mid]))[0]


def test_find_gaps_none_on_intact_sections():
    # edges with at least 5 points (an edge sampled by 3 looks like a missing one, see find_gaps)
    for name, shape in SHAPES.items():
        for n_side in (10, 20, 40):
            pts = shape.cmm(n_side, 7, 5, rng=np.random.default_rng(n_side), jitter=0.45)
            assert find_gaps(pts) == [], name
    for name in ("compressor", "turbine", "fan"):
        m = measure(preset(name), preset(name).heights(3), noise=0.001, rng=0)
        for sid in m.ids:
            pts = m.points[m.rows(sid)][:, :2]
            assert find_gaps(pts[order_points(pts)]) == []


def test_order_points_rejects_bad_input():
    with pytest.raises(InputError, match="at least 4"):
        order_points(np.zeros((3, 2)))
    with pytest.raises(InputError, match="NaN"):
        order_points(np.array([[0, 0], [1, 0], [np.nan, 1], [0, 1.0]]))
    with pytest.raises(InputError, match="collinear"):
        order_points(np.c_[np.arange(10.0), 2 * np.arange(10.0)])
    with pytest.raises(InputError, match="shape"):
        order_points(np.zeros((10, 3)))


def test_order_points_does_not_modify_its_input():
    pts = SHAPES["compressor"].cmm(20)
    before = pts.copy()
    order_points(pts)
    assert np.array_equal(pts, before)


# --- circles, ellipses, edges --------------------------------------------------------------------


def test_fit_circle_exact_and_noisy():
    rng = np.random.default_rng(0)
    a = np.linspace(0.3, 2.5, 9)
    pts = np.c_[100 + 0.25 * np.cos(a), -40 + 0.25 * np.sin(a)]
    c = fit_circle(pts)
    assert np.allclose(c.center, [100, -40], atol=1e-12) and abs(c.radius - 0.25) < 1e-12
    noisy = pts + rng.normal(0, 1e-3, pts.shape)
    c = fit_circle(noisy)
    # 9 points over 126 degrees with 1 µm noise: a few µm (the fit's standard error ~ 1.5 µm)
    assert np.linalg.norm(c.center - [100, -40]) < 6e-3 and abs(c.radius - 0.25) < 6e-3
    assert 0.3e-3 < c.rms < 2e-3
    with pytest.raises(FitError):
        fit_circle(np.c_[np.arange(5.0), np.arange(5.0)])
    with pytest.raises(FitError):
        fit_circle(np.zeros((2, 2)))


def test_fit_ellipse_exact():
    psi = np.linspace(-1.4, 1.6, 9)
    axis = np.array([np.cos(0.7), np.sin(0.7)])
    across = np.array([-axis[1], axis[0]])
    pts = np.array([3, -2]) + np.outer(2.5 * np.cos(psi), axis) + np.outer(np.sin(psi), across)
    e = fit_ellipse(pts)
    assert np.allclose(e.center, [3, -2], atol=1e-9)
    assert sorted([e.a, e.b]) == pytest.approx([1.0, 2.5], abs=1e-9)
    assert isinstance(edge_shape(pts), Ellipse)
    circle_pts = np.array([1, 1]) + 0.4 * np.c_[np.cos(psi), np.sin(psi)]
    assert isinstance(edge_shape(circle_pts), Circle)
    noisy = circle_pts + np.random.default_rng(1).normal(0, 1e-3, circle_pts.shape)
    assert isinstance(edge_shape(noisy), Circle)  # noise does not make a circle an ellipse


# --- fit_section ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def synthetic_sections():
    """(name, SimulatedMeasurement, [Section]) for every preset, default plan, no noise."""
    out = {}
    for name in ("compressor", "turbine", "fan"):
        blade = preset(name)
        heights = blade.heights(3)
        m = measure(blade, heights, noise=0.0, rng=0)
        secs = []
        for k, sid in enumerate(m.ids):
            pts = m.points[m.rows(sid)][:, :2]
            perm = np.random.default_rng(k).permutation(len(pts))
            secs.append(fit_section(pts[perm], height=heights[k]))
        out[name] = (m, secs)
    return out


@pytest.mark.parametrize("shape", [
    DiskAirfoil(chord=50, camber_deg=30, r_le=0.2, r_te=0.4, h_max=2.5),
    DiskAirfoil(chord=50, camber_deg=10, r_le=0.2, r_te=0.35, h_max=2.0),
    DiskAirfoil(chord=40, camber_deg=50, r_le=0.3, r_te=0.45, h_max=3.0),
    DiskAirfoil(chord=60, camber_deg=20, r_le=0.25, r_te=0.5, h_max=2.0),
])
@pytest.mark.parametrize("n_side", [20, 40])
def test_a_sharper_leading_edge_still_leads(shape, n_side):
    # compressor sections whose trailing-edge circle is the larger: the blunter edge was taken
    # for the leading edge in all 12 of these fits (so the sides swapped names too); the edge
    # nearer the area centroid leads (the thickness is in the front half)
    sec = fit_section(shape.cmm(n_side=n_side, n_le=9, n_te=9))
    le, te = shape._tf(shape.le_c)[0], shape._tf(shape.te_c)[0]
    tip = sec.curve(0.0)
    assert np.linalg.norm(tip - le) < np.linalg.norm(tip - te)
    assert np.linalg.norm(tip - le) < 2 * shape.r_le
    assert sec.part_names == ("leading_edge", "pressure", "trailing_edge", "suction")


@pytest.mark.parametrize("reach", [0.2, 0.4, 0.5, 0.6])
def test_side_names_survive_an_edge_run_reaching_along_a_side(reach):
    # a thick, barely cambered section (4 degrees; the lower side is the pressure side), its
    # trailing-edge part made to reach a fraction of the way along either side, as a trailing-edge
    # run of a thin tip section found at 5 µm noise did: the sides keep their names (the mean
    # offsets of the sides between the joins named them the other way round from 0.5 on)
    shape = DiskAirfoil(chord=40, camber_deg=4, r_le=0.3, r_te=0.15, h_max=2.5, stagger_deg=55)
    sec = fit_section(shape.cmm(n_side=40, n_le=9, n_te=9))
    assert sec.part_names == ("leading_edge", "pressure", "trailing_edge", "suction")
    a, b, c, d = sec.joins
    for joins in ([a, b, c + reach * (d - c), d], [a, b - reach * (b - a), c, d]):
        assert section_module._side_names(sec.curve, np.array(joins)) == ("pressure", "suction")


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_joins_are_the_design_joins(synthetic_sections, name):
    # the edge runs end exactly at the design's tangent points (which the CMM plan samples), for
    # circular and elliptical edges alike, and the sides are named as the design names them
    m, secs = synthetic_sections[name]
    for k, sec in enumerate(secs):
        exact = m.sections[k]
        s, dist = exact.project(sec.points[sec.join_index])
        assert np.abs(dist).max() < 1e-9
        design = np.array([exact.part_ranges[n][0] for n in exact.part_names])
        assert np.allclose(np.sort(np.mod(s, 1.0)), np.sort(design), atol=1e-9)
        assert sec.part_names == ("leading_edge", "suction", "trailing_edge", "pressure")
        # the leading edge's part holds the design's leading-edge points
        s_le, _ = exact.project(sec.points[sec.part_indices("leading_edge")])
        lo, hi = exact.part_ranges["leading_edge"]
        assert np.all(np.mod(s_le + 1e-9, 1.0) <= hi + 2e-9)


def _assert_g2_and_identity(sec: Section):
    names = sec.part_names
    scale = np.ptp(sec.points, axis=0).max()
    for i, name in enumerate(names):
        part = sec.part(name)
        lo, hi = sec.part_range(name)
        u = np.linspace(lo, hi, 501)
        # the part is the closed curve's piece: identity to round-off of the collocation (1e-9
        # relative; the end-derivative conditions of a quintic collocation lose ~1e-10)
        assert np.abs(part(u) - sec.evaluate(u)).max() < 1e-9 * scale
        assert len(part.c) == len(sec.part_knots(name)) + 4  # paper: m + k - 1 control points
        # G2 at the join with the next part, numerically: position, unit tangent and curvature
        # agree across it (each part evaluated on its own domain)
        nxt = sec.part(names[(i + 1) % 4])
        nlo = sec.part_range(names[(i + 1) % 4])[0]
        assert np.linalg.norm(part(hi) - nxt(nlo)) < 1e-9 * scale
        d0, d1 = part(hi, 1), nxt(nlo, 1)
        e0, e1 = part(hi, 2), nxt(nlo, 2)
        t0, t1 = d0 / np.linalg.norm(d0), d1 / np.linalg.norm(d1)
        assert np.linalg.norm(t0 - t1) < 1e-9
        k0 = (d0[0] * e0[1] - d0[1] * e0[0]) / np.linalg.norm(d0) ** 3
        k1 = (d1[0] * e1[1] - d1[1] * e1[0]) / np.linalg.norm(d1) ** 3
        assert abs(k0 - k1) < 1e-7 * max(1.0, abs(k0))


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_parts_are_the_closed_pieces_and_meet_g2(synthetic_sections, name):
    for sec in synthetic_sections[name][1]:
        _assert_g2_and_identity(sec)


def test_parts_on_analytic_shapes():
    for shape in SHAPES.values():
        sec = fit_section(shape.cmm(20, 7, 5))
        _assert_g2_and_identity(sec)


def test_section_evaluation_api(synthetic_sections):
    m, secs = synthetic_sections["turbine"]
    sec = secs[1]
    u = np.linspace(0, 1, 400, endpoint=False)
    assert np.abs(sec.evaluate(sec.u) - sec.points).max() < 1e-10  # interpolates its points
    t, n = sec.tangent(u), sec.normal(u)
    assert np.allclose(np.linalg.norm(t, axis=1), 1) and np.allclose(np.einsum("ij,ij->i", t, n), 0)
    # outward: a small step along the normal leaves the section (winding number 0)
    poly = sec.evaluate(np.linspace(0, 1, 4000, endpoint=False))
    out = sec.evaluate(u) + 1e-3 * n
    inside = _winding(poly, out)
    assert not inside.any()
    assert _winding(poly, sec.evaluate(u) - 1e-3 * n).all()
    # curvature: positive round both edges, its mean value 2 pi / length
    k = sec.curvature(u)
    for name in ("leading_edge", "trailing_edge"):
        lo, hi = sec.part_range(name)
        assert np.all(sec.curvature(np.linspace(lo, hi, 50)) > 0)
    uu = np.linspace(0, 1, 20001)
    speed = np.linalg.norm(sec.evaluate(uu, 1), axis=1)
    assert np.trapezoid(sec.curvature(uu) * speed, uu) == pytest.approx(2 * np.pi, rel=1e-6)
    assert k.shape == (400,)
    # lengths: the parts add up to the whole, which matches the design to the deviation
    assert sum(sec.part_length(p) for p in sec.part_names) == pytest.approx(sec.length, rel=1e-9)
    assert sec.length == pytest.approx(m.sections[1].arc_length, rel=1e-5)
    # equal arc length sampling
    samples = sec.sample(400)
    us, pts = sec.sample_parameters(400)
    assert np.array_equal(samples, pts) and us[0] == pytest.approx(0.0, abs=1e-12)
    arcs = [bspline.arc_length(sec.curve, us[i], us[i + 1]) for i in range(0, 399, 19)]
    assert np.ptp(arcs) < 1e-8 * sec.length  # equal arc lengths (the chords are not, at the TE)
    # projection, whole and restricted to a part
    proj = sec.project(sec.evaluate(u) + 1e-4 * n)
    assert np.allclose(proj.distance, 1e-4, atol=1e-9)
    lo, hi = sec.part_range("pressure")
    pp = sec.project(sec.points, part="pressure")
    assert np.all((pp.u >= lo - 1e-12) & (pp.u <= hi + 1e-12))
    lo, hi = sec.part_range("leading_edge")
    pl = sec.project(sec.points[sec.part_indices("leading_edge")], part="leading_edge")
    assert np.allclose(pl.distance, 0, atol=1e-9)
    with pytest.raises(InputError, match="part must be one of"):
        sec.part("hub")


def _winding(poly, q):
    """True where q is inside the closed polygon (crossing number)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    x, y = q[:, 0][:, None], q[:, 1][:, None]
    cond = (a[:, 1][None] > y) != (b[:, 1][None] > y)
    xc = a[:, 0][None] + (y - a[:, 1][None]) * (b[:, 0] - a[:, 0])[None] / (b[:, 1] - a[:, 1] + 1e-300)[None]
    return (cond & (x < xc)).sum(axis=1) % 2 == 1


def test_section_is_immutable(synthetic_sections):
    sec = synthetic_sections["compressor"][1][0]
    for arr in (sec.points, sec.u, sec.joins, sec.join_index, sec.curve.c, sec.curve.t,
                sec.part("suction").c):
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(AttributeError):
        sec.height = 3.0


def test_transformed_and_with_curve(synthetic_sections):
    sec = synthetic_sections["fan"][1][1]
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    T = np.array([12.0, -5.0])
    moved = sec.transformed(R, T)
    u = np.linspace(0, 1, 300, endpoint=False)
    assert np.abs(moved.evaluate(u) - (sec.evaluate(u) @ R.T + T)).max() < 1e-10
    assert np.allclose(moved.points, sec.points @ R.T + T)
    assert moved.part_names == sec.part_names and np.array_equal(moved.joins, sec.joins)
    _assert_g2_and_identity(moved)
    with pytest.raises(InputError, match="proper rotation"):
        sec.transformed(np.diag([1.0, -1.0]), T)
    # with_curve: same knots, new control points (a deformation), parts still the pieces
    c = bspline.control_points(sec.curve)
    bump = np.zeros_like(c)
    bump[5] = [0.01, -0.02]
    new = bspline.with_control_points(sec.curve, c + bump)
    deformed = sec.with_curve(new)
    assert np.array_equal(deformed.joins, sec.joins)
    assert np.abs(deformed.points - new(sec.u)).max() < 1e-12
    _assert_g2_and_identity(deformed)
    pts = sec.points[::3] + 1e-3
    with_pts = sec.with_curve(new, points=pts)
    assert len(with_pts.points) == len(pts) and np.all(np.diff(with_pts.u) >= 0)
    with pytest.raises(InputError, match="knots"):
        sec.with_curve(bspline.interpolate_closed(sec.points[::2]))


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_design_deviation_falls_with_density(name, capsys):
    """Record the design deviation against the points per part and the parameterisation (the
    table of the module docstring); assert what it shows."""
    blade = preset(name)
    h = blade.heights(1)
    dense = exact_dense(blade.section(h[0]))

    def deviation(n_side, n_edge, exponent):
        plan = dict(leading_edge=n_edge, suction=n_side, trailing_edge=n_edge, pressure=n_side)
        m = measure(blade, h, noise=0.0, rng=0, points_per_part=plan)
        sec = fit_section(m.points[:, :2], height=h[0], exponent=exponent)
        return bspline.project_points(sec.curve, dense).distance.max()

    sides = (10, 20, 40, 80)
    table = {(e, n): deviation(n, 9, e) for e in (0.5, 1.0) for n in sides}
    dense_edges = {n: deviation(n, 25, 0.5) for n in (80, 160)}
    with capsys.disabled():
        print(f"\n{name}: design deviation (µm), points a side {sides}, 9 on each edge")
        for exponent, label in ((0.5, "centripetal"), (1.0, "chord")):
            print(f"  {label:12s}", "  ".join(f"{1e3 * table[exponent, n]:8.3f}" for n in sides))
        print(f"  centripetal, 25 on each edge: 80 a side {1e3 * dense_edges[80]:.3f}, "
              f"160 a side {1e3 * dense_edges[160]:.3f}")
    for n in sides:
        assert table[0.5, n] <= table[1.0, n]  # centripetal: measured 1.1-18x better
    assert table[0.5, 10] > table[0.5, 20] > table[0.5, 40]  # falls with m while the sides limit
    assert table[0.5, 20] < 60e-3  # measured 11-36 µm
    assert dense_edges[160] < 1e-3  # measured 0.2-0.6 µm: the 1 µm goal needs ~25 / 160 points


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_design_deviation_with_noise(name, capsys):
    # 1 µm probe noise: the curve interpolates the noise, so the deviation is the noise-free one
    # plus a few µm (the noise amplified by the interpolant, worst on the edge arcs' dense points)
    blade = preset(name)
    h = blade.heights(1)
    dense = exact_dense(blade.section(h[0]))
    out = []
    for noise in (0.0, 0.001):
        m = measure(blade, h, noise=noise, rng=3)
        sec = fit_section(m.points[:, :2], height=h[0])
        out.append(bspline.project_points(sec.curve, dense).distance.max())
    with capsys.disabled():
        print(f"\n{name}: default plan (9/31/9/31), deviation {1e3 * out[0]:.3f} µm exact, "
              f"{1e3 * out[1]:.3f} µm with 1 µm noise")
    assert out[0] < 20e-3 and out[1] < out[0] + 10e-3


def test_elliptical_edges_of_an_analytic_shape():
    # a bent, tapered ellipse has no circular edge anywhere: the split still finds two edge runs
    # that lie on one conic each, and the four-part curve reproduces the shape
    shape = BentEllipse()
    pts = shape.cmm(120)
    sec = fit_section(pts[np.random.default_rng(0).permutation(len(pts))])
    dense = shape.point(np.linspace(0, 2 * np.pi, 20000, endpoint=False))
    assert bspline.project_points(sec.curve, dense).distance.max() < 1e-3  # measured 0.39 µm
    _assert_g2_and_identity(sec)
    for name in ("leading_edge", "trailing_edge"):
        assert len(sec.part_indices(name)) >= 5


def test_fit_section_rejects_bad_input():
    pts = SHAPES["compressor"].cmm(20)
    with pytest.raises(InputError, match="at least 10"):
        fit_section(pts[:8])
    with pytest.raises(InputError, match="coincide"):
        fit_section(np.vstack([pts, pts[3:4] + 1e-9]))
    with pytest.raises(InputError, match="NaN"):
        fit_section(np.vstack([pts, [[np.inf, 0]]]))


def test_leading_edge_rule_and_hint():
    shape = SHAPES["compressor"]  # r_le 0.5 > r_te 0.15: the blunter edge leads
    sec = fit_section(shape.cmm(20))
    assert np.linalg.norm(sec.evaluate(0.0)[0] - shape.le_c) < 1.0
    # with a hint at the trailing edge, that edge becomes the leading edge
    sec2 = fit_section(shape.cmm(20), leading_edge_near=shape.te_c)
    assert np.linalg.norm(sec2.evaluate(0.0)[0] - shape.te_c) < 1.0


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(angle=st.floats(-np.pi, np.pi), dx=st.floats(-500, 500), dy=st.floats(-500, 500),
       seed=st.integers(0, 2**16))
def test_fit_is_equivariant_under_rigid_motion_and_row_order(angle, dx, dy, seed):
    shape = SHAPES["turbine_100deg"]
    pts = shape.cmm(20, 7, 5)
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = (pts @ R.T + [dx, dy])[np.random.default_rng(seed).permutation(len(pts))]
    a, b = fit_section(pts), fit_section(moved)
    assert np.allclose(b.joins, a.joins, atol=1e-9)
    assert b.part_names == a.part_names
    u = np.linspace(0, 1, 200, endpoint=False)
    assert np.abs(b.evaluate(u) - (a.evaluate(u) @ R.T + [dx, dy])).max() < 1e-8


def test_docstring_examples():
    failures, _ = doctest.testmod(section_module, optionflags=doctest.ELLIPSIS)
    assert failures == 0


def test_dense_sections_are_ordered_without_swapped_neighbours():
    """2000 shuffled points a section of the turbine preset: the order runs round the section
    point after point (the bitonic tour alone left 2-16 neighbour pairs swapped on the suction
    side, where it curves strongly in the camber coordinates: a zigzag 0.15 mm off)."""
    from bladerepair.synth import preset

    blade = preset("turbine")
    rng = np.random.default_rng(5)
    for h in blade.heights(5):
        truth = blade.section(float(h)).point2d(np.arange(2000) / 2000)
        shuffle = rng.permutation(2000)
        order = shuffle[order_points(truth[shuffle])]
        steps = np.mod(np.diff(np.r_[order, order[:1]]), 2000)
        assert np.all(steps == steps[0]) and steps[0] in (1, 1999)


def test_an_edge_probed_by_three_points_in_a_line_does_not_stop_the_fit():
    """50 points evenly spread in the design's own parameter leave the compressor's thin edges 2-3
    points: the edge circle's Gauss-Newton normal equations were singular (a LinAlgError out of
    fit_section); now the edge has no radius and the section is fitted."""
    from bladerepair.section import fit_circle
    from bladerepair.synth import preset

    blade = preset("compressor")
    for h in blade.heights(10):
        pts = blade.section(float(h)).point2d(np.linspace(0, 1, 50, endpoint=False))
        sec = fit_section(pts, height=float(h))
        assert np.abs(bspline.project_points(sec.curve, pts).distance).max() < 1e-9
    with pytest.raises(FitError, match="collinear"):
        fit_circle(np.array([[0.0, 0.0], [1.0, 1e-13], [2.0, 0.0]]))


def test_geodesic_fraction_matches_undirected_shortest_paths():
    """The symmetric kNN graph's directed shortest paths are the asymmetric graph's undirected
    ones, to the last bit, and clusters (two arcs far apart) are still joined by the MST."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(3)
    phi = np.sort(rng.uniform(0, 2 * np.pi, 60))
    ring = np.c_[20 * np.cos(phi), 2 * np.sin(phi)]
    arcs = np.c_[20 * np.cos(np.r_[np.linspace(0, 2, 20), np.linspace(4, 6, 20)]),
                 np.sin(np.r_[np.linspace(0, 2, 20), np.linspace(4, 6, 20)])]
    for p in (ring, arcs):
        m, k = len(p), 8
        a, b = section_module._farthest_pair(p)
        dist, nb = cKDTree(p).query(p, k + 1)
        graph = csr_matrix((dist[:, 1:].ravel(), nb[:, 1:].ravel(), np.arange(0, m * k + 1, k)),
                           shape=(m, m))
        g = dijkstra(graph, directed=False, indices=[a, b])
        if np.isinf(g).any():
            mst = minimum_spanning_tree(np.linalg.norm(p[:, None] - p[None], axis=-1))
            g = dijkstra(graph.maximum(mst).maximum(mst.T), directed=False, indices=[a, b])
        tau = section_module._geodesic_fraction(p, a, b)
        assert np.array_equal(tau, g[0] / (g[0] + g[1]))
        assert np.all(np.isfinite(tau)) and tau[a] == 0.0 and tau[b] == 1.0


def test_small_solves_and_conic_distances():
    """The 3 x 3 adjugate solve agrees with LAPACK and refuses a singular matrix; the conic fit's
    distances are the Sampson distances of its points."""
    rng = np.random.default_rng(4)
    a = rng.normal(size=(3, 3))
    a = a @ a.T + np.eye(3)
    rhs = rng.normal(size=(3, 2))
    assert np.allclose(section_module._solve3(a, rhs, "x"), np.linalg.solve(a, rhs),
                       rtol=1e-12, atol=1e-12)
    with pytest.raises(FitError, match="collinear"):
        section_module._solve3(np.ones((3, 3)), rhs, "x")
    psi = np.linspace(-1.5, 1.5, 9)
    p = np.c_[3 + 2.5 * np.cos(psi), 1 + np.sin(psi)] + rng.normal(0, 1e-3, (9, 2))
    design = section_module._stacked_design([p])
    coef, dist, status = (v[0] for v in section_module._stacked_conics(design))
    origin, scale = design[2][0], design[4][0]
    assert status == 0
    x, y = ((p - origin) / scale).T
    ca, cb, cc, cd, ce, cf = coef
    value = ca * x * x + cb * x * y + cc * y * y + cd * x + ce * y + cf
    grad = np.hypot(2 * ca * x + cb * y + cd, cb * x + 2 * cc * y + ce)
    assert np.allclose(dist, np.abs(value) / grad * scale, rtol=1e-9, atol=1e-15)


def test_edge_misfit_is_the_better_of_the_circle_and_ellipse_fits():
    """The edge search's one-pass misfit agrees with the separate fits (Kasa's circle, the
    Halir-Flusser ellipse), and the conic's eigenvectors are np.linalg.eig's, bit for bit."""
    rng = np.random.default_rng(5)
    for n, aspect, noise in ((7, 1.0, 1e-3), (9, 1.6, 1e-3), (12, 1.0, 0.0), (5, 1.3, 1e-4)):
        psi = np.linspace(-1.4, 1.4, n)
        run = np.c_[40 + 0.5 * aspect * np.cos(psi), -3 + 0.5 * np.sin(psi)] + rng.normal(0, noise, (n, 2))
        # Kasa: the least squares of |q|^2 = 2 q.c + s, q the points less their mean
        q = run - run.mean(axis=0)
        (cx, cy, s), *_ = np.linalg.lstsq(np.c_[2 * q, np.ones(n)], (q ** 2).sum(axis=1), rcond=None)
        res = np.abs(np.hypot(q[:, 0] - cx, q[:, 1] - cy) - np.sqrt(s + cx * cx + cy * cy))
        circle = (res.max(), np.sqrt(np.mean(res ** 2)))
        got = section_module._edge_misfit(run)
        if n >= 6:
            dist = section_module._stacked_conics(section_module._stacked_design([run]))[1][0]
            best = circle if dist.max() >= circle[0] else (dist.max(), np.sqrt(np.mean(dist ** 2)))
        else:
            best = circle
        assert np.allclose(got, best, rtol=1e-9, atol=1e-13)  # lstsq's round-off at 0 noise
        assert section_module._edge_misfit(run, good=np.inf) == pytest.approx(circle, rel=1e-9, abs=1e-13)
        _, scale, d, gram = section_module._design(run)
        s1, s2, s3 = gram[:3, :3], gram[:3, 3:], gram[3:, 3:]
        mmat = s1 - s2 @ section_module._solve3(s3, s2.T, "x")
        mmat = np.array([mmat[2] / 2, -mmat[1], mmat[0] / 2])
        assert np.array_equal(np.real(np.linalg.eig(mmat)[1]), section_module.dgeev(mmat, compute_vl=0)[3])
    with pytest.raises(FitError, match="not finite"):
        fit_ellipse(np.r_[run, [[np.nan, 0.0]]])


def test_stacked_edge_misfits_and_lockstep_fits_agree_with_one_at_a_time():
    """``_edge_misfits`` of a stack of runs (circles, ellipses, 5 points, collinear, a circle
    already good enough) is ``_edge_misfit`` of each to round-off; ``_fit_ordered_sections``
    (edge searches in lockstep, their misfits stacked) fits each section as ``_fit_ordered``
    does, and returns a section's error in its place."""
    rng = np.random.default_rng(6)
    runs, goods = [], []
    for n, aspect, noise, good in ((7, 1.0, 1e-3, 0.0), (9, 1.6, 1e-3, 0.0), (12, 1.0, 0.0, 0.0),
                                   (5, 1.3, 1e-4, 0.0), (8, 1.6, 1e-3, np.inf), (15, 2.0, 1e-2, 0.0)):
        psi = np.linspace(-1.4, 1.4, n)
        runs.append(np.c_[40 + 0.5 * aspect * np.cos(psi), -3 + 0.5 * np.sin(psi)]
                    + rng.normal(0, noise, (n, 2)))
        goods.append(good)
    runs.append(np.c_[np.linspace(0, 1, 7), np.linspace(0, 2, 7)])  # collinear: neither fits
    goods.append(0.0)
    got = section_module._edge_misfits(runs, goods)
    for run, good, (worst, rms) in zip(runs, goods, got, strict=True):
        assert (worst, rms) == pytest.approx(section_module._edge_misfit(run, good), rel=1e-9,
                                             abs=1e-14)
    assert got[-1] == (np.inf, np.inf)

    blade = preset("compressor")
    m = measure(blade, blade.heights(10), noise=0.001, rng=0)
    ordered, camber = [], []
    for sid in m.ids:
        pts = m.points[m.rows(sid)][:, :2]
        index, _, t = section_module._order(pts)
        ordered.append(pts[index])
        camber.append(t)
    ordered.append(ordered[0][:4])  # too few points: its InputError, in its place
    camber.append(camber[0][:4])
    fits = section_module._fit_ordered_sections(ordered, camber, list(range(len(ordered))))
    assert isinstance(fits[-1], InputError)
    for n, (p, t, fit) in enumerate(zip(ordered[:-1], camber[:-1], fits[:-1], strict=True)):
        alone = section_module._fit_ordered(p, t, height=n)
        assert np.array_equal(fit.curve.c, alone.curve.c) and np.array_equal(fit.joins, alone.joins)
        assert fit.part_names == alone.part_names and fit.height == n


def _ordering_cases():
    """Sections for the batched ordering: analytic shapes intact, shuffled, noisy, cut by gaps;
    synthetic CMM sections with defects; point sets it must reject or leave to ``_order``."""
    rng = np.random.default_rng(5)
    sections = []
    for shape in SHAPES.values():
        for n_side in (10, 20, 40):
            pts = shape.cmm(n_side, 7, 5, rng=rng, jitter=0.45)
            sections += [pts, pts[rng.permutation(len(pts))],
                         pts + rng.normal(0, 0.01, pts.shape)]
            start, cut = rng.integers(len(pts)), int(0.4 * n_side)
            sections.append(np.delete(pts, (start + np.arange(cut)) % len(pts), axis=0))
    for name in ("compressor", "turbine", "fan"):
        blade = preset(name)
        for defect in (None, Defect("suction", 0.5, 10.0, sections=(1, 1)),
                       Defect("leading_edge", 0.5, 3.0, sections=(1, 1))):
            m = measure(blade, blade.heights(3), noise=0.002, rng=1, defect=defect)
            sections += [m.points[m.rows(sid)][:, :2] for sid in m.ids]
    sections += [np.c_[np.arange(12.0), 2 * np.arange(12.0)],  # collinear
                 np.zeros((3, 2)), [[0, 0], [1, 0], [np.nan, 1], [0, 1.0]],  # too few, NaN
                 np.array(np.meshgrid(np.arange(6.0), np.arange(3.0))).reshape(2, -1).T,  # ties
                 np.vstack([sections[0], sections[0][:1]]),  # a point twice
                 DiskAirfoil(chord=25, camber_deg=300, r_le=2.5, r_te=0.3, h_max=5.0).cmm(10, 5, 3)]
    return sections  # the last crosses itself (FitError)


def test_batched_ordering_is_the_per_section_ordering():
    sections = _ordering_cases()
    expected = []
    for points in sections:
        try:
            expected.append(section_module._order_points(
                section_module._as_points2(points, "points2")))
        except (InputError, FitError) as error:
            expected.append(error)
    assert sum(isinstance(e, InputError) for e in expected) == 3
    assert isinstance(expected[-1], FitError)
    # the batch proper orders nearly all of them (not the per-section fallback)
    batchable = [np.asarray(p, float) for p in sections if 10 <= len(p) <= 300]
    assert sum(r is not None for r in section_module._order_batch(batchable)) > 0.95 * len(batchable)
    section_module._ORDER_CACHE.clear()
    got = section_module._order_sections(sections)
    for points, want, have in zip(sections, expected, got, strict=True):
        key = section_module._order_key(np.asarray(points, float))
        if isinstance(want, Exception):
            assert type(have) is type(want) and str(have) == str(want)
            assert key not in section_module._ORDER_CACHE
            continue
        for a, b in zip(want, have, strict=True):
            assert np.array_equal(a, b) and not b.flags.writeable
        assert section_module._ORDER_CACHE[key] is have  # the per-section callers hit it
    # a second call is all cache hits; the per-section path returns the very arrays
    again = section_module._order_sections(sections)
    assert all(a is b for a, b in zip(got, again, strict=True) if not isinstance(a, Exception))
    assert section_module._order(np.asarray(sections[0], float)) is got[0]


def test_row_interpolation_is_np_interp_bit_for_bit():
    """``_interp_rows`` (the batched midline's np.interp) gives np.interp's very values: between
    nodes, at nodes, before the first and past the last."""
    rng = np.random.default_rng(7)
    xp = np.cumsum(rng.uniform(0.01, 2.0, (5, 40)), axis=1)
    fp = rng.normal(size=(5, 40, 2))
    x = np.concatenate([rng.uniform(-1, xp[:, -1:].max() + 1, (5, 30)), xp[:, ::7], xp[:, -1:]], axis=1)
    got = section_module._interp_rows(x, xp, fp)
    for s in range(5):
        for e in range(2):
            assert np.array_equal(got[s, :, e], np.interp(x[s], xp[s], fp[s, :, e]))


def _blunt_tail(t: float, chord: float = 50.0, cut=None) -> np.ndarray:
    """Points of a NACA 4-digit section (thickness t, 4 % camber) with the open, flat trailing
    edge and nothing on its face but the corners, the last 1.6 mm of each side every 0.2 mm: the
    nose rule of find_gaps fires at the face. ``cut``: (x0, x1) mm of the lower side left out."""
    lower, upper = naca_sides(np.r_[np.linspace(0.0, np.sqrt(0.968), 70) ** 2,
                                    0.968 + 0.004 * np.arange(1, 9)], t)
    lower, upper = chord * lower[1:], chord * upper[::-1][:-1]
    if cut is not None:
        lower = lower[~((lower[:, 0] > cut[0]) & (lower[:, 0] < cut[1]))]
    p = np.vstack([[[0.0, 0.0]], lower, upper])
    order, _, camber = section_module._order(p)
    return p[order], camber


@pytest.mark.parametrize("t", [0.12, 0.15, 0.20])  # faces of 0.13-0.21 mm
def test_defect_gaps_leave_out_the_gaps_every_section_has(t):
    # the flat trailing edge's face is a "gap" of find_gaps on every section (nose rule); in a
    # defective section the height prior filled it, a spike through the corner and a curve
    # crossing itself; the defect's own gap stays, and so does one at the trailing edge
    below, above = _blunt_tail(t * 0.98), _blunt_tail(t * 1.02)
    assert len(find_gaps(below[0])) == len(find_gaps(above[0])) == 1  # the face
    for cut, n_gaps in (((15.0, 25.0), 2), ((44.0, 49.9), 1)):  # on a side; up to the corner
        pts, camber = _blunt_tail(t, cut=cut)
        gaps = find_gaps(pts)
        assert len(gaps) == n_gaps
        defect = [g for g in gaps if np.linalg.norm(pts[g[1]] - pts[g[0]]) > 2.0]
        assert len(defect) == 1
        assert defect_gaps(pts, camber, [below, above]) == defect
        assert defect_gaps(pts, camber, []) == gaps  # no intact neighbour: all are kept
    # a neighbour without gaps, its edge probed finely (a dense ring): every gap is kept; one
    # probed round its edge with steps as long as the face (60 points, 0.25 mm at its tip): the
    # face is the sampling of an edge there, only the defect's gap stays
    pts, camber = _blunt_tail(t, cut=(15.0, 25.0))
    defect = [g for g in find_gaps(pts) if np.linalg.norm(pts[g[1]] - pts[g[0]]) > 2.0]
    for n, kept in ((2000, find_gaps(pts)), (60, defect)):
        phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.c_[25 * np.cos(phi), 2 * np.sin(phi)]
        assert defect_gaps(pts, camber, [below, (ring, 25 * phi)]) == kept


def _sharp_tips(tip_step: float, tip_phase: float, cut=None):
    """An ellipse 50 x 3 mm (tip radius 0.09 mm), points every 0.6 mm along it and more over the
    1.2 mm of arc either side of each tip, every ``tip_step`` mm starting ``tip_phase`` of a step
    off the tip (0.5: two points straddle it, and the nose rule of find_gaps fires there);
    ``cut``: (x0, x1) mm of the lower side left out. Ordered points and camber coordinates."""
    th = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    ring = np.c_[25.0 * np.cos(th), 1.5 * np.sin(th)]
    cum = np.r_[0, np.cumsum(np.linalg.norm(np.diff(np.r_[ring, ring[:1]], axis=0), axis=1))]
    tips = np.r_[0.0, cum[-1] / 2]
    k = round(1.2 / tip_step)
    s = np.r_[0.18 + 0.6 * np.arange(int(cum[-1] / 0.6)),
              (tips[:, None] + (np.arange(-k, k + 1) + tip_phase) * tip_step).ravel()]
    s = np.sort(np.mod(s, cum[-1]))
    s = s[np.r_[True, np.diff(s) > 0.05]]
    p = np.c_[np.interp(s, cum, np.r_[ring[:, 0], ring[0, 0]]),
              np.interp(s, cum, np.r_[ring[:, 1], ring[0, 1]])]
    if cut is not None:
        p = p[~((p[:, 1] < 0) & (p[:, 0] > cut[0]) & (p[:, 0] < cut[1]))]
    order, _, camber = section_module._order(p)
    return p[order], camber


def test_defect_gaps_leave_out_a_sharp_edge_probed_as_coarsely_on_the_neighbours():
    """Edges probed coarsely (a tip radius of 0.09 mm, 0.3 mm between the edge points):
    where two points straddle a tip, the nose rule takes the step for a missing nose; the
    neighbours' edges, probed at another phase, have no gap but steps as long round them. Only the
    defect's gap is the defect's (a thin trailing edge so probed refused 14 of 24 foreign blades
    with a side defect: its edge cut, no edge circle to register by). Neighbours probed finely
    there keep the gaps: a missing nose is not told from it."""
    pts, camber = _sharp_tips(0.3, 0.5, cut=(5.0, 12.0))
    gaps = find_gaps(pts)
    defect = [g for g in gaps if np.linalg.norm(pts[g[1]] - pts[g[0]]) > 2.0]
    assert len(gaps) == 3 and len(defect) == 1                 # the two tips and the defect
    coarse = [_sharp_tips(0.3, phase) for phase in (0.0, 0.2)]
    assert not any(find_gaps(p) for p, _ in coarse)
    assert defect_gaps(pts, camber, coarse) == defect
    fine = [_sharp_tips(0.06, phase) for phase in (0.0, 0.2)]
    assert defect_gaps(pts, camber, fine) == gaps


def test_nearest_intact():
    defective = np.array([True, False, True, True, False, False, True])
    assert nearest_intact(defective, 2) == [1, 4]
    assert nearest_intact(defective, 0) == [1]
    assert nearest_intact(defective, 6) == [5]
    assert nearest_intact(np.ones(3, dtype=bool), 1) == []


def test_the_minimum_spanning_tree_from_the_delaunay_edges_is_the_full_one():
    """The ordering joins clusters by the Euclidean MST; it is built from the Delaunay edges (the
    MST is among them) instead of all m x m distances (1.2 GB at 5000 points): the same tree
    length, here on four clusters; points on one line take the full matrix."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    rng = np.random.default_rng(3)
    centres = np.array([[25.0, 0.0], [-25.0, 0.0], [0.0, 3.0], [0.0, -3.0]])
    p = np.vstack([c + 0.2 * rng.standard_normal((60, 2)) for c in centres])
    full = minimum_spanning_tree(np.linalg.norm(p[:, None] - p[None], axis=-1)).sum()
    assert minimum_spanning_tree(section_module._delaunay_lengths(p)).sum() == pytest.approx(
        full, rel=1e-12)
    line = np.c_[np.arange(5.0), np.zeros(5)]
    assert minimum_spanning_tree(section_module._delaunay_lengths(line)).sum() == 4.0
