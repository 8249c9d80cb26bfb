"""``compare`` with a sparse design CSV (tens of points a section, rows in any order).

The design is the exact synthetic compressor at 7 heights, 40 points a section at equal arc length;
the "repaired" surface is the loft of the same blade's dense exact sections (no bump). A sparse
section's curve misses the exact one by up to 0.62 mm round the thin edges (the interpolation
floor, measured: exact section to the quintic through its 40 points); a correct loft of the sparse
design is that far from the blade at the sections and about as far between them. The loft used
to start some sections at the leading edge and others at the trailing edge and turn half a turn
in between (12.5 mm off half way), and to take shuffled rows as ordered (17 mm off, or "the
curve runs clockwise").
"""

from __future__ import annotations

import numpy as np
import pytest

from bladerepair.compare import _runs_round, compare_dir, loft_design_sections
from bladerepair.io.measurement import write_design_sections
from bladerepair.section import Frame, _untangled
from bladerepair.synth import preset
from test_compare import make_repair_folder  # noqa: I001

N_SECTIONS = 7
N_POINTS = 40
FLOOR = 0.621  # mm: exact sections to their 40-point curves (measured 0.6209)


def sparse_design(n: int, *, shuffle: bool, seed: int = 0, name: str = "compressor"):
    """(ids, points, heights, blade): n exact points a section, each section from its own start;
    rows shuffled within and across sections when ``shuffle``."""
    blade = preset(name)
    heights = blade.heights(N_SECTIONS)
    rng = np.random.default_rng(seed)
    ids, pts = [], []
    for sid, sec in enumerate(blade.sections(heights), start=1):
        s = np.mod((np.arange(n) + rng.uniform()) / n, 1.0)
        ids.append(np.full(n, sid))
        pts.append(sec.point(s))
    ids, pts = np.concatenate(ids), np.concatenate(pts)
    if shuffle:
        order = np.random.default_rng(seed + 1).permutation(len(ids))
        ids, pts = ids[order], pts[order]
    return ids, pts, heights, blade


def exact_deviation(surface, blade, heights) -> float:
    """Largest distance of the exact blade's sections at ``heights`` from the surface (mm)."""
    worst = 0.0
    for h in heights:
        sec = blade.section(h)
        worst = max(worst, float(np.abs(surface.project(sec.point(sec.sample(800)))
                                        .signed_distance).max()))
    return worst


@pytest.mark.parametrize("shuffle", [False, True], ids=["ordered", "shuffled"])
def test_sparse_design_loft_follows_the_blade_between_sections(shuffle):
    ids, pts, heights, blade = sparse_design(N_POINTS, shuffle=shuffle)
    design = loft_design_sections(ids, pts, Frame.from_axis((0.0, 0.0, 1.0)))
    assert design.fit < 1e-4  # the loft goes through its own points
    at = exact_deviation(design.surface, blade, heights)
    between = exact_deviation(design.surface, blade, 0.5 * (heights[1:] + heights[:-1]))
    # at the sections: the sparse curves' own error, nothing more (5 % for the loft's n_u)
    assert at <= 1.05 * FLOOR
    # between them: the same order (measured 0.60-0.66 mm; the twisted loft was 12.5 mm off)
    assert between <= 1.2 * FLOOR


def test_sparse_design_compares_and_row_order_does_not_matter(tmp_path):
    out, _, surface, _ = make_repair_folder(tmp_path, amplitude=0.0, write_step=False)
    docs = []
    for shuffle in (False, True):
        ids, pts, _, _ = sparse_design(N_POINTS, shuffle=shuffle)
        path = tmp_path / f"design_{int(shuffle)}.csv"
        write_design_sections(path, ids, pts)
        result = compare_dir(out, path, surface=surface, n_u=120, n_rows=40, figures=False,
                             report=False)
        docs.append(result.document)
    for doc in docs:
        # the repaired surface is the exact blade: the map shows the sparse design's own error
        assert doc["all"]["max"] <= 1.2 * FLOOR
        assert doc["all"]["rms"] <= 0.1 * FLOOR
    # the same points in another row order: the same design, the same numbers
    for key in ("max", "mean", "rms"):
        assert docs[1]["all"][key] == pytest.approx(docs[0]["all"][key], rel=1e-6, abs=1e-9)


def test_dense_shuffled_design_is_as_good_as_ordered():
    frame = Frame.from_axis((0.0, 0.0, 1.0))
    ids, pts, heights, blade = sparse_design(2000, shuffle=True, name="turbine")
    design = loft_design_sections(ids, pts, frame)
    # ordered: 0.2 um at the sections, 0.8 um half way (measured); shuffled was 26 mm off, and
    # 0.15 mm with order_points' swapped neighbours left in
    mids = 0.5 * (heights[1:] + heights[:-1])
    assert exact_deviation(design.surface, blade, heights) < 1e-3
    assert exact_deviation(design.surface, blade, mids) < 2e-3


def test_runs_round_and_untangled():
    t = np.linspace(0.0, 2 * np.pi, 60, endpoint=False)
    ring = np.c_[3 * np.cos(t), np.sin(t)]
    assert _runs_round(ring) and _runs_round(ring[::-1])
    assert not _runs_round(ring[np.random.default_rng(3).permutation(60)])
    swapped = np.arange(60)
    swapped[[10, 11]] = swapped[[11, 10]]
    swapped[[58, 59]] = swapped[[59, 58]]  # at the seam too
    fixed = swapped[_untangled(ring[swapped])]
    steps = np.mod(np.diff(np.r_[fixed, fixed[0]]), 60)
    assert np.all(steps == 1)
    assert np.array_equal(_untangled(ring), np.arange(60))
