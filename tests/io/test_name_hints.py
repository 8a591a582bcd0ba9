"""Wrong-command and nearest-name hints (issue 23): a hand session given to calibrate arm names
calibrate hand, and the reverse; an unknown key, robot name or capture file name gets the nearest
one, a file name that differs only in letter case its own hint."""

from __future__ import annotations

import shutil

import pytest
from click.testing import CliRunner
from conftest import REPO

from calibrate.arm.spec import SpecError, load_spec
from calibrate.errors import ModelError, SessionError
from calibrate.hand.model import load_hand
from calibrate.io.session import load_arm_session, load_hand_session
from calibrate.io.table import layout_from_toml
from calibrate.kinematics.chain import load_dh_toml, load_model
from calibrate.names import did_you_mean, key_hint, missing_file_hint, nearest
from cli import main


@pytest.fixture
def arm_session(tmp_path):
    return shutil.copytree(REPO / "samples" / "rv2a", tmp_path / "rv2a")


@pytest.fixture
def hand_session(tmp_path):
    return shutil.copytree(REPO / "samples" / "hand", tmp_path / "hand")


def _replace(path, old, new):
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def test_nearest_prefers_a_case_only_difference_and_suggests_nothing_far():
    assert nearest("tcp_markers", ["tcp_marker", "tip", "tables"]) == "tcp_marker"
    assert nearest("JOINT3.c3d", ["joint3.c3d", "joint3.c3e"]) == "joint3.c3d"
    assert nearest("TCP_MARKERS", ["tcp_marker", "tip"]) == "tcp_marker"
    assert nearest("colour", ["robot", "home", "sweep", "coupling", "tables"]) is None
    assert nearest("x", []) is None and did_you_mean("zzzz", ["robot"]) == ""
    assert key_hint({"hom", "colour"}, ["home", "robot"]) == " (did you mean 'home' for hom?)"
    assert key_hint({"tcp_markers"}, ["tcp_marker"]) == " (did you mean 'tcp_marker'?)"


def test_equally_near_candidates_give_no_hint():
    assert nearest("joint3.c3d", ["joint1.c3d", "joint2.c3d", "joint6.c3d"]) is None
    assert nearest("joint3.c3d", ["joint1.c3d", "joint2.c3d", "joint6.c3d", "joint3.c3e"]) is None
    assert nearest("JOINT3.c3d", ["joint3.c3d", "Joint3.c3d"]) is None      # two case-only matches: which?
    assert nearest("TCP_MARKERS", ["tcp_marker", "Tcp_Marker"]) is None
    assert nearest("jiont3.c3d", ["joint3.c3d", "joint3.c3d", "joint1.c3d"]) == "joint3.c3d"  # a repeat is no tie


def test_calibrate_arm_on_a_hand_session_names_calibrate_hand(hand_session):
    with pytest.raises(SessionError, match=rf"this is a hand session \(hand.toml, no session.toml\): calibrate hand "
                                           rf"{hand_session}$"):
        load_arm_session(hand_session)
    with pytest.raises(SessionError, match="this is a hand session .*: calibrate hand"):
        load_arm_session(hand_session / "hand.toml")
    result = CliRunner().invoke(main, ["arm", str(hand_session), "-o", str(hand_session.parent / "out")])
    assert result.exit_code == 1 and f"calibrate hand {hand_session}" in result.stderr
    assert not (hand_session.parent / "out").exists()


def test_calibrate_hand_on_an_arm_session_names_calibrate_arm(arm_session):
    with pytest.raises(SessionError, match=rf"this is an arm session \(session.toml, no hand.toml\): calibrate arm "
                                           rf"{arm_session}$"):
        load_hand_session(arm_session)
    with pytest.raises(SessionError, match="this is an arm session .*: calibrate arm"):
        load_hand_session(arm_session / "session.toml")
    result = CliRunner().invoke(main, ["hand", str(arm_session), "-o", str(arm_session.parent / "out")])
    assert result.exit_code == 1 and f"calibrate arm {arm_session}" in result.stderr


def test_an_output_folder_given_as_a_session_is_named_as_one(arm_session, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "calibration.json").write_text("{}")
    with pytest.raises(SessionError, match=r"an output folder of calibrate arm \(calibration.json\), not a session"):
        load_arm_session(out)


def test_a_folder_of_both_kinds_is_read_as_asked(arm_session):
    shutil.copy(REPO / "samples" / "hand" / "hand.toml", arm_session / "hand.toml")
    assert load_arm_session(arm_session).robot == "melfa_rv2a"


def test_an_unknown_session_key_suggests_the_nearest(arm_session):
    _replace(arm_session / "session.toml", "tcp_marker =", "tcp_markers =")
    with pytest.raises(SessionError, match=r"session.toml: tcp_markers: unknown key \(did you mean 'tcp_marker'\?\); "
                                           "expected bags, continuous"):
        load_arm_session(arm_session)


def test_an_unknown_sweep_key_suggests_the_nearest(arm_session):
    _replace(arm_session / "session.toml", "end =", "ends =")
    with pytest.raises(SessionError, match=r"sweep 1: ends: unknown key \(did you mean 'end'\?\)"):
        load_arm_session(arm_session)


def test_an_unknown_hand_key_suggests_the_nearest(hand_session):
    _replace(hand_session / "hand.toml", "markers =", "marker =")
    with pytest.raises(SessionError, match=r"fingers\.\w+: marker: unknown key \(did you mean 'markers'\?\)"):
        load_hand_session(hand_session)


def test_a_robot_name_suggests_the_nearest(arm_session):
    _replace(arm_session / "session.toml", 'robot = "melfa_rv2a"', 'robot = "melfa_rv2"')
    with pytest.raises(SessionError, match=r"robot: unknown robot 'melfa_rv2' \(did you mean 'melfa_rv2a'\?\)"):
        load_arm_session(arm_session)
    with pytest.raises(ModelError, match=r"unknown robot 'UR5' \(did you mean 'ur5'\?\)"):
        load_model("UR5")
    with pytest.raises(ModelError, match=r"unknown robot 'qwertyuiop': expected"):
        load_model("qwertyuiop")


def test_a_capture_name_in_the_wrong_case_gets_its_own_hint(arm_session):
    _replace(arm_session / "session.toml", 'capture = "joint3.c3d"', 'capture = "joint3.C3D"')
    with pytest.raises(SessionError, match=r"sweep 3: capture: file 'joint3.C3D' does not exist .*; the folder holds "
                                           r"'joint3.c3d', which differs only in letter case \(file names are "
                                           r"case-sensitive\)"):
        load_arm_session(arm_session)


def test_a_misspelt_capture_name_suggests_the_nearest_file(arm_session):
    _replace(arm_session / "session.toml", 'capture = "validation.c3d"', 'capture = "validaton.c3d"')
    with pytest.raises(SessionError, match=r"file 'validaton.c3d' does not exist .*; did you mean 'validation.c3d'\?"):
        load_arm_session(arm_session)


@pytest.fixture
def ur5_session(tmp_path):
    return shutil.copytree(REPO / "samples" / "ur5", tmp_path / "S")


def test_a_missing_capture_suggests_no_file_another_entry_reads(ur5_session, tmp_path):
    (ur5_session / "joint3.c3d").unlink()     # every other jointN.c3d is as near, and each is read by its sweep
    result = CliRunner().invoke(main, ["arm", str(ur5_session), "-o", str(tmp_path / "X")])
    assert result.exit_code == 1
    assert "sweep 3: capture: file 'joint3.c3d' does not exist" in result.output
    assert "did you mean" not in result.output
    assert not (tmp_path / "X").exists()


def test_a_misnamed_capture_suggests_the_file_no_entry_reads(ur5_session):
    _replace(ur5_session / "session.toml", 'capture = "joint3.c3d"', 'capture = "joint9.c3d"')
    with pytest.raises(SessionError, match=r"sweep 3: capture: file 'joint9.c3d' does not exist .*; did you mean "
                                           r"'joint3.c3d'\?$"):
        load_arm_session(ur5_session)
    _replace(ur5_session / "session.toml", 'capture = "validation.c3d"', 'capture = "joint3.c3d"')
    with pytest.raises(SessionError) as refused:   # joint3.c3d is the validation's now: no file is left to suggest
        load_arm_session(ur5_session)
    assert "joint9.c3d' does not exist" in str(refused.value) and "did you mean" not in str(refused.value)


def test_a_missing_hand_capture_suggests_the_file_there(hand_session):
    _replace(hand_session / "hand.toml", 'capture = "flexion.c3d"', 'capture = "Flexion.c3d"')
    with pytest.raises(SessionError, match=r"the folder holds 'flexion.c3d', which differs only in letter case"):
        load_hand_session(hand_session)


def test_spec_keys_and_file_names_suggest_the_nearest(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text("tcp_rms = 1.0\n")
    with pytest.raises(SpecError, match=r"tcp_rms: unknown key \(did you mean 'tcp_rms_mm'\?\)"):
        load_spec(spec)
    spec.write_text("[deviation]\nlenght_mm = 1.0\n")
    with pytest.raises(SpecError, match=r"deviation: lenght_mm: unknown key \(did you mean 'length_mm'\?\)"):
        load_spec(spec)
    with pytest.raises(SpecError, match=r"no such spec file; did you mean 'spec.toml'\?"):
        load_spec(tmp_path / "spec.tml")


def test_table_dh_and_hand_names_suggest_the_nearest(tmp_path):
    with pytest.raises(SessionError, match=r"delimeter: unknown key \(did you mean 'delimiter'\?\)"):
        layout_from_toml("t", {"delimeter": ","}, where="s: tables.t", kinds=["revolute"], joint_names=["j1"], length_unit="m",
                         angle_unit="deg", 
                         error=SessionError)
    table = tmp_path / "arm.toml"
    table.write_text("length_unit = 'm'\n[[joint]]\na = 0\nalpha = 0\nd = 0\ntheta = 0\nlimit = [0, 1]\n")
    with pytest.raises(ModelError, match=r"joint 1: unknown key\(s\) limit \(did you mean 'limits'\?\)"):
        load_dh_toml(table)
    with pytest.raises(ModelError, match=r"no hand description 'hand_defualt' \(did you mean 'hand_default'\?\)"):
        load_hand("hand_defualt")


def test_the_missing_file_hint_looks_only_where_it_is_asked(tmp_path):
    (tmp_path / ".hidden.c3d").write_bytes(b"")
    assert missing_file_hint(tmp_path, "hidden.c3d") == ""         # hidden files are never suggested
    (tmp_path / "joint3.c3d").write_bytes(b"")
    # a lone near file that nothing else claims is suggested; once another entry of the session
    # names it (the sweep of joint 3 reads joint3.c3d), suggesting it for joint4.c3d would be wrong
    assert missing_file_hint(tmp_path, "joint4.c3d") == "; did you mean 'joint3.c3d'?"
    assert missing_file_hint(tmp_path, "joint4.c3d", taken={"joint3.c3d"}) == ""
    (tmp_path / "joint5.c3d").write_bytes(b"")
    assert missing_file_hint(tmp_path, "joint4.c3d") == ""          # joint3 and joint5 are as near: no guess
    assert missing_file_hint(tmp_path, "joint4.c3d", taken={"./joint3.c3d"}) == "; did you mean 'joint5.c3d'?"
    assert missing_file_hint(tmp_path, "poses.csv") == ""
    assert missing_file_hint(tmp_path / "nowhere", "joint3.c3d") == ""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.c3d").write_bytes(b"")
    assert missing_file_hint(tmp_path, "sub/A.c3d").startswith("; the folder holds 'sub/a.c3d'")


def test_a_robot_file_in_the_wrong_case_gets_its_own_hint(arm_session, tmp_path):
    shutil.copy(REPO / "samples" / "rv2a" / "truth.json", arm_session / "truth.json")
    _replace(arm_session / "session.toml", 'robot = "melfa_rv2a"', 'robot = "Truth.json"')
    with pytest.raises(SessionError, match=r"robot: robot file 'Truth.json' does not exist .*; the session folder "
                                           r"holds 'truth.json', which differs only in letter case"):
        load_arm_session(arm_session)
    with pytest.raises(ModelError, match=r"Truth.json: does not exist; the folder holds 'truth.json', which differs"):
        load_model(str(arm_session / "Truth.json"))


@pytest.mark.parametrize("held, command, said", [
    ("hand.json", ["validate", "{f}", "--against", "ur5"], "is the output folder of calibrate hand"),
    ("calibration.json", ["track", "{f}", "{f}/trial.c3d", "-o", "{f}/t"], "is the output folder of calibrate arm"),
    ("session.toml", ["report", "{f}"], "is an arm session (calibrate arm {f} -o OUT calibrates it)"),
    ("hand.toml", ["compensate", "{f}", "--targets", "{f}/t.csv", "-o", "{f}/c"], "is a hand session"),
    ("summary.csv", ["report", "{f}"], "is the output folder of calibrate batch"),
    (None, ["report", "{f}"], None),
])
def test_a_command_given_the_wrong_folder_says_what_the_folder_is(tmp_path, held, command, said):
    """Handing `calibrate validate` a hand's output, `track` an arm's, `report` a session: the one-line refusal
    says what the folder is, so the user sees the mix-up, not only the missing file."""
    folder = tmp_path / "given"
    folder.mkdir()
    (folder / "trial.c3d").write_bytes(b"")
    (folder / "t.csv").write_text("x,y,z\n0,0,0\n")
    if held:
        (folder / held).write_text("{}")
    result = CliRunner().invoke(main, [part.format(f=folder) for part in command])
    assert result.exit_code != 0
    lines = [line for line in result.output.splitlines() if line.startswith("Error:")]
    assert len(lines) == 1 and "no such file" in lines[0], result.output
    if said:
        assert f"{folder} {said.format(f=folder)}" in lines[0]
    else:
        assert "; " + str(folder) + " is" not in lines[0]
