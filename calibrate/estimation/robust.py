"""Outliers: samples that no Gaussian noise at the data's own level explains.

Real captures carry spikes (a reflection taken for a marker for a frame or two), short segments
where two labels are exchanged, and bumped markers. Two tools, both on marker paths
``(n_frames, 3)`` or residuals ``(..., 3)`` in metres, NaN where missing:

- :func:`spikes`, model-free: a sample far from everything its four nearest neighbours in time
  predict (a cubic through them, their midpoints, extrapolations), by many times the marker's
  own noise. Smooth motion predicts itself; a spike does not.
- :func:`outliers`, after a fit: a 3D residual beyond :data:`THRESHOLD` times the robust noise of
  the residuals (the median of the squared norms scaled by the chi-square median with three
  degrees of freedom), so a false rejection has a chance of about 1e-6 per sample under the
  Gaussian model.
"""

from __future__ import annotations

import numpy as np

from .median import median
from .norms import norms

#: median of the chi-square distribution with 3 degrees of freedom
CHI2_3_MEDIAN = 2.365973884375338
#: residual norm, in units of the per-coordinate noise, beyond which a sample is an outlier:
#: sqrt of the chi-square(3) quantile 1 - 1e-6
THRESHOLD = 5.54
#: spikes must deviate by this many noise sigmas from what the neighbours predict (the
#: prediction itself carries noise, so this is set well above THRESHOLD)
SPIKE_SIGMAS = 10.0
#: no residual below this is an outlier, whatever the noise (noise-free data stay untouched), m
FLOOR = 1e-7


def _squared_norms(residual) -> np.ndarray:
    """|r|^2 of 3D residuals (..., 3) without a full-size temporary of the squares."""
    residual = np.asarray(residual, dtype=float)
    return np.einsum("...c,...c->...", residual, residual)


def _sigma_of_squared(squared: np.ndarray, mask: np.ndarray | None) -> float:
    if mask is not None:
        squared = squared[mask]
    squared = squared[np.isfinite(squared)]
    if squared.size == 0:
        return 0.0
    return float(np.sqrt(median(squared) / CHI2_3_MEDIAN))


def robust_sigma(residual: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Per-coordinate noise from 3D residuals (..., 3), robust to a minority of outliers, m."""
    return _sigma_of_squared(_squared_norms(residual), mask)


def outliers(residual: np.ndarray, mask: np.ndarray, *, sigma: float | None = None,
             threshold: float = THRESHOLD) -> np.ndarray:
    """Samples (mask shape) whose 3D residual exceeds ``threshold`` robust sigmas.

    Parameters
    ----------
    residual : ndarray, shape (..., 3)
        Observed minus predicted, m (any value where ``mask`` is False).
    mask : ndarray of bool, shape (...)
        The samples to judge.
    sigma : float, optional
        Per-coordinate noise; default :func:`robust_sigma` of the judged residuals.
    """
    squared = _squared_norms(residual)
    sigma = _sigma_of_squared(squared, mask) if sigma is None else sigma
    return mask & (np.sqrt(squared) > max(threshold * sigma, FLOOR))


def spikes(path: np.ndarray, noise: float, *, sigmas: float = SPIKE_SIGMAS) -> np.ndarray:
    """Samples of one marker path (n_frames, 3) that no combination of its neighbours in time predicts.

    Each valid sample is predicted from the valid samples at t-2, t-1, t+1, t+2 by five stencils:
    the cubic through all four (exact for smooth motion), the midpoints of the symmetric pairs and
    the linear extrapolations of the one-sided pairs. A sample further than ``sigmas`` times
    ``noise`` (per coordinate, m) from every available prediction is a spike; a spiked neighbour
    spoils only the stencils that use it. Samples with no prediction are never flagged. Returns a
    bool mask (n_frames,).
    """
    path = np.asarray(path, dtype=float)
    if len(path) < 5 or not noise > 0:
        return np.zeros(len(path), dtype=bool)
    return marker_spikes(path[:, None], np.array([noise]), sigmas=sigmas)[:, 0]


def marker_spikes(paths: np.ndarray, noise: np.ndarray, *, sigmas: float = SPIKE_SIGMAS) -> np.ndarray:
    """:func:`spikes` of every marker of ``paths`` (n_frames, n_markers, 3), each against its own
    ``noise`` (n_markers,), m: a bool mask (n_frames, n_markers). A marker whose noise is not
    positive has none."""
    paths = np.asarray(paths, dtype=float)
    n, markers = paths.shape[:2]
    noise = np.broadcast_to(np.asarray(noise, dtype=float), (markers,))
    if n < 5:
        return np.zeros((n, markers), dtype=bool)
    judged = noise > 0
    limit = np.maximum(sigmas * np.where(judged, noise, 0.0), FLOOR)
    padded = np.full((n + 4, markers, 3), np.nan)
    padded[2:-2] = paths
    m2, m1, p1, p2 = (padded[k:k + n] for k in (0, 1, 3, 4))
    # the cubic first: a sample it predicts within the limit is no spike, whatever the other stencils say
    # (most samples); the others are judged on the rest only
    cubic = norms((-m2 + 4 * m1 + 4 * p1 - p2) / 6 - paths)                             # (n, M), NaN where unavailable
    rows, columns = np.nonzero(~(cubic <= limit) & judged)
    m2, m1, p1, p2, sample = (x[rows, columns] for x in (m2, m1, p1, p2, paths))
    predictions = np.stack([(m1 + p1) / 2, (m2 + p2) / 2, 2 * m1 - m2, 2 * p1 - p2])
    deviation = np.vstack([cubic[rows, columns][None], norms(predictions - sample)])   # (5, k)
    available = np.isfinite(deviation).any(axis=0)
    closest = np.min(np.where(np.isfinite(deviation), deviation, np.inf), axis=0)
    flagged = np.zeros((n, markers), dtype=bool)
    flagged[rows, columns] = available & (closest > limit[columns])
    return flagged


def runs(frames: np.ndarray) -> list[tuple[int, int]]:
    """Sorted frame indices as runs of consecutive frames: [(first, last), ...] (inclusive)."""
    frames = np.asarray(frames, dtype=int)
    if frames.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(frames) != 1)
    starts = np.r_[frames[0], frames[breaks + 1]]
    ends = np.r_[frames[breaks], frames[-1]]
    return list(zip(starts.tolist(), ends.tolist()))


def runs_text(frames: np.ndarray, limit: int = 4) -> str:
    """Frame numbers (1-based) as ranges for messages: '45-48, 102, ...'."""
    parts = [f"{s + 1}" if s == e else f"{s + 1}-{e + 1}" for s, e in runs(frames)]
    return ", ".join(parts[:limit]) + (", ..." if len(parts) > limit else "")
