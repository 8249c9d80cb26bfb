"""Parametric twisted blades with exact geometry and exact features.

A blade is stacked along +z; its section at height h is the closed curve in the plane z = h made of
the paper's four parts (Lyu et al. 2017, section 3): a leading-edge arc, the suction side, a
trailing-edge arc and the pressure side, in that order counter-clockwise seen from +z.

Construction of one section, in unit-chord local coordinates (leading edge at (0, 0), trailing edge
at (1, 0)):

* the camber line is a circular arc through both ends that turns by the camber angle theta, bulging
  towards -y (so the convex suction side is below and the concave pressure side above);
* the half-thickness y(xi), xi in [0, 1] the fraction of camber arc length, is NACA-like,
  ``a0 sqrt(xi) + a1 xi + ... + a4 xi^4``, with its maximum t/2 at ``thickness_position``, a blunt
  trailing edge and a given wedge angle there;
* the sides are the offsets of the camber line by +- y(xi) along its normal. With a circular camber
  this normal is radial, so each side is the polar curve r = R_c +- y(xi), phi = phi_0 + theta xi,
  exactly differentiable;
* each edge is an arc of an ellipse with semi-axes (aspect * b, b), its long axis along the camber
  line's end tangent, tangent to both sides (a circle when aspect = 1). An affine stretch along that
  axis by 1/aspect turns the ellipse into a circle of radius b and keeps tangency, so the edge is
  found as the intersection of the two sides' inward offset curves at distance b in the stretched
  plane, by Newton's method to ~1e-15.

The section is then scaled by the chord, rotated by the stagger angle about the nominal
mid-chord point (0.5, 0) and moved to (lean, sweep). Every parameter is a polynomial in
eta = (h - h_0) / span, so it varies smoothly with height.

The curve parameter s in [0, 1) runs counter-clockwise from the pressure-side end of the
leading-edge arc. Each part owns a range ``part_ranges[name] = (s0, s1)`` proportional to its arc
length, and inside a part s is linear in that part's own parameter (xi on a side, the ellipse angle
psi on an edge), so points are evaluated in closed form. Arc length <-> s uses per-part tables of
Gauss-Legendre integrals plus Newton's method (exact to ~1e-13 mm).
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from bladerepair._arrays import frozen_copy as _ro
from bladerepair.errors import FitError, InputError

__all__ = [
    "PART_NAMES",
    "PRESETS",
    "SectionFeatures",
    "SectionParameters",
    "SyntheticBlade",
    "SyntheticSection",
    "preset",
]

#: The four parts in counter-clockwise order from s = 0.
PART_NAMES: tuple[str, ...] = ("leading_edge", "suction", "trailing_edge", "pressure")

# Gauss-Legendre rule on [0, 1]; 16 nodes per panel integrate the smooth speed to round-off.
_GX, _GW = np.polynomial.legendre.leggauss(16)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW
# 8 nodes for the partial panels of the arc-length inversion: within one of the 256 panels the speed
# is so smooth (its nearest singularity, sqrt(xi) at xi = 0, is several panel widths away) that
# the rule's error is below 1e-17 relative
_GX8, _GW8 = np.polynomial.legendre.leggauss(8)
_GX8 = 0.5 * (_GX8 + 1.0)
_GW8 = 0.5 * _GW8
_PANELS = 256  # arc-length table panels per part
_SEEDS = 4096  # dense samples that seed projections and extrema
# The side's own nose radius is kept below the edge's nose radius of curvature by this factor, so
# the edge touches each side at a distinct point (a circle smaller than the nose would touch once).
_NOSE_FACTOR = 0.6
# Half-thickness of the blunt trailing end of the sides, as a fraction of the TE semi-axis b: below
# b cos(wedge / 2), so the trailing-edge arc meets the sides before they end.
_TE_FACTOR = 0.8


def _rot90(v: np.ndarray) -> np.ndarray:
    """Rotate 2D vectors (..., 2) by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SectionParameters:
    """The design parameters of one section (mm and degrees).

    Attributes
    ----------
    height : float
        Section height h (mm), the plane z = h.
    chord : float
        Nominal chord c (mm): the distance between the camber line's ends, before the edge arcs
        trim it. The exact chord is in :meth:`SyntheticSection.features`.
    stagger_deg : float
        Angle of the nominal chord from +x (degrees).
    camber_deg : float
        Turning of the circular-arc camber line (degrees), in (0.5, 170).
    thickness_ratio : float
        Nominal maximum thickness over chord, of the thickness distribution.
    thickness_position : float
        Fraction of camber length at which the nominal thickness is largest.
    le_radius, te_radius : float
        Edge semi-axis b across the edge (mm): the radius for a circular edge.
    le_aspect, te_aspect : float
        Edge semi-axis along the camber end tangent over b (1 = circle).
    te_wedge_deg : float
        Nominal trailing-edge wedge angle (degrees), twice the slope angle of the half-thickness
        at the camber's trailing end.
    lean, sweep : float
        x and y position (mm) of the stacking point, the nominal mid-chord point.
    """

    height: float
    chord: float
    stagger_deg: float
    camber_deg: float
    thickness_ratio: float
    thickness_position: float
    le_radius: float
    te_radius: float
    le_aspect: float
    te_aspect: float
    te_wedge_deg: float
    lean: float
    sweep: float

    def check(self) -> None:
        """Raise InputError naming the first parameter out of range."""
        checks = (
            ("chord", 1.0 <= self.chord <= 1000.0, "in [1, 1000] mm"),
            ("camber_deg", 0.5 <= self.camber_deg <= 170.0, "in [0.5, 170] degrees"),
            ("thickness_ratio", 0.005 <= self.thickness_ratio <= 0.4, "in [0.005, 0.4]"),
            ("thickness_position", 0.1 <= self.thickness_position <= 0.7, "in [0.1, 0.7]"),
            ("le_radius", 0.0 < self.le_radius < 0.5 * self.thickness_ratio * self.chord,
             "positive and below half the maximum thickness"),
            ("te_radius", 0.0 < self.te_radius < 0.5 * self.thickness_ratio * self.chord,
             "positive and below half the maximum thickness"),
            ("le_aspect", 0.2 <= self.le_aspect <= 5.0, "in [0.2, 5]"),
            ("te_aspect", 0.2 <= self.te_aspect <= 5.0, "in [0.2, 5]"),
            ("te_wedge_deg", 0.5 <= self.te_wedge_deg <= 40.0, "in [0.5, 40] degrees"),
        )
        for name, ok, expected in checks:
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise InputError(
                    f"blade parameter {name} at height {self.height:g} mm must be {expected}, "
                    f"got {value:g}"
                )


def _polyval(coefficients: Sequence[float], eta: float) -> float:
    return float(sum(c * eta**i for i, c in enumerate(coefficients)))


# ---------------------------------------------------------------------------------------------
# Local (unit-chord) pieces
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Thickness:
    """Half-thickness a0 sqrt(xi) + a1 xi + a2 xi^2 + a3 xi^3 + a4 xi^4 (unit chord)."""

    a: tuple[float, float, float, float, float]

    def __call__(self, xi: np.ndarray, nu: int = 0) -> np.ndarray:
        a0, a1, a2, a3, a4 = self.a
        r = np.sqrt(xi)
        if nu == 0:
            return a0 * r + xi * (a1 + xi * (a2 + xi * (a3 + xi * a4)))
        if nu == 1:
            return 0.5 * a0 / r + a1 + xi * (2 * a2 + xi * (3 * a3 + xi * 4 * a4))
        return -0.25 * a0 / (r * xi) + 2 * a2 + xi * (6 * a3 + xi * 12 * a4)

    @classmethod
    def design(cls, p: SectionParameters, camber_length: float) -> _Thickness:
        c = p.chord
        # the side's nose radius: below both the NACA value 1.1019 tau^2 c and the edge's nose
        # radius of curvature b / aspect, combined smoothly so that it varies smoothly with height
        rho_naca = 1.1019 * p.thickness_ratio**2 * c
        rho_edge = _NOSE_FACTOR * p.le_radius / p.le_aspect
        rho = 1.0 / (1.0 / rho_naca + 1.0 / rho_edge)
        a0 = math.sqrt(2.0 * rho / c)
        xm = p.thickness_position
        y_te = _TE_FACTOR * p.te_radius / c
        slope_te = -math.tan(math.radians(0.5 * p.te_wedge_deg)) * camber_length
        lhs = np.array(
            [
                [xm, xm**2, xm**3, xm**4],
                [1.0, 2 * xm, 3 * xm**2, 4 * xm**3],
                [1.0, 1.0, 1.0, 1.0],
                [1.0, 2.0, 3.0, 4.0],
            ]
        )
        rhs = np.array(
            [
                0.5 * p.thickness_ratio - a0 * math.sqrt(xm),
                -0.5 * a0 / math.sqrt(xm),
                y_te - a0,
                slope_te - 0.5 * a0,
            ]
        )
        a1, a2, a3, a4 = np.linalg.solve(lhs, rhs)
        thickness = cls((a0, float(a1), float(a2), float(a3), float(a4)))
        xi = np.linspace(1e-6, 1.0, 2001)
        y, dy = thickness(xi), thickness(xi, 1)
        rising = xi < xm - 1e-3
        falling = xi > xm + 1e-3
        if not (np.all(y > 0) and np.all(dy[rising] > 0) and np.all(dy[falling] < 0)):
            raise InputError(
                f"blade parameters at height {p.height:g} mm give a thickness distribution that is "
                "not positive with a single maximum (check thickness_ratio, thickness_position, "
                "te_radius and te_wedge_deg)"
            )
        return thickness


@dataclass(frozen=True, slots=True)
class _Side:
    """A side: the polar curve r = R_c + sigma y(xi), phi = phi_0 + theta xi about the camber centre."""

    center: np.ndarray  # (2,)
    radius: float
    phi0: float
    theta: float
    sigma: float  # +1 suction (convex, outer), -1 pressure (concave, inner)
    thickness: _Thickness

    def evaluate(self, xi: np.ndarray, nu: int = 0) -> np.ndarray:
        phi = self.phi0 + self.theta * xi
        er = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        ep = _rot90(er)
        y = self.thickness(xi)
        r = self.radius + self.sigma * y
        if nu == 0:
            return self.center + r[:, None] * er
        y1 = self.sigma * self.thickness(xi, 1)
        if nu == 1:
            return y1[:, None] * er + (r * self.theta)[:, None] * ep
        y2 = self.sigma * self.thickness(xi, 2)
        return (y2 - r * self.theta**2)[:, None] * er + (2.0 * y1 * self.theta)[:, None] * ep


@dataclass(frozen=True, slots=True)
class _EdgeArc:
    """Ellipse O + a cos(psi) d + b sin(psi) p, with p = d rotated by +90 degrees."""

    center: np.ndarray  # (2,)
    axis: np.ndarray  # (2,) unit d, pointing out of the blade
    a: float
    b: float

    def evaluate(self, psi: np.ndarray, nu: int = 0) -> np.ndarray:
        d, p = self.axis, _rot90(self.axis)
        c, s = np.cos(psi), np.sin(psi)
        if nu == 0:
            return self.center + (self.a * c)[:, None] * d + (self.b * s)[:, None] * p
        if nu == 1:
            return (-self.a * s)[:, None] * d + (self.b * c)[:, None] * p
        return (-self.a * c)[:, None] * d + (-self.b * s)[:, None] * p


def _inward_offset(side: _Side, xi: np.ndarray, stretch: np.ndarray, origin: np.ndarray,
                   b: float, nu: int):
    """Inward offset at distance b of a side in the stretched plane, and its xi-derivative."""
    p = (side.evaluate(xi) - origin) @ stretch.T
    t = side.evaluate(xi, 1) @ stretch.T
    speed = np.linalg.norm(t, axis=-1)
    u = t / speed[:, None]
    # inward = left of the counter-clockwise direction; xi runs CCW on the suction side only
    sign = 1.0 if side.sigma > 0 else -1.0
    q = p + sign * b * _rot90(u)
    if nu == 0:
        return q
    acc = side.evaluate(xi, 2) @ stretch.T
    du = (acc - u * np.sum(u * acc, axis=-1, keepdims=True)) / speed[:, None]
    return q, t + sign * b * _rot90(du)


def _fit_edge(suction: _Side, pressure: _Side, *, leading: bool, b: float, aspect: float,
              height: float) -> tuple[_EdgeArc, float, float, float, float]:
    """The edge ellipse tangent to both sides.

    Returns the arc and (xi_suction, xi_pressure, psi_start, psi_end) with psi increasing CCW.
    """
    name = "leading" if leading else "trailing"
    end = 0.0 if leading else 1.0
    camber_end = suction.center + suction.radius * np.array(
        [math.cos(suction.phi0 + suction.theta * end), math.sin(suction.phi0 + suction.theta * end)]
    )
    phi_end = suction.phi0 + suction.theta * end
    tangent = np.array([-math.sin(phi_end), math.cos(phi_end)])  # camber direction of growing xi
    d = -tangent if leading else tangent
    p = _rot90(d)
    # stretched coordinates: along d divided by the aspect, across unchanged; tangency is affine
    # invariant, so the ellipse becomes a circle of radius b there
    stretch = np.stack([d / aspect, p])
    unstretch = np.stack([aspect * d, p], axis=1)

    # seed: walk the camber line towards the edge until the distance to the sides drops to b
    grid = np.linspace(0.0, 1.0, 401) ** 2 * 0.4
    xi_side = 1e-9 + grid if leading else 1.0 - grid
    ps = (suction.evaluate(xi_side) - camber_end) @ stretch.T
    pp = (pressure.evaluate(xi_side) - camber_end) @ stretch.T
    xi_scan = (0.4 - np.linspace(0.0, 0.4, 401)) if leading else (0.6 + np.linspace(0, 0.4, 401))
    camber = suction.center + suction.radius * np.stack(
        [np.cos(suction.phi0 + suction.theta * xi_scan), np.sin(suction.phi0 + suction.theta * xi_scan)],
        axis=-1,
    )
    cs = (camber - camber_end) @ stretch.T
    ts, ks = cKDTree(ps).query(cs)
    tp, kp = cKDTree(pp).query(cs)
    reach = np.minimum(ts, tp)
    below = np.flatnonzero(reach < b)
    if below.size == 0 or below[0] == 0:
        raise InputError(f"the {name}-edge arc at height {height:g} mm does not fit between the "
                         "sides (edge radius too large or too small for the thickness)")
    i = below[0] - 1
    x = np.array([xi_side[ks[i]], xi_side[kp[i]]])
    for _ in range(60):
        qs, dqs = _inward_offset(suction, x[:1], stretch, camber_end, b, 1)
        qp, dqp = _inward_offset(pressure, x[1:], stretch, camber_end, b, 1)
        g = qs[0] - qp[0]
        jac = np.stack([dqs[0], -dqp[0]], axis=1)
        step = np.linalg.solve(jac, g)
        x = np.clip(x - step, 1e-12, 1.0)
        # quadratic convergence: after a step below 1e-10 the error is at round-off
        if np.max(np.abs(step)) < 1e-10:
            break
    qs = _inward_offset(suction, x[:1], stretch, camber_end, b, 0)[0]
    qp = _inward_offset(pressure, x[1:], stretch, camber_end, b, 0)[0]
    if not (np.linalg.norm(qs - qp) < 1e-12 and 0.0 < x[0] < 1.0 and 0.0 < x[1] < 1.0):
        raise InputError(f"the {name}-edge arc at height {height:g} mm cannot be made tangent to "
                         "both sides (check the edge radius, aspect and wedge angle)")
    centre_s = 0.5 * (qs + qp)
    # the circle must lie inside: no side sample nearer to its centre than b
    nearest = min(np.min(np.linalg.norm(ps - centre_s, axis=-1)),
                  np.min(np.linalg.norm(pp - centre_s, axis=-1)))
    if nearest < b * (1.0 - 1e-6):
        raise InputError(f"the {name}-edge arc at height {height:g} mm cuts a side (edge radius "
                         "too large for the local thickness)")
    centre = camber_end + unstretch @ centre_s
    ws = (suction.evaluate(x[:1]) - camber_end) @ stretch.T - centre_s
    wp = (pressure.evaluate(x[1:]) - camber_end) @ stretch.T - centre_s
    psi_s = math.atan2(ws[0, 1], ws[0, 0])
    psi_p = math.atan2(wp[0, 1], wp[0, 0])
    arc = _EdgeArc(_ro(centre), _ro(d), aspect * b, b)
    # counter-clockwise: LE from the pressure side to the suction side, TE the other way round
    start, stop = (psi_p, psi_s) if leading else (psi_s, psi_p)
    stop = start + (stop - start) % (2.0 * math.pi)
    return arc, float(x[0]), float(x[1]), start, stop


# ---------------------------------------------------------------------------------------------
# Features
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SectionFeatures:
    """Exact features of a synthetic section (mm, in the section plane, coordinates (x, y)).

    The contract's feature names (``sections.json``) are the first nine attributes; ``to_dict``
    returns them. For an elliptical edge (aspect != 1) ``le_center`` is the **centre of the
    ellipse** and ``le_radius`` its **semi-axis across the edge** b (half the edge's width, the
    radius of the circle centred there that touches the ellipse at the ends of that axis); the
    nose radius of curvature b^2 / a is ``le_nose_radius``. For a circular edge these coincide
    with the arc's centre and radius. The same holds for the trailing edge.

    Attributes
    ----------
    le_center, te_center : (2,) float
        Edge arc (ellipse) centres O1, O2.
    le_radius, te_radius : float
        Edge radius (circle) or semi-axis b across the edge (ellipse).
    chord_length : float
        Extent of the closed section along ``chord_direction`` (max minus min projection).
    chord_direction : (2,) float
        Unit vector from O1 to O2.
    max_thickness : float
        Diameter of the largest inscribed circle.
    max_thickness_center : (2,) float
        Its centre.
    stagger_deg : float
        Angle of ``chord_direction`` from +x, degrees.
    height : float
        Section height (mm).
    le_semi_axes, te_semi_axes : (float, float)
        (a, b): semi-axis along the edge axis and across it.
    le_axis, te_axis : (2,) float
        Unit direction of the edge axis, pointing out of the blade.
    le_nose_radius, te_nose_radius : float
        Radius of curvature at the edge's vertex, b^2 / a.
    max_thickness_contacts : (2, 2) float
        Where the largest inscribed circle touches the suction and the pressure side.
    """

    le_center: np.ndarray
    le_radius: float
    te_center: np.ndarray
    te_radius: float
    chord_length: float
    chord_direction: np.ndarray
    max_thickness: float
    max_thickness_center: np.ndarray
    stagger_deg: float
    height: float
    le_semi_axes: tuple[float, float]
    te_semi_axes: tuple[float, float]
    le_axis: np.ndarray
    te_axis: np.ndarray
    le_nose_radius: float
    te_nose_radius: float
    max_thickness_contacts: np.ndarray

    #: the keys of the contract's ``sections.json`` features
    CONTRACT_KEYS = (
        "le_center", "le_radius", "te_center", "te_radius", "chord_length", "chord_direction",
        "max_thickness", "max_thickness_center", "stagger_deg",
    )

    def to_dict(self) -> dict:
        """The contract's features as plain floats and lists (JSON-ready)."""
        out = {}
        for key in self.CONTRACT_KEYS:
            value = getattr(self, key)
            out[key] = value.tolist() if isinstance(value, np.ndarray) else float(value)
        return out


# ---------------------------------------------------------------------------------------------
# The section
# ---------------------------------------------------------------------------------------------


def _newton_bracketed(func, lo: np.ndarray, hi: np.ndarray, iterations: int = 80) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised safeguarded Newton for f(x) = 0 in [lo, hi].

    ``func(x) -> (f, df)``. Returns (x, ok) where ok says the bracket had a sign change.
    """
    flo = func(lo)[0]
    fhi = func(hi)[0]
    ok = np.sign(flo) != np.sign(fhi)
    x = 0.5 * (lo + hi)
    for _ in range(iterations):
        f, df = func(x)
        same = np.sign(f) == np.sign(flo)
        lo = np.where(same, x, lo)
        flo = np.where(same, f, flo)
        hi = np.where(same, hi, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = f / df
        xn = x - step
        # a Newton step leaving the bracket falls back to bisection, unless it is at round-off
        # level (at the root the sign of f is noise, and x may sit on the bracket's end)
        bad = (~np.isfinite(xn) | (xn <= lo) | (xn >= hi)) & ~(np.abs(step) < 1e-14)
        xn = np.where(bad, 0.5 * (lo + hi), xn)
        xn = np.where(f == 0.0, x, xn)
        done = np.max(np.abs(xn - x)) if x.size else 0.0
        x = xn
        # after pure Newton steps below 1e-10 the error is at round-off (quadratic convergence)
        if done < 1e-16 or (done < 1e-10 and not np.any(bad)):
            break
    return x, ok


@dataclass(frozen=True, slots=True, eq=False)
class SyntheticSection:
    """One exact closed section of a synthetic blade, in the plane z = height.

    Build it with :meth:`SyntheticBlade.section`. All evaluations are vectorised over ``s``, an
    array of curve parameters; values outside [0, 1) wrap around (the curve is closed). The curve
    runs counter-clockwise seen from +z, so the outward normal is the unit tangent turned by -90
    degrees.

    Attributes
    ----------
    parameters : SectionParameters
    part_ranges : Mapping[str, (float, float)]
        (s0, s1) of each part, in the order of ``PART_NAMES``; s0 of the leading edge is 0 and
        s1 of the pressure side is 1. Each range is proportional to the part's arc length.
    arc_length : float
        Total arc length (mm).
    """

    parameters: SectionParameters
    part_ranges: Mapping[str, tuple[float, float]]
    arc_length: float
    _pieces: tuple  # per part: (evaluator, q0, q1)
    _bounds: np.ndarray  # (5,) s boundaries
    _lengths: np.ndarray  # (4,) part lengths
    _tables: np.ndarray  # (4, _PANELS + 1) cumulative arc length inside each part
    _table_speeds: np.ndarray  # (4, _PANELS + 1) |dP/dt| (mm) at the table nodes
    _rotation: np.ndarray  # (2, 2)
    _offset: np.ndarray  # (2,) global position of the local anchor (0.5, 0)
    _edge_arcs: tuple  # (_EdgeArc LE, _EdgeArc TE), local
    _seed_s: np.ndarray = field(repr=False)
    _seed_points: np.ndarray = field(repr=False)

    # --- construction ------------------------------------------------------------------------

    @classmethod
    def _build(cls, p: SectionParameters) -> SyntheticSection:
        p.check()
        theta = math.radians(p.camber_deg)
        radius = 0.5 / math.sin(0.5 * theta)
        centre = _ro([0.5, radius * math.cos(0.5 * theta)])
        phi0 = -0.5 * math.pi - 0.5 * theta
        thickness = _Thickness.design(p, radius * theta)
        suction = _Side(centre, radius, phi0, theta, 1.0, thickness)
        pressure = _Side(centre, radius, phi0, theta, -1.0, thickness)
        c = p.chord
        le, xs_le, xp_le, psi_le0, psi_le1 = _fit_edge(
            suction, pressure, leading=True, b=p.le_radius / c, aspect=p.le_aspect, height=p.height
        )
        te, xs_te, xp_te, psi_te0, psi_te1 = _fit_edge(
            suction, pressure, leading=False, b=p.te_radius / c, aspect=p.te_aspect, height=p.height
        )
        pieces = (
            (le, psi_le0, psi_le1),
            (suction, xs_le, xs_te),
            (te, psi_te0, psi_te1),
            (pressure, xp_te, xp_le),
        )
        angle = math.radians(p.stagger_deg)
        rotation = _ro([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        offset = _ro([p.lean, p.sweep])
        # arc-length tables: Gauss-Legendre per panel of the part's own parameter
        t_nodes = (np.arange(_PANELS)[:, None] + _GX[None, :]) / _PANELS  # (P, 16)
        tables = np.zeros((4, _PANELS + 1))
        for i, (piece, q0, q1) in enumerate(pieces):
            speed = np.linalg.norm(piece.evaluate(q0 + (q1 - q0) * t_nodes.ravel(), 1), axis=-1)
            panel = (speed.reshape(t_nodes.shape) @ _GW) * abs(q1 - q0) * c / _PANELS
            tables[i, 1:] = np.cumsum(panel)
        nodes = np.linspace(0.0, 1.0, _PANELS + 1)
        speeds = np.stack([
            np.linalg.norm(piece.evaluate(q0 + (q1 - q0) * nodes, 1), axis=-1) * abs(q1 - q0) * c
            for piece, q0, q1 in pieces
        ])
        lengths = tables[:, -1].copy()
        total = float(lengths.sum())
        bounds = np.concatenate([[0.0], np.cumsum(lengths) / total])
        bounds[-1] = 1.0
        ranges = types.MappingProxyType(
            {name: (float(bounds[i]), float(bounds[i + 1])) for i, name in enumerate(PART_NAMES)}
        )
        section = cls(p, ranges, total, pieces, _ro(bounds), _ro(lengths), _ro(tables),
                      _ro(speeds), rotation,
                      offset, (le, te), _ro(np.zeros(0)), _ro(np.zeros((0, 2))))
        seed_s = np.arange(_SEEDS) / _SEEDS
        object.__setattr__(section, "_seed_s", _ro(seed_s))
        object.__setattr__(section, "_seed_points", _ro(section.evaluate(seed_s)))
        return section

    # --- basic evaluation ----------------------------------------------------------------------

    @property
    def height(self) -> float:
        """Section height h (mm): the section lies in the plane z = h."""
        return self.parameters.height

    @property
    def part_names(self) -> tuple[str, ...]:
        """The part names in counter-clockwise order from s = 0."""
        return PART_NAMES

    def _to_global(self, local: np.ndarray, nu: int) -> np.ndarray:
        out = self.parameters.chord * (local @ self._rotation.T)
        if nu == 0:
            out = out + self._offset - self.parameters.chord * (self._rotation @ np.array([0.5, 0.0]))
        return out

    def _part_local(self, i: int, t: np.ndarray, nu: int) -> np.ndarray:
        piece, q0, q1 = self._pieces[i]
        return piece.evaluate(q0 + (q1 - q0) * t, nu) * (q1 - q0) ** nu

    def evaluate_part(self, name: str, t, nu: int = 0) -> np.ndarray:
        """Point (nu=0) or derivative with respect to the part's own t in [0, 1] of one part.

        Parameters
        ----------
        name : str
            One of ``PART_NAMES``.
        t : (N,) float
            0 at the part's counter-clockwise start, 1 at its end (both joins included).
        nu : {0, 1, 2}

        Returns
        -------
        (N, 2) float
        """
        i = self._part_index_of(name)
        t = np.atleast_1d(np.asarray(t, dtype=np.float64)).ravel()
        return self._to_global(self._part_local(i, t, nu), nu)

    def _part_index_of(self, name: str) -> int:
        try:
            return PART_NAMES.index(name)
        except ValueError:
            raise InputError(f"part must be one of {', '.join(PART_NAMES)}, got {name!r}") from None

    def _locate(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.mod(np.atleast_1d(np.asarray(s, dtype=np.float64)).ravel(), 1.0)
        idx = np.clip(np.searchsorted(self._bounds, s, side="right") - 1, 0, 3)
        t = (s - self._bounds[idx]) / (self._bounds[idx + 1] - self._bounds[idx])
        return s, idx, t

    def part_index(self, s) -> np.ndarray:
        """Index into ``PART_NAMES`` of the part that owns each s (a join belongs to the part it starts)."""
        return self._locate(s)[1]

    def evaluate(self, s, nu: int = 0) -> np.ndarray:
        """Point (nu=0) or the nu-th derivative with respect to s, in the plane.

        Parameters
        ----------
        s : (N,) float
            Curve parameters; wrapped into [0, 1).
        nu : {0, 1, 2}

        Returns
        -------
        (N, 2) float
            (x, y). The first derivative is continuous in direction only (G1): s is linear in
            each part's own parameter, at a different rate per part.
        """
        if nu not in (0, 1, 2):
            raise InputError(f"nu must be 0, 1 or 2, got {nu!r}")
        s, idx, t = self._locate(s)
        out = np.empty((s.size, 2))
        for i in range(4):
            m = idx == i
            if np.any(m):
                ds = self._bounds[i + 1] - self._bounds[i]
                out[m] = self._part_local(i, t[m], nu) / ds**nu
        return self._to_global(out, nu)

    def point2d(self, s) -> np.ndarray:
        """(N, 2) points (x, y) on the exact curve."""
        return self.evaluate(s)

    def point(self, s) -> np.ndarray:
        """(N, 3) points (x, y, h) on the exact curve."""
        xy = self.evaluate(s)
        return np.column_stack([xy, np.full(len(xy), self.height)])

    def tangent2d(self, s) -> np.ndarray:
        """(N, 2) unit tangents in the counter-clockwise direction."""
        d = self.evaluate(s, 1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def normal2d(self, s) -> np.ndarray:
        """(N, 2) outward unit normals (the tangent turned by -90 degrees)."""
        t = self.tangent2d(s)
        return np.column_stack([t[:, 1], -t[:, 0]])

    def tangent(self, s) -> np.ndarray:
        """(N, 3) unit tangents (tz = 0)."""
        t = self.tangent2d(s)
        return np.column_stack([t, np.zeros(len(t))])

    def normal(self, s) -> np.ndarray:
        """(N, 3) outward unit normals in the section plane (nz = 0)."""
        n = self.normal2d(s)
        return np.column_stack([n, np.zeros(len(n))])

    def curvature(self, s) -> np.ndarray:
        """(N,) signed curvature (mm^-1), positive where the section is convex."""
        d1 = self.evaluate(s, 1)
        d2 = self.evaluate(s, 2)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return cross / np.linalg.norm(d1, axis=-1) ** 3

    # --- arc length ----------------------------------------------------------------------------

    def part_length(self, name: str) -> float:
        """Arc length of one part (mm)."""
        return float(self._lengths[self._part_index_of(name)])

    def _speed(self, i: int, t: np.ndarray) -> np.ndarray:
        """|dP/dt| in mm for part i at local t."""
        return np.linalg.norm(self._part_local(i, t, 1), axis=-1) * self.parameters.chord

    def _length_in_part(self, i: int, t: np.ndarray) -> np.ndarray:
        """Arc length from the start of part i to local t (mm)."""
        j = np.clip(np.floor(t * _PANELS).astype(np.int64), 0, _PANELS - 1)
        tj = j / _PANELS
        h = t - tj
        nodes = tj[:, None] + h[:, None] * _GX8[None, :]
        speed = self._speed(i, nodes.ravel()).reshape(nodes.shape)
        return self._tables[i, j] + (speed @ _GW8) * h

    def _t_at_length(self, i: int, length: np.ndarray) -> np.ndarray:
        table = self._tables[i]
        j = np.clip(np.searchsorted(table, length, side="right") - 1, 0, _PANELS - 1)
        lo, hi = j / _PANELS, (j + 1) / _PANELS
        # first guess: invert the cubic Hermite interpolant of the table (lengths and speeds at the
        # panel ends), good to ~1e-10; then Newton on the exact integral
        l0, l1 = table[j], table[j + 1]
        m0, m1 = self._table_speeds[i, j] / _PANELS, self._table_speeds[i, j + 1] / _PANELS
        u = (length - l0) / (l1 - l0)
        for _ in range(4):
            u2, u3 = u * u, u * u * u
            value = ((2 * u3 - 3 * u2 + 1) * l0 + (u3 - 2 * u2 + u) * m0
                     + (3 * u2 - 2 * u3) * l1 + (u3 - u2) * m1)
            slope = ((6 * u2 - 6 * u) * (l0 - l1) + (3 * u2 - 4 * u + 1) * m0
                     + (3 * u2 - 2 * u) * m1)
            u = np.clip(u - (value - length) / slope, 0.0, 1.0)
        t = lo + u / _PANELS
        for _ in range(8):
            step = (self._length_in_part(i, t) - length) / self._speed(i, t)
            t = np.clip(t - step, lo, hi)
            # Newton converges quadratically: a step below 1e-9 leaves an error at round-off
            if np.max(np.abs(step), initial=0.0) < 1e-9:
                break
        return t

    def arc_length_at(self, s) -> np.ndarray:
        """(N,) arc length (mm) from s = 0 counter-clockwise to each s (wrapped into [0, 1))."""
        s, idx, t = self._locate(s)
        out = np.empty(s.size)
        starts = np.concatenate([[0.0], np.cumsum(self._lengths)])
        for i in range(4):
            m = idx == i
            if np.any(m):
                out[m] = starts[i] + self._length_in_part(i, t[m])
        return out

    def s_at_arc_length(self, length) -> np.ndarray:
        """(N,) curve parameter at the given arc lengths from s = 0 (mm, wrapped by the perimeter).

        The inverse of :meth:`arc_length_at`, by Newton's method on the tabulated integral; exact to
        about 1e-13 mm of arc length, and the points lie exactly on the analytic curve.
        """
        length = np.mod(np.atleast_1d(np.asarray(length, dtype=np.float64)).ravel(), self.arc_length)
        starts = np.concatenate([[0.0], np.cumsum(self._lengths)])
        idx = np.clip(np.searchsorted(starts, length, side="right") - 1, 0, 3)
        out = np.empty(length.size)
        for i in range(4):
            m = idx == i
            if np.any(m):
                t = self._t_at_length(i, np.clip(length[m] - starts[i], 0.0, self._lengths[i]))
                out[m] = self._bounds[i] + t * (self._bounds[i + 1] - self._bounds[i])
        return out

    def part_s_at_arc_length(self, name: str, length) -> np.ndarray:
        """(N,) s of the points at arc lengths ``length`` (mm, in [0, part length]) from a part's start.

        ``length = 0`` gives exactly the part's first join, the part length exactly its last.
        """
        i = self._part_index_of(name)
        length = np.atleast_1d(np.asarray(length, dtype=np.float64)).ravel()
        t = self._t_at_length(i, np.clip(length, 0.0, self._lengths[i]))
        t = np.where(length <= 0.0, 0.0, np.where(length >= self._lengths[i], 1.0, t))
        s0, s1 = self.part_ranges[name]
        return s0 + t * (s1 - s0)

    def sample(self, n: int) -> np.ndarray:
        """(n,) s of n points at equal arc-length spacing round the closed curve, from s = 0."""
        if int(n) != n or n < 3:
            raise InputError(f"number of samples must be an integer >= 3, got {n!r}")
        return self.s_at_arc_length(self.arc_length * np.arange(int(n)) / int(n))

    # --- projection ------------------------------------------------------------------------------

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Closest points of the exact curve to arbitrary points of the plane.

        Parameters
        ----------
        points : (N, 2) or (N, 3) float
            Points in the section plane; a third coordinate is ignored.

        Returns
        -------
        s : (N,) float
            Curve parameter of each foot point (``point2d(s)`` is the foot).
        distance : (N,) float
            **Signed** distance from the foot along the outward normal: > 0 outside the
            material, < 0 inside. Its absolute value is the distance to the curve.

        Notes
        -----
        Seeded by the nearest of 4096 dense samples (and, where the 32 nearest samples come from
        two stretches of the curve, as near the medial axis, by the nearest of the other stretch
        too), then a bracketed Newton iteration on (P(s) - X) . P'(s) = 0; the foot is exact to
        round-off (~1e-12 mm).
        """
        x = np.asarray(points, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] not in (2, 3) or not np.all(np.isfinite(x)):
            raise InputError(f"points must be a finite (N, 2) or (N, 3) array, got shape {x.shape}")
        x = x[:, :2]
        # candidates: the nearest seed, and the nearest seed of another stretch of the curve (a
        # point near the medial axis has two almost equidistant feet; the nearer seed need not
        # belong to the nearer foot). The 32 nearest seeds of one stretch are contiguous, so a
        # seed more than 32 places away from the first belongs to another local minimum.
        _, near = cKDTree(self._seed_points).query(x, k=32)
        gap = np.abs(near - near[:, :1])
        far = np.minimum(gap, _SEEDS - gap) > 32
        s = self._foot(x, self._seed_s[near[:, 0]])
        rows = np.flatnonzero(far.any(axis=1))
        if rows.size:
            second = near[rows, np.argmax(far[rows], axis=1)]
            s2 = self._foot(x[rows], self._seed_s[second])
            d1 = np.linalg.norm(x[rows] - self.evaluate(s[rows]), axis=1)
            d2 = np.linalg.norm(x[rows] - self.evaluate(s2), axis=1)
            s[rows] = np.where(d2 < d1, s2, s[rows])
        s = np.mod(s, 1.0)
        distance = np.sum((x - self.evaluate(s)) * self.normal2d(s), axis=1)
        return s, distance

    def _evaluate3(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point, first and second s-derivative at once (one part lookup)."""
        s, idx, t = self._locate(s)
        out = np.empty((3, s.size, 2))
        for i in range(4):
            m = idx == i
            if np.any(m):
                ds = self._bounds[i + 1] - self._bounds[i]
                for nu in range(3):
                    out[nu, m] = self._part_local(i, t[m], nu) / ds**nu
        return tuple(self._to_global(out[nu], nu) for nu in range(3))

    def _foot(self, x: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Foot parameters of points x near seeds: bracketed Newton on (P(s) - x) . P'(s) = 0."""

        def func(s, x=x):
            p, d1, d2 = self._evaluate3(s)
            d0 = p - x
            return np.sum(d0 * d1, axis=1), np.sum(d1 * d1, axis=1) + np.sum(d0 * d2, axis=1)

        delta = 1.0 / _SEEDS
        s, ok = _newton_bracketed(func, seed - delta, seed + delta)
        if not np.all(ok):
            # no sign change next to the seed (a near tie between two samples): widen once
            bad = np.flatnonzero(~ok)
            s2, ok2 = _newton_bracketed(lambda s: func(s, x[bad]), seed[bad] - 8 * delta,
                                        seed[bad] + 8 * delta)
            s[bad] = np.where(ok2, s2, seed[bad])
        return s

    # --- features --------------------------------------------------------------------------------

    def _extreme_along(self, direction: np.ndarray) -> tuple[float, float]:
        """(min, max) of P(s) . direction over the closed curve."""
        proj = self._seed_points @ direction
        out = []
        for k in (int(np.argmin(proj)), int(np.argmax(proj))):
            seed = np.array([self._seed_s[k]])

            def func(s):
                return self.evaluate(s, 1) @ direction, self.evaluate(s, 2) @ direction

            s, _ = _newton_bracketed(func, seed - 1.0 / _SEEDS, seed + 1.0 / _SEEDS)
            out.append(float(self.evaluate(s)[0] @ direction))
        return out[0], out[1]

    def _max_inscribed(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Largest inscribed circle: (diameter, centre, contacts (2, 2))."""
        su = np.linspace(*self.part_ranges["suction"], 400)
        sv = np.linspace(*self.part_ranges["pressure"], 400)
        pu, pv = self.evaluate(su), self.evaluate(sv)
        dist, nearest = cKDTree(pv).query(pu)
        i = int(np.argmax(dist))
        x = np.array([su[i], sv[nearest[i]]])
        # double normal: the chord between the contacts is normal to the curve at both ends
        for _ in range(60):
            (a, b), (da, db), (dda, ddb) = (self.evaluate(x), self.evaluate(x, 1),
                                            self.evaluate(x, 2))
            w = b - a
            g = np.array([w @ da, w @ db])
            jac = np.array([[-da @ da + w @ dda, db @ da], [-da @ db, db @ db + w @ ddb]])
            step = np.linalg.solve(jac, g)
            x = x - step
            if np.max(np.abs(step)) < 1e-10:
                break
        contacts = self.evaluate(x)
        diameter = float(np.linalg.norm(contacts[1] - contacts[0]))
        centre = 0.5 * (contacts[0] + contacts[1])
        _, signed = self.project(centre[None, :])
        if abs(-signed[0] - 0.5 * diameter) > 1e-9 * diameter:
            raise FitError(
                f"largest inscribed circle at height {self.height:g} mm is not a double normal "
                f"(centre {-signed[0]:.6g} mm from the curve, radius {0.5 * diameter:.6g} mm)"
            )
        return diameter, centre, contacts

    def features(self) -> SectionFeatures:
        """The exact features of this section (see :class:`SectionFeatures` for definitions).

        Examples
        --------
        >>> f = preset("compressor").section(35.0).features()
        >>> 30.0 < f.chord_length < 36.0
        True
        """
        c = self.parameters.chord
        le, te = self._edge_arcs
        o1 = self._to_global(le.center[None, :], 0)[0]
        o2 = self._to_global(te.center[None, :], 0)[0]
        direction = (o2 - o1) / np.linalg.norm(o2 - o1)
        lo, hi = self._extreme_along(direction)
        diameter, centre, contacts = self._max_inscribed()
        return SectionFeatures(
            le_center=_ro(o1),
            le_radius=le.b * c,
            te_center=_ro(o2),
            te_radius=te.b * c,
            chord_length=hi - lo,
            chord_direction=_ro(direction),
            max_thickness=diameter,
            max_thickness_center=_ro(centre),
            stagger_deg=math.degrees(math.atan2(direction[1], direction[0])),
            height=self.height,
            le_semi_axes=(le.a * c, le.b * c),
            te_semi_axes=(te.a * c, te.b * c),
            le_axis=_ro(self._rotation @ le.axis),
            te_axis=_ro(self._rotation @ te.axis),
            le_nose_radius=le.b**2 / le.a * c,
            te_nose_radius=te.b**2 / te.a * c,
            max_thickness_contacts=_ro(contacts),
        )

    def nose_s(self) -> float:
        """s of the leading-edge vertex: the arc's point on its axis (psi = 0)."""
        _, q0, q1 = self._pieces[0]
        s0, s1 = self.part_ranges["leading_edge"]
        return s0 + (0.0 - q0) / (q1 - q0) * (s1 - s0)


# ---------------------------------------------------------------------------------------------
# The blade
# ---------------------------------------------------------------------------------------------


def _coefficients(name: str, value) -> tuple[float, ...]:
    if isinstance(value, int | float):
        value = (value,)
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"blade law {name} must be a number or a sequence of polynomial "
                         f"coefficients, got {value!r}") from None
    if not out or not all(math.isfinite(v) for v in out):
        raise InputError(f"blade law {name} must have finite coefficients, got {value!r}")
    return out


_LAWS = ("chord", "stagger_deg", "camber_deg", "thickness_ratio", "thickness_position",
         "le_radius", "te_radius", "le_aspect", "te_aspect", "te_wedge_deg", "lean", "sweep")


@dataclass(frozen=True, slots=True)
class SyntheticBlade:
    """A parametric twisted blade with exact sections.

    Each law is a tuple of polynomial coefficients in eta = (h - hub_height) / span_length, in
    [0, 1] over the span: ``value(eta) = sum_i c_i eta^i`` (a single number is a constant). See
    :class:`SectionParameters` for the meaning and units of each law.

    Examples
    --------
    >>> blade = preset("turbine")
    >>> h0, h1 = blade.span
    >>> blade.section(0.5 * (h0 + h1)).point([0.0, 0.5]).shape
    (2, 3)
    """

    name: str
    hub_height: float
    span_length: float
    chord: tuple[float, ...]
    stagger_deg: tuple[float, ...]
    camber_deg: tuple[float, ...]
    thickness_ratio: tuple[float, ...]
    thickness_position: tuple[float, ...]
    le_radius: tuple[float, ...]
    te_radius: tuple[float, ...]
    te_wedge_deg: tuple[float, ...]
    le_aspect: tuple[float, ...] = (1.0,)
    te_aspect: tuple[float, ...] = (1.0,)
    lean: tuple[float, ...] = (0.0,)
    sweep: tuple[float, ...] = (0.0,)
    description: str = ""

    def __post_init__(self) -> None:
        for law in _LAWS:
            object.__setattr__(self, law, _coefficients(law, getattr(self, law)))
        if not (math.isfinite(self.hub_height) and math.isfinite(self.span_length)
                and self.span_length > 0):
            raise InputError(f"blade span must be a positive length in mm, got {self.span_length!r}")
        for eta in np.linspace(0.0, 1.0, 11):
            self.parameters(self.hub_height + eta * self.span_length).check()

    @property
    def span(self) -> tuple[float, float]:
        """(h_min, h_max): the heights of hub and tip (mm)."""
        return (self.hub_height, self.hub_height + self.span_length)

    def heights(self, n: int) -> np.ndarray:
        """(n,) evenly spaced section heights over the span, excluding hub and tip."""
        if int(n) != n or n < 1:
            raise InputError(f"number of sections must be a positive integer, got {n!r}")
        return self.hub_height + self.span_length * np.arange(1, int(n) + 1) / (int(n) + 1)

    def _eta(self, h: float) -> float:
        h = float(h)
        h0, h1 = self.span
        tol = 1e-9 * self.span_length
        if not (math.isfinite(h) and h0 - tol <= h <= h1 + tol):
            raise InputError(f"section height {h!r} mm is outside the span [{h0:g}, {h1:g}] mm "
                             f"of blade {self.name!r}")
        return (h - h0) / self.span_length

    def parameters(self, h: float) -> SectionParameters:
        """The section parameters at height h (mm)."""
        eta = self._eta(h)
        return SectionParameters(height=float(h),
                                 **{law: _polyval(getattr(self, law), eta) for law in _LAWS})

    def section(self, h: float) -> SyntheticSection:
        """The exact section at height h (mm), in the plane z = h."""
        return SyntheticSection._build(self.parameters(h))

    def sections(self, heights) -> tuple[SyntheticSection, ...]:
        """The sections at several heights."""
        return tuple(self.section(h) for h in np.atleast_1d(np.asarray(heights, dtype=np.float64)))


# ---------------------------------------------------------------------------------------------
# Presets
# ---------------------------------------------------------------------------------------------

_PRESETS: dict[str, dict] = {
    "compressor": dict(
        description="thin, strongly twisted compressor rotor blade (circular edges)",
        hub_height=0.0, span_length=70.0,
        chord=(36.0, -4.0), stagger_deg=(30.0, 30.0), camber_deg=(35.0, -17.0),
        thickness_ratio=(0.06, -0.02), thickness_position=(0.42,),
        le_radius=(0.25, -0.07), te_radius=(0.25, -0.10), te_wedge_deg=(7.0, -2.0),
        lean=(0.0, 0.0, 0.8), sweep=(0.0, 1.5),
    ),
    "turbine": dict(
        description="thick, highly cambered turbine blade (circular edges)",
        hub_height=5.0, span_length=50.0,
        chord=(52.0, -4.0), stagger_deg=(32.0, 8.0), camber_deg=(108.0, -12.0),
        thickness_ratio=(0.22, -0.05), thickness_position=(0.32,),
        le_radius=(2.4, -0.4), te_radius=(0.6, -0.1), te_wedge_deg=(10.0, -2.0),
        lean=(0.0, 0.5), sweep=(0.0, -0.5),
    ),
    "fan": dict(
        description="long fan blade with large twist and lean (elliptical edges)",
        hub_height=0.0, span_length=280.0,
        chord=(55.0, 25.0), stagger_deg=(15.0, 50.0), camber_deg=(40.0, -32.0),
        thickness_ratio=(0.085, -0.055), thickness_position=(0.45,),
        le_radius=(1.0, -0.5), te_radius=(0.6, -0.3), te_wedge_deg=(6.0, -2.0),
        le_aspect=(2.5,), te_aspect=(1.6,),
        lean=(0.0, 0.0, 15.0), sweep=(0.0, 3.0, 5.0),
    ),
}

#: Names accepted by :func:`preset`.
PRESETS: tuple[str, ...] = tuple(_PRESETS)


def preset(name: str) -> SyntheticBlade:
    """A preset blade.

    Parameters
    ----------
    name : {"compressor", "turbine", "fan"}
        ``compressor``: thin (t/c 6 -> 4 %), strongly twisted (stagger 30 -> 60 deg over 70 mm),
        chord 36 -> 32 mm, circular edges. ``turbine``: thick (t/c 22 -> 17 %), camber
        108 -> 96 deg, chord 52 -> 48 mm, span 50 mm, circular edges. ``fan``: span 280 mm, chord
        55 -> 80 mm, stagger 15 -> 65 deg, 15 mm lean at the tip, elliptical edges (aspect 2.5
        at the leading edge, 1.6 at the trailing edge).

    Returns
    -------
    SyntheticBlade

    Raises
    ------
    InputError
        For an unknown name.
    """
    try:
        return SyntheticBlade(name=name, **_PRESETS[name])
    except KeyError:
        raise InputError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}") from None
