"""bladerepair: repair the 3D model of a damaged blade from contact (CMM) measurements.

The method is that of Lyu et al. (2017): interpolate each measured cross-section with a quintic
B-spline, register the intact neighbouring section to the sound points of a damaged one, deform
it through them, repeat section by section and loft the result.

Modules, in pipeline order
--------------------------
bspline       quintic interpolation with end conditions, projection, Greville nodes
section       the closed four-part ``Section``
features      LE/TE arcs, chord, maximum thickness, camber line
density       the point-density criterion and the measurement plan
registration  coarse (features) and precise (ICP) registration
deformation   the control-point deformation modes
repair        the section-by-section driver
surface       lofting and surface sampling
evaluation    normal deviation and error statistics
synth         synthetic blades with exact ground truth, defects, a simulated CMM
io            measurement CSV, sections, STEP/IGES/STL
report        figures and the HTML report
cli           the ``bladerepair`` command
"""

from __future__ import annotations

from bladerepair.errors import (
    BladeRepairError,
    ExportError,
    FitError,
    InputError,
    RegistrationError,
)
from bladerepair.tolerances import Tolerances

__version__ = "0.1.0"

__all__ = [
    "BladeRepairError",
    "ExportError",
    "FitError",
    "InputError",
    "RegistrationError",
    "Tolerances",
    "__version__",
]
