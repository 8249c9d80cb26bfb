"""Quintic B-spline curves: interpolation with end conditions, evaluation helpers, projection.

Curves are :class:`scipy.interpolate.BSpline` objects, which are well kept and fast; this module adds
what the method needs on top of them:

* the paper's open interpolant with first- and second-derivative end conditions (section 3, Eqs. 1-6),
  solved by :func:`scipy.interpolate.make_interp_spline` (clamped knots at the data parameters,
  m + 4 control points for m points and degree 5);
* the closed (periodic) interpolant a section is fitted with;
* Greville nodes, the control points that influence a parameter, basis matrices (section 6);
* vectorised closest-point projection (section 5.2), arc length and arc-length sampling.

A periodic scipy spline stores ``n_c + k`` coefficients whose last k repeat the first k. Here a closed
curve's *control points* are the ``n_c`` independent ones; :func:`control_points`,
:func:`with_control_points`, :func:`basis_matrix` and :func:`influencing_indices` hide the padding.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline
from scipy.spatial import cKDTree

from bladerepair.errors import FitError, InputError

__all__ = [
    "DEGREE",
    "Projection",
    "arc_length",
    "basis_matrix",
    "control_points",
    "greville_nodes",
    "influencing_indices",
    "interpolate",
    "interpolate_closed",
    "is_closed",
    "n_control_points",
    "parameterize",
    "project_points",
    "sample_arc_length",
    "with_control_points",
]

#: The paper's degree: a control point then shapes 2k = 10 knot spans, wide enough to carry a
#: deformation across a defect (section 3, "quintic B-spline curve (k = 5)").
DEGREE = 5

# Gauss-Legendre nodes for integrating |p'| over one knot span (exact for polynomials of degree 15).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


def _as_points(points, name: str = "points") -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise InputError(f"{name} must have shape (N, 2) or (N, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or infinite values")
    return arr


def is_closed(spline: BSpline) -> bool:
    """True for a periodic (closed) spline."""
    return spline.extrapolate == "periodic"


def domain(spline: BSpline) -> tuple[float, float]:
    """The parameter interval on which the curve is defined."""
    k = spline.k
    return float(spline.t[k]), float(spline.t[-k - 1])


def n_control_points(spline: BSpline) -> int:
    """Number of independent control points (a closed curve's padding not counted)."""
    n = len(spline.t) - spline.k - 1
    return n - spline.k if is_closed(spline) else n


def control_points(spline: BSpline) -> np.ndarray:
    """The independent control points, shape (n_c, d)."""
    return np.asarray(spline.c[: n_control_points(spline)])


def with_control_points(spline: BSpline, points) -> BSpline:
    """A new curve with the same knots and degree and the given independent control points.

    Parameters
    ----------
    spline : BSpline
        The curve whose knots to keep.
    points : (n_c, d) float
        The new control points.
    """
    pts = np.asarray(points, dtype=np.float64)
    n_c = n_control_points(spline)
    if pts.shape[0] != n_c:
        raise ValueError(f"expected {n_c} control points, got {pts.shape[0]}")
    if is_closed(spline):
        pts = np.concatenate([pts, pts[: spline.k]])
    return BSpline.construct_fast(spline.t, pts, spline.k, extrapolate=spline.extrapolate)


def parameterize(points, *, closed: bool, exponent: float = 0.5) -> np.ndarray:
    """Parameters of ordered points by accumulated chord length raised to ``exponent``.

    Parameters
    ----------
    points : (m, d) float
        Ordered points.
    closed : bool
        Include the chord from the last point back to the first; the parameters then lie in [0, 1)
        and 1 stands for the first point again.
    exponent : float
        1 is chord length, 0.5 centripetal (Lee 1989), 0 uniform. Centripetal is the default: on
        sections with dense edge points and sparse sides it wiggles least (see README, measured).

    Returns
    -------
    (m,) float
        Increasing, from 0; the last is 1 for an open curve.
    """
    pts = _as_points(points)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(step <= 0):
        raise FitError("consecutive points coincide: cannot parameterize")
    cum = np.concatenate([[0.0], np.cumsum(step**exponent)])
    u = cum / cum[-1]
    return u[:-1] if closed else u


def interpolate(points, u=None, *, start=None, end=None, exponent: float = 0.5) -> BSpline:
    """Open quintic through points, with first and second derivatives given at both ends.

    This is the paper's section 3 system (Eqs. 1-6): knots ``u_0 = ... = u_k = u[0]``, the data
    parameters inside, ``u[-1]`` six times at the end; m points plus four end conditions determine
    the m + 4 control points. The copy of the paper we have garbles the coefficients of Eqs. 4-5;
    :func:`scipy.interpolate.make_interp_spline` builds the same collocation system from the basis
    derivatives directly, so no hand-derived coefficient can be wrong.

    Parameters
    ----------
    points : (m, d) float
        Points to interpolate, m >= 2.
    u : (m,) float, optional
        Their parameters, strictly increasing; default :func:`parameterize` (open).
    start, end : tuple of two (d,) arrays, optional
        ``(first derivative, second derivative)`` with respect to u at the first / last point. Without
        them scipy's not-a-knot conditions are used (and m must be at least 6).
    exponent : float
        Parameterization exponent when ``u`` is not given.

    Returns
    -------
    BSpline
        Degree 5, ``len(c) == m + 4`` when both ends are conditioned.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.c_[np.linspace(0, 1, 5), np.linspace(0, 1, 5) ** 2]
    >>> u = np.linspace(0, 1, 5)
    >>> s = interpolate(pts, u, start=([1, 0], [0, 2]), end=([1, 2], [0, 2]))
    >>> float(np.abs(s(u) - pts).max()) < 1e-12
    True
    """
    pts = _as_points(points)
    if u is None:
        u = parameterize(pts, closed=False, exponent=exponent)
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (len(pts),) or np.any(np.diff(u) <= 0):
        raise FitError("parameters must be strictly increasing, one per point")
    if (start is None) != (end is None):
        raise ValueError("give both start and end conditions, or neither")
    if start is None:
        if len(pts) < DEGREE + 1:
            raise FitError(f"not-a-knot quintic needs at least {DEGREE + 1} points, got {len(pts)}")
        return make_interp_spline(u, pts, k=DEGREE)
    d = pts.shape[1]
    bc = (
        [(1, np.broadcast_to(np.asarray(start[0], float), (d,))),
         (2, np.broadcast_to(np.asarray(start[1], float), (d,)))],
        [(1, np.broadcast_to(np.asarray(end[0], float), (d,))),
         (2, np.broadcast_to(np.asarray(end[1], float), (d,)))],
    )
    return make_interp_spline(u, pts, k=DEGREE, bc_type=bc)


def interpolate_closed(points, u=None, *, exponent: float = 0.5) -> BSpline:
    """Closed (periodic, C4) quintic through ordered points; parameter domain [0, 1).

    Parameters
    ----------
    points : (m, d) float
        Ordered points round the closed curve; the first is not repeated at the end.
    u : (m,) float, optional
        Their parameters in [0, 1), strictly increasing from 0; default :func:`parameterize`.
    """
    pts = _as_points(points)
    if len(pts) < DEGREE + 2:
        raise FitError(f"a closed quintic needs at least {DEGREE + 2} points, got {len(pts)}")
    if u is None:
        u = parameterize(pts, closed=True, exponent=exponent)
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (len(pts),) or u[0] != 0 or np.any(np.diff(u) <= 0) or u[-1] >= 1:
        raise FitError("closed-curve parameters must increase from 0 and stay below 1")
    return make_interp_spline(
        np.append(u, 1.0), np.vstack([pts, pts[:1]]), k=DEGREE, bc_type="periodic"
    )


def greville_nodes(spline: BSpline) -> np.ndarray:
    """Greville abscissae t_i = (1/k) sum_{j=1..k} u_{i+j}, one per independent control point.

    The paper (section 6) calls them nodes: the parameter near which control point i acts most.
    For a closed curve they are taken modulo the period, in [0, 1).
    """
    t, k = spline.t, spline.k
    n = len(t) - k - 1
    window = np.lib.stride_tricks.sliding_window_view(t[1:], k)[:n]
    nodes = window.mean(axis=1)
    if is_closed(spline):
        a, b = domain(spline)
        nodes = a + np.mod(nodes[: n - k] - a, b - a)
    return nodes


def _wrap(spline: BSpline, u) -> np.ndarray:
    u = np.asarray(u, dtype=np.float64)
    a, b = domain(spline)
    if is_closed(spline):
        return a + np.mod(u - a, b - a)
    return np.clip(u, a, b)


def influencing_indices(spline: BSpline, u) -> np.ndarray:
    """Indices of the k + 1 control points whose basis functions are nonzero at each u.

    Returns
    -------
    (N, k+1) int
        For a closed curve, indices into the independent control points (taken modulo n_c).
    """
    t, k = spline.t, spline.k
    uu = _wrap(spline, np.atleast_1d(u))
    n = len(t) - k - 1
    span = np.searchsorted(t, uu, side="right") - 1
    span = np.clip(span, k, n - 1)  # the last span is closed on the right
    idx = span[:, None] - k + np.arange(k + 1)[None, :]
    if is_closed(spline):
        idx = np.mod(idx, n_control_points(spline))
    return idx


def basis_matrix(spline: BSpline, u, nu: int = 0) -> np.ndarray:
    """Values (or nu-th derivatives) of every control point's basis function at u.

    Returns
    -------
    (N, n_c) float
        Row i holds N_{j,k}^{(nu)}(u_i); the curve is ``basis_matrix(s, u) @ control_points(s)``.
    """
    n = len(spline.t) - spline.k - 1
    eye = BSpline.construct_fast(spline.t, np.eye(n), spline.k, extrapolate=spline.extrapolate)
    full = eye(_wrap(spline, np.atleast_1d(u)), nu)
    if is_closed(spline):
        n_c = n - spline.k
        full = full[:, :n_c] + np.pad(full[:, n_c:], ((0, 0), (0, n_c - spline.k)))
    return full


@dataclass(frozen=True, slots=True)
class Projection:
    """Closest points of N query points on a curve.

    Attributes
    ----------
    u : (N,) float
        Foot parameters.
    foot : (N, d) float
        Foot points p(u).
    distance : (N,) float
        Unsigned distances |q - p(u)|.
    """

    u: np.ndarray
    foot: np.ndarray
    distance: np.ndarray


def _dense_parameters(spline: BSpline, per_span: int, window=None) -> np.ndarray:
    t, k = spline.t, spline.k
    a, b = domain(spline)
    knots = np.unique(t[(t >= a) & (t <= b)])
    if window is not None:
        lo, hi = window
        if is_closed(spline):  # a window may run over the period end
            period = b - a
            knots = np.concatenate([knots - period, knots, knots + period])
        inside = knots[(knots > lo) & (knots < hi)]
        knots = np.concatenate([[lo], inside, [hi]])
    frac = np.arange(per_span) / per_span
    dense = (knots[:-1, None] + np.diff(knots)[:, None] * frac[None, :]).ravel()
    return np.append(dense, knots[-1])


# Per-curve caches of what projection rebuilds otherwise on every call (derivative splines, dense
# seeds, KD-trees): registration and deformation project onto the same curve many times. Curves
# are treated as immutable throughout the package, so a cache entry lives as long as its curve.
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _cached(spline: BSpline) -> dict:
    try:
        return _CACHE.setdefault(spline, {})
    except TypeError:  # not weak-referenceable: no cache
        return {}


def _derivatives(spline: BSpline) -> tuple[BSpline, BSpline]:
    entry = _cached(spline)
    if "d" not in entry:
        entry["d"] = (spline.derivative(1), spline.derivative(2))
    return entry["d"]


def _seeds(spline: BSpline, per_span: int, window):
    entry = _cached(spline)
    key = ("seeds", per_span, None if window is None else (float(window[0]), float(window[1])))
    if key not in entry:
        dense = _dense_parameters(spline, per_span, window)
        samples = spline(dense)
        entry[key] = (dense, samples, cKDTree(samples))
    return entry[key]


def project_points(
    spline: BSpline, points, *, window=None, per_span: int = 16, iterations: int = 12
) -> Projection:
    """Closest points on a curve, vectorised: dense seeds from a KD-tree, then safeguarded Newton.

    Parameters
    ----------
    spline : BSpline
        Open or closed curve.
    points : (N, d) float
        Query points, d equal to the curve's dimension.
    window : (u0, u1), optional
        Restrict the feet to this parameter interval (the paper's "only the corresponding curve is
        involved"). For a closed curve u1 may exceed the period end; feet are then wrapped.
    per_span : int
        Seeds per knot span. 16 keeps every seed within the basin of its Newton root on sections
        whose curvature varies by 1e3 between edge and side (tested against brute force).
    iterations : int
        Newton steps; the step is clipped to one seed spacing so a bad seed cannot jump away.

    Returns
    -------
    Projection
    """
    q = np.asarray(points, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != spline.c.shape[1]:
        raise ValueError(f"points must have shape (N, {spline.c.shape[1]}), got {q.shape}")
    closed = is_closed(spline)
    lo, hi = (window if window is not None else domain(spline))
    dense, samples, tree = _seeds(spline, per_span, None if window is None else (lo, hi))
    _, nearest = tree.query(q)
    u = dense[nearest]
    step_cap = np.max(np.diff(dense))
    d1, d2 = _derivatives(spline)
    for _ in range(iterations):
        r = spline(u) - q
        p1 = d1(u)
        p2 = d2(u)
        f = np.einsum("ij,ij->i", r, p1)
        df = np.einsum("ij,ij->i", p1, p1) + np.einsum("ij,ij->i", r, p2)
        step = np.where(df > 0, -f / np.where(df > 0, df, 1.0), -np.sign(f) * step_cap)
        step = np.clip(step, -step_cap, step_cap)
        new = u + step
        if window is not None or not closed:
            new = np.clip(new, lo, hi)
        u = new
        if np.max(np.abs(step)) < 1e-13 * (hi - lo):
            break
    foot = spline(u)
    dist = np.linalg.norm(foot - q, axis=1)
    # Newton never returns something worse than its seed.
    seed_dist = np.linalg.norm(samples[nearest] - q, axis=1)
    worse = seed_dist < dist
    if np.any(worse):
        u = np.where(worse, dense[nearest], u)
        foot = np.where(worse[:, None], samples[nearest], foot)
        dist = np.where(worse, seed_dist, dist)
    if closed:
        u = _wrap(spline, u)
    return Projection(u=u, foot=foot, distance=dist)


def _span_lengths(spline: BSpline) -> tuple[np.ndarray, np.ndarray]:
    """Distinct knots in the domain and the arc length of each span between them."""
    t, k = spline.t, spline.k
    a, b = domain(spline)
    knots = np.unique(t[(t >= a) & (t <= b)])
    half = np.diff(knots) / 2
    mid = (knots[:-1] + knots[1:]) / 2
    x = mid[:, None] + half[:, None] * _GL_X[None, :]
    speed = np.linalg.norm(spline.derivative(1)(x.ravel()), axis=1).reshape(x.shape)
    return knots, (speed * _GL_W[None, :]).sum(axis=1) * half


def arc_length(spline: BSpline, a: float | None = None, b: float | None = None) -> float:
    """Arc length between parameters a and b (default: the whole domain), by Gauss-Legendre."""
    u0, u1 = domain(spline)
    a = u0 if a is None else float(a)
    b = u1 if b is None else float(b)
    if a == u0 and b == u1:
        return float(_span_lengths(spline)[1].sum())
    grid = np.linspace(a, b, 65)
    half = np.diff(grid) / 2
    x = (grid[:-1] + grid[1:])[:, None] / 2 + half[:, None] * _GL_X[None, :]
    speed = np.linalg.norm(spline.derivative(1)(x.ravel()), axis=1).reshape(x.shape)
    return float(((speed * _GL_W[None, :]).sum(axis=1) * half).sum())


def arc_length_table(spline: BSpline, per_span: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Parameters and cumulative arc length at ``per_span`` points a span (for inversion)."""
    knots, lengths = _span_lengths(spline)
    # Sub-span lengths by Gauss-Legendre on each sub-interval.
    u = _dense_parameters(spline, per_span)
    half = np.diff(u) / 2
    x = (u[:-1] + u[1:])[:, None] / 2 + half[:, None] * _GL_X[None, :]
    speed = np.linalg.norm(spline.derivative(1)(x.ravel()), axis=1).reshape(x.shape)
    seg = (speed * _GL_W[None, :]).sum(axis=1) * half
    return u, np.concatenate([[0.0], np.cumsum(seg)])


def sample_arc_length(spline: BSpline, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n parameters and points at equal arc-length spacing.

    For a closed curve the n points divide the whole loop into n equal arcs starting at the domain
    start (the start is not repeated); for an open curve both ends are included.

    Returns
    -------
    u : (n,) float
    points : (n, d) float
    """
    if n < 2:
        raise ValueError("n must be at least 2")
    table_u, table_s = arc_length_table(spline)
    total = table_s[-1]
    if is_closed(spline):
        s = np.arange(n) * (total / n)
    else:
        s = np.linspace(0.0, total, n)
    u = np.interp(s, table_s, table_u)
    # Two Newton steps on s(u) = target: the table is piecewise linear in between.
    d1 = spline.derivative(1)
    for _ in range(2):
        idx = np.clip(np.searchsorted(table_u, u, side="right") - 1, 0, len(table_u) - 2)
        base = table_u[idx]
        # length from the table node to u, by 4-point Gauss-Legendre
        x4, w4 = np.polynomial.legendre.leggauss(4)
        half = (u - base) / 2
        xs = (u + base)[:, None] / 2 + half[:, None] * x4[None, :]
        sp = np.linalg.norm(d1(xs.ravel()), axis=1).reshape(xs.shape)
        s_now = table_s[idx] + (sp * w4).sum(axis=1) * half
        speed = np.linalg.norm(d1(u), axis=1)
        u = u - (s_now - s) / speed
    return u, spline(u)
