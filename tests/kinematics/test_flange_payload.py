"""A payload declared at the tool frame (``[payload]`` of a session) loads the joints where the tool frame puts it.

Truth built here: a two-joint standard-DH arm written out by hand (T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i)
Rx(alpha_i)) with a tool point 50/20/100 mm off the flange; the payload's only force m g acts at the tool pose
times its centre, and joint j's generalised gravity force is ((p - o_(j-1)) x m g) . z_(j-1).
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.kinematics.chain import load_model
from calibrate.kinematics.gravity import STANDARD_GRAVITY, LinkMasses, flange_payload, gravity_torques

TABLE = """name = "two_joints"
length_unit = "mm"
angle_unit = "deg"
home = [0.0, 0.0]

[[joint]]
name = "j1"
type = "revolute"
a = 300.0
alpha = 90.0
d = 200.0
theta = 0.0
limits = [-170.0, 170.0]

[[joint]]
name = "j2"
type = "revolute"
a = 250.0
alpha = 0.0
d = 0.0
theta = 0.0
limits = [-170.0, 170.0]

[tool]
point = [50.0, 20.0, 100.0]
"""


def _dh(q, d, a, alpha):
    c, s, ca, sa = math.cos(q), math.sin(q), math.cos(alpha), math.sin(alpha)
    return np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1.0]])


def test_a_payload_at_the_tool_frame_loads_the_joints_at_the_tool_point(tmp_path):
    (tmp_path / "two.toml").write_text(TABLE, encoding="utf-8")
    chain = load_model(str(tmp_path / "two.toml"))
    mass, centre = 4.0, np.array([0.01, -0.03, 0.02])           # kg; m in the tool frame
    empty = LinkMasses(masses=np.zeros(2), centres=np.zeros((2, 3)), gravity=np.array(STANDARD_GRAVITY))
    loaded = flange_payload(chain, empty, mass, centre)
    rng = np.random.default_rng(2)
    q = rng.uniform(-2.5, 2.5, (20, 2))
    torques = gravity_torques(chain, loaded, q)
    force = mass * np.array(STANDARD_GRAVITY)
    for k, (q1, q2) in enumerate(q):
        frame1 = _dh(q1, 0.2, 0.3, math.pi / 2)
        frame2 = frame1 @ _dh(q2, 0.0, 0.25, 0.0)
        point = frame2 @ np.append(np.array([0.05, 0.02, 0.1]) + centre, 1.0)     # the tool frame is only moved
        expected = [np.cross(point[:3] - origin, force) @ axis
                    for origin, axis in ((np.zeros(3), np.array([0.0, 0.0, 1.0])), (frame1[:3, 3], frame1[:3, 2]))]
        assert np.allclose(torques[k], expected, rtol=1e-9, atol=1e-9), (k, torques[k], expected)
