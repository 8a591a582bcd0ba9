"""The hand calibration pipeline: one C3D session -> finger models and glove sensor curves.

    capture --(dorsum markers)--> T^b_w per frame --> finger paths in w
      --> per finger: the seed's recursion (thesis) or its ML refinement (start of the default)
      --> default: the joint ML fit of the whole hand in the capture frame (hand_fit)
      --> RIK angles per frame --> glove sensor curves (sensors)

Everything the user should know about the session (abduction, short flexion, occlusions, a
first frame that does not look extended, a non-monotonic sensor) becomes a warning that names
the finger, the marker or the channel. Inputs that cannot give a calibration (a missing label,
a dorsum that is not seen, a finger that never flexes, a dead sensor) raise a
:class:`~calibrate.errors.CalibrationError` before anything is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import FitError, SessionError
from ..estimation.cleaning import Cleaning, clean
from ..estimation.noise import capture_noise, motion_spread
from ..estimation.robust import runs_text
from ..estimation.threads import one_blas_thread
from ..estimation.verdict import Verdict
from ..io.capture import Capture
from ..io.files import sha256_of
from ..io.reader import read_capture
from ..io.session import FingerSpec, HandSession
from ..parallel import blas_one_thread, ordered_map
from .channels import exchanged_channels
from .dorsum import dorsum_frames, dorsum_frames_thesis, dorsum_shape, dorsum_slips, to_dorsum
from .finger import FINGER_PARAMETERS, fit_finger, fit_finger_thesis, model_circles, residual_rms, rik_angles
from .fit import SensorRows, fit_hand
from .model import Finger
from .own_fits import order_failures, own_fit_failures
from .sensors import MIN_EXPLAINED, SensorCurve, curve_from, fit_sensor_curve, motion_direction
from .verdict import judge_hand

METHODS = ("fused", "thesis")
#: warning thresholds
ABDUCTION_RMS = math.radians(2.0)
SHORT_FLEXION = math.radians(30.0)
EXTENDED_TOLERANCE = math.radians(15.0)
OCCLUDED_SHARE = 0.05
#: a dorsum seen in fewer frames than this share cannot carry a calibration
MIN_DORSUM_SHARE = 0.5
#: the smallest angle noise a glove sensor is credited with in the joint fit, rad
SENSOR_FLOOR = 1e-4
#: per-frame bound of the markers-only theta3/theta4 above which the session is warned of, rad
WEAK_ANGLES = math.radians(5.0)
#: degree of a joined sensor's voltage as a polynomial of its angle in the joint fit (without --degree)
VOLTAGE_DEGREE = 5
#: a band of hysteresis wider than this (and 5 standard deviations) is reported, rad
HYSTERESIS = math.radians(1.0)


@dataclass(frozen=True)
class HandOptions:
    """Options of :func:`calibrate_hand`.

    ``method`` "fused" (default) or "thesis"; ``circle_fit`` for the recursion (thesis default
    "kasa", the seed's; the default method's start uses "hyper"); ``degree`` of the sensor curves
    (None: cross-validation up to ``max_degree``).
    """

    method: str = "fused"
    circle_fit: str | None = None
    degree: int | None = None
    max_degree: int = 5
    joint: bool = True   #: fused only: the whole hand in the capture frame (False: each finger alone in w)
    fuse_sensors: bool = True   #: fused only: the glove sensors join the joint fit


@dataclass(frozen=True, eq=False)
class FingerCalibration:
    """One finger's results and evidence (SI units)."""

    spec: FingerSpec
    finger: Finger
    angles: np.ndarray                 #: (F, 4) rad, NaN where not estimated (markers and joined sensors)
    angle_std: np.ndarray | None       #: (F, 4) rad
    std: dict | None                   #: see FingerFit.std
    circles: tuple
    sensors: tuple                     #: three SensorCurve or None (joints 2, 3, 4)
    rms: float                         #: 3D marker residual RMS, m
    frames_used: int
    plane_rms: float
    warnings: tuple = ()
    rik_angles: np.ndarray | None = None    #: (F, 4) from the markers alone with the calibrated model, rad
    fused_sensors: tuple = (False, False, False)   #: which sensors joined the joint fit
    hysteresis: tuple = (None, None, None)   #: per sensor, the fitted width of its hysteresis band (rad), if modelled


@dataclass(frozen=True, eq=False)
class HandCalibration:
    """A calibrated hand and its evidence."""

    session: HandSession
    method: str
    fingers: tuple
    dorsum_poses: np.ndarray           #: (F, 4, 4) T^b_w, NaN where not seen
    dorsum_shape: np.ndarray           #: (3, 3) l, r, u in w
    times: np.ndarray                  #: (F,) s
    capture_file: str
    capture_sha256: str
    noise: float                       #: estimated marker noise per coordinate, m
    rms: float
    iterations: int = 0
    correlation_factor: float = 1.0
    warnings: tuple = ()
    options: HandOptions = field(default_factory=HandOptions)
    verdict: Verdict = field(default_factory=lambda: Verdict("ok", ()))
    cleaning: Cleaning = field(default_factory=Cleaning)   #: label swaps exchanged back, spikes left out


def _paths(capture: Capture, labels, where: str) -> np.ndarray:
    out = []
    for label in labels:
        try:
            out.append(capture.marker(label))
        except KeyError:
            raise SessionError(f"{capture.name}: {where}: no marker '{label}' in the capture "
                               f"(markers: {', '.join(capture.labels) or 'none'})") from None
    return np.stack(out, axis=1)


def _cleaned(capture: Capture, session: HandSession) -> tuple[Capture, Cleaning]:
    """The capture with the session's markers cleaned (:func:`calibrate.estimation.cleaning.clean`)."""
    labels = list(session.dorsum) + [label for spec in session.fingers for label in spec.markers]
    for spec in session.fingers:
        _paths(capture, spec.markers, f"finger '{spec.name}'")
    _paths(capture, session.dorsum, "dorsum")
    index = [capture.index(label) for label in labels]
    positions, note = clean(capture.positions[:, index], labels)
    if not note.changed:
        return capture, note
    full = capture.positions.copy()
    full[:, index] = positions
    return replace(capture, positions=full), note


def _dorsum(capture: Capture, session: HandSession, warnings: list) -> np.ndarray:
    samples = _paths(capture, session.dorsum, "dorsum")
    seen = np.isfinite(samples).all(axis=2)                         # (F, 3)
    for k, label in enumerate(session.dorsum):
        missing = np.flatnonzero(~seen[:, k])
        if len(missing) == capture.n_frames:
            raise FitError(f"{capture.name}: dorsum marker '{label}' ({'lru'[k]}) is missing in every frame; "
                           "the dorsum frame w cannot be built")
        if len(missing):
            warnings.append(f"dorsum marker '{label}' ({'lru'[k]}) is missing in {len(missing)} of {capture.n_frames} "
                            f"frames ({runs_text(missing)}); those frames are left out")
    share = seen.all(axis=1).mean()
    if share < MIN_DORSUM_SHARE:
        worst = session.dorsum[int(np.argmin(seen.sum(axis=0)))]
        raise FitError(f"{capture.name}: the three dorsum markers are seen together in only {100 * share:.0f}% of "
                       f"the frames (at least {100 * MIN_DORSUM_SHARE:.0f}% needed); marker '{worst}' is missing most")
    l, r, u = samples[seen.all(axis=1)].mean(axis=0)
    cross = np.linalg.norm(np.cross(r - l, u - l))
    if cross < 0.05 * max(np.sum((r - l) ** 2), np.sum((u - l) ** 2), 1e-12):
        raise FitError(f"{capture.name}: the dorsum markers {', '.join(session.dorsum)} are nearly collinear; "
                       "they cannot define the dorsum frame (eq. 3.1)")
    return samples


def _check_flexion(name: str, spec: FingerSpec, paths_w: np.ndarray, noise: float) -> None:
    seen = int(np.isfinite(paths_w[:, 2]).all(axis=1).sum())
    if seen < 3:   # nothing to see a flexion in: say so, not that the finger stands still
        raise FitError(f"finger '{name}': its fingertip marker '{spec.markers[2]}' is seen (with the dorsum) in "
                       f"{'none' if not seen else f'only {seen}'} of the {len(paths_w)} frames; expected it in the "
                       "frames of a flexing finger")
    spread = motion_spread(paths_w[:, 2])
    if spread <= max(6.0 * noise, 1e-3):
        raise FitError(f"finger '{name}' never flexes: its fingertip marker '{spec.markers[2]}' moves only "
                       f"{spread * 1e3:.2f} mm (RMS) relative to the back of the hand (marker noise "
                       f"{noise * 1e3:.2f} mm); flex every finger fully, several times, during the session")


def _finger_warnings(name: str, spec: FingerSpec, angles: np.ndarray, paths: np.ndarray, reference: int,
                     method: str, plane_rms: float, noise: float) -> list[str]:
    warnings = []
    n = len(paths)
    seen = np.isfinite(paths).all(axis=2)
    counts = (~seen).sum(axis=0)
    if (~seen.all(axis=1)).mean() > OCCLUDED_SHARE:
        detail = ", ".join(f"'{label}' {c}" for label, c in zip(spec.markers, counts) if c)
        warnings.append(f"finger '{name}': markers occluded in {int((~seen.all(axis=1)).sum())} of {n} frames "
                        f"({detail} frames); frames without both m1 and m2 give no angles")
    if reference > 0:
        warnings.append(f"finger '{name}': its first {reference} frames lack markers; frame {reference + 1} is taken "
                        "as the extended pose (theta = 0)")
    ok = np.isfinite(angles).all(axis=1)
    if ok.any():
        first = angles[np.flatnonzero(ok)[0]]
        if abs(first[2]) > EXTENDED_TOLERANCE or abs(first[3]) > EXTENDED_TOLERANCE:
            warnings.append(f"finger '{name}' does not look extended in its first frame (theta3 = "
                            f"{math.degrees(first[2]):.0f} deg, theta4 = {math.degrees(first[3]):.0f} deg); theta2 = 0 "
                            "is defined there (eq. 3.33): start the session with the fingers fully extended")
        low = np.percentile(angles[ok, 1], 1)
        if low < -EXTENDED_TOLERANCE / 1.5:
            warnings.append(f"finger '{name}' extends {math.degrees(-low):.0f} deg beyond its first frame; theta2 = 0 is "
                            "defined by the first frame (eq. 3.33): start the session with the fingers fully extended")
        for j in (1, 2, 3):
            span = np.percentile(angles[ok, j], 99) - np.percentile(angles[ok, j], 1)
            if span < SHORT_FLEXION:
                warnings.append(f"finger '{name}': joint {j + 1} flexes over only {math.degrees(span):.0f} deg (at least "
                                f"{math.degrees(SHORT_FLEXION):.0f} expected); its circle fit and sensor curve are weak")
        if method == "fused":
            rms = float(np.sqrt(np.mean(angles[ok, 0] ** 2)))
            if rms > ABDUCTION_RMS:
                warnings.append(f"finger '{name}' moved in abduction during the session (theta1 RMS "
                                f"{math.degrees(rms):.1f} deg); the fit estimates it per frame, but the seed's "
                                "procedure assumes none: keep the fingers together while flexing")
    if method == "thesis" and plane_rms > max(4.0 * noise, 1e-3):
        warnings.append(f"finger '{name}': its markers leave the flexion plane by {plane_rms * 1e3:.1f} mm RMS (noise "
                        f"{noise * 1e3:.2f} mm): abduction during the session? The thesis method assumes none")
    return warnings


def _volts(capture: Capture, spec: FingerSpec, j: int, channel: str) -> np.ndarray:
    try:
        return capture.analog_at_frames(channel)
    except KeyError:
        names = ", ".join(a.name for a in capture.analogs) or "none"
        raise SessionError(f"{capture.name}: finger '{spec.name}': no analog channel '{channel}' for joint {j + 2} "
                           f"(channels: {names})") from None


def _sensor_curves(spec: FingerSpec, angles: np.ndarray, volts: dict, options: HandOptions, *,
                   fused: dict | None = None, first=None) -> tuple:
    """The three curves of a finger (None where no sensor): fitted to ``angles`` (at the degrees of
    ``first`` when given), or, for the sensors that joined the joint fit (``fused``), its
    coefficients scored on ``angles``."""
    curves: list[SensorCurve | None] = []
    for j, channel in enumerate(spec.sensors):
        if channel is None:
            curves.append(None)
        elif fused and (spec.name, j) in fused:
            start = first[j]
            curves.append(curve_from(fused[(spec.name, j)], centre=start.centre, half=start.half, channel=channel,
                                     joint=j + 2, voltages=volts[(spec.name, j)], angles=angles[:, j + 1],
                                     cv_rms=start.cv_rms, voltage_noise=start.voltage_noise))
        else:
            degree = options.degree if first is None else first[j].degree
            curve = fit_sensor_curve(volts[(spec.name, j)], angles[:, j + 1], channel=channel, joint=j + 2,
                                     where=f"finger '{spec.name}'", degree=degree, max_degree=options.max_degree)
            curves.append(curve if first is None else replace(curve, cv_rms=first[j].cv_rms))
    return tuple(curves)


def _curve_warnings(spec: FingerSpec, curves) -> list[str]:
    """A warning per curve that does not follow its joint or is not monotonic."""
    warnings = []
    for curve in curves:
        if curve is None:
            continue
        if curve.explained < MIN_EXPLAINED:
            warnings.append(f"finger '{spec.name}': sensor '{curve.channel}' (joint {curve.joint}) does not follow the "
                            f"joint angle: its curve explains {100 * max(curve.explained, 0.0):.0f}% of the angle variance "
                            f"(at least {100 * MIN_EXPLAINED:.0f}% expected); check the channel name and the sensor")
        if not curve.monotonic:
            turns = ", ".join(f"{v:.3f}" for v in curve.turning_voltages)
            warnings.append(f"finger '{spec.name}': sensor '{curve.channel}' (joint {curve.joint}) is not monotonic over "
                            f"{curve.voltage_range[0]:.3f}-{curve.voltage_range[1]:.3f} V (the slope changes sign at "
                            f"{turns} V): one voltage maps to several angles; check the sensor's mounting")
    return warnings


def _band_warnings(session: HandSession, rows, curves) -> tuple[dict, dict, list[str]]:
    """The hysteresis bands the joint fit found: (finger, joint) -> width and std (rad), and a warning per
    band wider than :data:`HYSTERESIS` and 5 standard deviations. ``curves``: per row, what
    :func:`_angle_curve` gives."""
    bands, spreads, warnings = {}, {}, []
    for (row, key), (_, width, spread) in zip(rows, curves):
        bands[key], spreads[key] = width, spread
        if abs(width) > max(HYSTERESIS, 5.0 * spread):
            spec = session.fingers[row.finger]
            warnings.append(f"finger '{spec.name}': sensor '{spec.sensors[key[1]]}' (joint {key[1] + 2}) reads "
                            f"{math.degrees(abs(width)):.1f} ± {math.degrees(spread):.1f} deg "
                            f"{'higher' if width > 0 else 'lower'} extending than flexing (hysteresis); the joint fit "
                            "models the band (hand.json: the sensor's hysteresis_deg)")
    return bands, spreads, warnings


def _voltage_basis(row: SensorRows, theta: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The powers (n, size) of a row's scaled angle at ``theta`` (n,) and their derivatives by the angle."""
    u = (theta - row.angle_centre) / row.angle_half
    powers = np.vander(u, size, increasing=True)
    slope = np.zeros_like(powers)
    slope[:, 1:] = powers[:, :-1] * np.arange(1, size) / row.angle_half
    return powers, slope


def _angle_curve(row: SensorRows, coefficients, std, angles, start: SensorCurve, degree: int):
    """A joined sensor's curve as the pipeline reports it (angle as a polynomial of ``degree`` in the
    scaled voltage of ``start``) from the joint fit's voltage-of-angle curve, by least squares over
    the pairs (its voltage, the angle) at the angles the fit found in its frames (the inversion of
    a smooth monotonic curve where the session went: no noise in either);
    and the hysteresis band's full width and its std (rad)."""
    size = len(coefficients) - (1 if row.direction is not None else 0)
    finite = angles[np.isfinite(angles)]
    powers, _ = _voltage_basis(row, finite, size)
    x = powers @ coefficients[:size]     # the row's x is in the scaling of ``start`` (the same voltages)
    angle_coefficients = np.polynomial.polynomial.polyfit(x, finite, degree)
    if row.direction is None:
        return angle_coefficients, 0.0, 0.0
    return angle_coefficients, 2.0 * float(coefficients[-1]), 2.0 * float(std[-1]) if std is not None else float("inf")


def _sensor_rows(session: HandSession, fits, first, volts, options: HandOptions, noise: float) -> list:
    """The glove sensors that join the joint fit, with their weights, and their (finger, joint) keys.

    A sensor joins when its first curve is monotonic and follows the angle. In the joint fit its
    curve has the largest degree (``options.degree`` or ``max_degree``): the markers pin the
    angles, so the extra coefficients are determined, and a curve too stiff for the sensor's
    characteristic would bend every frame's angles (measured: the cross-validated degree 2-3 of
    an exponential characteristic biased a2-a4 by about 1 mm). Its noise is in its voltage (the
    channel's own, from consecutive frames), so its noise in angle is that through the curve's slope
    at each frame's voltage, and the weight of a frame's row is the marker noise (the capture's, or
    the finger's residual where that is smaller: noise-free data) over it. The weights must be these
    variances' ratio, frame by frame: the joint fit is an errors-in-variables fit (the angles are
    seen through both the markers and the glove), consistent only with the true ratio (issue 28:
    one constant weight from a variance split, 1.3-2 times off and blind to the slope, biased a3
    and a4 by -0.05/+0.05 mm, 0.12 mm with partial flexions, at 0.3 mm). Without noise
    both vanish and the sensor takes no part. The curve in the joint fit is the voltage as a
    polynomial of the angle (:class:`SensorRows`), started from the first curve inverted. Every
    joined sensor may have hysteresis: it reads the angle ``theta - c * direction`` (direction +1
    flexing, -1 extending, from its voltage), ``c`` fitted with the curve; a sensor without any
    has ``c`` near 0.
    """
    rows = []
    for f, (spec, fit, curves) in enumerate(zip(session.fingers, fits, first)):
        # the capture's noise, or the finger's own residual where that is smaller (noise-free data)
        marker_sigma = min(noise, math.sqrt(max(fit.variance, 0.0)))
        for j, curve in enumerate(curves):
            if curve is None or not curve.monotonic or curve.explained < MIN_EXPLAINED or fit.angle_std is None:
                continue
            voltages = volts[(spec.name, j)]
            x = (voltages - curve.centre) / curve.half
            direction = motion_direction(curve, voltages)   # the band: x = Q(u(theta - c * direction))
            # the start: the first curve (angle on voltage: its noise is in the angles) inverted on a grid
            grid = np.linspace(-1.0, 1.0, 200)
            inverse = curve.angle(curve.centre + curve.half * grid)
            low, high = float(inverse.min()), float(inverse.max())
            row = SensorRows(finger=f, joint=j + 1, x=x, coefficients=np.zeros(0), weight=0.0,
                             angle_centre=(low + high) / 2, angle_half=max((high - low) / 2, 1e-6), direction=direction)
            powers, _ = _voltage_basis(row, inverse, (options.degree or VOLTAGE_DEGREE) + 1)
            coefficients = np.append(np.linalg.lstsq(powers, grid, rcond=None)[0], 0.0)
            # sigma_x: the channel's noise, scaled; at least SENSOR_FLOOR in angle through the curve's slope
            floor = SENSOR_FLOOR / (curve.half * float(np.sqrt(np.mean(curve.slope(curve.voltages) ** 2))))
            sigma_x = math.hypot(curve.voltage_noise / curve.half, floor)
            rows.append((replace(row, coefficients=coefficients, weight=marker_sigma / sigma_x), (spec.name, j)))
    return rows


def _misfit_rows(rows, joint) -> list | None:
    """The rows again, with their coefficients from ``joint``, where a sensor has a band of
    hysteresis (beyond 3 standard deviations): in the frames where its joint barely moves
    (direction 0) the branch it reads on is not known, so there its voltage is uncertain by the
    band's half-width through the curve's slope as well as by its noise; None when no sensor has
    a band. (Weighted as its noise there, a 3 deg band cost a2-a4 0.4 mm RMS.)"""
    out, changed = [], False
    for k, (row, key) in enumerate(rows):
        coefficients, std = joint.coefficients[k], joint.coefficient_std[k]
        weight = row.weight
        if row.direction is not None and std is not None and abs(coefficients[-1]) > 3.0 * std[-1]:
            theta = np.nan_to_num(joint.angles[row.finger][:, row.joint])
            size = len(coefficients) - 1
            _, slope = _voltage_basis(row, theta - coefficients[-1] * row.direction, size)
            sigma_x = math.sqrt(max(joint.variance, 0.0)) / float(np.max(row.weight))
            unknown = (row.direction == 0) * (coefficients[-1] * (slope @ coefficients[:size])) ** 2
            weight, changed = np.max(row.weight) * sigma_x / np.sqrt(sigma_x ** 2 + unknown), True
        out.append((replace(row, coefficients=coefficients, weight=weight), key))
    return out if changed else None


#: the circle fits that call scipy (calibrate.estimation.circle)
SCIPY_CIRCLES = ("taubin", "geometric")


def calibrate_hand(session: HandSession, options: HandOptions = HandOptions(), *, capture: Capture | None = None,
                   progress=None) -> HandCalibration:
    """Calibrate the hand model and the glove sensors of one session.

    ``capture`` replaces reading the session's C3D file (in-memory simulations). The fits work on
    small matrices, so the BLAS libraries run with one thread meanwhile. Only the circle fits of
    :data:`SCIPY_CIRCLES` call scipy: for them the limit loads scipy's own BLAS first, so that it
    covers it too (:func:`one_blas_thread`); the others do not pay its import (0.2 s). (``calibrate
    hand`` also keeps freed memory in its process meanwhile, :func:`calibrate.hand.heap.kept_heap`: a
    process-wide malloc setting, which a library call leaves alone.)
    """
    limit = one_blas_thread() if options.circle_fit in SCIPY_CIRCLES else blas_one_thread()
    with limit:
        return _calibrate_hand(session, options, capture=capture, progress=progress)


def _calibrate_hand(session: HandSession, options: HandOptions, *, capture: Capture | None, progress) -> HandCalibration:
    if options.method not in METHODS:
        raise ValueError(f"unknown method '{options.method}'; expected one of {', '.join(METHODS)}")
    say = progress or (lambda message: None)
    if capture is None:
        say(f"reading {session.capture.name}")
        capture = read_capture(session.capture)
        digest = sha256_of(session.capture)
    else:
        digest = ""
    warnings: list[str] = list(capture.warnings)
    capture, cleaning = _cleaned(capture, session)
    warnings += cleaning.warnings(capture.name)
    samples = _dorsum(capture, session, warnings)
    finger_paths = [_paths(capture, spec.markers, f"finger '{spec.name}'") for spec in session.fingers]
    noise = capture_noise(np.concatenate([samples] + finger_paths, axis=1))
    if options.method == "thesis":
        poses = dorsum_frames_thesis(*samples.transpose(1, 0, 2))
        shape = dorsum_shape(*samples.transpose(1, 0, 2))
    else:
        poses, shape = dorsum_frames(*samples.transpose(1, 0, 2))
    paths_w = [to_dorsum(poses, paths) for paths in finger_paths]
    for spec, paths in zip(session.fingers, paths_w):
        _check_flexion(spec.name, spec, paths, noise)
    say(f"fitting finger {', '.join(spec.name for spec in session.fingers)}")
    if options.method == "thesis":
        fits = [fit_finger_thesis(paths, name=spec.name, labels=spec.markers, circle=options.circle_fit or "kasa")
                for spec, paths in zip(session.fingers, paths_w)]
    else:   # independent fits of arrays of thousands of frames: side by side on the cores (calibrate.parallel)
        fits = list(ordered_map(lambda item: fit_finger(item[1], name=item[0].name, labels=item[0].markers,
                                                        circle=options.circle_fit or "hyper"),
                                zip(session.fingers, paths_w)))
    iterations, factor, rms = 0, 1.0, float("nan")
    joint_fit = options.method == "fused" and options.joint
    mislabelled = own_fit_failures(session, fits, paths_w, noise) if joint_fit else []
    if joint_fit and not mislabelled:
        mislabelled = order_failures(session, fits, paths_w, noise, circle=options.circle_fit or "hyper")
    joint_fit = joint_fit and not mislabelled     # markers no finger can hold: failed, without the long whole-hand fit
    volts = {}
    for spec in session.fingers:
        for j, channel in enumerate(spec.sensors):
            if channel is not None:
                volts[(spec.name, j)] = _volts(capture, spec, j, channel)
    # first curves, from each finger's own fit: refuse dead sensors before any long fit
    first = [_sensor_curves(spec, fit.angles, volts, options) for spec, fit in zip(session.fingers, fits)]
    failing = mislabelled + dorsum_slips(samples, session.dorsum) + [reason for spec, fit in zip(session.fingers, fits) for reason in
                 exchanged_channels(spec.name, spec.sensors, {j: volts[(spec.name, j)] for j, c in enumerate(spec.sensors)
                                                              if c is not None}, fit.angles)]
    fused: dict = {}
    bands, hysteresis_warnings, unconverged, ridges = {}, [], [], []
    if joint_fit:
        rows = _sensor_rows(session, fits, first, volts, options, noise) if options.fuse_sensors else []
        say(f"fitting the whole hand in the capture frame ({len(rows)} glove sensors joined)")
        joint = fit_hand(samples, finger_paths, shape, poses, [f.finger for f in fits], [f.angles for f in fits],
                         sensors=[row for row, _ in rows])
        misfit = _misfit_rows(rows, joint)
        if misfit is not None:   # a band of hysteresis: its still frames weighted by it, once more
            say("fitting the whole hand again, the hysteretic sensors' still frames weighted by their band")
            rows = misfit
            joint = fit_hand(samples, finger_paths, shape, joint.dorsum_poses, joint.fingers, joint.angles,
                             sensors=[row for row, _ in rows])
        curves = [_angle_curve(row, coefficients, std, joint.angles[row.finger][:, row.joint],
                               first[row.finger][key[1]], options.degree or options.max_degree)
                  for (row, key), coefficients, std in zip(rows, joint.coefficients, joint.coefficient_std)]
        fused = {key: curve[0] for (_, key), curve in zip(rows, curves)}
        bands, _, hysteresis_warnings = _band_warnings(session, rows, curves)
        warnings += hysteresis_warnings
        poses, iterations, factor, rms = joint.dorsum_poses, joint.iterations, joint.correlation_factor, joint.rms
        paths_w = [to_dorsum(poses, paths) for paths in finger_paths]
        if not joint.converged:   # the values may lie up a ridge (issue 28: 3 standard deviations)
            unconverged.append(f"the whole-hand fit stopped after {joint.iterations} iterations before it converged: "
                               "its values and standard deviations are not the optimum's")
            warnings += unconverged
        if joint.covariance is not None:
            for k, spec in enumerate(session.fingers):
                at = FINGER_PARAMETERS * k + 7      # a3, a4 (finger_step's order)
                block = joint.covariance[at:at + 2, at:at + 2]
                std3, std4 = np.sqrt(np.maximum(np.diag(block), 0.0))
                ridges.append((spec.name, float(std3), float(std4), float(block[0, 1] / max(std3 * std4, 1e-300))))
    else:
        rms = residual_rms(np.concatenate([f.residuals for f in fits], axis=1))
    results, weak, judged = [], [], []
    for k, (spec, fit, paths) in enumerate(zip(session.fingers, fits, paths_w)):
        if joint_fit:
            finger, angles, std, angle_std = joint.fingers[k], joint.angles[k], joint.std[k], joint.angle_std[k]
            used = np.isfinite(angles[:, :3]).all(axis=1)
            circles = model_circles(finger, angles, paths, used)
            finger_rms = residual_rms(joint.residuals[:, 3 + 3 * k:6 + 3 * k])
            rik, spread = rik_angles(finger, paths, start=angles)
            bound = math.degrees(math.sqrt(max(joint.variance, 0.0)) * float(np.sqrt(np.nanmean(spread[:, 2:] ** 2))))
            if bound > math.degrees(WEAK_ANGLES):
                weak.append(f"{spec.name} {bound:.1f} deg")
        else:
            finger, angles, std, angle_std, circles, finger_rms = (fit.finger, fit.angles, fit.std, fit.angle_std,
                                                                   fit.circles, fit.rms)
            used = fit.used
            rik = angles
        finger_warnings = _finger_warnings(spec.name, spec, angles, paths, fit.reference, options.method,
                                           fit.plane_rms, noise)
        # without the joint fit, the first curves were fitted to these very angles
        sensors = _sensor_curves(spec, rik, volts, options, fused=fused, first=first[k]) if joint_fit else first[k]
        finger_warnings += _curve_warnings(spec, sensors)
        results.append(FingerCalibration(spec=spec, finger=finger, angles=angles, angle_std=angle_std, std=std,
                                         circles=circles, sensors=sensors, rms=finger_rms, frames_used=int(used.sum()),
                                         plane_rms=fit.plane_rms, warnings=tuple(finger_warnings), rik_angles=rik,
                                         fused_sensors=tuple((spec.name, j) in fused for j in range(3)),
                                         hysteresis=tuple(bands.get((spec.name, j)) for j in range(3))))
        warnings += finger_warnings
        seen = np.isfinite(paths).all(axis=2) & used[:, None]
        judged.append((spec.name, finger_rms, int(seen.sum()), int(used.sum()), finger.lengths))
    if weak:
        warnings.append("the markers alone fix theta3 and theta4 of a frame only to " + ", ".join(weak) + " (RMS of "
                        f"the per-frame bound, marker noise {noise * 1e3:.2f} mm): above {math.degrees(WEAK_ANGLES):.0f} deg "
                        "the fit leans on the glove sensors and can drift by millimetres (bench/hand.py: 1 mm noise); "
                        "reduce the marker noise, or place the markers further from the joints they turn about")
    return HandCalibration(session=session, method=options.method, fingers=tuple(results), dorsum_poses=poses,
                           dorsum_shape=shape,
                           times=capture.times, capture_file=session.capture.name, capture_sha256=digest, noise=noise,
                           rms=rms, iterations=iterations, correlation_factor=factor, warnings=tuple(warnings),
                           options=options, cleaning=cleaning,
                           verdict=judge_hand(judged, noise, depths=[f.finger.base[2, 3] for f in results],
                                              extra=list(hysteresis_warnings) + unconverged
                                              + cleaning.unresolved_warnings(capture.name),
                                              failed=failing, ridges=ridges))


