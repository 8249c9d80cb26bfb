"""Property-based tests (Hypothesis) of the geometry and of the whole repair (issue 7, part 4).

Properties that other files already check on random input are not repeated here: the open
interpolant with end conditions through random 2D points (test_bspline), ``register`` with the
features handed in and random gaps (test_registration), deformation commuting with rigid motions
(test_deformation), the loft not depending on where a section starts (test_surface), the fit's
equivariance (test_section), the CSV reader on random bytes and near-valid files
(io/test_measurement_io). This file adds the closed interpolant, 3D and uneven parameters, the
section's parts, registration with the features computed from the data, deformation through
random constraints, the loft through random sections, the whole repair's equivariance under rigid
motions (about the stacking axis, and a tilted stack: 1e-9 mm for the default repair, the
one-way repair to its iteration tolerances), and the command line on random bytes.

Findings: the registration of the turbine's suction side with a wide gap was wrong without an
error (fixed: register restarts from the edge centres, tested below); the one-way repair is equivariant only to ~1e-9 mm (ONE_WAY_TOL).

Kept cheap (small ``max_examples``): the whole file runs in well under 25 s on one idle core.
"""

# ruff: noqa: E402 - the environment is set before NumPy is imported
from __future__ import annotations

import os

# One BLAS thread, as the command line has it (bladerepair.cli.main): the solves are small, and
# OpenBLAS threads on a shared machine made a repair 10x slower here (16.7 s against 1.7 s).
# Effective only when this module is imported before NumPy (running this file alone).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dataclasses
import functools
import math
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from bladerepair import bspline as bs
from bladerepair.cli.main import main
from bladerepair.deformation import DeformMode, deform
from bladerepair.errors import FitError, InputError
from bladerepair.features import point_features, section_features
from bladerepair.io.measurement import read_measurements
from bladerepair.registration import register, rotation_matrix
from bladerepair.repair import repair_blade
from bladerepair.section import Frame, find_gaps, fit_section, order_points
from bladerepair.surface import loft, loft_residuals
from bladerepair.synth import Defect, preset, simulate_to_files
from bladerepair.tolerances import Tolerances
from test_deformation import _airfoil  # noqa: I001  (the tests folder is on the path)

SLOW = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
PARTS = ("leading_edge", "suction", "trailing_edge", "pressure")


def _motion2(angle: float, tx: float, ty: float):
    return rotation_matrix(angle), np.array([tx, ty])


@functools.cache
def _synthetic(name: str):
    return preset(name)


def _cmm_points(section, counts) -> np.ndarray:
    """CMM-like points of an exact synthetic section: ``counts`` per part at equal arc length,
    in order round the section (LE, suction, TE, pressure)."""
    s = []
    for part, m in zip(PARTS, counts, strict=True):
        length = section.part_length(part)
        s.append(section.part_s_at_arc_length(part, length * np.arange(m) / m))
    return section.point2d(np.concatenate(s))


# --- interpolation ------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(m=st.integers(7, 60), seed=st.integers(0, 2**32 - 1), exponent=st.sampled_from([0.5, 1.0]))
def test_closed_interpolation_passes_through_random_star_polygons_and_is_c4(m, seed, exponent):
    rng = np.random.default_rng(seed)
    # a star-shaped polygon: sorted angles at least a little apart, radii 5-30 mm, anywhere
    gaps = rng.uniform(0.3, 1.0, m)
    theta = 2 * np.pi * np.cumsum(gaps) / gaps.sum()
    r = rng.uniform(5.0, 30.0, m)
    pts = np.c_[r * np.cos(theta), r * np.sin(theta)] + rng.uniform(-500, 500, 2)
    with pytest.raises(FitError, match="at least 7 points"):  # a closed quintic needs 7
        bs.interpolate_closed(pts[:6])
    u = bs.parameterize(pts, closed=True, exponent=exponent)
    s = bs.interpolate_closed(pts, u)
    assert np.abs(s(u) - pts).max() < 1e-9 * max(1.0, np.abs(pts).max())
    # periodic: the value and the first four derivatives agree across the seam u = 0 ~ 1
    lo, hi = bs.domain(s)
    for nu in range(5):
        a, b = s(lo + 1e-13, nu), s(hi - 1e-13, nu)
        scale = max(1.0, np.abs(s(np.linspace(lo, hi, 200), nu)).max())
        assert np.abs(a - b).max() < 1e-6 * scale, nu


@settings(max_examples=30, deadline=None)
@given(m=st.integers(2, 30), seed=st.integers(0, 2**32 - 1))
def test_open_interpolation_in_3d_with_uneven_parameters_meets_points_and_ends(m, seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-100, 100, (m, 3))
    u = np.cumsum(np.r_[rng.uniform(-5, 5), rng.uniform(0.05, 3.0, m - 1)])  # any spacing
    d = rng.normal(scale=10.0, size=(4, 3))
    s = bs.interpolate(pts, u, start=(d[0], d[1]), end=(d[2], d[3]))
    assert s.k == 5 and len(s.c) == m + 4
    assert np.abs(s(u) - pts).max() < 1e-8 * max(1.0, np.abs(pts).max())
    # the end conditions: relative to the size of the derivatives this curve has
    for x, nu, want in ((u[0], 1, d[0]), (u[0], 2, d[1]), (u[-1], 1, d[2]), (u[-1], 2, d[3])):
        scale = max(1.0, np.abs(s(np.linspace(u[0], u[-1], 200), nu)).max())
        assert np.abs(s(x, nu) - want).max() < 1e-7 * scale


@settings(max_examples=12, deadline=None, suppress_health_check=SLOW)
@given(name=st.sampled_from(["compressor", "turbine", "fan"]), frac=st.floats(0.05, 0.95),
       counts=st.tuples(st.integers(9, 16), st.integers(14, 40), st.integers(7, 12),
                        st.integers(14, 40)),
       angle=st.floats(-math.pi, math.pi), tx=st.floats(-300, 300), ty=st.floats(-300, 300))
def test_section_parts_interpolate_their_points_and_meet_the_closed_curve(name, frac, counts,
                                                                          angle, tx, ty):
    blade = _synthetic(name)
    h = blade.span[0] + frac * (blade.span[1] - blade.span[0])
    rot, shift = _motion2(angle, tx, ty)
    pts = _cmm_points(blade.section(h), counts) @ rot.T + shift
    sec = fit_section(pts, height=h)
    assert set(sec.part_names) == set(PARTS)
    scale = max(1.0, np.abs(pts).max())
    for part in sec.part_names:
        spline = sec.part(part)
        lo, hi = sec.part_range(part)
        idx = sec.part_indices(part)
        u = np.where(sec.u[idx] < lo - 1e-12, sec.u[idx] + 1.0, sec.u[idx])  # the LE runs over 1
        assert len(idx) >= 2 and np.all(np.diff(u) > 0)
        # it passes through its points ...
        assert np.abs(spline(u) - sec.points[idx]).max() < 1e-9 * scale
        # ... meets its end conditions: the closed curve's first and second derivatives ...
        for nu in (1, 2):
            want = sec.evaluate(np.array([lo, hi]), nu)
            got = np.stack([spline(lo, nu), spline(hi, nu)])
            assert np.abs(got - want).max() < 1e-7 * max(1.0, np.abs(want).max()), (part, nu)
        # ... and so is the closed curve's piece
        x = np.linspace(lo, hi, 101)
        assert np.abs(spline(x) - sec.evaluate(x)).max() < 1e-8 * scale


# --- registration -------------------------------------------------------------------------------


_COUNTS = (12, 40, 9, 40)  # points on the LE, suction side, TE, pressure side

#: The blades and sides on which a 30 % gap is registered exactly (the turbine's suction side only
#: since register restarts from the edge centres, see the test below).
_GAPPED = [("compressor", "suction"), ("compressor", "pressure"), ("fan", "suction"),
           ("fan", "pressure"), ("turbine", "pressure"), ("turbine", "suction")]


def _gapped_registration(name, frac, angle, tx, ty, gap, side, where):
    """Register the fitted section at ``frac`` of the span to its own exact points, less a gap of
    ``gap`` of them inside ``side`` (at ``where`` in 0..1 along the room left), moved by a rigid
    motion; features computed from the points as the pipeline does. Returns the largest error of
    the recovered motion on the curve (mm) and the registration."""
    blade = _synthetic(name)
    h = blade.span[0] + frac * (blade.span[1] - blade.span[0])
    pts = _cmm_points(blade.section(h), _COUNTS)
    ref = fit_section(pts, height=h)
    ref_features = section_features(ref)
    n = len(pts)
    keep = np.ones(n, bool)
    if gap:
        width = int(round(gap * n))
        side_start = _COUNTS[0] if side == "suction" else sum(_COUNTS[:3])
        # at least two points kept next to each edge: a gap that touches an edge takes the edge's
        # centre with it, and the section is refused (RegistrationError), as the paper has it
        first = side_start + 2 + int(round(where * (_COUNTS[1] - width - 3)))
        keep[first:first + width] = False
    rot, shift = _motion2(math.radians(angle), tx, ty)
    q = pts[keep] @ rot.T + shift
    q = q[order_points(q)]
    # the pipeline tells the leading edge by the neighbouring section's nose: here the reference's,
    # moved with the points (the neighbour of a real section is close)
    nose = np.asarray(ref_features.le_center) @ rot.T + shift
    features = point_features(q, find_gaps(q), leading_edge_near=nose)
    reg = register(ref.curve, ref_features, q, features)
    x = ref.curve(np.linspace(0, 1, 400, endpoint=False))
    return float(np.abs(reg.apply(x) - (x @ rot.T + shift)).max()), reg


@settings(max_examples=12, deadline=None, suppress_health_check=SLOW)
@given(blade_side=st.sampled_from(_GAPPED), frac=st.floats(0.1, 0.9),
       angle=st.floats(-180.0, 180.0), tx=st.floats(-100, 100), ty=st.floats(-100, 100),
       gap=st.sampled_from([0.0, 0.3]), where=st.floats(0.0, 1.0))
def test_register_recovers_a_rigid_motion_with_the_features_read_off_the_data(blade_side, frac,
                                                                              angle, tx, ty, gap,
                                                                              where):
    """Exact data, the features computed from the points (not handed in as in
    test_registration), with no gap or a gap of 30 % of the points on one side (a defect): the
    motion is recovered to round-off."""
    name, side = blade_side
    error, reg = _gapped_registration(name, frac, angle, tx, ty, gap, side, where)
    assert reg.converged and error < 1e-8, (error, reg.coarse_pairs)
    assert reg.rms < 1e-8


@pytest.mark.parametrize("gap", [0.16, 0.3])
def test_register_recovers_the_turbine_with_a_suction_side_gap(gap):
    """Found by this file: with >= 16 % of the turbine's suction side missing the matched-stretch
    translation was 6.7 mm off and ICP "converged" 2-3 mm RMS away; register now restarts from the
    edge centres when the RMS is implausible and keeps the best."""
    error, reg = _gapped_registration("turbine", 0.5, 0.0, 0.0, 0.0, gap, "suction", 0.5)
    assert error < 1e-8, (error, reg.rms, reg.converged)


# --- deformation --------------------------------------------------------------------------------


_REF = bs.interpolate_closed(_airfoil())


@settings(max_examples=15, deadline=None)
@given(mode=st.sampled_from([DeformMode.SMOOTH, DeformMode.LEAST_NORM]), thick=st.floats(0.11, 0.13),
       camber=st.floats(0.05, 0.07), twist=st.floats(-0.01, 0.01),
       shift=st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)),
       gap_start=st.floats(0.0, 1.0), gap=st.floats(0.0, 0.25), seed=st.integers(0, 1000))
def test_deformation_passes_through_its_constraints(mode, thick, camber, twist, shift,
                                                    gap_start, gap, seed):
    """A random neighbour (thickness, camber, twist, offset), measured with the reference's plan
    less a random gap, with noise. The direct modes (the paper's sweeps take ~2 s each; they are
    tested on fixed cases in test_deformation)."""
    q = _airfoil(thick=thick, camber=camber, twist=twist) + np.asarray(shift)
    u = np.arange(len(q)) / len(q)
    q = q[np.mod(u - gap_start, 1.0) >= gap]  # the reference's plan, less a random gap
    q = q + np.random.default_rng(seed).normal(0, 1e-3, q.shape)  # 1 µm probe noise
    tol = Tolerances().deformation
    out = deform(_REF, q, mode=mode)
    assert out.max_residual < tol
    assert bs.project_points(out.curve, q).distance.max() < tol  # re-projected, independently
    assert np.array_equal(out.curve.t, _REF.t) and out.curve.k == _REF.k


# --- loft ---------------------------------------------------------------------------------------


@settings(max_examples=5, deadline=None, suppress_health_check=SLOW)
@given(name=st.sampled_from(["compressor", "turbine"]),
       steps=st.lists(st.floats(0.08, 0.3), min_size=2, max_size=3),
       first=st.floats(0.0, 0.1), counts=st.tuples(st.integers(10, 14), st.integers(20, 40),
                                                   st.integers(8, 10), st.integers(20, 40)))
def test_the_loft_passes_through_its_sections(name, steps, first, counts):
    blade = _synthetic(name)
    lo, hi = blade.span
    fractions = first + np.cumsum([0.0, *steps])
    assume(fractions[-1] <= 1.0)
    heights = lo + fractions * (hi - lo)
    sections = [fit_section(_cmm_points(blade.section(h), counts), height=h) for h in heights]
    surf = loft(sections, correspondence="joins")
    curves = [s.curve for s in sections]
    assert loft_residuals(surf, curves, heights).max() < 2.5e-4  # the loft's own target
    for s in sections:
        # independently: dense points of each section curve, projected onto the surface in 3D
        p = s.evaluate(np.linspace(0, 1, 1500, endpoint=False))
        q = np.c_[p, np.full(len(p), s.height)]
        assert np.abs(surf.project(q).signed_distance).max() < 2.5e-4
        # the iso-curve at the section's height is in its plane, and the parts line up
        assert np.abs(surf.evaluate(np.linspace(0, 1, 50), s.height)[:, 2] - s.height).max() < 1e-9
        assert np.abs(surf.evaluate(surf.joins_u, s.height)[:, :2] - s.evaluate(s.joins)).max() < 1e-9


# --- the whole repair: equivariant under rigid motions --------------------------------------------

#: Samples of each output section curve compared.
_U = np.linspace(0.0, 1.0, 400, endpoint=False)
#: The repair's outputs moved with its input, to this (mm): issue 7.
EQUIVARIANCE_TOL = 1e-9


@functools.cache
def _blade_measurement(tmp: str):
    """A simulated CMM measurement (5 sections, a pressure-side defect on the middle one)."""
    path = Path(tmp) / "blade.csv"
    simulate_to_files(path, blade="compressor", n_sections=5, seed=2,
                      defect=Defect("pressure", 0.5, 8.0, sections=(3, 3)),
                      points_per_part="density", design=Path(tmp) / "blade_design.csv")
    return read_measurements(path)


@pytest.fixture(scope="module")
def measurement(tmp_path_factory):
    return _blade_measurement(str(tmp_path_factory.mktemp("equivariance")))


_BASE: dict = {}


def _base_repair(measurement, two_way: bool):
    key = (id(measurement), two_way)
    if key not in _BASE:
        _BASE[key] = repair_blade(measurement, two_way=two_way)
    return _BASE[key]


def _moved(measurement, rotation, translation, frame):
    points = tuple(p @ rotation.T + translation for p in measurement.points)
    heights = np.array([float(np.mean(p @ frame.axis)) for p in points])
    return dataclasses.replace(measurement, points=points, heights=heights, frame=frame)


def _equivariance_error(base, moved_result, rotation, translation) -> float:
    assert [r.status for r in moved_result.sections] == [r.status for r in base.sections]
    worst = 0.0
    for a, b in zip(base.sections, moved_result.sections, strict=True):
        pa = base.frame.to_3d(a.section.evaluate(_U), a.height) @ rotation.T + translation
        pb = moved_result.frame.to_3d(b.section.evaluate(_U), b.height)
        worst = max(worst, float(np.abs(pb - pa).max()))
        if a.registration_rms is not None:
            assert abs(b.registration_rms - a.registration_rms) < EQUIVARIANCE_TOL
    return worst


def _z_motion(angle, t):
    return Rotation.from_rotvec([0.0, 0.0, angle]).as_matrix(), np.asarray(t, dtype=float)


@settings(max_examples=4, deadline=None, suppress_health_check=SLOW)
@given(angle=st.floats(-math.pi, math.pi), t=st.tuples(st.floats(-500, 500), st.floats(-500, 500),
                                                       st.floats(-100, 100)))
def test_the_repair_moves_with_its_input_about_the_stacking_axis(measurement, angle, t):
    """Rotation about z, translation in x, y (and along z), the default (two-way) repair: the
    output sections move with the input to 1e-9 mm (measured ~1e-12)."""
    rotation, shift = _z_motion(angle, t)
    base = _base_repair(measurement, True)
    moved = repair_blade(_moved(measurement, rotation, shift, measurement.frame))
    assert _equivariance_error(base, moved, rotation, shift) < EQUIVARIANCE_TOL


@settings(max_examples=4, deadline=None, suppress_health_check=SLOW)
@given(quaternion=st.tuples(*[st.floats(-1, 1)] * 4),
       t=st.tuples(*[st.floats(-300, 300)] * 3))
def test_the_repair_of_a_tilted_stack_moves_with_it(measurement, quaternion, t):
    """A general 3D rotation, the stacking axis turned with it (``--stack-axis``; contract 1): the
    frame is ``Frame.from_axis`` of the new axis, whose in-plane axes are not the turned x, y, so
    the section-plane coordinates differ by a rotation in the plane too."""
    q = np.asarray(quaternion)
    assume(np.linalg.norm(q) > 0.1)
    rotation = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    assume(rotation[2, 2] > -0.99)  # Frame.from_axis is not continuous at -z
    frame = Frame.from_axis(rotation @ [0.0, 0.0, 1.0])
    shift = np.asarray(t, dtype=float)
    base = _base_repair(measurement, True)
    moved = repair_blade(_moved(measurement, rotation, shift, frame))
    assert _equivariance_error(base, moved, rotation, shift) < EQUIVARIANCE_TOL


#: The one-way repair registers (ICP) and deforms (the smooth mode's refinement) iteratively,
#: each stopping at its tolerance, so a moved input takes another path to a slightly different
#: stop: measured, the registered reference moves with the input to 0.5-29 nm only and the
#: deformation alone to 0.2-1 nm; the final curve (pulled through the measured points) to
#: 0.1-1.2 nm (max 1.2e-9 mm over 36 motions). Not 1e-9 then, but far below anything that matters.
ONE_WAY_TOL = 1e-8


@settings(max_examples=3, deadline=None, suppress_health_check=SLOW)
@given(angle=st.floats(-math.pi, math.pi), t=st.tuples(st.floats(-500, 500), st.floats(-500, 500),
                                                       st.floats(-100, 100)))
def test_the_one_way_repair_moves_with_its_input_to_its_iteration_tolerances(measurement,
                                                                             angle, t):
    rotation, shift = _z_motion(angle, t)
    base = _base_repair(measurement, False)
    moved = repair_blade(_moved(measurement, rotation, shift, measurement.frame), two_way=False)
    assert _equivariance_error(base, moved, rotation, shift) < ONE_WAY_TOL


# --- the command line on random input -------------------------------------------------------------


class _Reached(Exception):
    """The file parsed: the repair would start."""


@settings(max_examples=40, deadline=None, suppress_health_check=SLOW)
@given(data=st.one_of(st.binary(max_size=300),
                      st.lists(st.sampled_from([b"section", b",", b"x", b"y", b"z", b"status",
                                                b"\n", b"\r\n", b"1", b"2", b"0.5", b"-3e2",
                                                b"nan", b"intact", b"defective", b"\xef\xbb\xbf",
                                                b"#", b" ", b"\xff"]),
                               max_size=60).map(b"".join)))
def test_the_repair_command_on_random_bytes_exits_2_with_one_line(tmp_path, capsys, data):
    path = tmp_path / "random.csv"
    path.write_bytes(data)
    out = tmp_path / "out"
    with mock.patch("bladerepair.pipeline.repair_blade", side_effect=_Reached("parsed")):
        code = main(["repair", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    if code == 1:  # parsed: only the planted stop, never another error
        assert "_Reached: parsed" in err, err
    else:
        assert code == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"bladerepair repair: error: {path}"), err
    assert "Traceback" not in err
    assert not out.exists()  # bad input, or a stop before any output: no folder left behind


_GOOD = (
    "# part: test blade\n"
    "section,x,y,z\n"
    + "".join(f"{s},{20 * math.cos(t):.6f},{3 * math.sin(t) + 0.1 * s:.6f},{5.0 * s}\n"
              for s in (1, 2, 3) for t in np.linspace(0, 2 * np.pi, 24, endpoint=False))
)


@settings(max_examples=25, deadline=None, suppress_health_check=SLOW)
@given(newline=st.sampled_from(["\n", "\r\n"]), bom=st.booleans(),
       order=st.permutations(range(4)), upper=st.lists(st.booleans(), min_size=4, max_size=4),
       shuffle=st.randoms(use_true_random=False), extra=st.booleans())
def test_the_same_measurement_written_differently_reads_the_same(tmp_path, newline, bom, order,
                                                                 upper, shuffle, extra):
    """Line endings, a BOM, column order and case, row order, an unknown column: same points."""
    base = tmp_path / "base.csv"
    base.write_text(_GOOD, encoding="utf-8")
    want = read_measurements(base)
    lines = _GOOD.splitlines()
    header, rows = lines[1].split(","), [r.split(",") for r in lines[2:]]
    names = [h.upper() if up else h for h, up in zip(header, upper, strict=True)]
    cols = list(order)
    shuffle.shuffle(rows)
    text = [lines[0], ",".join([names[i] for i in cols] + (["operator"] if extra else []))]
    text += [",".join([r[i] for i in cols] + (["me"] if extra else [])) for r in rows]
    path = tmp_path / "variant.csv"
    path.write_bytes(("\ufeff" if bom else "").encode() + newline.join(text).encode() + b"\n")
    with pytest.warns(UserWarning) if extra else _no_warning():
        got = read_measurements(path)
    assert np.array_equal(got.section_ids, want.section_ids)
    assert np.allclose(got.heights, want.heights, rtol=0, atol=1e-12)
    for a, b in zip(got.points, want.points, strict=True):
        assert np.array_equal(np.unique(a, axis=0), np.unique(b, axis=0))


class _no_warning:  # noqa: N801 - a context manager, used like pytest.warns
    def __enter__(self):
        import warnings

        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("error")
        return self

    def __exit__(self, *exc):
        return self._catch.__exit__(*exc)


def test_input_error_is_what_the_reader_raises_for_a_truncated_file(tmp_path):
    """A sanity anchor for the properties above: a cut-off file is bad input, named by line."""
    path = tmp_path / "cut.csv"
    path.write_text(_GOOD[: _GOOD.index("\n", 200)] + "\n3,1.0\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"cut\.csv: line \d+"):
        read_measurements(path)
