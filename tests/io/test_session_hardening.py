"""Issue 17, items 3 and 7: odd session and robot files are refused with what was expected and found,
paths from session files stay inside the session folder unless allowed, and no message quotes a file."""

from __future__ import annotations

import os

import pytest
from click.testing import CliRunner
from conftest import REPO

from calibrate.errors import CalibrationError, SessionError
from calibrate.io.session import load_arm_session, load_hand_session
from cli import main

SECRET = "s3cr3t-Pa55w0rd"
MELFA = 'robot = "melfa_rv2a"\nhome = [-41.0, 64.0, 74.0, 14.0, -6.0, -3.0]\n'
SWEEPS = "".join(f'\n[[sweep]]\njoint = {k}\ncapture = "joint{k}.c3d"\nend = 100.0\n' for k in range(1, 7))


def _session(folder, text, captures=True):
    folder.mkdir(parents=True, exist_ok=True)
    if captures:
        for k in range(1, 7):
            (folder / f"joint{k}.c3d").write_bytes(b"")
    (folder / "session.toml").write_text(text)
    return folder


def _refused(folder, message, **options):
    with pytest.raises(SessionError, match=message) as info:
        load_arm_session(folder, **options)
    assert isinstance(info.value, CalibrationError) and isinstance(info.value, ValueError)
    return str(info.value)


@pytest.mark.parametrize("addition, message", [
    ("markers = 5\n", r"markers: expected a table link0..link6 = \[marker labels\], found 5"),
    ('[markers]\n"link²" = ["L1_A"]\n', "markers: link²: expected link0..link6"),
    ('[markers]\nlink2 = ["A"]\nlink3 = ["A"]\n', "markers: link3: marker 'A' is already on link2"),
    ('tcp_marker = "TCP"\n[markers]\nlink1 = ["TCP"]\n', "the tcp_marker 'TCP' is listed on link1"),
    ("tcp_marker = 3\n", "tcp_marker: expected a marker label, found 3"),
    ("sweep = 3\n", "sweep: expected one \\[\\[sweep\\]\\] table per joint, found 3"),
    ("tables = 1\n", r"tables: expected \[tables.<name>\] declarations, found 1"),
    ("length_unit = \"km\"\n", "length_unit: expected 'm', 'cm' or 'mm'"),
])
def test_session_values_of_the_wrong_type_are_refused(tmp_path, addition, message):
    top, _, table = addition.partition("[")
    text = (MELFA + top + SWEEPS + ("\n[" + table if table else "")) if "sweep = 3" not in addition else \
        MELFA + addition
    _refused(_session(tmp_path, text), message)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("home = [-41.0", "home = [1e300"), r"home: joint 1's reading is 1e\+300 deg, beyond 36000 deg"),
    (lambda t: t.replace("end = 100.0", "end = -1e20", 1), r"sweep 1: end: joint 1's reading is -1e\+20 deg"),
    (lambda t: t.replace("end = 100.0", "start = 36001\nend = 100.0", 1), r"sweep 1: start: .* 36001 deg"),
])
def test_readings_beyond_any_robot_are_refused_with_the_number_short(tmp_path, edit, message):
    """A reading of 1e300 (a typing or unit error) used to reach the fits and come back 300 digits long."""
    text = _refused(_session(tmp_path, edit(MELFA + SWEEPS)), message)
    assert len(text) < 300


def test_root_and_tip_must_be_link_names(tmp_path):
    _refused(_session(tmp_path, 'root = [1]\n' + MELFA + SWEEPS), r"root: expected a link name, found \[1\]")
    _refused(_session(tmp_path, 'robot = "ur5"\ntip = ""\nhome = [0, 0, 0, 0, 0, 0]\n' + SWEEPS),
             "tip: expected a link name, found ''")


@pytest.mark.parametrize("dh, message", [
    ("length_unit = []\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"length_unit: expected one of m, mm, cm, found \[\]"),
    ("joint = [1, 2]\n", r"joint 1: expected a \[\[joint\]\] table with a, alpha, d, theta, found 1"),
    ("[[joint]]\nname = 7\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", "name: expected a joint name, found 7"),
    ("[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\nlimits = 'wide'\n", r"limits: expected \[lower, upper\]"),
    ("[tool]\npoint = [1, 2]\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"\[tool\] point: expected \[x, y, z\]"),
    ("tool = 3\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"\[tool\]: expected a table with only 'point', found 3"),
    ("[base]\nxyz = [0, 0]\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", r"\[base\] xyz: expected \[x, y, z\]"),
    ("name = 4\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\n", "name: expected a string, found 4"),
    ("[[joint]]\nname = 'j'\na = 0\nalpha = 0\nd = 0\ntheta = 0\n[[joint]]\nname = 'j'\na = 0\nalpha = 0\nd = 0\n"
     "theta = 0\n", "joint name.* j used twice"),
])
def test_dh_tables_of_the_wrong_type_are_refused_through_the_session(tmp_path, dh, message):
    (tmp_path / "arm.toml").write_text(dh)
    text = 'robot = "arm.toml"\nhome = [0.0]\n[[sweep]]\njoint = 1\ncapture = "joint1.c3d"\nend = 10.0\n'
    found = _refused(_session(tmp_path, text), "robot: .*arm.toml: .*" + message)
    assert "session.toml: robot:" in found


def test_a_robot_path_that_is_a_directory_or_not_a_file(tmp_path):
    (tmp_path / "arm.toml").mkdir()
    text = 'robot = "arm.toml"\nhome = [0.0]\n[[sweep]]\njoint = 1\ncapture = "joint1.c3d"\nend = 10.0\n'
    _refused(_session(tmp_path, text), r"arm.toml: is a directory, not a file; expected a DH table")
    os.symlink("/dev/zero", tmp_path / "zero.urdf")
    _refused(_session(tmp_path, text.replace("arm.toml", "zero.urdf")), "zero.urdf: is a character device, not a regular file")


def _special(tmp_path, kind):
    """A path of the given kind inside ``tmp_path``, named joint3.c3d."""
    target = tmp_path / "joint3.c3d"
    target.unlink(missing_ok=True)
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "directory":
        target.mkdir()
    elif kind == "loop":
        os.symlink(tmp_path / "joint3.c3d", target)
    elif kind == "device":
        os.symlink("/dev/zero", target)
    elif kind == "dangling":
        os.symlink(tmp_path / "gone.c3d", target)
    return target


@pytest.mark.parametrize("kind, message", [
    ("fifo", "file 'joint3.c3d' is a FIFO \\(named pipe\\), not a regular file"),
    ("directory", "file 'joint3.c3d' is a directory, not a file"),
    ("loop", "file 'joint3.c3d' is a symbolic link loop"),
    ("device", "file 'joint3.c3d' is a character device, not a regular file"),
    ("dangling", "file 'joint3.c3d' is a symbolic link to a file that does not exist"),
])
def test_captures_that_are_not_regular_files_are_named_for_what_they_are(tmp_path, kind, message):
    folder = _session(tmp_path, MELFA + SWEEPS)
    _special(folder, kind)
    found = _refused(folder, "sweep 3: capture: " + message, allow_outside=True)
    assert "does not exist" not in found or kind == "dangling"


@pytest.mark.parametrize("kind", ["fifo", "directory", "device"])
def test_the_session_file_itself_is_checked_for_its_kind(tmp_path, kind):
    target = tmp_path / "session.toml"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "directory":
        target.mkdir()
    else:
        os.symlink("/dev/zero", target)
    expected = {"fifo": "session.toml: is a FIFO", "device": "session.toml: is a character device",
                "directory": "session.toml/session.toml: does not exist; expected a session file"}[kind]
    with pytest.raises(SessionError, match=expected):
        load_arm_session(target)


def test_a_duplicate_dorsum_label_is_named(tmp_path):
    (tmp_path / "flexion.c3d").write_bytes(b"")
    (tmp_path / "hand.toml").write_text('capture = "flexion.c3d"\ndorsum = { l = "L", r = "R", u = "L" }\n'
                                        '[fingers.index]\nmarkers = ["I1", "I2", "I3"]\n')
    with pytest.raises(SessionError, match="dorsum: label 'L' is given for two of l, r, u; expected three different"):
        load_hand_session(tmp_path)


def test_hand_session_values_of_the_wrong_type(tmp_path):
    (tmp_path / "flexion.c3d").write_bytes(b"")
    (tmp_path / "hand.toml").write_text('capture = ["flexion.c3d"]\ndorsum = { l = "L", r = "R", u = "U" }\n'
                                        '[fingers.index]\nmarkers = ["I1", "I2", "I3"]\n')
    with pytest.raises(SessionError, match=r"capture: expected a file name, found \['flexion.c3d'\]"):
        load_hand_session(tmp_path)


# --- item 7: paths from session files

def test_captures_outside_the_session_folder_are_refused_unless_allowed(tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "joint1.c3d").write_bytes(b"")
    folder = _session(tmp_path / "s", MELFA + SWEEPS)
    for name in ("../elsewhere/joint1.c3d", str(outside / "joint1.c3d")):
        text = MELFA + SWEEPS.replace('capture = "joint1.c3d"', f'capture = "{name}"')
        (folder / "session.toml").write_text(text)
        _refused(folder, f"sweep 1: capture: file '{name}' lies outside the session folder .*--allow-outside")
        assert load_arm_session(folder, allow_outside=True).sweeps[0].capture.resolve() == outside / "joint1.c3d"
    (folder / "session.toml").write_text(MELFA + SWEEPS)
    (folder / "joint1.c3d").unlink()
    os.symlink(outside / "joint1.c3d", folder / "joint1.c3d")  # a link out of the folder
    _refused(folder, "file 'joint1.c3d' lies outside the session folder")
    os.symlink(folder / "joint2.c3d", folder / "inside.c3d")   # a link that stays inside is fine
    (folder / "session.toml").write_text(MELFA + SWEEPS.replace('"joint1.c3d"', '"inside.c3d"'))
    assert load_arm_session(folder).sweeps[0].capture.name == "inside.c3d"


def test_hand_capture_outside_the_folder(tmp_path):
    (tmp_path / "flexion.c3d").write_bytes(b"")
    (tmp_path / "h").mkdir()
    (tmp_path / "h" / "hand.toml").write_text('capture = "../flexion.c3d"\ndorsum = { l = "L", r = "R", u = "U" }\n'
                                              '[fingers.index]\nmarkers = ["I1", "I2", "I3"]\n')
    with pytest.raises(SessionError, match="capture: file '../flexion.c3d' lies outside the session folder"):
        load_hand_session(tmp_path / "h")
    assert load_hand_session(tmp_path / "h", allow_outside=True).capture.name == "flexion.c3d"


def test_no_message_quotes_the_content_of_a_file(tmp_path, capfd):
    folder = tmp_path / "s"
    folder.mkdir()
    (folder / "session.toml").write_bytes(f"robot = '{SECRET}\xff'".encode("latin-1"))  # not UTF-8
    messages = []
    with pytest.raises(SessionError) as info:
        load_arm_session(folder)
    messages.append(str(info.value))
    secret_file = tmp_path / "private"
    secret_file.write_text(f"root:{SECRET}:0:0\n<robot {SECRET}>\n")
    for name in ("stolen.toml", "stolen.urdf"):
        os.symlink(secret_file, folder / name)
        (folder / "session.toml").write_text(f'robot = "{name}"\nhome = [0.0]\n[[sweep]]\njoint = 1\ncapture = "a.c3d"\n'
                                             "end = 1.0\n")
        with pytest.raises(SessionError) as info:
            load_arm_session(folder)
        messages.append(str(info.value))
    (folder / "a.c3d").write_bytes(b"")
    os.symlink(secret_file, folder / "stolen.csv")
    (folder / "session.toml").write_text(MELFA + '[tables.t]\nrate = 1.0\n[tables.t.markers]\nP = [1, 2, 3]\n'
                                         '[[sweep]]\njoint = 1\ncapture = "stolen.csv"\ntable = "t"\nend = 1.0\n')
    with pytest.raises(SessionError) as info:
        load_arm_session(folder, allow_outside=True)  # the link points out of the folder: allowed, still not quoted
    messages.append(str(info.value))
    assert "not UTF-8 text" in messages[0] and "not valid TOML" in messages[1] and "not a valid URDF" in messages[2]
    assert "stolen.csv: marker 'P': column 2 was declared but the rows have 1 columns" in messages[3]
    for message in messages:
        assert SECRET not in message and "root:" not in message
    captured = capfd.readouterr()
    assert SECRET not in captured.out + captured.err  # urdfdom's own lines, which quote the file, are silenced


def test_cli_refuses_an_outside_capture_in_one_line_and_allow_outside_lifts_it(tmp_path):
    (tmp_path / "joint1.c3d").write_bytes(b"not a c3d file" * 40)
    folder = _session(tmp_path / "s", MELFA + SWEEPS.replace('"joint1.c3d"', '"../joint1.c3d"'))
    refused = CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")])
    assert refused.exit_code == 1 and "Traceback" not in refused.output
    lines = refused.output.strip().splitlines()
    assert len(lines) == 1 and "lies outside the session folder" in lines[0] and "--allow-outside" in lines[0]
    allowed = CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out"), "--allow-outside"])
    assert allowed.exit_code == 1 and "lies outside" not in allowed.output and "joint1.c3d" in allowed.output
    assert not (tmp_path / "out").exists()
    several = CliRunner().invoke(main, ["arm", str(folder), str(REPO / "samples/rv2a"), "-o", str(tmp_path / "o2"),
                                        "--allow-outside"])
    assert several.exit_code == 2 and "--allow-outside applies to one session at a time" in several.output


def test_cli_hand_allow_outside(tmp_path):
    (tmp_path / "flexion.c3d").write_bytes(b"not a c3d file" * 40)
    (tmp_path / "h").mkdir()
    (tmp_path / "h" / "hand.toml").write_text('capture = "../flexion.c3d"\ndorsum = { l = "L", r = "R", u = "U" }\n'
                                              '[fingers.index]\nmarkers = ["I1", "I2", "I3"]\n')
    refused = CliRunner().invoke(main, ["hand", str(tmp_path / "h"), "-o", str(tmp_path / "out")])
    assert refused.exit_code == 1 and "lies outside the session folder" in refused.output
    assert refused.output.strip().count("\n") == 0
    allowed = CliRunner().invoke(main, ["hand", str(tmp_path / "h"), "-o", str(tmp_path / "out"), "--allow-outside"])
    assert allowed.exit_code == 1 and "lies outside" not in allowed.output and "flexion.c3d" in allowed.output
    assert not (tmp_path / "out").exists()
