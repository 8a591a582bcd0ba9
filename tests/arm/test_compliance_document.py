"""calibration.json's compliance entry read back (issue 26, review 3): its payload enters the torques.

A calibration made with a declared payload stores it under ``compliance.payload``; validate and compensate read
the deflection from there. Read without it, a UR10 carrying 10 kg at its flange would be predicted with the
torques of the bare arm: the shoulder's deflection half of what it is (the 10 kg double its largest torque).
Truth: the torques of the UR10's own masses with the 10 kg added at its last link, c2 times their J2 component.
"""

from __future__ import annotations

import numpy as np

from calibrate.arm.compliance import compliance_from_document
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.gravity import chain_masses, gravity_torques

C2 = 1.5e-5


def _document(payload):
    entry = {"joints": [{"joint": 2, "c_rad_per_Nm": C2, "std": 1e-7, "max_deflection_rad": 0.002}]}
    if payload is not None:
        entry["payload"] = payload
    return {"robot": {"nominal_source": "ur10"}, "joints": [{} for _ in range(6)], "compliance": entry}


def test_the_payload_of_a_calibration_enters_the_deflection_it_predicts(tmp_path):
    nominal = load_model("ur10")
    q = nominal.random_configurations(20, np.random.default_rng(5))
    centre = np.array([0.0, 0.0, 0.05])
    loaded = compliance_from_document(_document({"mass_kg": 10.0, "centre_m": centre.tolist()}),
                                      tmp_path / "calibration.json")
    bare = compliance_from_document(_document(None), tmp_path / "calibration.json")
    torques = gravity_torques(nominal, chain_masses(nominal).with_payload(10.0, centre), q)
    np.testing.assert_allclose(loaded.deflection(q)[:, 1], C2 * torques[:, 1], rtol=1e-9, atol=1e-15)
    assert np.allclose(loaded.deflection(q)[:, [0, 2, 3, 4, 5]], 0.0)
    assert np.abs(loaded.deflection(q)[:, 1]).max() > 1.5 * np.abs(bare.deflection(q)[:, 1]).max()
