"""Gravity loads of DH-table arms derived by hand (issue 26, review 3): a prismatic joint carries the weight of
every link beyond it, and a [payload] centre is read in the table's length unit.

Truth: a vertical prismatic joint (axis z, gravity -z) is pushed down by the weight of everything it lifts,
-g (m1 + m2 + payload); a one-link arm in a vertical plane declared in mm (a 0.5 m link of 2 kg, a 4 kg payload
100 mm beyond its far end) is loaded by -g (m l/2 + M (l + 0.1)) cos q.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.kinematics.chain import load_model
from calibrate.kinematics.gravity import chain_masses, gravity_torques

LIFT = """name = "lift"
length_unit = "m"
angle_unit = "deg"
gravity = [0.0, 0.0, -9.81]

[[joint]]
name = "z"
type = "prismatic"
a = 0.0
alpha = 0.0
d = 0.2
theta = 0.0
mass = 5.0
centre = [0.0, 0.0, -0.1]

[[joint]]
name = "arm"
type = "revolute"
a = 0.6
alpha = 0.0
d = 0.0
theta = 0.0
mass = 3.0
centre = [-0.3, 0.0, 0.0]

[payload]
mass = 2.0
centre = [0.05, 0.0, 0.0]
"""

PLANAR_MM = """name = "planar-mm"
length_unit = "mm"
angle_unit = "deg"
gravity = [0.0, -9.81, 0.0]

[[joint]]
name = "j1"
type = "revolute"
a = 500.0
alpha = 0.0
d = 0.0
theta = 0.0
mass = 2.0
centre = [-250.0, 0.0, 0.0]

[payload]
mass = 4.0
centre = [100.0, 0.0, 0.0]
"""


def test_a_prismatic_joint_carries_the_weight_of_every_link_beyond_it(tmp_path):
    path = tmp_path / "lift.toml"
    path.write_text(LIFT)
    chain = load_model(str(path))
    q = np.c_[np.random.default_rng(1).uniform(0.0, 0.5, 7), np.random.default_rng(2).uniform(-math.pi, math.pi, 7)]
    torques = gravity_torques(chain, chain_masses(chain), q)
    np.testing.assert_allclose(torques[:, 0], -9.81 * (5.0 + 3.0 + 2.0), rtol=1e-12)
    np.testing.assert_allclose(torques[:, 1], 0.0, atol=1e-9)          # a vertical axis: gravity turns it nowhere


def test_a_payload_centre_is_in_the_tables_length_unit(tmp_path):
    path = tmp_path / "planar-mm.toml"
    path.write_text(PLANAR_MM)
    chain = load_model(str(path))
    q = np.random.default_rng(3).uniform(-math.pi, math.pi, (9, 1))
    expected = -9.81 * (2.0 * 0.25 + 4.0 * (0.5 + 0.1)) * np.cos(q[:, 0])
    np.testing.assert_allclose(gravity_torques(chain, chain_masses(chain), q)[:, 0], expected, rtol=1e-9, atol=1e-9)
