"""A pose set's model sigma takes its share of the fitted parameters' degrees of freedom (issue 26, mutant
r6-posed-sigma-dof).

The residuals here are those of a linear least-squares fit written by hand: a random design of G columns (the
base's 6, the free rows, 3 per marker) over the 3 S coordinates, fitted to Gaussian noise, so that
E[sum r^2] = sigma^2 (3 S - G) exactly. A pose calibration has few samples per parameter (20 poses of 3 markers:
180 coordinates for 33 parameters): a sigma over 3 S would be 9 % small, and the pose ratio with it.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from calibrate.arm.posed import pose_residuals

POSES, MARKERS, FREE = 20, 3, 18


def _fitted_residual(rng, sigma, columns):
    design = rng.standard_normal((3 * POSES * MARKERS, columns))
    noise = sigma * rng.standard_normal(3 * POSES * MARKERS)
    residual = noise - design @ np.linalg.lstsq(design, noise, rcond=None)[0]
    return residual.reshape(POSES, MARKERS, 3)


def test_the_model_sigma_of_a_pose_set_estimates_the_noise():
    rng = np.random.default_rng(12)
    sigma = 0.3e-3
    labels, links = ("m1", "m2", "m3"), (1, 2, 3)             # one marker per link: no rigid pairs needed
    data = SimpleNamespace(frames=SimpleNamespace(groups=np.zeros(POSES, dtype=int), n_frames=POSES,
                                                  observations=np.zeros((POSES, MARKERS, 3))),
                           labels=labels, names=("poses 1 (poses.csv)",), files=("poses.csv",))
    used = np.ones((POSES, MARKERS), dtype=bool)
    ratios = []
    for _ in range(300):
        residual = _fitted_residual(rng, sigma, 6 + FREE + 3 * MARKERS)
        refinement = SimpleNamespace(residual=residual, used=used, rejected=~used, free=[None] * FREE)
        (figures,), flagged, rigid = pose_residuals(refinement, data, labels, links, 0)
        assert figures.samples == POSES * MARKERS and not flagged and not rigid
        ratios.append(figures.model_sigma ** 2 / sigma ** 2)
    # the mean of 300 chi-square(147) / 147 ratios: 1 within 0.7 % (one std); the 3 S sigma gives 0.817
    assert abs(np.mean(ratios) - 1.0) < 0.025
