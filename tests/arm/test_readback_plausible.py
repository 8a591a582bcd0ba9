"""Values that parse but cannot be right, refused where they are read (issue 31): tool targets 100 m out or
angles beyond a turn, and a NaN or an infinity anywhere in a read-back document (the writers never write one),
each through its command, naming the file, row or key, with the good output left as it was."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli import main

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def out(rv2a_out):
    return rv2a_out


def _compensate(out, tmp_path, text, *options):
    (tmp_path / "targets.csv").write_text(text)
    corrected = tmp_path / "corrected.csv"
    corrected.write_text("a good table from before\n")
    result = CliRunner().invoke(main, ["compensate", str(out), "--targets", str(tmp_path / "targets.csv"),
                                       "-o", str(corrected), *options])
    return result, corrected.read_text()


@pytest.mark.parametrize("text, options, message", [
    ("x,y,z\n300,100,400\n1e6,0,0\n", ["--position-only"],
     r"targets.csv: row 2 \(line 3\), column x: 1e\+06 is beyond 100000 mm from the nominal base origin"),
    ("x,y,z\n300,-2e8,400\n", ["--position-only"], r"row 1 \(line 2\), column y: -2e\+08 is beyond 100000 mm"),
    ("x,y,z,rx,ry,rz\n300,100,400,0,0,1e4\n", [], r"row 1 \(line 2\), column rz: 10000 is beyond 360 deg"),
])
def test_targets_beyond_any_robot_are_refused_before_the_inverse_kinematics(out, tmp_path, text, options, message):
    result, left = _compensate(out, tmp_path, text, *options)
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit), result.output
    assert re.search(message, result.output), result.output
    assert left == "a good table from before\n"
    # the same table with the corrupt row dropped is compensated: the bound is not what refuses a real target
    good = "\n".join(line for line in text.splitlines() if "e" not in line or line.startswith("x")) + "\n"
    if good.count("\n") > 1:
        result, _ = _compensate(out, tmp_path, good, *options)
        assert result.exit_code == 0, result.output


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity"])
def test_a_non_finite_number_anywhere_in_calibration_json_is_refused_naming_its_key(out, tmp_path, value):
    """Even in a key no reader uses (the plots): the writer never writes one, so the file was altered."""
    folder = tmp_path / "o"
    shutil.copytree(out, folder)
    document = json.loads((folder / "calibration.json").read_text())
    document["plots"][0]["markers"][next(iter(document["plots"][0]["markers"]))]["xy"][3][1] = float(value.lower().replace("infinity", "inf"))
    (folder / "calibration.json").write_text(json.dumps(document))
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    result = CliRunner().invoke(main, ["report", str(folder)])
    assert result.exit_code == 1, result.output
    assert "calibration.json: plots[0].markers." in result.output and "xy[3][1]" in result.output
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


@pytest.fixture(scope="module")
def hand_out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hand") / "out"
    result = CliRunner().invoke(main, ["hand", str(REPO / "samples" / "hand"), "-o", str(folder), "--quiet"])
    assert result.exit_code == 0, result.output
    return folder


def test_a_nan_in_hand_json_is_refused_by_track_naming_its_key(hand_out, tmp_path):
    """A NaN among the calibration's per-frame angles was tracked with exit 0 (the fuzz campaign, hand_json 13)."""
    folder = tmp_path / "h"
    shutil.copytree(hand_out, folder)
    document = json.loads((folder / "hand.json").read_text())
    finger = document["fingers"][0]
    key = "angles"                                     # the per-frame joint angles of the calibration's capture
    document[finger][key]["values"][5][1] = float("nan")
    (folder / "hand.json").write_text(json.dumps(document))
    result = CliRunner().invoke(main, ["track", str(folder), str(REPO / "samples" / "hand" / "flexion.c3d"),
                                       "-o", str(tmp_path / "t")])
    assert result.exit_code == 1, result.output
    assert f"hand.json: {finger}.{key}.values[5][1]: expected a finite number, found nan" in result.output
    assert not (tmp_path / "t").exists()


def _edit_home(d):
    d["home"][0] = 1e6


def _edit_base(d):
    d["base"][0][0] *= 2


def _edit_tool(d):
    d["tool"][0][0] = 5.0


def _edit_link(d):
    next(iter(d["markers"].values()))["link"] = 99


def _edit_local(d):
    next(iter(d["markers"].values()))["local_m"] = [1e6, 0, 0]


def _edit_verdict(d):
    d["verdict"]["status"] = "great"


def _edit_robot(d):
    d["robot"]["joints"] = 7


def _edit_names(d):
    d["joints"][1]["name"] = d["joints"][0]["name"]


def _edit_limits(d):
    d["joints"][0]["limits"] = [-1e300, 1e300]


def _edit_coupling(d):
    n = len(d["joints"])
    d["coupling"] = {"matrix": [[1.0 if c == r else 0.0 for c in range(n)] for r in range(n)], "offset": [0.0] * n}
    d["coupling"]["matrix"][2] = [0.0, 1.0] + [0.0] * (n - 2)


def _edit_residual(d):
    d["residuals"][0]["model_rms_m"] = -1e-3


def _edit_direction(d):
    d["axes"][0]["direction"] = [100, 0, 0]


def _edit_declared_offset(d):
    n = len(d["joints"])
    identity = [[1.0 if c == r else 0.0 for c in range(n)] for r in range(n)]
    d["coupling"] = {"matrix": identity, "offset": [0.0] * n, "declared": {"matrix": identity, "offset": [1e300] + [0.0] * (n - 1)}}


def _edit_offset(d):
    _edit_declared_offset(d)
    d["coupling"]["offset"] = [0.0, 1e300] + [0.0] * (len(d["joints"]) - 2)


def _edit_declared_short(d):
    _edit_declared_offset(d)
    d["coupling"]["declared"]["matrix"] = [[1.0, 0.0], [0.0, 1.0]]


@pytest.mark.parametrize("edit, message", [
    (_edit_home, r"home holds 1e\+06; expected readings within"),
    (_edit_base, "base is not a rigid transform"),
    (_edit_tool, "tool is not a rigid transform"),
    (_edit_link, r"markers\.\w+\.link is 99; expected link0\.\.link6"),
    (_edit_local, r"markers\.\w+\.local_m is \[1000000\.0, 0, 0\]"),
    (_edit_verdict, "verdict.status is 'great'; expected one of ok, suspect, failed"),
    (_edit_robot, "robot.joints is 7; the document holds 6 joints"),
    (_edit_names, "twice; expected one name per joint"),
    (_edit_limits, r"joints\[0\]\.limits holds 1e\+300"),
    (_edit_coupling, r"coupling\.matrix is singular"),
    (_edit_residual, r"residuals\[0\]\.model_rms_m is -0\.001"),
    (_edit_direction, r"axes\[0\]\.direction is \[100, 0, 0\]; expected a unit vector"),        # the second review
    (_edit_declared_offset, r"coupling\.declared\.offset holds 1e\+300; expected joint values within \+-1000"),
    (_edit_offset, r"coupling\.offset holds 1e\+300; expected joint values within \+-1000"),
    (_edit_declared_short, r"coupling\.declared\.matrix is \[\[1\.0, 0\.0\], \[0\.0, 1\.0\]\]; expected 6 rows of 6"),
])
@pytest.mark.parametrize("command", [["report", "{o}"], ["validate", "{o}", "--poses", str(REPO / "samples" / "rv2a")],
                                     ["compensate", "{o}", "--targets", "{t}", "--position-only", "-o", "{o}/../c.csv"]])
def test_a_calibration_json_of_the_right_types_but_no_calibration_is_refused_alike(out, tmp_path, edit, message,
                                                                                    command):
    """Hand edits that parse and have the right types but that no calibration writes (the independent review of
    issue 31): every reading command refuses them with the same line, exit 1, before any use (validate raised an
    IndexError on the marker link; report and compensate accepted the rest)."""
    folder = tmp_path / "o"
    shutil.copytree(out, folder)
    document = json.loads((folder / "calibration.json").read_text())
    edit(document)
    (folder / "calibration.json").write_text(json.dumps(document))
    (tmp_path / "t.csv").write_text("x,y,z\n300,100,400\n")
    result = CliRunner().invoke(main, [part.format(o=folder, t=tmp_path / "t.csv") for part in command])
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit), result.output
    assert re.search(message, result.output), result.output
