"""The glove curve's slope is the derivative of its angle (issue 26): the tracker's and the fit's
linearisations use ``curve_slope``, so a slope without its chain-rule factor changes every track."""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.hand.sensors import curve_angle, curve_slope


@pytest.mark.parametrize("centre,half", [(2.5, 0.8), (-0.3, 3.0), (1.0, 0.05)])
def test_the_curve_slope_is_a_central_difference_of_the_curve_angle(centre, half):
    coefficients = np.array([0.4, 1.1, -0.35, 0.2, 0.07])
    voltages = centre + half * np.linspace(-1.2, 1.2, 25)
    step = 1e-6 * half
    numeric = (curve_angle(coefficients, centre, half, voltages + step)
               - curve_angle(coefficients, centre, half, voltages - step)) / (2 * step)
    slope = curve_slope(coefficients, centre, half, voltages)
    assert np.allclose(slope, numeric, rtol=1e-6, atol=1e-9 / half)
    assert np.abs(slope).max() > 0.1 / half                  # not a flat curve: the comparison can fail
