"""Tabular captures: CSV, TSV and whitespace tables, read by a declaration in ``session.toml``.

A laser tracker's stop list, a lab's CSV of static postures or a robot's own log of end-effector
positions is a table: one row per frame (a time series at a frame rate) or per stop (the robot
standing still, no time). A :class:`TableLayout` (``[tables.<name>]``, docs/sessions.md "Tabular
captures") says which columns hold a marker's x, y, z, which hold joint readings, which says the
sweep a row belongs to, and the units; :func:`read_table` turns the rows of one
:class:`TableSource` (a file, its layout and a sweep's rows) into the same
:class:`~calibrate.io.capture.Capture` a C3D file gives: positions in metres (NaN where a cell
is empty or says nan), readings as analog channels ``q<joint>`` in SI with unit ``rad`` or ``m``
at the frame rate, and ``Capture.stops`` set when rows are stops (their "rate" is then a nominal
1 Hz: stop k at k seconds).

Errors name the file, the line, the column (number and header name) and what was expected;
they never quote the file's cells.
"""

from __future__ import annotations

import csv
import difflib
import io
import itertools
import math
import re
import threading
import warnings
from array import array
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CaptureFormatError
from ..names import key_hint
from ..paths import MIB, read_text
from .c3d_layout import RATE_RANGE
from .capture import UNIT_SCALE, AnalogChannel, Capture
from .numbers import is_number_like, is_plain_number, number_from_text

TABLE_SUFFIXES = (".csv", ".tsv", ".tab", ".txt", ".dat")
TABLE_LIMIT = 256 * MIB  #: largest table read
#: most data rows a table file may hold: a sweep at 100 Hz for 2.8 hours, ten times the longest real sweep
#: table we know of (docs/sessions.md, "Tabular captures"); a million rows read in about a second
ROW_LIMIT = 1_000_000
DELIMITERS = {",": ",", ";": ";", "\t": "\t", "tab": "\t", "|": "|", "whitespace": "whitespace"}
ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}
LENGTH_UNITS = {unit: UNIT_SCALE[unit] for unit in ("m", "cm", "mm", "in")}
BY_NAME = "joint names"  #: ``readings = "joint names"``: each joint's reading is the column named like the joint
STOP_RATE = 1.0          #: the nominal rate of a table of stops, Hz
_MISSING = {"", "nan", "-nan", "+nan", "na", "n/a"}

Column = int | str  #: a 0-based column index or a header name


@dataclass(frozen=True)
class TableLayout:
    """How the columns of a tabular capture are read (a ``[tables.<name>]`` declaration).

    Attributes
    ----------
    name : str
    markers : tuple of (str, (Column, Column, Column))
        Marker label and its x, y, z columns.
    readings : tuple of (int, Column)
        0-based joint and the column holding its reading on every row.
    reading : Column or None
        The column holding the reading of the sweep's moving joint (one file for several sweeps).
    sweep_column : Column or None
        The column saying which sweep a row belongs to.
    delimiter : str
        ``","``, ``";"``, ``"\\t"``, ``"|"``, ``"whitespace"`` or ``"auto"`` (by suffix: .csv ``,``,
        .tsv/.tab tab, others whitespace).
    header : bool
        Whether the first line that is not blank or a ``#`` comment names the columns.
    length_unit, angle_unit : str
        Units of marker coordinates and prismatic readings; of revolute readings.
    stops : bool
        Rows are stops of a stepwise sweep or static poses, not frames of a time series.
    rate : float
        Frame rate in Hz (:data:`STOP_RATE` for stops).
    kinds : tuple of str
        Per joint of the session's robot, "revolute" or "prismatic" (the unit of its reading).
    joint_names : tuple of str
        The robot's joint names (``readings = "joint names"`` and messages).
    by_name : bool
        ``readings = "joint names"`` was declared.
    """

    name: str
    markers: tuple[tuple[str, tuple[Column, Column, Column]], ...]
    readings: tuple[tuple[int, Column], ...] = ()
    reading: Column | None = None
    sweep_column: Column | None = None
    delimiter: str = "auto"
    header: bool = False
    length_unit: str = "m"
    angle_unit: str = "rad"
    stops: bool = False
    rate: float = STOP_RATE
    kinds: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    by_name: bool = False

    @property
    def length_scale(self) -> float:
        return LENGTH_UNITS[self.length_unit]

    @property
    def angle_scale(self) -> float:
        return ANGLE_UNITS[self.angle_unit]

    def scale(self, joint: int) -> float:
        """SI units per table unit of joint ``joint``'s reading (0-based)."""
        return self.angle_scale if self.kinds[joint] == "revolute" else self.length_scale


@dataclass(frozen=True)
class TableSource:
    """The rows of one table file that make one capture.

    Attributes
    ----------
    path : Path
    layout : TableLayout
    select : str or None
        Rows whose sweep column holds this value (numbers compare as numbers); None: every row.
    joint : int or None
        0-based joint whose reading ``layout.reading`` holds (the sweep's moving joint).
    """

    path: Path
    layout: TableLayout
    select: str | None = None
    joint: int | None = None

    @property
    def name(self) -> str:
        return self.path.name if self.select is None else f"{self.path.name} (rows of sweep {self.select})"


#: a marker coordinate farther than this from the capture origin (m) is a corrupt cell, not a position: no
#: motion-capture volume or laser tracker reaches it, and a 1e300 would overflow the fits' sums
WORKSPACE = 100.0


def _fail(source: TableSource, message: str) -> CaptureFormatError:
    return CaptureFormatError(f"{source.path}: {message} (table '{source.layout.name}' of the session)")


def _split(line: str, delimiter: str) -> list[str]:
    if delimiter == "whitespace":
        return line.split()
    if '"' not in line:
        return line.split(delimiter)
    return next(csv.reader([line], delimiter=delimiter))


def _delimiter(layout: TableLayout, path: Path) -> str:
    if layout.delimiter != "auto":
        return layout.delimiter
    suffix = path.suffix.lower()
    return "," if suffix == ".csv" else "\t" if suffix in (".tsv", ".tab") else "whitespace"


def _describe(column: Column, names: list[str] | None) -> str:
    if isinstance(column, str):
        return f"column '{column}'"
    return f"column {column + 1}" + (f" ('{names[column]}')" if names and column < len(names) and names[column] else "")


def _resolve(source: TableSource, column: Column, names: list[str] | None, width: int, what: str) -> int:
    """The 0-based index of a declared column, checked against the header or the first row."""
    if isinstance(column, int):
        if column >= width:
            raise _fail(source, f"{what}: column {column + 1} was declared but the rows have {width} columns")
        return column
    assert names is not None  # a layout with named columns has a header (checked when declared)
    hits = [k for k, name in enumerate(names) if name == column]
    if not hits:
        lowered = {name.lower(): name for name in names}
        close = difflib.get_close_matches(column.lower(), list(lowered), n=1)
        hint = f"; did you mean '{lowered[close[0]]}'?" if close else " (names match exactly, case included)"
        raise _fail(source, f"{what}: no column named '{column}' in the header of {width} columns{hint}")
    if len(hits) > 1:
        raise _fail(source, f"{what}: {len(hits)} columns are named '{column}' in the header; name one by its "
                            "1-based number instead")
    return hits[0]


def _joint_number(cell: str, n: int) -> bool:
    """Whether a sweep column's cell is a joint number 1..n (the sweep that takes its row by default)."""
    try:
        value = number_from_text(cell)
    except ValueError:
        return False
    return 1 <= value <= n and value == int(value)


def _same(cell: str, select: str) -> bool:
    if cell == select:
        return True
    try:
        return number_from_text(cell) == number_from_text(select)
    except ValueError:
        return False


def _sweep_cell(source: TableSource, number: int, column: int, names, cell: str) -> None:
    """Refuse a sweep column's cell that puts its row in no sweep by damage: empty, nan, infinite, or a number
    in a form no table writes (a text label is a value ``select`` may name; see :func:`read_table`)."""
    try:
        value = number_from_text(cell) if cell else math.nan
    except ValueError:
        if not is_number_like(cell):
            return
        value = None
    if value is not None and math.isfinite(value):
        return
    found = "empty" if not cell else "not a plain number" if value is None else "not a finite number"
    raise _fail(source, f"line {number}, {_describe(column, names)}: the sweep column is {found}; expected the "
                        "row's sweep: a joint number (or the value a sweep's select names)")


def read_table(source: TableSource) -> Capture:
    """Read the rows of a table that make one capture (see the module docstring).

    Raises
    ------
    CaptureFormatError
        The file is not a readable regular text file of at most 256 MiB and :data:`ROW_LIMIT`
        data rows, a declared column is
        absent, a row has a different number of columns, a coordinate or a reading is not a
        number (or a reading is missing or infinite), or no row belongs to the sweep.
    """
    layout, path = source.layout, source.path
    delimiter = _delimiter(layout, path)
    first, names, width, number, cells, text = _parsed(source, delimiter)
    pending = [] if layout.header else [first]
    markers = [(label, tuple(_resolve(source, c, names, width, f"marker '{label}'") for c in columns))
               for label, columns in layout.markers]
    _distinct_columns(source, markers, names)
    readings = [(joint, _resolve(source, c, names, width, f"reading of joint {joint + 1} ({layout.joint_names[joint]})"))
                for joint, c in layout.readings]
    if layout.by_name:
        readings = [(joint, _resolve(source, name, names, width, f"reading of joint {joint + 1}"))
                    for joint, name in enumerate(layout.joint_names)]
    if layout.reading is not None:
        if source.joint is None:
            raise _fail(source, "'reading' holds the moving joint's reading, but this capture is not a sweep; "
                                "declare [tables.<name>.readings] per joint for static poses")
        readings = [(source.joint, _resolve(source, layout.reading, names, width, "reading"))]
    sweep_column = None if layout.sweep_column is None else _resolve(source, layout.sweep_column, names, width,
                                                                     "sweep_column")
    block = None if cells is None else _selected(source, cells, number, markers, readings, sweep_column)
    if block is None:      # not a plain block of numbers: row by row, naming the line and column of what is wrong
        lines = ((number, line) for number, line in enumerate(text.splitlines(), start=1)
                 if number > first[0] and line.strip() and not line.lstrip().startswith("#"))
        positions, values, used_lines, seen_values, stray = _rows_one_by_one(
            source, first, pending, lines, width, delimiter, markers, readings, sweep_column, names)
    else:
        positions, values, used_lines, seen_values, stray = block
    if not used_lines:
        if source.select is not None:
            raise _fail(source, f"no row has {source.select} in the sweep column ({_describe(sweep_column, names)}, "
                                f"{len(seen_values)} distinct values in the file); expected the rows of this sweep")
        raise _fail(source, "no data rows after the header")
    positions *= layout.length_scale
    far = np.abs(np.nan_to_num(positions, nan=0.0)) > WORKSPACE
    if far.any():
        row, m, axis = (int(i[0]) for i in np.nonzero(far))
        label, columns = markers[m]
        raise _fail(source, f"line {used_lines[row]}, {_describe(columns[axis], names)}: a coordinate of marker "
                            f"'{label}' is {positions[row, m, axis]:.3g} m, beyond {WORKSPACE:g} m of the capture "
                            f"origin; expected a position in the capture volume ({layout.length_unit})")
    partial = np.isnan(positions).any(axis=2) & ~np.isnan(positions).all(axis=2)
    warnings = []
    if stray:
        warnings.append(f"{path.name}: {len(stray)} row(s) (line {stray[0]}{' and others' if len(stray) > 1 else ''}) have a "
                        f"sweep column value that is not a joint number 1..{len(layout.kinds)} "
                        f"({_describe(sweep_column, names)}): no sweep takes them but one whose select names it")
    if partial.any():
        warnings.append(f"{path.name}: {int(partial.sum())} samples had some but not all of x, y, z: read as missing")
    positions[np.isnan(positions).any(axis=2)] = np.nan
    rate = STOP_RATE if layout.stops else layout.rate
    analogs = tuple(AnalogChannel(name=f"q{joint + 1}", unit="rad" if layout.kinds[joint] == "revolute" else "m",
                                  rate=rate, samples=out * layout.scale(joint),
                                  label=f"q{joint + 1}")
                    for (joint, _), out in zip(readings, values))
    return Capture(labels=tuple(label for label, _ in markers), positions=positions, rate=rate, analogs=analogs,
                   source=str(path), warnings=tuple(warnings), units_read=layout.length_unit, stops=layout.stops)


def declared_twice(sources) -> tuple | None:
    """The first source declared twice among ``(source, owner)`` pairs: ``(source, first owner, second owner)``,
    or None. Two markers read from one source (a table's column, a bag's topic) would coincide, and every fit
    that holds them apart would be fed one point twice: tables and bags refuse it alike."""
    owner: dict = {}
    for source, who in sources:
        if source in owner:
            return source, owner[source], who
        owner[source] = who
    return None


def _distinct_columns(source: TableSource, markers, names) -> None:
    """Refuse two coordinates declared on one column (two markers, or one marker's x and y)."""
    twice = declared_twice((column, f"marker '{label}' {axis}") for label, columns in markers
                           for axis, column in zip("xyz", columns))
    if twice is not None:
        column, first, second = twice
        raise _fail(source, f"{_describe(column, names)} is declared twice: {first} and {second}; expected each "
                            f"coordinate in a column of its own")


def _rows_one_by_one(source: TableSource, first, pending, lines, width: int, delimiter: str, markers, readings,
                     sweep_column, names):
    """The rows read one at a time (any table): positions (n, markers, 3) in table units, readings, the lines
    used, the sweep column's values and the lines whose sweep value is no joint number."""
    layout = source.layout
    coordinates = [array("d") for _ in range(3 * len(markers))]
    values = [array("d") for _ in readings]
    used_lines, seen_values, stray = [], set(), []
    for number, line in itertools.chain(pending, lines):
        cells = _split(line, delimiter)
        if len(cells) != width:
            raise _fail(source, f"line {number}: {len(cells)} columns; the {'header' if names else 'first row'} "
                                f"has {width}")
        if sweep_column is not None:
            cell = cells[sweep_column].strip()
            _sweep_cell(source, number, sweep_column, names, cell)
            seen_values.add(cell)
            if not _joint_number(cell, len(layout.kinds)) and not (source.select is not None and _same(cell, source.select)):
                stray.append(number)
            if source.select is not None and not _same(cell, source.select):
                continue
        used_lines.append(number)
        k = 0
        for label, columns in markers:
            for column in columns:
                cell = cells[column].strip()
                if cell.lower() in _MISSING:
                    value = math.nan
                else:
                    try:
                        value = number_from_text(cell)
                    except ValueError:
                        hint = " (is the first line a header? set header = true)" if number == first[0] else \
                            " (written as a plain decimal number: no digit separators, ASCII digits)" \
                            if is_number_like(cell) else ""
                        raise _fail(source, f"line {number}, {_describe(column, names)}: a coordinate of marker "
                                            f"'{label}' is not a number{hint}") from None
                    if not math.isfinite(value):
                        raise _fail(source, f"line {number}, {_describe(column, names)}: a coordinate of marker "
                                            f"'{label}' is infinite; expected a number, or empty or nan when missing")
                coordinates[k].append(value)
                k += 1
        for (joint, column), out in zip(readings, values):
            cell = cells[column].strip()
            try:
                value = number_from_text(cell)
            except ValueError:
                value = None
            if value is None or not math.isfinite(value):
                hint = " (is the first line a header? set header = true)" if number == first[0] else ""
                raise _fail(source, f"line {number}, {_describe(column, names)}: the reading of joint {joint + 1} "
                                    f"({layout.joint_names[joint]}) is {'missing' if not cell else 'not a finite number'}"
                                    f"{' (written as a plain decimal number: ASCII digits, no digit separators)' if is_number_like(cell) else ''}"
                                    f"; expected a number on every row{hint}")
            out.append(value)
    n = len(used_lines)
    positions = np.empty((n, len(markers), 3))
    for m in range(len(markers)):
        for axis in range(3):
            positions[:, m, axis] = np.frombuffer(coordinates[3 * m + axis], dtype=float)
    return positions, [np.frombuffer(out, dtype=float) for out in values], used_lines, seen_values, stray


_BREAK = re.compile("\r\n|[\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]")  #: what :meth:`str.splitlines` splits at


def _first_line(text: str):
    """(number, text, start offset, offset after its line break) of the first line that is not blank or a ``#``
    comment, numbered as :meth:`str.splitlines` numbers them; None when there is none."""
    number, position = 0, 0
    while position < len(text):
        found = _BREAK.search(text, position)
        end, after = (found.start(), found.end()) if found else (len(text), len(text))
        number += 1
        line = text[position:end]
        if line.strip() and not line.lstrip().startswith("#"):
            return number, line, position, after
        position = after
    return None


#: line breaks other than ``\n`` that :meth:`str.splitlines` honours (the row-by-row reader's line numbers)
_OTHER_BREAKS = "\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"
_BLANK_LINE = re.compile(r"\n[ \t]+\n")


def _check_rows(source: TableSource, text: str, header: bool) -> None:
    """Refuse a table of more than :data:`ROW_LIMIT` data rows (counted only when the line count could exceed it)."""
    if text.count("\n") <= ROW_LIMIT:
        return
    rows = sum(1 for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")) - header
    if rows > ROW_LIMIT:
        raise _fail(source, f"{rows:,} data rows; a table may hold at most {ROW_LIMIT:,} (split a longer recording "
                            "into several files, or keep every n-th row)")


def _text(path: Path) -> str:
    return read_text(path, error=CaptureFormatError, what="a table (CSV, TSV or whitespace-separated text)",
                     limit=TABLE_LIMIT)


#: the cells of plain numeric tables parsed lately, by their text (its length and hash) and how it is split: a
#: session reads a table once per sweep when it is loaded and again when it is calibrated, and one file often
#: holds every sweep (a million rows parse in about a second; reading and hashing the text is a tenth of that)
_PARSED: dict = {}
_PARSED_LOCK = threading.Lock()   # captures may be read by several threads (calibrate.parallel)
PARSED_BUDGET = 256 * MIB   #: most bytes of parsed cells kept


def _parsed(source: TableSource, delimiter: str):
    """(first line, header names or None, width, number of the first data line, every cell as floats or None,
    the text): the file read, and its plain block of numbers parsed (or taken from the last ones parsed)."""
    header = source.layout.header
    text = _text(source.path)
    key = (len(text), hash(text), delimiter, header)
    with _PARSED_LOCK:
        hit = _PARSED.get(key)
    if hit is not None:
        return hit + (text,)
    found = _first_line(text)
    if found is None:
        raise _fail(source, "no rows (the file is empty or holds only comments)")
    first, (start, after) = found[:2], found[2:]
    names = [name.strip() for name in _split(first[1], delimiter)] if header else None
    if header and all(is_plain_number(name) for name in names):   # a data row taken for the header: lost
        raise _fail(source, f"line {first[0]}: the header row holds only numbers; expected the column names "
                            "(header = true), or header = false for a file without one")
    width = len(names) if header else len(_split(first[1], delimiter))
    _check_rows(source, text, header)
    body, number = (text[after:], first[0] + 1) if header else (text[start:], first[0])
    cells = _plain_block(body, delimiter, width)
    if cells is not None and cells.nbytes <= PARSED_BUDGET:
        cells.setflags(write=False)
        with _PARSED_LOCK:
            while _PARSED and sum(entry[4].nbytes for entry in _PARSED.values()) + cells.nbytes > PARSED_BUDGET:
                del _PARSED[next(iter(_PARSED))]                      # the oldest first
            _PARSED[key] = (first, names, width, number, cells)
    return first, names, width, number, cells, text


def _plain_block(body: str, delimiter: str, width: int) -> np.ndarray | None:
    """Every cell of the data rows ``body`` as floats (rows, width) when they are one plain block of numbers (no
    comment, blank line, quote or empty cell; one line break); None for any other table."""
    if "\r" in body:
        body = body.replace("\r\n", "\n")
    body = body.rstrip("\n")
    if not body or "#" in body or '"' in body or "\n\n" in body or _BLANK_LINE.search(body) \
            or not body.rsplit("\n", 1)[-1].strip() or not body.split("\n", 1)[0].strip() \
            or any(c in body for c in _OTHER_BREAKS[:6]) or not body.isascii() and any(c in body for c in _OTHER_BREAKS):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            cells = np.loadtxt(io.BytesIO(body.encode()), dtype=float, comments=None, ndmin=2, encoding="utf-8",
                               delimiter=None if delimiter == "whitespace" else delimiter)
    except (ValueError, Warning):
        return None
    if cells.shape[1] != width:
        return None
    return cells


def _selected(source: TableSource, cells: np.ndarray, number: int, markers, readings, sweep_column):
    """The rows of a parsed block (first data line ``number``) that make the capture, as
    :func:`_rows_one_by_one` returns them; None when one holds a value that is refused (the row-by-row
    reader then names its line and column)."""
    lines = np.arange(number, number + len(cells))
    seen_values, stray = set(), []
    if sweep_column is not None:
        column = cells[:, sweep_column]
        if not np.isfinite(column).all():
            return None                           # the row-by-row reader names the line of the corrupt sweep cell
        joint = (column == np.round(column)) & (column >= 1) & (column <= len(source.layout.kinds))
        seen_values = set(column.tolist())
        if source.select is not None:
            try:
                chosen = number_from_text(source.select)
            except ValueError:
                return None
            keep = column == chosen
            joint |= keep
            cells, lines = cells[keep], lines[keep]
        stray = [int(k) for k in np.arange(number, number + len(column))[~joint]]
    positions = cells[:, [c for _, columns in markers for c in columns]].reshape(len(cells), len(markers), 3)
    values = [cells[:, column].copy() for _, column in readings]
    if np.isinf(positions).any() or not all(np.isfinite(v).all() for v in values):
        return None
    return positions, values, [int(k) for k in lines], seen_values, stray


# ---------------------------------------------------------------------------------------------
# the declaration

_KEYS = {"delimiter", "header", "length_unit", "angle_unit", "rows", "rate", "markers", "readings", "reading",
         "sweep_column"}
_LABEL = re.compile(r"\S(.*\S)?")


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _column(value, where: str, error) -> Column:
    if isinstance(value, int) and not isinstance(value, bool) and value >= 1:
        return value - 1
    if isinstance(value, str) and value.strip():
        return value.strip()
    raise error(f"{where}: expected a column: its 1-based number or its header name, found {_shown(value)}")


def _joint_key(key: str, joint_names: tuple[str, ...], where: str, error) -> int:
    n = len(joint_names)
    if re.fullmatch(r"[0-9]+", key):
        if not 1 <= int(key) <= n:
            raise error(f"{where}: {key}: joint {key} is out of range; the robot has joints 1..{n}")
        return int(key) - 1
    if key in joint_names:
        return joint_names.index(key)
    raise error(f"{where}: {key}: expected a joint number 1..{n} or one of {', '.join(joint_names)}")


def layout_from_toml(name: str, table, *, where: str, kinds, joint_names, length_unit: str, angle_unit: str,
                     error) -> TableLayout:
    """A :class:`TableLayout` from its ``[tables.<name>]`` TOML table, validated.

    ``length_unit`` and ``angle_unit`` are the defaults (the session's); ``error`` is raised with
    a message naming ``where``, the key, what was expected and what was found.
    """
    kinds, joint_names = tuple(kinds), tuple(joint_names)
    if not isinstance(table, dict):
        raise error(f"{where}: expected a table of keys ({', '.join(sorted(_KEYS))}), found {_shown(table)}")
    unknown = set(table) - _KEYS
    if unknown:
        raise error(f"{where}: {', '.join(sorted(unknown))}: unknown key{key_hint(unknown, _KEYS)}; "
                    f"expected {', '.join(sorted(_KEYS))}")
    delimiter = table.get("delimiter", "auto")
    if delimiter not in DELIMITERS and delimiter != "auto":
        raise error(f"{where}: delimiter: expected one of ',', ';', '\\t', '|', 'whitespace' (default: from the file "
                    f"name: .csv ',', .tsv tab, else whitespace), found {_shown(delimiter)}")
    delimiter = DELIMITERS.get(delimiter, "auto")
    units = {}
    for key, allowed, default in (("length_unit", LENGTH_UNITS, length_unit), ("angle_unit", ANGLE_UNITS, angle_unit)):
        value = table.get(key, default)
        if not isinstance(value, str) or value not in allowed:
            raise error(f"{where}: {key}: expected one of {', '.join(allowed)}, found {_shown(value)}")
        units[key] = value
    rows = table.get("rows", "frames")
    if rows not in ("frames", "stops"):
        raise error(f"{where}: rows: expected 'frames' (a time series at 'rate') or 'stops' (the robot still on each "
                    f"row), found {_shown(rows)}")
    rate = table.get("rate")
    if rows == "stops" and rate is not None:
        raise error(f"{where}: rate: rows are stops, which have no frame rate; remove 'rate' or set rows = 'frames'")
    if rows == "frames":
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not RATE_RANGE[0] <= rate <= RATE_RANGE[1]:
            raise error(f"{where}: rate: rows are frames, so the frame rate in Hz is required, {RATE_RANGE[0]:g} to "
                        f"{RATE_RANGE[1]:g} Hz as for a C3D file (a frame every 17 minutes to beyond any capture "
                        f"system; outside it the times overflow or vanish), found {_shown(rate)}")
    markers_doc = table.get("markers")
    if not isinstance(markers_doc, dict) or not markers_doc:
        raise error(f"{where}: markers: expected a table of marker labels, each with its [x, y, z] columns, found "
                    f"{_shown(markers_doc)}")
    markers = []
    for label, columns in markers_doc.items():
        if not _LABEL.fullmatch(label):
            raise error(f"{where}: markers: expected a marker label without leading or trailing spaces, found {_shown(label)}")
        if not isinstance(columns, list) or len(columns) != 3:
            raise error(f"{where}: markers: {label}: expected its [x, y, z] columns, found {_shown(columns)}")
        markers.append((label, tuple(_column(c, f"{where}: markers: {label}", error) for c in columns)))
    readings, by_name = [], False
    value = table.get("readings")
    if value == BY_NAME:
        by_name = True
    elif isinstance(value, dict):
        for key, column in value.items():
            joint = _joint_key(key, joint_names, f"{where}: readings", error)
            if any(j == joint for j, _ in readings):
                raise error(f"{where}: readings: joint {joint + 1} ({joint_names[joint]}) is given twice")
            readings.append((joint, _column(column, f"{where}: readings: {key}", error)))
    elif value is not None:
        raise error(f"{where}: readings: expected a table joint = column, or \"{BY_NAME}\", found {_shown(value)}")
    reading = None if "reading" not in table else _column(table["reading"], f"{where}: reading", error)
    if reading is not None and (readings or by_name):
        raise error(f"{where}: give either 'reading' (the moving joint's reading, one column for every sweep) or "
                    "'readings' (one column per joint), not both")
    sweep_column = None if "sweep_column" not in table else _column(table["sweep_column"], f"{where}: sweep_column", error)
    declared = [c for _, cs in markers for c in cs] + [c for _, c in readings] + [reading, sweep_column]
    named = by_name or any(isinstance(c, str) for c in declared)
    header = table.get("header", named)
    if not isinstance(header, bool):
        raise error(f"{where}: header: expected true or false, found {_shown(header)}")
    if named and not header:
        raise error(f"{where}: header = false, but columns are named; name them by their 1-based number or set "
                    "header = true")
    return TableLayout(name=name, markers=tuple(markers), readings=tuple(readings), reading=reading,
                       sweep_column=sweep_column, delimiter=delimiter, header=header, length_unit=units["length_unit"],
                       angle_unit=units["angle_unit"], stops=rows == "stops",
                       rate=STOP_RATE if rows == "stops" else float(rate), kinds=kinds, joint_names=joint_names,
                       by_name=by_name)
