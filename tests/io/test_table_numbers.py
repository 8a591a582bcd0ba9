"""What a table cell may write as a number, and what a sweep column's value does to its row (the second review of
issue 31), through ``calibrate arm`` on samples/rv2a's sweeps as one CSV and ``calibrate compensate`` on a program:
``9_39.67`` and fullwidth digits are not numbers (Python's float read them), a sweep value that is no joint number
(1e20, -1, 1.5) leaves its row out with a warning that counts it, and an empty, nan or infinite one is refused."""

from __future__ import annotations

import re
import shutil

import pytest
from click.testing import CliRunner
from support import load_bench

from calibrate.errors import CaptureFormatError, SessionError
from calibrate.io.numbers import number_from_text
from calibrate.io.table import TableSource, layout_from_toml, read_table
from cli import main

LINE = 301          #: the line of sweeps.csv the cases edit (a row of sweep 1)


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweeps") / "s"
    load_bench("fuzz_documents")._sweep_table_session(folder)
    return folder


def _edited(sweeps, tmp_path, column: int, value: str):
    folder = tmp_path / "s"
    shutil.copytree(sweeps, folder)
    lines = (folder / "sweeps.csv").read_text().split("\n")
    cells = lines[LINE - 1].split(",")
    assert cells[0] == "1"
    cells[column - 1] = value
    lines[LINE - 1] = ",".join(cells)
    (folder / "sweeps.csv").write_text("\n".join(lines))
    return folder


def _arm(folder, tmp_path):
    (tmp_path / "out").mkdir(parents=True, exist_ok=True)
    (tmp_path / "out" / "keep.txt").write_text("earlier output")
    return CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")])


@pytest.mark.parametrize("value, found", [("9_39.67", "not a number"), ("１０８９.８", "not a number"),
                                          ("0x10", "not a number"), ("inf", "infinite")])
def test_a_coordinate_written_in_no_plain_decimal_form_is_refused_naming_line_and_column(sweeps, tmp_path, value,
                                                                                         found):
    result = _arm(_edited(sweeps, tmp_path, 2, value), tmp_path)
    assert result.exit_code == 1, result.output
    assert re.search(rf"sweeps\.csv: line {LINE}, column 2 \('L1_A_x'\): a coordinate of marker 'L1_A' is {found}",
                     " ".join(result.output.split())), result.output
    assert value == "inf" or value not in result.output                 # the cell is not quoted
    assert (tmp_path / "out" / "keep.txt").read_text() == "earlier output"


@pytest.mark.parametrize("value", ["1e20", "-1", "1.5", "7"])
def test_a_sweep_value_that_is_no_joint_number_leaves_its_row_out_and_says_so(sweeps, tmp_path, value):
    result = _arm(_edited(sweeps, tmp_path, 1, value), tmp_path)
    assert result.exit_code == 0, result.output
    assert re.search(rf"warning: sweeps\.csv: 1 row\(s\) \(line {LINE}\) have a sweep column value that is not a joint "
                     r"number 1\.\.6 \(column 1 \('sweep'\)\): no sweep takes them", " ".join(result.output.split())), \
        result.output
    good = _arm(sweeps, tmp_path / "good")
    assert good.exit_code == 0 and "sweep column value" not in good.output


@pytest.mark.parametrize("value, found", [("nan", "not a finite number"), ("", "empty"), ("-inf", "not a finite number"),
                                          ("1_0", "not a plain number"), ("１", "not a plain number")])
def test_a_sweep_value_that_is_missing_or_corrupt_is_refused_naming_line_and_column(sweeps, tmp_path, value, found):
    result = _arm(_edited(sweeps, tmp_path, 1, value), tmp_path)
    assert result.exit_code == 1, result.output
    assert re.search(rf"sweeps\.csv: line {LINE}, column 1 \('sweep'\): the sweep column is {found}; expected the row's "
                     r"sweep: a joint number", " ".join(result.output.split())), result.output
    assert (tmp_path / "out" / "keep.txt").read_text() == "earlier output"


def test_a_text_label_in_the_sweep_column_is_selected_by_select(tmp_path):
    path = tmp_path / "stops.csv"
    path.write_text("s,x,y,z,r\nA,1,2,3,10\nA,1,2,4,20\nB,5,6,7,30\n")
    layout = layout_from_toml("t", {"rows": "stops", "sweep_column": "s", "reading": "r", "markers": {"P": ["x", "y", "z"]}},
                              where="session.toml: tables.t", kinds=("revolute",), joint_names=("j",), length_unit="mm",
                              angle_unit="deg", error=SessionError)
    capture = read_table(TableSource(path, layout, select="A", joint=0))
    assert capture.n_frames == 2
    assert any("1 row(s) (line 4)" in w for w in capture.warnings)     # B: only a select naming it takes it


@pytest.mark.parametrize("cell", ["9_39", "１２", "1_0.5"])
def test_a_reading_written_in_no_plain_decimal_form_is_refused(tmp_path, cell):
    path = tmp_path / "poses.csv"
    path.write_text(f"x,y,z,q\n1,2,3,10\n1,2,3,{cell}\n")
    layout = layout_from_toml("t", {"rows": "stops", "readings": {"1": "q"}, "markers": {"P": ["x", "y", "z"]}},
                              where="session.toml: tables.t", kinds=("revolute",), joint_names=("j",), length_unit="mm",
                              angle_unit="deg", error=SessionError)
    with pytest.raises(CaptureFormatError, match=r"line 3, column 4 \('q'\): the reading of joint 1 \(j\) is not a "
                                                 r"finite number \(written as a plain decimal number: ASCII digits"):
        read_table(TableSource(path, layout))


@pytest.mark.parametrize("text", ["1", "-1.5e3", ".5", "7.", "+2", "1E-3", " 3 "])
def test_number_from_text_reads_plain_decimals(text):
    assert number_from_text(text) == float(text)


@pytest.mark.parametrize("text", ["9_39.67", "１２", "٣", "0x10", "1e", "--1", "", "1,5", "infinite"])
def test_number_from_text_refuses_what_only_python_reads(text):
    with pytest.raises(ValueError):
        number_from_text(text)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    from conftest import REPO

    folder = tmp_path_factory.mktemp("rv2a") / "out"
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples" / "rv2a"), "-o", str(folder), "--quiet"])
    assert result.exit_code == 0, result.output
    return folder


@pytest.mark.parametrize("cell", ["9_39.67", "１２", "1_0"])
def test_a_program_cell_in_no_plain_decimal_form_is_refused(out, tmp_path, cell):
    program = tmp_path / "program.csv"
    program.write_text(f"name,q1,q2,q3,q4,q5,q6\np0,-40,65,75,15,-5,-2\np1,-40,{cell},75,15,-5,-2\n")
    corrected = tmp_path / "corrected.csv"
    corrected.write_text("a good table from before\n")
    result = CliRunner().invoke(main, ["compensate", str(out), "--program", str(program), "-o", str(corrected)])
    assert result.exit_code == 1, result.output
    assert re.search(r"program\.csv: row 2 \(line 3\), column q2: .* is not a number \(expected a plain decimal "
                     r"number: ASCII digits, no digit separators\)", " ".join(result.output.split())), result.output
    assert corrected.read_text() == "a good table from before\n"
