"""Rotations, rigid transforms and lines in 3D.

A pose is a 4x4 homogeneous matrix ``A2B`` that maps coordinates in frame A to frame B; stacks
of poses have shape ``(n, 4, 4)``. Angles are radians, lengths metres. A line is a point and a
unit direction, both ``(3,)``.
"""

from __future__ import annotations

import math

import numpy as np


def rotation_about(axis, angles) -> np.ndarray:
    """Rotations about a unit ``axis`` (3,) by ``angles`` (...,), shape (..., 3, 3) (Rodrigues)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    if np.ndim(angles) == 0 and math.isfinite(angles):   # one angle (the DH rows, a table's frames): in floats,
        c, s = float(np.cos(angles)), float(np.sin(angles))  # the array path's operations in its order (numpy's cos
        t = 1.0 - c                                          # and sin, not libm's): the same numbers, signed zeros too
        a = axis.tolist()
        k = ((0.0, -a[2], a[1]), (a[2], 0.0, -a[0]), (-a[1], a[0], 0.0))
        return np.array([[((1.0 if i == j else 0.0) * c + s * k[i][j]) + t * (a[i] * a[j]) for j in range(3)]
                         for i in range(3)])
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles)[..., None, None], np.sin(angles)[..., None, None]
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) * c + s * k + (1.0 - c) * np.outer(axis, axis)


def rot_x(angle) -> np.ndarray:
    return rotation_about([1.0, 0.0, 0.0], angle)


def rot_y(angle) -> np.ndarray:
    return rotation_about([0.0, 1.0, 0.0], angle)


def rot_z(angle) -> np.ndarray:
    return rotation_about([0.0, 0.0, 1.0], angle)


def transform(rotation=None, translation=None) -> np.ndarray:
    """A 4x4 pose from a rotation (3, 3) and a translation (3,)."""
    pose = np.eye(4)
    if rotation is not None:
        pose[:3, :3] = rotation
    if translation is not None:
        pose[:3, 3] = translation
    return pose


def invert_transform(A2B) -> np.ndarray:
    """Inverse of a pose (..., 4, 4) without a general matrix inverse."""
    A2B = np.asarray(A2B, dtype=float)
    B2A = np.zeros_like(A2B)
    rotation_t = np.swapaxes(A2B[..., :3, :3], -1, -2)
    B2A[..., :3, :3] = rotation_t
    B2A[..., :3, 3] = -np.einsum("...ij,...j->...i", rotation_t, A2B[..., :3, 3])
    B2A[..., 3, 3] = 1.0
    return B2A


def transform_from_dh(a: float, alpha: float, d: float, theta: float, beta: float = 0.0) -> np.ndarray:
    """The constant pose of a DH (or Hayati) row: ``Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)``.

    With ``beta = 0`` this is standard Denavit-Hartenberg (eq. 5.2 of the seed thesis); with
    ``d = 0`` and ``beta`` set it is the Hayati modification for near-parallel axes (eq. 5.3).
    The joint variable is added to ``theta`` (revolute) or ``d`` (prismatic) by the caller.
    """
    pose = transform(rot_z(theta))
    pose = pose @ transform(translation=[0.0, 0.0, d])
    pose = pose @ transform(translation=[a, 0.0, 0.0])
    pose = pose @ transform(rot_x(alpha))
    return pose @ transform(rot_y(beta))


def rpy_from_matrix(rotation) -> np.ndarray:
    """Roll, pitch, yaw (URDF convention, ``R = Rz(yaw) Ry(pitch) Rx(roll)``), shape (3,)."""
    r = np.asarray(rotation, dtype=float)
    pitch = np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0]))
    if np.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, np.arctan2(-r[0, 1], r[1, 1])])
    return np.array([np.arctan2(r[2, 1], r[2, 2]), pitch, np.arctan2(r[1, 0], r[0, 0])])


def matrix_from_rpy(rpy) -> np.ndarray:
    """Rotation from roll, pitch, yaw (URDF convention), shape (3, 3)."""
    roll, pitch, yaw = rpy
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def angle_between(u, v) -> float:
    """Angle between two vectors (3,), rad, accurate near 0 and pi (atan2 of cross and dot, not acos)."""
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), float(u @ v)))


def rotation_angle(rotation) -> float:
    """Angle of a rotation matrix (3, 3), rad in [0, pi], accurate for small rotations."""
    r = np.asarray(rotation, dtype=float)
    skew = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return float(np.arctan2(0.5 * np.linalg.norm(skew), 0.5 * (np.trace(r) - 1.0)))


#: how far a rigid pose's rotation may be from orthonormal (computed ones are to ~1e-15; a hand edit is not)
RIGID_TOLERANCE = 1e-6


def is_rigid(pose, tolerance: float = RIGID_TOLERANCE) -> bool:
    """Whether the (4, 4) ``pose`` is a rigid transform: a proper orthonormal rotation (within ``tolerance``) and
    the last row 0 0 0 1."""
    pose = np.asarray(pose, dtype=float)
    rotation = pose[:3, :3]
    return bool(np.abs(rotation.T @ rotation - np.eye(3)).max() < tolerance and np.linalg.det(rotation) > 0
                and np.array_equal(pose[3], [0.0, 0.0, 0.0, 1.0]))


def orthonormal_basis(direction) -> np.ndarray:
    """Two unit vectors (2, 3) that complete the unit ``direction`` to a right-handed basis."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x)])


def transform_from_points(source, target) -> np.ndarray:
    """The rigid pose (4, 4) that best maps points ``source`` (n, 3) onto ``target`` (n, 3).

    Least squares over the point pairs (Kabsch / Umeyama without scale); a reflection is never
    returned.
    """
    source, target = np.asarray(source, dtype=float), np.asarray(target, dtype=float)
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - cs).T @ (target - ct))
    sign = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T
    return transform(rotation, ct - rotation @ cs)


def matrix_from_xyz(angles) -> np.ndarray:
    """Rotation ``Rx(phi) Ry(theta) Rz(psi)`` from ``(phi, theta, psi)``, shape (3, 3).

    The reading of the seed's Table 3.4 "RPY" angles under which its fingers point away from
    the wrist and its abduction axes stand normal to the dorsum (see docs/hand.md).
    """
    phi, theta, psi = angles
    return rot_x(phi) @ rot_y(theta) @ rot_z(psi)


def xyz_from_matrix(rotation) -> np.ndarray:
    """``(phi, theta, psi)`` with ``R = Rx(phi) Ry(theta) Rz(psi)``, shape (3,)."""
    r = np.asarray(rotation, dtype=float)
    theta = np.arctan2(r[0, 2], np.hypot(r[0, 0], r[0, 1]))
    if np.hypot(r[0, 0], r[0, 1]) < 1e-12:  # gimbal lock: put everything in phi
        return np.array([np.arctan2(r[2, 1], r[1, 1]), theta, 0.0])
    return np.array([np.arctan2(-r[1, 2], r[2, 2]), theta, np.arctan2(-r[0, 1], r[0, 0])])
