"""Registration of a reference section to the measured points of a defective one (paper section 5).

The reference curve (the intact neighbour, or the last repaired section) is moved onto the sound
measured points of the defective section by a rigid motion of the section plane: one frame serves the
whole blade (``bladerepair.section.Frame``), so the height change is the section plane itself and only
a 2D rotation ``R`` and translation ``T`` remain. Everything here maps *reference -> measured*:
``x -> R x + T``; a curve is moved by moving its control points (``Q' = RQ + T``, paper 5.2 step 4,
exact by the affine invariance of B-splines, Eq. 9).

Two steps, as in the paper:

Coarse (5.1), :func:`coarse_register`
    The rotation is the weighted circular mean of the angles between the direction pairs found on
    both sections: O1->O2 (leading- to trailing-edge centre) and the maximum-thickness direction.
    The chord direction is O1->O2 by definition in ``bladerepair.features``, so it is only used
    when the centres themselves are missing, never counted twice. No pair: :class:`RegistrationError`
    (the paper: "the blade is not expected to be repaired"). The translation takes the reference
    centroid onto the measured one.

    A defective section has a gap, so its centroid is biased: the points are missing on one side.
    :func:`register` therefore refines the paper's centroid translation on the *matched part* --
    the stretch of the reference the measured points fall on -- with the feature rotation held
    fixed (:func:`matched_translation`). Measured on a 40 mm airfoil with a 30 % gap
    (``tests/test_registration.py``): the paper's centroids are 1.5-5.3 mm off, depending on where
    the gap is; the matched part is exact with the right rotation and 0.12-0.23 mm off per degree
    of rotation error, well inside the basin of the precise step.

Precise (5.2), :func:`precise_register`
    The paper's loop: project the measured points onto the (moved) reference curve, solve the rigid
    motion minimising the mean squared distance, move, repeat until the mean error is below a
    threshold or stops falling. Two solvers:

    * ``IcpMethod.POINT_TO_POINT``: the paper's (and Besl & McKay 1992's) step: closest points, then
      the rigid R, T of the point pairs by SVD (Kabsch / Umeyama, reflection excluded). It converges
      only linearly, and slowly where the data can slide along the curve (a gap leaves flat sides).
    * ``IcpMethod.POINT_TO_LINE`` (default): the same objective, sum of squared distances to the
      curve, minimised by Gauss-Newton (Chen & Medioni 1992): the distance to a smooth curve has
      gradient n (the unit normal at the foot), so each residual is linearised as
      ``n . (x + dtheta J (x - c) + dt - p)``. This is Newton on a zero-residual problem for exact
      data, quadratically convergent: exact data reach 1e-12 mm in a handful of iterations where
      point-to-point needs hundreds. The step is still a rigid R, T (applied with the exact rotation
      of angle dtheta) and is halved while it raises the error, so the loop is monotone.

    Both work in the reference frame: the measured points are mapped back by the inverse motion and
    projected onto the *fixed* reference curve. Distances are invariant under rigid motions, so this
    is the paper's "Q' = RQ + T, regenerate Gamma" without rebuilding the curve each iteration.

References
----------
Lyu et al. 2017, section 5. Besl & McKay, A method for registration of 3-D shapes, PAMI 14 (1992).
Chen & Medioni, Object modelling by registration of multiple range images, IVC 10 (1992).
Umeyama, Least-squares estimation of transformation parameters..., PAMI 13 (1991).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.interpolate import BSpline

from bladerepair._arrays import as_points2 as _as_points2
from bladerepair._arrays import frozen_copy as _frozen
from bladerepair.bspline import (
    control_points,
    project_points,
    sample_arc_length,
    with_control_points,
)
from bladerepair.errors import InputError, RegistrationError
from bladerepair.tolerances import Tolerances

__all__ = [
    "PAIR_WEIGHTS",
    "IcpMethod",
    "Registration",
    "coarse_register",
    "curve_centroid",
    "matched_translation",
    "precise_register",
    "register",
    "rotation_matrix",
]


class IcpMethod(StrEnum):
    """Solver of the precise registration step (see the module docstring)."""

    POINT_TO_POINT = "point-to-point"
    POINT_TO_LINE = "point-to-line"


#: Reliability weights of the direction pairs in the circular mean of the coarse rotation.
#: O1->O2 joins two edge-circle centres a chord apart: a centre error e turns it by ~e / chord.
#: The maximum-thickness direction is taken where the thickness is stationary, so its location along
#: the chord is ill-determined (a flat maximum) and the camber turns the direction with it; it is
#: trusted a quarter as much. The chord direction is O1->O2 itself (same weight, never both).
PAIR_WEIGHTS: dict[str, float] = {"o1o2": 1.0, "chord": 1.0, "max_thickness": 0.25}

#: Gauss-Newton steps of the coarse translation (see :func:`matched_translation`).
_COARSE_TRANSLATION_ITERATIONS = 8

#: Samples of a curve for its area centroid (Green's theorem on a polygon): the polygon's area and
#: centroid err by O(h^2) relative; 2000 samples leave ~1e-6 of the chord.
_CENTROID_SAMPLES = 2000


def rotation_matrix(angle: float) -> np.ndarray:
    """(2, 2) float: the rotation by ``angle`` radians, counter-clockwise."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _angle_of(rotation: np.ndarray) -> float:
    return math.atan2(rotation[1, 0], rotation[0, 0])


@dataclass(frozen=True, slots=True)
class Registration:
    """A rigid motion of the section plane taking the reference onto the measured points.

    Attributes
    ----------
    rotation : (2, 2) float
        Proper rotation R (det +1).
    translation : (2,) float
        T; a reference point x goes to ``R x + T``.
    rms : float
        Root-mean-square distance of the measured points to the moved reference curve (mm).
    iterations : int
        Precise-registration iterations run.
    converged : bool
        The loop stopped on its criterion (error or step below ``tol.registration``), not on the
        iteration limit.
    coarse_pairs : tuple of str
        Direction pairs the coarse rotation used (``"o1o2"``, ``"chord"``, ``"max_thickness"``);
        empty when the precise step started from a given motion.
    coarse_rotation_deg : float
        Rotation angle of the coarse step in degrees (NaN without a coarse step).
    """

    rotation: np.ndarray
    translation: np.ndarray
    rms: float
    iterations: int
    converged: bool
    coarse_pairs: tuple[str, ...] = ()
    coarse_rotation_deg: float = math.nan

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", _frozen(self.rotation))
        object.__setattr__(self, "translation", _frozen(self.translation))
        if self.rotation.shape != (2, 2) or self.translation.shape != (2,):
            raise ValueError("rotation must be (2, 2) and translation (2,)")

    @property
    def angle_deg(self) -> float:
        """Rotation angle of the whole motion, degrees."""
        return math.degrees(_angle_of(self.rotation))

    def apply(self, points) -> np.ndarray:
        """Move reference points: ``R x + T``.

        Parameters
        ----------
        points : (N, 2) float

        Returns
        -------
        (N, 2) float
        """
        return _as_points2(points, "points") @ self.rotation.T + self.translation

    def apply_inverse(self, points) -> np.ndarray:
        """Move measured points into the reference frame: ``R^T (q - T)``."""
        return (_as_points2(points, "points") - self.translation) @ self.rotation

    def apply_curve(self, spline: BSpline) -> BSpline:
        """Move a curve: its control points go to ``R Q + T``, its knots are kept (paper 5.2, step 4)."""
        return with_control_points(spline, self.apply(control_points(spline)))


# --- coarse registration ------------------------------------------------------------------------


def _vector(features, name: str) -> np.ndarray | None:
    value = getattr(features, name, None)
    if value is None:
        return None
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        return None
    return v


def _direction_pairs(ref_features, measured_features) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, reference direction, measured direction) for each pair found on both sections."""
    pairs = []
    ends = [
        (_vector(f, "le_center"), _vector(f, "te_center")) for f in (ref_features, measured_features)
    ]
    if all(a is not None and b is not None and np.linalg.norm(b - a) > 0 for a, b in ends):
        pairs.append(("o1o2", ends[0][1] - ends[0][0], ends[1][1] - ends[1][0]))
    else:  # chord direction is O1 -> O2 by definition: a second opinion only when O1O2 is missing
        a, b = _vector(ref_features, "chord_direction"), _vector(measured_features, "chord_direction")
        if a is not None and b is not None:
            pairs.append(("chord", a, b))
    a = _vector(ref_features, "max_thickness_direction")
    b = _vector(measured_features, "max_thickness_direction")
    if a is not None and b is not None:
        pairs.append(("max_thickness", a, b))
    return [(n, a, b) for n, a, b in pairs if np.linalg.norm(a) > 0 and np.linalg.norm(b) > 0]


def _pair_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Signed angle turning direction a onto direction b, in (-pi, pi]."""
    return math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])


def coarse_register(
    ref_features, measured_features, ref_centroid, measured_centroid
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Coarse rigid motion from features (paper 5.1, steps 2-4).

    Parameters
    ----------
    ref_features, measured_features : objects
        Duck-typed feature records (``bladerepair.features.Features``): the attributes
        ``le_center``, ``te_center``, ``chord_direction``, ``max_thickness_direction`` are read,
        each (2,) or None when missing.
    ref_centroid, measured_centroid : (2,) float
        The points the rotation is about: the motion takes ``ref_centroid`` onto
        ``measured_centroid``.

    Returns
    -------
    rotation : (2, 2) float
    translation : (2,) float
        ``x -> R (x - G) + G' = R x + T``.
    pairs : tuple of str
        The direction pairs used.

    Raises
    ------
    RegistrationError
        When no direction pair is found on both sections.

    Notes
    -----
    The angle is the circular mean ``atan2(sum w sin theta, sum w cos theta)`` of the pair angles,
    weighted by :data:`PAIR_WEIGHTS`. The maximum-thickness direction may come with either sign
    (it is an axis); when the O1O2/chord pair is present, its sign is taken to agree with it.

    Examples
    --------
    >>> from types import SimpleNamespace as F
    >>> ref = F(le_center=[0, 0], te_center=[1, 0])
    >>> mea = F(le_center=[5, 5], te_center=[5, 6])
    >>> R, T, pairs = coarse_register(ref, mea, [0.5, 0], [5, 5.5])
    >>> np.round(R, 12).tolist(), np.round(T, 12).tolist(), pairs
    ([[0.0, -1.0], [1.0, 0.0]], [5.0, 5.0], ('o1o2',))
    """
    g = _as_points2(np.reshape(ref_centroid, (1, 2)), "ref_centroid")[0]
    g2 = _as_points2(np.reshape(measured_centroid, (1, 2)), "measured_centroid")[0]
    pairs = _direction_pairs(ref_features, measured_features)
    if not pairs:
        raise RegistrationError(
            "cannot register the section: none of the direction pairs O1O2, chord, maximum "
            "thickness is found on both the reference and the measured section (paper 5.1, "
            "step 3); the section is not repaired"
        )
    angles = {name: _pair_angle(a, b) for name, a, b in pairs}
    if "max_thickness" in angles and len(angles) > 1:
        main = angles["o1o2"] if "o1o2" in angles else angles["chord"]
        diff = math.remainder(angles["max_thickness"] - main, 2 * math.pi)
        if abs(diff) > math.pi / 2:  # an axis given with the other sign
            angles["max_thickness"] = math.remainder(angles["max_thickness"] + math.pi, 2 * math.pi)
    w = np.array([PAIR_WEIGHTS[name] for name in angles])
    th = np.array(list(angles.values()))
    angle = math.atan2(float(w @ np.sin(th)), float(w @ np.cos(th)))
    rotation = rotation_matrix(angle)
    return rotation, g2 - rotation @ g, tuple(angles)


def curve_centroid(curve: BSpline) -> np.ndarray:
    """Area centroid (2,) of a closed planar curve, by Green's theorem on dense arc-length samples."""
    _, p = sample_arc_length(curve, _CENTROID_SAMPLES)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    if area == 0:
        return p.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)


# --- precise registration -----------------------------------------------------------------------


def _kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid R, T minimising sum |R s_i + T - t_i|^2 (Umeyama 1991), reflections excluded."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    h = (source - cs).T @ (target - ct)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, d]) @ u.T
    return rotation, ct - rotation @ cs


def _kept(distance: np.ndarray, trim: float | None) -> np.ndarray:
    """Indices used in a solve: all, or all but the ``trim`` fraction farthest (trimmed ICP)."""
    n = len(distance)
    if not trim:
        return np.arange(n)
    keep = max(3, int(math.ceil((1.0 - trim) * n)))
    return np.argpartition(distance, keep - 1)[:keep] if keep < n else np.arange(n)


def _rms(distance: np.ndarray, keep: np.ndarray) -> float:
    d = distance[keep]
    return float(np.sqrt(np.dot(d, d) / len(d)))


def precise_register(
    curve: BSpline,
    points2,
    *,
    R0=None,
    T0=None,
    tol: Tolerances | None = None,
    trim: float | None = None,
    method: IcpMethod | str = IcpMethod.POINT_TO_LINE,
) -> Registration:
    """Precise registration of a reference curve to measured points (paper 5.2), ICP.

    Parameters
    ----------
    curve : BSpline
        The reference curve (2D, closed or open), in the reference frame.
    points2 : (N, 2) float
        Measured points of the defective section, N >= 3, not all on one line.
    R0, T0 : (2, 2), (2,) float, optional
        Starting motion reference -> measured (the coarse result); default identity.
    tol : Tolerances, optional
        ``tol.registration`` is the threshold [epsilon] on the RMS distance and on the largest
        point displacement of one step (both mm); ``tol.registration_max_iter`` bounds the loop.
    trim : float in [0, 0.5), optional
        Leave out this fraction of the farthest points from every solve (trimmed ICP, Chetverikov
        et al. 2002) -- for measured points that still include some of the damage. The reported
        RMS is over the kept points.
    method : IcpMethod
        ``"point-to-line"`` (Gauss-Newton, default) or ``"point-to-point"`` (the paper's).

    Returns
    -------
    Registration
        ``coarse_pairs`` empty; the rotation and translation include R0, T0.

    Examples
    --------
    >>> from bladerepair.bspline import interpolate_closed
    >>> th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> ref = interpolate_closed(np.c_[20 * np.cos(th), 4 * np.sin(th) + 2 * np.cos(th) ** 2])
    >>> q = ref(np.linspace(0, 0.7, 30)) @ rotation_matrix(0.05).T + [0.3, -0.2]
    >>> reg = precise_register(ref, q)
    >>> bool(reg.rms < 1e-9 and abs(reg.angle_deg - np.degrees(0.05)) < 1e-8)
    True
    """
    tol = Tolerances() if tol is None else tol
    method = IcpMethod(method)
    q = _as_points2(points2, "points2")
    if len(q) < 3:
        raise InputError(f"points2 must hold at least 3 points, got {len(q)}")
    if trim is not None and not 0.0 <= trim < 0.5:
        raise InputError(f"trim must be in [0, 0.5), got {trim}")
    rotation = np.eye(2) if R0 is None else np.asarray(R0, dtype=np.float64)
    translation = np.zeros(2) if T0 is None else np.asarray(T0, dtype=np.float64).reshape(2)
    if rotation.shape != (2, 2) or abs(np.linalg.det(rotation) - 1.0) > 1e-9:
        raise InputError("R0 must be a (2, 2) proper rotation")
    # Re-orthonormalise so that round-off in R0 cannot accumulate.
    rotation = rotation_matrix(_angle_of(rotation))

    x = (q - translation) @ rotation
    proj = project_points(curve, x)
    keep = _kept(proj.distance, trim)
    rms = _rms(proj.distance, keep)
    converged = False
    iterations = 0
    while not converged and iterations < tol.registration_max_iter:
        iterations += 1
        if method is IcpMethod.POINT_TO_POINT:
            # The paper's step 3: the rigid motion of the point pairs (foot -> measured point).
            new_r, new_t = _kabsch(proj.foot[keep], q[keep])
            new_x = (q - new_t) @ new_r
            new_proj = project_points(curve, new_x, initial=proj.u)
            new_keep = _kept(new_proj.distance, trim)
            new_rms = _rms(new_proj.distance, new_keep)
        else:
            new_r, new_t, new_x, new_proj, new_keep, new_rms = _gauss_newton_step(
                curve, x, proj, keep, rotation, translation, trim
            )
        if new_rms > rms:
            # The error stopped falling (paper 5.2, step 2): at the floor of noise or round-off.
            converged = True
            break
        step = float(np.max(np.linalg.norm(new_x - x, axis=1)))
        rotation, translation, x, proj, keep, rms = new_r, new_t, new_x, new_proj, new_keep, new_rms
        converged = step <= tol.registration
    return Registration(
        rotation=rotation,
        translation=translation,
        rms=rms,
        iterations=iterations,
        converged=bool(converged),
    )


def _gauss_newton_step(curve, x, proj, keep, rotation, translation, trim):
    """One point-to-line Gauss-Newton step with step halving; returns the new state.

    The trial projections start from the current feet (``project_points(initial=...)``) where
    those lie in the basin of the nearest seed: the points move by a small rigid step, so the
    iteration needs 1-2 steps instead of 3-4 from the seeds, to the same feet.
    """
    t = proj.tangent / np.linalg.norm(proj.tangent, axis=1, keepdims=True)
    n = np.column_stack([t[:, 1], -t[:, 0]])
    # Measured points in the reference frame move by x -> Rot(a) (x - c) + c + b; the rotation
    # centre c is their centroid, which keeps the angle and the shift uncorrelated.
    c = x[keep].sum(axis=0) / len(keep)
    rel = x - c
    jx = np.column_stack([-rel[:, 1], rel[:, 0]])  # d/da of Rot(a) rel at a = 0
    a_mat = np.column_stack([np.einsum("ij,ij->i", n, jx), n])[keep]
    resid = np.einsum("ij,ij->i", n, x - proj.foot)[keep]
    sol, *_ = np.linalg.lstsq(a_mat, -resid, rcond=None)
    rms = _rms(proj.distance, keep)
    scale = 1.0
    for _ in range(30):
        inc = rotation_matrix(scale * sol[0])
        # x_new = inc (x - c) + c + b with x = R^T (q - T)  =>  measured = R' x_ref + T'
        new_x = rel @ inc.T + c + scale * sol[1:]
        # reference -> measured: q = R (inc^T (x_new - c - b) + c) + T
        new_r = rotation @ inc.T
        new_t = translation + rotation @ (c - inc.T @ (c + scale * sol[1:]))
        new_proj = project_points(curve, new_x, initial=proj.u)
        new_keep = _kept(new_proj.distance, trim)
        new_rms = _rms(new_proj.distance, new_keep)
        if new_rms <= rms:
            break
        scale /= 2
    return new_r, new_t, new_x, new_proj, new_keep, new_rms


# --- the two steps together ---------------------------------------------------------------------


#: RMS (mm) above which :func:`register` restarts the precise step from the edge centres: far above
#: CMM noise and the change of shape between neighbouring sections of the presets (1-30 µm).
_RESTART_RMS = 0.05


def register(
    reference_curve: BSpline,
    reference_features,
    points2,
    measured_features,
    *,
    tol: Tolerances | None = None,
    method: IcpMethod | str = IcpMethod.POINT_TO_LINE,
    trim: float | None = None,
    robust_translation: bool = True,
) -> Registration:
    """Register a reference curve to the measured points of a defective section (paper 5.1 + 5.2).

    Parameters
    ----------
    reference_curve : BSpline
        The closed reference curve, in its own (reference) position.
    reference_features, measured_features : objects
        Features of the reference and of the defective section (``bladerepair.features``); any
        attribute may be None. Their ``centroid`` is used for the paper's translation when present,
        else the reference curve's area centroid and the mean of the measured points.
    points2 : (N, 2) float
        Sound measured points of the defective section.
    tol : Tolerances, optional
    method : IcpMethod
        Precise-step solver, see :func:`precise_register`.
    trim : float, optional
        Trimmed ICP fraction, see :func:`precise_register`.
    robust_translation : bool
        Refine the paper's centroid translation on the matched part (:func:`matched_translation`,
        default). With a gap on one side the paper's centroids are biased by millimetres; the
        matched part compares like with like: the measured points and the stretch of the
        reference they fall on.

    Returns
    -------
    Registration

    Raises
    ------
    RegistrationError
        No direction pair is found on both sections (the section is not repaired).

    Examples
    --------
    >>> from types import SimpleNamespace as F
    >>> from bladerepair.bspline import interpolate_closed
    >>> th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> ref = interpolate_closed(np.c_[20 * np.cos(th), 4 * np.sin(th) + 2 * np.cos(th) ** 2])
    >>> R, T = rotation_matrix(0.3), np.array([5.0, -1.0])
    >>> q = ref(np.linspace(0.1, 0.8, 40)) @ R.T + T  # 30 % of the section missing
    >>> mea = F(le_center=R @ [-20, 2] + T, te_center=R @ [20, 2] + T)
    >>> reg = register(ref, F(le_center=[-20, 2], te_center=[20, 2]), q, mea)
    >>> reg.coarse_pairs, bool(np.abs(reg.translation - T).max() < 1e-9)
    (('o1o2',), True)
    """
    tol = Tolerances() if tol is None else tol
    q = _as_points2(points2, "points2")
    g_ref = _vector(reference_features, "centroid")
    if g_ref is None:
        g_ref = curve_centroid(reference_curve)
    g_meas = _vector(measured_features, "centroid")
    if g_meas is None:
        g_meas = q.mean(axis=0)
    rotation, translation, pairs = coarse_register(
        reference_features, measured_features, g_ref, g_meas
    )
    coarse_deg = math.degrees(_angle_of(rotation))
    if robust_translation:
        translation = matched_translation(reference_curve, q, rotation, translation)
    reg = precise_register(
        reference_curve, q, R0=rotation, T0=translation, tol=tol, trim=trim, method=method
    )
    if reg.rms > _RESTART_RMS:
        # A gap can leave the matched-stretch translation millimetres off (measured: the turbine's
        # suction side with 16 % or more of the points missing, 6.7 mm), and ICP then settles in a
        # wrong minimum that still "converges". Restart from each edge centre found on both
        # sections (T = O_meas - R O_ref) and keep the smallest RMS.
        for name in ("le_center", "te_center"):
            o_ref, o_meas = _vector(reference_features, name), _vector(measured_features, name)
            if o_ref is None or o_meas is None:
                continue
            other = precise_register(reference_curve, q, R0=rotation, T0=o_meas - rotation @ o_ref,
                                     tol=tol, trim=trim, method=method)
            if other.rms < reg.rms:
                reg = other
    return Registration(
        rotation=reg.rotation,
        translation=reg.translation,
        rms=reg.rms,
        iterations=reg.iterations,
        converged=reg.converged,
        coarse_pairs=pairs,
        coarse_rotation_deg=coarse_deg,
    )


def matched_translation(
    curve: BSpline, points2, rotation, translation, *, iterations: int = _COARSE_TRANSLATION_ITERATIONS
) -> np.ndarray:
    """Coarse translation from the matched part of the reference, the rotation held fixed.

    The paper's step 2 compares the centroids of the whole reference and of the defective section,
    which a gap biases by millimetres (measured in the tests). Here the measured points are compared
    with the stretch of the reference they fall on: starting from ``translation``, Gauss-Newton
    steps on ``sum dist(R^T (q - T), curve)^2`` over T alone (point-to-line, the residual
    ``n . (x - foot)`` has gradient ``-R^T n`` in T). Plain matched-part centroids
    (``T = mean(q) - R mean(feet)``) converge too, but slowly where the points can slide along a
    flat side: a third of the bias is left after 8 iterations, against round-off here.

    Parameters
    ----------
    curve : BSpline
        Reference curve.
    points2 : (N, 2) float
        Measured points.
    rotation : (2, 2) float
    translation : (2,) float
        Start, e.g. the paper's centroid translation.

    Returns
    -------
    (2,) float
    """
    q = _as_points2(points2, "points2")
    r = np.asarray(rotation, dtype=np.float64)
    t = np.asarray(translation, dtype=np.float64).reshape(2)
    feet = None
    for _ in range(iterations):
        x = (q - t) @ r
        proj = project_points(curve, x, initial=feet)  # from the last feet (see _gauss_newton_step)
        feet = proj.u
        d = proj.tangent
        n = np.column_stack([d[:, 1], -d[:, 0]]) / np.linalg.norm(d, axis=1, keepdims=True)
        resid = np.einsum("ij,ij->i", n, x - proj.foot)
        # x = R^T (q - T): a step dT moves x by -R^T dT, the residual by -(R n) . dT
        step, *_ = np.linalg.lstsq(n @ r.T, resid, rcond=None)
        t = t + step
        if np.linalg.norm(step) < 1e-12:
            break
    return t
