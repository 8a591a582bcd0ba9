"""A bag's body-frame marker points on a pose topic are turned by the ROS quaternion, x, y, z, w (issue 26,
mutant r6-bag-quaternion-order). Messages are built here as plain objects; the reference rotation is scipy's
``from_quat`` (x, y, z, w as ROS writes them), computed apart from the reader."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calibrate.io.bag import POSE, TRANSFORM, _samples
from calibrate.io.bag_layout import BagMarker


def _vector(v):
    return SimpleNamespace(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _message(kind, origin, xyzw):
    quaternion = SimpleNamespace(x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])
    if kind == POSE:
        return SimpleNamespace(pose=SimpleNamespace(position=_vector(origin), orientation=quaternion))
    return SimpleNamespace(transform=SimpleNamespace(translation=_vector(origin), rotation=quaternion))


@pytest.mark.parametrize("kind", [POSE, TRANSFORM])
def test_body_frame_points_follow_the_body_turned_by_its_quaternion(kind, tmp_path):
    rng = np.random.default_rng(4)
    rotations = Rotation.random(20, random_state=rng)
    origins = rng.uniform(-1.0, 1.0, (20, 3))
    messages = [(0, 0, _message(kind, o, q)) for o, q in zip(origins, rotations.as_quat())]
    stamps = np.arange(20, dtype=np.int64) * 10_000_000
    point = (0.05, -0.02, 0.11)
    markers = [BagMarker(label="tip", topic="/body", point=point), BagMarker(label="origin", topic="/body")]
    out = _samples("/body", kind, messages, stamps, markers, tmp_path / "s.bag")
    np.testing.assert_array_equal(out["tip"][0], stamps)
    np.testing.assert_allclose(out["tip"][1], rotations.apply(point) + origins, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["origin"][1], origins, rtol=0, atol=0)
