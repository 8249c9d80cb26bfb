"""CAD and mesh files of the blade surface: STEP and IGES through OpenCASCADE, binary STL.

* :func:`write_step`, :func:`write_iges`: the exact B-spline surface, as one face. The poles,
  knots (as unique values and multiplicities, in OCC's 1-based arrays) and degrees of the
  :class:`~bladerepair.surface.BladeSurface` go to a ``Geom_BSplineSurface`` unchanged: a
  periodic surface stays periodic (OCC stores it clamped in the file and rebuilds the periodic
  form on reading). Read back, STEP (17 significant digits) is within 5e-11 mm of the surface
  written, IGES (10 digits) within 2e-8 mm on the 70 mm compressor blade, 5e-8 mm on the 280 mm
  fan blade (measured). The face is built once per surface and kept with it
  (:func:`to_occ_face`): the STEP and the IGES file of one surface convert it once.
* :func:`write_stl`: a triangulation (:func:`triangulate`) within a stated chordal tolerance,
  closed round the section (the seam vertices are shared) and capped at both ends, so the mesh of
  a lofted blade is watertight. Grid, probes and normals are evaluated on tensor grids
  (:meth:`~bladerepair.surface.BladeSurface.grid_derivatives`).
* :func:`read_surface`, :func:`read_surfaces`: the B-spline face(s) of a STEP or IGES file as
  :class:`~bladerepair.surface.BladeSurface`, oriented with the normal out of the material
  (``compare`` reads a design file with them).

OCP is imported on first use, so that the core of bladerepair runs without it (its import takes
about a second). Every file is written through :func:`bladerepair.io.atomic.atomic_write_bytes`:
the OCC writers write into memory (``WriteStream`` / ``Write(BytesIO)``), never to the target.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import tempfile
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bladerepair.errors import ExportError, InputError
from bladerepair.io.atomic import PathLike, atomic_write_bytes
from bladerepair.surface import BladeSurface

__all__ = [
    "DEFAULT_CHORDAL_TOLERANCE",
    "FACE_TOLERANCE",
    "Triangulation",
    "from_occ",
    "read_surface",
    "read_surfaces",
    "to_occ",
    "to_occ_face",
    "triangulate",
    "write_iges",
    "write_step",
    "write_stl",
]

#: Default largest distance of the STL triangles from the surface (mm): 1 µm, the loft's own
#: accuracy goal, so the mesh is as good as the surface for inspection; the 70 mm compressor
#: blade then takes 7e4 triangles (3.6 MB, 0.3 s; 0.01 mm: 5e3). float32 vertices round by less
#: than 2e-5 mm up to 300 mm, and equal vertices round equally, so the mesh stays closed.
DEFAULT_CHORDAL_TOLERANCE = 1e-3

#: Edge and vertex tolerance of the face built on the surface (BRepBuilderAPI_MakeFace), mm.
FACE_TOLERANCE = 1e-6

# The chordal error is estimated along the normal at every probe, then measured exactly
# (closest-point projection) at this many of the largest.
_EXACT_PROBES = 2000

# Weights of a rational surface closer to each other than this (relative) are taken as equal.
_RATIONAL_TOL = 1e-12


# --- OCC conversion -----------------------------------------------------------------------------


def _occ():
    """Import OCP lazily (an ImportError here is the caller's to report)."""
    import OCP  # noqa: F401


_OCC_LOCK = threading.RLock()


class _Messages:
    """The failure messages OCC sent while :func:`_occ_messages` was active (a file it writes,
    flushed per message)."""

    def __init__(self, path: str):
        self.path = path

    def failures(self) -> list[str]:
        text = Path(self.path).read_text(encoding="utf-8", errors="replace")
        return [_clean_message(line) for line in text.splitlines() if line.strip("* \t")]

    def reason(self) -> str:
        """``": <first failure>"`` for an error message, or ``""``."""
        failures = self.failures()
        return f": {failures[0]}" if failures else ""


@contextlib.contextmanager
def _occ_messages():
    """Keep OpenCASCADE's messages off the console while reading or writing a file.

    OCC's readers and writers print through the default messenger (a ``Message_PrinterOStream``
    on ``std::cout``: a STEP syntax error, banners, statistics), below Python's ``sys.stdout``.
    For the duration, the messenger's printers are taken out and one that writes the failures
    to a temporary file is put in (yielded as :class:`_Messages`, to give the reason in our
    own error message); on exit the printers are put back, always, so OCC elsewhere in the
    process is left as it was. Unlike redirecting file descriptors 1 and 2 this leaves other
    threads' output alone (a progress bar, a Dask worker's log).
    """
    _occ()
    from OCP.Message import Message, Message_Gravity, Message_PrinterOStream

    with _OCC_LOCK:  # one messenger per process
        messenger = Message.DefaultMessenger_s()
        saved = list(messenger.Printers())
        fd, name = tempfile.mkstemp(prefix="bladerepair-occ-", suffix=".log")
        os.close(fd)
        capture = None
        try:
            for printer in saved:
                messenger.RemovePrinter(printer)
            capture = Message_PrinterOStream(name, False, Message_Gravity.Message_Fail)
            messenger.AddPrinter(capture)
            yield _Messages(name)
        finally:
            if capture is not None:
                messenger.RemovePrinter(capture)
                capture.Close()
            for printer in saved:
                messenger.AddPrinter(printer)
            Path(name).unlink()


def _clean_message(line: str) -> str:
    """``**** ERR StepFile : Undefined Parsing: Line 3: ...    ****`` -> ``Line 3: ...``."""
    text = " ".join(line.strip().strip("*").split())
    text = re.sub(r"^ERR\s+\w+\s*:\s*", "", text)
    text = re.sub(r"^Undefined Parsing:\s*", "", text)
    return text if len(text) <= 200 else text[:197] + "..."


def _array1(values, kind: str):
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    cls = TColStd_Array1OfReal if kind == "real" else TColStd_Array1OfInteger
    arr = cls(1, len(values))  # OCC arrays are 1-based
    for i, x in enumerate(values, start=1):
        arr.SetValue(i, float(x) if kind == "real" else int(x))
    return arr


def _unique_knots(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Knots equal to round-off are one knot: OCC rejects knots closer than its parametric
    # confusion (1e-9), scipy may produce such pairs only as exact repeats.
    values, counts = np.unique(t, return_counts=True)
    return values, counts


def to_occ(surface: BladeSurface):
    """The surface as an OCC ``Geom_BSplineSurface`` (the same poles, knots and degrees).

    A periodic u direction goes over as periodic: OCC's periodic poles are the independent control
    points in the same order, its knots one period of scipy's extended knot vector.
    """
    _occ()
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt

    cp = surface.control_points
    n_u, n_v = cp.shape[:2]
    ku, kv = surface.degree_u, surface.degree_v
    poles = TColgp_Array2OfPnt(1, n_u, 1, n_v)
    for i in range(n_u):
        for j in range(n_v):
            poles.SetValue(i + 1, j + 1, gp_Pnt(*map(float, cp[i, j])))
    tu = surface.knots_u[ku : len(surface.knots_u) - ku] if surface.periodic_u else surface.knots_u
    uk, um = _unique_knots(tu)
    vk, vm = _unique_knots(surface.knots_v)
    try:
        return Geom_BSplineSurface(
            poles, _array1(uk, "real"), _array1(vk, "real"), _array1(um, "int"),
            _array1(vm, "int"), ku, kv, surface.periodic_u, False,
        )
    except Exception as exc:  # OCC raises Standard_ConstructionError
        raise ExportError(f"OpenCASCADE rejected the B-spline surface: {exc}") from exc


def to_occ_face(surface: BladeSurface):
    """A ``TopoDS_Face`` on the whole surface (natural bounds), as the STEP and IGES writers want.

    Built once per surface (a surface is immutable; the face is kept with it), so that writing
    STEP and IGES of one surface converts it once.
    """
    cache = getattr(surface, "_cache", None)
    face = None if cache is None else cache.get("occ_face")
    if face is not None:
        return face
    _occ()
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace

    maker = BRepBuilderAPI_MakeFace(to_occ(surface), FACE_TOLERANCE)
    if not maker.IsDone():
        raise ExportError("OpenCASCADE could not build a face on the surface")
    face = maker.Face()
    if cache is not None:
        cache["occ_face"] = face
    return face


def from_occ(occ_surface) -> BladeSurface:
    """A :class:`BladeSurface` with the poles, knots and degrees of an OCC ``Geom_BSplineSurface``.

    Raises
    ------
    InputError
        If the surface is rational with unequal weights (not supported), periodic in v, or has
        non-finite poles or knots.
    """
    s = occ_surface
    if s.IsVPeriodic():
        raise InputError("B-spline surfaces periodic in v are not supported")
    n_u, n_v = s.NbUPoles(), s.NbVPoles()
    cp = np.empty((n_u, n_v, 3))
    for i in range(n_u):
        for j in range(n_v):
            p = s.Pole(i + 1, j + 1)
            cp[i, j] = (p.X(), p.Y(), p.Z())
    if s.IsURational() or s.IsVRational():
        w = np.array([[s.Weight(i + 1, j + 1) for j in range(n_v)] for i in range(n_u)])
        if np.ptp(w) > _RATIONAL_TOL * np.abs(w).max():
            raise InputError(
                "the surface is rational (NURBS with unequal weights); only polynomial B-spline "
                "surfaces are supported"
            )
    ku, kv = s.UDegree(), s.VDegree()

    def knots(n_knots, knot, mult):
        values = np.array([knot(i) for i in range(1, n_knots + 1)])
        counts = np.array([mult(i) for i in range(1, n_knots + 1)])
        return values, counts

    vk, vm = knots(s.NbVKnots(), s.VKnot, s.VMultiplicity)
    tv = np.repeat(vk, vm)
    uk, um = knots(s.NbUKnots(), s.UKnot, s.UMultiplicity)
    if not (np.isfinite(cp).all() and np.isfinite(uk).all() and np.isfinite(vk).all()):
        # OCC reads an overflowing number such as 1.E400 as infinity without a message
        raise InputError("the surface has infinite or NaN control points or knots: a damaged "
                         "number in the file; export it again")
    if s.IsUPeriodic():
        period = uk[-1] - uk[0]
        flat = np.repeat(uk[:-1], um[:-1])  # one period: sum of the multiplicities = n_u poles
        tu = np.concatenate([flat[-ku:] - period, flat, flat[: ku + 1] + period])
        surface = BladeSurface(tu, tv, ku, kv, cp, True)
        if _matches(surface, s):
            return surface
        # An unusual periodic layout (a multiple knot at the origin): take OCC's clamped form.
        s = s.Copy()
        s.SetUNotPeriodic()
        return from_occ(s)
    return BladeSurface(np.repeat(uk, um), tv, ku, kv, cp, False)


def _occ_points(occ_surface, u, v) -> np.ndarray:
    out = np.empty((len(u), 3))
    for i, (a, b) in enumerate(zip(u, v, strict=True)):
        p = occ_surface.Value(float(a), float(b))
        out[i] = (p.X(), p.Y(), p.Z())
    return out


def _matches(surface: BladeSurface, occ_surface, atol: float = 1e-9) -> bool:
    u, v = surface.grid_parameters(7, 5)
    uu, vv = np.meshgrid(u + 0.013 * (u[1] - u[0]), v)
    ref = _occ_points(occ_surface, uu.ravel(), vv.ravel())
    scale = max(1.0, float(np.abs(ref).max()))
    return bool(np.abs(surface.evaluate(uu.ravel(), vv.ravel()) - ref).max() <= atol * scale)


# --- STEP and IGES ------------------------------------------------------------------------------


def _check_surface(surface) -> BladeSurface:
    if not isinstance(surface, BladeSurface):
        raise TypeError(f"expected a BladeSurface, got {type(surface).__name__}")
    return surface


def _write_model(surface: BladeSurface, path: PathLike, protected, fmt: str, writer) -> None:
    """Convert the surface to a face, hand it to an OCC writer, write its file atomically.

    ``writer(path)`` makes the OCC writer and returns two callables: ``transfer(face) -> bool``
    and ``write(buffer) -> bool`` (into memory, never to the target). ``fmt`` names the format
    in the error messages.
    """
    _check_surface(surface)
    with _occ_messages() as messages:
        transfer, write = writer(Path(path))
        if not transfer(to_occ_face(surface)):
            raise ExportError(f"{os.fspath(path)}: OpenCASCADE could not transfer the surface to "
                              f"{fmt}{messages.reason()}")
        buffer = io.BytesIO()
        if not write(buffer):
            raise ExportError(f"{os.fspath(path)}: OpenCASCADE could not write the {fmt} model"
                              f"{messages.reason()}")
    atomic_write_bytes(path, buffer.getvalue(), protected=protected)


def _step_writer(path: Path):
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    writer = STEPControl_Writer()
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    Interface_Static.SetCVal_s("write.step.product.name", path.stem or "surface")
    return (lambda face: writer.Transfer(face, STEPControl_AsIs) == IFSelect_RetDone,
            lambda buffer: writer.WriteStream(buffer) == IFSelect_RetDone)


def _iges_writer(path: Path):
    from OCP.IGESControl import IGESControl_Controller, IGESControl_Writer

    IGESControl_Controller.Init_s()
    writer = IGESControl_Writer("MM", 0)  # mode 0: faces as trimmed surfaces (no BRep entities)

    def write(buffer) -> bool:
        writer.ComputeModel()
        return bool(writer.Write(buffer))

    return (lambda face: bool(writer.AddShape(face)), write)


def write_step(surface: BladeSurface, path: PathLike, *, protected: Iterable[PathLike] = ()) -> None:
    """Write the surface as one B-spline face to a STEP file (AP214, millimetres), atomically.

    Parameters
    ----------
    surface : BladeSurface
    path : str or path-like
    protected : iterable of paths
        Input files that must not be overwritten.

    Raises
    ------
    ExportError
        If OpenCASCADE cannot build or write the model.
    """
    _write_model(surface, path, protected, "STEP", _step_writer)


def write_iges(surface: BladeSurface, path: PathLike, *, protected: Iterable[PathLike] = ()) -> None:
    """Write the surface as one B-spline face to an IGES 5.3 file (millimetres), atomically.

    ``IGESControl_Writer.AddGeom`` of the bare surface writes nothing; the writer wants a face
    (``AddShape``), after ``IGESControl_Controller.Init_s()``. IGES keeps 10 significant digits.

    Raises
    ------
    ExportError
        If OpenCASCADE cannot build or write the model.
    """
    _write_model(surface, path, protected, "IGES", _iges_writer)


def _check_iges_sections(path: Path) -> None:
    """Refuse an IGES file that is cut short or damaged: its Terminate line (the last, ``T`` in
    column 73) counts the lines of the Start, Global, Directory and Parameter sections, and the
    file must hold exactly those. OpenCASCADE reads a file cut at 50-95 % of its length without
    an error, as the part of the model that is left (measured)."""
    counts: dict[str, int] = {}
    last = ""
    with Path(path).open("rb") as fh:
        for raw in fh:
            line = raw.rstrip(b"\r\n").decode("latin-1")
            if line.strip():
                last = line
                if len(line) >= 73:
                    counts[line[72]] = counts.get(line[72], 0) + 1
    if not counts.get("S") and not counts.get("G"):
        return  # not in IGES's fixed format at all: OpenCASCADE says it cannot read it
    if len(last) < 73 or last[72] != "T":
        raise InputError(f"{path}: the IGES file ends without its Terminate line: cut short "
                         "(an interrupted copy or download?); export it again")
    fields = {last[i]: last[i + 1:i + 8].strip() for i in range(0, 32, 8)}
    for letter, name in (("S", "Start"), ("G", "Global"), ("D", "Directory"), ("P", "Parameter")):
        want = fields.get(letter, "")
        if want.isdigit() and int(want) != counts.get(letter, 0):
            raise InputError(f"{path}: the IGES file's Terminate line counts {int(want)} "
                             f"{name} lines, the file has {counts.get(letter, 0)}: cut short or "
                             "damaged; export it again")


def _read_shape(path: PathLike):
    """The shape of a STEP or IGES file, OCC's messages kept off the console."""
    _occ()
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.STEPControl import STEPControl_Reader

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".step", ".stp"):
        reader, fmt = STEPControl_Reader(), "STEP"
    elif suffix in (".iges", ".igs"):
        reader, fmt = IGESControl_Reader(), "IGES"
    else:
        raise InputError(f"{p}: not a STEP (.step, .stp) or IGES (.iges, .igs) file")
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    if fmt == "IGES":
        _check_iges_sections(p)
    with _occ_messages() as messages:
        if reader.ReadFile(os.fspath(p)) != IFSelect_RetDone:
            raise InputError(f"{p}: OpenCASCADE cannot read this file as {fmt}"
                             f"{messages.reason()}")
        reader.TransferRoots()
        shape = reader.OneShape()
        if shape.IsNull():
            raise InputError(f"{p}: the file holds no shape{messages.reason()}")
    return shape


def _orient(surface: BladeSurface, face_reversed: bool) -> BladeSurface:
    """The surface with ``Su x Sv`` pointing out of the material.

    Closed round one direction (a blade surface): that direction becomes u, and u must run
    counter-clockwise about the mean Sv direction (then Su x Sv points away from the axis, as for a
    loft). Open surfaces keep the face's orientation (a reversed face has the material on the
    other side).
    """
    if not surface.closed_u:
        swapped = surface.swapped_uv()
        if swapped.closed_u:
            surface = swapped
    if surface.closed_u:
        u, v = surface.grid_parameters(400, 3)
        d = surface.derivatives(u, np.full(len(u), v[1]), 1)
        loop = d[0, 0]
        axis = d[0, 1].mean(axis=0)
        rel = loop - loop.mean(axis=0)
        area = 0.5 * np.einsum("ij,j->", np.cross(rel, np.roll(rel, -1, axis=0)), axis)
        return surface if area > 0 else surface.reversed_u()
    return surface.reversed_u() if face_reversed else surface


def _child_main(conn, fn, args) -> None:
    import faulthandler

    faulthandler.disable()  # a crash here is answered by the parent, not dumped on stderr
    try:
        conn.send((True, fn(*args)))
    except BaseException as exc:  # noqa: BLE001 -- every outcome goes back to the parent
        try:
            conn.send((False, exc))
        except Exception:  # an exception that does not pickle (OCC's own types)
            conn.send((False, RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def _in_child(fn, *args):
    """``fn(*args)`` in a forked child process, its result (or exception) sent back.

    OCC's readers trust their input: fuzzing our own STEP files found two corruptions (an entity
    pasted into another's argument list; a curve given a point's arguments) that its checks miss
    and that end in SIGSEGV, and OCP does not expose ``OSD::SetSignal``, which would turn the
    signal into a C++ exception. Read in a child, such a file kills the child only, and the
    command answers with one line. The fork costs a few ms (the pages are shared copy-on-write);
    where there is no fork (Windows), ``fn`` runs in this process.
    """
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        return fn(*args)
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child_main, args=(send, fn, args), daemon=True)
    child.start()
    send.close()
    try:
        ok, value = receive.recv()  # before join: a large result would fill the pipe
    except EOFError:
        ok, value = None, None
    finally:
        receive.close()
        child.join()
    if ok is None:
        code = child.exitcode
        how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        raise InputError(f"{os.fspath(args[0])}: OpenCASCADE crashed reading the file ({how}): "
                         "it is damaged; export it again")
    if not ok:
        raise value
    return value


def read_surfaces(path: PathLike) -> list[BladeSurface]:
    """Every B-spline (or Bezier) face of a STEP or IGES file, oriented outward.

    The file is read in a child process (:func:`_in_child`): a file that crashes OCC's reader
    is an InputError, not the death of the caller.

    Raises
    ------
    InputError
        If the file cannot be read, crashes the reader, or holds no B-spline face.
    """
    _occ()  # imported before the fork, so that every child starts with it
    return _in_child(_read_surfaces, path)


def _read_surfaces(path: PathLike) -> list[BladeSurface]:
    """:func:`read_surfaces` in this process."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_BezierSurface, GeomAbs_BSplineSurface
    from OCP.GeomConvert import GeomConvert
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    shape = _read_shape(path)
    out = []
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        face = TopoDS.Face_s(explorer.Current())
        adaptor = BRepAdaptor_Surface(face, False)
        kind = adaptor.GetType()
        if kind == GeomAbs_BSplineSurface:
            occ_surface = adaptor.BSpline()
        elif kind == GeomAbs_BezierSurface:
            occ_surface = GeomConvert.SurfaceToBSplineSurface_s(adaptor.Bezier())
        else:
            occ_surface = None
        if occ_surface is not None:
            try:
                surface = from_occ(occ_surface)
            except InputError as exc:
                raise InputError(f"{os.fspath(path)}: {exc}") from None
            out.append(_orient(surface, face.Orientation() == TopAbs_REVERSED))
        explorer.Next()
    if not out:
        raise InputError(f"{os.fspath(path)}: the file holds no B-spline surface")
    return out


def read_surface(path: PathLike) -> BladeSurface:
    """The first B-spline face of a STEP or IGES file, as a :class:`BladeSurface` oriented outward.

    Examples
    --------
    >>> import numpy as np, pathlib, tempfile
    >>> from bladerepair.bspline import interpolate_closed
    >>> from bladerepair.surface import loft_sections
    >>> th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> surf = loft_sections([interpolate_closed(np.c_[2 * np.cos(th), np.sin(th)] * s)
    ...                       for s in (1.0, 1.3)], [0.0, 10.0], n_u=64)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "surface.step"
    >>> write_step(surf, path)
    >>> back = read_surface(path)
    >>> u, v = surf.grid_parameters(50, 7)
    >>> float(np.abs(back.evaluate_grid(u, v) - surf.evaluate_grid(u, v)).max()) < 1e-9
    True
    """
    return read_surfaces(path)[0]


# --- triangulation and STL ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Triangulation:
    """A triangle mesh of a surface.

    Attributes
    ----------
    vertices : (V, 3) float
    triangles : (F, 3) int
        Vertex indices, counter-clockwise seen from outside (normals out of the material).
    chordal_error : float
        Largest measured distance of the side triangles from the surface (mm): at the edge
        midpoints and centroids of every triangle, by closest-point projection.
    closed : bool
        True when the mesh is closed: closed round u and capped at both ends.
    grid_shape : (int, int)
        Rows (v) and columns (u) of the side grid.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    chordal_error: float
    closed: bool
    grid_shape: tuple[int, int]


def _fine_parameters(t, lo, hi, per_span: int) -> np.ndarray:
    knots = np.unique(t[(t >= lo) & (t <= hi)])
    frac = np.arange(per_span) / per_span
    return np.append((knots[:-1, None] + np.diff(knots)[:, None] * frac).ravel(), hi)


def _spaced(fine: np.ndarray, density: np.ndarray, n_min: int) -> np.ndarray:
    """Parameters whose spacing follows 1 / density (given on the fine grid, per parameter unit):
    ceil(integral) + 1 of them (at least n_min + 1), both ends included."""
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(fine))])
    n = max(n_min, int(np.ceil(cum[-1])))
    return np.interp(np.linspace(0.0, cum[-1], n + 1), cum, fine)


def _curvature_densities(surface: BladeSurface, tolerance: float):
    """Fine u and v grids with the spacing densities a chordal tolerance asks for.

    A chord of parameter length h across a curve with ``|S'' . n| = L`` deviates from it by about
    ``L h^2 / 8``; spacing ``sqrt(4 tol / L)`` leaves half the tolerance for the quads' twist.
    The densities take the worst normal curvature across the other direction.
    """
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    fine_u = _fine_parameters(surface.knots_u, u0, u1, 4)
    fine_v = _fine_parameters(surface.knots_v, v0, v1, 16)
    across_v, across_u = np.linspace(v0, v1, 9), np.linspace(u0, u1, 257)
    d = surface.grid_derivatives(fine_u, across_v, 2)  # (3, 3, 9, n_fine_u, 3)
    n = np.cross(d[1, 0], d[0, 1])
    big_l = np.abs(np.einsum("vij,vij->vi", d[2, 0], n)) / np.linalg.norm(n, axis=2)
    d = surface.grid_derivatives(across_u, fine_v, 2)  # (3, 3, n_fine_v, 257, 3)
    n = np.cross(d[1, 0], d[0, 1])
    big_n = np.abs(np.einsum("vij,vij->vi", d[0, 2], n)) / np.linalg.norm(n, axis=2)
    density_u = np.sqrt(big_l.max(axis=0) / (4 * tolerance))
    density_v = np.sqrt(big_n.max(axis=1) / (4 * tolerance))
    return fine_u, density_u, fine_v, density_v


def _side_triangles(surface, u, v, closed_u):
    n_u, n_v = len(u), len(v)
    points = surface.evaluate_grid(u, v)  # (n_v, n_u, 3)
    cols = n_u if closed_u else n_u - 1
    i = np.arange(cols)
    i1 = (i + 1) % n_u
    j = np.arange(n_v - 1)[:, None]
    a = j * n_u + i
    b = j * n_u + i1
    c = (j + 1) * n_u + i1
    d = (j + 1) * n_u + i
    # Split each quad along the diagonal whose midpoint lies closer to the surface.
    flat = points.reshape(-1, 3)
    ue = np.append(u, surface.domain_u[1]) if closed_u else u
    uc = 0.5 * (ue[i] + ue[i + 1])
    vc = 0.5 * (v[:-1] + v[1:])
    centre = surface.evaluate_grid(uc, vc).reshape(-1, 3)
    mid_ac = 0.5 * (flat[a] + flat[c]).reshape(-1, 3)
    mid_bd = 0.5 * (flat[b] + flat[d]).reshape(-1, 3)
    use_ac = (np.linalg.norm(mid_ac - centre, axis=1) <= np.linalg.norm(mid_bd - centre, axis=1))
    a, b, c, d = (x.ravel() for x in np.broadcast_arrays(a, b, c, d))
    tri_ac = np.stack([np.c_[a, b, c], np.c_[a, c, d]], axis=1)
    tri_bd = np.stack([np.c_[a, b, d], np.c_[b, c, d]], axis=1)
    tris = np.where(use_ac[:, None, None], tri_ac, tri_bd).reshape(-1, 3)
    return points, tris, use_ac.reshape(n_v - 1, cols)


def _grid_feet(surface: BladeSurface, u, v):
    """Surface points and unit normals on the grid u x v: (n_v, n_u, 3) each."""
    d = surface.grid_derivatives(u, v, 1)
    normal = np.cross(d[1, 0], d[0, 1])
    return d[0, 0], normal / np.linalg.norm(normal, axis=-1, keepdims=True)


def _chordal_error(surface: BladeSurface, points, u, v, use_ac) -> float:
    """Largest distance from the surface of the triangles' centroids and edge midpoints (mm).

    The probes of the (v, u) grid of ``points`` whose quads are split along ``use_ac`` (a-c,
    else b-d): the midpoints of the u edges, the v edges and the diagonals, each edge once, and
    the two centroids of each quad. A probe's parameters are the mean of its vertices'; they lie
    on tensor grids (u, its midpoints and thirds, times the same in v), where the surface and its
    normal are evaluated at once (:meth:`BladeSurface.grid_derivatives`).
    """
    n_v, n_u = points.shape[:2]
    cols = n_u if surface.closed_u else n_u - 1
    ue = np.append(u, surface.domain_u[1]) if surface.closed_u else u  # the seam unwrapped
    u0, u1 = ue[:cols], ue[1 : cols + 1]
    v0, v1 = v[:-1], v[1:]
    col = np.arange(cols)
    pa, pb = points[:-1, col], points[:-1, (col + 1) % n_u]  # the quads' corners a b c d
    pc, pd = points[1:, (col + 1) % n_u], points[1:, col]
    ac = use_ac[..., None]
    umid, vmid = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    u13, u23 = (u0 + u0 + u1) / 3, (u0 + u1 + u1) / 3
    v13, v23 = (v0 + v0 + v1) / 3, (v0 + v1 + v1) / 3
    probes, feet, normals, pus, pvs = [], [], [], [], []

    def add(p, foot, normal, pu, pv):
        shape = p.shape[:2]
        probes.append(p.reshape(-1, 3))
        feet.append(foot.reshape(-1, 3))
        normals.append(normal.reshape(-1, 3))
        pus.append(np.broadcast_to(pu, shape).ravel())
        pvs.append(np.broadcast_to(pv, shape).ravel())

    # Edge midpoints: u edges (every row), v edges (every column), the quads' diagonals.
    add(0.5 * (points[:, col] + points[:, (col + 1) % n_u]), *_grid_feet(surface, umid, v),
        umid[None, :], v[:, None])
    add(0.5 * (points[:-1] + points[1:]), *_grid_feet(surface, u, vmid), u[None, :], vmid[:, None])
    add(0.5 * np.where(ac, pa + pc, pb + pd), *_grid_feet(surface, umid, vmid), umid[None, :],
        vmid[:, None])
    # Centroids: split a-c, triangles abc (u 2/3, v 1/3) and acd (u 1/3, v 2/3); split b-d,
    # abd (u 1/3, v 1/3) and bcd (u 2/3, v 2/3).
    for p_ac, p_bd, (ua, va), (ub, vb) in (
        (pa + pb + pc, pa + pb + pd, (u23, v13), (u13, v13)),
        (pa + pc + pd, pb + pc + pd, (u13, v23), (u23, v23)),
    ):
        foot_a, normal_a = _grid_feet(surface, ua, va)
        foot_b, normal_b = _grid_feet(surface, ub, vb)
        add(np.where(ac, p_ac, p_bd) / 3, np.where(ac, foot_a, foot_b),
            np.where(ac, normal_a, normal_b), np.where(use_ac, ua[None, :], ub[None, :]),
            np.where(use_ac, va[:, None], vb[:, None]))
    probes, foot, normal = (np.concatenate(x) for x in (probes, feet, normals))
    pu, pv = np.concatenate(pus), np.concatenate(pvs)
    # Each probe lies within the tolerance of the surface, near S(pu, pv): its distance along the
    # normal there is its distance to the surface to second order in the (tiny) tangential offset.
    offset = np.abs(np.einsum("ij,ij->i", probes - foot, normal))
    # The largest exactly, by closest-point projection.
    worst = np.argsort(offset)[-_EXACT_PROBES:]
    exact = surface.project(probes[worst], initial=(pu[worst], pv[worst])).signed_distance
    return float(np.abs(exact).max())


def _ear_clip(polygon2: np.ndarray) -> np.ndarray:
    """Triangles (counter-clockwise) of a simple counter-clockwise polygon, by ear clipping.

    The polygon is a doubly linked list; an ear (a convex corner whose triangle holds no other
    vertex) is cut off and the walk goes on from its neighbour. The emptiness test is vectorised
    over the remaining vertices, so a polygon of n vertices costs about n NumPy calls of size n.
    """
    n = len(polygon2)
    x, y = polygon2[:, 0], polygon2[:, 1]
    prev = np.roll(np.arange(n), 1)
    nxt = np.roll(np.arange(n), -1)
    alive = np.ones(n, dtype=bool)
    out = []

    def cross(i, j, k):
        return (x[j] - x[i]) * (y[k] - y[i]) - (y[j] - y[i]) * (x[k] - x[i])

    remaining, current, misses = n, 0, 0
    while remaining > 3:
        a, c = prev[current], nxt[current]
        ear = cross(a, current, c) > 0
        if ear:
            others = alive.copy()
            others[[a, current, c]] = False
            q = np.flatnonzero(others)
            inside = (cross(a, current, q) >= 0) & (cross(current, c, q) >= 0) & (
                cross(c, a, q) >= 0)
            ear = not inside.any()
        if ear:
            out.append((a, current, c))
            alive[current] = False
            nxt[a], prev[c] = c, a
            remaining -= 1
            current, misses = a, 0
        else:
            current = c
            misses += 1
            if misses > remaining:
                raise ExportError("cannot triangulate an end cap: the end section is not simple")
    a = current
    out.append((prev[a], a, nxt[a]))
    return np.array(out, dtype=np.int64)


def _cap(vertices_row: np.ndarray, offset: int, outward: np.ndarray) -> np.ndarray:
    """Triangles closing one end loop (vertex indices offset + 0..n-1), normals along outward."""
    e1 = vertices_row[1] - vertices_row[0]
    e1 = e1 - outward * (e1 @ outward)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(outward, e1)
    xy = np.c_[vertices_row @ e1, vertices_row @ e2]  # seen from outside
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    order = np.arange(len(xy)) if area > 0 else np.arange(len(xy))[::-1]
    tris = _ear_clip(xy[order])
    return offset + order[tris]


def triangulate(
    surface: BladeSurface, *, chordal_tolerance: float = DEFAULT_CHORDAL_TOLERANCE,
    caps: bool = True,
) -> Triangulation:
    """Triangulate the surface within a chordal tolerance.

    The side is a (v, u) grid whose spacing follows the normal curvatures (a chord of parameter
    length h deviates by about ``|S'' . n| h^2 / 8``), each quad split along its better diagonal.
    The deviation is then *measured* at every triangle's centroid and edge midpoints (their offset
    along the surface normal at the mean of their vertices' parameters, second-order exact for
    points this close; the 2000 largest by closest-point projection) and the grid refined until it
    is within the tolerance. Closed round u, the seam vertices are
    shared; with ``caps`` the two end loops are closed by ear clipping (planar for a loft, whose
    ends are plane sections), and the mesh is watertight: every edge is shared by exactly two
    triangles with opposite directions.

    Parameters
    ----------
    surface : BladeSurface
    chordal_tolerance : float
        Largest distance of a side triangle from the surface (mm).
    caps : bool
        Close the ends (only when the surface is closed round u).

    Returns
    -------
    Triangulation
    """
    if not chordal_tolerance > 0:
        raise ValueError(f"chordal_tolerance must be positive, got {chordal_tolerance}")
    fine_u, density_u, fine_v, density_v = _curvature_densities(surface, chordal_tolerance)
    refine = 1.0
    for _ in range(6):
        u = _spaced(fine_u, refine * density_u, 16)
        u = u[:-1] if surface.closed_u else u
        v = _spaced(fine_v, refine * density_v, 2)
        grid, tris, use_ac = _side_triangles(surface, u, v, surface.closed_u)
        vertices = grid.reshape(-1, 3)
        error = _chordal_error(surface, grid, u, v, use_ac)
        if error <= chordal_tolerance:
            break
        refine *= 1.1 * np.sqrt(error / chordal_tolerance)
    else:
        raise ExportError(
            f"triangulation stays {error:.3g} mm from the surface, above {chordal_tolerance:g} mm"
        )
    closed = bool(caps and surface.closed_u)
    if closed:
        n_u = len(u)
        axis = vertices[-n_u:].mean(axis=0) - vertices[:n_u].mean(axis=0)
        axis /= np.linalg.norm(axis)
        bottom = _cap(vertices[:n_u], 0, -axis)
        top = _cap(vertices[-n_u:], len(vertices) - n_u, axis)
        tris = np.concatenate([tris, bottom, top])
    vertices.flags.writeable = False
    tris.flags.writeable = False
    return Triangulation(vertices, tris, error, closed, (len(v), len(u)))


_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def write_stl(
    surface: BladeSurface | Triangulation, path: PathLike, *,
    chordal_tolerance: float = DEFAULT_CHORDAL_TOLERANCE, caps: bool = True,
    protected: Iterable[PathLike] = (),
) -> Triangulation:
    """Write a binary STL of the surface (triangulated by :func:`triangulate`), atomically.

    Parameters
    ----------
    surface : BladeSurface or Triangulation
        A surface to triangulate, or a ready mesh.
    path : str or path-like
    chordal_tolerance : float
        Largest distance of the triangles from the surface (mm), default 1 µm.
    caps : bool
        Close the two ends.
    protected : iterable of paths
        Input files that must not be overwritten.

    Returns
    -------
    Triangulation
        The mesh written (its measured ``chordal_error`` is the number to report).
    """
    mesh = surface if isinstance(surface, Triangulation) else triangulate(
        _check_surface(surface), chordal_tolerance=chordal_tolerance, caps=caps)
    p = mesh.vertices[mesh.triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    records = np.zeros(len(p), dtype=_STL_RECORD)
    records["normal"] = normal
    records["vertices"] = p
    header = f"bladerepair surface, chordal tolerance {mesh.chordal_error:.3g} mm, units mm"
    data = (header.encode("ascii")[:80].ljust(80, b" ") + np.uint32(len(p)).tobytes()
            + records.tobytes())
    atomic_write_bytes(path, data, protected=protected)
    return mesh
