"""Large tables (issue 31, item 3): a plain block of numbers is parsed at once by numpy, and gives exactly what
the row-by-row reader gives; a table beyond :data:`calibrate.io.table.ROW_LIMIT` rows is refused in one line.

The row-by-row reader stays for every other table (comments, blank lines, quotes, missing cells, text
columns) and for naming the line and column of a refused value, so each case is read both ways here.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import calibrate.io.table as table_module
from calibrate.errors import CaptureFormatError
from calibrate.io.table import TableLayout, TableSource, read_table

JOINTS = ("j1", "j2", "j3")


def _layout(**keys) -> TableLayout:
    base = {"name": "t", "markers": (("A", (0, 1, 2)), ("B", (3, 4, 5))), "rate": 100.0,
            "kinds": ("revolute", "prismatic", "revolute"), "joint_names": JOINTS}
    return TableLayout(**{**base, **keys})


def _text(rows: int, delimiter: str, *, sweep=False, seed=0) -> str:
    rng = np.random.default_rng(seed)
    cells = rng.normal(0.0, 0.5, (rows, 7))
    if sweep:
        cells[:, 6] = rng.integers(1, 4, rows)
    join = " " if delimiter == "whitespace" else delimiter
    return "\n".join(join.join(repr(float(v)) if k < 6 or not sweep else str(int(v)) for k, v in enumerate(row))
                     for row in cells) + "\n"


def _both(monkeypatch, source):
    """The capture read with the block parser allowed (and whether it was used), then row by row."""
    used = []
    block = table_module._selected

    def spy(*args):
        result = block(*args)
        used.append(result is not None)
        return result

    monkeypatch.setattr(table_module, "_PARSED", {})
    monkeypatch.setattr(table_module, "_selected", spy)
    fast = read_table(source)
    again = read_table(source)                       # the cells parsed once serve every read of the same text
    _same(again, fast)
    monkeypatch.setattr(table_module, "_PARSED", {})
    monkeypatch.setattr(table_module, "_plain_block", lambda *args: None)
    slow = read_table(source)
    monkeypatch.undo()
    return fast, slow, bool(used) and used[0]


def _same(fast, slow):
    np.testing.assert_array_equal(fast.positions, slow.positions)
    assert fast.labels == slow.labels and fast.rate == slow.rate and fast.warnings == slow.warnings
    assert [(a.name, a.unit) for a in fast.analogs] == [(a.name, a.unit) for a in slow.analogs]
    for a, b in zip(fast.analogs, slow.analogs):
        np.testing.assert_array_equal(a.samples, b.samples)


@pytest.mark.parametrize("suffix, delimiter, header, crlf", [(".csv", ",", False, False), (".csv", ",", True, True),
                                                            (".txt", "whitespace", False, True),
                                                            (".tsv", "\t", True, False)])
def test_a_plain_numeric_table_is_parsed_at_once_and_reads_as_row_by_row(tmp_path, monkeypatch, suffix, delimiter,
                                                                        header, crlf):
    text = _text(500, delimiter, sweep=True, seed=len(suffix))
    if header:
        names = ["ax", "ay", "az", "bx", "by", "bz", "sweep"]
        text = ("\t" if delimiter == "\t" else ",").join(names) + "\n" + text
    if crlf:
        text = text.replace("\n", "\r\n")
    path = tmp_path / f"t{suffix}"
    path.write_text(text, newline="")
    layout = _layout(header=header, readings=((0, 3), (1, 4)), sweep_column=6, length_unit="mm")
    for select in (None, "2", "2.0"):
        fast, slow, used = _both(monkeypatch, TableSource(path, layout, select=select))
        assert used, "a plain block of numbers must not be read row by row"
        _same(fast, slow)
        rows = [re.split(r"[,\t ]", line.strip()) for line in text.splitlines()[header:]]
        assert fast.n_frames == (500 if select is None else sum(float(r[-1]) == 2 for r in rows))


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace("\n", "\n# a comment\n", 1), None),                      # comments: row by row, same capture
    (lambda t: t.replace("\n", "\n\n", 3), None),                                 # blank lines
    (lambda t: t.replace("\n", "\n  \t \n", 1), None),
    (lambda t: _cell(t, 7, 1, "nan"), None),                                      # a missing sample
    (lambda t: _cell(t, 7, 1, ""), None),
    (lambda t: _cell(t, 9, 2, "inf"), r"line 10, column 3: a coordinate of marker 'A' is infinite"),
    (lambda t: _cell(t, 11, 4, "nan"), r"line 12, column 5: the reading of joint 2 \(j2\) is not a finite number"),
    (lambda t: _cell(t, 4, 0, "1e300"), r"line 5, column 1: a coordinate of marker 'A' is 1e\+300 m, beyond 100 m"),
    (lambda t: _cell(t, 13, 5, "x"), r"line 14, column 6: a coordinate of marker 'B' is not a number"),
    (lambda t: t.replace("\n", ",1\n", 1), r"line 2: 7 columns; the first row has 8"),
    (lambda t: t.replace("\n", ",1\n", 3).replace(",1\n", "\n", 1), r"line 2: 8 columns; the first row has 7"),
    (lambda t: t.replace("\n", "\r", 2), None),                                   # old Mac line ends: splitlines' lines
    (lambda t: t.replace("\n", "\u2028", 1), None),
])
def test_any_other_table_reads_as_row_by_row_and_a_refused_value_is_named_by_line_and_column(tmp_path, monkeypatch,
                                                                                               change, message):
    path = tmp_path / "t.csv"
    path.write_text(change(_text(40, ",")), newline="")
    source = TableSource(path, _layout(readings=((0, 6), (1, 4))))
    if message is None:
        fast, slow, used = _both(monkeypatch, source)
        _same(fast, slow)
    else:
        with pytest.raises(CaptureFormatError, match=message):
            read_table(source)


def _cell(text: str, row: int, column: int, value: str) -> str:
    lines = text.split("\n")
    cells = lines[row].split(",")
    cells[column] = value
    lines[row] = ",".join(cells)
    return "\n".join(lines)


def test_a_table_beyond_the_row_limit_is_refused_naming_the_count_and_the_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(table_module, "ROW_LIMIT", 100)
    path = tmp_path / "t.csv"
    text = "ax,ay,az,bx,by,bz,q\n" + _text(100, ",")
    path.write_text(text + "# a comment\n\n")       # comments and blank lines are not rows
    layout = _layout(header=True, markers=(("A", ("ax", "ay", "az")),))
    assert read_table(TableSource(path, layout)).n_frames == 100
    path.write_text(text + "1,2,3,4,5,6,7\n")
    with pytest.raises(CaptureFormatError, match=r"t.csv: 101 data rows; a table may hold at most 100 \(split"):
        read_table(TableSource(path, layout))


def test_a_table_read_again_is_parsed_once_and_a_changed_one_again(tmp_path, monkeypatch):
    """A session reads a table once per sweep when loaded and again when calibrated: the cells are parsed once per
    text (the key is the text itself, so a file rewritten with the same size and time is parsed anew)."""
    monkeypatch.setattr(table_module, "_PARSED", {})
    parses = []
    plain = table_module._plain_block
    monkeypatch.setattr(table_module, "_plain_block", lambda *args: parses.append(1) or plain(*args))
    path = tmp_path / "t.csv"
    text = _text(50, ",", sweep=True)
    path.write_text(text)
    layout = _layout(sweep_column=6)
    captures = [read_table(TableSource(path, layout, select=str(k))) for k in (1, 2, 3)]
    assert len(parses) == 1 and sum(c.n_frames for c in captures) == 50
    first = text.split(",", 1)[0]
    changed = ("1" if first[-1] != "1" else "2").join([first[:-1], ""]) + text[len(first):]
    assert len(changed) == len(text) and changed != text
    path.write_text(changed)
    again = read_table(TableSource(path, layout, select=text.split("\n")[0].split(",")[-1]))
    assert len(parses) == 2
    assert again.positions[0, 0, 0] == float(changed.split(",", 1)[0])
