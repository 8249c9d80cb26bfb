"""A simulated coordinate measuring machine (CMM) for synthetic blades.

It probes each section at equal arc-length spacing along each of the four parts, the joins included
once, adds Gaussian probe noise along the surface normal, optionally reports probe centres (the
surface point moved by the probe radius along the outward normal) with their approach vectors, and
skips the points that fall in a defect. :func:`simulate_to_files` writes the measurement file of
the contract (section 1) and, beside it, the design as dense exact sections.

The point count per part is either given or taken from the paper's density criterion (Lyu et al.
2017, section 4): with m points at equal spacing on a part of length l that carries a defect of
width l0, ``m_min = m_max / 2 <= m <= m_max = 2 k l / l0 + 1`` (k = 5).
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bladerepair._arrays import frozen_copy as _ro
from bladerepair.density import DensityBounds, point_bounds
from bladerepair.errors import InputError
from bladerepair.section import MIN_SECTION_POINTS
from bladerepair.synth.blade import PART_NAMES, SyntheticBlade, SyntheticSection, preset
from bladerepair.synth.defect import Defect, DefectSide

__all__ = [
    "DEFAULT_POINTS_PER_PART",
    "MIN_EDGE_POINTS",
    "SectionPlan",
    "SimulatedMeasurement",
    "SimulationFiles",
    "measure",
    "plan_section",
    "simulate_to_files",
]

#: Points per part (both joins included) when neither counts nor the criterion are asked for.
DEFAULT_POINTS_PER_PART: Mapping[str, int] = types.MappingProxyType(
    {"leading_edge": 9, "suction": 31, "trailing_edge": 9, "pressure": 31}
)
#: Fewest points on an edge arc when the counts come from the criterion: a quintic part needs its
#: 2 joins and a few points between to resolve a small, strongly curved arc.
MIN_EDGE_POINTS = 7
#: Fewest points on a side when the counts come from the criterion.
MIN_SIDE_POINTS = 5
#: The default position of m inside [m_min, m_max]: the paper's example has l / l0 = 3.5, so
#: m in [18, 36], and takes m = 21, that is 18 + 0.15 * 18 rounded.
DEFAULT_DENSITY_FRACTION = 0.15
#: B-spline degree of the criterion (the paper's quintic).
DEGREE = 5


@dataclass(frozen=True, slots=True)
class SectionPlan:
    """How one section is measured.

    Attributes
    ----------
    section_id : int
    height : float
    counts : Mapping[str, int]
        Points per part, both joins counted (adjacent parts share a join, measured once).
    lengths : Mapping[str, float]
        Arc length of each part (mm).
    reference_part : str or None
        The part whose count the density criterion fixed (None for given counts).
    bounds : DensityBounds or None
        The criterion's window for ``reference_part``.
    defective : bool
        Whether the defect applies to this section.
    n_removed : int
        Planned points that fell in the defect and were not measured.
    """

    section_id: int
    height: float
    counts: Mapping[str, int]
    lengths: Mapping[str, float]
    reference_part: str | None
    bounds: DensityBounds | None
    defective: bool
    n_removed: int

    @property
    def status(self) -> str:
        """``defective`` or ``intact``, as written in the measurement file."""
        return "defective" if self.defective else "intact"


@dataclass(frozen=True, slots=True)
class SimulatedMeasurement:
    """The result of :func:`measure`: rows of measured points, all sections together.

    Attributes
    ----------
    section_ids : (N,) int
        Section id of each row (1..S in ascending height unless given).
    points : (N, 3) float
        What the CMM reports: surface points with noise, or probe centres with ``probe_radius``.
    status : (N,) str
        ``intact`` / ``defective`` per row.
    normals : (N, 3) float or None
        Approach vectors (outward unit normals, nz = 0) when a probe radius is given, else None.
    surface_points : (N, 3) float
        The exact, noise-free surface points that were probed.
    surface_normals : (N, 3) float
        The exact outward unit normals there (in the section plane).
    s : (N,) float
        Exact curve parameter of each row on its section.
    part : (N,) int
        Index into ``PART_NAMES`` of the part each row lies on (a join counts for the part it
        starts).
    ids : (S,) int
        Section ids, ascending.
    heights : (S,) float
        Section heights (mm).
    plans : tuple of SectionPlan
    noise : float
        Standard deviation of the probe noise along the normal (mm).
    probe_radius : float or None
    sections : tuple of SyntheticSection
        The exact sections, in the order of ``ids`` (the ground truth).
    """

    section_ids: np.ndarray
    points: np.ndarray
    status: np.ndarray
    normals: np.ndarray | None
    surface_points: np.ndarray
    surface_normals: np.ndarray
    s: np.ndarray
    part: np.ndarray
    ids: np.ndarray
    heights: np.ndarray
    plans: tuple[SectionPlan, ...]
    noise: float
    probe_radius: float | None
    sections: tuple[SyntheticSection, ...]

    @property
    def section_status(self) -> tuple[str, ...]:
        """Status per section, in the order of ``ids``."""
        return tuple(p.status for p in self.plans)

    def rows(self, section_id: int) -> np.ndarray:
        """Indices of the rows of one section."""
        return np.flatnonzero(self.section_ids == section_id)


def _check_count(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 2:
        raise InputError(f"points per part ({where}) must be an integer >= 2, got {value!r}")
    return int(value)


def plan_section(
    section: SyntheticSection,
    *,
    points_per_part: int | Mapping[str, int] | str | None = None,
    defect: Defect | None = None,
    density_fraction: float = DEFAULT_DENSITY_FRACTION,
) -> tuple[dict[str, int], str | None, DensityBounds | None]:
    """Point counts per part for one section.

    Parameters
    ----------
    section : SyntheticSection
    points_per_part : int, mapping, "density" or None
        An int for every part, a mapping with a count for each of ``PART_NAMES``, or ``"density"``
        for the criterion; None means ``"density"`` with a defect and
        ``DEFAULT_POINTS_PER_PART`` without.
    defect : Defect, optional
        Its width l0 and side set the criterion.
    density_fraction : float
        Where m lies in [m_min, m_max] (0 = m_min, 1 = m_max).

    Returns
    -------
    counts : dict
        Points per part, both joins counted.
    reference_part : str or None
    bounds : DensityBounds or None

    Notes
    -----
    With the criterion, the part that carries the defect (the suction side for a leading-edge
    defect, as the paper's l is the suction-side length) gets
    ``m = round(m_min + fraction (m_max - m_min))`` inside the window; that fixes a spacing
    l / (m - 1), and every other part gets the nearest count with the same spacing, at least
    ``MIN_EDGE_POINTS`` on an edge arc and ``MIN_SIDE_POINTS`` on a side. The criterion is a bound
    on the spacing near the defect (l0 / 2k <= l / (m - 1) <= l0 / k, roughly), so equal spacing
    carries it to the other parts.

    References
    ----------
    Lyu et al. (2017), section 4, Eqs. 7-8, and section 7 (l / l0 = 3.5, m in [18, 36], m = 21).
    """
    lengths = {name: section.part_length(name) for name in PART_NAMES}
    if points_per_part is None:
        points_per_part = "density" if defect is not None else DEFAULT_POINTS_PER_PART
    if isinstance(points_per_part, str):
        if points_per_part != "density":
            raise InputError(f"points per part must be a count, a mapping or 'density', "
                             f"got {points_per_part!r}")
        if defect is None:
            raise InputError("the density criterion needs a defect (its width l0)")
        fraction = float(density_fraction)
        if not (math.isfinite(fraction) and 0.0 <= fraction <= 1.0):
            raise InputError(f"density fraction must be in [0, 1], got {density_fraction!r}")
        ref = "suction" if defect.side is DefectSide.LEADING_EDGE else defect.side.value
        bounds = point_bounds(lengths[ref], defect.width, degree=DEGREE)
        lo, hi = bounds.m_min_int, bounds.m_max_int
        if hi < 3 or lo > hi:
            raise InputError(
                f"defect width {defect.width:g} mm is too large for the density criterion on the "
                f"{ref} side ({lengths[ref]:.4g} mm long) at height {section.height:g} mm: "
                f"m_max = {bounds.m_max:.3g}"
            )
        m = min(max(round(bounds.m_min + fraction * (bounds.m_max - bounds.m_min)), lo, 3), hi)
        spacing = lengths[ref] / (m - 1)
        counts = {}
        for name in PART_NAMES:
            if name == ref:
                counts[name] = m
                continue
            least = MIN_EDGE_POINTS if name.endswith("edge") else MIN_SIDE_POINTS
            counts[name] = max(round(lengths[name] / spacing) + 1, least)
        return counts, ref, bounds
    if isinstance(points_per_part, Mapping):
        missing = [n for n in PART_NAMES if n not in points_per_part]
        extra = [n for n in points_per_part if n not in PART_NAMES]
        if missing or extra:
            raise InputError(f"points per part needs a count for each of {', '.join(PART_NAMES)}"
                             f"{'; unknown ' + ', '.join(map(str, extra)) if extra else ''}")
        return {n: _check_count(points_per_part[n], n) for n in PART_NAMES}, None, None
    m = _check_count(points_per_part, "every part")
    return dict.fromkeys(PART_NAMES, m), None, None


def _check_heights(blade: SyntheticBlade, heights) -> np.ndarray:
    h = np.atleast_1d(np.asarray(heights, dtype=np.float64))
    if h.ndim != 1 or h.size == 0 or not np.all(np.isfinite(h)):
        raise InputError(f"heights must be a non-empty list of finite numbers (mm), got {heights!r}")
    if h.size > 1 and not np.all(np.diff(h) > 0):
        raise InputError("heights must be strictly increasing (ascending section id = ascending "
                         "height)")
    lo, hi = blade.span
    outside = h[(h < lo) | (h > hi)]
    if outside.size:
        raise InputError(f"height {outside[0]:g} mm is outside the span [{lo:g}, {hi:g}] mm of "
                         f"blade {blade.name!r}")
    return h


def measure(
    blade: SyntheticBlade,
    heights,
    *,
    points_per_part: int | Mapping[str, int] | str | None = None,
    defect: Defect | None = None,
    noise: float = 0.001,
    probe_radius: float | None = None,
    rng: np.random.Generator | int | None = None,
    density_fraction: float = DEFAULT_DENSITY_FRACTION,
    section_ids=None,
) -> SimulatedMeasurement:
    """Measure a synthetic blade at the given section heights.

    Parameters
    ----------
    blade : SyntheticBlade
    heights : (S,) float
        Section heights (mm), strictly increasing, inside the span.
    points_per_part : int, mapping, "density" or None
        See :func:`plan_section`.
    defect : Defect, optional
        Points in it are not measured; its sections get status ``defective``.
    noise : float
        Standard deviation (mm) of the Gaussian probe noise along the surface normal; 1 µm by
        default, as the paper quotes for contact measurement.
    probe_radius : float, optional
        If given (mm, > 0), the reported points are probe centres, the noisy surface point moved by
        this radius along the outward normal, and ``normals`` holds the approach vectors.
    rng : numpy Generator, int or None
        Random source of the noise; an int seeds it, so the same arguments give the same points.
    density_fraction : float
        Where the criterion's count lies in [m_min, m_max].
    section_ids : (S,) int, optional
        Ids of the sections, ascending; 1..S by default.

    Returns
    -------
    SimulatedMeasurement

    Raises
    ------
    InputError
        For bad heights, counts, noise, probe radius, or a defect that applies to no section or
        leaves a section with fewer than 8 points.

    Notes
    -----
    The noise is drawn for every planned point, the defect's included, before the defect removes
    points: the sound points of a measurement do not change with the defect's size.

    Examples
    --------
    >>> from bladerepair.synth import preset
    >>> m = measure(preset("compressor"), [20.0, 35.0, 50.0], points_per_part=11, rng=0)
    >>> m.points.shape
    (120, 3)
    """
    h = _check_heights(blade, heights)
    noise = float(noise)
    if not (math.isfinite(noise) and noise >= 0.0):
        raise InputError(f"noise must be a standard deviation >= 0 in mm, got {noise!r}")
    if probe_radius is not None:
        probe_radius = float(probe_radius)
        if not (math.isfinite(probe_radius) and probe_radius > 0.0):
            raise InputError(f"probe radius must be a positive length in mm, got {probe_radius!r}")
    ids = np.arange(1, h.size + 1) if section_ids is None else np.asarray(section_ids)
    if ids.shape != h.shape or ids.dtype.kind not in "iu" or (ids.size > 1 and np.any(np.diff(ids) <= 0)):
        raise InputError("section ids must be ascending integers, one per height")
    generator = np.random.default_rng(rng)

    sections = blade.sections(h)
    planned = []  # per section: (s, part index)
    counts_all = []
    for section in sections:
        counts, ref, bounds = plan_section(section, points_per_part=points_per_part,
                                           defect=defect, density_fraction=density_fraction)
        s_parts, k_parts = [], []
        for k, name in enumerate(PART_NAMES):
            m = counts[name]
            length = section.part_length(name)
            # m points including both joins; the end join is the next part's start
            along = length * np.arange(m - 1) / (m - 1)
            s_parts.append(section.part_s_at_arc_length(name, along))
            k_parts.append(np.full(m - 1, k))
        planned.append((np.concatenate(s_parts), np.concatenate(k_parts)))
        counts_all.append((counts, ref, bounds))
    n_total = sum(len(s) for s, _ in planned)
    eps_all = generator.normal(0.0, 1.0, n_total) * noise if noise > 0 else np.zeros(n_total)

    rows = {k: [] for k in ("id", "surface", "normal", "eps", "s", "part", "status")}
    plans = []
    offset = 0
    any_defect = False
    for sid, section, (s, k), (counts, ref, bounds) in zip(ids, sections, planned, counts_all,
                                                            strict=True):
        eps = eps_all[offset:offset + s.size]
        offset += s.size
        defective = defect is not None and defect.applies(section.height, int(sid))
        keep = ~defect.mask(section, s) if defective else np.ones(s.size, bool)
        any_defect |= defective
        if keep.sum() < MIN_SECTION_POINTS:
            what = "the defect leaves" if defective else "the point counts give"
            raise InputError(f"{what} {int(keep.sum())} points on section {int(sid)} (at least "
                             f"{MIN_SECTION_POINTS} are needed); use more points per part"
                             + (" or a narrower defect" if defective else ""))
        s, k, eps = s[keep], k[keep], eps[keep]
        rows["id"].append(np.full(s.size, int(sid)))
        rows["surface"].append(section.point(s))
        rows["normal"].append(section.normal(s))
        rows["eps"].append(eps)
        rows["s"].append(s)
        rows["part"].append(k)
        status = "defective" if defective else "intact"
        rows["status"].append(np.full(s.size, status))
        plans.append(SectionPlan(
            section_id=int(sid), height=float(section.height),
            counts=types.MappingProxyType(counts),
            lengths=types.MappingProxyType({n: section.part_length(n) for n in PART_NAMES}),
            reference_part=ref, bounds=bounds, defective=defective,
            n_removed=int((~keep).sum()),
        ))
    if defect is not None and not any_defect:
        raise InputError("the defect applies to none of the measured sections")

    surface = np.concatenate(rows["surface"])
    normal = np.concatenate(rows["normal"])
    eps = np.concatenate(rows["eps"])
    shift = eps if probe_radius is None else eps + probe_radius
    points = surface + shift[:, None] * normal
    return SimulatedMeasurement(
        section_ids=_ro(np.concatenate(rows["id"]), np.int64),
        points=_ro(points),
        status=_ro(np.concatenate(rows["status"]), str),
        normals=None if probe_radius is None else _ro(normal),
        surface_points=_ro(surface),
        surface_normals=_ro(normal),
        s=_ro(np.concatenate(rows["s"])),
        part=_ro(np.concatenate(rows["part"]), np.int64),
        ids=_ro(ids, np.int64),
        heights=_ro(h),
        plans=tuple(plans),
        noise=noise,
        probe_radius=probe_radius,
        sections=sections,
    )


def design_points(sections: Sequence[SyntheticSection], ids, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(ids (S n,), points (S n, 3)): n exact points per section at equal arc-length spacing."""
    pts = [section.point(section.sample(n)) for section in sections]
    return np.repeat(np.asarray(ids, dtype=np.int64), n), np.concatenate(pts)


@dataclass(frozen=True, slots=True)
class SimulationFiles:
    """What :func:`simulate_to_files` wrote.

    Attributes
    ----------
    measurement_path, design_path : Path
    blade : SyntheticBlade
    measurement : SimulatedMeasurement
    defect : Defect or None
    """

    measurement_path: Path
    design_path: Path
    blade: SyntheticBlade
    measurement: SimulatedMeasurement
    defect: Defect | None


def _fmt(values: Iterable[float]) -> str:
    return ",".join(f"{v:.6g}" for v in values)


def simulate_to_files(
    out,
    *,
    blade: str | SyntheticBlade = "compressor",
    n_sections: int = 11,
    heights=None,
    defect: Defect | None = None,
    points_per_part: int | Mapping[str, int] | str | None = None,
    density_fraction: float = DEFAULT_DENSITY_FRACTION,
    noise: float = 0.001,
    probe_radius: float | None = None,
    seed: int | None = 0,
    design=None,
    design_points_per_section: int = 2000,
    write_status: bool = True,
    comments: Iterable[str] = (),
) -> SimulationFiles:
    """Measure a synthetic blade and write the measurement and the design files.

    Parameters
    ----------
    out : path-like
        The measurement file (contract section 1): ``section,status,x,y,z`` (and ``nx,ny,nz``
        with a probe radius).
    blade : str or SyntheticBlade
        A preset name or a blade.
    n_sections : int
        Sections evenly spaced over the span, excluding hub and tip (ignored with ``heights``).
    heights : (S,) float, optional
        Section heights (mm), strictly increasing.
    defect : Defect, optional
    points_per_part, density_fraction, noise, probe_radius :
        As in :func:`measure`.
    seed : int or None
        Seed of the noise.
    design : path-like, optional
        The design file, ``section,x,y,z``; default ``<out stem>_design.csv`` beside ``out``.
    design_points_per_section : int
        Exact design points per section (>= 2000), at equal arc length, same ids and heights.
    write_status : bool
        Write the ``status`` column (the contract makes it optional).
    comments : iterable of str
        Extra comment lines for both files.

    Returns
    -------
    SimulationFiles

    Raises
    ------
    InputError
        For bad arguments, or if ``out`` and ``design`` are the same file.
    """
    if isinstance(blade, str):
        blade = preset(blade)
    if heights is None:
        heights = blade.heights(n_sections)
    out = Path(out)
    design = out.with_name(f"{out.stem}_design.csv") if design is None else Path(design)
    if design.resolve() == out.resolve():
        raise InputError(f"the design file must differ from the measurement file {str(out)!r}")
    if int(design_points_per_section) != design_points_per_section or design_points_per_section < 2000:
        raise InputError(f"design points per section must be an integer >= 2000, got "
                         f"{design_points_per_section!r}")
    m = measure(blade, heights, points_per_part=points_per_part, defect=defect, noise=noise,
                probe_radius=probe_radius, rng=seed, density_fraction=density_fraction)
    head = [
        f"bladerepair simulate: synthetic blade {blade.name!r} ({blade.description})",
        "units: mm; stacking axis +z; section plane z = height",
        f"span: {blade.span[0]:g} to {blade.span[1]:g} mm",
        f"section heights: {_fmt(m.heights)}",
        f"noise: {noise:g} mm (Gaussian, along the normal); seed: {seed}",
        "probe radius: " + ("none (surface points)" if probe_radius is None else
                            f"{probe_radius:g} mm (points are probe centres, nx,ny,nz approach)"),
    ]
    if defect is not None:
        where = (f"heights {defect.heights[0]:g} to {defect.heights[1]:g} mm" if defect.heights
                 else f"sections {defect.sections[0]} to {defect.sections[1]}")
        head.append(f"defect: {defect.side.value}, center {defect.center:g}, width {defect.width:g} mm, "
                    f"{where}")
    head += [str(c) for c in comments]
    # imported here: io depends on the section module, and the geometry above stands on its own
    from bladerepair.io.measurement import write_design_sections, write_measurements

    write_measurements(out, m.section_ids, m.points,
                       status=list(m.status) if write_status else None,
                       normals=m.normals, comments=head)
    ids, pts = design_points(m.sections, m.ids, int(design_points_per_section))
    write_design_sections(
        design, ids, pts,
        comments=[*head[:4], f"design: exact sections, {int(design_points_per_section)} points each "
                  "at equal arc length, counter-clockwise from the pressure-side end of the leading edge",
                  *[str(c) for c in comments]],
        protected=[out],
    )
    return SimulationFiles(out, design, blade, m, defect)
