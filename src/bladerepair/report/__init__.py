"""Figures and the HTML report of a repair (and of its comparison with the design).

outputs   read a repair output folder back (``read_outputs``), the unrolled coordinates
          (``Unrolling``), the repaired region (``repaired_region``)
figures   ``error_map.png``, ``sections_overlay.png`` and the repaired-sections figure (matplotlib)
html      ``report.html``: one self-contained page (inline CSS, base64 figures, a canvas 3D view)

:func:`write_report` works from the FILES of the folder (``summary.json``, ``sections.csv``,
``points.csv``, and after ``compare`` ``error.json``, ``error_map.png``, ``sections_overlay.png``,
``error_grid.npz``), plus the lofted surface when it is passed in (otherwise ``surface.step`` is
read when the 3D view needs it).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bladerepair.errors import InputError

__all__ = ["write_report"]

#: Resolution of the 3D view without a comparison (samples round the section x rows).
VIEW_N_U, VIEW_N_V = 120, 40


def _fresh(path: Path, than: Path) -> bool:
    """``path`` exists and was written after ``than`` (a compare result of this repair)."""
    try:
        return path.is_file() and (not than.is_file() or path.stat().st_mtime_ns >= than.stat().st_mtime_ns)
    except OSError:
        return False


def _view_from_surface(outputs):
    """(points, fields, note) of a coarse sampling of the surface coloured by the repaired region
    and its uncertainty (no design)."""
    from bladerepair.report.outputs import Unrolling, repaired_region, surface_v_at_heights

    surface, frame = outputs.surface, outputs.frame
    h = np.unique(np.r_[np.linspace(outputs.heights[0], outputs.heights[-1], VIEW_N_V),
                        outputs.heights])
    v = surface_v_at_heights(surface, frame, h)
    u, _ = surface.grid_parameters(VIEW_N_U, 2)
    points = surface.evaluate_grid(u, v)
    unrolling = Unrolling.of(outputs)
    along, _ = unrolling.rows(points, h)
    region = repaired_region(outputs, unrolling)
    mask = region.contains(along, h[:, None])
    fields = [{"name": "repaired region", "unit": "", "kind": "mask", "none": "intact",
               "values": np.where(mask, 1.0, np.nan)}]
    unc = np.full(len(outputs.heights), np.nan)
    for k, sid in enumerate(outputs.section_ids):
        val = outputs.summary_row(int(sid)).get("uncertainty")
        if val is not None:
            unc[k] = float(val) * 1000.0
    if np.isfinite(unc).any() and not region.empty:
        per_row = np.full(len(h), np.nan)
        for lo, hi, idx in region.bands:
            idx = np.asarray(idx)
            inside = (h >= lo) & (h <= hi)
            near = idx[np.argmin(np.abs(h[inside, None] - outputs.heights[idx][None, :]), axis=1)]
            per_row[inside] = unc[near]
        fields.insert(0, {"name": "uncertainty in the repaired region (µm)", "unit": "µm",
                          "kind": "sequential", "none": "intact",
                          "values": np.where(mask, per_row[:, None], np.nan)})
    return points, fields, "Coloured by the repaired region (no design compared yet)."


def _view_from_grid(path: Path):
    with np.load(path) as z:
        points, signed, repaired = z["points"], z["signed"], z["repaired"]
    fields = [{"name": "normal deviation from the design (µm)", "unit": "µm",
               "kind": "diverging", "values": signed * 1000.0},
              {"name": "repaired region", "unit": "", "kind": "mask", "none": "intact",
               "values": np.where(repaired, 1.0, np.nan)}]
    return points, fields, ("Coloured by the normal deviation from the design (red: outside its "
                            "material, blue: inside), from error_grid.npz.")


def write_report(out_dir, *, surface=None, protected=()) -> Path:
    """Write ``out_dir/report.html`` from the files of a repair output folder.

    Parameters
    ----------
    out_dir : path-like
        A folder written by ``bladerepair repair`` (``summary.json`` and ``sections.csv`` at
        least); after ``bladerepair compare`` the error parts are included.
    surface : BladeSurface, optional
        The lofted surface in memory; otherwise ``surface.step`` is read when the 3D view needs
        it (no ``error_grid.npz``).
    protected : iterable of paths
        Input files that must not be overwritten.

    Returns
    -------
    Path
        ``out_dir/report.html``.

    Raises
    ------
    InputError
        The folder has no ``summary.json`` or ``sections.csv``. Parts that cannot be made (an
        unreadable surface file, say) are left out with a note on the page instead.
    """
    from bladerepair.io.atomic import atomic_write_text
    from bladerepair.report.html import render_report, viewer_data
    from bladerepair.report.outputs import read_outputs

    out = Path(out_dir)
    grid_path = out / "error_grid.npz"
    error_path = out / "error.json"
    notes: list[str] = []
    # A comparison counts only when newer than the repair's sections (a re-run repair in the same
    # folder makes the old error.json stale).
    has_error = _fresh(error_path, out / "sections.csv")
    if error_path.is_file() and not has_error:
        notes.append("error.json is older than sections.csv (the repair was run again): run "
                     "bladerepair compare again for the error map.")
    has_grid = has_error and _fresh(grid_path, out / "sections.csv")
    try:
        outputs = read_outputs(out, surface=surface, need_surface=False, need_summary=True,
                               load_surface=not has_grid)
    except InputError as exc:
        if "surface" not in str(exc) or not (out / "summary.json").is_file():
            raise
        notes.append(f"The surface could not be read ({exc}).")
        outputs = read_outputs(out, need_surface=False, need_summary=True, load_surface=False)
    summary = outputs.summary or {}
    error = None
    if has_error:
        try:
            error = json.loads(error_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            notes.append(f"error.json could not be read ({exc}).")
    figures: dict[str, bytes] = {}
    if error:
        for name in ("error_map", "sections_overlay"):
            p = out / f"{name}.png"
            if _fresh(p, out / "sections.csv"):
                figures[name] = p.read_bytes()
            else:
                notes.append(f"{name}.png is missing or older than sections.csv: run bladerepair "
                             "compare again for the figure.")
    else:
        from bladerepair.report.figures import png_bytes, repaired_sections_figure

        try:
            fig = repaired_sections_figure(outputs)
            if fig is not None:
                figures["repaired_sections"] = png_bytes(fig)
        except (InputError, ValueError) as exc:
            notes.append(f"The repaired-sections figure could not be drawn ({exc}).")
    viewer, viewer_note = None, ""
    try:
        if has_grid and error:
            points, fields, viewer_note = _view_from_grid(grid_path)
        elif outputs.surface is not None:
            points, fields, viewer_note = _view_from_surface(outputs)
        else:
            points = None
            viewer_note = "No surface (surface.step) to show."
        if points is not None:
            measured = np.concatenate([m for m in outputs.measured if len(m)] or [np.zeros((0, 3))])
            viewer = viewer_data(points, fields, outputs.frame, measured=measured)
    except (InputError, OSError, ValueError, KeyError) as exc:
        notes.append(f"The 3D view could not be made ({exc}).")
    files = sorted(f.name for f in out.iterdir() if not f.name.startswith(".") and f.is_file())
    if "report.html" not in files:
        files.append("report.html")
    text = render_report(summary=summary, outputs=outputs, error=error, figures=figures,
                         viewer=viewer, viewer_note=viewer_note, files=files, notes=notes)
    target = out / "report.html"
    atomic_write_text(target, text, protected=protected)
    return target
