"""A seeded fuzz campaign over every document a command reads besides C3D files (issue 31), through the commands.

Surfaces (the file mutated, the command that reads it; each run in a forked process with a 30 s limit):

    session     session.toml of samples/rv2a                 calibrate arm S -o OUT
    poses       its inline [validation] poses                calibrate arm S -o OUT
    static      the same as static poses ([[poses]])         calibrate arm S -o OUT
    paths       its capture and robot paths                  calibrate arm S -o OUT
    robot       a DH table named by the session              calibrate arm S -o OUT
    spec        spec.toml                                    calibrate arm S --spec F -o OUT
    sweeps      a CSV sweep table (the sample as one table)  calibrate arm S -o OUT
    stops       SScanSS-2 table.txt (../shared)              calibrate arm S -o OUT
    postures    TIAGo static postures CSV (../shared)        calibrate arm S -o OUT
    hand_toml   samples/hand hand.toml                       calibrate hand S -o OUT
    hand_file   robots/hand_default.toml                     calibrate simulate hand --hand F -o OUT
    hand_json   hand.json of calibrate hand                  calibrate track H T -o OUT
    report      calibration.json                             calibrate report OUT
    validate    calibration.json                             calibrate validate OUT --poses S
    compensate  calibration.json                             calibrate compensate OUT --program P -o F
    program     a program CSV                                calibrate compensate OUT --program P -o F
    targets     a targets CSV                                calibrate compensate OUT --targets P -o F
    scene       scene.toml of a simulated grasp (cup, 2 s)   calibrate correct G/tracked G/scene.toml -o OUT
    object_poses  its object_poses.csv                       calibrate correct ...
    forces      its forces.csv                               calibrate correct ...
    tracked_angles  its tracked/angles.csv                   calibrate correct ...
    track_json  its tracked/track.json                       calibrate correct ...
    urdf        ur5_robot.urdf beside samples/ur5            calibrate arm S -o OUT          (REVIEW31E: a curated
    compliance  calibration.json's compliance entry          calibrate report OUT             list each, the fifth
    hand_report hand.json of calibrate hand                  calibrate report H               review's causes 1, 3,
    cell        samples/cell.toml                            calibrate plan R --cell F -o P   8, 9, 10 and 12)
    meta        samples/rv2a's [meta]                        calibrate arm S -o OUT

Mutations: a number swapped for NaN, Inf, 1e300, -1e308, a 5,000-digit integer, a string, a list, a
boolean; values of the right type that nothing means (``PLAUSIBILITY``: a scale bar 1e12 mm long, a capture
date with a time, a rated payload of -3 kg, ``9_39.67`` or fullwidth digits in a cell, a non-unit axis); a list cut short or lengthened; text cut; a line deleted or doubled; stray brackets; deep
nesting; an empty file; binary junk; a BOM; CRLF line ends; the file replaced by a FIFO or a folder.
Each case is one of: refused (exit 1 or 2 with one line), accepted (0, 3 or 4), a traceback, an internal
error (exit 1 with the InternalError's "a defect of calibrate": the input reached a stage it should not), a
hang (> 30 s). A case whose mutation makes the file plainly wrong (non-finite or absurd numbers, junk,
FIFOs...) counts as "wrong accepted" when it is not refused; a refused case must leave the good output
that was there byte-identical ("folder changed"); no written file may hold NaN or Infinity.

    python bench/fuzz_documents.py                    # the whole campaign (about 30 cases per surface)
    python bench/fuzz_documents.py --per-surface 5 --surface report
    python bench/fuzz_documents.py --show             # every case's outcome, then the table

``tests/test_fuzz_documents.py`` runs a fast subset of the same cases.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import random
import re
import select
import shutil
import signal
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "realdata"
TIMEOUT = 30.0
SEED = 31

#: replacements of one number; the second field: the file is then plainly wrong (must be refused)
VALUES = [("nan", True), ("inf", True), ("-inf", True), ("1e300", True), ("-1e308", True), ("9" * 5000, True),
          ('"x"', False), ("[]", False), ("{}", False), ("true", False), ("-1", False), ("0", False), ("1.5", False)]
#: replacements of one table cell: (text, wrong in a coordinate, wrong in a reading or a target)
CELLS = [("nan", False, True), ("", False, True), ("inf", True, True), ("-inf", True, True), ("1e300", True, True),
         ("1e200", True, True), ("x", True, True), ("9" * 5000, True, True), ("-1", False, False), ("0", False, False),
         ("1e7", True, True), ("0x10", True, True)]
#: surface -> (0-based columns holding coordinates, columns holding readings or targets); other columns are
#: carried through or select sweeps (a stray value there is a warning, not an error)
TABLE_COLUMNS = {"sweeps": (range(1, 100), ()), "stops": (range(1, 4), (4,)), "postures": (range(12), range(12, 20)),
                 "program": ((), range(1, 7)), "targets": ((), range(3)),
                 # correct's tables (docs/correct.md): a gap is an empty cell (a whole pose row, one finger's force),
                 # never nan; tracked angles must agree with track.json, so any changed cell is wrong
                 "object_poses": ((), range(8)), "forces": (range(1, 6), (0,), {"nan": True}),
                 "tracked_angles": ((), range(41))}
#: values that parse and have the right type but no session, robot file or calibration means (the second review of
#: issue 31), each refused where it is read: (surface, mutation, what it does to the good text or document)
_IDENTITY = "[" + ", ".join("[" + ", ".join("1" if i == j else "0" for j in range(6)) + "]" for i in range(6)) + "]"
PLAUSIBILITY = {
    "session": [("scale_bar 1e12 mm", lambda t: t + '\n[scale_bar]\nmarkers = ["L1_A", "L1_B"]\nlength_mm = 1e12\n'
                                                 'std_mm = 1\n'),
                ("scale_bar 20 m", lambda t: t + '\n[scale_bar]\nmarkers = ["L1_A", "L1_B"]\nlength_mm = 20000\n'
                                              'std_mm = 1\n'),
                ("capture_date time", lambda t: t + "\n[meta]\ncapture_date = 12:30:00\n"),
                ("capture_date datetime", lambda t: t + "\n[meta]\ncapture_date = 2024-05-06T12:30:00\n"),
                ("coupling offset 1e300", lambda t: t + f"\n[coupling]\nmatrix = {_IDENTITY}\n"
                                                     "offset = [1e300, 0, 0, 0, 0, 0]\n"),
                # the third review's list (issue 31): two bag labels on one topic; readings in rad, no joint_units
                ("bag labels one topic", lambda t: t + '\n[bags.b]\n[bags.b.markers]\nP = "/p"\nQ = "/p"\n'),
                ("rad without joint_units", lambda t: _in_radians(t))],
    "robot": [("rated_payload -3", lambda t: "rated_payload = -3\n" + t),
              ("rated_payload 0", lambda t: "rated_payload = 0\n" + t),
              ("rated_payload 1e300", lambda t: "rated_payload = 1e300\n" + t),
              ("angle_unit rad on deg", lambda t: t.replace('angle_unit = "deg"', 'angle_unit = "rad"', 1))],
    "postures": [("positions 1000x small", lambda t: _scaled_columns(t, range(12), 1e-3)),
                 ("positions 25.4x large", lambda t: _scaled_columns(t, range(12), 25.4))],
    "hand_toml": [("markers of two fingers swapped", lambda t: _swapped(t, "I2", "M2")),
                  ("markers of ring and little swapped", lambda t: _swapped(t, "Ri2", "Li2"))],
    "hand_file": [("two coincident markers", lambda t: t.replace("m2_mm = [-12.5, -7.0, 0.0]", "m2_mm = [20.47, 0.0, 0.0]",
                                                                 1)),
                  ("a_mm in metres", lambda t: t.replace("a_mm = [45.02, 25.53, 20.47]", "a_mm = [0.045, 0.0255, 0.0205]", 1))],
    "sweeps": [("cell 1 9_39", lambda t: _cell_at(t, 300, 1, "9_39.67")),
               ("cell 1 fullwidth", lambda t: _cell_at(t, 300, 1, "１０８９.８")),
               ("cell 0 nan", lambda t: _cell_at(t, 300, 0, "nan")),
               ("cell 0 1_0", lambda t: _cell_at(t, 300, 0, "1_0"))],
    "program": [("cell 2 9_39", lambda t: _cell_at(t, 3, 2, "9_39.67")),
                ("cell 2 fullwidth", lambda t: _cell_at(t, 3, 2, "６５"))],
    **{surface: [("axis direction x100", lambda t: _json_edit(t, lambda d: d["axes"][0].update(direction=[100, 0, 0]))),
                 ("declared coupling offset 1e300", lambda t: _json_edit(t, _declared_offset))]
       for surface in ("report", "validate")},
    # the fourth review's list (issue 31, review31 causes 2, 5, 6, 11): calibrate correct's inputs, simulate hand
    "scene": [("mesh units mm (mesh in m)", lambda t: t.replace('units = "m"', 'units = "mm"', 1)),
              ("pose_units m (data in mm)", lambda t: t.replace('pose_units = "mm"', 'pose_units = "m"', 1)),
              ("pad size_mm in metres", lambda t: t.replace("size_mm = [14, 2, 12]", "size_mm = [0.014, 0.002, 0.012]"))],
    "object_poses": [("cell nan", lambda t: _cell_at(t, 5, 1, "nan")), ("cell 1e308", lambda t: _cell_at(t, 5, 1, "1e308")),
                     ("cell 5000 digits", lambda t: _cell_at(t, 5, 1, "9" * 5000)),
                     ("quaternion zero", lambda t: _cells_at(t, 5, range(4, 8), "0")),
                     ("quaternions x2", lambda t: _scaled_columns(t, range(4, 8), 2.0)),
                     ("row short", lambda t: _cut_row(t, 5)), ("time backwards", lambda t: _cell_at(t, 6, 0, "0.0")),
                     ("10 of 120 rows", lambda t: _first_rows(t, 10)), ("truncated", lambda t: t[:len(t) // 2]),
                     ("positions in m (declared mm)", lambda t: _scaled_columns(t, range(1, 4), 1e-3))],
    "forces": [("cell nan", lambda t: _cell_at(t, 5, 1, "nan")), ("cell inf", lambda t: _cell_at(t, 5, 1, "inf")),
               ("cell 1e308", lambda t: _cell_at(t, 5, 1, "1e308")), ("10 of 120 rows", lambda t: _first_rows(t, 10))],
    "tracked_angles": [("column renamed", lambda t: t.replace("index_theta2,", "index_thetaX,", 1)),
                       ("cell nan", lambda t: _cell_at(t, 5, 1, "nan")), ("cell 1e308", lambda t: _cell_at(t, 5, 1, "1e308")),
                       ("10 of 120 rows", lambda t: _first_rows(t, 10))],
    "track_json": [("schema unknown", lambda t: _json_edit(t, lambda d: d.update(schema="urn:x"))),
                   ("calibration missing", lambda t: _json_edit(t, lambda d: d.pop("calibration")))],
    "compensate": [("axis direction x100", lambda t: _json_edit(t, lambda d: d["axes"][0].update(direction=[100, 0, 0]))),
                   ("declared coupling offset 1e300", lambda t: _json_edit(t, _declared_offset)),
                   ("nominal contradicts its source", lambda t: _json_edit(t, lambda d: d["robot"].update(nominal="ur5")))],
}
#: the share of a surface's cases that are one of its PLAUSIBILITY mutations
PLAUSIBILITY_SHARE = 0.15


def _cell_at(text: str, line: int, column: int, value: str) -> str:
    """``text`` (a CSV) with the 0-based ``column`` of 0-based ``line`` replaced by ``value``."""
    lines = text.split("\n")
    cells = lines[line].split(",")
    cells[column] = value
    lines[line] = ",".join(cells)
    return "\n".join(lines)


def _cells_at(text: str, line: int, columns, value: str) -> str:
    for column in columns:
        text = _cell_at(text, line, column, value)
    return text


def _cut_row(text: str, line: int) -> str:
    """``text`` (a CSV) with the last cell of 0-based ``line`` dropped."""
    lines = text.split("\n")
    lines[line] = lines[line].rsplit(",", 1)[0]
    return "\n".join(lines)


def _first_rows(text: str, count: int) -> str:
    """The header and the first ``count`` rows of a CSV."""
    return "".join(text.splitlines(True)[:count + 1])


def _in_radians(text: str) -> str:
    """A session in degrees rewritten in radians without saying so: joint_units left out, every reading turned."""
    def turned(line):
        if not re.match(r"(home|start|end) =|  \[", line):
            return line
        return re.sub(r"-?\d+(\.\d+)?", lambda m: repr(math.radians(float(m.group()))), line)
    return "\n".join(turned(line) for line in text.replace('joint_units = "deg"\n', "").split("\n"))


def _scaled_columns(text: str, columns, factor: float) -> str:
    """A CSV with a header whose 0-based ``columns`` are multiplied by ``factor`` on every data row."""
    lines = text.split("\n")
    for k in range(1, len(lines)):
        cells = lines[k].split(",")
        if len(cells) > max(columns):
            lines[k] = ",".join(repr(float(c) * factor) if i in columns else c for i, c in enumerate(cells))
    return "\n".join(lines)


def _swapped(text: str, a: str, b: str) -> str:
    return text.replace(f'"{a}"', '"@"').replace(f'"{b}"', f'"{a}"').replace('"@"', f'"{b}"')


def _json_edit(text: str, edit) -> str:
    document = json.loads(text)
    edit(document)
    return json.dumps(document)


def _declared_offset(document: dict) -> None:
    n = len(document["joints"])
    identity = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    document["coupling"] = {"matrix": identity, "offset": [0.0] * n,
                            "declared": {"matrix": identity, "offset": [1e300] + [0.0] * (n - 1)}}


#: replacements of one TOML string (none is a value a session could mean)
STRINGS = ['""', '"no such thing"', "1", "[]", '"' + "a" * 10000 + '"', '"\\u0000"', "true"]
NUMBER = re.compile(r"(?<![\w.\"])-?\d+(\.\d+)?([eE][-+]?\d+)?(?![\w.\"])")
WRITTEN_NAN = re.compile(rb"(?<![A-Za-z_])(NaN|-?Infinity|nan|-?inf)(?![A-Za-z_])")


@dataclass(frozen=True)
class Case:
    surface: str
    index: int
    mutation: str
    wrong: bool            #: plainly wrong: anything but a refusal is a defect
    text: bytes | None     #: the mutated file's bytes; None: a special file (``mutation`` says which)


@dataclass(frozen=True)
class Outcome:
    case: Case
    kind: str              #: refused, accepted, traceback, hang
    code: int | None
    message: str
    folder_changed: bool
    nan_written: list


# ---------------------------------------------------------------------------------------------------------------
# mutations of text

def _code_spans(text: str, fmt: str):
    """Spans of numbers outside comments (TOML ``#``, CSV ``#`` lines)."""
    spans = []
    offset = 0
    for line in text.splitlines(True):
        body = line
        if fmt in ("toml", "csv"):
            stripped = line.lstrip()
            if stripped.startswith("#"):
                offset += len(line)
                continue
            if fmt == "toml" and "#" in line and '"' not in line.split("#", 1)[0]:
                body = line.split("#", 1)[0]
        for m in NUMBER.finditer(body):
            spans.append((offset + m.start(), offset + m.end()))
        offset += len(line)
    return spans


def _deep(fmt: str) -> str:
    return {"toml": "deep = " + "[" * 5000 + "]" * 5000 + "\n", "json": "[" * 100000 + "]" * 100000,
            "csv": "[" * 100000 + "\n"}[fmt]


def _cell_mutant(text: str, rng: random.Random, columns):
    lines = text.splitlines(True)
    data = [k for k, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#") and k > 0]
    k = rng.choice(data)
    line = lines[k]
    ending = line[len(line.rstrip("\r\n")):]
    sep = "," if "," in line else "\t" if "\t" in line else " "
    cells = line.rstrip("\r\n").split(sep)
    kind = rng.choice(["cell", "cell", "cell", "extra", "missing"])
    if kind == "extra":
        cells.append("1")
        wrong = True
    elif kind == "missing":
        del cells[rng.randrange(len(cells))]
        wrong = True
    else:
        numeric = [i for i, c in enumerate(cells) if NUMBER.fullmatch(c.strip() or "x")]
        if not numeric:
            return None
        i = rng.choice(numeric)
        value, in_coordinate, in_reading = rng.choice(CELLS)
        coordinates, readings = columns[:2]
        wrong = in_coordinate if i in coordinates else in_reading if i in readings else False
        if i in coordinates and len(columns) > 2:
            wrong = columns[2].get(value, wrong)
        cells[i] = value
        kind = f"cell {i + 1} {value[:8]!s}"
    lines[k] = sep.join(cells) + ending
    return kind, wrong, "".join(lines)


def _string_mutant(text: str, rng: random.Random):
    spans = []
    offset = 0
    for line in text.splitlines(True):
        if not line.lstrip().startswith("#"):
            spans += [(offset + m.start(), offset + m.end()) for m in re.finditer(r'(?<==\s)"[^"]*"', line)]
            spans += [(offset + m.start(), offset + m.end()) for m in re.finditer(r'(?<=[\[,{]\s)"[^"]*"|(?<=[\[,])"[^"]*"', line)]
        offset += len(line)
    if not spans:
        return None
    start, end = rng.choice(spans)
    value = rng.choice(STRINGS)
    return f"string {value[:8]}", value != '"no such thing"', text[:start] + value + text[end:]


def mutant(text: str, fmt: str, rng: random.Random, *, region: tuple[int, int] | None = None, columns=((), ())):
    """(mutation, plainly wrong, bytes or None) of a document's ``text`` (``fmt``: toml, json or csv)."""
    kinds = ["value"] * 6 + ["string"] * (fmt == "toml") * 2 + ["short", "long", "cut", "delete", "duplicate", "bracket", "deep", "empty", "junk",
                             "bom", "crlf", "fifo", "folder"]
    if fmt == "csv":
        kinds = ["cell"] * 8 + ["cut", "delete", "duplicate", "empty", "junk", "bom", "crlf", "fifo", "folder", "deep",
                                "header"]
    kind = rng.choice(kinds)
    if kind in ("fifo", "folder"):
        return kind, True, None
    if kind == "empty":
        return kind, True, b""
    if kind == "junk":
        return kind, True, bytes(rng.randrange(256) for _ in range(rng.randrange(1, 4000)))
    if kind == "bom":
        return kind, False, b"\xef\xbb\xbf" + text.encode()
    if kind == "crlf":
        return kind, False, text.replace("\r\n", "\n").replace("\n", "\r\n").encode()
    if kind == "deep":
        if fmt == "json":
            return kind, True, _deep("json").encode()
        return kind, True, (text + _deep(fmt)).encode()
    if kind == "cut":
        return kind, False, text[:rng.randrange(len(text))].encode()
    lines = text.splitlines(True)
    if kind == "delete":
        del lines[rng.randrange(len(lines))]
        return kind, False, "".join(lines).encode()
    if kind == "duplicate":
        k = rng.randrange(len(lines))
        return kind, False, "".join(lines[:k + 1] + lines[k:]).encode()
    if kind == "header":
        return kind, False, "".join(lines[1:]).encode()
    if kind == "bracket":
        k = rng.randrange(len(text))
        return kind, False, (text[:k] + rng.choice(["[[", "]]", "{", "}", '"', "=", ","]) + text[k:]).encode()
    if kind == "string":
        out = _string_mutant(text, rng)
        if out is not None:
            kind, wrong, new = out
            return kind, wrong, new.encode()
        kind = "value"
    if kind == "cell":
        out = _cell_mutant(text, rng, columns)
        if out is None:
            return "crlf", False, text.replace("\n", "\r\n").encode()
        kind, wrong, new = out
        return kind, wrong, new.encode()
    spans = [s for s in _code_spans(text, fmt) if region is None or region[0] <= s[0] < region[1]]
    if not spans:
        out = _string_mutant(text, rng) if fmt == "toml" else None
        if out is None:
            return "bom", False, b"\xef\xbb\xbf" + text.encode()
        kind, wrong, new = out
        return kind, wrong, new.encode()
    start, end = rng.choice(spans)
    if kind in ("short", "long"):
        # a list around the number loses or repeats an element
        left, right = text.rfind("[", 0, start), text.find("]", end)
        inner = text[left + 1:right] if left >= 0 and right > 0 else ""
        if left < 0 or right < 0 or "[" in inner or "]" in inner or "," not in inner:
            kind = "value"
        else:
            items = inner.split(",")
            items = items[:-1] if kind == "short" else items + items[-1:]
            return kind, False, (text[:left + 1] + ",".join(items) + text[right:]).encode()
    value, wrong = rng.choice(VALUES)
    if fmt == "json" and value in ("nan", "inf", "-inf"):
        value = {"nan": "NaN", "inf": "Infinity", "-inf": "-Infinity"}[value]
    return f"value {value[:8]}", wrong, (text[:start] + value + text[end:]).encode()


# ---------------------------------------------------------------------------------------------------------------
# the fixtures: good sessions and outputs, made once

def _run(argv, cwd=None) -> int:
    from click.testing import CliRunner

    from cli import main

    old = os.getcwd()
    try:
        if cwd:
            os.chdir(cwd)
        result = CliRunner().invoke(main, [str(a) for a in argv])
    finally:
        os.chdir(old)
    if result.exit_code not in (0, 3):
        raise RuntimeError(f"fixture {argv}: exit {result.exit_code}: {result.output[-2000:]} {result.exception!r}")
    return result.exit_code


def _sweep_table_session(folder: Path) -> None:
    """samples/rv2a's sweeps as one CSV (a sweep column), declared as a table."""
    from calibrate.io.reader import read_capture
    from calibrate.io.session import load_arm_session
    from calibrate.io.table_writer import table_text

    session = load_arm_session(REPO / "samples" / "rv2a")
    captures = {k + 1: read_capture(sweep.source) for k, sweep in enumerate(session.sweeps)}
    text, declaration = table_text(captures, kinds=[j.kind for j in session.model.joints], length_unit="mm")
    folder.mkdir(parents=True)
    (folder / "sweeps.csv").write_text(text)
    original = (REPO / "samples" / "rv2a" / "session.toml").read_text()
    head = original[:original.index("[[sweep]]")]
    markers = "\n".join(f'{label} = [{", ".join(json.dumps(c) for c in cols)}]'
                        for label, cols in declaration["markers"].items())
    body = [head.replace('tcp_marker = "TCP"', 'tcp_marker = "TCP"'),
            "[tables.log]", f'rate = {declaration["rate"]!r}', 'length_unit = "mm"', 'sweep_column = "sweep"',
            "[tables.log.markers]", markers, ""]
    for sweep in session.sweeps:
        joint = sweep.joint + 1
        end = re.search(rf"joint = {joint}\ncapture = \"joint{joint}.c3d\"\nend = ([-0-9.]+)", original).group(1)
        body += ["[[sweep]]", f"joint = {joint}", 'capture = "sweeps.csv"', 'table = "log"', f"end = {end}", ""]
    (folder / "session.toml").write_text("\n".join(body))


def _readme_block(first_line: str) -> str:
    sys.path.insert(0, str(REPO / "tests"))
    from support import readme_block

    return readme_block(first_line)


def prepare(work: Path, surfaces) -> None:
    """Make in ``work`` the good inputs and outputs the ``surfaces`` mutate (and only those)."""
    surfaces = set(surfaces)
    rv2a = work / "rv2a"
    shutil.copytree(REPO / "samples" / "rv2a", rv2a)
    _run(["arm", rv2a, "-o", work / "rv2a_out"])
    if "robot" in surfaces:
        robot = work / "rv2a_robot"
        shutil.copytree(rv2a, robot)
        shutil.copy(REPO / "robots" / "melfa_rv2a.toml", robot / "robot.toml")
        text = (robot / "session.toml").read_text().replace('robot = "melfa_rv2a"', 'robot = "robot.toml"')
        (robot / "session.toml").write_text(text)
    (work / "spec.toml").write_text('name = "fuzz"\ntcp_rms_mm = 5.0\ntcp_max_mm = 10.0\nverdict = false\n'
                                    "[deviation]\nlength_mm = 20.0\nangle_deg = 2.0\n")
    if surfaces & {"compensate", "program", "targets"}:
        rows = ["name," + ",".join(f"q{k}" for k in range(1, 7))]
        rng = random.Random(7)
        home = [-41.0, 64.0, 74.0, 14.0, -6.0, -3.0]       # the sample's, inside every limit (+0..20 deg too)
        for r in range(8):
            rows.append(f"p{r}," + ",".join(f"{h + rng.uniform(0, 20):.6f}" for h in home))
        (work / "program.csv").write_text("\n".join(rows) + "\n")
        _run(["compensate", work / "rv2a_out", "--program", work / "program.csv", "-o", work / "program_out.csv"])
        import numpy as np

        from calibrate.arm.compensate import read_compensation_model

        model = read_compensation_model(work / "rv2a_out")
        q = np.array([[float(v) for v in line.split(",")[1:]] for line in rows[1:]]) * model.reading_scale()
        points = (model.root2frame0 @ model.nominal.tool_pose(q))[:, :3, 3] * 1e3   # the nominal tool points, mm
        (work / "targets.csv").write_text("x,y,z\n" + "\n".join(",".join(f"{v:.6f}" for v in p) for p in points) + "\n")
        _run(["compensate", work / "rv2a_out", "--targets", work / "targets.csv", "--position-only", "-o",
              work / "targets_out.csv"])
    if "static" in surfaces:
        _static_session(work / "static")
        _run(["arm", work / "static", "-o", work / "static_out"])
    if "sweeps" in surfaces:
        _sweep_table_session(work / "sweeps")
        _run(["arm", work / "sweeps", "-o", work / "sweeps_out"])
    if "stops" in surfaces:
        stops = work / "stops"
        stops.mkdir()
        shutil.copy(SHARED / "sscanss_table" / "table.txt", stops / "table.txt")
        (stops / "session.toml").write_text(_readme_block("# session.toml of sscanss_table"))
        (stops / "sscanss_table.toml").write_text(_readme_block("# sscanss_table.toml"))
        _run(["arm", stops, "-o", work / "stops_out"])
    if "postures" in surfaces:
        postures = work / "postures"
        postures.mkdir()
        for path in sorted((SHARED / "tiago_qualisys").glob("*.csv")):
            shutil.copy(path, postures / path.name)
        (postures / "session.toml").write_text(_readme_block("# session.toml of tiago_qualisys"))
        _run(["arm", postures, "-o", work / "postures_out"])
    hand = work / "hand"
    shutil.copytree(REPO / "samples" / "hand", hand)
    if surfaces & {"hand_toml", "hand_json"}:
        _run(["hand", hand, "-o", work / "hand_out"])
        _run(["track", work / "hand_out", hand / "flexion.c3d", "-o", work / "track_out"])
    if surfaces & set(CORRECT_SURFACES):
        _run(["simulate", "trial", REPO / "samples" / "hand", "-o", work / "grasp", "--duration", 2, "--object", "cup",
              "--quiet"])
        _run(["correct", work / "grasp" / "tracked", work / "grasp" / "scene.toml", "-o", work / "correct_out", "--quiet"])
    shutil.copy(REPO / "robots" / "hand_default.toml", work / "hand_file.toml")
    if "hand_file" in surfaces:
        _run(["simulate", "hand", "--hand", work / "hand_file.toml", "-o", work / "hand_sim", "--quiet"])
    prepare_31e(work, surfaces)


def _poses_region(text: str):
    """Where a surface of static poses mutates: the sample's [validation] poses, or its [[poses]] table."""
    start = text.find("[validation]")
    return (start if start >= 0 else text.index("[[poses]]")), len(text)


def _static_session(folder: Path) -> None:
    """samples/rv2a with its validation poses as static poses of the calibration ([[poses]], inline readings)."""
    shutil.copytree(REPO / "samples" / "rv2a", folder)
    text = (folder / "session.toml").read_text()
    start = text.index("[validation]")
    readings = text[text.index("poses = [", start) + len("poses"):]
    (folder / "session.toml").write_text(text[:start] + '[[poses]]\ncapture = "validation.c3d"\nreadings' + readings
                                         + '[poses.markers]\nlink6 = ["TCP"]\n')


#: surface -> (file to mutate relative to the case folder, format, command, outputs that a refusal must leave alone,
#:             the folders copied into the case folder)
def _surface(name: str):
    if name in SURFACES_31E:
        return _surface_31e(name)
    arm = lambda s: ["arm", s, "-o", "out"]  # noqa: E731
    return {
        "session": ("rv2a/session.toml", "toml", arm("rv2a"), ["out"], {"rv2a": "rv2a", "out": "rv2a_out"}),
        "poses": ("rv2a/session.toml", "toml", arm("rv2a"), ["out"], {"rv2a": "rv2a", "out": "rv2a_out"}),
        "paths": ("rv2a/session.toml", "toml", arm("rv2a"), ["out"], {"rv2a": "rv2a", "out": "rv2a_out"}),
        "static": ("s/session.toml", "toml", arm("s"), ["out"], {"s": "static", "out": "static_out"}),
        "robot": ("rv2a/robot.toml", "toml", arm("rv2a"), ["out"], {"rv2a": "rv2a_robot", "out": "rv2a_out"}),
        "spec": ("spec.toml", "toml", ["arm", "rv2a", "--spec", "spec.toml", "-o", "out"], ["out"],
                 {"rv2a": "rv2a", "out": "rv2a_out", "spec.toml": "spec.toml"}),
        "sweeps": ("s/sweeps.csv", "csv", arm("s"), ["out"], {"s": "sweeps", "out": "sweeps_out"}),
        "stops": ("s/table.txt", "csv", arm("s"), ["out"], {"s": "stops", "out": "stops_out"}),
        "postures": ("s/qualisys_2021-11-30_static_postures.csv", "csv", arm("s"), ["out"],
                     {"s": "postures", "out": "postures_out"}),
        "hand_toml": ("s/hand.toml", "toml", ["hand", "s", "-o", "out"], ["out"], {"s": "hand", "out": "hand_out"}),
        "hand_file": ("hand.toml", "toml", ["simulate", "hand", "--hand", "hand.toml", "-o", "out", "--quiet"], ["out"],
                      {"hand.toml": "hand_file.toml", "out": "hand_sim"}),
        "hand_json": ("h/hand.json", "json", ["track", "h", "flexion.c3d", "-o", "out"], ["out", "h"],
                      {"h": "hand_out", "flexion.c3d": "hand/flexion.c3d", "out": "track_out"}),
        "report": ("o/calibration.json", "json", ["report", "o"], ["o"], {"o": "rv2a_out"}),
        "validate": ("o/calibration.json", "json", ["validate", "o", "--poses", "rv2a"], ["o"],
                     {"o": "rv2a_out", "rv2a": "rv2a"}),
        "compensate": ("o/calibration.json", "json", ["compensate", "o", "--program", "p.csv", "-o", "c.csv"],
                       ["o", "c.csv"], {"o": "rv2a_out", "p.csv": "program.csv", "c.csv": "program_out.csv"}),
        "program": ("p.csv", "csv", ["compensate", "o", "--program", "p.csv", "-o", "c.csv"], ["o", "c.csv"],
                    {"o": "rv2a_out", "p.csv": "program.csv", "c.csv": "program_out.csv"}),
        "targets": ("t.csv", "csv", ["compensate", "o", "--targets", "t.csv", "--position-only", "-o", "c.csv"],
                    ["o", "c.csv"], {"o": "rv2a_out", "t.csv": "targets.csv", "c.csv": "targets_out.csv"}),
        **{surface: (f"g/{file}", fmt, ["correct", "g/tracked", "g/scene.toml", "-o", "out", "--quiet"], ["out"],
                     {"g": "grasp", "out": "correct_out"}) for surface, (file, fmt) in CORRECT_SURFACES.items()},
    }[name]


#: calibrate correct's inputs: surface -> (the file in the simulated grasp's folder, its format)
CORRECT_SURFACES = {"scene": ("scene.toml", "toml"), "object_poses": ("object_poses.csv", "csv"),
                    "forces": ("forces.csv", "csv"), "tracked_angles": ("tracked/angles.csv", "csv"),
                    "track_json": ("tracked/track.json", "json")}
SURFACES = ("session", "poses", "static", "paths", "robot", "spec", "sweeps", "stops", "postures", "hand_toml", "hand_file",
            "hand_json", "report", "validate", "compensate", "program", "targets", *CORRECT_SURFACES)
NEEDS_SHARED = {"stops", "postures"}

PATHS = [('"../outside.c3d"', True), ('"/dev/zero"', True), ('"/etc/hostname"', True), ('"fifo.c3d"', True),
         ('"folder.c3d"', True), ('"loop.c3d"', True), ('""', True), ('"joint1.c3d\\u0000"', True),
         ('"' + "x" * 5000 + '.c3d"', True), ('"missing.c3d"', True), ('"link.c3d"', True), ('"joint1.C3D"', True),
         ('"./joint1.c3d"', False), ('"sub/../joint1.c3d"', False)]


def realise(case: Case, good: str, fmt: str) -> Case:
    """The case's mutation of the good text ``good`` (deterministic in seed, surface and index)."""
    if case.surface in SURFACES_31E:
        return realise_31e(case, good)
    rng = random.Random(f"{SEED}/{case.surface}/{case.index}")
    plausibility = random.Random(f"{SEED}/{case.surface}/{case.index}/plausibility")   # the other cases unchanged
    if case.surface in PLAUSIBILITY and plausibility.random() < PLAUSIBILITY_SHARE:
        mutation, edit = plausibility.choice(PLAUSIBILITY[case.surface])
        return Case(case.surface, case.index, mutation, True, edit(good).encode())
    if case.surface == "paths":
        value, wrong = PATHS[case.index % len(PATHS)] if case.index < len(PATHS) else rng.choice(PATHS)
        key = rng.choice(["capture"] * 3 + ["robot"])
        if key == "robot":
            new = re.sub(r'robot = "[^"]*"', lambda m: f"robot = {value.replace('.c3d', '.toml')}", good, count=1)
            return Case(case.surface, case.index, f"robot = {value[:24]}", wrong, new.encode())
        captures = [m for m in re.finditer(r'capture = "[^"]*"', good)]
        m = rng.choice(captures)
        new = good[:m.start()] + f"capture = {value}" + good[m.end():]
        return Case(case.surface, case.index, f"capture = {value[:24]}", wrong, new.encode())
    region = _poses_region(good) if case.surface in ("poses", "static") else None
    if case.surface in ("poses", "static") and rng.random() < 0.4:
        lines = good.splitlines(True)
        rows = [k for k, line in enumerate(lines) if line.startswith("  [")]
        k = rng.choice(rows)
        choice = rng.choice(["delete", "duplicate", "swap"])
        if choice == "delete":
            del lines[k]
        elif choice == "duplicate":
            lines.insert(k, lines[k])
        else:
            j = rng.choice(rows)
            lines[k], lines[j] = lines[j], lines[k]
            if j == k:
                choice = "swap itself"
        wrong = choice in ("delete", "duplicate")
        return Case(case.surface, case.index, f"pose row {choice}", wrong, "".join(lines).encode())
    mutation, wrong, data = mutant(good, fmt, rng, region=region, columns=TABLE_COLUMNS.get(case.surface, ((), ())))
    if case.surface == "spec" and mutation.startswith("value") and mutation.split()[1] in ("1e300", "-1e308", "9" * 8):
        wrong = mutation.split()[1] != "1e300"   # a huge tolerance is a loose one; a negative one is wrong
    if case.surface == "spec" and mutation == 'string ""':
        wrong = False                            # a spec's only text is its name: an empty one names nothing
    if fmt == "json" and mutation.startswith("value") and mutation.split()[1] in ("1e300", "-1e308"):
        wrong = False                            # a read-back document may hold numbers it never uses
    return Case(case.surface, case.index, mutation, wrong, data)


def plausibility_cases(surface: str, good: str) -> list[Case]:
    """Every :data:`PLAUSIBILITY` mutation of ``surface``, each a plainly wrong case (``--plausibility``)."""
    return [Case(surface, 900 + k, name, True, edit(good).encode())
            for k, (name, edit) in enumerate(PLAUSIBILITY.get(surface, []))]


def chosen(surface: str, good: str, fmt: str, count: int) -> list[Case]:
    """``count`` cases of ``surface`` for a fast run: the first whose mutation is each of a special file (FIFO,
    folder), deep nesting or junk, a non-finite or huge number, a BOM or CRLF line ends (to be accepted), then
    the next ones in order."""
    if surface in SURFACES_31E:                  # the whole curated list, each case once (whatever ``count``)
        return [realise_31e(Case(surface, index, "", False, None), good) for index in range(len(REVIEW31E[surface]))]
    wanted = [("fifo", "folder", "deep", "junk", "empty"), ("value nan", "value inf", "value NaN", "value Infinit",
                                                             "value 99999999", "value 1e300", "cell", "capture", "robot",
                                                             "pose row"), ("bom", "crlf")]
    cases = [realise(Case(surface, index, "", False, None), good, fmt) for index in range(60)]
    picked = []
    for prefixes in wanted:
        hit = next((c for c in cases if c.mutation.startswith(prefixes) and c not in picked), None)
        if hit is not None:
            picked.append(hit)
    picked += [c for c in cases if c not in picked]
    return sorted(picked[:count], key=lambda c: c.index)


# ---------------------------------------------------------------------------------------------------------------
# the fifth review's mutations (issue 31, review31's causes 1, 3, 8, 9, 10 and 12), surfaces of their own: each
# case is one of a curated list, cycled through by index (every case of the list is plainly wrong unless marked)

_PAN = 'lower="-6.28318530718" upper="6.28318530718"'
#: a compliance entry as calibrate arm writes it (the simulator's FANUC, c2 and c3), put into rv2a's calibration.json
GOOD_COMPLIANCE = {"model": "joint deflection = c * gravity torque of the nominal model's masses (rad/(N m))",
                   "masses": "robot.toml", "gravity_m_s2": [0.0, 0.0, -9.80665],
                   "payload": {"mass_kg": 20.0, "centre_m": [0.0, 0.0, -0.1]}, "candidates": [2, 3],
                   "rms_rigid_m": 8.7e-4, "rms_m": 8.5e-4,
                   "joints": [{"joint": 2, "c_rad_per_Nm": 1.4e-6, "std": 6e-8, "max_deflection_rad": 7.7e-3,
                               "rms_without_m": 8.6e-4}], "backlash": [], "dropped": []}


def _compliance(edit):
    def apply(document):
        entry = document["compliance"]
        replaced = edit(entry)
        if replaced is not None:
            document["compliance"] = replaced
    return lambda t: _json_edit(t, apply)


REVIEW31E = {
    "urdf": [   # ur5_robot.urdf beside samples/ur5 (calibrate arm); causes 1 and 8, and the origin of 1e308
        ("nested 2000 deep", True, lambda t: t.replace("</robot>", "<x>" * 2000 + "</x>" * 2000 + "</robot>")),
        ("nested 100000 deep", True, lambda t: t.replace("</robot>", "<x>" * 100000 + "</x>" * 100000 + "</robot>")),
        ("first limit inverted", True, lambda t: t.replace(_PAN, 'lower="6.28318530718" upper="-6.28318530718"', 1)),
        ("two limits inverted", True, lambda t: re.sub(r'lower="(-?[\d.]+)" upper="(-?[\d.]+)"', r'lower="\2" upper="\1"',
                                                       t, count=2)),
        ("limit nan", True, lambda t: t.replace(_PAN, 'lower="nan" upper="6.28318530718"', 1)),
        ("limit inf", True, lambda t: t.replace(_PAN, 'lower="-1" upper="inf"', 1)),
        ("origin xyz 1e308", True, lambda t: t.replace('xyz="0.0 0.0 0.089159"', 'xyz="0.0 0.0 1e308"')),
        ("origin rpy nan", True, lambda t: re.sub(r'rpy="[^"]*"', 'rpy="0 nan 0"', t, count=3)),
        ("limits +-0.1 rad, home 20 deg", False, lambda t: t.replace(_PAN, 'lower="-0.1" upper="0.1"', 1)),
        ("limit 1e308 (unbounded)", False, lambda t: re.sub(r'upper="(-?[\d.]+)"', 'upper="1e308"', t, count=1)),
        ("fifo", True, None),
    ],
    "compliance": [   # calibration.json's compliance entry (calibrate report); cause 3
        ("c a string", True, _compliance(lambda e: e["joints"][0].update(c_rad_per_Nm="x"))),
        ("c negative", True, _compliance(lambda e: e["joints"][0].update(c_rad_per_Nm=-1e-6))),
        ("c 1e300", True, _compliance(lambda e: e["joints"][0].update(c_rad_per_Nm=1e300))),
        ("joint 9", True, _compliance(lambda e: e["joints"][0].update(joint=9))),
        ("joint 0", True, _compliance(lambda e: e["joints"][0].update(joint=0))),
        ("joints missing", True, _compliance(lambda e: e.pop("joints") and None)),
        ("payload mass NaN", True, _compliance(lambda e: e["payload"].update(mass_kg=float("nan")))),
        ("gravity 2 values", True, _compliance(lambda e: e.update(gravity_m_s2=[0, -9.8]))),
        ("compliance a list", True, _compliance(lambda e: [1e-6])),
        ("compliance values only", True, _compliance(lambda e: {"values": [1e-6]})),
        ("compliance null (none identified)", False, lambda t: _json_edit(t, lambda d: d.update(compliance=None))),
    ],
    "hand_report": [   # hand.json (calibrate report); cause 9 (track reads it through the same reader)
        ("schema unknown", True, lambda t: _json_edit(t, lambda d: d.update(schema="urn:x"))),
        ("schema of calibration.json", True, lambda t: _json_edit(t, lambda d: d.update(
            schema="urn:calibrate:schema:calibration:1"))),
        ("schema a number", True, lambda t: _json_edit(t, lambda d: d.update(schema=7))),
        ("no schema (older file)", False, lambda t: _json_edit(t, lambda d: d.pop("schema"))),
    ],
    "cell": [   # cell.toml (calibrate plan); cause 10
        ("foo appended (in [working])", True, lambda t: t + "foo = 1\n"),
        ("unknown key in [[link]]", True, lambda t: t.replace("[[link]]", "[[link]]\nradius = 150", 1)),
        ("unknown top-level key", True, lambda t: "noise = 0.5\n" + t),
        ("working count 20", False, lambda t: t.replace("count = 50", "count = 20", 1)),
    ],
    "meta": [   # session.toml's [meta] (calibrate arm); cause 12
        ("serial 10 MB", True, lambda t: t + '\n[meta]\nserial = "' + "A" * 10_000_000 + '"\n'),
        ("operator 1025 bytes", True, lambda t: t + '\n[meta]\noperator = "' + "A" * 1025 + '"\n'),
        ("customer 1026 bytes of UTF-8", True, lambda t: t + '\n[meta]\ncustomer = "' + "\u00e9" * 513 + '"\n'),
        ("serial 1024 bytes", False, lambda t: t + '\n[meta]\nserial = "' + "S" * 1024 + '"\n'),
    ],
}
SURFACES_31E = tuple(REVIEW31E)
SURFACES = SURFACES + SURFACES_31E


def _surface_31e(name: str):
    """As :func:`_surface`, for the surfaces of :data:`REVIEW31E`."""
    return {
        "urdf": ("s/ur5.urdf", "xml", ["arm", "s", "-o", "out"], ["out"], {"s": "ur5_urdf", "out": "ur5_urdf_out"}),
        "compliance": ("o/calibration.json", "json", ["report", "o"], ["o"], {"o": "rv2a_compliance_out"}),
        "hand_report": ("h/hand.json", "json", ["report", "h"], ["h"], {"h": "hand_out"}),
        "cell": ("cell.toml", "toml", ["plan", "melfa_rv2a", "--cell", "cell.toml", "-o", "p"], ["p"],
                 {"cell.toml": "cell.toml", "p": "plan_out"}),
        "meta": ("rv2a/session.toml", "toml", ["arm", "rv2a", "-o", "out"], ["out"], {"rv2a": "rv2a", "out": "rv2a_out"}),
    }[name]


def realise_31e(case: Case, good: str) -> Case:
    """The case of :data:`REVIEW31E` at ``case.index`` (the list cycled through)."""
    mutations = REVIEW31E[case.surface]
    mutation, wrong, edit = mutations[case.index % len(mutations)]
    return Case(case.surface, case.index, mutation, wrong, None if edit is None else edit(good).encode())


def prepare_31e(work: Path, surfaces) -> None:
    """The good inputs and outputs of the :data:`REVIEW31E` surfaces among ``surfaces``."""
    surfaces = set(surfaces)
    if "urdf" in surfaces:
        from calibrate.kinematics.chain import example_robot_data_dir

        session = work / "ur5_urdf"
        shutil.copytree(REPO / "samples" / "ur5", session)
        shutil.copy(example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf", session / "ur5.urdf")
        text = (session / "session.toml").read_text()
        (session / "session.toml").write_text(text.replace('robot = "ur5"', 'robot = "ur5.urdf"\nroot = "base_link"\n'
                                                                             'tip = "tool0"', 1))
        _run(["arm", session, "-o", work / "ur5_urdf_out"])
    if "compliance" in surfaces:
        out = work / "rv2a_compliance_out"
        shutil.copytree(work / "rv2a_out", out)
        document = json.loads((out / "calibration.json").read_text())
        document["compliance"] = GOOD_COMPLIANCE
        (out / "calibration.json").write_text(json.dumps(document, indent=1))
        _run(["report", out])
    if "hand_report" in surfaces and not (work / "hand_out").exists():
        _run(["hand", work / "hand", "-o", work / "hand_out"])
    if "cell" in surfaces:
        shutil.copy(REPO / "samples" / "cell.toml", work / "cell.toml")
        _run(["plan", "melfa_rv2a", "--cell", work / "cell.toml", "-o", work / "plan_out"])


# ---------------------------------------------------------------------------------------------------------------
# running one case

def _digest(path: Path) -> dict:
    if not path.exists():
        return {}
    if path.is_file():
        return {"": hashlib.sha256(path.read_bytes()).hexdigest()}
    return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.rglob("*")) if p.is_file()}


def _nan_files(folder: Path, since: float, skip: Path) -> list:
    hits = []
    for p in ([folder] if folder.is_file() else folder.rglob("*")):
        if p.is_file() and p != skip and p.stat().st_mtime >= since:
            if WRITTEN_NAN.search(p.read_bytes()):
                hits.append(str(p.name))
    return hits


def _child(argv, cwd, fd) -> None:
    try:
        os.chdir(cwd)
        from click.testing import CliRunner

        from cli import main

        result = CliRunner().invoke(main, argv)
        tb = None
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            tb = "".join(traceback.format_exception(*result.exc_info))[-3000:]
        payload = {"code": result.exit_code, "output": result.output[-3000:], "traceback": tb}
    except BaseException:  # noqa: BLE001 - the report of a child that must not die silently
        payload = {"code": -1, "output": "", "traceback": traceback.format_exc()[-3000:]}
    data = json.dumps(payload).encode()
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
    os._exit(0)


def run_command(argv, cwd: Path, timeout: float = TIMEOUT) -> dict:
    """The command ``argv`` run in a forked process in ``cwd``: {code, output, traceback} or {hang: True}."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        _child([str(a) for a in argv], cwd, write)
    os.close(write)
    chunks, deadline = [], time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(read)
            return {"hang": True}
        ready, _, _ = select.select([read], [], [], left)
        if ready:
            chunk = os.read(read, 1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    os.close(read)
    os.waitpid(pid, 0)
    try:
        return json.loads(b"".join(chunks))
    except ValueError:
        return {"code": -1, "output": "", "traceback": "the child died without a report"}


def run_case(case: Case, work: Path, fixtures: Path) -> Outcome:
    path, fmt, argv, outputs, copies = _surface(case.surface)
    folder = work / f"{case.surface}{case.index:03d}"
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for target, source in copies.items():
        source = fixtures / source
        (shutil.copytree if source.is_dir() else shutil.copy)(source, folder / target)
    target = folder / path
    if case.surface == "paths":
        session = target.parent
        os.mkfifo(session / "fifo.c3d")
        os.mkfifo(session / "fifo.toml")
        (session / "folder.c3d").mkdir()
        (session / "folder.toml").mkdir()
        os.symlink("loop.c3d", session / "loop.c3d")
        os.symlink("loop.toml", session / "loop.toml")
        os.symlink("/dev/zero", session / "link.c3d")
        os.symlink("/dev/zero", session / "link.toml")
        (folder / "outside.c3d").write_bytes((session / "joint1.c3d").read_bytes())
        (session / "sub").mkdir()
    if case.text is None:
        target.unlink()
        if case.mutation == "fifo":
            os.mkfifo(target)
        else:
            target.mkdir()
    else:
        target.write_bytes(case.text)
    before = {o: _digest(folder / o) for o in outputs}
    started = time.time() - 1.0
    result = run_command(argv, folder)
    if result.get("hang"):
        return Outcome(case, "hang", None, "", False, [])
    code, output = result["code"], result["output"]
    message = output.strip().splitlines()[-1] if output.strip() else ""
    if result["traceback"]:
        kind, message = "traceback", result["traceback"].strip().splitlines()[-1]
    elif code in (1, 2):
        errors = [line for line in output.splitlines() if line.startswith("Error:") or line.startswith("error:")]
        kind, message = "refused", (errors[-1] if errors else message)
        if "Traceback" in output:
            kind = "traceback"
        elif "a defect of calibrate" in output:       # an InternalError: the input reached a stage it should not
            kind = "internal"
    else:
        kind = "accepted"
    changed = kind == "refused" and any(_digest(folder / o) != before[o] for o in outputs)
    nan = []
    for o in outputs:
        nan += _nan_files(folder / o, started, skip=target)
    if case.surface == "validate" and kind == "accepted" and WRITTEN_NAN.search(output.encode()):
        nan.append("stdout")
    return Outcome(case, kind, code, message, changed, nan)


def good_text(surface: str, fixtures: Path) -> tuple[str, str]:
    """The good text of the document ``surface`` mutates, and its format."""
    path, fmt, _, _, copies = _surface(surface)
    first, _, rest = path.partition("/")
    return (fixtures / copies[first] / rest if rest else fixtures / copies[first]).read_text(), fmt


def campaign(surfaces, per_surface: int, work: Path, *, show=False, fixtures: Path | None = None,
             fast=False, plausibility=False) -> list[Outcome]:
    """Every case of ``surfaces`` run (``fast``: the :func:`chosen` ones; ``plausibility``: and every
    :data:`PLAUSIBILITY` mutation of each); the fixtures are made in ``work`` unless given."""
    if fixtures is None:
        fixtures = work / "fixtures"
        fixtures.mkdir(parents=True)
        prepare(fixtures, set(surfaces))
    outcomes = []
    for surface in surfaces:
        good, fmt = good_text(surface, fixtures)
        picked = chosen(surface, good, fmt, per_surface) if fast else \
            [realise(Case(surface, index, "", False, None), good, fmt) for index in range(per_surface)]
        if plausibility:
            picked += plausibility_cases(surface, good)
        for case in picked:
            outcome = run_case(case, work / "cases", fixtures)
            shutil.rmtree(work / "cases" / f"{surface}{case.index:03d}", ignore_errors=True)
            outcomes.append(outcome)
            if show:
                flag = f" [{', '.join(defects(outcome))}]" if defects(outcome) else ""
                print(f"{surface:11s} {case.index:3d} {case.mutation[:24]:24s} {outcome.kind:9s} {outcome.code!s:4s}"
                      f"{flag} {outcome.message[:150]}", flush=True)
    return outcomes


def defects(outcome: Outcome) -> list[str]:
    """What is wrong with an outcome (empty: fine)."""
    found = []
    if outcome.kind in ("traceback", "hang"):
        found.append(outcome.kind)
    if outcome.kind == "internal":
        found.append("internal error")
    if outcome.kind == "accepted" and outcome.case.wrong:
        found.append("wrong accepted")
    if outcome.kind == "refused" and outcome.case.mutation in ("bom", "crlf"):
        found.append("good refused")
    if outcome.folder_changed:
        found.append("folder changed")
    if outcome.nan_written:
        found.append("NaN written")
    return found


def table(outcomes) -> str:
    rows = [("surface", "cases", "refused", "accepted", "wrong-acc", "tracebacks", "internal", "hangs", "folder-chg",
             "NaN-written", "good-refused")]
    for surface in dict.fromkeys(o.case.surface for o in outcomes):
        mine = [o for o in outcomes if o.case.surface == surface]
        rows.append((surface, len(mine), sum(o.kind == "refused" for o in mine), sum(o.kind == "accepted" for o in mine),
                     sum("wrong accepted" in defects(o) for o in mine), sum(o.kind == "traceback" for o in mine),
                     sum(o.kind == "internal" for o in mine),
                     sum(o.kind == "hang" for o in mine), sum(o.folder_changed for o in mine),
                     sum(bool(o.nan_written) for o in mine), sum("good refused" in defects(o) for o in mine)))
    totals = ("total",) + tuple(sum(r[k] for r in rows[1:]) for k in range(1, len(rows[0])))
    rows.append(totals)
    widths = [max(len(str(r[k])) for r in rows) for k in range(len(rows[0]))]
    return "\n".join("  ".join(str(v).rjust(w) if k else str(v).ljust(w) for k, (v, w) in enumerate(zip(r, widths)))
                     for r in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--per-surface", type=int, default=30)
    parser.add_argument("--surface", action="append", choices=SURFACES)
    parser.add_argument("--show", action="store_true", help="print every case's outcome")
    parser.add_argument("--plausibility", action="store_true",
                        help="also every PLAUSIBILITY mutation of each surface (not only its drawn share)")
    args = parser.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    surfaces = [s for s in (args.surface or SURFACES) if SHARED.is_dir() or s not in NEEDS_SHARED]
    sys.path.insert(0, str(REPO))
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="fuzz_documents_") as work:
        outcomes = campaign(surfaces, args.per_surface, Path(work), show=args.show, plausibility=args.plausibility)
    print(table(outcomes))
    bad = [o for o in outcomes if defects(o)]
    for o in bad:
        print(f"defect: {o.case.surface} {o.case.index} {o.case.mutation[:30]}: {', '.join(defects(o))}: {o.message[:200]}")
    print(f"{len(outcomes)} cases in {time.monotonic() - started:.0f} s (seed {SEED}; load {os.getloadavg()[0]:.1f})")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
