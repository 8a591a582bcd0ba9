"""Noise of marker paths: how much a marker jitters, whether it moves, how correlated its residuals are.

Inputs are marker paths ``(n_frames, 3)`` or ``(n_frames, n_markers, 3)`` in metres, NaN where a
sample is missing. Nothing here knows about arms or hands.
"""

from __future__ import annotations

import numpy as np

from .median import median, nanmedian
from .norms import norms

#: residuals at most this large (m) are ties: quantized data (a robot's log in 0.01 mm) repeat values exactly
TIE = 1e-9
#: above this share of ties the median says nothing about the noise; the inner 90 % RMS is used instead
TIED_SHARE = 0.25
#: RMS of the inner 90 % of |N(0, 1)| samples (Gaussian consistency of the trimmed estimate)
_INNER_90_ABS = 0.78888


def noise_level(path: np.ndarray, *, max_span: int = 30) -> float:
    """Robust per-coordinate noise of one marker path (n_frames, 3), m; 0 when it cannot be told.

    Each run of three consecutive valid samples (frames i < j < k, at most ``max_span`` frames
    apart) gives the residual of the middle sample from the straight line through the outer
    two, scaled to unit variance under white noise. Adjacent frames give the classic second
    difference (standard deviation sigma * sqrt(6) before scaling). A smooth motion adds little
    and can only inflate the estimate, which errs towards calling a marker still.

    The scale is the median absolute residual, unless more than ``TIED_SHARE`` of the residuals
    are ties (quantized data: a robot's own log in steps of 0.01 mm has most second differences
    exactly zero, and the median then says 0 while the samples jitter by tens of micrometres);
    then it is the RMS of the inner 90 % of the residuals, still robust to a tenth of wild samples.
    """
    index = np.flatnonzero(np.isfinite(path).all(axis=1))
    if index.size < 12:
        return 0.0
    i, j, k = index[:-2], index[1:-1], index[2:]
    keep = (k - i) <= max_span
    i, j, k = i[keep], j[keep], k[keep]
    if i.size < 10:  # fewer than 10 runs of three samples: no estimate
        return 0.0
    a = ((k - j) / (k - i))[:, None]
    b = ((j - i) / (k - i))[:, None]
    residual = np.abs((path[j] - a * path[i] - b * path[k]) / np.sqrt(1.0 + a * a + b * b)).ravel()
    if np.mean(residual <= TIE) > TIED_SHARE:
        inner = residual[residual <= np.quantile(residual, 0.9)]
        return float(np.sqrt(np.mean(inner ** 2)) / _INNER_90_ABS)
    return float(median(residual) / 0.6745)


def motion_spread(path: np.ndarray) -> float:
    """RMS distance of a marker's samples from their mean, m (0 for fewer than 2 samples)."""
    valid = path[np.isfinite(path).all(axis=1)]
    if len(valid) < 2:
        return 0.0
    return float(np.sqrt(((valid - valid.mean(axis=0)) ** 2).sum(axis=1).mean()))


#: the RMS of a chi(3) variable over the RMS of its inner 90 % (Gaussian consistency of robust_spread)
_INNER_90 = 1.1200


def robust_spread(path: np.ndarray) -> float:
    """Spread of a marker's samples robust to a few wild ones, m (RMS-equivalent for Gaussian noise).

    The RMS distance from the samples' coordinate-wise median over the 90 % of samples nearest to
    it, scaled so that a still marker's value matches :func:`motion_spread`. A tenth of the
    samples elsewhere (an exchanged label, reflections) barely moves it; a marker that moves in
    a fifth of the frames still spreads.
    """
    valid = path[np.isfinite(path).all(axis=1)]
    if len(valid) < 2:
        return 0.0
    distance = np.sort(np.linalg.norm(valid - median(valid, axis=0), axis=1))
    inner = distance[:max(1, int(0.9 * len(distance)))]
    return float(np.sqrt(np.mean(inner ** 2)) * _INNER_90)


def is_moving(path: np.ndarray, *, factor: float = 6.0, floor: float = 1e-6, noise: float | None = None) -> bool:
    """Whether a marker moves in a sweep: its spread exceeds ``factor`` times its noise (and a floor).

    A still marker spreads about sqrt(3) = 1.7 times its per-coordinate noise. ``noise``
    replaces the marker's own estimate when given (e.g. the capture's, for sparse paths). The
    spread is the robust one (:func:`robust_spread`) bounded by the RMS one, so neither spikes nor a
    stretch of exchanged labels make a still marker move.
    """
    limit = max(factor * (noise_level(path) if noise is None else noise), floor)
    return motion_spread(path) > limit and robust_spread(path) > limit    # the robust one only when it can decide


def noise_levels(paths: np.ndarray, *, max_span: int = 30) -> np.ndarray:
    """:func:`noise_level` of every marker of ``paths`` (n_frames, n_markers, 3), m: the same numbers, found together.

    Each valid sample with a valid one before and after it (its last and next valid samples, at
    most ``max_span`` frames apart) is the middle of one of the marker's runs of three; their
    residuals are computed for all markers at once, with the same operations, and one median per
    marker taken. A marker whose residuals are mostly ties is measured on its own.
    """
    paths = np.asarray(paths, dtype=float)
    T, M = paths.shape[:2]
    levels = np.zeros(M)
    if T < 12 or M == 0:
        return levels
    valid = np.isfinite(paths).all(axis=2)
    whole = valid.all(axis=0)
    if whole.any() and max_span >= 2:
        # seen in every frame (the common case): the runs of three are adjacent frames (a = b = 1/2), by slices
        seen = paths[:, whole]
        residual = np.abs((seen[1:-1] - 0.5 * seen[:-2] - 0.5 * seen[2:]) / np.sqrt(1.0 + 0.25 + 0.25))
        residual = np.moveaxis(residual, 1, 0).reshape(len(residual[0]), -1)            # (markers, 3 (T - 2))
        tied = np.count_nonzero(residual <= TIE, axis=1) / residual.shape[1] > TIED_SHARE
        levels[whole] = nanmedian(residual, axis=1) / 0.6745
        for m in np.flatnonzero(whole)[tied]:
            levels[m] = noise_level(paths[:, m], max_span=max_span)
        if whole.all():
            return levels
        rest = np.flatnonzero(~whole)
        levels[rest] = noise_levels(paths[:, rest], max_span=max_span)
        return levels
    frames = np.arange(T)[:, None]
    latest = np.maximum.accumulate(np.where(valid, frames, -1), axis=0)               # last valid at or before t
    soonest = np.minimum.accumulate(np.where(valid, frames, T)[::-1], axis=0)[::-1]    # first valid at or after t
    i = np.vstack([np.full((1, M), -1), latest[:-1]])                                  # last valid before t
    k = np.vstack([soonest[1:], np.full((1, M), T)])                                   # first valid after t
    middle = valid & (i >= 0) & (k < T) & ((k - i) <= max_span)
    counted = (valid.sum(axis=0) >= 12) & (middle.sum(axis=0) >= 10)
    if not counted.any():
        return levels
    j = np.broadcast_to(frames, (T, M))
    i, j, k = i[middle], j[middle], k[middle]
    marker = np.nonzero(middle)[1]
    # noise_level's residual of every run of three, with its very operations
    a = ((k - j) / (k - i))[:, None]
    b = ((j - i) / (k - i))[:, None]
    residual = np.abs((paths[j, marker] - a * paths[i, marker] - b * paths[k, marker]) / np.sqrt(1.0 + a * a + b * b))
    table = np.full((T, M, 3), np.nan)
    table[middle] = residual
    table = np.moveaxis(table, 1, 0).reshape(M, -1)                                    # (markers, 3 T), NaN: no run
    runs = 3 * middle.sum(axis=0)
    tied = np.count_nonzero(table <= TIE, axis=1) / np.maximum(runs, 1) > TIED_SHARE
    levels[counted] = nanmedian(table[counted], axis=1) / 0.6745
    for m in np.flatnonzero(counted & tied):
        levels[m] = noise_level(paths[:, m], max_span=max_span)
    return levels


def remeasured(levels: np.ndarray, paths: np.ndarray, markers) -> np.ndarray:
    """``levels`` (a copy) with the :func:`noise_levels` of ``markers`` measured again on ``paths`` (their paths
    changed: a label exchange repaired, spikes set missing)."""
    out = np.array(levels, dtype=float)
    out[markers] = noise_levels(paths[:, markers])
    return out


def moving_markers(paths: np.ndarray, noise: np.ndarray, *, factor: float = 6.0, floor: float = 1e-6) -> np.ndarray:
    """:func:`is_moving` of every marker of ``paths`` (n_frames, n_markers, 3) with its ``noise`` (n_markers,), m.

    The markers seen in every frame share one pass (the same operations as :func:`motion_spread`
    and :func:`robust_spread`, over the markers at once); the others are judged one by one.
    """
    paths = np.asarray(paths, dtype=float)
    T, M = paths.shape[:2]
    limit = np.maximum(factor * np.broadcast_to(np.asarray(noise, dtype=float), (M,)), floor)
    moving = np.zeros(M, dtype=bool)
    whole = np.isfinite(paths).all(axis=2).all(axis=0) if T >= 2 else np.zeros(M, dtype=bool)
    columns = np.flatnonzero(whole)
    if columns.size:
        # in C order, and each marker's samples then in a contiguous row, numpy's sums are the same as on one
        # marker's samples (a C copy, as motion_spread and robust_spread take them)
        seen = np.ascontiguousarray(paths[:, columns])
        squared = np.ascontiguousarray(((seen - seen.mean(axis=0)) ** 2).sum(axis=2).T)         # (markers, T)
        spread = np.sqrt(squared.mean(axis=1)) > limit[columns]
        seen, columns = np.ascontiguousarray(seen[:, spread]), columns[spread]   # the robust spread decides these
        distance = np.sort(np.ascontiguousarray(norms(seen - nanmedian(seen, axis=0)).T), axis=1)
        inner = np.ascontiguousarray(distance[:, :max(1, int(0.9 * T))])
        moving[columns] = np.sqrt(np.mean(inner ** 2, axis=1)) * _INNER_90 > limit[columns]
    for m in np.flatnonzero(~whole):
        moving[m] = is_moving(paths[:, m], factor=factor, floor=floor, noise=float(noise[m]) if np.ndim(noise) else noise)
    return moving


def capture_noise(paths: np.ndarray, levels: np.ndarray | None = None) -> float:
    """Median of the markers' noise levels (n_frames, n_markers, 3), over the markers that allow one.

    ``levels``: the markers' :func:`noise_levels` when the caller has them for these very paths.
    """
    levels = noise_levels(paths) if levels is None else np.asarray(levels)
    levels = levels[levels > 0]
    return median(levels) if levels.size else 0.0


def correlation_factor(residual: np.ndarray, mask: np.ndarray, starts, block_frames: int = 4096) -> float:
    """Variance inflation for serially correlated samples: (1 + rho) / (1 - rho), at least 1.

    ``rho`` is the lag-1 autocorrelation of the residuals of consecutive frames of one marker
    within one sweep, pooled over markers, sweeps and coordinates (the AR(1) effective sample
    count: n_eff = n (1 - rho) / (1 + rho)). Motion-capture noise is often smoothed by the
    capture software's filters; white noise gives a factor of about 1.
    """
    boundaries = np.zeros(len(residual), dtype=bool)
    boundaries[np.asarray(starts)] = True
    pair = mask[1:] & mask[:-1] & ~boundaries[1:, None]          # (F-1, M): consecutive, same sweep
    if pair.sum() < 10:
        return 1.0
    ab = aa = bb = 0.0
    for first in range(0, len(pair), block_frames):              # by blocks of frames: no full-size copies
        inside = pair[first:first + block_frames]
        a = residual[first + 1:first + 1 + len(inside)][inside]   # (P, 3)
        b = residual[first:first + len(inside)][inside]
        ab, aa, bb = ab + float((a * b).sum()), aa + float((a * a).sum()), bb + float((b * b).sum())
    rho = ab / np.sqrt(aa * bb)
    rho = min(max(rho, 0.0), 0.95)
    return (1.0 + rho) / (1.0 - rho)
