"""The compliances' standard deviations under serially correlated noise (issue 26, review 3).

The same deflecting UR10 (c2 = 1.5e-5, c3 = 1e-5 rad/(N m)) is simulated twice with the same marker noise
variance, white and AR(1) with rho = 0.7 from frame to frame. The deflection is smooth along each sweep, so its
estimate averages the noise over stretches much longer than the correlation time: its variance grows by the AR(1)
inflation (1 + rho) / (1 - rho) = 5.67, the stds by 2.38. Stds that ignore the correlation stay where the white
noise puts them (a ratio of about 1) and claim compliances 2.4 times better known than they are.
"""

from __future__ import annotations

import math

import numpy as np
from support import simulated

from calibrate.arm.pipeline import calibrate_arm

COMPLIANCE = (0.0, 1.5e-5, 1e-5, 0.0, 0.0, 0.0)
RHO = 0.7


def test_correlated_noise_widens_the_compliance_stds_by_the_ar1_inflation(tmp_path):
    stds = {}
    for rho in (0.0, RHO):
        sim, session = simulated(tmp_path / f"rho{rho}", "ur10", 1, compliance=COMPLIANCE, noise=5e-5,
                                 noise_correlation=rho)
        compliance = calibrate_arm(session).compliance
        assert compliance is not None and compliance.kept == (1, 2), rho
        for j in compliance.kept:       # each found within 5 of its stds: the stds are not absurdly small
            assert abs(compliance.values[j] - COMPLIANCE[j]) < 5 * compliance.std[j], (rho, j)
        stds[rho] = compliance.std[[1, 2]]
    expected = math.sqrt((1 + RHO) / (1 - RHO))
    ratio = stds[RHO] / stds[0.0]
    assert np.all((0.75 * expected < ratio) & (ratio < 1.33 * expected)), ratio
