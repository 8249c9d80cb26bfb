"""The blade frame (bladerepair.section.Frame).

These live under tests/io because the reader is their first user; they belong with the Section
tests once tests/test_section.py exists.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bladerepair.section import Frame


def assert_right_handed(frame: Frame) -> None:
    basis = frame.matrix
    np.testing.assert_allclose(
        basis @ basis.T, np.eye(3), atol=1e-14
    )  # round-off of a few products
    np.testing.assert_allclose(np.cross(frame.e1, frame.e2), frame.axis, atol=1e-14)


def test_plus_z_is_the_global_frame():
    frame = Frame.from_axis((0, 0, 1))
    assert frame.e1.tolist() == [1.0, 0.0, 0.0]
    assert frame.e2.tolist() == [0.0, 1.0, 0.0]
    assert frame.axis.tolist() == [0.0, 0.0, 1.0]
    assert Frame.from_axis() == frame


@pytest.mark.parametrize(
    ("axis", "e1", "e2"),
    [
        ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
        ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
        ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
        ((0, 0, 7), (1, 0, 0), (0, 1, 0)),  # the length does not matter
    ],
)
def test_documented_axes(axis, e1, e2):
    frame = Frame.from_axis(axis)
    np.testing.assert_allclose(frame.e1, e1, atol=1e-15)
    np.testing.assert_allclose(frame.e2, e2, atol=1e-15)
    assert_right_handed(frame)


def test_random_axes_give_right_handed_frames():
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(500, 3))
    axes[:5] = [
        [1e-12, 0, -1],
        [0, 1e-9, -1],
        [1e-300, 0, 1],
        [1, 1, 0],
        [-1, 0, 1e-17],
    ]  # near -z, tiny tilts
    for axis in axes:
        frame = Frame.from_axis(axis)
        assert_right_handed(frame)
        np.testing.assert_allclose(frame.axis, axis / np.linalg.norm(axis), atol=1e-15)


def test_small_tilt_from_z_gives_small_change():
    # continuity: a 1e-4 rad tilt moves the in-plane axes by about 1e-4, never a quarter turn
    for direction in ([1, 0], [0, 1], [1, 1], [-1, 0.3]):
        tilt = 1e-4 * np.array([*direction, 0.0]) / np.linalg.norm(direction)
        frame = Frame.from_axis(np.array([0.0, 0.0, 1.0]) + tilt)
        assert np.linalg.norm(frame.e1 - [1, 0, 0]) < 2e-4
        assert np.linalg.norm(frame.e2 - [0, 1, 0]) < 2e-4


def test_plane_round_trip():
    rng = np.random.default_rng(1)
    frame = Frame.from_axis(rng.normal(size=3))
    points = rng.normal(size=(50, 3)) * 100.0
    uv, height = frame.to_plane(points)
    assert uv.shape == (50, 2) and height.shape == (50,)
    np.testing.assert_allclose(frame.to_3d(uv, height), points, atol=1e-12)  # 100 mm * a few eps
    one = frame.to_3d(uv, 5.0)
    np.testing.assert_allclose(one @ frame.axis, 5.0, atol=1e-12)
    vectors = frame.to_3d_vectors(uv)
    np.testing.assert_allclose(vectors @ frame.axis, 0.0, atol=1e-12)
    np.testing.assert_allclose(frame.to_plane(vectors)[0], uv, atol=1e-12)


def test_frame_is_immutable():
    frame = Frame.from_axis((0, 1, 1))
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.axis = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        frame.e1[0] = 2.0
    assert hash(frame) == hash(Frame.from_axis((0, 2, 2)))


def test_constructor_copies_its_input():
    e1 = np.array([1.0, 0.0, 0.0])
    frame = Frame(axis=(0, 0, 1), e1=e1, e2=(0, 1, 0))
    e1[0] = 5.0
    assert frame.e1[0] == 1.0
    assert e1.flags.writeable


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"axis": (0, 0, 1), "e1": (1, 0, 0), "e2": (0, -1, 0)}, "right-handed"),
        ({"axis": (0, 0, 1), "e1": (1, 1, 0), "e2": (0, 1, 0)}, "orthonormal"),
        ({"axis": (0, 0, 1), "e1": (1, 0), "e2": (0, 1, 0)}, "3 finite numbers"),
        ({"axis": (0, 0, np.nan), "e1": (1, 0, 0), "e2": (0, 1, 0)}, "3 finite numbers"),
    ],
)
def test_bad_frames_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Frame(**kwargs)


@pytest.mark.parametrize("axis", [(0, 0, 0), (0, 1), (np.inf, 0, 0)])
def test_from_axis_refuses_non_directions(axis):
    with pytest.raises(ValueError):
        Frame.from_axis(axis)


def test_shape_errors_name_the_argument():
    frame = Frame.from_axis()
    with pytest.raises(ValueError, match="points3"):
        frame.to_plane(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="height"):
        frame.to_3d(np.zeros((4, 2)), np.zeros(3))
