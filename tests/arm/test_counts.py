"""Counts that must agree, and poses that must determine the model (issue 31, item 7).

Two inconsistent sessions were accepted as ok: the shipped sample with its last inline validation pose
deleted (19 poses compared with the first 19 of 20 frames: a middle one deleted would compare every later
pose with the wrong frame), and the TIAGo training file cut to 2 postures (24 parameters left at the
nominal, 234 mm held out).
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import pytest

from calibrate.arm.pipeline import calibrate_arm
from calibrate.errors import CalibrationError
from calibrate.io.session import load_arm_session

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))
from support import readme_block  # noqa: E402

TIAGO = REPO.parent / "shared" / "realdata" / "tiago_qualisys"


@pytest.mark.parametrize("which", [-1, 7])
def test_a_validation_pose_deleted_from_the_list_is_refused_naming_the_key(tmp_path, which):
    """The last or a middle pose deleted: refused when the session is loaded, naming session.toml's key (the
    review found the message named validation.c3d alone) and the capture's frame count."""
    folder = tmp_path / "rv2a"
    shutil.copytree(REPO / "samples" / "rv2a", folder)
    text = (folder / "session.toml").read_text()
    block = text[text.index("[validation]"):]
    rows = re.findall(r"^  \[[^\[\]]+\],?\n", block, flags=re.M)
    (folder / "session.toml").write_text(text.replace(rows[which], ""))
    with pytest.raises(CalibrationError) as caught:
        calibrate_arm(load_arm_session(folder))
    assert str(caught.value) == (f"{folder / 'session.toml'}: validation: poses: {len(rows) - 1} poses but "
                                 f"'validation.c3d' has {len(rows)} frames; expected one frame per pose, in order (a pose "
                                 "deleted from the list shifts every later one onto the wrong frame)")


@pytest.mark.skipif(not (TIAGO / "qualisys_2021-11-30_static_postures.csv").is_file(),
                    reason="the third-party TIAGo postures are not here (they come with the project's shared/ folder)")
@pytest.mark.parametrize("keep, status", [(2, "failed"), (5, "failed"), (10, "ok"), (None, "ok")])
def test_tiago_postures_too_few_to_determine_the_model_fail(tmp_path, keep, status):
    for path in sorted(TIAGO.glob("*.csv")):
        if keep and "11-30" in path.name:
            lines = path.read_text().splitlines(True)
            (tmp_path / path.name).write_text("".join(lines[:1 + keep]))
        else:
            (tmp_path / path.name).symlink_to(path)
    (tmp_path / "session.toml").write_text(readme_block("# session.toml of tiago_qualisys"))
    calibration = calibrate_arm(load_arm_session(tmp_path, allow_outside=True))
    assert calibration.verdict.status == status, calibration.verdict.reasons
    if status == "failed":
        assert any("parameter(s) undetermined that more or more varied poses would determine" in r
                   for r in calibration.verdict.reasons)


@pytest.mark.skipif(not (TIAGO / "qualisys_2021-11-30_static_postures.csv").is_file(),
                    reason="the third-party TIAGo postures are not here (they come with the project's shared/ folder)")
@pytest.mark.parametrize("keep, fails", [(2, True), (10, False)])
def test_too_few_observations_per_parameter_fail_on_their_own(tmp_path, monkeypatch, keep, fails):
    """The observation rule alone (the undetermined-parameter rule switched off): 2 postures give 24 observations
    for 20 parameters, under 1.5 per parameter; 10 give 120 for 41."""
    import calibrate.arm.poses as poses

    everything = {(j, key) for j in range(20) for key in ("a", "alpha", "d", "theta", "beta")}
    monkeypatch.setattr(poses, "structurally_undetermined", lambda *args: everything)
    for path in sorted(TIAGO.glob("*.csv")):
        if "11-30" in path.name:
            (tmp_path / path.name).write_text("".join(path.read_text().splitlines(True)[:1 + keep]))
        else:
            (tmp_path / path.name).symlink_to(path)
    (tmp_path / "session.toml").write_text(readme_block("# session.toml of tiago_qualisys"))
    calibration = calibrate_arm(load_arm_session(tmp_path, allow_outside=True))
    said = any("observations" in r and "per parameter" in r for r in calibration.verdict.reasons)
    assert said is fails and (calibration.verdict.status == "failed") is fails, calibration.verdict.reasons


@pytest.mark.skipif(not (TIAGO / "qualisys_2021-11-30_static_postures.csv").is_file(),
                    reason="the third-party TIAGo postures are not here (they come with the project's shared/ folder)")
def test_training_labels_the_held_out_poses_contradict_make_a_poses_calibration_suspect(tmp_path):
    """BL's and BR's columns exchanged in the training table only: the calibration fits (BR as its TCP marker) and
    was `ok` with the held-out error 158 mm RMS against the nominal's 100 mm. A poses calibration is now judged on
    its held-out poses as a session of sweeps is (beyond 20 mm: suspect, naming them)."""
    for path in sorted(TIAGO.glob("*.csv")):
        (tmp_path / path.name).symlink_to(path)
    text = readme_block("# session.toml of tiago_qualisys")
    block = text[text.index("[tables.qualisys]"):text.index("[[poses]]")]
    swapped = (block.replace("[tables.qualisys]", "[tables.swapped]").replace("[tables.qualisys.markers]", "[tables.swapped.markers]")
               .replace('BL = ["x1", "y1", "z1"]', 'BL = ["x2", "y2", "z2"]').replace('BR = ["x2", "y2", "z2"]', 'BR = ["x1", "y1", "z1"]'))
    assert swapped.count('["x2", "y2", "z2"]') == 1 and 'BL = ["x2"' in swapped
    poses = text[text.index("[[poses]]"):text.index("[validation]")]
    text = text.replace(poses, poses.replace('table = "qualisys"', 'table = "swapped"')) + "\n" + swapped
    (tmp_path / "session.toml").write_text(text)
    calibration = calibrate_arm(load_arm_session(tmp_path, allow_outside=True))
    assert calibration.verdict.status == "suspect", calibration.verdict.reasons
    assert any(r.startswith("held-out poses ") and "lie more than 20 mm from the calibrated model" in r
               for r in calibration.verdict.reasons), calibration.verdict.reasons
