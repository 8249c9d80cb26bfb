"""The point-density criterion (Lyu et al. 2017, section 4): window, verdict, recommended count."""

from __future__ import annotations

import doctest

import pytest
from hypothesis import given
from hypothesis import strategies as st

import bladerepair.density
from bladerepair.density import (
    DEFAULT_FRACTION,
    criterion_part,
    density_check,
    point_bounds,
    recommended_points,
)
from bladerepair.errors import InputError


def test_docstring_examples():
    result = doctest.testmod(bladerepair.density, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_paper_example():
    # section 7: l / l0 = 3.5 with k = 5 gives m in [18, 36]; the paper takes m = 21
    check = density_check(35.0, 10.0, 21, part="pressure")
    assert (check.bounds.m_min, check.bounds.m_max) == (18.0, 36.0)
    assert (check.bounds.m_min_int, check.bounds.m_max_int) == (18, 36)
    assert check.verdict == "ok" and check.ok
    assert check.message == ("21 points on the pressure side: within [18, 36] for a 10.0 mm defect "
                             "on a 35.0 mm side")
    assert recommended_points(35.0, 10.0) == 21
    assert DEFAULT_FRACTION == 0.15


@pytest.mark.parametrize(("m", "verdict"), [(17, "too few"), (18, "ok"), (36, "ok"),
                                            (37, "too many"), (0, "too few")])
def test_verdict_words(m, verdict):
    check = density_check(35.0, 10.0, m, part="suction")
    assert check.verdict == verdict
    assert check.ok is (verdict == "ok")
    assert check.message.startswith(f"{m} points on the suction side: {verdict if verdict != 'ok' else 'within'}")
    if verdict == "too few":
        assert "take at least 18" in check.message
    if verdict == "too many":
        assert "take at most 36" in check.message
    assert "\n" not in check.message


def test_message_wording():
    assert density_check(35.0, 10.0, 1).message.startswith("1 point: too few: take at least 18")
    edge = density_check(3.0, 0.25, 80, part="leading_edge")  # m_max = 2 * 5 * 3 / 0.25 + 1
    assert edge.message == ("80 points on the leading edge: within [61, 121] for a 0.25 mm defect "
                            "on a 3.0 mm edge arc")


@pytest.mark.parametrize("m", [-1, 2.5, True, "21"])
def test_bad_point_count(m):
    with pytest.raises(InputError, match="point count m"):
        density_check(35.0, 10.0, m)


@pytest.mark.parametrize(("length", "width"), [(0.0, 1.0), (-3.0, 1.0), (35.0, 0.0),
                                               (35.0, float("nan")), (float("inf"), 1.0)])
def test_bad_lengths(length, width):
    with pytest.raises(InputError):
        density_check(length, width, 21)
    with pytest.raises(InputError):
        recommended_points(length, width)


@pytest.mark.parametrize("fraction", [-0.1, 1.1, float("nan")])
def test_bad_fraction(fraction):
    with pytest.raises(InputError, match="fraction"):
        recommended_points(35.0, 10.0, fraction=fraction)


def test_too_wide_defect():
    # l0 = 10 l gives m_max = 2: no count of at least 3 obeys the criterion
    with pytest.raises(InputError, match="too wide"):
        recommended_points(1.0, 10.0)


def test_criterion_part():
    assert criterion_part("pressure") == "pressure"
    assert criterion_part("suction") == "suction"
    assert criterion_part("leading_edge") == "suction"  # the paper's l is the suction side
    with pytest.raises(InputError, match="defect side"):
        criterion_part("trailing_edge")


@given(length=st.floats(1.0, 500.0), ratio=st.floats(1.0, 60.0), fraction=st.floats(0.0, 1.0),
       degree=st.integers(3, 7))
def test_recommended_is_inside_the_window(length, ratio, fraction, degree):
    width = length / ratio
    m = recommended_points(length, width, fraction=fraction, degree=degree)
    bounds = point_bounds(length, width, degree)
    assert bounds.verdict(m) == "ok"
    assert density_check(length, width, m, degree).ok
    # more fraction, never fewer points
    assert recommended_points(length, width, fraction=min(1.0, fraction + 0.1), degree=degree) >= m


@given(length=st.floats(1.0, 500.0), ratio=st.floats(1.0, 60.0))
def test_window_ends(length, ratio):
    width = length / ratio
    b = point_bounds(length, width)
    assert recommended_points(length, width, fraction=0.0) == max(b.m_min_int, 3)
    assert recommended_points(length, width, fraction=1.0) == b.m_max_int
