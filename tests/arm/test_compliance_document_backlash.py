"""calibration.json's backlash read back, a negative step too (issue 26, mutant r6-document-negative-backlash).

A step against the load (TIAGo's joint 7: -3.0 deg) is kept by the selection and written to calibration.json;
validate and compensate read it back from there. Refusing b < 0 would refuse the calibration the command just
wrote. Truth: b sign(tau) / 2 with tau the UR10's own gravity torques, computed here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.arm.compliance import compliance_from_document
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.gravity import chain_masses, gravity_torques, load_side


def _document(b):
    entry = {"joints": [], "backlash": [{"joint": 3, "b_rad": b, "std": 1e-4}]}
    return {"robot": {"nominal_source": "ur10"}, "joints": [{} for _ in range(6)], "compliance": entry}


@pytest.mark.parametrize("b", [math.radians(-3.0), math.radians(0.4)])
def test_a_backlash_step_of_either_sign_is_read_back_and_predicts_its_deflection(tmp_path, b):
    nominal = load_model("ur10")
    q = nominal.random_configurations(30, np.random.default_rng(8))
    compliance = compliance_from_document(_document(b), tmp_path / "calibration.json")
    assert compliance.kept_backlash == (2,) and compliance.backlash[2] == b
    side = load_side(gravity_torques(nominal, chain_masses(nominal), q))[:, 2]
    assert (side > 0).any() and (side < 0).any()
    np.testing.assert_allclose(compliance.deflection(q)[:, 2], b * side / 2.0, rtol=1e-12, atol=0.0)
    assert np.allclose(compliance.deflection(q)[:, [0, 1, 3, 4, 5]], 0.0)


def test_a_zero_step_is_refused_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"calibration.json: compliance.backlash\[0\].b_rad is 0.0; expected a backlash "
                                         "other than 0"):
        compliance_from_document(_document(0.0), tmp_path / "calibration.json")
