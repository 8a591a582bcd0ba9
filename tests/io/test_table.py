"""Tabular captures: what a declaration reads from a CSV, TSV or whitespace table, and what it refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.errors import CalibrationError, CaptureFormatError, SessionError
from calibrate.io.reader import read_capture
from calibrate.io.table import TableSource, layout_from_toml, read_table

KINDS = ("revolute", "revolute", "prismatic")
NAMES = ("shoulder", "elbow", "slide")


def _layout(**keys):
    defaults = {"markers": {"A": [1, 2, 3]}}
    return layout_from_toml("t", {**defaults, **keys}, where="session.toml: tables.t", kinds=KINDS, joint_names=NAMES,
                            length_unit="mm", angle_unit="deg", error=SessionError)


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_read_table_whitespace_stops_with_sweep_column_and_moving_reading(tmp_path):
    # sweep (col 1), x y z in mm (cols 2-4), the moving joint's reading (col 5): deg for joint 2, mm for joint 3
    path = _write(tmp_path, "cpa.txt", "# a tracker's stops\n"
                  "2\t10.0\t20.0\t30.0\t-90\n2\t11.5\t20.0\t30.0\t0\n2\t12.0\t21.0\t29.0\t90\n"
                  "3  1  2  3  -200\n3 1 2 4 200\n")
    layout = _layout(rows="stops", sweep_column=1, reading=5, markers={"P": [2, 3, 4]})
    capture = read_table(TableSource(path, layout, select="2", joint=1))
    assert capture.stops and capture.rate == 1.0 and capture.labels == ("P",)
    np.testing.assert_array_equal(capture.positions[:, 0], np.array([[10, 20, 30], [11.5, 20, 30], [12, 21, 29]]) * 1e-3)
    channel = capture.analog("q2")
    assert channel.unit == "rad" and channel.rate == 1.0
    np.testing.assert_allclose(channel.samples, np.radians([-90.0, 0.0, 90.0]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(capture.analog_at_frames("q2"), np.radians([-90.0, 0.0, 90.0]), atol=1e-15)
    prismatic = read_table(TableSource(path, layout, select="3.0", joint=2))  # numbers compare as numbers
    assert prismatic.n_frames == 2 and prismatic.analog("q3").unit == "m"
    np.testing.assert_allclose(prismatic.analog("q3").samples, [-0.2, 0.2], atol=1e-15)


def test_read_table_csv_header_names_missing_cells_and_every_joint(tmp_path):
    path = _write(tmp_path, "poses.csv", "x1,y1,z1,shoulder,elbow,slide,note\n"
                  "1.0,2.0,3.0,10,20,5,a\n,,,11,21,6,b\nnan,2.5,NaN,12,22,7,c\n4.0,5.0,6.0,13,23,8,\n")
    layout = _layout(rows="stops", length_unit="m", readings="joint names", markers={"BL": ["x1", "y1", "z1"]})
    capture = read_table(TableSource(path, layout))
    assert capture.n_frames == 4 and capture.units_read == "m"
    np.testing.assert_array_equal(capture.positions[[0, 3], 0], [[1, 2, 3], [4, 5, 6]])
    assert np.isnan(capture.positions[1:3]).all()  # empty, and partly nan: the whole sample is missing
    assert any("1 samples had some but not all of x, y, z" in w for w in capture.warnings)
    np.testing.assert_allclose(capture.analog("q1").samples, np.radians([10, 11, 12, 13]), atol=1e-15)
    # a prismatic reading is a length: in the table's length unit (m here), not the session's mm
    np.testing.assert_array_equal(capture.analog("q3").samples, [5.0, 6.0, 7.0, 8.0])


def test_read_table_frames_have_the_declared_rate(tmp_path):
    path = _write(tmp_path, "log.tsv", "0.1\t0.2\t0.3\n0.1\t0.2\t0.4\n0.1\t0.2\t0.5\n")
    capture = read_table(TableSource(path, _layout(rate=250.0, length_unit="m")))
    assert not capture.stops and capture.rate == 250.0 and capture.analogs == ()
    np.testing.assert_allclose(capture.times, [0.0, 0.004, 0.008])
    np.testing.assert_array_equal(capture.marker("A")[:, 2], [0.3, 0.4, 0.5])


@pytest.mark.parametrize("text, layout, message", [
    ("x,y,z\n1,2,3\n", {"markers": {"A": ["x", "y", "w"]}, "header": True}, "no column named 'w' in the header"),
    ("x,y,z\n1,2,3\n", {"markers": {"A": ["x", "y", "Z"]}}, "did you mean 'z'"),
    ("1,2,3\n1,2\n", {}, "line 2: 2 columns; the first row has 3"),
    ("1,2,3\n1,oops,3\n", {}, "line 2, column 2: a coordinate of marker 'A' is not a number"),
    ("x,y,z\n1,2,3\n", {}, r"line 1, column 1: .* not a number \(is the first line a header\? set header = true\)"),
    ("1,2,inf\n", {}, "line 1, column 3: a coordinate of marker 'A' is infinite"),
    # issue 31: header = true on a file without one took its first data row for the names, one row lost unsaid
    ("1,2,3\n4,5,6\n", {"header": True}, "line 1: the header row holds only numbers; expected the column names "
                                         "\\(header = true\\), or header = false for a file without one"),
    ("\n# a comment\n-1.5,.5,2e-3\n4,5,6\n", {"header": True}, "line 3: the header row holds only numbers"),
    # issue 31: one corrupt cell overflowed the circle fit (LinAlgError) or hung an SVD (1e300)
    ("1,2,3\n1e308,1e308,1e308\n", {}, "line 2, column 1: a coordinate of marker 'A' is 1e\\+305 m, beyond 100 m"),
    ("0.1,0.2,0.3\n0.1,1e300,0.3\n", {"length_unit": "m"}, "line 2, column 2: .* is 1e\\+300 m, beyond 100 m"),
    ("1,2,3\n", {"markers": {"A": [1, 2, 9]}}, "column 9 was declared but the rows have 3 columns"),
    ("1,2,3,\n", {"rows": "stops", "rate": None, "readings": {"2": 4}}, "line 1, column 4: the reading of joint 2 .* is missing"),
    ("# only a comment\n\n", {}, "no rows"),
    ("1,2,3,1\n1,2,3,1\n", {"sweep_column": 4}, "no row has 2 in the sweep column"),
    ("a,a,z\n1,2,3\n", {"markers": {"A": ["a", "a", "z"]}}, "2 columns are named 'a'"),
])
def test_read_table_refuses_what_does_not_fit_the_declaration(tmp_path, text, layout, message):
    path = _write(tmp_path, "bad.csv", text)
    keys = {"rate": 100.0, **layout}
    keys = {k: v for k, v in keys.items() if v is not None}
    select = "2" if "sweep_column" in keys else None
    with pytest.raises(CaptureFormatError, match=message) as info:
        read_table(TableSource(path, _layout(**keys), select=select, joint=None if select is None else 1))
    assert "bad.csv" in str(info.value) and "table 't'" in str(info.value)
    assert "oops" not in str(info.value)  # the cell's text is never quoted


def test_read_table_refuses_files_that_are_not_regular(tmp_path):
    layout = _layout(rate=1.0)
    with pytest.raises(CaptureFormatError, match="is a directory, not a file"):
        read_table(TableSource(tmp_path, layout))
    (tmp_path / "latin1.csv").write_bytes("1,2,3\n\xe9,2,3\n".encode("latin-1"))
    with pytest.raises(CaptureFormatError, match="not UTF-8 text"):
        read_table(TableSource(tmp_path / "latin1.csv", layout))


def test_read_capture_refuses_a_bare_table_path(tmp_path):
    path = _write(tmp_path, "points.csv", "1,2,3\n")
    with pytest.raises(CaptureFormatError, match=r"a table is read through its declaration \(\[tables.<name>\]"):
        read_capture(path)
    assert read_capture(TableSource(path, _layout(rate=10.0))).n_frames == 1


@pytest.mark.parametrize("keys, message", [
    ({"rows": "frames"}, "rate: rows are frames, so the frame rate in Hz is required"),
    ({"rows": "stops", "rate": 10.0}, "rate: rows are stops, which have no frame rate"),
    ({"rows": "steps"}, "rows: expected 'frames'"),
    ({"rate": 10.0, "markers": {"A": [1, 2]}}, r"markers: A: expected its \[x, y, z\] columns"),
    ({"rate": 10.0, "markers": {"A": [0, 1, 2]}}, "expected a column: its 1-based number or its header name, found 0"),
    ({"rate": 10.0, "markers": {}}, "markers: expected a table of marker labels"),
    ({"rate": 10.0, "readings": {"7": 4}}, "readings: 7: joint 7 is out of range"),
    ({"rate": 10.0, "readings": {"wrist": 4}}, "readings: wrist: expected a joint number 1..3 or one of shoulder"),
    ({"rate": 10.0, "reading": 4, "readings": {"1": 5}}, "give either 'reading'"),
    ({"rate": 10.0, "header": False, "markers": {"A": ["x", "y", "z"]}}, "header = false, but columns are named"),
    ({"rate": 10.0, "delimiter": ":"}, "delimiter: expected one of"),
    ({"rate": 10.0, "length_unit": "furlong"}, "length_unit: expected one of m, cm, mm, in, found 'furlong'"),
    ({"rate": 10.0, "colour": "red"}, "colour: unknown key"),
])
def test_layout_from_toml_refuses_malformed_declarations(keys, message):
    with pytest.raises(SessionError, match=message) as info:
        _layout(**keys)
    assert str(info.value).startswith("session.toml: tables.t")
    assert isinstance(info.value, CalibrationError)


def test_layout_defaults_follow_the_session_and_the_names():
    layout = _layout(rate=10.0, markers={"A": ["x", "y", "z"]})
    assert layout.header and layout.length_unit == "mm" and layout.angle_unit == "deg" and not layout.stops
    assert math.isclose(layout.scale(0), math.pi / 180) and layout.scale(2) == 1e-3


@pytest.mark.parametrize("length_unit,angle_unit", [("m", "rad"), ("mm", "deg")])
def test_table_text_writes_what_read_table_reads_back(tmp_path, length_unit, angle_unit):
    """In SI exactly (repr round-trips floats); in mm and deg to rounding (a reading left in rad under a 'deg'
    declaration would come back 57 times too small)."""
    from calibrate.io.capture import AnalogChannel, Capture
    from calibrate.io.table_writer import table_text

    rng = np.random.default_rng(3)
    captures = {}
    for joint in (1, 3):
        positions = rng.normal(size=(6, 2, 3))
        positions[2, 1] = np.nan
        q = rng.normal(size=(6, 3))
        analogs = tuple(AnalogChannel(name=f"q{k + 1}", unit="rad" if KINDS[k] == "revolute" else "m", rate=1.0,
                                      samples=q[:, k]) for k in range(3))
        captures[joint] = Capture(labels=("R1", "R2"), positions=positions, rate=1.0, analogs=analogs, stops=True)
    text, declaration = table_text(captures, kinds=KINDS, length_unit=length_unit, angle_unit=angle_unit)
    (tmp_path / "cpa.csv").write_text(text)
    layout = layout_from_toml("cpa", declaration, where="t", kinds=KINDS, joint_names=NAMES, length_unit="mm",
                              angle_unit="deg", error=SessionError)
    for joint, capture in captures.items():
        back = read_table(TableSource(tmp_path / "cpa.csv", layout, select=str(joint)))
        assert back.stops and back.labels == ("R1", "R2")
        np.testing.assert_allclose(back.positions, capture.positions, rtol=0 if length_unit == "m" else 1e-14)
        for k in range(3):
            np.testing.assert_allclose(back.analog(f"q{k + 1}").samples, capture.analog(f"q{k + 1}").samples,
                                       rtol=0 if angle_unit == "rad" else 1e-14)


def test_rows_whose_sweep_column_names_no_sweep_are_said(tmp_path):
    """issue 31: a sweep-column cell 1.5 or -1 dropped its row without a word (a 'nan' is refused now:
    tests/io/test_table_numbers.py)."""
    path = _write(tmp_path, "stops.csv", "1,2,3,1\n1,2,4,1\n1,2,5,-1\n1,2,6,1.5\n1,2,7,1\n")
    capture = read_table(TableSource(path, _layout(rate=100.0, sweep_column=4), select="1", joint=0))
    assert capture.n_frames == 3
    (warning,) = [w for w in capture.warnings if "not a joint number" in w]
    assert warning.startswith("stops.csv: 2 row(s) (line 3 and others)")
    clean = read_table(TableSource(_write(tmp_path, "ok.csv", "1,2,3,1\n1,2,4,2\n"), _layout(rate=100.0, sweep_column=4),
                                   select="1", joint=0))
    assert not any("not a joint number" in w for w in clean.warnings)
