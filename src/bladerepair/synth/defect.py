"""Surface defects of a synthetic blade: a damaged patch that yields no measured points.

A defect is bounded in height (several consecutive sections) and along the section: a stretch of
arc length ``width`` (the paper's l0) on the pressure side, the suction side, or across the leading
edge (erosion). Its position along the section is given per section, as a fraction of that
section's own side, so the patch follows the twisted blade.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from bladerepair.errors import InputError
from bladerepair.synth.blade import SyntheticSection

__all__ = ["Defect", "DefectSide"]


class DefectSide(StrEnum):
    """Where a defect lies on the section."""

    PRESSURE = "pressure"
    SUCTION = "suction"
    LEADING_EDGE = "leading_edge"


@dataclass(frozen=True, slots=True)
class Defect:
    """A damaged patch of the blade surface.

    Parameters
    ----------
    side : {"pressure", "suction", "leading_edge"}
        The part that carries the defect.
    center : float
        On a side: the defect centre as a fraction in [0, 1] of that side's arc length, measured
        from its leading-edge end towards the trailing edge (the same direction on both sides).
        On the leading edge: the centre is the leading-edge vertex (the point of the edge arc on its
        axis, psi = 0) shifted counter-clockwise by ``(center - 0.5)`` times the arc's length, so the
        default 0.5 centres the erosion on the nose.
    width : float
        Arc length l0 of the damaged stretch along each affected section (mm), > 0 and below half
        the perimeter. A wide stretch on a side may run past the side's ends into an edge arc.
    heights : (float, float), optional
        (h_lo, h_hi): the defect applies to sections with h_lo <= h <= h_hi (mm).
    sections : (int, int), optional
        (first, last): the defect applies to sections with these ids, inclusive. Give exactly one of
        ``heights`` and ``sections``.

    Raises
    ------
    InputError
        For an unknown side, a centre outside [0, 1], a width <= 0, or a bad range.

    Examples
    --------
    >>> from bladerepair.synth import preset
    >>> section = preset("compressor").section(35.0)
    >>> defect = Defect("suction", 0.5, 8.0, heights=(30.0, 40.0))
    >>> s = section.sample(1000)
    >>> hit = defect.mask(section, s)
    >>> bool(abs(hit.sum() / 1000 * section.arc_length - 8.0) < 0.2)
    True
    """

    side: DefectSide
    center: float
    width: float
    heights: tuple[float, float] | None = None
    sections: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "side", DefectSide(self.side))
        except ValueError:
            raise InputError(
                f"defect side must be one of {', '.join(s.value for s in DefectSide)}, "
                f"got {self.side!r}"
            ) from None
        center, width = float(self.center), float(self.width)
        if not (math.isfinite(center) and 0.0 <= center <= 1.0):
            raise InputError(f"defect center must be a fraction in [0, 1], got {self.center!r}")
        if not (math.isfinite(width) and width > 0.0):
            raise InputError(f"defect width must be a positive length in mm, got {self.width!r}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "width", width)
        if (self.heights is None) == (self.sections is None):
            raise InputError("a defect needs exactly one of heights=(h_lo, h_hi) and "
                             "sections=(first, last)")
        if self.heights is not None:
            lo, hi = (float(v) for v in self.heights)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise InputError(f"defect heights must be (h_lo, h_hi) with h_lo <= h_hi, "
                                 f"got {self.heights!r}")
            object.__setattr__(self, "heights", (lo, hi))
        else:
            lo, hi = self.sections
            if int(lo) != lo or int(hi) != hi or lo > hi:
                raise InputError(f"defect sections must be (first, last) integer ids with "
                                 f"first <= last, got {self.sections!r}")
            object.__setattr__(self, "sections", (int(lo), int(hi)))

    def applies(self, height: float, section_id: int | None = None) -> bool:
        """Whether the section at ``height`` (with id ``section_id``) carries this defect."""
        if self.heights is not None:
            tol = 1e-9 * max(1.0, abs(height))
            return self.heights[0] - tol <= height <= self.heights[1] + tol
        if section_id is None:
            raise InputError("this defect is given by section ids; pass the section id")
        return self.sections[0] <= section_id <= self.sections[1]

    def center_arc_length(self, section: SyntheticSection) -> float:
        """Arc length from s = 0 to the defect centre on ``section`` (mm)."""
        name = self.side.value
        if self.side is DefectSide.LEADING_EDGE:
            nose = float(section.arc_length_at([section.nose_s()])[0])
            return nose + (self.center - 0.5) * section.part_length(name)
        s0, _ = section.part_ranges[name]
        start = float(section.arc_length_at([s0])[0]) if s0 > 0 else 0.0
        length = section.part_length(name)
        # the suction side runs LE -> TE counter-clockwise, the pressure side TE -> LE
        fraction = self.center if self.side is DefectSide.SUCTION else 1.0 - self.center
        return start + fraction * length

    def interval(self, section: SyntheticSection) -> tuple[float, float]:
        """(start, end) arc length of the damaged stretch from s = 0 (mm); may wrap past 0.

        Raises
        ------
        InputError
            If the width is not below half the section's perimeter.
        """
        if self.width >= 0.5 * section.arc_length:
            raise InputError(
                f"defect width {self.width:g} mm must be below half the perimeter "
                f"({0.5 * section.arc_length:.4g} mm) of the section at height {section.height:g} mm"
            )
        c = self.center_arc_length(section)
        return c - 0.5 * self.width, c + 0.5 * self.width

    def mask(self, section: SyntheticSection, s) -> np.ndarray:
        """(N,) bool: True where s lies in the damaged stretch of ``section`` (ends included).

        This does not look at the section's height: check :meth:`applies` for that.
        """
        lo, hi = self.interval(section)
        centre = 0.5 * (lo + hi)
        perimeter = section.arc_length
        length = section.arc_length_at(s)
        offset = np.mod(length - centre + 0.5 * perimeter, perimeter) - 0.5 * perimeter
        return np.abs(offset) <= 0.5 * self.width
