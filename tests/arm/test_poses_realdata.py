"""The TIAGo static postures of ../shared/realdata/tiago_qualisys, calibrated by the declaration in docs/sessions.md.

FIGAROH's published figures (RMS of point BL; SOURCES.md): base registration only 3.37 mm training
/ 4.87 mm validation, full kinematic parameters 1.64 / 3.07 mm. Asserted here is what the physics
allows, not a copied number: the whole-model fit explains its training postures better than the
nominal model with only the base and the marker registered (computed here by an independent least
squares), and the validation file's error is finite and reported.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from support import readme_block

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.io.reader import read_capture
from calibrate.io.session import load_arm_session
from calibrate.kinematics.geometry import transform_from_points

FOLDER = REPO.parent / "shared" / "realdata" / "tiago_qualisys"



@pytest.fixture(scope="module")
def tiago(tmp_path_factory):
    if not (FOLDER / "qualisys_2021-11-30_static_postures.csv").is_file():
        pytest.skip(f"the third-party TIAGo postures are not here ({FOLDER} is absent; they come with the project's "
                    "shared/ folder, not with a clone)")
    folder = tmp_path_factory.mktemp("tiago")
    for path in sorted(FOLDER.glob("*.csv")):
        (folder / path.name).symlink_to(path)
    (folder / "session.toml").write_text(readme_block("# session.toml of tiago_qualisys"))
    return load_arm_session(folder, allow_outside=True)


def _base_only(chain, q, measured):
    """RMS of BL (m) after fitting only the base (6) and BL's position on the last link (3), nominal geometry."""
    tool = chain.link_poses(q)[:, -1]
    start = transform_from_points(tool[:, :3, 3], measured)

    def residual(x):
        base = np.eye(4)
        base[:3, :3] = Rotation.from_rotvec(x[:3]).as_matrix() @ start[:3, :3]
        base[:3, 3] = start[:3, 3] + x[3:6]
        poses = base @ tool
        return (poses[:, :3, :3] @ x[6:9] + poses[:, :3, 3] - measured).ravel()

    fit = least_squares(residual, np.zeros(9), x_scale=np.r_[np.full(3, 0.01), np.full(6, 0.01)])
    return fit, residual


def test_tiago_training_below_base_registration_and_validation_reported(tiago):
    calibration = calibrate_arm(tiago)
    assert calibration.method == "poses" and calibration.tool_from_marker
    training = tiago.poses[0]
    measured = read_capture(training.source).marker("BL")
    predicted = calibration.tool_positions(training.poses)
    trained_rms = float(np.sqrt(((predicted - measured) ** 2).sum(axis=1).mean()))
    nominal = tiago.model
    fit, _ = _base_only(nominal, training.poses, measured)
    base_only_rms = float(np.sqrt((fit.fun ** 2).sum() / len(measured)))
    validation = calibration.validation
    validated_rms = validation["calibrated"]["rms_m"]
    print(f"\nTIAGo BL RMS, ours: training {trained_rms * 1e3:.2f} mm, validation {validated_rms * 1e3:.2f} mm "
          f"({validation['seen']} postures); base-only registration: training {base_only_rms * 1e3:.2f} mm; "
          "FIGAROH (published): full 1.64 / 3.07 mm, base only 3.37 / 4.87 mm")
    assert trained_rms < base_only_rms
    assert validation["poses"] == 62 and validation["seen"] == 62 and np.isfinite(validated_rms)
    # held-out postures four days earlier: worse than training, but no worse than a base-only registration is
    # on its own training data plus the published day-to-day drift (FIGAROH: 3.37 -> 4.87 mm); a wrong model
    # (the nominal's, say) lands far beyond
    assert trained_rms < validated_rms < base_only_rms + 1.5e-3
    # the non-geometric terms (issue 29) bring the held-out error below FIGAROH's published full-model 3.07 mm and
    # below the 2.9 mm (measured 2.46 mm; 3.73 mm rigid, 3.01 mm with the compliances alone): joint
    # compliance on joints 4 and 7 and, on joint 7, a step where its load changes sign, against the load (-3 deg)
    compliance = calibration.compliance
    assert compliance is not None and compliance.kept == (3, 6) and compliance.kept_backlash == (6,)
    assert compliance.backlash[6] < 0
    assert validated_rms < 2.9e-3
    # within the training day, 10-fold over its 37 postures, the terms refitted in every fold (1.89 mm; 2.26 mm with
    # the compliances alone): between the training residual and the other day's
    cv = calibration.cross_validation
    assert cv is not None and cv.configurations == 37 and cv.marker == "BL"
    assert trained_rms < cv.rms < validated_rms
    rigid = calibrate_arm(tiago, ArmOptions(compliance=False))
    assert rigid.compliance is None and rigid.validation["calibrated"]["rms_m"] > validated_rms + 0.5e-3
    # the deflections are too large for a joint's give: the calibration says the term is another effect
    assert any("joint 7: the identified compliance deflects it by up to" in w and "it is no stiffness" in w
               for w in calibration.warnings)
    assert any(w.startswith("joint 7: a step of -") and "against the load, fixed by the 2 of 37 frames whose "
               "modelled load is positive" in w for w in calibration.warnings)
    # the parameters the postures cannot tell from the base are reported, not fitted
    undetermined = {(j + 1, key) for j, key in calibration.poses.undetermined}
    assert {(1, "a"), (2, "d"), (2, "theta")} <= undetermined


def test_a_pose_capture_named_twice_or_a_validation_of_the_training_capture_is_refused(tmp_path):
    """A doubled [[poses]] counted every posture twice, and a [validation] naming the training file reported a
    'held-out' error of postures the calibration had fitted (1.395 mm), both with exit 0 (review of issue 31)."""
    if not (FOLDER / "qualisys_2021-11-30_static_postures.csv").is_file():
        pytest.skip(f"the third-party TIAGo postures are not here ({FOLDER} is absent)")
    from calibrate.errors import SessionError

    text = readme_block("# session.toml of tiago_qualisys")
    block = text[text.index("[[poses]]"):text.index("[validation]")]
    cases = {"twice": (text.replace(block, block + block), "poses 2: capture 'qualisys_2021-11-30_static_postures.csv'"),
             "held": (text.replace("2021-11-26", "2021-11-30"), "validation: capture "
                                                                 "'qualisys_2021-11-30_static_postures.csv' is not held out")}
    for name, (declared, message) in cases.items():
        folder = tmp_path / name
        folder.mkdir()
        for path in sorted(FOLDER.glob("*.csv")):
            (folder / path.name).symlink_to(path)
        (folder / "session.toml").write_text(declared)
        with pytest.raises(SessionError, match=message.replace("(", r"\(")):
            load_arm_session(folder, allow_outside=True)


def test_validate_poses_says_whether_the_postures_were_held_out(tmp_path):
    """calibrate validate --poses on the real TIAGo tables (issue 29, item 5): the 11-26 postures are held out, the
    11-30 ones (declared as a session of their own) are the training file, which the check names as in-sample. The
    table sources once raised a TypeError here (a pose set's source is a table, its capture the file)."""
    if not (FOLDER / "qualisys_2021-11-30_static_postures.csv").is_file():
        pytest.skip(f"the third-party TIAGo postures are not here ({FOLDER} is absent)")
    from click.testing import CliRunner

    from cli import main

    text = readme_block("# session.toml of tiago_qualisys")
    before_validation = text[:text.index("[validation]")]
    declarations = {"train": text, "held": before_validation.replace("2021-11-30", "2021-11-26"),
                    "again": before_validation}
    for name, declared in declarations.items():
        folder = tmp_path / name
        folder.mkdir()
        for path in sorted(FOLDER.glob("*.csv")):
            (folder / path.name).symlink_to(path)
        (folder / "session.toml").write_text(declared)
    runner = CliRunner()
    result = runner.invoke(main, ["arm", str(tmp_path / "train"), "-o", str(tmp_path / "out"), "--allow-outside", "--quiet"])
    assert result.exit_code == 0, result.output
    for name, held_out in (("held", True), ("again", False)):
        result = runner.invoke(main, ["validate", str(tmp_path / "out"), "--poses", str(tmp_path / name),
                                      "--allow-outside", "--tol-mm", "50", "--json"])
        assert result.exit_code == 0, result.output
        poses = json.loads(result.output)["poses"]
        assert poses["held_out"] is held_out
        assert poses["fitted_captures"] == ([] if held_out else ["qualisys_2021-11-30_static_postures.csv"])
