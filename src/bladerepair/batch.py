"""Many blades at once: every measurement file of a folder, repaired (contract section 5).

:func:`run_batch` repairs each ``JOBS/*.csv`` into ``OUT/<file stem>/`` (the files of contract
section 2) and writes ``OUT/fleet.csv``, one row per input::

    file,status,sections,repaired,seconds,error
    blade_001.csv,ok,11,3,14.215,
    blade_002.csv,failed,,,0.012,"blade_002.csv: line 1: the column 'z' is missing; ..."

A file that fails does not stop the others: :func:`run_one` turns every error of one file into a
``failed`` row with a one-line message (never a traceback), and a worker process that dies is
caught too. The jobs run in this process (``workers=1``), in a pool of local processes, or on an
existing Dask distributed cluster (``scheduler=ADDRESS``; ``pip install 'bladerepair[dask]'``).

Notes
-----
Local workers are started with the ``spawn`` method on every platform: a fresh interpreter per
worker, so the behaviour (and what must be picklable: the job function is named by module and
name) is the same on Linux, macOS and Windows, and no lock held by a thread of the parent (the
progress bar's, OpenCASCADE's) is copied into a child half-taken, as ``fork`` can. It costs each
worker one import of bladerepair (about a second), small against a repair.

On a Dask cluster the workers read the measurement files and write the outputs themselves, so
JOBS and OUT must be on a file system that they see under the same paths (paths are sent
absolute); ``fleet.csv`` is written here, by the client.
"""

from __future__ import annotations

import concurrent.futures
import csv
import io
import multiprocessing
import os
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bladerepair.errors import BladeRepairError, InputError
from bladerepair.io.atomic import atomic_write_text

__all__ = [
    "FLEET_COLUMNS",
    "FleetRow",
    "find_jobs",
    "one_line",
    "run_batch",
    "run_one",
    "write_fleet",
]

#: The columns of ``fleet.csv`` (contract section 5), in order.
FLEET_COLUMNS = ("file", "status", "sections", "repaired", "seconds", "error")

#: The name of the fleet table in OUT.
FLEET_NAME = "fleet.csv"

_DASK_HINT = "pip install 'bladerepair[dask]'"

#: How long to try to reach a Dask scheduler before giving up (s).
SCHEDULER_TIMEOUT = 20.0


@dataclass(frozen=True, slots=True)
class FleetRow:
    """The outcome of one measurement file.

    Attributes
    ----------
    file : str
        The file's name in JOBS (e.g. ``blade_001.csv``).
    status : str
        ``"ok"`` or ``"failed"``.
    sections : int or None
        Sections in the file (None when it failed).
    repaired : int or None
        Sections repaired (None when it failed).
    seconds : float
        Wall time of the job (s).
    error : str
        One line: what went wrong (empty when ok).
    notes : tuple of str
        What the repair told (e.g. detected defective sections, density warnings) and the
        warnings it raised; not part of ``fleet.csv``.
    """

    file: str
    status: str
    sections: int | None
    repaired: int | None
    seconds: float
    error: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def ok(self) -> bool:
        """True if the file was repaired."""
        return self.status == "ok"

    def cells(self) -> list[str]:
        """The row of ``fleet.csv`` as text cells."""
        return [self.file, self.status, "" if self.sections is None else str(self.sections),
                "" if self.repaired is None else str(self.repaired), f"{self.seconds:.3f}",
                self.error]


def one_line(text: object) -> str:
    """``text`` as one line: runs of white space (newlines included) become one space."""
    return " ".join(str(text).split())


def _error_message(exc: BaseException) -> str:
    """The one-line message of a failed file, as ``bladerepair repair`` would print it."""
    text = one_line(exc)
    if isinstance(exc, InputError):
        return text or "bad input"
    if isinstance(exc, BladeRepairError):
        return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return f"internal error: {type(exc).__name__}: {text}" if text else \
        f"internal error: {type(exc).__name__}"


def _failed(name: str, message: str, seconds: float, notes=()) -> FleetRow:
    return FleetRow(name, "failed", None, None, float(seconds), one_line(message), tuple(notes))


def run_one(path, out_dir, **repair_options) -> FleetRow:
    """Repair one measurement file into ``out_dir``; never raises for a bad or failing file.

    Parameters
    ----------
    path : path-like
        The measurement file.
    out_dir : path-like
        Its output folder (``OUT/<file stem>``), created if needed.
    **repair_options
        Passed to :func:`bladerepair.pipeline.run_repair` (``samples``, ``mode``, ``two_way``,
        ``stack_axis``, ``probe_radius``, ``surface``, ``report``); ``quiet`` defaults to True.

    Returns
    -------
    FleetRow
        ``ok`` with the section counts, or ``failed`` with the one-line message of the
        :class:`~bladerepair.errors.InputError` (bad input), other
        :class:`~bladerepair.errors.BladeRepairError` (``FitError: ...``) or any other exception
        (``internal error: ValueError: ...``). If the job created ``out_dir`` and then failed, the
        folder is removed: a failed file leaves no partial output behind.
    """
    path, out_dir = Path(path), Path(out_dir)
    os.environ.setdefault("MPLBACKEND", "Agg")  # a Dask worker need not have come through main
    options = {"quiet": True, **repair_options}
    existed = out_dir.exists()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        try:
            # imported here, not at the top: a worker pays for it once, and a failing import is
            # one file's failed row like any other error
            from bladerepair.pipeline import run_repair

            t0 = time.perf_counter()
            run = run_repair(path, out_dir, **options)
        except Exception as exc:  # noqa: BLE001 - every failure of one file becomes its row
            error = _error_message(exc)
            run = None
    seconds = time.perf_counter() - t0
    notes = [one_line(f"{w.category.__name__}: {w.message}") for w in caught]
    if run is None:
        if not existed and out_dir.is_dir():
            shutil.rmtree(out_dir, ignore_errors=True)
        return _failed(path.name, error, seconds, notes)
    result = run.result
    notes = [one_line(m) for m in (*getattr(result, "messages", ()), *run.notes)] + notes
    return FleetRow(path.name, "ok", len(result.sections), len(result.repaired), seconds, "",
                    tuple(notes))


def find_jobs(jobs_dir, *, out_dir=None) -> list[Path]:
    """The measurement files of a batch: the ``*.csv`` files at the top of ``jobs_dir``.

    Sorted by name. The suffix is matched in any case (``.CSV`` from Windows exports too); hidden
    files (``.name``) and folders are skipped, and so is ``OUT/fleet.csv`` when OUT is JOBS.

    Raises
    ------
    InputError
        ``jobs_dir`` is missing or not a folder, holds no measurement file, or holds two whose
        stems differ only in case (their output folders would collide).
    """
    jobs = Path(jobs_dir)
    if not jobs.exists():
        raise InputError(f"{jobs}: no such folder; give the folder that holds the measurement "
                         "files (*.csv)")
    if not jobs.is_dir():
        raise InputError(f"{jobs}: not a folder; give the folder that holds the measurement "
                         "files (*.csv), or use 'bladerepair repair' for one file")
    fleet = None if out_dir is None else Path(out_dir) / FLEET_NAME
    files = []
    for p in sorted(jobs.iterdir(), key=lambda q: q.name):
        if p.name.startswith(".") or p.suffix.lower() != ".csv" or not p.is_file():
            continue
        if fleet is not None and fleet.exists() and p.samefile(fleet):
            continue
        files.append(p)
    if not files:
        raise InputError(f"{jobs}: no measurement files (*.csv) in this folder")
    seen: dict[str, str] = {}
    for p in files:
        other = seen.setdefault(p.stem.lower(), p.name)
        if other != p.name:
            raise InputError(f"{jobs}: {other} and {p.name} would share the output folder "
                             f"{p.stem}; rename one of them")
    return files


def write_fleet(path, rows: Iterable[FleetRow], *, protected: Iterable = ()) -> None:
    """Write ``fleet.csv`` (contract section 5) atomically, rows sorted by file name."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(FLEET_COLUMNS)
    for row in sorted(rows, key=lambda r: r.file):
        writer.writerow(row.cells())
    atomic_write_text(path, buffer.getvalue(), protected=protected)


def _call_job(job: Callable[..., FleetRow], path: str, out_dir: str,
              options: Mapping[str, Any]) -> FleetRow:
    """Run ``job`` on one file (top level, so that a worker process or Dask can unpickle it)."""
    return job(path, out_dir, **options)


class _Progress:
    """A tqdm bar on a terminal, one line per file elsewhere (logs), or nothing."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self._bar = None
        self._lines = False
        if not enabled:
            return
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc="batch", unit="file", file=sys.stderr)
        else:
            self._lines = True

    def update(self, row: FleetRow) -> None:
        self.done += 1
        self.failed += not row.ok
        if self._bar is not None:
            if not row.ok:
                self._bar.write(f"{row.file}: failed: {row.error}", file=sys.stderr)
            self._bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self._bar.update(1)
        elif self._lines:
            what = (f"ok ({row.sections} sections, {row.repaired} repaired)" if row.ok
                    else f"failed: {row.error}")
            print(f"batch: [{self.done}/{self.total}] {row.file} {what}, {row.seconds:.1f} s",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _run_in_process(tasks, job, options, report) -> None:
    for name, path, out in tasks:
        t0 = time.perf_counter()
        try:
            row = _call_job(job, path, out, options)
        except Exception as exc:  # noqa: BLE001 - a job other than run_one may raise
            row = _failed(name, _error_message(exc), time.perf_counter() - t0)
        report(name, row)


def _run_in_pool(tasks, job, options, workers: int, report) -> list:
    """Run tasks in a pool of ``workers`` processes; return the tasks whose worker died."""
    broken = []
    context = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context)
    try:
        started = time.perf_counter()
        futures = {pool.submit(_call_job, job, path, out, options): (name, path, out)
                   for name, path, out in tasks}
        for future in concurrent.futures.as_completed(futures):
            name = futures[future][0]
            try:
                row = future.result()
            except BrokenProcessPool:
                broken.append(futures[future])
                continue
            except Exception as exc:  # noqa: BLE001 - a job other than run_one, or unpicklable
                row = _failed(name, _error_message(exc), time.perf_counter() - started)
            report(name, row)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return broken


def _run_local(tasks, job, options, workers: int, report) -> None:
    if workers == 1:
        _run_in_process(tasks, job, options, report)
        return
    broken = _run_in_pool(tasks, job, options, min(workers, len(tasks)), report)
    # A worker that died (a crash in native code, the OOM killer) breaks the whole pool, and every
    # file still pending with it. Run those again one at a time, each in a fresh worker: a file
    # whose own worker dies then is the culprit.
    for task in sorted(broken):
        t0 = time.perf_counter()
        again = _run_in_pool([task], job, options, 1, report)
        if again:
            message = ("internal error: the worker process died while repairing this file (a "
                       "crash or out of memory)")
            report(task[0], _failed(task[0], message, time.perf_counter() - t0))


def _run_dask(tasks, job, options, scheduler: str, report) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise InputError(f"--scheduler needs Dask distributed, which is not installed: "
                         f"{_DASK_HINT}") from None
    try:
        client = Client(scheduler, timeout=SCHEDULER_TIMEOUT, set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a bad address
        raise InputError(f"--scheduler {scheduler}: cannot connect to the Dask scheduler "
                         f"({one_line(exc) or type(exc).__name__})") from None
    with client:
        started = time.perf_counter()
        # absolute paths: a worker's working folder is its own
        futures = {client.submit(_call_job, job, str(Path(path).resolve()),
                                 str(Path(out).resolve()), dict(options), pure=False):
                   name for name, path, out in tasks}
        # loop=: as_completed would look for a default client, and this one is not made default
        for future in as_completed(futures, loop=client.loop):
            name = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, a lost worker, ...
                row = _failed(name, f"on the Dask cluster: {_error_message(exc)}",
                              time.perf_counter() - started)
            report(name, row)


def run_batch(
    jobs_dir,
    out_dir,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    job: Callable[..., FleetRow] = run_one,
    progress: bool = True,
    repair_options: Mapping[str, Any] | None = None,
) -> list[FleetRow]:
    """Repair every measurement file of ``jobs_dir`` into ``out_dir`` (contract section 5).

    Parameters
    ----------
    jobs_dir : path-like
        The folder of measurement files; its top-level ``*.csv`` files are the jobs
        (:func:`find_jobs`).
    out_dir : path-like
        Output folder (created if needed; it may be inside ``jobs_dir``): ``OUT/<file stem>/``
        per file and ``OUT/fleet.csv``.
    workers : int
        Local processes, >= 1; 1 runs the jobs in this process.
    scheduler : str, optional
        Address of a running Dask distributed scheduler (``tcp://host:8786``): run the jobs there
        instead of locally. Dask is imported only then.
    job : callable
        ``job(path, out_dir, **repair_options) -> FleetRow`` for one file; :func:`run_one` by
        default. With workers or a scheduler it must be picklable (a module-level function).
    progress : bool
        Show a progress bar on stderr (a line per file when stderr is not a terminal).
    repair_options : mapping, optional
        Passed to ``job`` for every file (see :func:`run_one`).

    Returns
    -------
    list of FleetRow
        One per file, sorted by file name; also written to ``OUT/fleet.csv``.

    Raises
    ------
    InputError
        A missing, empty or non-folder ``jobs_dir``; ``out_dir`` that is a file; workers < 1;
        ``scheduler`` without Dask installed, or not reachable.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers must be a whole number >= 1, got {workers!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    files = find_jobs(jobs_dir, out_dir=out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(p.name, str(p), str(out / p.stem)) for p in files]
    options = dict(repair_options or {})
    rows: dict[str, FleetRow] = {}
    bar = _Progress(len(tasks), progress)

    def report(name: str, row: FleetRow) -> None:
        if not isinstance(row, FleetRow):  # a job other than run_one
            row = _failed(name, f"internal error: the job returned {type(row).__name__}, not a "
                          "FleetRow", 0.0)
        rows[name] = row
        bar.update(row)

    try:
        if scheduler is not None:
            _run_dask(tasks, job, options, scheduler, report)
        else:
            _run_local(tasks, job, options, workers, report)
    finally:
        bar.close()
    result = sorted((rows[name] for name, _, _ in tasks), key=lambda r: r.file)
    write_fleet(out / FLEET_NAME, result, protected=files)
    return result
