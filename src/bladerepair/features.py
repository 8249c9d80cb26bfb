"""Section features (paper section 5.1, step 3) and the usual section analysis.

``section_features(section)`` measures a fitted (or repaired) :class:`~bladerepair.section.Section`;
``point_features(points2, gaps)`` the ordered points of a *defective* section, which have a gap.
Both return a frozen :class:`Features`; a feature that the points do not determine is ``None``,
never a guess. The definitions are those of the synthetic blades (``bladerepair.synth``):

leading / trailing edge (O1, r1 / O2, r2)
    The edge is the run of points round the nose that lie on one conic
    (:func:`bladerepair.section.fit_edge`). When a circle fits them (residual within 3x the
    ellipse's, + 0.1 µm) the centre and radius are the least-squares circle's; otherwise the edge
    is elliptical and the centre is the fitted ellipse's, the radius its semi-axis *across* the
    edge (half the edge's width, the radius of the circle about that centre that touches the
    ellipse at the ends of that axis). On a circular edge the two readings coincide.
chord
    Direction: the unit vector O1 -> O2. Length: the extent of the closed section along it.
    Stagger: the angle of the chord direction from +x (degrees).
maximum thickness
    The diameter of the largest inscribed circle; its centre; its direction is the unit vector from
    the contact on the pressure side to the contact on the suction side. At the maximum the two
    contacts are diametrically opposite (a double normal of the section), so this direction is also
    normal to the camber line there.
camber line
    Centres of the inscribed circles tangent to the suction side (the medial axis between the
    sides), 65 points from the leading to the trailing edge.
area, centroid
    Of the region the closed curve bounds (Green's theorem, exact Gauss-Legendre quadrature on the
    polynomial knot spans).

For a defective section each feature is kept only where the points determine it: an edge whose run
touches a gap has no circle, the chord needs both edges, the maximum thickness needs both contacts
on sampled stretches (not on the curve bridging a gap), and the area, centroid and camber line need
the whole section.

References
----------
Lyu et al. (2017), section 5.1: O1, O2, chord L e_L, maximum thickness delta e_delta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from bladerepair._arrays import frozen_copy as _frozen
from bladerepair.bspline import _CurveStack, _evaluate, project_points
from bladerepair.errors import FitError, InputError
from bladerepair.section import (
    _FIT_ERRORS,
    EDGE_SHAPE_KEY,
    LEADING_EDGE,
    SUCTION,
    TRAILING_EDGE,
    Circle,
    Section,
    _across,
    _as_points2,
    _camber_coordinates,
    _raised,
    _spine,
    _split_sections,
    edge_shape,
    find_gaps,
)

__all__ = ["Features", "noses", "point_features", "section_features", "sections_features"]

#: Contact parameters scanned for the inscribed circles (per side) and curve samples they are
#: tested against: enough to seed Newton's method inside its basin; the result is then exact.
_SCAN_CONTACTS = 65
_SCAN_SAMPLES = 1024
_SCAN_U = np.linspace(0.0, 1.0, _SCAN_SAMPLES, endpoint=False)
_SCAN_U.flags.writeable = False
#: Consecutive samples per block of the disc scan's pruning (divides ``_SCAN_SAMPLES``).
_DISC_BLOCK = 32
#: Sections scanned together (``_disc_scans``).
_DISC_SECTIONS = 8
#: With a gap, the scanned discs this many steps either side of the thickest must touch sampled
#: stretches only (5 % of the suction side each way).
_MAX_NEIGHBOURS = 3
# Gauss-Legendre nodes for the area integrals: the integrands (x^2 y' at most) are polynomials of
# degree 14 on a knot span of the quintic, which 8 nodes integrate exactly.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


@dataclass(frozen=True, slots=True, eq=False)
class Features:
    """Features of one section, in its plane (mm); any may be None (not determined).

    Attributes
    ----------
    le_center, te_center : (2,) float or None
        Edge centres O1, O2.
    le_radius, te_radius : float or None
        Edge radii (the semi-axis across the edge for an elliptical edge).
    chord_length : float or None
        Extent of the section along ``chord_direction``.
    chord_direction : (2,) float or None
        Unit vector O1 -> O2.
    max_thickness : float or None
        Diameter of the largest inscribed circle.
    max_thickness_center : (2,) float or None
    max_thickness_direction : (2,) float or None
        Unit vector from the pressure-side contact to the suction-side contact.
    centroid : (2,) float or None
        Area centroid.
    area : float or None
    stagger_deg : float or None
        Angle of the chord direction from +x, degrees in (-180, 180].
    camber_line : (65, 2) float or None
        Medial axis between the sides, from the leading to the trailing edge.
    le_shape, te_shape : {"circle", "ellipse"} or None
        Which conic the edge is.
    """

    le_center: np.ndarray | None = None
    le_radius: float | None = None
    te_center: np.ndarray | None = None
    te_radius: float | None = None
    chord_length: float | None = None
    chord_direction: np.ndarray | None = None
    max_thickness: float | None = None
    max_thickness_center: np.ndarray | None = None
    max_thickness_direction: np.ndarray | None = None
    centroid: np.ndarray | None = None
    area: float | None = None
    stagger_deg: float | None = None
    camber_line: np.ndarray | None = None
    le_shape: str | None = None
    te_shape: str | None = None

    def __post_init__(self) -> None:
        for name in ("le_center", "te_center", "chord_direction", "max_thickness_center",
                     "max_thickness_direction", "centroid", "camber_line"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        for name in ("le_radius", "te_radius", "chord_length", "max_thickness", "area",
                     "stagger_deg"):
            value = getattr(self, name)
            object.__setattr__(self, name, None if value is None else float(value))

    #: Keys of ``to_dict``: the contract's nine (``sections.json``) first, then the others.
    KEYS = ("le_center", "le_radius", "te_center", "te_radius", "chord_length", "chord_direction",
            "max_thickness", "max_thickness_center", "stagger_deg", "max_thickness_direction",
            "centroid", "area", "camber_line", "le_shape", "te_shape")

    def to_dict(self) -> dict:
        """JSON-ready values under the contract's names (lists, floats, str or None)."""
        out = {}
        for key in self.KEYS:
            value = getattr(self, key)
            out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


# --- geometry helpers ----------------------------------------------------------------------------


def _inward(curve: BSpline, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and inward unit normals (left of the counter-clockwise tangent)."""
    p, d1 = _evaluate(curve, u, (0, 1))
    t = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    return p, np.column_stack([-t[:, 1], t[:, 0]])


def _disc_radii(dx, dy, nx, ny) -> np.ndarray:
    """Radii of the discs tangent at contacts with inward normals (nx, ny) through the points
    offset (dx, dy) from them (broadcast): |d|^2 / (2 d.n), inf where d.n is not positive."""
    num = dx * dx + dy * dy
    den = 2.0 * (dx * nx + dy * ny)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-12 * np.sqrt(num + 1e-300), num / den, np.inf)


def _tangent_discs(curves, u: np.ndarray, q: np.ndarray, uq: np.ndarray):
    """Largest discs inside each of several curves tangent to it at ``curve(u)``.

    A disc tangent at p with inward normal n passes through q for radius |q - p|^2 / (2 (q - p).n);
    the largest disc inside is the smallest such radius over the curve (samples q at parameters
    ``uq``, a multiple of ``_DISC_BLOCK`` of them). ``u`` (S, nu) and ``q`` (S, nq, 2) are the
    contacts and samples of the S ``curves``, all scanned together (a section's scan is ~40
    small array operations). Returns the radii (S, nu, parabola-refined in the sample index),
    centres (S, nu, 2) and the parameters of the other contacts (S, nu).
    """
    p, n = np.moveaxis(np.array([_inward(c, x) for c, x in zip(curves, u, strict=True)]), 1, 0)
    s_count, nu, nq = *u.shape, q.shape[1]
    # Exact pruning: the radius through q is at least |q - p| / 2, so a block of consecutive
    # samples whose nearest possible point is farther from p than twice the radius through its
    # centre sample cannot hold a row's minimum (nor tie it). Only the ~12 % of (contact, block)
    # pairs left are scanned; the radii there are the same numbers as a full scan's.
    blocks = q.reshape(s_count, -1, _DISC_BLOCK, 2)
    mid = blocks[:, :, _DISC_BLOCK // 2]
    spread = np.sqrt(np.max(np.sum((blocks - mid[:, :, None]) ** 2, axis=3), axis=2))
    dx, dy = mid[:, None, :, 0] - p[:, :, None, 0], mid[:, None, :, 1] - p[:, :, None, 1]
    bound = np.min(_disc_radii(dx, dy, n[:, :, None, 0], n[:, :, None, 1]), axis=2)
    # 1e-9: the round-off of the distances and radii, generously
    lower = np.sqrt(dx * dx + dy * dy) * (1 - 1e-9) - spread[:, None] * (1 + 1e-9)
    # the (section, contact, block) triples left, in C order: each row (section, contact) keeps
    # one at least (the block of its bound), its blocks in sample order
    s, i, b = np.nonzero(lower <= 2 * (1 + 1e-9) * bound[..., None])
    row = s * nu + i
    flat = (s * nq + b * _DISC_BLOCK)[:, None] + np.arange(_DISC_BLOCK)  # into q as (S nq, 2)
    rho = _disc_radii(q[..., 0].take(flat) - p[..., 0].take(row)[:, None],
                      q[..., 1].take(flat) - p[..., 1].take(row)[:, None],
                      n[..., 0].take(row)[:, None], n[..., 1].take(row)[:, None])
    # each row's minimum and its first sample (np.argmin of the row's full scan): the first
    # triple of the row that reaches it, at its first column that does
    starts = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
    block_min = rho.min(axis=1)
    r1 = np.minimum.reduceat(block_min, starts)
    hit = np.flatnonzero(block_min == r1[row])
    first = hit[np.r_[True, row[hit][1:] != row[hit][:-1]]]
    j = (b[first] * _DISC_BLOCK + np.argmin(rho[first], axis=1)).reshape(s_count, nu)
    r1 = r1.reshape(s_count, nu)
    # the samples either side of each minimum, for the parabola (they may be in pruned blocks)
    side = np.stack([(j - 1) % nq, (j + 1) % nq])
    at = np.arange(s_count)[:, None]
    r0, r2 = _disc_radii(q[at, side, 0] - p[..., 0], q[at, side, 1] - p[..., 1],
                         n[..., 0], n[..., 1])
    with np.errstate(invalid="ignore"):  # inf - inf next to a contact with no disc: not used
        curv = r0 - 2 * r1 + r2
        ok = np.isfinite(curv) & (curv > 0)
        shift = np.where(ok, 0.5 * (r0 - r2) / np.where(ok, curv, 1.0), 0.0)
        radius = np.where(ok, r1 - 0.25 * (r0 - r2) * shift, r1)
    step = uq[1] - uq[0]
    return radius, p + radius[..., None] * n, np.mod(uq[j] + shift * step, 1.0)


def _double_normal(curve: BSpline, u1: float, u2: float) -> tuple[np.ndarray, bool]:
    """Newton's method for a double normal: (p1 - p2) . p1' = (p1 - p2) . p2' = 0."""
    # Two unknowns: the 2 x 2 Newton system in Python floats (LU with partial pivoting, as
    # LAPACK), the curve's values and derivatives at both parameters in one evaluation.
    x0, x1 = float(u1), float(u2)
    s0 = s1 = math.inf
    for _ in range(30):
        (pa, da, ea), (pb, db, eb) = _evaluate(curve, np.array([x0, x1]), (0, 1, 2)).transpose(1, 0, 2).tolist()
        wx, wy = pa[0] - pb[0], pa[1] - pb[1]
        g0, g1 = wx * da[0] + wy * da[1], wx * db[0] + wy * db[1]
        cross = da[0] * db[0] + da[1] * db[1]
        a00, a01 = da[0] * da[0] + da[1] * da[1] + wx * ea[0] + wy * ea[1], -cross
        a10, a11 = cross, -(db[0] * db[0] + db[1] * db[1]) + wx * eb[0] + wy * eb[1]
        r0, r1 = -g0, -g1
        if abs(a10) > abs(a00):  # pivot
            a00, a01, a10, a11, r0, r1 = a10, a11, a00, a01, r1, r0
        if a00 == 0.0:
            return np.array([x0, x1]), False
        f = a10 / a00
        a11 -= f * a01
        r1 -= f * r0
        if a11 == 0.0:
            return np.array([x0, x1]), False
        s1 = r1 / a11
        s0 = (r0 - a01 * s1) / a00
        n0 = x0 + min(max(s0, -0.01), 0.01)
        n1 = x1 + min(max(s1, -0.01), 0.01)
        if max(abs(s0), abs(s1)) < 1e-14:
            return np.mod(np.array([n0, n1]), 1.0), True
        if n0 == x0 and n1 == x1:  # a fixed point in floating point: every further step is this
            break
        x0, x1 = n0, n1
    return np.mod(np.array([x0, x1]), 1.0), bool(max(abs(s0), abs(s1)) < 1e-10)


def _in_intervals(u, intervals) -> np.ndarray:
    """Whether each u lies strictly inside any of the (a, b) parameter intervals (modulo 1)."""
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    out = np.zeros(u.shape, bool)
    for a, b in intervals:
        width = (b - a) % 1.0
        out |= ((u - a) % 1.0 > 0) & ((u - a) % 1.0 < width)
    return out


def _area_centroid(curve: BSpline) -> tuple[float, np.ndarray]:
    """Area and centroid of the region bounded by a closed counter-clockwise curve (Green)."""
    k = curve.k
    knots = np.unique(curve.t[k:-k])
    knots = knots[(knots >= 0) & (knots <= 1)]
    half = np.diff(knots) / 2
    x = ((knots[:-1] + knots[1:]) / 2)[:, None] + half[:, None] * _GL_X[None, :]
    w = (half[:, None] * _GL_W[None, :]).ravel()
    p, d = _evaluate(curve, x.ravel(), (0, 1))
    area = 0.5 * float(np.sum(w * (p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0])))
    cx = float(np.sum(w * p[:, 0] ** 2 * d[:, 1])) / (2 * area)
    cy = -float(np.sum(w * p[:, 1] ** 2 * d[:, 0])) / (2 * area)
    return area, np.array([cx, cy])


def _extents(curves: _CurveStack, which: np.ndarray, directions: np.ndarray, samples: np.ndarray):
    """(min, max) of curve(u) . direction and the two parameters, Newton-refined from samples:
    (S,), (S,), (S, 2) for the curves ``which`` of ``curves``, ``directions`` (S, 2).

    ``samples``: the curves at ``_SCAN_U`` (the disc scan's samples, (S, n, 2)). They only seed
    Newton, which then finds the extremes to round-off: seeded from these 1024 samples or from
    4096, 512 or 256 the extents of all sections of the bench cases agree to 1e-14 mm, so the
    scan's samples serve (the 4096 evaluations this took before were a third of the features'
    cost). Each curve's iteration stops on its own steps.
    """
    proj = np.einsum("snd,sd->sn", samples, directions)
    x = _SCAN_U[np.stack([np.argmin(proj, axis=1), np.argmax(proj, axis=1)], axis=1)]
    live = np.arange(len(x))  # the curves still iterating
    for _ in range(20):
        d = np.einsum("vsed,sd->vse", curves(x[live].ravel(), np.repeat(which[live], 2), (1, 2))
                      .reshape(2, len(live), 2, 2), directions[live])
        g, dg = d[0], d[1]
        step = np.where(dg != 0, -g / np.where(dg != 0, dg, 1.0), 0.0)
        new = x[live] + np.clip(step, -1e-3, 1e-3)
        # a fixed point in floating point (the rest repeats it), or converged
        stop = np.all(new == x[live], axis=1) | (np.max(np.abs(step), axis=1) < 1e-15)
        x[live] = new
        live = live[~stop]
        if not len(live):
            break
    x = np.mod(x, 1.0)
    values = np.einsum("sed,sd->se", curves(x.ravel(), np.repeat(which, 2))[0]
                       .reshape(len(x), 2, 2), directions)
    return values[:, 0], values[:, 1], x


def _edge(section: Section, name: str, gap_intervals) -> tuple[np.ndarray, float, str] | None:
    """(centre, radius, shape) of an edge from the curve at the edge part's data parameters."""
    lo, hi = section.part_range(name)
    sites = section.part_knots(name)
    # a gap inside the edge, or one that starts at a join (the edge may go on into it)
    touching = any(min(abs(x - y) % 1.0, 1.0 - abs(x - y) % 1.0) < 1e-12
                   for a, b in gap_intervals for x in (a, b) for y in (lo, hi))
    if len(sites) < 3 or touching or (
            gap_intervals and np.any(_in_intervals(np.linspace(lo, hi, 64), gap_intervals))):
        return None
    # the conic the fit found for this edge's points (section._split), else fitted here
    shape = section._parts.get((EDGE_SHAPE_KEY, name))
    pts = None
    if shape is None:
        pts = section.evaluate(sites)
        try:
            shape = edge_shape(pts)
        except FitError:
            return None
    if isinstance(shape, Circle):
        return np.asarray(shape.center), shape.radius, "circle"
    if pts is None:
        pts = section.evaluate(sites)
    mid = section.evaluate(np.array([(lo + hi) / 2]))[0]
    tip = pts[int(np.argmax(np.linalg.norm(pts - shape.center, axis=1)))] if len(pts) else mid
    return np.asarray(shape.center), _across(shape, tip), "ellipse"


def _disc_scans(sections, samples) -> list[tuple]:
    """The disc scan of each section, all in one (``_tangent_discs``): per section (suction-side
    contact parameters (unwrapped), radii, centres, other contacts); ``samples``: each curve at
    ``_SCAN_U``."""
    out = []
    # a few sections per scan: with more its arrays outgrow the CPU cache (the 40 sections of
    # bench/profile_repair.py: 31 ms one by one, 19 ms in scans of 8, 39 ms in one scan)
    for at in range(0, len(sections), _DISC_SECTIONS):
        chunk = sections[at:at + _DISC_SECTIONS]
        us = np.array([np.linspace(*s.part_range(SUCTION), _SCAN_CONTACTS) for s in chunk])
        scan = _tangent_discs([s.curve for s in chunk], np.mod(us, 1.0),
                              np.array(samples[at:at + _DISC_SECTIONS]), _SCAN_U)
        out += zip(us, *scan, strict=True)
    return out


def _max_thickness(section: Section, gap_intervals, discs):
    """(diameter, centre, direction, camber line or None) or None when not determined.

    ``discs``: the section's disc scan (``_disc_scans``)."""
    curve = section.curve
    us, radius, centres, other = discs
    camber = centres.copy()
    if section.part_names.index(SUCTION) == 3:  # the suction side runs TE -> LE
        camber = camber[::-1]
    inner = np.isfinite(radius)
    if not np.any(inner):
        return None
    i = int(np.argmax(np.where(inner, radius, -np.inf)))
    if gap_intervals:
        # the maximum must be interior to a sampled stretch: a bridge over a gap lies inside the
        # true outline, so a maximum next to it may only be the bridge's
        sampled = ~(_in_intervals(np.mod(us, 1.0), gap_intervals) | _in_intervals(other, gap_intervals))
        near = sampled[max(0, i - _MAX_NEIGHBOURS):i + _MAX_NEIGHBOURS + 1]
        if i < _MAX_NEIGHBOURS or i > len(us) - 1 - _MAX_NEIGHBOURS or not near.all():
            return None
    x, converged = _double_normal(curve, float(np.mod(us[i], 1.0)), float(other[i]))
    p = _evaluate(curve, x)[0]
    diameter = float(np.linalg.norm(p[0] - p[1]))
    centre = (p[0] + p[1]) / 2
    # a double normal is the largest inscribed circle only if no point of the curve is nearer
    # its centre than its radius (the scan's best disc is the fallback otherwise)
    nearest = float(project_points(curve, centre[None, :]).distance[0])
    if not converged or nearest < 0.5 * diameter * (1 - 1e-7) or diameter < 2 * radius[i] * (1 - 1e-3):
        centre, diameter = centres[i], 2 * float(radius[i])
        x = np.array([np.mod(us[i], 1.0), other[i]])
        p = _evaluate(curve, x)[0]
    if np.any(_in_intervals(x, gap_intervals)):
        return None
    # pressure -> suction: x[0] was scanned on the suction side
    direction = p[0] - p[1]
    direction /= np.linalg.norm(direction)
    if gap_intervals and np.any(_in_intervals(np.linspace(0, 1, 512, endpoint=False),
                                              gap_intervals)):
        camber = None
    return diameter, centre, direction, camber


def _features(sections, gap_intervals) -> list[Features]:
    """The features of each section, those with gaps (``gap_intervals``, one list per section)
    too; the disc scans and the extents of all together."""
    scans = np.array([_evaluate(s.curve, _SCAN_U)[0] for s in sections])  # seeds of the extent too
    discs = _disc_scans(sections, scans)
    curves = _CurveStack([s.curve for s in sections])
    out = [{} for _ in sections]
    chords = []  # (section, direction)
    for k, (s, gaps) in enumerate(zip(sections, gap_intervals, strict=True)):
        le = _edge(s, LEADING_EDGE, gaps)
        te = _edge(s, TRAILING_EDGE, gaps)
        if le is not None:
            out[k].update(le_center=le[0], le_radius=le[1], le_shape=le[2])
        if te is not None:
            out[k].update(te_center=te[0], te_radius=te[1], te_shape=te[2])
        if le is not None and te is not None and np.linalg.norm(te[0] - le[0]) > 0:
            direction = (te[0] - le[0]) / np.linalg.norm(te[0] - le[0])
            chords.append((k, direction))
            out[k].update(chord_direction=direction,
                          stagger_deg=math.degrees(math.atan2(direction[1], direction[0])))
    if chords:
        which = np.array([k for k, _ in chords])
        lo, hi, at = _extents(curves, which, np.array([d for _, d in chords]), scans[which])
        for k, length, x in zip(which, hi - lo, at, strict=True):
            if not np.any(_in_intervals(x, gap_intervals[k])):
                out[k].update(chord_length=length)
    for s, gaps, disc, o in zip(sections, gap_intervals, discs, out, strict=True):
        thickness = _max_thickness(s, gaps, disc)
        if thickness is not None:
            o.update(max_thickness=thickness[0], max_thickness_center=thickness[1],
                     max_thickness_direction=thickness[2], camber_line=thickness[3])
        if not gaps:
            area, centroid = _area_centroid(s.curve)
            o.update(area=area, centroid=centroid)
    return [Features(**o) for o in out]


def _gap_intervals(section: Section, gaps) -> list[tuple[float, float]]:
    m = len(section.points)
    out = []
    for i, j in gaps or ():
        i, j = int(i) % m, int(j) % m
        out.append((float(section.u[i]), float(section.u[j])))
    return out


def section_features(section: Section, *, gaps=None) -> Features:
    """Features of a section curve (fitted, or repaired by deformation).

    Parameters
    ----------
    section : Section
    gaps : iterable of (i, i + 1), optional
        Steps between ``section.points`` that bridge missing material (``find_gaps``); features
        that depend on the curve there are None. Default: an intact section.

    Returns
    -------
    Features

    Notes
    -----
    The edges are fitted to the curve at the edge parts' data parameters, which for a fitted
    section are the measured points themselves: on exact points of a circular edge the centre and
    radius are exact to round-off. The other features come from the curve, whose deviation from
    the measured shape (a few µm at CMM densities, see ``tests/test_section.py``) bounds their
    error.

    Examples
    --------
    >>> from bladerepair.section import fit_section
    >>> from bladerepair.synth import measure, preset
    >>> m = measure(preset("turbine"), [30.0], noise=0.0)
    >>> f = section_features(fit_section(m.points[:, :2]))
    >>> exact = m.sections[0].features()
    >>> f.le_shape, round(f.le_radius, 9) == round(exact.le_radius, 9)
    ('circle', True)
    >>> abs(f.max_thickness - exact.max_thickness) < 1e-3
    True
    """
    if not isinstance(section, Section):
        raise InputError(f"section_features needs a Section, got {type(section).__name__}")
    intervals = _gap_intervals(section, gaps)
    if intervals:
        return _features([section], [intervals])[0]
    return sections_features([section])[0]


def sections_features(sections) -> list[Features]:
    """``[section_features(s) for s in sections]``, the features not yet known computed
    together (the disc scans and the chord extents of all at once: ~2/3 of the time).

    Parameters
    ----------
    sections : sequence of Section
        Intact sections (no gaps).

    Returns
    -------
    list of Features

    Raises
    ------
    InputError
        Something other than a Section.
    """
    for s in sections:
        if not isinstance(s, Section):
            raise InputError(f"section_features needs a Section, got {type(s).__name__}")
    # An intact section's features are asked for several times (the reference of a chain, the
    # height prior's noses, sections.json): kept with the section, which is immutable.
    todo = list({id(s): s for s in sections if _FEATURES_KEY not in s._parts}.values())
    if todo:
        for s, f in zip(todo, _features(todo, [[]] * len(todo)), strict=True):
            s._parts[_FEATURES_KEY] = f
    return [s._parts[_FEATURES_KEY] for s in sections]


#: Key of the features in a Section's cache (a tuple: never a part name).
_FEATURES_KEY = ("features",)


#: Cosine of the largest angle between the chord direction (O1 -> O2) and the tips' direction for
#: which :func:`noses` takes the chord's (20 degrees).
_CHORD_AGREES = float(np.cos(np.radians(20.0)))


def noses(section: Section) -> tuple[float, float]:
    """Parameters of the two extreme points of a section along its chord direction (O1 -> O2):
    the leading- and trailing-edge noses, found without the joins (Newton on p'(u) . d = 0).

    Unlike the joins (the ends of the edge runs, which move by a point from section to section
    where an edge is probed with few points, or filled), the noses are the same physical places
    on every section: the corresponding points of a loft (``surface.loft``) and of the repair's
    height prior.
    """
    curve = section.curve
    n = 4000
    u = np.arange(n) / n
    ring = curve(u)
    # tip to tip: u = 0 (the leading edge's tip) to the point farthest from it
    tips = ring[int(np.argmax(np.linalg.norm(ring - ring[0], axis=1)))] - ring[0]
    tips /= np.linalg.norm(tips)
    d = section_features(section).chord_direction
    if d is None or float(np.dot(d, tips)) < _CHORD_AGREES:
        # no edge circles, or an edge circle that is no edge's (a blunt trailing edge's corners
        # fitted by a circle far off): the tips' direction
        d = tips
    d = np.asarray(d, dtype=np.float64) / np.linalg.norm(d)
    along = ring @ d
    # both noses' Newton iterations side by side (each stops on its own step), the curve's first
    # and second derivatives at both in one evaluation
    x = [float(u[int(np.argmin(along))]), float(u[int(np.argmax(along))])]
    active = [True, True]
    for _ in range(10):
        der = (_evaluate(curve, np.mod(x, 1.0), (1, 2)) @ d).tolist()
        for i in (0, 1):
            if active[i]:
                g, h = der[0][i], der[1][i]
                step = min(max(-g / h, -1.0 / n), 1.0 / n) if h != 0 else 0.0
                x[i] += step
                active[i] = abs(step) >= 1e-14
        if not any(active):
            break
    return x[0] % 1.0, x[1] % 1.0


def point_features(points2, gaps=None, *, leading_edge_near=None, exponent: float = 0.5) -> Features:
    """Features of the ordered points of a defective section (paper 5.1: Gamma' from its points).

    Parameters
    ----------
    points2 : (m, 2) float
        The sound points, in order round the section (``points2[order_points(points2)]``).
    gaps : iterable of (i, i + 1), optional
        The gaps between them (``find_gaps``, the default).
    leading_edge_near : (2,) float, optional
        A point near the leading edge (the reference section's O1): decides which end is the
        leading edge when an edge is missing or the two radii are alike.
    exponent : float
        Parameterisation of the interpolant through the points.

    Returns
    -------
    Features
        The closed quintic through the points bridges each gap; features that would be read off
        a bridge are None.

    Raises
    ------
    InputError
        Fewer than 10 points or bad values.
    FitError
        The points do not make a section (no sides between the edge runs).
    """
    p = _as_points2(points2, "points2")
    if len(p) < 10:
        raise InputError(f"a section needs at least 10 points, got {len(p)}")
    spine = _spine(p)
    t, _, _ = _camber_coordinates(p, spine)
    return _point_features(p, gaps, t, leading_edge_near=leading_edge_near, exponent=exponent)


def _point_features(p: np.ndarray, gaps, t: np.ndarray, *, leading_edge_near=None,
                    exponent: float = 0.5) -> Features:
    """``point_features`` with the points' camber coordinate t already known (the ordering
    computes it: ``section._order``), so the spine is not fitted a second time."""
    section, intervals = _point_section(p, gaps, t, leading_edge_near=leading_edge_near,
                                        exponent=exponent)
    return _features([section], [intervals])[0]


def _registrables(ps: list, gaps_list: list, ts: list) -> list:
    """Per section, whether ``_point_features(p, gaps, t)`` has a feature to register it by
    (both edge circles, which the chord direction needs too, or the maximum thickness), or the
    exception (one of ``section._FIT_ERRORS``) it raises; the sections' splits batched. The
    thickness is only measured when an edge is missing, the chord and the area never."""
    out = []
    for item in _point_sections(ps, gaps_list, ts):
        try:
            out.append(_registrable(*_raised(item)))
        except _FIT_ERRORS as error:
            out.append(error)
    return out


def _registrable(section: Section, intervals) -> bool:
    """:func:`_registrables`'s answer for one section and its gaps' parameter intervals."""
    if all(_edge(section, name, intervals) is not None for name in (LEADING_EDGE, TRAILING_EDGE)):
        return True
    scan = _evaluate(section.curve, _SCAN_U)[0]
    return _max_thickness(section, intervals, _disc_scans([section], [scan])[0]) is not None


def _point_section(p: np.ndarray, gaps, t: np.ndarray, *, leading_edge_near=None,
                   exponent: float = 0.5) -> tuple[Section, list[tuple[float, float]]]:
    """The section through ordered points of a defective section and its gaps' parameter
    intervals (``_point_features``)."""
    return _raised(_point_sections([p], [gaps], [t], leading_edge_near=[leading_edge_near],
                                   exponent=exponent)[0])


def _point_sections(ps: list, gaps_list: list, ts: list, *, leading_edge_near=None,
                    exponent: float = 0.5) -> list:
    """:func:`_point_section` of many sections at once, their splits batched
    (``section._split_sections``): per section its (Section, gap intervals) or the exception
    (one of ``section._FIT_ERRORS``) it raises."""
    near = [None] * len(ps) if leading_edge_near is None else list(leading_edge_near)
    results, jobs = [None] * len(ps), []
    for k, (p, gaps) in enumerate(zip(ps, gaps_list, strict=True)):
        try:
            p = _as_points2(p, "points2")
            if len(p) < 10:
                raise InputError(f"a section needs at least 10 points, got {len(p)}")
        except _FIT_ERRORS as error:
            results[k] = error
            continue
        jobs.append((k, p, find_gaps(p) if gaps is None else [(int(i), int(j)) for i, j in gaps]))
    splits = _split_sections([p for _, p, _ in jobs],
                             [np.asarray(ts[k], dtype=np.float64) for k, _, _ in jobs],
                             [gaps for _, _, gaps in jobs], heights=[0.0] * len(jobs),
                             exponent=exponent, leading_edge_near=[near[k] for k, _, _ in jobs])
    for (k, p, gaps), split in zip(jobs, splits, strict=True):
        try:
            section, shift = _raised(split)
            m = len(p)
            results[k] = (section, _gap_intervals(section, [((i - shift) % m, (j - shift) % m)
                                                            for i, j in gaps]))
        except _FIT_ERRORS as error:
            results[k] = error
    return results
