"""Writers of the repair's section outputs: ``sections.csv``, ``sections.json``, ``summary.json``.

The formats are fixed by the interface contract (section 2); this module is the only place that
knows them. Every file is written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from bladerepair.features import Features, sections_features
from bladerepair.io.atomic import atomic_write, atomic_write_json, json_safe

__all__ = ["sections_document", "summary_document", "write_sections_csv"]

_POINT_FEATURES = ("le_center", "te_center", "max_thickness_center", "centroid")
_VECTOR_FEATURES = ("chord_direction", "max_thickness_direction")
CONTRACT_FEATURES = (
    "le_center", "le_radius", "te_center", "te_radius", "chord_length", "chord_direction",
    "max_thickness", "max_thickness_center", "stagger_deg",
)


def points_block(section_id: int, status: str, points3: np.ndarray) -> str:
    """CSV rows ``section,status,x,y,z`` for one section; 1e-10 mm resolution.

    One ``%`` over the whole block (what ``np.savetxt`` does row by row in Python, the same
    text, 8x faster)."""
    p = np.asarray(points3, dtype=np.float64).reshape(-1, 3)
    row = f"{int(section_id)},{status.replace('%', '%%')},%.10f,%.10f,%.10f\n"
    return (row * len(p)) % tuple(p.ravel().tolist())


def write_sections_csv(path, result, *, samples: int = 400, protected=()) -> None:
    """``section,status,x,y,z``: ``samples`` points in order along each final section curve."""
    buf = io.StringIO()
    buf.write("section,status,x,y,z\n")
    for rep in result.sections:
        pts2 = rep.section.sample(samples)
        pts3 = result.frame.to_3d(pts2, rep.height)
        buf.write(points_block(rep.section_id, rep.status, pts3))
    with atomic_write(Path(path), "w", protected=protected) as fh:
        fh.write(buf.getvalue())


def _features_3d(features: Features, frame, height: float) -> dict:
    """The contract's features, the centroid, area and thickness direction of a section, points
    and directions mapped into 3D, ``None`` kept."""
    out = {key: getattr(features, key)
           for key in CONTRACT_FEATURES + ("centroid", "area", "max_thickness_direction")}
    points = [key for key in _POINT_FEATURES if out[key] is not None]
    vectors = [key for key in _VECTOR_FEATURES if out[key] is not None]
    if points:
        p3 = frame.to_3d(np.array([out[key] for key in points]), height)
        out.update(zip(points, p3, strict=True))
    if vectors:
        v3 = frame.to_3d_vectors(np.array([out[key] for key in vectors]))
        out.update(zip(vectors, v3, strict=True))
    return out


def sections_document(result) -> dict:
    """The ``sections.json`` document (contract section 2)."""
    sections = []
    features = sections_features([rep.section for rep in result.sections])  # disc scans at once
    for rep, feat in zip(result.sections, features, strict=True):
        splines = [rep.section.part(name) for name in rep.section.part_names]
        # every part's control points into 3D at once
        ends = np.cumsum([len(spline.c) for spline in splines])[:-1]
        control = np.split(result.frame.to_3d(np.concatenate([spline.c for spline in splines]),
                                              rep.height), ends)
        parts = [{"name": name, "degree": int(spline.k), "knots": spline.t, "control_points": c}
                 for name, spline, c in zip(rep.section.part_names, splines, control, strict=True)]
        sections.append({
            "section": rep.section_id,
            "status": rep.status,
            "height": rep.height,
            "parts": parts,
            "features": _features_3d(feat, result.frame, rep.height),
        })
    return json_safe({"units": "mm", "sections": sections})


def summary_document(result, *, timings: dict | None = None, extra: dict | None = None) -> dict:
    """The ``summary.json`` document: numbers per section and wall time per stage."""
    rows = []
    for rep in result.sections:
        d = rep.density
        rows.append({
            "section": rep.section_id,
            "status": rep.status,
            "height": rep.height,
            "n_points": int(len(rep.measured)),
            "reference": rep.reference_id,
            "registration_rms": rep.registration_rms,
            "max_residual": rep.max_residual,
            "deformation_iterations": rep.iterations,
            "uncertainty": rep.uncertainty,
            "method": rep.method,
            "references": list(rep.references),
            "density": None if d is None else {
                "part": rep.defect_part,
                "l": d.length,
                "l0": d.defect_width,
                "m": rep.density_points,
                "m_min": d.m_min,
                "m_max": d.m_max,
                "verdict": d.verdict(rep.density_points),
            },
        })
    doc = {
        "units": "mm",
        "deformation_mode": str(result.mode),
        "status_detected": result.status_detected,
        "n_sections": len(result.sections),
        "n_repaired": len(result.repaired),
        "messages": list(result.messages),
        "sections": rows,
        "timings": dict(result.timings, **(timings or {})),
    }
    if extra:
        doc.update(extra)
    return json_safe(doc)


def write_json(path, document: dict, *, protected=()) -> None:
    """Write a JSON document atomically."""
    atomic_write_json(Path(path), document, protected=protected)
