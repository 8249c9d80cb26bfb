"""`bladerepair simulate`: files that parse under the contract, determinism, exit code 2."""

from __future__ import annotations

import doctest
import time

import numpy as np
import pytest

import bladerepair.synth
import bladerepair.synth.blade
import bladerepair.synth.cmm
import bladerepair.synth.defect
from bladerepair.cli.main import main
from bladerepair.io.measurement import read_design_sections, read_measurements
from bladerepair.synth import Defect, preset, simulate_to_files


@pytest.mark.parametrize("module", [bladerepair.synth, bladerepair.synth.blade,
                                    bladerepair.synth.cmm, bladerepair.synth.defect])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_simulate_writes_contract_files(tmp_path, capsys):
    out = tmp_path / "damaged.csv"
    code = main(["simulate", "--preset", "turbine", "--sections", "7", "--defect-side", "suction",
                 "--defect-sections", "3:5", "--defect-width", "10", "--density", "--seed", "3",
                 "--out", str(out)])
    assert code == 0
    assert "damaged.csv" in capsys.readouterr().out
    m = read_measurements(out)
    assert list(m.section_ids) == [1, 2, 3, 4, 5, 6, 7]
    assert m.status == ("intact", "intact", "defective", "defective", "defective", "intact", "intact")
    blade = preset("turbine")
    assert np.allclose(m.heights, blade.heights(7))
    assert any("turbine" in c for c in m.comments)
    design = tmp_path / "damaged_design.csv"
    ids, points = read_design_sections(design)
    assert set(ids.tolist()) == set(range(1, 8))
    assert np.all(np.bincount(ids)[1:] >= 2000)
    for sid, h in zip(m.section_ids, m.heights, strict=True):
        assert np.all(points[ids == sid, 2] == h)
        # the design points lie exactly on the exact section
        _, dist = blade.section(h).project(points[ids == sid])
        assert np.max(np.abs(dist)) < 1e-12
    text = design.read_text()
    assert text.startswith("# bladerepair simulate") and "\nsection,x,y,z\n" in text


def test_simulate_with_probe_radius_writes_normals(tmp_path):
    out = tmp_path / "fan.csv"
    design = tmp_path / "elsewhere.csv"
    assert main(["simulate", "--preset", "fan", "--heights", "40,120,200", "--probe-radius", "1",
                 "--points-per-part", "12", "--no-status", "--out", str(out),
                 "--design", str(design)]) == 0
    m = read_measurements(out)
    assert not m.has_status and m.has_normals
    assert design.exists() and not (tmp_path / "fan_design.csv").exists()
    blade = preset("fan")
    for i, h in enumerate(m.heights):
        section = blade.section(h)
        n = m.normals[i]
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
        _, dist = section.project(m.points[i])
        assert np.allclose(dist, 1.0, atol=1e-2)  # probe radius 1 mm, noise 1 um
        assert m.points[i].shape[0] == 4 * 11


def test_same_arguments_give_the_same_files(tmp_path):
    args = ["simulate", "--preset", "compressor", "--sections", "5", "--defect-side",
            "leading_edge", "--defect-sections", "2:3", "--defect-width", "2"]
    assert main([*args, "--out", str(tmp_path / "a.csv")]) == 0
    assert main([*args, "--out", str(tmp_path / "b.csv")]) == 0
    assert main([*args, "--seed", "1", "--out", str(tmp_path / "c.csv")]) == 0
    a, b, c = ((tmp_path / f"{x}.csv").read_bytes() for x in "abc")
    assert a == b and a != c
    assert (tmp_path / "a_design.csv").read_bytes() == (tmp_path / "b_design.csv").read_bytes()


@pytest.mark.parametrize(
    "args, option",
    [
        (["--preset", "propeller"], "--preset"),
        (["--sections", "0"], "--sections"),
        (["--sections", "abc"], "--sections"),
        (["--heights", "10,5"], "--heights"),
        (["--heights", "10,x"], "--heights"),
        (["--heights", "500"], "--heights"),
        (["--noise", "-0.001"], "--noise"),
        (["--probe-radius", "0"], "--probe-radius"),
        (["--points-per-part", "1"], "--points-per-part"),
        (["--density"], "--density"),
        (["--density-fraction", "1.5"], "--density-fraction"),
        (["--design-points", "100"], "--design-points"),
        (["--defect-side", "tip", "--defect-sections", "2:3", "--defect-width", "3"], "--defect-side"),
        (["--defect-side", "suction", "--defect-sections", "2:3", "--defect-width", "0"],
         "--defect-width"),
        (["--defect-side", "suction", "--defect-sections", "2:3", "--defect-width", "-2"],
         "--defect-width"),
        (["--defect-side", "suction", "--defect-sections", "3:20", "--defect-width", "3"],
         "--defect-sections"),
        (["--defect-side", "suction", "--defect-sections", "0:2", "--defect-width", "3"],
         "--defect-sections"),
        (["--defect-side", "suction", "--defect-sections", "1:11", "--defect-width", "3"],
         "--defect-sections"),
        (["--defect-side", "suction", "--defect-sections", "a-b", "--defect-width", "3"],
         "--defect-sections"),
        (["--defect-side", "suction", "--defect-width", "3"], "--defect-sections"),
        (["--defect-side", "suction", "--defect-sections", "2:3", "--defect-center", "2",
          "--defect-width", "3"], "--defect-center"),
        (["--defect-width", "3"], "--defect-side"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, args, option):
    out = tmp_path / "x.csv"
    try:
        code = main(["simulate", *args, "--out", str(out)])
    except SystemExit as exc:  # argparse's own type errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and option in err, err
    assert not out.exists()


def test_missing_out_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--preset", "compressor"])
    assert exc.value.code == 2
    assert "--out" in capsys.readouterr().err


def test_help_describes_options_with_units(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for word in ("--preset", "--defect-width", "--noise", "--probe-radius", "--density", "mm",
                 "--design", "--seed"):
        assert word in text


def test_design_file_is_fast(tmp_path):
    start = time.perf_counter()
    result = simulate_to_files(tmp_path / "m.csv", blade="fan", n_sections=20,
                               defect=Defect("pressure", 0.5, 12.0, sections=(8, 12)))
    elapsed = time.perf_counter() - start
    assert result.design_path.stat().st_size > 0
    # typically ~0.6 s on one core for 20 sections x 2000 design points; generous for loaded CI
    assert elapsed < 5.0


def test_design_must_differ_from_out(tmp_path, capsys):
    out = tmp_path / "m.csv"
    assert main(["simulate", "--out", str(out), "--design", str(out)]) == 2
    assert "--design" in capsys.readouterr().err
    assert not out.exists()


def test_too_wide_defect_exits_2(tmp_path, capsys):
    out = tmp_path / "m.csv"
    code = main(["simulate", "--defect-side", "suction", "--defect-sections", "2:3",
                 "--defect-width", "60", "--out", str(out)])
    assert code == 2
    assert "defect width" in capsys.readouterr().err
    assert not out.exists()
