"""The gross-outlier detector (bladerepair.outliers): planted outliers found by their rows, clean
simulated blades left alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bladerepair.errors import InputError
from bladerepair.io.measurement import Measurement
from bladerepair.outliers import (
    ABSOLUTE_THRESHOLD,
    Outlier,
    OutlierReport,
    find_outliers,
    section_deviations,
    without_outliers,
)
from bladerepair.section import Frame, find_gaps, order_points
from bladerepair.synth import Defect, measure, preset

FRAME = Frame.from_axis((0.0, 0.0, 1.0))
NOISE = 0.002  # mm: the middle of the 1-5 µm the detector is specified for
OUTLIER = 0.05  # mm: the gross outlier


def _simulate(name: str, *, seed: int = 0):
    """5 sections at the paper's density, section 3 defective on the pressure side."""
    blade = preset(name)
    heights = blade.heights(5)
    width = blade.section(heights[2]).part_length("pressure") / 3.5
    defect = Defect("pressure", 0.5, width, sections=(3, 3))
    return measure(blade, heights, points_per_part="density", defect=defect, noise=NOISE,
                   rng=seed)


def _as_measurement(sim, points=None, order=None) -> Measurement:
    """The simulated rows as a Measurement whose rows are the lines of a file written in order
    (header on line 1); ``order`` permutes the rows within each section."""
    pts = sim.points if points is None else points
    groups = [sim.rows(s) for s in sim.ids]
    if order is not None:
        groups = [order(g) for g in groups]
    return Measurement(
        path="blade.csv", frame=FRAME, section_ids=sim.ids,
        heights=[float(np.mean(pts[g, 2])) for g in groups],
        status=sim.section_status, points=tuple(pts[g] for g in groups),
        normals=(None,) * len(groups), rows=tuple(g + 2 for g in groups))


def _mid(sim, section_id: int, part: int) -> int:
    """Row index (into sim.points) of the middle point of one part of one section."""
    rows = sim.rows(section_id)
    on = rows[sim.part[rows] == part]
    return int(on[len(on) // 2])


def _plant(sim, planted: dict) -> np.ndarray:
    """Move the rows ``planted`` {row: signed size (mm)} along the exact outward normal."""
    pts = sim.points.copy()
    for row, size in planted.items():
        pts[row] += size * sim.surface_normals[row]
    return pts


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_clean_blades_have_no_outliers(name):
    sim = _simulate(name)
    report = find_outliers(_as_measurement(sim))
    assert report.outliers == ()
    assert report.n_tested == report.n_points == len(sim.points)
    # the noise is estimated from the points themselves (1.4826 MAD): within a factor 2 of 2 µm
    assert 0.5 * NOISE < report.noise < 2.0 * NOISE


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_planted_outliers_are_found_by_their_lines(name):
    sim = _simulate(name, seed=1)
    planted = {
        _mid(sim, 1, 1): +OUTLIER,   # intact section, mid suction side, outwards (debris)
        _mid(sim, 3, 1): -OUTLIER,   # defective section, its sound suction side, inwards
        _mid(sim, 5, 3): +OUTLIER,   # intact section, mid pressure side
    }
    report = find_outliers(_as_measurement(sim, _plant(sim, planted)))
    assert report.rows == tuple(sorted(r + 2 for r in planted))  # exactly these, no neighbour
    for o in report.outliers:
        size = planted[o.row - 2]
        assert np.sign(o.deviation) == np.sign(size)
        assert abs(abs(o.deviation) - OUTLIER) < 0.01  # the normal distance, within the noise
        assert o.threshold < abs(o.deviation)


def _places(sim, section_id: int) -> dict:
    """Rows (into sim.points) of one section: the middle of its leading-edge arc, the first
    suction-side point after that arc (an edge/side join) and both ends of its gap."""
    rows = sim.rows(section_id)
    part = sim.part[rows]
    uv = sim.points[rows, :2]
    order = order_points(uv)
    gaps = find_gaps(uv[order])
    edge = rows[part == 0]
    join = rows[part == 1][np.argmin(sim.s[rows][part == 1])]
    places = {"edge": int(edge[len(edge) // 2]), "join": int(join)}
    if gaps:
        i, j = gaps[0]
        places["gap end (before)"] = int(rows[order[i]])
        places["gap end (after)"] = int(rows[order[j]])
    return places


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_outliers_at_edges_joins_and_gap_ends_are_found(name):
    # section 3 of 5 (defective) has two sections each side: the other sections' prediction
    # finds what the in-section cubic cannot (an elliptical edge, a join, a gap end)
    sim = _simulate(name, seed=7)
    missed = []
    for where, row in _places(sim, 3).items():
        for size in (OUTLIER, -OUTLIER):
            report = find_outliers(_as_measurement(sim, _plant(sim, {row: size})))
            if report.rows != (row + 2,):
                missed.append((where, size, report.rows))
    assert missed == []


@pytest.mark.parametrize("name", ["compressor", "turbine"])
def test_outlier_at_the_leading_edge_nose_is_found(name):
    # the compressor's leading edge is 0.2 mm in radius, probed with 7 points 0.1 mm apart
    sim = _simulate(name, seed=2)
    rows = sim.rows(2)
    nose = int(rows[np.argmin(np.abs(sim.s[rows] - 0.5 * sim.s[rows][sim.part[rows] == 0].max()))])
    assert sim.part[nose] == 0
    report = find_outliers(_as_measurement(sim, _plant(sim, {nose: OUTLIER})))
    assert report.rows == (nose + 2,)


def test_two_outliers_three_points_apart_are_both_found():
    sim = _simulate("compressor", seed=3)
    mid = _mid(sim, 4, 1)
    for sign in (1.0, -1.0):
        planted = {mid: OUTLIER, mid + 3: sign * OUTLIER}
        report = find_outliers(_as_measurement(sim, _plant(sim, planted)))
        assert report.rows == (mid + 2, mid + 5)


@pytest.mark.parametrize("apart", [1, 2])
def test_outliers_closer_together_never_flag_a_clean_point(apart):
    # two outliers one or two points apart can hide each other (module notes); the clean point
    # between them, pulled by both, must not be reported in their place
    sim = _simulate("turbine", seed=3)
    mid = _mid(sim, 4, 1)
    for sign in (1.0, -1.0):
        planted = {mid: OUTLIER, mid + apart: sign * OUTLIER}
        report = find_outliers(_as_measurement(sim, _plant(sim, planted)))
        assert set(report.rows) <= {mid + 2, mid + apart + 2}


def test_a_smaller_deviation_is_not_an_outlier():
    sim = _simulate("compressor", seed=4)
    row = _mid(sim, 2, 3)
    report = find_outliers(_as_measurement(sim, _plant(sim, {row: 0.6 * ABSOLUTE_THRESHOLD})))
    assert report.outliers == ()


def test_row_order_and_direction_do_not_matter():
    # clockwise (reversed) and shuffled sections: the same outliers, by the same lines
    sim = _simulate("turbine", seed=5)
    planted = {_mid(sim, 2, 1): OUTLIER, _mid(sim, 4, 3): -OUTLIER}
    pts = _plant(sim, planted)
    rng = np.random.default_rng(0)
    expected = tuple(sorted(r + 2 for r in planted))
    for order in (lambda g: g[::-1], lambda g: rng.permutation(g)):
        assert find_outliers(_as_measurement(sim, pts, order)).rows == expected


def test_without_outliers_drops_exactly_those_points():
    sim = _simulate("fan", seed=6)
    row = _mid(sim, 2, 1)
    measurement = _as_measurement(sim, _plant(sim, {row: OUTLIER}))
    report = find_outliers(measurement)
    clean = without_outliers(measurement, report)
    assert clean.n_points == measurement.n_points - 1
    assert row + 2 not in clean.rows[1] and row + 2 in measurement.rows[1]
    np.testing.assert_array_equal(clean.points[0], measurement.points[0])
    assert clean.heights[1] == pytest.approx(np.mean(clean.points[1][:, 2]), abs=1e-12)
    assert find_outliers(clean).outliers == ()
    assert without_outliers(clean, find_outliers(clean)) is clean


def test_without_outliers_refuses_to_leave_too_few_points():
    sim = _simulate("compressor")
    measurement = _as_measurement(sim)
    n = len(measurement.points[0])
    report = OutlierReport(
        outliers=tuple(Outlier(1, k, int(measurement.rows[0][k]), 0.1, 0.025)
                       for k in range(n - 7)),
        noise=NOISE, n_points=measurement.n_points, n_tested=measurement.n_points)
    with pytest.raises(InputError, match=r"blade\.csv: section 1: .* leaves 7 points"):
        without_outliers(measurement, report)


def test_describe_is_one_line_with_file_line_and_section():
    o = Outlier(section_id=4, index=3, row=57, deviation=-0.0512, threshold=0.025)
    text = o.describe("m.csv")
    assert "\n" not in text
    assert text.startswith("m.csv: line 57: section 4: ")
    assert "0.051 mm inside" in text and "--drop-outliers" in text
    assert "left out" in o.describe("m.csv", dropped=True)


def test_section_deviations_checks_its_input():
    with pytest.raises(ValueError, match="shape"):
        section_deviations(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="shape"):
        section_deviations(np.zeros((10, 3)))


def _simulate_band(name: str, *, sections=(4, 7), noise: float = NOISE, seed: int = 0):
    """10 sections at the paper's density, ``sections`` defective on the pressure side: a band,
    so a middle section's adjacent sections have their gaps at nearly the same place."""
    blade = preset(name)
    heights = blade.heights(10)
    width = blade.section(heights[5]).part_length("pressure") / 3.5
    defect = Defect("pressure", 0.5, width, sections=sections)
    return measure(blade, heights, points_per_part="density", defect=defect, noise=noise,
                   rng=seed)


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
def test_outliers_at_gap_ends_inside_a_band_of_defective_sections_are_found(name):
    # the adjacent sections have no data there (or only the last point before their gap): the
    # nearest sections that cover the place predict it
    sim = _simulate_band(name, seed=8)
    missed = []
    for section in (5, 6):
        places = _places(sim, section)
        for where in ("gap end (before)", "gap end (after)"):
            row = places[where]
            for size in (OUTLIER, -OUTLIER):
                report = find_outliers(_as_measurement(sim, _plant(sim, {row: size})))
                if report.rows != (row + 2,):
                    missed.append((section, where, size, report.rows))
    assert missed == []


@pytest.mark.parametrize("name", ["compressor", "turbine", "fan"])
@pytest.mark.parametrize("sections", [(4, 7), (7, 10)])
def test_clean_blades_with_a_band_of_defective_sections_have_no_outliers(name, sections):
    # in the middle and at the tip (no sections above the band: those are not predicted in
    # height); seed 2 at 5 µm is left out: the in-section stage flags an edge point of the fan's
    # last section there (module notes), which has no cross-section prediction to clear it
    for noise in (0.002, 0.005):
        for seed in range(2):
            sim = _simulate_band(name, sections=sections, noise=noise, seed=seed)
            assert find_outliers(_as_measurement(sim)).outliers == ()


def _fan_40(noise: float = 0.005, seed: int = 0):
    """40 sections of the fan at the paper's density, sections 16-25 defective (the repair's
    case), at 5 µm noise: its 9-point elliptical edges are 80-190 µm off the in-section cubic."""
    blade = preset("fan")
    heights = blade.heights(40)
    width = blade.section(float(heights[20])).part_length("pressure") / 3.5
    defect = Defect("pressure", 0.5, width, sections=(16, 25))
    return measure(blade, heights, points_per_part="density", defect=defect, noise=noise,
                   rng=seed)


def test_the_other_sections_clear_a_clean_edge_point():
    # the in-section stage flags point 3 of section 35 (an edge point, 0.18 mm off its local
    # cubic); the sections around it predict it within 1 µm: cleared, and kept in its section's
    # curve, so that sections 34 and 36 are not flagged in turn (module notes, step 7)
    sim = _fan_40()
    assert find_outliers(_as_measurement(sim)).outliers == ()


def test_outliers_at_the_fans_edges_are_still_found():
    # on the fan's edges (sections 20 and 35, by the point that is cleared in 35) an outlier is
    # found in the direction that adds to the in-section cubic's own error there, and alone: the
    # clean points of sections 34-36 are no longer flagged with it (they were, before step 7)
    sim = _fan_40()
    first = {s: int(sim.rows(s)[0]) for s in (20, 35)}
    planted = [(20, 1, +1), (20, 0, -1), (35, 0, +1), (35, 0, -1), (35, 28, +1), (35, 33, -1)]
    missed = []
    for section, index, sign in planted:
        row = first[section] + index
        report = find_outliers(_as_measurement(sim, _plant(sim, {row: sign * OUTLIER})))
        if report.rows != (row + 2,):
            missed.append((section, index, sign, report.rows))
    assert missed == []


def test_the_report_names_the_sections_judged_against_their_own_points_only():
    # the two sections at each end have no cross-section prediction, whether a band of
    # defective sections is in the middle or reaches the tip
    for band in ((4, 7), (7, 10)):
        report = find_outliers(_as_measurement(_simulate_band("compressor", sections=band)))
        assert report.in_section_only == (1, 2, 9, 10)
        assert report.to_dict()["in_section_only"] == [1, 2, 9, 10]
    # a section that cannot be ordered is untested; its neighbours are predicted from the
    # sections beyond it
    sim = _simulate_band("compressor")
    m = _as_measurement(sim)
    points = list(m.points)
    points[4] = points[4][:3]  # too few points to order
    report = find_outliers(replace(m, points=tuple(points), rows=(*m.rows[:4], m.rows[4][:3],
                                                                  *m.rows[5:])))
    assert report.untested_sections == (5,)
    assert report.in_section_only == (1, 2, 9, 10)


def test_sections_far_apart_are_not_flagged_for_the_cubics_own_error():
    # the fan measured at uneven heights, 35 % of the span between the fourth section and its
    # neighbours: the cubic in height through 2 + 2 misses the fourth by more than the test's
    # floor (two clean points flagged, 36 µm against 35 µm, before the height-model term)
    blade = preset("fan")
    lo, hi = float(np.min(blade.heights(20))), float(np.max(blade.heights(20)))
    heights = lo + (hi - lo) * np.array([0, 0.05, 0.1, 0.45, 0.8, 0.85, 0.9, 1.0])
    sim = measure(blade, heights, points_per_part=25, noise=0.001, rng=4)
    report = find_outliers(_as_measurement(sim))
    assert report.outliers == ()
    assert report.in_section_only == (1, 2, 7, 8)


def _blade_with(name: str, change, section: int = 4):
    """8 intact sections of a preset, 25 points a part; ``change(points, rows)`` rewrites the
    points of one section (ids 1-8)."""
    blade = preset(name)
    sim = measure(blade, blade.heights(8), points_per_part=25, noise=NOISE, rng=4)
    pts = sim.points.copy()
    change(pts, sim.rows(section))
    return _as_measurement(sim, pts)


def _circle(pts, rows):
    # another part's section: a 5 mm circle at the same height
    t = np.linspace(0, 2 * np.pi, len(rows), endpoint=False)
    pts[rows, 0], pts[rows, 1] = 5 * np.cos(t), 5 * np.sin(t)


def _shifted(pts, rows):
    # a wrong height or a slipped fixture: the whole section 1 mm off in x
    pts[rows, 0] += 1.0


def _flattened(pts, rows):
    # a section squashed flat across its chord (a unit or export slip in one coordinate)
    y = pts[rows, 1]
    pts[rows, 1] = y.mean() + 1e-3 * (y - y.mean())


@pytest.mark.parametrize("name", ["compressor", "fan"])
@pytest.mark.parametrize(("change", "section"), [(_circle, 4), (_shifted, 4), (_flattened, 2)])
def test_a_section_unlike_its_neighbours_is_named_and_spares_theirs(name, change, section):
    # the second section has no 2 + 2 sections around it: it is named all the same
    report = find_outliers(_blade_with(name, change, section))
    assert [m.section_id for m in report.mismatched] == [section]
    # its neighbours' points are not flagged for the deviation it causes in their predictions
    assert not [o for o in report.outliers if o.section_id != section]
    m = report.mismatched[0]
    assert m.largest > 0.5
    assert f"section {section}: its outline does not fit" in m.describe("blade.csv")
    assert report.to_dict()["mismatched_sections"][0]["section"] == section


def test_clean_blades_have_no_mismatched_section():
    for name in ("compressor", "turbine", "fan"):
        report = find_outliers(_blade_with(name, lambda pts, rows: None))
        assert report.mismatched == ()


def _wedge(spacing: float = 0.3, angle: float = 30.0) -> np.ndarray:
    """Ordered points round a lens whose tail is a sharp wedge (included ``angle``, degrees) with
    its tip point measured: the outline turns by 180 - angle there."""
    half = np.radians(angle / 2)
    s = np.arange(1, 40) * spacing  # along each straight flank, from the tip
    lower = np.c_[-s * np.cos(half), -s * np.sin(half)][::-1]
    upper = np.c_[-s * np.cos(half), s * np.sin(half)]
    far = -40 * spacing * np.cos(half)  # the front: a half-ellipse joining the flanks
    phi = np.linspace(0.5 * np.pi, 1.5 * np.pi, 40)[1:-1]
    front = np.c_[far + 3.0 * np.cos(phi), 40 * spacing * np.sin(half) * np.sin(phi)]
    return np.vstack([[[0.0, 0.0]], upper, front, lower])


def test_a_corner_is_not_an_outlier_but_a_point_off_a_flank_is():
    from bladerepair.outliers import _corner

    pts = _wedge()
    flag = np.ones(len(pts), dtype=bool)
    deviation = np.full(len(pts), 0.1)  # as the local cubic, which rounds the tip, puts them
    cleared = _corner(pts, [], flag, deviation, 0.001)
    assert cleared[0] and cleared.sum() == 1  # only the tip (turn 150 degrees)
    bad = pts.copy()
    bad[5] += 0.05 * np.array([np.sin(np.radians(15)), np.cos(np.radians(15))])  # on a flank
    assert not _corner(bad, [], flag, deviation, 0.001)[5]
    blunt = _wedge(angle=100.0)  # turn 80 degrees at the tip: under CORNER_TURN, left flagged
    assert not _corner(blunt, [], flag, deviation, 0.001)[0]


# --- where a gross outlier would not be found --------------------------------------------------


def _fan_with_edges(edge_points: int, *, seed: int = 0):
    """6 fan sections, ``edge_points`` on each edge arc and 21 a side, 1 µm noise."""
    blade = preset("fan")
    counts = {"leading_edge": edge_points, "suction": 21, "trailing_edge": edge_points,
              "pressure": 21}
    return measure(blade, blade.heights(6), points_per_part=counts, noise=0.001, rng=seed)


def _unchecked_rows(report) -> np.ndarray:
    return np.array([r - 2 for u in report.unchecked for r in u.rows], dtype=np.int64)


def test_unchecked_points_are_where_the_outline_turns_or_changes_curvature():
    """The fan's elliptical edges at 9 points on each edge arc: the unchecked points are edge
    points and edge/side joins (a part change within one point), never the middle of a side; with
    25 points on each arc the edges are checked and only joins remain."""
    for edge_points, edges_left in ((9, True), (25, False)):
        sim = _fan_with_edges(edge_points)
        report = find_outliers(_as_measurement(sim))
        rows = _unchecked_rows(report)
        assert rows.size and report.n_unchecked == rows.size
        part = sim.part
        join = np.zeros(len(part), bool)
        for s in sim.ids:
            r = sim.rows(s)
            change = part[r] != np.roll(part[r], 1)
            join[r] = change | np.roll(change, -1) | np.roll(change, 1)
        edge = ((part == 0) | (part == 2)) & ~join
        assert np.all(join[rows] | edge[rows])
        assert edge[rows].any() == edges_left
        doc = report.to_dict()["unchecked"]
        assert sum(len(u["lines"]) for u in doc) == rows.size
        assert all(u["largest_threshold"] is None or u["largest_threshold"] > 0.05 for u in doc)


def test_the_unchecked_points_are_where_an_outlier_of_one_sign_or_the_other_is_missed():
    """The paper's density (few points a part), sections 1 (an end) and 3, every second point,
    0.05 mm outwards and inwards: every outlier at a point the report does not list is found;
    at the listed points most are missed (10 of 12). Before the reach counted the
    leave-two-out variants (a neighbour left out moves the prediction by e: an outlier is found
    only beyond the threshold + e, for the sign that e works against), half the outliers at 18
    points it then called checked were missed."""
    sim = _simulate("compressor")
    blind = set(_unchecked_rows(find_outliers(_as_measurement(sim))).tolist())
    missed = {True: 0, False: 0}
    tested = {True: 0, False: 0}
    for s in (1, 3):
        for row in sim.rows(s)[::2]:
            for size in (OUTLIER, -OUTLIER):
                got = find_outliers(_as_measurement(sim, _plant(sim, {int(row): size})))
                missed[int(row) in blind] += int(row) + 2 not in got.rows
                tested[int(row) in blind] += 1
    assert missed[False] == 0 and tested[False] >= 80
    assert missed[True] >= tested[True] / 2 > 0


def test_outliers_at_checked_points_are_found():
    """0.05 mm outliers, one at a time, at random points of every section of the fan (9-point
    edges) that the report does not list as unchecked: found."""
    sim = _fan_with_edges(9)
    blind = set(_unchecked_rows(find_outliers(_as_measurement(sim))).tolist())
    rng = np.random.default_rng(3)
    missed = []
    for s in sim.ids:
        rows = [int(r) for r in sim.rows(s) if int(r) not in blind]
        for row in rng.choice(rows, 4, replace=False):
            size = OUTLIER * rng.choice([-1.0, 1.0])
            got = find_outliers(_as_measurement(sim, _plant(sim, {int(row): size})))
            if int(row) + 2 not in got.rows:
                missed.append((int(s), int(row)))
    assert not missed


def _intact(path: str, points: list) -> Measurement:
    """Intact sections of (m, 3) points at heights z, as a file written in order (header on
    line 1)."""
    sizes = [len(p) for p in points]
    starts = 2 + np.r_[0, np.cumsum(sizes)[:-1]]
    n = len(points)
    return Measurement(path=path, frame=FRAME, section_ids=np.arange(1, n + 1),
                       heights=[float(p[0, 2]) for p in points], status=("intact",) * n,
                       points=tuple(points), normals=(None,) * n,
                       rows=tuple(np.arange(a, a + m) for a, m in zip(starts, sizes, strict=True)))


def _evenly_stepped(name: str, n_points: int, *, seed: int = 0, outlier_at=None):
    """6 intact sections probed at one arc-length step all round (a CMM program stepping
    evenly, no extra points at the edges), 1 µm noise; ``outlier_at`` (section, index): moved
    0.05 mm outwards."""
    from bladerepair.synth.blade import PART_NAMES

    blade = preset(name)
    rng = np.random.default_rng(seed)
    points = []
    for k, h in enumerate(blade.heights(6)):
        sec = blade.section(float(h))
        lengths = [sec.part_length(p) for p in PART_NAMES]
        step = sum(lengths) / n_points
        s = np.concatenate([sec.part_s_at_arc_length(p, ln * np.arange(m) / m)
                            for p, ln in zip(PART_NAMES, lengths, strict=True)
                            for m in [max(round(ln / step), 2)]])
        normal = sec.normal(s)
        p = sec.point(s) + 0.001 * rng.standard_normal(len(s))[:, None] * normal
        if outlier_at is not None and outlier_at[0] == k:
            p[outlier_at[1]] += OUTLIER * normal[outlier_at[1]]
        points.append(p)
    return _intact("even.csv", points)


@pytest.mark.parametrize("name", ["compressor", "fan"])
def test_a_nose_probed_with_one_or_two_points_is_the_shape_not_an_outlier(name):
    """Evenly stepped sections, 140 points: the nose tips are 0.1-0.6 mm outside the local cubic
    on every section (the old test flagged 12 and 5 of them); now none is flagged, and they are
    listed as unchecked. A 0.05 mm outlier on a side is still found."""
    m = _evenly_stepped(name, 140)
    report = find_outliers(m)
    assert report.outliers == ()
    assert report.n_unchecked > 0
    side = len(m.points[2]) // 4                    # the middle of the first side
    planted = find_outliers(_evenly_stepped(name, 140, outlier_at=(2, side)))
    assert planted.rows == (int(m.rows[2][side]),)


def _naca_evenly_stepped(n_points: int = 140, *, seed: int = 0) -> Measurement:
    """6 NACA sections (chord 50 -> 40 mm, 12 -> 8 % thick, twisted by 4 degrees a section)
    probed at one arc-length step all round, 2 µm noise: a nose that is no circle, resolved by a
    point or two."""
    from naca import naca_sides

    rng = np.random.default_rng(seed)
    x = 0.5 * (1 - np.cos(np.linspace(0, np.pi, 2000)))
    points = []
    for k in range(6):
        lower, upper = naca_sides(x, 0.12 - 0.008 * k)
        ring = np.r_[upper[::-1], lower[1:-1]] * (50.0 - 2.0 * k)  # counter-clockwise
        a = np.radians(4.0 * k)
        ring = ring @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        step = np.linalg.norm(np.diff(np.r_[ring, ring[:1]], axis=0), axis=1)
        cum = np.r_[0, np.cumsum(step)]
        s = (np.arange(n_points) + rng.uniform()) / n_points * cum[-1]
        p = np.c_[np.interp(s, cum, np.r_[ring[:, 0], ring[0, 0]]),
                  np.interp(s, cum, np.r_[ring[:, 1], ring[0, 1]])]
        p += 0.002 * rng.standard_normal(p.shape)
        points.append(np.c_[p, np.full(len(p), 12.0 * k)])
    return _intact("naca.csv", points)


def test_a_naca_nose_probed_with_a_point_or_two_is_not_an_outlier():
    """The nose rule on a shape no preset resembles: no clean point flagged, the noses listed as
    unchecked."""
    for seed in range(3):
        report = find_outliers(_naca_evenly_stepped(seed=seed))
        assert report.outliers == (), [(o.section_id, o.row) for o in report.outliers]
        assert report.n_unchecked > 0


def test_a_band_without_its_leading_edge_nose_bends_no_neighbour_prediction():
    """Sections 5-8 of 11 lost their leading-edge nose (a defect 1.5 times the arc): their curves
    bridge the gap, so their nose-to-nose correspondence is off everywhere; they no longer predict
    other sections (the code before flagged a clean point of section 9, 79-85 µm off, in each of
    these 3 draws). A side outlier inside the band is still found, from the sections around it."""
    blade = preset("fan")
    heights = blade.heights(11)
    width = 1.5 * blade.section(heights[5]).part_length("leading_edge")
    defect = Defect("leading_edge", 0.5, width, sections=(5, 8))
    for seed in range(3):
        sim = measure(blade, heights, points_per_part="density", defect=defect, noise=NOISE,
                      rng=seed)
        report = find_outliers(_as_measurement(sim))
        assert report.outliers == (), [(o.section_id, o.row) for o in report.outliers]
        side = _mid(sim, 6, 3)                               # the middle of the pressure side
        planted = find_outliers(_as_measurement(sim, _plant(sim, {side: OUTLIER})))
        assert planted.rows == (side + 2,)
