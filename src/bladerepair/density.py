"""The point-density criterion of Lyu et al. (2017), section 4.

A measured point constrains the curve through the k + 1 control points around it, and each of these
shapes k knot spans either side: moving the curve at one point changes 2k spans. For the deformation
that starts at the last sound point beside a defect of width l0 to reach across it, those 2k spans,
each l / (m - 1) long when m points are taken at equal spacing on a part of length l, must cover l0:

    2k l / (m - 1) >= l0    =>    m <= m_max = 2k l / l0 + 1            (paper Eqs. 7-8)

Too few points lose accuracy on the sound part, so the paper asks for at least half of that:
m >= m_min = m_max / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bladerepair.errors import InputError

__all__ = ["DensityBounds", "point_bounds"]


@dataclass(frozen=True, slots=True)
class DensityBounds:
    """The point-count window of one section part.

    Attributes
    ----------
    length : float
        Arc length l of the part that carries the defect (mm).
    defect_width : float
        Width l0 of the defect along the section (mm).
    degree : int
        Degree k of the B-spline.
    m_max : float
        2 k l / l0 + 1, the largest point count whose deformation still spans the defect.
    m_min : float
        m_max / 2.
    """

    length: float
    defect_width: float
    degree: int
    m_max: float
    m_min: float

    @property
    def m_min_int(self) -> int:
        """Smallest whole point count that obeys the criterion."""
        return math.ceil(self.m_min - 1e-9)

    @property
    def m_max_int(self) -> int:
        """Largest whole point count that obeys the criterion."""
        return math.floor(self.m_max + 1e-9)

    def verdict(self, m: int) -> str:
        """'ok', 'too few' or 'too many' for a part measured with m points."""
        if m < self.m_min - 1e-9:
            return "too few"
        if m > self.m_max + 1e-9:
            return "too many"
        return "ok"


def point_bounds(length: float, defect_width: float, degree: int = 5) -> DensityBounds:
    """Point-count window for a part of length ``length`` with a defect ``defect_width`` wide.

    Parameters
    ----------
    length : float
        Arc length l of the part (mm), > 0.
    defect_width : float
        Width l0 of the defect along the part (mm), > 0.
    degree : int
        B-spline degree k (5 in the paper).

    Returns
    -------
    DensityBounds

    References
    ----------
    Lyu et al. (2017), section 4, Eqs. 7-8.

    Examples
    --------
    The paper's example, l / l0 = 3.5 with k = 5, gives m in [18, 36]:

    >>> b = point_bounds(35.0, 10.0)
    >>> (b.m_min, b.m_max)
    (18.0, 36.0)
    """
    if not (length > 0 and math.isfinite(length)):
        raise InputError(f"part length must be a positive number of mm, got {length!r}")
    if not (defect_width > 0 and math.isfinite(defect_width)):
        raise InputError(f"defect width l0 must be a positive number of mm, got {defect_width!r}")
    if degree < 1:
        raise InputError(f"degree must be at least 1, got {degree!r}")
    m_max = 2.0 * degree * length / defect_width + 1.0
    return DensityBounds(length, defect_width, degree, m_max, m_max / 2.0)
