"""The measurement file (contract, section 1) and design sections: reading, checking, writing."""

from __future__ import annotations

import hashlib
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bladerepair.errors import InputError
from bladerepair.io.measurement import (
    InputWarning,
    Measurement,
    compensate_probe,
    parse_axis,
    read_design_sections,
    read_measurements,
    write_design_sections,
    write_measurements,
)
from bladerepair.tolerances import Tolerances

N_RING = 10  # points per section in the small files


def ring(n: int = N_RING, *, height: float = 0.0, chord: float = 40.0) -> np.ndarray:
    """(n, 3) points on an ellipse in the plane z = height: a stand-in for a blade section."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.c_[0.5 * chord * np.cos(t), 4.0 * np.sin(t), np.full(n, height)]


def ring_normals(n: int = N_RING) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.c_[np.cos(t), np.sin(t), np.zeros(n)]


def lines_of(n_sections: int = 3, *, status: bool = True, normals: bool = False) -> list[str]:
    """A valid measurement file as lines: line 1 a comment, line 2 the header, data from line 3."""
    header = "section,x,y,z" + (",status" if status else "") + (",nx,ny,nz" if normals else "")
    lines = ["# part: test blade", header]
    for s in range(1, n_sections + 1):
        p = ring(height=5.0 * s)
        q = ring_normals()
        for k in range(N_RING):
            row = f"{s},{p[k, 0]:.6f},{p[k, 1]:.6f},{p[k, 2]:.3f}"
            row += ",intact" if status else ""
            row += f",{q[k, 0]:.9f},{q[k, 1]:.9f},{q[k, 2]:.9f}" if normals else ""
            lines.append(row)
    return lines


def data_line(section: int, k: int) -> int:
    """Line number of the k-th point of a section in :func:`lines_of`."""
    return 3 + (section - 1) * N_RING + k


@pytest.fixture
def write(tmp_path):
    """write(lines or bytes, name=...) -> path of the file."""

    def _write(content, name="measured.csv", newline="\n"):
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_bytes((newline.join(content) + newline).encode())
        return path

    return _write


def read_error(path, **kwargs) -> str:
    """The message of the InputError that reading ``path`` raises, checked to be one line."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        with pytest.raises(InputError) as info:
            read_measurements(path, **kwargs)
    message = str(info.value)
    assert len(message.splitlines()) == 1 and "\r" not in message, message
    assert message.startswith(f"{path}: "), message
    assert "; " in message, message  # what is wrong; how to fix it
    return message


# --- valid files -----------------------------------------------------------------------------------


def test_reads_a_valid_file(write):
    path = write(lines_of(3))
    m = read_measurements(path)
    assert isinstance(m, Measurement)
    assert m.path == str(path)
    assert m.n_sections == 3 and m.n_points == 30
    assert m.section_ids.tolist() == [1, 2, 3]
    np.testing.assert_allclose(m.heights, [5.0, 10.0, 15.0], atol=1e-12)
    assert m.status == ("intact", "intact", "intact")
    assert m.normals == (None, None, None) and not m.has_normals
    assert m.comments == ("part: test blade",)
    np.testing.assert_allclose(m.points[1], ring(height=10.0), atol=1e-6)  # 6 written decimals
    assert m.rows[1].tolist() == [data_line(2, k) for k in range(N_RING)]
    assert m.frame.axis.tolist() == [0.0, 0.0, 1.0]


def test_arrays_are_read_only(write):
    m = read_measurements(write(lines_of(2, normals=True)))
    for array in (m.section_ids, m.heights, m.points[0], m.normals[0], m.rows[0], m.frame.axis):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0


def test_bom_and_crlf(write):
    text = "\r\n".join(lines_of(2)) + "\r\n"
    path = write(b"\xef\xbb\xbf" + text.encode())
    m = read_measurements(path)
    assert m.comments == ("part: test blade",)
    assert m.rows[0][0] == 3  # the BOM and \r\n do not shift the line numbers
    np.testing.assert_allclose(m.points[0], ring(height=5.0), atol=1e-6)


def test_old_mac_line_endings(write):
    m = read_measurements(write(lines_of(2), newline="\r"))
    assert m.n_sections == 2 and m.rows[1][-1] == data_line(2, N_RING - 1)


def test_rows_are_physical_lines_past_blanks_and_comments(write):
    lines = lines_of(2)
    lines = ["", "#  a comment  ", "##another", "", *lines[1:3], "", ",,,", *lines[3:]]
    m = read_measurements(write(lines))
    assert m.comments == ("a comment", "another")
    # header on line 5, first point on 6, then a blank and a ',,,' line
    assert m.rows[0][:3].tolist() == [6, 9, 10]


def test_column_names_any_case_order_and_blanks(write):
    lines = lines_of(2)
    body = [",".join(reversed(line.split(","))) for line in lines[2:]]
    m = read_measurements(write([' STATUS , Z,"y", X ,Section', *body]))
    assert m.section_ids.tolist() == [1, 2]
    np.testing.assert_allclose(m.points[0], ring(height=5.0), atol=1e-6)


def test_status_any_case_and_without_column(write):
    lines = lines_of(2)
    lines[2 : 2 + N_RING] = [
        line.replace("intact", " Defective ") for line in lines[2 : 2 + N_RING]
    ]
    assert read_measurements(write(lines)).status == ("defective", "intact")
    assert read_measurements(write(lines_of(2, status=False))).status == (None, None)


def test_section_ids_need_not_be_contiguous_and_may_be_written_as_floats(write):
    lines = lines_of(2)
    lines[2:] = [
        line.replace("1,", "-3.0,", 1) if line.startswith("1,") else line.replace("2,", "40,", 1)
        for line in lines[2:]
    ]
    assert read_measurements(write(lines)).section_ids.tolist() == [-3, 40]


def test_rows_of_a_section_may_be_in_any_order(write):
    lines = lines_of(3)
    data = lines[2:]
    rng = np.random.default_rng(3)
    order = rng.permutation(len(data))
    m = read_measurements(write([*lines[:2], *[data[i] for i in order]]))
    assert m.section_ids.tolist() == [1, 2, 3]
    # file order within a section, and rows point at the shuffled lines
    for s in range(3):
        assert np.all(np.diff(m.rows[s]) > 0)
        for point, row in zip(m.points[s], m.rows[s], strict=True):
            x = float(data[order[row - 3]].split(",")[1])
            assert point[0] == x


def test_unknown_columns_warn_and_are_ignored(write):
    lines = lines_of(2)
    lines[1] += ",temperature,stauts"
    lines[2:] = [line + ",21.5,x" for line in lines[2:]]
    with pytest.warns(
        InputWarning,
        match=r"line 2: ignoring unknown columns 'temperature', 'stauts' \(is 'status' meant\?\)",
    ):
        m = read_measurements(write(lines))
    assert m.n_sections == 2


def test_normals_are_read_and_normalised(write):
    lines = lines_of(2, status=False, normals=True)
    lines[2] = lines[2].rsplit(",", 3)[0] + ",1.0004,0,0"  # within the 1e-3 tolerance
    m = read_measurements(write(lines))
    assert m.has_normals
    np.testing.assert_allclose(np.linalg.norm(m.normals[0], axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(m.normals[1], ring_normals(), atol=1e-9)


def test_other_stack_axis(write, tmp_path):
    # the same blade turned so that it stacks along +x: sections are planes x = const
    ids = np.repeat([1, 2, 3], N_RING)
    points = np.vstack([ring(height=5.0 * s) for s in (1, 2, 3)])[:, [2, 1, 0]] * [1, 1, -1]
    path = tmp_path / "x.csv"
    write_measurements(path, ids, points)
    m = read_measurements(path, stack_axis="1,0,0")
    np.testing.assert_allclose(m.heights, [5.0, 10.0, 15.0], atol=1e-12)
    np.testing.assert_allclose(m.frame.axis, [1, 0, 0])
    assert "not planar" in read_error(path)  # with the default +z they are not sections


def test_the_input_file_is_not_modified(write):
    path = write(lines_of(2))
    before = (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns)
    read_measurements(path)
    assert (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns) == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


def test_section_accessors(write):
    m = read_measurements(write(lines_of(3, normals=True)))
    i = m.index_of(2)
    assert i == 1
    s = m.section(i)
    assert s.section_id == 2 and s.status == "intact" and s.n_points == N_RING
    assert s.height == pytest.approx(10.0)
    np.testing.assert_allclose(s.uv, ring()[:, :2], atol=1e-6)
    assert m.section(-1).section_id == 3
    with pytest.raises(IndexError):
        m.section(3)
    with pytest.raises(InputError, match=r"section 7: no such section; the sections are 1, 2, 3"):
        m.index_of(7)


# --- writing and the round trip ----------------------------------------------------------------


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(11)
    ids = np.repeat([2, 5, 9], 12)
    points = np.vstack([ring(12, height=h) for h in (1.0, 7.25, 20.0)])
    points[:, :2] += rng.normal(scale=1e-3, size=(len(points), 2)) * np.pi  # awkward digits
    normals = rng.normal(size=points.shape)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    status = ["intact"] * 12 + ["defective"] * 12 + ["intact"] * 12
    order = rng.permutation(len(ids))
    path = tmp_path / "m.csv"
    write_measurements(
        path,
        ids[order],
        points[order],
        status=[status[i] for i in order],
        normals=normals[order],
        comments=["part: HPT blade 12345", "operator: A. N. Other"],
    )
    m = read_measurements(path)
    assert m.section_ids.tolist() == [2, 5, 9]
    assert m.status == ("intact", "defective", "intact")
    assert m.comments == ("part: HPT blade 12345", "operator: A. N. Other")
    back = np.empty_like(points)
    back_normals = np.empty_like(points)
    for s in range(3):
        back[m.rows[s] - 4] = m.points[s]  # two comments and the header: data from line 4
        back_normals[m.rows[s] - 4] = m.normals[s]
    # the contract asks 1e-9 mm; repr makes the round trip exact
    np.testing.assert_array_equal(back, points[order])
    np.testing.assert_allclose(back_normals, normals[order], rtol=0, atol=1e-15)  # renormalised
    header = path.read_text().splitlines()[2]
    assert header == "section,status,x,y,z,nx,ny,nz"


def test_writer_minimal_columns(tmp_path):
    path = tmp_path / "m.csv"
    write_measurements(path, np.repeat([1, 2], N_RING), np.vstack([ring(height=0), ring(height=1)]))
    assert path.read_text().splitlines()[0] == "section,x,y,z"
    assert read_measurements(path).status == (None, None)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"points": np.zeros((3, 2))}, "points must have shape"),
        ({"points": np.full((3, 3), np.nan)}, "finite"),
        ({"section_ids": [1.5, 1, 1]}, "whole numbers"),
        ({"status": ["intact", "broken", "intact"]}, "broken"),
        ({"normals": np.zeros((2, 3))}, "normals must have shape"),
    ],
)
def test_writer_refuses_bad_arrays(tmp_path, kwargs, match):
    args = {"section_ids": [1, 1, 1], "points": np.zeros((3, 3))} | kwargs
    with pytest.raises(ValueError, match=match):
        write_measurements(tmp_path / "m.csv", args.pop("section_ids"), args.pop("points"), **args)
    assert list(tmp_path.iterdir()) == []


def test_writer_never_overwrites_the_input(tmp_path):
    path = tmp_path / "m.csv"
    write_measurements(path, np.repeat([1], N_RING), ring())
    before = path.read_bytes()
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_measurements(path, np.repeat([1], N_RING), ring() + 1, protected=[path])
    assert path.read_bytes() == before


def test_design_sections_round_trip(tmp_path):
    ids = np.repeat([1, 2], 50)
    points = np.vstack([ring(50, height=0.0), ring(50, height=3.0)])
    path = tmp_path / "design.csv"
    write_design_sections(path, ids, points, comments=["design rev B"])
    back_ids, back = read_design_sections(path)
    np.testing.assert_array_equal(back_ids, ids)
    np.testing.assert_array_equal(back, points)
    assert path.read_text().splitlines()[:2] == ["# design rev B", "section,x,y,z"]


def test_design_sections_errors(tmp_path):
    path = tmp_path / "design.csv"
    path.write_text("section,x,y,z\n1,0,0,0\n1,0,zero,0\n")
    with pytest.raises(InputError, match=r"design.csv: line 3: column 'y' is not a number: 'zero'"):
        read_design_sections(path)
    path.write_text("section,x,z\n1,0,0\n")
    with pytest.raises(InputError, match=r"line 1: missing required column 'y'"):
        read_design_sections(path)


# --- every bad input: one line naming the file and the line or section -----------------------------

L3 = data_line(1, 0)  # the first data line: 3
L5 = data_line(1, 2)  # a later point of section 1: 5


def _replace(lines, index, text):
    lines[index - 1] = text
    return lines


BAD_FILES = {
    # name: (edit of the valid lines, text expected in the message)
    "missing column": (
        lambda L: _replace(L, 2, "secton,x,y,z,status"),
        "line 2: missing required column 'section' (is 'secton' meant?)",
    ),
    "missing column with a unit": (
        lambda L: _replace(L, 2, "section,X [mm],y,z,status"),
        "line 2: missing required column 'x' (is 'X [mm]' meant?)",
    ),
    "two missing columns": (
        lambda L: _replace(L, 2, "section,a,b,z,status"),
        "line 2: missing required columns 'x', 'y'",
    ),
    "duplicate column": (
        lambda L: _replace(L, 2, "section,x,y,z,X"),
        "line 2: column 'x' appears twice (columns 2 and 5)",
    ),
    "semicolons": (
        lambda L: [line.replace(",", ";") for line in L],
        "line 2: the header is a single column 'section;x;y;z;status': the file seems to be separated by semicolons",
    ),
    "data where the header should be": (
        lambda L: L[2:],
        "line 1: the first row is data, not a header",
    ),
    "header commented out": (
        lambda L: ["# " + L[1], *L[2:]],
        "line 1: the header is commented out",
    ),
    "header only": (lambda L: L[:2], "line 2: the header has no data rows below it"),
    "only comments": (
        lambda L: ["# a", "", "# b"],
        "line 3: there are only comment lines, no header",
    ),
    "empty file": (lambda L: [], "the file is empty"),
    "blank file": (lambda L: ["", "   ", ""], "the file is empty"),
    "too many values": (
        lambda L: _replace(L, L5, L[L5 - 1] + ",7"),
        f"line {L5}: 6 values, but the header (line 2) has 5 columns",
    ),
    "too few values": (
        lambda L: _replace(L, L5, "1,2,3"),
        f"line {L5}: 3 values, but the header (line 2) has 5 columns",
    ),
    "broken quote": (
        lambda L: _replace(L, L5, '1,"2,3,4,intact'),
        f"line {L5}: cannot split the row into values",
    ),
    "comment below the header": (
        lambda L: [*L[:4], "# late note", *L[4:]],
        "line 5: a comment line below the header",
    ),
    "not a number": (
        lambda L: _replace(L, L5, "1,abc,0,5,intact"),
        f"line {L5}: column 'x' is not a number: 'abc'",
    ),
    "decimal comma": (
        lambda L: _replace(L, L5, '1,"12,5",0,5,intact'),
        f"line {L5}: column 'x' is not a number: '12,5'",
    ),
    "empty value": (lambda L: _replace(L, L5, "1,2,,5,intact"), f"line {L5}: column 'y' is empty"),
    "nan": (lambda L: _replace(L, L5, "1,2,3,NaN,intact"), f"line {L5}: column 'z' is NaN"),
    "infinite": (
        lambda L: _replace(L, L5, "1,-inf,3,5,intact"),
        f"line {L5}: column 'x' is infinite ('-inf')",
    ),
    "overflow": (
        lambda L: _replace(L, L5, "1,1e999,3,5,intact"),
        f"line {L5}: column 'x' is infinite ('1e999')",
    ),
    "absurd value": (
        lambda L: _replace(L, L5, "1,3e12,3,5,intact"),
        f"line {L5}: column 'x' is 3e+12 mm, beyond",
    ),
    "fractional section": (
        lambda L: _replace(L, L5, "2.5,1,0,5,intact"),
        f"line {L5}: the section id '2.5' is not a whole number",
    ),
    "letter section": (
        lambda L: _replace(L, L5, "A,1,0,5,intact"),
        f"line {L5}: the section id 'A' is not a whole number",
    ),
    "empty section": (
        lambda L: _replace(L, L5, ",1,0,5,intact"),
        f"line {L5}: the section id is empty",
    ),
    "unknown status": (
        lambda L: _replace(L, L5, L[L5 - 1].replace("intact", "broken")),
        f"line {L5}: unknown status 'broken'; write intact or defective",
    ),
    "empty status": (
        lambda L: _replace(L, L5, L[L5 - 1].replace("intact", "")),
        f"line {L5}: the status is empty",
    ),
    "mixed status": (
        lambda L: _replace(L, L5, L[L5 - 1].replace("intact", "defective")),
        f"section 1: mixed status: line {L3} says intact but line {L5} says defective",
    ),
    "too few points": (
        lambda L: [*L[:2], *L[2 : 2 + 5], *L[2 + N_RING :]],
        "section 1: only 5 points (lines 3, 4, 5, 6, 7); a section needs at least 10",
    ),
    # 9 passed the reader once and then failed in the fit, naming neither file nor section
    "too few points for the fit": (
        lambda L: [*L[:2], *L[2 : 2 + 9], *L[2 + N_RING :]],
        "section 1: only 9 points (lines 3, 4, 5, 6, 7, 8, 9, 10, 11); a section needs at least 10",
    ),
    "duplicate point": (
        lambda L: _replace(L, L5, L[L3 - 1]),
        f"section 1: lines {L3} and {L5} are the same point (0 mm apart",
    ),
    "near-duplicate point": (
        lambda L: _replace(L, L5, L[L3 - 1].replace(",5.000,", ",5.0000001,")),
        f"section 1: lines {L3} and {L5} are the same point (1e-07 mm apart",
    ),
    "not planar": (
        lambda L: _replace(L, L5, L[L5 - 1].replace(",5.000,", ",5.5,")),
        f"section 1: not planar: line {L5} is 0.45 mm from the section plane",
    ),
    "heights not ascending": (
        lambda L: [*L[:2], *[line.replace(",15.000,", ",1.000,") for line in L[2:]]],
        "section 3: its height 1 mm is not above the 10 mm of section 2",
    ),
    "equal heights": (
        lambda L: [*L[:2], *[line.replace(",15.000,", ",10.000,") for line in L[2:]]],
        "section 3: its height 10 mm is not above the 10 mm of section 2",
    ),
}


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_bad_input_is_one_line_naming_file_and_place(write, name):
    edit, expected = BAD_FILES[name]
    path = write(edit(lines_of(3)))
    message = read_error(path)
    assert expected in message, message


NORMAL_FILES = {
    "only some normal columns": (
        lambda L: [L[0], L[1] + ",nx,ny", *[line + ",1,0" for line in L[2:]]],
        "line 2: only nx, ny of the normal columns nx, ny, nz; give all three",
    ),
    "normal not unit": (
        lambda L: _replace(L, L5, L[L5 - 1].rsplit(",", 3)[0] + ",0.5,0,0"),
        f"line {L5}: the probe direction (nx, ny, nz) has length 0.5, not 1",
    ),
    "zero normal": (
        lambda L: _replace(L, L5, L[L5 - 1].rsplit(",", 3)[0] + ",0,0,0"),
        f"line {L5}: the probe direction (nx, ny, nz) has length 0, not 1",
    ),
    "huge normal": (
        lambda L: _replace(L, L5, L[L5 - 1].rsplit(",", 3)[0] + ",1e300,1e300,0"),
        f"line {L5}: the probe direction (nx, ny, nz) has length inf",
    ),
}


@pytest.mark.parametrize("name", list(NORMAL_FILES))
def test_bad_normals(write, name):
    edit, expected = NORMAL_FILES[name]
    lines = lines_of(2, status=False, normals=True)
    if name == "only some normal columns":
        lines = lines_of(2, status=False)
    message = read_error(write(edit(lines)))
    assert expected in message, message


def test_the_first_bad_line_is_reported(write):
    lines = lines_of(3)
    lines[20] = "2,1,0,10,broken"  # line 21
    lines[9] = "1,x,0,5,intact"  # line 10, a different column and kind of problem
    lines[14] = "1,2"  # line 15, a row that cannot be split into the columns
    assert ": line 10: column 'x'" in read_error(write(lines))
    lines[9] = lines_of(3)[9]
    assert ": line 15: 2 values" in read_error(write(lines))


def test_missing_file_and_folder(tmp_path):
    assert "no such file; check the path" in read_error(tmp_path / "absent.csv")
    assert "is a folder, not a file" in read_error(tmp_path)


def test_non_utf8(write):
    lines = lines_of(2)
    lines[3] = lines[3] + ",café"  # line 4; the extra value would be an error too, but later
    path = write("\n".join(lines).encode("latin-1"))
    message = read_error(path)
    assert (
        "line 4: byte" in message and "(0xe9" in message and "re-save the file as UTF-8" in message
    )


def test_utf16(write):
    path = write("\n".join(lines_of(2)).encode("utf-16"))
    assert "line 1: the file is UTF-16 text" in read_error(path)


def test_utf16_without_bom(write):
    path = write("\n".join(lines_of(2)).encode("utf-16-le"))
    assert "line 1: a NUL byte" in read_error(path)


def test_tolerances_are_passed_in(write):
    lines = _replace(lines_of(2), L5, lines_of(2)[L5 - 1].replace(",5.000,", ",5.03,"))
    read_measurements(write(lines))  # 0.027 mm off the mean: within the default 0.05 mm
    assert "not planar" in read_error(write(lines), tol=Tolerances(planarity=0.01))


def test_duplicates_are_only_within_a_section(write):
    # the same (x, y) in two sections is normal; the same (x, y, z) with two ids is a height problem
    read_measurements(write(lines_of(3)))
    lines = lines_of(2)
    lines.append(lines[2].replace("1,", "3,", 1))  # a copy of a point of section 1, labelled 3
    assert "section 3: only 1 point (line 23)" in read_error(write(lines))



def test_a_place_probed_twice_is_read_as_one_point(write):
    # a second probe hit 3 µm from a point of section 2 (line 14), added at the end of the file:
    # two points a probe-noise width apart cannot be ordered round the section
    lines = lines_of(2, normals=True)
    x, y, z, *rest = lines[data_line(2, 1) - 1].split(",")[1:]
    lines.append(",".join(["2", f"{float(x) + 0.003:.6f}", y, z, *rest]))
    with pytest.warns(InputWarning, match=r"section 2: lines 14 and 23 are 0\.003 mm apart, "
                      r"under 5 % of their .* read as one place probed twice, at their mean"):
        m = read_measurements(write(lines))
    assert [len(p) for p in m.points] == [N_RING, N_RING]
    assert m.rows[1].tolist() == list(range(13, 23))             # the first line kept
    np.testing.assert_allclose(m.points[1][1], ring(height=10.0)[1] + [0.0015, 0, 0], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(m.normals[1], axis=1), 1.0, atol=1e-12)
    # the rest of the file as read without the extra row
    ref = read_measurements(write(lines[:-1], name="plain.csv"))
    np.testing.assert_array_equal(m.points[0], ref.points[0])
    np.testing.assert_allclose(np.delete(m.points[1], 1, 0), np.delete(ref.points[1], 1, 0))


def test_dense_runs_and_repeats_beyond_the_fraction_are_kept(write):
    # an evenly spaced dense run (0.04 mm apart, against ~12 mm round the ring) is not a repeat, nor is a
    # second hit 10 % of the spacing to the next points away; Tolerances(repeat=0) keeps all
    t = np.linspace(0.0, 0.05, 6)
    dense = np.c_[20 * np.cos(t), 4 * np.sin(t) + 0.001 * np.arange(6), np.full(6, 5.0)]
    p = np.r_[ring(height=5.0)[1:], dense]
    lines = ["section,x,y,z"] + [f"1,{a:.6f},{b:.6f},{c:.3f}" for a, b, c in p]
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        assert len(read_measurements(write(lines)).points[0]) == len(p)
        twice = lines + [f"1,{p[0, 0]:.6f},{p[0, 1] + 0.1 * 12.0:.6f},5.000"]
        assert len(read_measurements(write(twice, name="b.csv")).points[0]) == len(p) + 1
        close = lines + [f"1,{p[0, 0]:.6f},{p[0, 1] + 0.002:.6f},5.000"]
        kept = read_measurements(write(close, name="c.csv"), tol=Tolerances(repeat=0.0))
        assert len(kept.points[0]) == len(p) + 1

# --- helpers: axis, probe radius -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0,0,1", [0, 0, 1]),
        (" 0 , 0 , 2 ", [0, 0, 1]),
        ("1 1 0", [2**-0.5, 2**-0.5, 0]),
        ((0, -3, 0), [0, -1, 0]),
    ],
)
def test_parse_axis(text, expected):
    np.testing.assert_allclose(parse_axis(text), expected, atol=1e-15)


@pytest.mark.parametrize(
    "text", ["0,0", "0,0,1,0", "a,b,c", "", "nan,0,1", "inf,0,0", "0,0,0", (0, 0, 0), 5]
)
def test_parse_axis_errors(text):
    with pytest.raises(InputError, match=r"^--stack-axis: .*; .*e\.g\. 0,0,1$"):
        parse_axis(text)


def test_bad_stack_axis_in_reader(write):
    with pytest.raises(InputError, match="--stack-axis"):
        read_measurements(write(lines_of(2)), stack_axis="0,0")


def test_compensate_probe(write):
    points = ring()
    normals = ring_normals()
    np.testing.assert_allclose(compensate_probe(points, normals, 0.5), points - 0.5 * normals)
    with pytest.raises(InputError, match="--probe-radius needs the probe directions"):
        compensate_probe(points, None, 0.5)
    for radius in (-1.0, float("nan"), "big"):
        with pytest.raises(InputError, match="--probe-radius"):
            compensate_probe(points, normals, radius)


def test_measurement_compensated(write):
    path = write(lines_of(2, status=False, normals=True))
    m = read_measurements(path)
    c = m.compensated(0.5)
    np.testing.assert_allclose(c.points[0], m.points[0] - 0.5 * m.normals[0])
    np.testing.assert_allclose(c.heights, m.heights)  # in-plane probe directions
    assert c.rows[0].tolist() == m.rows[0].tolist()
    no_normals = read_measurements(write(lines_of(2), name="plain.csv"))
    with pytest.raises(InputError, match=r"plain.csv: --probe-radius needs the probe directions"):
        no_normals.compensated(0.5)


def test_large_file_is_read_quickly(tmp_path):
    # 5e4 rows: vectorised parsing takes well under a second; a per-value loop or quadratic check
    # would take many
    n_sections, n = 50, 1000
    ids = np.repeat(np.arange(1, n_sections + 1), n)
    points = np.vstack([ring(n, height=2.0 * s) for s in range(n_sections)])
    path = tmp_path / "big.csv"
    write_measurements(path, ids, points, status=["intact"] * len(ids))
    start = time.perf_counter()
    m = read_measurements(path)
    elapsed = time.perf_counter() - start
    assert m.n_points == n_sections * n
    assert elapsed < 5.0, elapsed  # generous: about 0.5 s on a 2-core machine


# --- property tests: any bytes either parse or raise InputError ----------------------------------


def _read_or_input_error(path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        try:
            read_measurements(path)
        except InputError as exc:
            message = str(exc)
            assert len(message.splitlines()) == 1, message
            assert message.startswith(str(path)), message


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=400))
def test_random_bytes_parse_or_raise_input_error(tmp_path, data):
    path = tmp_path / "random.csv"
    path.write_bytes(data)
    _read_or_input_error(path)


_VALID_ROWS = [
    line.split(",") for line in lines_of(3, normals=True)[1:]
]  # header + 30 rows of 8 cells
_NASTY = [
    "",
    " ",
    "nan",
    "inf",
    "-",
    "1e309",
    "2.5",
    "A",
    "defective",
    "INTACT",
    "0",
    "-0",
    "9" * 30,
    "1e7",
    '"',
    '"1"',
    "#",
    "é",
    "\x00",
    "\ufeff",
    "\u2028",
    "\r",
    "\n",
    ",",
    "1,2",
    "0.7071",
]

_cell_edit = st.tuples(
    st.just("cell"),
    st.integers(0, 30),
    st.integers(0, 7),
    st.sampled_from(_NASTY) | st.text(max_size=5) | st.floats(allow_nan=True).map(repr),
)
_row_edit = st.tuples(
    st.just("row"),
    st.integers(1, 30),
    st.integers(1, 30),
    st.sampled_from(["delete", "copy", "move to its section", "relabel"]),
)
_byte_edit = st.tuples(
    st.just("bytes"), st.integers(0, 3000), st.integers(0, 4), st.binary(max_size=3)
)


def _apply(edits) -> bytes:
    rows = [list(r) for r in _VALID_ROWS]
    for kind, a, b, value in edits:
        if kind == "cell" and a < len(rows) and b < len(rows[a]):
            rows[a][b] = value
        elif kind == "row" and max(a, b) < len(rows):
            if value == "delete":
                del rows[a]
            elif value == "copy":  # a duplicate point, or a point copied into another section
                rows[b] = [rows[b][0], *rows[a][1:]]
            elif value == "move to its section":  # a section that is too small, or not planar
                rows[a][0] = rows[b][0]
            else:  # ids out of height order
                rows[a][0], rows[b][0] = rows[b][0], rows[a][0]
    data = ("# comment\n" + "\n".join(",".join(r) for r in rows) + "\n").encode(
        "utf-8", "surrogatepass"
    )
    for kind, a, b, value in edits:
        if kind == "bytes":
            data = data[:a] + value + data[a + b :]
    return data


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    edits=st.lists(st.one_of(_cell_edit, _cell_edit, _row_edit, _byte_edit), min_size=0, max_size=3)
)
def test_near_valid_files_parse_or_raise_input_error(tmp_path, edits):
    path = tmp_path / "near.csv"
    path.write_bytes(_apply(edits))
    _read_or_input_error(path)
