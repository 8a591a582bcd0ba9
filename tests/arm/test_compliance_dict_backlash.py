"""calibration.json's compliance entry carries each term's own value and std (issue 26, mutant r6-json-backlash-std).

A joint keeping a backlash but no compliance has no compliance std (NaN); its backlash std is its own. The
Compliance here is built by hand with distinct numbers for every field, so a copied field shows.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.arm.compliance import Compliance
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.gravity import chain_masses


def test_the_backlash_entry_is_the_backlash_value_and_its_own_std():
    nominal = load_model("ur10")
    n = nominal.n_joints
    values, std = np.zeros(n), np.full(n, np.nan)
    values[1], std[1] = 1.5e-5, 2e-7
    backlash, backlash_std = np.zeros(n), np.full(n, np.nan)
    backlash[1], backlash_std[1] = math.radians(0.2), math.radians(0.01)
    backlash[6 - 1], backlash_std[6 - 1] = math.radians(-3.0), math.radians(0.27)
    compliance = Compliance(values=values, std=std, kept=(1,), candidates=(1, 2), shares={1: 1e-3}, rms_rigid=2e-3,
                            rms=1e-3, max_deflection=np.abs(values) * 100.0, nominal=nominal, masses=chain_masses(nominal),
                            backlash=backlash, backlash_std=backlash_std, kept_backlash=(1, 5),
                            backlash_shares={1: 1.1e-3, 5: 1.2e-3})
    document = compliance.to_dict()
    assert document["joints"] == [{"joint": 2, "c_rad_per_Nm": 1.5e-5, "std": 2e-7, "max_deflection_rad": 1.5e-3,
                                   "rms_without_m": 1e-3}]
    assert document["backlash"] == [
        {"joint": 2, "b_rad": math.radians(0.2), "std": math.radians(0.01), "rms_without_m": 1.1e-3},
        {"joint": 6, "b_rad": math.radians(-3.0), "std": math.radians(0.27), "rms_without_m": 1.2e-3}]
