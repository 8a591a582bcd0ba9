"""Static poses ([[poses]]) in calibrate arm: alone, with sweeps, faulty, and held out by calibrate validate.

The truth is the simulator's own robot (``sim.true_chain`` at ``sim.base``), never a table the
code under test derived; the TCP error is measured over random configurations of that robot.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from support import UR5_HOME, tcp_rms

from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.c3d import write_c3d
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, simulate_poses, write_arm_session
from cli import main


def _simulation(seed, *, noise=0.1e-3, frames=50):
    return simulate_arm(load_model("ur5"), np.random.default_rng(seed), robot="ur5", home=UR5_HOME, seed=seed,
                        options=ArmSimulationOptions(frames=frames, noise=noise, markers_per_link=1, last_link_markers=2,
                                                     readings=True))


def _poses_block(markers: dict, capture="poses.c3d", readings=None) -> str:
    by_link: dict[int, list[str]] = {}
    for label, link in markers.items():
        by_link.setdefault(link, []).append(label)
    text = f'\n[[poses]]\ncapture = "{capture}"\n'
    if readings is not None:
        text += "readings = [" + ", ".join("[" + ", ".join(repr(float(v)) for v in pose) + "]" for pose in readings) + "]\n"
    text += "[poses.markers]\n" + "".join(f"link{link} = {json.dumps(sorted(labels))}\n"
                                          for link, labels in sorted(by_link.items()))
    return text


def _session(folder, sim, capture, *, sweeps: bool, markers=None, inline=None):
    """A session folder: the sweeps of ``sim`` (or none) and one [[poses]] set of ``capture``."""
    folder.mkdir(parents=True, exist_ok=True)
    write_c3d(capture, folder / "poses.c3d")
    if sweeps:
        write_arm_session(sim, folder / "sweeps")
        for path in (folder / "sweeps").iterdir():
            path.rename(folder / path.name)
        head = (folder / "session.toml").read_text()
    else:
        head = 'robot = "ur5"\njoint_units = "deg"\ntcp_marker = "TCP"\n'
    (folder / "session.toml").write_text(head + _poses_block(markers or sim.marker_links, readings=inline))
    return load_arm_session(folder)


def test_poses_alone_noise_free_is_exact(tmp_path):
    """Exact readings (inline, degrees as doubles) and an exact in-memory capture: the true robot to 1e-9 m."""
    sim = _simulation(3, noise=0.0)
    capture, q = simulate_poses(sim, 40, np.random.default_rng(4))
    session = _session(tmp_path, sim, capture, sweeps=False, inline=np.degrees(q))
    calibration = calibrate_arm(session, captures={"poses.c3d": capture})
    assert calibration.method == "poses" and calibration.axes == ()
    assert tcp_rms(sim, calibration) < 1e-9
    assert calibration.verdict.status == "ok"


def test_poses_alone_accuracy_matches_its_covariance_over_seeds(tmp_path):
    """Over seeds, the TCP error is what the fit's own covariance predicts (and far below the nominal's)."""
    ratios, errors = [], []
    for seed in range(4):
        sim = _simulation(seed)
        capture, _ = simulate_poses(sim, 60, np.random.default_rng(100 + seed))
        calibration = calibrate_arm(_session(tmp_path / str(seed), sim, capture, sweeps=False))
        q = sim.true_chain.random_configurations(400, np.random.default_rng(9))
        predicted = np.sqrt(np.einsum("mii->m", calibration.tool_covariance(q)).mean())
        errors.append(tcp_rms(sim, calibration))
        ratios.append(errors[-1] / predicted)
        assert calibration.verdict.status == "ok", calibration.verdict.reasons
        status = [value for row in calibration.status for value in row.values()]
        assert "undetermined" not in status  # a UR5 seen at random poses: every non-gauge parameter is determined
    assert max(errors) < 0.1e-3
    assert 0.6 < math.sqrt(np.mean(np.square(ratios))) < 1.6


def test_sweeps_and_poses_beat_sweeps_alone(tmp_path):
    """The same sweeps with 40 static poses as extra frame groups: a smaller TCP error on average over seeds."""
    both, alone = [], []
    for seed in range(3):
        sim = _simulation(seed, frames=30)
        capture, _ = simulate_poses(sim, 40, np.random.default_rng(100 + seed))
        session = _session(tmp_path / str(seed), sim, capture, sweeps=True)
        captures = dict(sim.captures, **{"poses.c3d": capture})   # in memory: the reader is tested elsewhere
        with_poses = calibrate_arm(session, captures=captures)
        assert with_poses.method == "fused+refine" and with_poses.poses is not None
        assert with_poses.poses.residuals[0].samples > 0.99 * 40 * len(sim.marker_links)
        assert with_poses.refinement.samples > sum(c.n_frames for c in sim.captures.values()) * 2
        both.append(tcp_rms(sim, with_poses))
        alone.append(tcp_rms(sim, calibrate_arm(dataclasses.replace(session, poses=()), captures=captures)))
    assert np.mean(both) < 0.9 * np.mean(alone), (both, alone)


def _faulty(tmp_path, fault):
    sim = _simulation(0)
    capture, _ = simulate_poses(sim, 60, np.random.default_rng(100))
    markers = dict(sim.marker_links)
    if fault == "reading":  # joint 2 read 5 deg off in pose 7
        analogs = list(capture.analogs)
        samples = analogs[1].samples.copy()
        samples[6] += 5.0
        analogs[1] = dataclasses.replace(analogs[1], samples=samples)
        capture = dataclasses.replace(capture, analogs=tuple(analogs))
    else:  # the marker of link 5 declared on link 6
        markers["L5_A"] = 6
    return sim, _session(tmp_path, sim, capture, sweeps=False, markers=markers)


def test_a_wrong_reading_in_one_pose_is_flagged_and_left_out(tmp_path):
    sim, session = _faulty(tmp_path, "reading")
    calibration = calibrate_arm(session)
    assert calibration.verdict.status == "suspect"
    reason = next(r for r in calibration.verdict.reasons if "pose 7:" in r)
    assert "a wrong reading of joint 2" in reason
    flagged = [item for item in calibration.poses.flagged if item.get("pose") == 7]
    assert flagged and len(flagged[0]["markers"]) >= 5
    assert tcp_rms(sim, calibration) < 0.1e-3   # left out, not absorbed


def test_a_marker_on_the_wrong_link_fails_the_run_by_name(tmp_path):
    _, session = _faulty(tmp_path / "s", "link")
    result = CliRunner().invoke(main, ["arm", str(tmp_path / "s"), "-o", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 3, result.output   # failed: written for inspection
    document = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert document["verdict"]["status"] == "failed"
    assert any("'L5_A'" in reason and "not on one rigid link" in reason for reason in document["verdict"]["reasons"])
    assert any("marker 'L5_A' contradict" in reason for reason in document["verdict"]["reasons"])


def test_cli_poses_alone_then_validate_held_out_poses(tmp_path):
    sim = _simulation(1)
    capture, _ = simulate_poses(sim, 50, np.random.default_rng(11))
    _session(tmp_path / "train", sim, capture, sweeps=False)
    runner = CliRunner()
    result = runner.invoke(main, ["arm", str(tmp_path / "train"), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert "from 0 sweeps and 50 static poses" in result.output and "axis fits: none (no sweeps" in result.output
    assert "residuals per pose set" in result.output
    document = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert document["method"] == "poses" and document["axes"] == [] and document["poses"]["alone"] is True
    assert {entry["role"] for entry in document["inputs"]} >= {"session", "poses"}
    import jsonschema

    from calibrate.io.schemas import json_schema

    jsonschema.Draft202012Validator(json_schema("calibration")).validate(document)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    jsonschema.Draft202012Validator(json_schema("report")).validate(report)
    assert report["poses_mm"]["residuals"][0]["poses"] == 50
    page = (tmp_path / "out" / "report.html").read_text()
    assert "<h2>Static poses</h2>" in page and "none: no sweeps" in page
    # held-out static poses of the same robot, declared as [[poses]] of another session
    held, _ = simulate_poses(sim, 20, np.random.default_rng(12))
    _session(tmp_path / "held", sim, held, sweeps=False)
    check = runner.invoke(main, ["validate", str(tmp_path / "out"), "--poses", str(tmp_path / "held"), "--tol-mm", "1",
                                 "--json"])
    assert check.exit_code == 0, check.output
    poses = json.loads(check.output)["poses"]
    assert poses["tcp"]["poses"] == 20 and 0.0 < poses["tcp"]["rms_mm"] < 0.6
    assert set(poses["markers_mm"]) == set(sim.marker_links)
    # independent truth: the simulated marker noise alone, 0.1 mm per coordinate, leaves about sqrt(3) x 0.1 mm
    assert all(0.1 < m["rms"] < 0.35 for m in poses["markers_mm"].values())
    strict = runner.invoke(main, ["validate", str(tmp_path / "out"), "--poses", str(tmp_path / "held"),
                                  "--tol-mm", "0.05"])
    assert strict.exit_code == 3 and "marker TCP" in strict.output and "fails: marker 'L" in strict.output
    assert poses["held_out"] is True and poses["fitted_captures"] == []
    assert "held out: no capture checked is one the calibration fitted" in strict.output
    # the training session itself: the same check says its poses are no held-out set (issue 29, item 5)
    seen = runner.invoke(main, ["validate", str(tmp_path / "out"), "--poses", str(tmp_path / "train"), "--json"])
    assert seen.exit_code == 0, seen.output
    trained = json.loads(seen.output)["poses"]
    assert trained["held_out"] is False and trained["fitted_captures"] == [next(e["file"] for e in document["inputs"] if e["role"] == "poses")]
    jsonschema.Draft202012Validator(json_schema("validation")).validate(json.loads(seen.output))
    text = runner.invoke(main, ["validate", str(tmp_path / "out"), "--poses", str(tmp_path / "train")]).output
    assert "not held out: the calibration fitted" in text and "in-sample, not a prediction" in text


def test_coupled_readings_of_poses_go_through_the_coupling(tmp_path):
    """Readings of a FANUC-type controller (J3 reading = J3 - J2 physical): declared, the fit is as good as uncoupled."""
    sim = _simulation(2, noise=0.05e-3)
    capture, q = simulate_poses(sim, 40, np.random.default_rng(5))
    readings = q.copy()
    readings[:, 2] = q[:, 2] - q[:, 1]
    coupling = "\n[coupling]\nmatrix = [" + ", ".join(
        str([1 if i == j or (i, j) == (2, 1) else 0 for j in range(6)]) for i in range(6)) + "]\n"
    session = _session(tmp_path / "c", sim, capture, sweeps=False, inline=np.degrees(readings))
    (tmp_path / "c" / "session.toml").write_text((tmp_path / "c" / "session.toml").read_text() + coupling)
    coupled = calibrate_arm(load_arm_session(tmp_path / "c"), captures={"poses.c3d": capture})
    assert tcp_rms(sim, coupled) < 0.05e-3 and coupled.verdict.status == "ok"
    ignored = calibrate_arm(session, captures={"poses.c3d": capture})   # the same readings taken as physical
    assert ignored.verdict.status == "failed"


@pytest.mark.parametrize("declared, message", [
    ({"NOPE": 6}, "no marker 'NOPE' in the capture"),
])
def test_a_pose_set_naming_a_missing_marker_is_refused(tmp_path, declared, message):
    sim = _simulation(0)
    capture, _ = simulate_poses(sim, 10, np.random.default_rng(1))
    session = _session(tmp_path, sim, capture, sweeps=False, markers=dict(sim.marker_links, **declared))
    with pytest.raises(ValueError, match=message):
        calibrate_arm(session)
