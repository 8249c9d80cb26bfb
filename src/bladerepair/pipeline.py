"""The whole job on one measurement file: read, repair, write, loft, export, report.

The command-line subcommands (``repair``, ``demo``, ``batch``) are thin wrappers of
:func:`run_repair`; a notebook user can call it too, or take the steps one by one
(``read_measurements`` -> ``repair_blade`` -> ``loft`` -> ``write_step``).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from bladerepair.checks import check_measurement, check_result, collect_warnings
from bladerepair.errors import InputError
from bladerepair.io.atomic import atomic_write, staged_outputs
from bladerepair.io.measurement import read_measurements
from bladerepair.io.sections import (
    points_block,
    sections_document,
    summary_document,
    write_json,
    write_sections_csv,
)
from bladerepair.repair import RepairResult, repair_blade

__all__ = ["RepairRun", "run_repair", "write_measured_points"]

#: Every file of a repair's output set (contract section 2). A run that does not write one of them
#: (no surface, no report) removes the previous run's copy when it commits its own files, so that
#: the folder never mixes two runs' outputs.
REPAIR_OUTPUTS = ("sections.csv", "sections.json", "points.csv", "surface.step", "surface.igs",
                  "surface.stl", "summary.json", "report.html")


@dataclass(frozen=True)
class RepairRun:
    """What :func:`run_repair` made.

    Attributes
    ----------
    result : RepairResult
    surface : BladeSurface or None
        The lofted surface (None with ``surface=False``).
    out_dir : Path
    timings : dict
        Wall time per stage (s), read to report.
    files : tuple of Path
        The files written.
    warnings : tuple of str
        The warnings of the run, one line each (also in ``summary.json``), and its notes.
    notes : tuple of str
        What the run could not check, one line each (the points where a gross outlier may not
        be found: :attr:`bladerepair.checks.InputChecks.unchecked_note`); also in the warnings
        of ``summary.json``.
    """

    result: RepairResult
    surface: object
    out_dir: Path
    timings: dict = field(default_factory=dict)
    files: tuple = ()
    warnings: tuple = ()
    notes: tuple = ()


def write_measured_points(path: Path, result: RepairResult, *, protected=()) -> None:
    """``points.csv``: the measured points as used (ordered, probe-compensated), in 3D."""
    text = "section,status,x,y,z\n" + "".join(
        points_block(rep.section_id, rep.status, result.frame.to_3d(rep.measured, rep.height))
        for rep in result.sections)
    with atomic_write(path, "w", protected=protected) as fh:
        fh.write(text)


def _progress_bar(total: int, quiet: bool, desc: str):
    if quiet or total == 0:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="section", file=sys.stderr, leave=False,
               disable=not sys.stderr.isatty())
    return bar, (lambda done: bar.update(done - bar.n))


def run_repair(
    measured: Path,
    out_dir: Path,
    *,
    samples: int = 400,
    mode: str | None = None,
    two_way: bool = True,
    stack_axis="0,0,1",
    probe_radius: float | None = None,
    surface: bool = True,
    report: bool = True,
    quiet: bool = True,
    drop_outliers: bool = False,
) -> RepairRun:
    """Repair ``measured`` into ``out_dir`` (contract section 2).

    Parameters
    ----------
    measured : Path
        The measurement CSV (contract section 1). Never modified.
    out_dir : Path
        Output folder, created if needed. Every output is staged in a hidden folder of it and all
        are renamed into place together at the end (:func:`bladerepair.io.atomic.staged_outputs`):
        an exception, SIGINT or SIGTERM before then leaves the previous outputs unchanged.
    samples : int
        Points per section in ``sections.csv``.
    mode : str, optional
        Deformation mode; default :data:`bladerepair.deformation.DEFAULT_MODE`.
    two_way : bool
        Repair bands bounded on both sides from both ends.
    stack_axis : str or (3,) float
    probe_radius : float, optional
        Compensate a probe of this radius along the file's ``nx,ny,nz``.
    surface : bool
        Loft and write ``surface.step``, ``surface.igs``, ``surface.stl``.
    report : bool
        Write ``report.html``.
    quiet : bool
        No progress bar.
    drop_outliers : bool
        Leave the gross outliers (:mod:`bladerepair.outliers`) out of the repair; without it they
        are only reported (warnings, ``summary.json``).

    Warns
    -----
    InputWarning
        One line each: the reader's (ignored columns), the input checks' (units, each outlier;
        :func:`bladerepair.checks.check_measurement`). They and the repair's messages are also
        written to ``summary.json`` under ``warnings``.
    """
    from bladerepair.deformation import DEFAULT_MODE

    measured = Path(measured)
    out_dir = Path(out_dir)
    protected = (measured,)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    with collect_warnings() as noted:  # the reader's and the checks' warnings, for summary.json
        measurement = read_measurements(measured, stack_axis=stack_axis)
        if probe_radius is not None:
            measurement = measurement.compensated(probe_radius)
        timings["read"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        measurement, checked = check_measurement(measurement, drop_outliers=drop_outliers)
        timings["check"] = time.perf_counter() - t0
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {out_dir}: exists and is not a folder")
    names = ["sections.csv", "sections.json", "points.csv"]
    names += ["surface.step", "surface.igs", "surface.stl"] if surface else []
    names += ["summary.json"] + (["report.html"] if report else [])
    # Every output is staged in a hidden folder of out_dir and all are committed together at the
    # end (io.atomic.staged_outputs): an exception or a signal before then leaves out_dir as it
    # was, and an input named like an output is refused here, before any work.
    with staged_outputs(out_dir, names=names, protected=protected,
                        supersedes=REPAIR_OUTPUTS) as outputs:
        n_defective = sum(1 for s in measurement.status if s == "defective") or measurement.n_sections
        bar, progress = _progress_bar(n_defective, quiet, "repair")
        try:
            result = repair_blade(measurement, mode=mode or DEFAULT_MODE, two_way=two_way,
                                  progress=progress)
        finally:
            if bar is not None:
                bar.close()
        timings.update(result.timings)
        check_result(result, measurement)  # a section curve crossing itself, a defect too wide
        outputs.checkpoint("after_repair")

        t0 = time.perf_counter()
        files = [out_dir / "sections.csv", out_dir / "sections.json", out_dir / "points.csv"]
        write_sections_csv(outputs.path("sections.csv"), result, samples=samples,
                           protected=protected)
        write_json(outputs.path("sections.json"), sections_document(result), protected=protected)
        write_measured_points(outputs.path("points.csv"), result, protected=protected)
        timings["write_sections"] = time.perf_counter() - t0
        outputs.checkpoint("after_sections")

        lofted = None
        if surface:
            from bladerepair.io.cad import write_iges, write_step, write_stl
            from bladerepair.surface import loft

            t0 = time.perf_counter()
            try:
                lofted = loft([rep.section for rep in result.sections], result.frame,
                              section_ids=[rep.section_id for rep in result.sections])
            except InputError as error:  # the loft's sections are the file's: name it
                raise InputError(f"{measured}: {error}") from None
            timings["loft"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            for name, writer in (("surface.step", write_step), ("surface.igs", write_iges),
                                 ("surface.stl", write_stl)):
                writer(lofted, outputs.path(name), protected=protected)
                files.append(out_dir / name)
            timings["export"] = time.perf_counter() - t0
            outputs.checkpoint("after_export")

        notes = () if checked.unchecked_note is None else (checked.unchecked_note,)
        said = (*noted, *(f"{measured}: {m}" for m in result.messages), *notes)
        summary = summary_document(result, timings=timings, extra={
            "input": str(measured), "n_points": int(sum(len(p) for p in measurement.points)),
            "probe_radius": probe_radius,
            "warnings": list(said),
            "outliers": checked.to_dict(),
        })
        write_json(outputs.path("summary.json"), summary, protected=protected)
        files.append(out_dir / "summary.json")
        if report:
            try:
                from bladerepair.report import write_report
            except ImportError:  # the report module is optional until it lands
                write_report = None
            if write_report is not None:
                t0 = time.perf_counter()
                # the report reads the run's files: those staged, not the previous ones
                write_report(outputs.staging, surface=lofted, protected=protected)
                timings["report"] = time.perf_counter() - t0
                files.append(out_dir / "report.html")
        outputs.checkpoint("before_commit")
    return RepairRun(result=result, surface=lofted, out_dir=out_dir, timings=timings,
                     files=tuple(files),
                     warnings=said, notes=notes)
