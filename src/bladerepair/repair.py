"""The section-by-section repair driver (Lyu et al. 2017, sections 5-7).

Data flow, one way::

    Measurement -> ordered 2D points per section -> status (given or detected)
      -> intact sections fitted (closed four-part quintics)
      -> each defective band repaired from the intact section below it upwards and from the one above
         it downwards, each repaired section the reference for the next (register, then deform)
      -> between intact sections (``prior="loft"``, default): the gaps filled with points of the
         height trend of the intact sections either side (``_HeightPrior``), the section
         interpolated through measured + fill points; (``prior="chains"``) the two chains blended
         by height and deformed; the chains' disagreement is the band's uncertainty
      -> RepairResult (final Section per input section, numbers for the summary)

A band reaching the tip or the root has intact sections on one side only. Its chain from that
side is the result where the deformation reaches across the gap and no edge's nose is missing
(no uncertainty estimate); elsewhere the gaps are filled from the height trend of the intact
sections on that side, extrapolated (``_end_priors``), and an extrapolated edge is said to be
unchecked (a warning; no uncertainty estimate there).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import BSpline

from bladerepair import bspline
from bladerepair.checks import _id_list, _local_spacing, _span, span_limit
from bladerepair.deformation import DEFAULT_MODE, DeformMode, crowded_knots, deform, insert_knots
from bladerepair.density import DensityBounds, point_bounds
from bladerepair.errors import BladeRepairError, FitError, InputError, RegistrationError
from bladerepair.features import _point_features, noses, section_features, sections_features
from bladerepair.io.measurement import Measurement
from bladerepair.registration import precise_register, register
from bladerepair.section import (
    Frame,
    Section,
    _as_points2,
    _camber_coordinates,
    _fit_ordered_sections,
    _order,
    _order_sections,
    defect_gaps,
    find_gaps,
    fit_section,
    nearest_intact,
)
from bladerepair.tolerances import Tolerances

__all__ = ["RepairResult", "SectionRepair", "detect_defective", "repair_blade"]

INTACT, DEFECTIVE, REPAIRED = "intact", "defective", "repaired"
#: How a section's final curve was made (:attr:`SectionRepair.method`).
INTERPOLATED, FILLED, DEFORMED = "interpolated", "height prior", "deformed"


@dataclass(frozen=True, slots=True)
class SectionRepair:
    """The outcome for one input section.

    Attributes
    ----------
    section_id : int
        Id from the measurement file.
    status : str
        ``"intact"`` (interpolated from its own points) or ``"repaired"``.
    height : float
        Position along the stacking axis (mm).
    section : Section
        The final closed section curve.
    measured : (m, 2) float
        The measured points, ordered along the section, in the blade frame's plane coordinates.
    reference_id : int or None
        The section this one was deformed from (the lower one for a two-way repair); for a
        section filled from the height prior, the intact section below it (above it, for a band
        at the root).
    registration_rms : float or None
        RMS distance of the measured points from the registered reference (mm); for a section
        filled from the height prior, from the prior (in the blade frame, not moved).
    max_residual : float
        Largest distance of the final curve from the measured points (mm).
    iterations : int or None
        Deformation iterations (0 for a section filled from the height prior: none run).
    uncertainty : float or None
        Estimated error in the gap (mm). Height-prior fill: the largest miss of the fill's
        predictor at the held-out measured points next to the gap ends (:func:`_offset_trend`);
        chains: the largest distance between the upward and downward repairs. None for a band
        repaired by its one chain, and for an edge extrapolated at the root or tip (the hold-out
        points do not see it; a warning says so).
    density : DensityBounds or None
        The point-density window of the part carrying the defect.
    density_points : int or None
        Measured points on that part.
    defect_part : str or None
        Name of the part carrying the defect (or the nearest one for an intact section).
    gaps : tuple of (float, float)
        Parameter intervals of the final curve that carry no measured point (the repaired stretch).
    method : str
        How the final curve was made: ``"interpolated"`` (intact), ``"height prior"`` (gaps
        filled from the intact sections' height trend) or ``"deformed"`` (a reference registered
        and deformed through the measured points, the paper's method).
    references : tuple of int
        Ids of the sections the repair came from (the prior's sections, or the chains' starts).
    """

    section_id: int
    status: str
    height: float
    section: Section
    measured: np.ndarray
    reference_id: int | None = None
    registration_rms: float | None = None
    max_residual: float = 0.0
    iterations: int | None = None
    uncertainty: float | None = None
    density: DensityBounds | None = None
    density_points: int | None = None
    defect_part: str | None = None
    gaps: tuple = ()
    method: str = "interpolated"
    references: tuple = ()


@dataclass(frozen=True, slots=True)
class RepairResult:
    """All sections of a repaired blade, in ascending section id.

    Attributes
    ----------
    frame : Frame
        The blade frame (stacking axis and in-plane axes).
    sections : tuple of SectionRepair
    mode : DeformMode
    status_detected : bool
        True when the file had no ``status`` column and the defective sections were detected.
    timings : dict
        Wall time per stage (s).
    messages : tuple of str
        What the user should know (detected defects, density warnings).
    """

    frame: Frame
    sections: tuple
    mode: DeformMode
    status_detected: bool
    timings: dict = field(default_factory=dict)
    messages: tuple = ()

    @property
    def repaired(self) -> tuple:
        """The repaired sections."""
        return tuple(s for s in self.sections if s.status == REPAIRED)


def detect_defective(ordered: list[np.ndarray], *, ratio: float = 3.0) -> np.ndarray:
    """Which sections have a gap that their neighbours do not have.

    A section's gap score is its largest spacing between consecutive ordered points divided by its
    median spacing. A CMM program probes every section alike, so an intact section's score is that of
    its neighbours; a defective one leaves out a stretch, so its score jumps. A section is called
    defective when its score exceeds ``ratio`` and twice the median score of the blade.

    Parameters
    ----------
    ordered : list of (m_i, 2) float
        Each section's points in order round the section.

    Returns
    -------
    (S,) bool
    """
    scores = np.empty(len(ordered))
    for i, pts in enumerate(ordered):
        step = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
        scores[i] = step.max() / np.median(step)
    return (scores > ratio) & (scores > 2.0 * np.median(scores))


def _gap_intervals(u: np.ndarray, gaps) -> tuple:
    """Parameter intervals between the measured points that bound each gap, from the points'
    parameters ``u`` on the section's curve (their projections)."""
    return tuple((float(u[i]), float(u[j])) for i, j in gaps)


def _interval_midpoint(a: float, b: float) -> float:
    return (a + ((b - a) % 1.0) / 2.0) % 1.0


def _part_at(section: Section, u: float) -> str:
    for name in section.part_names:
        lo, hi = section.part_range(name)
        if (u - lo) % 1.0 <= (hi - lo) % 1.0 or hi - lo >= 1.0:
            return name
    return section.part_names[0]


def _count_on_part(section: Section, points: np.ndarray, u: np.ndarray, name: str) -> int:
    """The paper's m for a part: points it would hold at the measured spacing, gap included.

    Section 4 of the paper counts m points "taken on curve l at equal intervals"; a defective
    section lacks those in its gap, so m is the part length over the median spacing of the points
    that do lie on it (``u``: their parameters on the section's curve), plus one.
    """
    lo, hi = section.part_range(name)
    on = points[(u - lo) % 1.0 <= (hi - lo) % 1.0 + 1e-12]
    if len(on) < 2:
        return len(on)
    spacing = float(np.median(np.linalg.norm(np.diff(on, axis=0), axis=1)))
    return int(round(section.part_length(name) / spacing)) + 1


def _refit_to_knots(target, curve_b) -> np.ndarray:
    """Control points in ``target``'s knot space of the curve ``curve_b`` (least squares).

    Dense samples of ``target`` are paired with their closest points on ``curve_b``; the fit is then
    an ordinary least-squares solve in the basis of ``target``. It lets two chains with different
    knots be blended control point by control point.
    """
    n_c = bspline.n_control_points(target)
    u = np.linspace(0.0, 1.0, 8 * n_c, endpoint=False)
    foot = bspline.project_points(curve_b, target(u)).foot
    basis = bspline.basis_matrix(target, u)
    return np.linalg.lstsq(basis, foot, rcond=None)[0]


def _chain(references: Section, band_points, band_features, *, mode, tol):
    """Repair a run of defective sections, each repaired one the reference for the next.

    Before each deformation the reference gets a knot half-way between every two measured points
    that fall in one of its knot spans (``deformation.crowded_knots``; knot insertion leaves the
    curve unchanged): a section measured more densely somewhere than its reference (the plan's
    counts change with the part lengths, and a repaired reference keeps the knots of the intact
    section it came from) is otherwise more constraints than control points there -- a FitError
    on the fan preset, a nearly singular solve elsewhere. The section keeps its joins and parts
    (the old knots are all kept).
    """
    out = []
    ref = references
    ref_feat = section_features(ref)
    for pts, feat in zip(band_points, band_features, strict=True):
        reg = register(ref.curve, ref_feat, pts, feat, tol=tol)
        moved = reg.apply_curve(ref.curve)
        new_knots = crowded_knots(moved, pts)
        if len(new_knots):
            ref = Section(insert_knots(ref.curve, new_knots), ref.joins, ref.part_names,
                          ref.height, ref.points, ref.u, ref.join_index)
            moved = reg.apply_curve(ref.curve)
        result = deform(moved, pts, mode=mode, tol=tol)
        ref = ref.with_curve(result.curve, points=pts)
        out.append((ref, reg, result))
        if len(out) < len(band_points):  # the next section's reference (none after the last)
            ref_feat = section_features(ref)
    return out


#: Fill points per measured spacing in a gap filled from the height prior (see :func:`_prior_fill`).
PRIOR_FILL_DENSITY = 3
#: Intact sections on each side of a band that the height prior fits (a least-squares cubic in
#: height through 3 + 3; through 2 + 2, the interpolating cubic, the intact sections' probe noise
#: reached the gap amplified ~6x on the bench's NACA-thickness blades; see :class:`_HeightPrior`).
PRIOR_SECTIONS_PER_SIDE = 3
#: A band at the root or the tip whose chain cannot serve (a gap beyond its reach, an edge gone)
#: is filled from the height trend of the intact sections on its one side, extrapolated: the
#: least-squares polynomials (intact sections nearest it, degree) tried, each registered onto the
#: measured points near the gaps; each section takes the one whose fill predicts its held-out
#: measured points best (see :func:`_end_priors`).
END_PRIOR_CANDIDATES = ((1, 0), (2, 1), (3, 1), (4, 2))
#: A height prior between intact sections that misses a section's measured points by more than
#: this (mm, RMS) is registered onto those near its gaps before it fills them, and the band gets
#: a warning (:func:`_far_prior_message`). Measured on ``bench/bench_foreign.py``'s blades with
#: only the root and tip sections intact, 100 mm apart (5 and 6 sections, 2 µm): the prior missed
#: the defective sections by 0.50-0.88 mm (the sections 10-25 mm apart: 3.6-12.6 µm), the offset
#: trend could not be fitted on half of them and their side gaps came out 0.75-1.08 mm off, with
#: no word; registered, 12.2-18.3 µm, and the leading edge 125-259 µm where it was 444-761.
PRIOR_MISS = 0.05
#: Corresponding points per side (nose to nose) of the height prior.
_PRIOR_SAMPLES = 300


class _HeightPrior:
    """The blade's height trend through intact sections: the section predicted at any height.

    Each intact section is sampled at the same fractions of arc length along each side, from one
    nose to the other (:func:`bladerepair.features.noses`; fractions denser near the noses);
    corresponding samples are fitted in height by a cubic, least squares where there are more than
    4 sections (3 + 3), else the polynomial through them (cubic with 2 + 2, linear with 1 + 1), and
    the predicted samples interpolated by a closed quintic.

    Least squares through 3 + 3 rather than the cubic through 2 + 2: the intact sections' curves
    carry their probe noise, which the interpolating cubic passes on amplified. Measured
    (``bench/bench_repair.py``, 1 µm noise, largest gap error): on the side bands 2.2-3.9 µm
    against 3.3-4.3 (4 of 6 better, 2 worse by 0.1 µm); across the leading edge compressor /
    turbine / fan 18.6 / 23.6 / 34.2 against 17.0 / 26.3 / 29.3 (the fan's edge changes faster in
    height than a cubic through 6 sections follows); on ``bench/bench_foreign.py``'s blades (2 µm,
    seed 1) 7.4 / 12.4 / 13.8 against 11.7 / 13.6 / 18.3 µm (pressure / suction / leading edge).

    Why not ``surface.loft``: its correspondence runs between the joins, which move by a point from
    section to section when the edge runs are found in 5 µm noise, and the side names can flip
    there; measured at 5 µm noise the loft's prediction was 160-390 µm off at the turbine's
    leading edge, this one 17-25 µm (at 1 µm the two agree to 0.2 µm). The noses are matched to
    the first section's by position, so a section whose edges are labelled the other way round
    still lines up.
    """

    def __init__(self, sections, degree: int | None = None, registered: bool = False,
                 sources: tuple = ()):
        self.degree = degree
        self.registered = registered
        self.sources = sources  # the sections' indices in the blade, for the summary
        k = np.arange(_PRIOR_SAMPLES) / _PRIOR_SAMPLES
        fractions = 0.5 * (k + 0.5 * (1.0 - np.cos(np.pi * k)))  # half even, half cosine
        self.heights = np.array([s.height for s in sections], dtype=np.float64)
        sections_features(sections)  # their features (the noses' chord directions) in one go
        ends = [noses(s) for s in sections]
        first = sections[0].curve(np.array(ends[0]))
        samples = []
        for s, (a, b) in zip(sections, ends, strict=True):
            pa, pb = s.curve(np.array([a, b]))
            if np.linalg.norm(pa - first[0]) > np.linalg.norm(pa - first[1]):
                a, b = b, a
            sides = ((a, b + (b < a)), (b, a + (a < b)))
            u = np.concatenate([np.interp(fractions * cum[-1], cum, grid) for grid, cum in
                                (_arc_table(s.curve, lo, hi, 4001) for lo, hi in sides)])
            samples.append(s.curve(np.mod(u, 1.0)))  # both sides, one after the other
        self.samples = np.array(samples)

    def __call__(self, height: float) -> BSpline:
        h = self.heights
        if len(h) == 1:  # the section itself (resampled)
            w = np.ones(1)
        elif self.degree is not None or len(h) > 4:  # least squares, centred and scaled heights
            d = 3 if self.degree is None else min(self.degree, len(h) - 1)
            x = (h - h.mean()) / np.ptp(h)
            w = (np.vander([(height - h.mean()) / np.ptp(h)], d + 1)[0]
                 @ np.linalg.pinv(np.vander(x, d + 1)))
        else:
            w = np.array([np.prod([(height - h[j]) / (h[i] - h[j]) for j in range(len(h)) if j != i])
                          for i in range(len(h))])
        return bspline.interpolate_closed(np.einsum("s,snd->nd", w, self.samples))


#: Largest turning of the tangent between two fill points (rad): the fill follows an edge arc
#: however small its radius (see :func:`_prior_fill`).
FILL_ANGLE = np.radians(5.0)
#: Measured points on each side of a gap whose offsets from the prior fit its trend across the gap.
TREND_POINTS = 6
#: Measured points next to each end of a gap held out to choose the trend (cross-validation).
TREND_HOLDOUT = 3
#: ... and at least the points within this many gap lengths of the gap's end, where the section is
#: measured more densely than that (see :func:`_offset_trend`).
TREND_REACH = 0.35


def _unit_normals(curve, u: np.ndarray) -> np.ndarray:
    d1 = bspline._evaluate(curve, np.mod(u, 1.0), (1,))[0]
    return np.column_stack([d1[:, 1], -d1[:, 0]]) / np.linalg.norm(d1, axis=1)[:, None]


def _arc_table(curve, lo: float, hi: float, n: int = 8001):
    """(u grid, cumulative arc length) of a closed curve from ``lo`` to ``hi`` (hi > lo, unwrapped)."""
    grid = np.linspace(lo, hi, n)
    # the power form: 2x faster than scipy's derivative on thousands of points (same to 1e-14)
    speed = np.linalg.norm(bspline._evaluate(curve, np.mod(grid, 1.0), (1,))[0], axis=1)
    return grid, np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])


def _offset_trend(prior, points, feet, i: int, j: int):
    """The measured points' normal offsets from ``prior`` carried across the gap between points
    ``i`` and ``j``: (a function of the prior's parameter, or None where the prior is kept as is;
    the largest hold-out miss of the predictor chosen (mm), or None where too few points).

    The prior (the intact sections' height trend) is off the true section by a field that is
    smooth along the curve, and the sound stretch either side of the gap samples it. A cubic in
    arc length through the offsets of :data:`TREND_POINTS` points on each side predicts it in the
    gap -- or amplifies noise and the field's own wiggles: which one is decided by the data.
    :data:`TREND_HOLDOUT` points next to each gap end are hidden, predicted by the cubic through
    the points beyond them and by the bare prior (offset 0), and the cubic is used only if it
    predicts them better. Measured (``bench/bench_repair.py``, 6-section bands, l / l0 = 3.5,
    1 µm noise): the cubic was chosen on the fan, whose prior is 5-11 µm off in the gap, and
    brought its largest gap error from 4.5 / 10.9 to 3.3 / 3.6 µm (pressure / suction); on the
    compressor and turbine, where the prior is within 3-4 µm, the holdout kept the prior in
    all but one of 36 sections. Always using the cubic was worse there (3.5 -> 5.3 µm); a
    straight line between the gap ends, worse on four presets of six. The hold-out miss of the
    chosen predictor is the fill's error estimate (:attr:`SectionRepair.uncertainty`).

    A dense scan has more points than that within a short reach: each side takes at least the
    points within :data:`TREND_REACH` gap lengths (arc length of the prior across the gap) of its
    end, and holds out the same share of them. With 10 points a side the cubic through a dense
    scan's points spanned 0.3-1 mm of a 10-13 mm gap and carried their noise across it amplified:
    on ``bench/bench_foreign.py``'s blades at 2 µm noise and 1120 points a section the gap was
    26-36 µm off (7-12 µm at 140 points); with the reach 0.35, 7.4-8.7 µm (0.5 and 1.0: about
    the same dense). At 140 points 10 points reach about as far: 0.35 keeps the old trend there,
    while 0.5 moved the bench's medians both ways (pressure 4.2 / 8.4 -> 3.7 / 7.4, suction
    3.6 / 6.5 -> 3.9 / 8.0 µm at 1 / 2 µm). The paper's density (at most 2k + 1 points per defect
    length) puts 10 points over at least one gap length, so there nothing changes.
    """
    m = len(points)
    span = (j - i) % m  # 1 for a gap between neighbours in the closed order
    side = TREND_POINTS + TREND_HOLDOUT + 1
    if m < 2 * side + 2:
        return None, None
    # each side's points: at least `side`, and as many as lie within TREND_REACH gap lengths
    lo = feet[i]
    gap = _arc_table(prior, lo, lo + (feet[j] - lo) % 1.0, 401)[1][-1]
    room = (m - span - 1) // 2  # the two sides may not meet round the section
    n_b, n_a = (min(room, max(side, _within(points, end, sign, TREND_REACH * gap, room + 1)))
                for end, sign in ((i, -1), (j, 1)))
    if min(n_b, n_a) < side:
        return None, None
    idx = np.r_[np.arange(i - n_b + 1, i + 1), np.arange(j, j + n_a)] % m
    start = feet[idx[0]]
    u = start + (feet[idx] - start) % 1.0
    if np.any(np.diff(u) <= 0):
        return None, None
    grid, cum = _arc_table(prior, start, u[-1], 2001)
    t = np.interp(u, grid, cum)
    off = np.einsum("ij,ij->i", points[idx] - prior(np.mod(u, 1.0)), _unit_normals(prior, u))
    # the held-out points next to the gap ends (TREND_HOLDOUT of `side`, the same share of more)
    h_b, h_a = (max(TREND_HOLDOUT, round(n * TREND_HOLDOUT / side)) for n in (n_b, n_a))
    near = np.r_[n_b - h_b:n_b + h_a]
    far = np.r_[:n_b - h_b, n_b + h_a:n_b + n_a]
    cubic = np.polynomial.Polynomial.fit(t[far], off[far], 3)
    miss = cubic(t[near]) - off[near]
    if np.mean(miss**2) >= np.mean(off[near] ** 2):
        return None, float(np.abs(off[near]).max())
    used = np.r_[h_b:n_b + n_a - h_a]  # the points nearest the gap, held-out ones included
    trend = np.polynomial.Polynomial.fit(t[used], off[used], 3)
    return (lambda uu: trend(np.interp(start + (uu - start) % 1.0, grid, cum)),
            float(np.abs(miss).max()))


def _prior_fill(prior, points: np.ndarray, gaps, *, density: int = PRIOR_FILL_DENSITY,
                neighbours: int = 4, feet: np.ndarray | None = None):
    """Points of ``prior`` in each gap of the ordered measured ``points``, corrected by the
    measured points' offset trend (:func:`_offset_trend`): (one (n_g, 2) array per gap, in order
    along it; the largest hold-out miss of the fill's predictor over the gaps (mm), None if no
    gap could be tested).

    Spacing: ``density`` fill points per measured spacing next to the gap (the median of the
    ``neighbours`` spacings on each side), and at most :data:`FILL_ANGLE` of tangent turning
    between two fill points. Measured on the three presets: by arc length alone the fill put one
    point on the compressor's 0.2 mm leading-edge arc, and a 9.5 mm leading-edge gap came out
    93 µm off (fan 175 µm), though the prior itself was within 17 µm there; with the turning bound
    17 / 26 / 29 µm (compressor / turbine / fan), the interpolation error of the measured density
    itself at an edge (the section measured whole: 17 / 25 / 12-22 µm). On the sides density 3
    is as close as the prior: density 1 leaves 37 µm at the compressor's leading edge, 2 5-6 µm.
    ``feet``: the points' parameters on ``prior`` if already projected.
    """
    m = len(points)
    if feet is None:
        feet = bspline.project_points(prior, points).u
    out, misses = [], []
    for i, j in gaps:
        before = points[np.arange(i - neighbours, i + 1) % m]
        after = points[np.arange(j, j + neighbours + 1) % m]
        spacing = float(np.median(np.r_[np.linalg.norm(np.diff(before, axis=0), axis=1),
                                        np.linalg.norm(np.diff(after, axis=0), axis=1)]))
        lo = feet[i]
        grid = lo + (feet[j] - lo) % 1.0 * np.linspace(0.0, 1.0, 8001)
        d1, d2 = bspline._evaluate(prior, np.mod(grid, 1.0), (1, 2))  # one pass for both
        speed = np.linalg.norm(d1, axis=1)
        turning = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**2  # |dtheta / du|
        rate = speed * density / spacing + turning / FILL_ANGLE  # fill points per unit u
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(grid))])
        count = max(2, int(np.ceil(cum[-1])))
        u = np.mod(np.interp(cum[-1] * np.arange(1, count) / count, cum, grid), 1.0)
        fill = prior(u)
        trend, miss = _offset_trend(prior, points, feet, i, j)
        if trend is not None:
            fill = fill + trend(u)[:, None] * _unit_normals(prior, u)
        out.append(fill)
        if miss is not None:
            misses.append(miss)
    return out, (max(misses) if misses else None)


def _loft_points(prior, points, camber, spine, gaps, height):
    """The ordered measured points with the height prior's points in their gaps, for
    ``prior="loft"`` of :func:`repair_blade`: (points, their camber coordinates, RMS distance of
    the measured points from the prior (mm), the fill's hold-out miss (mm) or None); None where
    the prior gives none. ``camber``, ``spine``: the points' camber coordinates and the rough
    camber line of their ordering (``section._order``); the fill goes into the gaps in its own
    order and gets coordinates along the same line, so the points are not ordered again."""
    if prior is None or not gaps:
        return None
    try:
        curve = prior(height)
        if prior.registered:  # extrapolated: moved onto the measured points near the gaps
            curve = precise_register(curve, points[_near_gaps(points, gaps)]).apply_curve(curve)
        foot = bspline.project_points(curve, points)
        if not prior.registered and np.sqrt(np.mean(foot.distance ** 2)) > PRIOR_MISS:
            # the intact sections far apart (or the blade twisting fast): their trend misses the
            # section; moved onto its measured points near the gaps, as an extrapolated one is
            curve = precise_register(curve, points[_near_gaps(points, gaps)]).apply_curve(curve)
            foot = bspline.project_points(curve, points)
        fills, miss = _prior_fill(curve, points, gaps, feet=foot.u)
        rms = float(np.sqrt(np.mean(foot.distance ** 2)))
        after = [i % len(points) + 1 for i, _ in gaps]  # each gap's fill follows its point i
        cut = np.argsort(after, kind="stable")
        pieces, t_pieces, start = [], [], 0
        for g in cut:
            pieces += [points[start:after[g]], fills[g]]
            t_pieces += [camber[start:after[g]], _camber_coordinates(fills[g], spine)[0]]
            start = after[g]
        merged = np.vstack(pieces + [points[start:]])
        t = np.concatenate(t_pieces + [camber[start:]])
    except (BladeRepairError, np.linalg.LinAlgError, ValueError):
        return None
    return merged, t, rms, miss


def _loft_fill(prior, rows, *, exponent, tol) -> list:
    """Sections interpolated through their ordered measured points and the height prior's points
    in their gaps (:func:`_loft_points`), all fitted together: per row (points, camber, spine,
    gaps, height, leading_edge_near) of a band, (Section, RMS distance of the measured points
    from the prior (mm), the fill's hold-out miss (mm) or None, the prior used), or None if the
    fill or the fit fails. ``prior``: one :class:`_HeightPrior` or a list of candidates, of
    which each row takes the one whose fill's hold-out miss is smallest."""
    candidates = prior if isinstance(prior, list) else [prior]
    filled = []
    for row in rows:
        options = [(*f, p) for f, p in ((_loft_points(p, *row[:5]), p) for p in candidates)
                   if f is not None]
        filled.append(min(options, key=lambda f: (np.inf if f[3] is None else f[3], f[2]))
                      if options else None)
    todo = [k for k, f in enumerate(filled) if f is not None]
    fits = _fit_ordered_sections([filled[k][0] for k in todo], [filled[k][1] for k in todo],
                                 [rows[k][4] for k in todo], exponent=exponent, tol=tol,
                                 leading_edge_near=[rows[k][5] for k in todo])
    out = [None] * len(rows)
    for k, fit in zip(todo, fits, strict=True):
        if not isinstance(fit, Exception):
            out[k] = (fit, *filled[k][2:])
    return out


def _near_gaps(points: np.ndarray, gaps, reach: float = 2.0) -> np.ndarray:
    """Indices of the ordered ``points`` within ``reach`` gap chords (at least 10 points) of a
    gap end, walking along the section away from the gap."""
    m = len(points)
    keep = np.zeros(m, dtype=bool)
    for i, j in gaps:
        chord = float(np.linalg.norm(points[j] - points[i]))
        for end, sign in ((i, -1), (j, 1)):
            n = min(m // 2, max(10, _within(points, end, sign, reach * chord, m // 2)))
            keep[(end + sign * np.arange(n)) % m] = True
    return np.flatnonzero(keep)


def _within(points: np.ndarray, end: int, sign: int, distance: float, limit: int) -> int:
    """How many of the ordered ``points`` from ``end`` on (itself included, ``sign`` the way
    round, at most ``limit``) lie within ``distance`` of it along the polygon."""
    idx = (end + sign * np.arange(limit)) % len(points)
    walked = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points[idx], axis=0), axis=1))]
    return int(np.searchsorted(walked, distance))


def _intact_side(defective, i: int, j: int) -> list[int]:
    """The intact sections beyond the band ``i..j`` on its one intact side, nearest first."""
    intact = np.flatnonzero(~np.asarray(defective))
    side = intact[intact < i][::-1] if j == len(defective) - 1 else intact[intact > j]
    return [int(c) for c in side]


def _end_priors(sections, side) -> list:
    """The candidate extrapolating height priors of a band at the root or tip
    (:data:`END_PRIOR_CANDIDATES`, each registered onto the measured points near the gaps).

    Measured (``bench/bench_foreign.py``, bands of 3 at the tip and root, 2 µm noise): the side
    gaps were beyond the chain's reach (refused, 8 of 8 runs); filled, 7.6-27.0 µm. The leading
    edge: the chains 702 / 233 µm at the root and 2620 µm at the tip, without a word, or refused;
    filled, 144 µm at the root and 335 / 476 µm at the tip, with the warning. On the presets'
    2-section leading-edge bands at the root and tip (1 µm): compressor 38 / 51 -> 22 / 95 µm,
    turbine 66 / 49 -> 9 / 14, fan 929 / 383 -> 185 / 110. No one candidate wins: at the tip the
    line through 3 sections was 13-21 µm on the sides where the quadratic through 4 was 46-82,
    and 1129 µm across the edge where the quadratic was 115. The registration uses the measured
    points near the gaps (:func:`_near_gaps`): onto all of them (the whole section) the tip's
    edge was 115 / 708 µm and the root's 644 / 352, the sides the same within 3 µm. Where the
    chain reaches, it is kept:
    ``bench/bench_repair.py``'s tip bands (pressure, within reach) were 8.8 / 16.8 / 53.5 µm by
    the chain and 38.4 / 27.2 / 30.7 filled from these (compressor / turbine / fan).
    """
    out = []
    for n_sec, degree in END_PRIOR_CANDIDATES:
        if len(side) < n_sec:
            continue
        use = tuple(sorted(side[:n_sec]))
        try:
            out.append(_HeightPrior([sections[c] for c in use], degree=degree, registered=True,
                                    sources=use))
        except (BladeRepairError, np.linalg.LinAlgError, ValueError):
            pass
    return out


#: Measured: the largest error of an extrapolated edge and how far beyond the last intact section
#: (``bench/bench_foreign.py``'s leading-edge bands at the tip, 335 and 476 µm at 31 and 33 mm, and
#: at the root, 144 µm at 33 mm; the presets' 2-section bands at the root and tip, 9-185 µm at
#: 8-47 mm; the turbine's 3-section tip band, 16 µm at 12.5 mm; ``tests/test_repair.py``'s, 27 µm
#: at 17.5 mm).
_EXTRAPOLATED_EDGE = "9-476 µm off at 8-47 mm"


def _edges_in_gaps(section: Section, gaps) -> list[str]:
    """The edges (``"leading_edge"``, ``"trailing_edge"``) whose nose (the middle of the edge
    part) lies in one of the parameter intervals ``gaps`` of ``section``."""
    return [name for name in ("leading_edge", "trailing_edge")
            if any((_interval_midpoint(*section.part_range(name)) - lo) % 1.0
                   < (hi - lo) % 1.0 for lo, hi in gaps)]


#: A chain repairs a band at the root or tip only where each gap is within this fraction of the
#: deformation's reach (:func:`bladerepair.checks.span_limit`; the result check refuses beyond it,
#: measured on the final curve, which the fill's curve only approximates).
CHAIN_REACH = 0.8


def _chain_reaches(curve, points: np.ndarray, gaps, intervals) -> bool:
    """Whether the deformation of a chain reaches across every gap of a section from the sound
    points either side: each gap's arc length on ``curve`` within :data:`CHAIN_REACH` of
    :func:`bladerepair.checks.span_limit` of the local spacing."""
    return all(bspline.arc_length(curve, lo, lo + (hi - lo) % 1.0)
               <= CHAIN_REACH * span_limit(_local_spacing(points, i, j))
               for (i, j), (lo, hi) in zip(gaps, intervals, strict=True))


def _extrapolation_message(band: list, side: list) -> str | None:
    """The warning for a band at the root or tip filled from the extrapolated height trend
    whose gaps take in an edge's nose, or None: the fill's hold-out check sees the measured
    points next to the gaps, not the extrapolated nose."""
    edges = sorted({name.replace("_", " ") for rep in band
                    for name in _edges_in_gaps(rep.section, rep.gaps)})
    if not edges:
        return None
    used = sorted({c for rep in band for c in rep.references})
    reach = max(abs(rep.height - side[0].height) for rep in band)
    where = "tip" if band[0].height > side[0].height else "root"
    return (f"sections {_id_list([rep.section_id for rep in band])}: the band reaches the "
            f"{where}, and its gaps take in the {' and the '.join(edges)}: filled from the height "
            f"trend of the intact sections {_id_list(used)} extrapolated up to {reach:.1f} mm "
            f"beyond section {side[0].section_id}; the measured points cannot check an "
            f"extrapolated edge (on test blades {_EXTRAPOLATED_EDGE} beyond): compare the "
            "repaired edge with the design, or measure what is left of the edge")


def _far_prior_message(band: list) -> str | None:
    """The warning for a band between intact sections whose height prior missed its measured
    points by more than :data:`PRIOR_MISS` (registered onto them, :func:`_loft_points`), or None.
    The fill's hold-out check sees the measured points next to the gaps only."""
    far = [rep for rep in band if rep.method == FILLED and rep.registration_rms is not None
           and rep.registration_rms > PRIOR_MISS]
    if not far:
        return None
    used = sorted({c for rep in far for c in rep.references})
    miss = [rep.registration_rms for rep in far]
    return (f"sections {_id_list([rep.section_id for rep in far])}: the height trend of the intact "
            f"sections {_id_list(used)} missed their measured points by more than "
            f"{PRIOR_MISS:.2f} mm ({min(miss):.2f}-{max(miss):.2f} mm RMS once moved onto those "
            "next to the gaps): the intact sections are far from the band or the blade changes "
            "fast between them, and the fill's check sees only the gap ends (on test blades with "
            f"the intact sections 100 mm apart the repaired stretch was off by {_FAR_PRIOR}): compare "
            "it with the design, or measure an intact section nearer the band")


#: Measured: see :data:`PRIOR_MISS`.
_FAR_PRIOR = "12-18 µm on a side and by 125-259 µm across a leading edge"


def _density_messages(off: dict, part: str, l0: float) -> list[str]:
    """One message per verdict of the density check (``too few`` / ``too many``): per section
    where one section has it, else one line for all of them (each section's count and range are
    in summary.json), so that a file measured densely all over warns once, not once a section."""
    out = []
    for verdict, rows in off.items():
        if len(rows) == 1:
            (sid, m, lo, hi), = rows
            out.append(f"section {sid}: {m} points on the {part} part, {verdict} for a {l0:.2f} mm "
                       f"defect (take {lo}-{hi})")
            continue
        sids, ms, los, his = zip(*rows, strict=True)
        bound = (f"at least {_span(los)}" if verdict == "too few" else f"at most {_span(his)}")
        out.append(f"sections {_id_list(sids)}: {_span(ms)} points on the {part} part, {verdict} "
                   f"for a {l0:.2f} mm defect (take {bound}, by section: summary.json has each)")
    return out


def _prior_sections(defective, below: int, above: int) -> list[int]:
    """Indices of the intact sections nearest a band, up to :data:`PRIOR_SECTIONS_PER_SIDE` each
    side: the sections of its height prior."""
    intact = np.flatnonzero(~np.asarray(defective))
    lower = [int(c) for c in intact[intact <= below]][-PRIOR_SECTIONS_PER_SIDE:]
    upper = [int(c) for c in intact[intact >= above]][:PRIOR_SECTIONS_PER_SIDE]
    return lower + upper


def _band_prior(sections, defective, below, above):
    """The :class:`_HeightPrior` of a band's :func:`_prior_sections`, or None."""
    use = _prior_sections(defective, below, above)
    try:
        return _HeightPrior([sections[c] for c in use], sources=tuple(use))
    except (BladeRepairError, np.linalg.LinAlgError, ValueError):
        return None


def _from_chains(chains, k: int, b: int, ordered, heights, below, above, ids, *, mode, tol):
    """The result for the ``k``-th section (index ``b``) of a band from its chains: the one chain
    of a one-sided band, or the two blended by height and deformed through the measured points
    (``prior="chains"``, or where the height prior's fill failed). The chains' disagreement is
    the uncertainty."""
    up = chains["up"][k] if "up" in chains else None
    down = chains["down"][k] if "down" in chains else None
    section, reg, result = up or down
    ref_id = ids[below] if up is not None else ids[above]
    uncertainty = None
    if up is not None and down is not None:
        a, b_ = up[0].curve, down[0].curve
        w = float((heights[b] - heights[below]) / (heights[above] - heights[below]))
        uncertainty = float(bspline.project_points(
            b_, a(np.linspace(0, 1, 2000, endpoint=False))).distance.max())
        blended = bspline.with_control_points(
            a, (1 - w) * bspline.control_points(a) + w * _refit_to_knots(a, b_))
        result = deform(blended, ordered[b], mode=mode, tol=tol)
        section = up[0].with_curve(result.curve, points=ordered[b])
    return dict(section=section, rms=float(reg.rms), iterations=int(result.iterations),
                ref_id=ref_id, uncertainty=uncertainty, method=DEFORMED,
                references=(ref_id,) if down is None or up is None else (ids[below], ids[above]))


def _consistent_leading_edges(sections, ordered, heights, *, exponent, tol) -> None:
    """Make every fitted section take the same edge as its leading edge (in place, in the list).

    ``fit_section`` calls the blunter edge the leading one; where the two radii are alike (a
    compressor hub) it may pick the other end, and a loft would then twist through itself. Adjacent
    sections are similar, so a section whose nose lies nearer its neighbour's tail than its
    neighbour's nose is flipped relative to it. The majority decides which way is right; the others
    are refitted with the nearest agreeing section's nose as ``leading_edge_near``.
    """
    idx = [i for i, s in enumerate(sections) if s is not None]
    if len(idx) < 2:
        return
    nose = {i: sections[i].curve(0.0) for i in idx}
    tail = {i: sections[i].curve(0.5 * (sections[i].joins[1] + sections[i].joins[2])) for i in idx}
    sign = {idx[0]: 1}
    for a, b in zip(idx, idx[1:], strict=False):
        flipped = np.linalg.norm(nose[b] - tail[a]) < np.linalg.norm(nose[b] - nose[a])
        sign[b] = -sign[a] if flipped else sign[a]
    majority = 1 if sum(sign.values()) >= 0 else -1
    good = np.array([i for i in idx if sign[i] == majority])
    for i in idx:
        if sign[i] != majority:
            j = int(good[np.argmin(np.abs(good - i))])
            sections[i] = fit_section(ordered[i], height=float(heights[i]), exponent=exponent,
                                      tol=tol, leading_edge_near=nose[j])


def repair_blade(
    measurement: Measurement,
    *,
    mode: DeformMode | str = DEFAULT_MODE,
    two_way: bool = True,
    exponent: float = 0.5,
    tol: Tolerances | None = None,
    progress=None,
    prior: str = "loft",
) -> RepairResult:
    """Repair every defective section of a measured blade.

    Parameters
    ----------
    measurement : Measurement
        The parsed measurement file (probe radius already compensated).
    mode : DeformMode or str
        Deformation mode (``paper``, ``least-norm``, ``smooth``).
    two_way : bool
        Repair a band bounded by intact sections on both sides from both ends and blend by height.
    exponent : float
        Parameterisation exponent of the section interpolation (0.5 centripetal).
    tol : Tolerances, optional
        Default ``Tolerances()``.
    progress : callable, optional
        Called with the number of sections done after each section (for a progress bar).
    prior : {"loft", "chains"}
        How a band with intact sections on both sides is finished. ``"loft"`` (default): its gaps
        are filled with points of the height trend of the nearest intact sections (up to
        :data:`PRIOR_SECTIONS_PER_SIDE` each side, :class:`_HeightPrior`, :func:`_prior_fill`) and
        the section is interpolated through its measured and fill points, like an intact one.
        ``"chains"``: the two chains' curves are blended by height and the blend is deformed
        through the measured points. Measured in the gap (``bench/bench_deformation.py``): the
        chains carry one neighbour's shape across the gap, and at a leading edge, whose motion
        along the chord the side points hardly show, that is 25-110 µm off at 5 mm spacing; the
        loft's height trend from both sides is 4-22 µm off there, and 2-5 µm on the sides
        (chains: 5-9 µm). A band at the tip or root (intact sections on one side only) uses its
        chain where the deformation reaches across each gap (:data:`CHAIN_REACH`) and no edge's
        nose is missing, else the extrapolated height trend (:data:`END_PRIOR_CANDIDATES`).

    Raises
    ------
    InputError
        Every section defective, or a defective section that cannot be registered.
    """
    mode = DeformMode(mode)
    tol = Tolerances() if tol is None else tol
    if prior not in ("loft", "chains"):
        raise InputError(f"prior must be 'loft' or 'chains', got {prior!r}")
    timings: dict[str, float] = {}
    messages: list[str] = []
    frame = measurement.frame
    n = measurement.n_sections
    ids = [int(i) for i in measurement.section_ids]
    label = measurement.path or "measurement"

    t0 = time.perf_counter()
    planar = [frame.to_plane(p)[0] for p in measurement.points]
    _order_sections(planar)  # all at once into the ordering cache, which the loop then reads
    ordered, gaps, camber, spines = [], [], [], []
    for sid, uv in zip(ids, planar, strict=True):
        try:
            # order_points, keeping the camber coordinates for the fits (no second ordering)
            order, spine, t = _order(_as_points2(uv, "points2"))
        except Exception as exc:  # ordering failures are the input's fault: name the section
            raise InputError(f"{label}: section {sid}: cannot order its points round the "
                             f"section ({exc})") from exc
        pts = uv[order]
        ordered.append(pts)
        camber.append(t)
        spines.append(spine)
    timings["order"] = time.perf_counter() - t0

    if measurement.has_status:
        defective = np.array([s == DEFECTIVE for s in measurement.status])
        detected = False
    else:
        defective = detect_defective(ordered)
        detected = True
        messages.append(
            "no status column: detected defective sections "
            + (", ".join(str(ids[i]) for i in np.flatnonzero(defective)) or "none")
        )
    if defective.all():
        raise InputError(f"{label}: every section is defective; at least one intact section is "
                         "needed as the reference of the repair")
    gaps = [tuple(defect_gaps(ordered[s], camber[s], [(ordered[k], camber[k]) for k in
                                                      nearest_intact(defective, s)]))
            if defective[s] else tuple(find_gaps(ordered[s])) for s in range(n)]

    t0 = time.perf_counter()
    sections: list[Section | None] = [None] * n
    intact = np.flatnonzero(~defective)
    # all at once, their edge searches in lockstep (40 % faster than one by one)
    fits = _fit_ordered_sections([ordered[i] for i in intact], [camber[i] for i in intact],
                                 [float(measurement.heights[i]) for i in intact],
                                 exponent=exponent, tol=tol)
    for i, fit in zip(intact, fits, strict=True):  # the first failure raised, as one by one
        if isinstance(fit, Exception):
            raise fit
        sections[i] = fit
    timings["interpolate"] = time.perf_counter() - t0

    _consistent_leading_edges(sections, ordered, measurement.heights, exponent=exponent, tol=tol)
    intact_ids = np.flatnonzero(~defective)

    def nearest_nose(i):
        k = intact_ids[np.argmin(np.abs(intact_ids - i))]
        return sections[k].curve(0.0)

    def band_features(band):
        return [_point_features(ordered[b], gaps[b], camber[b], leading_edge_near=nearest_nose(b))
                for b in band]

    results: dict[int, dict] = {}
    extrapolated = []  # (band, intact sections on its one side) filled from the end prior
    bands = []
    t_reg = t_fill = 0.0
    done = 0
    i = 0
    while i < n:
        if not defective[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and defective[j + 1]:
            j += 1
        band = list(range(i, j + 1))
        bands.append(band)
        below = i - 1 if i > 0 else None
        above = j + 1 if j + 1 < n else None
        filled = {}
        side = _intact_side(defective, i, j) if (below is None) != (above is None) else None
        if prior == "loft" and side is not None and len(side) >= 2:
            extrapolated.append((band, side))
            # a band at the root or the tip: the height trend of the intact sections on its one
            # side, extrapolated (the candidate whose fill predicts the measured points best)
            t1 = time.perf_counter()
            rows = [(ordered[b], camber[b], spines[b], gaps[b], float(measurement.heights[b]),
                     nearest_nose(b)) for b in band]
            filled = dict(zip(band, _loft_fill(_end_priors(sections, side), rows,
                                               exponent=exponent, tol=tol), strict=True))
            for b, f in filled.items():  # the chain where it reaches and no edge is missing
                if f is None:
                    continue
                spans = _gap_intervals(bspline.project_points(f[0].curve, ordered[b]).u, gaps[b])
                if (_chain_reaches(f[0].curve, ordered[b], gaps[b], spans)
                        and not _edges_in_gaps(f[0], spans)):
                    filled[b] = None
            t_fill += time.perf_counter() - t1
        if prior == "loft" and two_way and below is not None and above is not None:
            # Between intact sections the height prior fills the gaps; the chains are only
            # needed where that fails.
            t1 = time.perf_counter()
            height_prior = _band_prior(sections, defective, below, above)
            rows = [(ordered[b], camber[b], spines[b], gaps[b], float(measurement.heights[b]),
                     nearest_nose(b)) for b in band]
            filled = dict(zip(band, _loft_fill(height_prior, rows, exponent=exponent, tol=tol),
                              strict=True))
            t_fill += time.perf_counter() - t1
        chains = {}
        if any(filled.get(b) is None for b in band):
            t1 = time.perf_counter()
            feats = band_features(band)
            try:
                if below is not None:
                    chains["up"] = _chain(sections[below], [ordered[b] for b in band], feats,
                                          mode=mode, tol=tol)
                if above is not None and (two_way or below is None):
                    down = _chain(sections[above], [ordered[b] for b in band[::-1]],
                                  feats[::-1], mode=mode, tol=tol)
                    chains["down"] = down[::-1]
            except RegistrationError as exc:
                raise InputError(f"{label}: band of sections {ids[i]}-{ids[j]}: {exc}") from exc
            except FitError as exc:
                blind = [int(ids[b]) for b in band if not gaps[b]]
                if not blind:
                    raise
                raise InputError(
                    f"{label}: sections {_id_list(blind)}: marked defective, but no gap was found "
                    "among their points (no step longer than 3 spacings, nor one across an edge's "
                    "nose), and the register-and-deform repair without one failed: a defect at a "
                    "thin edge, cut off where the blade is thinner than about half the point "
                    "spacing, is not told from the edge itself; measure the ends of the damaged "
                    "edge more densely, or mark the sections intact if they are") from exc
            t_reg += time.perf_counter() - t1
        for k, b in enumerate(band):
            if filled.get(b) is not None:
                section, rms, miss, used = filled[b]
                results[b] = dict(section=section, rms=rms, iterations=0,
                                  ref_id=ids[below if below is not None else above],
                                  uncertainty=miss, method=FILLED,
                                  references=tuple(ids[c] for c in used.sources))
            else:
                t1 = time.perf_counter()
                results[b] = _from_chains(chains, k, b, ordered, measurement.heights, below,
                                          above, ids, mode=mode, tol=tol)
                t_reg += time.perf_counter() - t1
            done += 1
            if progress is not None:
                progress(done)
        i = j + 1
    timings["register+deform"] = t_reg
    timings["fill"] = t_fill

    # Density check (paper section 4) against the widest gap of the blade's defect.
    t0 = time.perf_counter()
    out = []
    band_l0 = []
    # each section's measured points projected once: residuals, part counts and gap intervals
    feet = [bspline.project_points((results[i]["section"] if i in results else sections[i]).curve,
                                   ordered[i]) for i in range(n)]
    for b, r in results.items():
        sec = r["section"]
        for lo, hi in _gap_intervals(feet[b].u, gaps[b]):
            band_l0.append((b, lo, hi, bspline.arc_length(sec.curve, lo, lo + (hi - lo) % 1.0)))
    widest = max(band_l0, key=lambda x: x[3]) if band_l0 else None
    defect_part = None  # the part the widest gap lies on: every section's density is judged there
    if widest is not None:
        defect_part = _part_at(results[widest[0]]["section"], _interval_midpoint(*widest[1:3]))
    off_density = {}  # verdict -> (section id, m, m_min, m_max) of the sections it is
    for idx in range(n):
        if idx in results:
            r = results[idx]
            # the chain carries the reference's height along: give the section its own
            sec = replace(r["section"], height=float(measurement.heights[idx]))
            sec._parts.update(r["section"]._parts)  # parts, features: the same curve and joins
            status = REPAIRED
        else:
            sec = sections[idx]
            r = None
            status = INTACT
        density = m = None
        if widest is not None:
            density = point_bounds(sec.part_length(defect_part), widest[3], degree=bspline.DEGREE)
            m = _count_on_part(sec, ordered[idx], feet[idx].u, defect_part)
            if density.verdict(m) != "ok":
                off_density.setdefault(density.verdict(m), []).append(
                    (ids[idx], m, density.m_min_int, density.m_max_int))
        residual = float(feet[idx].distance.max())
        out.append(SectionRepair(
            section_id=ids[idx], status=status, height=float(measurement.heights[idx]),
            section=sec, measured=ordered[idx],
            reference_id=None if r is None else r["ref_id"],
            registration_rms=None if r is None else r["rms"],
            max_residual=residual,
            iterations=None if r is None else r["iterations"],
            uncertainty=None if r is None else r["uncertainty"],
            method=INTERPOLATED if r is None else r["method"],
            references=() if r is None else r["references"],
            density=density, density_points=m, defect_part=defect_part,
            gaps=_gap_intervals(feet[idx].u, gaps[idx]) if status == REPAIRED else (),
        ))
    if off_density:
        messages += _density_messages(off_density, defect_part, widest[3])
    for band in bands:
        if band not in (b for b, _ in extrapolated):
            note = _far_prior_message([out[b] for b in band])
            if note is not None:
                messages.append(note)
    for band, side in extrapolated:
        band = [b for b in band if out[b].method == FILLED]  # not those its chain repaired
        note = _extrapolation_message([out[b] for b in band], [out[c] for c in side])
        if note is not None:
            messages.append(note)
            for b in band:  # the hold-out miss does not see the edge: no estimate
                if _edges_in_gaps(out[b].section, out[b].gaps):
                    out[b] = replace(out[b], uncertainty=None)
    timings["density"] = time.perf_counter() - t0
    return RepairResult(frame=frame, sections=tuple(out), mode=mode, status_detected=detected,
                        timings=timings, messages=tuple(messages))
