"""dh.csv at hand-computed cases (issue 26, review 3): units of every column and angle differences wrapped.

The rows are built here, so the expected cells are computed by hand from SI values: 1 m = 1000 mm,
1 rad = 180 / pi deg; an angle of +179.9 deg against a nominal of -179.9 deg is 0.2 deg off, not 359.8.
"""

from __future__ import annotations

import csv
import io
import math

import pytest

from calibrate.arm.tables import dh_csv_text
from calibrate.kinematics.chain import DHRow


def _rows():
    nominal = [DHRow("j1", "revolute", a=0.1, alpha=math.pi / 2, d=0.3, theta=-math.radians(179.9)),
               DHRow("j2", "revolute", a=0.4, alpha=0.0, d=0.0, theta=0.0)]
    calibrated = [DHRow("j1", "revolute", a=0.1012, alpha=math.pi / 2 + math.radians(0.05), d=0.2995,
                        theta=math.radians(179.9)),
                  DHRow("j2", "revolute", a=0.4003, alpha=-math.radians(0.02), d=0.0, theta=math.radians(0.5))]
    std = [{"a": 2e-5, "alpha": math.radians(0.01), "d": 3e-5, "theta": math.radians(0.02), "beta": None},
           {"a": 1e-5, "alpha": math.radians(0.004), "d": None, "theta": math.radians(0.03), "beta": None}]
    return calibrated, nominal, std


def _table():
    return list(csv.DictReader(io.StringIO(dh_csv_text(*_rows()))))


def test_an_angle_across_the_half_turn_differs_by_its_short_way_round():
    first = _table()[0]
    assert float(first["theta_deg"]) == pytest.approx(179.9, abs=1e-6)
    assert float(first["theta_nominal_deg"]) == pytest.approx(-179.9, abs=1e-6)
    assert float(first["theta_diff_deg"]) == pytest.approx(-0.2, abs=1e-6)


def test_values_differences_and_stds_are_in_mm_and_deg():
    first, second = _table()
    assert float(first["a_mm"]) == pytest.approx(101.2, abs=1e-6)
    assert float(first["a_diff_mm"]) == pytest.approx(1.2, abs=1e-6)
    assert float(first["d_diff_mm"]) == pytest.approx(-0.5, abs=1e-6)
    assert float(first["alpha_diff_deg"]) == pytest.approx(0.05, abs=1e-6)
    assert float(first["a_std_mm"]) == pytest.approx(0.02, abs=1e-6)
    assert float(first["d_std_mm"]) == pytest.approx(0.03, abs=1e-6)
    assert float(first["theta_std_deg"]) == pytest.approx(0.02, abs=1e-6)
    assert float(second["alpha_std_deg"]) == pytest.approx(0.004, abs=1e-6)
    assert second["d_std_mm"] == "" and second["beta_std_deg"] == ""       # not identified: no std
