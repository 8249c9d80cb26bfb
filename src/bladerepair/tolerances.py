"""Numerical tolerances, each with its reason.

They are passed in (``tol=Tolerances()``), never read from global state, so that a caller can
tighten one for a test without touching the others.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Tolerances of the method, in mm unless stated.

    Attributes
    ----------
    planarity : float
        Largest distance of a measured point from its section plane. A CMM section is probed at one
        height; 0.05 mm allows for fixture tilt while rejecting a file whose sections were mixed up.
    duplicate : float
        Two points of one section closer than this are duplicates: 1e-6 mm is far below any probe
        spacing (0.1 mm and more) and far above round-off.
    repeat : float
        Two points of one section closer than this fraction of the distance to the third-nearest
        point are one place probed twice and are read as one, at their mean (a fraction, not mm):
        points a few probe-noise widths apart cannot be put in order round the section, and the
        curve through both in the wrong order loops (measured: at 5 µm noise, pairs 3-9 µm apart in
        0.4 mm spacing failed three of three repairs). 0.05 leaves any evenly spaced run alone
        (there the ratio is about 1/2).
    projection : float
        Newton closest-point iterations stop when the parameter step moves the foot less than this.
        Well below the 1e-4 mm of the finest accuracy we report.
    registration : float
        Precise registration stops when the RMS distance changes by less than this between
        iterations (mm). The probe noise is 1e-3 mm; 1e-9 mm is there to reach exact data.
    deformation : float
        Largest residual of the deformed curve at a measured point: 1e-4 mm (0.1 µm), a tenth of the
        CMM's noise.
    """

    planarity: float = 0.05
    duplicate: float = 1e-6
    repeat: float = 0.05
    projection: float = 1e-10
    registration: float = 1e-9
    deformation: float = 1e-4
    registration_max_iter: int = 100
    deformation_max_iter: int = 20


DEFAULT = Tolerances()
