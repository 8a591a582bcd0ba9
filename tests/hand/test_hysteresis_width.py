"""A hysteretic glove sensor's band as hand.json reports it: its full width, 2c (issue 26, mutant
r6-hysteresis-half-width).

The joint fit's sensor reads the angle theta - c * direction (c half the band: flexing it reads c low,
extending c high), so the band between the two branches is 2c wide and its std twice c's. The row and its
coefficients are written here; the angle curve's inversion is checked against the voltage curve it inverts.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.hand.fit import SensorRows
from calibrate.hand.pipeline import _angle_curve


def test_the_band_is_twice_the_half_width_c_and_the_curve_inverts_the_voltage():
    angles = np.linspace(0.0, 1.4, 60)
    row = SensorRows(finger=0, joint=1, x=np.zeros(60), coefficients=np.zeros(0), weight=1.0, angle_centre=0.7,
                     angle_half=0.7, direction=np.ones(60))
    c = math.radians(1.5)
    coefficients = np.array([0.05, 0.9, 0.04, c])              # x = Q(u) ascending, then the band's c
    std = np.array([1e-3, 1e-3, 1e-3, math.radians(0.1)])
    curve, width, width_std = _angle_curve(row, coefficients, std, angles, None, 3)
    assert width == 2 * c and width_std == 2 * math.radians(0.1)
    u = (angles - 0.7) / 0.7
    x = coefficients[0] + coefficients[1] * u + coefficients[2] * u ** 2
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(x, curve), angles, atol=2e-4)
