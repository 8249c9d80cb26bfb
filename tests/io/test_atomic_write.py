"""Atomic output (bladerepair.io.atomic)."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from bladerepair.errors import InputError
from bladerepair.io.atomic import (
    atomic_write,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    check_not_protected,
    json_safe,
)


def leftovers(folder) -> list[str]:
    """Temporary files left in ``folder``."""
    return sorted(
        p.name for p in folder.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp")
    )


def test_writes_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "out.csv"
    with atomic_write(target) as f:
        f.write("a,b\n1,2\n")
        # while the block runs, the data are in a hidden temporary in the same folder
        assert not target.exists()
        assert len(leftovers(tmp_path)) == 1
    assert target.read_text() == "a,b\n1,2\n"
    assert leftovers(tmp_path) == []


def test_text_mode_writes_unix_newlines_and_utf8(tmp_path):
    target = tmp_path / "t.txt"
    atomic_write_text(target, "µm\nline\n")
    assert target.read_bytes() == "µm\nline\n".encode()


def test_binary_mode(tmp_path):
    target = tmp_path / "b.bin"
    atomic_write_bytes(target, b"\x00\x01\xff")
    assert target.read_bytes() == b"\x00\x01\xff"


@pytest.mark.parametrize("error", [RuntimeError("disk on fire"), KeyboardInterrupt()])
def test_failure_mid_write_keeps_the_previous_file(tmp_path, error):
    target = tmp_path / "summary.json"
    target.write_text("previous")
    with pytest.raises(type(error)):
        with atomic_write(target) as f:
            f.write("half of the new con")
            raise error
    assert target.read_text() == "previous"
    assert leftovers(tmp_path) == []


def test_failure_on_a_new_file_leaves_nothing(tmp_path):
    target = tmp_path / "new.txt"
    with pytest.raises(ValueError):
        with atomic_write(target) as f:
            f.write("x")
            raise ValueError("stop")
    assert list(tmp_path.iterdir()) == []


def test_refuses_to_overwrite_a_protected_input(tmp_path):
    source = tmp_path / "measured.csv"
    source.write_text("section,x,y,z\n")
    spelled_otherwise = tmp_path / "sub" / ".." / "measured.csv"
    (tmp_path / "sub").mkdir()
    for target in (source, spelled_otherwise, str(source)):
        with pytest.raises(InputError, match="refusing to overwrite the input file") as info:
            atomic_write_text(target, "oops", protected=(source,))
        assert "\n" not in str(info.value)
    assert source.read_text() == "section,x,y,z\n"
    assert leftovers(tmp_path) == []


def test_refuses_a_link_to_a_protected_input(tmp_path):
    source = tmp_path / "measured.csv"
    source.write_text("data")
    link = tmp_path / "link.csv"
    try:
        os.link(source, link)
    except OSError:
        pytest.skip("no hard links here")
    with pytest.raises(InputError):
        check_not_protected(link, [source])
    check_not_protected(tmp_path / "other.csv", [source])  # a new file is fine


def test_missing_folder_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot write here") as info:
        atomic_write_text(tmp_path / "no" / "such" / "out.txt", "x")
    assert str(info.value).startswith(str(tmp_path / "no" / "such" / "out.txt"))


def test_bad_mode():
    with pytest.raises(ValueError, match="mode"):
        with atomic_write("x.txt", "a"):
            pass


def test_permissions_are_those_of_open(tmp_path):
    # mkstemp makes 0o600 files; an output file should look like any other file the user writes
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    target = tmp_path / "atomic.txt"
    atomic_write_text(target, "x")
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)
    # and an existing file keeps its own bits
    target.chmod(0o640)
    atomic_write_text(target, "y")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_json_is_strict_and_fails_before_touching_the_file(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("{}")
    with pytest.raises(ValueError):
        atomic_write_json(target, {"rms": float("nan")})
    with pytest.raises(TypeError):
        atomic_write_json(target, {"rms": np.zeros(2)})
    assert target.read_text() == "{}"
    assert leftovers(tmp_path) == []


def test_json_lists_holding_no_dict_are_on_one_line(tmp_path):
    doc = {"knots": [0.0, 0.5, 1.0], "rows": [[1, 2], [3, 4]], "braces": ["{", ["}"]], "none": [],
           "deep": [[{"x": [1.5, 2.5]}], 3], "parts": [{"name": "a"}]}
    target = tmp_path / "doc.json"
    atomic_write_json(target, doc)
    text = target.read_text()
    assert json.loads(text) == doc
    for line in ('  "knots": [0.0, 0.5, 1.0],', '  "rows": [[1, 2], [3, 4]],',
                 '  "braces": ["{", ["}"]],', '  "none": [],', '        "x": [1.5, 2.5]'):
        assert line + "\n" in text
    assert '  "deep": [\n    [\n      {\n' in text and '  "parts": [\n    {\n' in text


def test_json_list_with_a_dict_after_other_values_is_indented(tmp_path):
    # only a list of dicts is known at its first element; a dict further on still indents it
    doc = {"mixed": [1, "{", {"y": [2, 3]}], "after": [[4], {"z": None}]}
    target = tmp_path / "doc.json"
    atomic_write_json(target, doc)
    assert target.read_text() == (
        '{\n  "mixed": [\n    1,\n    "{",\n    {\n      "y": [2, 3]\n    }\n  ],\n'
        '  "after": [\n    [4],\n    {\n      "z": null\n    }\n  ]\n}\n')


def test_json_safe_then_json(tmp_path):
    obj = {
        "points": np.array([[1.0, np.nan], [np.inf, -2.5]]),
        "n": np.int64(3),
        "ok": np.bool_(True),
        "radius": np.float32(0.5),
        "ids": np.arange(3, dtype=np.int32),
        "nested": ({"x": -np.inf}, [np.float64(1.25)]),
        7: None,
        "path": tmp_path / "a",
    }
    target = tmp_path / "o.json"
    atomic_write_json(target, json_safe(obj))
    back = json.loads(target.read_text())
    assert back == {
        "points": [[1.0, None], [None, -2.5]],
        "n": 3,
        "ok": True,
        "radius": 0.5,
        "ids": [0, 1, 2],
        "nested": [{"x": None}, [1.25]],
        "7": None,
        "path": str(tmp_path / "a"),
    }


def test_json_safe_refuses_what_json_cannot_hold():
    with pytest.raises(TypeError, match="complex"):
        json_safe({"z": 1j})
    with pytest.raises(TypeError):
        json_safe(object())


def test_json_safe_does_not_modify_its_input():
    a = np.array([1.0, np.nan])
    json_safe({"a": a})
    assert np.isnan(a[1]) and a.dtype == np.float64
