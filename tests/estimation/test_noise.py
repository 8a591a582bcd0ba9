"""Noise of marker paths (calibrate.estimation.noise): the markers measured together give each one's own number."""

from __future__ import annotations

import numpy as np

from calibrate.estimation.noise import capture_noise, noise_level, noise_levels


def _paths(rng, frames=600, markers=6):
    angle = np.linspace(0.0, 2.0, frames)[:, None]
    radius = np.linspace(0.05, 0.3, markers)[None]
    paths = np.stack([radius * np.cos(angle), radius * np.sin(angle), 0.1 + 0 * angle * radius], axis=2)
    return paths + rng.normal(0.0, 3e-4, paths.shape)


def test_noise_levels_equal_each_markers_noise_level_bitwise():
    rng = np.random.default_rng(3)
    paths = _paths(rng)
    paths[rng.random(paths.shape[:2]) < 0.05, 1] = np.nan         # a marker with gaps
    paths[100:400, 2] = np.nan                                      # one with a long occlusion
    paths[:, 3] = np.round(paths[:, 3], 3)                          # quantized: mostly tied residuals
    paths[:, 4, :] = paths[0, 4]                                    # one standing exactly still
    paths[8:, 5] = np.nan                                           # too few samples: 0
    levels = noise_levels(paths)
    assert levels.tolist() == [noise_level(paths[:, m]) for m in range(paths.shape[1])]
    assert levels[0] > 0 and levels[1] > 0 and levels[5] == 0.0
    assert capture_noise(paths) == float(np.median([level for level in levels if level > 0]))


def test_noise_levels_of_short_paths_are_zero():
    assert noise_levels(_paths(np.random.default_rng(0), frames=11)).tolist() == [0.0] * 6
