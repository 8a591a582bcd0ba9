"""Time alignment of two recorders: joint readings resampled at the marker frames, their latency, still windows.

Conventions, stated once: times are seconds on the recording's clock (the messages' header stamps),
readings are SI (rad, m) with time on the first axis, ``readings`` shape ``(n_samples, n_joints)``;
marker positions ``(n_frames, n_markers, 3)`` in metres, NaN where missing. The *latency* ``L`` is how
much later the markers are stamped than the joint readings of the same instant: the frame stamped
``t`` shows the robot at the readings of ``t - L`` (a motion-capture driver that stamps on receipt
makes ``L > 0``).

The latency is estimated by the consistency of the joint motion with the marker motion: while one
joint moves alone, every marker on the links it moves lies on ``c + a cos q + b sin q`` (a circle,
revolute) or ``c + a q`` (a line, prismatic) of that joint's reading ``q``, whatever the robot. For
each candidate lag the readings are interpolated at ``t - lag`` and those curves are fitted by linear
least squares per marker; the lag whose fits leave the least squared residual is the estimate (a
grid over the bracket, refined on a finer grid about its minimum and by the parabola through the
three best points). Nothing here knows the robot's geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the grid steps of the latency search, s: the bracket, then the finer grid about its minimum
COARSE_STEP, FINE_STEP = 2e-3, 1e-4
#: a stretch of one joint moving alone needs at least this many marker frames to estimate the latency
MIN_FRAMES = 30


def readings_at(times, stamps, readings) -> np.ndarray:
    """Readings linearly interpolated at ``times``; NaN outside the span of ``stamps``.

    Parameters
    ----------
    times : array-like, shape (m,)
        Where the readings are wanted, s.
    stamps : array-like, shape (k,)
        Increasing stamps of the readings, s.
    readings : array-like, shape (k, n)
        SI readings per stamp.

    Returns
    -------
    ndarray, shape (m, n)
    """
    times, stamps, readings = np.asarray(times, float), np.asarray(stamps, float), np.asarray(readings, float)
    out = np.column_stack([np.interp(times, stamps, readings[:, j]) for j in range(readings.shape[1])])
    out[(times < stamps[0]) | (times > stamps[-1])] = np.nan
    return out


def joint_speeds(stamps, readings) -> np.ndarray:
    """Absolute speed of every joint per sample (central differences, one-sided at the ends), shape (k, n), SI/s."""
    stamps, readings = np.asarray(stamps, float), np.asarray(readings, float)
    if len(stamps) < 2:
        return np.zeros_like(readings)
    return np.abs(np.gradient(readings, stamps, axis=0))


@dataclass(frozen=True, eq=False)
class LatencyFit:
    """A latency estimated from the consistency of joint and marker motion.

    Attributes
    ----------
    latency : float
        s, the lag that leaves the least residual (markers stamped this much later than the readings).
    lags, costs : ndarray, shape (k,)
        The coarse grid over the bracket (s) and the residual sum of squares at each (m^2).
    frames : int
        Marker frames used (one joint moving alone, readings defined at every lag of the bracket).
    joints : tuple of int
        The 0-based joints whose motion was used.
    at_edge : bool
        The minimum lies at an end of the bracket (the true latency may lie beyond it).
    """

    latency: float
    lags: np.ndarray
    costs: np.ndarray
    frames: int
    joints: tuple[int, ...]
    at_edge: bool


def _features(q: np.ndarray, revolute: bool) -> np.ndarray:
    return np.column_stack([np.ones_like(q), np.cos(q), np.sin(q)] if revolute else [np.ones_like(q), q])


def _cost(lag, frame_times, positions, stamps, readings, groups, revolute) -> float:
    """The residual sum of squares of every marker's curve fit at ``lag`` (m^2): the markers seen in every frame of
    a group in one least-squares solve, the others one by one over the frames that show them."""
    total = 0.0
    for joint, (rows, whole, partial) in groups.items():
        q = readings_at(frame_times[rows] - lag, stamps, readings[:, [joint]])[:, 0]
        design = _features(q, revolute[joint])
        if whole.size:
            y = positions[rows][:, whole, :].reshape(rows.size, -1)
            y = y - y.mean(axis=0)              # the constant term takes the mean: smaller sums, the same residual
            basis, _ = np.linalg.qr(design)
            total += float(np.sum(y * y) - np.sum((basis.T @ y) ** 2))
        for m in partial:
            y = positions[rows, m, :]
            seen = np.isfinite(y).all(axis=1)
            if seen.sum() <= design.shape[1]:
                continue
            coef, *_ = np.linalg.lstsq(design[seen], y[seen], rcond=None)
            total += float(np.sum((y[seen] - design[seen] @ coef) ** 2))
    return total


def moving_alone(frame_times, stamps, readings, still_speed) -> np.ndarray:
    """Per marker frame, the 0-based joint moving alone then (speed at least ``still_speed``, every other joint's
    below it), -1 where none or several move; shape (n_frames,)."""
    speeds = readings_at(frame_times, stamps, joint_speeds(stamps, readings))
    moving = np.nan_to_num(speeds, nan=0.0) >= np.asarray(still_speed, float)
    out = np.where(moving.sum(axis=1) == 1, np.argmax(moving, axis=1), -1)
    return out


def estimate_latency(frame_times, positions, stamps, readings, *, bracket, still_speed, revolute) -> LatencyFit | None:
    """The latency of marker frames behind the readings (see module), or None without a stretch to use.

    Parameters
    ----------
    frame_times : array-like, shape (n_frames,)
        Marker frame stamps, s.
    positions : array-like, shape (n_frames, n_markers, 3)
        Marker positions, m, NaN where missing.
    stamps, readings : array-like, shapes (k,), (k, n)
        The joint readings' stamps (s) and SI values.
    bracket : (float, float)
        The lags searched, s.
    still_speed : float or array-like, shape (n,)
        Per joint, the speed below which it counts as still (SI/s).
    revolute : sequence of bool, length n
    """
    frame_times, positions = np.asarray(frame_times, float), np.asarray(positions, float)
    stamps, readings = np.asarray(stamps, float), np.asarray(readings, float)
    low, high = float(bracket[0]), float(bracket[1])
    inside = (frame_times - high >= stamps[0]) & (frame_times - low <= stamps[-1])
    alone = moving_alone(frame_times, stamps, readings, still_speed)
    groups = {int(j): np.nonzero(inside & (alone == j))[0] for j in np.unique(alone[alone >= 0])}
    groups = {j: rows for j, rows in groups.items() if rows.size >= MIN_FRAMES}
    if not groups:
        return None
    for joint, rows in groups.items():         # markers seen in every frame of the group, and the others
        seen = np.isfinite(positions[rows]).all(axis=(0, 2))
        groups[joint] = (rows, np.nonzero(seen)[0], np.nonzero(~seen)[0])
    args = (frame_times, positions, stamps, readings, groups, revolute)
    lags = np.arange(low, high + COARSE_STEP / 2, COARSE_STEP)
    costs = np.array([_cost(lag, *args) for lag in lags])
    best = int(np.argmin(costs))
    fine = np.arange(max(low, lags[best] - COARSE_STEP), min(high, lags[best] + COARSE_STEP) + FINE_STEP / 2, FINE_STEP)
    fine_costs = np.array([_cost(lag, *args) for lag in fine])
    k = int(np.argmin(fine_costs))
    latency = float(fine[k])
    if 0 < k < fine.size - 1:       # the parabola through the three best points
        c0, c1, c2 = fine_costs[k - 1:k + 2]
        curvature = c0 - 2 * c1 + c2
        if curvature > 0:
            latency += float(0.5 * FINE_STEP * (c0 - c2) / curvature)
    return LatencyFit(latency=latency, lags=lags, costs=costs, frames=int(sum(g[0].size for g in groups.values())),
                      joints=tuple(sorted(groups)), at_edge=best in (0, lags.size - 1))


def still_windows(stamps, readings, *, still_speed, duration) -> list[tuple[int, int]]:
    """The stretches where every joint's speed stays below ``still_speed`` for at least ``duration`` s.

    Returns
    -------
    list of (first, last)
        Indices of the first and last reading sample of each window, in time order.
    """
    stamps = np.asarray(stamps, float)
    still = (joint_speeds(stamps, readings) < np.asarray(still_speed, float)).all(axis=1)
    windows, k = [], 0
    while k < still.size:
        if not still[k]:
            k += 1
            continue
        first = k
        while k + 1 < still.size and still[k + 1]:
            k += 1
        if stamps[k] - stamps[first] >= duration:
            windows.append((first, k))
        k += 1
    return windows


def robust_spread(samples: np.ndarray) -> np.ndarray:
    """Per column, 1.4826 times the median absolute deviation from the median (a standard deviation robust to
    a stray sample), ignoring NaN; samples shape (k, ...)."""
    with np.errstate(all="ignore"):
        median = np.nanmedian(samples, axis=0)
        return 1.4826 * np.nanmedian(np.abs(samples - median), axis=0)
