"""End-to-end tests of the repair driver and the ``repair`` command against the exact design."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from bladerepair import bspline
from bladerepair.cli.main import main
from bladerepair.io.measurement import read_measurements
from bladerepair.repair import detect_defective, repair_blade
from bladerepair.section import order_points
from bladerepair.synth import Defect, preset, simulate_to_files
from naca import naca_sides

# The paper reaches 0.025 mm in the repaired region; its own CMM accuracy is 0.001 mm.
PAPER_LIMIT = 0.025


def _pressure_band(path, ratio: float):
    """A 7-section compressor blade with a pressure-side defect on sections 3-5, l/l0 = ratio,
    measured at the paper's density: (files, blade, defect)."""
    blade = preset("compressor")
    heights = blade.heights(7)
    width = blade.section(float(heights[3])).part_length("pressure") / ratio
    defect = Defect("pressure", center=0.5, width=width, sections=(3, 5))
    files = simulate_to_files(path, blade=blade, n_sections=7, defect=defect,
                              points_per_part="density", seed=1)
    return files, blade, defect


@pytest.fixture(scope="module")
def damaged(tmp_path_factory):
    """A 7-section compressor blade with a pressure-side defect on sections 3-5 (l/l0 = 3.5)."""
    return _pressure_band(tmp_path_factory.mktemp("damaged") / "measured.csv", 3.5)


@pytest.fixture(scope="module")
def repaired(damaged):
    files, _, _ = damaged
    return repair_blade(read_measurements(files.measurement_path))


def _deviation(blade, rep, n=2000):
    """Signed distance of the final section curve from the exact design, at n samples."""
    _, dist = blade.section(rep.height).project(rep.section.sample(n))
    return dist


def test_repaired_sections_match_the_design(damaged, repaired):
    _, blade, _ = damaged
    statuses = [rep.status for rep in repaired.sections]
    assert statuses == ["intact", "intact", "repaired", "repaired", "repaired", "intact", "intact"]
    for rep in repaired.repaired:
        dev = np.abs(_deviation(blade, rep))
        assert dev.max() < PAPER_LIMIT, f"section {rep.section_id}: {dev.max() * 1000:.1f} µm"


def test_final_curves_pass_through_the_measured_points(repaired):
    for rep in repaired.sections:
        assert rep.max_residual < 1e-4  # 0.1 µm, a tenth of the probe noise


def test_two_way_repair_reports_an_uncertainty(repaired):
    for rep in repaired.repaired:
        assert rep.uncertainty is not None and 0 <= rep.uncertainty < 0.1
        assert rep.registration_rms is not None and rep.iterations is not None


def test_band_between_intact_sections_is_filled_from_the_height_prior(damaged, repaired):
    """Default: the gaps are filled from the 2 + 2 intact sections' height trend; no deformation
    runs, and the prior's distance from the sound stretch is the registration RMS."""
    for rep in repaired.repaired:
        assert rep.method == "height prior" and rep.iterations == 0
        assert rep.references == (1, 2, 6, 7)
        assert 0 < rep.registration_rms < 0.01  # the prior is within a few µm of the points


def test_uncertainty_of_the_fill_is_the_size_of_its_error(damaged, repaired):
    """The hold-out miss next to the gap ends is within 5x of the fill's true error in the gap:
    an estimate, not a bound, and not the 23-1230 µm of the chains' disagreement."""
    _, blade, defect = damaged
    s = np.arange(8000) / 8000
    for rep in repaired.repaired:
        exact = blade.section(rep.height)
        gap = exact.point2d(s[defect.mask(exact, s)])
        error = bspline.project_points(rep.section.curve, gap).distance.max()
        assert error / 5 < rep.uncertainty < 5 * error


@pytest.mark.parametrize("prior", ["loft", "chains"])
def test_one_way_and_chains_still_deform(damaged, prior):
    """``two_way=False`` or ``prior="chains"``: the paper's register-and-deform chains. One way
    carries the lower neighbour's shape up the band (measured 32 µm at its third section, against
    6 µm both ways)."""
    files, blade, _ = damaged
    m = read_measurements(files.measurement_path)
    result = repair_blade(m, prior=prior, two_way=prior == "chains")
    for rep in result.repaired:
        assert rep.method == "deformed" and rep.iterations > 0
        assert rep.references == ((2,) if prior == "loft" else (2, 6))
        assert rep.max_residual < 1e-4
        limit = PAPER_LIMIT if prior == "chains" else 2 * PAPER_LIMIT
        assert np.abs(_deviation(blade, rep)).max() < limit


def test_defect_over_half_a_side_is_filled_between_intact_sections(tmp_path):
    """l / l0 = 2 on the compressor: the chains' deformation cannot span it (FitError, exit 1,
    until the fill stopped depending on them); the height prior fills the gap within the paper's
    figure (measured 3.3-5.9 µm; the whole section is 44-54 µm off, at its edges, as are the
    intact sections: the density rule gives few points at l / l0 = 2)."""
    files, blade, defect = _pressure_band(tmp_path / "m.csv", 2.0)
    result = repair_blade(read_measurements(files.measurement_path))
    s = np.arange(8000) / 8000
    for rep in result.repaired:
        assert rep.method == "height prior"
        exact = blade.section(rep.height)
        gap = exact.point2d(s[defect.mask(exact, s)])
        assert bspline.project_points(rep.section.curve, gap).distance.max() < PAPER_LIMIT


def test_defective_sections_are_detected_without_status(damaged):
    files, _, _ = damaged
    m = read_measurements(files.measurement_path)
    ordered = [uv[order_points(uv)] for uv in (m.frame.to_plane(p)[0] for p in m.points)]
    assert detect_defective(ordered).tolist() == [False, False, True, True, True, False, False]


def test_repair_command_writes_the_contract_files(damaged, tmp_path):
    files, _, _ = damaged
    before = hashlib.sha256(files.measurement_path.read_bytes()).hexdigest()
    out = tmp_path / "out"
    code = main(["repair", str(files.measurement_path), "--out", str(out), "--samples", "100",
                 "--no-surface", "--quiet"])
    assert code == 0
    assert hashlib.sha256(files.measurement_path.read_bytes()).hexdigest() == before

    lines = (out / "sections.csv").read_text().splitlines()
    assert lines[0] == "section,status,x,y,z"
    assert len(lines) == 1 + 7 * 100
    assert {line.split(",")[1] for line in lines[1:]} == {"intact", "repaired"}

    doc = json.loads((out / "sections.json").read_text())
    assert doc["units"] == "mm" and len(doc["sections"]) == 7
    sec = doc["sections"][2]
    assert sec["status"] == "repaired"
    assert [p["name"] for p in sec["parts"]] == ["leading_edge", "suction", "trailing_edge",
                                                 "pressure"] or len(sec["parts"]) == 4
    for part in sec["parts"]:
        assert part["degree"] == 5 and len(part["control_points"][0]) == 3
        assert len(part["knots"]) == len(part["control_points"]) + 6
    for key in ("le_center", "le_radius", "te_center", "te_radius", "chord_length",
                "chord_direction", "max_thickness", "max_thickness_center", "stagger_deg"):
        assert key in sec["features"]

    summary = json.loads((out / "summary.json").read_text())
    row = summary["sections"][2]
    for key in ("status", "n_points", "registration_rms", "max_residual",
                "deformation_iterations", "density"):
        assert key in row
    assert set(row["density"]) >= {"l", "l0", "m", "m_min", "m_max", "verdict"}
    assert "timings" in summary and summary["timings"]["read"] >= 0
    assert not list(out.glob(".*.tmp"))  # nothing half-written left behind


def test_every_section_defective_is_refused(tmp_path, capsys):
    blade = preset("compressor")
    defect = Defect("pressure", center=0.5, width=8.0, sections=(1, 4))
    files = simulate_to_files(tmp_path / "all.csv", blade=blade, n_sections=4, defect=defect,
                              points_per_part="density")
    code = main(["repair", str(files.measurement_path), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "every section is defective" in err and len(err.splitlines()) == 1


def test_leading_edges_are_consistent_along_the_span(repaired):
    # the compressor's hub has equal edge radii: the nose must still be the same edge everywhere
    secs = [rep.section for rep in repaired.sections]
    for a, b in zip(secs, secs[1:], strict=False):
        nose_a, nose_b = a.curve(0.0), b.curve(0.0)
        tail_a = a.curve(0.5 * (a.joins[1] + a.joins[2]))
        assert np.linalg.norm(nose_b - nose_a) < np.linalg.norm(nose_b - tail_a)


def test_sections_fitted_together_are_those_fitted_alone(damaged, monkeypatch):
    # the repair fits a blade's sections in one batch (section._fit_ordered_sections): the same
    # Sections as one by one; a section whose fit fails (too few points, a NumPy error) has its
    # exception in its place and the others are fitted
    from bladerepair import section as section_module
    from bladerepair.errors import BladeRepairError
    from bladerepair.section import _fit_ordered, _fit_ordered_sections, _order

    files, _, _ = damaged
    m = read_measurements(files.measurement_path)
    points, camber = [], []
    for uv in (m.frame.to_plane(p)[0] for p in m.points):
        order, _, t = _order(uv)
        points.append(uv[order])
        camber.append(t)
    points[2], camber[2] = points[2][:5], camber[2][:5]  # too few points: an InputError
    heights = [float(h) for h in m.heights]
    batched = _fit_ordered_sections(points, camber, heights)
    split_at = section_module._split_at

    def singular_at_4(p, *args, **kwargs):
        if p.shape == points[4].shape and np.array_equal(p, points[4]):
            raise np.linalg.LinAlgError("singular matrix")
        return split_at(p, *args, **kwargs)

    monkeypatch.setattr(section_module, "_split_at", singular_at_4)
    failing = _fit_ordered_sections(points, camber, heights)
    assert isinstance(batched[2], BladeRepairError) and isinstance(failing[2], BladeRepairError)
    assert isinstance(failing[4], np.linalg.LinAlgError) and not isinstance(batched[4], Exception)
    monkeypatch.undo()
    for k, (p, t, h) in enumerate(zip(points, camber, heights, strict=True)):
        if k == 2:
            continue
        alone = _fit_ordered(p, t, height=h)
        for fit in (batched[k],) if k == 4 else (batched[k], failing[k]):
            assert np.array_equal(fit.curve.c, alone.curve.c)
            assert np.array_equal(fit.joins, alone.joins) and fit.part_names == alone.part_names


def test_density_warnings_are_one_line_a_verdict():
    from bladerepair.repair import _density_messages

    one = _density_messages({"too few": [(3, 9, 12, 24)]}, "pressure", 10.0)
    assert one == ["section 3: 9 points on the pressure part, too few for a 10.00 mm defect "
                   "(take 12-24)"]
    many = _density_messages({"too many": [(1, 50, 11, 21), (2, 52, 12, 23), (3, 68, 12, 24),
                                           (7, 50, 10, 20)],
                              "too few": [(9, 5, 8, 16), (10, 6, 9, 18)]}, "suction", 12.5)
    assert many == [
        "sections 1-3, 7: 50-68 points on the suction part, too many for a 12.50 mm defect "
        "(take at most 20-24, by section: summary.json has each)",
        "sections 9-10: 5-6 points on the suction part, too few for a 12.50 mm defect "
        "(take at least 8-9, by section: summary.json has each)",
    ]


def _blunt_blade(path, noise: float = 0.001):
    """A 9-section NACA blade (thickness 12 -> 16 %, chord 50 mm, twisted 8 degrees) with the open,
    flat trailing edge, nothing on its face but the corners; sections 4-6 miss x = 15-25 mm of the
    lower side. Writes the measurement; returns the exact section at a height (dense points)."""
    heights = np.linspace(0.0, 80.0, 9)

    def exact(z, x):
        lower, upper = naca_sides(x, 0.12 + 0.0005 * z)
        pts = 50.0 * np.vstack([lower[1:], upper[::-1][:-1]])
        a = np.radians(0.1 * z)
        return pts @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])

    x = np.r_[np.linspace(0.0, np.sqrt(0.968), 70) ** 2, 0.968 + 0.004 * np.arange(1, 9)]
    rng = np.random.default_rng(3)
    rows = ["section,status,x,y,z"]
    for k, z in enumerate(heights, start=1):
        pts = exact(z, x)
        pts = pts + rng.normal(0.0, noise, pts.shape)
        bad = 4 <= k <= 6
        if bad:
            keep = ~((pts[:, 0] > 15.0) & (pts[:, 0] < 25.0) & (np.arange(len(pts)) < len(x) - 1))
            pts = pts[keep]
        status = "defective" if bad else "intact"
        rows += [f"{k},{status},{p[0]:.6f},{p[1]:.6f},{z:.3f}" for p in pts[rng.permutation(len(pts))]]
    path.write_text("\n".join(rows) + "\n")
    dense = np.r_[np.linspace(0.0, 1.0, 20001)]
    return lambda z: np.vstack([exact(z, dense), exact(z, dense)[:1]])  # closed by the face


def test_a_blunt_trailing_edge_is_repaired(tmp_path):
    # the face of a flat trailing edge is a "gap" of find_gaps on every section (its nose rule);
    # in the defective sections the height prior filled it, a spike through the corner, and the
    # repair stopped at a curve crossing itself (exit 2); only the defect's gap is filled now
    from scipy.spatial import cKDTree

    exact = _blunt_blade(tmp_path / "measured.csv")
    assert main(["repair", str(tmp_path / "measured.csv"), "--out", str(tmp_path / "out"),
                 "--quiet", "--no-surface"]) == 0
    result = repair_blade(read_measurements(tmp_path / "measured.csv"))
    for rep in result.repaired:
        assert rep.method == "height prior"
        ring = exact(rep.height)
        # distance to the exact outline, face included (a dense polyline, its segments 2.5 µm)
        seg = np.linspace(ring[:-1], ring[1:], 10, axis=1).reshape(-1, 2)
        curve = rep.section.sample(4000)
        dist = cKDTree(seg).query(curve)[0]
        gap = (curve[:, 0] > 15.0) & (curve[:, 0] < 25.0) & (curve[:, 1] < 0.0)
        assert dist[gap].max() < PAPER_LIMIT


def _tip_band(path, side: str, width_fraction: float, seed: int = 2):
    """A 7-section compressor blade defective on its top two sections (the tip band), the defect
    ``width_fraction`` of the part, 41 points a side (0.8 mm apart): (files, blade)."""
    blade = preset("compressor")
    heights = blade.heights(7)
    part = "pressure" if side == "pressure" else side
    width = blade.section(float(heights[5])).part_length(part) * width_fraction
    counts = {"leading_edge": 9, "suction": 41, "trailing_edge": 9, "pressure": 41}
    files = simulate_to_files(path, blade=blade, n_sections=7, points_per_part=counts,
                              defect=Defect(side, center=0.5, width=width, sections=(6, 7)),
                              seed=seed)
    return files, blade


def test_a_band_at_the_tip_wider_than_the_deformation_reaches_is_extrapolated(tmp_path):
    # 16 mm of the pressure side gone on the top two sections, points 0.8 mm apart: beyond the
    # 2 x 2k spans the deformation from the section below reaches from the sound points (the
    # input checks refused it); the height trend of the intact sections below, extrapolated (here
    # the section below, registered), fills it: 4.7-5.2 µm
    files, blade = _tip_band(tmp_path / "measured.csv", "pressure", 0.45)
    assert main(["repair", str(files.measurement_path), "--out", str(tmp_path / "out"),
                 "--quiet", "--no-surface"]) == 0
    result = repair_blade(read_measurements(files.measurement_path))
    for rep in result.repaired:
        assert rep.method == "height prior" and rep.uncertainty is not None
        assert len(rep.references) >= 1 and rep.references[-1] == 5
        assert np.abs(_deviation(blade, rep)).max() < PAPER_LIMIT
    assert not any("extrapolated edge" in m for m in result.messages)


def test_an_edge_extrapolated_at_the_tip_is_said_to_be_unchecked(tmp_path):
    files, _ = _tip_band(tmp_path / "measured.csv", "leading_edge", 1.0)  # the whole edge arc
    result = repair_blade(read_measurements(files.measurement_path))
    (note,) = [m for m in result.messages if "extrapolated edge" in m]
    assert note.startswith("sections 6-7: the band reaches the tip") and "leading edge" in note
    assert all(rep.uncertainty is None for rep in result.repaired)


@pytest.mark.parametrize("name, before", [("compressor", 0.0969), ("fan", 0.811)])
def test_a_height_prior_far_from_the_band_is_moved_onto_its_points_and_said_so(tmp_path, name,
                                                                             before):
    """5 sections, 2-4 defective on the pressure side: the root and tip sections alone are intact,
    and the trend between them misses the band (its twist and sweep are not linear over the span):
    by 0.11-0.15 mm (compressor) and 0.85-1.24 mm (fan) RMS. Filled from it as it was, the band
    was ``before`` mm off the design at most, with no word; moved onto the points next to the
    gaps, 21 and 67 µm, and a warning names the band. (The turbine's trend is within 20 µm: no
    warning, the same result.)"""
    blade = preset(name)
    heights = blade.heights(5)
    width = blade.section(float(heights[2])).part_length("pressure") / 3.5
    files = simulate_to_files(tmp_path / "measured.csv", blade=blade, n_sections=5,
                              points_per_part="density",
                              defect=Defect("pressure", center=0.5, width=width, sections=(2, 4)),
                              seed=0)
    result = repair_blade(read_measurements(files.measurement_path))
    worst = max(np.abs(_deviation(blade, rep)).max() for rep in result.repaired)
    assert worst < before / 4
    (note,) = [m for m in result.messages if "height trend" in m]
    assert note.startswith("sections 2-4: the height trend of the intact sections 1, 5 missed")


def test_a_defective_section_without_a_gap_whose_chain_fails_is_refused_with_the_reason(
        tmp_path, monkeypatch):
    """A section marked defective whose points show no gap goes to the register-and-deform chain
    (no gap to fill). Where that fails (a trailing edge cut off where the blade is thinner than
    half the point spacing, on a foreign blade: the deformation left 0.77 mm, exit 1 with a
    message about knot spans), the run says which sections and why, exit 2."""
    from bladerepair import repair as repair_module
    from bladerepair.errors import FitError, InputError

    blade = preset("compressor")
    counts = {"leading_edge": 9, "suction": 21, "trailing_edge": 9, "pressure": 21}
    files = simulate_to_files(tmp_path / "measured.csv", blade=blade, n_sections=6,
                              points_per_part=counts,  # a defect narrower than the spacing
                              defect=Defect("pressure", center=0.5, width=0.3, sections=(3, 3)),
                              seed=0)
    measurement = read_measurements(files.measurement_path)
    assert repair_blade(measurement).sections[2].status == "repaired"  # the chain, no gap

    def failing(*args, **kwargs):
        raise FitError("smooth deformation leaves a residual of 0.772 mm")

    monkeypatch.setattr(repair_module, "deform", failing)
    with pytest.raises(InputError, match=r"sections 3: marked defective, but no gap was found"):
        repair_blade(measurement)
