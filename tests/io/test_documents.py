"""Every document a command reads is checked as strictly as a capture (issue 31, items 1-4).

A FIFO among the read-back files hung the command; deeply nested JSON or TOML and a 5,000-digit integer
raised tracebacks. Each is now one line naming the file, and the commands exit non-zero at once (a
subprocess with a timeout: a hang fails the test instead of the suite).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from support import simulated

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.spec import load_spec
from calibrate.documents import loads_json, loads_toml
from calibrate.errors import CalibrationError, ModelError, SessionError
from calibrate.io.files import read_json_document
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import dh_chain_from_text

REPO = Path(__file__).resolve().parents[2]
NESTED_JSON = "[" * 100_000 + "]" * 100_000
NESTED_TOML = "a = " + "[" * 5_000 + "]" * 5_000 + "\n"
HUGE_INTEGER = '{"format": ' + "9" * 5_000 + "}"


def _run(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "calibrate", *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arm")
    _, session = simulated(folder / "session", frames=40, markers_per_link=1)
    write_arm_outputs(calibrate_arm(session, ArmOptions(refine=False)), folder / "out")
    return folder / "out"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
@pytest.mark.parametrize("command", [["report"], ["validate", "--against", "melfa_rv2a"],
                                     ["compensate", "--program", "PROGRAM", "-o", "COMPENSATED"]])
def test_a_fifo_for_calibration_json_is_refused_at_once(tmp_path, out, command):
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / "calibration.json")
    program = tmp_path / "program.csv"
    program.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    named = {"PROGRAM": program, "COMPENSATED": tmp_path / "compensated"}
    result = _run(command[0], folder, *[named.get(c, c) for c in command[1:]], timeout=30)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "is a FIFO (named pipe), not a regular file" in result.stderr, result.stderr


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_for_a_spec_or_a_program_is_refused_at_once(tmp_path, out):
    os.mkfifo(tmp_path / "spec.toml")
    os.mkfifo(tmp_path / "program.csv")
    spec = _run("report", out, "--spec", tmp_path / "spec.toml", timeout=30)
    assert spec.returncode != 0 and "spec.toml: is a FIFO" in spec.stderr, spec.stderr
    program = _run("compensate", out, "--program", tmp_path / "program.csv", "-o", tmp_path / "c", timeout=30)
    assert program.returncode != 0 and "program.csv: is a FIFO" in program.stderr, program.stderr


@pytest.mark.parametrize("text, message", [(NESTED_JSON, "nested too deeply"),
                                           (HUGE_INTEGER, "an integer literal of more than 4300 digits"),
                                           ('{"a": 1', "not valid JSON")])
def test_json_that_breaks_the_parser_is_one_line(tmp_path, out, text, message):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "calibration.json").write_text(text)
    with pytest.raises(CalibrationError, match=message):
        read_json_document(folder, "calibration.json", "calibrate arm")
    result = _run("report", folder)
    assert result.returncode != 0 and "Traceback" not in result.stderr and message in result.stderr
    with pytest.raises(ModelError, match=message):
        loads_json(text, "x.json", error=ModelError, what="a document")


def test_toml_that_breaks_the_parser_is_one_line_in_every_reader(tmp_path):
    with pytest.raises(SessionError, match="nested too deeply"):
        loads_toml(NESTED_TOML, "x.toml", error=SessionError, what="a session file")
    with pytest.raises(ModelError, match=r"robot\.toml: not a usable TOML document \(nested too deeply"):
        dh_chain_from_text(NESTED_TOML, "robot.toml")
    (tmp_path / "spec.toml").write_text(NESTED_TOML)
    with pytest.raises(CalibrationError, match="spec.toml: not a usable TOML document"):
        load_spec(tmp_path / "spec.toml")
    session = tmp_path / "session"
    session.mkdir()
    (session / "session.toml").write_text(NESTED_TOML)
    with pytest.raises(SessionError, match="session.toml: not a usable TOML document"):
        load_arm_session(session)
    result = _run("arm", session, "-o", tmp_path / "o")
    assert result.returncode != 0 and "Traceback" not in result.stderr and "nested too deeply" in result.stderr
    big = tmp_path / "big"
    big.mkdir()
    (big / "session.toml").write_text("robot = 1" + "0" * 5000 + "\n")
    with pytest.raises(SessionError, match="an integer literal of more than 4300 digits"):
        load_arm_session(big)


def test_a_hand_description_that_is_a_fifo_or_nested_is_refused(tmp_path):
    from calibrate.hand.model import load_hand_toml

    (tmp_path / "hand.toml").write_text(NESTED_TOML)
    with pytest.raises(ModelError, match="hand.toml: not a usable TOML document"):
        load_hand_toml(tmp_path / "hand.toml")
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo.toml")
        with pytest.raises(ModelError, match="is a FIFO"):
            load_hand_toml(tmp_path / "fifo.toml")


def test_a_c3d_with_a_coordinate_beyond_any_capture_volume_is_refused(tmp_path):
    import numpy as np

    from calibrate.errors import CaptureFormatError
    from calibrate.io.c3d import write_c3d
    from calibrate.io.capture import Capture
    from calibrate.io.reader import read_capture, read_captures

    positions = np.zeros((5, 2, 3))
    positions[3, 1, 2] = 1e30                                    # float32 holds it; no capture volume does
    write_c3d(Capture(labels=("A", "B"), positions=positions, rate=100.0), tmp_path / "bad.c3d")
    for read in (lambda: read_capture(tmp_path / "bad.c3d"), lambda: read_captures([tmp_path / "bad.c3d"])):
        with pytest.raises(CaptureFormatError, match=r"bad.c3d: frame 4, marker 'B': coordinate z is 1e\+30 m, beyond 100 m"):
            read()
