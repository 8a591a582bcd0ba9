"""A reading channel's unit (issue 26, review 3): its own when it has one, else the session's.

Channels q1..qn of a capture carry the joint readings; one written without a unit (many exporters leave
ANALOG:UNITS empty) is in the session's ``joint_units`` (revolute) or ``length_unit`` (prismatic). The truth is
the conversion by hand: 90 deg = pi / 2 rad, 250 mm = 0.25 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.errors import SessionError
from calibrate.io.capture import AnalogChannel, Capture
from calibrate.io.session import channel_readings

FRAMES = 5


def _capture(unit, values):
    channel = AnalogChannel(name="q1", unit=unit, rate=50.0, samples=np.asarray(values, dtype=float), label="q1")
    return Capture(labels=("m1",), positions=np.zeros((FRAMES, 1, 3)), rate=50.0, analogs=(channel,))


@pytest.mark.parametrize("units, expected", [("deg", math.pi / 2), ("rad", 90.0)])
def test_a_revolute_channel_without_a_unit_is_in_the_sessions_joint_units(units, expected):
    readings = channel_readings(_capture("", [90.0] * FRAMES), 0, "revolute", joint_units=units)
    np.testing.assert_allclose(readings, expected, rtol=1e-12)


def test_a_channels_own_unit_wins_over_the_sessions():
    readings = channel_readings(_capture("DEG", [90.0] * FRAMES), 0, "revolute", joint_units="rad")
    np.testing.assert_allclose(readings, math.pi / 2, rtol=1e-12)


def test_a_prismatic_channel_without_a_unit_is_in_the_sessions_length_unit():
    readings = channel_readings(_capture("", [250.0] * FRAMES), 0, "prismatic", length_unit="mm")
    np.testing.assert_allclose(readings, 0.25, rtol=1e-12)


def test_a_channel_in_no_known_unit_is_refused_naming_it():
    with pytest.raises(SessionError, match=r"analog channel 'q1' has unit 'grad'"):
        channel_readings(_capture("grad", [1.0] * FRAMES), 0, "revolute")
