"""Defects and the simulated CMM: spacing, density criterion, gaps, noise, probe radius, seeds."""

from __future__ import annotations

import numpy as np
import pytest

from bladerepair.density import point_bounds
from bladerepair.errors import InputError
from bladerepair.synth import PART_NAMES, Defect, measure, plan_section, preset


def _arc_offset(section, s, centre):
    """Signed arc length from ``centre`` to s along the closed curve, in (-L/2, L/2]."""
    perimeter = section.arc_length
    return np.mod(section.arc_length_at(s) - centre + 0.5 * perimeter, perimeter) - 0.5 * perimeter


@pytest.fixture(scope="module")
def compressor():
    return preset("compressor")


@pytest.mark.parametrize("side", ["pressure", "suction", "leading_edge"])
def test_defect_mask_is_a_stretch_of_the_given_width(compressor, side):
    section = compressor.section(30.0)
    defect = Defect(side, 0.4 if side != "leading_edge" else 0.5, 6.0, heights=(20.0, 40.0))
    s = section.sample(60000)
    hit = defect.mask(section, s)
    step = section.arc_length / 60000
    assert abs(hit.sum() * step - 6.0) <= 2 * step
    # one contiguous stretch (cyclically)
    assert np.count_nonzero(np.diff(np.concatenate([hit, hit[:1]]).astype(int)) != 0) == 2
    centre = defect.center_arc_length(section)
    assert np.all(np.abs(_arc_offset(section, s[hit], centre)) <= 3.0 + 1e-12)
    if side == "leading_edge":
        assert centre == pytest.approx(section.arc_length_at([section.nose_s()])[0])
        assert hit[np.argmin(np.abs(s - section.nose_s()))]
    else:
        # the centre fraction runs from the leading-edge end on both sides
        inside = section.part_index(s[hit])
        assert np.all(np.array(PART_NAMES)[inside] == side)
        s0, s1 = section.part_ranges[side]
        start = section.arc_length_at([s0])[0] if s0 > 0 else 0.0
        along = centre - start
        length = section.part_length(side)
        expected = 0.4 * length if side == "suction" else 0.6 * length
        assert along == pytest.approx(expected, abs=1e-9)


def test_defect_applies_by_height_or_section_id():
    d = Defect("suction", 0.5, 5.0, heights=(10.0, 20.0))
    assert d.applies(10.0) and d.applies(20.0) and not d.applies(20.1)
    d = Defect("pressure", 0.5, 5.0, sections=(3, 4))
    assert d.applies(0.0, 3) and d.applies(0.0, 4) and not d.applies(0.0, 5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(side="tip", center=0.5, width=5.0, heights=(0, 1)), "side"),
        (dict(side="suction", center=1.5, width=5.0, heights=(0, 1)), "center"),
        (dict(side="suction", center=0.5, width=0.0, heights=(0, 1)), "width"),
        (dict(side="suction", center=0.5, width=-1.0, heights=(0, 1)), "width"),
        (dict(side="suction", center=0.5, width=5.0), "exactly one"),
        (dict(side="suction", center=0.5, width=5.0, heights=(2, 1)), "h_lo <= h_hi"),
        (dict(side="suction", center=0.5, width=5.0, sections=(4, 2)), "first <= last"),
    ],
)
def test_bad_defects_raise_input_error(kwargs, match):
    with pytest.raises(InputError, match=match):
        Defect(**kwargs)


def test_points_at_equal_arc_length_per_part_joins_once(compressor):
    m = measure(compressor, [20.0, 40.0], points_per_part=12, noise=0.0, rng=0)
    assert len(m.points) == 2 * 4 * 11
    for sid, section in zip(m.ids, m.sections, strict=True):
        rows = m.rows(sid)
        s = m.s[rows]
        # the four joins are measured, once each
        for s0, _ in section.part_ranges.values():
            assert np.count_nonzero(np.abs(s - s0) < 1e-15) == 1
        assert len(np.unique(np.round(m.points[rows], 9), axis=0)) == len(rows)
        for k, name in enumerate(PART_NAMES):
            s0, s1 = section.part_ranges[name]
            along = section.arc_length_at(np.append(s[m.part[rows] == k], s1 % 1.0))
            if name == "pressure":
                along[-1] = section.arc_length
            steps = np.diff(along)
            assert np.allclose(steps, section.part_length(name) / 11, rtol=0, atol=1e-10)


def test_noise_free_points_lie_on_the_exact_curve(compressor):
    m = measure(compressor, compressor.heights(3), points_per_part=15, noise=0.0, rng=0)
    for sid, section in zip(m.ids, m.sections, strict=True):
        rows = m.rows(sid)
        _, dist = section.project(m.points[rows])
        assert np.max(np.abs(dist)) < 1e-12
        assert np.all(m.points[rows, 2] == section.height)
    assert np.array_equal(m.points, m.surface_points)
    assert m.normals is None


def test_paper_example_density_gives_m_21(compressor):
    section = compressor.section(35.0)
    width = section.part_length("suction") / 3.5  # the paper's l / l0
    counts, ref, bounds = plan_section(section, points_per_part="density",
                                       defect=Defect("suction", 0.5, width, heights=(30, 40)))
    assert ref == "suction"
    assert (bounds.m_min, bounds.m_max) == pytest.approx((18.0, 36.0))
    assert counts["suction"] == 21
    assert counts["leading_edge"] >= 7 and counts["trailing_edge"] >= 7


@pytest.mark.parametrize("name, side, width", [("compressor", "suction", 9.0),
                                               ("turbine", "pressure", 14.0),
                                               ("fan", "leading_edge", 5.0)])
@pytest.mark.parametrize("fraction", [0.0, 0.15, 1.0])
def test_density_criterion_is_obeyed(name, side, width, fraction):
    blade = preset(name)
    heights = blade.heights(6)
    defect = Defect(side, 0.5, width, sections=(3, 4))
    m = measure(blade, heights, points_per_part="density", defect=defect, rng=0,
                density_fraction=fraction)
    for plan, section in zip(m.plans, m.sections, strict=True):
        ref = "suction" if side == "leading_edge" else side
        assert plan.reference_part == ref
        bounds = point_bounds(section.part_length(ref), width, degree=5)
        assert bounds.verdict(plan.counts[ref]) == "ok"
        wanted = round(bounds.m_min + fraction * (bounds.m_max - bounds.m_min))
        assert plan.counts[ref] == min(max(wanted, bounds.m_min_int), bounds.m_max_int)
        spacing = section.part_length(ref) / (plan.counts[ref] - 1)
        for other in PART_NAMES:
            if other != ref and not other.endswith("edge"):
                # the other side gets the same spacing, to within one point
                assert abs(section.part_length(other) / spacing + 1 - plan.counts[other]) <= 0.5 + 1e-9
            if other.endswith("edge"):
                assert plan.counts[other] >= 7


@pytest.mark.parametrize("side", ["pressure", "suction", "leading_edge"])
def test_no_measured_point_falls_in_the_defect(side):
    blade = preset("turbine")
    heights = blade.heights(7)
    defect = Defect(side, 0.3 if side != "leading_edge" else 0.5, 8.0, sections=(3, 5))
    m = measure(blade, heights, defect=defect, rng=1, noise=0.001, probe_radius=0.5)
    assert m.section_status == ("intact", "intact", "defective", "defective", "defective",
                                "intact", "intact")
    for sid, section, plan in zip(m.ids, m.sections, m.plans, strict=True):
        rows = m.rows(sid)
        assert np.all(m.status[rows] == plan.status)
        # recover the surface points from the probe centres, then find them on the exact curve
        s, _ = section.project(m.points[rows] - 0.5 * m.normals[rows])
        offset = _arc_offset(section, s, defect.center_arc_length(section))
        if plan.defective:
            assert plan.n_removed > 0
            assert np.all(np.abs(offset) > 4.0 - 1e-6)
            # the gap is not wider than the defect plus one spacing either side
            spacing = max(section.part_length(n) / (plan.counts[n] - 1) for n in PART_NAMES)
            assert np.min(np.abs(offset)) < 4.0 + spacing
        else:
            assert plan.n_removed == 0
            assert len(rows) == sum(plan.counts.values()) - 4


def test_noise_has_the_requested_standard_deviation():
    blade = preset("fan")
    sigma = 0.001
    m = measure(blade, blade.heights(10), points_per_part=80, noise=sigma, rng=7)
    residuals = np.concatenate([
        section.project(m.points[m.rows(sid)])[1] for sid, section in zip(m.ids, m.sections, strict=True)
    ])
    assert residuals.size >= 3000
    # sd of the sample sd is sigma / sqrt(2n) ~ 1.3 %: 10 % is a safe bound, as is the mean
    assert np.std(residuals) == pytest.approx(sigma, rel=0.1)
    assert abs(np.mean(residuals)) < 4 * sigma / np.sqrt(residuals.size)
    # the noise is along the normal: the foot is the probed point
    s = np.concatenate([section.project(m.points[m.rows(sid)])[0]
                        for sid, section in zip(m.ids, m.sections, strict=True)])
    gap = np.abs((s - m.s + 0.5) % 1.0 - 0.5)
    assert np.max(gap) < 1e-9


def test_probe_centres_and_approach_vectors(compressor):
    r = 1.0
    m = measure(compressor, compressor.heights(3), points_per_part=20, noise=0.0, probe_radius=r,
                rng=0)
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-14)
    assert np.all(m.normals[:, 2] == 0.0)
    assert np.allclose(m.points - r * m.normals, m.surface_points, atol=1e-13)
    for sid, section in zip(m.ids, m.sections, strict=True):
        rows = m.rows(sid)
        # approach vectors point out of the material: the centres are r outside the surface
        _, dist = section.project(m.points[rows])
        assert np.allclose(dist, r, atol=1e-11)


def test_seeded_measurements_are_reproducible(compressor):
    kwargs = dict(points_per_part="density", defect=Defect("suction", 0.5, 9.0, sections=(2, 3)))
    a = measure(compressor, compressor.heights(5), rng=42, **kwargs)
    b = measure(compressor, compressor.heights(5), rng=42, **kwargs)
    c = measure(compressor, compressor.heights(5), rng=43, **kwargs)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.status, b.status)
    assert not np.array_equal(a.points, c.points)
    # the noise of the sound points does not depend on the defect
    d = measure(compressor, compressor.heights(5), rng=42, points_per_part=a.plans[0].counts)
    assert np.array_equal(a.points[a.section_ids == 1], d.points[d.section_ids == 1])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(heights=[10.0, 5.0]), "increasing"),
        (dict(heights=[100.0]), "outside the span"),
        (dict(heights=[10.0], noise=-1.0), "noise"),
        (dict(heights=[10.0], probe_radius=0.0), "probe radius"),
        (dict(heights=[10.0], points_per_part=1), "points per part"),
        (dict(heights=[10.0], points_per_part={"suction": 5}), "each of"),
        (dict(heights=[10.0], points_per_part="density"), "needs a defect"),
        (dict(heights=[10.0, 20.0], defect=Defect("suction", 0.5, 5.0, sections=(5, 6))),
         "none of the measured sections"),
        (dict(heights=[10.0], defect=Defect("suction", 0.5, 5.0, heights=(0, 20)),
              density_fraction=2.0), "fraction"),
    ],
)
def test_bad_measure_arguments_raise_input_error(compressor, kwargs, match):
    heights = kwargs.pop("heights")
    with pytest.raises(InputError, match=match):
        measure(compressor, heights, **kwargs)


def test_measurement_is_read_only(compressor):
    m = measure(compressor, [30.0], points_per_part=9, rng=0)
    with pytest.raises(ValueError):
        m.points[0, 0] = 1.0
    with pytest.raises(AttributeError):
        m.noise = 0.0
