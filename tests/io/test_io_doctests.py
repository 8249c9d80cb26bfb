"""The Examples in the docstrings of the io modules and the Frame run as tests."""

from __future__ import annotations

import doctest

import pytest

import bladerepair.io.atomic
import bladerepair.io.measurement
import bladerepair.section


@pytest.mark.parametrize(
    "module",
    [bladerepair.io.atomic, bladerepair.io.measurement, bladerepair.section],
    ids=lambda m: m.__name__,
)
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0
