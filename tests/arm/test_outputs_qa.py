"""The QA record: [meta], tolerance specs (PASS, FAIL, a borderline case, not judged) in the report header,
report.json and the exit code; hashed inputs, the print layout and the sign-off block.

A three-joint arm keeps the report's pictures few (they are most of a run's time).
"""

from __future__ import annotations

import json
import math
import re
import shutil

import pytest
from click.testing import CliRunner
from support import simulated
from test_schemas import assert_valid

from calibrate.arm.spec import FAIL, NOT_JUDGED, PASS, Spec, SpecError, judge, load_spec
from calibrate.errors import SessionError
from calibrate.io.files import sha256_of
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_dh_toml
from cli import main

ARM3 = """name = "arm3"
length_unit = "m"
angle_unit = "deg"
[[joint]]
name = "j1"
a = 0.05
alpha = 90.0
d = 0.3
theta = 0.0
limits = [-170.0, 170.0]
[[joint]]
name = "j2"
a = 0.35
alpha = 0.0
d = 0.0
theta = 0.0
limits = [-120.0, 120.0]
[[joint]]
name = "j3"
a = 0.25
alpha = 90.0
d = 0.0
theta = 0.0
limits = [-150.0, 150.0]
[tool]
point = [0.0, 0.0, 0.1]
"""
META = """
[meta]
serial = "SN-4711"
robot_id = "cell4-r2"
operator = "A. Tester"
cell = "cell 4"
customer = "ACME"
capture_date = 2024-05-06
"""
FAILING = 'name = "acceptance"\ntcp_rms_mm = 1000.0\ntcp_max_mm = 0.0001\n[deviation]\nlength_mm = 50.0\nangle_deg = 5.0\n'


def simulated_arm3(directory, name: str, *, seed: int, frames: int, validation_poses: int):
    """A 0.3 mm session of the 3-joint ARM3 (its DH file written beside it) in ``directory / name``."""
    robot = directory / "arm3.toml"
    robot.write_text(ARM3)
    simulated(directory / name, str(robot), seed=seed, nominal=load_dh_toml(robot), noise=0.3e-3, frames=frames,
              validation_poses=validation_poses)
    return directory / name


@pytest.fixture(scope="module")
def qa(tmp_path_factory):
    directory = tmp_path_factory.mktemp("qa")
    session = simulated_arm3(directory, "session", seed=3, frames=150, validation_poses=5)
    with open(session / "session.toml", "a", encoding="utf-8") as handle:
        handle.write(META)
    (directory / "fail.toml").write_text(FAILING)
    out = directory / "out"
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(out), "--no-refine", "--spec",
                                       str(directory / "fail.toml"), "--urdf-root", "base"])
    return directory, out, result


def test_a_failing_spec_exits_3_and_the_summary_says_which_criterion(qa):
    _, out, result = qa
    assert result.exit_code == 3, result.output
    assert_valid(out / "calibration.json", "calibration")["spec"]["tcp_max_m"] == pytest.approx(0.0001e-3)
    assert_valid(out / "report.json", "report")
    lines = result.stdout.splitlines()
    assert "spec fail.toml: FAIL" in lines
    assert any(line.startswith("  FAIL") and "TCP max error at held-out poses" in line for line in lines)
    assert any(line.startswith("  PASS") and "TCP RMS error at held-out poses" in line for line in lines)
    assert any(line.startswith("validation: TCP error at 5 held-out poses RMS") for line in lines)
    assert " ± " in result.stdout  # standard deviations beside the values
    count = sum(line.startswith("warning: ") for line in lines)
    assert f"{count} warning{'' if count == 1 else 's'}" in lines
    assert lines[-3].startswith("verdict: ")   # the fit's verdict, what was written, then the worst of verdict and spec
    assert lines[-2].startswith(f"wrote {out}/calibration.json") and "joint_origins.csv" in lines[-2]
    spec = json.loads((out / "report.json").read_text())["spec"]
    failing = [c for c in spec["criteria"] if c["status"] == "FAIL"]
    assert failing and lines[-1].startswith("result: FAIL - spec fail.toml FAIL: ")   # the tail of a CI log is the truth
    for criterion in failing:  # each failing criterion with its value and its limit, as the spec file wrote it
        value, limit = re.search(re.escape(criterion["label"]) + r" ([\d.]+) mm \(limit ([\d.e-]+) mm", lines[-1]).groups()
        assert float(value) == pytest.approx(criterion["value"], rel=5e-3) and float(limit) == criterion["limit"]


def test_urdf_root_base_leaves_the_capture_frame_out(qa):
    _, out, _ = qa
    assert json.loads((out / "calibration.json").read_text())["urdf"] == {"root": "base", "layout": "dh"}
    text = (out / "robot.urdf").read_text()
    assert "world" not in text and "<link name=\"base\"" in text


def test_the_report_header_carries_the_qa_record_the_version_and_every_input_hash(qa):
    directory, out, _ = qa
    page = (out / "report.html").read_text()
    for value in ("SN-4711", "cell4-r2", "A. Tester", "cell 4", "ACME", "2024-05-06"):
        assert f"<td>{value}</td>" in page
    document = json.loads((out / "calibration.json").read_text())
    assert document["meta"]["capture_date"] == "2024-05-06"  # a TOML date, kept as its ISO text
    assert f"calibrate {document['software']['version']}" in page
    inputs = {entry["file"]: entry for entry in document["inputs"]}
    session = directory / "session"
    expected = {"session.toml": session / "session.toml", "joint1.c3d": session / "joint1.c3d",
                "validation.c3d": session / "validation.c3d", "arm3.toml": directory / "arm3.toml",
                "fail.toml": directory / "fail.toml"}
    for name, path in expected.items():
        assert inputs[name]["sha256"] == sha256_of(path)
        assert inputs[name]["sha256"] in page
    assert inputs["validation.c3d"]["role"] == "validation" and inputs["arm3.toml"]["role"] == "nominal model"
    assert "@media print" in page and "<h2>Sign-off</h2>" in page and "Calibrated by" in page
    assert page.index("data-spec=") < page.index("<h2>Warnings</h2>")  # the verdict heads the page


def test_report_json_and_html_agree_on_each_criterion(qa):
    _, out, _ = qa
    figures = json.loads((out / "report.json").read_text())
    spec = figures["spec"]
    assert spec["result"] == FAIL and spec["name"] == "acceptance"
    statuses = {c["name"]: c["status"] for c in spec["criteria"]}
    assert statuses["tcp_max"] == FAIL and statuses["tcp_rms"] == PASS
    assert {statuses[f"deviation_{key}"] for key in ("a", "alpha", "theta")} == {PASS}
    page = (out / "report.html").read_text()
    assert "data-spec='FAIL'" in page
    for name, status in statuses.items():
        assert f"data-criterion='{name}'>{status}</td>" in page


def _rejudge(qa, tmp_path, text):
    """calibrate report OUT --spec on a copy of calibration.json without the report's pictures (quick)."""
    _, out, _ = qa
    copy = tmp_path / "copy"
    copy.mkdir(exist_ok=True)
    document = json.loads((out / "calibration.json").read_text())
    document["plots"] = []
    (copy / "calibration.json").write_text(json.dumps(document))
    (tmp_path / "spec.toml").write_text(text)
    result = CliRunner().invoke(main, ["report", str(copy), "--spec", str(tmp_path / "spec.toml")])
    return result, json.loads((copy / "report.json").read_text()), (copy / "report.html").read_text(), document


def test_a_passing_spec_passes_in_html_json_and_exit_code(qa, tmp_path):
    result, figures, page, _ = _rejudge(qa, tmp_path, "tcp_rms_mm = 50.0\ntcp_max_mm = 50.0\n[deviation]\na_mm = 40.0\n")
    assert result.exit_code == 0, result.output
    assert_valid(json.dumps(figures), "report")
    assert figures["spec"]["result"] == PASS and "data-spec='PASS'" in page
    assert [c["name"] for c in figures["spec"]["criteria"]] == ["tcp_rms", "tcp_max", "deviation_a"]


@pytest.mark.parametrize("factor, status, code", [(1.0, PASS, 0), (1.0 - 1e-6, FAIL, 3)])
def test_a_borderline_tcp_rms_at_the_limit_passes_and_just_above_it_fails(qa, tmp_path, factor, status, code):
    _, out, _ = qa
    rms_mm = json.loads((out / "calibration.json").read_text())["validation"]["calibrated"]["rms_m"] * 1e3
    result, figures, page, _ = _rejudge(qa, tmp_path, f"tcp_rms_mm = {rms_mm * factor!r}\n")
    assert result.exit_code == code, result.output
    criterion = figures["spec"]["criteria"][0]
    assert criterion["status"] == status and figures["spec"]["result"] == status
    assert criterion["value"] == pytest.approx(rms_mm, rel=1e-12)
    assert f"data-criterion='tcp_rms'>{status}</td>" in page and f"data-spec='{status}'" in page


def test_a_spec_the_calibration_cannot_answer_is_not_judged_and_exits_4(qa, tmp_path):
    result, figures, page, _ = _rejudge(qa, tmp_path, "verdict = true\n[deviation]\nlength_mm = 50.0\n")
    assert result.exit_code == 4, result.output
    assert figures["spec"]["result"] == NOT_JUDGED
    judged = {c["name"]: c["status"] for c in figures["spec"]["criteria"]}
    assert judged["verdict"] == PASS and "Verdict of the fit: ok" in page   # every calibration carries its verdict
    assert NOT_JUDGED in [status for name, status in judged.items() if name != "verdict"]


@pytest.mark.parametrize("verdict, status", [({"status": "ok", "reasons": []}, PASS),
                                             ({"status": "suspect", "reasons": ["joint 2: residuals twice the noise"]}, FAIL),
                                             ({"status": "failed", "reasons": ["no convergence"]}, FAIL),
                                             (None, NOT_JUDGED)])
def test_the_verdict_criterion_reads_the_fits_verdict(qa, verdict, status):
    _, out, _ = qa
    document = json.loads((out / "calibration.json").read_text())
    if verdict is not None:
        document["verdict"] = verdict
    else:
        del document["verdict"]   # a calibration.json written before verdicts existed
    result = judge(Spec(verdict=True), document)
    assert [c.status for c in result.criteria] == [status] and result.result == status
    if verdict is not None:
        assert result.criteria[0].detail == "; ".join(verdict["reasons"])


def test_the_deviation_criterion_names_the_worst_identified_parameter(qa):
    _, out, _ = qa
    document = json.loads((out / "calibration.json").read_text())
    worst, where = 0.0, None
    for k, (joint, nominal) in enumerate(zip(document["joints"], document["nominal_joints"])):
        if joint["status"]["a"] == "identified" and abs(joint["a"] - nominal["a"]) > worst:
            worst, where = abs(joint["a"] - nominal["a"]), k + 1
    criterion = judge(Spec(deviation={"a": worst}), document).criteria[0]
    assert criterion.status == PASS and criterion.value == pytest.approx(worst * 1e3) and f"joint {where}" in criterion.detail
    assert judge(Spec(deviation={"a": worst * 0.999}), document).criteria[0].status == FAIL
    # arm3's d are all gauge (d1, the last row) or convention (between parallel axes 2 and 3): nothing to judge
    unjudged = judge(Spec(deviation={"d": math.inf}), document).criteria[0]
    assert unjudged.status == NOT_JUDGED and unjudged.detail == "no identified d (gauge or convention everywhere)"


@pytest.mark.parametrize("text, message", [
    ("tcp_rms = 1.0\n", "tcp_rms: unknown key"),
    ("tcp_rms_mm = -1.0\n", "tcp_rms_mm: expected a limit (a number >= 0), found -1.0"),
    ("name = 'x'\n", "no limit"),
    ("verdict = 'ok'\n", "verdict: expected true or false"),
    ("[deviation]\nlength = 1.0\n", "deviation: length: unknown key"),
    ("tcp_rms_mm = [\n", "not valid TOML"),
])
def test_a_malformed_spec_is_refused_with_the_key(tmp_path, text, message):
    (tmp_path / "spec.toml").write_text(text)
    with pytest.raises(SpecError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_spec(tmp_path / "spec.toml")


def test_a_malformed_spec_is_refused_before_anything_is_calibrated(qa, tmp_path):
    directory, _, _ = qa
    (tmp_path / "bad.toml").write_text("tcp_rms_mm = 'small'\n")
    result = CliRunner().invoke(main, ["arm", str(directory / "session"), "-o", str(tmp_path / "o"), "--spec",
                                       str(tmp_path / "bad.toml")])
    assert result.exit_code == 1 and "bad.toml: tcp_rms_mm: expected a limit" in result.stderr
    assert not (tmp_path / "o").exists()


def test_an_unknown_meta_key_is_refused(qa, tmp_path):
    directory, _, _ = qa
    copy = tmp_path / "session"
    shutil.copytree(directory / "session", copy)
    text = (copy / "session.toml").read_text().replace('serial = "SN-4711"', 'serial = "SN-4711"\ncolour = "red"')
    (copy / "session.toml").write_text(text)
    with pytest.raises(SessionError, match="meta: colour: unknown key; expected serial, robot_id"):
        load_arm_session(copy)
