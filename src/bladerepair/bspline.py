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

import math
import weakref
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline
from scipy.linalg import LinAlgError
from scipy.linalg.lapack import dgbsv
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
_GL4 = np.polynomial.legendre.leggauss(4)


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
    return _periodic_interpolant(u, pts, DEGREE)


def _periodic_knots(x: np.ndarray, k: int) -> np.ndarray:
    """The knots of scipy's ``make_interp_spline(x, y, k, bc_type="periodic")`` for odd k: the
    data sites, extended by k on each side with the spacings round the circle."""
    n = len(x)
    dx = np.diff(x)
    i = np.arange(k)
    # t[k - i - 1] = t[k - i] - dx[-(i % (n - 1)) - 1] and t[-k + i] = t[-k + i - 1] + dx[i % (n - 1)]
    # in turn: accumulate performs the same subtractions and additions in the same order
    left = np.subtract.accumulate(np.concatenate([x[:1], dx[-(i % (n - 1)) - 1]]))[1:]
    right = np.add.accumulate(np.concatenate([x[-1:], dx[i % (n - 1)]]))[1:]
    return np.concatenate([left[::-1], x, right])


def _periodic_interpolant(u: np.ndarray, pts: np.ndarray, k: int) -> BSpline:
    """``make_interp_spline(append(u, 1), vstack([pts, pts[:1]]), k, bc_type="periodic")`` --
    the same knots and coefficient layout, the same curve to round-off -- by a folded band solve.

    The m conditions p(u_i) = pts_i on the m independent coefficients d_j are a cyclic band
    (row i couples d_i .. d_(i+k-1), round the cycle). Shifting the unknowns by (k-1)/2 centres
    the band; ordering rows and unknowns round the cycle as 0, m-1, 1, m-2, ... makes it an
    ordinary band of half-width 2 (k+1)/2, solved by LAPACK gbsv in O(m k^2). scipy's periodic
    path (Woodbury on the cyclic band) takes 3.6x the time at m = 50 (671 against 185 µs);
    every section fit, loft fill and height prior calls this. The band storage is filled
    directly and gbsv called as ``solve_banded`` calls it, without its argument handling.
    """
    m = len(u)
    if k % 2 == 0 or m < 4 * k:
        return make_interp_spline(np.append(u, 1.0), np.vstack([pts, pts[:1]]), k=k,
                                  bc_type="periodic")
    t = _periodic_knots(np.append(u, 1.0), k)
    # the basis functions i .. i + k at u_i = t[k + i], the start of span k + i (only their
    # values: the curve's evaluation tables are built if and when it is evaluated)
    vals = _power_basis(t, k, np.arange(k, k + m), 1)[:, 0].T
    shift = (k - 1) // 2
    fold, band, entries, coef_index = _fold_cyclic(m, k - shift, shift, k)
    ab = np.zeros((3 * band + 1, m))
    ab[entries] = vals
    x, info = dgbsv(band, band, ab, pts[fold], overwrite_ab=True, overwrite_b=True)[2:]
    if info != 0:
        raise LinAlgError("singular matrix")
    return BSpline.construct_fast(t, x[coef_index], k, extrapolate="periodic")


_CYCLIC_CACHE: dict = {}


def _fold_cyclic(m: int, reach: int, shift: int, k: int):
    """(fold, band, entries, coef_index) for a cyclic band of entries (i, j) with |i - j| <=
    reach round the cycle of m: ``fold[p]`` is the cycle index at position p (0, m-1, 1, m-2,
    ...), the folded matrix has half-width ``band = 2 reach``, ``ab[entries] = vals`` stores
    the (m, k+1) basis values of ``_periodic_interpolant`` in gbsv's band storage ab (3 band + 1,
    m), and the solution x in folded order gives the padded coefficients ``x[coef_index]``
    (c_j = e_(j - shift mod m), e_i = x[pos[i]] with pos the inverse of fold, j = 0..m+k-1)."""
    key = (m, reach, shift, k)
    if key not in _CYCLIC_CACHE:
        if len(_CYCLIC_CACHE) >= 64:  # one entry per point count seen: keep it bounded
            _CYCLIC_CACHE.clear()
        fold = np.empty(m, dtype=np.int64)
        fold[0::2] = np.arange((m + 1) // 2)
        fold[1::2] = m - 1 - np.arange(m // 2)
        pos = np.empty(m, dtype=np.int64)
        pos[fold] = np.arange(m)
        band = 2 * reach
        # row i's values vals[i, r] sit in unknown column (i + r - shift) mod m; in the folded
        # order they are the entries (pos[i], q) of a band matrix, stored at
        # ab[band + pos[i] - q, q] below the band rows gbsv keeps for the LU's fill
        q = pos[np.mod(np.arange(m)[:, None] + np.arange(-shift, k + 1 - shift)[None, :], m)]
        _CYCLIC_CACHE[key] = (fold, band, (2 * band + pos[:, None] - q, q),
                              pos[np.mod(np.arange(m + k) - shift, m)])
    return _CYCLIC_CACHE[key]


def _clamped_pieces(spline: BSpline, knot_vectors) -> list[np.ndarray]:
    """Control points of a curve's pieces, one per clamped knot vector of ``knot_vectors`` (k + 1
    equal end knots, the interior ones knots of the curve, all inside its domain or, for a closed
    curve, running over its end): blossoming, d_i = the blossom of the piece's polynomial on a
    span within [knots[i], knots[i + k + 1]] at knots[i + 1 .. i + k].

    The blossom of sum_m a_m h^m at (h_1..h_k) is sum_m a_m e_m(h) / C(k, m), e_m the elementary
    symmetric polynomials; the curve's power form (``_power_form``) is in the normalised span
    variable, so h_l = (x_l - span start) / span width. The control points of all the pieces are
    computed side by side (a section's four parts in one pass).
    """
    kd, p = _power_form(spline)
    k = kd.k
    lengths = np.array([len(t) for t in knot_vectors])
    sizes = lengths - k - 1
    flat = np.concatenate(knot_vectors)
    # per control point i of a piece: its knot vector's start in flat and the piece's size
    first = np.repeat(np.cumsum(lengths) - lengths, sizes)
    n = np.repeat(sizes, sizes)
    i = np.arange(len(n)) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    j = first + np.minimum(np.maximum(i + (k + 1) // 2, k), n - 1)  # a non-empty span
    x0, w = flat[j], flat[j + 1] - flat[j]
    h = (flat[first + i + np.arange(1, k + 1)[:, None]] - x0) / w  # (k, n): knots[i + 1 .. i + k]
    e = np.zeros((k + 1, len(n)))
    e[0] = 1.0
    for col in range(k):
        e[1:] += h[col] * e[:-1]
    e /= _BINOMIAL[k, : k + 1, None]
    span = kd.locate(x0 + 0.5 * w)[0]  # the curve's span there (wrapped for a closed curve)
    return np.split(np.einsum("mn,nmd->nd", e, np.take(p, span, axis=0)), np.cumsum(sizes)[:-1])


#: _BINOMIAL[k, m] = C(k, m).
_BINOMIAL = np.array([[float(math.comb(n, m)) for m in range(16)] for n in range(16)])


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

    Notes
    -----
    Filled from the k + 1 nonzero functions per row (the cached power form, ``_local_basis``),
    not by evaluating a spline with identity coefficients: O(N k) instead of O(N n_c k).
    """
    uu = _wrap(spline, np.atleast_1d(np.asarray(u, dtype=np.float64)).reshape(-1))
    first, vals = _local_basis(spline, uu, nu)
    return _dense_basis(first, vals, n_control_points(spline), is_closed(spline))


def _dense_basis(first: np.ndarray, vals: np.ndarray, n_c: int, closed: bool) -> np.ndarray:
    """(N, n_c) basis matrix from the k + 1 local values per row (``_local_basis``)."""
    n, k1 = vals.shape
    cols = first[:, None] + np.arange(k1)[None, :]
    out = np.zeros((n, n_c))
    if closed:
        cols = np.mod(cols, n_c)
        if n_c < k1:  # a column repeats within a row: accumulate
            np.add.at(out, (np.repeat(np.arange(n), k1), cols.ravel()), vals.ravel())
            return out
    out[np.arange(n)[:, None], cols] = vals
    return out


def _project_family(curve: BSpline, q: np.ndarray, c: np.ndarray, initial, *,
                    per_span: int = 16, iterations: int = 12):
    """``project_points(with_control_points(curve, c), q, initial=initial)`` without building
    the curve: for loops over many control-point sets with one knot vector (the deformation's).
    The same operations (tables and samples from the knots' cached maps and the power form, the
    same seeds and iteration), so the same feet. Returns (u, foot, tangent, distance, basis
    (N, n_c)), the basis matrix of the feet (``basis_matrix(curve, u)``) from the iteration's
    last spans.
    """
    kd = _knots(curve)
    k = kd.k
    closed = kd.periodic
    c2 = np.concatenate([c, c[:k]]) if closed else np.asarray(c, dtype=np.float64)
    table = kd.derivative_table(c2, 4)
    dense, cap = _seed_grid(curve, per_span, None)
    samples = _grid_samples(kd, np.matmul(kd.coef_t, c2[kd.index]), per_span)  # as _power_form
    if len(q) * len(dense) <= _BRUTE_PAIRS:
        nearest = _nearest_brute(_brute_terms(samples), q)
    else:
        nearest = cKDTree(samples).query(q)[1]
    u0 = None if initial is None else np.asarray(initial, dtype=np.float64).reshape(-1)
    u, foot, tangent, dist, j, h = _closest(kd, table, q, dense[nearest], samples[nearest], cap,
                                            kd.a, kd.b, False, u0, iterations)
    n_c = len(c)
    if j is None:
        first, vals = _local_basis(curve, _wrap(curve, u))
    else:
        first, vals = j, np.matmul(kd.coef[j], _powers(h, 0, k)[:, :, None])[:, :, 0]
    return u, foot, tangent, dist, _dense_basis(first, vals, n_c, closed)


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
    tangent : (N, d) float or None
        The curve's first derivative p'(u) at the feet (not normalised), when computed.
    """

    u: np.ndarray
    foot: np.ndarray
    distance: np.ndarray
    tangent: np.ndarray | None = None


def _dense_parameters(spline: BSpline, per_span: int, window=None) -> np.ndarray:
    kd = _knots(spline)
    knots = kd.breaks
    if window is not None:
        lo, hi = window
        if kd.periodic:  # a window may run over the period end
            period = kd.b - kd.a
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


# --- fast evaluation: the piecewise power form ----------------------------------------------------
#
# scipy's BSpline.__call__ costs ~50-90 µs a call whatever the number of points (argument checks,
# copies), and ``derivative()`` ~100 µs; projection and the deformation call them hundreds of
# times per section. On each knot span a degree-k curve is a polynomial, so once per knot vector
# we take the power coefficients of the k + 1 nonzero basis functions on every span (the Cox-de
# Boor recursion on coefficients, ``_power_basis``), and once per curve their combination with the
# control points: evaluating (and differentiating) at N parameters is then one gather and one
# contraction with the powers of h (``_apply``).
# The variable is normalised to the span, h = (x - t_s) / (t_{s+1} - t_s) in [0, 1], which keeps the
# coefficients O(|c|); the result agrees with scipy's de Boor evaluation to ~1e-13 relative (tested).

_KNOTS_CACHE: dict = {}
#: Knot vectors kept (~0.1 MB each for a 60-span section: basis coefficients, derivative maps); a
#: repair uses one per section and per knot insertion, a batch blade after blade.
_KNOTS_CACHE_SIZE = 128


def _power_basis(t: np.ndarray, k: int, span: np.ndarray, powers: int | None = None) -> np.ndarray:
    """(k + 1, P, S): ``[r, p]`` the coefficient of h^p (p < P = ``powers``, default k + 1: all)
    in basis function ``span - k + r`` on the non-empty knot span [t_span, t_span+1), h = (x -
    t_span) / (t_span+1 - t_span); P = 1 gives the functions' values at t_span.

    The Cox-de Boor recursion (The NURBS Book, Algorithm A2.2) carried out on the functions'
    power coefficients, vectorised over the spans and the functions of one degree: from degree
    p - 1 to p each function N (of knots t_i .. t_i+p) splits as N / (t_i+p - t_i) times
    (h - tau_i) for itself and (tau_i+p - h) for its left neighbour, tau the knots in units of the
    span (the denominators are at least the span's width: no empty intervals). A coefficient
    depends on those of no higher power, so fewer powers are the same numbers for less work.
    """
    n_pow = k + 1 if powers is None else powers
    w = t[span + 1] - t[span]
    tau = (t[np.arange(-k, k + 2)[:, None] + span] - t[span]) / w  # (2k + 2, S): t[span - k ..]
    o = np.zeros((k + 1, n_pow, len(span)))
    o[0, 0] = 1.0
    for p in range(1, k + 1):
        # o[:p, :p] holds the degree p - 1 functions span - p + 1 + r, r = 0..p-1 (row p and
        # column p, which degree p adds, are still zero)
        c0, c1 = min(p, n_pow), min(p + 1, n_pow)
        right, left = tau[k + 1 : k + 1 + p, None], tau[k + 1 - p : k + 1, None]
        quot = o[:p, :c0] / (right - left)
        np.multiply(right, quot, out=o[:p, :c0])
        o[1 : p + 1, :c0] -= left * quot
        if c1 > 1:  # the products with h
            o[:p, 1:c1] -= quot[:, : c1 - 1]
            o[1 : p + 1, 1:c1] += quot[:, : c1 - 1]
    return o


class _Knots:
    """What evaluation needs of one knot vector (shared by every curve with those knots).

    Spans are numbered j = 0..S-1 for the knot intervals [t_{k+j}, t_{k+j+1}) of the domain (S =
    n - k, n the number of coefficients); ``coef[j, i, p]`` is the p-th Taylor coefficient, in
    the normalised span variable h, of basis function ``j + i`` (zero on empty spans).
    ``breaks`` are the distinct knots in the domain, the ends of its non-empty spans.
    """

    __slots__ = ("t", "k", "n", "periodic", "a", "b", "inner", "left", "scale", "breaks", "coef",
                 "coef_t", "index", "shift", "shift_factor", "scale_powers", "cache")

    def __init__(self, t: np.ndarray, k: int, periodic: bool):
        t = np.array(t, dtype=np.float64)
        t.flags.writeable = False
        n = len(t) - k - 1
        self.t, self.k, self.n, self.periodic = t, k, n, periodic
        self.a, self.b = float(t[k]), float(t[n])
        span = np.arange(k, n)
        width = t[span + 1] - t[span]
        live = width > 0
        self.inner = t[k + 1 : n]  # searchsorted(inner, x, "right") = j, clipped to the end spans
        self.left = t[span].copy()
        self.scale = np.where(live, 1.0 / np.where(live, width, 1.0), 0.0)
        self.breaks = np.append(self.left[live], self.b)
        coef = np.zeros((len(span), k + 1, k + 1))
        if live.any():
            coef[live] = _power_basis(t, k, span[live]).transpose(2, 0, 1)
        self.coef = coef
        self.coef_t = np.ascontiguousarray(coef.transpose(0, 2, 1))  # [j, p, i]
        self.index = span[:, None] - k + np.arange(k + 1)[None, :]  # (S, k+1) padded coefficients
        # derivative-table layout (see _table): entry [nu, p] takes power coefficient p + nu
        rows = k + 1
        pn = np.arange(rows)[:, None] + np.arange(k + 1)[None, :]
        self.shift = np.minimum(pn, k)
        self.shift_factor = np.where(pn <= k, _FALLING[np.arange(rows)[:, None], np.minimum(pn, 15)],
                                     0.0)  # (nu, p): (p + nu)! / p!
        self.scale_powers = self.scale[:, None] ** np.arange(rows)[None, :]  # (S, nu)
        self.cache = {}

    def derivative_map(self, rows: int) -> np.ndarray:
        """(S, rows (k+1), k+1): maps a span's control points to its derivative table (``_table``):
        entry [j, nu * (k+1) + p, i] = coef[j, i, p + nu] (p + nu)! / p! scale_j^nu."""
        key = ("derivative map", rows)
        if key not in self.cache:
            k = self.k
            fac = self.shift_factor[None, :rows, :] * self.scale_powers[:, :rows, None]  # (S,nu,p)
            m = self.coef_t.take(self.shift[:rows], axis=1)  # (S, nu, p, i), contiguous
            m *= fac[..., None]
            self.cache[key] = m.reshape(len(self.scale), rows * (k + 1), k + 1)
        return self.cache[key]

    def derivative_table(self, c: np.ndarray, rows: int) -> np.ndarray:
        """(S, rows d, k+1): the derivative table (``_table``) of the padded coefficients c (n, d)."""
        s_count, k1, d = len(self.scale), self.k + 1, c.shape[1]
        q = np.matmul(self.derivative_map(rows), c[self.index]).reshape(s_count, rows, k1, d)
        return np.ascontiguousarray(q.swapaxes(2, 3)).reshape(s_count, rows * d, k1)

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(j, h): span number and normalised position of parameters x (wrapped when periodic;
        an open curve is extrapolated by its end spans, as scipy does)."""
        if self.periodic:
            x = np.mod(x, self.b) if self.a == 0.0 else self.a + np.mod(x - self.a, self.b - self.a)
        j = self.inner.searchsorted(x, side="right")
        return j, (x - self.left[j]) * self.scale[j]


#: _EXPONENTS[nu, p] = max(p - nu, 0) and _FALLING[nu, p] = p! / (p - nu)! (0 for p < nu): the
#: nu-th derivative of h^p is _FALLING[nu, p] h^_EXPONENTS[nu, p].
_EXPONENTS = np.maximum(np.arange(16)[None, :] - np.arange(16)[:, None], 0).astype(np.float64)
_FALLING = np.array([[float(np.prod(np.arange(p - nu + 1, p + 1))) if p >= nu else 0.0
                      for p in range(16)] for nu in range(16)])


def _evict_oldest(cache: dict) -> None:
    """Drop a cache's oldest entry (tolerating another thread changing it meanwhile)."""
    try:
        cache.pop(next(iter(cache)), None)
    except (StopIteration, RuntimeError):
        pass


def _knots(spline: BSpline) -> _Knots:
    entry = _cached(spline)
    kd = entry.get("knots")
    if kd is None:
        t = spline.t
        key = (t.tobytes(), spline.k, is_closed(spline))
        kd = _KNOTS_CACHE.get(key)
        if kd is None:
            if len(_KNOTS_CACHE) >= _KNOTS_CACHE_SIZE:
                _evict_oldest(_KNOTS_CACHE)
            kd = _KNOTS_CACHE[key] = _Knots(t, spline.k, is_closed(spline))
        entry["knots"] = kd
    return kd


def _power_form(spline: BSpline) -> tuple[_Knots, np.ndarray]:
    """(knot data, P): P[j, p] (S, k+1, d) the p-th power coefficient (in h) of the curve on span j."""
    entry = _cached(spline)
    pf = entry.get("power")
    if pf is None:
        kd = _knots(spline)
        c = np.asarray(spline.c, dtype=np.float64)
        c2 = c.reshape(c.shape[0], -1)
        pf = entry["power"] = (kd, np.matmul(kd.coef_t, c2[kd.index]))  # (S, k+1, d)
    return pf


def _table(spline: BSpline, rows: int) -> tuple[_Knots, np.ndarray]:
    """(knot data, Q) with Q[j, nu * d + e, p] (S, R * d, k+1), R >= rows, the coefficient of
    h^p in coordinate e of the curve's nu-th derivative on span j (the chain rule's span scale
    folded in): derivatives 0..rows-1 at h are ``Q[j][:rows * d] @ h^(0..k)``, one gather and
    one product for all of them (``_apply``). One table per curve (R = max(4, rows): what
    projection needs), cached."""
    entry = _cached(spline)
    tab = entry.get("table")
    if tab is None or tab[2] < rows:
        kd = _knots(spline)
        big = min(max(4, rows), kd.k + 1)
        c = np.asarray(spline.c, dtype=np.float64)
        # Q[j, nu, p] = P[j, p + nu] (p + nu)! / p! scale_j^nu (zero for p + nu > k), with P the
        # power form: linear in the span's k + 1 control points through a matrix of the knots
        tab = entry["table"] = (kd, kd.derivative_table(c.reshape(c.shape[0], -1), big), big)
    return tab[0], tab[1]


def _apply(table: np.ndarray, j: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(N, C): the table rows (S, C, p+1) of spans j as polynomials of degree p, evaluated at h.

    ``take`` gathers ~6x faster than fancy indexing (and ~5x faster again for a few points
    from a contiguous table), and the contraction over the contiguous last axis ~2x faster than
    a stack of (1, p+1) @ (p+1, C) products."""
    return np.einsum("ncp,np->nc", table.take(j, axis=0), _power_rows(h, table.shape[2] - 1))


def _power_rows(h: np.ndarray, k: int) -> np.ndarray:
    """(N, k+1): h^0..h^k by repeated products (``h ** arange`` costs ~5x more)."""
    hp = np.empty((k + 1, h.shape[0]))
    hp[0] = 1.0
    if k:
        hp[1] = h
    for p in range(2, k + 1):
        np.multiply(hp[p - 1], h, out=hp[p])
    return hp.T


def _derivatives_at(spline: BSpline, x: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """(N, hi - lo, d): the curve's derivatives lo..hi-1 (0: the curve) at parameters x (1D)."""
    k = spline.k
    if hi > k + 1:  # derivatives beyond the degree vanish
        c = spline.c
        out = np.zeros((len(x), hi - lo, c.shape[1] if c.ndim > 1 else 1))
        if lo <= k:
            out[:, : k + 1 - lo] = _derivatives_at(spline, x, lo, k + 1)
        return out
    # the table's rows lo..hi-1, contiguous (a faster gather), cached per curve; the nu-th
    # derivative has degree k - nu, so the powers above k - lo carry zeros
    entry = _cached(spline)
    key = ("table rows", lo, hi)
    sub = entry.get(key)
    if sub is None:
        kd, q = _table(spline, hi)
        c = spline.c
        d = c.shape[1] if c.ndim > 1 else 1
        sub = entry[key] = kd, np.ascontiguousarray(q[:, lo * d : hi * d, : k + 1 - lo])
    kd, q = sub
    j, h = kd.locate(x)
    return _apply(q, j, h).reshape(len(x), hi - lo, q.shape[1] // (hi - lo))


def _evaluate(spline: BSpline, x, nus=(0,)) -> np.ndarray:
    """(len(nus), N, d): values (nu = 0) or nu-th derivatives of a curve at parameters x.

    The same as ``spline(x, nu)`` for each nu (extrapolate True or periodic) to ~1e-13 relative,
    by the cached power form (``_table``): a handful of array operations for all the derivatives
    together, where each scipy call costs more than that and ``spline.derivative()`` builds a
    new spline.
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    nus = tuple(nus)
    if nus == (0,):  # values only: scipy's compiled evaluation is the faster
        return np.asarray(spline(x)).reshape(1, len(x), -1)
    lo, hi = min(nus), max(nus) + 1
    out = _derivatives_at(spline, x, lo, hi).transpose(1, 0, 2)
    if nus == tuple(range(lo, hi)):
        return out
    return out[[nu - lo for nu in nus]]


class _CurveStack:
    """Closed curves of one degree (sections, one each), evaluated together.

    The power form of every knot span of all the curves at once (``_power_basis`` on their knot
    vectors end to end, one call), then for any parameters one span search per curve, one
    gather and Horner's rule: each curve's values and derivatives as ``_evaluate`` gives them,
    to ~1e-13 relative, without a call per curve and derivative (~15 µs each for ``_evaluate``,
    more for scipy's; the outlier check evaluates ~6400 points of each section, the features'
    Newton iterations a few at a time, many times over).

    Parameters
    ----------
    curves : sequence of BSpline
        Closed (periodic layout) curves of one degree and dimension.
    """

    def __init__(self, curves):
        k = curves[0].k
        n_spans = np.array([len(c.c) - k for c in curves])      # the spans of the base interval
        local = np.arange(n_spans.sum()) - np.repeat(np.cumsum(n_spans) - n_spans, n_spans)
        t = np.concatenate([c.t for c in curves])
        span = np.repeat(np.cumsum([0] + [len(c.t) for c in curves[:-1]]) + k, n_spans) + local
        first = np.repeat(np.cumsum([0] + [len(c.c) for c in curves[:-1]]), n_spans) + local
        c = np.concatenate([np.asarray(cv.c, dtype=np.float64).reshape(len(cv.c), -1)
                            for cv in curves])
        width = t[span + 1] - t[span]
        live = width > 0                        # an empty span is never located (below)
        basis = np.zeros((k + 1, k + 1, len(span)))
        basis[..., live] = _power_basis(t, k, span[live])
        power = np.einsum("rps,srd->pds", basis, c[first[:, None] + np.arange(k + 1)])
        self.k, self.dim = k, c.shape[1]
        self.power = power.reshape(-1, len(span))               # (power and coordinate, spans)
        self.left = t[span]
        self.scale = np.where(live, 1.0 / np.where(live, width, 1.0), 0.0)
        self.first = np.cumsum(n_spans) - n_spans
        # searchsorted(inner, x, "right") is the span of x, past any repeated knot
        self.inner = [cv.t[k + 1:len(cv.c)] for cv in curves]
        self.a = np.array([cv.t[k] for cv in curves])
        self.period = np.array([cv.t[len(cv.c)] - cv.t[k] for cv in curves])

    def __call__(self, x: np.ndarray, which: np.ndarray | None = None, nus=(0,)) -> np.ndarray:
        """(len(nus), *x.shape, d): the nu-th derivatives (0: values) of the curves at x.

        ``which`` None: x is (S, N), a row of parameters for each curve; else x and ``which``
        are (N,), curve ``which[i]`` at ``x[i]``. Parameters are wrapped to the period.
        """
        x = np.asarray(x, dtype=np.float64)
        if which is None:
            rows = np.arange(x.shape[0])
            a, period = self.a[:, None], self.period[:, None]
        else:
            which = np.asarray(which, dtype=np.int64)
            a, period = self.a[which], self.period[which]
        inside = (x >= a) & (x < a + period)
        if not inside.all():  # (np.mod costs 3x the rest of a values-only evaluation)
            x = np.where(inside, x, a + np.mod(x - a, period))
        if which is None:
            j = np.stack([self.inner[s].searchsorted(row, side="right") + self.first[s]
                          for s, row in zip(rows, x, strict=True)]).ravel()
        else:
            j = np.empty(len(x), dtype=np.int64)
            order = np.argsort(which, kind="stable")
            bounds = np.searchsorted(which[order], np.arange(len(self.inner) + 1))
            for s in np.flatnonzero(np.diff(bounds)):
                sel = order[bounds[s]:bounds[s + 1]]
                j[sel] = self.inner[s].searchsorted(x[sel], side="right") + self.first[s]
        scale = self.scale.take(j)
        h = (x.ravel() - self.left.take(j)) * scale
        k = self.k
        coef = self.power.take(j, axis=1).reshape(k + 1, self.dim, len(j))
        out = np.empty((len(nus), len(j), self.dim))
        for row, nu in enumerate(nus):
            if nu > k:
                out[row] = 0.0
                continue
            if nu == 0:                             # Horner
                value = coef[k]
                for p in range(k - 1, -1, -1):
                    value = value * h + coef[p]
                out[row] = value.T
                continue
            falling = _FALLING[nu]
            value = coef[k] * falling[k]
            for p in range(k - 1, nu - 1, -1):      # Horner on the nu-th derivative's powers
                value = value * h + coef[p] * falling[p]
            out[row] = (value * scale**nu).T
        return out.reshape(len(nus), *x.shape, self.dim)


def _powers(h: np.ndarray, nu: int, k: int) -> np.ndarray:
    """(N, k+1): d^nu/dh^nu of h^p, p = 0..k."""
    out = np.zeros((h.shape[0], k + 1))
    if nu <= k:
        out[:, nu:] = _power_rows(h, k - nu) * _FALLING[nu, nu : k + 1]
    return out


def _local_basis(spline: BSpline, x, nu: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(first, values): the k + 1 nonzero basis functions (or their nu-th derivatives) at each x
    are those of the padded coefficients ``first + 0..k``; values (N, k+1)."""
    kd = _knots(spline)
    j, h = kd.locate(np.asarray(x, dtype=np.float64).reshape(-1))
    vals = np.matmul(kd.coef[j], _powers(h, nu, kd.k)[:, :, None])[:, :, 0]
    if nu:
        vals *= (kd.scale[j] ** nu)[:, None]
    return j, vals


def _seed_grid(spline: BSpline, per_span: int, window) -> tuple:
    """(dense parameters, their largest spacing): they depend on the knots alone, so they are
    cached with them."""
    kd = _knots(spline)
    key = ("grid", per_span, window)
    if key not in kd.cache:
        dense = _dense_parameters(spline, per_span, window)
        dense.flags.writeable = False
        kd.cache[key] = (dense, float(np.max(np.diff(dense))))
    return kd.cache[key]


def _grid_samples(kd: _Knots, p: np.ndarray, per_span: int) -> np.ndarray:
    """(M, d): a curve at the unwindowed dense parameters (``_dense_parameters``), from its power
    form p (S, k+1, d) (``_power_form``).

    Those parameters divide every non-empty span alike, at h = 0, 1/per_span, ...: the samples
    are one product of the spans' coefficients with the powers of those h (no span search, no
    basis matrix), and the last is the end of the last span (h = 1).
    """
    live = p[kd.scale > 0]  # (L, k+1, d), the spans between the distinct knots, in order
    hp = _power_rows(np.arange(per_span) / per_span, kd.k)  # (per_span, k+1)
    d = p.shape[2]
    inner = np.tensordot(hp, live, axes=(1, 1)).swapaxes(0, 1).reshape(-1, d)
    return np.concatenate([inner, live[-1].sum(axis=0)[None]])


@dataclass(slots=True)
class _Seeds:
    """A curve's projection seeds (``_seeds``): the dense parameters, the samples there, their
    largest spacing; the samples' KD-tree and brute-force terms once needed, and how many
    projections used them."""

    dense: np.ndarray
    samples: np.ndarray
    cap: float
    tree: cKDTree | None = None
    terms: tuple | None = None
    count: int = 0


def _seeds(spline: BSpline, per_span: int, window) -> _Seeds:
    """The seeds of ``project_points``, cached per curve."""
    entry = _cached(spline)
    key = ("seeds", per_span, window)
    seeds = entry.get(key)
    if seeds is None:
        dense, cap = _seed_grid(spline, per_span, window)
        if window is None:
            kd, p = _power_form(spline)
            samples = _grid_samples(kd, p, per_span)
        else:  # rarer (a part of a section): scipy's compiled evaluation
            samples = _evaluate(spline, _wrap(spline, dense))[0]
        seeds = entry[key] = _Seeds(dense, samples, cap)
    return seeds


def _nearest_seed(spline: BSpline, q: np.ndarray, per_span: int, window) -> tuple:
    """(dense, samples, index of each point's nearest sample, largest spacing).

    The points are compared with every sample directly (``_nearest_brute``) while the curve has
    no KD-tree and the query is small, or it is the curve's first projection (typically the
    only one, for curves made and dropped in a loop) and not huge. Direct comparison costs
    ~1 µs a point for 900 samples, a tree query ~20 µs plus 0.5 µs a point and building the tree
    ~120 µs, so the tree is built only for a repeated projection of many points. Both give the
    nearest sample (ties aside).
    """
    seeds = _seeds(spline, per_span, window)
    count, seeds.count = seeds.count, seeds.count + 1
    if seeds.tree is None and (len(q) <= _BRUTE_QUERY
                               or count == 0 and len(q) * len(seeds.dense) <= _BRUTE_PAIRS):
        if seeds.terms is None:
            seeds.terms = _brute_terms(seeds.samples)
        nearest = _nearest_brute(seeds.terms, q)
    else:
        if seeds.tree is None:
            seeds.tree = cKDTree(seeds.samples)
        nearest = seeds.tree.query(q)[1]
    return seeds.dense, seeds.samples, nearest, seeds.cap


def _brute_terms(samples: np.ndarray) -> tuple:
    """(mean, -2 s^T, |s|^2, blocks) of the samples s about their mean: the squared distance of
    q to s is |s|^2 - 2 (q - mean).s + const, and about the mean the expansion loses no digits
    to the coordinates' offset. For more than ``_BLOCKED_SAMPLES`` samples, blocks = (indices
    (G, _BLOCK) of runs of consecutive samples, the last padded with the last sample; their
    middle samples (d, G); the largest distance of a block's samples from its middle one (G,);
    the samples' extent max |s|), else None."""
    # in the (d, M) layout: operations along the samples, ~4x faster than across 2 or 3 columns
    st = np.array(samples.T, order="C")
    m = st.shape[1]
    mid = st.sum(axis=1) / m  # the mean, without np.mean's overhead
    st -= mid[:, None]
    ss = np.einsum("ij,ij->j", st, st)
    blocks = None
    if m > _BLOCKED_SAMPLES:
        idx = np.minimum(np.arange(0, m, _BLOCK)[:, None] + np.arange(_BLOCK), m - 1)
        centre = st.take(idx[:, _BLOCK // 2], axis=1)
        rel = st.take(idx, axis=1) - centre[:, :, None]
        radius = np.sqrt(np.einsum("dgb,dgb->gb", rel, rel).max(axis=1))
        blocks = idx, centre, radius, float(np.sqrt(ss.max()))
    return mid, -2.0 * st, ss, blocks


def _nearest_brute(terms: tuple, q: np.ndarray) -> np.ndarray:
    """Index of each point's nearest sample, from the samples' ``_brute_terms``.

    With blocks, only the blocks that can hold it are compared: a block's samples are at least
    |q - centre| - radius from q, and some block's within |q - centre| + radius. The margin of
    1e-6 of the samples' extent (and of the bound) exceeds the round-off of these distances
    and that of the expanded squared distances (~1e-15 extent^2, under the 1e-12 extent^2 by
    which a sample farther by the margin loses), so the nearest is that of all the samples
    (ties aside): at 47 points and 9601 samples ~1/3 of the time, and no 3.6 MB distance matrix.
    """
    mid, m2, ss, blocks = terms
    qm = q - mid
    if blocks is None:
        d2 = qm @ m2
        d2 += ss
        return np.argmin(d2, axis=1)
    idx, centre, radius, extent = blocks
    dc = np.zeros((len(q), centre.shape[1]))
    for e in range(q.shape[1]):  # per coordinate: contiguous (N, G) operations
        diff = qm[:, e, None] - centre[e]
        diff *= diff
        dc += diff
    np.sqrt(dc, out=dc)
    bound = (dc + radius).min(axis=1)
    pt, blk = np.nonzero(dc - radius <= (bound + 1e-6 * (extent + bound))[:, None])
    cand = idx.take(blk, axis=0)  # (P, _BLOCK) sample indices of the (point, block) pairs
    d2 = ss.take(cand)
    for e in range(q.shape[1]):
        d2 += qm[pt, e, None] * m2[e].take(cand)
    rows = np.arange(len(pt))
    a = d2.argmin(axis=1)
    dist, best = d2[rows, a], cand[rows, a]
    # each point's nearest over its pairs (pt ascending, every point has one): the smallest
    # distance, then the first sample, as argmin over all samples would choose
    order = np.lexsort((best, dist, pt))
    return best[order[np.searchsorted(pt, np.arange(len(q)))]]


#: Most (point, sample) pairs for which the first projection onto a curve compares them all
#: instead of building the curve's KD-tree, and most points that are always compared directly.
_BRUTE_PAIRS = 200_000
_BRUTE_QUERY = 64
#: Samples above which direct comparison goes by blocks of consecutive samples (``_brute_terms``).
_BLOCKED_SAMPLES = 4096
_BLOCK = 64


def project_points(
    spline: BSpline, points, *, window=None, per_span: int = 16, iterations: int = 12,
    initial=None,
) -> Projection:
    """Closest points on a curve, vectorised: the nearest of dense seeds, then a safeguarded
    Newton-type iteration (Halley's: cubic convergence, 2-3 steps to 1e-13 of the domain).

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
        Iteration steps at most; a step is clipped to one seed spacing so a bad seed cannot jump
        away.
    initial : (N,) float, optional
        Start parameters, e.g. the feet of the same points on a slightly different curve or of
        slightly moved points (the loops of registration and deformation). The seeds are found as
        without it; where a start lies within one seed spacing of its point's nearest seed (the
        same basin), the iteration starts there instead: 1-2 steps instead of 2-3. Ignored with
        ``window``.

    Returns
    -------
    Projection
        With ``tangent``, the curve's first derivative at the feet. The arrays are read-only:
        the last few projections onto a curve are remembered (``_MEMO_SIZE``) and returned
        again for the same points.
    """
    q = np.asarray(points, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != spline.c.shape[1]:
        raise ValueError(f"points must have shape (N, {spline.c.shape[1]}), got {q.shape}")
    win = None if window is None else (float(window[0]), float(window[1]))
    # The same points are often projected onto the same curve twice (a deformation's residual,
    # then the section's parameters; the driver's checks): the last few answers are kept.
    memo = _cached(spline).setdefault("projections", {}) if len(q) <= _MEMO_POINTS else None
    key = None
    if memo is not None:
        key = (q.tobytes(), q.shape, win, per_span, iterations)
        hit = memo.get(key)
        if hit is not None:
            return hit
    out = _project(spline, q, win, per_span, iterations, initial)
    for a in (out.u, out.foot, out.distance, out.tangent):
        a.flags.writeable = False
    if memo is not None:
        if len(memo) >= _MEMO_SIZE:
            _evict_oldest(memo)
        memo[key] = out
    return out


#: Projections remembered per curve (``project_points``), and the largest point set remembered.
_MEMO_SIZE = 8
_MEMO_POINTS = 4096


def _project(spline: BSpline, q: np.ndarray, win, per_span: int, iterations: int,
             initial) -> Projection:
    kd, table = _table(spline, 4)
    lo, hi = (win if win is not None else (kd.a, kd.b))
    warm = initial is not None and win is None
    u0 = None
    if warm:
        u0 = np.asarray(initial, dtype=np.float64).reshape(-1)
        if u0.shape != (len(q),):
            raise ValueError(f"initial must have shape ({len(q)},), got {u0.shape}")
    dense, samples, nearest, step_cap = _nearest_seed(spline, q, per_span, win)
    u, foot, tangent, dist = _closest(kd, table, q, dense[nearest], samples[nearest], step_cap,
                                      lo, hi, win is not None, u0, iterations)[:4]
    return Projection(u=u, foot=foot, distance=dist, tangent=tangent)


def _closest(kd: _Knots, table: np.ndarray, q: np.ndarray, seed_u: np.ndarray,
             seed_foot: np.ndarray, step_cap: float, lo: float, hi: float, windowed: bool,
             u0, iterations: int):
    """The iteration of ``project_points`` from given seeds: (u, foot, tangent, distance, span,
    h), span and h those of u for the curve's spans (None where the seed was kept)."""
    closed = kd.periodic
    u = seed_u
    if u0 is not None:
        # Start from the given parameters where they lie in the nearest seed's cell: the same
        # basin, so the same root as from the seed, in fewer steps.
        off = u0 - u
        if closed:
            period = hi - lo
            off -= period * np.round(off / period)
        u = np.where(np.abs(off) <= step_cap, u + off, u)
    clip = windowed or not closed
    tol = 1e-13 * (hi - lo)
    n, k, d = len(q), kd.k, q.shape[1]
    converged = False
    for _ in range(iterations):
        # Halley's iteration on f(u) = (p - q) . p' (cubic convergence: 2-3 steps from a seed
        # where Newton takes 4-5), the same safeguards as Newton: a step never longer than one
        # seed spacing, and Newton's step where Halley's would not go the same way.
        j, h = kd.locate(u)
        v = _apply(table, j, h).reshape(n, -1, d)  # p and 3 derivatives
        r = v[:, 0] - q
        rv = np.einsum("nd,nmd->mn", r, v[:, 1:4])  # r with the 1st, 2nd, 3rd derivative
        pv = np.einsum("nd,nmd->mn", v[:, 1], v[:, 1:3])  # the 1st with the 1st and 2nd
        f = rv[0]
        df = pv[0] + rv[1]
        d2f = 3.0 * pv[1] + rv[2]
        den = 2.0 * df * df - f * d2f
        if df.min() > 0 and den.min() > 0:
            step = -2.0 * f * df / den  # then of Newton's sign, -f / df
        else:
            ok = df > 0
            newton = np.where(ok, -f / np.where(ok, df, 1.0), -np.sign(f) * step_cap)
            step = np.where(ok & (den > 0), -2.0 * f * df / np.where(den > 0, den, 1.0), newton)
            step = np.where(step * newton > 0, step, newton)
        step.clip(-step_cap, step_cap, out=step)
        if np.abs(step).max() < tol:
            # converged: the step would move u by < 1e-13 of the domain, p(u) and p'(u) are at
            # hand (the result differs from taking the step by ~1e-11 mm)
            converged = True
            break
        u = u + step
        if clip:
            u.clip(lo, hi, out=u)
    if not converged:
        j, h = kd.locate(u)
        v = _apply(table[:, : 2 * d], j, h).reshape(n, 2, d)
        r = v[:, 0] - q
    foot, tangent = v[:, 0], v[:, 1]
    dist = np.sqrt(np.einsum("ij,ij->i", r, r))
    # Newton never returns something worse than its seed.
    rel = seed_foot - q
    seed_dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    worse = seed_dist < dist
    if worse.any():
        u = np.where(worse, seed_u, u)
        foot = np.where(worse[:, None], seed_foot, foot)
        dist = np.where(worse, seed_dist, dist)
        jj, hh = kd.locate(u)
        tangent = _apply(table[:, d : 2 * d, :k], jj, hh)
        j, h = None, None
    if closed:  # feet in the domain (a window may run over the period end)
        u = kd.a + np.mod(u - kd.a, kd.b - kd.a)
    return u, foot, tangent, dist, j, h


def _span_speeds(spline: BSpline, h: np.ndarray) -> np.ndarray:
    """(L, G): the speed |p'| at the normalised positions h (G,) of each of the curve's L
    non-empty knot spans, in order (the spans between its distinct knots in the domain).

    The same positions in every span: one product of the derivative table with the powers of h,
    no span search."""
    kd, q = _table(spline, 2)
    d = spline.c.shape[1] if spline.c.ndim > 1 else 1
    v = np.matmul(q[kd.scale > 0, d : 2 * d, : kd.k], _power_rows(h, kd.k - 1).T)  # (L, d, G)
    return np.sqrt(np.einsum("ldg,ldg->lg", v, v))


def _span_lengths(spline: BSpline) -> tuple[np.ndarray, np.ndarray]:
    """Distinct knots in the domain and the arc length of each span between them."""
    knots = _knots(spline).breaks
    speed = _span_speeds(spline, (1.0 + _GL_X) / 2)
    return knots, (speed * _GL_W[None, :]).sum(axis=1) * (np.diff(knots) / 2)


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
    speed = np.linalg.norm(_evaluate(spline, x.ravel(), (1,))[0], axis=1).reshape(x.shape)
    return float(((speed * _GL_W[None, :]).sum(axis=1) * half).sum())


def arc_length_table(spline: BSpline, per_span: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Parameters and cumulative arc length at ``per_span`` points a span (for inversion)."""
    # Sub-span lengths by Gauss-Legendre on each sub-interval: the nodes lie at the same
    # normalised positions in every span.
    u = _dense_parameters(spline, per_span)
    h = ((np.arange(per_span)[:, None] + (1.0 + _GL_X[None, :]) / 2) / per_span).ravel()
    speed = _span_speeds(spline, h).reshape(-1, len(_GL_X))  # (sub-intervals, nodes)
    seg = (speed * _GL_W[None, :]).sum(axis=1) * (np.diff(u) / 2)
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
    x4, w4 = _GL4
    for _ in range(2):
        idx = np.clip(np.searchsorted(table_u, u, side="right") - 1, 0, len(table_u) - 2)
        base = table_u[idx]
        # length from the table node to u, by 4-point Gauss-Legendre
        half = (u - base) / 2
        xs = (u + base)[:, None] / 2 + half[:, None] * x4[None, :]
        # the speeds at the quadrature nodes and at u in one evaluation
        d1 = _evaluate(spline, np.concatenate([xs.ravel(), u]), (1,))[0]
        speed = np.sqrt(np.einsum("ij,ij->i", d1, d1))
        s_now = table_s[idx] + (speed[: xs.size].reshape(xs.shape) * w4).sum(axis=1) * half
        u = u - (s_now - s) / speed[xs.size :]
    return u, _evaluate(spline, u)[0]
