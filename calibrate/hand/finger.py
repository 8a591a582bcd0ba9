"""Fitting one finger from its three marker paths in the dorsum frame (seed section 3.1.3).

Two estimators, both returning a :class:`FingerFit`:

- :func:`fit_finger_thesis` is the seed's procedure, eqs. 3.6-3.33: PCA of the marker paths,
  a circle fit of m1 in the PCA plane (c1), of m2 in the frame 2' that turns with m1 (c2), of
  m3 in the frame 3' that turns with m2 (c3); a2 = |c2'|, a3 = |c3'|, a4 = r3; marker
  coordinates by averaging, base frame from the first frame (eq. 3.33); the recursive inverse
  kinematics (RIK) for the angles. Frames with a missing marker are dropped. The abduction
  angle is taken as 0 throughout, and the markers as lying in the finger plane.
- :func:`fit_finger` (the default) starts from the same recursion (with the chosen circle fit
  and per-marker centred PCA) and then finds the maximum-likelihood finger: base pose, a2-a4,
  the marker coordinates (with their sideways offsets) and the four angles of every frame,
  abduction included, over every sample of every frame that shows m1 and m2. The
  per-frame angles are eliminated by a Schur complement (:mod:`calibrate.schur`), so each
  Levenberg-Marquardt step solves a 15x15 system. Derivatives are analytic (screws about the axes).

Gauge, as in the seed: theta1 = theta2 = 0 in the first frame used (the finger extended), the
origin of frame 0 in the plane of m1's circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import FitError
from ..estimation.axis import pca_frame
from ..estimation.circle import fit_circle
from ..estimation.noise import correlation_factor
from ..estimation.schur import covariance_blocks, free_local_count, levenberg_marquardt, psd_pinv
from ..kinematics.geometry import rot_x, rotation_about, transform
from .model import MARKER_LINKS, Finger, finger_frames


@dataclass(frozen=True, eq=False)
class FingerFit:
    """A fitted finger and its evidence.

    Attributes
    ----------
    finger : Finger
    angles : ndarray, shape (F, 4)
        theta1..theta4 per frame, rad; NaN in frames not used.
    used : ndarray of bool, shape (F,)
    residuals : ndarray, shape (F, 3, 3)
        Observed minus modelled marker positions, m (NaN where missing or not used).
    rms : float
        RMS of the 3D residuals, m.
    circles : tuple of dict
        For m1, m2, m3: ``points`` (n, 2) in the plane of their circle, ``center``, ``radius``, m.
    method : str
    std : dict or None
        One standard deviation of ``lengths`` (3,), ``markers`` (3, 3), ``position`` (3,) and
        ``rotation`` (3,) (small rotations about the w axes, rad) of the base.
    angle_std : ndarray or None, shape (F, 4)
    covariance : ndarray or None
        Of the 15 parameters: base rotation (3), base translation (3), a2-a4, l1, h1, l2, h2,
        z2, z3.
    plane_rms : float
        RMS distance of the centred marker paths from the PCA plane, m.
    reference : int
        The frame taken as extended (theta1 = theta2 = 0).
    iterations : int
    converged : bool
    correlation_factor : float
    """

    finger: Finger
    angles: np.ndarray
    used: np.ndarray
    residuals: np.ndarray
    rms: float
    circles: tuple
    method: str
    plane_rms: float
    reference: int
    std: dict | None = None
    angle_std: np.ndarray | None = None
    covariance: np.ndarray | None = None
    iterations: int = 0
    converged: bool = True
    correlation_factor: float = 1.0
    variance: float = float("nan")     #: marker noise variance per coordinate from the residuals, m^2


def _rot2(angle) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _apply2(rotation, points) -> np.ndarray:
    return np.einsum("...ij,...j->...i", rotation, points)


def _circle(points: np.ndarray, method: str, what: str):
    try:
        return fit_circle(points, method)
    except FitError as exc:
        raise FitError(f"{what}: {exc}") from exc


def _recursion(paths: np.ndarray, name: str, labels, *, circle: str, pooled: bool):
    """The seed's recursive circle fits on complete frames; returns the finger and its evidence."""
    complete = np.isfinite(paths).all(axis=(1, 2))
    if complete.sum() < 10:
        raise FitError(f"finger '{name}': only {int(complete.sum())} frames show all of {', '.join(labels)}; "
                       "at least 10 are needed")
    p = paths[complete]
    if pooled:  # the seed: PCA of all marker positions of the finger as one data set
        data = p.reshape(-1, 3)
        _, _, vt = np.linalg.svd(data - data.mean(axis=0), full_matrices=False)
        frame = vt.T.copy()
        if np.linalg.det(frame) < 0:
            frame[:, 2] *= -1
    else:
        frame = pca_frame(p)
    for attempt in range(2):
        q = p @ frame                                                  # (K, 3 markers, 3): frame p
        fit1 = _circle(q[:, 0, :2], circle, f"finger '{name}', marker {labels[0]} about joint 2")
        c1 = fit1.center
        phi = np.unwrap(np.arctan2(q[:, 0, 1] - c1[1], q[:, 0, 0] - c1[0]))
        if attempt == 0 and np.mean(phi - phi[0]) < 0:  # flexion must turn positively about z
            frame[:, 1:] *= -1
            continue
        break
    z1 = float(q[:, 0, 2].mean())
    in2p = _apply2(_rot2(-phi)[:, None], q[..., :2] - c1)              # (K, 3, 2): frames 2'
    fit2 = _circle(in2p[:, 1], circle, f"finger '{name}', marker {labels[1]} about joint 3")
    a2 = float(np.linalg.norm(fit2.center))
    bar2 = math.atan2(fit2.center[1], fit2.center[0])
    in2 = _apply2(_rot2(-bar2), in2p - fit2.center)                    # (K, 3, 2): frame 2 (origin c2)
    psi = np.arctan2(in2[:, 1, 1], in2[:, 1, 0])
    in3p = _apply2(_rot2(-psi), in2[:, 2])                             # m3 in frames 3'
    fit3 = _circle(in3p, circle, f"finger '{name}', marker {labels[2]} about joint 4")
    a3 = float(np.linalg.norm(fit3.center))
    bar3 = math.atan2(fit3.center[1], fit3.center[0])
    m2_in3 = _apply2(_rot2(-bar3), _apply2(_rot2(-psi), in2[:, 1]) - fit3.center)
    m3_in3 = _apply2(_rot2(-bar3), in3p - fit3.center)
    markers = np.zeros((3, 3))
    markers[0, :2] = in2[:, 0].mean(axis=0)
    markers[1, :2] = m2_in3.mean(axis=0)
    angles = np.full((len(paths), 4), np.nan)
    angles[complete] = np.column_stack([np.zeros(len(p)), phi - phi[0], psi + bar3,
                                        np.arctan2(m3_in3[:, 1], m3_in3[:, 0])])
    frame1 = transform(frame @ rotation_about([0.0, 0.0, 1.0], phi[0] + bar2), frame @ np.array([c1[0], c1[1], z1]))
    base = frame1 @ transform(rot_x(-math.pi / 2))
    finger = Finger(name=name, base=base, lengths=np.array([a2, a3, fit3.radius]), markers=markers, labels=tuple(labels))
    centred = np.concatenate([p[:, m] - p[:, m].mean(axis=0) for m in range(3)])
    plane_rms = float(np.sqrt(np.mean((centred @ frame[:, 2]) ** 2)))
    circles = ({"points": q[:, 0, :2], "center": c1, "radius": fit1.radius},
               {"points": in2p[:, 1], "center": fit2.center, "radius": fit2.radius},
               {"points": in3p, "center": fit3.center, "radius": fit3.radius})
    reference = int(np.flatnonzero(complete)[0])
    return finger, angles, complete, circles, plane_rms, reference


def usable_frames(visible: np.ndarray) -> np.ndarray:
    """Frames (F,) whose visible markers (F, 3) determine the angles: m1 and m2, m3 if seen.

    With m3 missing, theta4 is simply not determined in that frame. Without m1 or m2, the
    remaining two markers leave a per-frame inverse kinematics with several nearby solutions
    (measured: frames stuck 2-11 deg away in noise-free data), so such frames are left out.
    """
    return visible[:, 0] & visible[:, 1]


def _residuals(finger: Finger, angles: np.ndarray, paths: np.ndarray, used: np.ndarray) -> np.ndarray:
    out = np.full(paths.shape, np.nan)
    if used.any():
        out[used] = paths[used] - finger.marker_positions(angles[used])
    return out


def residual_rms(residuals: np.ndarray) -> float:
    """RMS length of the finite 3D residuals (..., 3), m (NaN when there is none)."""
    finite = np.isfinite(residuals).all(axis=-1)
    return float(np.sqrt(np.mean(np.sum(residuals[finite] ** 2, axis=-1)))) if finite.any() else float("nan")


def fit_finger_thesis(paths, *, name: str, labels=("m1", "m2", "m3"), circle: str = "kasa") -> FingerFit:
    """The seed's calibration of one finger (eqs. 3.6-3.33) from its paths (F, 3, 3) in w."""
    paths = np.asarray(paths, dtype=float)
    finger, angles, used, circles, plane_rms, reference = _recursion(paths, name, labels, circle=circle, pooled=True)
    residuals = _residuals(finger, angles, paths, used)
    return FingerFit(finger=finger, angles=angles, used=used, residuals=residuals, rms=residual_rms(residuals),
                     circles=circles, method=f"thesis ({circle})", plane_rms=plane_rms, reference=reference)


# ---------------------------------------------------------------------------------------------
# maximum likelihood

FINGER_PARAMETERS = 15  # base rotation 3, base translation 3, a2 a3 a4, l1 h1, l2 h2 z2, z3


def parameter_std(spread: np.ndarray) -> dict:
    """The standard deviations (15,) of a finger's parameters as FingerFit.std: ``rotation``,
    ``position``, ``lengths`` and ``markers`` (3, 3; 0 where a coordinate is fixed by the gauge)."""
    markers = np.zeros((3, 3))
    markers[0, :2], markers[1], markers[2, 2] = spread[9:11], spread[11:14], spread[14]
    return {"rotation": spread[0:3], "position": spread[3:6], "lengths": spread[6:9], "markers": markers}


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of vectors on the last axis (the same products), without its axis handling."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def rotation_jacobian(lever: np.ndarray) -> np.ndarray:
    """d (R p) / d (small rotation about the axes) at R = I: (..., 3, 3), column k = e_k x ``lever`` (..., 3)."""
    out = np.zeros(lever.shape + (3,))
    x, y, z = lever[..., 0], lever[..., 1], lever[..., 2]
    out[..., 1, 0], out[..., 2, 0] = -z, y
    out[..., 0, 1], out[..., 2, 1] = z, -x
    out[..., 0, 2], out[..., 1, 2] = -y, x
    return out


def marker_model(base, lengths, markers, angles, want_jacobians: bool):
    """m1, m2, m3 in w (F, 3, 3) for ``angles`` (F, 4), and when asked their derivatives (F, 3, 3, 4)
    by the angles and (F, 3, 3, 15) by the finger parameters (see :data:`FINGER_PARAMETERS`)."""
    frames = finger_frames(base, lengths, angles)                              # (F, 5, 4, 4)
    linked = frames[:, list(MARKER_LINKS)]
    points = np.matmul(linked[..., :3, :3], markers[..., None])[..., 0] + linked[..., :3, 3]
    if not want_jacobians:
        return points, None, None
    F = len(angles)
    jl = np.zeros((F, 3, 3, 4))
    for i in range(4):  # joint i+1 turns about z of frame i, through its origin
        z, o = frames[:, i, :3, 2], frames[:, i, :3, 3]
        moved = [m for m, link in enumerate(MARKER_LINKS) if link >= i + 1]
        jl[:, moved[0]:, :, i] = cross(z[:, None], points[:, moved[0]:] - o[:, None])
    jg = np.zeros((F, 3, 3, FINGER_PARAMETERS))
    jg[..., :3] = rotation_jacobian(points - base[:3, 3])
    for k in range(3):
        jg[..., k, 3 + k] = 1.0
    for i, link in enumerate((2, 3, 4)):  # a_link moves everything beyond along x of frame `link`
        x = frames[:, link, :3, 0]
        for m, marker_link in enumerate(MARKER_LINKS):
            if marker_link >= link:
                jg[:, m, :, 6 + i] = x
    jg[:, 0, :, 9] = frames[:, 2, :3, 0]
    jg[:, 0, :, 10] = frames[:, 2, :3, 1]
    jg[:, 1, :, 11:14] = frames[:, 3, :3, :3]
    jg[:, 2, :, 14] = frames[:, 4, :3, 2]
    return points, jl, jg


def finger_step(base, lengths, markers, dg):
    """The finger parameters after the step ``dg`` (15,): a small rotation of the base about the w
    axes, a translation, then a2-a4 and the free marker coordinates."""
    rotation = rotation_about(dg[:3], np.linalg.norm(dg[:3])) if np.linalg.norm(dg[:3]) > 0 else np.eye(3)
    new_base = transform(rotation @ base[:3, :3], base[:3, 3] + dg[3:6])
    new_markers = markers.copy()
    new_markers[0, :2] += dg[9:11]
    new_markers[1] += dg[11:14]
    new_markers[2, 2] += dg[14]
    return new_base, lengths + dg[6:9], new_markers


def _fill_angles(angles: np.ndarray, used: np.ndarray) -> np.ndarray:
    """Interpolate the recursion's angles over frames it could not use (occlusions)."""
    known = np.isfinite(angles).all(axis=1)
    frames = np.arange(len(angles))
    out = angles.copy()
    for j in range(4):
        out[:, j] = np.interp(frames, frames[known], angles[known, j])
    return np.where(used[:, None], out, np.nan)


def fit_finger(paths, *, name: str, labels=("m1", "m2", "m3"), circle: str = "hyper",
               max_iterations: int = 50) -> FingerFit:
    """Maximum-likelihood calibration of one finger from its paths (F, 3, 3) in w."""
    paths = np.asarray(paths, dtype=float)
    start, angles0, _, _, plane_rms, reference = _recursion(paths, name, labels, circle=circle, pooled=False)
    visible = np.isfinite(paths).all(axis=2)                                   # (F, 3)
    used = usable_frames(visible)
    used[:reference] = False  # the gauge frame comes first
    idx = np.flatnonzero(used)
    obs = np.where(visible[idx][..., None], paths[idx], 0.0)
    mask = visible[idx].astype(float)
    angles = _fill_angles(angles0, used)[idx]
    pinned = np.zeros((len(idx), 4), dtype=bool)
    pinned[0, :2] = True

    n = len(idx)
    pinned_mask = pinned[:, None, None, :].repeat(3, 1).repeat(3, 2)

    def evaluate(state):
        b_, l_, m_, a_ = state
        points, _, _ = marker_model(b_, l_, m_, a_, False)
        r = (obs - points) * mask[..., None]
        return float((r ** 2).sum()), r

    def linearise(state, residual):
        _, jl, jg = marker_model(*state, True)
        jl = jl * mask[..., None, None]
        jl[pinned_mask] = 0.0
        jg = jg * mask[..., None, None]
        return jg.reshape(n, 9, FINGER_PARAMETERS), jl.reshape(n, 9, 4), residual.reshape(n, 9)

    def apply(state, dg, dl):
        return finger_step(*state[:3], dg) + (state[3] + dl,)

    rough_dof = max(3 * mask.sum() - FINGER_PARAMETERS - 4 * n, 1.0)
    state, cost, residual, (a, b, d), iterations, converged = levenberg_marquardt(
        (start.base, start.lengths.copy(), start.markers.copy(), angles), evaluate, linearise, apply,
        rough_dof=rough_dof, max_iterations=max_iterations)
    base, lengths, markers, angles = state
    finger = Finger(name=name, base=base, lengths=lengths, markers=markers, labels=tuple(labels))
    all_angles = np.full((len(paths), 4), np.nan)
    all_angles[idx] = angles
    residuals = _residuals(finger, all_angles, paths, used)
    all_angles[~visible[:, 2], 3] = np.nan    # theta4 needs the fingertip marker
    n_samples = int(mask.sum())
    dof = max(3 * n_samples - FINGER_PARAMETERS - free_local_count(d), 1)
    factor = correlation_factor(np.where(mask[..., None] > 0, residual, 0.0), mask > 0, [0])
    variance = factor * cost / dof
    std, angle_std, covariance = None, None, None
    try:
        inverse, per_frame = covariance_blocks(a, b, d)
        covariance = variance * inverse
        std = parameter_std(np.sqrt(np.maximum(np.diag(covariance), 0.0)))
        angle_std = np.full((len(paths), 4), np.nan)
        angle_std[idx] = np.sqrt(np.maximum(variance * per_frame, 0.0))
        angle_std[idx[0], :2] = 0.0
        angle_std[np.isnan(all_angles)] = np.nan
    except np.linalg.LinAlgError:
        pass
    return FingerFit(finger=finger, angles=all_angles, used=used, residuals=residuals, rms=residual_rms(residuals),
                     circles=model_circles(finger, all_angles, paths, used), method=f"fused ({circle} start)",
                     plane_rms=plane_rms, reference=reference, std=std, angle_std=angle_std, covariance=covariance,
                     iterations=iterations, converged=converged, correlation_factor=factor, variance=cost / dof)


def rik_angles(finger: Finger, paths, start=None, *, iterations: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """The joint angles (F, 4) of every frame from the markers alone, with the finger model fixed,
    and their standard deviations (F, 4) for unit marker noise (the per-frame bound).

    Paths (F, 3, 3) in w; a Gauss-Newton solve per frame (theta1..theta4), from ``start`` or
    from the extended pose. NaN in frames :func:`usable_frames` leaves out, and for theta4
    where the fingertip marker is missing.
    """
    paths = np.asarray(paths, dtype=float)
    visible = np.isfinite(paths).all(axis=2)
    used = usable_frames(visible)
    idx = np.flatnonzero(used)
    angles = np.zeros((len(idx), 4)) if start is None else np.nan_to_num(np.asarray(start, dtype=float)[idx])
    obs = np.where(visible[idx][..., None], paths[idx], 0.0)
    weight = visible[idx].astype(float)[..., None]

    def misfit(obs, weight, a):
        points, _, _ = marker_model(finger.base, finger.lengths, finger.markers, a, False)
        return ((obs - points) * weight).reshape(len(a), 9)

    residual = misfit(obs, weight, angles)
    normal = np.zeros((len(idx), 4, 4))
    active = np.arange(len(idx))   # frames still moving: a rejected step would be the same step again
    for _ in range(iterations):
        a, r, w = angles[active], residual[active], weight[active]
        _, jl, _ = marker_model(finger.base, finger.lengths, finger.markers, a, True)
        jl = (jl * w[..., None]).reshape(len(active), 9, 4)
        inverse = psd_pinv(np.matmul(jl.transpose(0, 2, 1), jl), rcond=1e-10)
        normal[active] = inverse
        step = np.matmul(inverse, np.matmul(jl.transpose(0, 2, 1), r[..., None]))[..., 0]
        trial = a + step
        new = misfit(obs[active], w, trial)
        better = (new ** 2).sum(axis=1) <= (r ** 2).sum(axis=1)
        angles[active[better]] = trial[better]
        residual[active[better]] = new[better]
        if np.abs(step[better]).max(initial=0.0) < 1e-13:
            break
        # a frame whose step was rejected, or too small to change its angles, would repeat it
        moved = better & (np.abs(step).max(axis=1) >= 1e-13)
        active = active[moved]
        if not len(active):
            break
    out = np.full((len(paths), 4), np.nan)
    spread = np.full((len(paths), 4), np.nan)
    out[idx] = angles
    if len(idx):
        spread[idx] = np.sqrt(np.maximum(np.diagonal(normal, axis1=1, axis2=2), 0.0))
    out[~visible[:, 2], 3] = np.nan
    spread[np.isnan(out)] = np.nan
    return out, spread


def model_circles(finger: Finger, angles: np.ndarray, paths: np.ndarray, used: np.ndarray) -> tuple:
    """Each marker in the frame of the joint it turns about (m1 in frame 1, m2 in 2, m3 in 3)."""
    circles = []
    frames = finger.frames(np.where(used[:, None], angles, 0.0))
    for m, link in enumerate(MARKER_LINKS):
        keep = used & np.isfinite(paths[:, m]).all(axis=1)
        inverse = np.linalg.inv(frames[keep, link - 1])
        local = np.einsum("fij,fj->fi", inverse[:, :3, :3], paths[keep, m]) + inverse[:, :3, 3]
        lever = finger.markers[m, :2] + np.array([finger.lengths[m], 0.0])
        circles.append({"points": local[:, :2], "center": np.zeros(2), "radius": float(np.linalg.norm(lever))})
    return tuple(circles)
