"""The joint maximum-likelihood fit of a whole hand in the capture frame (the default).

The dorsum frame w of each capture frame is known only through three noisy markers: its
rotation error (about 0.4 deg at 0.3 mm marker noise, for markers 60 mm apart) moves the finger
markers, 50-120 mm away, by more than their own noise, the same way for every marker of the
frame. Fitting the fingers to marker paths expressed in a noisy w treats that error as if it
were independent marker noise, and it biases a4 by millimetres (measured in ``bench/hand.py``).

So the default fits everything at once, in the capture frame, over every sample:

- per frame: the dorsum pose (6) and the four angles of every finger (theta1..theta4),
- per finger: the base pose in w (6), a2-a4, the marker coordinates (6),

with the dorsum markers at their fixed shape in w (their mean positions, eq. 3.1's frame). The
finger markers thus help to place the dorsum in each frame. The per-frame parameters are
eliminated by a Schur complement (blocks of 6 + 4 x fingers), and every derivative is analytic.
Gauge, as per finger: theta1 = theta2 = 0 in each finger's first frame (the extended pose).

Glove sensors (:class:`SensorRows`) can join the fit. With one marker per phalanx, the marker
data alone leave theta3 and theta4 of a frame uncertain by several degrees; a sensor pins its
joint's angle in every frame. Its noise is in its voltage, so its row is the voltage's residual,
``weight * (x - Q(theta))``, with ``Q`` a polynomial of the angle (coefficients fitted too): the
angles are seen through both the markers and the glove (errors in both), and the fit is the
maximum likelihood of that errors-in-variables model when ``weight`` is the ratio of the noises.
The former row ``weight * (P(x) - theta)``, the angle as a polynomial of the noisy voltage, made
``P`` the regression of the angle on the voltage: flattened where the motion dwells at the ends
of its range (an extended finger reads an angle above 0), so the angles came out compressed and
a3 short, a4 long, by 0.05-0.12 mm at 0.3 mm of marker noise and 0.3 mm with three times the
glove's noise (issue 28, ``bench/glove_sessions.py``). After the fit, with ``debias``, the
second-order bias of the per-frame unknowns is removed (:mod:`calibrate.hand.curvature`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..estimation.noise import correlation_factor
from ..estimation.schur import ArrowBlocks, covariance_blocks, free_local_count, levenberg_marquardt
from .curvature import debiased, finger_curvature, pose_curvature
from .finger import FINGER_PARAMETERS, finger_step, marker_model, parameter_std, rotation_jacobian, usable_frames
from .model import Finger

#: the longest multiple of a Gauss-Newton step the fit's line search tries (doubling from 1)
LONGEST = 64.0
#: iterations of the joint fit at most: on the ``cycles`` motion one session's little finger took
#: 102 without the line search, 51 with it (issue 28); 50 stopped it 3 standard deviations up its ridge
MAX_ITERATIONS = 200
#: without glove sensors the fit stops here and takes plain Levenberg-Marquardt steps, as before issue 28's
#: fix: run to convergence, the markers-only maximum likelihood drifts further along the a3/a4 ridge
#: (``bench/hand.py`` base scenario: 2.31 mm RMS on a2-a4 against 0.89 mm stopped at 50). Its drift is
#: the incidental-parameter bias of the markers alone, not fixed here; the pipeline says the fit stopped
MARKERS_ONLY_ITERATIONS = 50


@dataclass(frozen=True, eq=False)
class SensorRows:
    """One glove sensor in the joint fit: finger ``finger`` (index), angle ``joint`` (1..3 for
    theta2..theta4), scaled voltage ``x`` per frame (NaN missing), the ``weight`` sigma_marker /
    sigma_x (m per scaled volt) of its rows, and its curve: the scaled voltage as a polynomial
    ``Q`` of the scaled angle ``u = (theta - angle_centre) / angle_half``, initial ``coefficients``
    ascending. The row of a frame is ``weight * (x - Q(u))``: the sensor's noise is in its voltage,
    so the voltage is what the curve predicts (see the module docstring).

    With ``direction`` (per frame +1 flexing, -1 extending, 0 still) the sensor has hysteresis:
    it reads the angle ``theta - c * direction``, its model is ``Q(u(theta - c * direction))``,
    and ``c`` (half the band's width, rad) is the last of ``coefficients``."""

    finger: int
    joint: int
    x: np.ndarray
    coefficients: np.ndarray
    weight: float | np.ndarray
    angle_centre: float = 0.0
    angle_half: float = 1.0
    direction: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class HandFit:
    """The joint fit.

    Attributes
    ----------
    fingers : tuple of Finger
    angles : tuple of ndarray, shape (F, 4)
        Per finger, NaN where the finger is not seen well enough (see :func:`calibrate.finger.usable_frames`).
    angle_std : tuple of ndarray, shape (F, 4)
    dorsum_poses : ndarray, shape (F, 4, 4)
        T^b_w per frame (NaN where the dorsum was not seen).
    std : tuple of dict
        Per finger: ``rotation``, ``position``, ``lengths``, ``markers`` (as FingerFit.std).
    covariance : ndarray
        Of all global parameters: each finger's 15, then each sensor's coefficients.
    rms : float
        RMS of the 3D residuals of all markers, m.
    residuals : ndarray, shape (F, 3 + 3 n, 3)
    coefficients : tuple of ndarray
        Per sensor row set, the fitted coefficients (same order as the ``sensors`` argument).
    coefficient_std : tuple of ndarray or None
    iterations, converged, correlation_factor
    variance : float
        Marker noise variance per coordinate (residual based), m^2.
    """

    fingers: tuple
    angles: tuple
    angle_std: tuple
    dorsum_poses: np.ndarray
    std: tuple
    covariance: np.ndarray | None
    rms: float
    residuals: np.ndarray
    iterations: int
    converged: bool
    correlation_factor: float
    variance: float = float("nan")
    coefficients: tuple = ()
    coefficient_std: tuple = ()


class LineSearch:
    """A fit's ``evaluate`` and ``apply`` for :func:`calibrate.estimation.schur.minimise`, its step
    doubled while that lowers the cost (at most :data:`LONGEST` times its length).

    Along a ridge (a3 against a4 when a finger's joints flex in step, with m2's place on its phalanx
    and the finger's glove curves) the full Gauss-Newton step overshoots the curved valley and is
    refused, and the step damped tenfold goes the right way but a small share of it: the
    iterations ran out 3 standard deviations up the ridge (issue 28). Where the step is right, the
    doubled one costs more and is not taken (one evaluation more per iteration). ``evaluate``
    answers the state the search last evaluated without evaluating it again."""

    def __init__(self, evaluate, apply):
        self._evaluate, self._apply = evaluate, apply
        self._last, self._value = None, None

    def evaluate(self, state):
        return self._value if state is self._last else self._evaluate(state)

    def apply(self, state, dg, dl):
        trial = self._apply(state, dg, dl)
        value, scale = self._evaluate(trial), 1.0
        while scale < LONGEST:
            scale *= 2.0
            longer = self._apply(state, scale * dg, scale * dl)
            longer_value = self._evaluate(longer)
            if not longer_value[0] < value[0]:
                break
            trial, value = longer, longer_value
        self._last, self._value = trial, value
        return trial


def _rotations(vectors: np.ndarray) -> np.ndarray:
    """Rotations exp([v]x) of rotation vectors (F, 3), shape (F, 3, 3) (Rodrigues, batched)."""
    angle = np.linalg.norm(vectors, axis=1)
    safe = np.where(angle > 0, angle, 1.0)
    k = vectors / safe[:, None]
    skew = np.zeros((len(vectors), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    skew -= skew.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * skew + (1.0 - c) * (skew @ skew)


def _pose_update(poses: np.ndarray, delta: np.ndarray) -> np.ndarray:
    out = poses.copy()
    out[:, :3, :3] = _rotations(delta[:, :3]) @ poses[:, :3, :3]
    out[:, :3, 3] = poses[:, :3, 3] + delta[:, 3:6]
    return out


def fit_hand(dorsum_samples, finger_paths, shape, poses, starts, start_angles, *, sensors=(),
             max_iterations: int | None = None, debias: bool = True) -> HandFit:
    """Refine fingers, angles and dorsum poses (and sensor curves) over every sample.

    Parameters
    ----------
    dorsum_samples : ndarray, shape (F, 3, 3)
        l, r, u in the capture frame (frames with a missing one are not used).
    finger_paths : sequence of ndarray, shape (F, 3, 3)
        m1, m2, m3 of each finger in the capture frame, NaN missing.
    shape : ndarray, shape (3, 3)
        The dorsum markers in w.
    poses : ndarray, shape (F, 4, 4)
        Initial T^b_w.
    starts : sequence of Finger
        Initial fingers (e.g. from :func:`calibrate.finger.fit_finger`).
    start_angles : sequence of ndarray, shape (F, 4)
        Initial angles; the first finite row of each is the finger's gauge frame.
    sensors : sequence of SensorRows
    max_iterations : int, optional
        At most this many iterations (default :data:`MAX_ITERATIONS` with sensors, with the line search of
        :class:`LineSearch`; :data:`MARKERS_ONLY_ITERATIONS` without); ``converged`` says whether they sufficed.
    debias : bool
        Remove the second-order bias of the per-frame unknowns (:mod:`calibrate.hand.curvature`).
    """
    n = len(starts)
    dorsum_seen = np.isfinite(dorsum_samples).all(axis=(1, 2))
    idx = np.flatnonzero(dorsum_seen)
    sizes = [len(s.coefficients) for s in sensors]
    offsets = np.cumsum([FINGER_PARAMETERS * n] + sizes)
    F, L, G, S = len(idx), 6 + 4 * n, int(offsets[-1]), len(sensors)
    M = 3 + 3 * n
    obs = [np.where(np.isfinite(dorsum_samples[idx]), dorsum_samples[idx], 0.0)]
    mask = [np.ones((F, 3))]
    angles, pinned, seen_frames = [], np.zeros((F, L), dtype=bool), []
    for f, (paths, start) in enumerate(zip(finger_paths, start_angles)):
        visible = np.isfinite(paths[idx]).all(axis=2)
        usable = usable_frames(visible)
        known = np.isfinite(start[idx]).all(axis=1) & usable
        if not known.any():
            raise ValueError("a finger without usable frames")
        frames = np.arange(F)
        filled = np.column_stack([np.interp(frames, frames[known], start[idx][known, j]) for j in range(4)])
        angles.append(filled)
        ref = int(np.flatnonzero(known)[0])
        pinned[ref, 6 + 4 * f:6 + 4 * f + 2] = True
        pinned[:ref, 6 + 4 * f:6 + 4 * f + 4] = True   # frames before the gauge frame are not used
        visible &= usable[:, None]
        visible[:ref] = False
        seen_frames.append(visible[:, 0] & visible[:, 1])
        obs.append(np.where(visible[..., None], paths[idx], 0.0))
        mask.append(visible.astype(float))
    obs = np.concatenate(obs, axis=1)                 # (F, M, 3)
    mask = np.concatenate(mask, axis=1)               # (F, M)
    xs = [np.asarray(s.x, dtype=float)[idx] for s in sensors]
    sensor_mask = np.zeros((F, S))
    for k, (sensor, x) in enumerate(zip(sensors, xs)):
        sensor_mask[:, k] = np.isfinite(x) & seen_frames[sensor.finger]
        sensor_mask[:np.flatnonzero(seen_frames[sensor.finger])[0], k] = 0.0
    xs = [np.where(np.isfinite(x), x, 0.0) for x in xs]
    directions = [None if s.direction is None else np.asarray(s.direction, dtype=float)[idx] for s in sensors]
    weights = [np.broadcast_to(np.asarray(s.weight, dtype=float), (len(dorsum_samples),))[idx] for s in sensors]
    fingers = list(starts)
    poses = poses[idx].copy()

    def predict(fingers, angles, poses):
        rotation, origin = poses[:, :3, :3], poses[:, :3, 3]
        parts = [np.matmul(shape, rotation.transpose(0, 2, 1)) + origin[:, None]]
        for f, finger in enumerate(fingers):
            points, _, _ = marker_model(finger.base, finger.lengths, finger.markers, angles[f], False)
            parts.append(np.matmul(points, rotation.transpose(0, 2, 1)) + origin[:, None])
        return np.concatenate(parts, axis=1)

    def pose_jacobian(points, origin):
        """d points (F, m, 3) / d (small rotation, translation) of the dorsum pose: (F, m, 3, 6)."""
        out = np.zeros(points.shape + (6,))
        out[..., :3] = rotation_jacobian(points - origin[:, None])
        for k in range(3):
            out[..., k, 3 + k] = 1.0
        return out

    def sensor_curve(k, theta, coefficients):
        """Sensor k's predicted scaled voltage (F,) at the angles ``theta`` (F,), its derivatives
        by the coefficients (F, n), and its first and second derivatives by the angle (F,) each.
        With a band, the sensor reads the angle theta - c * direction (c the last coefficient)."""
        sensor = sensors[k]
        banded = directions[k] is not None
        polynomial = coefficients[:-1] if banded else coefficients
        shift = coefficients[-1] * directions[k] if banded else 0.0
        half = sensor.angle_half
        u = (theta - shift - sensor.angle_centre) / half
        powers = np.vander(u, len(polynomial), increasing=True)
        order = np.arange(len(polynomial))
        first = np.zeros_like(powers)
        second = np.zeros_like(powers)
        first[:, 1:] = powers[:, :-1] * order[1:] / half
        second[:, 2:] = powers[:, :-2] * (order[2:] * order[1:-1]) / half ** 2
        slope, bend = first @ polynomial, second @ polynomial
        design = np.column_stack([powers, -directions[k] * slope]) if banded else powers
        return powers @ polynomial, design, slope, bend

    def sensor_residuals(angles, coefficients):
        out = np.zeros((F, S))
        for k, sensor in enumerate(sensors):
            value, _, _, _ = sensor_curve(k, angles[sensor.finger][:, sensor.joint], coefficients[k])
            out[:, k] = weights[k] * (xs[k] - value)
        return out * sensor_mask

    def evaluate(state):
        fingers, angles, poses, coefficients = state
        r = ((obs - predict(fingers, angles, poses)) * mask[..., None]).reshape(F, -1)
        r = np.concatenate([r, sensor_residuals(angles, coefficients)], axis=1)
        return float((r ** 2).sum()), r

    keep = (~pinned).astype(float)   # a pinned angle of a frame takes no step
    keep_pairs = keep[:, :, None] * keep[:, None, :]   # (F, L, L): once, not per linearisation
    # a finger's angles touch its parameters and its sensors' curves (at `within` of its group) only
    groups, within = [], {}
    for f in range(n):
        columns = [np.arange(FINGER_PARAMETERS * f, FINGER_PARAMETERS * (f + 1))]
        for k, sensor in enumerate(sensors):
            if sensor.finger == f:
                start = sum(len(c) for c in columns)
                within[k] = slice(start, start + sizes[k])
                columns.append(np.arange(offsets[k], offsets[k + 1]))
        groups.append((slice(6 + 4 * f, 10 + 4 * f), np.concatenate(columns)))

    def linearise(state, residual):
        """The normal-equation blocks, built finger by finger: a finger's rows touch only the dorsum
        pose, its own angles and its own parameters, a sensor's only one angle and its curve, so
        no Jacobian over all parameters is formed."""
        fingers, angles, poses, _ = state
        rotation, origin = poses[:, :3, :3], poses[:, :3, 3]
        a, gg = np.zeros((G, G)), np.zeros(G)
        d, gl = np.zeros((F, L, L)), np.zeros((F, L))
        shared_b = np.zeros((F, 6, G))                                       # B's dorsum-pose columns, transposed
        own_b = [np.zeros((F, len(columns), 4)) for _, columns in groups]    # B's columns of each finger's angles
        weight = np.repeat(mask, 3, axis=1)[..., None]                      # (F, 3M, 1)
        dorsum = pose_jacobian(np.matmul(shape, rotation.transpose(0, 2, 1)) + origin[:, None], origin)
        jp = dorsum.reshape(F, 9, 6) * weight[:, :9]
        d[:, :6, :6] += np.matmul(jp.transpose(0, 2, 1), jp)
        gl[:, :6] += np.matmul(residual[:, None, :9], jp)[:, 0]
        for f, finger in enumerate(fingers):
            points, fl, fg = marker_model(finger.base, finger.lengths, finger.markers, angles[f], True)
            rows, own, mine = slice(9 + 9 * f, 18 + 9 * f), slice(6 + 4 * f, 10 + 4 * f), slice(15 * f, 15 * f + 15)
            moved = np.matmul(points, rotation.transpose(0, 2, 1)) + origin[:, None]
            jl = np.concatenate([pose_jacobian(moved, origin), np.matmul(rotation[:, None], fl)], axis=-1)
            jl = jl.reshape(F, 9, 10) * weight[:, rows]                       # dorsum pose, own angles
            jg = np.matmul(rotation[:, None], fg).reshape(F, 9, FINGER_PARAMETERS) * weight[:, rows]
            r = residual[:, rows]
            n = np.matmul(jl.transpose(0, 2, 1), jl)
            d[:, :6, :6] += n[:, :6, :6]
            d[:, :6, own], d[:, own, :6], d[:, own, own] = n[:, :6, 6:], n[:, 6:, :6], n[:, 6:, 6:]
            g = np.matmul(r[:, None, :], jl)[:, 0]
            gl[:, :6] += g[:, :6]
            gl[:, own] = g[:, 6:]
            flat = jg.reshape(-1, FINGER_PARAMETERS)
            a[mine, mine] = flat.T @ flat
            gg[mine] = flat.T @ r.ravel()
            coupling = np.matmul(jg.transpose(0, 2, 1), jl)
            shared_b[:, :, mine], own_b[f][:, :FINGER_PARAMETERS] = coupling[..., :6].transpose(0, 2, 1), coupling[..., 6:]
        for k, sensor in enumerate(sensors):   # prediction w Q(u); observation w x
            column, curve = 6 + 4 * sensor.finger + sensor.joint, slice(offsets[k], offsets[k + 1])
            _, design, slope, _ = sensor_curve(k, angles[sensor.finger][:, sensor.joint], state[3][k])
            scale = weights[k] * sensor_mask[:, k]
            local = scale * slope
            coefficient = scale[:, None] * design
            r = residual[:, 3 * M + k]
            d[:, column, column] += local ** 2
            gl[:, column] += local * r
            a[curve, curve] += coefficient.T @ coefficient
            gg[curve] += coefficient.T @ r
            own_b[sensor.finger][:, within[k], sensor.joint] += coefficient * local[:, None]
        d *= keep_pairs
        gl *= keep
        blocks = [(own, columns, block * keep[:, None, own]) for (own, columns), block in zip(groups, own_b)]
        return ArrowBlocks(a, shared_b, blocks, d, gg, gl)

    def apply(state, dg, dl):
        fingers, angles, poses, coefficients = state
        new_fingers = []
        for f, finger in enumerate(fingers):
            base, lengths, markers = finger_step(finger.base, finger.lengths, finger.markers, dg[FINGER_PARAMETERS * f:FINGER_PARAMETERS * (f + 1)])
            new_fingers.append(Finger(name=finger.name, base=base, lengths=lengths, markers=markers, labels=finger.labels))
        new_angles = [a_ + dl[:, 6 + 4 * f:10 + 4 * f] for f, a_ in enumerate(angles)]
        new_coefficients = [c + dg[offsets[k]:offsets[k + 1]] for k, c in enumerate(coefficients)]
        return new_fingers, new_angles, _pose_update(poses, dl[:, :6]), new_coefficients

    search = LineSearch(evaluate, apply) if sensors else None
    if max_iterations is None:
        max_iterations = MAX_ITERATIONS if sensors else MARKERS_ONLY_ITERATIONS
    rough_dof = max(3 * mask.sum() + sensor_mask.sum() - G - L * F, 1.0)
    state = (fingers, angles, poses, [np.asarray(s.coefficients, dtype=float).copy() for s in sensors])
    state, cost, residual, (a, b, d), iterations, converged = levenberg_marquardt(
        state, search.evaluate if search else evaluate, linearise, search.apply if search else apply, rough_dof=rough_dof,
        max_iterations=max_iterations)
    n_samples = int(mask.sum())
    dof = max(3 * n_samples + int(sensor_mask.sum()) - G - free_local_count(d), 1)
    if debias and cost > 0:
        def displacement(state, local_covariance):
            fingers, angles, poses, _ = state
            rotation = poses[:, :3, :3]
            h = np.zeros((F, M, 3))
            h[:, :3] = pose_curvature(np.matmul(shape, rotation.transpose(0, 2, 1)), local_covariance[:, :3, :3])
            for f, finger in enumerate(fingers):
                block = np.r_[0:6, 6 + 4 * f:10 + 4 * f]
                h[:, 3 + 3 * f:6 + 3 * f] = finger_curvature(finger.base, finger.lengths, finger.markers, angles[f],
                                                             rotation, local_covariance[:, block][:, :, block])
            bent = np.zeros((F, S))   # a sensor's voltage bends in its angle: Q'' C
            for k, sensor in enumerate(sensors):
                column = 6 + 4 * sensor.finger + sensor.joint
                _, _, _, bend = sensor_curve(k, angles[sensor.finger][:, sensor.joint], state[3][k])
                bent[:, k] = weights[k] * sensor_mask[:, k] * bend * local_covariance[:, column, column]
            return np.concatenate([(h * mask[..., None]).reshape(F, -1), bent], axis=1)
        state, residual = debiased(state, d, cost / dof, displacement, linearise, apply, evaluate)
    fingers, angles, poses, coefficients = state
    marker_residual = residual[:, :3 * M].reshape(F, M, 3)
    factor = correlation_factor(marker_residual, mask > 0, [0])
    marker_cost = float((marker_residual ** 2).sum())
    variance = factor * cost / dof
    covariance, stds, angle_stds, coefficient_std = None, [], [], [None] * S
    try:
        inverse, per_frame = covariance_blocks(a, b, d)
        covariance = variance * inverse
        spread = np.sqrt(np.maximum(np.diag(covariance), 0.0))
        for f in range(n):
            stds.append(parameter_std(spread[FINGER_PARAMETERS * f:FINGER_PARAMETERS * (f + 1)]))
            local = np.full((len(dorsum_samples), 4), np.nan)
            local[idx] = np.sqrt(np.maximum(variance * per_frame[:, 6 + 4 * f:10 + 4 * f], 0.0))
            angle_stds.append(local)
        coefficient_std = [spread[offsets[k]:offsets[k + 1]] for k in range(S)]
    except np.linalg.LinAlgError:
        stds, angle_stds = [None] * n, [None] * n
    all_angles, all_residuals = [], np.full((len(dorsum_samples), M, 3), np.nan)
    all_residuals[idx] = np.where(mask[..., None] > 0, marker_residual, np.nan)
    for f in range(n):
        out = np.full((len(dorsum_samples), 4), np.nan)
        out[idx[seen_frames[f]]] = angles[f][seen_frames[f]]
        out[idx[mask[:, 5 + 3 * f] == 0], 3] = np.nan    # theta4 is reported where the fingertip marker is seen
        all_angles.append(out)
        if angle_stds[f] is not None:
            angle_stds[f][np.isnan(out)] = np.nan
    all_poses = np.full((len(dorsum_samples), 4, 4), np.nan)
    all_poses[idx] = poses
    return HandFit(fingers=tuple(fingers), angles=tuple(all_angles), angle_std=tuple(angle_stds), dorsum_poses=all_poses,
                   std=tuple(stds), covariance=covariance, rms=float(np.sqrt(marker_cost / max(n_samples, 1))),
                   residuals=all_residuals, iterations=iterations, converged=converged, correlation_factor=factor,
                   variance=variance / factor, coefficients=tuple(coefficients), coefficient_std=tuple(coefficient_std))
