"""``report.html`` and the figures: self-contained, complete, and it renders in a browser.

The repair folders come from ``test_compare.make_repair_folder`` (the synthetic blade with a
planted bump on three repaired sections); the compared one is shared with test_compare.py.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from bladerepair.errors import InputError
from bladerepair.report import write_report
from test_compare import REPAIRED, compared_case, make_repair_folder  # noqa: I001

CHROMIUM = shutil.which("chromium")
MAX_BYTES = 2_000_000  # the page must stay small enough to mail


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    return compared_case(tmp_path_factory)


@pytest.fixture(scope="module")
def repaired_only(tmp_path_factory):
    """A repair folder before compare, its report written with the surface in memory."""
    tmp = tmp_path_factory.mktemp("report")
    out, design, surface, heights = make_repair_folder(tmp, write_step=False)
    path = write_report(out, surface=surface)
    return out, path, surface


def _assert_self_contained(text: str) -> None:
    assert not re.search(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", text, re.I), \
        "external reference in the page"
    assert "http" not in text.lower()
    assert "<link" not in text.lower()
    assert not re.search(r"<script[^>]*\ssrc=", text, re.I)
    assert not re.search(r"<img[^>]*\ssrc=\"(?!data:image/png;base64,)", text, re.I)


def _viewer_data(text: str) -> dict:
    m = re.search(r'<script type="application/json" id="surface-data">(.*?)</script>', text, re.S)
    assert m, "no 3D view data"
    return json.loads(m.group(1))


def test_report_before_compare(repaired_only):
    out, path, _ = repaired_only
    assert path == out / "report.html"
    text = path.read_text(encoding="utf-8")
    _assert_self_contained(text)
    assert len(text.encode()) < MAX_BYTES
    assert '<table id="sections">' in text
    rows = re.findall(r"<tr[^>]*><td class=\"l\">(\d+)</td>", text)
    assert [int(r) for r in rows] == list(range(1, 8))
    assert text.count('<tr class="repaired">') == len(REPAIRED)
    assert '<td class="bad">too few</td>' in text  # section 5's density verdict flagged
    assert "test message" in text  # summary.json's messages
    assert "Repaired sections" in text and "data:image/png;base64," in text
    assert "Error against the design" not in text
    view = _viewer_data(text)
    assert len(view["xyz"]) == 3 * view["nu"] * view["nv"]
    assert [f["name"] for f in view["fields"]][-1] == "repaired region"
    assert "register+deform" in text  # the timings table


def test_report_flags_a_large_residual(repaired_only, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(repaired_only[0], out)
    surface = repaired_only[2]
    summary = json.loads((out / "summary.json").read_text())
    summary["sections"][2]["max_residual"] = 3e-3
    (out / "summary.json").write_text(json.dumps(summary))
    text = write_report(out, surface=surface).read_text(encoding="utf-8")
    assert re.search(r'<td class="bad">3\.00e-03 &#9888;</td>', text)


def test_report_after_compare(compared):
    text = (compared["out"] / "report.html").read_text(encoding="utf-8")
    _assert_self_contained(text)
    assert len(text.encode()) < MAX_BYTES
    assert "Error against the design" in text
    assert text.count("data:image/png;base64,") == 2  # error map and overlays
    assert "error max<br>(µm)" in text  # per-section error columns
    view = _viewer_data(text)
    assert view["fields"][0]["name"].startswith("normal deviation")
    values = np.array([np.nan if v is None else v for v in view["fields"][0]["values"]])
    assert np.nanmax(np.abs(values)) == pytest.approx(21.5, abs=1.0)  # µm, the bump
    doc = compared["result"].document
    assert f"{doc['repaired']['max'] * 1000:.2f}" in text


def test_figures_are_pngs_of_the_right_size(compared):
    from matplotlib.image import imread

    for name, min_w in (("error_map.png", 1000), ("sections_overlay.png", 1000)):
        img = imread(compared["out"] / name)
        assert img.shape[1] >= min_w and img.shape[0] > 500
        assert np.ptp(img[..., :3]) > 0.5  # not blank


def test_position_along_the_section_is_the_exhaustive_nearest_segment(compared):
    """Unrolling.along_points (nearest segments by a KD-tree, with a certificate) against the
    exhaustive search over every segment, for points on, near and far from the polyline."""
    from bladerepair.report.outputs import Unrolling, read_outputs, surface_v_at_heights

    outputs = read_outputs(compared["out"], surface=compared["surface"])
    unrolling = Unrolling.of(outputs)
    v = surface_v_at_heights(outputs.surface, outputs.frame, outputs.heights)
    rng = np.random.default_rng(4)
    for i in (0, 3, 6):
        poly, along, _ = unrolling.section_polyline(outputs.surface, v[i], outputs.heights[i])
        on = poly[rng.integers(0, len(poly), 40)]
        near = poly[rng.integers(0, len(poly), 40)] + rng.normal(scale=0.3, size=(40, 3))
        far = rng.uniform(-60, 60, (40, 3))
        q = np.concatenate([on, near, far, poly[:5]])  # vertices: ties between two segments
        a2, _ = outputs.frame.to_plane(poly)
        q2, _ = outputs.frame.to_plane(q)
        seg = np.roll(a2, -1, axis=0) - a2
        rel = q2[:, None, :] - a2[None]
        t = np.clip(np.einsum("mnd,nd->mn", rel, seg) / (seg**2).sum(axis=1), 0.0, 1.0)
        dist = ((q2[:, None, :] - (a2[None] + t[..., None] * seg[None])) ** 2).sum(axis=2)
        k = np.argmin(dist, axis=1)
        step = np.mod(np.roll(along, -1) - along + 0.5, 1.0) - 0.5
        expected = np.mod(along[k] + t[np.arange(len(k)), k] * step[k] + 0.5, 1.0) - 0.5
        assert np.array_equal(unrolling.along_points(poly, along, q), expected)


def test_png_bytes_are_matplotlibs_pixels(compared):
    import io

    from matplotlib.figure import Figure
    from PIL import Image

    from bladerepair.report.figures import png_bytes

    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.plot(np.linspace(0, 1, 50), np.sin(np.linspace(0, 6, 50)), label="sin")
    ax.set_title("a title")
    ax.legend()
    ours = Image.open(io.BytesIO(png_bytes(fig, dpi=90)))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    theirs = Image.open(io.BytesIO(buf.getvalue()))
    assert ours.size == theirs.size and ours.mode == "RGB"  # opaque: no alpha channel
    assert np.array_equal(np.asarray(ours), np.asarray(theirs.convert("RGB")))
    assert "Matplotlib" in ours.info.get("Software", "")
    assert fig.dpi == 100  # restored


def test_stale_comparison_is_left_out(compared, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(compared["out"], out)
    later = (out / "error.json").stat().st_mtime + 10
    os.utime(out / "sections.csv", (later, later))  # the repair ran again after compare
    text = write_report(out, surface=compared["surface"]).read_text(encoding="utf-8")
    assert "Error against the design" not in text
    assert "older than sections.csv" in text


def test_report_needs_summary(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "sections.csv").write_text("section,status,x,y,z\n")
    with pytest.raises(InputError, match="run bladerepair repair first|no sections"):
        write_report(out)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package "
                    "'chromium'; `make check-report` installs it): the page was not rendered")
def test_report_renders_offline_in_headless_chromium(compared, tmp_path):
    from matplotlib.image import imread

    shot = tmp_path / "shot.png"
    page = compared["out"] / "report.html"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
           "--window-size=1200,2000", page.resolve().as_uri()]
    subprocess.run(cmd, check=False, capture_output=True, timeout=120)
    assert shot.is_file(), "chromium wrote no screenshot"
    img = imread(shot)[..., :3]
    assert img.shape[:2] == (2000, 1200)
    colours = np.unique((img.reshape(-1, 3) * 255).round().astype(np.uint8), axis=0)
    assert len(colours) > 50, "the screenshot is (nearly) one colour: the page did not render"
    # The error map's reds (the bump) are on the page.
    red = (img[..., 0] > 0.55) & (img[..., 1] < 0.25) & (img[..., 2] < 0.3)
    assert red.sum() > 500
