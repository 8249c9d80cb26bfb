"""Nothing lost (issue 7, part 3): a repair's outputs appear all together or not at all.

``bladerepair repair`` stages every output in a hidden folder of DIR and renames them into place
together at the end (``bladerepair.io.atomic.staged_outputs``). These tests send real signals to
a real ``bladerepair repair`` subprocess, stopped at a named stage by the test hook
``BLADEREPAIR_TEST_PAUSE`` (it prints a marker on stderr and sleeps), and check the folder
byte for byte: the previous outputs exactly (or nothing), no temporary or staging file, the
input untouched. Exceptions mid-way and an input named like an output are tested in-process.
"""

# ruff: noqa: E402 - the environment is set before NumPy is imported
from __future__ import annotations

import os

# One BLAS thread, as the command line has it (bladerepair.cli.main), for the in-process runs:
# OpenBLAS threads on a shared machine make a repair many times slower. Effective only when this
# module is imported before NumPy (running this file alone).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import hashlib
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import bladerepair.io.atomic as atomic
import bladerepair.io.cad
from bladerepair.cli.main import main
from bladerepair.errors import ExportError, InputError
from bladerepair.io.atomic import (
    PAUSE_ENV,
    PAUSE_MARKER,
    PAUSE_SECONDS_ENV,
    STAGING_PREFIX,
    staged_outputs,
)
from bladerepair.pipeline import REPAIR_OUTPUTS, run_repair
from bladerepair.synth import Defect, simulate_to_files

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")

SECTIONS = 5
SAMPLES = 40  # sections.csv rows per section in the new runs (the default 400 costs time)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def snapshot(folder: Path) -> dict[str, bytes] | None:
    """Every entry under ``folder`` (hidden ones included) -> its bytes (None for a folder)."""
    if not folder.exists():
        return None
    out = {}
    for p in sorted(folder.rglob("*")):
        out[p.relative_to(folder).as_posix()] = None if p.is_dir() else p.read_bytes()
    return out


@pytest.fixture(scope="module")
def measured(tmp_path_factory) -> Path:
    """A small simulated measurement: 5 sections, a pressure-side defect on section 3."""
    root = tmp_path_factory.mktemp("interrupt")
    path = root / "blade.csv"
    simulate_to_files(path, blade="compressor", n_sections=SECTIONS, seed=2,
                      defect=Defect("pressure", 0.5, 8.0, sections=(3, 3)),
                      points_per_part="density", design=root / "blade_design.csv")
    return path


def previous_outputs(folder: Path, measured: Path | None = None) -> dict[str, bytes]:
    """A folder holding a previous run's complete outputs (recognisable contents), a file of the
    user's, and (optionally) the input itself: --out pointing at the input's folder."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in REPAIR_OUTPUTS:
        (folder / name).write_bytes(f"previous run: {name}\n".encode())
    (folder / "notes.txt").write_text("the user's own file\n", encoding="utf-8")
    if measured is not None:
        shutil.copy(measured, folder / measured.name)
    return snapshot(folder)


class Run:
    """A ``bladerepair repair`` subprocess paused at ``stage`` by the test hook."""

    def __init__(self, measured: Path, out: Path, stage: str | None, *, pause: float = 30.0,
                 extra=("--no-surface",)):
        env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
        env.pop("BLADEREPAIR_DEBUG", None)
        if stage is not None:
            env[PAUSE_ENV] = stage
            env[PAUSE_SECONDS_ENV] = str(pause)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "bladerepair.cli.main", "repair", str(measured), "--out",
             str(out), "--quiet", "--samples", str(SAMPLES), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.stderr: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.put(line)
        self.lines.put(None)

    def wait_for_pause(self, stage: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                line = None
            if line is None:
                self.proc.kill()
                self.finish()
                pytest.fail(f"no pause at {stage!r}: {''.join(self.stderr)}")
            self.stderr.append(line)
            if line.strip() == f"{PAUSE_MARKER} {stage}":
                return

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        self.proc.wait(timeout=timeout)
        self._reader.join(timeout=timeout)
        while True:
            try:
                line = self.lines.get_nowait()
            except queue.Empty:
                break
            if line is not None:
                self.stderr.append(line)
        self.proc.stdout.close()
        return self.proc.returncode, "".join(self.stderr)


def _expected_code(signum: int) -> int:
    # SIGINT: KeyboardInterrupt -> the command line's 130; SIGTERM: the signal is re-raised after
    # the clean-up, so the process ends by it (a shell reports 143)
    return 130 if signum == signal.SIGINT else -signum


SIGNALS = [pytest.param(signal.SIGINT, id="SIGINT"), pytest.param(signal.SIGTERM, id="SIGTERM")]


@pytest.mark.parametrize(("stage", "signum"), [
    ("start", signal.SIGINT), ("start", signal.SIGTERM),  # just after the input was read
    ("after_repair", signal.SIGINT), ("after_repair", signal.SIGTERM),
    ("before_commit", signal.SIGTERM),  # every output staged, the report included
])
def test_a_signal_before_the_commit_leaves_the_previous_outputs(measured, tmp_path, signum,
                                                                stage):
    out = tmp_path / "out"
    before = previous_outputs(out, measured)  # the input sits in DIR too
    input_hash = _sha(measured)
    run = Run(out / measured.name, out, stage)
    run.wait_for_pause(stage)
    run.proc.send_signal(signum)
    code, err = run.finish()
    assert code == _expected_code(signum), err
    assert f"interrupted: previous outputs in {out} left unchanged" in err
    assert "Traceback" not in err
    assert snapshot(out) == before  # byte for byte; no temporary or staging file
    assert _sha(measured) == input_hash


@pytest.mark.parametrize("signum", SIGNALS)
def test_mid_run_the_folder_is_untouched_and_new_files_are_staged(measured, tmp_path, signum):
    out = tmp_path / "out"
    before = previous_outputs(out)
    run = Run(measured, out, "after_sections")
    run.wait_for_pause("after_sections")
    # the section files are written, but only into the hidden staging folder
    now = snapshot(out)
    staging = [k for k in now if k.startswith(STAGING_PREFIX) and "/" not in k]
    assert len(staging) == 1
    staged = sorted(k.split("/", 1)[1] for k in now if k.startswith(staging[0] + "/"))
    assert staged == ["points.csv", "sections.csv", "sections.json"]
    assert now[f"{staging[0]}/sections.csv"].startswith(b"section,status,x,y,z\n")
    assert {k: v for k, v in now.items() if not k.startswith(staging[0])} == before
    run.proc.send_signal(signum)
    code, err = run.finish()
    assert code == _expected_code(signum), err
    assert snapshot(out) == before


@pytest.mark.parametrize(("signum", "where"), [(signal.SIGINT, "empty folder"),
                                               (signal.SIGTERM, "new folders")])
def test_a_signal_with_no_previous_outputs_leaves_nothing(measured, tmp_path, signum, where):
    if where == "empty folder":
        out = tmp_path / "empty"
        out.mkdir()
    else:
        out = tmp_path / "new" / "deeper"  # two folders the run creates
    run = Run(measured, out, "after_sections")
    run.wait_for_pause("after_sections")
    assert out.is_dir()
    run.proc.send_signal(signum)
    code, err = run.finish()
    assert code == _expected_code(signum), err
    assert f"interrupted: nothing written to {out}" in err
    if where == "empty folder":
        assert snapshot(out) == {}  # still there, still empty
    else:
        assert not (tmp_path / "new").exists()  # the folders it made are gone again


@pytest.mark.parametrize("signum", SIGNALS)
def test_a_signal_during_the_commit_waits_for_it(measured, tmp_path, signum):
    """The commit renames file after file; a signal then waits: the new outputs are complete."""
    out = tmp_path / "out"
    before = previous_outputs(out)
    run = Run(measured, out, "commit", pause=1.0)  # the pause is after the first rename
    run.wait_for_pause("commit")
    mid = snapshot(out)
    assert mid["points.csv"] != before["points.csv"]  # the first file is in
    assert mid["sections.csv"] == before["sections.csv"]  # the others are not yet
    run.proc.send_signal(signum)
    code, err = run.finish()
    assert code == _expected_code(signum), err
    assert f"the new outputs in {out} are complete" in err
    after = snapshot(out)
    # the new set, all of it, and nothing of the previous run's (its surface files, which this
    # --no-surface run does not write, are removed); the user's file stays
    assert sorted(after) == ["notes.txt", "points.csv", "report.html", "sections.csv",
                             "sections.json", "summary.json"]
    assert after["notes.txt"] == before["notes.txt"]
    for name in ("points.csv", "report.html", "sections.csv", "sections.json", "summary.json"):
        assert after[name] != before[name]
    assert len(after["sections.csv"].splitlines()) == 1 + SECTIONS * SAMPLES
    assert after["report.html"].rstrip().endswith(b"</html>")


def test_a_killed_run_leaves_a_staging_folder_that_the_next_run_removes(measured, tmp_path):
    out = tmp_path / "out"
    before = previous_outputs(out)
    run = Run(measured, out, "after_sections")
    run.wait_for_pause("after_sections")
    run.proc.send_signal(signal.SIGKILL)  # no clean-up possible
    code, _ = run.finish()
    assert code == -signal.SIGKILL
    left = [p for p in out.iterdir() if p.name.startswith(STAGING_PREFIX)]
    assert len(left) == 1 and (left[0] / "sections.csv").is_file()
    # the previous outputs are still intact: the killed run never touched them
    assert {k: v for k, v in snapshot(out).items() if not k.startswith(left[0].name)} == before
    # the staging folder of a live process (our parent) is left alone
    live = out / f"{STAGING_PREFIX}{os.getppid()}@{atomic._host()}@live"
    live.mkdir()
    run_repair(measured, out, samples=SAMPLES, surface=False, report=False)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["notes.txt", "points.csv", "sections.csv", "sections.json",
                            "summary.json", live.name])
    assert (out / "sections.csv").read_bytes() != before["sections.csv"]


def test_a_run_killed_mid_commit_is_finished_by_the_next_one(measured, tmp_path):
    """SIGKILL between two renames of the commit leaves a mix; the commit's journal lets the next
    run in the folder finish it before anything else: the killed run's whole set."""
    out = tmp_path / "out"
    before = previous_outputs(out)
    run = Run(measured, out, "commit")  # paused after the first rename
    run.wait_for_pause("commit")
    run.proc.send_signal(signal.SIGKILL)
    code, _ = run.finish()
    assert code == -signal.SIGKILL
    mixed = snapshot(out)
    assert mixed["points.csv"] != before["points.csv"]
    assert mixed["sections.csv"] == before["sections.csv"]
    with atomic.staged_outputs(out, announce=False):
        pass  # a run that writes nothing: it only finds the killed commit
    after = snapshot(out)
    assert sorted(after) == ["notes.txt", "points.csv", "report.html", "sections.csv",
                             "sections.json", "summary.json"]
    assert after["notes.txt"] == before["notes.txt"]
    assert after["points.csv"] == mixed["points.csv"]
    for name in ("report.html", "sections.csv", "sections.json", "summary.json"):
        assert after[name] != before[name]
    assert len(after["sections.csv"].splitlines()) == 1 + SECTIONS * SAMPLES
    assert after["report.html"].rstrip().endswith(b"</html>")


# --- exceptions mid-way, in-process ------------------------------------------------------------


def test_an_export_failure_leaves_the_previous_outputs(measured, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    before = previous_outputs(out)
    written = []

    # no real loft or OpenCASCADE (seconds): the STEP writer succeeds, the IGES one fails
    # after half a file
    def step(surface, path, *, protected=()):
        written.append(Path(path))
        atomic.atomic_write_bytes(path, b"ISO-10303-21; a new STEP file", protected=protected)

    def broken_iges(surface, path, *, protected=()):
        written.append(Path(path))
        Path(path).write_bytes(b"half an IGES file")
        raise ExportError("IGES writer failed (injected)")

    monkeypatch.setattr("bladerepair.surface.loft", lambda sections, frame, **options: object())
    monkeypatch.setattr(bladerepair.io.cad, "write_step", step)
    monkeypatch.setattr(bladerepair.io.cad, "write_iges", broken_iges)
    code = main(["repair", str(measured), "--out", str(out), "--quiet", "--samples",
                 str(SAMPLES)])
    assert code == 1
    assert "IGES writer failed (injected)" in capsys.readouterr().err
    # both were handed staged paths, never DIR/surface.*
    assert [p.name for p in written] == ["surface.step", "surface.igs"]
    assert all(p.parent.parent == out and p.parent.name.startswith(STAGING_PREFIX)
               for p in written)
    assert snapshot(out) == before


def test_a_failure_with_no_previous_outputs_leaves_no_folder(measured, tmp_path, monkeypatch):
    out = tmp_path / "new"

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr("bladerepair.pipeline.summary_document", broken)
    with pytest.raises(RuntimeError, match="boom"):
        run_repair(measured, out, samples=SAMPLES, surface=False, report=False)
    assert not out.exists()


def test_a_failed_rename_in_the_commit_is_undone(measured, tmp_path, monkeypatch):
    out = tmp_path / "out"
    before = previous_outputs(out)
    real_replace = os.replace
    renamed = []

    def flaky_replace(src, dst):
        src, dst = Path(src), Path(dst)
        if src.parent.name.startswith(STAGING_PREFIX) and dst.parent == out:
            if len(renamed) == 2:
                raise OSError(28, "No space left on device")
            renamed.append(dst.name)
        return real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", flaky_replace)
    with pytest.raises(OSError, match="No space"):
        run_repair(measured, out, samples=SAMPLES, surface=False, report=False)
    assert len(renamed) == 2  # two files had been replaced ...
    assert snapshot(out) == before  # ... and were put back


def test_a_successful_run_replaces_the_whole_set(measured, tmp_path):
    out = tmp_path / "out"
    before = previous_outputs(out, measured)
    (out / "sections.csv").chmod(0o640)
    run = run_repair(out / measured.name, out, samples=SAMPLES, surface=False, report=False)
    after = snapshot(out)
    assert sorted(after) == sorted(["notes.txt", measured.name, "points.csv", "sections.csv",
                                    "sections.json", "summary.json"])
    assert after[measured.name] == before[measured.name] and after["notes.txt"] == before["notes.txt"]
    assert {p.name for p in run.files} == {"points.csv", "sections.csv", "sections.json",
                                           "summary.json"}
    assert all(p.parent == out for p in run.files)
    assert (out / "sections.csv").stat().st_mode & 0o777 == 0o640  # its permissions kept


# --- an input named like an output ----------------------------------------------------------------


@pytest.mark.parametrize("name", ["sections.csv", "points.csv"])
def test_an_input_named_like_an_output_is_refused(measured, tmp_path, capsys, name):
    folder = tmp_path / "job"
    folder.mkdir()
    victim = folder / name
    shutil.copy(measured, victim)
    before = snapshot(folder)
    code = main(["repair", str(victim), "--out", str(folder), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "refusing to overwrite the input file" in lines[0]
    assert str(victim) in lines[0]
    assert snapshot(folder) == before  # not a byte changed, nothing added


def test_a_hard_link_to_the_input_is_refused_too(measured, tmp_path):
    folder = tmp_path / "job"
    folder.mkdir()
    os.link(measured, folder / "sections.csv")
    with pytest.raises(InputError, match="refusing to overwrite"):
        run_repair(measured, folder, samples=SAMPLES, surface=False, report=False)
    assert sorted(p.name for p in folder.iterdir()) == ["sections.csv"]


# --- the mechanism on its own ----------------------------------------------------------------------


def test_sigint_in_process_discards_the_staged_files(tmp_path, capsys):
    (tmp_path / "a.txt").write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with staged_outputs(tmp_path, names=["a.txt", "b.txt"]) as outputs:
            atomic.atomic_write_text(outputs.path("a.txt"), "new\n")
            atomic.atomic_write_text(outputs.path("b.txt"), "new\n")
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the signal's handler raises before this ends
            pytest.fail("not interrupted")
    assert snapshot(tmp_path) == {"a.txt": b"old\n"}
    assert "interrupted: previous outputs" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler put back


def test_staged_names_are_checked_before_the_work(tmp_path):
    (tmp_path / "in.csv").write_text("x\n")
    with pytest.raises(InputError, match="refusing"):
        with staged_outputs(tmp_path, names=["in.csv"], protected=[tmp_path / "in.csv"]):
            pytest.fail("the block must not run")
    with staged_outputs(tmp_path, protected=[tmp_path / "in.csv"]) as outputs:
        with pytest.raises(InputError, match="refusing"):
            outputs.path("in.csv")
        with pytest.raises(ValueError, match="plain"):
            outputs.path("../elsewhere.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]
