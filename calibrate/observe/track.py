"""Tracking a calibrated glove user's finger joint angles through a trial (the seed's section 3.2).

The calibration of ``calibrate hand`` (its ``hand.json``: finger models, marker coordinates,
dorsum shape, glove sensor curves, labels) and a trial of the same person wearing the same glove
(a C3D with the same marker labels and glove channels) give, frame by frame, every finger's
joint angles theta1..theta4 with their standard deviations, fusing the markers and the glove,
through occlusions.

Two methods (the filters are in :mod:`.track_filter`, the dorsum pose in :mod:`.track_dorsum`):

- ``thesis``: the seed's switching EKF as written: the dorsum frame of each frame from its three
  markers (eqs. 3.1-3.4), per finger the state (theta, rates, l1, l2, h1, h2) of eq. 3.34 with the
  constant-velocity model 3.39-3.41 and the seed's process covariance V, markers and glove
  voltages measured with the variances of eqs. 3.47-3.48 (3 mm per coordinate, whatever the
  capture's noise), and on occlusion the seed's switching: the occluded marker is fed the
  prediction of the previous estimate, with Q x 10 and V x 0.1 (eqs. 3.50-3.51). The seed steps
  at its glove's 240 Hz; here both methods step at the frame rate with the glove channels sampled
  at the frame times, and V is scaled so that its process noise per second is the seed's.
- ``default``: the dorsum markers filtered and the dorsum pose of every frame fitted to them (a
  frame without them is predicted and flagged); per finger a Kalman filter of (theta, rates) whose
  rates relax (integrated Ornstein-Uhlenbeck, time constant ``tau``), iterated on the
  nonlinearity: every frame's markers and glove are linearised at that frame's own
  Gauss-Newton fit (vectorised over the frames), and the whole pass is repeated, linearised at its
  own filtered estimates, while the linearisation's remainder exceeds a quarter of the marker
  noise on some seen marker (both linearisation points are causal: the filter stays a filter).
  An occluded marker drops its rows; the marker noise is the calibration's, and each finger
  marker's covariance in w adds the dorsum pose's own uncertainty; the glove enters as angles
  through the calibrated curves with the calibrated voltage noise through the curve's slope,
  their hysteresis band undone (voltages outside the calibrated range by more than 5 % of it are
  not used; the thesis method uses the curves as the seed did, without a band); the process
  intensity is chosen per finger by maximum likelihood over a grid, on the first
  :data:`SELECTION_FRAMES` frames; joint limits (the anatomical ranges of ``hand.urdf``) by
  projection; ``smooth``: a Rauch-Tung-Striebel smoother after the filter (the dorsum markers are
  smoothed first).

Units: SI inside (m, rad, s), time first; a missing sample is NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SessionError
from ..estimation.threads import one_blas_thread
from ..hand.dorsum import dorsum_frames_thesis
from ..hand.sensors import motion_direction
from ..hand.urdf import HAND_LIMITS
from ..io.capture import Capture
from ..io.files import sha256_of
from ..io.reader import read_capture
from .track_dorsum import DorsumTrack, track_dorsum
from .track_filter import (
    LINEARITY,
    PASSES,
    FingerKinematics,
    fit_frames,
    information,
    iou_transition,
    joint_blocks,
    linear_filter,
    linearisation_remainder,
    linearise,
    measurement_jacobian,
    rts_smoother,
    thesis_filter,
)
from .track_model import TrackModel, read_track_model

METHODS = ("default", "thesis")
#: process intensities (rad^2/s^3) the likelihood chooses from, per finger, over the first
#: SELECTION_FRAMES frames of the trial
INTENSITY_GRID = (1.0, 4.0, 16.0, 64.0, 256.0)
SELECTION_FRAMES = 300
#: the smallest marker noise credited (in-memory noise-free data), m; and glove angle noise, rad
MARKER_FLOOR = 1e-9
SENSOR_FLOOR = 1e-4
#: a glove voltage this far outside the calibrated range (share of the range) is not used
VOLTAGE_MARGIN = 0.05
#: a trial whose dorsum markers lie further than this from the calibrated shape is refused, m
DORSUM_TOLERANCE = 5e-3
#: prior standard deviations at each finger's first usable frame: angles (rad), rates (rad/s), l and h (m)
START_STD = (0.1, 1.0, 2e-3)


@dataclass(frozen=True)
class TrackOptions:
    """Options of :func:`track_trial`.

    ``method`` "default" or "thesis"; ``smooth`` (default method only): RTS smoothing;
    ``marker_noise`` (m) replaces the calibration's; ``tau`` the rates' time constant (s);
    ``intensity`` (rad^2/s^3) fixes the process intensity instead of the likelihood's choice.
    """

    method: str = "default"
    smooth: bool = False
    marker_noise: float | None = None
    tau: float = 0.1
    intensity: float | None = None


@dataclass(frozen=True, eq=False)
class FingerTrack:
    """One finger's angles through the trial and their evidence.

    ``angles``, ``std`` and ``rates`` are (F, 4), rad and rad/s, NaN before the finger's first
    usable frame; ``occluded`` (F, 3) which markers were missing; ``sensors_used`` (F, 3) which
    glove angles entered; ``nis_markers`` / ``nis_sensors``: mean squared normalised innovation
    per measured coordinate (1 for an honest noise model) over ``dof_markers`` / ``dof_sensors``
    coordinates; ``intensity``: the process intensity used (rad^2/s^3; None for the thesis).
    """

    name: str
    labels: tuple
    angles: np.ndarray
    std: np.ndarray
    rates: np.ndarray
    occluded: np.ndarray
    sensors_used: np.ndarray
    nis_markers: float
    nis_sensors: float
    dof_markers: int
    dof_sensors: int
    start: int
    intensity: float | None = None
    limited_frames: int = 0
    voltages_out_of_range: int = 0


@dataclass(frozen=True, eq=False)
class Track:
    """A tracked trial."""

    method: str
    smooth: bool
    times: np.ndarray                #: (F,) s
    fingers: tuple
    dorsum_poses: np.ndarray         #: (F, 4, 4) T^b_w, NaN where unknown
    dorsum_std: np.ndarray           #: (F, 6) of (rotation about the w axes, rad; position, m), NaN where not given
    dorsum_seen: np.ndarray          #: (F,) dorsum markers seen per frame
    marker_noise: float              #: m
    trial: str
    trial_sha256: str
    model_source: str
    model_sha256: str
    dorsum_nis: float = float("nan")
    passes: int = 1                  #: default: filter passes (each linearised at the previous one's estimates)
    warnings: tuple = ()
    options: TrackOptions = field(default_factory=TrackOptions)
    model: TrackModel | None = None

    @property
    def dorsum_predicted(self) -> np.ndarray:
        """(F,) frames in which fewer than three dorsum markers were seen (pose partly or wholly predicted)."""
        return self.dorsum_seen < 3


# ---------------------------------------------------------------------------------------------
# checks of the trial against the model


def _check_trial(model: TrackModel, capture: Capture) -> None:
    """Refuse a trial that lacks a calibrated label or channel, naming every one missing."""
    missing, channels = [], []
    known = set(capture.labels) | set(capture.original_labels)
    for role, label in zip("lru", model.dorsum_labels):
        if label not in known:
            missing.append(f"dorsum {role} '{label}'")
    for tf in model.fingers:
        for k, label in enumerate(tf.finger.labels):
            if label not in known:
                missing.append(f"finger '{tf.finger.name}' m{k + 1} '{label}'")
        for curve in tf.sensors:
            if curve is not None:
                try:
                    capture.analog(curve.channel)
                except KeyError:
                    channels.append(f"finger '{tf.finger.name}' joint {curve.joint} '{curve.channel}'")
    source = f" (calibration {model.source})" if model.source else ""
    if missing:
        raise SessionError(f"{capture.name}: the trial lacks calibrated markers{source}: {', '.join(missing)}; "
                           f"its markers: {', '.join(capture.labels) or 'none'}. Was it recorded with the same "
                           "glove and marker layout as the calibration?")
    if channels:
        names = ", ".join(a.name for a in capture.analogs) or "none"
        raise SessionError(f"{capture.name}: the trial lacks calibrated glove channels{source}: {', '.join(channels)}; "
                           f"its channels: {names}")


def _check_dorsum(model: TrackModel, capture: Capture, samples: np.ndarray) -> None:
    """Refuse a trial whose dorsum markers do not have the calibrated shape (another person or glove)."""
    complete = np.isfinite(samples).all(axis=(1, 2))
    if not complete.any():
        raise SessionError(f"{capture.name}: no frame shows all three dorsum markers "
                           f"{', '.join(model.dorsum_labels)}; the hand pose cannot be started")
    pairs = ((0, 1), (0, 2), (1, 2))
    trial = np.array([np.median(np.linalg.norm(samples[complete, i] - samples[complete, j], axis=1)) for i, j in pairs])
    shape = np.array([np.linalg.norm(model.dorsum_shape[i] - model.dorsum_shape[j]) for i, j in pairs])
    worst = int(np.argmax(np.abs(trial - shape)))
    if abs(trial[worst] - shape[worst]) > DORSUM_TOLERANCE:
        i, j = pairs[worst]
        a, b = model.dorsum_labels[i], model.dorsum_labels[j]
        raise SessionError(f"{capture.name}: dorsum markers '{a}' and '{b}' are {trial[worst] * 1e3:.1f} mm apart in "
                           f"the trial but {shape[worst] * 1e3:.1f} mm in the calibration {model.source or ''}: "
                           "another person's (or another glove's) calibration?")


# ---------------------------------------------------------------------------------------------
# tracking


def _marker_covariance(observed_w: np.ndarray, dorsum: DorsumTrack, sigma: float) -> np.ndarray:
    """(F, N, 9, 9): marker noise plus the dorsum pose's uncertainty, for markers at ``observed_w`` (F, N, 3, 3) in w.

    Seen through a dorsum pose with errors (dphi about the w axes, do in the capture frame), a
    point p of w moves by ``-[p]x dphi + R' do``; R' is a rotation, which leaves the isotropic
    marker noise as it is.
    """
    n_frames, n_fingers = observed_w.shape[:2]
    p = np.nan_to_num(observed_w)
    lever = np.zeros((n_frames, n_fingers, 3, 3, 6))
    lever[..., 0, 1], lever[..., 0, 2], lever[..., 1, 2] = p[..., 2], -p[..., 1], p[..., 0]
    lever[..., 1, 0], lever[..., 2, 0], lever[..., 2, 1] = -p[..., 2], p[..., 1], -p[..., 0]
    lever[..., 3:] = np.nan_to_num(dorsum.poses[:, :3, :3]).transpose(0, 2, 1)[:, None, None]
    a = lever.reshape(n_frames, n_fingers, 9, 6)
    return a @ np.nan_to_num(dorsum.covariance)[:, None] @ a.transpose(0, 1, 3, 2) + sigma ** 2 * np.eye(9)


def _in_frame0(fingers, points_w: np.ndarray, cov_w: np.ndarray | None):
    """Markers (F, N, 3, 3) and their covariances (F, N, 9, 9) from w into each finger's DH frame 0."""
    rot = np.stack([f.base[:3, :3] for f in fingers])                      # (N, 3, 3)
    origin = np.stack([f.base[:3, 3] for f in fingers])
    points = (points_w - origin[None, :, None]) @ rot[None]
    if cov_w is None:
        return points, None
    block = np.zeros((len(fingers), 9, 9))
    for m in range(3):
        block[:, 3 * m:3 * m + 3, 3 * m:3 * m + 3] = rot
    return points, block.transpose(0, 2, 1)[None] @ cov_w @ block[None]


def _to_w(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (F, ..., 3) of the capture frame in w for poses (F, 4, 4) (NaN where either is)."""
    r, o = poses[:, :3, :3], poses[:, :3, 3]
    shape = points.shape
    flat = points.reshape(shape[0], -1, 3)
    return ((flat - o[:, None]) @ r).reshape(shape)


def _glove(model: TrackModel, capture: Capture, *, hysteresis: bool = True):
    """Per finger and joint 2-4: voltages, calibrated angles and slopes (F, N, 3), voltage noise (N, 3);
    and the count of samples outside the calibrated range (N,).

    With ``hysteresis``, a curve's band is undone: angle = curve + width/2 while the joint flexes,
    - width/2 while it extends, 0 while it barely moves, the direction as the calibration defines it
    (:func:`~calibrate.hand.sensors.motion_direction`: a centred 9-frame average of the voltage's rate,
    so it looks 4 frames ahead).
    """
    n = capture.n_frames
    n_fingers = len(model.fingers)
    volts = np.full((n, n_fingers, 3), np.nan)
    angle, slope = np.full_like(volts, np.nan), np.full_like(volts, np.nan)
    noise = np.zeros((n_fingers, 3))
    outside = np.zeros(n_fingers, dtype=int)
    for f, tf in enumerate(model.fingers):
        for j, curve in enumerate(tf.sensors):
            if curve is None:
                continue
            v = capture.analog_at_frames(curve.channel)
            lo, hi = curve.voltage_range
            margin = VOLTAGE_MARGIN * (hi - lo)
            inside = np.isfinite(v) & (v >= lo - margin) & (v <= hi + margin)
            outside[f] += int((np.isfinite(v) & ~inside).sum())
            volts[:, f, j] = np.where(inside, v, np.nan)
            band = 0.5 * curve.hysteresis * motion_direction(curve, v) if hysteresis and curve.hysteresis else 0.0
            angle[:, f, j] = np.where(inside, curve.angle(np.where(inside, v, curve.centre)) + band, np.nan)
            slope[:, f, j] = np.where(inside, curve.slope(np.where(inside, v, curve.centre)), np.nan)
            noise[f, j] = curve.voltage_noise
    return volts, angle, slope, noise, outside


def _starts(observed_0: np.ndarray, glove: np.ndarray, lengths, markers) -> tuple[np.ndarray, np.ndarray]:
    """Each finger's first frame with m1 and m2 seen or a glove reading for each of theta2..4
    (-1: none), and its angles there: a damped Gauss-Newton fit of the markers (frame 0,
    (F, N, 3, 3)) from the glove's theta2..4 (or the extended pose where a joint has no sensor)
    and theta1 = 0; where the markers do not show m1 and m2 (a trial that begins inside an
    occlusion), the glove's angles and theta1 = 0, the filter's prior spreading them."""
    seen = np.isfinite(observed_0).all(axis=3)                               # (F, N, 3)
    usable = seen[:, :, 0] & seen[:, :, 1]
    ready = usable | np.isfinite(glove).all(axis=2)
    starts = np.where(ready.any(axis=0), ready.argmax(axis=0), -1)
    pick = np.maximum(starts, 0)
    columns = np.arange(len(starts))
    fitted = usable[pick, columns]
    y = observed_0[pick, columns].reshape(len(starts), 9)
    rows = np.isfinite(y)
    y = np.where(rows, y, 0.0)
    theta = np.zeros((len(starts), 4))
    theta[:, 1:] = np.nan_to_num(glove[pick, columns])
    kinematics = FingerKinematics(lengths, markers)
    points, jac, _ = kinematics(theta)
    cost = (np.where(rows, y - points, 0.0) ** 2).sum(axis=1)
    damping = np.full(len(starts), 1e-3)
    for _ in range(40):
        residual = np.where(rows, y - points, 0.0)
        j = jac * rows[..., None]
        normal = j.transpose(0, 2, 1) @ j
        scale = np.trace(normal, axis1=1, axis2=2)[:, None, None] / 4 + 1e-30
        step = np.linalg.solve(normal + damping[:, None, None] * scale * np.eye(4),
                               (j.transpose(0, 2, 1) @ residual[..., None]))[..., 0]
        trial = theta + step
        new_points, new_jac, _ = kinematics(trial)
        new_cost = (np.where(rows, y - new_points, 0.0) ** 2).sum(axis=1)
        better = new_cost <= cost
        theta = np.where(better[:, None], trial, theta)
        points = np.where(better[:, None], new_points, points)
        jac = np.where(better[:, None, None], new_jac, jac)
        cost = np.where(better, new_cost, cost)
        damping = np.where(better, damping / 10, damping * 10)
        if np.abs(step).max() < 1e-12:
            break
    seed = np.zeros_like(theta)
    seed[:, 1:] = np.nan_to_num(glove[pick, columns])
    return starts, np.where(fitted[:, None], theta, seed)


def _nis(innovation: np.ndarray, cov: np.ndarray, rows: slice) -> tuple[float, int]:
    """Mean squared normalised innovation per coordinate over the rows (missing rows carry 0 and identity)."""
    nu = innovation[..., rows]
    s = cov[..., rows, rows]
    dof = int(np.count_nonzero(nu))
    if not dof:
        return float("nan"), 0
    quad = np.einsum("...i,...i->...", nu, np.linalg.solve(s, nu[..., None])[..., 0])
    return float(quad.sum() / dof), dof


def _choose_intensity(info, eta, misfit, logdet_r, starts, x0, p0, transition2, noise2, lower, upper) -> list[float]:
    """Each finger's process intensity (rad^2/s^3) by maximum likelihood: every candidate of
    :data:`INTENSITY_GRID` runs in one batch over the first :data:`SELECTION_FRAMES` frames after
    the fingers start; the best is refined by a parabola through its neighbours in log intensity."""
    grid = np.array(INTENSITY_GRID)
    m, n_fingers = len(grid), len(starts)
    first = int(starts[starts >= 0].min()) if (starts >= 0).any() else 0
    window = slice(0, min(len(info), first + SELECTION_FRAMES))
    transition, noise = joint_blocks(transition2, noise2, np.repeat(np.tile(grid, n_fingers)[:, None], 4, axis=1))
    trial = linear_filter(np.repeat(info[window], m, axis=1), np.repeat(eta[window], m, axis=1),
                          np.repeat(misfit[window], m, axis=1), np.repeat(logdet_r[window], m, axis=1),
                          np.repeat(starts, m), np.repeat(x0, m, axis=0), np.repeat(p0, m, axis=0), transition, noise,
                          lower=lower, upper=upper, store=False)
    chosen = []
    for f in range(n_fingers):
        loglik = trial["loglik"][f * m:(f + 1) * m]
        j = int(np.argmax(loglik))
        value = math.log(grid[j])
        if 0 < j < m - 1:   # the vertex of the parabola through the best and its neighbours
            a, b, c = loglik[j - 1], loglik[j], loglik[j + 1]
            curvature = a - 2 * b + c
            if curvature < 0:
                shift = 0.5 * (a - c) / curvature
                value += float(np.clip(shift, -1.0, 1.0)) * math.log(grid[j + 1] / grid[j])
        chosen.append(float(math.exp(value)))
    return chosen


def _limits() -> tuple[np.ndarray, np.ndarray]:
    (a0, a1), (f0, f1) = HAND_LIMITS["abduction"], HAND_LIMITS["flexion"]
    return np.array([a0, f0, f0, f0]), np.array([a1, f1, f1, f1])


def track_trial(model: TrackModel, capture: Capture, options: TrackOptions = TrackOptions(), *, progress=None,
                trial_sha256: str = "") -> Track:
    """Track every finger of ``model`` through ``capture`` (see the module docstring for the methods).

    Raises
    ------
    SessionError
        A calibrated marker label or glove channel missing from the trial, no frame showing the
        three dorsum markers, or dorsum markers that do not have the calibrated shape.
    ValueError
        An unknown method, or ``smooth`` with the thesis method (the seed's filter is causal).
    """
    if options.method not in METHODS:
        raise ValueError(f"unknown method '{options.method}'; expected one of {', '.join(METHODS)}")
    if options.smooth and options.method == "thesis":
        raise ValueError("smoothing applies to the default method; the seed's filter (thesis) is causal")
    say = progress or (lambda message: None)
    _check_trial(model, capture)
    samples = np.stack([capture.marker(label) for label in model.dorsum_labels], axis=1)
    _check_dorsum(model, capture, samples)
    dt = 1.0 / capture.rate
    sigma = max(options.marker_noise if options.marker_noise is not None else model.marker_noise, MARKER_FLOOR)
    finger_samples = np.stack([np.stack([capture.marker(label) for label in tf.finger.labels], axis=1)
                               for tf in model.fingers], axis=1)                # (F, N, 3, 3)
    warnings: list[str] = []
    if model.verdict == "failed":
        warnings.append("the calibration's verdict is 'failed' (" + "; ".join(model.verdict_reasons[:3]) + "): the "
                        "angles rest on a model that failed its checks")
    if options.method == "thesis":
        poses = dorsum_frames_thesis(*samples.transpose(1, 0, 2))
        dorsum = None
        dorsum_std = np.full((capture.n_frames, 6), np.nan)
    else:
        say("filtering the dorsum pose" + (" and smoothing it" if options.smooth else ""))
        dorsum = track_dorsum(samples, model.dorsum_shape, sigma, dt, tau=options.tau, smooth=options.smooth)
        poses = dorsum.poses
        dorsum_std = np.sqrt(np.maximum(np.diagonal(dorsum.covariance, axis1=1, axis2=2), 0.0))
    observed_w = _to_w(poses, finger_samples)                                   # (F, N, 3, 3)
    volts, glove_angle, glove_slope, voltage_noise, outside = _glove(model, capture,
                                                                     hysteresis=options.method == "default")
    finger_models = [tf.finger for tf in model.fingers]
    lengths = np.stack([f.lengths for f in finger_models])
    markers = np.stack([f.markers for f in finger_models])
    starts, start_angles = _starts(_in_frame0(finger_models, observed_w, None)[0], glove_angle, lengths, markers)
    for tf, k in zip(model.fingers, starts):
        if k < 0:
            warnings.append(f"finger '{tf.finger.name}': no frame shows its markers {tf.finger.labels[0]} and "
                            f"{tf.finger.labels[1]} with the dorsum, nor a glove reading of each flexion joint; its "
                            "angles are left empty")
    n_frames, n_fingers = capture.n_frames, len(model.fingers)
    lower, upper = _limits()
    say(f"tracking {n_fingers} fingers over {n_frames} frames ({options.method} filter)")
    ticker = None if progress is None else (lambda k, n: say(f"frame {k + 1} of {n}"))
    if options.method == "thesis":
        observed_0, _ = _in_frame0(finger_models, observed_w, None)
        x0 = np.zeros((n_fingers, 12))
        x0[:, :4] = start_angles
        x0[:, 8:10], x0[:, 10:12] = markers[:, :2, 0], markers[:, :2, 1]
        p0 = np.repeat(np.diag(np.repeat(np.square(START_STD), (4, 4, 4)))[None], n_fingers, axis=0)
        run = thesis_filter(FingerKinematics(lengths, markers, slip=True), observed_0.reshape(n_frames, n_fingers, 9),
                            volts, (glove_angle, glove_slope), starts, x0, p0, dt, progress=ticker)
        states, covariances, intensities = run["x"], run["p"], [None] * n_fingers
        innovation, innovation_cov = run["innovation"], run["innovation_cov"]
        limited = np.zeros((n_frames, n_fingers, 4), dtype=bool)
        passes = 1
    else:
        cov_w = _marker_covariance(observed_w, dorsum, sigma)
        observed_0, cov_0 = _in_frame0(finger_models, observed_w, cov_w)
        sensor_var = (glove_slope * voltage_noise[None]) ** 2 + SENSOR_FLOOR ** 2
        y = np.concatenate([observed_0.reshape(n_frames, n_fingers, 9), glove_angle], axis=2)
        seen = np.isfinite(y)
        weight, logdet_r = information(cov_0, np.nan_to_num(sensor_var, nan=1.0), seen)
        y = np.where(seen, y, 0.0)
        kinematics = FingerKinematics(lengths, markers)
        seed = np.zeros((n_frames, n_fingers, 4))
        seed[..., 1:] = np.nan_to_num(glove_angle)
        say("linearising every frame at its own markers and glove")
        tolerance = 1e-3 * math.sqrt(LINEARITY * sigma / 0.1)
        theta_lin = fit_frames(kinematics, y, weight, seed, tolerance=tolerance)
        info, eta, misfit = linearise(kinematics, theta_lin, y, weight)
        transition2, noise2 = iou_transition(options.tau, dt)
        x0 = np.zeros((n_fingers, 8))
        x0[:, :4] = start_angles
        p0 = np.repeat(np.diag(np.repeat(np.square(START_STD[:2]), 4))[None], n_fingers, axis=0)
        if options.intensity is None:
            say(f"choosing the process intensity of each finger ({len(INTENSITY_GRID)} candidates)")
            intensities = _choose_intensity(info, eta, misfit, logdet_r, starts, x0, p0, transition2, noise2,
                                            lower, upper)
        else:
            intensities = [float(options.intensity)] * n_fingers
        transition, noise = joint_blocks(transition2, noise2, np.repeat(np.array(intensities)[:, None], 4, axis=1))
        for attempt in range(PASSES):
            run = linear_filter(info, eta, misfit, logdet_r, starts, x0, p0, transition, noise, lower=lower,
                                upper=upper, progress=ticker)
            filtered = run["x"][..., :4]
            remainder = linearisation_remainder(kinematics, theta_lin, filtered, seen)
            if remainder <= LINEARITY * sigma or attempt == PASSES - 1:
                break
            say(f"linearising again at the filtered angles (remainder {remainder * 1e3:.2g} mm)")
            theta_lin = np.where(np.isfinite(filtered), filtered, theta_lin)
            info, eta, misfit = linearise(kinematics, theta_lin, y, weight)
        states, covariances, limited = run["x"], run["p"], run["limited"]
        predicted = np.nan_to_num(run["xp"][..., :4])
        h, jac = measurement_jacobian(kinematics, predicted)
        innovation = np.where(seen, y - h, 0.0)
        p_aa = np.nan_to_num(run["pp"][..., :4, :4])
        cov = np.zeros((n_frames, n_fingers, 12, 12))
        cov[..., :9, :9] = cov_0
        cov[..., 9 + np.arange(3), 9 + np.arange(3)] = np.nan_to_num(sensor_var)
        innovation_cov = jac @ p_aa @ np.swapaxes(jac, -1, -2) + np.where(
            seen[..., :, None] & seen[..., None, :], cov, np.eye(12))
        passes = attempt + 1
        if options.smooth:
            say("smoothing (Rauch-Tung-Striebel)")
            states, covariances = rts_smoother(run, transition, lower=lower, upper=upper)
    fingers = []
    hidden = ~np.isfinite(finger_samples).all(axis=3)
    for f, tf in enumerate(model.fingers):
        nis_m, dof_m = _nis(innovation[:, f], innovation_cov[:, f], slice(0, 9))
        nis_s, dof_s = _nis(innovation[:, f], innovation_cov[:, f], slice(9, 12))
        std = np.sqrt(np.maximum(np.diagonal(covariances[:, f], axis1=1, axis2=2)[:, :4], 0.0))
        used = np.isfinite(glove_angle[:, f]) & (np.arange(n_frames) >= max(starts[f], 0))[:, None]
        fingers.append(FingerTrack(name=tf.finger.name, labels=tf.finger.labels, angles=states[:, f, :4],
                                   std=np.where(np.isfinite(states[:, f, :4]), std, np.nan), rates=states[:, f, 4:8],
                                   occluded=hidden[:, f] | ~np.isfinite(poses).all(axis=(1, 2))[:, None],
                                   sensors_used=used & (starts[f] >= 0), nis_markers=nis_m, nis_sensors=nis_s,
                                   dof_markers=dof_m, dof_sensors=dof_s, start=int(starts[f]),
                                   intensity=intensities[f], limited_frames=int(limited[:, f].any(axis=1).sum()),
                                   voltages_out_of_range=int(outside[f])))
        if outside[f]:
            warnings.append(f"finger '{tf.finger.name}': {outside[f]} glove samples lie outside the calibrated voltage "
                            f"range by more than {100 * VOLTAGE_MARGIN:.0f}% of it and were not used")
    seen = np.isfinite(samples).all(axis=2).sum(axis=1)
    predicted = int((seen < 3).sum())
    if predicted:
        what = "predicted by the dorsum filter" if options.method == "default" else "without a dorsum frame (eq. 3.1)"
        warnings.append(f"the dorsum is not fully seen in {predicted} of {capture.n_frames} frames ({what}); "
                        "they are flagged in track.json")
    return Track(method=options.method, smooth=options.smooth, times=capture.times, fingers=tuple(fingers),
                 dorsum_poses=poses, dorsum_std=dorsum_std, dorsum_seen=seen, marker_noise=sigma,
                 trial=capture.name, trial_sha256=trial_sha256, model_source=model.source,
                 model_sha256=model.source_sha256, dorsum_nis=dorsum.nis if dorsum is not None else float("nan"),
                 passes=passes, model=model,
                 warnings=tuple(warnings), options=options)


def track_hand(hand_out, trial, options: TrackOptions = TrackOptions(), *, progress=None) -> Track:
    """Read the calibration in ``hand_out`` and the trial C3D ``trial``, and track the trial."""
    say = progress or (lambda message: None)
    model = read_track_model(hand_out)
    say(f"reading {Path(trial).name}")
    capture = read_capture(trial)
    with one_blas_thread():   # the filters work on small matrices
        return track_trial(model, capture, options, progress=progress, trial_sha256=sha256_of(trial))
