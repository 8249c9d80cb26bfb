"""The measurement file: CMM section points in CSV (contract, section 1), and design sections.

A measurement file is UTF-8 CSV (a byte-order mark and Windows line endings are fine) with one
header row; ``#`` lines above the header are comments. Required columns ``section,x,y,z``,
optional ``status`` and ``nx,ny,nz``, names in any case and order; other columns are ignored with an
:class:`InputWarning`::

    # part: HPT blade 12345
    section,x,y,z,status
    1,10.0,2.5,0.0,intact
    ...

Every problem is an :class:`~bladerepair.errors.InputError` with one line that names the file and
the line or section, says what is wrong and how to fix it:

    ``<path>: line <n>: <what is wrong>; <how to fix it>``
    ``<path>: section <id>: <what is wrong>; <how to fix it>``
    ``<path>: <what is wrong>; <how to fix it>``            (the file as a whole)

Line numbers are physical, 1-based lines of the file, as an editor shows them. Where several rows
are wrong, the first one in the file is reported; then, section by section, in this order: mixed
status, too few points, duplicate points, not planar; then the order of the section heights.
Points of a section closer together than ``tol.repeat`` of their distance to the next points are
one place probed twice: read as one, at their mean, with an :class:`InputWarning`.
The text is read once and converted column by column with NumPy: 1e5 rows take well under a
second.
"""

from __future__ import annotations

import csv
import difflib
import os
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from bladerepair._arrays import frozen as _frozen
from bladerepair.errors import InputError
from bladerepair.io.atomic import atomic_write
from bladerepair.section import MIN_SECTION_POINTS, Frame
from bladerepair.tolerances import Tolerances

__all__ = [
    "MAX_COORDINATE",
    "MIN_POINTS_PER_SECTION",
    "NORMAL_TOLERANCE",
    "STATUSES",
    "InputWarning",
    "MeasuredSection",
    "Measurement",
    "compensate_probe",
    "parse_axis",
    "read_design_sections",
    "read_measurements",
    "write_design_sections",
    "write_measurements",
]

#: Fewest points of one section: what the section fit needs (``section.MIN_SECTION_POINTS``). The
#: closed section is four quintic parts (leading edge, suction side, trailing edge, pressure side)
#: that meet at four joins, each join a measured point; each edge arc needs 3 points for its
#: circle or ellipse, each side 2 more between the joins: 3 + 3 + 2 + 2 = 10.
MIN_POINTS_PER_SECTION = MIN_SECTION_POINTS

#: Largest accepted |coordinate| (mm). Any blade and CMM fits within a kilometre; beyond that a value
#: is a unit or export error, and squaring it in later stages could overflow.
MAX_COORDINATE = 1e6

#: A probe direction (nx, ny, nz) is accepted as unit when its length is within this of 1; it is
#: then normalised. Six written digits give 1e-6; 1e-3 also forgives four.
NORMAL_TOLERANCE = 1e-3

#: The words of the ``status`` column (any case).
STATUSES = ("intact", "defective")

_REQUIRED = ("section", "x", "y", "z")
_NORMALS = ("nx", "ny", "nz")
_OPTIONAL = ("status", *_NORMALS)

_UTF8_BOM = b"\xef\xbb\xbf"


class InputWarning(UserWarning):
    """Something in an input file was ignored (an unknown column, say); the run goes on."""


# --- the measurement ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class MeasuredSection:
    """The measured points of one section: a read-only view into a :class:`Measurement`.

    Attributes
    ----------
    section_id : int
    height : float
        Mean height of the points along the frame axis (mm).
    status : str or None
        ``"intact"``, ``"defective"``, or None where the file has no status column.
    points : (m, 3) float
        In file order.
    normals : (m, 3) float or None
        Unit probe directions, out of the material.
    rows : (m,) int
        1-based line numbers of the points in the file.
    frame : Frame
        The blade frame.
    """

    section_id: int
    height: float
    status: str | None
    points: np.ndarray
    normals: np.ndarray | None
    rows: np.ndarray
    frame: Frame

    @property
    def n_points(self) -> int:
        """Number of measured points."""
        return len(self.points)

    @property
    def uv(self) -> np.ndarray:
        """(m, 2) float: the points in the section plane (``frame.to_plane``)."""
        return self.frame.to_plane(self.points)[0]


@dataclass(frozen=True, slots=True, eq=False)
class Measurement:
    """CMM measurements of a blade, section by section.

    Attributes
    ----------
    path : str or None
        The file read, or None.
    frame : Frame
        The blade frame; ``frame.axis`` is the stacking axis.
    section_ids : (S,) int
        Strictly ascending.
    heights : (S,) float
        Mean height of each section's points along ``frame.axis`` (mm), strictly ascending.
    status : tuple of (str or None), length S
        ``"intact"`` / ``"defective"``, or None where the file gives no status.
    points : tuple of (m_i, 3) float, length S
        The points of each section, in file order.
    normals : tuple of ((m_i, 3) float or None), length S
        Unit probe directions (out of the material), or None where the file has none.
    rows : tuple of (m_i,) int, length S
        1-based line numbers of the points in the file, for messages.
    comments : tuple of str
        The ``#`` lines above the header, without the ``#`` and surrounding blanks.

    The constructor checks the shapes and that the ids ascend, and stores read-only copies;
    :func:`read_measurements` checks everything else (planarity, duplicates, heights, ...).
    """

    path: str | None
    frame: Frame
    section_ids: np.ndarray
    heights: np.ndarray
    status: tuple[str | None, ...]
    points: tuple[np.ndarray, ...]
    normals: tuple[np.ndarray | None, ...]
    rows: tuple[np.ndarray, ...]
    comments: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        ids = np.array(self.section_ids, dtype=np.int64)
        heights = np.array(self.heights, dtype=np.float64)
        n = len(ids)
        if ids.ndim != 1 or heights.shape != (n,):
            raise ValueError(
                f"section_ids and heights must both have shape (S,), got {ids.shape} and {heights.shape}"
            )
        if not np.all(np.diff(ids) > 0):
            raise ValueError("section_ids must be strictly ascending")
        for name in ("status", "points", "normals", "rows"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"{name} must have one entry per section ({n}), got {len(getattr(self, name))}"
                )
        points, normals, rows = [], [], []
        for i in range(n):
            p = np.array(self.points[i], dtype=np.float64)
            if p.ndim != 2 or p.shape[1] != 3:
                raise ValueError(f"points[{i}] must have shape (m, 3), got {p.shape}")
            r = np.array(self.rows[i], dtype=np.int64)
            if r.shape != (len(p),):
                raise ValueError(f"rows[{i}] must have shape ({len(p)},), got {r.shape}")
            q = None
            if self.normals[i] is not None:
                q = np.array(self.normals[i], dtype=np.float64)
                if q.shape != p.shape:
                    raise ValueError(f"normals[{i}] must have shape {p.shape}, got {q.shape}")
                q = _frozen(q)
            points.append(_frozen(p))
            normals.append(q)
            rows.append(_frozen(r))
        for s in self.status:
            if s is not None and s not in STATUSES:
                raise ValueError(f"status must be one of {STATUSES} or None, got {s!r}")
        if not isinstance(self.frame, Frame):
            raise ValueError(f"frame must be a Frame, got {type(self.frame).__name__}")
        object.__setattr__(self, "section_ids", _frozen(ids))
        object.__setattr__(self, "heights", _frozen(heights))
        object.__setattr__(self, "status", tuple(self.status))
        object.__setattr__(self, "points", tuple(points))
        object.__setattr__(self, "normals", tuple(normals))
        object.__setattr__(self, "rows", tuple(rows))
        object.__setattr__(self, "comments", tuple(str(c) for c in self.comments))

    @property
    def n_sections(self) -> int:
        """Number of sections S."""
        return len(self.section_ids)

    @property
    def n_points(self) -> int:
        """Total number of measured points."""
        return sum(len(p) for p in self.points)

    @property
    def has_status(self) -> bool:
        """True if every section has a status from the file."""
        return all(s is not None for s in self.status)

    @property
    def has_normals(self) -> bool:
        """True if every point has a probe direction."""
        return all(q is not None for q in self.normals)

    def index_of(self, section_id: int) -> int:
        """Position of ``section_id`` in :attr:`section_ids`.

        Raises
        ------
        InputError
            If there is no such section (the id usually comes from the user).
        """
        i = int(np.searchsorted(self.section_ids, section_id))
        if i < self.n_sections and self.section_ids[i] == section_id:
            return i
        known = ", ".join(str(s) for s in self.section_ids[:12].tolist())
        more = ", ..." if self.n_sections > 12 else ""
        raise InputError(
            f"{_label(self.path) if self.path is not None else '<measurement>'}: section {section_id}: no such section; "
            f"the sections are {known}{more}"
        )

    def section(self, index: int) -> MeasuredSection:
        """The ``index``-th section (0-based, negative from the end) as a :class:`MeasuredSection`."""
        i = range(self.n_sections)[index]  # IndexError, and negative indices, like a sequence
        return MeasuredSection(
            section_id=int(self.section_ids[i]),
            height=float(self.heights[i]),
            status=self.status[i],
            points=self.points[i],
            normals=self.normals[i],
            rows=self.rows[i],
            frame=self.frame,
        )

    def compensated(self, radius: float) -> Measurement:
        """A copy with the probe radius compensated: surface points ``p - radius n``.

        Raises
        ------
        InputError
            If the measurement has no probe directions, or ``radius`` is not a finite number >= 0.
        """
        _check_radius(radius)
        if not self.has_normals:
            raise _no_normals(self.path)
        points = tuple(
            compensate_probe(p, q, radius, path=self.path)
            for p, q in zip(self.points, self.normals, strict=True)
        )
        heights = np.array([float(np.mean(p @ self.frame.axis)) for p in points])
        return Measurement(
            path=self.path,
            frame=self.frame,
            section_ids=self.section_ids,
            heights=heights,
            status=self.status,
            points=points,
            normals=self.normals,
            rows=self.rows,
            comments=self.comments,
        )


# --- small public helpers ----------------------------------------------------------------------


def parse_axis(text: str | Sequence[float], *, option: str = "--stack-axis") -> np.ndarray:
    """A direction from text ``"X,Y,Z"`` (or three numbers), normalised.

    Parameters
    ----------
    text : str or sequence of 3 float
        ``"0,0,1"``; blanks around the numbers are fine, and so are blanks instead of commas.
    option : str
        The option named in messages.

    Returns
    -------
    (3,) float
        Unit vector, read-only.

    Raises
    ------
    InputError
        ``--stack-axis: '0,0' is not three numbers X,Y,Z; write the direction as e.g. 0,0,1``, or
        the zero vector.

    Examples
    --------
    >>> parse_axis("0, 0, 2").tolist()
    [0.0, 0.0, 1.0]
    """
    try:
        shown = _show(text) if isinstance(text, str) else _show(repr(tuple(text)))[1:-1]
    except TypeError:
        shown = _show(repr(text))[1:-1]
    try:
        if isinstance(text, str):
            parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
            values = np.array([float(p) for p in parts], dtype=np.float64)
        else:
            values = np.array(text, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        values = np.zeros(0)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise InputError(
            f"{option}: {shown} is not three finite numbers X,Y,Z; write the direction as e.g. 0,0,1"
        )
    largest = float(np.max(np.abs(values)))
    if largest == 0.0:
        raise InputError(f"{option}: {shown} has no direction; give a nonzero vector, e.g. 0,0,1")
    values = values / largest  # scaled first, so that squaring cannot overflow
    return _frozen(values / np.linalg.norm(values))


def compensate_probe(points, normals, radius: float, *, path: str | None = None) -> np.ndarray:
    """Surface points from probe-centre points: ``points - radius * normals``.

    A CMM reports the centre of the probe ball, which touches the surface at ``radius`` along the
    approach direction; the directions point out of the material, so the surface point lies
    ``radius`` behind the centre.

    Parameters
    ----------
    points : (N, 3) float
        Probe-centre points (mm).
    normals : (N, 3) float or None
        Unit approach directions, out of the material.
    radius : float
        Probe ball radius (mm), >= 0.
    path : str, optional
        The measurement file, named in messages.

    Returns
    -------
    (N, 3) float

    Raises
    ------
    InputError
        If ``normals`` is None (the file has no nx, ny, nz) or ``radius`` is not a finite
        number >= 0.
    """
    r = _check_radius(radius)
    if normals is None:
        raise _no_normals(path)
    p = np.asarray(points, dtype=np.float64)
    q = np.asarray(normals, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or q.shape != p.shape:
        raise ValueError(
            f"points and normals must both have shape (N, 3), got {p.shape} and {q.shape}"
        )
    return p - r * q


def _check_radius(radius) -> float:
    try:
        r = float(radius)
    except (TypeError, ValueError):
        r = float("nan")
    if not (np.isfinite(r) and r >= 0.0):
        raise InputError(
            f"--probe-radius: {radius!r} is not a radius; give a finite number >= 0 (mm)"
        )
    return r


def _no_normals(path) -> InputError:
    prefix = f"{_label(path)}: " if path is not None else ""
    return InputError(
        f"{prefix}--probe-radius needs the probe directions, but the measurement has no columns "
        "nx, ny, nz; add them to the file or leave out --probe-radius"
    )


# --- reading: text to a table of cells ----------------------------------------------------------


def _label(path) -> str:
    """The file as named in messages: as given, quoted if it holds unprintable characters."""
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    return text if text.isprintable() else repr(text)


def _show(value: str, limit: int = 40) -> str:
    """A cell quoted for a one-line message, cut at ``limit`` characters."""
    if len(value) > limit:
        return repr(value[:limit]) + "..."
    return repr(value)


#: What a blank line may hold: blanks, and commas (a spreadsheet's empty row is ",,,").
_BLANK = " \t\f\v\u00a0\ufeff,"


def _is_blank(line: str) -> bool:
    """Blank, or only commas and blanks."""
    return not line.strip(_BLANK)


def _split_lines(text: str) -> list[str]:
    """Physical lines, as an editor counts them: \\r\\n, \\r and \\n all end a line."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


@dataclass(frozen=True, slots=True)
class _Table:
    """The cells of a CSV file, before any conversion."""

    label: str
    comments: tuple[str, ...]
    header_line: int
    names: tuple[str, ...]  # normalised: stripped, lower case, '' for an unnamed column
    columns: dict  # known name -> (n,) object array of str
    lines: np.ndarray  # (n,) int, the line of each data row
    unknown: tuple[str, ...]  # header cells ignored, as written
    pending: tuple[int, str] | None  # (row index, message) of the first row that has no cells


class _FirstError:
    """Keeps the problem of the earliest data row; rows after it are not reported."""

    def __init__(self, table: _Table) -> None:
        self.table = table
        self.index = len(table.lines)
        self.message = ""
        if table.pending is not None:
            self.index, self.message = table.pending

    def offer(self, index: int | None, message) -> None:
        """``message(line)`` is the problem at data row ``index`` (or None: no problem)."""
        if index is not None and index < self.index:
            self.index = int(index)
            self.message = message(int(self.table.lines[index]))

    def raise_any(self) -> None:
        if self.message:
            raise InputError(self.message)


def _read_text(path, label: str) -> str:
    """The file's text, decoded and checked; InputError for a missing, unreadable or non-UTF-8 file."""
    try:
        with Path(path).open("rb") as f:  # read-only: an input file is never modified
            raw = f.read()
    except FileNotFoundError:
        raise InputError(f"{label}: no such file; check the path") from None
    except IsADirectoryError:
        raise InputError(
            f"{label}: is a folder, not a file; give the path of the CSV file"
        ) from None
    except PermissionError:
        raise InputError(
            f"{label}: cannot read the file (permission denied); check its permissions"
        ) from None
    except OSError as exc:
        raise InputError(
            f"{label}: cannot read the file ({exc.strerror or exc}); check the path"
        ) from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(
            f"{label}: line 1: the file is UTF-16 text (it starts with a UTF-16 byte-order mark); "
            "re-save it as UTF-8 (e.g. 'CSV UTF-8' in a spreadsheet)"
        )
    offset = len(_UTF8_BOM) if raw.startswith(_UTF8_BOM) else 0
    try:
        text = raw[offset:].decode("utf-8")
    except UnicodeDecodeError as exc:
        head = raw[offset : offset + exc.start].decode("utf-8")
        last = _split_lines(head)
        column = len(last[-1].encode("utf-8")) + 1
        raise InputError(
            f"{label}: line {len(last)}: byte {column} of the line (0x{raw[offset + exc.start]:02x}, "
            f"byte {offset + exc.start + 1} of the file) is not UTF-8; re-save the file as UTF-8 "
            "(e.g. 'CSV UTF-8' in a spreadsheet)"
        ) from None
    if "\x00" in text:
        line = len(_split_lines(text[: text.index("\x00")]))
        raise InputError(
            f"{label}: line {line}: a NUL byte: this is a binary or UTF-16 file, not UTF-8 text; "
            "re-save it as UTF-8 CSV"
        )
    return text


def _split_row(line: str):
    """The cells of one line (csv quoting rules); csv.Error if its quotes are broken."""
    return next(csv.reader([line], strict=True))


def _split_cells(line: str) -> list[str]:
    try:
        return _split_row(line)
    except csv.Error:
        return []


def _last_comment_line(lines: list[str], header: int) -> int:
    return max(i for i in range(header) if lines[i].lstrip().startswith("#")) + 1


def _normalise(name: str) -> str:
    return name.replace("\ufeff", "").strip().lower()


def _suggest(wanted: str, candidates: Iterable[str]) -> str | None:
    """The header cell that most likely means ``wanted`` ('secton', 'X [mm]' for 'x'), or None."""
    candidates = [c for c in candidates if c]
    for c in candidates:  # a name with a unit or suffix: 'x [mm]', 'x_mm', 'x(mm)'
        token = re.match(r"[a-z0-9]*", _normalise(c)).group(0)
        if token == wanted and _normalise(c) != wanted:
            return c
    lowered = {_normalise(c): c for c in candidates}
    close = difflib.get_close_matches(wanted, list(lowered), n=1, cutoff=0.6)
    return lowered[close[0]] if close else None


def _looks_numeric(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _read_table(path, required: tuple[str, ...], optional: tuple[str, ...]) -> _Table:
    """Read and split a CSV file; check its header. Cell values are not converted here."""
    label = _label(path)
    text = _read_text(path, label)
    lines = _split_lines(text)

    # comments and the header
    comments: list[str] = []
    header = None
    for i, line in enumerate(lines):
        if _is_blank(line):
            continue
        stripped = line.lstrip()
        if stripped.startswith("#"):
            comments.append(stripped.lstrip("#").strip())
            continue
        header = i
        break
    columns_hint = ",".join(required)
    if header is None:
        if comments:
            last = max(i for i, line in enumerate(lines) if not _is_blank(line)) + 1
            raise InputError(
                f"{label}: line {last}: there are only comment lines, no header; add the header line "
                f"{columns_hint} and one measured point per row below it"
            )
        raise InputError(
            f"{label}: the file is empty; it needs a header line {columns_hint} and one measured point "
            "per row below it"
        )
    h = header + 1  # its line number
    try:
        cells = _split_row(lines[header])
    except csv.Error as exc:
        raise InputError(
            f"{label}: line {h}: cannot split the header into columns ({exc}); check its quotes"
        ) from None
    names = tuple(_normalise(c) for c in cells)

    # the header's own problems
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        if name and name in seen:
            raise InputError(
                f"{label}: line {h}: column {name!r} appears twice (columns {seen[name] + 1} and {j + 1}); "
                "keep one of them"
            )
        seen[name] = j
    missing = [name for name in required if name not in seen]
    if missing:
        if len(cells) == 1 and (";" in lines[header] or "\t" in lines[header]):
            sep = "semicolons" if ";" in lines[header] else "tabs"
            raise InputError(
                f"{label}: line {h}: the header is a single column {_show(cells[0])}: the file seems to be "
                f"separated by {sep}; save it with commas as separators"
            )
        if comments and set(required) <= {_normalise(c) for c in _split_cells(comments[-1])}:
            raise InputError(
                f"{label}: line {_last_comment_line(lines, header)}: the header is commented out "
                f"({_show('# ' + comments[-1])}); remove its '#'"
            )
        if sum(map(_looks_numeric, cells)) >= min(len(cells), len(required)):
            raise InputError(
                f"{label}: line {h}: the first row is data, not a header; add the header line "
                f"{columns_hint} above it"
            )
        known = set(required) | set(optional)
        others = [c for c, n in zip(cells, names, strict=True) if n not in known]
        parts = []
        for name in missing:
            guess = _suggest(name, others)
            parts.append(f"{name!r}" + (f" (is {guess.strip()!r} meant?)" if guess else ""))
        plural = "s" if len(missing) > 1 else ""
        raise InputError(
            f"{label}: line {h}: missing required column{plural} {', '.join(parts)}; the header must name "
            f"the columns {', '.join(required)} (any case, any order)"
        )
    present_normals = [n for n in _NORMALS if n in seen]
    if _NORMALS[0] in optional and 0 < len(present_normals) < 3:
        raise InputError(
            f"{label}: line {h}: only {', '.join(present_normals)} of the normal columns nx, ny, nz; "
            "give all three (the probe direction) or none"
        )
    wanted = set(required) | set(optional)
    unknown = tuple(
        c.strip() if c.strip() else f"(unnamed column {j + 1})"
        for j, (c, n) in enumerate(zip(cells, names, strict=True))
        if n not in wanted
    )

    # data rows: split into cells, stop at the first row whose cells cannot be had
    data = [i for i in range(header + 1, len(lines)) if not _is_blank(lines[i])]
    if not data:
        raise InputError(
            f"{label}: line {h}: the header has no data rows below it; add the measured points, one per row"
        )
    data_lines = [lines[i] for i in data]
    rows, pending = _split_rows(label, data, data_lines)
    counts = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
    comment_rows = np.zeros(len(rows), dtype=bool)
    hashes = [k for k, line in enumerate(data_lines[: len(rows)]) if "#" in line]
    comment_rows[[k for k in hashes if data_lines[k].lstrip().startswith("#")]] = True
    bad = np.flatnonzero((counts != len(cells)) | comment_rows)
    if bad.size:
        k = int(bad[0])
        line = data[k] + 1
        if comment_rows[k]:
            message = (
                f"{label}: line {line}: a comment line below the header; comments (#) go above the "
                "header line: move or delete it"
            )
        else:
            hint = (
                " (it has semicolons: save the file with commas as separators)"
                if ";" in data_lines[k]
                else ""
            )
            message = (
                f"{label}: line {line}: {counts[k]} value{'s' if counts[k] != 1 else ''}, but the header "
                f"(line {h}) has {len(cells)} columns{hint}; give one value per column, separated by commas"
            )
        pending = (k, message)
        rows = rows[:k]
    columns_of = list(zip(*rows, strict=True)) if rows else [()] * len(cells)
    columns = {
        name: np.array(columns_of[j], dtype=object)
        for j, name in enumerate(names)
        if name in wanted
    }
    return _Table(
        label=label,
        comments=tuple(comments),
        header_line=h,
        names=names,
        columns=columns,
        lines=np.array(data, dtype=np.int64) + 1,
        unknown=unknown,
        pending=pending,
    )


def _split_rows(
    label: str, data: list[int], data_lines: list[str]
) -> tuple[list[list[str]], tuple[int, str] | None]:
    """The cells of each data line, up to the first line whose quotes are broken.

    Returns the rows and, if a line could not be split, (its index, the message).
    """
    try:  # the usual case: one csv record per line
        rows = list(csv.reader(data_lines, strict=True))
        if len(rows) == len(data_lines):
            return rows, None
    except csv.Error:
        pass
    rows = []
    reader = csv.reader(data_lines, strict=True)
    try:
        for row in reader:
            if reader.line_num != len(rows) + 1:  # a quoted value ran on into the next line
                line = data[len(rows)] + 1
                return rows, (
                    len(rows),
                    f"{label}: line {line}: a quoted value runs past the end of the line; close its quote",
                )
            rows.append(row)
    except csv.Error as exc:
        line = data[len(rows)] + 1
        return rows, (
            len(rows),
            f"{label}: line {line}: cannot split the row into values ({exc}); check its quotes",
        )
    return rows, None  # not reached: the fast path had a reason to fail


def _warn_unknown(table: _Table, known: tuple[str, ...]) -> None:
    if not table.unknown:
        return
    parts = []
    for c in table.unknown:
        guess = _suggest(c.lower(), known) if not c.startswith("(unnamed") else None
        parts.append(f"{c!r}" + (f" (is {guess!r} meant?)" if guess else ""))
    plural = "s" if len(parts) > 1 else ""
    warnings.warn(
        InputWarning(
            f"{table.label}: line {table.header_line}: ignoring unknown column{plural} {', '.join(parts)}; "
            f"the known columns are {', '.join(known)}"
        ),
        stacklevel=3,
    )


# --- reading: cells to numbers -------------------------------------------------------------------


def _first_unparsable(cells: np.ndarray) -> int:
    for i, s in enumerate(cells):
        try:
            float(s)
        except ValueError:
            return i
    return 0  # not reached: NumPy and float() parse the same text


def _to_float(cells: np.ndarray) -> tuple[np.ndarray, int | None, str]:
    """Convert a column of text to float64.

    Returns the values of the rows before the first bad one, the index of that row (None if there
    is none) and what is wrong with it: 'empty', 'text', 'nan' or 'inf'.
    """
    try:
        values = cells.astype(np.float64)
        bad_index, kind = None, ""
    except ValueError:
        bad_index = _first_unparsable(cells)
        values = cells[:bad_index].astype(np.float64)
        kind = "text" if str(cells[bad_index]).strip() else "empty"
    finite = np.isfinite(values)
    if not finite.all():
        j = int(np.argmin(finite))
        return values[:j], j, "nan" if np.isnan(values[j]) else "inf"
    return values, bad_index, kind


def _float_column(
    table: _Table, name: str, errors: _FirstError, *, what: str, limit: float | None
) -> np.ndarray:
    """A numeric column; its first problem goes to ``errors``. ``what`` says what the number is."""
    cells = table.columns[name]
    values, bad, kind = _to_float(cells)
    label = table.label
    if bad is not None:
        cell = _show(str(cells[bad]))
        why = {
            "empty": f"column {name!r} is empty; give {what}",
            "text": f"column {name!r} is not a number: {cell}; give {what} as a decimal number with a point, e.g. -12.345",
            "nan": f"column {name!r} is NaN; give {what} as a finite number, or delete the row",
            "inf": f"column {name!r} is infinite ({cell}); give {what} as a finite number, or delete the row",
        }[kind]
        errors.offer(bad, lambda line: f"{label}: line {line}: {why}")
    if limit is not None:
        over = np.flatnonzero(np.abs(values) > limit)
        if over.size:
            k = int(over[0])
            errors.offer(
                k,
                lambda line: (
                    f"{label}: line {line}: column {name!r} is {values[k]:.6g} mm, beyond +-{limit:.0e} mm; "
                    "check the value and that the units are mm"
                ),
            )
    return values


def _section_column(table: _Table, errors: _FirstError) -> np.ndarray:
    """The section ids: whole numbers (written 7 or 7.0)."""
    cells = table.columns["section"]
    values, bad, kind = _to_float(cells)
    whole = (values == np.round(values)) & (np.abs(values) <= 2.0**53)
    if not whole.all():
        k = int(np.argmin(whole))
        bad = k if bad is None or k < bad else bad
        kind = "text"
    if bad is not None:
        cell = str(cells[bad])
        why = (
            "the section id is empty"
            if kind == "empty"
            else f"the section id {_show(cell)} is not a whole number"
        )
        errors.offer(
            bad,
            lambda line: (
                f"{table.label}: line {line}: {why}; number the sections with whole numbers that ascend "
                "with blade height, e.g. 1, 2, 3"
            ),
        )
    n = len(values) if bad is None else bad
    return values[:n].astype(np.int64)


def _status_column(table: _Table, errors: _FirstError) -> np.ndarray:
    """Status codes: 0 intact, 1 defective (index into STATUSES)."""
    cells = table.columns["status"]
    # map each distinct word once, then every row through a dict (C speed, no sort)
    code_of = {
        w: (STATUSES.index(w.strip().lower()) if w.strip().lower() in STATUSES else -1)
        for w in set(cells)
    }
    codes = np.fromiter(map(code_of.__getitem__, cells), dtype=np.int8, count=len(cells))
    bad = np.flatnonzero(codes < 0)
    if bad.size:
        k = int(bad[0])
        cell = str(cells[k])
        why = "the status is empty" if not cell.strip() else f"unknown status {_show(cell)}"
        errors.offer(
            k,
            lambda line: (
                f"{table.label}: line {line}: {why}; write intact or defective, the same on every row "
                "of a section"
            ),
        )
        codes = codes[:k]
    return codes


# --- reading: the measurement file ---------------------------------------------------------------


def read_measurements(
    path,
    *,
    stack_axis: str | Sequence[float] = (0.0, 0.0, 1.0),
    tol: Tolerances = Tolerances(),  # noqa: B008 - frozen, so one shared default is safe
) -> Measurement:
    """Read and check a measurement file (contract, section 1).

    Parameters
    ----------
    path : str or path-like
        The CSV file. It is opened read-only.
    stack_axis : str or (3,) float
        The stacking axis, ``"X,Y,Z"`` or three numbers; sections are planes normal to it.
    tol : Tolerances
        ``tol.planarity`` (largest distance of a point from its section's plane, mm) and
        ``tol.duplicate`` (two points of a section closer than this are one point twice, mm).

    Returns
    -------
    Measurement
        Sections in ascending id, points in file order, read-only arrays. Probe directions are
        normalised. Without a status column every status is None.

    Raises
    ------
    InputError
        One line, ``<path>: line <n>: <what>; <fix>`` or ``<path>: section <id>: <what>; <fix>``:
        a missing, unreadable, empty or non-UTF-8 file; no data rows; a missing or repeated
        column; a row with the wrong number of values; a value that is empty, not a number, NaN or
        infinite; a section id that is not a whole number; an unknown status word; only some of
        nx, ny, nz; a probe direction that is not unit; mixed status within a section; a section
        with fewer than 10 points; duplicate points; a section that is not planar; section heights
        that do not ascend with the ids.

    Warns
    -----
    InputWarning
        Naming the columns that are ignored, and the lines of a place probed twice (read as one
        point).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "m.csv"
    >>> t = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    >>> ring = np.c_[np.cos(t), np.sin(t), np.zeros(10)]
    >>> write_measurements(path, np.repeat([1, 2], 10), np.r_[ring, ring + [0, 0, 5]])
    >>> m = read_measurements(path)
    >>> m.section_ids.tolist(), m.heights.tolist(), int(m.rows[1][0])
    ([1, 2], [0.0, 5.0], 12)
    """
    axis = parse_axis(stack_axis)
    frame = Frame.from_axis(axis)
    table = _read_table(path, _REQUIRED, _OPTIONAL)
    _warn_unknown(table, _REQUIRED + _OPTIONAL)
    errors = _FirstError(table)
    ids = _section_column(table, errors)
    coordinate = "the coordinate in mm"
    xyz = [_float_column(table, c, errors, what=coordinate, limit=MAX_COORDINATE) for c in "xyz"]
    codes = _status_column(table, errors) if "status" in table.columns else None
    normals = None
    if "nx" in table.columns:
        direction = "the probe direction component"
        parts = [_float_column(table, c, errors, what=direction, limit=None) for c in _NORMALS]
        n = min(len(p) for p in parts)
        normals = np.stack([p[:n] for p in parts], axis=1)
        with np.errstate(over="ignore", invalid="ignore"):
            length = np.sqrt(np.sum(normals**2, axis=1))
        not_unit = np.flatnonzero(~(np.abs(length - 1.0) <= NORMAL_TOLERANCE))
        if not_unit.size:
            k = int(not_unit[0])
            errors.offer(
                k,
                lambda line: (
                    f"{table.label}: line {line}: the probe direction (nx, ny, nz) has length "
                    f"{length[k]:.6g}, not 1 (tolerance {NORMAL_TOLERANCE:g}); give it as a unit vector"
                ),
            )
    errors.raise_any()
    points = np.stack(xyz, axis=1)
    if normals is not None:
        normals = normals / length[:, None]
    source = os.fspath(path)
    source = os.fsdecode(source) if isinstance(source, bytes) else source
    return _assemble(
        table.label, source, frame, ids, points, codes, normals, table.lines, table.comments, tol
    )


def _line_list(lines: np.ndarray) -> str:
    return ", ".join(str(x) for x in np.sort(lines).tolist())


def _grouped(ids: np.ndarray):
    """(section ids, each row's section, counts, rows section by section in file order, each
    section's start in that order, each section's rows)."""
    section_ids, inverse, counts = np.unique(ids, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    return section_ids, inverse, counts, order, starts, np.split(order, starts[1:])


def _check_counts(label, section_ids, counts, groups, lines) -> None:
    """Too few points for the section fit: an InputError naming the first such section."""
    few = np.flatnonzero(counts < MIN_POINTS_PER_SECTION)
    if few.size:
        s = int(few[0])
        m = int(counts[s])
        raise InputError(
            f"{label}: section {section_ids[s]}: only {m} point{'s' if m != 1 else ''} "
            f"(line{'s' if m != 1 else ''} {_line_list(lines[groups[s]])}); a section needs at least "
            f"{MIN_POINTS_PER_SECTION}: it is four quintic parts (leading edge, suction side, trailing edge, "
            "pressure side), each edge arc of at least 3 points for its circle or ellipse and each side of "
            "2 more between the joins, so 3 + 3 + 2 + 2 = 10 round the closed section; measure more "
            "points on it"
        )


def _section_neighbours(points: np.ndarray, inverse: np.ndarray):
    """(distance, index) (N, 4) of each point's 4 nearest points within its own section (itself
    among them; every section has at least 10 points): the section index as a fourth
    coordinate, farther apart than any two points of one section."""
    far = 4.0 * (float(np.ptp(points, axis=0).max()) + 1.0)
    tree_points = np.c_[points, inverse * far]
    return cKDTree(tree_points).query(tree_points, k=4)


def _repeats(label, section_ids, inverse, lines, distance, neighbour, fraction: float):
    """Points of a section closer together than ``fraction`` of the distance to the third-nearest
    point (``distance``, ``neighbour``: :func:`_section_neighbours`): one place probed twice (or
    more). None if there are none, else (the rows kept: the first of each group, a mask; each
    row's group). One InputWarning names the first pair met reading the file and counts the
    rest."""
    i = np.flatnonzero(distance[:, 1] < fraction * distance[:, 3])
    if not i.size:
        return None
    j = neighbour[i, 1]
    n = len(distance)
    _, group = connected_components(coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)),
                                    directed=False)
    first = np.full(group.max() + 1, n)
    np.minimum.at(first, group, np.arange(n))  # rows are in file order
    keep = np.zeros(n, bool)
    keep[first] = True
    k = int(i[np.argmin(np.maximum(lines[i], lines[j]))])
    a, b = sorted((int(lines[k]), int(lines[neighbour[k, 1]])))
    more = int(np.sum(np.bincount(group) > 1)) - 1
    warnings.warn(
        InputWarning(
            f"{label}: section {section_ids[inverse[k]]}: lines {a} and {b} are "
            f"{distance[k, 1]:.3g} mm apart, under {100 * fraction:g} % of their distance to the "
            f"next points ({distance[k, 3]:.3g} mm): read as one place probed twice, at their mean"
            + (f" ({more} more such group{'s' if more > 1 else ''} in the file)" if more else "")
        ),
        stacklevel=4,
    )
    return keep, group


def _group_means(values: np.ndarray, group: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Each kept row's group mean of ``values`` (one row per point)."""
    total = np.zeros((group.max() + 1, values.shape[1]))
    np.add.at(total, group, values)
    return (total / np.bincount(group)[:, None])[group[keep]]


def _assemble(
    label: str,
    path: str | None,
    frame: Frame,
    ids: np.ndarray,
    points: np.ndarray,
    codes: np.ndarray | None,
    normals: np.ndarray | None,
    lines: np.ndarray,
    comments: tuple[str, ...],
    tol: Tolerances,
) -> Measurement:
    """Group rows into sections and check each section, then the order of the sections.

    ``label`` names the file in messages, ``path`` is stored in the result.
    """
    section_ids, inverse, counts, order, starts, groups = _grouped(ids)

    # mixed status
    if codes is not None:
        low = np.minimum.reduceat(codes[order], starts)
        high = np.maximum.reduceat(codes[order], starts)
        mixed = np.flatnonzero(low != high)
        if mixed.size:
            rows = groups[int(mixed[0])]
            first = rows[0]
            other = rows[np.argmax(codes[rows] != codes[first])]
            raise InputError(
                f"{label}: section {section_ids[mixed[0]]}: mixed status: line {lines[first]} says "
                f"{STATUSES[codes[first]]} but line {lines[other]} says {STATUSES[codes[other]]}; a section "
                "is intact or defective as a whole: give all its rows the same status"
            )

    _check_counts(label, section_ids, counts, groups, lines)

    # duplicate points and places probed twice: the nearest points within the section
    neighbours = None
    if tol.duplicate > 0.0 or tol.repeat > 0.0:
        neighbours = _section_neighbours(points, inverse)
    if tol.duplicate > 0.0:
        distance, neighbour = neighbours
        own = neighbour[:, 0] == np.arange(len(points))
        d = np.where(own, distance[:, 1], distance[:, 0])
        j = np.where(own, neighbour[:, 1], neighbour[:, 0])
        close = np.flatnonzero(d < tol.duplicate)
        if close.size:
            # the pair whose later line comes first: the first duplicate met reading the file
            later = np.maximum(lines[close], lines[j[close]])
            i = int(close[np.argmin(later)])
            a, b = sorted((int(lines[i]), int(lines[j[i]])))
            raise InputError(
                f"{label}: section {section_ids[inverse[i]]}: lines {a} and {b} are the same point "
                f"({d[i]:.3g} mm apart, closer than the duplicate tolerance {tol.duplicate:g} mm); "
                "delete one of the two rows"
            )

    # one place probed twice: read as one point
    repeats = None if tol.repeat <= 0.0 else _repeats(label, section_ids, inverse, lines,
                                                       *neighbours, tol.repeat)
    if repeats is not None:
        keep, group = repeats
        points = _group_means(points, group, keep)
        if normals is not None:
            normals = _group_means(normals, group, keep)
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        ids, lines = ids[keep], lines[keep]
        codes = None if codes is None else codes[keep]
        section_ids, inverse, counts, order, starts, groups = _grouped(ids)
        _check_counts(label, section_ids, counts, groups, lines)

    # planarity about the plane normal to the stack axis through the section's mean height
    height = points @ frame.axis
    heights = np.bincount(inverse, weights=height) / counts
    deviation = np.abs(height - heights[inverse])
    worst = np.maximum.reduceat(deviation[order], starts)
    off = np.flatnonzero(~(worst <= tol.planarity))
    if off.size:
        s = int(off[0])
        k = groups[s][int(np.argmax(deviation[groups[s]]))]
        axis = ", ".join(f"{c:.6g}" for c in frame.axis)
        raise InputError(
            f"{label}: section {section_ids[s]}: not planar: line {lines[k]} is {deviation[k]:.4g} mm from "
            f"the section plane (mean height {heights[s]:.6g} mm along the stack axis ({axis})), more than "
            f"the planarity tolerance {tol.planarity:g} mm; check the section id on that line, or "
            "--stack-axis"
        )

    # heights ascend with the ids
    rising = np.diff(heights) > 0.0
    if not rising.all():
        s = int(np.argmin(rising)) + 1
        raise InputError(
            f"{label}: section {section_ids[s]}: its height {heights[s]:.6g} mm is not above the "
            f"{heights[s - 1]:.6g} mm of section {section_ids[s - 1]}, whose id is lower; ascending ids "
            "must be ascending blade height along the stack axis: renumber the sections or check "
            "--stack-axis"
        )

    status_names: tuple[str | None, ...]
    if codes is None:
        status_names = (None,) * len(section_ids)
    else:
        status_names = tuple(STATUSES[c] for c in codes[order][starts].tolist())
    return Measurement(
        path=path,
        frame=frame,
        section_ids=section_ids,
        heights=heights,
        status=status_names,
        points=tuple(points[g] for g in groups),
        normals=tuple(normals[g] for g in groups) if normals is not None else (None,) * len(groups),
        rows=tuple(lines[g] for g in groups),
        comments=comments,
    )


# --- design sections -----------------------------------------------------------------------------


def read_design_sections(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV ``section,x,y,z`` of dense design sections (``compare --design``).

    The file rules and messages are those of :func:`read_measurements` (comments, BOM, line
    endings, case, unknown columns), with the row checks only: no per-section checks.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    section_ids : (N,) int
        Per row, in file order.
    points : (N, 3) float

    Raises
    ------
    InputError
        One line naming the file and the line.
    """
    table = _read_table(path, _REQUIRED, ())
    _warn_unknown(table, _REQUIRED)
    errors = _FirstError(table)
    ids = _section_column(table, errors)
    xyz = [
        _float_column(table, c, errors, what="the coordinate in mm", limit=MAX_COORDINATE)
        for c in "xyz"
    ]
    errors.raise_any()
    return _frozen(ids), _frozen(np.stack(xyz, axis=1))


# --- writing -------------------------------------------------------------------------------------


def _as_ids(section_ids, n: int | None = None) -> np.ndarray:
    ids = np.asarray(section_ids)
    if ids.ndim != 1 or (n is not None and len(ids) != n):
        raise ValueError(
            f"section_ids must have shape ({n if n is not None else 'N'},), got {ids.shape}"
        )
    if ids.dtype.kind == "f":
        if not np.all(np.isfinite(ids) & (ids == np.round(ids))):
            raise ValueError("section_ids must be whole numbers")
    elif ids.dtype.kind not in "iu" and len(ids):
        raise ValueError(f"section_ids must be integers, got dtype {ids.dtype}")
    return ids.astype(np.int64)


def _as_rows3(values, name: str, n: int | None = None) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and len(a) != n):
        raise ValueError(
            f"{name} must have shape ({n if n is not None else 'N'}, 3), got {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _comment_lines(comments: Iterable[str]) -> list[str]:
    out = []
    for c in comments:
        for line in _split_lines(str(c)):
            out.append(f"# {line}".rstrip())
    return out


def _format_columns(columns: list[list[str]]) -> str:
    return "".join(",".join(row) + "\n" for row in zip(*columns, strict=True))


def _float_texts(a: np.ndarray) -> list[list[str]]:
    """Per column, the shortest text that reads back to the same float64 (repr)."""
    return [list(map(repr, a[:, j].tolist())) for j in range(a.shape[1])]


def write_measurements(
    path,
    section_ids,
    points,
    *,
    status: Sequence[str] | None = None,
    normals=None,
    comments: Iterable[str] = (),
    protected: Iterable = (),
) -> None:
    """Write a measurement file that :func:`read_measurements` reads back exactly.

    Columns ``section[,status],x,y,z[,nx,ny,nz]``; floats as the shortest text that reads back to
    the same float64 (``repr``), so the round trip is exact. Written atomically.

    Parameters
    ----------
    path : str or path-like
    section_ids : (N,) int
        Per row.
    points : (N, 3) float
    status : sequence of N str, optional
        ``intact`` or ``defective`` per row; None writes no status column.
    normals : (N, 3) float, optional
        Probe directions per row; None writes no nx, ny, nz.
    comments : iterable of str
        Written as ``# ...`` lines above the header (a multi-line comment gives several lines).
    protected : iterable of path-like
        Files that must not be overwritten (see :func:`~bladerepair.io.atomic.atomic_write`).

    Raises
    ------
    ValueError
        If the arrays have the wrong shapes, are not finite, or a status word is unknown.
    InputError
        If ``path`` is protected or its folder cannot be written.
    """
    p = _as_rows3(points, "points")
    n = len(p)
    ids = _as_ids(section_ids, n)
    columns = [list(map(str, ids.tolist()))]
    header = ["section"]
    if status is not None:
        words = [str(s).strip().lower() for s in status]
        if len(words) != n:
            raise ValueError(f"status must have {n} entries, got {len(words)}")
        unknown = sorted(set(words) - set(STATUSES))
        if unknown:
            raise ValueError(f"status must be 'intact' or 'defective', got {unknown[0]!r}")
        columns.append(words)
        header.append("status")
    columns += _float_texts(p)
    header += ["x", "y", "z"]
    if normals is not None:
        columns += _float_texts(_as_rows3(normals, "normals", n))
        header += list(_NORMALS)
    text = (
        "\n".join([*_comment_lines(comments), ",".join(header)]) + "\n" + _format_columns(columns)
    )
    with atomic_write(path, "w", protected=protected) as f:
        f.write(text)


def write_design_sections(
    path,
    section_ids,
    points,
    *,
    comments: Iterable[str] = (),
    protected: Iterable = (),
) -> None:
    """Write design sections as CSV ``section,x,y,z`` (read by :func:`read_design_sections`).

    Parameters
    ----------
    path : str or path-like
    section_ids : (N,) int
        Per row.
    points : (N, 3) float
    comments : iterable of str
        ``# ...`` lines above the header.
    protected : iterable of path-like
        Files that must not be overwritten.
    """
    p = _as_rows3(points, "points")
    ids = _as_ids(section_ids, len(p))
    text = "\n".join([*_comment_lines(comments), "section,x,y,z"]) + "\n"
    text += _format_columns([list(map(str, ids.tolist())), *_float_texts(p)])
    with atomic_write(path, "w", protected=protected) as f:
        f.write(text)
