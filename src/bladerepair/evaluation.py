"""Normal deviation between the repaired surface and the design, and its statistics.

The paper's error (Lyu et al. 2017, section 7, Fig. 11) is the normal error delta of a point Q of
the repaired surface against the designed surface: the distance from Q to its closest point P on
the design, along the design's normal at P. :func:`normal_deviation` computes it for points of
the repaired surface by closest-point projection onto the design
(:meth:`bladerepair.surface.BladeSurface.project`, the package's one projection, which ``compare``
uses too: points sampled in rows of one height, as :func:`sample_surface` makes them on a loft,
take its row method on a design whose v is a height), signed **positive outside the material** (Q
on the side of the design's outward normal: the repaired blade is too fat there), negative inside.

The design is a :class:`~bladerepair.surface.BladeSurface`: read from a STEP or IGES file
(``bladerepair.io.cad.read_surface``, an OCC surface through ``io.cad.from_occ``) or lofted from
dense design sections (:func:`design_from_sections`). Anything with a ``project(points) ->
...signed_distance`` method will do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bladerepair.errors import InputError
from bladerepair.section import Frame
from bladerepair.surface import BladeSurface

__all__ = [
    "ErrorStats",
    "design_from_sections",
    "error_stats",
    "normal_deviation",
    "repaired_region",
    "sample_surface",
]

#: Default sampling of the repaired surface for the deviation: 400 points round the section (the
#: contract's default section samples) and one row every 0.5 mm of span (at least 41).
DEFAULT_SAMPLES_U = 400
SPAN_SAMPLE_SPACING = 0.5


@dataclass(frozen=True, slots=True)
class ErrorStats:
    """Statistics of the unsigned deviation |delta| over a set of points (mm).

    ``max``, ``mean`` and ``rms`` are NaN when ``n_points`` is 0 (written as JSON ``null``).
    """

    max: float
    mean: float
    rms: float
    n_points: int

    def to_dict(self) -> dict:
        """``{"max", "mean", "rms", "n_points"}`` (the contract's ``S``), NaN as None."""
        def clean(x: float):
            return float(x) if math.isfinite(x) else None

        return {"max": clean(self.max), "mean": clean(self.mean), "rms": clean(self.rms),
                "n_points": int(self.n_points)}


def error_stats(deviation, mask=None) -> ErrorStats:
    """Max, mean and RMS of |deviation| over the points where ``mask`` is True.

    Parameters
    ----------
    deviation : (N,) float
        Signed deviations (mm); the sign is dropped.
    mask : (N,) bool, optional
        The points to include (default all).

    Examples
    --------
    >>> error_stats([0.003, -0.004]).rms
    0.0035355339059327377
    """
    d = np.abs(np.asarray(deviation, dtype=np.float64).ravel())
    if mask is not None:
        m = np.asarray(mask, dtype=bool).ravel()
        if m.shape != d.shape:
            raise ValueError(f"mask has shape {m.shape}, deviation {d.shape}")
        d = d[m]
    if not np.all(np.isfinite(d)):
        raise ValueError("deviation contains NaN or infinite values")
    if d.size == 0:
        return ErrorStats(math.nan, math.nan, math.nan, 0)
    return ErrorStats(float(d.max()), float(d.mean()), float(np.sqrt(np.mean(d * d))), int(d.size))


def sample_surface(surface: BladeSurface, n_u: int = DEFAULT_SAMPLES_U, n_v: int | None = None):
    """Points of a surface on a regular parameter grid, with their parameters.

    Parameters
    ----------
    surface : BladeSurface
    n_u : int
        Points round the section (the seam not repeated on a closed surface).
    n_v : int, optional
        Rows along the span, both ends included; default one every 0.5 mm of v, at least 41.

    Returns
    -------
    points : (n_v * n_u, 3) float
        Row by row (v outer, u inner).
    (u, v) : two (n_v * n_u,) float
        The parameters of each point.
    """
    if n_v is None:
        v0, v1 = surface.domain_v
        n_v = max(41, int(math.ceil((v1 - v0) / SPAN_SAMPLE_SPACING)) + 1)
    u, v = surface.grid_parameters(n_u, n_v)
    points = surface.evaluate_grid(u, v).reshape(-1, 3)
    uu, vv = np.meshgrid(u, v)
    return points, (uu.ravel(), vv.ravel())


def normal_deviation(surface: BladeSurface, design, points3=None) -> np.ndarray:
    """Signed normal deviation of points of the repaired surface from the design.

    Parameters
    ----------
    surface : BladeSurface
        The repaired surface; sampled by :func:`sample_surface` when ``points3`` is not given.
    design : BladeSurface or any object with ``project(points) -> .signed_distance``
        The designed surface, oriented with its normal out of the material.
    points3 : (N, 3) float, optional
        Points of the repaired surface to evaluate.

    Returns
    -------
    (N,) float
        Distance to the closest point of the design (mm), positive outside the design's material.

    Examples
    --------
    >>> import numpy as np
    >>> from bladerepair.bspline import interpolate_closed
    >>> from bladerepair.surface import loft_sections
    >>> th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> ring = np.c_[np.cos(th), np.sin(th)]
    >>> design = loft_sections([interpolate_closed(5 * ring)] * 2, [0.0, 10.0], n_u=120)
    >>> fat = loft_sections([interpolate_closed(5.01 * ring)] * 2, [0.0, 10.0], n_u=120)
    >>> d = normal_deviation(fat, design)
    >>> bool(np.allclose(d, 0.01, atol=1e-6))
    True
    """
    if not callable(getattr(design, "project", None)):
        raise TypeError(
            f"design must be a BladeSurface (or have a project method), got {type(design).__name__}"
            ": read a STEP or IGES file with io.cad.read_surface, convert an OCC surface with "
            "io.cad.from_occ"
        )
    if points3 is None:
        points3, _ = sample_surface(surface)
    q = np.asarray(points3, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise ValueError(f"points3 must have shape (N, 3), got {q.shape}")
    return np.asarray(design.project(q).signed_distance)


def repaired_region(v, heights, repaired) -> np.ndarray:
    """Mask of the span-wise region a repair changed: around each run of repaired sections.

    A run of repaired sections i..j owns the span from half-way to the section below i to half-way
    to the section above j (the whole way at the blade's ends): there the loft is shaped by the
    repaired curves more than by the intact ones.

    Parameters
    ----------
    v : (N,) float
        Span-wise parameters (heights, for a loft) of the points.
    heights : (S,) float
        Section heights, increasing.
    repaired : (S,) bool
        Which sections were repaired.

    Returns
    -------
    (N,) bool
    """
    v = np.asarray(v, dtype=np.float64)
    h = np.asarray(heights, dtype=np.float64)
    rep = np.asarray(repaired, dtype=bool)
    if h.shape != rep.shape or h.ndim != 1:
        raise ValueError(f"heights {h.shape} and repaired {rep.shape} must be the same 1-D shape")
    mask = np.zeros(v.shape, dtype=bool)
    i = 0
    while i < len(h):
        if not rep[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(h) and rep[j + 1]:
            j += 1
        lo = -np.inf if i == 0 else 0.5 * (h[i - 1] + h[i])
        hi = np.inf if j == len(h) - 1 else 0.5 * (h[j] + h[j + 1])
        mask |= (v >= lo) & (v <= hi)
        i = j + 1
    return mask


def _edge_tips(curve, samples: int = 4096) -> tuple[float, float]:
    """Parameters of the two edge tips of a closed section curve: the points farthest from its
    samples' centroid, one on each edge (the global maximum, and the local maximum on the
    other edge, found from the sample farthest from the first tip; both refined by Newton on
    ``d/du |p - c|^2 = 0``)."""
    u = np.linspace(0.0, 1.0, samples, endpoint=False)
    p = curve(u)
    centre = p.mean(axis=0)
    first = int(np.argmax(np.linalg.norm(p - centre, axis=1)))
    second = int(np.argmax(np.linalg.norm(p - p[first], axis=1)))
    # the sample farthest from the first tip lies on the other edge, near its tip
    tips = []
    for x in (u[first], u[second]):
        for _ in range(20):
            r, d1, d2 = curve(x) - centre, curve(x, 1), curve(x, 2)
            step = (r @ d1) / (d1 @ d1 + r @ d2)
            x -= float(np.clip(step, -1 / samples, 1 / samples))
            if abs(step) < 1e-14:
                break
        tips.append(float(np.mod(x, 1.0)))
    return tips[0], tips[1]


def _consistent_starts(curves) -> list[float]:
    """The start of each section's curve for the loft: an edge tip, the *same* edge on every
    section.

    The tip farthest from the centroid alone is the leading edge on some sections and the
    trailing edge on others when the two are about as far (a thin,
    nearly symmetric compressor section; sparse points, whose curve bulges differently at each
    edge): the loft then joins one section's leading edge to the next one's trailing edge and
    turns half a turn in between (12 mm off on the synthetic compressor, 40 points a section).
    Of the two tips of each section, the chain that moves least from section to section
    (shortest total distance between consecutive starts, in the common plane) is taken.
    """
    tips = [_edge_tips(c) for c in curves]
    points = [np.array([c(t) for t in pair]) for c, pair in zip(curves, tips, strict=True)]
    # Viterbi over two states per section: cost[j] = shortest chain ending at tip j.
    cost = np.zeros(2)
    back = []
    for i in range(1, len(curves)):
        step = np.linalg.norm(points[i - 1][:, None, :] - points[i][None, :, :], axis=2)
        total = cost[:, None] + step  # (previous tip, this tip)
        back.append(np.argmin(total, axis=0))
        cost = total.min(axis=0)
    choice = [int(np.argmin(cost))]
    for b in reversed(back):
        choice.append(int(b[choice[-1]]))
    choice = np.array(choice[::-1])
    # Its complement (every section's other tip) is as consistent: take the one with the global
    # farthest tip on most sections, which is the earlier rule's choice wherever that held.
    if np.count_nonzero(choice) > len(choice) / 2:
        choice = 1 - choice
    return [tips[i][j] for i, j in enumerate(choice)]


def design_from_sections(
    sections: Sequence, frame: Frame | None = None, *, n_u: int | None = None,
    degree_v: int = 3,
) -> BladeSurface:
    """The design surface lofted from dense design sections (a ``section,x,y,z`` CSV).

    Each section's points, in order round the curve, are interpolated by a closed quintic
    (:func:`bladerepair.bspline.interpolate_closed`, centripetal); the curves are then lofted by
    :func:`bladerepair.surface.loft_sections` without joins. Corresponding points need the same
    start on every section, wherever the file's sections start: an edge tip, a point of the curve
    farthest from its centroid (found by Newton; a vertex would do only to the point spacing, and
    a start that slides 0.15 mm round a 0.2 mm edge radius shifts the correspondence all round
    the section: 0.3 mm off between sections, measured), the same edge on every section
    (:func:`_consistent_starts`).

    Accuracy against the exact design: at the sections it is that of the interpolation of the
    points (about 1e-4 mm with 400 points a section round a 0.1 mm edge radius); between them
    that of the span-wise cubic, falling as the fourth power of the section spacing (measured in
    ``bench/bench_surface.py``).

    Parameters
    ----------
    sections : sequence of (m_i, 3) float
        The points of each section, in order round it, sections in increasing height.
    frame : Frame, optional
        The blade frame (default +z).
    n_u, degree_v
        As for :func:`bladerepair.surface.loft_sections`.

    Raises
    ------
    InputError
        Fewer than two sections, too few points, heights not increasing.
    """
    return _design_loft(sections, frame, n_u=n_u, degree_v=degree_v).surface


@dataclass(frozen=True, eq=False)
class _DesignLoft:
    """:func:`design_from_sections` with what it knows on the way: per section its points in the
    plane (in curve order), their parameters on its curve, and the loft's sample correspondence
    (sample j of section i at curve parameter ``params[i, j]`` and surface u ``u[j]``)."""

    surface: BladeSurface
    curves: list
    points2: list
    point_params: list
    heights: np.ndarray
    params: np.ndarray
    u: np.ndarray


def _design_loft(sections, frame=None, *, n_u=None, degree_v=3) -> _DesignLoft:
    from bladerepair.bspline import parameterize
    from bladerepair.surface import _interp_periodic, _loft

    frame = Frame.from_axis((0.0, 0.0, 1.0)) if frame is None else frame
    curves, heights, points2, point_params = [], [], [], []
    for i, pts in enumerate(sections):
        p = np.asarray(pts, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 7:
            raise InputError(f"design section {i}: expected at least 7 points (N, 3), got {p.shape}")
        uv, h = frame.to_plane(p)
        x, y = uv[:, 0], uv[:, 1]
        if 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0:
            uv = uv[::-1]  # counter-clockwise
        # bspline.interpolate_closed (centripetal), its periodic solve done for both coordinates
        # at once (surface._interp_periodic: the same curve, 2-20x faster).
        u = parameterize(uv, closed=True, exponent=0.5)
        curve = _interp_periodic(np.append(u, 1.0), np.vstack([uv, uv[:1]]))
        curves.append(curve)
        points2.append(uv)
        point_params.append(u)
        heights.append(float(np.mean(h)))
    surface, params, u = _loft(curves, heights, frame, joins=None,
                               starts=_consistent_starts(curves), n_u=n_u, degree_v=degree_v,
                               exponent=1.0)
    return _DesignLoft(surface, curves, points2, point_params, np.array(heights), params, u)
