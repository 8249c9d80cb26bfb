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

Projection (:func:`project_onto_design`). ``evaluation.normal_deviation`` projects with the
generic closest-point Newton of :meth:`BladeSurface.project` (about 5-8 s for 1e5 points here). A
lofted design has ``v = height`` (``surface.py``), so its iso-curve at a sample row's height is the
plane section there, and in v the surface is a polynomial of degree ``k_v`` on each knot span. For
each row we therefore build once the curves ``A_m(u) = d^m S / dv^m (u, v_row)``, m = 0..k_v (the
control points contracted with the v-basis derivatives at v_row); then
``S(u, v_row + d) = sum_m A_m(u) d^m / m!`` is *exact* on the knot span (one-sided at a knot,
where only the d^k_v term jumps and |d| is micrometres: a window keeps that error below 1e-12 mm),
and a Newton step in (u, d) for all 1e5 points at once costs one evaluation of the u-basis
(Cox-de Boor, vectorised) and a gather of 6 x 4 control points a point. Seeds: the nearest of
one point a u knot span on the row (a KD-tree a row), refined by a parabola. Points that do not
converge go to :meth:`BladeSurface.project`. A design whose v is not the height goes to
:meth:`BladeSurface.project` entirely (correct, about 10x slower).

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
from scipy.spatial import cKDTree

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

__all__ = [
    "Comparison",
    "DesignSurface",
    "DeviationMap",
    "FAR_MEDIAN",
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

#: Default samples round each row of the repaired surface.
DEFAULT_N_U = 400

#: Default number of rows (about): 400 x 250 = 1e5 samples.
DEFAULT_N_ROWS = 250

#: Newton stops for a point when its step moves the foot less than this (mm). Convergence is
#: quadratic, and a foot off by e changes the distance by about e^2 / (2 |Q - P|) + e^2 kappa:
#: 1e-8 mm leaves errors below 1e-12 mm.
_STEP_TOL = 1e-8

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
    """The points of one section in order round it: as given when consecutive points are
    neighbours (steps within 8x their median), else ordered by ``section.order_points``."""
    p2 = frame.to_plane(p3)[0]
    steps = np.linalg.norm(np.roll(p2, -1, axis=0) - p2, axis=1)
    if steps.max() <= 8.0 * np.median(steps):
        return p3
    from bladerepair.section import order_points

    return p3[order_points(p2)]


#: Points per section of the loft of dense design sections. Measured on the synthetic compressor
#: (7 sections of 2000 points): 1600 puts every design point within 5e-5 mm of the loft (the
#: automatic choice, 4000, within 1.3e-6 mm) and the loft within 0.2 um of the exact blade half way
#: between sections either way; 1600 projects in half the time and memory.
DESIGN_N_U = 1600


def loft_design_sections(section_ids, points3, frame: Frame | None = None, *,
                         path="design", n_u: int | None = DESIGN_N_U) -> DesignSurface:
    """Loft dense design sections ``section,x,y,z`` into a surface with ``v = height``.

    The sections (ascending id = ascending height; points in order round each, or ordered here)
    are lofted by :func:`bladerepair.evaluation.design_from_sections` in ``frame`` (the repaired
    blade's frame when the design's section planes are normal to its axis, so that the design's
    v is the repaired blade's height). Its accuracy is measured here: ``fit`` is the largest
    distance of a design point from the loft's plane section at its height (reported in
    ``error.json``). Between sections the design is unknown to a sections file; the loft
    interpolates with a cubic in height (0.13-0.19 um from the exact synthetic compressor half way
    between 7 sections 8.75 mm apart).

    Raises
    ------
    InputError
        Fewer than 2 sections, a section with fewer than 20 points, heights not increasing, a
        section that is not planar.
    """
    from bladerepair.bspline import project_points
    from bladerepair.errors import FitError
    from bladerepair.evaluation import design_from_sections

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
        surface = design_from_sections(ordered, frame, n_u=n_u)
    except FitError as exc:
        raise InputError(f"{path}: cannot loft the design sections ({exc})") from None
    fit = 0.0
    for h, g in zip(heights, ordered, strict=True):
        iso = surface.iso_v(h)
        iso2 = BSpline.construct_fast(iso.t, frame.to_plane(iso.c)[0], iso.k,
                                      extrapolate=iso.extrapolate)
        fit = max(fit, float(project_points(iso2, frame.to_plane(g)[0]).distance.max()))
    return DesignSurface(surface, "sections", Path(path), fit, len(unique), heights)


def load_design(path, frame: Frame | None = None) -> DesignSurface:
    """Read the design: STEP/IGES (``io.cad.read_surface``) or dense sections CSV (lofted).

    Raises
    ------
    InputError
        Missing or unreadable file (naming it), an unknown suffix, an unusable design.
    """
    p = Path(path)
    kind = _DESIGN_SUFFIXES.get(p.suffix.lower())
    if kind is None:
        raise InputError(f"--design {p}: expected a STEP (.step, .stp), IGES (.igs, .iges) or "
                         "dense sections CSV (.csv) file")
    if not p.is_file():
        raise InputError(f"--design {p}: no such file")
    if kind == "sections":
        from bladerepair.io.measurement import read_design_sections

        ids, pts = read_design_sections(p)
        return loft_design_sections(ids, pts, frame, path=p)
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


def _basis_derivatives(x: np.ndarray, t: np.ndarray, k: int, n: int):
    """The k + 1 nonzero B-spline basis functions at x and their derivatives up to order n.

    Cox-de Boor values of every degree 0..k on the span of each x (Piegl & Tiller, The NURBS Book,
    Algorithm A2.2, vectorised over x), derivatives by the recurrence
    ``N'_{i,p} = p (N_{i,p-1} / (t_{i+p} - t_i) - N_{i+1,p-1} / (t_{i+p+1} - t_{i+1}))``
    (ibid., eq. 2.7) from the lower degrees. About 10 ms for 1e5 points at k = 5 (scipy's
    ``design_matrix`` alone takes 40 ms and has no derivatives).

    Parameters
    ----------
    x : (N,) float
        Inside the domain [t[k], t[-k-1]].

    Returns
    -------
    first : (N,) int
        Index of the first nonzero basis function (span - k).
    ders : (n + 1, N, k + 1) float
    """
    n_basis = len(t) - k - 1
    span = np.clip(np.searchsorted(t, x, side="right") - 1, k, n_basis - 1)
    m = len(x)
    left = [None] + [x - t[span + 1 - j] for j in range(1, k + 1)]
    right = [None] + [t[span + j] - x for j in range(1, k + 1)]
    # table[p][r]: degree-p function span - p + r (rows contiguous). The denominators are knot
    # differences t[span + r + 1] - t[span + 1 - j + r] >= t[span + 1] - t[span] > 0.
    table = [[np.ones(m)]]
    for j in range(1, k + 1):
        prev = table[-1]
        cur = []
        saved = np.zeros(m)
        for r in range(j):
            temp = prev[r] / (right[r + 1] + left[j - r])
            cur.append(saved + right[r + 1] * temp)
            saved = left[j - r] * temp
        cur.append(saved)
        table.append(cur)

    def raise_degree(lower: list, p: int) -> list:
        # lower[r]: derivative of degree-(p-1) function span - p + 1 + r, r = 0..p-1
        out = []
        for r in range(p + 1):
            i = span - p + r
            term = np.zeros(m)
            if r >= 1:  # N_{i,p-1} = lower[r - 1]
                den = t[i + p] - t[i]
                term += np.divide(lower[r - 1], den, out=np.zeros(m), where=den > 0)
            if r < p:  # N_{i+1,p-1} = lower[r]
                den = t[i + p + 1] - t[i + 1]
                term -= np.divide(lower[r], den, out=np.zeros(m), where=den > 0)
            out.append(p * term)
        return out

    ders = np.empty((n + 1, m, k + 1))
    ders[0] = np.stack(table[k], axis=1)
    for j in range(1, n + 1):
        d = table[k - j]
        for p in range(k - j + 1, k + 1):
            d = raise_degree(d, p)
        ders[j] = np.stack(d, axis=1)
    return span - k, ders


def _row_window(tv: np.ndarray, kv: int, v0: np.ndarray, dom: tuple[float, float], bound: float):
    """Interval [lo, hi] of d = v - v0 on which the Taylor polynomial at v0 is exact, per row.

    The v-derivatives at v0 are right-sided (scipy evaluates on the span t[l] <= v < t[l+1]):
    exact up to the next knot. Below v0, exact down to the previous knot, unless v0 is a knot,
    where the k_v-th derivative jumps: then |d| is allowed while |jump| |d|^k_v / k_v! <= 1e-12 mm
    (|jump| <= 2 ``bound``).
    """
    knots = np.unique(tv)
    nxt = knots[np.minimum(np.searchsorted(knots, v0 + 1e-12, side="left"), len(knots) - 1)]
    prv = knots[np.maximum(np.searchsorted(knots, v0 - 1e-12, side="left") - 1, 0)]
    on_knot = np.min(np.abs(knots[None, :] - v0[:, None]), axis=1) <= 1e-12
    small = (1e-12 * math.factorial(kv) / max(2 * bound, 1e-300)) ** (1.0 / kv)
    hi = np.where(nxt > v0, nxt, dom[1]) - v0
    lo = np.where(on_knot, -np.minimum(v0 - prv, small), prv - v0)
    lo = np.maximum(lo, dom[0] - v0)
    hi = np.minimum(hi, dom[1] - v0)
    return lo, hi


def _taylor(E, d, kv):
    """S, Su, Sv, Suu, Suv, Svv at (u, v0 + d) from E[nu] = (N, kv + 1, 3), the u-derivatives nu
    of the row curves A_m(u) = d^m S / dv^m (u, v0)."""
    n = len(d)
    w = np.empty((kv + 1, n))
    w[0] = 1.0
    for m in range(1, kv + 1):
        w[m] = w[m - 1] * d / m
    E0, E1 = E[0], E[1]
    S = np.einsum("mn,nmd->nd", w, E0)
    Su = np.einsum("mn,nmd->nd", w, E1)
    Sv = np.einsum("mn,nmd->nd", w[:kv], E0[:, 1:])
    if len(E) < 3:
        return S, Su, Sv, None, None, None
    Suu = np.einsum("mn,nmd->nd", w, E[2])
    Suv = np.einsum("mn,nmd->nd", w[:kv], E1[:, 1:])
    Svv = np.einsum("mn,nmd->nd", w[: kv - 1], E0[:, 2:]) if kv >= 2 else np.zeros_like(S)
    return S, Su, Sv, Suu, Suv, Svv


class _RowCurves:
    """The curves A_m(u) = d^m S / dv^m (u, v0_row) of a surface at fixed rows v0, m = 0..k_v, and
    their vectorised evaluation at (row, u) for any mix of rows."""

    def __init__(self, surface, v0: np.ndarray):
        self.ku, self.kv = surface.degree_u, surface.degree_v
        self.tu = np.asarray(surface.knots_u, dtype=np.float64)
        tv = np.asarray(surface.knots_v, dtype=np.float64)
        cp = np.asarray(surface.control_points)
        if surface.periodic_u:
            cp = np.concatenate([cp, cp[: self.ku]], axis=0)
        n_bv = cp.shape[1]
        eye = BSpline.construct_fast(tv, np.eye(n_bv), self.kv, extrapolate=False)
        basis = np.stack([eye(v0, nu=m) for m in range(self.kv + 1)])  # (kv+1, n_v, n_bv)
        # (n_v, n_bu, kv+1, 3): row, u control point, v-derivative, coordinate
        self.coef = np.ascontiguousarray(np.einsum("mvb,ubd->vumd", basis, cp))
        self.n_bu = self.coef.shape[1]
        self._flat = self.coef.reshape(-1, (self.kv + 1) * 3)
        self.a_u, self.b_u = surface.domain_u
        self.closed = surface.closed_u
        self.bound = float(np.abs(self.coef[:, :, self.kv]).max())

    def wrap(self, u: np.ndarray) -> np.ndarray:
        if self.closed:
            return self.a_u + np.mod(u - self.a_u, self.b_u - self.a_u)
        return np.clip(u, self.a_u, self.b_u)

    def values(self, rows: np.ndarray, u: np.ndarray, nu: int) -> list[np.ndarray]:
        """[E_0, ..., E_nu], each (N, kv+1, 3): u-derivatives of the row curves at u."""
        u = self.wrap(u)
        first, b = _basis_derivatives(u, self.tu, self.ku, nu)
        idx = (rows * self.n_bu + first)[:, None] + np.arange(self.ku + 1)[None, :]
        blocks = np.take(self._flat, idx, axis=0)  # (N, ku+1, (kv+1)*3)
        shape = (len(u), self.kv + 1, 3)
        return [np.matmul(b[j][:, None, :], blocks).reshape(shape) for j in range(nu + 1)]


def _newton(curves: _RowCurves, rows, q, u, lo, hi, edge_lo, edge_hi, cap_u, iterations=30):
    """Closest points of q (N, 3) on S(u, v0_row + d): safeguarded Newton in (u, d).

    Steps are clipped (u to ``cap_u``, d to its window [lo, hi]); a step that made the distance
    grow is halved back at the next evaluation (no extra evaluation for the others); at a bound
    of d with the step pointing out, u alone moves (the foot slides along the edge). A point stops
    when its step moves the foot less than ``_STEP_TOL`` (converged); the values evaluated before
    that step are its result. Not converged: out of iterations, or held at a bound of the Taylor
    window that is not the design's edge. Returns u, d, foot S, Su x Sv (unnormalised), converged.
    """
    kv = curves.kv
    n = len(q)
    d = np.zeros(n)
    prev_u, prev_d = u.copy(), d.copy()
    prev_f = np.full(n, np.inf)
    last_su, last_sd = np.zeros(n), np.zeros(n)
    foot = np.empty((n, 3))
    su_out = np.empty((n, 3))
    sv_out = np.empty((n, 3))
    finished = np.zeros(n, dtype=bool)
    active = np.arange(n)
    for _ in range(iterations):
        if active.size == 0:
            break
        E = curves.values(rows[active], u[active], 2)
        S, Su, Sv, Suu, Suv, Svv = _taylor(E, d[active], kv)
        r = S - q[active]
        f = np.einsum("ij,ij->i", r, r)
        uphill = f > prev_f[active] * (1 + 1e-12) + 1e-30
        # Uphill by round-off after a step below the tolerance: converged where it was before.
        stalled = uphill & (np.abs(last_su[active]) * np.sqrt(np.einsum("ij,ij->i", Su, Su))
                            + np.abs(last_sd[active]) * np.sqrt(np.einsum("ij,ij->i", Sv, Sv))
                            <= 10 * _STEP_TOL)
        if np.any(stalled):
            finished[active[stalled]] = True
            keep = ~stalled
            active, S, Su, Sv, Suu, Suv, Svv, r, f, uphill = (
                x[keep] for x in (active, S, Su, Sv, Suu, Suv, Svv, r, f, uphill))
            if active.size == 0:
                break
        if np.any(uphill):  # go back half way, evaluate again next time
            b = active[uphill]
            last_su[b] *= 0.5
            last_sd[b] *= 0.5
            u[b] = curves.wrap(prev_u[b] + last_su[b])
            d[b] = prev_d[b] + last_sd[b]
        ok = ~uphill
        a_ok = active[ok]
        S, Su, Sv, Suu, Suv, Svv, r = (x[ok] for x in (S, Su, Sv, Suu, Suv, Svv, r))
        foot[a_ok], su_out[a_ok], sv_out[a_ok] = S, Su, Sv
        prev_u[a_ok], prev_d[a_ok], prev_f[a_ok] = u[a_ok], d[a_ok], f[ok]
        da, la, ha = d[a_ok], lo[a_ok], hi[a_ok]
        g1 = np.einsum("ij,ij->i", r, Su)
        g2 = np.einsum("ij,ij->i", r, Sv)
        a11 = np.einsum("ij,ij->i", Su, Su)
        a12 = np.einsum("ij,ij->i", Su, Sv)
        a22 = np.einsum("ij,ij->i", Sv, Sv)
        h11 = a11 + np.einsum("ij,ij->i", r, Suu)
        h12 = a12 + np.einsum("ij,ij->i", r, Suv)
        h22 = a22 + np.einsum("ij,ij->i", r, Svv)
        det = h11 * h22 - h12 * h12
        newton = (h11 > 0) & (det > 0)
        h11 = np.where(newton, h11, a11)
        h12 = np.where(newton, h12, a12)
        h22 = np.where(newton, h22, a22)
        det = h11 * h22 - h12 * h12
        det = np.where(det > 0, det, 1.0)
        su = -(h22 * g1 - h12 * g2) / det
        sd = -(h11 * g2 - h12 * g1) / det
        pinned = ((da <= la) & (sd < 0)) | ((da >= ha) & (sd > 0))
        su = np.where(pinned, -g1 / h11, su)
        sd = np.where(pinned, 0.0, sd)
        clipped = np.abs(su) > cap_u
        if np.any(clipped):  # a clipped u step: the best d for that u step, and no further
            su = np.clip(su, -cap_u, cap_u)
            sd_c = np.where(pinned, 0.0, -(g2 + h12 * su) / np.where(h22 > 0, h22, 1.0))
            limit = cap_u * np.sqrt(a11 / np.maximum(a22, 1e-300))
            sd = np.where(clipped, np.clip(sd_c, -limit, limit), sd)
        sd = np.clip(da + sd, la, ha) - da
        last_su[a_ok], last_sd[a_ok] = su, sd
        u[a_ok] = curves.wrap(u[a_ok] + su)
        d[a_ok] = da + sd
        moved = np.sqrt(a11) * np.abs(su) + np.sqrt(a22) * np.abs(sd)
        done = np.zeros(len(active), dtype=bool)
        done[np.flatnonzero(ok)[moved <= _STEP_TOL]] = True
        finished[active[done]] = True
        active = active[~done]
    u, d = prev_u, prev_d  # where foot, su_out, sv_out were evaluated
    nrm = np.cross(su_out, sv_out)
    # Converged by the step test, and not held by the Taylor window (only by the design's edge).
    at_edge = ((d <= lo) & edge_lo) | ((d >= hi) & edge_hi)
    interior = (d > lo) & (d < hi)
    converged = finished & (interior | at_edge) & np.isfinite(prev_f)
    return u, d, foot, nrm, converged


def _seeds(curves: _RowCurves, q, n_seed: int):
    """Seed u of each query: the nearest of ``n_seed`` points (equal steps of u) on its design
    row, refined to the vertex of the parabola through the squared distances of that point and
    its two neighbours. The design row is the plane section at the query's height, so the nearest
    point is on the right side of a thin edge wherever the seed spacing is below the thickness.
    """
    n_v, n_u = q.shape[:2]
    us = np.linspace(curves.a_u, curves.b_u, n_seed, endpoint=not curves.closed)
    basis = BSpline.design_matrix(np.clip(us, curves.a_u, curves.b_u), curves.tu, curves.ku)
    coef0 = curves.coef[:, :, 0, :].transpose(1, 0, 2).reshape(curves.n_bu, n_v * 3)
    pts = np.asarray(basis @ coef0).reshape(n_seed, n_v, 3)
    pts = np.ascontiguousarray(pts.transpose(1, 0, 2))  # (n_v, n_seed, 3)
    step = us[1] - us[0]
    k = np.empty((n_v, n_u), dtype=np.int64)
    for j in range(n_v):
        k[j] = cKDTree(pts[j]).query(q[j])[1]
    if curves.closed:
        km, kp = (k - 1) % n_seed, (k + 1) % n_seed
    else:
        km, kp = np.maximum(k - 1, 0), np.minimum(k + 1, n_seed - 1)
    rows = np.arange(n_v)[:, None]
    fm = ((pts[rows, km] - q) ** 2).sum(axis=2)
    f0 = ((pts[rows, k] - q) ** 2).sum(axis=2)
    fp = ((pts[rows, kp] - q) ** 2).sum(axis=2)
    curv = fm - 2 * f0 + fp
    off = np.where(curv > 0, 0.5 * (fm - fp) / np.where(curv > 0, curv, 1.0), 0.0)
    out = us[k] + np.clip(off, -1.0, 1.0) * step
    return curves.wrap(out), 2.0 * step


def project_onto_design(design, points, row_heights, frame: Frame):
    """Closest points on the design of rows of points, vectorised (see the module notes).

    Parameters
    ----------
    design : BladeSurface
        Oriented outward.
    points : (n_v, n_u, 3) float
        Rows of points, each row at one height (plane sections of the repaired surface).
    row_heights : (n_v,) float
    frame : Frame

    Returns
    -------
    foot : (n_v, n_u, 3) float
    signed : (n_v, n_u) float
        ``|Q - P|``, positive where Q is on the side of the design's outward normal.
    n_fallback : int
        Points that went to the generic :meth:`BladeSurface.project`.
    """
    q = np.asarray(points, dtype=np.float64)
    n_v, n_u = q.shape[:2]
    if not _v_is_height(design, frame):
        pr = design.project(q.reshape(-1, 3))
        return pr.foot.reshape(q.shape), pr.signed_distance.reshape(n_v, n_u), n_v * n_u
    dom_v = design.domain_v
    v0 = np.clip(np.asarray(row_heights, dtype=np.float64), *dom_v)
    curves = _RowCurves(design, v0)
    n_seed = max(len(np.unique(curves.tu)) - 1, 1024)  # one a knot span, refined by parabola
    u0, cap_u = _seeds(curves, q, n_seed)
    lo, hi = _row_window(np.asarray(design.knots_v), curves.kv, v0, dom_v, curves.bound)
    edge_lo = np.abs(v0 + lo - dom_v[0]) <= 1e-12
    edge_hi = np.abs(v0 + hi - dom_v[1]) <= 1e-12
    rows = np.repeat(np.arange(n_v), n_u)
    flat_q = q.reshape(-1, 3)
    foot = np.empty_like(flat_q)
    signed = np.empty(len(flat_q))
    redo = np.zeros(len(flat_q), dtype=bool)
    chunk = 32768
    for a in range(0, len(flat_q), chunk):
        s = slice(a, a + chunk)
        r_ = rows[s]
        _, _, S, nrm, ok = _newton(curves, r_, flat_q[s], u0.ravel()[s].copy(), lo[r_], hi[r_],
                                   edge_lo[r_], edge_hi[r_], cap_u)
        res = flat_q[s] - S
        dist = np.linalg.norm(res, axis=1)
        foot[s] = S
        signed[s] = np.where(np.einsum("ij,ij->i", res, nrm) < 0, -dist, dist)
        redo[s] = ~ok
    n_fallback = int(redo.sum())
    if n_fallback:
        pr = design.project(flat_q[redo])
        foot[redo] = pr.foot
        signed[redo] = pr.signed_distance
    return foot.reshape(q.shape), signed.reshape(n_v, n_u), n_fallback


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
    outputs = read_outputs(out_dir, surface=surface, need_surface=True)
    timings["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if not isinstance(design, DesignSurface):
        design = load_design(design, outputs.frame)
    timings["design"] = time.perf_counter() - t0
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
