"""The gap fill between intact sections (``repair_blade(prior="loft")``): fill points that follow
an edge however small its radius, and the measured offset trend carried across the gap when the
data say it predicts better than the bare height prior."""

import numpy as np
import pytest

from bladerepair import bspline
from bladerepair.repair import _offset_trend, _prior_fill

TH = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)


def _ellipse(a=20.0, b=6.0, offset=None):
    pts = np.c_[a * np.cos(TH), b * np.sin(TH)]
    if offset is not None:  # move each point along the ellipse's outward normal
        n = np.c_[b * np.cos(TH), a * np.sin(TH)]
        pts = pts + offset(TH)[:, None] * n / np.linalg.norm(n, axis=1)[:, None]
    return bspline.interpolate_closed(pts)


def _measured(curve, gap=(0.30, 0.42), n=120, noise=0.0, seed=0):
    u = np.arange(n) / n
    u = u[(u < gap[0]) | (u > gap[1])]
    q = curve(u) + np.random.default_rng(seed).normal(0.0, noise, (len(u), 2))
    i = int(np.flatnonzero(u < gap[0])[-1])
    return q, [(i, i + 1)]


def _distance(curve, pts):
    return bspline.project_points(curve, pts).distance


def test_trend_corrects_a_smooth_offset_of_the_prior():
    """The truth is the prior plus a smooth 20 µm offset field: the bare prior fills 12 µm off, the
    trend-corrected fill within 1 µm."""
    prior = _ellipse()
    truth = _ellipse(offset=lambda t: 0.02 * np.cos(t - 0.3))
    q, gaps = _measured(truth, noise=1e-4)
    feet = bspline.project_points(prior, q).u
    assert _offset_trend(prior, q, feet, *gaps[0])[0] is not None
    fill = np.vstack(_prior_fill(prior, q, gaps)[0])
    assert np.abs(_distance(truth, fill)).max() < 1e-3
    assert np.abs(_distance(truth, prior(bspline.project_points(prior, fill).u))).max() > 0.01


def test_noise_alone_keeps_the_bare_prior():
    """Offsets that are only noise predict nothing: the holdout keeps the prior in most draws."""
    prior = _ellipse()
    kept = 0
    for seed in range(20):
        q, gaps = _measured(prior, noise=1e-3, seed=seed)
        kept += _offset_trend(prior, q, bspline.project_points(prior, q).u, *gaps[0])[0] is None
    assert kept >= 14


def test_fill_follows_a_small_edge_radius():
    """A gap across a 0.2 mm nose (a thin ellipse's end): at least one fill point per 5 degrees of
    turning, so the section through them keeps the nose."""
    prior = _ellipse(a=20.0, b=0.6)  # end radius b^2 / a = 0.018 mm
    u = np.arange(60) / 60
    keep = (u > 0.06) & (u < 0.94)
    q = prior(u[keep])
    gaps = [(len(q) - 1, 0)]
    fill = np.vstack(_prior_fill(prior, q, gaps)[0])
    assert np.abs(_distance(prior, fill)).max() < 1e-9
    u = bspline.project_points(prior, np.vstack([q[-1:], fill, q[:1]])).u
    d1 = prior(u, 1)
    heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    assert np.ptp(heading) > np.radians(150)  # the gap holds the nose
    assert np.abs(np.diff(heading)).max() <= np.radians(5.0) * 1.05


@pytest.mark.parametrize("name", ["compressor", "fan"])
def test_wide_leading_edge_defect_is_filled_within_the_paper_figure(tmp_path, name):
    """A leading-edge defect as wide as the paper's (suction side / 3.5, 9-17 mm), three sections
    of seven: within 25 µm of the design in the gap (93 and 175 µm with fill spaced by arc length
    only: one fill point on the compressor's 0.2 mm nose)."""
    synth = pytest.importorskip("bladerepair.synth")
    from bladerepair.io.measurement import read_measurements
    from bladerepair.repair import repair_blade

    blade = synth.preset(name)
    lo, hi = blade.span
    heights = lo + (hi - lo) * (0.2 + 0.1 * np.arange(7))
    width = blade.section(float(heights[3])).part_length("suction") / 3.5
    defect = synth.Defect("leading_edge", 0.5, width, sections=(3, 5))
    synth.simulate_to_files(tmp_path / "m.csv", blade=blade, heights=heights, defect=defect,
                            points_per_part="density", seed=0)
    result = repair_blade(read_measurements(tmp_path / "m.csv"))
    s = np.arange(8000) / 8000
    for rep in result.repaired:
        exact = blade.section(rep.height)
        gap = exact.point2d(s[defect.mask(exact, s)])
        assert np.abs(_distance(rep.section.curve, gap)).max() < 0.025


@pytest.mark.parametrize("n", [120, 1200, 3600])
def test_trend_of_a_dense_scan_reaches_as_far_as_a_sparse_one(n):
    """Dense points (a scanning probe, 0.03-0.75 mm apart): the cubic through the 10 points next
    to each gap end spanned 0.3 mm of a 10 mm gap at 3600 points and carried their 2 µm noise
    across it amplified (the foreign blades at 1120 points a section: 26-32 µm in the gap, 7 µm at
    140). It reaches half a gap length along each side at least, so density helps."""
    prior = _ellipse()
    truth = _ellipse(offset=lambda t: 0.02 * np.cos(t - 0.3))
    worst = []
    for seed in range(5):
        q, gaps = _measured(truth, n=n, noise=2e-3, seed=seed)
        fill = np.vstack(_prior_fill(prior, q, gaps)[0])
        worst.append(np.abs(_distance(truth, fill)).max())
    assert max(worst) < 6e-3, [round(w * 1e3, 1) for w in worst]
