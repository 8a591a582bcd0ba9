"""Label swaps found from rigidity (calibrate.estimation.rigid_labels): one rigid body turning, others still."""

from __future__ import annotations

import warnings

import numpy as np

from calibrate.estimation.rigid_labels import apply_swaps, rigid_swaps

NOISE = 0.3e-3


def _sweep(rng, frames=300):
    """Six markers on a body turning 150 deg about z (radii 60-200 mm, heights differ) and three standing still."""
    angle = np.linspace(0.0, np.radians(150.0), frames)
    local = np.array([[0.06, 0.0, 0.10], [0.0, 0.09, 0.20], [-0.12, 0.03, 0.05], [0.15, -0.08, 0.30],
                      [-0.05, -0.18, 0.15], [0.20, 0.05, 0.25]])
    c, s = np.cos(angle), np.sin(angle)
    turning = np.stack([local[:, 0] * c[:, None] - local[:, 1] * s[:, None],
                        local[:, 0] * s[:, None] + local[:, 1] * c[:, None],
                        np.broadcast_to(local[:, 2], (frames, 6))], axis=2)
    still = np.broadcast_to(np.array([[0.4, 0.0, 0.0], [0.4, 0.1, 0.05], [0.3, -0.2, 0.0]]), (frames, 3, 3))
    return np.concatenate([turning, still], axis=1) + rng.normal(0.0, NOISE, (frames, 9, 3))


def _exchanged(positions, a, b, frames):
    out = positions.copy()
    out[frames, a], out[frames, b] = positions[frames, b], positions[frames, a]
    return out


def test_swaps_that_begin_and_end_inside_occlusions_are_found_frame_by_frame():
    """Moving markers 1 and 4 exchanged in frames 100-159, marker 1 occluded 90-110 and marker 4 150-175 (both
    ends of the swap unseen by continuity); a moving and a still marker (2 and 7) exchanged 200-239 with 7
    occluded 195-205: each is found over exactly its frames and exchanging back restores the truth."""
    rng = np.random.default_rng(0)
    truth = _sweep(rng)
    positions = _exchanged(truth, 1, 4, np.arange(100, 160))
    positions = _exchanged(positions, 2, 7, np.arange(200, 240))
    for marker, first, stop in ((1, 90, 111), (4, 150, 176), (7, 195, 206)):
        positions[first:stop, marker] = np.nan
    swaps = rigid_swaps(positions, NOISE)
    found = {(a, b): (int(frames.min()), int(frames.max())) for a, b, frames in swaps}
    # the first and last frames a swap is seen in: where one of its markers is visible
    assert found == {(1, 4): (100, 159), (2, 7): (200, 239)}, found
    repaired = apply_swaps(positions, swaps)
    seen = np.isfinite(repaired).all(axis=2)
    assert np.allclose(repaired[seen], truth[seen])
    assert seen.sum() == np.isfinite(positions).all(axis=2).sum()      # samples moved between labels, none lost


def test_clean_paths_spikes_and_ghosts_are_no_swap():
    """No swap in clean paths, with 40 spikes of 20-80 mm, and with a marker's sample replaced by a copy of
    another's (a ghost: both labels on one marker)."""
    rng = np.random.default_rng(1)
    positions = _sweep(rng)
    assert rigid_swaps(positions, NOISE) == []
    spiked = positions.copy()
    for t, m in zip(rng.integers(0, 300, 40), rng.integers(0, 9, 40)):
        direction = rng.normal(size=3)
        spiked[t, m] += rng.uniform(0.02, 0.08) * direction / np.linalg.norm(direction)
    assert rigid_swaps(spiked, NOISE) == []
    ghost = positions.copy()
    ghost[50:60, 3] = ghost[50:60, 5]
    assert rigid_swaps(ghost, NOISE) == []


def test_median_over_says_what_the_median_says():
    """The count of errors above the limit decides most rows; rows it leaves open take the median: the same verdict
    as np.nanmedian > limit, with ties at the limit, missing values and rows with none."""
    from calibrate.estimation.rigid_labels import _median_over

    rng = np.random.default_rng(7)
    errors = rng.choice([0.5, 1.0, 1.5, 2.0, 3.0], size=(4000, 3, 10)) + rng.choice([0.0, 1e-3], size=(4000, 3, 10))
    errors[rng.random(errors.shape) < 0.2] = np.nan
    errors[:5] = np.nan
    counts = np.isfinite(errors).sum(axis=2)
    for limit in (1.0, 1.5, 1.75, 2.0005):
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            expected = np.nanmedian(errors, axis=2) > limit
        assert np.array_equal(_median_over(errors, counts, limit), expected), limit


def test_residuals_as_are_residual_as_in_bulk():
    """Many samples judged at once give _residual_as's numbers (a still label's to within its one-vector norm),
    and the same verdict against the limit, also right at it; missing markers, unknown distances, few others."""
    from calibrate.estimation.rigid_labels import _residual_as, _residuals_as

    rng = np.random.default_rng(9)
    T, M = 60, 9
    positions = rng.normal(0.0, 0.3, (T, M, 3))
    positions[rng.random((T, M)) < 0.3] = np.nan
    moving = np.arange(M) < 7
    median = np.nanmedian(positions, axis=0)
    distances = np.abs(rng.normal(0.3, 0.1, (M, M)))
    distances[1, 4] = np.nan
    frames, labels, others = rng.integers(0, T, 3000), rng.integers(0, M, 3000), rng.integers(0, M, 3000)
    samples = positions[frames, others] + rng.normal(0.0, 0.01, (3000, 3))
    expected = np.array([_residual_as(samples[k], labels[k], positions[frames[k]], moving, median, distances,
                                      (others[k], labels[k])) for k in range(3000)])
    for limit in (0.05, float(np.nanmedian(expected)), float(expected[np.flatnonzero(~moving[labels])[0]])):
        shown = _residuals_as(positions, frames, samples, labels, others, moving, median, distances, limit)
        assert np.allclose(shown, expected, rtol=1e-15, atol=0.0, equal_nan=True)
        judged = moving[labels]
        assert np.array_equal(shown[judged], expected[judged], equal_nan=True)
        assert np.array_equal(shown <= limit, expected <= limit) and np.array_equal(shown > limit, expected > limit)
    assert np.isnan(expected).any() and np.isinf(expected).any() and np.isfinite(expected).sum() > 1000
