"""Tests of bladerepair.registration: coarse (features) and precise (ICP) registration, paper 5."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bladerepair import bspline as bs
from bladerepair.errors import InputError, RegistrationError
from bladerepair.registration import (
    IcpMethod,
    Registration,
    coarse_register,
    curve_centroid,
    matched_translation,
    precise_register,
    register,
    rotation_matrix,
)
from bladerepair.tolerances import Tolerances


def _airfoil(n=80, chord=40.0, thick=0.12, camber=0.06):
    """A closed cambered airfoil-like curve, CCW, leading edge at (-chord/2, 0)."""
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = -np.cos(th)
    half = thick * chord * 0.5 * np.sqrt(1 - x**2) * (1.2 - 0.4 * x)
    pts = np.c_[chord / 2 * x, camber * chord * (1 - x**2) - np.sign(np.sin(th)) * half]
    return pts[::-1] if _area(pts) < 0 else pts


def _area(p):
    return 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])


REF = bs.interpolate_closed(_airfoil())
REF_FEATURES = SimpleNamespace(le_center=[-20.0, 0.0], te_center=[20.0, 0.0])


def _motion(angle_deg, shift):
    return rotation_matrix(math.radians(angle_deg)), np.asarray(shift, dtype=float)


def _gapped(fraction=0.3, start=0.55, n=240):
    """Parameters of n samples round the reference without a stretch of ``fraction`` of them."""
    u = np.arange(n) / n
    return u[~((u >= start) & (u < start + fraction))]


def _motion_error(reg: Registration, rotation, translation, curve=REF) -> float:
    """Largest distance between the recovered and the true image of the curve's points (mm)."""
    x = curve(np.linspace(0, 1, 500, endpoint=False))
    return float(np.abs(reg.apply(x) - (x @ rotation.T + translation)).max())


# --- precise registration -----------------------------------------------------------------------


def test_exact_data_recovers_known_motion_to_1e9():
    rotation, translation = _motion(17.0, [3.5, -2.0])
    q = REF(np.arange(200) / 200) @ rotation.T + translation
    reg = precise_register(REF, q, R0=rotation_matrix(math.radians(12.0)), T0=translation + 1.0)
    assert reg.converged and reg.iterations < 15  # Gauss-Newton: quadratic convergence
    assert _motion_error(reg, rotation, translation) < 1e-9  # the requirement
    assert reg.rms < 1e-10  # exact data: round-off


@pytest.mark.parametrize("d_angle", [-10.0, 10.0])
@pytest.mark.parametrize("d_shift", [(-2.0, 2.0), (2.0, -2.0), (2.0, 2.0)])
def test_gap_of_30_percent_recovers_from_perturbed_starts(d_angle, d_shift):
    rotation, translation = _motion(-8.0, [1.0, 4.0])
    q = REF(_gapped(0.3)) @ rotation.T + translation
    reg = precise_register(
        REF, q, R0=rotation_matrix(math.radians(-8.0 + d_angle)), T0=translation + d_shift
    )
    assert reg.converged
    assert _motion_error(reg, rotation, translation) < 1e-9  # not luck: every corner of the box


def test_point_to_point_is_the_slow_paper_loop():
    rotation, translation = _motion(3.0, [0.5, -0.3])
    q = REF(_gapped(0.3)) @ rotation.T + translation
    start = dict(R0=rotation_matrix(math.radians(4.0)), T0=translation + [0.2, 0.1])
    p2p = precise_register(REF, q, method=IcpMethod.POINT_TO_POINT, **start)
    p2l = precise_register(REF, q, method="point-to-line", **start)
    # both reduce the error, point-to-point linearly (it slides along the flat sides)
    assert _motion_error(p2p, rotation, translation) < 1e-2
    assert _motion_error(p2l, rotation, translation) < 1e-9
    assert p2l.iterations < p2p.iterations


def test_noise_gives_rms_at_the_noise_level():
    rng = np.random.default_rng(5)
    rotation, translation = _motion(25.0, [-4.0, 1.0])
    u = _gapped(0.3)
    q = REF(u) @ rotation.T + translation
    normal = REF(u, 1) @ rotation.T
    normal = np.c_[normal[:, 1], -normal[:, 0]] / np.linalg.norm(normal, axis=1, keepdims=True)
    q += rng.normal(0, 1e-3, len(u))[:, None] * normal  # 1 µm along the normal, as the CMM
    reg = precise_register(REF, q, R0=rotation_matrix(math.radians(20.0)), T0=translation)
    assert 0.7e-3 < reg.rms < 1.3e-3
    assert _motion_error(reg, rotation, translation) < 5e-4  # far below the noise on any point


def test_trimmed_icp_ignores_outliers():
    rotation, translation = _motion(5.0, [1.0, 1.0])
    q = REF(np.arange(120) / 120) @ rotation.T + translation
    q[::20] += 0.5  # six damaged points
    plain = precise_register(REF, q, R0=rotation, T0=translation)
    trimmed = precise_register(REF, q, R0=rotation, T0=translation, trim=0.1)
    assert _motion_error(trimmed, rotation, translation) < 1e-9
    assert _motion_error(plain, rotation, translation) > 1e-3


def test_registration_result_is_frozen_and_moves_curves_keeping_knots():
    rotation, translation = _motion(30.0, [1.0, 2.0])
    reg = Registration(rotation, translation, 0.0, 0, True)
    with pytest.raises(ValueError):
        reg.rotation[0, 0] = 2.0
    moved = reg.apply_curve(REF)
    assert np.array_equal(moved.t, REF.t)
    u = np.linspace(0, 1, 50, endpoint=False)
    assert np.allclose(moved(u), REF(u) @ rotation.T + translation, atol=1e-12)
    assert np.allclose(reg.apply_inverse(reg.apply(REF(u))), REF(u), atol=1e-12)
    assert abs(reg.angle_deg - 30.0) < 1e-12


def test_inputs_are_not_modified():
    q = REF(_gapped(0.3)) + [1.0, 0.0]
    before = q.copy()
    precise_register(REF, q)
    register(REF, REF_FEATURES, q, REF_FEATURES)
    assert np.array_equal(q, before)


def test_bad_input_is_rejected():
    with pytest.raises(InputError, match="shape"):
        precise_register(REF, np.zeros((5, 3)))
    with pytest.raises(InputError, match="at least 3"):
        precise_register(REF, np.zeros((2, 2)))
    with pytest.raises(InputError, match="trim"):
        precise_register(REF, REF(np.arange(10) / 10), trim=0.7)
    with pytest.raises(InputError, match="rotation"):
        precise_register(REF, REF(np.arange(10) / 10), R0=np.diag([1.0, -1.0]))


# --- coarse registration -----------------------------------------------------------------------


def test_coarse_rotation_from_o1o2_about_the_centroids():
    rotation, translation = _motion(40.0, [5.0, -1.0])
    le, te = np.array([-20.0, 0.0]), np.array([20.0, 0.0])
    mea = SimpleNamespace(le_center=rotation @ le + translation, te_center=rotation @ te + translation)
    g = np.array([1.0, 2.0])
    r, t, pairs = coarse_register(REF_FEATURES, mea, g, rotation @ g + translation)
    assert pairs == ("o1o2",)
    assert np.allclose(r, rotation, atol=1e-12) and np.allclose(t, translation, atol=1e-12)


def test_chord_direction_is_not_counted_twice_and_only_replaces_missing_centres():
    ref = SimpleNamespace(le_center=[0, 0], te_center=[1, 0], chord_direction=[1, 0])
    mea = SimpleNamespace(le_center=[0, 0], te_center=[0, 1], chord_direction=[0, 1])
    assert coarse_register(ref, mea, [0, 0], [0, 0])[2] == ("o1o2",)
    mea.te_center = None  # the trailing edge lies in the defect
    r, _, pairs = coarse_register(ref, mea, [0, 0], [0, 0])
    assert pairs == ("chord",) and np.allclose(r, rotation_matrix(math.pi / 2))


def test_pairs_are_averaged_on_the_circle_with_weights_and_axis_sign():
    a = math.radians(10.0)
    ref = SimpleNamespace(le_center=[0, 0], te_center=[1, 0], max_thickness_direction=[0, 1])
    # the thickness direction turned by 20 degrees and given with the other sign (an axis)
    b = math.radians(20.0)
    mea = SimpleNamespace(le_center=[0, 0], te_center=[math.cos(a), math.sin(a)],
                          max_thickness_direction=[math.sin(b), -math.cos(b)])
    r, _, pairs = coarse_register(ref, mea, [0, 0], [0, 0])
    assert pairs == ("o1o2", "max_thickness")
    expected = math.atan2(math.sin(a) + 0.25 * math.sin(b), math.cos(a) + 0.25 * math.cos(b))
    assert abs(math.atan2(r[1, 0], r[0, 0]) - expected) < 1e-12


def test_no_direction_pair_refuses_the_section():
    empty = SimpleNamespace(le_center=None, te_center=None, chord_direction=None,
                            max_thickness_direction=None)
    with pytest.raises(RegistrationError, match="not repaired") as info:
        coarse_register(REF_FEATURES, empty, [0, 0], [0, 0])
    assert "\n" not in str(info.value)  # one clear line
    with pytest.raises(RegistrationError):
        register(REF, REF_FEATURES, REF(np.arange(50) / 50), empty)


@pytest.mark.parametrize("start", [0.1, 0.35, 0.6, 0.85])
def test_gap_biases_the_centroid_and_the_matched_part_removes_it(start):
    """Measured: a 30 % gap moves the point centroid by 1.5-5.3 mm; the matched part does not."""
    rotation, translation = _motion(12.0, [2.0, -3.0])
    q = REF(_gapped(0.3, start=start)) @ rotation.T + translation
    naive_t = q.mean(axis=0) - rotation @ curve_centroid(REF)
    assert np.linalg.norm(naive_t - translation) > 1.0  # the paper's centroids
    robust_t = matched_translation(REF, q, rotation, naive_t)
    assert np.linalg.norm(robust_t - translation) < 1e-9  # exact with the right rotation
    # with a feature rotation 1 degree off, the translation is off by the turn about the wrong
    # centre only: 0.12-0.23 mm, well inside the precise step's basin (+-2 mm tested above)
    wrong = rotation_matrix(math.radians(13.0))
    t1 = matched_translation(REF, q, wrong, q.mean(axis=0) - wrong @ curve_centroid(REF))
    assert np.linalg.norm(t1 - translation) < 0.3


def test_register_end_to_end_with_biased_features_and_a_gap():
    rotation, translation = _motion(-15.0, [6.0, 2.0])
    q = REF(_gapped(0.3, start=0.1)) @ rotation.T + translation
    rng = np.random.default_rng(0)
    # features of a defective section are off by a few tenths of a millimetre
    mea = SimpleNamespace(
        le_center=rotation @ [-20.0, 0.0] + translation + rng.normal(0, 0.3, 2),
        te_center=rotation @ [20.0, 0.0] + translation + rng.normal(0, 0.3, 2),
    )
    reg = register(REF, REF_FEATURES, q, mea, tol=Tolerances())
    assert reg.coarse_pairs == ("o1o2",)
    assert abs(reg.coarse_rotation_deg + 15.0) < 2.0
    assert reg.converged and _motion_error(reg, rotation, translation) < 1e-9


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-180.0, 180.0),
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
    st.floats(0.0, 0.35),
    st.floats(0.0, 1.0),
)
def test_property_register_recovers_any_rigid_motion(angle, tx, ty, gap, start):
    rotation, translation = _motion(angle, [tx, ty])
    q = REF(_gapped(gap, start=start)) @ rotation.T + translation
    mea = SimpleNamespace(le_center=rotation @ [-20.0, 0.0] + translation,
                          te_center=rotation @ [20.0, 0.0] + translation)
    reg = register(REF, REF_FEATURES, q, mea)
    assert _motion_error(reg, rotation, translation) < 1e-8


def test_synthetic_preset_sections_register():
    synth = pytest.importorskip("bladerepair.synth")
    blade = synth.preset("turbine")
    s1, s2 = blade.section(25.0), blade.section(30.0)
    ref = bs.interpolate_closed(s1.point2d(s1.sample(80)))
    u = s2.sample(80)
    q = s2.point2d(u[(u < 0.2) | (u > 0.45)])  # a gap over a quarter of the section
    f1, f2 = s1.features(), s2.features()
    reg = register(ref, f1, q, f2)
    # the sections differ in shape (chord, camber): the rms is their shape difference
    assert reg.converged and reg.rms < 0.3
    assert abs(reg.angle_deg - (f2.stagger_deg - f1.stagger_deg)) < 1.0
