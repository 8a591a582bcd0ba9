"""An extra the refinement frees but cannot determine (a singular system) reaches calibration.json as a null std.

The fuzz campaign's case (bench/fuzz_documents.py, surface ``static``): samples/rv2a with its validation poses
used as ``[[poses]]`` of the calibration and one reading mistyped (joint 2: 10 deg instead of 60.8). The
refinement frees an offset of joint 2 for that pose set which the session cannot determine beside the rest; its
std was NaN, and the writers' guard refused the whole output as "a defect of calibrate".
"""

from __future__ import annotations

import json
import math
import shutil

from click.testing import CliRunner
from conftest import REPO

from calibrate.errors import EXIT_NOT_ACCEPTABLE
from cli import main


def test_an_undetermined_offset_is_written_with_a_null_std_and_the_session_fails(tmp_path):
    session = tmp_path / "rv2a"
    shutil.copytree(REPO / "samples" / "rv2a", session)
    text = (session / "session.toml").read_text()
    start = text.index("[validation]")
    readings = text[text.index("poses = [", start) + len("poses"):]
    text = text[:start] + '[[poses]]\ncapture = "validation.c3d"\nreadings' + readings + '[poses.markers]\nlink6 = ["TCP"]\n'
    assert text.count("60.802140849207") == 1
    (session / "session.toml").write_text(text.replace("60.802140849207", "10.0"))
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(tmp_path / "out")])
    assert result.exit_code == EXIT_NOT_ACCEPTABLE, result.output
    assert "a defect of calibrate" not in result.output
    document = json.loads((tmp_path / "out" / "calibration.json").read_text(),
                          parse_constant=lambda name: pytest_fail(name))
    undetermined = [o for o in document["offsets"] if o["std"] is None]
    assert undetermined and all(math.isfinite(o["value"]) for o in undetermined)
    assert document["verdict"]["status"] == "failed"
    assert any("std not determined" in reason for reason in document["verdict"]["reasons"])
    report = CliRunner().invoke(main, ["report", str(tmp_path / "out")])
    assert report.exit_code == EXIT_NOT_ACCEPTABLE and "Error" not in report.output, report.output


def pytest_fail(name):
    raise AssertionError(f"calibration.json holds {name}")
