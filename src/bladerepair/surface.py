"""Lofting the final sections into one B-spline surface, and evaluating, sampling, projecting it.

The blade surface is one tensor-product B-spline :class:`BladeSurface`: u runs round the section
(periodic, degree 5, the sections' own degree), v along the span (clamped, degree 3 by default).

Lofting (skinning, Piegl & Tiller, *The NURBS Book*, section 10.3) needs the sections on one
knot vector in u. The sections come from different interpolations, so :func:`loft_sections`

1. resamples every section at *corresponding* points (:func:`resample_sections`): the same number
   of points in each of the four parts (leading edge, side a, trailing edge, side b), at the same
   fractions of each part's arc length, so that the leading edge lines up with the leading edge all
   up the span. The fractions are common to all sections and spaced evenly in a measure that is
   half arc length, half turning: the edges get points as they bend;
2. re-interpolates every section through its samples with one common parameter vector (the
   average of the sections' chord-length parameters) as a periodic quintic: all sections then
   have the same knots, and differ only in their control points;
3. interpolates those control points span-wise through the section heights (not-a-knot cubic).

The number of points n_u is chosen by measurement (:func:`loft_residuals`, the two-sided Hausdorff
distance between each section curve and the surface at its height): 600-650 for sections fitted to
the CMM points of the synthetic blades, 3e-5 to 2e-4 mm off the sections (the goal is 1e-3 mm).

The span-wise parameter is the height itself: ``v = axis . p``. The height coordinate of the
control points is the height of their section, a linear function of v that the span-wise spline
reproduces exactly, so **every iso-curve v = h is the plane section of the surface at height h**
(to round-off): the surface at v = h_i is section i re-interpolated, and between sections it is
compared with the design at the same height.

Why cubic span-wise: the not-a-knot cubic through the sections reproduces cubic variation of the
control points exactly, its error on a smooth design falls as the fourth power of the section
spacing (tested), and it needs only 4 sections. Against the exact designs (``bench/bench_surface.py``)
on 5 unevenly spaced sections over 60 mm the loft between the sections is as close to the design as
the section curves themselves are (0.0123 mm against 0.0124 mm at the sections; linear: 0.051 mm);
a quintic, which needs 6 sections, does no better on 9 (0.0123 mm) and on sparse, unevenly spaced or
repaired (slightly uneven) sections it has the larger Lebesgue constant: more overshoot.

Evaluation does not go through :class:`scipy.interpolate.NdBSpline`: it evaluates one derivative
order a call (about 60 ms for 1e5 points), and Newton projection needs six (S, Su, Sv, Suu, Suv,
Svv) a step. :meth:`BladeSurface.derivatives` computes the basis functions and their derivatives
once a point (the Cox-de Boor triangle and its derivative recurrence, vectorised over the points
and the functions of each degree) and contracts them with the (k_u + 1) x (k_v + 1) control points
that act there (gathered as k_u + 1 rows of k_v + 1 points): all six for 1e5 points in about
0.1 s. On tensor grids (meshes, probes) :meth:`BladeSurface.grid_derivatives` computes the basis
once per u and once per v. NdBSpline is the independent check in tests.

Closest points (:meth:`BladeSurface.project`): on a surface whose v is a height
(:meth:`BladeSurface.height_map`, every loft and its STEP/IGES file) and points in rows of equal
height (the samples of another loft), each point is seeded on the surface's plane section at its
own height, and Newton runs from there (compare's error map: 1e5 points in about 0.7 s); otherwise
the generic method seeds on a 3D grid. ``compare`` and ``evaluation`` both project through it.

Periodic u is kept periodic (scipy's padded layout, the last k_u control-point rows repeating the
first k_u, hidden from the caller) rather than clamped by knot insertion: the seam is then C4 like
the rest of the section, there are no repeated knots to carry, and u is wrapped before evaluation.
OpenCASCADE takes the periodic surface as it is (``io.cad``: its periodic poles are the same
control points in the same order) and reads STEP and IGES files back periodic;
:attr:`BladeSurface.closed_u` lets a surface that some other system made non-periodic still wrap u.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline
from scipy.spatial import cKDTree

from bladerepair._arrays import frozen_copy as _readonly
from bladerepair.bspline import (
    DEGREE,
    _periodic_knots,
    is_closed,
    parameterize,
    project_points,
)
from bladerepair.errors import InputError
from bladerepair.section import Frame

__all__ = [
    "BladeSurface",
    "SurfaceProjection",
    "loft",
    "loft_residuals",
    "loft_sections",
    "resample_sections",
]

#: The goal of the automatic n_u (mm): the surface passes through every section within this, a
#: quarter of the 1 µm asked (room for the deviation between the points where it is measured). The
#: sections fitted to the synthetic blades' CMM points need n_u = 600-650 (3e-5 to 2e-4 mm).
LOFT_TOLERANCE = 2.5e-4
#: The refinement stops when the measured residual is within this share of the goal: it is
#: measured at 4 points a knot span, and between them the distance can be larger (measured: dense
#: points of a turbine section projected onto the surface 0.2514 µm off where the probes' largest
#: was 0.2475, found by the property test of the loft).
LOFT_MARGIN = 0.95

#: Share of the turning in the resampling measure (see :func:`resample_sections`): half arc
#: length, half turning. Measured on edge radii down to 0.12 mm (bench/bench_surface.py).
TURNING_WEIGHT = 0.5

# Nodes of the common table of the resampling measure against the arc-length fraction, per part.
_PHI_TABLE = 4096

# Gauss-Legendre rule for integrals along a curve (arc length, turning).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)

# Points evaluated at once in the local (gathering) evaluation: bounds the (N, 6, 12) buffers
# (8192 keeps them in cache: 1.5x faster per point than 16384 here, measured).
_CHUNK = 8192

# A non-periodic surface is closed round u when its two u edges agree to this (relative to its
# size): far above round-off, far below any gap a CAD system would leave open.
_CLOSED_TOL = 1e-9

# Projection seeds: the nearest _SEEDS_K grid points are looked at; one more than _FAR_SEEDS seed
# spacings round the section from the nearest starts a second Newton (a thin edge's other side).
_SEEDS_K = 8
_FAR_SEEDS = 4

# Projection by rows (a surface whose v is a height, see BladeSurface.project): heights closer than
# this (relative to the v range) are one row; the points must come in rows of at least
# _ROW_POINTS on average (or in at most _ROW_LEVELS rows) for the row seeds to pay.
_ROW_EPS = 1e-9
_ROW_POINTS = 4
_ROW_LEVELS = 64

# v is a height when a . P + b reproduces the Greville abscissae of v at every control point P to
# this (relative to the surface's size): IGES keeps 10 digits, so its surfaces still qualify.
_HEIGHT_TOL = 1e-7


# --- basis functions ----------------------------------------------------------------------------


def _find_span(t: np.ndarray, k: int, n_basis: int, x: np.ndarray) -> np.ndarray:
    """Index i with t[i] <= x < t[i+1], i in [k, n_basis - 1] (the last span closed on the right)."""
    return np.clip(np.searchsorted(t, x, side="right") - 1, k, n_basis - 1)


def _basis_derivatives(t: np.ndarray, k: int, span: np.ndarray, x: np.ndarray, n: int) -> np.ndarray:
    """The k + 1 nonzero basis functions at each x and their derivatives up to order n.

    The Cox-de Boor triangle (Piegl & Tiller, The NURBS Book, Algorithm A2.2), vectorised over the
    points *and* over the functions of one degree (about 6 array operations a degree), and the
    derivatives by ibid. eq. 2.7, ``N'_{i,p} = p (N_{i,p-1} / (t_{i+p} - t_i) - N_{i+1,p-1} /
    (t_{i+p+1} - t_{i+1}))``, applied d times to the degree k - d functions (the same quotients
    as the values' recurrence). Round-off as A2.3's (checked against scipy in the tests).

    Returns
    -------
    (N, n + 1, k + 1) float
        ``[i, d, r]`` is the d-th derivative of basis function ``span[i] - k + r`` at ``x[i]``.
    """
    n_pts = x.shape[0]
    left = np.empty((k + 1, n_pts))
    right = np.empty((k + 1, n_pts))
    for j in range(1, k + 1):
        left[j] = x - t[span + 1 - j]
        right[j] = t[span + j] - x
    # levels[p][r]: degree-p function span - p + r. The denominators are knot differences
    # t[span + r] - t[span - p + r] >= t[span + 1] - t[span] > 0 (r = 1..p); their inverses
    # serve the values and the derivatives.
    levels = [np.ones((1, n_pts))]
    inverse = [None]
    for p in range(1, k + 1):
        inv = 1.0 / (right[1 : p + 1] + left[p:0:-1])
        temp = levels[-1] * inv
        cur = np.empty((p + 1, n_pts))
        np.multiply(right[1 : p + 1], temp, out=cur[:p])
        cur[p] = 0.0
        cur[1:] += left[p:0:-1] * temp
        levels.append(cur)
        inverse.append(inv)
    ders = np.zeros((n_pts, n + 1, k + 1))
    ders[:, 0, :] = levels[k].T
    for d in range(1, min(n, k) + 1):
        cur = levels[k - d]
        for p in range(k - d + 1, k + 1):
            temp = cur * inverse[p]
            temp *= p
            nxt = np.empty((p + 1, n_pts))
            np.negative(temp, out=nxt[:p])
            nxt[p] = 0.0
            nxt[1:] += temp
            cur = nxt
        ders[:, d, :] = cur.T
    return ders


def _design_matrix(t: np.ndarray, k: int, x: np.ndarray):
    """Sparse (N, n_basis) values of all basis functions at x (in the domain; padded layout when
    periodic), :meth:`scipy.interpolate.BSpline.design_matrix`."""
    return BSpline.design_matrix(x, t, k)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two (N, 3) arrays."""
    return np.einsum("ij,ij->i", a, b)


def _signed(q: np.ndarray, foot: np.ndarray, su: np.ndarray, sv: np.ndarray) -> np.ndarray:
    """|q - foot|, negative where q lies against the normal Su x Sv (inside the material)."""
    dist = np.linalg.norm(q - foot, axis=1)
    side = _dot(q - foot, np.cross(su, sv))
    return np.where(side < 0, -dist, dist)


def _parabola_vertex(x, k, km, kp, fm, f0, fp, domain, closed) -> np.ndarray:
    """The vertex of the parabola through (x[km], fm), (x[k], f0), (x[kp], fp), clipped to
    [x[km], x[kp]] (x unwrapped round a closed domain); x[k] where it is not a minimum."""
    period = domain[1] - domain[0]
    x0 = x[k]
    xm, xp = x[km], x[kp]
    if closed:
        xm = np.where(km > k, xm - period, xm)
        xp = np.where(kp < k, xp + period, xp)
    dm, dp = xm - x0, xp - x0  # dm <= 0 <= dp
    # f(x0 + t) = f0 + b t + c t^2 through the three points
    with np.errstate(divide="ignore", invalid="ignore"):
        den = dm * dp * (dp - dm)
        c = (dp * (fm - f0) - dm * (fp - f0)) / den
        b = (dm * dm * (fp - f0) - dp * dp * (fm - f0)) / den
        t = -b / (2 * c)
    good = (dp > dm) & (c > 0) & np.isfinite(t)
    return np.where(good, x0 + np.clip(np.where(good, t, 0.0), dm, dp), x0)


# --- the surface --------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SurfaceProjection:
    """Closest points of N query points on a surface.

    Attributes
    ----------
    u, v : (N,) float
        Foot parameters (u wrapped into the domain on a closed surface).
    foot : (N, 3) float
        Foot points S(u, v).
    signed_distance : (N,) float
        ``|q - foot|``, positive where q lies on the side of the outward normal (outside the
        material), negative inside.
    n_generic : int
        Points that went through the generic method (seed grid): all of them when the row method
        does not apply, else those whose row Newton did not converge (normally none).

    Unpacks as ``u, v, foot, signed_distance = surface.project(q)``.
    """

    u: np.ndarray
    v: np.ndarray
    foot: np.ndarray
    signed_distance: np.ndarray
    n_generic: int = 0

    def __iter__(self):
        return iter((self.u, self.v, self.foot, self.signed_distance))


@dataclass(frozen=True, slots=True, eq=False)
class BladeSurface:
    """A tensor-product B-spline surface; u round the section, v along the span.

    Attributes
    ----------
    knots_u : (n_u + 2 k_u + 1,) or (n_u + k_u + 1,) float
        Knots in u: periodic ones in scipy's extended layout, or a non-periodic vector; the
        domain is ``[t[k], t[-k-1]]`` either way.
    knots_v : (n_v + k_v + 1,) float
        Knots in v (clamped for a loft, where v is the height along the frame axis, mm).
    degree_u, degree_v : int
    control_points : (n_u, n_v, 3) float
        The independent control points (a periodic surface's repeated rows not included).
    periodic_u : bool
        True: u is periodic (the surface closes smoothly round the section).
    joins_u : (4,) float or None
        For a loft of four-part sections: the u of the part boundaries (the same at every height),
        in the order of ``Section.joins``. None otherwise.

    The outward normal is ``Su x Sv / |Su x Sv|``: a loft runs u counter-clockwise about the axis
    and v up it, so this points out of the material; surfaces read from files are reoriented
    (``io.cad.read_surface``). Arrays are read-only copies; operations return new surfaces.

    Examples
    --------
    >>> import numpy as np
    >>> from bladerepair.bspline import interpolate_closed
    >>> th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> curves = [interpolate_closed(np.c_[2 * np.cos(th), np.sin(th)] * s) for s in (1, 1.2, 1.5)]
    >>> surf = loft_sections(curves, [0.0, 10.0, 20.0], n_u=80)
    >>> surf.evaluate([0.0], [10.0]).shape
    (1, 3)
    >>> float(np.abs(surf.evaluate(np.linspace(0, 1, 9), 7.5)[:, 2] - 7.5).max()) < 1e-12
    True
    """

    knots_u: np.ndarray
    knots_v: np.ndarray
    degree_u: int
    degree_v: int
    control_points: np.ndarray
    periodic_u: bool
    joins_u: np.ndarray | None = None
    _padded: np.ndarray = field(init=False, repr=False)
    _windows: np.ndarray = field(init=False, repr=False)
    _cache: dict = field(init=False, repr=False)
    _closed_u: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ku, kv = int(self.degree_u), int(self.degree_v)
        tu, tv = _readonly(self.knots_u), _readonly(self.knots_v)
        cp = _readonly(self.control_points)
        if ku < 1 or kv < 1:
            raise ValueError(f"degrees must be at least 1, got ({ku}, {kv})")
        if cp.ndim != 3 or cp.shape[2] != 3:
            raise ValueError(f"control_points must have shape (n_u, n_v, 3), got {cp.shape}")
        if not np.all(np.isfinite(cp)) or not (np.all(np.isfinite(tu)) and np.all(np.isfinite(tv))):
            raise ValueError("knots and control points must be finite")
        n_u, n_v = cp.shape[:2]
        expected_u = n_u + 2 * ku + 1 if self.periodic_u else n_u + ku + 1
        if tu.ndim != 1 or len(tu) != expected_u:
            raise ValueError(
                f"knots_u must have {expected_u} values for {n_u} control points of degree {ku}"
                f"{' (periodic)' if self.periodic_u else ''}, got {tu.shape}"
            )
        if tv.ndim != 1 or len(tv) != n_v + kv + 1:
            raise ValueError(
                f"knots_v must have {n_v + kv + 1} values for {n_v} control points of degree {kv}, "
                f"got {tv.shape}"
            )
        if np.any(np.diff(tu) < 0) or np.any(np.diff(tv) < 0):
            raise ValueError("knots must be non-decreasing")
        if self.periodic_u:
            period = tu[n_u + ku] - tu[ku]
            if not np.allclose(tu[n_u:] - tu[:-n_u], period, rtol=0, atol=1e-12 * max(1, period)):
                raise ValueError("periodic knots_u must repeat with the period of the domain")
            padded = np.concatenate([cp, cp[:ku]], axis=0)
        else:
            padded = cp
        object.__setattr__(self, "degree_u", ku)
        object.__setattr__(self, "degree_v", kv)
        object.__setattr__(self, "knots_u", tu)
        object.__setattr__(self, "knots_v", tv)
        object.__setattr__(self, "control_points", cp)
        object.__setattr__(self, "periodic_u", bool(self.periodic_u))
        if self.joins_u is not None:
            object.__setattr__(self, "joins_u", _readonly(self.joins_u))
        padded = np.ascontiguousarray(padded)
        padded.flags.writeable = False
        object.__setattr__(self, "_padded", padded)
        # Row w of the windows: the kv + 1 control points (i, j..j + kv) of the u-major padded
        # array, w = i n_v + j, side by side: the local evaluation gathers k_u + 1 such rows.
        flat = padded.reshape(-1, 3)
        span_v = np.arange(len(flat) - kv)[:, None] + np.arange(kv + 1)[None, :]
        windows = np.ascontiguousarray(flat[span_v].reshape(len(span_v), -1))
        windows.flags.writeable = False
        object.__setattr__(self, "_windows", windows)
        # Things derived from the (immutable) surface on first use: projection seeds, the height
        # map, the OCC face of io.cad.
        object.__setattr__(self, "_cache", {})
        object.__setattr__(self, "_closed_u", bool(self.periodic_u))
        if not self.periodic_u:  # (u is clipped, not wrapped, while this is evaluated)
            object.__setattr__(self, "_closed_u", self._edges_meet())

    def __repr__(self) -> str:
        (a, b), (c, d) = self.domain_u, self.domain_v
        n_u, n_v = self.control_points.shape[:2]
        return (f"BladeSurface(degree=({self.degree_u}, {self.degree_v}), poles=({n_u}, {n_v}), "
                f"periodic_u={self.periodic_u}, domain_u=({a:g}, {b:g}), domain_v=({c:g}, {d:g}))")

    # -- basic properties

    @property
    def domain_u(self) -> tuple[float, float]:
        k = self.degree_u
        return float(self.knots_u[k]), float(self.knots_u[-k - 1])

    @property
    def domain_v(self) -> tuple[float, float]:
        k = self.degree_v
        return float(self.knots_v[k]), float(self.knots_v[-k - 1])

    @property
    def closed_u(self) -> bool:
        """True if the surface closes round u: periodic, or its edges u = u0 and u = u1 coincide.

        A periodic surface made non-periodic (by a CAD system, or OCC's ``SetUNotPeriodic``) keeps
        its shape but not the flag; this lets it still wrap u.
        """
        return self._closed_u

    def _edges_meet(self) -> bool:
        (a, b), (c, d) = self.domain_u, self.domain_v
        v = np.linspace(c, d, 9)
        edges = self.derivatives(np.r_[np.full(9, a), np.full(9, b)], np.r_[v, v], 0)[0, 0]
        scale = max(1.0, float(np.abs(self.control_points).max()))
        return bool(np.abs(edges[:9] - edges[9:]).max() <= _CLOSED_TOL * scale)

    def _wrap_u(self, u: np.ndarray) -> np.ndarray:
        a, b = self.domain_u
        if self.closed_u:
            return a + np.mod(u - a, b - a)
        return np.clip(u, a, b)

    def _clip_v(self, v: np.ndarray) -> np.ndarray:
        a, b = self.domain_v
        return np.clip(v, a, b)

    @staticmethod
    def _parameters(u, v) -> tuple[np.ndarray, np.ndarray]:
        u = np.atleast_1d(np.asarray(u, dtype=np.float64))
        v = np.atleast_1d(np.asarray(v, dtype=np.float64))
        if u.ndim != 1 or v.ndim != 1:
            raise ValueError(f"u and v must be scalars or 1-D arrays, got {u.shape} and {v.shape}")
        u, v = np.broadcast_arrays(u, v)
        return u, v

    # -- evaluation

    def derivatives(self, u, v, order: int = 1) -> np.ndarray:
        """All partial derivatives up to ``order`` (in each direction) at the points (u, v).

        Parameters
        ----------
        u, v : (N,) float or scalars
            Parameters; u is wrapped on a closed surface, v clipped to the domain.
        order : int
            Highest derivative order in each direction, 0 to the degree.

        Returns
        -------
        (order + 1, order + 1, N, 3) float
            ``[a, b]`` is d^(a+b) S / du^a dv^b.
        """
        u, v = self._parameters(u, v)
        ku, kv = self.degree_u, self.degree_v
        tu, tv = self.knots_u, self.knots_v
        nbu, nbv = self._padded.shape[:2]
        u = self._wrap_u(u)
        v = self._clip_v(v)
        m = order + 1
        out = np.empty((m, m, len(u), 3))
        offsets = np.arange(ku + 1) * nbv
        for lo in range(0, len(u), _CHUNK):
            uu, vv = u[lo : lo + _CHUNK], v[lo : lo + _CHUNK]
            n = len(uu)
            su, sv = _find_span(tu, ku, nbu, uu), _find_span(tv, kv, nbv, vv)
            bu = _basis_derivatives(tu, ku, su, uu, order)  # (n, m, ku+1)
            bv = _basis_derivatives(tv, kv, sv, vv, order)  # (n, m, kv+1)
            # The (ku+1) x (kv+1) control points acting at each point: ku + 1 window rows, (n,
            # ku+1, (kv+1)*3). Contract u, then v, as batched matrix products (3-5x faster than
            # einsum), one of each a point: transposed, the u product comes out as the (kv+1, 3 m)
            # matrix that the v product takes (2.5x faster than a v product per u order). The
            # result goes to contiguous [a, b] blocks (the callers' row-wise products on strided
            # blocks are 4x slower).
            rows = ((su - ku) * nbv + (sv - kv))[:, None] + offsets[None, :]
            local = np.take(self._windows, rows, axis=0)
            along_u = np.matmul(local.transpose(0, 2, 1), bu.transpose(0, 2, 1))  # [i, 3 j + d, a]
            both = np.matmul(bv, along_u.reshape(n, kv + 1, 3 * m))  # [i, b, m d + a]
            out[:, :, lo : lo + _CHUNK] = both.reshape(n, m, 3, m).transpose(3, 1, 0, 2)
        return out

    def evaluate(self, u, v, du: int = 0, dv: int = 0) -> np.ndarray:
        """Points (or a partial derivative) of the surface at (u, v).

        Parameters
        ----------
        u, v : (N,) float or scalars
            Broadcast against each other.
        du, dv : int
            Derivative orders.

        Returns
        -------
        (N, 3) float
        """
        if du < 0 or dv < 0:
            raise ValueError(f"derivative orders must be non-negative, got ({du}, {dv})")
        order = max(du, dv)
        return self.derivatives(u, v, order)[du, dv]

    def normal(self, u, v) -> np.ndarray:
        """Outward unit normals ``Su x Sv / |Su x Sv|`` at (u, v), shape (N, 3)."""
        d = self.derivatives(u, v, 1)
        n = np.cross(d[1, 0], d[0, 1])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def grid_parameters(self, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameters of a regular sampling grid: n_u in u (without the repeated end when closed),
        n_v in v with both ends."""
        if n_u < 2 or n_v < 2:
            raise ValueError(f"grid sizes must be at least 2, got ({n_u}, {n_v})")
        a, b = self.domain_u
        u = np.linspace(a, b, n_u, endpoint=not self.closed_u)
        return u, np.linspace(*self.domain_v, n_v)

    def evaluate_grid(self, u, v) -> np.ndarray:
        """Points on the tensor grid of parameters u (n_u,) x v (n_v,), shape (n_v, n_u, 3)."""
        u = self._wrap_u(np.atleast_1d(np.asarray(u, dtype=np.float64)))
        v = self._clip_v(np.atleast_1d(np.asarray(v, dtype=np.float64)))
        nbu, nbv = self._padded.shape[:2]
        bu = _design_matrix(self.knots_u, self.degree_u, u)  # sparse (n_u, nbu)
        bv = _design_matrix(self.knots_v, self.degree_v, v)  # sparse (n_v, nbv)
        # Sparse products (k + 1 terms a value; a dense contraction over all the control points
        # took 0.1-0.3 s for a 1e5-point grid), u first: the padded array is u-major.
        along_u = np.asarray(bu @ self._padded.reshape(nbu, -1))  # (n_u, nbv * 3)
        by_v = along_u.reshape(len(u), nbv, 3).transpose(1, 0, 2).reshape(nbv, -1)
        return np.asarray(bv @ by_v).reshape(len(v), len(u), 3)

    def grid_derivatives(self, u, v, order: int = 1) -> np.ndarray:
        """All partial derivatives up to ``order`` on the tensor grid u (n_u,) x v (n_v,).

        The grid form of :meth:`derivatives` (the basis functions once per u and once per v,
        then a dense product along v and a sparse one along u): for the meshes and probes of
        ``io.cad``, 10-50x faster than evaluating the grid point by point.

        Returns
        -------
        (order + 1, order + 1, n_v, n_u, 3) float
            ``[a, b]`` is d^(a+b) S / du^a dv^b.
        """
        from scipy.sparse import csr_array

        u = self._wrap_u(np.atleast_1d(np.asarray(u, dtype=np.float64)))
        v = self._clip_v(np.atleast_1d(np.asarray(v, dtype=np.float64)))
        if u.ndim != 1 or v.ndim != 1:
            raise ValueError(f"u and v must be 1-D, got {u.shape} and {v.shape}")
        ku, kv = self.degree_u, self.degree_v
        nbu, nbv = self._padded.shape[:2]
        m = order + 1
        su = _find_span(self.knots_u, ku, nbu, u)
        sv = _find_span(self.knots_v, kv, nbv, v)
        bu = _basis_derivatives(self.knots_u, ku, su, u, order)  # (n_u, m, ku+1)
        bv = _basis_derivatives(self.knots_v, kv, sv, v, order)  # (n_v, m, kv+1)
        by_v = self._padded.transpose(1, 0, 2).reshape(nbv, nbu * 3)

        def sparse(basis, span, k, n_basis):  # (n, n_basis) with the k + 1 functions of each row
            n = len(span)
            columns = (span[:, None] - k + np.arange(k + 1)[None, :]).ravel()
            return csr_array((basis.ravel(), columns, np.arange(0, n * (k + 1) + 1, k + 1)),
                             shape=(n, n_basis))

        # Sparse products throughout (no BLAS: OpenBLAS threads cost more than these products).
        out = np.empty((m, m, len(v), len(u), 3))
        for b in range(m):
            # the iso-curve control points of each v: (n_v, nbu, 3) -> (nbu, n_v * 3)
            along_v = np.asarray(sparse(bv[:, b, :], sv, kv, nbv) @ by_v)
            along_v = along_v.reshape(len(v), nbu, 3).transpose(1, 0, 2).reshape(nbu, -1)
            for a in range(m):
                grid = np.asarray(sparse(bu[:, a, :], su, ku, nbu) @ along_v)
                out[a, b] = grid.reshape(len(u), len(v), 3).transpose(1, 0, 2)
        return out

    def sample_grid(self, n_u: int, n_v: int) -> np.ndarray:
        """Points on a regular (n_v, n_u) parameter grid, see :meth:`grid_parameters`."""
        return self.evaluate_grid(*self.grid_parameters(n_u, n_v))

    def iso_v(self, v: float) -> BSpline:
        """The iso-curve at v as a 3D :class:`scipy.interpolate.BSpline` in u.

        For a loft it is the plane section at height v; periodic when the surface is.
        """
        bv = _design_matrix(self.knots_v, self.degree_v, self._clip_v(np.atleast_1d(float(v))))
        c = np.einsum("ijd,j->id", self._padded, bv.toarray()[0])
        return BSpline.construct_fast(
            self.knots_u, c, self.degree_u, extrapolate="periodic" if self.periodic_u else False
        )

    # -- projection

    def _seed_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """The projection seed grid's u (n_u,) and v (n_v,), computed once per surface.

        u: 2 a knot span, at least 512. v: rows close enough that the section does not move
        sideways by more than one u-seed spacing from one row to the next. On a twisted blade the
        section at the nearest row is shifted sideways; if the shift reached the thickness of a thin
        trailing edge, the nearest seed of a point near it could lie on the other side (measured:
        4 spacings still let 2 in 1e5 points near a 0.12 mm edge radius take the wrong side).
        """
        cached = self._cache.get("parameters")
        if cached is not None:
            return cached
        (u0, u1), (v0, v1) = self.domain_u, self.domain_v
        knots = np.unique(self.knots_u[(self.knots_u >= u0) & (self.knots_u <= u1)])
        us = (knots[:-1, None] + np.diff(knots)[:, None] * np.array([0.0, 0.5])).ravel()
        if len(us) < 512:
            us = np.linspace(u0, u1, 512, endpoint=False)
        if not self.closed_u:
            us = np.append(us, u1)
        # Sideways rate: Sv without its component along the mean Sv direction (the stacking axis).
        pu, pv = np.linspace(u0, u1, 256, endpoint=False), np.linspace(v0, v1, 17)
        uu, vv = (x.ravel() for x in np.meshgrid(pu, pv))
        d = self.derivatives(uu, vv, 1)
        axis = d[0, 1].mean(axis=0)
        axis /= np.linalg.norm(axis)
        sideways = float(np.linalg.norm(d[0, 1] - np.outer(d[0, 1] @ axis, axis), axis=1).max())
        spacing_u = float(np.median(np.linalg.norm(d[1, 0], axis=1))) * float(np.median(np.diff(us)))
        rows = int(np.clip(np.ceil(sideways * (v1 - v0) / spacing_u), 32, 2048))
        knots_v = np.unique(self.knots_v[(self.knots_v >= v0) & (self.knots_v <= v1)])
        rows = max(rows, 4 * (len(knots_v) - 1))
        vs = np.linspace(v0, v1, rows + 1)
        self._cache["parameters"] = (us, vs)
        return us, vs

    def _seed_tree(self) -> cKDTree:
        """KD-tree of the surface points on the seed grid (built once per surface)."""
        tree = self._cache.get("tree")
        if tree is None:
            tree = cKDTree(self.evaluate_grid(*self._seed_parameters()).reshape(-1, 3))
            self._cache["tree"] = tree
        return tree

    def height_map(self) -> tuple[np.ndarray, float] | None:
        """``(a, b)`` with ``v = a . S(u, v) + b`` on the whole surface, or None.

        A loft has it with ``a`` = the frame axis, ``b`` = 0 (v = height), and so has the surface
        of its STEP or IGES file: every iso-curve v = const is then a plane section. It holds on
        the whole surface when it holds at the control points (``a . S + b`` is the spline with the
        control values ``a . P_ij + b``, and v the one with the Greville abscissae of v): checked
        there, to ``_HEIGHT_TOL`` of the surface's size, after a least-squares fit of (a, b).
        Computed once per surface.
        """
        if "height" in self._cache:
            return self._cache["height"]
        cp = self.control_points
        n_u, n_v = cp.shape[:2]
        kv = self.degree_v
        greville = np.array([self.knots_v[j + 1 : j + kv + 1].mean() for j in range(n_v)])
        points = cp.reshape(-1, 3)
        centre = points.mean(axis=0)
        target = np.broadcast_to(greville, (n_u, n_v)).ravel()
        design = np.c_[points - centre, np.ones(len(points))]
        coef = np.linalg.lstsq(design, target, rcond=None)[0]
        scale = max(1.0, float(np.abs(points).max()))
        result = None
        if (np.linalg.norm(coef[:3]) > 0
                and float(np.abs(design @ coef - target).max()) <= _HEIGHT_TOL * scale):
            a = coef[:3].copy()
            result = (a, float(coef[3] - a @ centre))
        self._cache["height"] = result
        return result

    def project(
        self, points3, *, initial=None, iterations: int = 30, tol: float = 1e-11,
        method: str = "auto",
    ) -> SurfaceProjection:
        """Closest points on the surface, vectorised: seeds, then safeguarded Newton.

        Parameters
        ----------
        points3 : (N, 3) float
            Query points.
        initial : ((N,) float, (N,) float), optional
            Starting parameters (u, v) when they are known (a point made from a known place on the
            surface); otherwise seeds as below.
        iterations : int
            Most Newton steps.
        tol : float
            A point has converged when its step moves the foot less than this (mm).
        method : str
            ``auto``: by rows where that applies (below), else generic. ``rows`` (raises
            ValueError where it does not apply) or ``generic`` force one.

        Returns
        -------
        SurfaceProjection
            Feet and signed distances (positive outside the material).

        Notes
        -----
        **By rows** (a surface with v = height, :meth:`height_map`, and points that come in rows
        of equal height, such as the samples of another loft: ``compare``'s error map). Each
        point's plane is the iso-curve v = a . q + b, so its seed is the nearest control point of
        that plane section (a KD-tree a row; one control point a knot span puts the nearest on
        the right side of a thin edge), refined to the vertex of the parabola through it and its
        neighbours, and v starts at the point's own height. Newton in (u, v) (the same
        equations as below) from there: a step that made the distance grow is halved back at
        the next evaluation; a u step is clipped to two seed spacings, the v step to the same
        foot motion; at a v bound with the step pointing out, u alone moves. The values
        evaluated before the last (converged) step are the result, so no evaluation is wasted.
        A point that does not converge goes on with the generic Newton (``n_generic``). Three
        evaluations a point typically: compare's 1e5 samples in 0.7 s CPU on this (busy, 2-core)
        machine, against 1.3 s for the generic method with its seed grid (0.9 s once built).

        **Generic** (any surface and points). KD-tree seeds on a grid fine enough that a twisted
        blade's sections do not slide sideways past a thin edge between seed rows (built once
        per surface), then Newton on ``f(u, v) = |S(u, v) - q|^2 / 2``: gradient ``(r.Su, r.Sv)``,
        Hessian ``[[Su.Su + r.Suu, Su.Sv + r.Suv], [., Sv.Sv + r.Svv]]`` with ``r = S - q``; where
        the Hessian is not positive definite the Gauss-Newton matrix (without the ``r.`` terms) is
        used. Safeguards: each step is clipped to one seed spacing (a seed cannot jump to the
        other sheet of a thin blade); a step that increases the distance is undone and the
        point's step limit cut to a quarter of it, to grow back after good steps (a trust region);
        a foot on a v boundary with the gradient pointing out of the domain moves in u only; the
        result is never worse than its start. Near a thin edge the nearest seeds can lie on both
        sides: when one of the 8 nearest seeds is more than 4 seed spacings round the section
        from the nearest, a second Newton starts there and the closer foot is kept.

        Both are tested against brute force on 2e4 points up to 0.1 mm from a surface with 0.12
        mm edge radii, and against OCP's GeomAPI_ProjectPointOnSurf. Much farther from a tight
        edge than its radius the distance has several local minima round it, and a point may
        (about 1 in 2e4 at 0.3 mm) end on the wrong one.
        """
        q = np.asarray(points3, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 3:
            raise ValueError(f"points3 must have shape (N, 3), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("points3 contains NaN or infinite values")
        if method not in ("auto", "rows", "generic"):
            raise ValueError(f"method must be 'auto', 'rows' or 'generic', got {method!r}")
        if len(q) == 0:
            empty = np.zeros(0)
            return SurfaceProjection(u=empty, v=empty.copy(), foot=np.zeros((0, 3)),
                                     signed_distance=empty.copy())
        if initial is None and method != "generic":
            by_rows = self._project_rows(q, iterations, tol)
            if by_rows is not None:
                return by_rows
            if method == "rows":
                raise ValueError("the row projection needs a surface whose v is a height "
                                 "(height_map) and points in rows of equal height")
        us, vs = self._seed_parameters()
        cap = (float(np.max(np.diff(us))), float(np.max(np.diff(vs))))
        alternative = None
        if initial is None:
            _, near = self._seed_tree().query(q, k=_SEEDS_K)
            u, v = us[near[:, 0] % len(us)], vs[near[:, 0] // len(us)]
            du = np.abs(us[near % len(us)] - u[:, None])
            if self.closed_u:
                period = self.domain_u[1] - self.domain_u[0]
                du = np.minimum(du, period - du)
            far = du > _FAR_SEEDS * cap[0]
            rows = np.flatnonzero(far.any(axis=1))
            if rows.size:
                pick = near[rows, np.argmax(far[rows], axis=1)]
                alternative = (rows, us[pick % len(us)], vs[pick // len(us)])
        else:
            u, v = (np.array(x, dtype=np.float64).reshape(len(q)) for x in initial)
            u, v = self._wrap_u(u), self._clip_v(v)
        u, v, d = self._newton(q, u, v, cap, iterations, tol)
        if alternative is not None:
            rows, ua, va = alternative
            ua, va, da = self._newton(q[rows], ua, va, cap, iterations, tol)
            better = (np.linalg.norm(da[0, 0] - q[rows], axis=1)
                      < np.linalg.norm(d[0, 0, rows] - q[rows], axis=1))
            u[rows[better]], v[rows[better]] = ua[better], va[better]
            d[:, :, rows[better]] = da[:, :, better]
        foot = np.ascontiguousarray(d[0, 0])
        return SurfaceProjection(u=u, v=v, foot=foot,
                                 signed_distance=_signed(q, foot, d[1, 0], d[0, 1]),
                                 n_generic=len(q))

    def _row_levels(self, q: np.ndarray):
        """Rows of the query points: (row of each point, v of each row, v of each point, the
        points in order of v), or None when the surface's v is not a height or the points do not
        come in rows (more rows than ``_ROW_LEVELS`` and than a ``_ROW_POINTS``-th of them)."""
        hm = self.height_map()
        if hm is None:
            return None
        a, b = hm
        v_lo, v_hi = self.domain_v
        h = np.clip(q @ a + b, v_lo, v_hi)
        order = np.argsort(h, kind="stable")
        hs = h[order]
        new = np.r_[True, np.diff(hs) > _ROW_EPS * max(1.0, v_hi - v_lo)]
        n_levels = int(new.sum())
        if n_levels > max(_ROW_LEVELS, len(q) // _ROW_POINTS):
            return None
        level = np.empty(len(q), dtype=np.int64)
        level[order] = np.cumsum(new) - 1
        return level, hs[new], h, order

    def _row_seeds(self, q, level, heights, order):
        """Seed u of each point: the nearest control point of its row's plane section (iso-curve
        at the row's height), refined by the parabola through the squared distances of it and its
        two neighbours (at their Greville abscissae). Returns (u, cap_u)."""
        ku = self.degree_u
        tu = self.knots_u
        nbu, nbv = self._padded.shape[:2]
        n_cp = len(self.control_points) if self.periodic_u else nbu
        cum = np.concatenate([[0.0], np.cumsum(tu)])
        greville = (cum[ku + 1 : ku + 1 + n_cp] - cum[1 : 1 + n_cp]) / ku  # mean of t[i+1..i+k]
        closed = self.periodic_u  # the control polygon itself closes only when periodic
        by_v = self._padded.transpose(1, 0, 2).reshape(nbv, -1)  # (n_v, n_u * 3)
        bounds = np.searchsorted(level[order], np.arange(len(heights) + 1))
        u = np.empty(len(q))
        block = max(1, 2_000_000 // (3 * n_cp))  # levels whose control polygons are built at once
        for lo in range(0, len(heights), block):
            hi = min(lo + block, len(heights))
            basis = BSpline.design_matrix(heights[lo:hi], self.knots_v, self.degree_v)  # sparse
            polygons = np.asarray(basis @ by_v).reshape(hi - lo, nbu, 3)[:, :n_cp].reshape(-1, 3)
            sel = order[bounds[lo] : bounds[hi]]
            k = np.empty(len(sel), dtype=np.int64)
            for j in range(lo, hi):
                a, b = bounds[j] - bounds[lo], bounds[j + 1] - bounds[lo]
                part = polygons[(j - lo) * n_cp : (j - lo + 1) * n_cp]
                k[a:b] = cKDTree(part, balanced_tree=False, compact_nodes=False).query(q[sel[a:b]])[1]
            if closed:
                km, kp = (k - 1) % n_cp, (k + 1) % n_cp
            else:
                km, kp = np.maximum(k - 1, 0), np.minimum(k + 1, n_cp - 1)
            base = (level[sel] - lo) * n_cp
            pts = q[sel]
            fm = ((polygons[base + km] - pts) ** 2).sum(axis=1)
            f0 = ((polygons[base + k] - pts) ** 2).sum(axis=1)
            fp = ((polygons[base + kp] - pts) ** 2).sum(axis=1)
            u[sel] = _parabola_vertex(greville, k, km, kp, fm, f0, fp, self.domain_u, closed)
        step = np.diff(np.r_[greville, greville[0] + (tu[nbu] - tu[ku])] if closed else greville)
        return self._wrap_u(u), 2.0 * float(np.max(step))

    def _project_rows(self, q, iterations, tol) -> SurfaceProjection | None:
        rows = self._row_levels(q)
        if rows is None:
            return None
        level, heights, v, order = rows
        u, cap_u = self._row_seeds(q, level, heights, order)
        u, v, foot, su, sv, converged = self._newton_rows(q, u, v, cap_u, iterations, tol)
        n_generic = 0
        if not converged.all():
            # Left over (out of iterations): the generic Newton from where they are.
            bad = np.flatnonzero(~converged)
            n_generic = len(bad)
            us, vs = self._seed_parameters()
            cap = (float(np.max(np.diff(us))), float(np.max(np.diff(vs))))
            ub, vb, d = self._newton(q[bad], u[bad], v[bad], cap, iterations, tol)
            u[bad], v[bad] = ub, vb
            foot[bad], su[bad], sv[bad] = d[0, 0], d[1, 0], d[0, 1]
        return SurfaceProjection(u=u, v=v, foot=foot, signed_distance=_signed(q, foot, su, sv),
                                 n_generic=n_generic)

    def _newton_rows(self, q, u, v, cap_u, iterations, tol):
        """The Newton of the row projection (see :meth:`project`) from (u, v).

        Returns u, v, the feet S, Su, Sv there (all evaluated), and which points converged.
        """
        n = len(q)
        v_lo, v_hi = self.domain_v
        u, v = u.copy(), v.copy()
        prev_u, prev_v = u.copy(), v.copy()
        prev_f = np.full(n, np.inf)
        last_su, last_sv = np.zeros(n), np.zeros(n)
        foot = np.empty((n, 3))
        su_out = np.empty((n, 3))
        sv_out = np.empty((n, 3))
        finished = np.zeros(n, dtype=bool)
        active = np.arange(n)
        round_off = 128 * np.finfo(float).eps * max(1.0, float(np.abs(self.control_points).max()))
        for _ in range(iterations):
            if active.size == 0:
                break
            d = self.derivatives(u[active], v[active], 2)
            S, Su, Sv = d[0, 0], d[1, 0], d[0, 1]
            r = S - q[active]
            f = _dot(r, r)
            # the step, computed for all, used where the point was accepted (below)
            g1, g2, a11, a22, su, sv, h11, h12, h22 = _closest_step(d, r)
            # Uphill: beyond the round-off of f = |S - q|^2 (|S - q| is off by ~eps |S|).
            pf = prev_f[active]
            uphill = f > pf * (1 + 1e-12) + np.sqrt(pf) * round_off + 1e-30
            # Uphill by round-off after a step below the tolerance: converged where it was.
            stalled = uphill & (np.abs(last_su[active]) * np.sqrt(a11)
                                + np.abs(last_sv[active]) * np.sqrt(a22) <= 10 * tol)
            ok = ~uphill
            # Accepted: keep the values.
            every = not np.any(uphill)
            acc = active if every else active[ok]
            if every:
                foot[acc], su_out[acc], sv_out[acc] = S, Su, Sv
                prev_f[acc] = f
            else:
                foot[acc], su_out[acc], sv_out[acc] = S[ok], Su[ok], Sv[ok]
                prev_f[acc] = f[ok]
            prev_u[acc], prev_v[acc] = u[acc], v[acc]
            vv = v[active]
            pinned = ((vv <= v_lo) & (sv < 0)) | ((vv >= v_hi) & (sv > 0))
            su = np.where(pinned, -g1 / h11, su)
            sv = np.where(pinned, 0.0, sv)
            clipped = np.abs(su) > cap_u
            if np.any(clipped):  # a clipped u step: the best v step for that u step
                su = np.clip(su, -cap_u, cap_u)
                sv_c = np.where(pinned, 0.0, -(g2 + h12 * su) / np.where(h22 > 0, h22, 1.0))
                sv = np.where(clipped, sv_c, sv)
            limit = cap_u * np.sqrt(a11 / np.maximum(a22, 1e-300))  # the same foot motion
            sv = np.clip(vv + np.clip(sv, -limit, limit), v_lo, v_hi) - vv
            moved = np.sqrt(a11) * np.abs(su) + np.sqrt(a22) * np.abs(sv)
            # Uphill: go back half way from the last accepted point, evaluate again next time.
            if not every:
                back = active[uphill]
                half_u, half_v = 0.5 * last_su[back], 0.5 * last_sv[back]
                last_su[back], last_sv[back] = half_u, half_v
                u[back] = self._wrap_u(prev_u[back] + half_u)
                v[back] = prev_v[back] + half_v
                su, sv, vv = su[ok], sv[ok], vv[ok]
            last_su[acc], last_sv[acc] = su, sv
            u[acc] = self._wrap_u(u[acc] + su)
            v[acc] = vv + sv
            done = stalled | (ok & (moved <= tol))
            finished[active[done]] = True
            active = active[~done]
        converged = finished & np.isfinite(prev_f)
        return prev_u, prev_v, foot, su_out, sv_out, converged

    def _newton(self, q, u, v, cap, iterations, tol):
        """Safeguarded Newton iterations of :meth:`project` from (u, v).

        Returns the feet's u, v and the surface's first derivatives there, (2, 2, N, 3)."""
        u, v = u.copy(), v.copy()
        n = len(q)
        start_u, start_v = u.copy(), v.copy()
        start_dist = None
        trust = np.ones(n)  # the step limit, as a fraction of one seed spacing
        best = np.full(n, np.inf)  # distance at the accepted parameters
        prev_u, prev_v = u.copy(), v.copy()
        last_u, last_v = np.zeros(n), np.zeros(n)  # the last step taken
        v_lo, v_hi = self.domain_v
        active = np.arange(n)
        round_off = 64 * np.finfo(float).eps * max(1.0, float(np.abs(self.control_points).max()))
        for _ in range(iterations):
            if active.size == 0:
                break
            d = self.derivatives(u[active], v[active], 2)
            r = d[0, 0] - q[active]
            dist = np.linalg.norm(r, axis=1)
            if start_dist is None:
                start_dist = dist.copy()
            # A trust region: undo a step that went uphill (Newton overshooting near a tight edge)
            # and allow a quarter of it next; after a good step the limit grows back. Uphill means
            # beyond the round-off of the distance (~eps |S|): below it, a converged point would
            # crawl on, undoing round-off "uphill" steps, to the last iteration.
            uphill = dist > best[active] * (1 + 1e-12) + round_off
            good = active[~uphill]
            trust[good] = np.minimum(2 * trust[good], 1.0)
            if np.any(uphill):
                back = active[uphill]
                failed = np.maximum(np.abs(last_u[back]) / cap[0], np.abs(last_v[back]) / cap[1])
                trust[back] = 0.25 * failed
                u[back], v[back] = prev_u[back], prev_v[back]
                d[:, :, uphill] = self.derivatives(u[back], v[back], 2)
                r[uphill] = d[0, 0, uphill] - q[back]
                dist[uphill] = np.linalg.norm(r[uphill], axis=1)
            best[active] = dist
            su, sv = d[1, 0], d[0, 1]
            g1, g2, _, _, step_u, step_v, h11, _, _ = _closest_step(d, r)
            vv = v[active]
            pinned = ((vv <= v_lo) & (g2 > 0)) | ((vv >= v_hi) & (g2 < 0))
            step_u = np.where(pinned, -g1 / h11, step_u)
            step_v = np.where(pinned, 0.0, step_v)
            full = np.linalg.norm(su * step_u[:, None] + sv * step_v[:, None], axis=1)
            t = trust[active]
            step_u = np.clip(step_u, -t * cap[0], t * cap[0])
            step_v = np.clip(step_v, -t * cap[1], t * cap[1])
            prev_u[active], prev_v[active] = u[active], vv
            last_u[active], last_v[active] = step_u, step_v
            u[active] = self._wrap_u(u[active] + step_u)
            v[active] = np.clip(vv + step_v, v_lo, v_hi)
            # Converged: the whole (unclipped) Newton step moves the foot less than tol.
            active = active[full >= tol]
        # Newton never returns something worse than where it started.
        d = self.derivatives(u, v, 1)
        if start_dist is not None:
            worse = start_dist < np.linalg.norm(d[0, 0] - q, axis=1)
            if np.any(worse):
                u[worse], v[worse] = start_u[worse], start_v[worse]
                d[:, :, worse] = self.derivatives(u[worse], v[worse], 1)
        return u, v, d

    # -- new surfaces from this one

    def transformed(self, rotation, translation) -> BladeSurface:
        """The surface moved rigidly: control points ``R p + T`` (B-splines are affine invariant)."""
        R = np.asarray(rotation, dtype=np.float64)
        T = np.asarray(translation, dtype=np.float64)
        if R.shape != (3, 3) or T.shape != (3,):
            raise ValueError(f"rotation must be (3, 3) and translation (3,), got {R.shape}, {T.shape}")
        return BladeSurface(
            self.knots_u, self.knots_v, self.degree_u, self.degree_v,
            self.control_points @ R.T + T, self.periodic_u, self.joins_u,
        )

    def reversed_u(self) -> BladeSurface:
        """The same surface with u running the other way (the normal flipped): u -> a + b - u."""
        a, b = self.domain_u
        tu = (a + b) - self.knots_u[::-1]
        cp = self.control_points[::-1]
        if self.periodic_u:
            # Reversing the padded layout puts the repeated rows first: roll them to the end.
            full = self._padded[::-1]
            cp = full[: len(self.control_points)]
        # The part order reverses with u: the joins no longer follow Section.joins, so drop them.
        return BladeSurface(tu, self.knots_v, self.degree_u, self.degree_v, cp, self.periodic_u)

    def swapped_uv(self) -> BladeSurface:
        """The surface with u and v exchanged (for a clamped surface closed round v)."""
        if self.periodic_u:
            raise ValueError("cannot swap u and v of a surface periodic in u")
        return BladeSurface(
            self.knots_v, self.knots_u, self.degree_v, self.degree_u,
            np.swapaxes(self.control_points, 0, 1), False,
        )


# --- lofting ------------------------------------------------------------------------------------


def _check_curve(curve, index: int) -> BSpline:
    if not isinstance(curve, BSpline) or not is_closed(curve):
        raise InputError(f"section {index}: expected a closed (periodic) BSpline curve")
    if curve.c.ndim != 2 or curve.c.shape[1] != 2:
        raise InputError(f"section {index}: expected a 2D curve, got coefficients {curve.c.shape}")
    return curve


def _gauss_points(a: np.ndarray, b: np.ndarray, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on n_sub equal sub-intervals of each [a_i, b_i].

    Returns (P, n_sub, 8) nodes and weights (the weights include the half-lengths)."""
    edges = a[:, None] + (b - a)[:, None] * np.linspace(0, 1, n_sub + 1)[None, :]
    half = np.diff(edges, axis=1) / 2
    mid = (edges[:, :-1] + edges[:, 1:]) / 2
    x = mid[..., None] + half[..., None] * _GL_X
    return x, half[..., None] * _GL_W


def _measure_tables(curve: BSpline, bounds: np.ndarray, per_span: int = 2):
    """Cumulative arc length and turning along each part [bounds[i], bounds[i+1]].

    The table nodes are the curve's knots in the part, each span cut in ``per_span``: every cell
    then lies in one polynomial piece, where 8-point Gauss-Legendre integrates the speed and the
    turning rate to near round-off (a uniform table cuts through the knots of a dense curve).

    Returns
    -------
    list of (grid, length, turning), one per part
        Node parameters, and arc length and integral of |curvature| ds from the part's start.
    """
    a, b = float(curve.t[curve.k]), float(curve.t[-curve.k - 1])
    knots = np.unique(curve.t[curve.k : len(curve.t) - curve.k])[:-1]
    knots = np.concatenate([knots - (b - a), knots, knots + (b - a)])  # parts may run past b
    frac = np.arange(per_span) / per_span
    out = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        inner = knots[(knots > lo) & (knots < hi)]
        edges = np.concatenate([[lo], inner, [hi]])
        grid = np.append((edges[:-1, None] + np.diff(edges)[:, None] * frac).ravel(), hi)
        x, w = _gauss_points(grid[:-1], grid[1:], 1)
        d1 = curve(x.ravel(), 1).reshape(*x.shape, 2)
        d2 = curve(x.ravel(), 2).reshape(*x.shape, 2)
        speed = np.linalg.norm(d1, axis=-1)
        cross = np.abs(d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0])
        length = np.concatenate([[0.0], np.cumsum((speed * w).sum(axis=(1, 2)))])
        turning = np.concatenate([[0.0], np.cumsum((cross / speed**2 * w).sum(axis=(1, 2)))])
        out.append((grid, length, turning))
    return out


def _measure_rate(curve: BSpline, t: np.ndarray, weights) -> np.ndarray:
    """d mu / dt = w_s |p'| + w_k |p' x p''| / |p'|^2, the measure's density in the parameter."""
    d1 = curve(t, 1)
    speed = np.linalg.norm(d1, axis=-1)
    if weights[1] == 0:  # arc length (the resampling's inversions): no second derivative
        return weights[0] * speed
    d2 = curve(t, 2)
    cross = np.abs(d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0])
    return weights[0] * speed + weights[1] * cross / speed**2


def _invert_measure(curve: BSpline, grid, mu, weights, target) -> np.ndarray:
    """Parameters where a measure (arc length: ``weights = (1, 0)``) reaches ``target``: inside
    the table cell that brackets each target, linear interpolation, then Newton (kept in the
    cell) with the integral from the cell's start by 8-point Gauss-Legendre.

    The linear inversion alone slides the samples by ~1e-4 mm along the curve, differently on
    each section; the loft between sections then converges as h^2.5 instead of h^4 in the
    section spacing, and the re-interpolation error at the sections is 1e4 times larger
    (measured); after the Newton steps the samples are exact to round-off.
    """
    j = np.clip(np.searchsorted(mu, target, side="right") - 1, 0, len(grid) - 2)
    lo, hi = grid[j], grid[j + 1]
    t = lo + (hi - lo) * (target - mu[j]) / np.maximum(mu[j + 1] - mu[j], 1e-300)
    for _ in range(3):
        half = 0.5 * (t - lo)
        x = (lo + half)[:, None] + half[:, None] * _GL_X[None, :]
        rate = _measure_rate(curve, x.ravel(), weights).reshape(x.shape)
        now = mu[j] + (rate * _GL_W).sum(axis=1) * half
        t = np.clip(t - (now - target) / _measure_rate(curve, t, weights), lo, hi)
    return t


def _part_bounds(curve: BSpline, joins) -> np.ndarray:
    """(5,) parameters: the four joins and the first one a period later (parts side a, TE, side b, LE)."""
    a = float(curve.t[curve.k])
    b = float(curve.t[-curve.k - 1])
    j = np.asarray(joins, dtype=np.float64)
    if j.shape != (4,) or not np.all(np.isfinite(j)):
        raise InputError(f"joins must be 4 finite parameters, got {np.shape(joins)}")
    j = a + np.mod(j - a, b - a)
    start = j[0]
    rel = np.mod(j - start, b - a)
    if np.any(np.diff(rel) <= 0):
        raise InputError(f"joins must increase round the curve, got {j.tolist()}")
    return np.append(start + rel, start + (b - a))


def _allocate(weights: np.ndarray, total: int, minimum: int, even: int | None) -> np.ndarray:
    """Integer counts proportional to weights, summing to total, each >= minimum; counts[even] even."""
    raw = weights / weights.sum() * total
    counts = np.maximum(np.floor(raw).astype(int), minimum)
    if even is not None and counts[even] % 2:
        counts[even] += 1
    while counts.sum() < total:
        order = np.argsort(counts - raw)
        i = next(i for i in order if i != even) if even is not None else order[0]
        counts[i] += 1
    while counts.sum() > total:
        order = np.argsort(raw - counts)
        i = next(i for i in order if i != even and counts[i] > minimum)
        counts[i] -= 1
    return counts


def resample_sections(
    curves: Sequence[BSpline], *, n_u: int, joins=None, starts=None,
    turning_weight: float = TURNING_WEIGHT,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Corresponding points on every section, for skinning.

    **Correspondence** is by arc length: with joins, the loop is cut into its four parts (side a,
    trailing edge, side b, leading edge, in ``Section.joins`` order) and every section gets the same
    number of points in each part, at the same fractions of that part's arc length, so the part
    boundaries line up from section to section. The first point is the middle of the trailing
    edge, where CAD systems expect the seam. Without joins the whole loop is one part, from u = 0
    of each curve or from ``starts``.

    **Density**: the fractions are common to all sections but not evenly spaced. They are evenly
    spaced in a measure that mixes arc length and turning (the integral of |curvature| ds), each
    normalised by its total round the section and averaged over the sections::

        d mu = (1 - w) ds / L + w |kappa| ds / T,       w = ``turning_weight``

    and the parts' point counts are their shares of mu. Arc length alone starves the edges (a 0.12
    mm radius on a 100 mm loop gets a point every 0.13 mm at n_u = 800, and the re-interpolated
    curve is 3.2e-4 mm off there); with w = 0.5 the edges get points in proportion to how much they
    bend (1.4e-10 mm; on the fan blade's fitted sections 3.7e-4 against 6.6e-3 mm at n_u = 400). Spacing the points of *each* section evenly in its
    own mu would line up curvature rather than arc length, and curvature moves round a section as
    the blade's camber and edge radii change: 0.03-0.3 mm off between the sections of a design
    without joins, against 7e-4 mm by arc length (measured).

    Parameters
    ----------
    curves : sequence of closed 2D BSpline
    n_u : int
        Points per section.
    joins : sequence of (4,) float, optional
        Each curve's join parameters.
    starts : (S,) float, optional
        Without joins: the parameter of each curve where the correspondence starts (default 0).
    turning_weight : float
        w above, in [0, 1].

    Returns
    -------
    samples : (S, n_u, 2) float
        The corresponding points.
    starts : (4,) int or None
        Index of the first sample of each part, in the order of the joins (None without joins).
    """
    if n_u < 2 * DEGREE + 2:
        raise ValueError(f"n_u must be at least {2 * DEGREE + 2}, got {n_u}")
    return _Correspondence.build(curves, joins, starts, turning_weight).sample(n_u)[:2]


@dataclass(frozen=True, slots=True)
class _Correspondence:
    """What :func:`resample_sections` needs that does not depend on n_u (reused while the loft
    refines n_u): the curves, their parts' arc-length tables, the mean measure of each part."""

    curves: list
    tables: list  # per section, per part: (grid, length, turning)
    phi: np.ndarray  # arc-length fractions of the mean-measure table
    mean_mu: np.ndarray  # (parts, len(phi))
    has_joins: bool

    @classmethod
    def build(cls, curves, joins, starts, turning_weight) -> _Correspondence:
        curves = [_check_curve(c, i) for i, c in enumerate(curves)]
        if not 0.0 <= turning_weight <= 1.0:
            raise ValueError(f"turning_weight must be in [0, 1], got {turning_weight}")
        if joins is not None and len(joins) != len(curves):
            raise InputError(f"got {len(joins)} joins for {len(curves)} sections")
        if starts is not None and (joins is not None or len(starts) != len(curves)):
            raise InputError("give one start (or one row of anchors) per section, and only "
                             "without joins")
        if starts is not None and len({np.size(x) for x in starts}) > 1:
            raise InputError("give every section the same number of anchors")
        bounds = []
        for i, c in enumerate(curves):
            if joins is None:
                a, b = float(c.t[c.k]), float(c.t[-c.k - 1])
                anchors = np.atleast_1d(np.asarray(a if starts is None else starts[i], float))
                first = a + np.mod(anchors[0] - a, b - a)
                rel = np.mod(anchors - anchors[0], b - a)
                if np.any(np.diff(rel) <= 0):
                    raise InputError(f"section {i}: anchors must increase round the curve, "
                                     f"got {anchors.tolist()}")
                bounds.append(np.append(first + rel, first + (b - a)))
            else:
                bounds.append(_part_bounds(c, joins[i]))
        tables = [_measure_tables(c, bd) for c, bd in zip(curves, bounds, strict=True)]
        # mu of each part as a function of the arc-length fraction phi in the part, averaged
        # over the sections on a fine common phi grid.
        phi = np.linspace(0.0, 1.0, _PHI_TABLE + 1)
        mean_mu = np.zeros((len(bounds[0]) - 1, len(phi)))
        for parts in tables:
            total_length = sum(length[-1] for _, length, _ in parts)
            total_turning = sum(turning[-1] for _, _, turning in parts)
            for p, (_, length, turning) in enumerate(parts):
                mu = ((1 - turning_weight) * length / total_length
                      + turning_weight * turning / total_turning)
                mean_mu[p] += np.interp(phi, length / length[-1], mu) / len(tables)
        return cls(curves, tables, phi, mean_mu, joins is not None)

    def sample(self, n_u: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """(samples (S, n_u, 2), part starts or None, the samples' curve parameters (S, n_u))."""
        if self.has_joins:
            counts = _allocate(self.mean_mu[:, -1], n_u, minimum=DEGREE + 1, even=1)  # 1: TE
        elif len(self.mean_mu) > 1:  # anchors: the parts between them, by their mean measure
            counts = _allocate(self.mean_mu[:, -1], n_u, minimum=DEGREE + 1, even=None)
        else:
            counts = np.array([n_u])
        offsets = np.concatenate([[0], np.cumsum(counts)])
        out = np.empty((len(self.curves), n_u, 2))
        params = np.empty((len(self.curves), n_u))
        for p in range(len(counts)):
            # The common fractions: even steps of the mean mu. (Their round-off is the same on
            # every section, so it cannot make corresponding points slide between sections.)
            mu = self.mean_mu[p]
            fractions = np.interp(np.arange(counts[p]) / counts[p] * mu[-1], mu, self.phi)
            for i, (c, parts) in enumerate(zip(self.curves, self.tables, strict=True)):
                grid, length, _ = parts[p]
                t = _invert_measure(c, grid, length, (1.0, 0.0), fractions * length[-1])
                out[i, offsets[p] : offsets[p + 1]] = c(t)
                params[i, offsets[p] : offsets[p + 1]] = t
        if not self.has_joins:
            return out, None, params
        shift = offsets[1] + counts[1] // 2  # the middle of the trailing edge comes first
        out = np.roll(out, -shift, axis=1)
        params = np.roll(params, -shift, axis=1)
        return out, np.mod(offsets[:4] - shift, n_u), params


def _signed_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _closest_step(d: np.ndarray, r: np.ndarray):
    """The gradient (g1, g2) of |S - q|^2 / 2, the first fundamental form's a11, a22 and the
    :func:`_newton_step` (su, sv, h11, h12, h22), from the surface's derivatives ``d`` (order 2,
    :meth:`BladeSurface.derivatives`) and the residuals ``r = S - q``: the shared core of both
    projections' Newton iterations."""
    su, sv = d[1, 0], d[0, 1]
    g1, g2 = _dot(r, su), _dot(r, sv)
    a11, a12, a22 = _dot(su, su), _dot(su, sv), _dot(sv, sv)
    return (g1, g2, a11, a22) + _newton_step(g1, g2, a11, a12, a22, a11 + _dot(r, d[2, 0]),
                                             a12 + _dot(r, d[1, 1]), a22 + _dot(r, d[0, 2]))


def _newton_step(g1, g2, a11, a12, a22, h11, h12, h22):
    """One (u, v) step towards the closest point: Newton where the Hessian h of |S - q|^2 / 2 is
    positive definite, Gauss-Newton (the first fundamental form a) elsewhere. Returns the step and
    the matrix used (h11, h12, h22) for the callers' pinned and clipped variants."""
    newton = (h11 > 0) & (h11 * h22 - h12 * h12 > 0)
    h11 = np.where(newton, h11, a11)
    h12 = np.where(newton, h12, a12)
    h22 = np.where(newton, h22, a22)
    det = h11 * h22 - h12 * h12
    det = np.where(det > 0, det, 1.0)
    return -(h22 * g1 - h12 * g2) / det, -(h11 * g2 - h12 * g1) / det, h11, h12, h22


def _interp_periodic(x: np.ndarray, y: np.ndarray, k: int = DEGREE) -> BSpline:
    """``make_interp_spline(x, y, k, bc_type="periodic")`` for many columns of y at once.

    The same spline (knots, layout, coefficients to round-off): the collocation matrix of the
    periodic basis at x[:-1] (coefficient j + n - 1 is coefficient j) is factored once (sparse
    LU) for all columns. scipy solves column by column with a dense 4x4 solve each, which with
    OpenBLAS threads on a busy machine costs 8-20 ms a column: 0.2-0.5 s for a 12-section loft.
    """
    from scipy.sparse import csc_array
    from scipy.sparse.linalg import splu

    if k % 2 != 1:
        raise ValueError(f"odd degrees only, got {k}")
    n = len(x)
    t = _periodic_knots(x, k)
    basis = BSpline.design_matrix(x[:-1], t, k).tocoo()
    matrix = csc_array((basis.data, (basis.row, basis.col % (n - 1))), shape=(n - 1, n - 1))
    c = splu(matrix).solve(np.ascontiguousarray(y[:-1], dtype=np.float64))
    return BSpline.construct_fast(t, np.vstack([c, c[:k]]), k, extrapolate="periodic")


def _loft_once(correspondence, heights, frame, n_u, degree_v, exponent):
    """One loft at n_u: (surface, the samples' curve parameters (S, n_u), their common u)."""
    if n_u < 2 * DEGREE + 2:
        raise ValueError(f"n_u must be at least {2 * DEGREE + 2}, got {n_u}")
    curves = correspondence.curves
    samples, part_starts, params = correspondence.sample(n_u)
    for i, pts in enumerate(samples):
        if _signed_area(pts) <= 0:
            raise InputError(f"section {i}: the curve runs clockwise; sections must be CCW")
    # One parameter vector for all sections: the average of their chord-length parameters.
    u = np.mean([parameterize(pts, closed=True, exponent=exponent) for pts in samples], axis=0)
    u[0] = 0.0
    # All sections share u, hence the collocation matrix: one periodic solve with the S sections
    # side by side as a vector-valued right-hand side (bspline.interpolate_closed, one section a
    # call, took 18 ms each at n_u = 768). Same construction as interpolate_closed.
    n_s = len(curves)
    rhs = samples.transpose(1, 0, 2).reshape(n_u, 2 * n_s)
    fit = _interp_periodic(np.append(u, 1.0), np.vstack([rhs, rhs[:1]]))
    t_u = fit.t
    cp2 = fit.c[:n_u].reshape(n_u, n_s, 2).transpose(1, 0, 2)  # (S, n_u, 2) independent
    cp3 = np.stack([frame.to_3d(c, h) for c, h in zip(cp2, heights, strict=True)])  # (S, n_u, 3)
    k_v = min(degree_v, n_s - 1)
    t_v, c_v = _interp_span(heights, cp3.reshape(n_s, -1), k_v)
    cp = c_v.reshape(len(c_v), n_u, 3).transpose(1, 0, 2)
    joins_u = None if part_starts is None else u[part_starts]
    return BladeSurface(t_u, t_v, DEGREE, k_v, cp, True, joins_u), params, u


def _interp_span(x: np.ndarray, y: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(knots, coefficients) of ``make_interp_spline(x, y, k)`` (not-a-knot) for many columns.

    The same knots (scipy's choice, from one column), the coefficients from the square
    collocation matrix by one dense solve (numpy): scipy's banded LAPACK solve of the thousands
    of columns of a loft (the control points) takes 50-100 ms with OpenBLAS threads on a busy
    machine, against 1-2 ms.
    """
    t = make_interp_spline(x, y[:, :1], k=k).t
    collocation = BSpline.design_matrix(x, t, k).toarray()
    return t, np.linalg.solve(collocation, y)


def loft_sections(
    curves: Sequence[BSpline],
    heights,
    frame: Frame | None = None,
    *,
    joins=None,
    starts=None,
    n_u: int | None = None,
    degree_v: int = 3,
    exponent: float = 1.0,
    tol: float = LOFT_TOLERANCE,
    max_n_u: int = 2048,
) -> BladeSurface:
    """Skin closed section curves into one B-spline surface.

    Parameters
    ----------
    curves : sequence of S closed 2D BSpline
        The final sections (intact and repaired), CCW in the frame's (e1, e2) plane.
    heights : (S,) float
        Their heights along the frame axis, strictly increasing (mm).
    frame : Frame, optional
        The blade frame (default: +z stacking axis).
    joins : sequence of S (4,) float, optional
        The sections' join parameters (``Section.joins``): the part boundaries line up on the
        surface. Without them, corresponding points are at equal fractions of the resampling
        measure (:func:`resample_sections`) from u = 0, or from ``starts``.
    starts : (S,) or (S, P) float, optional
        Without joins: the parameter on each curve of a corresponding feature where the
        correspondence starts (a trailing-edge tip, say); or P such anchors per section,
        increasing round the curve (the two noses, say), each part between two anchors
        resampled on its own.
    n_u : int, optional
        Points per section in the resampling (= control points round the section). Default:
        chosen by measurement, refined from ``max(256, 4 max n_c)`` until :func:`loft_residuals`
        is below ``tol`` at every section (up to ``max_n_u``).
    degree_v : int
        Span-wise degree, reduced to S - 1 for fewer sections. 3 (not-a-knot cubic) is argued in
        the module docstring.
    exponent : float
        Parameterisation exponent of the common u: 1 (chord length, the default) or 0.5
        (centripetal). The resampled points are dense and on a smooth curve, so chord length is
        close to arc length, the smoothest parameterisation; centripetal, made for sparse data,
        distorts where the resampling spacing changes 100-fold from side to edge (measured at
        n_u = 400: 4.4e-6 mm against 8.7e-9 mm off an ellipse with 0.12 mm tip radii; 5.5e-4
        against 3.7e-4 mm on the fan blade's fitted sections).
    tol : float
        Deviation goal of the automatic n_u (mm).
    max_n_u : int
        Largest automatic n_u. If tol is not met there, the surface is returned with a warning
        (the section curves then wiggle on a scale finer than max_n_u resolves).

    Returns
    -------
    BladeSurface
        Periodic in u (degree 5), v = height (mm); iso-curves v = h are plane sections.

    Raises
    ------
    InputError
        Fewer than two sections, heights not strictly increasing, a section that is not a closed
        2D curve or runs clockwise, joins of the wrong shape.

    Warns
    -----
    UserWarning
        If the automatic n_u cannot reach ``tol`` by ``max_n_u``.

    References
    ----------
    Piegl & Tiller, The NURBS Book, section 10.3 (skinning); Lyu et al. 2017, section 7 (the repaired
    blade model by lofting the repaired and intact sections).
    """
    return _loft(curves, heights, frame, joins=joins, starts=starts, n_u=n_u, degree_v=degree_v,
                 exponent=exponent, tol=tol, max_n_u=max_n_u, stacklevel=3)[0]


def _loft(curves, heights, frame, *, joins, starts, n_u, degree_v, exponent, tol=LOFT_TOLERANCE,
          max_n_u=2048, stacklevel=2):
    """:func:`loft_sections`, returning (surface, the samples' curve parameters (S, n_u), their
    common u): the correspondence, for measuring the loft against its sections quickly."""
    curves = [_check_curve(c, i) for i, c in enumerate(curves)]
    h = np.asarray(heights, dtype=np.float64)
    if len(curves) < 2:
        raise InputError(f"lofting needs at least 2 sections, got {len(curves)}")
    if h.shape != (len(curves),) or not np.all(np.isfinite(h)):
        raise InputError(f"heights must be {len(curves)} finite numbers, got shape {h.shape}")
    if np.any(np.diff(h) <= 0):
        raise InputError(f"section heights must be strictly increasing, got {h.tolist()}")
    if not 1 <= degree_v <= 5:
        raise ValueError(f"degree_v must be 1 to 5, got {degree_v}")
    frame = Frame.from_axis((0.0, 0.0, 1.0)) if frame is None else frame
    correspondence = _Correspondence.build(curves, joins, starts, TURNING_WEIGHT)
    if n_u is not None:
        return _loft_once(correspondence, h, frame, int(n_u), degree_v, exponent)
    # Refine n_u until the loft is within tol of every section: each step predicts the n_u that
    # meets tol from the error's measured rate of convergence (n^-4 and faster on smooth curves,
    # n^-1 where a fitted curve's own wiggles near its joins are being resolved), at least 1.3x
    # and at most 3x the last.
    n = _round4(max(256, 4 * max(len(c.t) - 2 * c.k - 1 for c in curves)))
    history = []
    while True:
        surface, params, u = _loft_once(correspondence, h, frame, n, degree_v, exponent)
        worst = float(np.max(_loft_residuals_near(surface, curves, h, frame, params, u)))
        history.append((n, worst))
        if worst <= LOFT_MARGIN * tol:
            return surface, params, u
        if n >= max_n_u:
            warnings.warn(
                f"loft: {worst:.3g} mm from a section at n_u = {n}, above the goal of {tol:g} mm "
                "(the section curves wiggle on a finer scale than n_u resolves)",
                stacklevel=stacklevel + 1,
            )
            return surface, params, u
        rate = 4.0
        if len(history) > 1:
            (n0, e0), (n1, e1) = history[-2:]
            rate = float(np.clip(np.log(e0 / e1) / np.log(n1 / n0), 1.0, 8.0)) if e1 < e0 else 1.0
        factor = float(np.clip(1.1 * (worst / tol) ** (1.0 / rate), 1.3, 3.0))
        n = min(max_n_u, _round4(n * factor))


def _round4(n: float) -> int:
    return int(math.ceil(n / 4) * 4)


def loft(sections, frame: Frame | None = None, *, correspondence: str = "noses",
         section_ids=None, **options) -> BladeSurface:
    """:func:`loft_sections` of :class:`~bladerepair.section.Section` objects, in increasing
    height; their parts must come in the same order.

    ``section_ids``: the sections' ids in the file, for the messages (by default they name a
    section by its height).

    ``correspondence``: which points of the sections the surface joins up.

    * ``"noses"`` (default): the two noses of each section (:func:`bladerepair.features.noses`,
      the extremes along its chord), each half between them resampled by arc length and turning.
    * ``"joins"``: the four joins (the ends of the edge runs); the part boundaries are then
      iso-u lines of the surface (``BladeSurface.joins_u``).

    Measured against the exact synthetic blades, between the sections (12 and 6 sections, 1 µm
    noise): the same to 0.3 µm on side defects and intact blades (13-31 µm, the edges'
    interpolation error), but across a leading-edge defect the joins of the filled sections are
    not where the intact sections' are, and the loft through them was 266-355 µm off on the fan
    and 69 µm on the turbine, against 28-31 µm through the noses. (From the sections' u = 0
    alone, the leading-edge tip points, the turbine's blunt edge was 377-399 µm off.)

    Raises
    ------
    InputError
        As :func:`loft_sections`, and if the sections' ``part_names`` differ.
    """
    sections = list(sections)
    orders = [tuple(getattr(s, "part_names", ())) for s in sections]
    if len(set(orders)) > 1:
        # The same join index must be the same boundary on every section (joins_u relies on it).
        usual = max(set(orders), key=orders.count)
        odd = [k for k, o in enumerate(orders) if o != usual]
        plural = "s" if len(odd) > 1 else ""
        if section_ids is None:
            which = (f"the section{plural} at height "
                     f"{', '.join(f'{sections[k].height:.6g}' for k in odd)} mm")
        else:
            which = f"section{plural} {', '.join(str(int(section_ids[k])) for k in odd)}"
        other = next(o for o in orders if o != usual)
        raise InputError(
            f"{which} "
            f"name{'' if len(odd) > 1 else 's'} its parts {', '.join(other)} round the section, "
            f"the other {len(orders) - len(odd)} {', '.join(usual)}: a section whose sides or "
            "edges are named the other way round; check its points (a gross outlier, a missing "
            "edge) or measure it again")
    if correspondence == "noses":
        from bladerepair.features import noses

        where = {"starts": [noses(s) for s in sections]}
    elif correspondence == "joins":
        where = {"joins": [s.joins for s in sections]}
    else:
        raise InputError(f"correspondence must be 'noses' or 'joins', got {correspondence!r}")
    return loft_sections([s.curve for s in sections], [s.height for s in sections], frame,
                         **where, **options)


def _span_samples(t: np.ndarray, k: int, per_span: int) -> np.ndarray:
    """per_span parameters inside each knot span of the domain, at (j + 1/2) / per_span."""
    knots = np.unique(t[k : len(t) - k])
    frac = (np.arange(per_span) + 0.5) / per_span
    return (knots[:-1, None] + np.diff(knots)[:, None] * frac[None, :]).ravel()


def loft_residuals(
    surface: BladeSurface, curves: Sequence[BSpline], heights, frame: Frame | None = None,
    *, per_span: int = 4,
) -> np.ndarray:
    """Largest distance between each section curve and the surface's plane section at its height.

    Both ways, a two-sided Hausdorff distance: points of the surface's iso-curve v = h projected
    onto the section curve, and points of the curve onto the iso-curve (closest points by Newton,
    :func:`bladerepair.bspline.project_points`). The points are ``per_span`` a knot span of each
    curve, between the knots: the iso-curve interpolates the resampled points at its knots, and its
    error peaks between them.

    Returns
    -------
    (S,) float
        mm, one per section.
    """
    frame = Frame.from_axis((0.0, 0.0, 1.0)) if frame is None else frame
    out = np.empty(len(curves))
    for i, (c, h) in enumerate(zip(curves, np.asarray(heights, dtype=np.float64), strict=True)):
        iso3 = surface.iso_v(h)
        uv, _ = frame.to_plane(iso3.c)
        iso = BSpline.construct_fast(iso3.t, uv, iso3.k, extrapolate=iso3.extrapolate)
        there = c(_span_samples(c.t, c.k, per_span))
        back = iso(_span_samples(iso.t, iso.k, per_span))
        out[i] = max(
            project_points(iso, there).distance.max(), project_points(c, back).distance.max()
        )
    return out


def _project_near(curve: BSpline, points: np.ndarray, t: np.ndarray, *, iterations: int = 12,
                  tol: float = 1e-10) -> np.ndarray:
    """Distances of points from a closed 2D curve, by Newton from parameters t known to be close
    (their closest point's basin): no seed search. Steps are held within a knot span; a point is
    done when its step moves the foot less than tol (mm): its distance is then off by ~tol^2."""
    a, b = float(curve.t[curve.k]), float(curve.t[-curve.k - 1])
    cap = float(np.max(np.diff(curve.t[curve.k : len(curve.t) - curve.k])))
    t = a + np.mod(t - a, b - a)
    active = np.arange(len(t))
    for _ in range(iterations):
        tt = t[active]
        r = curve(tt) - points[active]
        d1, d2 = curve(tt, 1), curve(tt, 2)
        g = np.einsum("ij,ij->i", r, d1)
        gn = np.einsum("ij,ij->i", d1, d1)
        h = gn + np.einsum("ij,ij->i", r, d2)
        step = -g / np.where(h > 0, h, gn)
        step = np.clip(step, -cap, cap)
        t[active] = a + np.mod(tt + step - a, b - a)
        active = active[np.abs(step) * np.sqrt(gn) > tol]
        if active.size == 0:
            break
    return np.linalg.norm(curve(t) - points, axis=1)


def _unwrapped(t: np.ndarray, period: float) -> np.ndarray:
    """A parameter sequence that runs once round a closed curve, made increasing."""
    steps = np.mod(np.diff(t), period)
    return np.concatenate([[t[0]], t[0] + np.cumsum(steps)])


def _loft_residuals_near(surface, curves, heights, frame, params, u, *, per_span: int = 4):
    """:func:`loft_residuals` of a loft whose sample correspondence is known: sample j of
    section i lies at parameter ``params[i, j]`` of the curve and ``u[j]`` of the surface. Each
    probe's closest point is then found by Newton from its corresponding parameter (interpolated
    between the samples' pairs), not searched for: the same distances (to ~1e-15 mm), 5-10x
    faster."""
    out = np.empty(len(curves))
    u_ext = np.append(u, 1.0)
    for i, (c, h) in enumerate(zip(curves, np.asarray(heights, dtype=np.float64), strict=True)):
        iso3 = surface.iso_v(h)
        uv, _ = frame.to_plane(iso3.c)
        iso = BSpline.construct_fast(iso3.t, uv, iso3.k, extrapolate=iso3.extrapolate)
        a, b = float(c.t[c.k]), float(c.t[-c.k - 1])
        period = b - a
        tj = _unwrapped(params[i], period)
        t_ext = np.append(tj, tj[0] + period)
        s = _span_samples(c.t, c.k, per_span)  # curve parameters: to the surface's u
        s_rel = tj[0] + np.mod(s - tj[0], period)
        there_u = np.interp(s_rel, t_ext, u_ext)
        w = _span_samples(iso.t, iso.k, per_span)  # surface u: to the curve's parameters
        back_t = np.interp(np.mod(w, 1.0), u_ext, t_ext)
        out[i] = max(_project_near(iso, c(s), there_u).max(), _project_near(c, iso(w), back_t).max())
    return out
