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
def out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rv2a") / "out"
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples" / "rv2a"), "-o", str(folder), "--quiet"])
    assert result.exit_code == 0, result.output
    return folder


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
