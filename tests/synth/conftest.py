"""Shared fixtures of the synthetic-blade tests: a few exact sections of every preset."""

from __future__ import annotations

import pytest

from bladerepair.synth import PRESETS, preset


def _cases():
    for name in PRESETS:
        blade = preset(name)
        for eta in (0.05, 0.5, 0.95):
            yield name, blade.hub_height + eta * blade.span_length


CASES = list(_cases())
IDS = [f"{name}-{h:g}" for name, h in CASES]


@pytest.fixture(scope="session")
def sections():
    """(name, height) -> SyntheticSection, built once per session."""
    return {(name, h): preset(name).section(h) for name, h in CASES}


@pytest.fixture(params=CASES, ids=IDS)
def case(request, sections):
    name, h = request.param
    return name, sections[(name, h)]
