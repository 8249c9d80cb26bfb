"""Checks of a measurement that the method needs and the file format cannot express.

The reader (:mod:`bladerepair.io.measurement`) checks the file: columns, values, points per
section, planarity. This module checks what makes a *blade* measurement repairable or suspicious,
before and after :func:`bladerepair.repair.repair_blade`, from public functions only:

before the repair (:func:`check_measurement`)
    * **units**: a plausibility check on the size of the sections (warning, :data:`METRE_CHORD`,
      :data:`INCH_CHORD`);
    * **a single section**: refused (a repair needs an intact reference next to a damaged section,
      and a loft needs two sections);
    * **gross outliers** (:mod:`bladerepair.outliers`): each reported as a warning with its line,
      or dropped with ``drop_outliers=True``;
    * **a defect the deformation cannot span**: in a section repaired from one side only (a band
      of defective sections at the root or the tip), a gap whose chord alone is wider than
      :func:`span_limit` of the spacing beside it (refused; the arc length is checked again after
      the repair). A band with intact sections on both sides is finished from their height trend
      (``repair.repair_blade``, ``prior="loft"``), which spans any gap: measured on the compressor,
      defects of 20 and 26 mm at 0.84 mm spacing (limit 16.7 mm) were repaired to 11 µm, so they
      only get the density criterion's warning;
    * **a defective section without any usable feature**: refused, as the paper does (neither
      edge circle, nor the chord, nor the maximum thickness on its sound points: nothing to
      register its neighbour by).

after the repair (:func:`check_result`)
    * **a section curve that crosses itself**: refused (an out-of-order or gross outlier point at
      a thin edge makes the quintic loop);
    * **a defect wider than the deformation can span** (arc length on the repaired curve), in a
      section repaired from one side only.

Every refusal is an :class:`~bladerepair.errors.InputError` with one line naming the file and the
section; every warning is an :class:`~bladerepair.io.measurement.InputWarning` of one line.

References
----------
Lyu et al. (2017), section 4 (the density criterion), 5.1 (a section without features is not
repaired).
"""

from __future__ import annotations

import contextlib
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from bladerepair.errors import BladeRepairError, FitError, InputError
from bladerepair.io.measurement import InputWarning
from bladerepair.outliers import GROSS_OUTLIER, OutlierReport, find_outliers, without_outliers
from bladerepair.section import (
    _as_points2,
    _crossing_pairs,
    _order,
    _overlapping_pairs,
    defect_gaps,
    nearest_intact,
)

__all__ = [
    "INCH_CHORD",
    "METRE_CHORD",
    "InputChecks",
    "check_measurement",
    "check_result",
    "collect_warnings",
    "curve_crossing",
    "span_limit",
    "unit_warning",
]

#: A section smaller than this across (mm, median over the sections) is taken for a file in
#: metres: the chords of blades measured on a CMM run from about 5 mm (small compressor stages) to
#: about 1 m (large fan and steam-turbine blades), 0.005-1 in metres.
METRE_CHORD = 1.0

#: A section between :data:`METRE_CHORD` and this across (mm) is taken for a file in inches: a
#: blade 1-5 inches across (25-127 mm) is the commonest size, one 1-5 mm across is not a turbine
#: or compressor blade. Above it, inches and millimetres cannot be told apart by size.
INCH_CHORD = 5.0

#: Degree of the section curves (the paper's quintic), for the span of the deformation.
_DEGREE = 5


@dataclass(frozen=True, slots=True)
class InputChecks:
    """What :func:`check_measurement` found.

    Attributes
    ----------
    warnings : tuple of str
        One line each, in the order found (also issued as :class:`InputWarning`).
    outliers : OutlierReport
    dropped : bool
        Whether the outliers were removed from the measurement.
    chord : float
        Median size of the sections (mm), the unit check's measure.
    unchecked_note : str or None
        One line on the points where a gross outlier may not be found
        (:attr:`OutlierReport.unchecked`), or None. Not a warning: it is said after a
        successful run (:attr:`bladerepair.pipeline.RepairRun.notes`), so that a refusal stays
        one line.
    """

    warnings: tuple
    outliers: OutlierReport
    dropped: bool
    chord: float
    unchecked_note: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready (``summary.json``)."""
        doc = self.outliers.to_dict()
        doc["dropped"] = self.dropped
        return doc


@contextlib.contextmanager
def collect_warnings():
    """Record the warnings raised in the block (the :class:`UserWarning` ones, one line each) and
    raise them all again on leaving it (also when the block fails), so that a caller's own handler
    still sees them.

    Yields
    ------
    list of str
        Filled with the warnings' messages when the block ends.
    """
    notes: list[str] = []
    record: list = []
    try:
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            yield notes
    finally:
        for w in record:
            if issubclass(w.category, UserWarning):  # bladerepair's own, not NumPy's
                notes.append(" ".join(str(w.message).split()))
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _label(measurement) -> str:
    return str(measurement.path) if measurement.path is not None else "measurement"


def _section_sizes(measurement) -> np.ndarray:
    """Extent of each section along its principal axis (mm): the chord, nearly."""
    sizes = []
    for pts in measurement.points:
        p = np.asarray(pts, dtype=np.float64)
        p = p - p.mean(axis=0)
        axis = np.linalg.svd(p, full_matrices=False)[2][0]
        sizes.append(float(np.ptp(p @ axis)))
    return np.array(sizes)


def unit_warning(measurement) -> str | None:
    """A one-line warning if the sections' size suggests the file is not in millimetres.

    Parameters
    ----------
    measurement : Measurement

    Returns
    -------
    str or None
        Metres below :data:`METRE_CHORD`, inches below :data:`INCH_CHORD` (median section size).
    """
    return _unit_warning(_label(measurement), float(np.median(_section_sizes(measurement))))


def _unit_warning(label: str, size: float) -> str | None:
    """``unit_warning`` of a measurement whose median section size is ``size``."""
    if size < METRE_CHORD:
        unit, factor = "metres", "1000"
    elif size < INCH_CHORD:
        unit, factor = "inches", "25.4"
    else:
        return None
    return (f"{label}: the sections are {size:.4g} mm across (median chord), implausibly small "
            f"for a blade (5 to 1000 mm): the file looks like it is in {unit}; it is read as mm "
            f"(the contract's unit): if so, multiply the coordinates by {factor}")


def span_limit(spacing: float, degree: int = _DEGREE) -> float:
    """The widest defect (mm) the deformation can span at a point spacing ``spacing`` (mm).

    A measured point moves the curve over the 2k knot spans around it (paper section 4: hence
    ``m_max = 2 k l / l0 + 1``: the 2k spans of the last sound point must cover l0). From the
    sound points on both sides of a defect the deformation reaches ``2 x 2k`` spans; a defect
    wider than that has a middle that no measured point reaches.

    Examples
    --------
    >>> span_limit(1.7)
    34.0
    """
    return 2.0 * 2.0 * degree * float(spacing)


def _local_spacing(ordered: np.ndarray, i: int, j: int, n: int = 4) -> float:
    m = len(ordered)
    before = ordered[np.arange(i - n, i + 1) % m]
    after = ordered[np.arange(j, j + n + 1) % m]
    steps = np.r_[np.linalg.norm(np.diff(before, axis=0), axis=1),
                  np.linalg.norm(np.diff(after, axis=0), axis=1)]
    return float(np.median(steps))


def _ordered(measurement, s: int):
    """(points in the section plane, their order, the ordered points' camber coordinates), or
    Nones where they cannot be ordered."""
    uv = measurement.frame.to_plane(measurement.points[s])[0]
    try:
        order, _, t = _order(_as_points2(uv, "points2"))
    except BladeRepairError:
        return None, None, None  # the repair says why, naming the section
    return uv, order, t


def _one_sided(measurement, s: int) -> bool:
    """Whether section ``s`` is repaired by the deformation alone: no intact section above it
    or none below, and fewer than two on the other side (with two or more, their height trend,
    extrapolated, fills the gap: ``repair.END_PRIOR_CANDIDATES``)."""
    status = measurement.status
    below = sum(status[k] != "defective" for k in range(s))
    above = sum(status[k] != "defective" for k in range(s + 1, measurement.n_sections))
    return not (below and above) and max(below, above) < 2


def _check_defective(measurement, sections: list) -> None:
    """Refuse a defective section (of ``sections``, in their order) that has no usable feature,
    or, repaired from one side only, whose gap the deformation cannot span. Whether each has a
    feature is found for all at once (their splits batched)."""
    from bladerepair.features import _registrables

    label = _label(measurement)
    found = []  # (section, its ordered points, their gaps and camber coordinates)
    not_intact = np.array([st != "intact" for st in measurement.status], dtype=bool)
    for s in sections:
        uv, order, t = _ordered(measurement, s)
        if order is not None:
            neighbours = [(v[o], c) for v, o, c in (_ordered(measurement, k) for k in
                                                    nearest_intact(not_intact, s))
                          if o is not None]
            found.append((s, uv[order], defect_gaps(uv[order], t, neighbours), t, order))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # degenerate input
        usable = _registrables([o for _, o, _, _, _ in found], [g for _, _, g, _, _ in found],
                               [t for _, _, _, t, _ in found])
    for (s, ordered, gaps, _, order), ok in zip(found, usable, strict=True):
        sid = int(measurement.section_ids[s])
        rows = measurement.rows[s][order]
        for i, j in gaps if _one_sided(measurement, s) else ():
            chord = float(np.linalg.norm(ordered[j] - ordered[i]))
            spacing = _local_spacing(ordered, i, j)
            if chord > span_limit(spacing):
                raise InputError(
                    f"{label}: section {sid}: the gap between lines {rows[i]} and {rows[j]} is at "
                    f"least {chord:.2f} mm wide, more than the {span_limit(spacing):.2f} mm the "
                    f"deformation can span from the sound points either side at their {spacing:.3g} "
                    f"mm spacing (2 x 2k spans, k = {_DEGREE}; Lyu et al. 2017, section 4): the "
                    "section cannot be repaired from this measurement; measure it again with the "
                    f"points of 'bladerepair plan --defect-width {chord:.1f}'")
        if isinstance(ok, FitError):  # no edge runs with sides between them: no feature either
            ok = False
        elif isinstance(ok, Exception):
            continue  # the repair says what is wrong
        if not ok:
            raise InputError(
                f"{label}: section {sid}: no usable feature on its sound points (neither both edge "
                "circles O1, O2, nor the chord, nor the maximum thickness), so it cannot be "
                "registered to its intact neighbour and, as in Lyu et al. (2017, section 5.1), it "
                "is not repaired; measure more of its sound surface (both edges, each with "
                "several points round its arc, or the thickest part)")


def _span(values) -> str:
    """``a-b`` of the smallest and largest value, or ``a`` if they are equal."""
    lo, hi = min(values), max(values)
    return str(lo) if lo == hi else f"{lo}-{hi}"


def _id_list(ids) -> str:
    """Ascending section ids with runs of consecutive ones shortened: ``1-4, 7, 9-11``."""
    ids = [int(i) for i in ids]
    runs, start = [], 0
    for k in range(1, len(ids) + 1):
        if k == len(ids) or ids[k] != ids[k - 1] + 1:
            runs.append(_span((ids[start], ids[k - 1])))
            start = k
    return ", ".join(runs)


def _unchecked_note(label: str, report: OutlierReport) -> str | None:
    """One line on the points where a gross outlier may not be found
    (:attr:`OutlierReport.unchecked`), or None if there are none."""
    if not report.unchecked:
        return None
    largest = max(u.largest for u in report.unchecked)
    upto = f"up to {largest:.3f} mm" if np.isfinite(largest) else "some not tested at all"
    return (f"{label}: outlier check: {report.n_unchecked} of {report.n_points} points (sections "
            f"{_id_list(sorted(u.section_id for u in report.unchecked))}) lie where the test "
            f"may miss a {GROSS_OUTLIER:.3f} mm outlier (it needs {upto}; probe noise "
            f"{1000 * report.noise:.1f} µm): the outline turns sharply there, the spacing jumps, "
            "or the prediction from the neighbours moves when one of them is left out (edges, "
            "edge/side joins), so a probe hit on debris there may not be found; summary.json "
            "lists their lines (outliers.unchecked): more points round a sharply turning edge "
            "let the test check it; at an edge/side join, where the curvature jumps, re-probing "
            "the listed points is the check")


def check_measurement(measurement, *, drop_outliers: bool = False) -> tuple:
    """Check a measurement before the repair; drop its outliers if asked.

    Parameters
    ----------
    measurement : Measurement
        As read, probe radius compensated.
    drop_outliers : bool
        Remove the gross outliers (:func:`bladerepair.outliers.find_outliers`) instead of only
        reporting them.

    Returns
    -------
    measurement : Measurement
        The input, or a copy without the outliers.
    checks : InputChecks

    Raises
    ------
    InputError
        A single section; a defective section with a gap too wide to span or without a usable
        feature; dropping outliers leaves a section with too few points.

    Warns
    -----
    InputWarning
        The units look wrong; each outlier (or each dropped outlier).
    """
    label = _label(measurement)
    notes: list[str] = []

    def warn(text: str) -> None:
        notes.append(text)
        warnings.warn(text, InputWarning, stacklevel=3)

    if measurement.n_sections < 2:
        sid = int(measurement.section_ids[0])
        raise InputError(
            f"{label}: only one section (section {sid}); a repair needs at least two: a damaged "
            "section and an intact neighbour to deform, and the blade surface is lofted through "
            "two or more: measure the neighbouring sections too")
    chord = float(np.median(_section_sizes(measurement)))
    units = _unit_warning(label, chord)
    if units is not None:
        warn(units)
    report = find_outliers(measurement)
    for m in report.mismatched:
        warn(m.describe(label))
    for o in report.outliers:
        if drop_outliers:
            warn(o.describe(label, dropped=True))
        else:
            warn(o.describe(label))
    if drop_outliers and report.outliers:
        measurement = without_outliers(measurement, report)
    _check_defective(measurement, [s for s in range(measurement.n_sections)
                                    if measurement.status[s] == "defective"])
    checks = InputChecks(warnings=tuple(notes), outliers=report,
                         dropped=bool(drop_outliers and report.outliers),
                         chord=chord, unchecked_note=_unchecked_note(label, report))
    return measurement, checks


def curve_crossing(curve, *, samples_per_span: int = 24) -> tuple | None:
    """Where a closed planar curve crosses itself, or None.

    The curve is sampled densely (``samples_per_span`` points per knot span, at least 2000) and
    the polygon's non-adjacent edges are tested for crossings (the orientation test on the edge
    pairs whose extents overlap; vectorised).

    Returns
    -------
    (x, y) or None
        A point of the first crossing found (in the order of the edge pairs of a KD-tree on the
        edge midpoints).

    Raises
    ------
    ValueError
        The curve has non-finite points.

    Examples
    --------
    >>> import numpy as np
    >>> from bladerepair.bspline import interpolate_closed
    >>> t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    >>> curve_crossing(interpolate_closed(np.c_[np.cos(t), np.sin(t)])) is None
    True
    >>> eight = interpolate_closed(np.c_[np.sin(t), np.sin(t) * np.cos(t)])
    >>> bool(np.allclose(curve_crossing(eight), (0.0, 0.0), atol=1e-9))  # at the origin
    True
    """
    n = max(2000, samples_per_span * (len(curve.t) - 2 * curve.k - 1))
    # samples half a step off the parameter's start: a curve crossing itself at u = 0 (the point
    # the fit starts from; a symmetric test curve) would otherwise have a sample vertex on both
    # branches there, which the proper-crossing test leaves to rounding
    u = (np.arange(n) + 0.5) / n
    lo, hi = curve.t[curve.k], curve.t[-curve.k - 1]
    p = np.asarray(curve(lo + (hi - lo) * u), dtype=np.float64)[:, :2]
    if not np.isfinite(p).all():
        raise ValueError("curve_crossing: the curve has non-finite points")
    q = np.roll(p, -1, axis=0)
    # Whether any edges cross: a sweep finds few candidate pairs (a KD-tree on the midpoints,
    # within the longest edge, finds every pair of neighbours too).
    if not _crossing_pairs(p, q, *_overlapping_pairs(p, q))[2].any():
        return None
    # Which crossing to report (the rare case): the first in the KD-tree's order, as always.
    mid = (p + q) / 2
    reach = float(np.linalg.norm(q - p, axis=1).max()) * (1 + 1e-9)  # crossing edges are nearer
    pairs = cKDTree(mid).query_pairs(reach, output_type="ndarray")
    i, j, cross = _crossing_pairs(p, q, pairs[:, 0], pairs[:, 1])
    k = int(np.flatnonzero(cross)[0])
    a, b, c, d = p[i[k]], q[i[k]], p[j[k]], q[j[k]]
    # the intersection point of the two edges
    r, s_ = b - a, d - c
    denom = r[0] * s_[1] - r[1] * s_[0]
    t = ((c - a)[0] * s_[1] - (c - a)[1] * s_[0]) / denom
    x = a + t * r
    return float(x[0]), float(x[1])


def check_result(result, measurement) -> None:
    """Refuse a repair whose sections cannot be right.

    Parameters
    ----------
    result : RepairResult
    measurement : Measurement
        What was repaired (for the lines named in messages).

    Raises
    ------
    InputError
        A final section curve that crosses itself (naming the nearest measured lines); a section
        repaired from one side only whose defect (arc length on the repaired curve) is wider than
        :func:`span_limit` of its point spacing on that part.
    """
    label = _label(measurement)
    frame = result.frame
    for rep in result.sections:
        crossing = curve_crossing(rep.section.curve)
        if crossing is not None:
            s = int(np.searchsorted(measurement.section_ids, rep.section_id))
            uv = frame.to_plane(measurement.points[s])[0]
            near = np.argsort(np.linalg.norm(uv - np.asarray(crossing), axis=1))[:2]
            lines = sorted(int(r) for r in measurement.rows[s][near])
            x3 = frame.to_3d(np.asarray(crossing)[None, :], rep.height)[0]
            where = ", ".join(f"{v:.4g}" for v in x3)
            raise InputError(
                f"{label}: section {rep.section_id}: its {rep.status} section curve crosses "
                f"itself near ({where}) mm, by lines {lines[0]} and {lines[1]}: a point there is "
                "out of place (a gross outlier, or a point of another section); check those lines "
                "and measure them again")
        d = rep.density
        # repaired by one chain (from one side): the deformation alone spans the gap
        one_sided = rep.method == "deformed" and len(rep.references) == 1
        if rep.status == "repaired" and one_sided and d is not None and rep.density_points:
            m = int(rep.density_points)
            if m > 1:
                spacing = d.length / (m - 1)
                if d.defect_width > span_limit(spacing):
                    raise InputError(
                        f"{label}: section {rep.section_id}: the defect is {d.defect_width:.2f} mm "
                        f"wide along the section, more than the {span_limit(spacing):.2f} mm the "
                        f"deformation can span from the sound points either side at their "
                        f"{spacing:.3g} mm spacing on the {rep.defect_part} part (2 x 2k spans, "
                        f"k = {_DEGREE}; Lyu et al. 2017, section 4): it cannot be repaired from "
                        "this measurement; measure it again with the points of 'bladerepair plan "
                        f"--defect-width {d.defect_width:.1f}'")
