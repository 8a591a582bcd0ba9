"""The dorsum pose's covariance from the rigid fit, against the scatter of the fit over seeded noisy markers.

Truth built here: a dorsum pose, three markers l, r, u on it (w's origin off their centroid, so the rotation and the
position errors correlate), isotropic Gaussian noise per marker; 4000 fits of independent draws. The error of
each fit is (dphi, do): R_fit = R exp([dphi]x) (about w's axes), do = o_fit - o (the capture frame), the
convention the tracker propagates into the markers (track._marker_covariance). The reported covariance must
match the scatter's, its correlations between rotation and position included.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from calibrate.observe.track_dorsum import rigid_fit


def test_the_rigid_fits_covariance_is_the_scatter_of_its_errors():
    rng = np.random.default_rng(7)
    shape = np.array([[0.02, 0.01, 0.0], [0.09, -0.01, 0.0], [0.05, 0.07, 0.005]])       # l, r, u in w, m
    rotation = Rotation.from_rotvec([0.3, -0.5, 1.1]).as_matrix()
    origin = np.array([0.4, -0.2, 0.9])
    sigmas = np.array([0.5e-3, 1.0e-3, 0.7e-3])
    trials = 4000
    points = (shape @ rotation.T + origin)[None] + rng.normal(size=(trials, 3, 3)) * sigmas[None, :, None]
    poses, covariance = rigid_fit(shape, points, np.tile(sigmas ** 2, (trials, 1)))
    dphi = Rotation.from_matrix(np.swapaxes(np.broadcast_to(rotation, (trials, 3, 3)), 1, 2) @ poses[:, :3, :3]).as_rotvec()
    errors = np.hstack([dphi, poses[:, :3, 3] - origin])
    empirical = np.cov(errors.T)
    reported = covariance.mean(axis=0)
    std = np.sqrt(np.diag(empirical))
    assert np.allclose(np.sqrt(np.diag(reported)), std, rtol=0.08)
    correlation = empirical / np.outer(std, std)
    predicted = reported / np.outer(np.sqrt(np.diag(reported)), np.sqrt(np.diag(reported)))
    assert np.abs(correlation[:3, 3:]).max() > 0.5              # the case correlates rotation with position
    assert np.abs(correlation - predicted).max() < 0.06, np.round(correlation - predicted, 3)
