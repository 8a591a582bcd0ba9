"""A simulated session written as ROS 1 and ROS 2 bags reads back as the same session as its C3D files, and
calibrates to the same robot; the latency is found; bad bags are one line naming the bag and the topic."""

from __future__ import annotations

import math
import shutil
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.reader import read_capture
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, sweep_profile, write_arm_session
from support import tcp_rms

pytest.importorskip("rosbags", reason="the optional extra 'ros' (rosbags) is not installed")

from calibrate.simulate.bag import sweep_progress, write_bag_session  # noqa: E402

LATENCY = 0.015
OPTIONS = ArmSimulationOptions(frames=240, rate=120.0, dwell=0.4, readings=True, validation_poses=4)


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """(sim, {"c3d": folder, "ros1": folder, "ros2": folder}) of one simulated UR5 session."""
    sim = simulate_arm(load_model("ur5"), np.random.default_rng(3), robot="ur5", options=OPTIONS, seed=3)
    root = tmp_path_factory.mktemp("bags")
    write_arm_session(sim, root / "c3d")
    for ros in (1, 2):
        write_bag_session(sim, root / f"ros{ros}", np.random.default_rng(30), ros=ros, latency=LATENCY, dwell=0.7, move=0.8)
    return sim, {name: root / name for name in ("c3d", "ros1", "ros2")}


def test_sweep_progress_is_the_simulators_profile_at_the_frames():
    for options in (OPTIONS, ArmSimulationOptions(frames=50, dwell=0.0)):
        frames = np.arange(options.frames)
        assert np.allclose(sweep_progress(options, frames), sweep_profile(options), atol=1e-12, rtol=0)


@pytest.mark.parametrize("ros", [1, 2])
def test_bag_session_reads_back_the_markers_readings_latency_and_poses(sessions, ros):
    sim, folders = sessions
    session = load_arm_session(folders[f"ros{ros}"])
    for sweep in session.sweeps:
        capture = read_capture(sweep.source)
        latency = float(next(w for w in capture.warnings if "estimated" in w).split("markers ")[1].split(" ms")[0]) * 1e-3
        assert abs(latency - LATENCY) < 2e-3, (sweep.joint, latency)
        original = sim.captures[sim.sweep_file(sweep.joint)].positions
        first = next(k for k in range(3) if np.allclose(original[k], capture.positions[0], atol=1e-12))
        assert np.allclose(original[first:first + capture.n_frames], capture.positions, atol=1e-12)  # the same samples
        t = (first + np.arange(capture.n_frames)) / OPTIONS.rate
        true = sim.home[sweep.joint] + (sim.sweep_ends[sweep.joint] - sim.home[sweep.joint]) * sweep_progress(
            OPTIONS, t * OPTIONS.rate)
        assert np.max(np.abs(capture.analog(f"q{sweep.joint + 1}").samples - true)) < math.radians(0.1)
        assert sweep.end == pytest.approx(sim.sweep_ends[sweep.joint], abs=1e-9)       # read at the final rest
    assert np.allclose(session.validation.poses, sim.validation_poses, atol=1e-9)     # the stops' medians


def test_bag_sessions_calibrate_to_the_c3d_sessions_result(sessions):
    sim, folders = sessions
    errors = {name: tcp_rms(sim, calibrate_arm(load_arm_session(folder))) for name, folder in folders.items()}
    for ros in ("ros1", "ros2"):
        assert errors[ros] <= 1.1 * errors["c3d"], errors
    assert errors["c3d"] < 0.5e-3, errors


def _one_line_refusal(result, *pieces):
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    for piece in pieces:
        assert piece in lines[0], (piece, lines[0])


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A short session of ROS 1 bags written by ``calibrate simulate arm --bag ros1``."""
    from cli import main

    folder = tmp_path_factory.mktemp("small") / "s"
    done = CliRunner().invoke(main, ["simulate", "arm", "melfa_rv2a", "--bag", "ros1", "--frames", "60", "--rate", "120",
                                     "--validation-poses", "2", "--latency-ms", "20", "-o", str(folder)])
    assert done.exit_code == 0, done.output
    return folder


def _edited(small, tmp_path, old="", new=""):
    folder = tmp_path / "session"
    shutil.copytree(small, folder)
    text = (folder / "session.toml").read_text()
    assert old in text
    (folder / "session.toml").write_text(text.replace(old, new, 1))
    return folder


def test_bad_bag_sessions_exit_1_with_one_line_naming_the_bag_and_topic(small, tmp_path, monkeypatch):
    from cli import main

    def refused(folder, *pieces):
        _one_line_refusal(CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")]), *pieces)

    refused(_edited(small, tmp_path / "a", 'joint_states = "/joint_states"', 'joint_states = "/robot/joint_states"'),
            "joint1.bag", "topic /robot/joint_states: not in the bag")
    refused(_edited(small, tmp_path / "b", 'joint_states = "/joint_states"',
                    'joint_states = "/joint_states"\njoints = ["j1", "j2", "elbow", "j4", "j5", "j6"]'),
            "joint1.bag", "topic /joint_states: no joint 'elbow'")
    refused(_edited(small, tmp_path / "c", 'latency_ms = "estimate"', 'latency_ms = 20.0\nstill_s = 5.0'),
            "validation.bag", "topic /joint_states: no still window")
    folder = _edited(small, tmp_path / "d")
    data = (folder / "joint1.bag").read_bytes()
    (folder / "joint1.bag").write_bytes(data[:len(data) // 3])
    refused(folder, "joint1.bag", "a corrupt or truncated")
    assert not (tmp_path / "out").exists()
    folder = _edited(small, tmp_path / "e")
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)       # as without the extra
    refused(folder, "joint1.bag", "pip install 'mocap-calibrate[ros]'")


def test_a_damaged_bag_is_named_under_its_own_sweep(small, tmp_path):
    """The sweeps of one declaration share an estimated latency, so sweep 1's read reads joint3.bag too: a
    truncated joint3.bag was reported under 'sweep 1'."""
    from cli import main

    folder = _edited(small, tmp_path / "f")
    assert 'latency_ms = "estimate"' in (folder / "session.toml").read_text()
    data = (folder / "joint3.bag").read_bytes()
    (folder / "joint3.bag").write_bytes(data[:len(data) // 2])
    result = CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")])
    _one_line_refusal(result, "session.toml: sweep 3: capture: ", "joint3.bag: cannot be read as a ROS bag",
                      "a corrupt or truncated file")
    assert not (tmp_path / "out").exists()


def test_simulate_arm_bags_load_and_inspect(small):
    from cli import main

    session = load_arm_session(small)
    assert [s.capture.name for s in session.sweeps] == [f"joint{k}.bag" for k in range(1, 7)]
    assert session.validation.poses.shape == (2, 6)
    shown = CliRunner().invoke(main, ["inspect", str(small / "joint1.bag")])
    assert shown.exit_code == 0 and "ROS 1 bag, 14 topics" in shown.output and "[bags.joint1]" in shown.output


def test_the_documented_ros2_rigid_body_declaration_calibrates(tmp_path):
    """docs/bags.md's UR5 under ROS 2: bags of a rigid body on the flange as vrpn_mocap publishes it (its pose at
    120 Hz, 15 ms late), joint states at 100 Hz in ur_robot_driver's order, read by the documented declaration."""
    import tomllib

    from calibrate.simulate.bag import write_body_bags
    from support import readme_block

    block = readme_block("# session.toml of a UR5 under ROS 2 with a mocap rigid body")
    doc = tomllib.loads(block)
    tip = np.array(doc["bags"]["cell"]["markers"]["TIP"]["point"]) * 1e-3
    options = ArmSimulationOptions(frames=240, rate=120.0, dwell=0.4, validation_poses=4, noise=0.2e-3)
    sim = simulate_arm(load_model("ur5"), np.random.default_rng(5), robot="ur5", options=options,
                       home=np.radians(doc["home"]), seed=5)
    driver = ["shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint", "shoulder_pan_joint"]
    write_body_bags(sim, tmp_path, np.random.default_rng(6), topic="/vrpn_mocap/tool/pose", tool_point=tip, ros=2,
                    latency=LATENCY, joint_order=driver, dwell=0.7, move=0.8, body_noise=0.15)   # 1.3 mrad
    (tmp_path / "session.toml").write_text(block)
    session = load_arm_session(tmp_path)
    note = next(w for w in read_capture(session.sweeps[0].source).warnings if "estimated" in w)
    assert abs(float(note.split("markers ")[1].split(" ms")[0]) * 1e-3 - LATENCY) < 2e-3, note
    calibration = calibrate_arm(session)
    # the points share the body's orientation noise, which the marker noise model does not know: over seeds 5-7
    # the verdict was ok twice and suspect once (joint 1 "0.010 deg off home" during joint 2's sweep)
    assert calibration.verdict.status != "failed", calibration.verdict
    assert tcp_rms(sim, calibration) < 0.3e-3
    assert np.allclose(session.validation.poses, sim.validation_poses, atol=1e-9)


def test_a_plans_own_frames_and_starts_per_sweep_are_written_as_the_simulator_moved(tmp_path):
    """A plan's sweeps (ArmSimulationOptions.sweep_frames and sweep_starts) as a ROS 2 bag: each sweep's readings
    are the simulator's at its own frames from its own start (the writer took every sweep as options.frames long,
    from home, and ran past the shorter captures: IndexError)."""
    nominal = load_model("ur5")
    home = np.zeros(6) if nominal.home is None else nominal.home
    frames = (120, 90, 150, 120, 100, 120)
    options = ArmSimulationOptions(frames=120, rate=120.0, sweep_frames=frames, sweep_starts=tuple(home - 0.2))
    sim = simulate_arm(nominal, np.random.default_rng(4), robot="ur5", home=home, options=options, seed=4)
    write_bag_session(sim, tmp_path / "b", np.random.default_rng(40), ros=2, latency=0.0, joint_rate=120.0,
                      latency_ms=0.0)
    session = load_arm_session(tmp_path / "b")
    for sweep in session.sweeps:
        capture = read_capture(sweep.source)
        expected = sim.sweep_readings(sweep.joint)
        assert capture.n_frames == frames[sweep.joint] == len(expected)
        assert np.max(np.abs(capture.analog(f"q{sweep.joint + 1}").samples - expected[:, sweep.joint])) < 1e-9


def test_a_sweep_naming_its_bag_by_a_list_is_refused_in_one_line(small, tmp_path):
    from cli import main

    folder = _edited(small, tmp_path / "g", 'bag = "mocap"', 'bag = ["mocap"]')
    _one_line_refusal(CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")]),
                      "sweep 1: bag: expected the name of a [bags.<name>] declaration")
