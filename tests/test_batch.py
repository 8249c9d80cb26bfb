"""`bladerepair batch` (contract section 5): fleet.csv, failures isolated, exit codes, workers."""

from __future__ import annotations

import csv
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import bladerepair.batch
from bladerepair.batch import FLEET_COLUMNS, FleetRow, find_jobs, run_batch, run_one
from bladerepair.cli.main import main
from bladerepair.errors import FitError, InputError
from bladerepair.synth import Defect, simulate_to_files

HAS_DASK = importlib.util.find_spec("dask") is not None and \
    importlib.util.find_spec("distributed") is not None


def _read_fleet(path: Path) -> list[dict]:
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == FLEET_COLUMNS
        return list(reader)


def _without_time(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def _simulate(path: Path, *, defect: bool) -> Path:
    # small files: 4 sections; a defect on one of them (density criterion), or none
    simulate_to_files(path, blade="compressor", n_sections=4, seed=2,
                      defect=Defect("pressure", 0.5, 8.0, sections=(2, 2)) if defect else None,
                      points_per_part="density" if defect else None,
                      design=path.parent.parent / f"{path.stem}_design.csv")
    return path


@pytest.fixture(scope="module")
def jobs(tmp_path_factory) -> Path:
    """JOBS with two good files (one with a defective section) and one with a missing column."""
    root = tmp_path_factory.mktemp("fleet")
    folder = root / "jobs"
    folder.mkdir()
    _simulate(folder / "blade_a.csv", defect=True)
    _simulate(folder / "blade_b.csv", defect=False)
    (folder / "broken.csv").write_text("section,x,y\n1,0.0,0.0\n", encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def sequential(jobs, tmp_path_factory):
    """The real batch, one file after the other (exit code, fleet rows, OUT)."""
    out = tmp_path_factory.mktemp("out") / "repaired"
    code = main(["batch", str(jobs), "--out", str(out), "--no-surface", "--one-way", "--quiet"])
    return code, _read_fleet(out / "fleet.csv"), out


def test_batch_end_to_end(sequential, jobs):
    code, rows, out = sequential
    assert code == 1  # one file failed
    assert [r["file"] for r in rows] == ["blade_a.csv", "blade_b.csv", "broken.csv"]
    a, b, bad = rows
    assert (a["status"], a["sections"], a["repaired"], a["error"]) == ("ok", "4", "1", "")
    assert (b["status"], b["sections"], b["repaired"], b["error"]) == ("ok", "4", "0", "")
    assert bad["status"] == "failed" and bad["sections"] == "" and bad["repaired"] == ""
    assert "broken.csv" in bad["error"] and "'z'" in bad["error"] and "\n" not in bad["error"]
    assert all(float(r["seconds"]) >= 0 for r in rows)
    for stem in ("blade_a", "blade_b"):
        assert (out / stem / "sections.csv").is_file()
        assert (out / stem / "summary.json").is_file()
        assert not (out / stem / "surface.step").exists()  # --no-surface
    assert not (out / "broken").exists()  # a failed file leaves no output behind
    assert sorted(p.name for p in jobs.iterdir()) == ["blade_a.csv", "blade_b.csv", "broken.csv"]


def test_batch_with_two_workers_gives_the_same_rows(sequential, jobs, tmp_path):
    _, rows, _ = sequential
    out = tmp_path / "parallel"
    code = main(["batch", str(jobs), "--out", str(out), "--no-surface", "--one-way", "--quiet",
                 "--workers", "2"])
    assert code == 1
    assert _without_time(_read_fleet(out / "fleet.csv")) == _without_time(rows)
    # the same repair; to round-off (BLAS may split sums differently in another process)
    here = np.loadtxt(out / "blade_a" / "sections.csv", delimiter=",", skiprows=1,
                      usecols=(0, 2, 3, 4))
    there = np.loadtxt(sequential[2] / "blade_a" / "sections.csv", delimiter=",", skiprows=1,
                       usecols=(0, 2, 3, 4))
    assert here.shape == there.shape and np.allclose(here, there, rtol=0, atol=1e-9)


def test_batch_all_good_exits_0(jobs, tmp_path, capsys):
    folder = tmp_path / "good"
    folder.mkdir()
    (folder / "blade_b.csv").write_bytes((jobs / "blade_b.csv").read_bytes())
    out = folder / "out"  # OUT inside JOBS is fine: only top-level *.csv files are jobs
    assert main(["batch", str(folder), "--out", str(out), "--no-surface"]) == 0
    assert "1 of 1 files repaired" in capsys.readouterr().out
    rows = _read_fleet(out / "fleet.csv")
    assert [(r["file"], r["status"]) for r in rows] == [("blade_b.csv", "ok")]
    # again, with OUT = JOBS: its fleet.csv is not taken for a job
    assert main(["batch", str(folder), "--out", str(folder), "--no-surface", "--quiet"]) == 0
    assert main(["batch", str(folder), "--out", str(folder), "--no-surface", "--quiet"]) == 0
    assert [r["file"] for r in _read_fleet(folder / "fleet.csv")] == ["blade_b.csv"]


# --- orchestration, with a stand-in job (fast) ---------------------------------------------------


def fake_job(path, out_dir, **options) -> FleetRow:
    """A stand-in for run_one: module level, so that worker processes can unpickle it."""
    name = Path(path).name
    if "boom" in name:
        raise RuntimeError("the job itself raised\nover two lines")
    if "crash" in name:
        os._exit(3)  # the worker process dies
    if "fit" in name:
        return FleetRow(name, "failed", None, None, 0.0, "FitError: cannot fit")
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    (Path(out_dir) / "done.txt").write_text(repr(sorted(options.items())), encoding="utf-8")
    return FleetRow(name, "ok", 3, 1, 0.01, "", (f"pid {os.getpid()}",))


def _folder(tmp_path: Path, names) -> Path:
    folder = tmp_path / "jobs"
    folder.mkdir()
    for n in names:
        (folder / n).write_text("section,x,y,z\n", encoding="utf-8")
    return folder


def test_orchestration_isolates_failures(tmp_path):
    folder = _folder(tmp_path, ["c.csv", "a.csv", "boom.csv", "fit.csv"])
    rows = run_batch(folder, tmp_path / "out", job=fake_job, progress=False,
                     repair_options={"samples": 50})
    assert [r.file for r in rows] == ["a.csv", "boom.csv", "c.csv", "fit.csv"]
    assert [r.status for r in rows] == ["ok", "failed", "ok", "failed"]
    assert rows[1].error == "internal error: RuntimeError: the job itself raised over two lines"
    assert (tmp_path / "out" / "a" / "done.txt").read_text() == "[('samples', 50)]"
    fleet = _read_fleet(tmp_path / "out" / "fleet.csv")
    assert [r["file"] for r in fleet] == ["a.csv", "boom.csv", "c.csv", "fit.csv"]
    assert fleet[3]["error"] == "FitError: cannot fit"


def test_a_dying_worker_fails_only_its_file(tmp_path):
    folder = _folder(tmp_path, ["a.csv", "b.csv", "crash.csv", "d.csv"])
    rows = run_batch(folder, tmp_path / "out", job=fake_job, workers=2, progress=False)
    assert [(r.file, r.status) for r in rows] == [("a.csv", "ok"), ("b.csv", "ok"),
                                                  ("crash.csv", "failed"), ("d.csv", "ok")]
    assert "worker process died" in rows[2].error
    assert any(n != f"pid {os.getpid()}" for r in rows if r.ok for n in r.notes)  # other processes


def test_jobs_are_the_top_level_csv_files(tmp_path):
    folder = _folder(tmp_path, ["b.CSV", "a.csv", ".hidden.csv", "notes.txt"])
    (folder / "sub").mkdir()
    (folder / "sub" / "c.csv").write_text("x", encoding="utf-8")
    (folder / "dir.csv").mkdir()
    assert [p.name for p in find_jobs(folder)] == ["a.csv", "b.CSV"]
    (folder / "A.csv").write_text("x", encoding="utf-8")
    with pytest.raises(InputError, match="share the output folder"):
        find_jobs(folder)


def test_cli_passes_the_repair_options(tmp_path, monkeypatch):
    monkeypatch.setattr(bladerepair.batch, "run_one", fake_job)
    folder = _folder(tmp_path, ["a.csv"])
    out = tmp_path / "out"
    assert main(["batch", str(folder), "--out", str(out), "--deform", "least-norm", "--samples",
                 "50", "--one-way", "--stack-axis", "1,0,0", "--probe-radius", "0.5",
                 "--no-surface", "--quiet"]) == 0
    options = eval((out / "a" / "done.txt").read_text())  # noqa: S307 - our own repr
    assert dict(options) == {"samples": 50, "mode": "least-norm", "two_way": False,
                             "stack_axis": "1,0,0", "probe_radius": 0.5, "surface": False}


def _exit_2(capsys, argv) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1
    return err


def test_cli_bad_input(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "out"
    assert "no measurement files" in _exit_2(capsys, ["batch", str(empty), "--out", str(out)])
    assert "no such folder" in _exit_2(capsys, ["batch", str(tmp_path / "nope"), "--out", str(out)])
    a_file = tmp_path / "one.csv"
    a_file.write_text("x", encoding="utf-8")
    assert "not a folder" in _exit_2(capsys, ["batch", str(a_file), "--out", str(out)])
    folder = _folder(tmp_path, ["a.csv"])
    assert "--workers" in _exit_2(capsys, ["batch", str(folder), "--out", str(out), "--workers", "0"])
    assert "--samples" in _exit_2(capsys, ["batch", str(folder), "--out", str(out), "--samples", "2"])
    assert "stack" in _exit_2(capsys, ["batch", str(folder), "--out", str(out), "--stack-axis", "0,0"])
    assert "not allowed with" in _exit_2(capsys, ["batch", str(folder), "--out", str(out),
                                                  "--workers", "2", "--scheduler", "tcp://x:1"])
    assert "not a folder" in _exit_2(capsys, ["batch", str(folder), "--out", str(a_file)])
    assert not out.exists()


def test_scheduler_without_dask(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask", None)  # import dask... raises ImportError
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    folder = _folder(tmp_path, ["a.csv"])
    err = _exit_2(capsys, ["batch", str(folder), "--out", str(tmp_path / "out"), "--scheduler",
                           "tcp://127.0.0.1:1"])
    assert "pip install 'bladerepair[dask]'" in err


def test_run_one_never_raises(tmp_path, monkeypatch):
    bad = tmp_path / "bad.csv"
    bad.write_text("section,x,y\n1,0,0\n", encoding="utf-8")
    row = run_one(bad, tmp_path / "out" / "bad")
    assert row.status == "failed" and "'z'" in row.error and row.sections is None
    assert not (tmp_path / "out" / "bad").exists()

    import bladerepair.pipeline

    def explode(*args, **kwargs):
        raise ValueError("first line\nsecond line")

    monkeypatch.setattr(bladerepair.pipeline, "run_repair", explode)
    row = run_one(bad, tmp_path / "out" / "bad")
    assert row.error == "internal error: ValueError: first line second line"

    def fit_fails(*args, **kwargs):
        raise FitError("no fit")

    monkeypatch.setattr(bladerepair.pipeline, "run_repair", fit_fails)
    assert run_one(bad, tmp_path / "x").error == "FitError: no fit"


@pytest.mark.skipif(not HAS_DASK, reason="dask.distributed is not installed "
                    "(pip install 'bladerepair[dask]')")
def test_batch_on_a_dask_cluster(jobs, tmp_path):
    from dask.distributed import LocalCluster

    folder = tmp_path / "jobs"
    folder.mkdir()
    for name in ("blade_b.csv", "broken.csv"):
        (folder / name).write_bytes((jobs / name).read_bytes())
    out = tmp_path / "out"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        code = main(["batch", str(folder), "--out", str(out), "--no-surface", "--quiet",
                     "--scheduler", cluster.scheduler_address])
    assert code == 1
    rows = _read_fleet(out / "fleet.csv")
    assert [(r["file"], r["status"], r["sections"]) for r in rows] == [
        ("blade_b.csv", "ok", "4"), ("broken.csv", "failed", "")]
    assert "'z'" in rows[1]["error"]
    assert (out / "blade_b" / "sections.csv").is_file()


def test_unreachable_scheduler(tmp_path, capsys, monkeypatch):
    if not HAS_DASK:
        pytest.skip("dask.distributed is not installed (pip install 'bladerepair[dask]')")
    monkeypatch.setattr(bladerepair.batch, "SCHEDULER_TIMEOUT", 1.0)
    folder = _folder(tmp_path, ["a.csv"])
    err = _exit_2(capsys, ["batch", str(folder), "--out", str(tmp_path / "out"), "--scheduler",
                           "tcp://127.0.0.1:9"])
    assert "cannot connect" in err
