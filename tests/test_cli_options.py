"""The options that repair and batch share (``cli.options``), and the help formatter."""

from __future__ import annotations

import warnings

import pytest

import bladerepair.batch
from bladerepair.cli import options
from bladerepair.cli.main import build_parser, main
from bladerepair.errors import InputError


def _help(command: str) -> str:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices[command].format_help()


def _option_help(parser_help: str, flag: str) -> str:
    """The help text of one option, its lines joined."""
    lines = parser_help.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith(flag))
    text = [lines[start].strip()[len(flag):]]
    for line in lines[start + 1:]:
        if not line.startswith(" " * 10) or line.strip().startswith("-"):
            break
        text.append(line.strip())
    return " ".join(" ".join(text).split())


def test_repair_and_batch_share_their_repair_options(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    repair, batch = _help("repair"), _help("batch")
    for flag in ("--samples N", "--deform {", "--one-way", "--no-surface"):
        assert _option_help(repair, flag) == _option_help(batch, flag)
    assert "of every file" in _option_help(batch, "--stack-axis")
    assert "of every file" not in _option_help(repair, "--stack-axis")


def test_batch_refuses_too_many_samples_before_any_job(tmp_path, capsys, monkeypatch):
    # it used to start the jobs, which ran out of memory (1e9 samples a section)
    jobs = []
    monkeypatch.setattr(bladerepair.batch, "run_one", lambda *a, **k: jobs.append(a))
    (tmp_path / "jobs").mkdir()
    (tmp_path / "jobs" / "a.csv").write_text("x", encoding="utf-8")
    code = main(["batch", str(tmp_path / "jobs"), "--out", str(tmp_path / "out"),
                 "--samples", "1000000000"])
    err = capsys.readouterr().err
    assert code == 2 and not jobs
    assert err == f"bladerepair batch: error: --samples must be at most {options.MAX_SAMPLES}, " \
                  "got 1000000000\n"
    assert not (tmp_path / "out").exists()


def test_help_formatter_fills_text_and_keeps_examples(monkeypatch):
    monkeypatch.setenv("COLUMNS", "60")
    text = _help("batch")
    # the description and the epilog's paragraph are filled (they were one long line), the
    # examples kept as written
    lines = text.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("Repair every"))
    assert all(len(line) <= 58 for line in lines[first:first + 4])
    assert max(len(line) for line in lines if line.startswith("OUT/fleet.csv")) <= 58
    assert "  bladerepair batch incoming/ --out repaired/ --workers 4\n" in text
    monkeypatch.setenv("COLUMNS", "80")
    assert "arc-\n" not in _help("simulate")  # no break at a word's hyphen


def test_warnings_printed_also_when_the_block_raises(capsys):
    with pytest.raises(InputError), options.warnings_printed("repair"):
        warnings.warn("units look like inches", UserWarning, stacklevel=1)
        warnings.warn("not for the user", RuntimeWarning, stacklevel=1)
        raise InputError("bad")
    assert capsys.readouterr().err == "bladerepair repair: warning: units look like inches\n"


@pytest.mark.parametrize("value, ok", [(0.5, True), (None, True), (0.0, False),
                                       (-1.0, False), (float("nan"), False)])
def test_check_positive_length(value, ok):
    if ok:
        options.check_positive_length("--probe-radius", value)
    else:
        with pytest.raises(InputError, match="--probe-radius must be a positive length in mm"):
            options.check_positive_length("--probe-radius", value)


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_repair_refuses_a_probe_radius_that_is_not_a_positive_length(tmp_path, capsys, value):
    """As batch, plan and simulate do (repair compensated -1 mm the other way, silently)."""
    from bladerepair.cli.main import main

    code = main(["repair", str(tmp_path / "m.csv"), "--out", str(tmp_path / "out"),
                 "--probe-radius", value])
    assert code == 2
    assert "--probe-radius must be a positive length in mm" in capsys.readouterr().err
