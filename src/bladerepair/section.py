"""The blade frame and the closed four-part section.

One :class:`Frame` serves the whole blade: its ``axis`` is the stacking axis and ``e1``, ``e2``
span the section planes, so the 2D coordinates of different sections are comparable and a
registration between sections is a 2D rigid motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline
from scipy.linalg.lapack import dgeev
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from bladerepair._arrays import as_points2 as _as_points2
from bladerepair._arrays import frozen as _frozen
from bladerepair.bspline import (
    Projection,
    _clamped_pieces,
    arc_length,
    interpolate_closed,
    parameterize,
    project_points,
    sample_arc_length,
)
from bladerepair.errors import BladeRepairError, FitError, InputError
from bladerepair.tolerances import DEFAULT as DEFAULT_TOLERANCES
from bladerepair.tolerances import Tolerances

__all__ = [
    "PART_NAMES",
    "Circle",
    "Edge",
    "Ellipse",
    "Frame",
    "Section",
    "camber_fractions",
    "defect_gaps",
    "edge_shape",
    "find_gaps",
    "fit_circle",
    "fit_edge",
    "fit_ellipse",
    "fit_section",
    "nearest_intact",
    "order_points",
]


# --- Frame ---------------------------------------------------------------------------------------

#: Orthonormality tolerance of a Frame's axes: round-off of a few normalisations is ~1e-16.
_FRAME_ATOL = 1e-9


def _unit3(vector, name: str) -> np.ndarray:
    """``vector`` as a (3,) float64 unit vector; ValueError if it is not 3 finite, nonzero numbers."""
    v = np.asarray(vector, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    largest = float(np.max(np.abs(v)))
    if largest == 0.0:
        raise ValueError(f"{name} must not be the zero vector")
    v = v / largest  # scaled first, so that squaring cannot overflow
    return v / np.linalg.norm(v)


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """The blade frame: the stacking axis and two in-plane axes, right-handed.

    Attributes
    ----------
    axis : (3,) float
        Unit stacking axis; a section is a plane ``axis . p = height``.
    e1, e2 : (3,) float
        Unit in-plane axes with ``e1 x e2 = axis``. The 2D coordinates of a point are
        ``(e1 . p, e2 . p)``.

    The constructor checks that the three vectors are an orthonormal right-handed basis (to 1e-9)
    and stores read-only float64 copies. Use :meth:`from_axis` to build one from the axis alone.

    Examples
    --------
    >>> frame = Frame.from_axis((0, 0, 1))
    >>> frame.e1.tolist(), frame.e2.tolist()
    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    >>> uv, height = frame.to_plane([[1.0, 2.0, 3.0]])
    >>> uv.tolist(), height.tolist()
    ([[1.0, 2.0]], [3.0])
    """

    axis: np.ndarray
    e1: np.ndarray
    e2: np.ndarray

    def __post_init__(self) -> None:
        vectors = {}
        for name in ("axis", "e1", "e2"):
            v = np.array(getattr(self, name), dtype=np.float64)  # a copy: the caller keeps theirs
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"Frame.{name} must be 3 finite numbers, got {v.tolist()}")
            vectors[name] = v
        basis = np.stack([vectors["e1"], vectors["e2"], vectors["axis"]])
        if not np.allclose(basis @ basis.T, np.eye(3), rtol=0.0, atol=_FRAME_ATOL):
            raise ValueError("Frame axes must be orthonormal unit vectors")
        if np.linalg.det(basis) < 0.0:
            raise ValueError("Frame must be right-handed: e1 x e2 = axis")
        for name, v in vectors.items():
            object.__setattr__(self, name, _frozen(v))

    @classmethod
    def from_axis(cls, axis=(0.0, 0.0, 1.0)) -> Frame:
        """The frame of a stacking axis, in-plane axes chosen deterministically.

        ``e1``, ``e2`` are the images of +x, +y under the smallest rotation that takes +z onto
        ``axis`` (Rodrigues). So +z gives exactly e1 = +x, e2 = +y, an axis tilted slightly
        from +z gives in-plane axes tilted slightly from +x, +y, and the choice is continuous in
        ``axis`` everywhere except at -z, where the rotation is not unique and we take the half
        turn about +x (e1 = +x, e2 = -y). Examples: +x gives e1 = -z, e2 = +y; +y gives e1 = +x,
        e2 = -z.

        Parameters
        ----------
        axis : (3,) float
            Stacking direction, any nonzero length; it is normalised.

        Returns
        -------
        Frame

        Raises
        ------
        ValueError
            If ``axis`` is not 3 finite numbers or is the zero vector.
        """
        a = _unit3(axis, "axis")
        ax, ay, az = a
        r2 = ax * ax + ay * ay
        if r2 == 0.0:  # exactly +z or -z
            e1 = np.array([1.0, 0.0, 0.0])
        else:
            # R x = x + (z x a) x x + ... = (1 - ax^2 / (1 + az), -ax ay / (1 + az), -ax).
            # 1 + az = r2 / (1 - az) avoids the cancellation near -z.
            one_plus_az = 1.0 + az if az >= 0.0 else r2 / (1.0 - az)
            e1 = np.array([1.0 - ax * ax / one_plus_az, -ax * ay / one_plus_az, -ax])
        e1 = e1 - (e1 @ a) * a  # re-orthogonalise against round-off
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        return cls(axis=a, e1=e1, e2=e2)

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) float: rows ``e1``, ``e2``, ``axis``; maps global coordinates to (u, v, height)."""
        return np.stack([self.e1, self.e2, self.axis])

    def to_plane(self, points3) -> tuple[np.ndarray, np.ndarray]:
        """In-plane coordinates and heights of 3D points.

        Parameters
        ----------
        points3 : (N, 3) float

        Returns
        -------
        uv : (N, 2) float
            ``(e1 . p, e2 . p)``.
        height : (N,) float
            ``axis . p``.
        """
        p = _as_array(points3, 3, "points3")
        uvh = p @ self.matrix.T
        return uvh[:, :2], uvh[:, 2]

    def to_3d(self, uv, height) -> np.ndarray:
        """3D points from in-plane coordinates and heights: ``u e1 + v e2 + height axis``.

        Parameters
        ----------
        uv : (N, 2) float
        height : float or (N,) float
            One height for all points (a section plane) or one per point.

        Returns
        -------
        (N, 3) float
        """
        q = _as_array(uv, 2, "uv")
        h = np.asarray(height, dtype=np.float64)
        if h.ndim == 0:
            h = np.full(len(q), float(h))
        elif h.shape != (len(q),):
            raise ValueError(f"height must be a scalar or have shape ({len(q)},), got {h.shape}")
        return q @ self.matrix[:2] + h[:, None] * self.axis

    def to_3d_vectors(self, vectors2) -> np.ndarray:
        """3D directions of in-plane vectors (tangents, normals): ``a e1 + b e2``.

        Parameters
        ----------
        vectors2 : (N, 2) float

        Returns
        -------
        (N, 3) float
        """
        return _as_array(vectors2, 2, "vectors2") @ self.matrix[:2]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Frame):
            return NotImplemented
        return bool(
            np.array_equal(self.axis, other.axis)
            and np.array_equal(self.e1, other.e1)
            and np.array_equal(self.e2, other.e2)
        )

    def __hash__(self) -> int:
        return hash((tuple(self.axis.tolist()), tuple(self.e1.tolist()), tuple(self.e2.tolist())))

    def __repr__(self) -> str:
        def fmt(v: np.ndarray) -> str:
            return "(" + ", ".join(f"{x + 0.0:.6g}" for x in v) + ")"  # + 0.0: no "-0"

        return f"Frame(axis={fmt(self.axis)}, e1={fmt(self.e1)}, e2={fmt(self.e2)})"


def _as_array(x, width: int, name: str) -> np.ndarray:
    """``x`` as a float64 (N, width) array; ValueError naming ``name`` otherwise."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}), got {a.shape}")
    return a


# --- end of Frame --------------------------------------------------------------------------------


# --- Section (section engineer) ------------------------------------------------------------------
#
# From the unordered points of one section to the closed four-part curve of the paper (section 3):
#
# 1. ``order_points``: order the points round the section (any input row order). The points are
#    mapped to "camber coordinates" (t, d) -- arc length along a smooth rough camber line (the
#    spine) and signed distance from it -- and the order is the shortest *bitonic* tour in those
#    coordinates (Bentley's dynamic programme): one path from the leading end to the trailing end
#    along one side, back along the other. Unbending the blade first is what makes the shortest tour
#    the right one on thin trailing edges (sides 0.3 mm apart, points 2 mm apart along them), on
#    sections cambered by 100 degrees and more (not star-shaped about any point) and across gaps.
# 2. ``fit_section``: one closed periodic quintic through the ordered points (``bspline``), then the
#    leading and trailing edges: each edge is the run of points round its nose that lie on one conic
#    (circle or ellipse) within tolerance; the four joins are the data points that end those runs.
# 3. ``Section``: the closed curve and its joins; ``part(name)`` is the paper's open quintic of a
#    part, equal to the closed curve's piece (uniqueness of the interpolant in that spline space).

#: Order of the parts in ``Section.part_names``: the sides take their names from the geometry.
LEADING_EDGE, TRAILING_EDGE, SUCTION, PRESSURE = "leading_edge", "trailing_edge", "suction", "pressure"
PART_NAMES = (LEADING_EDGE, SUCTION, TRAILING_EDGE, PRESSURE)

#: Fewest points of a section: at least 3 on each edge arc and 2 more on each side.
MIN_SECTION_POINTS = 10

#: A point belongs to an edge when its distance from the edge's conic is below
#: ``max(EDGE_TOLERANCE, EDGE_NOISE_FACTOR * rms)`` (mm), rms being the conic fit's residual. The
#: first side point past a tangent join lies ``s^2 (1/r - kappa_side) / 2`` off the continued edge
#: (s its distance from the join): 0.5 mm for s = 1 mm, r = 0.5 mm, and still 25 µm at s = 0.1 mm,
#: so 20 µm separates edge from side for every CMM spacing above 0.1 mm, while a 1 µm probe noise
#: (rms ~ 1 µm) stays far below it.
EDGE_TOLERANCE = 0.005
EDGE_NOISE_FACTOR = 5.0
#: An edge run never takes more than this fraction of the section's points, nor points farther
#: from its nose than this fraction of the camber length (a circular leading edge tangent to thick
#: sides reaches ~15 %; the synthetic presets' edges 2-7 %).
_EDGE_MAX_FRACTION = 0.45
_EDGE_MAX_DEPTH = 0.2
#: A step between consecutive points is a gap when it exceeds this many times the larger of the
#: median steps just before and just after it (``find_gaps``).
GAP_FACTOR = 3.0
_GAP_WINDOW = 4
#: A step that skips an edge's nose is short (about the local thickness, which may be less than
#: the side spacing) but turns the outline by most of 180 degrees at its two ends. It is a gap from
#: half the local spacing when that turning exceeds 120 degrees: an edge arc sampled by 5 points
#: turns 90 degrees per step, by 7 points (the synthetic CMM's fewest) 60, and its steps are far
#: shorter than the sides'.
_GAP_NOSE_FACTOR = 0.5
_GAP_NOSE_TURN = 2 * np.pi / 3


def _signed_area(p: np.ndarray) -> float:
    """Signed area of the closed polygon p (> 0 counter-clockwise), shoelace formula."""
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


# --- ordering ------------------------------------------------------------------------------------

#: Nodes of the spine polyline. The spine is a cubic, so 96 nodes follow it to ~1e-4 of its length.
_SPINE_NODES = 96
#: The cubic's basis [s^3, s^2, s, 1] at the nodes (evenly spaced in s over [0, 1]).
_SPINE_BASIS = np.vander(np.linspace(0.0, 1.0, _SPINE_NODES), 4)


def _farthest_pair(p: np.ndarray) -> tuple[int, int]:
    """Indices of the two points farthest apart (the diameter; ends of a blade section)."""
    try:
        hull = ConvexHull(p).vertices
    except QhullError:
        raise InputError("the section's points are collinear or coincide: not a closed section") from None
    h = p[hull]
    d2 = np.sum((h[:, None, :] - h[None, :, :]) ** 2, axis=-1)
    i, j = np.unravel_index(int(np.argmax(d2)), d2.shape)
    return int(hull[i]), int(hull[j])


def _geodesic_fraction(p: np.ndarray, a: int, b: int) -> np.ndarray:
    """tau = g_a / (g_a + g_b): graph-geodesic position between the ends a and b (kNN graph).

    Geodesics follow the blade whatever its camber, so tau is a first coordinate along it where
    any straight line fails (a section cambered by 100 degrees wraps round its own chord).
    """
    m = len(p)
    k = min(8, m - 1)
    dist, nb = cKDTree(p).query(p, k + 1)
    # The undirected kNN graph as a symmetric CSR matrix, each edge both ways once (the neighbour
    # relation need not be symmetric; its distances are): scipy's directed shortest paths on it
    # cost a third of its undirected ones, which transpose the graph on every call.
    rows = np.repeat(np.arange(m), k)
    cols = nb[:, 1:].ravel()
    key, first = np.unique(np.concatenate([rows * m + cols, cols * m + rows]), return_index=True)
    graph = csr_matrix((np.tile(dist[:, 1:].ravel(), 2)[first], key % m,
                        np.searchsorted(key // m, np.arange(m + 1))), shape=(m, m))
    g = dijkstra(graph, indices=[a, b])
    if np.isinf(g).any():  # clusters (some point unreachable): join them by the MST
        mst = minimum_spanning_tree(_delaunay_lengths(p))
        g = dijkstra(graph.maximum(mst).maximum(mst.T), indices=[a, b])
    return g[0] / (g[0] + g[1])


def _delaunay_lengths(p: np.ndarray) -> csr_matrix:
    """The edges of the Delaunay triangulation of p with their lengths, a sparse (m, m) matrix:
    the Euclidean minimum spanning tree is among them, so its MST is that of all the pairwise
    distances, without their m x m matrix (1.2 GB at 5000 points). The dense matrix where the
    triangulation fails (the points on one line)."""
    m = len(p)
    try:
        simplices = Delaunay(p).simplices
    except QhullError:
        return csr_matrix(np.linalg.norm(p[:, None] - p[None], axis=-1))
    i = simplices[:, [0, 1, 2]].ravel()
    j = simplices[:, [1, 2, 0]].ravel()
    i, j = np.minimum(i, j), np.maximum(i, j)
    key = np.unique(i * m + j)
    i, j = key // m, key % m
    return csr_matrix((np.linalg.norm(p[i] - p[j], axis=1), (i, j)), shape=(m, m))


def _cubics_through(s: np.ndarray, values: np.ndarray, ends: np.ndarray,
                    counts: np.ndarray) -> np.ndarray:
    """Spines (S, _SPINE_NODES, 2): per row r, the least-squares cubic in s in [0, 1] through
    the first ``counts[r]`` of ``values`` (S, K, 2) that (nearly) passes through the two
    ``ends[r]`` (weight 100).

    A cubic cannot wiggle: both sides stay monotone along it, which is all the bitonic tour
    needs. The fits are ``np.linalg.lstsq``'s one row at a time: a stacked solve would see the
    padding, and a section's last bits would change with the stack it is in.
    """
    rows = np.arange(len(s))
    w = np.ones(s.shape)
    w[rows, ends[:, 0]] = 100.0
    w[rows, ends[:, 1]] = 100.0
    design = np.vander(s.ravel(), 4).reshape(s.shape + (4,)) * w[..., None]
    rhs = values * w[..., None]
    coef = np.stack([np.linalg.lstsq(a[:c], b[:c], rcond=None)[0]
                     for a, b, c in zip(design, rhs, counts, strict=True)])
    return _SPINE_BASIS @ coef


def _polyline(spine: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(segments (..., k, 2), their lengths (..., k), arc length at the nodes (..., k + 1)) of a
    polyline (..., k + 1, 2), or of a stack of them."""
    seg = np.diff(spine, axis=-2)
    length = np.linalg.norm(seg, axis=-1)
    cum = np.cumsum(length, axis=-1)
    return seg, length, np.concatenate([np.zeros(cum.shape[:-1] + (1,)), cum], axis=-1)


def _camber_coordinates(p: np.ndarray, spine: np.ndarray,
                        polyline=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, d, length): arc length along the spine polyline (extended past its ends along the end
    tangents) and signed distance from it (left of the spine direction > 0). ``polyline``:
    ``_polyline(spine)`` when the caller has it.

    ``p`` (..., N, 2) and ``spine`` (..., K, 2) may be stacks (sections padded to N points, each
    with its spine): every point's coordinates are computed alone, from elementwise operations
    and reductions over the nodes, so a section's values do not depend on the stack it is in.
    """
    seg, length, cum = _polyline(spine) if polyline is None else polyline
    tangent = seg / length[..., None]
    k = seg.shape[-2]

    def at(a, i):  # a[..., i, :] for node indices i (..., N, c): (..., N, c, a's width)
        return np.take_along_axis(a, i.reshape(*i.shape[:-2], -1)[..., None], axis=-2).reshape(
            *i.shape, a.shape[-1])

    # the nearest polyline node (by brute force: 96 nodes, faster than building a tree), then
    # the segments either side of it
    node = np.argmin((p[..., :, None, 0] - spine[..., None, :, 0]) ** 2
                     + (p[..., :, None, 1] - spine[..., None, :, 1]) ** 2, axis=-1)
    cand = np.stack([np.maximum(node - 1, 0), np.minimum(node, k - 1)], axis=-1)  # node <= k
    rel = p[..., :, None, :] - at(spine, cand)  # (..., N, 2 candidates, 2)
    sc = at(seg, cand)
    lc = at(length[..., None], cand)[..., 0]
    w = (rel[..., 0] * sc[..., 0] + rel[..., 1] * sc[..., 1]) / lc ** 2
    wc = np.clip(w, 0.0, 1.0)
    diff = rel - wc[..., None] * sc
    pick = np.argmin(diff[..., 0] ** 2 + diff[..., 1] ** 2, axis=-1)[..., None]
    j = np.take_along_axis(cand, pick, axis=-1)[..., 0]
    wj = np.take_along_axis(w, pick, axis=-1)[..., 0]
    extended = ((j == 0) & (wj < 0)) | ((j == k - 1) & (wj > 1))
    wj = np.where(extended, wj, np.take_along_axis(wc, pick, axis=-1)[..., 0])
    r = np.take_along_axis(rel, pick[..., None], axis=-2)[..., 0, :]
    tj = at(tangent, j[..., None])[..., 0, :]
    d = tj[..., 0] * r[..., 1] - tj[..., 1] * r[..., 0]
    t = np.take_along_axis(cum, j, axis=-1) + wj * np.take_along_axis(length, j, axis=-1)
    return t, d, cum[..., -1]


def _interp_rows(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(x[s], xp[s], fp[s, :, e])`` of every row s and column e at once, by
    np.interp's own arithmetic (so bit for bit): x (S, C), xp (S, K) strictly increasing,
    fp (S, K, d); returns (S, C, d)."""
    k = xp.shape[1]
    j = np.sum(xp[:, None, :] <= x[..., None], axis=-1) - 1  # the last node at or left of x
    lo = np.clip(j, 0, k - 2)
    x0 = np.take_along_axis(xp, lo, axis=1)
    f0 = np.take_along_axis(fp, lo[..., None], axis=1)
    slope = ((np.take_along_axis(fp, lo[..., None] + 1, axis=1) - f0)
             / (np.take_along_axis(xp, lo + 1, axis=1) - x0)[..., None])
    # np.interp takes a node's value at the node, before the first and past the last
    at_node = np.take_along_axis(fp, np.clip(j, 0, k - 1)[..., None], axis=1)
    return np.where(((j < 0) | (j == k - 1) | (x == x0))[..., None], at_node,
                    slope * (x - x0)[..., None] + f0)


def _slab_midpoints(spine: np.ndarray, polyline, camber, valid: np.ndarray,
                    n_slabs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of the midlines of S sections: in slabs across each spine, the middle of the
    extreme offsets.

    ``spine`` (S, K, 2) are the spines and ``polyline`` their ``_polyline``, ``camber`` the
    ``_camber_coordinates`` of the points padded to (S, N) (``valid`` their mask), ``n_slabs``
    (S,) each section's number of slabs. Returns (points (S, max n_slabs, 2), ok (S, max
    n_slabs)): slab j of section s gives a point where ``ok[s, j]``. The middle of the extremes
    does not depend on how many points each side has. A slab whose offsets form one cluster (a
    gap has removed the other side there) gives no point, nor do the two end slabs (they cut
    the edges obliquely; the ends are fixed anyway).
    """
    seg, _, cum = polyline
    t, d, total = camber
    n_sec, width = len(t), int(n_slabs.max())
    sections = np.arange(n_sec)
    # each section's np.linspace(0, total, n_slabs + 1) (the same products), +inf past its end
    j = np.arange(width + 1)
    edges = np.where(j <= n_slabs[:, None], j * (total / n_slabs)[:, None], np.inf)
    edges[sections, n_slabs] = total
    sec, point = np.nonzero(valid & (t > 0) & (t < total[:, None]))
    ds = d[sec, point]
    # searchsorted(edges, t, "right") - 1 in the section's slabs, numbered on across sections
    slab = (np.clip(np.sum(edges[sec] <= t[sec, point][:, None], axis=1) - 1, 0, n_slabs[sec] - 1)
            + sec * width)
    n_all = n_sec * width
    # per slab, from the offsets sorted by (slab, offset): the extremes are each run's ends and
    # the widest gap between two offsets the largest step inside a run
    count = np.bincount(slab, minlength=n_all)
    order = np.lexsort((ds, slab))
    so, do = slab[order], ds[order]
    dmax = np.full(n_all, -np.inf)
    dmin = np.full(n_all, np.inf)
    same = so[1:] == so[:-1]
    widest = np.zeros(n_all)
    if len(so):
        first = np.flatnonzero(np.concatenate([[True], ~same]))
        dmin[so[first]] = do[first]
        dmax[so[first]] = do[np.concatenate([first[1:], [len(so)]]) - 1]
        if same.any():
            step = np.where(same, np.diff(do), 0.0)  # 0 between runs: offsets' gaps are >= 0
            starts = first[first < len(step)]  # the runs of step (of so[:-1])
            widest[so[starts]] = np.maximum.reduceat(step, starts)
    count, dmin, dmax, widest = (a.reshape(n_sec, width) for a in (count, dmin, dmax, widest))
    ok = count >= 2
    ok[:, 0] = False
    ok[sections, n_slabs - 1] = False
    ok &= (count < 3) | (widest >= 0.5 * np.where(ok, dmax - dmin, 0.0))
    centre = np.where(ok, (edges[:, :-1] + edges[:, 1:]) / 2, 0.0)
    base = _interp_rows(centre, cum, spine)
    tan = _interp_rows(centre, (cum[:, :-1] + cum[:, 1:]) / 2, seg)
    tan /= np.linalg.norm(tan, axis=-1)[..., None]
    normal = np.stack([-tan[..., 1], tan[..., 0]], axis=-1)
    middle = np.zeros(ok.shape)
    middle[ok] = (dmax[ok] + dmin[ok]) / 2
    return base + middle[..., None] * normal, ok


def _spine(p: np.ndarray) -> np.ndarray:
    """A rough camber line from one end of the section to the other, (_SPINE_NODES, 2)."""
    ends = _farthest_pair(p)
    return _spines(p[None], np.array([len(p)]), np.array([ends]),
                   [_geodesic_fraction(p, *ends)])[0]


def _spines(pad: np.ndarray, sizes: np.ndarray, ends: np.ndarray, fractions: list) -> np.ndarray:
    """The rough camber lines (S, _SPINE_NODES, 2) of S sections: points padded to (S, M, 2)
    (``_padded``), their sizes, ``_farthest_pair`` ends (S, 2) and ``_geodesic_fraction``s.

    The cubic in the fractions, refined twice by its midline (``order_points``, Notes 1-2). Every
    step treats each section alone (elementwise operations, reductions within a section, one
    fit a section), so a section's spine does not depend on the stack it is in.
    """
    tau = np.zeros(pad.shape[:2])
    tau[np.arange(pad.shape[1]) < sizes[:, None]] = np.concatenate(fractions)
    spines = _cubics_through(tau, pad, ends, sizes)
    for _ in range(2):
        polyline = _polyline(spines)
        spines = _midline_spines(pad, sizes, ends, spines, polyline,
                                 _camber_coordinates(pad, spines, polyline))
    return spines


def _midline_spines(pad: np.ndarray, sizes: np.ndarray, ends: np.ndarray, spines: np.ndarray,
                    polyline, camber) -> np.ndarray:
    """The next spines: per section, the cubic through its end points and the slab midpoints
    of its spine (``polyline`` and ``camber``: the spines' ``_polyline`` and the padded points'
    ``_camber_coordinates``)."""
    n_sec = len(pad)
    rows = np.arange(n_sec)
    valid = np.arange(pad.shape[1]) < sizes[:, None]
    mids, ok = _slab_midpoints(spines, polyline, camber, valid, np.clip(sizes // 5, 6, 30))
    # the nodes, first in each row: end a, the midpoints in slab order, end b
    inner = ok.sum(axis=1)
    nodes = np.zeros((n_sec, mids.shape[1] + 2, 2))
    nodes[:, 0] = pad[rows, ends[:, 0]]
    nodes[:, 1:-1] = np.take_along_axis(mids, np.argsort(~ok, axis=1, kind="stable")[..., None],
                                        axis=1)
    nodes[rows, inner + 1] = pad[rows, ends[:, 1]]
    last = inner + 1
    step = np.linalg.norm(np.diff(nodes, axis=1), axis=-1)
    step[np.arange(step.shape[1]) >= last[:, None]] = 0.0  # past end b
    s = np.concatenate([np.zeros((n_sec, 1)), np.cumsum(step, axis=1)], axis=1)
    return _cubics_through(s / s[rows, last][:, None], nodes,
                           np.stack([np.zeros_like(last), last], axis=1), last + 1)


def _bitonic_tour(t: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Shortest bitonic tour (Bentley; Cormen et al., problem 15-3) of points sorted by t.

    B(i, j), i < j, is the shortest pair of t-monotone paths that cover points 0..j and end at i and
    j. With S the running length of the path through consecutive points, B(i, j) = C(i) + S(j) -
    S(i + 1) for i < j - 1, so only C(j - 1) = B(j - 1, j) = min_k B(k, j - 1) + |p_k p_j| is new at
    each j: one vector minimum per point, O(m^2) work in all.

    Returns
    -------
    (m,) int
        The tour as indices into the sorted points, starting at 0.
    """
    m = len(t)
    pts = np.column_stack([t, d])
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    run = np.concatenate([[0.0], np.cumsum(step)])  # S(j): length of the path 0 -> 1 -> ... -> j
    # one vector minimum a point, over the lengths from it to the points before it (a row at a
    # time: the whole matrix of a densely scanned section, 5000 points, took 1.3 GB)
    e = np.empty(m)  # E(k) = C(k) - S(k + 1)
    choice = [0] * m
    e[0] = step[0] - run[1]  # C(0) = B(0, 1) = |p0 p1|
    runs = run.tolist()
    for j in range(2, m):
        cand = e[: j - 1] + np.hypot(t[j] - t[: j - 1], d[j] - d[: j - 1])
        k = int(cand.argmin())
        choice[j] = k
        e[j - 1] = runs[j - 1] + float(cand[k]) - runs[j]
    # walk back from the state (m - 2, m - 1), closed by the edge between them (plain lists:
    # element access on arrays costs more than the arithmetic here)
    nxt = [[-1, -1] for _ in range(m)]
    fill = [0] * m

    def link(u: int, v: int) -> None:
        nxt[u][fill[u]] = v
        nxt[v][fill[v]] = u
        fill[u] += 1
        fill[v] += 1

    link(m - 2, m - 1)
    i, j = m - 2, m - 1
    while j > 1:
        if i == j - 1:
            k = choice[j]
            link(k, j)
            i, j = k, j - 1
        else:
            link(j - 1, j)
            j -= 1
    link(0, 1)
    tour = [0, nxt[0][0]]
    for _ in range(2, m):
        a, b = nxt[tour[-1]]
        tour.append(a if a != tour[-2] else b)
    return np.array(tour, dtype=np.int64)


def _crossings(p: np.ndarray, skip=()) -> list[tuple[int, int]]:
    """Pairs of non-adjacent edges (i, i+1), (j, j+1) of the closed polygon p that cross.

    Edges listed in ``skip`` (by their first index) are left out: a gap's bridging edge may cut
    across the section without the order being wrong.
    """
    m = len(p)
    q = np.roll(p, -1, axis=0)
    keep = np.ones(m, bool)
    keep[list(skip)] = False
    idx = np.flatnonzero(keep)
    if idx.size < 3:
        return []
    length = np.linalg.norm(q[idx] - p[idx], axis=1)
    pairs = cKDTree((p[idx] + q[idx]) / 2).query_pairs(float(length.max()) * (1 + 1e-9),
                                                        output_type="ndarray")
    if pairs.size == 0:
        return []
    i, j, cross = _crossing_pairs(p, q, idx[pairs[:, 0]], idx[pairs[:, 1]])
    return [(int(x), int(y)) for x, y in zip(i[cross], j[cross], strict=True)]


def _crosses(ordered: np.ndarray, sizes: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """(S,) bool: whether ``_crossings`` finds a crossing in each of S padded ordered polygons
    (S, M, 2), the steps where ``gap`` (S, M) left out. The candidates are the edge pairs whose
    extents overlap (:func:`_overlapping_pairs`, a few per section), a superset of the crossing
    pairs as ``_crossings``'s are: the same answers."""
    out = np.zeros(len(sizes), bool)
    for s, m in enumerate(sizes.tolist()):
        p = ordered[s, :m]
        q = np.roll(p, -1, axis=0)
        idx = np.flatnonzero(~gap[s, :m])
        if idx.size >= 3:  # _crossings's fewest edges
            a, b = _overlapping_pairs(p[idx], q[idx])
            out[s] = _crossing_pairs(p, q, idx[a], idx[b])[2].any()
    return out


def _overlapping_pairs(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (i, j) of the closed polygon's edges p[i] -> q[i] that may cross properly (a
    superset of those that do): along the longer axis, one edge starts before the other ends
    (taken in the order of their starts), and their ranges across it overlap.

    A proper crossing is inside both edges: inside both open ranges along the axis, or, for an
    edge perpendicular to it, at its place inside the other's open range; so no such pair is
    missed, and consecutive edges of a stretch monotone along the axis (they only touch) are no
    candidates. A blade section's polygon (two such stretches, nose to nose) leaves a few pairs
    at the noses. A sweep, vectorised.
    """
    along = int(np.ptp(p[:, 1]) > np.ptp(p[:, 0]))
    lo, hi = np.minimum(p[:, along], q[:, along]), np.maximum(p[:, along], q[:, along])
    order = np.argsort(lo, kind="stable")  # timsort: a merge of the few monotone stretches
    lo_sorted = lo[order]
    start = np.arange(1, len(lo) + 1)  # each edge pairs with the next ones starting before its end
    # (none for an edge perpendicular to the axis where the next ones start)
    count = np.maximum(np.searchsorted(lo_sorted, hi[order], side="left") - start, 0)
    a = np.repeat(np.arange(len(lo)), count)
    b = np.arange(len(a)) + np.repeat(start - (np.cumsum(count) - count), count)
    i, j = order[a], order[b]
    y_lo = np.minimum(p[:, 1 - along], q[:, 1 - along])
    y_hi = np.maximum(p[:, 1 - along], q[:, 1 - along])
    keep = (y_lo[i] <= y_hi[j]) & (y_lo[j] <= y_hi[i])
    return i[keep], j[keep]


def _crossing_pairs(p: np.ndarray, q: np.ndarray, i: np.ndarray, j: np.ndarray,
                    size=None) -> tuple:
    """The non-adjacent pairs among the closed polygon's edge pairs (p[i] -> q[i], p[j] -> q[j])
    and whether each crosses properly (symmetric in i and j): the test of :func:`_crossings`
    and of ``checks.curve_crossing``. ``size``: the polygon's number of edges (default len(p)),
    or one per pair when p and q stack several polygons (i, j indices into the stack)."""
    apart = np.abs(i - j)
    keep = (apart > 1) & (apart < (len(p) if size is None else size) - 1)
    i, j = i[keep], j[keep]

    def orient(a, b, c):
        return np.sign((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                       - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))

    a, b, c, d = p[i], q[i], p[j], q[j]
    return i, j, (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)


#: Orderings of recent point sets, by content (read-only arrays): the outlier check, the input
#: checks and the repair each order the same sections (the same arrays from ``Frame.to_plane``),
#: and ordering is a third of a repair's time.
_ORDER_CACHE: dict = {}
_ORDER_CACHE_SIZE = 512


def _order(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(index, spine, t): the counter-clockwise order, the rough camber line, and each ordered
    point's arc-length coordinate along it (extended past its ends). Read-only arrays, cached by
    the points' values (``_order_sections`` fills the cache for many sections at once)."""
    hit = _ORDER_CACHE.get(_order_key(p))
    if hit is not None:
        return hit
    return _remember(p, _order_points(p))


def _order_key(p: np.ndarray) -> tuple:
    return p.shape, p.dtype.str, p.tobytes()


def _remember(p: np.ndarray, result: tuple) -> tuple:
    """``result``, made read-only and cached as the ordering of p."""
    for a in result:
        a.flags.writeable = False
    if len(_ORDER_CACHE) >= _ORDER_CACHE_SIZE:
        _ORDER_CACHE.pop(next(iter(_ORDER_CACHE)), None)
    _ORDER_CACHE[_order_key(p)] = result
    return result


def _order_points(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_order` without the cache: the steps of ``_order_sections``'s batches, on a batch
    of one (the kNN graph by a KD-tree, which also takes ties and clusters)."""
    m = len(p)
    if m < 4:
        raise InputError(f"a closed section needs at least 4 points, got {m}")
    ends = _farthest_pair(p)
    return _raised(_tours(p[None], np.array([m]), np.array([ends]),
                          [_geodesic_fraction(p, *ends)])[0])


def _tours(pad: np.ndarray, sizes: np.ndarray, ends: np.ndarray, fractions: list) -> list:
    """``_order_points`` of S sections from their ends and geodesic fractions (as ``_spines``
    takes them): per section its result, or the FitError it raises."""
    valid = np.arange(pad.shape[1]) < sizes[:, None]
    spines = _spines(pad, sizes, ends, fractions)
    t, d, _ = _camber_coordinates(pad, spines)
    by_t = np.argsort(np.where(valid, t, np.inf), axis=1, kind="stable")
    if len(pad) == 1:  # the scalar programme: a third of the stacked one's time on one row
        tours = _bitonic_tour(t[0, by_t[0]], d[0, by_t[0]])[None]
    else:
        tours = _bitonic_tours(np.where(valid, np.take_along_axis(t, by_t, axis=1), 0.0),
                               np.where(valid, np.take_along_axis(d, by_t, axis=1), 0.0), sizes)
    return _checked_tours(pad, sizes, np.take_along_axis(by_t, tours, axis=1), spines, t)


def _checked_tours(pad: np.ndarray, sizes: np.ndarray, index: np.ndarray, spines: np.ndarray,
                   t: np.ndarray) -> list:
    """``_order``'s results from the bitonic tours ``index`` (S, M) of padded sections: each
    turned counter-clockwise, swapped neighbours put back; in its place, a FitError for a
    polygon that crosses itself away from its gaps."""
    n_sec, width = index.shape
    rows = np.arange(n_sec)[:, None]
    pos = np.arange(width)
    ordered = pad[rows, index]
    q = ordered[rows, np.mod(pos + 1, sizes[:, None])]
    area = np.where(pos < sizes[:, None], ordered[..., 0] * q[..., 1] - q[..., 0] * ordered[..., 1],
                    0.0).sum(axis=1)  # twice the signed area
    # a clockwise tour reversed, its first point kept first
    index = np.where((area < 0)[:, None], index[rows, np.mod(-pos, sizes[:, None])], index)
    index = _untangle(pad, index, sizes)
    ordered = pad[rows, index]
    gap = _gap_mask(ordered, sizes)
    crossed = _crosses(ordered, sizes, gap)
    out = []
    for s, m in enumerate(sizes.tolist()):
        if not crossed[s]:
            out.append((index[s, :m].copy(), spines[s].copy(), t[s, index[s, :m]]))
            continue
        o = ordered[s, :m]
        i, j = _crossings(o, skip=np.flatnonzero(gap[s, :m]))[0]
        out.append(FitError(
            f"cannot order the section's {m} points: the ordered polygon crosses itself "
            f"(edge {i}-{(i + 1) % m} crosses edge {j}-{(j + 1) % m} near "
            f"({o[i, 0]:.4g}, {o[i, 1]:.4g})); the section is too sparsely sampled "
            "for its thickness there"
        ))
    return out



#: Sections of at most this many points are ordered together by ``_order_sections`` (on padded
#: (sections, points, points) arrays); larger ones one by one.
_BATCH_MAX_POINTS = 300
#: Largest padded (sections, points, points) array of a batch: 8 MB of floats.
_BATCH_ENTRIES = 2**20


def _order_sections(points_list) -> list:
    """``_order`` of many sections at once, each result cached as ``_order`` caches it.

    Parameters
    ----------
    points_list : sequence of (m, 2) float
        The points of each section in its plane (as given to ``order_points``).

    Returns
    -------
    list
        Per section, what ``_order(_as_points2(points))`` returns, or the exception it raises
        (nothing is cached for that section).

    Notes
    -----
    The steps of ``_order_points`` run for all sections together where a section's numbers do
    not depend on the others (elementwise operations on padded arrays, one kNN graph and one
    Dijkstra call for all; ``_order_points`` is the same steps on a batch of one): the results
    are bit for bit those of ``_order``. The convex hull and the cubic fits stay per section;
    a section with fewer than 10 or more than ``_BATCH_MAX_POINTS`` points, ties at its 8th
    neighbour, a disconnected kNN graph or a collinear hull is ordered by ``_order`` itself.
    """
    results = [None] * len(points_list)
    batched, single = [], []
    for n, points in enumerate(points_list):
        try:
            p = _as_points2(points, "points2")
        except BladeRepairError as error:
            results[n] = error
            continue
        hit = _ORDER_CACHE.get(_order_key(p))
        if hit is not None:
            results[n] = hit
        else:  # 10 points at least: 8 neighbours and a 9th to tell ties
            (batched if 10 <= len(p) <= _BATCH_MAX_POINTS else single).append((n, p))
    # by size, in batches of a bounded padded (sections, points, points) array
    batched.sort(key=lambda item: len(item[1]))
    while batched:
        count = 1
        while count < len(batched) and (count + 1) * len(batched[count][1]) ** 2 <= _BATCH_ENTRIES:
            count += 1
        chunk, batched = batched[:count], batched[count:]
        for (n, p), result in zip(chunk, _order_batch([p for _, p in chunk]), strict=True):
            if result is None:
                single.append((n, p))
            elif isinstance(result, Exception):
                results[n] = result
            else:
                results[n] = _remember(p, result)
    for n, p in single:
        try:
            results[n] = _order(p)
        except Exception as error:  # noqa: BLE001 -- per section, as the callers' loops do
            results[n] = error
    return results


def _order_batch(ps: list) -> list:
    """``_order_points`` of sections of >= 10 points at once: per section its result, the
    FitError it raises, or None for a section left to it."""
    out = [None] * len(ps)
    live, ends = [], []
    for n, p in enumerate(ps):
        try:
            ends.append(_farthest_pair(p))
        except InputError:
            continue  # _order raises it
        live.append(n)
    if not live:
        return out
    fractions = _geodesic_fractions([ps[n] for n in live], ends)
    kept = [i for i, tau in enumerate(fractions) if tau is not None]
    if not kept:
        return out
    pad, valid = _padded([ps[live[i]] for i in kept])
    tours = _tours(pad, valid.sum(axis=1), np.array([ends[i] for i in kept]),
                   [fractions[i] for i in kept])
    for i, result in zip(kept, tours, strict=True):
        out[live[i]] = result
    return out


def _padded(ps: list) -> tuple[np.ndarray, np.ndarray]:
    """(points (S, M, 2), zero past each section's end; valid (S, M) bool) of S point sets."""
    sizes = np.array([len(p) for p in ps])
    valid = np.arange(sizes.max()) < sizes[:, None]
    pad = np.zeros(valid.shape + (2,))
    pad[valid] = np.concatenate(ps)
    return pad, valid


def _geodesic_fractions(ps: list, ends: list) -> list:
    """``_geodesic_fraction`` of several sections of >= 10 points: their kNN graphs as one
    block-diagonal graph, one Dijkstra call. None for a section whose neighbours are not
    unique (a tie at the 8th, or a point twice) or whose graph is not connected.

    The neighbours come from brute-force distances, the very values cKDTree computes
    (sqrt(dx^2 + dy^2)), and Dijkstra's distances are the minima over each node's neighbours,
    whatever the order it visits them in: the fractions are ``_geodesic_fraction``'s.
    """
    pad, valid = _padded(ps)
    sizes = valid.sum(axis=1)
    start = np.concatenate([[0], np.cumsum(sizes)])
    n_all = start[-1]
    dist = np.sqrt((pad[:, :, None, 0] - pad[:, None, :, 0]) ** 2
                   + (pad[:, :, None, 1] - pad[:, None, :, 1]) ** 2)
    dist = np.where(valid[:, None, :], dist, np.inf)
    near = np.argsort(dist, axis=2, kind="stable")[..., :10]
    nd = np.take_along_axis(dist, near, axis=2)
    unique = ~(((nd[..., 1] == 0) | (nd[..., 8] == nd[..., 9])) & valid).any(axis=1)
    rows = np.repeat(np.arange(n_all), 8)
    cols = (near[..., 1:9] + start[:-1, None, None])[valid].ravel()
    key, first = np.unique(np.concatenate([rows * n_all + cols, cols * n_all + rows]),
                           return_index=True)
    graph = csr_matrix((np.tile(nd[..., 1:9][valid].ravel(), 2)[first], key % n_all,
                        np.searchsorted(key // n_all, np.arange(n_all + 1))), shape=(n_all, n_all))
    g = dijkstra(graph, indices=(start[:-1] + np.array(ends).T).ravel())  # all a, then all b
    fractions = []
    for s in range(len(ps)):
        ga, gb = g[s, start[s]:start[s + 1]], g[len(ps) + s, start[s]:start[s + 1]]
        ok = unique[s] and not (np.isinf(ga).any() or np.isinf(gb).any())
        fractions.append(ga / (ga + gb) if ok else None)
    return fractions


def _bitonic_tours(t: np.ndarray, d: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """``_bitonic_tour`` of S sections at once: t, d (S, M), each row sorted by t and padded
    past its ``sizes[s]`` points with finite values; returns (S, M) int, row s's first
    ``sizes[s]`` entries its tour.

    The programme's loop over j runs for all sections together (the same operations on each
    row as ``_bitonic_tour``'s, so the same choices). The walk back labels each point with
    its path instead of linking it: the tour is 0, the path not through point 1 outwards, the
    one through it back.
    """
    n_sec, m_max = t.shape
    rows = np.arange(n_sec)
    step = np.sqrt(np.diff(t, axis=1) ** 2 + np.diff(d, axis=1) ** 2)  # np.linalg.norm's values
    run = np.concatenate([np.zeros((n_sec, 1)), np.cumsum(step, axis=1)], axis=1)
    e = np.empty((n_sec, m_max))  # E(k) = C(k) - S(k + 1)
    choice = np.zeros((n_sec, m_max), dtype=np.int64)
    e[:, 0] = step[:, 0] - run[:, 1]
    for j in range(2, m_max):  # the lengths a row at a time, not the (S, M, M) tensor
        cand = e[:, : j - 1] + np.hypot(t[:, j, None] - t[:, : j - 1], d[:, j, None] - d[:, : j - 1])
        k = cand.argmin(axis=1)
        choice[:, j] = k
        e[:, j - 1] = run[:, j - 1] + cand[rows, k] - run[:, j]
    # from the state (m - 2, m - 1) back: in state (i, j), i and j end different paths; j - 1
    # goes on j's path unless it is i, when j's path continues at choice[j], the new i
    side = np.zeros((n_sec, m_max), dtype=bool)
    side[rows, sizes - 2] = True
    i = sizes - 2
    for j in range(m_max - 1, 1, -1):
        on = j < sizes
        turn = on & (i == j - 1)
        ahead = on & ~turn
        side[ahead, j - 1] = side[ahead, j]
        side[turn, choice[turn, j]] = side[turn, j]
        i = np.where(turn, choice[:, j], i)
    point = np.arange(m_max)
    back = side == side[:, 1:2]
    key = np.where(back, 2 * m_max - point, point)
    key[:, 0] = -1
    key[point >= sizes[:, None]] = 3 * m_max
    return np.argsort(key, axis=1, kind="stable")


def _untangled(p2: np.ndarray) -> np.ndarray:
    """Order of the closed polygon p2 with swapped neighbours put back (``_untangle``)."""
    m = len(p2)
    return _untangle(p2[None], np.arange(m)[None], np.array([m]))[0]


def _untangle(pad: np.ndarray, index: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The closed polygons ``pad[s, index[s]]`` (S, M) of padded sections with swapped neighbours
    put back: (b, c) in a-b-c-e becomes a-c-b-e wherever that is shorter. The bitonic tour
    leaves such pairs on dense sections where a side curves strongly in the camber coordinates
    (2-16 pairs a section of 2000 points on the synthetic turbine's suction side), and the
    interpolating curve zigzags through them (0.15 mm off).

    Rounds of swaps until none is left, at most a section's size, for all sections together
    (a section without swaps keeps its order); each round's swaps are chosen section by section.
    """
    index = index.copy()
    n_sec, width = index.shape
    rows = np.arange(n_sec)[:, None]
    pos = np.arange(width)
    shifted = np.mod(pos + np.arange(4)[:, None, None], sizes[:, None])  # i, i + 1, i + 2, i + 3
    live = pos < sizes[:, None]
    for done in range(width):
        a, b, c, e = pad[rows, index][rows, shifted]  # a = q[i], b = q[i + 1], ... of q = p[index]
        ab = np.linalg.norm(a - b, axis=-1)
        gain = (ab + np.linalg.norm(c - e, axis=-1)
                - np.linalg.norm(a - c, axis=-1) - np.linalg.norm(b - e, axis=-1))
        scale = np.where(live, ab, 0.0).max(axis=1)
        swap = live & (gain > 1e-12 * scale[:, None]) & (done < sizes)[:, None]
        if not swap.any():
            break
        for s in np.flatnonzero(swap.any(axis=1)):
            m = int(sizes[s])
            chosen = []  # windows i..i+3 that share no swapped point (round the seam too)
            for i in np.flatnonzero(swap[s]):
                if not chosen or (i - chosen[-1] >= 3 and chosen[0] + m - i >= 3):
                    chosen.append(int(i))
            for i in chosen:
                j, k = (i + 1) % m, (i + 2) % m
                index[s, j], index[s, k] = index[s, k], index[s, j]
    return index


def order_points(points2) -> np.ndarray:
    """Order the unordered points of one section round the closed section, counter-clockwise.

    Parameters
    ----------
    points2 : (m, 2) float
        The points of one section in its plane, in any order. A defective section may miss a
        stretch (up to about 40 % of a side, or across an edge): the two points either side of the
        gap become neighbours.

    Returns
    -------
    (m,) int
        ``points2[index]`` runs round the section counter-clockwise (positive signed area),
        starting at one of its two ends (the leading or the trailing edge).

    Raises
    ------
    InputError
        Fewer than 4 points, non-finite values, or all points on one line.
    FitError
        The ordered polygon crosses itself away from any gap: the section is too sparsely sampled
        for its shape (typically sides sampled more than ~5x coarser than the local thickness
        near a thin edge).

    Notes
    -----
    1. The two points farthest apart are the rough edges a, b. Their geodesic distances in the
       8-nearest-neighbour graph give every point a first position tau along the blade; a
       least-squares cubic x(tau), y(tau) pinned at a and b is the first spine.
    2. Twice: in slabs across the spine, the middle of the extreme offsets is a midline point
       (slabs with one side only, from a gap, are skipped); a cubic through a, those points and b
       is the next spine.
    3. Each point gets camber coordinates (t, d) -- arc length along the spine, extended straight
       past its ends, and signed offset -- and the order is the shortest bitonic tour in (t, d):
       out along one side, back along the other. In unbent coordinates the sides are nearly
       straight, so a jump across the thickness (the failure of nearest-neighbour chaining at a
       thin trailing edge) or across a gap to the other side always lengthens the tour.
    4. The tour is checked to be a simple polygon (gap edges excepted) and turned counter-clockwise.

    Measured on analytic sections in ``tests/test_section.py`` (camber 0-140 degrees, trailing
    edges down to 0.16 mm thick, 10-40 points a side, edges of 3-7 points, spacing jittered by
    +-45 %, 1-10 µm noise, one side 4x denser than the other, 40 % of a side or an edge
    missing) and on every synthetic preset: all ordered correctly but one, a 40 %-thick section
    at 10 points a side with 40 % of a side missing from its leading edge on (there the right
    and a wrong tour differ in length by 1e-9 of it). At 6-8 points a side a gap fails in
    9 of 352 cases; intact sections still order. The dynamic programme is O(m^2): the whole
    ordering takes ~3.4 ms for 80 points and ~12 ms for 400 on a shared 2-core machine.

    Examples
    --------
    >>> import numpy as np
    >>> phi = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> ring = np.c_[10 * np.cos(phi), np.sin(phi)]
    >>> index = order_points(ring[np.random.default_rng(0).permutation(40)])
    >>> len(index), len(set(index.tolist()))
    (40, 40)
    """
    return _order(_as_points2(points2, "points2"))[0].copy()


def find_gaps(ordered_points, *, factor: float = GAP_FACTOR) -> list[tuple[int, int]]:
    """Steps between consecutive ordered points that are anomalously long: the gaps of a defect.

    Parameters
    ----------
    ordered_points : (m, 2) float
        Points in order round the section (``points2[order_points(points2)]``).
    factor : float
        A step (i, i + 1) is a gap when it is longer than ``factor`` times the larger of the median
        of the 4 steps before it and the median of the 4 steps after it (taking the larger side
        lets the spacing change, dense edge arcs to sparse sides, without a false gap), or longer
        than half that while the outline turns by more than 120 degrees at its two ends (a
        missing nose: the points either side are about a thickness apart).

    Returns
    -------
    list of (int, int)
        ``(i, (i + 1) % m)`` for each gap, in order; empty for an intact section.

    Notes
    -----
    A missing stretch on a side shorter than 3 local spacings is not found (it is not
    distinguishable from uneven sampling), nor is an edge sampled by fewer than 4 points told from
    a missing one.

    Examples
    --------
    >>> import numpy as np
    >>> phi = np.r_[np.linspace(0, 4, 30), np.linspace(5.5, 6.2, 6)]
    >>> find_gaps(np.c_[np.cos(phi), np.sin(phi)])
    [(29, 30)]
    """
    p = _as_points2(ordered_points, "ordered_points")
    m = len(p)
    if m < 3:
        return []
    gap = _gap_mask(p[None], np.array([m]), factor)[0]
    return [(int(i), int((i + 1) % m)) for i in np.flatnonzero(gap)]


#: A defective section's gap is only the way the blade is sampled (a blunt trailing edge's
#: corners, where the nose rule of :func:`find_gaps` fires on every section) when the nearest intact
#: section on each side has a gap at the same place that is at least this fraction as long ...
SAMPLED_GAP_RATIO = 0.5
#: ... its middle within this fraction of the camber line's length of the gap's middle.
SAMPLED_GAP_PLACE = 0.03
#: A gap that only the nose rule of :func:`find_gaps` finds (a step under ``GAP_FACTOR`` local
#: spacings that turns the outline by more than 120 degrees) is the sampling of an edge probed
#: with a few points when each neighbour has a step at least 1 / this as long ...
SAMPLED_NOSE_RATIO = 1.5
#: ... within this fraction of the camber line's length of its place ...
SAMPLED_NOSE_PLACE = 0.01
#: ... turning the outline by more than this (rad) at its two ends: on the edge arc, not the side
#: (see :func:`defect_gaps`).
SAMPLED_NOSE_ARC = np.radians(30.0)


def nearest_intact(defective, s: int) -> list[int]:
    """Indices of the nearest section below ``s`` and the nearest above that are not defective
    (either may be missing)."""
    intact = np.flatnonzero(~np.asarray(defective, dtype=bool))
    below, above = intact[intact < s], intact[intact > s]
    return [int(k) for k in (below[-1:].tolist() + above[:1].tolist())]


def camber_fractions(camber) -> np.ndarray:
    """Camber coordinates normalised to [0, 1] over the section: places that compare between
    sections of different size."""
    t = np.asarray(camber, dtype=np.float64)
    return (t - t.min()) / max(float(np.ptp(t)), 1e-300)


def defect_gaps(ordered, camber, neighbours) -> list[tuple[int, int]]:
    """The gaps of a defective section (:func:`find_gaps`) that are not also in its intact
    neighbours: the gaps a defect made.

    Parameters
    ----------
    ordered : (m, 2) float
        The defective section's ordered points.
    camber : (m,) float
        Their camber coordinates (arc length along the ordering's camber line).
    neighbours : sequence of ((m_k, 2) float, (m_k,) float)
        The ordered points and camber coordinates of the nearest intact section on each side
        (:func:`nearest_intact`).

    Returns
    -------
    list of (int, int)

    Notes
    -----
    The nose rule of :func:`find_gaps` (a short step that turns the outline by more than 120
    degrees) finds a missing nose; it also fires at the two corners of a blunt (flat) trailing
    edge, on every section. In a defective section such a "gap" was filled from the height prior:
    its fill, crammed into the corner by the fill's turning bound and a few µm off the measured
    corner point, made a spike through it and a self-crossing curve (measured on a NACA blade
    with the open trailing edge, ``bench/bench_foreign.py``'s blunt case). A gap is kept unless
    each neighbour has one within :data:`SAMPLED_GAP_PLACE` of the camber length of its place
    (by the coordinates normalised to each section's range) and at least
    :data:`SAMPLED_GAP_RATIO` as long: a defect's gap is many spacings long, the neighbours' the
    sampling of the same corner.

    The nose rule also fires where two points straddle the tip of an edge probed with a few
    points (a thin round trailing edge, 0.2-0.3 mm in radius, with points 0.3 mm apart round
    it): whether it does depends on where the points fall, so the neighbours, probed at other
    places, mostly have no gap there. Such a gap (no longer than ``GAP_FACTOR`` local spacings)
    is also not the defect's when each neighbour has a step round the same edge (turning its
    outline by more than :data:`SAMPLED_NOSE_ARC`, within :data:`SAMPLED_NOSE_PLACE`) at least
    1 / :data:`SAMPLED_NOSE_RATIO` as long: the edge is probed as coarsely there. Measured on
    ``bench/bench_foreign.py``'s blades with the trailing-edge radius 0.3-0.6 % of the chord and
    a pressure or suction defect (3 seeds each, 2 µm): 14 of 24 runs were refused (the edge cut
    by the "gap", no edge circle to register the section by), now none (nor of 12 at 0.8 and
    1.2 %, as before). A missing nose keeps its gap: its step is long (the length rule), or
    longer than the neighbours' steps round their intact edge.
    """
    ordered = np.asarray(ordered, dtype=np.float64)
    gaps = find_gaps(ordered)
    if not gaps or not neighbours:
        return gaps

    def measures(p, t):
        """Per step of a section: the camber fraction of its middle, its length, its turn, and
        whether it is a gap (find_gaps)."""
        tn = camber_fractions(t)
        length, local, across = (x[0] for x in _gap_measures(p[None], np.array([len(p)])))
        return (0.5 * (tn + np.roll(tn, -1)), length, local, across,
                _gap_rule(length, local, across, GAP_FACTOR))

    mid, length, local, _, _ = measures(ordered, np.asarray(camber))
    i = np.array([a for a, _ in gaps], dtype=np.intp)
    mid, step, short = mid[i], length[i], length[i] <= GAP_FACTOR * local[i]
    shared = np.ones(len(gaps), dtype=bool)
    coarse = short.copy()
    for p, t in neighbours:
        mid_k, step_k, _, across_k, gap_k = measures(np.asarray(p, dtype=np.float64),
                                                    np.asarray(t))
        apart = np.abs(mid[:, None] - mid_k[None, :])
        shared &= ((apart < SAMPLED_GAP_PLACE) & gap_k
                   & (step_k >= SAMPLED_GAP_RATIO * step[:, None])).any(axis=1)
        # a gap found by the nose rule alone (a short step turning the outline sharply) no
        # longer than the neighbour's steps round the same edge (steps that turn its outline):
        # the edge is probed this coarsely there too
        coarse &= ((apart < SAMPLED_NOSE_PLACE) & (across_k > SAMPLED_NOSE_ARC)
                   & (SAMPLED_NOSE_RATIO * step_k >= step[:, None])).any(axis=1)
    sampled = shared | coarse
    return [g for g, drop in zip(gaps, sampled, strict=True) if not drop]


def _gap_mask(ordered: np.ndarray, sizes: np.ndarray, factor: float = GAP_FACTOR) -> np.ndarray:
    """(S, M) bool: the steps (i, i + 1) that :func:`find_gaps` finds in S ordered sections of
    at least 3 points padded to (S, M, 2) (False past a section's end)."""
    step, local, across = _gap_measures(ordered, sizes)
    pos = np.arange(ordered.shape[1])
    return _gap_rule(step, local, across, factor) & (pos < sizes[:, None])


def _gap_rule(step, local, across, factor: float) -> np.ndarray:
    """A step is a gap: longer than ``factor`` local spacings, or than half that while the outline
    turns by more than 120 degrees at its two ends (a missing nose)."""
    return (step > factor * local) | ((step > _GAP_NOSE_FACTOR * local) & (across > _GAP_NOSE_TURN))


def _gap_measures(ordered: np.ndarray, sizes: np.ndarray):
    """(S, M) each, of the steps (i, i + 1) of S ordered sections padded to (S, M, 2): the step's
    length, the local spacing (the larger of the medians of the steps before and after it) and
    the outline's turn at both its ends (radians)."""
    n_sec, width = ordered.shape[:2]
    rows = np.arange(n_sec)[:, None]
    pos = np.arange(width)
    m = sizes[:, None]
    edge_vec = ordered[rows, np.mod(pos + 1, m)] - ordered
    step = np.linalg.norm(edge_vec, axis=-1)
    # the medians of the w steps before and after each step, as np.median takes them: the
    # middle one or the mean of the middle two (the window's unused places sort last)
    w = np.minimum(_GAP_WINDOW, (sizes - 1) // 2)[:, None, None, None]
    offsets = np.arange(1, _GAP_WINDOW + 1)
    windows = step[rows[..., None], np.mod(pos[:, None] + np.concatenate([-offsets, offsets]),
                                           m[..., None])].reshape(n_sec, width, 2, _GAP_WINDOW)
    srt = np.sort(np.where(offsets <= w, windows, np.inf), axis=-1)
    mid = (np.take_along_axis(srt, (w - 1) // 2, axis=-1)
           + np.take_along_axis(srt, w // 2, axis=-1))[..., 0] / 2
    local = np.maximum(mid[..., 0], mid[..., 1])
    # the polygon's turning at both ends of each step: a step that skips an edge's nose turns the
    # outline by most of 180 degrees while being only ~2 side spacings long
    heading = np.arctan2(edge_vec[..., 1], edge_vec[..., 0])
    turn = np.abs(np.mod(heading - heading[rows, np.mod(pos - 1, m)] + np.pi, 2 * np.pi)
                  - np.pi)  # at vertex i
    across = turn + turn[rows, np.mod(pos + 1, m)]  # at both ends of step i
    return step, local, across


# --- edges: circles and conics -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Circle:
    """A least-squares circle.

    Attributes
    ----------
    center : (2,) float
    radius : float
    rms : float
        Root mean square of the geometric residuals (mm).
    max_residual : float
        Largest geometric residual |distance to centre - radius| (mm).
    """

    center: np.ndarray
    radius: float
    rms: float
    max_residual: float


def fit_circle(points) -> Circle:
    """Least-squares circle: algebraic (Kasa) start, then Gauss-Newton on the geometric distances.

    Parameters
    ----------
    points : (n, 2) float
        n >= 3 points, not all on a line.

    Returns
    -------
    Circle

    Raises
    ------
    FitError
        Fewer than 3 points or collinear points.

    References
    ----------
    Kasa, A circle fitting procedure and its error analysis, IEEE Trans. Instrum. Meas. 25 (1976).
    Chernov, Circular and Linear Regression (2010), ch. 4 (geometric fit by Gauss-Newton).

    Examples
    --------
    >>> import numpy as np
    >>> a = np.linspace(0, 2, 7)
    >>> c = fit_circle(np.c_[1 + 2 * np.cos(a), -1 + 2 * np.sin(a)])
    >>> np.round(c.center, 12).tolist(), round(c.radius, 12)
    ([1.0, -1.0], 2.0)
    """
    return _raised(_fit_circles(_stacked_design([_circle_points(points)]))[0])


def _circle_points(points) -> np.ndarray:
    """The points as (n, 2) floats; FitError unless n >= 3."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise FitError(f"a circle needs at least 3 points (n, 2), got shape {p.shape}")
    return p


def _fit_circles(design: tuple) -> list:
    """:func:`fit_circle` of the runs of a :func:`_stacked_design`, all at once: per run its
    Circle or the FitError it raises. Kasa's circles start a Gauss-Newton iteration on the
    geometric distances that each run leaves when its own step is below 1e-13 of its radius
    (or of 1 mm), or after 20 steps."""
    valid, n, origin, rel, scale, _, gram = design
    with np.errstate(divide="ignore", invalid="ignore"):
        cx, cy, radius, ok = _kasa_circles(gram.reshape(-1, 36).T, n)
    centre = np.stack([cx, cy], axis=1) * scale[:, None]  # relative to the origin, in mm
    r = radius * scale
    errors = {i: FitError("cannot fit a circle: the points are collinear")
              for i in np.flatnonzero(~ok).tolist()}
    live = np.flatnonzero(ok)
    for _ in range(20):
        if not len(live):
            break
        v = valid[live]
        off = rel[live] - centre[live, None]
        dist = np.sqrt(np.einsum("rij,rij->ri", off, off))
        aug = np.zeros(v.shape + (4,))  # per point the Jacobian of its residual, then the residual
        np.divide(off, -dist[..., None], out=aug[..., :2], where=v[..., None])
        aug[..., 2][v] = -1.0
        np.subtract(dist, r[live, None], out=aug[..., 3], where=v)
        normal = np.swapaxes(aug[..., :3], 1, 2) @ aug  # J^T J and J^T res in one product
        adj, det = _adjugates(*(normal[:, i, j] for i, j in _UPPER3))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -(adj @ normal[:, :, 3:])[..., 0] / det[:, None]  # 3x3 normal equations
        # det 0: collinear; a step not finite: 3 points all but collinear, no circle to speak of
        bad = (det == 0.0) | ~np.isfinite(step).all(axis=1)
        for i, zero in zip(live[bad].tolist(), (det[bad] == 0.0).tolist(), strict=True):
            errors[i] = FitError("cannot fit a circle: the points are collinear" if zero else
                                 "cannot fit a circle: the points are (nearly) collinear")
        live, step = live[~bad], step[~bad]
        centre[live] += step[:, :2]
        r[live] += step[:, 2]
        live = live[~(np.abs(step).max(axis=1) < 1e-13 * np.maximum(r[live], 1.0))]
    off = rel - centre[:, None]
    with np.errstate(invalid="ignore"):
        res = np.where(valid, np.sqrt(np.einsum("rij,rij->ri", off, off)) - r[:, None], 0.0)
    rms = np.sqrt(np.einsum("ri,ri->r", res, res) / n).tolist()
    worst = np.abs(res).max(axis=1).tolist()
    centre += origin
    return [errors[i] if i in errors else
            Circle(center=_frozen(centre[i]), radius=abs(float(r[i])), rms=rms[i], max_residual=worst[i])
            for i in range(len(n))]


#: The (row, column) entries of a symmetric 3 x 3 matrix's upper triangle, as :func:`_adjugates`
#: takes them.
_UPPER3 = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _adjugates(a00, a01, a02, a11, a12, a22) -> tuple[np.ndarray, np.ndarray]:
    """(adjugates (r, 3, 3), determinants (r,)) of r symmetric 3 x 3 matrices given by their upper
    entries, (r,) each: the inverses are ``adj / det`` (:func:`_solve3`'s rule, a stack at once)."""
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    return np.stack([c00, c01, c02, c01, c11, c12, c02, c12, c22], axis=1).reshape(-1, 3, 3), det


def _solve3(a: np.ndarray, b: np.ndarray, what: str) -> np.ndarray:
    """``a^-1 b`` for a symmetric 3 x 3 matrix ``a`` by its adjugate, in floats (the edge fits
    solve such systems a dozen times an edge, and LAPACK's call overhead was most of their cost);
    FitError, fitting ``what``, when ``a`` is singular."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = a.tolist()
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    if det == 0.0:
        raise FitError(f"cannot fit {what}: the points are collinear")
    return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]) @ b / det


def _kasa_circles(g: np.ndarray, n: np.ndarray) -> tuple:
    """Algebraic circles (Kasa) of stacked runs from the entries ``g`` (36, r) of their Gram
    matrices (:func:`_stacked_design`'s, ``g[6 i + j]`` the (i, j) entries): (centres' x, y and
    radii, in the scaled coordinates; ok, false where the points are (nearly) collinear)."""
    # centred, the least squares of |q|^2 = 2 q.c + s split into the scatter system for c and
    # s = mean |q|^2 (Cramer's rule)
    sxx, sxy, syy = g[21], g[22], g[28]
    det = sxx * syy - sxy * sxy
    bx, by = 0.5 * (g[3] + g[15]), 0.5 * (g[4] + g[16])
    cx, cy = (bx * syy - by * sxy) / det, (sxx * by - sxy * bx) / det
    radius = np.sqrt((g[5] + g[17]) / n + cx * cx + cy * cy)
    return cx, cy, radius, det > 1e-12 * (sxx + syy) ** 2


@dataclass(frozen=True, slots=True)
class Ellipse:
    """An ellipse ``center + a cos(psi) axis + b sin(psi) rot90(axis)``.

    Attributes
    ----------
    center : (2,) float
    axis : (2,) float
        Unit direction of the semi-axis ``a``.
    a, b : float
        Semi-axes along ``axis`` and across it.
    rms : float
        Root mean square of the (Sampson, first-order geometric) residuals of the fit (mm).
    """

    center: np.ndarray
    axis: np.ndarray
    a: float
    b: float
    rms: float


def _design(p: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """(origin, scale, d, gram) of points p for the conic fits: their mean, rms distance from it,
    the design matrix ``d = [x^2, xy, y^2, x, y, 1]`` (n, 6) in the coordinates ``(p - origin) /
    scale`` (its columns 3 and 4), and its Gram matrix ``d^T d``."""
    n = len(p)
    origin = p.sum(axis=0) / n
    rel = p - origin
    scale = float(np.sqrt(np.einsum("ij,ij->", rel, rel) / n))
    d = np.empty((n, 6))
    q = np.divide(rel, scale, out=d[:, 3:5])
    np.multiply(q, q[:, :1], out=d[:, :2])
    np.multiply(q[:, 1], q[:, 1], out=d[:, 2])
    d[:, 5] = 1.0
    return origin, scale, d, d.T @ d


def _conic_of(d: np.ndarray, gram: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Halir-Flusser's ellipse from :func:`_design`'s d and gram: (coefficients (6,) of A x^2 + B xy
    + C y^2 + D x + E y + F, unit norm, the points' Sampson distances (mm) |Q| / |grad Q|).
    FitError when no ellipse fits."""
    s1, s2, s3 = gram[:3, :3], gram[:3, 3:], gram[3:, 3:]
    tmat = -_solve3(s3, s2.T, "a conic")
    mmat = s1 + s2 @ tmat
    if not np.isfinite(mmat).all():  # LAPACK would reject it (printing about it)
        raise FitError("cannot fit a conic: the points are not finite")
    # C1^-1 M, C1 the ellipse constraint; its eigenvectors from LAPACK's dgeev directly (what
    # np.linalg.eig calls, bit for bit, at a quarter of its per-call cost)
    _, imag, _, vec, info = dgeev(np.array([mmat[2] / 2, -mmat[1], mmat[0] / 2]), compute_vl=0)
    if info:
        raise FitError("cannot fit a conic: its eigenproblem did not converge")
    cols = vec.T.tolist()
    # of a complex pair, dgeev returns the real part in the first column
    real = [cols[j - 1] if im < 0 else cols[j] for j, im in enumerate(imag.tolist())]
    cond = [4 * x * z - y * y for x, y, z in real]  # a^T C1 a: > 0 for an ellipse
    j = max(range(3), key=lambda k: cond[k] if cond[k] > 0 else -1.0)
    if not cond[j] > 0:
        raise FitError("the points do not lie on an ellipse")
    a1 = np.array(real[j])
    coef = np.concatenate([a1, tmat @ a1])
    coef /= np.linalg.norm(coef)
    # Q and its gradient (2 A x + B y + D, B x + 2 C y + E) at the points, in one product
    a, b, c, dx, dy, f = coef.tolist()
    qg = d @ np.array([[a, 0.0, 0.0], [b, 0.0, 0.0], [c, 0.0, 0.0],
                       [dx, 2 * a, b], [dy, b, 2 * c], [f, dx, dy]])
    return coef, np.abs(qg[:, 0]) / np.maximum(np.hypot(qg[:, 1], qg[:, 2]), 1e-300) * scale


def _edge_misfit(run: np.ndarray, good: float = 0.0) -> tuple[float, float]:
    """(largest residual, rms) in mm of the better (smaller largest residual) of a circle and an
    ellipse fitted to a run of edge points; (inf, inf) when neither fits.

    The ellipse is not tried when the circle's largest residual is at most ``good``, nor through
    fewer than 6 points (five always lie on a conic). Both fits come from one :func:`_design`:
    the algebraic circle (Kasa, as :func:`_kasa_circles`) solves sums that its Gram matrix holds (the edge
    search runs this ~6 times an edge, and NumPy's per-call overhead was most of its cost).
    """
    n = len(run)
    _, scale, d, gram = _design(run)
    (_, _, _, g03, g04, g05), _, (_, _, _, g23, g24, g25), (_, _, _, sxx, sxy, _), \
        (_, _, _, _, syy, _), _ = gram.tolist()
    best = (np.inf, np.inf)
    det = sxx * syy - sxy * sxy
    if det > 1e-12 * (sxx + syy) ** 2:  # else (nearly) collinear: no circle
        # centred: |q|^2 = 2 q.c + s splits into the scatter system for c and s = mean |q|^2
        bx, by = 0.5 * (g03 + g23), 0.5 * (g04 + g24)
        cx, cy = (bx * syy - by * sxy) / det, (sxx * by - sxy * bx) / det
        radius = math.sqrt((g05 + g25) / n + cx * cx + cy * cy)
        res = np.abs(np.hypot(d[:, 3] - cx, d[:, 4] - cy) - radius)
        best = (float(res.max()) * scale, float(np.sqrt(res @ res / n)) * scale)
    if best[0] <= good or n < 6:
        return best
    try:
        dist = _conic_of(d, gram, scale)[1]
    except FitError:
        return best
    if dist.max() < best[0]:
        best = (float(dist.max()), float(np.sqrt(np.dot(dist, dist) / n)))
    return best


def _stacked_design(runs: list) -> tuple:
    """:func:`_design` of many runs at once, padded with zero rows.

    Returns
    -------
    valid : (r, N) bool
    n : (r,) int
        Points per run.
    origin : (r, 2) float
        The runs' means.
    rel : (r, N, 2) float
        The points less their origin (mm), zero in the padding.
    scale : (r,) float
        Their rms distance from it.
    d : (r, N, 6) float
        The design matrices in the coordinates ``rel / scale`` (columns 3 and 4), zero rows in
        the padding.
    gram : (r, 6, 6) float
        ``d^T d`` per run.
    """
    pad, valid = _padded(runs)
    n = valid.sum(axis=1)
    origin = pad.sum(axis=1) / n[:, None]
    rel = np.where(valid[..., None], pad - origin[:, None], 0.0)
    scale = np.sqrt(np.einsum("rij,rij->r", rel, rel) / n)
    d = np.empty(valid.shape + (6,))
    q = np.divide(rel, scale[:, None, None], out=d[..., 3:5])
    np.multiply(q, q[..., :1], out=d[..., :2])
    np.multiply(q[..., 1], q[..., 1], out=d[..., 2])
    d[..., 5] = valid
    return valid, n, origin, rel, scale, d, np.swapaxes(d, 1, 2) @ d


#: Why :func:`_stacked_conics` found no ellipse, by its status code (0: it did).
_CONIC_FAILURES = (None, "cannot fit a conic: the points are collinear",
                   "cannot fit a conic: the points are not finite",
                   "cannot fit a conic: its eigenproblem did not converge",
                   "the points do not lie on an ellipse")


def _stacked_conics(design: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_conic_of` of the runs of a :func:`_stacked_design`, all at once.

    Returns (coefficients (r, 6), unit norm; the points' Sampson distances (r, N) in mm, zero in
    the padding; status (r,) int, 0 where an ellipse fits, else the index of the reason in
    ``_CONIC_FAILURES``). The values are :func:`_conic_of`'s to round-off (sums over the padding,
    BLAS's products; the eigenvectors are dgeev's).
    """
    valid, _, _, _, scale, d, gram = design
    g = gram.reshape(-1, 36).T  # g[6 i + j]: the (i, j) entries of all runs
    with np.errstate(divide="ignore", invalid="ignore"):
        # T = -S3^-1 S2^T by the adjugate of S3
        adj, det3 = _adjugates(g[21], g[22], g[23], g[28], g[29], g[35])
        tmat = -(adj @ np.swapaxes(gram[:, :3, 3:], 1, 2)) / det3[:, None, None]
        mmat = gram[:, :3, :3] + gram[:, :3, 3:] @ tmat
    finite = np.isfinite(mmat).all(axis=(1, 2))
    ok = (det3 != 0.0) & finite
    cmat = np.stack([mmat[:, 2] / 2, -mmat[:, 1], mmat[:, 0] / 2], axis=1)
    cmat[~ok] = np.eye(3)  # np.linalg.eig rejects the whole stack for one non-finite matrix
    tmat[~ok] = 0.0
    # C1^-1 M, C1 the ellipse constraint: its eigenvectors (dgeev's, per matrix), real parts
    real = _eigenvectors(cmat).real
    converged = np.isfinite(real).all(axis=(1, 2))
    cond = 4 * real[:, 0] * real[:, 2] - real[:, 1] ** 2  # a^T C1 a: > 0 for an ellipse
    j = np.argmax(np.where(cond > 0, cond, -1.0), axis=1)
    rows = np.arange(len(gram))
    a1 = real[rows, :, j]
    coef = np.concatenate([a1, (tmat @ a1[..., None])[..., 0]], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):  # the rows of runs of < 5 points: junk
        coef /= np.linalg.norm(coef, axis=1)[:, None]
        # Q and its gradient (2 A x + B y + D, B x + 2 C y + E) at the points
        value = (d @ coef[..., None])[..., 0]
        a, b, c, dx, dy = (coef[:, k, None] for k in range(5))
        x, y = d[..., 3], d[..., 4]
        grad = np.hypot(2 * a * x + b * y + dx, b * x + 2 * c * y + dy)
        dist = np.where(valid, np.abs(value) / np.maximum(grad, 1e-300), 0.0) * scale[:, None]
    status = np.select([det3 == 0.0, ~finite, ~converged, ~(cond[rows, j] > 0)], [1, 2, 3, 4], 0)
    return coef, dist, status


def _edge_misfits(runs: list, goods) -> list[tuple[float, float]]:
    """:func:`_edge_misfit` of many runs (with their ``goods``) at once: stacked, padded with
    zero rows, in one pass of NumPy calls whose per-call overhead is paid once (~12 single
    calls' worth). The values are :func:`_edge_misfit`'s to round-off (sums over the padding,
    BLAS's products; the eigenvectors are dgeev's)."""
    design = _stacked_design(runs)
    valid, n, _, _, scale, d, gram = design
    with np.errstate(divide="ignore", invalid="ignore"):
        cx, cy, radius, circle_ok = _kasa_circles(gram.reshape(-1, 36).T, n)
        res = np.where(valid, np.abs(np.hypot(d[..., 3] - cx[:, None], d[..., 4] - cy[:, None])
                                     - radius[:, None]), 0.0)
        cmax = np.where(circle_ok, res.max(axis=1) * scale, np.inf)
        crms = np.where(circle_ok, np.sqrt(np.einsum("ri,ri->r", res, res) / n) * scale, np.inf)
    _, dist, status = _stacked_conics(design)
    emax = dist.max(axis=1)
    ellipse = (n >= 6) & (status == 0) & ~(cmax <= np.asarray(goods)) & (emax < cmax)
    emax = np.where(ellipse, emax, cmax)
    erms = np.where(ellipse, np.sqrt(np.einsum("ri,ri->r", dist, dist) / n), crms)
    return list(zip(emax.tolist(), erms.tolist(), strict=True))


def _eigenvectors(a: np.ndarray) -> np.ndarray:
    """np.linalg.eig's eigenvectors of a stack of finite matrices (LAPACK's dgeev, per matrix);
    NaN for a matrix whose eigenproblem does not converge."""
    try:
        return np.linalg.eig(a)[1]
    except np.linalg.LinAlgError:  # raised for the stack: find the culprits one by one
        out = np.full(a.shape, np.nan, dtype=complex)
        for i, x in enumerate(a):
            try:
                out[i] = np.linalg.eig(x)[1]
            except np.linalg.LinAlgError:
                pass
        return out


def _fit_ellipses(design: tuple) -> list:
    """:func:`fit_ellipse` of the runs (of 5 points or more) of a :func:`_stacked_design`, all at
    once: per run its Ellipse or the FitError it raises."""
    _, n, origin, _, scale, _, _ = design
    coef, dist, status = _stacked_conics(design)
    a, b, c, cd, ce, cf = coef.T
    with np.errstate(divide="ignore", invalid="ignore"):
        # the centre solves [[2A, B], [B, 2C]] x = -(D, E) (Cramer's rule); f0: Q there
        det = 4 * a * c - b * b
        x0, y0 = (b * ce - 2 * c * cd) / det, (b * cd - 2 * a * ce) / det
        f0 = cf + 0.5 * (cd * x0 + ce * y0)
        m2 = np.stack([a, b / 2, b / 2, c], axis=1).reshape(-1, 2, 2)
        m2[status != 0] = np.eye(2)  # LAPACK would reject a non-finite matrix
        lam, vec = np.linalg.eigh(m2)
        real = (lam * -f0[:, None] > 0).all(axis=1)
        semi = (np.sqrt(-f0[:, None] / lam) * scale[:, None]).tolist()
    rms = np.sqrt(np.einsum("ri,ri->r", dist, dist) / n).tolist()
    centre = origin + np.stack([x0, y0], axis=1) * scale[:, None]
    out = []
    for i, why in enumerate(status.tolist()):
        if why:
            out.append(FitError(_CONIC_FAILURES[why]))
        elif not real[i]:
            out.append(FitError("the fitted conic is not a real ellipse"))
        else:
            out.append(Ellipse(center=_frozen(centre[i]), axis=_frozen(vec[i, :, 0].copy()),
                               a=semi[i][0], b=semi[i][1], rms=rms[i]))
    return out


def fit_ellipse(points) -> Ellipse:
    """Least-squares ellipse (direct, Halir & Flusser 1998); residuals as Sampson distances.

    Parameters
    ----------
    points : (n, 2) float
        n >= 5 points on an arc of an ellipse.

    Returns
    -------
    Ellipse

    Raises
    ------
    FitError
        Fewer than 5 points, or no ellipse fits them.

    References
    ----------
    Halir & Flusser, Numerically stable direct least squares fitting of ellipses, WSCG (1998).

    Examples
    --------
    >>> import numpy as np
    >>> psi = np.linspace(-1.5, 1.5, 9)
    >>> e = fit_ellipse(np.c_[3 + 2.5 * np.cos(psi), 1 + np.sin(psi)])
    >>> np.round(e.center, 9).tolist(), round(max(e.a, e.b), 9), round(min(e.a, e.b), 9)
    ([3.0, 1.0], 2.5, 1.0)
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 5:
        raise FitError(f"a conic needs at least 5 points, got {len(p)}")
    return _raised(_fit_ellipses(_stacked_design([p]))[0])


@dataclass(frozen=True, slots=True)
class Edge:
    """A leading or trailing edge found round a nose of a closed section.

    Attributes
    ----------
    start, stop : int
        The edge runs over the ordered points ``start, start + 1, ..., stop`` (indices modulo m;
        ``start`` may be negative): the points that lie on one conic within tolerance, the tip
        among them. ``start`` and ``stop`` are the joins with the sides.
    tip : int
        The nose point the run was grown from (an end of the section's diameter).
    sampled : bool
        False when a gap of a defective section touches the run: the edge's shape is then not
        determined and its circle is not reported.
    """

    start: int
    stop: int
    tip: int
    sampled: bool

    def indices(self, m: int) -> np.ndarray:
        """(n,) the run's point indices, modulo m."""
        return np.arange(self.start, self.stop + 1) % m


def fit_edge(ordered_points, tip: int, *, gaps=(), tolerance: float = EDGE_TOLERANCE,
             allowed=None) -> Edge:
    """The edge round ``tip``: the longest run of points about it that lie on one conic.

    Parameters
    ----------
    ordered_points : (m, 2) float
        The section's points in order round it.
    tip : int
        Index of a point at the nose (an end of the section's diameter).
    gaps : iterable of (i, i + 1)
        Gaps of a defective section (``find_gaps``): the run does not grow across them.
    tolerance : float
        Floor of the distance (mm) from the conic below which a point joins the edge; see
        ``EDGE_TOLERANCE``.
    allowed : (m,) bool, optional
        Points that may belong to the edge (``fit_section`` allows those within 20 % of the
        camber length of the nose): on a section whose sides continue the edge's conic smoothly
        (an egg, an ellipse) the run would otherwise run on round the section.

    Returns
    -------
    Edge

    Notes
    -----
    The run starts as the tip and two points either side (an edge carries at least 5 points; the
    paper's and the synthetic CMM's plans put 7-9) and grows one point at a time at either end
    while the new point lies within ``max(tolerance, EDGE_NOISE_FACTOR * rms)`` of the ellipse
    fitted to the run (a circle is an ellipse: the same rule serves circular and elliptical
    edges). A circle tangent to straight-ish sides is found exactly between its tangent points,
    which CMM plans sample; an elliptical edge likewise. With fewer than 5 points in the run the
    circle through 3 points is used.
    """
    p = _as_points2(ordered_points, "ordered_points")
    return _raised(_run_searches([_edge_search(p, tip, gaps, tolerance, allowed)])[0])


def _raised(result):
    """A batch's result for one item: raised if it is the exception it failed with."""
    if isinstance(result, Exception):
        raise result
    return result


def _edge_search(p: np.ndarray, tip: int, gaps, tolerance: float = EDGE_TOLERANCE, allowed=None):
    """:func:`fit_edge`'s search as a generator: it yields misfit requests ``(run points, good)``
    (the arguments of one :func:`_edge_misfits` entry), is sent each one's answer, and returns
    the Edge. :func:`_run_searches` runs many searches at once, their requests stacked."""
    m = len(p)
    gap_starts = {int(i) % m for i, _ in gaps}
    limit = max(3, int(_EDGE_MAX_FRACTION * m))

    may = np.ones(m, bool) if allowed is None else np.asarray(allowed, bool)

    def blocked(i: int) -> bool:  # the step (i, i + 1) is a gap, or leads out of the allowed points
        return (i % m) in gap_starts or not (may[i % m] and may[(i + 1) % m])

    lo, hi = tip, tip
    for _ in range(2):  # the seed: tip +- 2 unless a gap is in the way
        if hi - lo + 1 < limit and not blocked(hi):
            hi += 1
        if hi - lo + 1 < limit and not blocked(lo - 1):
            lo -= 1

    def run(run_lo: int, run_hi: int) -> np.ndarray:
        return p[np.arange(run_lo, run_hi + 1) % m]

    # Grow: a stretch of points joins the run when the circle or ellipse fitted through the run
    # and the stretch leaves no residual above the threshold. Refitting (rather than extrapolating
    # the run's conic) keeps the test at the noise level. Each end gallops: the stretch doubles
    # while it fits and halves when it does not, so a long edge costs O(log n) fits.
    rms = (yield run(lo, hi), 0.0)[1] if hi - lo + 1 >= 6 else 0.0
    step = {-1: 1, 1: 1}
    done = {-1: False, 1: False}
    while not (done[-1] and done[1]):
        for side in (-1, 1):
            if done[side]:
                continue
            room = min(limit, m - 1) - (hi - lo + 1)
            free = 0  # points this end may take before a gap
            while free < room and not blocked(lo - 1 - free if side < 0 else hi + free):
                free += 1
            k = min(step[side], free)
            if k == 0:
                done[side] = True
                continue
            threshold = max(tolerance, EDGE_NOISE_FACTOR * (rms if np.isfinite(rms) else 0.0))
            grown = (lo - k, hi) if side < 0 else (lo, hi + k)
            trial = yield run(*grown), threshold
            if trial[0] <= threshold:
                lo, hi = grown
                rms = trial[1]
                step[side] = 2 * k
            elif k > 1:
                step[side] = k // 2
            else:
                done[side] = True
    touching = any((i % m) in gap_starts for i in range(lo - 1, hi + 1))
    return Edge(start=lo, stop=hi, tip=tip, sampled=not touching and hi - lo + 1 >= 3)


#: Rounds of ``_run_searches`` with at least this many misfits to compute stack them.
_STACK_MIN = 16

#: What the fit of one section's points may raise: a batch keeps it as that section's result.
_FIT_ERRORS = (BladeRepairError, np.linalg.LinAlgError, ValueError)


def _run_searches(searches: list) -> list:
    """The results of edge-search generators (:func:`_edge_search`, :func:`_best_edge`) run in
    lockstep: each round answers the requests of all searches still running, in one
    :func:`_edge_misfits` call when there are ``_STACK_MIN`` of them or more. A search that
    raises one of ``_FIT_ERRORS`` has the exception as its result."""
    results = [None] * len(searches)
    pending = {}

    def advance(i: int, answer) -> None:
        try:
            pending[i] = searches[i].send(answer)
        except StopIteration as stop:
            results[i] = stop.value
        except _FIT_ERRORS as error:  # this search's failure, not the others'
            results[i] = error

    for i in range(len(searches)):
        advance(i, None)
    while pending:
        asked = list(pending.items())
        pending.clear()
        requests = [r for _, r in asked]
        answers = (_edge_misfits(*zip(*requests, strict=True)) if len(requests) >= _STACK_MIN
                   else [_edge_misfit(run, good) for run, good in requests])
        for (i, _), answer in zip(asked, answers, strict=True):
            advance(i, answer)
    return results


def edge_shape(points) -> Circle | Ellipse:
    """The edge's circle, or its ellipse when a circle does not fit the edge points.

    A circle is kept when its residual rms is within 3 times the ellipse's plus 0.1 µm: for points
    on a circle both fits reach the noise (the circle's 2 fewer parameters raise its rms by ~20 %
    for 9 points), while an ellipse of aspect 1.6 leaves a circle residuals of tens of µm.
    """
    return _raised(_edge_shapes([_circle_points(points)])[0])


def _edge_shapes(runs: list) -> list:
    """:func:`edge_shape` of many runs of 3 points or more at once, their circles and ellipses
    stacked: per run its Circle or Ellipse, or the FitError it raises."""
    design = _stacked_design(runs)
    return [circle if isinstance(circle, FitError) or len(run) < 6 or isinstance(ellipse, FitError)
            or circle.rms <= 3.0 * ellipse.rms + 1e-4 else ellipse
            for run, circle, ellipse in zip(runs, _fit_circles(design), _fit_ellipses(design),
                                            strict=True)]


# --- the section ---------------------------------------------------------------------------------


def _rotation_check(rotation) -> np.ndarray:
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (2, 2) or not np.all(np.isfinite(r)):
        raise InputError(f"rotation must be a finite (2, 2) matrix, got shape {r.shape}")
    if not np.allclose(r @ r.T, np.eye(2), atol=1e-9) or np.linalg.det(r) < 0:
        raise InputError("rotation must be a proper rotation (orthonormal, determinant +1); a "
                         "reflection would turn the section clockwise")
    return r


def _frozen_curve(curve: BSpline) -> BSpline:
    """A copy of a periodic 2D spline with read-only knots and coefficients."""
    t = np.array(curve.t, dtype=np.float64)
    c = np.array(curve.c, dtype=np.float64)
    t.flags.writeable = False
    c.flags.writeable = False
    return BSpline.construct_fast(t, c, curve.k, extrapolate=curve.extrapolate)


@dataclass(frozen=True, slots=True, eq=False)
class Section:
    """A closed blade section in four parts: one periodic quintic and four joins.

    Build it with :func:`fit_section`. All methods are vectorised over parameters; u wraps
    modulo 1.

    Attributes
    ----------
    curve : scipy.interpolate.BSpline
        Closed (periodic, C4) quintic in the section plane, counter-clockwise (positive area),
        u in [0, 1), u = 0 at the leading edge's nose point. Read-only arrays.
    joins : (4,) float
        u of the joins LE -> side a, side a -> TE, TE -> side b, side b -> LE, increasing in (0, 1).
        Each is a data parameter, hence a knot of ``curve``.
    part_names : tuple of 4 str
        Names of the parts [joins[3], joins[0] + 1], [joins[0], joins[1]], [joins[1], joins[2]],
        [joins[2], joins[3]]: ``("leading_edge", side a, "trailing_edge", side b)`` with the sides
        ``"suction"`` and ``"pressure"`` in the order the geometry puts them.
    height : float
        Position of the section plane along the frame axis (mm).
    points : (n, 2) float
        The points the curve was fitted through (for a deformed curve: the points it was deformed
        to), in order along the curve.
    u : (n,) float
        Their parameters on ``curve``.
    join_index : (4,) int
        Index into ``points`` of each join, or -1 when ``points`` are not the fitted data.

    Notes
    -----
    The parts are not stored: ``part(name)`` builds the paper's open quintic of a part from the
    closed curve (its values at the knots inside the part, first and second derivatives at the
    joins). In the spline space of the part (knots at those parameters, 6-fold ends) that
    interpolant is unique, and the closed curve's piece satisfies the same conditions, so the two
    are the same curve and the parts meet with C4 (a fortiori G2) continuity.
    """

    curve: BSpline
    joins: np.ndarray
    part_names: tuple[str, str, str, str]
    height: float
    points: np.ndarray
    u: np.ndarray
    join_index: np.ndarray
    _parts: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.curve, BSpline) or self.curve.extrapolate != "periodic":
            raise InputError("Section.curve must be a periodic scipy BSpline")
        if self.curve.c.ndim != 2 or self.curve.c.shape[1] != 2:
            raise InputError(f"Section.curve must be 2D, got coefficients {self.curve.c.shape}")
        joins = np.array(self.joins, dtype=np.float64)
        if joins.shape != (4,) or not (0 <= joins[0] < joins[1] < joins[2] < joins[3] < 1):
            raise InputError(f"Section.joins must be 4 increasing parameters in [0, 1), got {joins}")
        names = tuple(self.part_names)
        if (len(names) != 4 or names[0] != LEADING_EDGE or names[2] != TRAILING_EDGE
                or {names[1], names[3]} != {SUCTION, PRESSURE}):
            raise InputError(f"Section.part_names must be (leading_edge, side, trailing_edge, "
                             f"side), got {names}")
        object.__setattr__(self, "curve", _frozen_curve(self.curve))
        object.__setattr__(self, "joins", _frozen(joins))
        object.__setattr__(self, "part_names", names)
        object.__setattr__(self, "height", float(self.height))
        object.__setattr__(self, "points", _frozen(_as_points2(self.points, "Section.points").copy()))
        object.__setattr__(self, "u", _frozen(np.array(self.u, dtype=np.float64)))
        object.__setattr__(self, "join_index", _frozen(np.array(self.join_index, dtype=np.int64)))

    # --- evaluation ----------------------------------------------------------------------------

    def evaluate(self, u, nu: int = 0) -> np.ndarray:
        """(N, 2) points (nu = 0) or nu-th derivatives with respect to u."""
        return self.curve(np.mod(np.atleast_1d(np.asarray(u, dtype=np.float64)), 1.0), nu)

    def tangent(self, u) -> np.ndarray:
        """(N, 2) unit tangents, counter-clockwise."""
        d = self.evaluate(u, 1)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def normal(self, u) -> np.ndarray:
        """(N, 2) outward unit normals: the tangent turned by -90 degrees, (t_y, -t_x)."""
        t = self.tangent(u)
        return np.column_stack([t[:, 1], -t[:, 0]])

    def curvature(self, u) -> np.ndarray:
        """(N,) signed curvature (1/mm), > 0 where the section is convex."""
        d1, d2 = self.evaluate(u, 1), self.evaluate(u, 2)
        return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3

    @property
    def length(self) -> float:
        """Arc length of the closed section (mm)."""
        return arc_length(self.curve)

    def sample(self, n: int) -> np.ndarray:
        """(n, 2) points at equal arc-length spacing round the section, the first at u = 0."""
        return self.sample_parameters(n)[1]

    def sample_parameters(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(u (n,), points (n, 2))`` at equal arc-length spacing, the first at u = 0."""
        if int(n) != n or n < 2:
            raise InputError(f"number of samples must be an integer >= 2, got {n!r}")
        return sample_arc_length(self.curve, int(n))

    def project(self, points, *, part: str | None = None) -> Projection:
        """Closest points on the section (or on one part) of points in its plane.

        Parameters
        ----------
        points : (N, 2) float
        part : str, optional
            Restrict the feet to this part (the paper's "only the corresponding curve is
            involved").

        Returns
        -------
        bspline.Projection
            ``u`` in [0, 1), ``foot``, unsigned ``distance``.
        """
        q = _as_points2(points, "points")
        window = None if part is None else self.part_range(part)
        return project_points(self.curve, q, window=window)

    # --- parts ---------------------------------------------------------------------------------

    def _part_number(self, name: str) -> int:
        try:
            return self.part_names.index(name)
        except ValueError:
            raise InputError(f"part must be one of {', '.join(self.part_names)}, got {name!r}") from None

    def part_range(self, name: str) -> tuple[float, float]:
        """(u0, u1), u0 < u1, of a part; the leading edge's runs over u = 1: (joins[3], joins[0] + 1)."""
        i = self._part_number(name)
        j = self.joins
        lo, hi = ((j[3], j[0] + 1.0), (j[0], j[1]), (j[1], j[2]), (j[2], j[3]))[i]
        return float(lo), float(hi)

    def part_length(self, name: str) -> float:
        """Arc length of one part (mm)."""
        return arc_length(self.curve, *self.part_range(name))

    def part_knots(self, name: str) -> np.ndarray:
        """The distinct knots of ``curve`` in a part's range (its data parameters), joins included."""
        lo, hi = self.part_range(name)
        every = self._parts.get(_KNOTS_KEY)
        if every is None:
            k = self.curve.k
            t = self.curve.t[k:-k]  # sorted: its distinct values without np.unique's sort
            base = t[np.concatenate([[True], t[1:] != t[:-1]])]
            base = base[base < 1.0]
            every = self._parts[_KNOTS_KEY] = _frozen(np.concatenate([base, base + 1.0]))
        eps = 1e-12
        return every[(every >= lo - eps) & (every <= hi + eps)]

    def part(self, name: str) -> BSpline:
        """The paper's open quintic of one part (section 3, Eqs. 1-6).

        It interpolates the closed curve at the part's knots, with the closed curve's first and
        second derivatives at both joins (the system of ``bspline.interpolate`` with start/end
        conditions), so it is the closed curve's piece on ``part_range(name)``: the parts join
        with C4 continuity. Its control points are computed as the piece's (blossoming).

        Returns
        -------
        BSpline
            Open quintic on ``part_range(name)``; ``m + 4`` control points for the part's m points.
        """
        cached = self._parts.get(name)
        if cached is None:
            self._part_number(name)  # InputError for a name that is not a part's
            self._make_parts()
            cached = self._parts[name]
        return cached

    def _make_parts(self) -> None:
        """All four parts into the cache, their control points in one pass (whoever wants one
        part wants them all: the sections' output)."""
        k = self.curve.k
        knots = []
        for name in self.part_names:
            lo, hi = self.part_range(name)
            knots.append(np.concatenate([np.full(k + 1, lo), self.part_knots(name)[1:-1],
                                         np.full(k + 1, hi)]))
        # That interpolant is unique in the part's spline space and the closed curve's piece is
        # in it, so its control points are the piece's: read off by blossoming (exact, ~10x
        # cheaper than solving the interpolation system, which met the piece to ~1e-10).
        for name, t, c in zip(self.part_names, knots, _clamped_pieces(self.curve, knots),
                              strict=True):
            self._parts[name] = BSpline.construct_fast(_frozen(t), _frozen(c), k, extrapolate=False)

    def part_indices(self, name: str) -> np.ndarray:
        """Indices into ``points`` of the points on a part (both joins included), in order."""
        lo, hi = self.part_range(name)
        u = self.u
        eps = 1e-12
        if name == LEADING_EDGE:
            return np.concatenate([np.flatnonzero(u >= lo - eps), np.flatnonzero(u <= hi - 1 + eps)])
        return np.flatnonzero((u >= lo - eps) & (u <= hi + eps))

    # --- new sections --------------------------------------------------------------------------

    def transformed(self, rotation, translation) -> Section:
        """The section moved by ``x -> R x + T`` (control points and points; exact by the affine
        invariance of B-splines, paper Eq. 9). R must be a proper rotation."""
        r = _rotation_check(rotation)
        t = np.asarray(translation, dtype=np.float64).reshape(-1)
        if t.shape != (2,) or not np.all(np.isfinite(t)):
            raise InputError(f"translation must be 2 finite numbers, got {t.tolist()}")
        c = np.asarray(self.curve.c) @ r.T + t  # the padded periodic copies move alike
        curve = BSpline.construct_fast(self.curve.t, c, self.curve.k, extrapolate="periodic")
        return Section(curve, self.joins, self.part_names, self.height, self.points @ r.T + t,
                       self.u, self.join_index)

    def with_curve(self, curve: BSpline, *, points=None) -> Section:
        """The same section (joins, parts, knots) with a new closed curve, e.g. after deformation.

        Parameters
        ----------
        curve : BSpline
            Periodic 2D quintic with this section's knots (``bspline.with_control_points``).
        points : (n, 2) float, optional
            The measured points the new curve was fitted or deformed to; their parameters become
            ``u`` (closest points). Default: the new curve's points at this section's ``u``.
        """
        if (not isinstance(curve, BSpline) or curve.k != self.curve.k
                or curve.extrapolate != "periodic" or len(curve.t) != len(self.curve.t)
                or not np.allclose(curve.t, self.curve.t, rtol=0, atol=1e-12)):
            raise InputError("with_curve needs a periodic spline with the section's degree and knots")
        if points is None:
            return Section(curve, self.joins, self.part_names, self.height,
                           curve(np.mod(self.u, 1.0)), self.u, self.join_index)
        q = _as_points2(points, "points")
        u = project_points(curve, q).u
        order = np.argsort(u, kind="stable")
        return Section(curve, self.joins, self.part_names, self.height, q[order], u[order],
                       np.full(4, -1))


#: Parameters of the samples of a curve that :func:`_side_names` takes.
_SIDE_RING = np.linspace(0.0, 1.0, 256, endpoint=False)


def _side_names(curve: BSpline, joins: np.ndarray) -> tuple[str, str]:
    """(side a, side b) names: the suction side is the one the camber bows towards.

    Going counter-clockwise from the leading edge, side a runs on the right of the chord line
    LE -> TE, so a camber line bowing to the right makes side a the suction side. The bow is the
    mean offset from the chord line of the midpoints between the two sides at 15 stations along it
    (15-85 % of the chord); the chord runs from the point farthest from the leading-edge part's
    middle to the point farthest from that. The sides are not taken from the joins: an edge run
    that reaches far along one side (a thin tip section's trailing edge at 5 µm noise) moved the
    trailing-edge part's middle onto that side and left it a part of that side, and the mean
    offsets of the two sides, the bow before, named them the other way round. An uncambered
    section (bow below 1e-9 of the chord) is named side a = suction, arbitrarily.
    """
    u = np.append(_SIDE_RING, np.mod(joins[3] + ((joins[0] + 1 - joins[3]) / 2), 1.0))
    samples = curve(u)
    ring, le_mid = samples[:-1], samples[-1]
    te_tip = ring[np.argmax(np.linalg.norm(ring - le_mid, axis=1))]
    le_tip = ring[np.argmax(np.linalg.norm(ring - te_tip, axis=1))]
    axis = te_tip - le_tip
    chord = float(np.linalg.norm(axis))
    axis /= chord
    rel = ring - le_tip
    x, y = rel @ axis, axis[0] * rel[:, 1] - axis[1] * rel[:, 0]  # along, left of LE -> TE
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    station = chord * np.linspace(0.15, 0.85, 15)[:, None]
    cross = (x - station) * (x1 - station) < 0                       # (stations, segments)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = y + (y1 - y) * (station - x) / (x1 - x)
    top = np.where(cross, at, -np.inf).max(axis=1)
    bottom = np.where(cross, at, np.inf).min(axis=1)
    bow = float(np.mean((top + bottom) / 2))
    return (SUCTION, PRESSURE) if bow <= 1e-9 * chord else (PRESSURE, SUCTION)


def fit_section(points2, *, height: float = 0.0, exponent: float = 0.5,
                tol: Tolerances = DEFAULT_TOLERANCES, leading_edge_near=None) -> Section:
    """The closed four-part section through the points of one intact section (paper section 3).

    Parameters
    ----------
    points2 : (m, 2) float
        The measured points in the section plane, in any order, m >= 10.
    height : float
        Position of the section plane along the frame axis (mm).
    exponent : float
        Parameterisation: 0.5 centripetal (default), 1 chord length. Centripetal is measured to
        be the better on sections with dense edges and sparse sides (see the module notes and
        ``tests/test_section.py``).
    tol : Tolerances
        ``tol.duplicate`` rejects coincident points.
    leading_edge_near : (2,) float, optional
        A point near the leading edge (e.g. a neighbouring section's O1): the nearer edge is then
        the leading edge. Without it the leading edge is the edge nearer the section's area
        centroid (airfoils are thickest in their front half) where that one is clearly nearer
        (:data:`CENTROID_DECIDES`), else the blunter edge (larger radius; the nearer one when the
        radii are within 10 %). (The blunter edge came first until a compressor section with the
        larger trailing-edge circle was named the wrong way round, and its sides with it.)

    Returns
    -------
    Section

    Raises
    ------
    InputError
        Too few, non-finite, duplicate or collinear points.
    FitError
        The points cannot be ordered, or an edge cannot be separated from the sides.

    Examples
    --------
    >>> import numpy as np
    >>> phi = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> pts = np.c_[20 * np.cos(phi), 2 * np.sin(phi) * (1.2 - 0.5 * np.cos(phi))]
    >>> s = fit_section(pts[::-1])
    >>> s.part_names[0], s.part_names[2], bool(s.evaluate(0.0)[0, 0] < -19.9)
    ('leading_edge', 'trailing_edge', True)
    """
    p = _check_section_points(points2, tol)
    index, _, t = _order(p)
    section, _ = _split(p[index], t, height=height, exponent=exponent,
                        leading_edge_near=leading_edge_near)
    return section


def _check_section_points(points2, tol: Tolerances) -> np.ndarray:
    p = _as_points2(points2, "points2")
    m = len(p)
    if m < MIN_SECTION_POINTS:
        raise InputError(f"a section needs at least {MIN_SECTION_POINTS} points (3 on each edge), "
                         f"got {m}")
    pairs = cKDTree(p).query_pairs(tol.duplicate, output_type="ndarray")
    if pairs.size:
        i, j = pairs[0]
        raise InputError(f"points {i} and {j} of the section coincide (closer than "
                         f"{tol.duplicate:g} mm)")
    return p


def _fit_ordered(ordered, t, *, height: float = 0.0, exponent: float = 0.5,
                 tol: Tolerances = DEFAULT_TOLERANCES, leading_edge_near=None) -> Section:
    """``fit_section`` of points already ordered by ``_order`` (``ordered = p[index]``, ``t`` its
    third result): the same Section without ordering them a second time (ordering is half the
    cost of a fit; ordering ordered points gives the identity and the same camber coordinates to
    round-off, checked on every preset)."""
    fit, = _fit_ordered_sections([ordered], [t], [height], exponent=exponent, tol=tol,
                                 leading_edge_near=[leading_edge_near])
    return _raised(fit)


def _fit_ordered_sections(ordered_list, t_list, heights, *, exponent: float = 0.5,
                          tol: Tolerances = DEFAULT_TOLERANCES, leading_edge_near=None) -> list:
    """``_fit_ordered`` of many sections at once (:func:`_split_sections`: the searches'
    decisions are those of one section alone).

    Parameters
    ----------
    ordered_list, t_list : sequences of (m_i, 2) and (m_i,) float
        Per section, its ordered points and their camber coordinates (``_fit_ordered``).
    heights : sequence of float
    exponent, tol
        As ``_fit_ordered``'s, for every section.
    leading_edge_near : sequence of (2,) float or None, optional
        Per section, as ``_fit_ordered``'s.

    Returns
    -------
    list
        Per section, the Section ``_fit_ordered`` returns or the exception (one of
        ``_FIT_ERRORS``) it raises; any other exception is raised.
    """
    near = [None] * len(ordered_list) if leading_edge_near is None else list(leading_edge_near)
    results, jobs = [None] * len(ordered_list), []
    for n, (ordered, t) in enumerate(zip(ordered_list, t_list, strict=True)):
        try:
            jobs.append((n, _check_section_points(ordered, tol), np.asarray(t, dtype=np.float64)))
        except _FIT_ERRORS as error:
            results[n] = error
    splits = _split_sections([p for _, p, _ in jobs], [t for _, _, t in jobs], [()] * len(jobs),
                             heights=[heights[n] for n, _, _ in jobs], exponent=exponent,
                             leading_edge_near=[near[n] for n, _, _ in jobs])
    for (n, _, _), split in zip(jobs, splits, strict=True):
        results[n] = split if isinstance(split, Exception) else split[0]
    return results


def _best_edge(ordered: np.ndarray, tip: int, gaps, allowed):
    """The longest edge run grown from the tip or one of its neighbours (a tip next to the end
    of an arc would seed the conic with a side point): a search for :func:`_run_searches`."""
    m = len(ordered)
    best = yield from _edge_search(ordered, tip, gaps, allowed=allowed)
    for seed in (tip - 1, tip + 1):
        if best.stop - best.start >= 6:
            break
        e = yield from _edge_search(ordered, seed % m, gaps, allowed=allowed)
        if e.stop - e.start > best.stop - best.start:
            best = e
    if best.stop - best.start < 2:  # a gap on both sides of the tip: keep 3 points, unsampled
        best = Edge(start=best.tip - 1, stop=best.tip + 1, tip=best.tip, sampled=False)
    return best


#: Key of the curve's distinct knots (over two periods) in a Section's cache.
_KNOTS_KEY = ("distinct knots",)
#: Key of an edge's conic in a Section's cache (``features`` reads it): a tuple, never a part name.
EDGE_SHAPE_KEY = "edge shape"


def _split(ordered: np.ndarray, t: np.ndarray, *, height: float, exponent: float,
           leading_edge_near=None, gaps=()) -> tuple[Section, int]:
    """The Section of ordered points (t: their coordinate along the rough camber line).

    Returns the section and the shift: ``section.points[i] == ordered[(i + shift) % m]``.
    """
    return _raised(_split_sections([ordered], [t], [gaps], heights=[height], exponent=exponent,
                                   leading_edge_near=[leading_edge_near])[0])


def _split_sections(ordered_list: list, t_list: list, gaps_list: list, *, heights, exponent: float,
                    leading_edge_near) -> list:
    """:func:`_split` of many sections at once: their edge searches run in lockstep, each
    round's misfits stacked (:func:`_run_searches`), and the shapes of all their edges are
    fitted together (:func:`_edge_shapes`).

    Parameters
    ----------
    ordered_list, t_list, gaps_list : sequences
        Per section, :func:`_split`'s ``ordered``, ``t`` and ``gaps``.
    heights, leading_edge_near : sequences
        Per section, :func:`_split`'s ``height`` and ``leading_edge_near``.
    exponent : float

    Returns
    -------
    list
        Per section, the (Section, shift) :func:`_split` returns or the exception (one of
        ``_FIT_ERRORS``) it raises.
    """
    found = _run_searches([search for ordered, t, gaps in zip(ordered_list, t_list, gaps_list, strict=True)
                           for search in _edge_searches(ordered, t, gaps)])
    pairs = [found[2 * s: 2 * s + 2] for s in range(len(ordered_list))]
    runs = [(s, k, ordered[e.indices(len(ordered))])
            for s, (ordered, edges) in enumerate(zip(ordered_list, pairs, strict=True))
            if not any(isinstance(e, Exception) for e in edges)
            for k, e in enumerate(edges) if e.sampled]
    # an edge probed with 3 points all but in a line has no conic: its split goes on without
    shapes = {(s, k): None if isinstance(shape, FitError) else shape
              for (s, k, _), shape in zip(runs, _edge_shapes([r for _, _, r in runs]) if runs else [],
                                          strict=True)}
    results = []
    for s, (ordered, edges) in enumerate(zip(ordered_list, pairs, strict=True)):
        try:
            results.append(_split_at(ordered, [_raised(e) for e in edges],
                                     [shapes.get((s, k)) for k in range(2)], height=heights[s],
                                     exponent=exponent, leading_edge_near=leading_edge_near[s]))
        except _FIT_ERRORS as error:
            results.append(error)
    return results


def _edge_searches(ordered: np.ndarray, t: np.ndarray, gaps) -> list:
    """The searches (:func:`_best_edge`) for the two edges of ordered points, about the ends of
    their camber coordinate t."""
    tips = (int(np.argmin(t)), int(np.argmax(t)))
    depth = _EDGE_MAX_DEPTH * (t.max() - t.min())
    allowed = (t <= t.min() + depth, t >= t.max() - depth)
    return [_best_edge(ordered, tip, gaps, ok) for tip, ok in zip(tips, allowed, strict=True)]


#: The edge nearer the section's area centroid is the leading edge where its distance is under this
#: fraction of the other's (airfoils are thickest in their front half); else the blunter edge.
CENTROID_DECIDES = 0.9


def _split_at(ordered: np.ndarray, edges: list, shapes: list, *, height: float, exponent: float,
              leading_edge_near=None) -> tuple[Section, int]:
    """:func:`_split` of ordered points whose two edges (the results of ``_edge_searches``)
    are found, with their shapes (:func:`edge_shape`; None for an edge not sampled or that no
    conic fits)."""
    m = len(ordered)
    radii = [None if shape is None else shape.radius if isinstance(shape, Circle)
             else _across(shape, ordered[e.tip % m]) for e, shape in zip(edges, shapes, strict=True)]
    # airfoils are thickest, so heaviest, in their front half: the edge nearer the area centroid
    # leads where the centroid is clearly nearer one (under 0.9 of the distance to the other);
    # else the blunter edge
    centroid = _polygon_centroid(ordered)
    to_centroid = [float(np.linalg.norm(ordered[e.tip % m] - centroid)) for e in edges]
    if leading_edge_near is not None:
        near = np.asarray(leading_edge_near, dtype=np.float64).reshape(2)
        le = int(np.argmin([np.linalg.norm(ordered[e.tip % m] - near) for e in edges]))
    elif min(to_centroid) < CENTROID_DECIDES * max(to_centroid):
        le = int(np.argmin(to_centroid))
    elif None not in radii and max(radii) > 1.1 * min(radii):
        le = int(np.argmax(radii))
    else:
        le = int(np.argmin(to_centroid))
    e_le, e_te = edges[le], edges[1 - le]
    # u = 0 at the leading edge's tip, inside the leading-edge part
    shift = e_le.tip if e_le.start < e_le.tip < e_le.stop else (e_le.start + e_le.stop) // 2
    le_run = (e_le.start - shift, e_le.stop - shift)
    te_start = (e_te.start - shift) % m
    te_run = (te_start, te_start + (e_te.stop - e_te.start))
    join_index = np.array([le_run[1], te_run[0], te_run[1], le_run[0] + m])
    if not (0 < join_index[0] < join_index[1] < join_index[2] < join_index[3] < m):
        raise FitError("the leading- and trailing-edge arcs overlap or leave a side without "
                       "points between them: too few points on the sides")
    ordered = np.roll(ordered, -shift, axis=0)
    u = parameterize(ordered, closed=True, exponent=exponent)
    curve = interpolate_closed(ordered, u)
    joins = u[join_index]
    side_a, side_b = _side_names(curve, joins)
    section = Section(curve=curve, joins=joins,
                      part_names=(LEADING_EDGE, side_a, TRAILING_EDGE, side_b),
                      height=height, points=ordered, u=u, join_index=join_index)
    # The edge parts' points are these runs: their conics, which picked the leading edge,
    # are the features' too (``features`` fits the curve at the same points, equal to ~1e-14).
    for name, shape in ((LEADING_EDGE, shapes[le]), (TRAILING_EDGE, shapes[1 - le])):
        if shape is not None:
            section._parts[(EDGE_SHAPE_KEY, name)] = shape
    return section, shift


def _across(ellipse: Ellipse, tip: np.ndarray) -> float:
    """The semi-axis of an edge ellipse across the edge: the one more nearly normal to the nose
    direction (centre -> tip)."""
    nose = tip - ellipse.center
    along_a = abs(float(ellipse.axis @ nose)) / max(float(np.linalg.norm(nose)), 1e-300)
    return ellipse.b if along_a >= np.sqrt(0.5) else ellipse.a


def _polygon_centroid(p: np.ndarray) -> np.ndarray:
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = cross.sum() / 2
    return np.array([np.sum((p[:, 0] + q[:, 0]) * cross), np.sum((p[:, 1] + q[:, 1]) * cross)]) / (6 * area)
