"""The thesis method's eq. 5.13 compares markers seen over the whole arc (issue 26, mutant r6-thesis-whole-arc).

A marker near the camera (a third of the noise) that an occlusion hides after the first tenth of the sweep fits
its short arc with the lowest mean-square residual, yet a centre from 15 deg of arc is 30-60 mm off. Only the
markers seen over (nearly) the whole arc may compete; the axis point then comes from the long arc. The paths are
built here from a known axis: its line is the truth.
"""

from __future__ import annotations

import math

import numpy as np

from calibrate.estimation.axis import fit_axis_thesis

AXIS_POINT = np.array([0.10, -0.05, 0.0])


def _sweep(rng, frames: int = 300, arc: float = math.radians(150.0)):
    theta = np.linspace(0.0, arc, frames)
    markers = [(0.25, 0.10, 0.0, 1.0e-3), (0.20, 0.30, 0.7, 0.3e-3)]     # radius, height, phase, noise (m)
    paths = np.empty((frames, len(markers), 3))
    for m, (radius, height, phase, noise) in enumerate(markers):
        paths[:, m] = AXIS_POINT + np.stack([radius * np.cos(theta + phase), radius * np.sin(theta + phase),
                                             np.full(frames, height)], axis=1)
        paths[:, m] += noise * rng.standard_normal((frames, 3))
    paths[frames // 10:, 1] = np.nan                          # the quiet marker hidden after a tenth of the sweep
    return paths, arc


def _off_axis(point, direction) -> float:
    offset = point - AXIS_POINT
    return float(np.linalg.norm(offset - (offset @ direction) * direction))


def test_a_marker_seen_over_a_tenth_of_the_arc_does_not_give_the_axis_point():
    for seed in range(5):
        paths, arc = _sweep(np.random.default_rng(seed))
        fit = fit_axis_thesis(0, "revolute", paths, ["far", "near"], 0.0, arc)
        assert fit.circles["near"].mse < fit.circles["far"].mse        # the short arc fits tightest ...
        assert abs(fit.direction @ np.array([0.0, 0.0, 1.0])) > math.cos(math.radians(0.2))
        # ... but the long arc gives the point: 0.06-0.52 mm off over these seeds, the short one's 30-60 mm
        assert _off_axis(fit.point, np.array([0.0, 0.0, 1.0])) < 2e-3
