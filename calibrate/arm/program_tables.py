"""The CSV tables of ``calibrate compensate``: programs (``q1..qn``) and tool targets in, corrected tables out.

A table has one header line naming its columns (case-insensitive); ``#`` lines and blank lines
are skipped; cells are numbers in the units of their column: ``q1..qn`` in the calibration's
joint units (``joint_units``: deg or rad; prismatic joints in m), ``x, y, z`` in mm, ``rx, ry,
rz`` in deg (URDF roll-pitch-yaw, ``R = Rz(rz) Ry(ry) Rx(rx)``). Columns the command does not use
are carried through unchanged. Errors name the file, the row (1-based, data rows only), its line
and the column.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CalibrationError
from ..io.numbers import is_number_like, number_from_text
from ..kinematics.geometry import rpy_from_matrix
from ..paths import read_text


class CompensationError(CalibrationError, ValueError):
    """A calibration, program or target table that cannot be compensated (the message names the row and column)."""


JOINT_COLUMN = re.compile(r"^q(\d+)$")
POSITION_COLUMNS, ROTATION_COLUMNS = ("x", "y", "z"), ("rx", "ry", "rz")
OUTPUT_COLUMNS = ("before_mm", "before_deg", "residual_mm", "residual_deg")


@dataclass(frozen=True)
class Table:
    """A CSV table: its header (lower-case, stripped) and text cells, with the file lines of the rows."""

    path: Path
    header: tuple[str, ...]
    cells: tuple[tuple[str, ...], ...]
    lines: tuple[int, ...]
    labels: tuple[str, ...] = ()  #: the header as written (stripped), for the columns carried through

    def where(self, row: int) -> str:
        return f"{self.path.name}: row {row + 1} (line {self.lines[row]})"

    def numbers(self, column: str) -> np.ndarray:
        k = self.header.index(column)
        out = np.empty(len(self.cells))
        for r, cells in enumerate(self.cells):
            text = cells[k].strip()
            try:
                out[r] = number_from_text(text)
            except ValueError:
                plain = " (expected a plain decimal number: ASCII digits, no digit separators)" if is_number_like(text) else ""
                raise CompensationError(f"{self.where(r)}, column {column}: {text!r} is not a number{plain}") from None
            if not math.isfinite(out[r]):
                raise CompensationError(f"{self.where(r)}, column {column}: {text!r}; expected a finite number")
        return out

    def within(self, columns, bound: float, unit: str) -> np.ndarray:
        """The numbers of ``columns`` (rows, k), each of magnitude at most ``bound``: a value beyond it is a corrupt
        cell (refused naming the row and column, before any inverse kinematics)."""
        values = np.column_stack([self.numbers(c) for c in columns])
        bad = np.argwhere(np.abs(values) > bound)
        if bad.size:
            r, k = (int(i) for i in bad[0])
            raise CompensationError(f"{self.where(r)}, column {columns[k]}: {values[r, k]:.6g} is beyond {bound:g} "
                                    f"{unit}; expected a target")
        return values

    def target_points(self) -> np.ndarray:
        """The x, y, z of a targets table (rows, 3), m; beyond :data:`TARGET_REACH` of the origin refused."""
        return self.within(POSITION_COLUMNS, TARGET_REACH * 1e3, "mm from the nominal base origin") * 1e-3


#: a tool target farther than this from the nominal base origin (m) is a corrupt cell: no robot reaches it
TARGET_REACH = 100.0


#: the largest program or target table read, bytes
TABLE_LIMIT = 256 << 20


#: most columns of a program or targets table: the joints, a pose and notes (100,000 took 290 s to read)
COLUMN_LIMIT = 1000

#: most rows of a program or targets table: each is a solve of about 0.1 ms (100,000 rows took 11 s and 400 MB;
#: 1,000,001 took 117 s and 3.1 GB before this cap), far more than a robot program's points
ROW_LIMIT = 100_000


def read_table(path) -> Table:
    """Read a CSV table with a header line; ``#`` lines and blank lines are skipped."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise CompensationError(f"{path}: no such file")
    text = read_text(path, error=CompensationError, what="a CSV table of joint values or targets (UTF-8 text)",
                     limit=TABLE_LIMIT)
    header, cells, lines, labels = None, [], [], ()
    for number, fields in _csv_lines(text, path):
        if header is None:
            if len(fields) > COLUMN_LIMIT:
                raise CompensationError(f"{path}: line {number}: {len(fields):,} columns; a program or target table "
                                        f"has at most {COLUMN_LIMIT:,} (the joints, a pose and a few notes)")
            labels = tuple(f.strip() for f in fields)
            header = tuple(label.lower() for label in labels)
            duplicate = sorted(h for h, count in Counter(header).items() if count > 1)
            if duplicate or "" in header:
                raise CompensationError(f"{path}: line {number}: header has {'duplicate column(s) ' + ', '.join(duplicate) if duplicate else 'an empty column name'}")
            continue
        if len(fields) != len(header):
            raise CompensationError(f"{path.name}: row {len(cells) + 1} (line {number}): {len(fields)} values for the "
                                    f"{len(header)} columns of the header ({', '.join(header)})")
        if len(cells) == ROW_LIMIT:
            raise CompensationError(f"{path.name}: more than {ROW_LIMIT:,} rows (line {number}); a program or target "
                                    "table may hold at most that many (split it: each row is an inverse kinematics)")
        cells.append(tuple(fields))
        lines.append(number)
    if header is None or not cells:
        raise CompensationError(f"{path}: no {'header' if header is None else 'rows'}; expected a CSV table with a header line")
    return Table(path=path, header=header, cells=tuple(cells), lines=tuple(lines), labels=labels)


def _csv_lines(text: str, path):
    """(line number, fields) of each row that is not blank or a ``#`` comment; CR-only line ends read as the table
    reader reads them; a line csv cannot split is refused naming it."""
    reader = csv.reader(io.StringIO(text.replace("\r\n", "\n").replace("\r", "\n")))
    while True:
        try:
            fields = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:          # a cell over csv's field limit, a stray quote: one line, not a traceback
            raise CompensationError(f"{path}: line {reader.line_num}: cannot be read as CSV ({exc})") from None
        if not fields or not "".join(fields).strip() or fields[0].lstrip().startswith("#"):
            continue
        yield reader.line_num, fields


def _format(value: float, digits: int) -> str:
    text = f"{value:.{digits}f}"
    return "0." + "0" * digits if text.lstrip("-").strip("0.") == "" else text


def output_text(table: Table, model, result) -> str:
    """The corrected table (see :func:`calibrate.arm.compensate.compensate`) of a Compensation of ``table``'s rows."""
    scale = model.reading_scale()
    digits = [10 if r and model.joint_units == "deg" else 12 for r in model.revolute]
    joints = [f"q{k}" for k in range(1, model.n_joints + 1)]
    values = {c: [_format(v, d) for v in result.q[:, i] / scale[i]] for i, (c, d) in enumerate(zip(joints, digits))}
    header = list(table.header)
    changes = {}
    if result.mode == "program":
        changes = {f"d{c}": [_format(v, d) for v in (result.q[:, i] - result.q_input[:, i]) / scale[i]]
                   for i, (c, d) in enumerate(zip(joints, digits))}
    else:
        position = result.corrected_targets[:, :3, 3] * 1e3
        given = np.column_stack([table.numbers(c) for c in POSITION_COLUMNS])
        for k, c in enumerate(POSITION_COLUMNS):
            values[c] = [_format(v, 6) for v in position[:, k]]
            changes[f"d{c}"] = [_format(v, 6) for v in position[:, k] - given[:, k]]
        if "rx" in header:
            rpy = np.degrees([rpy_from_matrix(r) for r in result.corrected_targets[:, :3, :3]])
            given = np.column_stack([table.numbers(c) for c in ROTATION_COLUMNS])
            for k, c in enumerate(ROTATION_COLUMNS):
                values[c] = [_format(v, 8) for v in rpy[:, k]]
                changes[f"d{c}"] = [_format(v, 8) for v in (rpy[:, k] - given[:, k] + 180.0) % 360.0 - 180.0]
        header += [c for c in joints if c not in header]
    orientation = result.orientation_given
    extra = {"before_mm": [_format(v * 1e3, 6) for v in result.before_position],
             "residual_mm": [_format(v * 1e3, 6) for v in result.after_position]}
    if orientation:
        extra["before_deg"] = [_format(math.degrees(v), 8) for v in result.before_angle]
        extra["residual_deg"] = [_format(math.degrees(v), 8) for v in result.after_angle]
    columns = header + list(changes) + [c for c in OUTPUT_COLUMNS if c in extra]
    data = {**values, **changes, **extra}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    label = dict(zip(table.header, table.labels))
    writer.writerow([c if c in data else label.get(c, c) for c in columns])
    for r, cells in enumerate(table.cells):
        original = dict(zip(table.header, cells))
        writer.writerow([data[c][r] if c in data else original[c] for c in columns])
    return buffer.getvalue()


def joint_columns(table: Table, n: int, required: bool) -> list[str] | None:
    """The columns q1..qn of ``table`` for ``n`` joints, or None when it has none and they are not ``required``."""
    found = sorted((int(m.group(1)), h) for h in table.header if (m := JOINT_COLUMN.match(h)))
    expected = [f"q{k}" for k in range(1, n + 1)]
    if not found and not required:
        return None
    if [h for _, h in found] != expected:
        raise CompensationError(f"{table.path.name}: joint columns {', '.join(h for _, h in found) or 'none'}, but the "
                                f"calibration has {n} joints: expected columns {', '.join(expected)}")
    return expected
