"""The output folder contract: calibration.json, dh.csv, dh.md, robot.urdf (and the CLI that writes it)."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from click.testing import CliRunner
from conftest import REPO
from support import simulated
from test_schemas import assert_valid

import calibrate
from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.pipeline import calibrate_arm
from cli import main


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    directory = tmp_path_factory.mktemp("ur5")
    sim, session = simulated(directory / "session", "ur5", seed=3, noise=0.3e-3, frames=300)
    calibration = calibrate_arm(session, captures=sim.captures)
    out = write_arm_outputs(calibration, directory / "out")
    return sim, calibration, out


def test_robot_urdf_loads_in_pinocchio_and_matches_the_dh_fk(calibrated):
    sim, calibration, out = calibrated
    model = pin.buildModelFromUrdf(str(out / "robot.urdf"))
    data = model.createData()
    assert [model.names[i] for i in range(1, model.njoints)] == sim.nominal.joint_names
    tcp = model.getFrameId("tcp")
    q = sim.nominal.random_configurations(200, np.random.default_rng(4))
    expected = calibration.tool_positions(q)
    for qi, want in zip(q, expected):
        pin.framesForwardKinematics(model, data, qi)
        assert np.abs(data.oMf[tcp].translation - want).max() < 1e-9
    lower = model.lowerPositionLimit
    np.testing.assert_allclose(lower, sim.nominal.limits[:, 0])


def test_robot_urdf_loads_in_yourdfpy_and_passes_check_urdf(calibrated):
    sim, calibration, out = calibrated
    robot = yourdfpy.URDF.load(str(out / "robot.urdf"), load_meshes=False, build_collision_scene_graph=False)
    q = sim.nominal.random_configurations(1, np.random.default_rng(5))[0]
    robot.update_cfg(dict(zip(sim.nominal.joint_names, q)))
    pose = robot.get_transform("tcp", "world")
    np.testing.assert_allclose(pose[:3, 3], calibration.tool_positions(q[None])[0], atol=1e-9)
    assert robot.base_link == "world"  # the root link (the capture frame)
    checker = shutil.which("check_urdf", path=os.pathsep.join([os.path.dirname(sys.executable), os.environ.get("PATH", "")]))
    if checker is None:
        pytest.skip("check_urdf (urdfdom, shipped with the pip stack) is not on PATH")
    result = subprocess.run([checker, str(out / "robot.urdf")], capture_output=True, text=True)
    assert result.returncode == 0 and "Successfully Parsed XML" in result.stdout


def test_calibration_json_holds_the_contract(calibrated):
    sim, calibration, out = calibrated
    document = json.loads((out / "calibration.json").read_text())
    assert document["software"] == {"name": "calibrate", "version": calibrate.__version__}
    assert document["format"] == 1 and document["method"] == "fused+refine" and document["units"] == {"length": "m", "angle": "rad"}
    assert [j["name"] for j in document["joints"]] == sim.nominal.joint_names
    for joint, row in zip(document["joints"], calibration.rows):
        assert joint["a"] == row.a and joint["alpha"] == row.alpha and joint["convention"] == row.convention
        assert set(joint["std"]) == {"a", "alpha", "d", "theta", "beta"}
    np.testing.assert_allclose(document["base"], calibration.base)
    np.testing.assert_allclose(np.array(document["tool"])[:3, 3], calibration.tool_point)
    assert document["tool_source"] == "marker TCP"
    axis = document["axes"][0]
    assert {"direction", "point", "markers", "samples", "arc_deg", "circle_rms_m"} <= set(axis)
    assert axis["arc_deg"] == pytest.approx(170.0, abs=0.5)
    assert document["markers"]["L2_A"]["link"] == 2
    names = [entry["file"] for entry in document["inputs"]]
    assert names[0] == "session.toml" and "joint1.c3d" in names
    assert all(len(entry["sha256"]) == 64 for entry in document["inputs"])



def test_calibration_json_axis_figures_are_in_their_units_against_the_truth(calibrated):
    """Each axis' std (m, rad: standard deviations, not variances) against the fit's real error: the true axis
    directions (the simulated robot at home, in the capture frame) differ from the fitted ones, along the two tilts
    of the entry's basis, by about one of their stds (12 tilts: an RMS ratio well inside 0.3-2.5); circle_rms_m,
    an RMS in m, lies between the per-coordinate noise (the in-plane radial part alone) and sqrt(3) times it."""
    sim, calibration, out = calibrated
    document = json.loads((out / "calibration.json").read_text())
    noise = 0.3e-3
    _, directions = sim.true_chain.axis_lines(sim.home)
    ratios = []
    for fit, axis in zip(calibration.axes, document["axes"]):
        truth = sim.base[:3, :3] @ directions[fit.joint]
        truth = truth * np.sign(truth @ fit.direction)
        ratios += list(fit.basis @ (truth - fit.direction) / np.array(axis["std"]["direction_rad"]))
        assert all(1e-7 < s < 1e-3 for s in axis["std"]["point_m"])     # noise / sqrt(samples): some 1e-5 m
        assert noise < axis["circle_rms_m"] < 1.05 * math.sqrt(3) * noise, axis["joint"]
    assert len(ratios) == 12 and 0.3 < math.sqrt(np.mean(np.square(ratios))) < 2.5, ratios

def test_dh_csv_rows_line_up_with_the_nominal(calibrated):
    sim, calibration, out = calibrated
    rows = list(csv.DictReader((out / "dh.csv").open()))
    assert [r["name"] for r in rows] == sim.nominal.joint_names
    first = rows[0]
    assert float(first["a_mm"]) == pytest.approx(calibration.rows[0].a * 1e3, abs=1e-6)
    assert float(first["a_diff_mm"]) == pytest.approx((calibration.rows[0].a - calibration.nominal_rows[0].a) * 1e3, abs=1e-6)
    diffs = [abs(float(r["alpha_diff_deg"])) for r in rows]
    assert max(diffs) < 2.0  # lined up row by row: no 180 deg flips
    text = (out / "dh.md").read_text()
    assert "### Nominal" in text and "### Calibrated minus nominal" in text and "Gauge:" in text


def test_no_table_prints_a_signed_zero(calibrated):
    """A value that rounds to zero reads 0.000, never -0.000 (UR5's nominal alpha2 is -0.0 from its URDF)."""
    _, calibration, out = calibrated
    assert any(row.alpha == 0 and math.copysign(1.0, row.alpha) < 0 for row in calibration.nominal_rows), \
        "the fixture no longer has a negative zero to print"
    for name in ("dh.csv", "dh.md", "report.html"):
        text = (out / name).read_text()
        assert re.search(r"(?<![0-9.])-0\.0+(?![0-9.]*[1-9])(?![0-9])", text) is None, name


def test_the_summary_table_shows_the_calibrated_rows_in_mm_and_deg(calibrated):
    """The terminal summary's first table holds, per joint, the calibrated a and d in mm and alpha and theta in
    degrees, the second (beside the joint's name) their differences from the nominal, as the headers say."""
    import math

    from calibrate.arm.outputs import summary_lines

    _, calibration, _ = calibrated
    lines = summary_lines(calibration, ascii=True)
    for k, (row, ref) in enumerate(zip(calibration.rows, calibration.nominal_rows)):
        values, changes = [line for line in lines if line.split()[:1] == [str(k + 1)]][:2]
        assert changes.split()[1] == row.name and row.name not in values
        cells = values.split()
        for key in ("a", "d"):
            assert any(cell.startswith(f"{getattr(row, key) * 1e3:.3f}") for cell in cells), (key, values)
            shown = float(changes.split()[{"a": 2, "d": 4}[key]])       # Δa mm, Δd mm (no -0.000 is printed)
            assert shown == pytest.approx((getattr(row, key) - getattr(ref, key)) * 1e3, abs=5.1e-4), (key, changes)
        for key in ("alpha", "theta"):
            assert any(cell.startswith(f"{math.degrees(getattr(row, key)):.4f}") for cell in cells), (key, values)
            wrapped = (getattr(row, key) - getattr(ref, key) + math.pi) % (2 * math.pi) - math.pi
            shown = float(changes.split()[{"alpha": 3, "theta": 5}[key]])
            assert shown == pytest.approx(math.degrees(wrapped), abs=5.1e-5), (key, changes)


def test_calibrate_arm_command_on_the_shipped_sample(tmp_path):
    # exactly as a user on a Windows console or a cp1252 CI log runs it: the summary falls back to ASCII
    environment = dict(os.environ, PYTHONIOENCODING="cp1252")
    result = subprocess.run([sys.executable, "-m", "calibrate", "arm", "samples/rv2a", "-o", str(tmp_path / "out")],
                            cwd=REPO, env=environment, capture_output=True)
    assert result.returncode == 0, result.stderr.decode("cp1252")
    stdout = result.stdout.decode("cp1252")
    assert "melfa_rv2a: fused+refine calibration from 6 sweeps" in stdout and "Traceback" not in result.stderr.decode()
    assert " +- " in stdout and "  da mm  " in stdout  # the ASCII names of the ± and Δ columns
    assert_valid(tmp_path / "out" / "calibration.json", "calibration")
    assert_valid(tmp_path / "out" / "report.json", "report")
    damaged = json.loads((tmp_path / "out" / "calibration.json").read_text())
    damaged["joints"][1]["a"] = 2000.0       # beyond what the readers accept: the schema says so too
    with pytest.raises(AssertionError):
        assert_valid(damaged, "calibration")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["calibration.json", "dh.csv", "dh.md",
                                                                  "joint_origins.csv", "report.html", "report.json",
                                                                  "robot.urdf"]  # no calibration.yaml: not a UR
    truth = json.loads(open(REPO / "samples/rv2a/truth.json").read())
    assert json.loads((tmp_path / "out" / "calibration.json").read_text())["markers"]["L5_B"]["link"] == truth["markers"]["L5_B"]["link"]
    thesis = CliRunner().invoke(main, ["arm", str(REPO / "samples/rv2a"), "-o", str(tmp_path / "thesis"), "--method", "thesis", "--json"])
    assert thesis.exit_code == 0, thesis.output
    assert assert_valid(thesis.stdout, "report") == json.loads((tmp_path / "thesis" / "report.json").read_text())
    assert assert_valid(tmp_path / "thesis" / "calibration.json", "calibration")["method"] == "thesis"


def test_calibrate_arm_command_rejects_circle_fit_with_fused(tmp_path):
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples/rv2a"), "-o", str(tmp_path / "o"), "--circle-fit", "hyper"])
    assert result.exit_code == 2 and "--circle-fit applies to --method thesis" in result.stderr
    assert not (tmp_path / "o").exists()


def _true_chain_from_truth(truth):
    from calibrate.kinematics.chain import Joint, SerialChain

    joints = tuple(Joint(j["name"], j["type"], np.array(j["origin"]), np.array(j["axis"]), tuple(j["limits"]))
                   for j in truth["joints"])
    return SerialChain(name="true", joints=joints, tool=np.array(truth["tool"]))


def test_ur5_sample_urdf_predicts_the_true_tcp_within_0_2_mm(tmp_path):
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples/ur5"), "-o", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.stdout == ""
    for name in ("calibration", "report"):
        assert_valid(tmp_path / "out" / f"{name}.json", name)
    assert (tmp_path / "out" / "calibration.yaml").read_text().startswith("# Kinematics of a ur5, calibrated")
    truth = json.loads((REPO / "samples/ur5/truth.json").read_text())
    true_chain = _true_chain_from_truth(truth)
    base = np.array(truth["base"])
    q = true_chain.random_configurations(1000, np.random.default_rng(11))
    true_tcp = (base @ true_chain.tool_pose(q))[:, :3, 3]
    model = pin.buildModelFromUrdf(str(tmp_path / "out" / "robot.urdf"))
    data = model.createData()
    tcp = model.getFrameId("tcp")
    predicted = []
    for qi in q:
        pin.framesForwardKinematics(model, data, qi)
        predicted.append(data.oMf[tcp].translation.copy())
    calibrated_rms = float(np.sqrt(((np.array(predicted) - true_tcp) ** 2).sum(axis=1).mean()))
    from calibrate.kinematics.chain import load_model

    nominal = load_model("ur5")
    nominal_rms = float(np.sqrt((((base @ nominal.tool_pose(q))[:, :3, 3] - true_tcp) ** 2).sum(axis=1).mean()))
    assert calibrated_rms <= 0.2e-3
    assert nominal_rms >= 10 * calibrated_rms


def test_every_option_of_every_command_has_a_help_text():
    import click

    def commands(group, prefix=()):
        for name, command in group.commands.items():
            yield (*prefix, name), command
            if isinstance(command, click.Group):
                yield from commands(command, (*prefix, name))

    missing = [f"{' '.join(path)} {param.opts[0]}" for path, command in commands(main) for param in command.params
               if isinstance(param, click.Option) and not param.help]
    assert not missing, missing
    assert any(path == ("simulate", "hand") for path, _ in commands(main))  # the walk reaches sub-groups


def test_calibrate_robots_lists_the_arms_and_the_hand_model():
    rows = json.loads(CliRunner().invoke(main, ["robots", "--json"]).stdout)["robots"]
    kinds = {row["name"]: row["kind"] for row in rows}
    assert kinds["hand_default"] == "hand" and kinds["melfa_rv2a"] == "arm" and kinds["ur5"] == "arm"
    hand = next(row for row in rows if row["name"] == "hand_default")
    assert hand["joints"] == 20 and hand["types"] == "R" * 20
