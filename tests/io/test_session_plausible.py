"""Values of a session that parse but no session means, found by the second review of issue 31, each through
``calibrate arm`` as a user meets it: readings outside the joint limits (a warning naming the pose), a scale bar
1e12 mm long, a table's frame rate of 1e300 Hz, a capture date with a time, a rated payload of -3 kg, two markers
on one column, and the bound of a reading said in the session's own unit."""

from __future__ import annotations

import re
import shutil
import tomllib

import pytest
from click.testing import CliRunner
from conftest import REPO

from calibrate.io.session import load_arm_session
from cli import main

RV2A = REPO / "samples" / "rv2a"


def _rv2a(tmp_path, edit):
    folder = tmp_path / "rv2a"
    shutil.copytree(RV2A, folder)
    text = (folder / "session.toml").read_text()
    (folder / "session.toml").write_text(edit(text))
    return folder


def _arm(folder, tmp_path):
    return CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")])


def _shown(value: str) -> str:
    """How a message shows a TOML value: its repr, as a pattern."""
    return re.escape(repr(tomllib.loads(f"v = {value}")["v"]))


def _first_pose_j1(value: str):
    return lambda text: text.replace("[-28.394116172997,", f"[{value},", 1)


def test_a_held_out_reading_beyond_its_limit_is_a_warning_naming_the_pose(tmp_path):
    """-280 for -28 deg: the sample's j1 limits are [-43, 125] deg (the thesis' experimental ranges), so the pose is
    not refused, but the summary says which pose and joint, with the value and the limits in the session's unit."""
    result = _arm(_rv2a(tmp_path, _first_pose_j1("-280.0")), tmp_path)
    assert result.exit_code == 0, result.output
    flat = " ".join(result.output.split())
    assert re.search(r"warning: validation: pose 1: joint 1 \(j1\)'s reading is -280 deg, outside its limits "
                     r"\[-43, 125\] deg \(robot melfa_rv2a\)", flat), result.output
    document = (tmp_path / "out" / "calibration.json").read_text()
    assert "pose 1: joint 1 (j1)" in document                        # kept with the calibration's warnings
    good = _arm(_rv2a(tmp_path / "good", lambda text: text), tmp_path / "good")
    assert good.exit_code == 0 and "outside its limits" not in good.output


def test_limits_apply_to_the_physical_value_of_a_coupled_joint_and_not_to_a_continuous_one(tmp_path):
    """Through [coupling] (physical j1 = reading - 5 deg) a reading of 129 deg is 124 deg, inside [-43, 125]; one
    of -41 deg is -46 deg, outside beyond the 1.68 deg slack (1 % of the range), and named as the physical value;
    listed in 'continuous', j1 is not checked at all (its readings wrap)."""
    identity = ", ".join("[" + ", ".join("1" if i == j else "0" for j in range(6)) + "]" for i in range(6))
    coupling = f"\n[coupling]\nmatrix = [{identity}]\noffset = [-5, 0, 0, 0, 0, 0]\n"
    inside = load_arm_session(_rv2a(tmp_path / "a", lambda text: _first_pose_j1("129.0")(text) + coupling))
    # (the home's -41 deg is -46 deg through this coupling: outside too, warned of as "home: ..." since the home is
    # checked as the poses are; these assertions are about the poses)
    posed = lambda session: [w for w in session.warnings if not w.startswith("home:")]  # noqa: E731
    assert not [w for w in posed(inside) if "outside its limits" in w], inside.warnings
    assert [w for w in load_arm_session(_rv2a(tmp_path / "r", _first_pose_j1("129.0"))).warnings
            if w.startswith("validation: pose 1: joint 1 (j1)'s reading is 129 deg")]       # uncoupled: outside
    outside = load_arm_session(_rv2a(tmp_path / "b", lambda text: _first_pose_j1("-41.0")(text) + coupling))
    assert [w for w in posed(outside) if "outside its limits" in w] == [
        w for w in outside.warnings if w.startswith("validation: pose 1: joint 1 (j1)'s physical value (through the "
                                                    "coupling) is -46 deg, outside its limits [-43, 125] deg")]
    assert len(posed(outside)) == 1
    assert [w for w in outside.warnings if w.startswith("home: joint 1 (j1)'s physical value (through the coupling) "
                                                        "is -46 deg")]
    wraps = load_arm_session(_rv2a(tmp_path / "c", lambda text: _first_pose_j1("-280.0")(text).replace(
        'tcp_marker = "TCP"', 'tcp_marker = "TCP"\ncontinuous = [1]')))
    assert not [w for w in wraps.warnings if "outside its limits" in w]


def test_a_reading_just_past_a_limit_is_taken_as_on_it(tmp_path, realdata):
    """Controllers read a little past their limits: the real TIAGo postures hold torso readings of 0.35014 and
    0.350181 m against a limit of 0.35 m (within 1 % of the range, no warning); -44.6 deg against j1's -43 is
    within 1.68 deg, -44.8 beyond it."""
    from support import readme_block

    for path in sorted((realdata / "tiago_qualisys").glob("*.csv")):
        (tmp_path / path.name).symlink_to(path)
    (tmp_path / "session.toml").write_text(readme_block("# session.toml of tiago_qualisys"))
    assert not [w for w in load_arm_session(tmp_path, allow_outside=True).warnings if "outside its limits" in w]
    assert not [w for w in load_arm_session(_rv2a(tmp_path / "a", _first_pose_j1("-44.6"))).warnings
                if "outside its limits" in w]
    assert [w for w in load_arm_session(_rv2a(tmp_path / "b", _first_pose_j1("-44.8"))).warnings
            if "pose 1: joint 1 (j1)'s reading is -44.8 deg, outside" in w]


def test_a_static_pose_beyond_a_limit_in_a_rad_session_is_shown_in_rad(tmp_path):
    def edit(text):
        start = text.index("[validation]")
        rows = re.findall(r"\[([-0-9., ]+)\]", text[start:])
        rad = [[float(v) * 3.141592653589793 / 180 for v in row.split(",")] for row in rows]
        rad[2][1] = 2.0                                               # j2 limits: [2, 92] deg = [0.0349, 1.606] rad
        return (text[:start].replace('joint_units = "deg"', 'joint_units = "rad"').replace(
            "home = [-41.0, 64.0, 74.0, 14.0, -6.0, -3.0]", "home = [-0.7156, 1.117, 1.2915, 0.2443, -0.1047, -0.0524]")
            + '[[poses]]\ncapture = "validation.c3d"\nreadings = [' + ",\n".join(str(r) for r in rad)
            + ']\n[poses.markers]\nlink6 = ["TCP"]\n').replace("end = ", "end = 0.01 * ")
    folder = _rv2a(tmp_path, edit)
    text = (folder / "session.toml").read_text()
    text = re.sub(r"end = 0\.01 \* ([-0-9.]+)", lambda m: f"end = {float(m.group(1)) * 3.141592653589793 / 180!r}", text)
    (folder / "session.toml").write_text(text)
    session = load_arm_session(folder)
    assert any(re.search(r"poses 1: pose 3: joint 2 \(j2\)'s reading is 2 rad, outside its limits "
                         r"\[0\.0349\d*, 1\.60\d*\] rad", w) for w in session.warnings), session.warnings


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("home = [-41.0", "home = [1e300"), r"home: joint 1's reading is 1e\+300 deg, beyond 36000 deg "
                                                            r"\(100 turns\)"),
    (lambda t: t.replace('joint_units = "deg"', 'joint_units = "rad"').replace("home = [-41.0", "home = [1e300"),
     r"home: joint 1's reading is 1e\+300 rad, beyond 628\.319 rad \(100 turns\); expected a reading in the session's "
     r"units \(joint_units = \"rad\"\)"),
])
def test_a_reading_beyond_any_robot_is_shown_in_the_sessions_unit(tmp_path, edit, message):
    result = _arm(_rv2a(tmp_path, edit), tmp_path)
    assert result.exit_code == 1
    assert re.search(message, " ".join(result.output.split())), result.output
    assert ("deg" in result.output) == ("rad" not in message)      # one unit: the session's


def test_a_prismatic_reading_beyond_any_robot_is_shown_in_the_length_unit(tmp_path):
    folder = tmp_path / "slide"
    folder.mkdir()
    (folder / "slide.toml").write_text('name = "slide"\nlength_unit = "m"\n[[joint]]\nname = "s"\ntype = "prismatic"\n'
                                       'a = 0\nalpha = 0\nd = 0\ntheta = 0\nlimits = [0, 1]\n')
    (folder / "s.c3d").write_bytes(b"")
    (folder / "session.toml").write_text('robot = "slide.toml"\njoint_units = "rad"\nlength_unit = "mm"\nhome = [0]\n'
                                         '[[sweep]]\njoint = 1\ncapture = "s.c3d"\nend = 5e9\n')
    result = _arm(folder, tmp_path)
    assert result.exit_code == 1
    assert re.search(r"sweep 1: end: joint 1's reading is 5e\+09 mm, beyond 1e\+06 mm; expected a reading in the "
                     r"session's units \(length_unit = \"mm\"\)", " ".join(result.output.split())), result.output


@pytest.mark.parametrize("length, accepted", [("1e12", False), ("20000", False), ("10", False), ("1000.0", True)])
def test_a_scale_bar_length_outside_50_mm_to_10_m_is_refused_at_the_session(tmp_path, length, accepted):
    """1e12 mm wrote a calibration.json that report refused (every length scaled out of any workspace)."""
    bar = f'\n[scale_bar]\nmarkers = ["L1_A", "L1_B"]\nlength_mm = {length}\nstd_mm = 0.01\n'
    folder = _rv2a(tmp_path, lambda text: text.replace("[[sweep]]", bar + "\n[[sweep]]", 1))
    if accepted:
        load_arm_session(folder)
        return
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("earlier output")
    result = _arm(folder, tmp_path)
    assert result.exit_code == 1
    assert re.search(r"scale_bar: length_mm: expected the distance of the two markers in mm, 50 to 10000 mm .*found "
                     + _shown(length), " ".join(result.output.split())), result.output
    assert (tmp_path / "out" / "keep.txt").read_text() == "earlier output"


@pytest.mark.parametrize("value, found", [("12:30:00", r"a time \(12:30:00\)"),
                                          ("2024-05-06T12:30:00", r"a date and time \(2024-05-06T12:30:00\)"),
                                          ('"6 May 2024"', "'6 May 2024'"), ('"2024-13-01"', "'2024-13-01'")])
def test_capture_date_takes_a_date_only(tmp_path, value, found):
    folder = _rv2a(tmp_path, lambda text: text + f"\n[meta]\ncapture_date = {value}\n")
    result = _arm(folder, tmp_path)
    assert result.exit_code == 1
    assert re.search(r"meta: capture_date: expected the day of the capture, a date such as 2024-05-06 "
                     r"\(YYYY-MM-DD, no time\), found " + found, " ".join(result.output.split())), result.output


@pytest.mark.parametrize("value", ["2024-05-06", '"2024-05-06"'])
def test_capture_date_as_a_toml_date_or_its_text(tmp_path, value):
    assert load_arm_session(_rv2a(tmp_path, lambda text: text + f"\n[meta]\ncapture_date = {value}\n")
                            ).meta["capture_date"] == "2024-05-06"


@pytest.mark.parametrize("value, accepted", [("-3", False), ("0", False), ("1e300", False), ("20000", False),
                                             ("nan", False), ('"3"', False), ("3.0", True), ("2300", True)])
def test_a_rated_payload_is_a_positive_mass_up_to_ten_tonnes(tmp_path, value, accepted):
    """Read when the robot file is loaded, not only when a session declares a [payload]: -3 kg was accepted."""
    folder = _rv2a(tmp_path, lambda text: text.replace('robot = "melfa_rv2a"', 'robot = "robot.toml"'))
    robot = (REPO / "robots" / "melfa_rv2a.toml").read_text()
    (folder / "robot.toml").write_text(robot.replace("[[joint]]", f"rated_payload = {value}\n\n[[joint]]", 1))
    if accepted:
        load_arm_session(folder)
        return
    result = _arm(folder, tmp_path)
    assert result.exit_code == 1
    assert re.search(r"robot\.toml: rated_payload: expected the arm's rated payload in kg, a number in \(0, 10000\] "
                     r"\(the heaviest arms carry 2\.3 t\), found " + _shown(value),
                     " ".join(result.output.split())), result.output


@pytest.mark.parametrize("rate, accepted", [("1e300", False), ("1e-300", False), ("2e6", False), ("0.0005", False),
                                            ("100.0", True), ("0.001", True), ("1e6", True)])
def test_a_tables_frame_rate_is_bounded_as_a_c3d_files(tmp_path, rate, accepted):
    folder = tmp_path / "s"
    folder.mkdir()
    (folder / "p.csv").write_text("x,y,z,q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0,0,0,0,0,0\n")
    (folder / "session.toml").write_text(
        'robot = "melfa_rv2a"\n[tables.log]\nrate = ' + rate + '\nreadings = "joint names"\n'
        '[tables.log.markers]\nTCP = ["x", "y", "z"]\n[[poses]]\ncapture = "p.csv"\ntable = "log"\ntcp_marker = "TCP"\n')
    (folder / "p.csv").write_text("x,y,z,j1,j2,j3,j4,j5,j6\n0.1,0.2,0.3,0,10,60,0,0,0\n")
    if accepted:
        load_arm_session(folder)
        return
    result = _arm(folder, tmp_path)
    assert result.exit_code == 1
    assert re.search(r"tables\.log: rate: rows are frames, so the frame rate in Hz is required, 0\.001 to 1e\+06 Hz "
                     r"as for a C3D file .*found " + _shown(rate), " ".join(result.output.split())), result.output


@pytest.mark.parametrize("columns, message", [
    ('A = ["x", "y", "z"]\nB = ["x", "y2", "z2"]', r"column 1 \('x'\) is declared twice: marker 'A' x and marker 'B' x"),
    ('A = [1, 2, 3]\nB = ["z", "y2", "z2"]', r"column 3 \('z'\) is declared twice: marker 'A' z and marker 'B' x"),
    ('A = ["x", "y", "x"]', r"column 1 \('x'\) is declared twice: marker 'A' x and marker 'A' z"),
])
def test_two_coordinates_on_one_table_column_are_refused_naming_both(tmp_path, columns, message):
    folder = tmp_path / "s"
    folder.mkdir()
    (folder / "p.csv").write_text("x,y,z,y2,z2,j1,j2,j3,j4,j5,j6\n0.1,0.2,0.3,0.4,0.5,0,10,60,0,0,0\n")
    (folder / "session.toml").write_text(
        'robot = "melfa_rv2a"\n[tables.log]\nrows = "stops"\nreadings = "joint names"\n'
        f'[tables.log.markers]\n{columns}\n[[poses]]\ncapture = "p.csv"\ntable = "log"\ntcp_marker = "A"\n'
        '[poses.markers]\nlink6 = ["A"]\n')
    result = _arm(folder, tmp_path)
    assert result.exit_code == 1
    assert re.search(r"p\.csv: " + message + r"; expected each coordinate in a column of its own",
                     " ".join(result.output.split())), result.output


@pytest.mark.parametrize("offset, matrix_entry, key", [("1e300", "0", "offset"), ("0", "2000", "matrix")])
def test_a_session_coupling_beyond_a_thousand_is_refused(tmp_path, offset, matrix_entry, key):
    """An offset of 1e300 (rad) overflowed every physical joint value, and a ratio of 2000 is no coupling (a 1e300
    one is refused as singular); calibration.json's reader refuses both too."""
    rows = [[("1" if i == j else matrix_entry if (i, j) == (2, 1) else "0") for j in range(6)] for i in range(6)]
    matrix = "[" + ", ".join("[" + ", ".join(row) + "]" for row in rows) + "]"
    coupling = f"\n[coupling]\nmatrix = {matrix}\noffset = [{offset}, 0, 0, 0, 0, 0]\n"
    result = _arm(_rv2a(tmp_path, lambda text: text + coupling), tmp_path)
    assert result.exit_code == 1
    assert re.search(rf"coupling: {key}: beyond \+-1000 \(rad or m, SI, once in the file's units\)",
                     " ".join(result.output.split())), result.output
