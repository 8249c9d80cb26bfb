"""Synthetic blades with exact ground truth, surface defects and a simulated CMM.

blade    ``SyntheticBlade`` (parametric twisted blade), ``SyntheticSection`` (one exact closed
         section: points, tangents, outward normals, arc length, projection, features), presets
defect   ``Defect``: a damaged patch bounded in height and along one side or the leading edge
cmm      ``measure`` (the simulated CMM) and ``simulate_to_files`` (``bladerepair simulate``)

Examples
--------
>>> from bladerepair.synth import Defect, measure, preset
>>> blade = preset("compressor")
>>> heights = blade.heights(5)
>>> defect = Defect("suction", 0.5, 9.0, sections=(2, 3))
>>> m = measure(blade, heights, points_per_part="density", defect=defect, rng=0)
>>> m.section_status
('intact', 'defective', 'defective', 'intact', 'intact')
"""

from __future__ import annotations

from bladerepair.synth.blade import (
    PART_NAMES,
    PRESETS,
    SectionFeatures,
    SectionParameters,
    SyntheticBlade,
    SyntheticSection,
    preset,
)
from bladerepair.synth.cmm import (
    DEFAULT_POINTS_PER_PART,
    SectionPlan,
    SimulatedMeasurement,
    SimulationFiles,
    measure,
    plan_section,
    simulate_to_files,
)
from bladerepair.synth.defect import Defect, DefectSide

__all__ = [
    "DEFAULT_POINTS_PER_PART",
    "PART_NAMES",
    "PRESETS",
    "Defect",
    "DefectSide",
    "SectionFeatures",
    "SectionParameters",
    "SectionPlan",
    "SimulatedMeasurement",
    "SimulationFiles",
    "SyntheticBlade",
    "SyntheticSection",
    "measure",
    "plan_section",
    "preset",
    "simulate_to_files",
]
