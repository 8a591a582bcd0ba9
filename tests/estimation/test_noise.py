"""Noise of marker paths (calibrate.estimation.noise): the markers measured together give each one's own number."""

from __future__ import annotations

import numpy as np

from calibrate.estimation.noise import (
    capture_noise,
    is_moving,
    motion_spread,
    moving_markers,
    noise_level,
    noise_levels,
    robust_spread,
)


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


def test_moving_markers_equal_each_markers_is_moving():
    rng = np.random.default_rng(5)
    paths = _paths(rng, frames=3001, markers=7)         # 6 seen throughout: numpy sums their rows otherwise
    paths[:, 0] = paths[0, 0] + rng.normal(0.0, 3e-4, (3001, 3))             # still
    paths[:, 1] = paths[:, 0] + [0.0, 0.0, 1e-3] * (np.arange(3001)[:, None] > 2800)   # still but a late step
    paths[rng.random(3001) < 0.1, 2] = np.nan                                 # gaps: judged alone
    paths[rng.random(3001) < 0.05, 3] += 1.0                                  # wild samples: the robust spread is the smaller
    expected = [is_moving(paths[:, m], noise=3e-4) for m in range(7)]
    assert moving_markers(paths, np.full(7, 3e-4)).tolist() == expected
    assert expected[:3] == [False, False, True] and all(expected[3:])
    # the spreads themselves, to the last bit: limits at each marker's smaller spread, or just below it
    smaller = np.array([min(motion_spread(paths[:, m]), robust_spread(paths[:, m])) for m in range(7)])
    assert robust_spread(paths[:, 3]) < motion_spread(paths[:, 3]) and robust_spread(paths[:, 4]) > motion_spread(paths[:, 4])
    for limits in (smaller, np.nextafter(smaller, 0.0)):
        judged = [is_moving(paths[:, m], noise=limits[m], factor=1.0, floor=0.0) for m in range(7)]
        for layout in (paths, np.asfortranarray(paths)):               # the memory layout changes numpy's sums
            assert moving_markers(layout, limits, factor=1.0, floor=0.0).tolist() == judged
        order = [0, 1, 3, 4, 5, 6, 2]
        shown = moving_markers(np.ascontiguousarray(paths[:, order]), limits[order], factor=1.0, floor=0.0)
        assert shown.tolist() == [judged[m] for m in order]


def test_anti_correlated_residuals_give_a_factor_of_exactly_one():
    """Residuals that alternate in sign from frame to frame (lag-1 autocorrelation near -1) would shrink the stds
    if taken at face value ((1 + rho) / (1 - rho) < 1): the factor is at least 1, so exactly 1 here."""
    from calibrate.estimation.noise import correlation_factor

    rng = np.random.default_rng(7)
    frames, markers = 400, 3
    signs = np.where(np.arange(frames) % 2 == 0, 1.0, -1.0)[:, None, None]
    residual = signs * (1e-3 + 1e-4 * rng.standard_normal((frames, markers, 3)))
    mask = np.ones((frames, markers), dtype=bool)
    assert correlation_factor(residual, mask, [0]) == 1.0
