"""session.toml's declarations for the pipeline: start, length_unit, coupling, continuous joints, static poses.

Sessions are written in the test; C3D captures are empty files where loading does not read them
(only pose sets whose readings travel in the capture are read when a session is loaded).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from conftest import REPO

from calibrate.errors import SessionError
from calibrate.io.c3d import write_c3d
from calibrate.io.capture import AnalogChannel, Capture
from calibrate.io.session import load_arm_session, session_toml_text

MELFA_HOME = "home = [-41.0, 64.0, 74.0, 14.0, -6.0, -3.0]\n"


def _sweeps(n=6, ends=(125.0, 2.0, 150.0, 160.0, 80.0, 155.0), extra=""):
    return "".join(f'\n[[sweep]]\njoint = {k + 1}\ncapture = "joint{k + 1}.c3d"\nend = {ends[k]}\n' + extra for k in range(n))


def _folder(tmp_path, text, files=("joint1.c3d", "joint2.c3d", "joint3.c3d", "joint4.c3d", "joint5.c3d", "joint6.c3d")):
    for name in files:
        (tmp_path / name).write_bytes(b"")
    (tmp_path / "session.toml").write_text(text)
    return tmp_path


@pytest.mark.parametrize("sample", ["rv2a", "ur5"])
def test_samples_load_as_before_and_render_to_the_same_bytes(sample):
    path = REPO / "samples" / sample / "session.toml"
    text = path.read_text(encoding="utf-8")
    doc = tomllib.loads(text)
    rendered = session_toml_text(robot=doc["robot"], home=doc["home"], tcp_marker=doc["tcp_marker"],
                                 sweeps=[(s["joint"], s["capture"], s["end"]) for s in doc["sweep"]],
                                 validation=(doc["validation"]["capture"], doc["validation"]["poses"]),
                                 comment=text.splitlines()[0][2:])
    assert rendered == text
    session = load_arm_session(path)
    np.testing.assert_array_equal(session.home, np.radians(doc["home"]))
    assert [(s.joint, s.start, s.end) for s in session.sweeps] == [
        (k, session.home[k], math.radians(s["end"])) for k, s in enumerate(doc["sweep"])]
    assert all(s.table is None and s.source == s.capture for s in session.sweeps)
    np.testing.assert_array_equal(session.validation.poses, np.radians(doc["validation"]["poses"]))
    assert session.validation.tcp_marker == "TCP" and session.validation.markers == {}
    assert (session.length_unit, session.coupling, session.continuous, session.poses, session.warnings) == \
        ("m", None, frozenset(), (), ())


def test_sweep_start_defaults_to_home_and_may_be_declared(tmp_path):
    text = 'robot = "melfa_rv2a"\n' + MELFA_HOME + _sweeps().replace("end = 2.0", "start = 80.0\nend = 2.0")
    session = load_arm_session(_folder(tmp_path, text))
    assert session.sweeps[0].start == pytest.approx(math.radians(-41.0))
    assert session.sweeps[1].start == pytest.approx(math.radians(80.0)) and session.sweeps[1].end == pytest.approx(
        math.radians(2.0))


def test_prismatic_readings_follow_the_session_length_unit(tmp_path):
    text = ('robot = "stanford_arm"\nlength_unit = "mm"\nhome = [10.0, 60.0, 450.0, 20.0, 40.0, 10.0]\n'
            + _sweeps(ends=(100.0, 120.0, 800.0, 90.0, 100.0, 90.0)).replace("end = 800.0", "start = 400.0\nend = 800.0")
            + '\n[validation]\ncapture = "validation.c3d"\nreadings = [[0, 0, 350.0, 0, 0, 0]]\n')
    # one frame for the one pose: the loader counts the frames of a capture with inline readings
    write_c3d(Capture(labels=("TCP",), positions=np.zeros((1, 1, 3)), rate=10.0), tmp_path / "validation.c3d")
    session = load_arm_session(_folder(tmp_path, text))
    assert session.home[2] == pytest.approx(0.45) and session.home[0] == pytest.approx(math.radians(10.0))
    sweep = session.sweep_for(2)
    assert (sweep.start, sweep.end) == pytest.approx((0.4, 0.8))
    assert session.validation.poses[0, 2] == pytest.approx(0.35)


def test_session_coupling_in_si_with_ratios_to_identify(tmp_path):
    # stanford arm: joint 3 (prismatic, mm) coupled to joint 2 (revolute, deg) at 0.5 mm per deg
    matrix = np.eye(6)
    matrix[2, 1] = 0.5
    matrix[1, 0] = -1.0
    text = ('robot = "stanford_arm"\nlength_unit = "mm"\nhome = [10.0, 60.0, 450.0, 20.0, 40.0, 10.0]\n' + _sweeps()
            + f"\n[coupling]\nmatrix = {matrix.tolist()}\noffset = [0, 90.0, 25.0, 0, 0, 0]\nidentify = true\n")
    coupling = load_arm_session(_folder(tmp_path, text)).coupling
    expected = np.eye(6)
    expected[2, 1] = 0.5 * 1e-3 / (math.pi / 180.0)  # m per rad
    expected[1, 0] = -1.0                              # rad per rad
    np.testing.assert_allclose(coupling.matrix, expected, rtol=1e-15, atol=0)
    np.testing.assert_allclose(coupling.offset, [0, math.pi / 2, 0.025, 0, 0, 0], rtol=1e-15)
    assert coupling.identify == ((1, 0), (2, 1)) and coupling.source.endswith("session.toml")
    q = np.random.default_rng(1).normal(size=(5, 6))
    np.testing.assert_allclose(coupling.readings(coupling.physical(q)), q, atol=1e-12)
    np.testing.assert_allclose(coupling.physical(np.zeros(6)), coupling.offset)
    listed = load_arm_session(_folder(tmp_path, text.replace("identify = true", "identify = [[3, 2]]"))).coupling
    assert listed.identify == ((2, 1),)


def test_robot_file_coupling_unless_the_session_declares_one(tmp_path):
    text = 'robot = "fanuc_lrmate200id"\nhome = [0, 0, 0, 0, -90, 0]\n' + _sweeps()
    coupling = load_arm_session(_folder(tmp_path, text)).coupling
    assert coupling.matrix[2, 1] == 1.0 and coupling.source.endswith("fanuc_lrmate200id.toml")
    session = load_arm_session(_folder(tmp_path, text + f"\n[coupling]\nmatrix = {np.eye(6).tolist()}\n"))
    np.testing.assert_array_equal(session.coupling.matrix, np.eye(6))
    assert session.coupling.source.endswith("session.toml") and session.model.coupling.matrix[2, 1] == 1.0


@pytest.mark.parametrize("coupling, message", [
    ("matrix = [[1, 0], [0, 1]]", "matrix: expected 6 rows of 6 numbers"),
    (f"matrix = {np.zeros((6, 6)).tolist()}", "matrix: singular"),
    (f"matrix = {np.eye(6).tolist()}\nidentify = true", "identify = true, but the matrix couples no joints"),
    (f"matrix = {np.eye(6).tolist()}\nidentify = [[3, 7]]", r"identify: expected \[row, column\] pairs of joint numbers 1..6"),
    (f"matrix = {np.eye(6).tolist()}\noffset = [1, 2]", "offset: expected 6 finite numbers"),
    ("offset = [0, 0, 0, 0, 0, 0]", "matrix: missing"),
])
def test_malformed_couplings_are_refused(tmp_path, coupling, message):
    text = 'robot = "melfa_rv2a"\n' + MELFA_HOME + _sweeps() + "\n[coupling]\n" + coupling + "\n"
    with pytest.raises(SessionError, match=message):
        load_arm_session(_folder(tmp_path, text))


def test_continuous_joints(tmp_path):
    base = 'robot = "stanford_arm"\nhome = [10.0, 60.0, 0.45, 20.0, 40.0, 10.0]\n'
    assert load_arm_session(_folder(tmp_path, base + 'continuous = [6, "j1"]\n' + _sweeps())).continuous == {0, 5}
    assert load_arm_session(_folder(tmp_path, base + "continuous = true\n" + _sweeps())).continuous == {0, 1, 3, 4, 5}
    with pytest.raises(SessionError, match=r"continuous: joint 3 \(j3\) is prismatic"):
        load_arm_session(_folder(tmp_path, base + "continuous = [3]\n" + _sweeps()))
    with pytest.raises(SessionError, match="continuous: expected a list of joints"):
        load_arm_session(_folder(tmp_path, base + 'continuous = "all"\n' + _sweeps()))


def _c3d_with_channels(path, poses_deg, channels=6):
    positions = np.random.default_rng(2).normal(size=(len(poses_deg), 2, 3))
    analogs = tuple(AnalogChannel(name=f"q{k + 1}", unit="deg", rate=10.0, samples=np.asarray(poses_deg)[:, k],
                                  label=f"q{k + 1}") for k in range(channels))
    write_c3d(Capture(labels=("TCP", "F6"), positions=positions, rate=10.0, analogs=analogs), path)


def test_static_poses_alone_from_a_c3d_with_channels_and_inline(tmp_path):
    poses_deg = [[0, 40, 80, 0, 10, 0], [20, 50, 90, 10, 20, 30], [-30, 60, 100, -20, 30, 60]]
    _c3d_with_channels(tmp_path / "poses.c3d", poses_deg)
    _c3d_with_channels(tmp_path / "again.c3d", poses_deg)      # a capture of its own: one file twice is refused
    text = ('robot = "melfa_rv2a"\ntcp_marker = "TCP"\n'
            '\n[[poses]]\ncapture = "poses.c3d"\n[poses.markers]\nlink6 = ["TCP", "F6"]\nlink0 = ["B1"]\n'
            f'\n[[poses]]\ncapture = "again.c3d"\nreadings = {poses_deg}\n')
    session = load_arm_session(_folder(tmp_path, text, files=()))
    assert session.sweeps == () and not session.home_declared
    np.testing.assert_allclose(np.degrees(session.home), [-41, 64, 74, 14, -6, -3])  # the robot file's home
    from_channels, inline = session.poses
    np.testing.assert_allclose(from_channels.poses, np.radians(poses_deg), atol=1e-6)  # C3D analogs are float32
    np.testing.assert_allclose(inline.poses, np.radians(poses_deg), rtol=1e-15)
    assert from_channels.markers == {6: ("TCP", "F6"), 0: ("B1",)} and inline.tcp_marker == "TCP"
    assert inline.markers == {} and from_channels.source == tmp_path / "poses.c3d" and inline.source == tmp_path / "again.c3d"


def test_static_pose_declarations_that_are_refused(tmp_path):
    _c3d_with_channels(tmp_path / "short.c3d", [[0] * 6], channels=5)
    cases = [
        ('[[poses]]\ncapture = "short.c3d"\ntcp_marker = "TCP"\n', r"poses 1: 'short.c3d' has no analog channel .* joint\(s\) 6"),
        ('[[poses]]\ncapture = "short.c3d"\nreadings = [[0, 0, 0, 0, 0, 0]]\n', "poses 1: expected \\[poses.markers\\]"),
        ('[[poses]]\ncapture = "short.c3d"\ntcp_marker = "TCP"\nreadings = [[0, 0, 0, 0, 0, 0]]\n[poses.markers]\n'
         'link2 = ["TCP"]\n', "the tcp_marker 'TCP' is listed on link2; the tool point is on the last link"),
        ('[[poses]]\ncapture = "short.c3d"\ntcp_marker = "T"\nreadings = [[0, 0]]\n', "readings\\[0\\]: expected 6 readings"),
        ('[[poses]]\ncapture = "short.c3d"\ntcp_marker = "T"\nreadings = []\n', "readings: expected a list of poses"),
        ('[[poses]]\ncapture = "short.c3d"\ntcp_marker = "T"\ntable = "none"\n', "table: expected the name of a"),
        ('[[poses]]\ncapture = "short.c3d"\ntcp_marker = "T"\nreadings = [[0, 0, 0, 0, 0, 0]]\n[validation]\n'
         'capture = "short.c3d"\nposes = [[0, 0, 0, 0, 0, 0]]\nreadings = [[0, 0, 0, 0, 0, 0]]\n', "give the readings once"),
    ]
    for body, message in cases:
        with pytest.raises(SessionError, match=message):
            load_arm_session(_folder(tmp_path, 'robot = "melfa_rv2a"\n' + body, files=()))


def test_a_table_reading_beyond_any_robot_is_refused_naming_the_file(tmp_path):
    rows = "".join(f"1 {x} 0 0 {r}\n" for r, x in [(0, 1), (1e9, 2), (90, 3)])
    (tmp_path / "stops.txt").write_text(rows)
    layout = '\n[tables.t]\nrows = "stops"\nsweep_column = 1\nreading = 5\n[tables.t.markers]\nP = [2, 3, 4]\n'
    text = 'robot = "melfa_rv2a"\n' + MELFA_HOME + layout + '\n[[sweep]]\njoint = 1\ncapture = "stops.txt"\ntable = "t"\n'
    with pytest.raises(SessionError, match=r"sweep 1: capture 'stops.txt': joint 1's reading is 1e\+09 deg, beyond 36000"):
        load_arm_session(_folder(tmp_path, text, files=()))


def test_table_sweeps_take_start_and_end_from_their_readings(tmp_path):
    rows = "".join(f"{j} {x} 0 0 {r}\n" for j, r, x in [(1, 0, 1), (1, 45, 2), (1, 90, 3), (2, 10, 1), (2, 30, 2)])
    (tmp_path / "stops.txt").write_text(rows)
    layout = '\n[tables.t]\nrows = "stops"\nsweep_column = 1\nreading = 5\n[tables.t.markers]\nP = [2, 3, 4]\n'
    sweeps = "".join(f'\n[[sweep]]\njoint = {k}\ncapture = "stops.txt"\ntable = "t"\n' for k in (1, 2))
    text = 'robot = "melfa_rv2a"\n' + MELFA_HOME + layout + sweeps
    session = load_arm_session(_folder(tmp_path, text, files=()))
    assert [v for s in session.sweeps for v in (s.start, s.end)] == pytest.approx(
        [0, math.pi / 2, math.radians(10), math.radians(30)])
    assert session.sweeps[1].table.select == "2" and set(session.tables) == {"t"}
    agreeing = text.replace('table = "t"\n', 'table = "t"\nend = 90.0\n', 1)
    assert load_arm_session(_folder(tmp_path, agreeing, files=())).sweeps[0].end == pytest.approx(math.pi / 2)
    for old, new, message in [
        ('table = "t"\n', 'table = "t"\nend = 80.0\n', "sweep 1: end: 80 disagrees with the table's reading 90"),
        ('table = "t"\n', 'table = "t"\nselect = 7\n', "no row has 7 in the sweep column"),
        ('table = "t"\n', '', "sweep 1: capture: 'stops.txt' is a table; expected table = \"<name>\""),
        ('sweep_column = 1\n', '', "sweep 2: capture: sweeps 1 and 2 read the same rows of 'stops.txt'"),
    ]:
        with pytest.raises(SessionError, match=message):
            load_arm_session(_folder(tmp_path, text.replace(old, new, 1), files=()))


def test_robot_path_from_the_session_folder_first_then_the_working_directory(tmp_path, monkeypatch):
    melfa = (REPO / "robots" / "melfa_rv2a.toml").read_text()
    session_dir, elsewhere = tmp_path / "cell" / "s1", tmp_path / "elsewhere"
    (tmp_path / "cell" / "robots").mkdir(parents=True)
    session_dir.mkdir()
    elsewhere.mkdir()
    (tmp_path / "cell" / "robots" / "arm.toml").write_text(melfa.replace('name = "melfa_rv2a"', 'name = "in_cell"'))
    text = 'robot = "../robots/arm.toml"\n' + MELFA_HOME + _sweeps()
    monkeypatch.chdir(elsewhere)
    session = load_arm_session(_folder(session_dir, text))
    assert session.model.name == "in_cell" and session.warnings == ()
    (elsewhere / "robots").mkdir()  # now the working directory has one too: ../robots/arm.toml from elsewhere/x
    (elsewhere / "x").mkdir()
    monkeypatch.chdir(elsewhere / "x")
    (elsewhere / "robots" / "arm.toml").write_text(melfa.replace('name = "melfa_rv2a"', 'name = "in_cwd"'))
    session = load_arm_session(session_dir)
    assert session.model.name == "in_cell"
    assert session.warnings == ("robot file '../robots/arm.toml' exists in the session folder and in the working "
                                "directory; the session folder's is used",)
    (tmp_path / "cell" / "robots" / "arm.toml").unlink()
    assert load_arm_session(session_dir).model.name == "in_cwd"
    (elsewhere / "robots" / "arm.toml").unlink()
    with pytest.raises(SessionError, match="robot: robot file '../robots/arm.toml' does not exist in the session folder"):
        load_arm_session(session_dir)


def test_session_toml_text_renders_the_new_declarations_for_the_loader(tmp_path):
    (tmp_path / "stops.txt").write_text("1 0 0 0 0\n1 1 0 0 50\n2 0 1 0 -20\n2 0 2 0 20\n")
    (tmp_path / "poses.csv").write_text("x,y,z," + ",".join(f"j{k}" for k in range(1, 7)) + "\n1,2,3,0,40,80,0,10,0\n")
    text = session_toml_text(
        robot="melfa_rv2a", home=[-41.0, 64.0, 74.0, 14.0, -6.0, -3.0], length_unit="mm", continuous=[6],
        sweeps=[{"joint": 1, "capture": "stops.txt", "table": "cpa"}, {"joint": 2, "capture": "stops.txt", "table": "cpa",
                                                                      "select": 2}],
        tables={"cpa": {"rows": "stops", "sweep_column": 1, "reading": 5, "markers": {"P": [2, 3, 4]}},
                "posture": {"rows": "stops", "readings": "joint names", "markers": {"TCP": ["x", "y", "z"]}}},
        poses=[{"capture": "poses.csv", "table": "posture", "tcp_marker": "TCP", "markers": {"link6": ["TCP"]}}],
        coupling={"matrix": (np.eye(6) + np.eye(6, k=-1) * (np.arange(6) == 2)[:, None]).tolist(), "identify": [[3, 2]]},
        comment="rendered")     # J3 physical = J3 + J2: the entry to identify is a ratio the matrix declares
    assert text.startswith("# rendered\nrobot = \"melfa_rv2a\"\n")
    session = load_arm_session(_folder(tmp_path, text, files=()))
    assert [(s.joint, s.table.select) for s in session.sweeps] == [(0, "1"), (1, "2")]
    assert session.sweeps[0].end == pytest.approx(math.radians(50)) and session.continuous == {5}
    assert session.length_unit == "mm" and session.coupling.identify == ((2, 1),)
    np.testing.assert_allclose(session.poses[0].poses, np.radians([[0, 40, 80, 0, 10, 0]]), rtol=1e-15)
    assert session.poses[0].markers == {6: ("TCP",)} and session.tables["cpa"].stops
