"""The point-density criterion of Lyu et al. (2017), section 4.

A measured point constrains the curve through the k + 1 control points around it, and each of these
shapes k knot spans either side: moving the curve at one point changes 2k spans. For the deformation
that starts at the last sound point beside a defect of width l0 to reach across it, those 2k spans,
each l / (m - 1) long when m points are taken at equal spacing on a part of length l, must cover l0:

    2k l / (m - 1) >= l0    =>    m <= m_max = 2k l / l0 + 1            (paper Eqs. 7-8)

Too few points lose accuracy on the sound part, so the paper asks for at least half of that:
m >= m_min = m_max / 2.

On top of the window this module answers the two questions a CMM operator asks before measuring:

* :func:`density_check` -- does a section measured with m points on the defect's part obey the
  criterion? (``DensityCheck.verdict`` ``ok`` / ``too few`` / ``too many`` and a sentence.)
* :func:`recommended_points` and :func:`measurement_plan` -- how many points, and where: equal
  arc-length spacing on every part, the criterion's count on the part that carries the defect,
  the same spacing elsewhere, with outward normals as the probe's approach vectors
  (``bladerepair plan``).
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from bladerepair._arrays import frozen_copy as _ro
from bladerepair.errors import InputError

__all__ = [
    "DEFAULT_FRACTION",
    "DEFECT_SIDES",
    "MIN_EDGE_POINTS",
    "MIN_SIDE_POINTS",
    "DensityBounds",
    "DensityCheck",
    "MeasurementPlan",
    "PartSampler",
    "PlannedSection",
    "as_part_sampler",
    "criterion_part",
    "density_check",
    "measurement_plan",
    "point_bounds",
    "recommended_points",
]


@dataclass(frozen=True, slots=True)
class DensityBounds:
    """The point-count window of one section part.

    Attributes
    ----------
    length : float
        Arc length l of the part that carries the defect (mm).
    defect_width : float
        Width l0 of the defect along the section (mm).
    degree : int
        Degree k of the B-spline.
    m_max : float
        2 k l / l0 + 1, the largest point count whose deformation still spans the defect.
    m_min : float
        m_max / 2.
    """

    length: float
    defect_width: float
    degree: int
    m_max: float
    m_min: float

    @property
    def m_min_int(self) -> int:
        """Smallest whole point count that obeys the criterion."""
        return math.ceil(self.m_min - 1e-9)

    @property
    def m_max_int(self) -> int:
        """Largest whole point count that obeys the criterion."""
        return math.floor(self.m_max + 1e-9)

    def verdict(self, m: int) -> str:
        """'ok', 'too few' or 'too many' for a part measured with m points."""
        if m < self.m_min - 1e-9:
            return "too few"
        if m > self.m_max + 1e-9:
            return "too many"
        return "ok"


def point_bounds(length: float, defect_width: float, degree: int = 5) -> DensityBounds:
    """Point-count window for a part of length ``length`` with a defect ``defect_width`` wide.

    Parameters
    ----------
    length : float
        Arc length l of the part (mm), > 0.
    defect_width : float
        Width l0 of the defect along the part (mm), > 0.
    degree : int
        B-spline degree k (5 in the paper).

    Returns
    -------
    DensityBounds

    References
    ----------
    Lyu et al. (2017), section 4, Eqs. 7-8.

    Examples
    --------
    The paper's example, l / l0 = 3.5 with k = 5, gives m in [18, 36]:

    >>> b = point_bounds(35.0, 10.0)
    >>> (b.m_min, b.m_max)
    (18.0, 36.0)
    """
    if not (length > 0 and math.isfinite(length)):
        raise InputError(f"part length must be a positive number of mm, got {length!r}")
    if not (defect_width > 0 and math.isfinite(defect_width)):
        raise InputError(f"defect width l0 must be a positive number of mm, got {defect_width!r}")
    if degree < 1:
        raise InputError(f"degree must be at least 1, got {degree!r}")
    m_max = 2.0 * degree * length / defect_width + 1.0
    return DensityBounds(length, defect_width, degree, m_max, m_max / 2.0)


# --- the verdict on a measured section ----------------------------------------------------------

#: Default position of the recommended m inside [m_min, m_max] (0 = m_min, 1 = m_max). The paper's
#: example has l / l0 = 3.5, so m in [18, 36], and takes m = 21 = 18 + 0.15 * 18 (rounded); see
#: :func:`recommended_points` for why a count near the lower end is the better choice.
DEFAULT_FRACTION = 0.15

#: Fewest planned points on an edge arc (both joins counted). The arcs are short and strongly
#: curved; the paper asks for more points where the curvature is large (section 4, after Eq. 8),
#: and a quintic part needs its two joins and a few points between to follow a small arc. The
#: simulated CMM uses the same floor (``bladerepair.synth.cmm.MIN_EDGE_POINTS``).
MIN_EDGE_POINTS = 7

#: Fewest planned points on a side (both joins counted), as in the simulated CMM.
MIN_SIDE_POINTS = 5

#: Where a defect can be, for the plan. A leading-edge defect (erosion) is judged on the suction
#: side, as the paper's l is "the length of the suction side curve" (section 7).
DEFECT_SIDES: tuple[str, ...] = ("pressure", "suction", "leading_edge")

_PART_NAMES = ("leading_edge", "suction", "trailing_edge", "pressure")
_EDGES = ("leading_edge", "trailing_edge")


def _mm(x: float) -> str:
    """A length for a message: 10.0, 35.0, 0.25."""
    return f"{x:.1f}" if abs(x) >= 1.0 else f"{x:.3g}"


def _on(part: str | None) -> str:
    if part is None:
        return ""
    return f" on the {part.replace('_', ' ')}" + ("" if part in _EDGES else " side")


def _kind(part: str | None) -> str:
    return "edge arc" if part in _EDGES else "side"


@dataclass(frozen=True, slots=True)
class DensityCheck:
    """The point-density criterion applied to one part measured with m points.

    Attributes
    ----------
    bounds : DensityBounds
        The window [m_min, m_max] for the part's length l and the defect width l0.
    m : int
        Points on the part, both joins counted.
    verdict : str
        ``"ok"``, ``"too few"`` or ``"too many"``.
    message : str
        The verdict in one sentence, for a person: what was measured, the window, what to do.
    part : str or None
        The part judged (``"pressure"``, ``"suction"``, ...), or None if not named.
    """

    bounds: DensityBounds
    m: int
    verdict: str
    message: str
    part: str | None = None

    @property
    def ok(self) -> bool:
        """True if m lies in [m_min, m_max]."""
        return self.verdict == "ok"


def density_check(length: float, defect_width: float, m: int, degree: int = 5, *,
                  part: str | None = None) -> DensityCheck:
    """Whether a part measured with ``m`` points obeys the criterion, with the verdict in words.

    Parameters
    ----------
    length : float
        Arc length l of the part that carries the defect (mm), > 0.
    defect_width : float
        Width l0 of the defect along the section (mm), > 0.
    m : int
        Points measured on the part, both joins counted, >= 0.
    degree : int
        B-spline degree k (5 in the paper).
    part : str, optional
        Name of the part, for the message (``"pressure"`` gives "on the pressure side").

    Returns
    -------
    DensityCheck

    Raises
    ------
    InputError
        For a length or width that is not a positive number, or m not a whole number >= 0.

    References
    ----------
    Lyu et al. (2017), section 4, Eqs. 7-8; section 7 (l / l0 = 3.5, m in [18, 36], m = 21).

    Examples
    --------
    >>> density_check(35.0, 10.0, 21, part="pressure").message
    '21 points on the pressure side: within [18, 36] for a 10.0 mm defect on a 35.0 mm side'
    >>> c = density_check(35.0, 10.0, 12, part="pressure")
    >>> c.verdict, c.message.split(": ")[1]
    ('too few', 'too few')
    """
    if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 0:
        raise InputError(f"point count m must be a whole number >= 0, got {m!r}")
    m = int(m)
    bounds = point_bounds(length, defect_width, degree)
    verdict = bounds.verdict(m)
    lo, hi = bounds.m_min_int, bounds.m_max_int
    count = f"{m} point{'' if m == 1 else 's'}{_on(part)}"
    window = (f"[{lo}, {hi}] for a {_mm(defect_width)} mm defect on a {_mm(length)} mm "
              f"{_kind(part)}")
    if verdict == "ok":
        message = f"{count}: within {window}"
    elif verdict == "too few":
        message = (f"{count}: too few: take at least {lo} (the window is {window}; fewer points "
                   "lose accuracy on the sound part)")
    else:
        message = (f"{count}: too many: take at most {hi} (the window is {window}; with more, "
                   "the deformation from the last sound point cannot reach across the defect)")
    return DensityCheck(bounds, m, verdict, message, part)


def recommended_points(length: float, defect_width: float, *, fraction: float = DEFAULT_FRACTION,
                       degree: int = 5) -> int:
    """The point count to take on the part that carries the defect.

    ``m = m_min + fraction (m_max - m_min)``, rounded half up and kept inside the window (and at
    least 3, two joins and one point between).

    Parameters
    ----------
    length : float
        Arc length l of the part (mm).
    defect_width : float
        Estimated width l0 of the defect (mm).
    fraction : float
        Where m lies in [m_min, m_max], 0..1; default :data:`DEFAULT_FRACTION` (0.15).
    degree : int
        B-spline degree k.

    Returns
    -------
    int

    Raises
    ------
    InputError
        For a bad length, width or fraction, or a defect so wide that the window holds fewer than
        3 points.

    Notes
    -----
    The paper's example has l / l0 = 3.5, so m in [18, 36], and takes m = 21; 0.15 of the way up
    the window reproduces it (18 + 0.15 * 18 = 20.7). A count near the lower end is the better
    choice because the two ends are different limits. m_max is a hard one: with more points the
    2k knot spans that one point moves, 2 k l / (m - 1), are shorter than l0 and the deformation
    cannot reach across the defect. l and l0 are estimates (the paper says approximate values do),
    so the count should leave room for a defect wider than estimated: the reach is
    ``l0 (m_max - 1) / (m - 1)``, 1.75 l0 for the paper's m = 21, so the defect may be 75 % wider
    than estimated. m_min is a soft limit on the accuracy of the sound part, and a few points above
    it keep that. Fewer points are also less probing time.

    References
    ----------
    Lyu et al. (2017), section 4, Eqs. 7-8, and section 7.

    Examples
    --------
    >>> recommended_points(35.0, 10.0)
    21
    >>> recommended_points(35.0, 10.0, fraction=0.0), recommended_points(35.0, 10.0, fraction=1.0)
    (18, 36)
    """
    fraction = float(fraction)
    if not (math.isfinite(fraction) and 0.0 <= fraction <= 1.0):
        raise InputError(f"fraction must be in [0, 1] (0 = m_min, 1 = m_max), got {fraction!r}")
    bounds = point_bounds(length, defect_width, degree)
    lo, hi = max(bounds.m_min_int, 3), bounds.m_max_int
    if hi < lo:
        raise InputError(
            f"a {_mm(defect_width)} mm defect is too wide for the density criterion on a "
            f"{_mm(length)} mm part: m_max = {bounds.m_max:.3g} leaves no point count of at least 3"
        )
    m = math.floor(bounds.m_min + fraction * (bounds.m_max - bounds.m_min) + 0.5)
    return min(max(m, lo), hi)


def criterion_part(defect_side: str) -> str:
    """The part whose length l the criterion uses for a defect on ``defect_side``.

    The side itself for ``"pressure"`` and ``"suction"``; the suction side for ``"leading_edge"``
    (the paper's l is the suction side's length, section 7).

    Raises
    ------
    InputError
        For a side not in :data:`DEFECT_SIDES`.
    """
    if defect_side not in DEFECT_SIDES:
        raise InputError(f"defect side must be one of {', '.join(DEFECT_SIDES)}, got "
                         f"{defect_side!r}")
    return "suction" if defect_side == "leading_edge" else str(defect_side)


# --- reference geometry for the plan ------------------------------------------------------------


@runtime_checkable
class PartSampler(Protocol):
    """The reference geometry of one section, as the measurement plan needs it.

    Anything with these members will do; :func:`as_part_sampler` wraps the two kinds that
    bladerepair makes (a fitted :class:`bladerepair.section.Section` and an exact
    :class:`bladerepair.synth.SyntheticSection`).
    """

    @property
    def height(self) -> float:
        """Position of the section plane along the stacking axis (mm)."""

    @property
    def part_names(self) -> tuple[str, ...]:
        """The four parts counter-clockwise, the leading edge first."""

    def part_length(self, name: str) -> float:
        """Arc length of a part (mm)."""

    def sample_part(self, name: str, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(points (n, 2), normals (n, 2))``: n points at equal arc-length spacing along a part,
        both joins included, counter-clockwise, and the outward unit normals there."""


class _ExactSampler:
    """A synthetic section: exact arc length, points on the analytic curve."""

    __slots__ = ("_section",)

    def __init__(self, section) -> None:
        self._section = section

    @property
    def height(self) -> float:
        return float(self._section.height)

    @property
    def part_names(self) -> tuple[str, ...]:
        return tuple(self._section.part_names)

    def part_length(self, name: str) -> float:
        return float(self._section.part_length(name))

    def sample_part(self, name: str, n: int) -> tuple[np.ndarray, np.ndarray]:
        along = self.part_length(name) * np.arange(n) / (n - 1)
        s = self._section.part_s_at_arc_length(name, along)
        return self._section.point2d(s), self._section.normal2d(s)


# Gauss-Legendre rule on [0, 1] for the arc-length tables of a spline section.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_PANELS_PER_SPAN = 4


class _CurveSampler:
    """A fitted section: a closed parametric curve ``evaluate(u, nu)`` with ``part_range(name)``.

    Arc length by 8-point Gauss-Legendre on panels aligned with the curve's knots (the speed of a
    quintic is smooth inside a knot span, so the rule is exact to round-off there), inverted by
    Newton's method on the exact integral.
    """

    __slots__ = ("_section", "_tables")

    def __init__(self, section) -> None:
        self._section = section
        self._tables: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def height(self) -> float:
        return float(self._section.height)

    @property
    def part_names(self) -> tuple[str, ...]:
        return tuple(self._section.part_names)

    def _speed(self, u: np.ndarray) -> np.ndarray:
        d = np.asarray(self._section.evaluate(np.mod(u.ravel(), 1.0), 1))
        return np.linalg.norm(d, axis=1).reshape(u.shape)

    def _table(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(breaks (P + 1,), cumulative arc length (P + 1,)) over a part's parameter range."""
        if name in self._tables:
            return self._tables[name]
        u0, u1 = (float(v) for v in self._section.part_range(name))
        curve = getattr(self._section, "curve", None)
        if curve is not None and hasattr(curve, "t"):
            knots = np.unique(np.asarray(curve.t, dtype=np.float64) % 1.0)
            knots = np.concatenate([knots - 1.0, knots, knots + 1.0])
            inner = knots[(knots > u0 + 1e-12) & (knots < u1 - 1e-12)]
        else:
            inner = np.linspace(u0, u1, 65)[1:-1]
        spans = np.concatenate([[u0], inner, [u1]])
        steps = np.linspace(0.0, 1.0, _PANELS_PER_SPAN + 1)[:-1]
        breaks = np.concatenate([(spans[:-1, None] + np.diff(spans)[:, None] * steps).ravel(),
                                 [u1]])
        width = np.diff(breaks)
        nodes = breaks[:-1, None] + width[:, None] * _GL_X[None, :]
        panel = (self._speed(nodes) @ _GL_W) * width
        table = (breaks, np.concatenate([[0.0], np.cumsum(panel)]))
        self._tables[name] = table
        return table

    def part_length(self, name: str) -> float:
        return float(self._table(name)[1][-1])

    def sample_part(self, name: str, n: int) -> tuple[np.ndarray, np.ndarray]:
        breaks, cumulative = self._table(name)
        target = cumulative[-1] * np.arange(n) / (n - 1)
        j = np.clip(np.searchsorted(cumulative, target, side="right") - 1, 0, len(breaks) - 2)
        lo, hi = breaks[j], breaks[j + 1]
        u = lo + (target - cumulative[j]) / (cumulative[j + 1] - cumulative[j]) * (hi - lo)
        for _ in range(8):  # Newton on s(u) = target inside the panel; quadratic convergence
            h = u - lo
            nodes = lo[:, None] + h[:, None] * _GL_X[None, :]
            error = cumulative[j] + (self._speed(nodes) @ _GL_W) * h - target
            step = error / self._speed(u)
            u = np.clip(u - step, lo, hi)
            if np.max(np.abs(step), initial=0.0) < 1e-15:
                break
        u[0], u[-1] = breaks[0], breaks[-1]  # the joins exactly
        points = np.asarray(self._section.evaluate(np.mod(u, 1.0)), dtype=np.float64)
        normals = np.asarray(self._section.normal(np.mod(u, 1.0)), dtype=np.float64)
        return points, normals


def as_part_sampler(reference) -> PartSampler:
    """The reference geometry of one section as a :class:`PartSampler`.

    Parameters
    ----------
    reference : PartSampler, SyntheticSection or Section
        An object with ``sample_part`` is returned as it is. A synthetic section (it has
        ``part_s_at_arc_length``) is sampled on its exact curve. A fitted section (``evaluate(u,
        nu)``, ``normal(u)``, ``part_range(name)``) is sampled on its curve at equal arc length.

    Raises
    ------
    TypeError
        For anything else.
    """
    if isinstance(reference, PartSampler) and hasattr(reference, "sample_part"):
        return reference
    if hasattr(reference, "part_s_at_arc_length"):
        return _ExactSampler(reference)
    if all(hasattr(reference, a) for a in ("evaluate", "normal", "part_range", "part_names",
                                           "height")):
        return _CurveSampler(reference)
    raise TypeError(f"a reference section needs part lengths and an arc-length sampler "
                    f"(a Section, a SyntheticSection or a PartSampler), got "
                    f"{type(reference).__name__}")


# --- the plan -----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class PlannedSection:
    """The points to probe on one section.

    Attributes
    ----------
    section_id : int
    height : float
        Position of the section plane along the stacking axis (mm).
    status : str
        ``"intact"`` or ``"defective"``, as it goes into the plan file's status column.
    part_names : tuple of 4 str
        The parts counter-clockwise from the start of the leading edge.
    lengths : Mapping[str, float]
        Arc length of each part (mm).
    counts : Mapping[str, int]
        Planned points per part, both joins counted (a join is one point, shared by two parts).
    check : DensityCheck
        The criterion on the part that carries the defect, with its planned count.
    points : (n, 3) float
        Surface points, counter-clockwise from the start of the leading edge; n is
        ``sum(counts) - 4``.
    normals : (n, 3) float
        Outward unit normals there, in the section plane: the probe's approach vectors.
    part : (n,) int
        Index into ``part_names`` of the part of each point (a join counts for the part it starts).
    """

    section_id: int
    height: float
    status: str
    part_names: tuple[str, ...]
    lengths: Mapping[str, float]
    counts: Mapping[str, int]
    check: DensityCheck
    points: np.ndarray
    normals: np.ndarray
    part: np.ndarray

    @property
    def defect_part(self) -> str:
        """The part whose count the criterion fixed."""
        return str(self.check.part)

    @property
    def spacing(self) -> Mapping[str, float]:
        """Arc length between neighbouring points on each part (mm)."""
        return types.MappingProxyType(
            {n: self.lengths[n] / (self.counts[n] - 1) for n in self.part_names})

    @property
    def n_points(self) -> int:
        """Points to probe on the section."""
        return len(self.points)


@dataclass(frozen=True, slots=True)
class MeasurementPlan:
    """The points a CMM operator should probe, section by section (:func:`measurement_plan`).

    Attributes
    ----------
    sections : tuple of PlannedSection
        In ascending section id (= ascending height).
    defect_side : str
        ``"pressure"``, ``"suction"`` or ``"leading_edge"``.
    defect_width : float
        The estimated defect width l0 (mm).
    fraction : float
        Where each section's m lies in its window.
    degree : int
        B-spline degree k of the criterion.
    """

    sections: tuple[PlannedSection, ...]
    defect_side: str
    defect_width: float
    fraction: float
    degree: int

    @property
    def defect_part(self) -> str:
        """The part the criterion is applied to (:func:`criterion_part`)."""
        return criterion_part(self.defect_side)

    @property
    def section_ids(self) -> np.ndarray:
        """(S,) int."""
        return _ro([s.section_id for s in self.sections], np.int64)

    @property
    def n_points(self) -> int:
        """Points to probe on the whole blade."""
        return sum(s.n_points for s in self.sections)

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]:
        """The plan as rows of a measurement file.

        Returns
        -------
        section_ids : (N,) int
        points : (N, 3) float
        normals : (N, 3) float
        status : tuple of N str
        """
        ids = np.concatenate([np.full(s.n_points, s.section_id) for s in self.sections])
        points = np.concatenate([s.points for s in self.sections])
        normals = np.concatenate([s.normals for s in self.sections])
        status = tuple(w for s in self.sections for w in (s.status,) * s.n_points)
        return ids.astype(np.int64), points, normals, status


def _plane_to_3d(frame, uv: np.ndarray, height: float, vectors: np.ndarray):
    if frame is None:  # the default frame: stacking axis +z, e1 = +x, e2 = +y
        return (np.column_stack([uv, np.full(len(uv), height)]),
                np.column_stack([vectors, np.zeros(len(vectors))]))
    return frame.to_3d(uv, height), frame.to_3d_vectors(vectors)


def measurement_plan(
    references: Sequence,
    defect_width: float,
    *,
    defect_side: str = "pressure",
    fraction: float = DEFAULT_FRACTION,
    degree: int = 5,
    section_ids: Sequence[int] | None = None,
    defective: Iterable[int] = (),
    frame=None,
) -> MeasurementPlan:
    """Where to probe each section so that a defect of width l0 can be repaired (paper section 4).

    On every section the part that carries the defect (:func:`criterion_part`) gets
    :func:`recommended_points` points for its own length l, at equal arc-length spacing
    ``l / (m - 1)``; every other part gets the count nearest to the same spacing, at least
    :data:`MIN_EDGE_POINTS` on an edge arc and :data:`MIN_SIDE_POINTS` on a side. The criterion
    bounds the spacing near the defect (``l0 / 2k <= l / (m - 1) <= 2 l0 / 2k``, roughly), so the
    same spacing carries it round the section. The four joins are probed once each.

    Parameters
    ----------
    references : sequence of Section, SyntheticSection or PartSampler
        The reference geometry of each section (see :func:`as_part_sampler`), in ascending
        height.
    defect_width : float
        Estimated width l0 of the defect along a section (mm), > 0 and below the length of the
        part it is judged on.
    defect_side : {"pressure", "suction", "leading_edge"}
    fraction : float
        Where m lies in [m_min, m_max] (see :func:`recommended_points`).
    degree : int
        B-spline degree k (5).
    section_ids : sequence of int, optional
        Ids of the sections, ascending; 1..S by default.
    defective : iterable of int
        Ids of sections to mark ``defective`` in the plan (default none: nothing is known to be
        damaged before measuring, so every section is ``intact``).
    frame : bladerepair.section.Frame, optional
        Maps the plane coordinates of the references to 3D (``to_3d``, ``to_3d_vectors``); default
        the +z frame, (x, y) -> (x, y, height).

    Returns
    -------
    MeasurementPlan

    Raises
    ------
    InputError
        No references; bad ids, heights that do not ascend, an unknown ``defective`` id; an unknown
        side; a width that is not positive or not below the part's length; a bad fraction.
    TypeError
        For a reference that is not a section.

    Examples
    --------
    >>> from bladerepair.synth import preset
    >>> blade = preset("compressor")
    >>> plan = measurement_plan(blade.sections(blade.heights(3)), 8.0, defect_side="suction")
    >>> s = plan.sections[1]
    >>> s.check.verdict, s.counts["suction"] == s.check.m, s.points.shape == s.normals.shape
    ('ok', True, True)
    """
    refs = [as_part_sampler(r) for r in references]
    if not refs:
        raise InputError("a measurement plan needs at least one reference section")
    ref_part = criterion_part(defect_side)
    width = float(defect_width)
    if not (math.isfinite(width) and width > 0):
        raise InputError(f"defect width l0 must be a positive number of mm, got {defect_width!r}")
    ids = list(range(1, len(refs) + 1)) if section_ids is None else [int(i) for i in section_ids]
    if len(ids) != len(refs) or any(b <= a for a, b in zip(ids, ids[1:], strict=False)):
        raise InputError(f"section ids must be {len(refs)} ascending integers, one per reference, "
                         f"got {list(section_ids or [])!r}")
    heights = [r.height for r in refs]
    if any(b <= a for a, b in zip(heights, heights[1:], strict=False)):
        raise InputError("reference sections must be in ascending height (ascending section id = "
                         "ascending height)")
    marked = {int(i) for i in defective}
    unknown = sorted(marked - set(ids))
    if unknown:
        raise InputError(f"defective section {unknown[0]} is not among the planned sections "
                         f"{', '.join(map(str, ids))}")

    planned = []
    for sid, ref in zip(ids, refs, strict=True):
        names = tuple(ref.part_names)
        if sorted(names) != sorted(_PART_NAMES) or names[0] != "leading_edge":
            raise InputError(f"section {sid}: the reference's parts must be the leading edge and "
                             f"then suction, trailing edge, pressure in some order, got {names}")
        lengths = {n: float(ref.part_length(n)) for n in names}
        l_ref = lengths[ref_part]
        if width >= l_ref:
            raise InputError(
                f"section {sid}: the defect width l0 = {width:g} mm is not below the length of the "
                f"{ref_part} side it is judged on ({l_ref:.4g} mm); estimate the width along the "
                "section, in mm of arc length")
        m = recommended_points(l_ref, width, fraction=fraction, degree=degree)
        spacing = l_ref / (m - 1)
        counts = {}
        for n in names:
            least = MIN_EDGE_POINTS if n in _EDGES else MIN_SIDE_POINTS
            counts[n] = m if n == ref_part else max(math.floor(lengths[n] / spacing + 0.5) + 1,
                                                    least)
        uv, nv, part = [], [], []
        for k, n in enumerate(names):
            pts, nrm = ref.sample_part(n, counts[n])
            pts = np.asarray(pts, dtype=np.float64)[:-1]  # the end join is the next part's start
            nrm = np.asarray(nrm, dtype=np.float64)[:-1]
            uv.append(pts)
            nv.append(nrm / np.linalg.norm(nrm, axis=1, keepdims=True))
            part.append(np.full(len(pts), k))
        uv, nv = np.concatenate(uv), np.concatenate(nv)
        if not (np.all(np.isfinite(uv)) and np.all(np.isfinite(nv))):
            raise InputError(f"section {sid}: the reference gives non-finite points or normals")
        points3, normals3 = _plane_to_3d(frame, uv, ref.height, nv)
        planned.append(PlannedSection(
            section_id=sid, height=float(ref.height),
            status="defective" if sid in marked else "intact",
            part_names=names,
            lengths=types.MappingProxyType(lengths),
            counts=types.MappingProxyType(counts),
            check=density_check(l_ref, width, m, degree, part=ref_part),
            points=_ro(points3), normals=_ro(normals3), part=_ro(np.concatenate(part), np.int64),
        ))
    return MeasurementPlan(tuple(planned), str(defect_side), width, float(fraction), int(degree))
