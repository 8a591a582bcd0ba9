"""A simulator's truth.json is a robot model (issue 23): calibrate validate OUT --against DIR/truth.json
compares a calibration with the robot that made the session."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import REPO

import calibrate
from calibrate.errors import ModelError
from calibrate.kinematics.chain import load_model, load_truth
from calibrate.kinematics.truth import ARM_TRUTH_SCHEMA
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session
from cli import main


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A session at the simulator's default noise and its calibration, and a second robot's session (another seed)."""
    tmp = tmp_path_factory.mktemp("truth")
    runner = CliRunner()
    for name, seed in (("own", "0"), ("other", "1")):
        result = runner.invoke(main, ["simulate", "arm", "ur5", "--seed", seed, "-o", str(tmp / name)])
        assert result.exit_code == 0, result.output
    result = runner.invoke(main, ["arm", str(tmp / "own"), "-o", str(tmp / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    return tmp


def test_a_calibration_passes_against_its_own_truth_at_the_simulators_noise(runs):
    truth = json.loads((runs / "own" / "truth.json").read_text())
    assert truth["schema"] == ARM_TRUTH_SCHEMA and truth["noise"] == pytest.approx(0.5e-3)  # the default noise
    result = CliRunner().invoke(main, ["validate", str(runs / "out"), "--against", str(runs / "own" / "truth.json")])
    assert result.exit_code == 0, result.output
    assert f"PASS: nominal check against {runs / 'own' / 'truth.json'}" in result.stdout
    check = calibrate.validate(runs / "out", against=str(runs / "own" / "truth.json")).nominal
    assert check.passed and check.tcp["max_m"] < 0.5e-3


def test_a_calibration_fails_against_another_robots_truth(runs):
    result = CliRunner().invoke(main, ["validate", str(runs / "out"), "--against", str(runs / "other" / "truth.json")])
    assert result.exit_code not in (0, 2), result.output          # outside tolerance, not bad input
    assert result.stdout.startswith("FAIL: nominal check")
    check = calibrate.validate(runs / "out", against=str(runs / "other" / "truth.json")).nominal
    assert not check.passed and check.tcp["max_m"] > 1e-3


def test_the_truth_read_as_a_model_is_the_simulators_true_robot(tmp_path):
    sim = simulate_arm(load_model("fanuc_lrmate200id"), np.random.default_rng(3), robot="fanuc_lrmate200id",
                       options=ArmSimulationOptions(frames=20))
    write_arm_session(sim, tmp_path / "s")
    model = load_model(str(tmp_path / "s" / "truth.json"))
    assert model.coupling is None and model.n_joints == sim.true_chain.n_joints      # physical joint values
    q = sim.true_chain.random_configurations(50, np.random.default_rng(0))
    np.testing.assert_allclose(model.tool_pose(q), sim.true_chain.tool_pose(q), atol=1e-12)
    np.testing.assert_allclose(model.limits, sim.true_chain.limits)


def test_a_truth_written_before_the_schema_key_still_reads(tmp_path):
    old = json.loads((REPO / "samples" / "rv2a" / "truth.json").read_text())
    for key in ("schema", "backlash_rad", "compliance_rad_per_Nm", "payload"):     # what older simulators lacked
        old.pop(key, None)
    (tmp_path / "truth.json").write_text(json.dumps(old, indent=1))
    model = load_truth(tmp_path / "truth.json")
    assert model.n_joints == 6 and model.name == "melfa_rv2a (truth)"


@pytest.mark.parametrize("sample, message", [
    ("hand", "this is a hand simulation's .* truth.json, not an arm's"),
])
def test_another_simulations_truth_is_refused_naming_what_it_is(sample, message):
    with pytest.raises(ModelError, match=message):
        load_model(str(REPO / "samples" / sample / "truth.json"))


@pytest.mark.parametrize("document, message", [
    ([1, 2], "expected a JSON object"),
    ({"format": 1, "robot": "x"}, "dh: expected the true DH table"),
    ({"schema": "urn:calibrate:schema:report:1"}, "schema: expected urn:calibrate:schema:arm-truth:1"),
    ({"schema": "urn:calibrate:schema:trial-truth:1"}, "a trial simulation's .* not an arm's"),
])
def test_a_broken_truth_is_refused_with_the_key(tmp_path, document, message):
    (tmp_path / "truth.json").write_text(json.dumps(document))
    with pytest.raises(ModelError, match=message):
        load_truth(tmp_path / "truth.json")


def test_a_broken_row_names_its_key(tmp_path):
    truth = json.loads((REPO / "samples" / "rv2a" / "truth.json").read_text())
    truth["dh"]["joints"][2]["alpha"] = "90"
    (tmp_path / "truth.json").write_text(json.dumps(truth))
    with pytest.raises(ModelError, match=r"dh\.joints\[2\]\.alpha: expected a finite number"):
        load_truth(tmp_path / "truth.json")
