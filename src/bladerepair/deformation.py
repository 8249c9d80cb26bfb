"""Deformation of the registered reference curve through the measured points (paper section 6).

The registered reference curve ``p(u) = sum_j N_j,k(u) d_j`` is made to pass through every sound
measured point q_i of the defective section by moving its control points only; the knots (and so
the parameterisation the lofting relies on) are kept. Each point is met at a parameter u_i of the
reference (:func:`foot_parameters`), which gives one vector constraint

    sum_j N_j,k(u_i) Delta d_j = V_i = q_i - p(u_i),        i.e.   B Delta c = V,

with ``B = basis_matrix(curve, u)`` (N, n_c) and Delta c the (n_c, 2) displacements of the closed
curve's independent control points. The constraints hold the curve only where there are points;
what fills the defect gap is the reference shape *plus whatever the displacement field does
there*, and that is what the three modes differ in:

``DeformMode.PAPER``
    The paper's iterative distribution: for one point at a time, the k + 1 control points that
    influence u_i move by ``gamma_j alpha V_e`` with ``alpha = |V| / sum_j gamma_j N_j,k(u_i)``, so that
    the point lands exactly; sweeps over all points repeat until every residual is below tolerance.
    The paper's formula for gamma_j was lost; it "falls with the distance between u_i and the node
    t_j" (the Greville abscissa). :class:`Gamma` offers that family: ``basis`` (gamma_j = N_j,k(u_i)),
    ``hat`` (linear in the distance) and ``gaussian``. With ``gamma = basis`` one update is exactly
    the least-norm move satisfying that one constraint, ``Delta d = N V / |N|^2`` -- an orthogonal
    projection onto the constraint's solution set -- so the sweeps are Kaczmarz's method, which from
    Delta c = 0 converges to the least-norm solution of the whole system (tested). The other laws are
    oblique projections whose weights change from row to row; nothing guarantees their convergence
    and on the presets they diverge within 30-45 sweeps (bench). Kaczmarz converges linearly at a
    rate set by ``sigma_min(B)^2 / |B|_F^2``; a measured section has about as many points as the
    reference has control points, so B is nearly square and the rate slow: after the paper's 3
    sweeps the residual is 7-88 µm (median 18), and 0.1 µm takes 80-200 sweeps (bench; 7 of 18
    cases need more than the default limit of 200).
``DeformMode.LEAST_NORM``
    That limit in one solve: ``min |Delta c|^2 s.t. B Delta c = V``. The displacement is a sum of the
    constraint rows, so it dies out within k + 1 control points of the last point: in the middle of
    a wide gap the curve reverts to the (registered) reference.
``DeformMode.SMOOTH`` (default)
    ``min E(Delta p)`` with E the bending energy of the *displacement*,
    ``integral |d^2 Delta p / dt^2|^2 dt`` in the knot-index parameter t (each knot span has unit
    length; :func:`energy_matrix`), subject to every point lying *on* the curve -- not at a
    prescribed u_i: only the normal offset of a point is a constraint, where along the curve it
    is met is free (:func:`_refine_normal`). The displacement is interpolated smoothly across
    the gap instead of decaying. Why the displacement: minimising the energy of p + Delta p
    itself would flatten the reference's own camber and edges, which is what we inherit from the
    neighbour. Why the knot index and not u: the centripetal parameter gives an edge arc's spans
    a hundredth of a side's, an energy in u weights them by h^-3, and the minimiser then follows
    the edges (measured: the compressor's gap fill moves by 0.3 mm when the leading-edge points
    shift by 0.03 mm; knot index: 5 µm). Arc length (knot-free, so indifferent to the knots
    :func:`insert_knots` adds) was measured as accurate on the sides but collapsed one chain step
    of 18 (48 points in one span); a frame energy (normal and tangential components smoothed
    separately) leaves the constant slide free and blew up. Order 3 (``energy_order=3``) is worse.

Why normal constraints only (the failure of the first smooth mode, and its fix)
    The first smooth mode solved ``min E s.t. B Delta c = V`` with V = q - p(u_i) at the feet of
    the non-rigid pre-fit (below). In the realistic pipeline (a reference fitted from noisy
    points, the density plan's 1-2 point changes, chains) it put 200-300 µm bulges into the gap
    of the turbine's suction side and 8 mm one chain further: (1) the pre-fit's point-to-line data
    term lets the curve slide along itself, and with nothing in the gap the two sides slide
    independently -- the tangential parts of V jumped from +11 to -185 µm across the gap; the
    bending energy interpolates the *vector* field, and a tangential jump carried across a curved
    gap becomes a normal bulge (tangential offset x turning angle); (2) about one measured point
    per knot span made B nearly square (condition number 5e9), so every such inconsistency was
    met by large, oscillating control-point moves. Sliding along the curve is only a
    reparameterisation, so it must not be a constraint: with n_i the normal at the foot the
    constraints are the N scalar ``n_i . (p(u_i) - q_i) = 0`` for 2 n_c unknowns (far from square),
    re-projected to closest points until the points lie on the curve (Gauss-Newton on the
    point-to-curve distances; a soft tangential term damps the sliding from step to step and
    vanishes at the fixed point). Measured on the same cases the pre-fit itself was within 3 µm in
    the gap; the vector solve after it, 293 µm; the normal-constraint refinement, 3 µm. It also
    meets sections measured somewhat more densely than the reference (up to about two points a
    span), which the vector form cannot (one a span); where points crowd more, the repair driver
    inserts knots first (:func:`crowded_knots`, :func:`insert_knots`).

``DeformMode.PAPER`` and ``DeformMode.LEAST_NORM`` keep the vector constraints B Delta c = V at
fixed feet: they are the paper's sweeps and their Kaczmarz limit, kept for comparison. A
decomposed least-norm (normal constraints, identity weight) was measured: from the non-rigid start
it stays at the start's gap fill (so it is no longer "least norm") and missed the tolerance once.

Where each point is met matters as much as the mode: the paper's closest point on the registered
reference fails wherever an edge has moved by about its radius between the sections (the feet of
an edge arc collapse onto the side beside it); the default (``Correspondence.NONRIGID``) first
deforms the reference towards the points by a non-rigid ICP (point-to-line, stiffness falling
from 1e2 to 1e-4, :func:`_nonrigid_fit`) and refines from there; ``CLOSEST`` refines from the
registered reference itself (right when the reference is already close everywhere: from a
reference 5 µm off in the gap the non-rigid start ends 34 µm off, the closest start 8 µm; but from
an intact neighbour it fails at the edges). A tangential damping of the pre-fit was measured and
does not help. For the paper's modes the u_i are fixed (:func:`foot_parameters`); re-projecting in
the sweeps (``reproject=True``) changes the gap error by under 1 µm.

Measured (``bench/bench_deformation.py`` runs the whole pipeline, simulate -> repair_blade, on
three presets x suction / pressure / leading-edge defects, 3-10 mm spacing, 1-6 defective
sections, 0-5 µm noise): the paper's chains with this mode are 2-13 µm off in the gap of a side
defect, one neighbour at a time; at a leading edge 20-450 µm, because the nose's motion along the
chord is all but invisible in the side points next to the gap -- which is why the repair driver
fills a gap between intact sections from their loft (``repair.repair_blade(prior="loft")``).

References
----------
Lyu et al. 2017, section 6 (Eqs. 9-10 and the node definition). Kaczmarz, Angenaeherte Aufloesung von
Systemen linearer Gleichungen, Bull. Int. Acad. Pol. Sci. Lett. A 35 (1937). Celniker & Gossard,
Deformable curve and surface finite-elements for free-form shape design, SIGGRAPH 1991 (energy
minimisation under point constraints).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.interpolate import BSpline
from scipy.linalg import solveh_banded

from bladerepair.bspline import (
    _cached,
    _knots,
    _project_family,
    basis_matrix,
    control_points,
    greville_nodes,
    influencing_indices,
    is_closed,
    n_control_points,
    project_points,
    with_control_points,
)
from bladerepair.errors import FitError, InputError
from bladerepair.tolerances import Tolerances

__all__ = [
    "DEFAULT_CORRESPONDENCE",
    "DEFAULT_GAMMA",
    "DEFAULT_MODE",
    "Correspondence",
    "DeformMode",
    "Deformation",
    "Gamma",
    "deform",
    "energy_matrix",
    "crowded_knots",
    "foot_parameters",
    "gamma_weights",
    "insert_knots",
]


class DeformMode(StrEnum):
    """How the control-point displacement is chosen (see the module docstring)."""

    PAPER = "paper"
    LEAST_NORM = "least-norm"
    SMOOTH = "smooth"


class Gamma(StrEnum):
    """The paper-mode weights gamma_j, each falling with r = |u - t_j| / h_j.

    t_j is control point j's node (Greville abscissa) and h_j the half-width of its basis
    function's support, so r runs from 0 at the node to at most 2 at the support's end.
    """

    BASIS = "basis"  # gamma_j = N_j,k(u): Kaczmarz, converges to the least-norm solution
    HAT = "hat"  # gamma_j = max(1 - r / 2, 0)
    GAUSSIAN = "gaussian"  # gamma_j = exp(-r^2 / (2 * 0.5^2))


class Correspondence(StrEnum):
    """How each measured point gets the parameter u_i at which it is met (:func:`foot_parameters`)."""

    CLOSEST = "closest"  # the paper: the closest point on the registered reference
    NONRIGID = "nonrigid"  # the closest point on the reference first deformed towards the points


#: The smooth mode fills the gap best on every preset (bench/bench_deformation.py, README).
DEFAULT_MODE = DeformMode.SMOOTH

#: Of the paper's family only ``basis`` converges (to a known limit, the least-norm solution).
DEFAULT_GAMMA = Gamma.BASIS

#: ``closest`` fails on every preset (edge points collapse onto a side, see foot_parameters).
DEFAULT_CORRESPONDENCE = Correspondence.NONRIGID

#: Width (in units of the half-support h_j) of the Gaussian gamma.
_GAUSSIAN_SIGMA = 0.5

#: Relative ridge on the energy matrix: far below any physical term, it only keeps the KKT
#: matrix regular against round-off.
_RIDGE = 1e-12

#: Weight of least-norm's penalised fallback solve (relative), measured on the fan preset at 10 mm, where
#: the target is measured more densely than the reference: 1e-6..1e-8 keep the gap error at 7 µm
#: and the residual at the least-squares floor (0.7 µm); 1e-12 lets it oscillate by 4 mm.
_PENALTY = 1e-8
#: A direct solve moving control points by more than this many times the largest point offset
#: (plus 1 mm) has blown up on nearly dependent constraints.
_BLOWUP = 100.0

#: Paper-mode sweeps per ``tol.deformation_max_iter``: Kaczmarz converges linearly (see above).
_PAPER_SWEEPS_PER_ITER = 10
#: A paper-mode residual this many times the starting one (plus 1 mm) has diverged.
_DIVERGED = 1e3

#: Stiffness schedule of the non-rigid fit behind the default correspondence (relative weights of
#: the displacement's bending energy against the point-to-line data term), two steps each.
_STIFFNESS = 10.0 ** np.arange(2.0, -5.0, -1.0)
_STIFFNESS_STEPS = 2

#: Tangential (soft) weight of the constrained refinement, relative to the displacement energy.
_TANGENTIAL = 1.0
#: Refinement steps at most, and the residual (relative to the tolerance) at which it stops.
_REFINE_ITERATIONS = 12
_REFINE_TARGET = 1e-6


@dataclass(frozen=True, slots=True)
class Deformation:
    """The deformed curve and how it was obtained.

    Attributes
    ----------
    curve : BSpline
        The deformed curve: the input's knots and degree, new control points.
    max_residual : float
        Largest distance of a measured point from the deformed curve, re-projected (mm).
    iterations : int
        Sweeps of the paper mode, refinement steps of the smooth mode (re-projections), 1 for
        least-norm.
    mode : DeformMode
    displacement : (n_c, 2) float
        Control-point displacements Delta c (read-only).
    """

    curve: BSpline
    max_residual: float
    iterations: int
    mode: DeformMode
    displacement: np.ndarray

    def __post_init__(self) -> None:
        d = np.array(self.displacement, dtype=np.float64)
        d.flags.writeable = False
        object.__setattr__(self, "displacement", d)


def _as_points2(points, name: str) -> np.ndarray:
    a = np.asarray(points, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise InputError(f"{name} must have shape (N, 2), got {a.shape}")
    if len(a) == 0:
        raise InputError(f"{name} is empty")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    return a


# --- the paper's gamma family -------------------------------------------------------------------


def gamma_weights(curve: BSpline, u, indices, gamma: Gamma | str | Callable = DEFAULT_GAMMA):
    """The paper's weights gamma_j of the control points ``indices`` for points at parameters u.

    Parameters
    ----------
    curve : BSpline
    u : (N,) float
        Foot parameters.
    indices : (N, k+1) int
        The influencing control points, :func:`bladerepair.bspline.influencing_indices`.
    gamma : Gamma or callable
        A :class:`Gamma`, or ``f(r) -> weights`` of the normalised distance r (N, k+1) for another
        decreasing law.

    Returns
    -------
    (N, k+1) float
        Nonnegative, at least one positive per row.
    """
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    if not callable(gamma) and Gamma(gamma) is Gamma.BASIS:
        return np.take_along_axis(basis_matrix(curve, u), indices, axis=1)
    t, k = curve.t, curve.k
    nodes = greville_nodes(curve)[indices]
    half = (t[indices + k + 1] - t[indices]) / 2  # the support of N_j is [t_j, t_{j+k+1}]
    d = np.abs(u[:, None] - nodes)
    if is_closed(curve):
        period = t[-k - 1] - t[k]
        d = np.minimum(d, period - d)
    r = d / half
    if callable(gamma):
        w = np.asarray(gamma(r), dtype=np.float64)
    elif Gamma(gamma) is Gamma.HAT:
        w = np.maximum(1.0 - r / 2, 0.0)
    else:
        w = np.exp(-0.5 * (r / _GAUSSIAN_SIGMA) ** 2)
    if w.shape != r.shape or np.any(w < 0) or np.any(w.max(axis=1) <= 0):
        raise InputError("gamma weights must be nonnegative with one positive per point")
    return w


# --- energy -------------------------------------------------------------------------------------


def energy_matrix(curve: BSpline, order: int = 2, *, uniform: bool = True) -> np.ndarray:
    """K with ``c^T K c`` = the energy integral |p^(r)|^2 of the curve with control points c.

    Parameters
    ----------
    curve : BSpline
    order : int
        r, the derivative order, 1 to k.
    uniform : bool
        True (default): in the knot-index parameter, each knot span of unit length, so every span
        counts alike whatever its length in u (an r-th derivative in u times h^r, integrated over
        the span divided by h: the span's integral in u times h^(2r - 1)). False: in u itself.

    Returns
    -------
    (n_c, n_c) float
        Symmetric positive semi-definite; its null space (closed curve) is the constants.

    Notes
    -----
    Gauss-Legendre with 5 nodes per span is exact: the r-th derivative of a degree-k B-spline is a
    polynomial of degree k - r <= 4 on a span, its square of degree <= 8 < 2 * 5.
    """
    if not 1 <= order <= curve.k:
        raise InputError(f"energy order must be between 1 and {curve.k}, got {order}")
    # It depends on the knots alone: cached with them (a chain deforms every section's reference
    # several times with the same knots). A read-only array is returned.
    store = _knots(curve).cache
    key = ("energy", order, bool(uniform))
    if key not in store:
        store[key] = _energy_matrix(curve, order, uniform)
    return store[key]


def _energy_matrix(curve: BSpline, order: int, uniform: bool) -> np.ndarray:
    t, k = curve.t, curve.k
    a, b = t[k], t[-k - 1]
    knots = np.unique(t[(t >= a) & (t <= b)])
    gx, gw = np.polynomial.legendre.leggauss(5)
    half = np.diff(knots) / 2
    mid = (knots[:-1] + knots[1:]) / 2
    x = (mid[:, None] + half[:, None] * gx[None, :]).ravel()
    scale = (2 * half) ** (2 * order - 1) if uniform else np.ones_like(half)
    w = (half[:, None] * gw[None, :] * scale[:, None]).ravel()
    d = basis_matrix(curve, x, nu=order)
    k_mat = d.T @ (w[:, None] * d)
    k_mat = (k_mat + k_mat.T) / 2
    k_mat.flags.writeable = False
    return k_mat


# --- correspondence -----------------------------------------------------------------------------


def _nonrigid_fit(curve: BSpline, q: np.ndarray, *, energy_order: int = 2) -> BSpline:
    """The reference deformed smoothly towards the points by non-rigid ICP with falling stiffness.

    Each step projects the points onto the current curve and solves, for the control points c,

        min  sum_i (n_i . (p_c(u_i) - q_i))^2  +  lam (c - c0)^T K (c - c0)

    (point-to-line residuals, K the knot-index bending energy of the displacement), lam falling
    from 1e2 to 1e-6 (relative to the data term), two steps each. Point-to-line lets the curve slide
    along itself, so an edge arc is pulled onto the target's arc without any point-to-point
    correspondence; the stiff start keeps the early steps smooth (Amberg et al. 2007).
    """
    # The driver asks twice for the fit of the same points to the same registered reference
    # (crowded_knots, then deform): it is kept with the curve.
    memo = _cached(curve)
    key = ("nonrigid", q.tobytes(), q.shape, energy_order)
    if key in memo:
        return memo[key]
    c0 = np.array(control_points(curve), dtype=np.float64)
    n_c = len(c0)
    k_mat = energy_matrix(curve, energy_order)
    k_mat = np.kron(np.eye(2), k_mat / np.mean(np.diag(k_mat)))
    diag = np.arange(2 * n_c)
    band_k = curve.k if is_closed(curve) else None
    delta = np.zeros_like(c0)
    u = None
    jac = np.empty((len(q), 2 * n_c))
    for lam in _STIFFNESS:
        for _ in range(_STIFFNESS_STEPS):
            # project_points(curve with c0 + delta, q, initial=u) and basis_matrix(curve, u),
            # without building the curve each step; from the last feet: the same closest points
            u, _, t, _, b_mat = _project_family(curve, q, c0 + delta, u)
            n = np.column_stack([t[:, 1], -t[:, 0]]) / np.sqrt(np.einsum("ij,ij->i", t, t))[:, None]
            np.multiply(b_mat, n[:, :1], out=jac[:, :n_c])
            np.multiply(b_mat, n[:, 1:], out=jac[:, n_c:])
            a_mat = jac.T @ jac
            scale = float(a_mat[diag, diag].sum() / len(diag))
            lhs = a_mat + (lam * scale) * k_mat
            lhs[diag, diag] += _RIDGE * scale
            # solved for the displacement, not the control points: the late, weakly regularised
            # systems are ill-conditioned, and their round-off then scales with the residuals
            # (zero for points already on the curve), not with the coordinates
            rhs = jac.T @ np.einsum("ij,ij->i", n, q - b_mat @ c0)
            dv = _solve_spd_periodic(lhs, rhs, n_c, band_k)
            delta = dv.reshape(2, n_c).T
    out = memo[key] = with_control_points(curve, c0 + delta)
    return out


def _solve_spd_periodic(lhs: np.ndarray, rhs: np.ndarray, n_c: int, k: int | None) -> np.ndarray:
    """Solve the symmetric positive definite ``lhs x = rhs`` of a closed curve's control points.

    ``lhs`` is (2 n_c, 2 n_c) in [x block; y block] order, and couples control points a and b
    only when they are at most k apart round the curve (products of basis functions: the data
    term B^T D B and the energy K). Interleaving x and y and folding the cycle (0, M-1, 1, M-2,
    ...) makes it a band of half-width 2 (2k + 1): a banded Cholesky (LAPACK pbsv) instead of a
    dense LU, O(M b^2) instead of O(M^3) (measured at M = 104: 68 against 84 µs; the gain grows
    with M). The same solution to round-off (1e-12 relative at the weakest stiffness). Falls back
    to the dense solve when the band is not narrower than the matrix or the factorisation fails
    (not positive definite to round-off).
    """
    m = len(rhs)
    if k is None or 4 * k + 3 >= m // 2:
        return np.linalg.solve(lhs, rhs)
    order, rows, cols, mask = _fold_band(n_c, k)
    try:
        x = solveh_banded(lhs[rows, cols] * mask, rhs[order], check_finite=False)
    except np.linalg.LinAlgError:
        return np.linalg.solve(lhs, rhs)
    out = np.empty_like(x)
    out[order] = x
    return out


_FOLD_CACHE: dict = {}


def _fold_band(n_c: int, k: int):
    """(order, rows, cols, mask) of :func:`_solve_spd_periodic`: ``order`` lists the dense
    indices in folded-interleaved order; ``lhs[rows, cols] * mask`` is its upper band storage."""
    key = (n_c, k)
    if key not in _FOLD_CACHE:
        if len(_FOLD_CACHE) >= 64:  # one entry per control-point count seen: keep it bounded
            _FOLD_CACHE.clear()
        m = 2 * n_c
        inter = np.empty(m, dtype=np.int64)  # fold: 0, m-1, 1, m-2, ...
        inter[0::2] = np.arange((m + 1) // 2)
        inter[1::2] = m - 1 - np.arange(m // 2)
        order = (inter % 2) * n_c + inter // 2  # interleaved index 2a + comp -> dense comp*n_c + a
        b = 2 * (2 * k + 1)
        o = np.arange(b + 1)[::-1][:, None]  # upper storage: ab[b - o, j] = A[j - o, j]
        j = np.arange(m)[None, :]
        i = j - o
        mask = (i >= 0).astype(np.float64)
        i = np.maximum(i, 0)
        _FOLD_CACHE[key] = (order, order[i], order[np.broadcast_to(j, i.shape)], mask)
    return _FOLD_CACHE[key]


def foot_parameters(
    curve: BSpline,
    points2,
    *,
    correspondence: Correspondence | str = DEFAULT_CORRESPONDENCE,
) -> np.ndarray:
    """The parameter u_i on the reference at which each measured point is to be met.

    Parameters
    ----------
    curve : BSpline
        The registered reference curve.
    points2 : (N, 2) float
        Measured points, in any order.
    correspondence : Correspondence
        ``closest``: the foot of the closest point on the reference (the paper, section 6).
        ``nonrigid`` (default): the foot of the closest point on the reference deformed smoothly
        towards the points (:func:`_nonrigid_fit`); the knots being the same, its parameters are the
        reference's.

    Returns
    -------
    (N,) float

    Notes
    -----
    Why not the closest point on the reference: adjacent sections differ at the edges by as much
    as the edge radius (the turbine preset shortens its chord by 0.4 mm over 5 mm of height; its
    trailing-edge radius is 0.55 mm). After registration the target's edge arc lies inside the
    reference's, and the closest points of its points fall on the side beside the reference's arc:
    five in one knot span, more constraints than its control points can meet, and no curve passes
    through them. In the first (isolated) bench ``closest`` missed the tolerance in 10 of 18
    cases with the vector constraints (errors up to 5.5 mm), ``nonrigid`` in the 3 where the target
    was measured more densely than the reference. The smooth mode no longer holds the points at
    these feet, only starts from the pre-fit (:func:`_refine_normal`).
    """
    q = _as_points2(points2, "points2")
    correspondence = Correspondence(correspondence)
    if correspondence is Correspondence.CLOSEST or len(q) < 3:
        return project_points(curve, q).u
    return project_points(_nonrigid_fit(curve, q), q).u


def _refine_normal(curve, q, c0, start, weight, tol, max_iter=_REFINE_ITERATIONS):
    """Control points through every point: min (c - c0)^T W (c - c0) s.t. the points on the curve.

    Each step takes the closest points u_i of q_i on the current curve (from ``start``), with unit
    tangent t_i and normal n_i there, and solves the KKT system of

        min  Delta^T W Delta + w sum_i (t_i . (p(u_i) - q_i))^2
        s.t. n_i . (p(u_i) - q_i) = 0,                 p = curve with c0 + Delta,

    W the displacement weight of both coordinates (kron(I2, W)), w = _TANGENTIAL (relative).
    Only the normal offset is a constraint; the tangential one -- how far along the curve the point
    is met, a reparameterisation -- is a soft term that only damps the sliding from step to step.
    At a fixed point the feet are closest points, so t_i . (p(u_i) - q_i) = 0, the soft term and
    its gradient vanish, and Delta solves min Delta^T W Delta under the normal constraints alone,
    whatever w (tested): w sets the speed, not the result. Measured on the fan's 21.5 mm step
    (start 0.42 µm off): w = 0.1-10 converge in 1-2 steps, w = 1e-4..1e-2 slide back and forth
    (1e-2 mm still off after 15), w = 0 oscillates at 0.4 µm. The steps stop at 1e-6 of the
    tolerance (Gauss-Newton is quadratic there) or after three without improvement; the best
    step is returned. Returns (control points, steps).
    """
    n_c = len(c0)
    big = np.kron(np.eye(2), weight)
    big = big / float(np.mean(np.diag(big))) + _RIDGE * np.eye(2 * n_c)
    best = (np.inf, start, 0)
    c = np.array(start, dtype=np.float64)
    m = len(q)
    u = None
    for step in range(max_iter + 1):
        # project_points(curve with c, q, initial=u) and basis_matrix(curve, u) in one
        u, _, tangent, distance, b_mat = _project_family(curve, q, c, u)
        resid = float(distance.max())
        if resid < best[0]:
            best = (resid, c, step, u)
        if resid < _REFINE_TARGET * tol or step == max_iter or (step > best[2] + 2):
            break
        t = tangent / np.linalg.norm(tangent, axis=1, keepdims=True)
        n = np.column_stack([t[:, 1], -t[:, 0]])
        a_n = np.concatenate([b_mat * n[:, :1], b_mat * n[:, 1:]], axis=1)
        a_t = np.concatenate([b_mat * t[:, :1], b_mat * t[:, 1:]], axis=1)
        r0 = q - b_mat @ c0
        ata = a_t.T @ a_t
        w = _TANGENTIAL / float(np.mean(np.diag(ata)))
        kkt = np.block([[big + w * ata, a_n.T], [a_n, np.zeros((m, m))]])
        rhs = np.concatenate([w * a_t.T @ np.einsum("ij,ij->i", t, r0), np.einsum("ij,ij->i", n, r0)])
        try:
            sol = np.linalg.solve(kkt, rhs)
        except np.linalg.LinAlgError:
            sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        dv = sol[: 2 * n_c]
        if not np.all(np.isfinite(dv)):
            break
        c = c0 + np.c_[dv[:n_c], dv[n_c:]]
    return best[1], max(best[2], 1), (best[3] if len(best) > 3 else None)


# --- refining the reference where the points crowd it ---------------------------------------------


def crowded_knots(curve: BSpline, points2, *, u=None, max_per_span: int = 1) -> np.ndarray:
    """Knots to insert so that no knot span of ``curve`` holds more than ``max_per_span`` feet.

    Parameters
    ----------
    curve : BSpline
        The registered reference (closed).
    points2 : (N, 2) float
        Measured points.
    u : (N,) float, optional
        Their feet on ``curve``; default :func:`foot_parameters` (non-rigid).
    max_per_span : int
        A span with more feet gets a knot half-way between each pair of consecutive feet in it
        beyond that count (evenly chosen), so that every new span holds at most this many.

    Returns
    -------
    (M,) float
        The new knots, sorted, in the domain, each strictly inside a span and apart from its
        ends by at least 1e-6 of the span (a foot on a knot needs none).
    """
    q = _as_points2(points2, "points2")
    feet = foot_parameters(curve, q) if u is None else np.asarray(u, dtype=np.float64)
    t, k = curve.t, curve.k
    a, b = float(t[k]), float(t[-k - 1])
    knots = np.unique(t[(t >= a) & (t <= b)])
    feet = np.sort(a + np.mod(feet - a, b - a))
    span = np.clip(np.searchsorted(knots, feet, side="right") - 1, 0, len(knots) - 2)
    new = []
    for j in np.flatnonzero(np.bincount(span, minlength=len(knots) - 1) > max_per_span):
        f = feet[span == j]
        mids = (f[1:] + f[:-1]) / 2
        # keep every max_per_span-th midpoint: groups of at most max_per_span feet
        mids = mids[max_per_span - 1 :: max_per_span]
        lo, hi = knots[j], knots[j + 1]
        margin = 1e-6 * (hi - lo)
        new.extend(m for m in mids if lo + margin < m < hi - margin)
    return np.array(sorted(new))


def insert_knots(curve: BSpline, knots) -> BSpline:
    """The same curve with the given simple knots inserted (Boehm; the curve is unchanged)."""
    out = curve
    for x in np.atleast_1d(np.asarray(knots, dtype=np.float64)):
        out = out.insert_knot(float(x))
    return out


# --- diagnosis of infeasible constraint sets ----------------------------------------------------


def _diagnosis(curve: BSpline, u: np.ndarray) -> str:
    """Why B Delta c = V cannot be met well: too many points for the control points somewhere."""
    n_c = n_control_points(curve)
    k = curve.k
    n = len(u)
    if n > n_c:
        return (
            f"{n} measured points but the reference curve has only {n_c} control points: thin "
            "the measured points or use a reference measured at least as densely"
        )
    span = influencing_indices(curve, u)[:, 0] % n_c  # the first influencing control point
    counts = np.bincount(span, minlength=n_c)
    closed = is_closed(curve)
    ext = np.concatenate([counts, counts if closed else np.zeros_like(counts)])
    cum = np.concatenate([[0], np.cumsum(ext)])
    lengths = np.arange(1, n_c)
    starts = np.arange(n_c)
    window = cum[starts[None, :] + lengths[:, None]] - cum[starts[None, :]]
    excess = window - (lengths[:, None] + k)
    li, si = np.unravel_index(np.argmax(excess), excess.shape)
    if excess[li, si] > 0:
        length = int(lengths[li])
        return (
            f"{int(window[li, si])} measured points fall in {length} knot span(s) from "
            f"u = {curve.t[k + si]:.4f}, which only {length + k} control points move: more "
            "constraints than control points in a span; thin the measured points there or use "
            "a reference measured more densely there"
        )
    # Schoenberg-Whitney holds, but a long run with more points than spans leaves the k spare
    # control points to the whole run: the constraints are then nearly dependent.
    dense = window - lengths[:, None]
    li, si = np.unravel_index(np.argmax(dense), dense.shape)
    if dense[li, si] >= 2:
        length = int(lengths[li])
        end = curve.t[k + (si + length) % n_c] if closed else curve.t[k + si + length]
        return (
            f"{int(window[li, si])} measured points fall in the {length} knot spans from "
            f"u = {curve.t[k + si]:.4f} to {end:.4f}: the defective section is measured more "
            "densely there than the reference (one knot per point); measure the reference at "
            "least as densely, or thin the measured points there"
        )
    sv = np.linalg.svd(basis_matrix(curve, u), compute_uv=False)
    return (
        f"the point constraints are nearly dependent (condition number {sv[0] / sv[-1]:.3g}): "
        "points crowd a few knot spans or two have nearly the same foot on the reference; thin "
        "the measured points there"
    )


# --- the modes ----------------------------------------------------------------------------------


def _solve_least_norm(b_mat: np.ndarray, v: np.ndarray) -> np.ndarray:
    sol, *_ = np.linalg.lstsq(b_mat, v, rcond=None)
    return sol


def _solve_penalised(b_mat: np.ndarray, v: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """min |B Delta c - V|^2 + mu Delta c^T W Delta c, mu = 1e-8 relative: never singular."""
    a = b_mat.T @ b_mat
    scale = float(np.mean(np.diag(a))) / float(np.mean(np.diag(weight)))
    return np.linalg.solve(a + _PENALTY * scale * weight + _RIDGE * np.eye(len(a)), b_mat.T @ v)


def _sane(delta: np.ndarray, v: np.ndarray) -> bool:
    """False for a blown-up solve: control points moved by far more than any point has to."""
    return bool(np.all(np.isfinite(delta)) and np.abs(delta).max() <= _BLOWUP * (np.abs(v).max() + 1.0))


def _residual(curve: BSpline, c: np.ndarray, q: np.ndarray) -> float:
    """Largest distance of the points from the curve with control points c (re-projected)."""
    if not np.all(np.isfinite(c)):
        return np.inf
    return float(project_points(with_control_points(curve, c), q).distance.max())


def _paper_sweeps(curve, c, q, u, gamma, tol, max_sweeps, reproject):
    """The paper's sequential distribution; returns (control points, sweeps run, converged)."""
    c = c.copy()
    start = float(np.linalg.norm(q - basis_matrix(curve, u) @ c, axis=1).max())
    for sweep in range(1, max_sweeps + 1):
        if reproject and sweep > 1:
            u = project_points(with_control_points(curve, c), q).u
        if sweep == 1 or reproject:
            idx = influencing_indices(curve, u)
            basis = np.take_along_axis(basis_matrix(curve, u), idx, axis=1)
            g = gamma_weights(curve, u, idx, gamma)
            # d_j += gamma_j alpha V_e with alpha = |V| / sum(gamma N): the point lands exactly
            share = g / np.einsum("ij,ij->i", g, basis)[:, None]
        for i in range(len(q)):  # inherently sequential: each update sees the previous ones
            j = idx[i]
            c[j] += share[i][:, None] * (q[i] - basis[i] @ c[j])
        resid = np.linalg.norm(np.einsum("ij,ijd->id", basis, c[idx]) - q, axis=1).max()
        if not resid < _DIVERGED * (start + 1.0):  # the oblique laws can diverge (bench)
            return c, sweep, False
        if resid < tol:
            return c, sweep, True
    return c, max_sweeps, False


def deform(
    curve: BSpline,
    points2,
    *,
    mode: DeformMode | str = DEFAULT_MODE,
    tol: Tolerances | None = None,
    gamma: Gamma | str | Callable = DEFAULT_GAMMA,
    reproject: bool = False,
    energy_order: int = 2,
    correspondence: Correspondence | str = DEFAULT_CORRESPONDENCE,
    max_sweeps: int | None = None,
    check: bool = True,
) -> Deformation:
    """Deform a (registered) reference curve so that it passes through every measured point.

    Parameters
    ----------
    curve : BSpline
        The registered reference curve, 2D, closed.
    points2 : (N, 2) float
        Sound measured points of the defective section, in the same frame, in any order.
    mode : DeformMode
        ``"paper"``, ``"least-norm"`` or ``"smooth"`` (module docstring); default
        :data:`DEFAULT_MODE`.
    tol : Tolerances, optional
        ``tol.deformation`` is the largest residual allowed (re-projected distance, mm).
    gamma : Gamma or callable
        Paper mode only: the weight law, see :class:`Gamma` and :func:`gamma_weights`.
    reproject : bool
        Paper mode only: re-project the points onto the current curve before each sweep (u_i are
        otherwise fixed, as the direct modes have them).
    energy_order : int
        Smooth mode only: the derivative order r of the energy (2 bending, 3 measured worse).
    correspondence : Correspondence
        Paper and least-norm: how the fixed parameters u_i are found, see :func:`foot_parameters`.
        Smooth: where the refinement starts, ``nonrigid`` (default) from the non-rigid pre-fit,
        ``closest`` from the registered reference itself (see the module notes).
    max_sweeps : int, optional
        Paper mode only: sweep limit; default ``10 * tol.deformation_max_iter``.
    check : bool
        Raise FitError when the tolerance is not met (default); False returns the result anyway
        (``max_residual`` says how far off it is), for studies.

    Returns
    -------
    Deformation

    Raises
    ------
    FitError
        When the deformed curve does not meet every point within ``tol.deformation``: too many
        points for the control points somewhere, or the paper's sweeps too slow; the message says
        which and what to do.

    Examples
    --------
    >>> from bladerepair.bspline import interpolate_closed
    >>> th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> ref = interpolate_closed(np.c_[10 * np.cos(th), 3 * np.sin(th)])
    >>> q = np.c_[10.2 * np.cos(th[::3]), 3.1 * np.sin(th[::3])]
    >>> out = deform(ref, q, mode="smooth")
    >>> bool(out.max_residual < 1e-4 and np.array_equal(out.curve.t, ref.t))
    True
    """
    tol = Tolerances() if tol is None else tol
    mode = DeformMode(mode)
    q = _as_points2(points2, "points2")
    if curve.c.ndim != 2 or curve.c.shape[1] != 2:
        raise InputError(f"curve must be a 2D curve, its coefficients have shape {curve.c.shape}")
    c0 = np.array(control_points(curve), dtype=np.float64)
    correspondence = Correspondence(correspondence)
    iterations = 1
    feet = None  # the points' last feet, a start for the residual's projection
    if mode is DeformMode.SMOOTH:
        if correspondence is Correspondence.NONRIGID and len(q) >= 3:
            start = control_points(_nonrigid_fit(curve, q, energy_order=energy_order))
        else:
            start = c0
        c, iterations, feet = _refine_normal(curve, q, c0, start,
                                             energy_matrix(curve, energy_order), tol.deformation)
        delta = c - c0
    elif mode is DeformMode.LEAST_NORM:
        u = foot_parameters(curve, q, correspondence=correspondence)
        b_mat = basis_matrix(curve, u)
        v = q - b_mat @ c0
        delta = _solve_least_norm(b_mat, v)
        if not _sane(delta, v) or _residual(curve, c0 + delta, q) >= tol.deformation:
            fallback = _solve_penalised(b_mat, v, np.eye(len(c0)))
            if _residual(curve, c0 + fallback, q) < _residual(curve, c0 + delta, q) or not _sane(delta, v):
                delta = fallback
    else:
        u = foot_parameters(curve, q, correspondence=correspondence)
        sweeps = _PAPER_SWEEPS_PER_ITER * tol.deformation_max_iter if max_sweeps is None else max_sweeps
        c, iterations, ok = _paper_sweeps(curve, c0, q, u, gamma, tol.deformation, sweeps, reproject)
        delta = c - c0
        if not ok and check:
            raise FitError(
                f"paper-mode deformation did not bring every point within {tol.deformation:g} mm in "
                f"{iterations} sweeps: the sequential distribution converges like Kaczmarz's "
                "method, slowly when there are about as many points as control points; use "
                "--deform smooth or least-norm. Also: " + _diagnosis(curve, u)
            )
    new_curve = with_control_points(curve, c0 + delta)
    if np.all(np.isfinite(delta)):  # as _residual, on new_curve itself (its projection is kept)
        residual = float(project_points(new_curve, q, initial=feet).distance.max())
    else:
        residual = np.inf
    if check and not residual < tol.deformation:
        raise FitError(
            f"{mode.value} deformation leaves a residual of {residual:.3g} mm "
            f"(> {tol.deformation:g} mm): "
            + _diagnosis(curve, project_points(with_control_points(curve, c0 + delta), q).u)
        )
    return Deformation(
        curve=new_curve,
        max_residual=residual,
        iterations=iterations,
        mode=mode,
        displacement=delta,
    )
