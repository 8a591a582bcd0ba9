"""Time alignment of two recorders: joint readings resampled at the marker frames, their latency, still windows.

Conventions, stated once: times are seconds on the recording's clock (the messages' header stamps),
readings are SI (rad, m) with time on the first axis, ``readings`` shape ``(n_samples, n_joints)``;
marker positions ``(n_frames, n_markers, 3)`` in metres, NaN where missing. The *latency* ``L`` is how
much later the markers are stamped than the joint readings of the same instant: the frame stamped
``t`` shows the robot at the readings of ``t - L`` (a motion-capture driver that stamps on receipt
makes ``L > 0``).

The latency is estimated by the consistency of the joint motion with the marker motion: while one
joint moves alone, every marker on the links it moves turns about one axis by the joint's angle (a
revolute joint) or slides along one line by its travel (prismatic), whatever the robot. Each such
marker's path is fitted once (a plane and a circle, or a line: no lag involved), which gives its angle
about the circle's centre (or its position along the line) per frame; for each candidate lag the
readings are interpolated at ``t - lag``, and the cost is the squared difference of the marker's angle
and the reading (less its mean: the two zeros differ), weighted by the radius squared (metres on the
circle). The lag of least cost is the estimate: a grid over the bracket, a finer grid about its
minimum and the parabola through the three best points. The angle's slope is fixed at one radian per
radian, so only the changes of the joint's speed inform the lag (a constant shift of the angle is the
zeros' difference); a free curve per marker (``c + a cos q + b sin q``, tried first) absorbs much of that
over a long arc (on a simulated UR5's six 170 deg sweeps, 0.5 mm noise, per sweep 0.02-1.3 ms off where
the angles are 0.0-0.9 ms off). Several recordings of one system (the sweeps of a session) are pooled:
their costs add (0.01 ms off on the same six). Nothing here knows the robot's geometry.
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
    recordings : int
        How many of the pooled recordings had a stretch to use.
    """

    latency: float
    lags: np.ndarray
    costs: np.ndarray
    frames: int
    joints: tuple[int, ...]
    at_edge: bool
    recordings: int = 1


#: a marker that moves less than this (m, the extent of its path) in a stretch is not used there; nor a circle smaller
#: than MIN_RADIUS or an arc under MIN_ARC (rad)
MIN_EXTENT, MIN_RADIUS, MIN_ARC = 0.01, 0.005, 0.17


def _circle_angle(samples: np.ndarray):
    """(angle per sample (k,), radius) of samples (k, 3) on a circle: a plane by SVD, a linear (Kasa) circle in it."""
    centred = samples - samples.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    u, v = centred @ axes[0], centred @ axes[1]
    design = np.column_stack([2 * u, 2 * v, np.ones_like(u)])
    (a, b, c), *_ = np.linalg.lstsq(design, u * u + v * v, rcond=None)
    return np.unwrap(np.arctan2(v - b, u - a)), float(np.sqrt(max(c + a * a + b * b, 0.0)))


def _marker_tracks(positions, rows, q0, revolute: bool) -> list[tuple]:
    """(frames used (indices into rows), signed angle or travel, weight) of each marker moving in a stretch."""
    tracks = []
    for m in range(positions.shape[1]):
        samples = positions[rows, m, :]
        seen = np.nonzero(np.isfinite(samples).all(axis=1))[0]
        if seen.size < MIN_FRAMES or np.ptp(samples[seen], axis=0).max() < MIN_EXTENT:
            continue
        if revolute:
            value, radius = _circle_angle(samples[seen])
            if radius < MIN_RADIUS or np.ptp(value) < MIN_ARC:
                continue
            weight = radius * radius
        else:
            centred = samples[seen] - samples[seen].mean(axis=0)
            value, weight = centred @ np.linalg.svd(centred, full_matrices=False)[2][0], 1.0
        if np.std(q0[seen]) == 0:
            continue
        sign = 1.0 if np.corrcoef(value, q0[seen])[0, 1] >= 0 else -1.0
        tracks.append((seen, sign * value, weight))
    return tracks


def _cost(lag, pieces) -> float:
    """The weighted squared difference of the markers' angles (travel) and the readings at ``lag``, m^2."""
    total = 0.0
    for frame_times, stamps, readings, joint, tracks in pieces:
        q = readings_at(frame_times - lag, stamps, readings[:, [joint]])[:, 0]
        for seen, value, weight in tracks:
            d = value - q[seen]
            total += weight * float(np.sum((d - d.mean()) ** 2))
    return total


def moving_alone(frame_times, stamps, readings, still_speed) -> np.ndarray:
    """Per marker frame, the 0-based joint moving alone then (speed at least ``still_speed``, every other joint's
    below it), -1 where none or several move; shape (n_frames,)."""
    speeds = readings_at(frame_times, stamps, joint_speeds(stamps, readings))
    moving = np.nan_to_num(speeds, nan=0.0) >= np.asarray(still_speed, float)
    out = np.where(moving.sum(axis=1) == 1, np.argmax(moving, axis=1), -1)
    return out


def estimate_latency(segments, *, bracket, still_speed, revolute) -> LatencyFit | None:
    """The latency of marker frames behind the readings (see module), or None without a stretch to use.

    Parameters
    ----------
    segments : sequence of (frame_times, positions, stamps, readings)
        Recordings of one system, pooled: marker frame stamps (n,) s; positions (n, m, 3) m, NaN where
        missing; the joint readings' stamps (k,) s and SI values (k, n_joints).
    bracket : (float, float)
        The lags searched, s.
    still_speed : float or array-like, shape (n_joints,)
        Per joint, the speed below which it counts as still (SI/s).
    revolute : sequence of bool, length n_joints
    """
    low, high = float(bracket[0]), float(bracket[1])
    pieces, joints, frames = [], set(), 0
    for frame_times, positions, stamps, readings in segments:
        frame_times, positions = np.asarray(frame_times, float), np.asarray(positions, float)
        stamps, readings = np.asarray(stamps, float), np.asarray(readings, float)
        inside = (frame_times - high >= stamps[0]) & (frame_times - low <= stamps[-1])
        alone = moving_alone(frame_times, stamps, readings, still_speed)
        for joint in np.unique(alone[alone >= 0]):
            rows = np.nonzero(inside & (alone == joint))[0]
            if rows.size < MIN_FRAMES:
                continue
            q0 = readings_at(frame_times[rows], stamps, readings[:, [joint]])[:, 0]
            tracks = _marker_tracks(positions, rows, q0, revolute[joint])
            if tracks:
                pieces.append((frame_times[rows], stamps, readings, int(joint), tracks))
                joints.add(int(joint))
                frames += rows.size
    if not pieces:
        return None
    lags = np.arange(low, high + COARSE_STEP / 2, COARSE_STEP)
    costs = np.array([_cost(lag, pieces) for lag in lags])
    best = int(np.argmin(costs))
    fine = np.arange(max(low, lags[best] - COARSE_STEP), min(high, lags[best] + COARSE_STEP) + FINE_STEP / 2, FINE_STEP)
    fine_costs = np.array([_cost(lag, pieces) for lag in fine])
    k = int(np.argmin(fine_costs))
    latency = float(fine[k])
    if 0 < k < fine.size - 1:       # the parabola through the three best points
        c0, c1, c2 = fine_costs[k - 1:k + 2]
        curvature = c0 - 2 * c1 + c2
        if curvature > 0:
            latency += float(0.5 * FINE_STEP * (c0 - c2) / curvature)
    return LatencyFit(latency=latency, lags=lags, costs=costs, frames=frames, joints=tuple(sorted(joints)),
                      at_edge=best in (0, lags.size - 1), recordings=len({id(p[1]) for p in pieces}))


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
