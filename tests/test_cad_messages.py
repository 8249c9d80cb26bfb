"""OpenCASCADE's own messages stay off the console: a corrupt STEP/IGES file gets one line of ours.

OCC prints a STEP syntax error through its default messenger on ``std::cout``, below Python's
``sys.stdout``, so only a real process that captures its file descriptors shows it.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from bladerepair.errors import InputError
from bladerepair.io import cad

pytest.importorskip("OCP")

_HEADER = "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nENDSEC;\nDATA;\n"

CORRUPT = [
    # name, content, words of the one line on stderr
    ("syntax.step", "ISO-10303-21;\nnonsense\n",
     ["syntax.step", "cannot read this file as STEP", "Line 3", "expecting HEADER"]),
    ("entity.step", _HEADER + "#1=CARTESIAN_POINT('',(0.,0.,0.));\n#2=FOO(;\nENDSEC;\n"
     "END-ISO-10303-21;\n", ["entity.step", "cannot read this file as STEP", "Line ", "unexpected"]),
    ("empty.step", "", ["empty.step", "cannot read this file as STEP", "end of file"]),
    ("garbage.igs", "not an IGES file at all\n" * 5, ["garbage.igs", "cannot read this file as IGES"]),
]


def _run(*argv):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    env.pop("BLADEREPAIR_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "bladerepair.cli.main", *argv],
                          capture_output=True, text=True, env=env, timeout=300, check=False)


@pytest.mark.parametrize("name, content, words", CORRUPT, ids=[c[0] for c in CORRUPT])
def test_corrupt_design_prints_one_line_and_nothing_on_stdout(tmp_path, name, content, words):
    design = tmp_path / name
    design.write_text(content)
    proc = _run("compare", str(tmp_path / "out"), "--design", str(design))
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("bladerepair compare: error: --design ")
    for word in words:
        assert word in lines[0]
    assert "\x1b" not in proc.stderr  # no colour codes of OCC's console printer


def test_reading_restores_the_messengers_printers(tmp_path, capfd):
    # OCC elsewhere in the process keeps its console printer: only our reads are silenced.
    from OCP.Message import Message

    messenger = Message.DefaultMessenger_s()
    n_before = messenger.Printers().Length()
    (tmp_path / "bad.step").write_text("ISO-10303-21;\nnonsense\n")
    with pytest.raises(InputError, match=r"bad\.step: OpenCASCADE cannot read .*: Line 3"):
        cad.read_surface(tmp_path / "bad.step")
    assert capfd.readouterr().out == ""
    assert messenger.Printers().Length() == n_before >= 1
    messenger.SendFail("probe after the read")
    assert "probe after the read" in capfd.readouterr().out


def test_clean_message():
    line = "**** ERR StepFile : Undefined Parsing: Line 3: Incorrect syntax: unexpected TYPE    ****"
    assert cad._clean_message(line) == "Line 3: Incorrect syntax: unexpected TYPE"
    assert len(cad._clean_message("x" * 1000)) == 200


@pytest.fixture(scope="module")
def iges_bytes(tmp_path_factory):
    """A small lofted blade written as IGES."""
    import numpy as np

    from bladerepair.section import fit_section
    from bladerepair.surface import loft
    from bladerepair.synth import preset

    blade = preset("compressor")
    sections = [fit_section(blade.section(float(h)).point2d(np.arange(60) / 60), height=float(h))
                for h in blade.heights(3)]
    path = tmp_path_factory.mktemp("iges") / "blade.igs"
    cad.write_iges(loft(sections, n_u=64), path)
    return path.read_bytes()


@pytest.mark.parametrize("fraction", [0.5, 0.8, 0.95])
def test_a_truncated_iges_file_is_refused(tmp_path, iges_bytes, fraction):
    # OpenCASCADE read these as valid: the part of the model that was left
    path = tmp_path / "cut.igs"
    path.write_bytes(iges_bytes[: int(len(iges_bytes) * fraction)])
    with pytest.raises(InputError, match="cut.igs: the IGES file ends without its Terminate line"):
        cad.read_surface(path)


def test_an_iges_file_with_lines_missing_is_refused(tmp_path, iges_bytes):
    lines = iges_bytes.splitlines(keepends=True)
    p_lines = [i for i, line in enumerate(lines) if line[72:73] == b"P"]
    path = tmp_path / "damaged.igs"
    path.write_bytes(b"".join(line for i, line in enumerate(lines) if i != p_lines[3]))
    with pytest.raises(InputError, match=r"Terminate line counts \d+ Parameter lines, the file has"):
        cad.read_surface(path)
    (tmp_path / "whole.igs").write_bytes(iges_bytes)
    assert cad.read_surface(tmp_path / "whole.igs").closed_u


@pytest.fixture(scope="module")
def step_text(tmp_path_factory):
    """A small lofted surface as written by ``write_step``."""
    import numpy as np

    from bladerepair.bspline import interpolate_closed
    from bladerepair.surface import loft_sections

    th = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    surf = loft_sections([interpolate_closed(np.c_[2 * np.cos(th), np.sin(th)] * s)
                          for s in (1.0, 1.3)], [0.0, 5.0], n_u=32)
    path = tmp_path_factory.mktemp("step") / "small.step"
    cad.write_step(surf, path)
    return path.read_text()


@pytest.fixture(scope="module")
def crashing_step(tmp_path_factory, step_text):
    """A STEP file that kills OCC's reader with SIGSEGV: one of our files with a 2D point made a
    B-spline curve (found by fuzzing; its checks let it through)."""
    assert "CARTESIAN_POINT('',(0.,0.))" in step_text
    path = tmp_path_factory.mktemp("crash") / "crash.step"
    path.write_text(step_text.replace("CARTESIAN_POINT('',(0.,0.))",
                                      "B_SPLINE_CURVE_WITH_KNOTS('',(0.,0.))", 1))
    return path


def test_a_file_that_crashes_the_reader_is_an_input_error(crashing_step):
    # read in this process, the file ends it with SIGSEGV (checked in a subprocess)
    code = "import sys; from bladerepair.io.cad import _read_surfaces; _read_surfaces(sys.argv[1])"
    proc = subprocess.run([sys.executable, "-c", code, str(crashing_step)], capture_output=True,
                          timeout=300, check=False)
    assert proc.returncode < 0
    with pytest.raises(InputError, match=r"crash\.step: OpenCASCADE crashed reading the file "
                                         r"\(signal \d+\): it is damaged"):
        cad.read_surface(crashing_step)
    # the child's own errors come back as they are
    with pytest.raises(InputError, match=r"missing\.step: no such file"):
        cad.read_surfaces(crashing_step.with_name("missing.step"))


def test_a_crashing_design_prints_one_line(tmp_path, crashing_step):
    proc = _run("compare", str(tmp_path / "out"), "--design", str(crashing_step))
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.splitlines() == [proc.stderr.strip()]
    assert "OpenCASCADE crashed reading the file" in proc.stderr


def test_an_overflowing_number_is_refused(step_text, tmp_path):
    # OCC reads 1.E400 as infinity without a word; the surface then has an infinite pole
    import re

    text = step_text
    pole = re.search(r"B_SPLINE_SURFACE_WITH_KNOTS\('',\d+,\d+,\(\s*\(\s*#(\d+)", text).group(1)
    bad = re.sub(rf"(#{pole} = CARTESIAN_POINT\('',\()([-\d.E+]+)", r"\g<1>1.E400", text, count=1)
    assert bad != text
    path = tmp_path / "inf.step"
    path.write_text(bad)
    with pytest.raises(InputError, match=r"inf\.step: the surface has infinite or NaN control "
                                         r"points or knots: a damaged number"):
        cad.read_surface(path)
