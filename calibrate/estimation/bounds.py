"""The physical limit of a fit: Cramér-Rao bounds of the per-sweep measurement model.

During a sweep every marker on the moving links turns rigidly about one line by one angle per
frame, with Gaussian noise of standard deviation sigma per coordinate. The Fisher information of
that model, evaluated at the true parameters (line, each marker's radius, height and phase, each
frame's angle), bounds the covariance of any unbiased estimate of the line; its inverse, with the
per-frame angles marginalised, is the bound on the line.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.geometry import orthonormal_basis
from .fused_model import SweepState, normal_equations


def line_bound(axis_point, direction, positions, angles, mask, sigma: float):
    """The Cramér-Rao bound of one revolute sweep's axis line: the fused model's Fisher information at the truth.

    Parameters
    ----------
    axis_point, direction : ndarray, shape (3,)
        The true axis line in the capture frame (any point on it; unit direction).
    positions : ndarray, shape (M, 3)
        The moving markers' true positions at the sweep's first frame, m.
    angles : ndarray, shape (T,)
        The true joint angle of every frame since the first, rad.
    mask : ndarray of bool, shape (T, M)
        Which samples are seen.
    sigma : float
        Noise standard deviation per coordinate, m.

    Returns
    -------
    point : ndarray, shape (3,)
        The line's point closest to the markers' centroid (where the covariance is given).
    covariance : ndarray, shape (4, 4)
        Offsets of the point along ``basis`` (m) and tilts towards them (rad).
    basis : ndarray, shape (2, 3)
    """
    v = np.asarray(direction, dtype=float)
    positions = np.asarray(positions, dtype=float)
    centroid = positions.mean(axis=0)
    point = axis_point + ((centroid - axis_point) @ v) * v
    u, w = orthonormal_basis(v)
    rel = positions - point
    height = rel @ v
    radial = rel - height[:, None] * v
    radius = np.linalg.norm(radial, axis=1)
    phase = np.arctan2(radial @ w, radial @ u)
    theta = np.asarray(angles, dtype=float) + phase[0]
    state = SweepState(u=u, w=w, v=v, point=point, radius=radius, height=height, phase=phase - phase[0], theta=theta)
    schur = normal_equations(state, mask, np.zeros(mask.shape + (3,))).schur
    return point, sigma ** 2 * np.linalg.inv(schur)[:4, :4], np.stack([u, w])
