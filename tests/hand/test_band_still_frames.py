"""A hysteretic sensor's still frames, and only those, are weighted by its band (issue 26, mutant
r6-band-still-frames).

Flexing or extending, the branch a hysteretic sensor reads on is known (direction +1 or -1) and its row keeps
the weight of its noise; still (direction 0) the branch is not known, so its voltage is uncertain by the band's
half-width c through the curve's slope as well: weight w sigma_x / sqrt(sigma_x^2 + (c dQ/dtheta)^2). The row, the
fit and the slope of the curve are written here by hand.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from calibrate.hand.fit import SensorRows
from calibrate.hand.pipeline import _misfit_rows


def test_only_the_still_frames_of_a_banded_sensor_lose_weight():
    frames = 90
    direction = np.repeat([1.0, 0.0, -1.0], 30)
    theta = np.linspace(0.1, 1.3, frames)
    centre, half, w = 0.7, 0.6, 2e-3
    row = SensorRows(finger=0, joint=1, x=np.zeros(frames), coefficients=np.zeros(0), weight=w, angle_centre=centre,
                     angle_half=half, direction=direction)
    a0, a1, a2, c = 0.02, 0.95, -0.08, math.radians(2.0)
    angles = np.zeros((frames, 4))
    angles[:, 1] = theta
    variance = (0.4e-3) ** 2
    joint = SimpleNamespace(coefficients=[np.array([a0, a1, a2, c])], coefficient_std=[np.array([1e-3] * 3 + [1e-3])],
                            angles=[angles], variance=variance)
    (out, key), = _misfit_rows([(row, ("index", 0))], joint)
    assert key == ("index", 0)
    u = (theta - c * direction - centre) / half
    slope = (a1 + 2 * a2 * u) / half                  # dQ/dtheta of Q(u) = a0 + a1 u + a2 u^2
    sigma_x = math.sqrt(variance) / w
    expected = np.where(direction == 0, w * sigma_x / np.sqrt(sigma_x ** 2 + (c * slope) ** 2), w)
    np.testing.assert_allclose(out.weight, expected, rtol=1e-12)
    assert out.weight[30:60].max() < 0.99 * w       # a 2 deg band: the still frames weigh less (3-4 %)
    np.testing.assert_array_equal(out.coefficients, joint.coefficients[0])


def test_no_band_beyond_three_stds_leaves_the_rows_as_they_are():
    row = SensorRows(finger=0, joint=1, x=np.zeros(3), coefficients=np.zeros(0), weight=1.0, direction=np.zeros(3))
    joint = SimpleNamespace(coefficients=[np.array([0.0, 1.0, 1e-4])], coefficient_std=[np.array([1e-3, 1e-3, 1e-3])],
                            angles=[np.zeros((3, 4))], variance=1e-8)
    assert _misfit_rows([(row, ("index", 0))], joint) is None
