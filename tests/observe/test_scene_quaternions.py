"""scene.toml's object poses from a table's quaternions are scipy's rotations (issue 26, mutant
r6-scene-quaternion). The table's columns are qw, qx, qy, qz (scalar first) and x, y, z in pose_units; the
reference matrices are scipy's (``from_quat`` takes x, y, z, w), computed apart from the reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from calibrate.observe.scene import _quaternion_poses


def test_table_quaternions_give_scipys_rotations_and_the_positions_in_metres():
    rng = np.random.default_rng(11)
    rotations = Rotation.random(50, random_state=rng)
    xyzw = rotations.as_quat()
    scale = 1.004                     # within the reader's unit tolerance (0.01): normalised, one rotation
    columns = {"qw": scale * xyzw[:, 3], "qx": scale * xyzw[:, 0], "qy": scale * xyzw[:, 1], "qz": scale * xyzw[:, 2],
               "x": rng.uniform(-500, 500, 50), "y": rng.uniform(-500, 500, 50), "z": rng.uniform(0, 900, 50)}
    poses = _quaternion_poses(Path("object_poses.csv"), "objects.cup", columns, np.arange(2, 52), 1e-3)
    np.testing.assert_allclose(poses[:, :3, :3], rotations.as_matrix(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(poses[:, :3, 3], np.column_stack([columns["x"], columns["y"], columns["z"]]) * 1e-3,
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(poses[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (50, 1)))
