"""The writers of the output folders against hostile names, damaged documents and non-finite numbers
(issue 17, items 4, 5 and 6; issue 11, point 2).

The calibrations come from small simulated sessions with the fast methods (the writers are under
test, not the fits); documents for ``calibrate report`` are made from them and then damaged.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import re

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import REPO
from support import hand_simulated, simulated

import cli
from calibrate.arm import outputs as arm_outputs
from calibrate.arm.outputs import calibration_dict, run_arm, write_arm_outputs
from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.arm.tables import dh_markdown_text
from calibrate.arm.urdf import urdf_text
from calibrate.errors import InternalError, ModelError
from calibrate.hand.outputs import hand_dict, hand_markdown_text, write_hand_outputs
from calibrate.hand.pipeline import HandOptions, calibrate_hand
from calibrate.io.files import output_lock

FAST = ArmOptions(method="thesis")
HOSTILE = "<script>alert(1)</script>|*x*"


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arm")
    _, session = simulated(folder / "session", frames=40, markers_per_link=1)
    return session, calibrate_arm(session, FAST)


@pytest.fixture(scope="module")
def hand():
    _, session, keywords = hand_simulated(seed=0, frames=200, sensors=False)
    return calibrate_hand(session, HandOptions(method="thesis"), **keywords)


def _old_out(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("old report")
    return out


def _one_error_line(result):
    assert result.exit_code == 1, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output, result.stderr
    return lines[0]


# --- no non-finite number reaches a file ------------------------------------------------------

def test_write_arm_outputs_refuses_a_nan_before_anything_is_written(tmp_path, arm):
    _, cal = arm
    out = _old_out(tmp_path)
    broken = dataclasses.replace(cal, forward_rms=(cal.forward_rms[0], math.nan) + tuple(cal.forward_rms[2:]))
    with pytest.raises(InternalError, match=r"^calibration.json: forward_check\[1\]\.rms_m is nan"):
        write_arm_outputs(broken, out)
    rows = list(cal.rows)
    rows[2] = dataclasses.replace(rows[2], a=math.inf)
    with pytest.raises(InternalError, match=r"^calibration.json: joints\[2\]\.a is inf"):
        write_arm_outputs(dataclasses.replace(cal, rows=tuple(rows)), out)
    std = [{"a": 1e-4, "alpha": None, "d": 2e-4, "theta": None, "beta": None} for _ in cal.rows]
    std[4]["d"] = math.nan
    with pytest.raises(InternalError, match=r"^calibration.json: joints\[4\]\.std\.d is nan"):
        write_arm_outputs(dataclasses.replace(cal, std=std), out)
    assert [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "report.html").read_text() == "old report"


def test_write_hand_outputs_refuses_a_nan_where_null_is_not_the_contract(tmp_path, hand):
    out = _old_out(tmp_path)
    finger = hand.fingers[1]
    lengths = np.array(finger.finger.lengths, dtype=float)
    lengths[0] = math.nan
    broken = dataclasses.replace(finger, finger=dataclasses.replace(finger.finger, lengths=lengths))
    fingers = list(hand.fingers)
    fingers[1] = broken
    with pytest.raises(InternalError, match=rf"^hand.json: {finger.spec.name}\.dh\.values\[0\] is nan"):
        write_hand_outputs(dataclasses.replace(hand, fingers=tuple(fingers)), out)
    assert (out / "report.html").read_text() == "old report"
    # a frame's angles are null where the markers do not determine them: the contract, not an error
    angles = np.array(finger.angles, dtype=float)
    angles[3] = math.nan
    fingers[1] = dataclasses.replace(finger, angles=angles)
    document = hand_dict(dataclasses.replace(hand, fingers=tuple(fingers)))
    assert document[finger.spec.name]["angles"]["values"][3] == [None] * 4


# --- names a file cannot hold, checked before the work ----------------------------------------

def test_run_arm_refuses_a_joint_name_xml_cannot_hold_before_computing(tmp_path, arm, monkeypatch):
    session, _ = arm
    joints = list(session.model.joints)
    joints[2] = dataclasses.replace(joints[2], name="elbow\x07")
    nominal = dataclasses.replace(session.model, joints=tuple(joints))
    monkeypatch.setattr(arm_outputs, "calibrate_arm", lambda *a, **k: pytest.fail("computed before checking"))
    with pytest.raises(ModelError, match=r"joint 3 is named 'elbow\\x07': character 6 is U\+0007"):
        run_arm(session, FAST, tmp_path / "out", nominal=nominal)
    assert not (tmp_path / "out").exists()
    with pytest.raises(ModelError, match="a URDF cannot be written"):  # the writer itself never hands it to lxml
        urdf_text(nominal, np.eye(4), name="robot")


def test_calibrate_arm_cli_refuses_a_control_character_in_a_nominal_file(tmp_path, arm):
    session, _ = arm
    text = tmp_path / "nominal.toml"
    source = (REPO / "robots" / "melfa_rv2a.toml").read_text()
    text.write_text(source.replace('name = "j3"', 'name = "j3\\u001b[2J"'))
    result = CliRunner().invoke(cli.main, ["arm", str(session.path.parent), "-o", str(tmp_path / "out"),
                                           "--nominal", str(text), "--method", "thesis"])
    line = _one_error_line(result)
    assert r"j3\x1b[2J" in line and "\x1b" not in line  # named, and shown visibly, whichever check refuses it
    assert not (tmp_path / "out").exists()


def test_report_draws_labels_as_plain_text_and_escapes_every_text(tmp_path, arm):
    _, cal = arm
    document = json.loads(json.dumps(calibration_dict(cal)))
    document["plots"] = document["plots"][:1]
    plot = document["plots"][0]
    entries = list(plot["markers"].values())
    plot["markers"] = {r"$\undefinedmacro$": entries[0], "_hidden": entries[0], HOSTILE: entries[0]}
    document["joints"][0]["name"] = HOSTILE
    document["warnings"] = ["<img src=x onerror=alert(1)>"]
    document["robot"]["nominal"] = "</title><script>alert(2)</script>"
    out = tmp_path / "out"
    out.mkdir()
    (out / "calibration.json").write_text(json.dumps(document))
    result = CliRunner().invoke(cli.main, ["report", str(out)])
    assert result.exit_code == 0, result.output
    page = (out / "report.html").read_text()
    assert "<script>alert" not in page and "<img src=x" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page and "&lt;img src=x onerror=alert(1)&gt;" in page
    assert page.count("data:image/svg+xml;base64,") == 1


def test_dh_md_shows_names_as_written_never_as_markup(arm, hand):
    _, cal = arm
    rows = [dataclasses.replace(row, name=HOSTILE if k == 0 else row.name) for k, row in enumerate(cal.rows)]
    text = dh_markdown_text(rows, list(cal.nominal_rows), cal.std, title="robot <b>x</b>", notes=["a\nb <i>c</i>"])
    assert "<script>" not in text and "<b>" not in text and "<i>" not in text
    row = next(line for line in text.splitlines() if "alert" in line)
    assert row.count(" | ") == text.splitlines()[4].count(" | ")  # the name did not add a column
    assert r"&lt;script&gt;alert(1)&lt;/script&gt;\|\*x\*" in row
    assert r"- a\\nb &lt;i&gt;c&lt;/i&gt;" in text  # shown as a\nb: the note stays one list item
    document = json.loads(json.dumps(hand_dict(hand)))
    document["warnings"] = [HOSTILE]
    document["capture"]["file"] = "a`b<c>.c3d"
    text = hand_markdown_text(document)
    assert "<script>" not in text and "``a`b<c>.c3d``" in text


# --- calibrate report reads only what it can use ----------------------------------------------

@pytest.fixture(scope="module")
def document(arm):
    _, cal = arm
    return json.loads(json.dumps(calibration_dict(cal)))


def _damaged(document, edit):
    copy = json.loads(json.dumps(document))
    edit(copy)
    return copy


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.clear() or d.update(format=1), "calibration.json: method is missing; expected a string"),
    (lambda d: d["joints"][1].update(a="x"), r"joints\[1\]\.a: expected a number within \+-1000, found the string 'x'"),
    (lambda d: d["joints"][1].update(a=1e300), r"joints\[1\]\.a: expected a number within \+-1000, found the number 1e\+300$"),
    (lambda d: d["joints"][2].update(d=-10 ** 400), r"joints\[2\]\.d: .* found the number -1\.00000e\+400$"),
    (lambda d: d["base"][1].__setitem__(3, 2e4), r"base\[1\]\[3\]: expected a number within \+-10000, found the number 20000"),
    (lambda d: d["plots"][0].update(joint="<h3>"), r"plots\[0\]\.joint: expected an integer, found the string '<h3>'"),
    (lambda d: d["joints"][0]["std"].update(a=float("nan")), r"joints\[0\]\.std\.a: expected a finite number, found nan"),
    (lambda d: d.update(markers=[]), "markers: expected an object, found an array of 0"),
    (lambda d: d["nominal_joints"].pop(), "joints has 6 rows and nominal_joints 5"),
    (lambda d: d.update(format=2), "format 2; this version reads format 1"),
    # issue 31: what report accepted and validate or compensate then crashed on or misread
    (lambda d: d["home"].__setitem__(0, float("nan")), r"home\[0\]: expected a finite number, found nan"),
    (lambda d: d.update(home=[0.0]), "home has 1 values; expected one per joint"),
    (lambda d: d["joints"][0].update(limits=[1.0, -1.0]), r"joints\[0\]\.limits is \[1\.0, -1\.0\]; expected"),
    (lambda d: d["joints"][0].update(type="spherical"), r"joints\[0\]\.type is 'spherical'; expected one of revolute"),
    (lambda d: d.update(joint_units="grad"), "joint_units is 'grad'; expected one of deg, rad"),
    (lambda d: d.update(schema="urn:other:2"), "schema 'urn:other:2'; this version reads"),
    (lambda d: d.update(coupling={"matrix": [[1, 0], [0, 1]], "offset": [0, 0]}), "coupling.matrix is 2 rows"),
    # the fuzz campaign (bench/fuzz_documents.py): a std key deleted, a negative std, a status nobody writes
    (lambda d: d["joints"][0]["std"].pop("alpha"), r"joints\[0\]\.std\.alpha is missing"),
    (lambda d: d["joints"][1]["std"].update(a=-1e-3), r"joints\[1\]\.std\.a is -0\.001; expected a standard deviation"),
    (lambda d: d["joints"][2].setdefault("status", {}).update(d="guessed"),
     r"joints\[2\]\.status\.d is 'guessed'; expected one of identified, gauge, convention, undetermined"),
])
def test_report_refuses_a_damaged_calibration_json_in_one_line(tmp_path, document, edit, message):
    out = _old_out(tmp_path)
    (out / "calibration.json").write_text(json.dumps(_damaged(document, edit)))
    line = _one_error_line(CliRunner().invoke(cli.main, ["report", str(out)]))
    assert line.startswith("Error: ") and "calibration.json" in line
    assert re.search(message, line), line
    assert (out / "report.html").read_text() == "old report"


def test_report_refuses_a_json_list(tmp_path):
    out = _old_out(tmp_path)
    (out / "calibration.json").write_text("[1, 2, 3]")
    line = _one_error_line(CliRunner().invoke(cli.main, ["report", str(out)]))
    assert "expected a JSON object (the calibration.json written by calibrate arm), found a JSON array" in line


def test_report_refuses_a_hand_folder_without_fingers(tmp_path, hand):
    document = json.loads(json.dumps(hand_dict(hand)))
    name = hand.fingers[0].spec.name
    for edit, message in ((lambda d: d.pop("fingers"), "hand.json: fingers is missing; expected an array"),
                          (lambda d: d.pop(name), f"fingers names '{name}' but {name} is missing"),
                          (lambda d: d.update(fingers=[]), "fingers is empty"),
                          (lambda d: d[name]["dh"].update(values=[1, 2]), rf"{name}\.dh\.values: expected an array of 3")):
        (tmp_path / str(len(message))).mkdir()
        out = _old_out(tmp_path / str(len(message)))
        (out / "hand.json").write_text(json.dumps(_damaged(document, edit)))
        line = _one_error_line(CliRunner().invoke(cli.main, ["report", str(out)]))
        assert re.search(message, line), line
        assert (out / "report.html").read_text() == "old report"


# --- output folders through the commands ------------------------------------------------------

def test_calibrate_arm_refuses_out_under_a_file_before_computing(tmp_path, arm, monkeypatch):
    session, _ = arm
    (tmp_path / "plain").write_text("x")
    monkeypatch.setattr(arm_outputs, "calibrate_arm", lambda *a, **k: pytest.fail("computed before checking"))
    result = CliRunner().invoke(cli.main, ["arm", str(session.path.parent), "-o", str(tmp_path / "plain" / "out")])
    assert "plain is a file" in _one_error_line(result)


def test_calibrate_arm_refuses_an_out_holding_a_folder_named_like_an_output(tmp_path, arm):
    session, _ = arm
    out = tmp_path / "out"
    (out / "report.html").mkdir(parents=True)
    (out / "report.html" / "x").write_text("mine")
    result = CliRunner().invoke(cli.main, ["arm", str(session.path.parent), "-o", str(out)])
    assert "report.html is a folder, and the run writes a file of that name" in _one_error_line(result)
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == ["report.html", "report.html/x"]
    assert (out / "report.html" / "x").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]      # no staging folder, no lock file left


def _hold(out, ready, release):
    with output_lock(out):
        ready.set()
        release.wait(30)


def test_calibrate_arm_refuses_an_out_another_run_is_writing(tmp_path, arm, monkeypatch):
    session, _ = arm
    context = multiprocessing.get_context("fork")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_hold, args=(tmp_path / "out", ready, release))
    holder.start()
    monkeypatch.setattr(arm_outputs, "calibrate_arm", lambda *a, **k: pytest.fail("computed before checking"))
    try:
        assert ready.wait(30)
        result = CliRunner().invoke(cli.main, ["arm", str(session.path.parent), "-o", str(tmp_path / "out")])
        assert f"another calibrate run (process {holder.pid}) is writing this output folder" in _one_error_line(result)
    finally:
        release.set()
        holder.join(10)
