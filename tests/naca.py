"""NACA 4-digit sections for tests: shapes no ``bladerepair.synth`` preset resembles."""

from __future__ import annotations

import numpy as np


def naca_sides(x, t: float, camber: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) points at chord fractions ``x`` of a NACA 4-digit thickness ``t`` on a
    parabolic camber line of height ``camber``, chord 1, with the series' open (flat, blunt)
    trailing edge: its sqrt(x) nose is no circle, and its trailing edge no arc."""
    x = np.asarray(x, dtype=np.float64)
    yt = 5 * t * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1015 * x**4)
    yc = camber * (1 - (2 * x - 1) ** 2)
    return np.c_[x, yc - yt], np.c_[x, yc + yt]
