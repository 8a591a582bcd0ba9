"""calibrate simulate hand / calibrate hand end to end: files, URDF, report, refusals."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner
from support import CHROMIUM_FLAGS
from test_schemas import assert_valid

from calibrate.io.files import sha256_of
from calibrate.io.session import load_hand_session
from cli import main

OUTPUTS = ("hand.json", "hand.urdf", "dh.md", "report.html")


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("hand") / "session"
    result = CliRunner().invoke(main, ["simulate", "hand", "-o", str(directory), "--seed", "3", "--frames", "900",
                                       "--cycles", "4"])
    assert result.exit_code == 0, result.output
    return directory


@pytest.fixture(scope="module")
def out(session_dir):
    out = session_dir.parent / "out"
    result = CliRunner().invoke(main, ["hand", str(session_dir), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "hand calibrated (fused): 5 fingers" in result.output and "wrote" in result.output
    return out


def test_simulate_hand_writes_a_loadable_session(session_dir):
    session = load_hand_session(session_dir)
    assert [f.name for f in session.fingers] == ["thumb", "index", "medium", "ring", "little"]
    assert session.dorsum == ("L", "R", "U") and session.fingers[1].sensors == ("V_I2", "V_I3", "V_I4")
    assert (session_dir / "truth.json").is_file() and (session_dir / "flexion.c3d").is_file()


def test_hand_json_follows_the_seed_structure_and_matches_the_truth(out, session_dir):
    document = json.loads((out / "hand.json").read_text())
    truth = json.loads((session_dir / "truth.json").read_text())
    assert document["fingers"] == ["thumb", "index", "medium", "ring", "little"]
    for name in document["fingers"]:
        finger = document[name]
        assert finger["dh"]["meas_unit"] == "mm" and len(finger["dh"]["values"]) == 3
        assert finger["base"]["tr_meas_unit"] == "mm"
        base = np.array(finger["base"]["values"])
        assert base.shape == (4, 4) and np.allclose(base[3], [0, 0, 0, 1])
        assert np.allclose(base[:3, :3] @ base[:3, :3].T, np.eye(3), atol=1e-9)
        assert finger["angles"]["meas_unit"] == "deg"
        assert len(finger["angles"]["values"]) == len(document["time"]["values"]) == 900
        assert len(finger["angles"]["values"][0]) == 4
        t = truth["fingers"][name]
        # the session's C3D file holds float32 samples; 0.3 mm noise
        assert np.abs(np.subtract(finger["dh"]["values"], t["dh"]["values"])).max() < 2.5
        assert np.abs(base[:3, 3] - np.array(t["base"]["values"])[:3, 3]).max() < 2.5
        for sensor in finger["sensors"]:
            assert sensor["joined_fit"] and sensor["monotonic"] and sensor["coefficients_unit"].startswith("deg")


def test_hand_urdf_loads_in_pinocchio_and_yourdfpy_and_passes_check_urdf(out):
    import pinocchio as pin
    import yourdfpy

    path = out / "hand.urdf"
    checker = shutil.which("check_urdf")
    if checker:
        result = subprocess.run([checker, str(path)], capture_output=True, text=True, timeout=60)
        assert result.returncode == 0 and "robot name is: hand_calibrated" in result.stdout
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == 20
    assert len(yourdfpy.URDF.load(str(path)).actuated_joint_names) == 20
    # at the calibration's angles, the URDF puts every marker where the calibrated model does
    document = json.loads((out / "hand.json").read_text())
    data = model.createData()
    frame = 500
    q = np.zeros(model.nq)
    for name in document["fingers"]:
        angles = np.radians(document[name]["angles"]["values"][frame])
        for i in range(4):
            q[model.joints[model.getJointId(f"{name}_j{i + 1}")].idx_q] = angles[i]
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    from calibrate.hand.model import Finger

    for name in document["fingers"]:
        entry = document[name]
        base = np.array(entry["base"]["values"])
        base[:3, 3] *= 1e-3
        finger = Finger(name=name, base=base, lengths=np.array(entry["dh"]["values"]) * 1e-3,
                        markers=np.array(entry["markers"]["values"]) * 1e-3)
        expected = finger.marker_positions(np.radians([entry["angles"]["values"][frame]]))[0]
        for k in range(3):
            placed = data.oMf[model.getFrameId(f"{name}_m{k + 1}")].translation
            assert np.abs(placed - expected[k]).max() < 1e-8


def test_dh_md_has_the_seed_tables(out):
    text = (out / "dh.md").read_text()
    for heading in ("Table 3.2 layout", "Table 3.3 layout", "Table 3.4 layout", "Glove sensor curves", "Table 3.1"):
        assert heading in text
    assert re.search(r"\| index \| \d+\.\d\d ± \d\.\d\d \|", text)


def test_report_opens_in_headless_chromium_with_every_picture(out, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    html = (out / "report.html").read_text()
    assert "http://" not in html and "https://" not in html
    common = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000"]
    dom = subprocess.run([*common, "--dump-dom", (out / "report.html").as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    images = re.search(r'data-images="(\d+)"', dom)
    loaded = re.search(r'data-images-ok="(\d+)"', dom)
    assert images and loaded, "the page's load check did not run"
    assert int(images.group(1)) == 5 and int(loaded.group(1)) == 5


def test_thesis_method_runs_from_the_command_line_and_its_verdict_names_the_thumb(session_dir, tmp_path):
    """The seed's Kasa recursion fails on the thumb's short arcs (tens of mm): the verdict says so, exit 3,
    and the outputs are there to inspect; under --quiet the reasons are on stderr (none was printed above)."""
    result = CliRunner().invoke(main, ["hand", str(session_dir), "-o", str(tmp_path / "t"), "--method", "thesis",
                                       "--quiet"])
    assert result.exit_code == 3, result.output
    assert "verdict 'failed'; reasons below" in result.stderr and result.stdout == ""
    assert "finger 'thumb'" in result.stderr.splitlines()[1]
    document = json.loads((tmp_path / "t" / "hand.json").read_text())
    assert document["method"] == "thesis" and document["verdict"]["status"] == "failed"
    assert document["verdict"]["reasons"][0].startswith("finger 'thumb'")   # failed reasons come first


def test_a_failed_run_leaves_the_earlier_outputs_untouched(session_dir, out, tmp_path):
    before = {name: sha256_of(out / name) for name in OUTPUTS}
    broken = tmp_path / "broken"
    shutil.copytree(session_dir, broken)
    text = (broken / "hand.toml").read_text().replace('"V_I3"', '"V_NOPE"')
    (broken / "hand.toml").write_text(text)
    result = CliRunner().invoke(main, ["hand", str(broken), "-o", str(out)])
    assert result.exit_code == 1
    assert "finger 'index': no analog channel 'V_NOPE' for joint 3" in result.output
    assert {name: sha256_of(out / name) for name in OUTPUTS} == before
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".out.staging")]


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('markers = ["I1", "I2", "I3"]', 'markers = ["I1", "I2"]'),
     "fingers.index.markers: expected a list of 3 labels"),
    (lambda t: t.replace('dorsum = { l = "L", r = "R", u = "U" }', 'dorsum = { l = "L", r = "R" }'),
     "dorsum: u: missing (required)"),
    (lambda t: t.replace('markers = ["M1", "M2", "M3"]', 'markers = ["M1", "I2", "M3"]'),
     "label 'I2' is already used by fingers.index"),
    (lambda t: t.replace("[fingers.ring]", "[fingers.time]"), "a finger name must be"),
    (lambda t: t.replace('capture = "flexion.c3d"', 'capture = "nope.c3d"'), "file 'nope.c3d' does not exist"),
])
def test_malformed_hand_toml_is_refused_with_the_key(session_dir, tmp_path, edit, message):
    broken = tmp_path / "s"
    shutil.copytree(session_dir, broken)
    (broken / "hand.toml").write_text(edit((broken / "hand.toml").read_text()))
    result = CliRunner().invoke(main, ["hand", str(broken), "-o", str(tmp_path / "o")])
    assert result.exit_code == 1 and message in result.output
    assert not (tmp_path / "o").exists()


def test_simulate_hand_refuses_an_unknown_still_finger(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "hand", "-o", str(tmp_path / "s"), "--still", "pinky"])
    assert result.exit_code == 2 and "no finger pinky" in result.output


def test_the_hand_sample_calibrates_close_to_its_truth(tmp_path):
    from conftest import REPO

    sample = REPO / "samples" / "hand"
    result = CliRunner().invoke(main, ["hand", str(sample), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    assert_valid(result.stdout, "hand-summary")
    document = assert_valid(tmp_path / "out" / "hand.json", "hand")
    truth = json.loads((sample / "truth.json").read_text())
    errors, angles = [], []
    for name in document["fingers"]:
        errors += list(np.subtract(document[name]["dh"]["values"], truth["fingers"][name]["dh"]["values"]))
        fitted = np.array(document[name]["angles"]["values"], dtype=float)[:, 1:]
        true = np.array(truth["fingers"][name]["angles"]["values"])[:, 1:]
        ok = np.isfinite(fitted)
        angles += list(fitted[ok] - true[ok])
    assert np.sqrt(np.mean(np.square(errors))) < 1.0       # mm
    assert np.sqrt(np.mean(np.square(angles))) < 1.0       # deg: markers and glove together


def test_calibrate_report_rewrites_a_hand_report_from_hand_json_alone(out, tmp_path):
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(out / "hand.json", copy / "hand.json")
    result = CliRunner().invoke(main, ["report", str(copy)])
    assert result.exit_code == 0, result.output
    text = (copy / "report.html").read_text()
    assert text.count("<img") == 5 and "Hand calibration" in text
    (copy / "hand.json").write_text("{not json")
    result = CliRunner().invoke(main, ["report", str(copy)])
    assert result.exit_code == 1 and "hand.json: not valid JSON" in result.output


@pytest.mark.parametrize("motion", ["together", "partial"])
def test_simulate_hand_motion_patterns_calibrate_within_their_stds(tmp_path, motion):
    """`simulate hand --motion` (every flexion joint at once at its own rate, full or partial ranges: the motions
    that exposed issue 28's a3/a4 bias) writes a session whose calibration lies within 4.5 of its own stds of the
    truth for every a_k of every finger (15 values; at honest stds all 15 inside with probability 0.9999)."""
    session, out = tmp_path / "s", tmp_path / "o"
    result = CliRunner().invoke(main, ["simulate", "hand", "-o", str(session), "--motion", motion, "--frames", "1200",
                                       "--seed", "2", "--quiet"])
    assert result.exit_code == 0, result.output
    truth = json.loads((session / "truth.json").read_text())
    assert truth["options"]["motion"] == motion
    result = CliRunner().invoke(main, ["hand", str(session), "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    document = json.loads((out / "hand.json").read_text())
    for name in document["fingers"]:
        dh = document[name]["dh"]
        z = np.subtract(dh["values"], truth["fingers"][name]["dh"]["values"]) / np.array(dh["std"])
        assert np.abs(z).max() < 4.5, (name, z)
