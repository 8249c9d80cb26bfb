"""The figures an engineer looks at (Lyu et al. 2017, figures 5, 6 and 12), drawn with matplotlib.

* :func:`error_map_figure` (``error_map.png``): the blade surface unrolled, position along the
  section from the leading edge against height, coloured by the normal deviation in µm (a
  diverging map centred on 0: red outside the design's material, blue inside), the repaired region
  outlined, the measured points as dots (the paper's figure 12, over the whole blade).
* :func:`sections_overlay_figure` (``sections_overlay.png``): the repaired sections with the
  largest error, each drawn in its plane (design, repaired curve, measured points, the reference
  section), with an inset enlarged where the error is largest (the paper's figures 5d and 6), and
  beside it the deviation along the section.
* :func:`repaired_sections_figure`: the same plane view without a design (for ``report.html``
  before ``compare`` has run).

Figures are :class:`matplotlib.figure.Figure` objects (no pyplot state, so they work under any
backend and in threads); :func:`save_png` writes one atomically. Each takes 0.2-0.5 s, nearly all
of it matplotlib's own drawing of axes, ticks and text.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from bladerepair.io.atomic import atomic_write_bytes

__all__ = [
    "error_map_figure",
    "png_bytes",
    "repaired_sections_figure",
    "save_png",
    "sections_overlay_figure",
]

#: Diverging colour map of the deviation: red = excess material (outside the design), blue =
#: missing material.
CMAP = "RdBu_r"
DPI = 110
_DESIGN = "#222222"
_REPAIRED = "#1f77b4"
_GAP = "#d62728"
_REFERENCE = "#999999"
#: Titles at the top of their axes, given (nothing is drawn above an axes here): matplotlib then
#: skips its search for tick labels above the axes, a third of a small figure's drawing time.
_TITLE_Y = 1.0


#: zlib level of the PNG files. The figures are opaque, so they are written as RGB: at level 3
#: that is as small as matplotlib's RGBA at its level 6 (within 5 %) in half the encoding time.
PNG_COMPRESS_LEVEL = 3


def png_bytes(fig: Figure, *, dpi: int = DPI) -> bytes:
    """The figure as PNG bytes (Agg canvas, whatever the pyplot backend).

    The pixels of ``fig.savefig(format="png", dpi=dpi)`` and its metadata (Software, dpi),
    written by PIL as RGB when the figure is opaque (matplotlib always writes RGBA).
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image, PngImagePlugin

    canvas = FigureCanvasAgg(fig)
    old = fig.dpi
    try:
        fig.set_dpi(dpi)
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
    finally:
        fig.set_dpi(old)
    opaque = bool(np.all(rgba[..., 3] == 255))
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]) if opaque else rgba)
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    buf = io.BytesIO()
    image.save(buf, format="png", compress_level=PNG_COMPRESS_LEVEL, pnginfo=info, dpi=(dpi, dpi))
    return buf.getvalue()


def save_png(fig: Figure, path, *, dpi: int = DPI, protected=()) -> None:
    """Write the figure to ``path`` as PNG, atomically."""
    atomic_write_bytes(path, png_bytes(fig, dpi=dpi), protected=protected)


def _um(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64) * 1000.0


def _fmt_um(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x * 1000:.1f}"


def _monotone_rows(along: np.ndarray, *arrays):
    """Roll each row so that ``along`` increases from about -0.5 to 0.5, and close the loop with
    one extra column (the first, shifted by +1)."""
    n_v, n_u = along.shape
    start = np.argmin(along, axis=1)
    idx = (start[:, None] + np.arange(n_u)[None, :]) % n_u
    rows = np.arange(n_v)[:, None]
    a = along[rows, idx]
    a = np.concatenate([a, a[:, :1] + 1.0], axis=1)
    out = [a]
    for x in arrays:
        y = x[rows, idx]
        out.append(np.concatenate([y, y[:, :1]], axis=1))
    return out


def _unrolled_image(along: np.ndarray, heights: np.ndarray, values: np.ndarray,
                    n_x: int = 900, n_y: int = 450):
    """Values on a regular (along, height) grid: each row interpolated in ``along`` (rows rolled
    to run from -0.5 to 0.5, closed across the trailing edge), then each column in height.

    Drawing the quadrilaterals of the sample grid with Gouraud shading costs about 1 s for 1e5
    samples; the resampled image draws in milliseconds and is as smooth."""
    x, c = _monotone_rows(along, values)
    gx = np.linspace(-0.5, 0.5, n_x)
    rows = np.empty((len(heights), n_x))
    for j in range(len(heights)):
        xs = np.r_[x[j, -2] - 1.0, x[j]]  # one more sample before -0.5 (the last, shifted)
        cs = np.r_[c[j, -2], c[j]]
        rows[j] = np.interp(gx, xs, cs)
    gy = np.linspace(float(heights[0]), float(heights[-1]), n_y)
    k = np.clip(np.searchsorted(heights, gy, side="right") - 1, 0, len(heights) - 2)
    w = (gy - heights[k]) / (heights[k + 1] - heights[k])
    image = rows[k] * (1 - w)[:, None] + rows[k + 1] * w[:, None]
    dx = 0.5 / (n_x - 1)
    dy = 0.5 * (gy[-1] - gy[0]) / (n_y - 1)
    return image, (-0.5 - dx, 0.5 + dx, gy[0] - dy, gy[-1] + dy)


def _section_axis_labels(ax, outputs, heights_range):
    """Section ids on a right-hand axis at their heights, the repaired ones in red."""
    right = ax.twinx()
    right.set_ylim(ax.get_ylim())
    lo, hi = heights_range
    keep = [(h, sid, st) for h, sid, st in zip(outputs.heights, outputs.section_ids, outputs.status,
                                               strict=True) if lo - 1e-9 <= h <= hi + 1e-9]
    right.set_yticks([h for h, _, _ in keep])
    right.set_yticklabels([str(sid) for _, sid, _ in keep], fontsize=7)
    for label, (_, _, st) in zip(right.get_yticklabels(), keep, strict=True):
        if st == "repaired":
            label.set_color(_GAP)
            label.set_fontweight("bold")
    right.set_ylabel("section (repaired in red)", fontsize=8)
    return right


def error_map_figure(dev, region, outputs) -> Figure:
    """The unrolled error map (``error_map.png``).

    Parameters
    ----------
    dev : bladerepair.compare.DeviationMap
    region : RepairedRegion
    outputs : RepairOutputs
    """
    # Fixed margins (a constrained layout doubles the drawing time).
    fig = Figure(figsize=(10.5, 5.6))
    fig.subplots_adjust(left=0.07, right=0.80, bottom=0.14, top=0.92)
    ax = fig.add_subplot()
    signed = _um(dev.signed)
    image, extent = _unrolled_image(dev.along, dev.heights, signed)
    vmax = float(np.max(np.abs(signed))) or 1.0
    mesh = ax.imshow(image, origin="lower", extent=extent, aspect="auto", cmap=CMAP, vmin=-vmax,
                     vmax=vmax, interpolation="bilinear")
    bar = fig.colorbar(mesh, cax=fig.add_axes((0.88, 0.14, 0.022, 0.78)))
    bar.set_label("normal deviation, repaired - design (µm)\n+ outside the design's material")
    # The repaired region: contour of its indicator on a fine unrolled grid (padded so that it closes).
    h0, h1 = float(dev.heights[0]), float(dev.heights[-1])
    if not region.empty:
        gs = np.linspace(-0.5, 0.5, 1201)
        gh = np.linspace(h0, h1, 601)
        mask = region.contains(gs[None, :], gh[:, None]).astype(float)
        mask = np.pad(mask, 1)
        gs = np.r_[gs[0] - 1e-3, gs, gs[-1] + 1e-3]
        gh = np.r_[gh[0] - 1e-3 * (h1 - h0), gh, gh[-1] + 1e-3 * (h1 - h0)]
        ax.contour(gs, gh, mask, levels=[0.5], colors="k", linewidths=1.3)
    # Measured points (one artist for all).
    rows = [(s, np.full(len(s), outputs.heights[k])) for k, s in region.measured_along.items()
            if h0 - 1e-9 <= outputs.heights[k] <= h1 + 1e-9 and len(s)]
    if rows:
        ax.plot(np.concatenate([s for s, _ in rows]), np.concatenate([h for _, h in rows]), ".",
                color="k", markersize=2.2, zorder=3)
    ax.axvline(0.0, color="k", linewidth=0.6, linestyle=":")
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(h0, h1)
    side_a, side_b = outputs.side_names
    ax.set_xlabel(f"position along the section from the leading edge (fraction of the perimeter):"
                  f"  <- {side_b.replace('_', ' ')} side | {side_a.replace('_', ' ')} side ->")
    ax.set_ylabel("height (mm)")
    ax.set_xticks([-0.5, -0.25, 0.0, 0.25, 0.5], ["TE\n-0.5", "-0.25", "LE\n0", "0.25", "TE\n0.5"])
    _section_axis_labels(ax, outputs, (h0, h1))
    rep = np.abs(dev.signed[dev.repaired])
    if rep.size:
        w = dev.weights[dev.repaired]
        rms = float(np.sqrt((w * rep**2).sum() / w.sum()))
        head = f"repaired region (outlined): max {_fmt_um(rep.max())} µm, RMS {_fmt_um(rms)} µm"
    else:
        head = "no repaired region"
    ax.set_title(f"Normal deviation from the design. {head[0].upper() + head[1:]}; whole surface max "
                 f"{_fmt_um(np.abs(dev.signed).max())} µm", fontsize=10, pad=8, y=_TITLE_Y)
    handles = [Line2D([], [], color="k", linewidth=1.3, label="repaired region"),
               Line2D([], [], color="k", marker=".", linestyle="", markersize=4,
                      label="measured points")]
    ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.8)
    return fig


# --- section overlays ----------------------------------------------------------------------------


def _worst_sections(dev, region, outputs, n_max: int = 4) -> list[int]:
    """Indices of the 2-4 repaired sections with the largest error in their gap (or overall)."""
    scores = []
    for k in range(outputs.n_sections):
        r = int(dev.section_rows[k])
        if r < 0:
            continue
        mask = dev.repaired[r] if k in region.gaps else np.zeros(dev.shape[1], bool)
        score = np.abs(dev.signed[r][mask]).max() if mask.any() else np.abs(dev.signed[r]).max()
        scores.append((k in region.gaps, float(score), k))
    repaired = sorted([s for s in scores if s[0]], key=lambda s: -s[1])
    if repaired:
        return [k for _, _, k in repaired[:n_max]]
    return [k for _, _, k in sorted(scores, key=lambda s: -s[1])[:2]]


def _gap_spans(start: float, length: float) -> list[tuple[float, float]]:
    """The gap [start, start + length] along the section as one or two spans in [-0.5, 0.5]."""
    end = start + length
    if end <= 0.5:
        return [(start, end)]
    return [(start, 0.5), (-0.5, end - 1.0)]


def _inset_corner(ax, pts2: np.ndarray) -> list[float]:
    """Axes-fraction rectangle of the emptiest corner of the axes for an inset."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    fx = (pts2[:, 0] - x0) / (x1 - x0)
    fy = (pts2[:, 1] - y0) / (y1 - y0)
    corners = {(0.02, 0.53): (fx < 0.45) & (fy > 0.5), (0.53, 0.53): (fx > 0.55) & (fy > 0.5),
               (0.02, 0.02): (fx < 0.45) & (fy < 0.5), (0.53, 0.02): (fx > 0.55) & (fy < 0.5)}
    (cx, cy), _ = min(corners.items(), key=lambda kv: int(kv[1].sum()))
    return [cx, cy, 0.45, 0.45]


def _plane(outputs, points3: np.ndarray) -> np.ndarray:
    return outputs.frame.to_plane(points3.reshape(-1, 3))[0]


def _draw_section(ax, outputs, k, repaired2, gap_mask, design2=None, measured2=None,
                  reference2=None, reference_id=None):
    closed = lambda a: np.vstack([a, a[:1]])  # noqa: E731
    if reference2 is not None:
        ax.plot(*closed(reference2).T, color=_REFERENCE, linewidth=0.8, linestyle="--",
                label=f"reference: section {reference_id} (its curve, unregistered)")
    if design2 is not None:
        ax.plot(*closed(design2).T, color=_DESIGN, linewidth=1.0, label="design")
    ax.plot(*closed(repaired2).T, color=_REPAIRED, linewidth=1.0, label="repaired")
    if gap_mask is not None and gap_mask.any():
        g = np.where(gap_mask, 0, np.nan)[:, None] + repaired2
        ax.plot(*g.T, color=_GAP, linewidth=2.2, alpha=0.8, label="repaired stretch (gap)")
    if measured2 is not None and len(measured2):
        ax.plot(*measured2.T, ".", color="k", markersize=3, label="measured points")
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=7)


def sections_overlay_figure(dev, region, outputs, *, n_max: int = 4) -> Figure:
    """The worst repaired sections in their planes, enlarged where the error is largest.

    For each section (2-4 of them): left, the design (the feet of the repaired samples on the
    design), the repaired curve (its repaired stretch in red), the measured points, the reference
    section it was deformed from (grey, dashed, at its own height), and an inset enlarged around
    the largest deviation (a window scaled so that the deviation is visible); right, the deviation
    along the section, the gap shaded.
    """
    ks = _worst_sections(dev, region, outputs, n_max)
    n = max(1, len(ks))
    fig = Figure(figsize=(11.5, 3.5 * n))
    fig.subplots_adjust(left=0.05, right=0.985, bottom=0.5 / (3.5 * n) + 0.02,
                        top=1 - 0.35 / (3.5 * n), hspace=0.32, wspace=0.12)
    axes = fig.subplots(n, 2, squeeze=False, width_ratios=[1.35, 1.0])
    for row, k in enumerate(ks):
        r = int(dev.section_rows[k])
        sid = int(outputs.section_ids[k])
        rep2 = _plane(outputs, dev.points[r])
        des2 = _plane(outputs, dev.foot[r])
        meas2 = _plane(outputs, outputs.measured[k]) if len(outputs.measured[k]) else None
        gap_mask = dev.repaired[r] if k in region.gaps else None
        ref_id = outputs.summary_row(sid).get("reference")
        ref2 = None
        if ref_id is not None and int(ref_id) in outputs.section_ids.tolist():
            ref2 = _plane(outputs, outputs.curves[outputs.index_of(int(ref_id))])
        ax = axes[row, 0]
        _draw_section(ax, outputs, k, rep2, gap_mask, des2, meas2, ref2, ref_id)
        err = np.abs(dev.signed[r])
        focus = np.where(gap_mask, err, -1.0) if gap_mask is not None and gap_mask.any() else err
        i = int(np.argmax(focus))
        e = float(err[i])
        ax.set_title(f"section {sid} (h = {outputs.heights[k]:.2f} mm, {outputs.status[k]}): "
                     f"max {e * 1000:.1f} µm here", fontsize=9, y=_TITLE_Y)
        # Inset: a window of half-width 8x the deviation (at least 0.08 mm) round the worst point.
        ax.autoscale_view()
        half = max(0.08, 8.0 * e)
        c = 0.5 * (rep2[i] + des2[i])
        axins = ax.inset_axes(_inset_corner(ax, np.vstack([rep2, des2])))
        _draw_section(axins, outputs, k, rep2, gap_mask, des2, meas2, None, None)
        axins.plot(*np.c_[rep2[i], des2[i]], color="#ff7f0e", linewidth=1.5)
        axins.set_xlim(c[0] - half, c[0] + half)
        axins.set_ylim(c[1] - half, c[1] + half)
        axins.set_aspect("equal", adjustable="box")
        axins.set_xticks([])
        axins.set_yticks([])
        axins.text(0.03, 0.97, f"enlarged x{(ax.get_xlim()[1] - ax.get_xlim()[0]) / (2 * half):.0f}"
                   f"\n{2 * half:.2f} mm wide\ndeviation {dev.signed[r][i] * 1000:+.1f} µm",
                   transform=axins.transAxes, va="top", fontsize=6,
                   bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0})
        ax.indicate_inset_zoom(axins, edgecolor="k")
        # Deviation along the section.
        bx = axes[row, 1]
        s = dev.along[r]
        order = np.argsort(s)
        bx.plot(s[order], _um(dev.signed[r])[order], color=_REPAIRED, linewidth=1.0)
        bx.axhline(0.0, color="k", linewidth=0.5)
        if k in region.gaps:
            for a, b in _gap_spans(*region.gaps[k]):
                bx.axvspan(a, b, color=_GAP, alpha=0.12, linewidth=0)
        ms = region.measured_along.get(k)
        if ms is not None and len(ms):
            y0 = bx.get_ylim()[0]
            bx.plot(ms, np.full(len(ms), y0), "|", color="k", markersize=6)
        bx.set_xlim(-0.5, 0.5)
        bx.axvline(0.0, color="k", linewidth=0.5, linestyle=":")
        if row == 0:
            handles, labels = ax.get_legend_handles_labels()
            bx.legend(handles, labels, fontsize=6, loc="upper left", framealpha=0.85)
        bx.set_ylabel("deviation (µm)", fontsize=8)
        bx.tick_params(labelsize=7)
        if row == len(ks) - 1:
            bx.set_xlabel("position along the section from the LE (fraction of perimeter)",
                          fontsize=8)
    return fig


def repaired_sections_figure(outputs, region=None, *, n_max: int = 4) -> Figure | None:
    """The repaired sections in their planes (no design): curve, gap, measured points, reference.

    Uses ``sections.csv`` and ``points.csv`` only. The gap is the longest stretch between
    consecutive measured points along the section's polyline. Returns None when no section is
    repaired.
    """
    from bladerepair.report.outputs import Unrolling, _largest_gap

    rep = [int(k) for k in outputs.repaired_indices][:n_max]
    if not rep:
        return None
    unrolling = Unrolling.of(outputs)
    n = len(rep)
    fig = Figure(figsize=(min(4.2 * n, 13.0), 4.0))
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.92, wspace=0.15)
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, k in zip(axes, rep, strict=True):
        sid = int(outputs.section_ids[k])
        curve = outputs.curves[k]
        along, _ = unrolling.rows(curve[None], np.array([outputs.heights[k]]))
        along = along[0]
        meas = outputs.measured[k]
        gap_mask = None
        if len(meas):
            s = unrolling.along_points(curve, along, meas)
            start, length = _largest_gap(s)
            gap_mask = np.mod(along - start, 1.0) <= length
        ref_id = outputs.summary_row(sid).get("reference")
        ref2 = None
        if ref_id is not None and int(ref_id) in outputs.section_ids.tolist():
            ref2 = _plane(outputs, outputs.curves[outputs.index_of(int(ref_id))])
        _draw_section(ax, outputs, k, _plane(outputs, curve), gap_mask, None,
                      _plane(outputs, meas) if len(meas) else None, ref2, ref_id)
        unc = outputs.summary_row(sid).get("uncertainty")
        extra = "" if unc is None else f", uncertainty {unc * 1000:.1f} µm"
        ax.set_title(f"section {sid} (h = {outputs.heights[k]:.2f} mm{extra})", fontsize=9,
                     y=_TITLE_Y)
    axes[0].legend(fontsize=6, loc="lower center", framealpha=0.85)
    return fig
