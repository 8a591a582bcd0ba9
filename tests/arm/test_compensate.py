"""Compensation on simulated robots with known truth, ``calibrate compensate`` end to end, and its bad inputs.

The truth of "where the nominal model meant" is built without :mod:`calibrate.arm.compensate`: the
nominal DH table with the nominal tool point placed at the identified base (as the pipeline's
validation does), or the nominal URDF model itself for targets in its root frame.
"""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner
from support import simulated, tcp_rms, truth_table

from calibrate.arm.compensate import (
    CompensationError,
    compensate_program,
    compensate_targets,
    model_from_calibration,
    read_compensation_model,
)
from calibrate.arm.outputs import calibration_dict
from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.ik import geometric_jacobian
from calibrate.kinematics.chain import chain_from_dh, load_model
from calibrate.kinematics.geometry import rotation_angle
from cli import main

ROBOTS = ("melfa_rv2a", "ur5", "stanford_arm", "panda")


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """robot -> (simulation, calibration, folder holding calibration.json); small noisy sessions."""
    out = {}
    for robot in ROBOTS:
        folder = tmp_path_factory.mktemp(robot)
        sim, session = simulated(folder / "session", robot, seed=5, frames=120)
        calibration = calibrate_arm(session, ArmOptions(refine=False), captures=sim.captures)
        (folder / "out").mkdir()
        (folder / "out" / "calibration.json").write_text(json.dumps(calibration_dict(calibration)), encoding="utf-8")
        out[robot] = (sim, calibration, folder / "out")
    return out


def _nominal(calibration):
    return chain_from_dh(calibration.nominal_rows, tool_point=calibration.nominal_tool_point)


def _program(calibration, count, seed, margin=0.8, min_sigma=0.05):
    """Random configurations inside ``margin`` of the ranges, away from singularities of the nominal model."""
    nominal = _nominal(calibration)
    limits = nominal.limits
    middle, half = limits.mean(axis=1), 0.5 * (limits[:, 1] - limits[:, 0])
    rng = np.random.default_rng(seed)
    q = middle + margin * half * (2 * rng.random((4 * count, nominal.n_joints)) - 1)
    sigma = np.linalg.svd(geometric_jacobian(nominal, q)[0], compute_uv=False)[:, -1]
    return q[sigma > min_sigma][:count]


def _tool_error(calibration, q_calibrated, q_nominal):
    """Calibrated tool frame at q_calibrated vs the nominal's at q_nominal, both at the identified base: (m, rad)."""
    reached = calibration.base @ calibration.chain().tool_pose(q_calibrated)
    meant = calibration.base @ _nominal(calibration).tool_pose(q_nominal)
    position = np.linalg.norm(reached[:, :3, 3] - meant[:, :3, 3], axis=1)
    relative = np.swapaxes(reached[:, :3, :3], 1, 2) @ meant[:, :3, :3]
    return position, np.array([rotation_angle(r) for r in relative])


@pytest.mark.parametrize("robot", ["melfa_rv2a", "ur5", "stanford_arm"])
def test_compensated_programs_reach_the_nominal_tcp_on_the_calibrated_model_within_1_um(calibrated, robot):
    sim, calibration, _ = calibrated[robot]
    q = _program(calibration, 200, seed=1)
    result = compensate_program(model_from_calibration(calibration), q)
    assert result.ok.all()
    position, angle = _tool_error(calibration, result.q, q)
    assert position.max() < 1e-6 and angle.max() < 1e-8
    before, _ = _tool_error(calibration, q, q)
    assert np.sqrt((before ** 2).mean()) > 1e-3                     # the calibrated model is mm away from nominal
    assert np.allclose(result.before_position, before, atol=1e-12)
    assert np.allclose(result.after_position, position, atol=1e-12)
    # the summary the terminal prints: root mean square and largest of the errors computed here (r4-compensate-rms-mean)
    summary = result.summary()
    assert summary["before_mm"]["rms"] == pytest.approx(np.sqrt((before ** 2).mean()) * 1e3, rel=1e-9)
    assert summary["before_mm"]["max"] == pytest.approx(before.max() * 1e3, rel=1e-9)
    assert summary["before_mm"]["rms"] > 1.001 * before.mean() * 1e3      # the errors differ: RMS is above the mean


@pytest.mark.parametrize("robot", ["melfa_rv2a", "ur5", "panda"])
def test_through_the_true_robot_compensation_is_as_good_as_the_calibration(calibrated, robot):
    """The real robot at the compensated joints vs the nominal TCP at the true mount: a small multiple of the calibration's own TCP error."""
    sim, calibration, _ = calibrated[robot]
    q = _program(calibration, 200, seed=2)
    result = compensate_program(model_from_calibration(calibration), q, position_only=True)
    assert result.ok.all()
    meant = (truth_table(sim).base @ _nominal(calibration).tool_pose(q))[:, :3, 3]

    def rms(q_run):
        reached = (sim.base @ sim.true_chain.tool_pose(q_run))[:, :3, 3]
        return float(np.sqrt((np.linalg.norm(reached - meant, axis=1) ** 2).mean()))

    own = tcp_rms(sim, calibration)
    assert rms(result.q) < 3 * own
    assert rms(q) > 10 * rms(result.q)


def test_panda_null_space_tasks(calibrated):
    """7 joints, full pose: 1 DOF of redundancy. mid-range lowers w (eq. 4.54); nearest keeps the program's posture."""
    sim, calibration, _ = calibrated["panda"]
    model = model_from_calibration(calibration)
    q = _program(calibration, 60, seed=3, margin=0.6)
    limits = calibration.chain().limits
    middle, span = limits.mean(axis=1), limits[:, 1] - limits[:, 0]
    runs = {name: compensate_program(model, q, null_space=name) for name in (None, "mid-range", "nearest")}
    for result in runs.values():
        assert result.ok.all()
        position, angle = _tool_error(calibration, result.q, q)
        assert position.max() < 1e-6 and angle.max() < 1e-8

    def w(qq, centre):
        return 0.5 * (((qq - centre) / span) ** 2).sum(axis=1)

    assert (w(runs["mid-range"].q, middle) < w(runs[None].q, middle) - 1e-6).mean() > 0.9
    assert np.all(w(runs["nearest"].q, q) <= w(runs[None].q, q) + 1e-9)


def test_targets_give_the_program_solution_and_targets_a_nominal_controller_turns_into_it(calibrated):
    sim, calibration, folder = calibrated["ur5"]
    model = read_compensation_model(folder)
    urdf = load_model("ur5")                                   # the nominal URDF: targets in base_link, tool0
    q = _program(calibration, 50, seed=4)
    targets = urdf.tool_pose(q)
    result = compensate_targets(model, targets, start=q + 0.02)
    assert result.ok.all()
    assert np.abs(result.q_input - q).max() < 1e-8           # the nominal IK recovers the programmed joints
    program = compensate_program(model, q)
    assert np.abs(result.q - program.q).max() < 1e-8
    assert np.abs(result.corrected_targets - urdf.tool_pose(result.q)).max() < 1e-9
    position, angle = _tool_error(calibration, result.q, q)
    assert position.max() < 1e-6 and angle.max() < 1e-8


# ---------------------------------------------------------------------------------------------
# the command

def _write_csv(path, header, rows):
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def _read_csv(path):
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return rows[0], rows[1:]


def test_cli_program_end_to_end(calibrated, tmp_path):
    sim, calibration, folder = calibrated["melfa_rv2a"]
    q = _program(calibration, 30, seed=6)
    program = _write_csv(tmp_path / "program.csv", ["Name"] + [f"Q{k}" for k in range(1, 7)],
                         [[f"p{r}"] + [f"{v:.10f}" for v in np.degrees(row)] for r, row in enumerate(q)])
    result = CliRunner().invoke(main, ["compensate", str(folder), "--program", str(program), "-o", str(tmp_path / "c.csv")])
    assert result.exit_code == 0, result.output
    assert "before (nominal joints)" in result.output and "wrote" in result.output
    header, rows = _read_csv(tmp_path / "c.csv")
    assert header == ["Name"] + [f"q{k}" for k in range(1, 7)] + [f"dq{k}" for k in range(1, 7)] + \
        ["before_mm", "before_deg", "residual_mm", "residual_deg"]
    assert [r[0] for r in rows] == [f"p{r}" for r in range(len(q))]
    values = np.array([[float(v) for v in r[1:]] for r in rows])
    corrected = np.radians(values[:, :6])
    position, angle = _tool_error(calibration, corrected, np.radians(np.round(np.degrees(q), 10)))
    assert position.max() < 1e-6
    assert np.allclose(values[:, 6:12], values[:, :6] - np.round(np.degrees(q), 10), atol=1e-8)
    assert values[:, 14].max() < 1e-3 and values[:, 12].min() > 0.5        # residual < 1 um; before > 0.5 mm


def test_cli_targets_position_only(calibrated, tmp_path):
    sim, calibration, folder = calibrated["ur5"]
    q = _program(calibration, 10, seed=7)
    points = load_model("ur5").tool_pose(q)[:, :3, 3] * 1e3
    targets = _write_csv(tmp_path / "targets.csv", ["x", "y", "z"] + [f"q{k}" for k in range(1, 7)],
                         [list(p) + list(np.degrees(row)) for p, row in zip(points, q)])
    out = tmp_path / "corrected.csv"
    result = CliRunner().invoke(main, ["compensate", str(folder), "--targets", str(targets), "-o", str(out),
                                       "--position-only"])
    assert result.exit_code == 0, result.output
    header, rows = _read_csv(out)
    assert header == ["x", "y", "z"] + [f"q{k}" for k in range(1, 7)] + ["dx", "dy", "dz", "before_mm", "residual_mm"]
    values = np.array(rows, dtype=float)
    assert values[:, -1].max() < 1e-3
    # a nominal controller sent to the corrected point at the compensating joints is there
    assert np.abs(load_model("ur5").tool_pose(np.radians(values[:, 3:9]))[:, :3, 3] * 1e3 - values[:, :3]).max() < 1e-5


def _compensated_rows(folder, args, output):
    """``calibrate compensate FOLDER ARGS -o OUTPUT`` (it must succeed): the written rows as dicts by column."""
    result = CliRunner().invoke(main, ["compensate", str(folder), *args, "-o", str(output)])
    assert result.exit_code == 0, result.output
    header, rows = _read_csv(output)
    return [dict(zip(header, row)) for row in rows]


def _run_failing(folder, args, tmp_path):
    out = tmp_path / "kept.csv"
    out.write_text("an earlier output\n", encoding="utf-8")
    result = CliRunner().invoke(main, ["compensate", str(folder), *args, "-o", str(out)])
    assert result.exit_code == 1
    assert out.read_text(encoding="utf-8") == "an earlier output\n"           # a failed run leaves it untouched
    assert "Traceback" not in result.output
    return result.output


def test_cli_refuses_a_program_with_the_wrong_number_of_joints(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    program = _write_csv(tmp_path / "p.csv", [f"q{k}" for k in range(1, 6)], [[0, 10, 20, 0, 0]])
    output = _run_failing(folder, ["--program", str(program)], tmp_path)
    assert "p.csv: joint columns q1, q2, q3, q4, q5, but the calibration has 6 joints" in output


def test_cli_names_the_row_and_column_of_a_cell_that_is_not_a_number(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    program = _write_csv(tmp_path / "p.csv", [f"q{k}" for k in range(1, 7)],
                         [[-41, 64, 74, 14, -6, -3], [-41, 64, "7O", 14, -6, -3]])
    output = _run_failing(folder, ["--program", str(program)], tmp_path)
    assert "p.csv: row 2 (line 3), column q3: '7O' is not a number" in output


def test_cli_names_a_programmed_joint_beyond_its_limit(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    program = _write_csv(tmp_path / "p.csv", [f"q{k}" for k in range(1, 7)], [[-41, 64, 74, 14, -6, -3], [150, 64, 74, 14, -6, -3]])
    output = _run_failing(folder, ["--program", str(program)], tmp_path)
    assert "row 2 (line 3), column q1: 150 is beyond the joint's limits [-43, 125] (deg)" in output


def test_cli_names_targets_out_of_reach(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    targets = _write_csv(tmp_path / "t.csv", ["x", "y", "z"], [[300, 100, 400], [3000, 0, 400]])
    output = _run_failing(folder, ["--targets", str(targets), "--position-only"], tmp_path)
    assert "t.csv: row 2 (line 3): out of reach of the nominal model" in output
    assert "row 1" not in output


def test_cli_needs_orientation_columns_for_pose_targets(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    targets = _write_csv(tmp_path / "t.csv", ["x", "y", "z"], [[300, 100, 400]])
    output = _run_failing(folder, ["--targets", str(targets)], tmp_path)
    assert "no rx, ry, rz columns" in output and "--position-only" in output


def test_cli_refuses_a_folder_that_is_not_a_calibration(tmp_path):
    program = _write_csv(tmp_path / "p.csv", ["q1"], [[0]])
    (tmp_path / "empty").mkdir()
    output = _run_failing(tmp_path / "empty", ["--program", str(program)], tmp_path)
    assert "calibration.json: no such file; expected the output folder of calibrate arm" in output
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "calibration.json").write_text('{"format": 1, "joints": []}', encoding="utf-8")
    output = _run_failing(tmp_path / "broken", ["--program", str(program)], tmp_path)
    assert "broken/calibration.json: method is missing; expected a string" in output   # the document's own check


def test_cli_needs_exactly_one_table(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    result = CliRunner().invoke(main, ["compensate", str(folder), "-o", str(tmp_path / "c.csv")])
    assert result.exit_code == 2 and "exactly one of --program or --targets" in result.output


def test_joint_units_default_to_degrees_and_radians_are_read(calibrated, tmp_path):
    """calibration.json before joint_units existed means degrees; "rad" reads radians."""
    _, calibration, folder = calibrated["melfa_rv2a"]
    document = json.loads((folder / "calibration.json").read_text(encoding="utf-8"))
    assert document["joint_units"] == "deg"
    q = _program(calibration, 5, seed=8)
    results = {}
    for units, values in (("missing", np.degrees(q)), ("rad", q)):
        (tmp_path / units).mkdir()
        changed = dict(document)
        if units == "missing":
            del changed["joint_units"]
        else:
            changed["joint_units"] = "rad"
        (tmp_path / units / "calibration.json").write_text(json.dumps(changed), encoding="utf-8")
        program = _write_csv(tmp_path / f"{units}.csv", [f"q{k}" for k in range(1, 7)], [list(r) for r in values])
        out = tmp_path / f"{units}-out.csv"
        result = CliRunner().invoke(main, ["compensate", str(tmp_path / units), "--program", str(program), "-o", str(out)])
        assert result.exit_code == 0, result.output
        values_out = np.array(_read_csv(out)[1], dtype=float)[:, :6]
        results[units] = np.radians(values_out) if units == "missing" else values_out
    assert np.abs(results["missing"] - results["rad"]).max() < 1e-9


def test_a_nominal_model_that_no_longer_matches_is_refused(calibrated, tmp_path):
    _, _, folder = calibrated["melfa_rv2a"]
    document = json.loads((folder / "calibration.json").read_text(encoding="utf-8"))
    document["nominal_joints"][1]["a"] += 0.01
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "calibration.json").write_text(json.dumps(document), encoding="utf-8")
    with pytest.raises(CompensationError, match="does not match nominal_joints"):
        read_compensation_model(tmp_path / "out")
    assert math.isfinite(document["nominal_joints"][1]["a"])


def test_cli_names_a_target_that_needs_a_joint_beyond_its_limit(calibrated, tmp_path):
    """The Melfa's j1 turns within [-43, 125] deg: a point at azimuth -90 deg needs it near -90 (not clipped to -43)."""
    _, _, folder = calibrated["melfa_rv2a"]
    targets = _write_csv(tmp_path / "t.csv", ["x", "y", "z"], [[300, 100, 400], [0, -300, 400]])
    output = _run_failing(folder, ["--targets", str(targets), "--position-only"], tmp_path)
    found = re.search(r"t\.csv: row 2 \(line 3\): the nominal model needs column q1 = (-\d+\.\d+) deg, beyond its "
                      r"limits \[-43, 125\]", output)
    assert found and -100.0 < float(found.group(1)) < -80.0, output
    assert "row 1" not in output and "columns q1..qn give it a start configuration" in output


def test_targets_far_from_home_are_found_by_the_fixed_multi_starts(calibrated):
    """Without start configurations the nominal IK starts at home, then elsewhere; every target is solved within limits."""
    _, calibration, folder = calibrated["melfa_rv2a"]
    model = read_compensation_model(folder)
    q = _program(calibration, 30, seed=9)
    targets = _nominal(calibration).tool_pose(q)                # a DH nominal: its root frame is frame 0
    result = compensate_targets(model, targets)
    assert all(s == "converged" for s in result.nominal_ik.status)
    reached = _nominal(calibration).tool_pose(result.q_input)
    assert np.abs(reached - targets).max() < 1e-9
    position, angle = _tool_error(calibration, result.q[result.ok], result.q_input[result.ok])
    assert result.ok.mean() > 0.9 and position.max() < 1e-6


def test_a_failed_calibration_is_refused_and_a_suspect_one_is_flagged(calibrated, tmp_path):
    _, calibration, folder = calibrated["melfa_rv2a"]
    document = json.loads((folder / "calibration.json").read_text(encoding="utf-8"))
    q = _program(calibration, 3, seed=10)
    program = _write_csv(tmp_path / "p.csv", [f"q{k}" for k in range(1, 7)], [list(r) for r in np.degrees(q)])
    for status in ("failed", "suspect"):
        (tmp_path / status).mkdir()
        document["verdict"] = {"status": status, "reasons": ["sweep of joint 2: model/fit 3.4"]}
        (tmp_path / status / "calibration.json").write_text(json.dumps(document), encoding="utf-8")
    output = _run_failing(tmp_path / "failed", ["--program", str(program)], tmp_path)
    assert "verdict is 'failed' (sweep of joint 2: model/fit 3.4)" in output
    result = CliRunner().invoke(main, ["compensate", str(tmp_path / "suspect"), "--program", str(program), "-o",
                                       str(tmp_path / "c.csv")])
    assert result.exit_code == 0 and "warning: the calibration's verdict is 'suspect'" in result.output


def test_coupled_readings_are_compensated_through_both_couplings_end_to_end(tmp_path):
    """A FANUC-type tracker CPA whose real J3/J2 coupling is 1.006 while the controller computes with 1 (identified
    by the calibration): ``calibrate compensate`` reads the program's readings through the controller's coupling
    and writes readings through the real one. Pushed through the true robot (its chain, mount and coupling), the
    compensated readings reach what the nominal model meant at the programmed readings (the controller's
    coupling) within a few times the calibration's own TCP error; the programmed readings miss by millimetres."""
    from calibrate.simulate.tracker import write_tracker_session

    (tmp_path / "cpa").mkdir()
    written = write_tracker_session(tmp_path / "cpa", np.random.default_rng(4), ratio=1.006, identify=True)
    out = tmp_path / "out"
    done = CliRunner().invoke(main, ["arm", str(written.folder), "-o", str(out), "--quiet"])
    assert done.exit_code == 0, done.output
    document = json.loads((out / "calibration.json").read_text(encoding="utf-8"))
    assert document["coupling"]["matrix"][2][1] == pytest.approx(1.006, abs=3e-4)
    assert document["coupling"]["declared"]["matrix"][2][1] == 1.0
    sim, nominal = written.sim, load_model("fanuc_lrmate200id")
    declared = np.array(document["coupling"]["declared"]["matrix"])
    home_readings = np.linalg.solve(declared, np.array(document["home"]))
    rng = np.random.default_rng(5)
    readings = home_readings + np.radians(rng.uniform(-25.0, 25.0, (40, 6)))
    program = _write_csv(tmp_path / "p.csv", [f"q{k}" for k in range(1, 7)], np.degrees(readings).tolist())
    rows = _compensated_rows(out, ["--program", str(program), "--position-only"], tmp_path / "c.csv")
    compensated = np.radians([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])
    dh = chain_from_dh(tuple(nominal.dh), tool_point=np.asarray(nominal.dh_tool))
    truth = truth_table(sim)
    meant = (truth.base @ dh.tool_pose(readings @ declared.T))[:, :3, 3]          # the controller's idea, true mount
    true_chain = chain_from_dh(sim.true_chain.dh, tool_point=sim.true_chain.dh_tool)

    def rms(q_readings):
        reached = (sim.base @ true_chain.tool_pose(q_readings @ written.matrix.T))[:, :3, 3]
        return float(np.sqrt((np.linalg.norm(reached - meant, axis=1) ** 2).mean()))

    assert rms(readings) > 1e-3
    assert rms(compensated) < 0.1 * rms(readings) and rms(compensated) < 0.2e-3, (rms(readings), rms(compensated))
    # targets mode: the corrected targets are where the controller's model puts the written readings (through
    # its own coupling), and those readings bring the true robot to the targets (given in frame 0 of the nominal)
    aimed = dh.tool_pose(readings @ declared.T)[:, :3, 3]
    table = _write_csv(tmp_path / "t.csv", ["x", "y", "z"] + [f"q{k}" for k in range(1, 7)],
                       np.column_stack([aimed * 1e3, np.degrees(readings)]).tolist())
    rows = _compensated_rows(out, ["--targets", str(table), "--position-only"], tmp_path / "tc.csv")
    commanded = np.radians([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])
    corrected = np.array([[float(r[c]) for c in "xyz"] for r in rows]) * 1e-3
    assert np.abs(corrected - dh.tool_pose(commanded @ declared.T)[:, :3, 3]).max() < 1e-8
    assert rms(commanded) < 0.2e-3                   # the same meant points: the targets are the program's
    # a file from before the declared coupling was recorded is refused, not compensated through the identified one
    document["coupling"].pop("declared")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "calibration.json").write_text(json.dumps(document), encoding="utf-8")
    output = _run_failing(tmp_path / "old", ["--program", str(program)], tmp_path)
    assert "not the one declared" in output and "run calibrate arm again" in output


def test_a_tcp_marker_far_from_the_nominal_tool_point_is_not_taken_as_the_tool(calibrated, tmp_path):
    """TIAGo's TCP marker BL is a plate's corner 92 mm from the flange: as the tool, a program's compensation brought
    BL where the nominal flange was and moved the torso 3-13 cm. A calibrated tool point more than 10 mm from the
    nominal one is a marker beside the tool: by default the nominal tool point on the calibrated last link is the
    tool (a warning says so); ``tool="marker"`` keeps the marker. Within 10 mm (a tool's own error) the marker is it."""
    sim, calibration, folder = calibrated["ur5"]
    near = read_compensation_model(folder)
    assert np.allclose(near.calibrated.dh_tool, calibration.tool_point, atol=1e-12) and not near.warnings
    document = json.loads((folder / "calibration.json").read_text())
    offset = np.array([0.02, -0.05, 0.03])                             # 61.6 mm: a marker on a plate
    document["tool"][0][3] += offset[0]
    document["tool"][1][3] += offset[1]
    document["tool"][2][3] += offset[2]
    moved = tmp_path / "moved"
    moved.mkdir()
    (moved / "calibration.json").write_text(json.dumps(document), encoding="utf-8")
    auto = read_compensation_model(moved)
    assert np.allclose(auto.calibrated.dh_tool, calibration.nominal_tool_point, atol=1e-12)
    apart = f"lies {np.linalg.norm(calibration.tool_point + offset - calibration.nominal_tool_point) * 1e3:.1f} mm from"
    assert any(apart + " the nominal tool point" in w and "--tool marker" in w for w in auto.warnings), auto.warnings
    marker = read_compensation_model(moved, tool="marker")
    assert np.allclose(marker.calibrated.dh_tool, calibration.tool_point + offset, atol=1e-12) and not marker.warnings
    q = _program(calibration, 20, seed=7)
    result = compensate_program(auto, q, position_only=True)
    assert result.ok.all()
    flange = chain_from_dh(calibration.rows, tool_point=calibration.nominal_tool_point)      # the real robot's flange
    reached = flange.tool_pose(result.q)[:, :3, 3]
    assert np.abs(reached - _nominal(calibration).tool_pose(q)[:, :3, 3]).max() < 1e-8
    meant = _nominal(calibration).tool_pose(q)[:, :3, 3]
    assert np.allclose(result.before_position, np.linalg.norm(flange.tool_pose(q)[:, :3, 3] - meant, axis=1), atol=1e-12)
    on_marker = chain_from_dh(calibration.rows, tool_point=calibration.tool_point + offset).tool_pose(q)[:, :3, 3]
    before = compensate_program(marker, q, position_only=True).before_position
    assert np.allclose(before, np.linalg.norm(on_marker - meant, axis=1), atol=1e-12) and before.min() > 0.04
    runner = CliRunner()
    program = tmp_path / "program.csv"
    program.write_text("q1,q2,q3,q4,q5,q6\n" + "\n".join(",".join(f"{math.degrees(v):.9f}" for v in row) for row in q) + "\n")
    printed = runner.invoke(main, ["compensate", str(moved), "--program", str(program), "-o", str(tmp_path / "a.csv"),
                                   "--position-only"])
    assert printed.exit_code == 0, printed.output
    assert apart in " ".join(printed.output.split())
    forced = runner.invoke(main, ["compensate", str(moved), "--program", str(program), "-o", str(tmp_path / "m.csv"),
                                  "--position-only", "--tool", "marker"])
    assert forced.exit_code in (0, 1), forced.output
    assert apart not in " ".join(forced.output.split())
