"""``bladerepair compare``: the repaired surface against its design (contract section 3).

The job, as one function :func:`compare_dir` that the command line and the demo call:

1. read the repair output folder (``report.outputs.read_outputs``: sections, measured points,
   the lofted surface from memory or ``surface.step``);
2. read the design (:func:`load_design`): a STEP/IGES B-spline surface, or dense design sections
   ``section,x,y,z`` lofted by ``evaluation.design_from_sections`` (:func:`loft_design_sections`,
   its accuracy measured and reported as ``design.fit``);
3. sample the repaired surface densely (:func:`sample_deviation`: ``n_u`` points round each row,
   rows at every section height and ``n_sub`` between; about 1e5 points) and project every sample
   onto the design: the **normal deviation** of Lyu et al. 2017, figure 11, the distance from a
   point Q of the repaired surface to its closest point P on the design, **signed positive where Q
   lies outside the design's material** (excess material), negative inside (missing material);
4. statistics over the whole surface, over the repaired region
   (``report.outputs.repaired_region``) and per section (the samples of the row at that section's
   height), written to ``error.json``;
5. ``error_map.png`` (the unrolled surface coloured by deviation), ``sections_overlay.png`` (the
   worst repaired sections, enlarged where the error is largest), ``error_grid.npz`` (a coarse grid
   for the report's 3D view), and ``report.html`` again with the error parts.

Statistics: ``max`` is over the samples; ``mean`` and ``rms`` are **area-weighted** (each sample
stands for its share of the surface, from the sample grid), so that the edges, where the loft's u
puts many samples on little area, do not dominate them (``mean_samples`` and ``rms_samples`` are
the plain sample statistics of ``evaluation.error_stats``). ``n_points`` is the number of samples.

Projection (:func:`project_onto_design`): :meth:`bladerepair.surface.BladeSurface.project`, the
one closest-point solver of the package (``evaluation.normal_deviation`` calls it too). A lofted
design has ``v = height`` (``surface.py``), so its iso-curve at a sample row's height is the plane
section there; ``project`` sees that (``BladeSurface.height_map``) and that the samples come in
rows, seeds each sample on the design's plane section at its own height and runs Newton from
there (its row method: about 0.7 s for 1e5 samples here). A design whose v is not the height takes the
generic method (correct, a few times slower); so do the rare samples whose row Newton does not
converge (``n_fallback`` in ``error.json``).

Feet on the design's lower or upper edge (sample rows at the ends of a design lofted over the same
sections) are the closest point on that edge, not a normal foot; the difference is second order
in the deviation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline

from bladerepair.errors import InputError
from bladerepair.io.atomic import atomic_write_bytes, atomic_write_json, json_safe
from bladerepair.report.outputs import (
    RepairedRegion,
    RepairOutputs,
    Unrolling,
    read_outputs,
    repaired_region,
    surface_v_at_heights,
)
from bladerepair.section import Frame
from bladerepair.surface import _project_near, _unwrapped

__all__ = [
    "Comparison",
    "DesignSurface",
    "DeviationMap",
    "FAR_MEDIAN",
    "FAR_SHARE",
    "compare_dir",
    "error_document",
    "load_design",
    "loft_design_sections",
    "project_onto_design",
    "sample_deviation",
]

#: A design whose median unsigned deviation from the repaired surface exceeds this (mm) is the
#: wrong part or in the wrong units or position: compare refuses it rather than map noise.
FAR_MEDIAN = 1.0

#: ... nor one farther than :data:`FAR_MEDIAN` over more than this share (%) of the repaired surface.
FAR_SHARE = 5.0

#: Default samples round each row of the repaired surface.
DEFAULT_N_U = 400

#: Default number of rows (about): 400 x 250 = 1e5 samples.
DEFAULT_N_ROWS = 250

_DESIGN_SUFFIXES = {".step": "step", ".stp": "step", ".iges": "iges", ".igs": "iges", ".csv": "sections"}


# --- the design ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DesignSurface:
    """The design as a surface, and where it came from.

    Attributes
    ----------
    surface : BladeSurface
        Oriented with the normal out of the material.
    kind : str
        ``step``, ``iges`` or ``sections``.
    path : Path
    fit : float or None
        For dense sections: the largest distance of the design points from the lofted design
        surface (mm), the accuracy of the loft at the sections.
    n_sections : int or None
    heights : (S,) float or None
        Design section heights (sections only).
    """

    surface: object
    kind: str
    path: Path
    fit: float | None = None
    n_sections: int | None = None
    heights: np.ndarray | None = None


def _section_axis(points: list[np.ndarray]) -> np.ndarray:
    normals = []
    for p in points:
        normals.append(np.linalg.svd(p - p.mean(axis=0), full_matrices=False)[2][-1])
    normals = np.array(normals)
    normals *= np.sign(normals @ normals[0])[:, None]
    axis = normals.mean(axis=0)
    return axis / np.linalg.norm(axis)


def _in_order(p3: np.ndarray, frame: Frame) -> np.ndarray:
    """The points of one section in order round it: as given when they already run round it
    (:func:`_runs_round`), else ordered by ``section.order_points``."""
    p2 = frame.to_plane(p3)[0]
    if _runs_round(p2):
        return p3
    from bladerepair.section import order_points

    return p3[order_points(p2)]


def _runs_round(p2: np.ndarray) -> bool:
    """Whether the closed polygon through the points in the given order is simple and about as
    long as their convex hull's perimeter (a blade section's polygon is at most about 1.5x it).

    Rows in any order make a polygon of chords across the section, many times longer and
    crossing itself; step lengths alone do not tell (random chords are all alike, so their
    largest is within a few times their median).
    """
    from scipy.spatial import ConvexHull

    from bladerepair.section import _crossings

    perimeter = float(np.linalg.norm(np.roll(p2, -1, axis=0) - p2, axis=1).sum())
    try:
        hull = ConvexHull(p2).area  # in 2D, ``area`` is the hull's perimeter
    except Exception:  # all points on one line: let order_points say so
        return False
    return perimeter <= 3.0 * hull and not _crossings(p2)


#: Points per section of the loft of dense design sections. Measured on the synthetic compressor
#: (7 sections of 2000 points): 1600 puts every design point within 5e-5 mm of the loft (the
#: automatic choice, 4000, within 1.3e-6 mm) and the loft within 0.2 um of the exact blade half way
#: between sections either way; 1600 projects in half the time and memory.
DESIGN_N_U = 1600


def loft_design_sections(section_ids, points3, frame: Frame | None = None, *,
                         path="design", n_u: int | None = DESIGN_N_U) -> DesignSurface:
    """Loft dense design sections ``section,x,y,z`` into a surface with ``v = height``.

    The sections (ascending id = ascending height; rows in any order: taken as given when they
    run round the section, else ordered here) are lofted by
    :func:`bladerepair.evaluation.design_from_sections` in ``frame`` (the repaired
    blade's frame when the design's section planes are normal to its axis, so that the design's
    v is the repaired blade's height). Its accuracy is measured here: ``fit`` is the largest
    distance of a design point from the loft's plane section at its height (reported in
    ``error.json``). Between sections the design is unknown to a sections file; the loft
    interpolates with a cubic in height (0.13-0.19 um from the exact synthetic compressor half way
    between 7 sections 8.75 mm apart). Sparse sections are as good as their curves: 40 points a
    section of the compressor miss its thin edges by up to 0.62 mm, at the sections and between.

    Raises
    ------
    InputError
        Fewer than 2 sections, a section with fewer than 20 points, heights not increasing, a
        section that is not planar.
    """
    from bladerepair.errors import FitError
    from bladerepair.evaluation import _design_loft

    ids = np.asarray(section_ids)
    pts = np.asarray(points3, dtype=np.float64)
    unique = np.unique(ids)
    if len(unique) < 2:
        raise InputError(f"{path}: the design needs at least 2 sections, got {len(unique)}")
    groups = [pts[ids == i] for i in unique]
    for i, g in zip(unique, groups, strict=True):
        if len(g) < 20:
            raise InputError(f"{path}: design section {i} has {len(g)} points; dense design "
                             "sections need at least 20 (typically 2000)")
    axis = _section_axis(groups)
    if frame is None or abs(float(axis @ frame.axis)) < 1 - 1e-6:
        frame = Frame.from_axis(axis if frame is None or axis @ frame.axis > 0 else -axis)
    heights = np.array([float(np.mean(g @ frame.axis)) for g in groups])
    if np.any(np.diff(heights) <= 0):
        raise InputError(f"{path}: design section heights must increase with the section id")
    planar = [float(np.ptp(g @ frame.axis)) for g in groups]
    if max(planar) > 1e-3:
        k = int(np.argmax(planar))
        raise InputError(f"{path}: design section {unique[k]} is not planar (its heights spread "
                         f"over {planar[k]:.3g} mm)")
    try:
        ordered = [_in_order(g, frame) for g in groups]
        lofted = _design_loft(ordered, frame, n_u=n_u)
    except FitError as exc:
        raise InputError(f"{path}: cannot loft the design sections ({exc})") from None
    surface = lofted.surface
    fit = 0.0
    for i, h in enumerate(heights):
        iso = surface.iso_v(h)
        iso2 = BSpline.construct_fast(iso.t, frame.to_plane(iso.c)[0], iso.k,
                                      extrapolate=iso.extrapolate)
        # Each point's closest point on the loft's plane section, by Newton from where the
        # resampling put its curve parameter (surface._loft_residuals_near).
        start = _near_parameters(lofted, i, lofted.point_params[i])
        fit = max(fit, float(_project_near(iso2, lofted.points2[i], start).max()))
    return DesignSurface(surface, "sections", Path(path), fit, len(unique), heights)


def _near_parameters(lofted, i: int, t: np.ndarray) -> np.ndarray:
    """Surface u corresponding to the parameters t of section i's curve (between the loft's
    samples, linearly: close to the closest point's parameter, in its basin)."""
    c = lofted.curves[i]
    a, b = float(c.t[c.k]), float(c.t[-c.k - 1])
    period = b - a
    tj = _unwrapped(lofted.params[i], period)
    rel = tj[0] + np.mod(t - tj[0], period)
    return np.interp(rel, np.append(tj, tj[0] + period), np.append(lofted.u, 1.0))


def load_design(path, frame: Frame | None = None) -> DesignSurface:
    """Read the design: STEP/IGES (``io.cad.read_surface``) or dense sections CSV (lofted).

    Raises
    ------
    InputError
        Missing or unreadable file (naming it), an unknown suffix, an unusable design.
    """
    read = _read_design(path)
    if isinstance(read, DesignSurface):
        return read
    ids, pts, p = read
    return loft_design_sections(ids, pts, frame, path=p)


def _read_design(path):
    """The design file read and checked, not yet lofted: a :class:`DesignSurface` (STEP/IGES) or
    ``(ids, points, path)`` of dense sections. Needs no repair folder, so that a bad design is
    reported before the folder is read."""
    p = Path(path)
    kind = _DESIGN_SUFFIXES.get(p.suffix.lower())
    if kind is None:
        raise InputError(f"--design {p}: expected a STEP (.step, .stp), IGES (.igs, .iges) or "
                         "dense sections CSV (.csv) file")
    if p.is_dir():
        raise InputError(f"--design {p}: is a folder, not a file; give the design file")
    if not p.is_file():
        raise InputError(f"--design {p}: no such file")
    if kind == "sections":
        from bladerepair.io.measurement import read_design_sections

        ids, pts = read_design_sections(p)
        return ids, pts, p
    from bladerepair.io.cad import read_surface

    try:
        surface = read_surface(p)
    except InputError as exc:
        raise InputError(f"--design {exc}") from None
    return DesignSurface(surface, kind, p)


# --- projection ---------------------------------------------------------------------------------


def _v_is_height(surface, frame: Frame) -> bool:
    u, v = surface.grid_parameters(24, 9)
    h = surface.evaluate_grid(u, v) @ frame.axis
    scale = max(1.0, float(np.abs(h).max()))
    return bool(np.abs(h - v[:, None]).max() <= 1e-9 * scale)


def project_onto_design(design, points, row_heights=None, frame: Frame | None = None):
    """Closest points on the design of rows of points: :meth:`BladeSurface.project`.

    A lofted design (or its STEP/IGES file) has v = height, and the samples come in rows of one
    height each, so ``project`` takes its row method (seeds on the design's plane section at
    each row's height; see its notes): 1e5 points in about 0.7 s.

    Parameters
    ----------
    design : BladeSurface
        Oriented outward.
    points : (n_v, n_u, 3) float
        Rows of points, each row at one height (plane sections of the repaired surface).
    row_heights, frame
        Not needed any more (the design's own :meth:`~BladeSurface.height_map` gives each point's
        row); accepted for callers of the earlier signature.

    Returns
    -------
    foot : (n_v, n_u, 3) float
    signed : (n_v, n_u) float
        ``|Q - P|``, positive where Q is on the side of the design's outward normal.
    n_fallback : int
        Points that went to the generic method of :meth:`BladeSurface.project` (all of them for a
        design whose v is not a height).
    """
    q = np.asarray(points, dtype=np.float64)
    pr = design.project(q.reshape(-1, 3))
    return pr.foot.reshape(q.shape), pr.signed_distance.reshape(q.shape[:-1]), int(pr.n_generic)


# --- the deviation map --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DeviationMap:
    """Dense samples of the repaired surface and their normal deviation from the design.

    Attributes
    ----------
    u : (n_u,) float
        Surface parameters round each row.
    v : (n_v,) float
        Surface parameter of each row.
    heights : (n_v,) float
        Height of each row (mm).
    points, foot : (n_v, n_u, 3) float
        Samples of the repaired surface and their closest points on the design.
    signed : (n_v, n_u) float
        Normal deviation (mm), positive outside the design's material.
    along : (n_v, n_u) float
        Position along the section (``report.outputs.Unrolling``).
    weights : (n_v, n_u) float
        Surface area each sample stands for (mm^2).
    repaired : (n_v, n_u) bool
        Inside the repaired region.
    section_rows : (S,) int
        Row of each section height (-1 where the section lies outside the design).
    n_fallback : int
        Samples projected by the generic method.
    """

    u: np.ndarray
    v: np.ndarray
    heights: np.ndarray
    points: np.ndarray
    foot: np.ndarray
    signed: np.ndarray
    along: np.ndarray
    weights: np.ndarray
    repaired: np.ndarray
    section_rows: np.ndarray
    n_fallback: int = 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.signed.shape


def _row_heights(section_heights: np.ndarray, lo: float, hi: float, n_rows: int):
    """Row heights: every section height in [lo, hi] and ``n_sub`` rows per interval."""
    h = np.asarray(section_heights, dtype=np.float64)
    knots = np.unique(np.r_[np.clip(h, lo, hi), lo, hi])
    n_sub = max(8, int(math.ceil((n_rows - 1) / max(len(knots) - 1, 1))))
    rows = [np.linspace(a, b, n_sub, endpoint=False) for a, b in zip(knots[:-1], knots[1:], strict=True)]
    rows.append(knots[-1:])
    out = np.concatenate(rows)
    section_rows = np.array([int(np.argmin(np.abs(out - x))) if lo - 1e-9 <= x <= hi + 1e-9 else -1
                             for x in h])
    for k, r in enumerate(section_rows):
        if r >= 0:
            out[r] = h[k]  # exactly the section height
    return out, section_rows


def _area_weights(points: np.ndarray, closed_u: bool) -> np.ndarray:
    """Area share of each grid sample: half the distances to its u and v neighbours, multiplied
    (the parameter lines of a blade loft are close to orthogonal)."""
    if closed_u:
        du = 0.5 * (np.linalg.norm(np.roll(points, -1, axis=1) - points, axis=2)
                    + np.linalg.norm(points - np.roll(points, 1, axis=1), axis=2))
    else:
        step = np.linalg.norm(np.diff(points, axis=1), axis=2)
        du = 0.5 * (np.pad(step, ((0, 0), (1, 0))) + np.pad(step, ((0, 0), (0, 1))))
    step_v = np.linalg.norm(np.diff(points, axis=0), axis=2)
    dv = 0.5 * (np.pad(step_v, ((1, 0), (0, 0))) + np.pad(step_v, ((0, 1), (0, 0))))
    return du * dv


def _bbox(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = points.reshape(-1, 3)
    return p.min(axis=0), p.max(axis=0)


def sample_deviation(outputs: RepairOutputs, design: DesignSurface, *, n_u: int = DEFAULT_N_U,
                     n_rows: int = DEFAULT_N_ROWS, region: RepairedRegion | None = None,
                     unrolling: Unrolling | None = None, timings: dict | None = None) -> DeviationMap:
    """Sample the repaired surface and measure each sample's normal deviation from the design.

    Rows at every section height and between (about ``n_rows`` in all), ``n_u`` samples each at
    equal steps of the surface's u (a loft's u spaces points by arc length and turning, so the
    edges are resolved). Only the heights that the design covers are sampled.

    Raises
    ------
    InputError
        The design does not overlap the repaired surface, or lies far from it (median unsigned
        deviation above :data:`FAR_MEDIAN`).
    """
    timings = {} if timings is None else timings
    surface, frame, dsurf = outputs.surface, outputs.frame, design.surface
    unrolling = unrolling or Unrolling.of(outputs)
    t0 = time.perf_counter()
    # Heights covered by both.
    du, dv = dsurf.grid_parameters(64, 33)
    dgrid = dsurf.evaluate_grid(du, dv)
    d_lo, d_hi = _bbox(dgrid)
    ru, rv = surface.grid_parameters(64, 33)
    rgrid = surface.evaluate_grid(ru, rv)
    r_lo, r_hi = _bbox(rgrid)
    tol = 1e-6 * max(1.0, float(np.abs(rgrid).max()))
    if np.any(d_lo > r_hi + tol) or np.any(r_lo > d_hi + tol):
        raise InputError(
            f"--design {design.path}: the design does not overlap the repaired surface (bounding "
            f"boxes {np.round(d_lo, 3).tolist()}..{np.round(d_hi, 3).tolist()} and "
            f"{np.round(r_lo, 3).tolist()}..{np.round(r_hi, 3).tolist()} mm); wrong part, units "
            "or position?"
        )
    if _v_is_height(dsurf, frame):
        lo, hi = dsurf.domain_v
    else:
        design_h = dgrid @ frame.axis
        lo, hi = float(design_h.min()), float(design_h.max())
    lo, hi = max(lo, float(outputs.heights[0])), min(hi, float(outputs.heights[-1]))
    if not hi > lo:
        raise InputError(f"--design {design.path}: the design does not cover the heights of the "
                         f"repaired sections ({outputs.heights[0]:g} to {outputs.heights[-1]:g} mm)")
    heights, section_rows = _row_heights(outputs.heights, lo, hi, n_rows)
    v = surface_v_at_heights(surface, frame, heights)
    u, _ = surface.grid_parameters(int(n_u), 2)
    points = surface.evaluate_grid(u, v)
    timings["sample"] = time.perf_counter() - t0

    # Far-away check on a coarse subset first (cheap), then the whole grid.
    t0 = time.perf_counter()
    sub_r = np.unique(np.linspace(0, len(heights) - 1, 12).round().astype(int))
    sub_c = np.arange(0, len(u), max(1, len(u) // 40))
    _, coarse, _ = project_onto_design(dsurf, points[np.ix_(sub_r, sub_c)], heights[sub_r], frame)
    median = float(np.median(np.abs(coarse)))
    if not median <= FAR_MEDIAN:
        raise InputError(
            f"--design {design.path}: the design lies {median:.3g} mm (median) from the repaired "
            f"surface, more than {FAR_MEDIAN:g} mm: wrong part, units or position?"
        )
    foot, signed, n_fallback = project_onto_design(dsurf, points, heights, frame)
    timings["project"] = time.perf_counter() - t0
    # Close in the median but far over part of the surface: a design that only partly matches
    # (another blade, or sections of which some are misplaced) would otherwise give a map of its
    # own errors.
    far = float(np.percentile(np.abs(signed), 100.0 - FAR_SHARE))
    if not far <= FAR_MEDIAN:
        raise InputError(
            f"--design {design.path}: the design lies more than {FAR_MEDIAN:g} mm from the "
            f"repaired surface over more than {FAR_SHARE:g} % of it (the {100 - FAR_SHARE:g}th "
            f"percentile is {far:.3g} mm, the largest {float(np.abs(signed).max()):.3g} mm): wrong "
            "part, units or position, or not a design file (dense design sections or STEP/IGES)?"
        )

    t0 = time.perf_counter()
    along, _ = unrolling.rows(points, heights)
    weights = _area_weights(points, surface.closed_u)
    if region is None:
        region = repaired_region(outputs, unrolling)
    mask = region.contains(along, heights[:, None])
    timings["region"] = time.perf_counter() - t0
    return DeviationMap(u=u, v=v, heights=heights, points=points, foot=foot, signed=signed,
                        along=along, weights=weights, repaired=mask, section_rows=section_rows,
                        n_fallback=n_fallback)


# --- error.json ---------------------------------------------------------------------------------


def _stats(signed: np.ndarray, weights: np.ndarray) -> dict:
    """S of the contract: unsigned max, area-weighted mean and rms, n_points; plus the signed
    range, the area (mm^2) and the plain sample mean and rms (``evaluation.error_stats``)."""
    from bladerepair.evaluation import error_stats

    s = np.asarray(signed, dtype=np.float64).ravel()
    w = np.asarray(weights, dtype=np.float64).ravel()
    if s.size == 0:
        return {"max": None, "mean": None, "rms": None, "n_points": 0, "signed_min": None,
                "signed_max": None, "area": 0.0, "mean_samples": None, "rms_samples": None}
    a = np.abs(s)
    wsum = float(w.sum())
    if wsum <= 0:
        w, wsum = np.ones_like(a), float(a.size)
    plain = error_stats(s).to_dict()
    return {
        "max": float(a.max()),
        "mean": float((w * a).sum() / wsum),
        "rms": float(math.sqrt((w * a * a).sum() / wsum)),
        "n_points": int(a.size),
        "signed_min": float(s.min()),
        "signed_max": float(s.max()),
        "area": wsum,
        "mean_samples": plain["mean"],
        "rms_samples": plain["rms"],
    }


REGION_DEFINITION = (
    "repaired region: for each run of consecutive repaired sections, the heights from half the "
    "spacing below its first section to half the spacing above its last; at a height there, the "
    "gap (longest stretch along the section between consecutive measured points) of the run's "
    "repaired section nearest in height"
)


def error_document(outputs: RepairOutputs, dev: DeviationMap, design: DesignSurface,
                   region: RepairedRegion, *, timings: dict | None = None) -> dict:
    """The ``error.json`` document (contract section 3, with added fields)."""
    sections = []
    for k, sid in enumerate(outputs.section_ids):
        r = int(dev.section_rows[k])
        row = {"section": int(sid), "status": outputs.status[k], "height": float(outputs.heights[k])}
        if r < 0:
            row.update({"max": None, "rms": None, "mean": None, "n_points": 0})
        else:
            st = _stats(dev.signed[r], dev.weights[r])
            row.update({key: st[key] for key in ("max", "rms", "mean", "n_points", "signed_min",
                                                  "signed_max")})
            if k in region.gaps:
                in_gap = dev.repaired[r]
                gs = _stats(dev.signed[r][in_gap], dev.weights[r][in_gap])
                row["gap_max"], row["gap_rms"] = gs["max"], gs["rms"]
        sections.append(row)
    worst = np.unravel_index(int(np.argmax(np.abs(dev.signed))), dev.signed.shape)
    worst_rep = None
    if dev.repaired.any():
        masked = np.where(dev.repaired, np.abs(dev.signed), -1.0)
        wr = np.unravel_index(int(np.argmax(masked)), masked.shape)
        worst_rep = {"point": dev.points[wr], "deviation": float(dev.signed[wr]),
                     "height": float(dev.heights[wr[0]]), "along": float(dev.along[wr])}
    doc = {
        "units": "mm",
        "all": _stats(dev.signed, dev.weights),
        "repaired": _stats(dev.signed[dev.repaired], dev.weights[dev.repaired]),
        "sections": sections,
        "deviation": "normal deviation of the repaired surface from the design; signed positive "
                     "outside the design's material; max over samples, mean and rms area-weighted",
        "design": {"path": str(design.path), "kind": design.kind, "fit": design.fit,
                   "n_sections": design.n_sections},
        "n_u": int(dev.shape[1]),
        "n_v": int(dev.shape[0]),
        "height_range": [float(dev.heights[0]), float(dev.heights[-1])],
        "n_fallback": int(dev.n_fallback),
        "worst": {"point": dev.points[worst], "deviation": float(dev.signed[worst]),
                  "height": float(dev.heights[worst[0]]), "along": float(dev.along[worst])},
        "worst_repaired": worst_rep,
        "repaired_region": dict(region.to_dict(outputs.section_ids), definition=REGION_DEFINITION),
        "timings": dict(timings or {}),
    }
    return json_safe(doc)


def _coarse_grid(dev: DeviationMap, n_u: int = 120, n_v: int = 40) -> dict:
    """A coarse sub-grid of the map for the report's 3D view (every section row kept)."""
    cols = np.unique(np.linspace(0, dev.shape[1] - 1, min(n_u, dev.shape[1])).round().astype(int))
    rows = np.linspace(0, dev.shape[0] - 1, min(n_v, dev.shape[0])).round().astype(int)
    rows = np.unique(np.r_[rows, dev.section_rows[dev.section_rows >= 0]])
    sel = np.ix_(rows, cols)
    return {"points": dev.points[sel], "signed": dev.signed[sel], "repaired": dev.repaired[sel],
            "heights": dev.heights[rows], "along": dev.along[sel]}


def write_error_grid(path, dev: DeviationMap, *, protected=()) -> None:
    """``error_grid.npz``: the coarse grid of :func:`_coarse_grid` (read by the report)."""
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **_coarse_grid(dev))
    atomic_write_bytes(path, buf.getvalue(), protected=protected)


# --- the job ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Comparison:
    """What :func:`compare_dir` computed and wrote.

    Attributes
    ----------
    document : dict
        ``error.json``.
    deviation : DeviationMap
    region : RepairedRegion
    design : DesignSurface
    files : tuple of Path
    timings : dict
    """

    document: dict
    deviation: DeviationMap
    region: RepairedRegion
    design: DesignSurface
    files: tuple = ()
    timings: dict = field(default_factory=dict)


def compare_dir(out_dir, design, *, surface=None, n_u: int = DEFAULT_N_U,
                n_rows: int = DEFAULT_N_ROWS, figures: bool = True, report: bool = True,
                protected=()) -> Comparison:
    """Compare the repair in ``out_dir`` with a design (contract section 3).

    Parameters
    ----------
    out_dir : path-like
        A folder written by ``bladerepair repair``.
    design : path-like or DesignSurface
        STEP/IGES file or dense design sections CSV.
    surface : BladeSurface, optional
        The repaired surface in memory (otherwise ``out_dir/surface.step``).
    n_u, n_rows : int
        Samples round each row and (about) the number of rows.
    figures : bool
        Write ``error_map.png`` and ``sections_overlay.png``.
    report : bool
        Re-write ``report.html`` with the error parts.
    protected : iterable of paths
        Input files never to overwrite (the design is always protected).

    Returns
    -------
    Comparison

    Raises
    ------
    InputError
        A folder without the repair's files ("run bladerepair repair first"), a missing or
        unreadable design, a design that does not overlap or lies far away.
    """
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    if not isinstance(design, DesignSurface):
        design = _read_design(design)  # a missing or unreadable design first: no folder needed
    timings["design"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    outputs = read_outputs(out_dir, surface=surface, need_surface=True)
    timings["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if not isinstance(design, DesignSurface):
        ids, pts, path = design
        design = loft_design_sections(ids, pts, outputs.frame, path=path)
    timings["design"] += time.perf_counter() - t0
    protected = (*tuple(protected), design.path)
    unrolling = Unrolling.of(outputs)
    t0 = time.perf_counter()
    region = repaired_region(outputs, unrolling)
    timings["region"] = time.perf_counter() - t0
    dev = sample_deviation(outputs, design, n_u=n_u, n_rows=n_rows, region=region,
                           unrolling=unrolling, timings=timings)
    out = Path(out_dir)
    files = []
    if figures:
        from bladerepair.report.figures import error_map_figure, save_png, sections_overlay_figure

        t0 = time.perf_counter()
        save_png(error_map_figure(dev, region, outputs), out / "error_map.png", protected=protected)
        timings["error_map"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        save_png(sections_overlay_figure(dev, region, outputs), out / "sections_overlay.png",
                 protected=protected)
        timings["overlay"] = time.perf_counter() - t0
        files += [out / "error_map.png", out / "sections_overlay.png"]
    write_error_grid(out / "error_grid.npz", dev, protected=protected)
    files.append(out / "error_grid.npz")
    timings["total"] = time.perf_counter() - t_all
    doc = error_document(outputs, dev, design, region, timings=timings)
    atomic_write_json(out / "error.json", doc, protected=protected)
    files.insert(0, out / "error.json")
    if report:
        from bladerepair.report import write_report

        t0 = time.perf_counter()
        files.append(write_report(out, surface=outputs.surface, protected=protected))
        timings["report"] = time.perf_counter() - t0
    return Comparison(doc, dev, region, design, tuple(files), timings)
