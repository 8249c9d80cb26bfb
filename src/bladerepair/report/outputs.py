"""The files of a repair output folder, read back: for ``compare`` and for the report.

Everything that ``compare`` and ``report.html`` show is derived from the FILES of the folder
(contract section 2), so that a folder can be compared or reported on later, elsewhere:

``sections.csv``   the final section curves (``section,status,x,y,z``, in order along each curve)
``points.csv``     the measured points used (``section,status,x,y,z``); optional
``sections.json``  features (leading/trailing-edge centres) and part names; optional
``summary.json``   per-section numbers, messages and timings; needed by the report only
``surface.step``   the lofted surface (or ``surface.igs``), when no surface is passed in

Two derived things live here because ``compare``, the figures and the report all use them:

* :class:`Unrolling`, the position *along the section* of a surface point: the signed fraction of
  the section's arc length from the leading-edge point, in [-0.5, 0.5), positive in the
  counter-clockwise direction (increasing surface u, towards "side a" of ``Section.part_names``).
  The leading-edge point of a height is the point of the surface's plane section there that lies
  furthest in the direction from the trailing-edge centre to the leading-edge centre
  (``sections.json`` features, interpolated linearly in height between sections); without the
  features, the two points of a section furthest apart are its edges and the one nearer the area
  centroid is the leading edge (airfoils are thickest in their front half).
* :class:`RepairedRegion`, see :func:`repaired_region` for its definition.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from itertools import repeat
from pathlib import Path

import numpy as np

from bladerepair.errors import InputError
from bladerepair.section import Frame

__all__ = [
    "RepairOutputs",
    "RepairedRegion",
    "Unrolling",
    "read_outputs",
    "repaired_region",
    "surface_v_at_heights",
]

REPAIRED = "repaired"

#: Samples along a section used to place measured points and gap ends (the plane section of the
#: surface as a polyline; 2000 points put a gap end within ~1e-5 of the perimeter).
ALONG_SAMPLES = 2000


# --- reading ------------------------------------------------------------------------------------


def _read_table(path: Path, *, required: bool, hint: str) -> list[str] | None:
    """Lines (without the header) of a ``section,status,x,y,z`` file, or None when missing."""
    if not path.is_file():
        if required:
            raise InputError(f"{path}: no such file; {hint}")
        return None
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if not lines or [c.strip().lower() for c in lines[0].split(",")][:5] != [
        "section", "status", "x", "y", "z",
    ]:
        raise InputError(f"{path}: expected the header section,status,x,y,z")
    return lines[1:]


def _parse_rows(path: Path, lines: list[str]):
    """(ids, status, xyz) of the lines of a ``section,status,x,y,z`` table."""
    n = len(lines)
    if n and set(map(str.count, lines, repeat(",", n))) == {4}:
        # Five cells on every line (the files the repair writes): converted a column at a time,
        # by the same int and float as the loop below (2x faster); a bad cell is left to the
        # loop, which names its line.
        cells = ",".join(lines).split(",")
        try:
            ids = np.fromiter(map(int, cells[0::5]), np.int64, n)
            xyz = np.stack([np.fromiter(map(float, cells[k::5]), np.float64, n) for k in (2, 3, 4)],
                           axis=1)
        except (ValueError, OverflowError):
            pass
        else:
            return _finite(path, ids, [c.strip() for c in cells[1::5]], xyz)
    ids = np.empty(n, dtype=np.int64)
    xyz = np.empty((n, 3))
    status = []
    for i, cells in enumerate(ln.split(",") for ln in lines):
        try:
            ids[i] = int(cells[0])
            xyz[i] = (float(cells[2]), float(cells[3]), float(cells[4]))
        except (ValueError, IndexError):
            raise InputError(f"{path}, line {i + 2}: expected section,status,x,y,z numbers") from None
        status.append(cells[1].strip())
    return _finite(path, ids, status, xyz)


def _finite(path: Path, ids: np.ndarray, status: list[str], xyz: np.ndarray):
    """(ids, status, xyz), after checking that the coordinates are finite."""
    if not np.all(np.isfinite(xyz)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(xyz), axis=1))[0])
        raise InputError(f"{path}, line {bad + 2}: coordinates must be finite")
    return ids, status, xyz


def _read_json(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable JSON file ({exc})") from None


def _infer_frame(curves: list[np.ndarray]) -> Frame:
    """The stacking axis from the section planes (SVD normal of each section, averaged), oriented
    so that height grows with the section order (ascending id = ascending height)."""
    normals = []
    for c in curves:
        centred = c - c.mean(axis=0)
        normals.append(np.linalg.svd(centred, full_matrices=False)[2][-1])
    normals = np.array(normals)
    normals *= np.sign(normals @ normals[0])[:, None]
    axis = normals.mean(axis=0)
    axis /= np.linalg.norm(axis)
    # Snap to a coordinate axis when it is one to round-off (keeps e1, e2 = x, y exactly for +z).
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[k]) - 1.0) < 1e-10:
        axis = np.sign(axis[k]) * np.eye(3)[k]
    means = np.array([c.mean(axis=0) @ axis for c in curves])
    if len(means) > 1 and means[-1] < means[0]:
        axis = -axis
    return Frame.from_axis(axis)


def _signed_area(p2: np.ndarray) -> float:
    x, y = p2[:, 0], p2[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _area_centroid(p2: np.ndarray) -> np.ndarray:
    x, y = p2[:, 0], p2[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = cross.sum() / 2
    if abs(a) < 1e-300:
        return p2.mean(axis=0)
    return np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * a)


def _le_direction_from_shape(p2: np.ndarray) -> np.ndarray:
    """Unit 2D direction trailing edge -> leading edge of a section polygon (fallback rule)."""
    step = max(1, len(p2) // 400)
    q = p2[::step]
    d2 = ((q[:, None, :] - q[None, :, :]) ** 2).sum(axis=-1)
    i, j = np.unravel_index(int(np.argmax(d2)), d2.shape)
    a, b = q[i], q[j]
    centroid = _area_centroid(p2)
    le, te = (a, b) if np.linalg.norm(a - centroid) < np.linalg.norm(b - centroid) else (b, a)
    d = le - te
    return d / np.linalg.norm(d)


@dataclass(frozen=True, eq=False)
class RepairOutputs:
    """A repair output folder, read back.

    Attributes
    ----------
    out_dir : Path
    section_ids : (S,) int
        Ascending section order as in ``sections.csv``.
    status : tuple of str
        ``intact`` or ``repaired`` per section.
    heights : (S,) float
        Heights along the frame axis (mm).
    curves : tuple of (n, 3) float
        The final section curves (``sections.csv``), in order along each curve.
    measured : tuple of (m, 3) float
        The measured points of each section (``points.csv``; empty when the file is missing).
    frame : Frame
        Stacking axis inferred from the section planes.
    le_directions : (S, 2) float
        Unit in-plane direction trailing edge -> leading edge of each section.
    side_names : (str, str)
        Names of the part counter-clockwise after the leading edge ("side a") and before it.
    summary, sections_doc : dict or None
        ``summary.json`` and ``sections.json``.
    surface : BladeSurface or None
        The lofted surface (passed in, or read from ``surface.step``/``surface.igs``).
    surface_path : Path or None
        Where the surface was read from (None when passed in).
    """

    out_dir: Path
    section_ids: np.ndarray
    status: tuple
    heights: np.ndarray
    curves: tuple
    measured: tuple
    frame: Frame
    le_directions: np.ndarray
    side_names: tuple
    summary: dict | None = None
    sections_doc: dict | None = None
    surface: object = None
    surface_path: Path | None = None

    @property
    def n_sections(self) -> int:
        return len(self.section_ids)

    @property
    def repaired_indices(self) -> np.ndarray:
        return np.array([i for i, s in enumerate(self.status) if s == REPAIRED], dtype=np.int64)

    def index_of(self, section_id: int) -> int:
        hits = np.flatnonzero(self.section_ids == int(section_id))
        if not hits.size:
            raise KeyError(section_id)
        return int(hits[0])

    def summary_row(self, section_id: int) -> dict:
        """The ``summary.json`` row of a section ({} when there is none)."""
        for row in (self.summary or {}).get("sections", []):
            if row.get("section") == int(section_id):
                return row
        return {}


def _surface_file(out_dir: Path) -> Path | None:
    for name in ("surface.step", "surface.stp", "surface.igs", "surface.iges"):
        if (out_dir / name).is_file():
            return out_dir / name
    return None


def read_outputs(out_dir, *, surface=None, need_surface: bool = True,
                 need_summary: bool = False, load_surface: bool = True) -> RepairOutputs:
    """Read a repair output folder (contract section 2).

    Parameters
    ----------
    out_dir : path-like
    surface : BladeSurface, optional
        The lofted surface in memory; otherwise read from ``surface.step`` (or ``.igs``).
    need_surface : bool
        Raise when there is no surface (compare); otherwise leave ``surface`` None (report).
    need_summary : bool
        Raise when ``summary.json`` is missing.
    load_surface : bool
        Read the surface file when no surface is passed in (False: leave ``surface`` None).

    Raises
    ------
    InputError
        The folder or ``sections.csv`` is missing ("run bladerepair repair first"), a file is
        unreadable, or the surface is needed and missing.
    """
    out = Path(out_dir)
    hint = "run bladerepair repair first"
    if not out.is_dir():
        raise InputError(f"{out}: no such folder; {hint}")
    sections_csv = out / "sections.csv"
    lines = _read_table(sections_csv, required=True, hint=f"{out} is not a repair output ({hint})")
    ids, status_rows, xyz = _parse_rows(sections_csv, lines)
    if len(ids) == 0:
        raise InputError(f"{sections_csv}: no sections")
    order_ids = list(dict.fromkeys(ids.tolist()))  # file order
    curves, status = [], []
    for sid in order_ids:
        m = ids == sid
        curves.append(xyz[m])
        st = {status_rows[i] for i in np.flatnonzero(m)}
        if len(st) != 1:
            raise InputError(f"{sections_csv}: section {sid} has mixed status {sorted(st)}")
        status.append(st.pop())
        if m.sum() < 8:
            raise InputError(f"{sections_csv}: section {sid} has only {int(m.sum())} points")
    if len(curves) < 2:
        raise InputError(f"{sections_csv}: a blade surface needs at least 2 sections, got {len(curves)}")
    frame = _infer_frame(curves)
    heights = np.array([float(np.mean(c @ frame.axis)) for c in curves])
    if np.any(np.diff(heights) <= 0):
        raise InputError(f"{sections_csv}: section heights must increase with the section order")

    points_csv = out / "points.csv"
    plines = _read_table(points_csv, required=False, hint="")
    measured = [np.zeros((0, 3)) for _ in order_ids]
    if plines is not None:
        pids, _, pxyz = _parse_rows(points_csv, plines)
        for k, sid in enumerate(order_ids):
            measured[k] = pxyz[pids == sid]

    summary = _read_json(out / "summary.json")
    if need_summary and summary is None:
        raise InputError(f"{out / 'summary.json'}: no such file; {hint}")
    sections_doc = _read_json(out / "sections.json")

    le_dirs = np.empty((len(curves), 2))
    side_names = ("side a", "side b")
    by_id = {}
    if sections_doc:
        by_id = {int(s.get("section")): s for s in sections_doc.get("sections", [])
                 if s.get("section") is not None}
    for k, (sid, c) in enumerate(zip(order_ids, curves, strict=True)):
        p2, _ = frame.to_plane(c)
        feat = (by_id.get(int(sid)) or {}).get("features") or {}
        le, te = feat.get("le_center"), feat.get("te_center")
        d = None
        if le is not None and te is not None:
            le2, _ = frame.to_plane(np.asarray(le, float)[None, :])
            te2, _ = frame.to_plane(np.asarray(te, float)[None, :])
            d = (le2 - te2)[0]
            d = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else None
        le_dirs[k] = _le_direction_from_shape(p2) if d is None else d
    for s in by_id.values():
        names = [p.get("name") for p in s.get("parts", [])]
        if "leading_edge" in names and len(names) == 4:
            i = names.index("leading_edge")
            after, before = names[(i + 1) % 4], names[(i + 3) % 4]
            if after not in ("trailing_edge",) and before not in ("trailing_edge",):
                side_names = (str(after), str(before))
            break

    surface_path = None
    if surface is None and (load_surface or need_surface):
        surface_path = _surface_file(out)
        if surface_path is not None:
            from bladerepair.io.cad import read_surface

            surface = read_surface(surface_path)
        elif need_surface:
            raise InputError(f"{out}: no surface.step or surface.igs; {hint}")
    return RepairOutputs(
        out_dir=out, section_ids=np.array(order_ids, dtype=np.int64), status=tuple(status),
        heights=heights, curves=tuple(curves), measured=tuple(measured), frame=frame,
        le_directions=le_dirs, side_names=side_names, summary=summary, sections_doc=sections_doc,
        surface=surface, surface_path=surface_path,
    )


# --- the surface's height parameter ---------------------------------------------------------------


def surface_v_at_heights(surface, frame: Frame, heights) -> np.ndarray:
    """Parameters v of the surface's rows at the given heights (mm).

    A loft (``bladerepair.surface.loft_sections``) has ``v = height`` exactly, and so has its
    STEP/IGES file; that is checked on a grid of points and used. Otherwise v is found from the
    mean height of the iso-v rows, which must be monotone (a blade surface with v along the span).

    Raises
    ------
    InputError
        If the surface's v does not run along the span.
    """
    h = np.atleast_1d(np.asarray(heights, dtype=np.float64))
    v_lo, v_hi = surface.domain_v
    u, v = surface.grid_parameters(16, 9)
    grid = surface.evaluate_grid(u, v) @ frame.axis  # (9, 16) heights
    scale = max(1.0, float(np.abs(grid).max()))
    if np.abs(grid - v[:, None]).max() <= 1e-7 * scale:
        return h
    vs = np.linspace(v_lo, v_hi, 513)
    mean_h = (surface.evaluate_grid(u, vs) @ frame.axis).mean(axis=1)
    if np.all(np.diff(mean_h) < 0):
        vs, mean_h = vs[::-1], mean_h[::-1]
    if not np.all(np.diff(mean_h) > 0):
        raise InputError("the surface's v parameter does not run along the stacking axis; "
                         "expected a lofted blade surface")
    return np.interp(h, mean_h, vs)


# --- position along the section -----------------------------------------------------------------


def _interp_directions(heights: np.ndarray, dirs: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Unit 2D directions interpolated linearly in height (held constant beyond the ends)."""
    if len(heights) == 1:
        return np.repeat(dirs[:1], len(h), axis=0)
    x = np.interp(h, heights, dirs[:, 0])
    y = np.interp(h, heights, dirs[:, 1])
    d = np.c_[x, y]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class Unrolling:
    """The unrolled coordinates of a blade surface: (position along the section, height).

    See the module docstring for the definition of the position ``along`` (the signed fraction of
    the arc length from the leading-edge point, in [-0.5, 0.5)).

    Attributes
    ----------
    frame : Frame
    heights : (S,) float
        Section heights at which ``le_directions`` are given.
    le_directions : (S, 2) float
    """

    frame: Frame
    heights: np.ndarray
    le_directions: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, outputs: RepairOutputs) -> Unrolling:
        return cls(outputs.frame, np.asarray(outputs.heights), np.asarray(outputs.le_directions))

    def rows(self, points: np.ndarray, row_heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position along the section of closed rows of points.

        Parameters
        ----------
        points : (n_v, n_u, 3) float
            Each row a closed loop round the blade (a plane section), in order.
        row_heights : (n_v,) float

        Returns
        -------
        along : (n_v, n_u) float
            In [-0.5, 0.5), 0 at the leading-edge point of the row.
        perimeter : (n_v,) float
            Length of each closed row (mm).
        """
        p = np.asarray(points, dtype=np.float64)
        n_v, n_u = p.shape[:2]
        flat2, _ = self.frame.to_plane(p.reshape(-1, 3))
        p2 = flat2.reshape(n_v, n_u, 2)
        seg = np.linalg.norm(np.roll(p2, -1, axis=1) - p2, axis=2)  # (n_v, n_u) i -> i+1
        perimeter = seg.sum(axis=1)
        cum = np.concatenate([np.zeros((n_v, 1)), np.cumsum(seg, axis=1)[:, :-1]], axis=1)
        d = _interp_directions(self.heights, self.le_directions, np.asarray(row_heights, float))
        proj = np.einsum("vud,vd->vu", p2, d)
        nose = np.argmax(proj, axis=1)
        # Sub-sample nose: the vertex of the parabola through the extreme sample and its two
        # neighbours (index offset in [-1/2, 1/2]), so that rows sampled differently agree.
        rows_ = np.arange(n_v)
        fm, f0, fp = proj[rows_, nose - 1], proj[rows_, nose], proj[rows_, (nose + 1) % n_u]
        curv = fm - 2 * f0 + fp
        offset = np.where(curv < 0, 0.5 * (fm - fp) / np.where(curv < 0, curv, -1.0), 0.0)
        offset = np.clip(offset, -0.5, 0.5)
        seg_at = np.where(offset >= 0, seg[rows_, nose], seg[rows_, nose - 1])
        nose_arc = cum[rows_, nose] + offset * seg_at
        # Orientation of each row: counter-clockwise rows count along u, clockwise ones against.
        x, y = p2[..., 0], p2[..., 1]
        area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
        sign = np.where(area >= 0, 1.0, -1.0)
        frac = (cum - nose_arc[:, None]) / perimeter[:, None]
        along = np.mod(sign[:, None] * frac + 0.5, 1.0) - 0.5
        return along, perimeter

    def section_polyline(self, surface, v: float, height: float, n: int = ALONG_SAMPLES):
        """(points (n, 3), along (n,), perimeter) of the surface row at parameter v."""
        return self.section_polylines(surface, [v], [height], n)[0]

    def section_polylines(self, surface, vs, heights, n: int = ALONG_SAMPLES) -> list:
        """:meth:`section_polyline` of several rows, those not cached evaluated together (one
        grid and one :meth:`rows`: a row at a time cost 2-3 ms of set-up each)."""
        keys = [(id(surface), float(v), int(n)) for v in vs]
        todo = {k: h for k, h in zip(keys, heights, strict=True) if k not in self._cache}
        if todo:
            u, _ = surface.grid_parameters(n, 2)
            pts = surface.evaluate_grid(u, np.array([k[1] for k in todo]))  # (rows, n, 3)
            along, perim = self.rows(pts, np.array(list(todo.values()), dtype=np.float64))
            for i, k in enumerate(todo):
                self._cache[k] = (pts[i], along[i], float(perim[i]))
        return [self._cache[k] for k in keys]

    def along_points(self, polyline3: np.ndarray, along: np.ndarray, points3: np.ndarray) -> np.ndarray:
        """Position along the section of points near a closed polyline (its own ``along``).

        Each point goes to its nearest point on the polyline (segments, in the section plane):
        among the segments at its 8 nearest vertices (a KD-tree), which is the nearest of all
        segments whenever it is closer than the 8th vertex less half the longest segment (a
        segment's closest point lies within half its length of a vertex); any other point is
        checked against every segment. The same segment as the exhaustive search, lowest index
        first on ties.
        """
        if len(points3) == 0:
            return np.zeros(0)
        from scipy.spatial import cKDTree

        a2, _ = self.frame.to_plane(polyline3)
        q2, _ = self.frame.to_plane(points3)
        n = len(a2)
        b2 = np.roll(a2, -1, axis=0)
        seg = b2 - a2
        seg_len2 = np.maximum((seg**2).sum(axis=1), 1e-300)

        def nearest(q, cand):  # (m, c) candidate segments -> (index, t) of the closest
            rel = q[:, None, :] - a2[cand]
            t = np.clip(np.einsum("mcd,mcd->mc", rel, seg[cand]) / seg_len2[cand], 0.0, 1.0)
            foot = a2[cand] + t[..., None] * seg[cand]
            dist = ((q[:, None, :] - foot) ** 2).sum(axis=2)
            # lowest distance, then lowest segment index (as argmin over all segments)
            best = np.lexsort((cand, dist), axis=1)[:, 0] if cand.shape[1] > 1 else np.zeros(
                len(q), dtype=np.int64)
            rows = np.arange(len(q))
            return cand[rows, best], t[rows, best], dist[rows, best]

        k_near = min(8, n)
        vd, vi = cKDTree(a2).query(q2, k=k_near)
        vd, vi = vd.reshape(len(q2), k_near), vi.reshape(len(q2), k_near)
        cand = np.concatenate([vi, (vi - 1) % n], axis=1)  # segments starting or ending there
        cand = np.sort(cand, axis=1)
        k, t, dist = nearest(q2, cand)
        bound = vd[:, -1] - 0.5 * float(np.sqrt(seg_len2.max()))
        unsure = (np.sqrt(dist) >= bound) if k_near < n else np.zeros(len(q2), dtype=bool)
        if np.any(unsure):
            every = np.broadcast_to(np.arange(n), (int(unsure.sum()), n))
            k[unsure], t[unsure], _ = nearest(q2[unsure], every)
        step = np.mod(np.roll(along, -1) - along + 0.5, 1.0) - 0.5  # signed, wraps at the TE
        s = along[k] + t * step[k]
        return np.mod(s + 0.5, 1.0) - 0.5


# --- the repaired region ------------------------------------------------------------------------


@dataclass(frozen=True)
class RepairedRegion:
    """Where the surface was repaired, in unrolled coordinates (along, height).

    Attributes
    ----------
    bands : tuple of (height_min, height_max, section indices)
        Runs of consecutive repaired sections and the height band each covers.
    gaps : dict
        section index -> (start, length): the gap of that repaired section, from ``start`` (a
        position along the section in [-0.5, 0.5)) counter-clockwise over ``length`` (a fraction
        of the perimeter, in (0, 1]).
    gap_mm : dict
        section index -> arc length of the gap (mm).
    measured_along : dict
        section index -> (m,) positions along the section of its measured points.
    """

    bands: tuple
    gaps: dict
    gap_mm: dict
    measured_along: dict
    section_heights: np.ndarray

    @property
    def empty(self) -> bool:
        return not self.bands

    def contains(self, along, height) -> np.ndarray:
        """Boolean mask of the points (along, height) inside the region (broadcast)."""
        s, h = np.broadcast_arrays(np.asarray(along, float), np.asarray(height, float))
        out = np.zeros(s.shape, dtype=bool)
        for lo, hi, idx in self.bands:
            idx = np.asarray(idx)
            in_band = (h >= lo) & (h <= hi)
            if not np.any(in_band):
                continue
            hs = self.section_heights[idx]
            nearest = idx[np.argmin(np.abs(h[in_band][:, None] - hs[None, :]), axis=1)]
            start = np.array([self.gaps[i][0] for i in idx])
            length = np.array([self.gaps[i][1] for i in idx])
            pos = np.searchsorted(idx, nearest)
            inside = np.mod(s[in_band] - start[pos], 1.0) <= length[pos]
            out[in_band] = inside
        return out

    def to_dict(self, section_ids) -> dict:
        ids = np.asarray(section_ids)
        return {
            "bands": [{"sections": [int(ids[i]) for i in idx], "height_min": lo, "height_max": hi}
                      for lo, hi, idx in self.bands],
            "gaps": [{"section": int(ids[i]), "start": self.gaps[i][0],
                      "end": float(np.mod(self.gaps[i][0] + self.gaps[i][1] + 0.5, 1.0) - 0.5),
                      "length": self.gaps[i][1], "length_mm": self.gap_mm[i]}
                     for i in sorted(self.gaps)],
        }


def _largest_gap(along: np.ndarray) -> tuple[float, float]:
    """(start, length) of the longest stretch between consecutive positions round the loop."""
    s = np.sort(np.mod(along + 0.5, 1.0) - 0.5)
    if len(s) == 0:
        return -0.5, 1.0
    if len(s) == 1:
        return float(s[0]), 1.0
    steps = np.diff(np.r_[s, s[0] + 1.0])
    k = int(np.argmax(steps))
    return float(s[k]), float(steps[k])


def repaired_region(outputs: RepairOutputs, unrolling: Unrolling | None = None) -> RepairedRegion:
    """The repaired region of the surface, from the folder's files.

    Definition (in the unrolled coordinates of :class:`Unrolling`):

    * The **gap** of a repaired section is the longest stretch, along the section, between two
      consecutive measured points of that section (``points.csv``): the damaged stretch that had
      no points and was rebuilt. The measured points are placed on the surface's plane section at
      the section's height (nearest point of a 2000-point polyline).
    * Consecutive repaired sections form a **band**. A band covers the heights from half the
      spacing below its first section to half the spacing above its last one (the midpoints to
      the neighbouring intact sections; at the root or tip section, the section itself). Going
      all the way to the intact neighbours would count surface that the intact sections fix.
    * A surface point at height h inside a band is **repaired** when its position along the
      section lies in the gap of the band's repaired section nearest to h in height.

    Parameters
    ----------
    outputs : RepairOutputs
        With a surface.
    unrolling : Unrolling, optional

    Returns
    -------
    RepairedRegion
        Empty (no bands) when no section is repaired.
    """
    if outputs.surface is None:
        raise InputError(f"{outputs.out_dir}: the repaired region needs the surface (surface.step)")
    unrolling = unrolling or Unrolling.of(outputs)
    heights = np.asarray(outputs.heights)
    rep = outputs.repaired_indices
    gaps, gap_mm, measured_along = {}, {}, {}
    v = surface_v_at_heights(outputs.surface, outputs.frame, heights)
    # The polylines of the repaired sections and of those with measured points, all at once.
    used = sorted(set(rep.tolist()) | {i for i, m in enumerate(outputs.measured) if len(m)})
    polylines = dict(zip(used, unrolling.section_polylines(outputs.surface, v[used],
                                                           heights[used]), strict=True))
    for i in rep:
        poly, along, perim = polylines[int(i)]
        s = unrolling.along_points(poly, along, outputs.measured[i])
        measured_along[int(i)] = s
        start, length = _largest_gap(s)
        gaps[int(i)] = (start, length)
        gap_mm[int(i)] = length * perim
    for i in range(len(heights)):
        if i not in measured_along and len(outputs.measured[i]):
            poly, along, _ = polylines[i]
            measured_along[i] = unrolling.along_points(poly, along, outputs.measured[i])
    bands = []
    run: list[int] = []
    for i in list(rep) + [None]:
        if i is not None and (not run or i == run[-1] + 1):
            run.append(int(i))
            continue
        if run:
            a, b = run[0], run[-1]
            lo = heights[a] - (0.5 * (heights[a] - heights[a - 1]) if a > 0 else 0.0)
            hi = heights[b] + (0.5 * (heights[b + 1] - heights[b]) if b + 1 < len(heights) else 0.0)
            bands.append((float(lo), float(hi), tuple(run)))
        run = [int(i)] if i is not None else []
    return RepairedRegion(tuple(bands), gaps, gap_mm, measured_along, heights.copy())
