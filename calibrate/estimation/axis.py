"""One sweep to one joint axis line: PCA direction, circle fits, the thesis and the fused fit.

During sweep i only joint i moves, so every marker on links i..n turns rigidly about one line
(revolute) or slides along one direction (prismatic). Inputs are marker paths
``(n_frames, n_markers, 3)`` in metres in the capture frame, NaN where missing.

- :func:`fit_axis_thesis` is the seed thesis' procedure (section 5.3.2-5.3.3): frames with any
  missing moving marker dropped, one PCA of the mean-centred paths, a Kasa circle per marker in
  the PCA plane, and the centre of the marker with the lowest mean-square residual (eq. 5.13).
  ``circle_method`` swaps Kasa for another fit to measure each fit on its own.
- :func:`fit_axis_fused` fits the rigid rotation of all markers together by maximum likelihood:
  the line (direction and point), each marker's radius, height and phase, and one angle per
  frame, by Gauss-Newton/Levenberg-Marquardt with the per-frame angles eliminated (Schur
  complement), seeded by PCA + Hyper. It keeps the line's covariance. The model, its residuals
  and normal equations are :mod:`calibrate.estimation.fused_model`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FitError
from ..kinematics.geometry import orthonormal_basis
from .circle import CircleFit, algebraic_circle, fit_circle
from .fused_model import SweepState, local_normal_equations, moved, residuals
from .robust import outliers
from .schur import minimise

REVOLUTE, PRISMATIC = "revolute", "prismatic"


@dataclass(frozen=True, eq=False)
class AxisFit:
    """A joint axis line estimated from one sweep, with its evidence.

    Attributes
    ----------
    joint : int
        0-based joint index.
    kind : str
    direction : ndarray, shape (3,)
        Unit direction, oriented by the right-hand rule from the sense of the readings.
    point : ndarray, shape (3,)
        A point of the line (for a prismatic joint: the mean position of the first marker).
    markers : tuple of str
        Markers used.
    samples : int
        Marker samples used (a marker in a frame is one sample).
    arc : float
        Angle swept (rad, revolute) or travel (m, prismatic).
    rms : float
        RMS of the 3D residuals of the model fitted to the samples, m.
    method : str
    plane : ndarray, shape (3, 3)
        The PCA frame (columns: two in-plane directions, then the normal).
    circles : dict
        Per marker, the circle fitted in the PCA plane (thesis method) or the circle of the
        fused model expressed in that plane.
    covariance : ndarray, shape (4, 4) or None
        Covariance of the line: offsets of the point along ``basis[0]``, ``basis[1]`` (m) and
        tilts of the direction towards them (rad).
    basis : ndarray, shape (2, 3)
    angles : ndarray, shape (n_frames,) or None
        Joint motion per frame from the first frame (rad or m); NaN where no marker was seen.
    radii, heights : dict
        Per marker, distance from the line and position along it (fused fit).
    warnings : tuple of str
    rejected : ndarray of bool, shape (n_frames, n_markers) or None
        Samples left out as outliers (their residual is beyond what the fit's noise explains;
        see :mod:`calibrate.estimation.robust`); None for fits that do not reject.
    sigma : float or None
        Per-coordinate noise the fit's residuals imply (their sum of squares over the degrees of
        freedom: 3 per sample less the parameters and the per-frame angles), m; None for the
        thesis method.
    """

    joint: int
    kind: str
    direction: np.ndarray
    point: np.ndarray
    markers: tuple[str, ...]
    samples: int
    arc: float
    rms: float
    method: str
    plane: np.ndarray
    circles: dict = field(default_factory=dict)
    covariance: np.ndarray | None = None
    basis: np.ndarray | None = None
    angles: np.ndarray | None = None
    radii: dict = field(default_factory=dict)
    heights: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    rejected: np.ndarray | None = None
    sigma: float | None = None


# ---------------------------------------------------------------------------------------------
# PCA

def pca_frame(paths: np.ndarray) -> np.ndarray:
    """Principal directions of mean-centred marker paths stacked (eq. 5.6-5.7).

    Parameters
    ----------
    paths : ndarray, shape (n_frames, n_markers, 3)
        NaN samples are dropped per marker.

    Returns
    -------
    ndarray, shape (3, 3)
        A rotation whose columns are the directions of decreasing variance.
    """
    centred = []
    for m in range(paths.shape[1]):
        valid = paths[:, m][np.isfinite(paths[:, m]).all(axis=1)]
        if len(valid):
            centred.append(valid - valid.mean(axis=0))
    stacked = np.concatenate(centred)
    if len(stacked) < 3:
        raise FitError("too few samples for PCA")
    _, _, vt = np.linalg.svd(stacked, full_matrices=False)
    frame = vt.T.copy()
    if np.linalg.det(frame) < 0:
        frame[:, 2] *= -1
    return frame


def _orient_sign(angles_or_travel: float, start: float, end: float) -> float:
    """+1 when the measured motion has the sense of the readings, -1 otherwise."""
    commanded = end - start
    if commanded == 0 or angles_or_travel == 0:
        return 1.0
    return 1.0 if np.sign(angles_or_travel) == np.sign(commanded) else -1.0


def shared_angles(psi: np.ndarray, mask: np.ndarray, weights: np.ndarray,
                  reference: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One rotation angle per frame shared by markers seen at phase angles ``psi`` about one axis.

    Parameters
    ----------
    psi : ndarray, shape (T, M)
        Each marker's angle about the axis in each frame, rad (any value where not ``mask``).
    mask : ndarray of bool, shape (T, M)
    weights : ndarray, shape (M,)
        Each marker's weight (its radius: far markers tell the angle best).
    reference : ndarray, shape (T,), optional
        The joint's readings (rad): the angles are unwrapped to the whole turn nearest to them
        (stops more than half a turn apart, continuous joints), not frame to frame.

    Returns
    -------
    theta : ndarray, shape (T,)
        Unwrapped angle of each frame (NaN where no marker is seen), 0 at the first seen frame.
    phase : ndarray, shape (M,)
        Each marker's phase (psi = theta + phase + noise), relative to the most-seen marker.

    Every marker's phase comes from the frames it shares with the most-seen marker (or, without
    any, from the difference of circular means), then the angles and phases are refined in turn,
    so a marker missing from the first frames, or anywhere, carries no offset into the angles.
    """
    return _shared_angles(np.where(mask, np.exp(1j * np.where(mask, psi, 0.0)), 0.0), mask, weights, reference)


def _shared_angles(z: np.ndarray, mask: np.ndarray, weights: np.ndarray,
                   reference: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`shared_angles` from the samples' unit phasors ``z`` = exp(i psi) (T, M), 0 where not ``mask``."""
    T, M = mask.shape
    most = int(np.argmax(mask.sum(axis=0)))
    phase = np.zeros(M)
    for m in range(M):
        both = mask[:, most] & mask[:, m]
        if both.any():
            phase[m] = np.angle((z[both, m] * np.conj(z[both, most])).sum())
        elif mask[:, m].any():
            phase[m] = np.angle(z[mask[:, m], m].sum()) - np.angle(z[mask[:, most], most].sum())
    seen = mask.any(axis=1)
    theta = np.full(T, np.nan)
    for _ in range(3):
        total = (np.asarray(weights, dtype=float)[None, :] * z * np.exp(-1j * phase)[None, :]).sum(axis=1)
        theta = np.where(seen, np.angle(total), np.nan)
        rotated = z * np.exp(-1j * np.where(seen, theta, 0.0))[:, None]
        phase = np.angle(rotated.sum(axis=0))
        phase = np.where(mask.any(axis=0), phase - phase[most], 0.0)
    unwrapped = np.full(T, np.nan)
    if seen.any():
        if reference is None:
            values = np.unwrap(theta[seen])
        else:
            relative = np.asarray(reference, dtype=float)[seen] - float(np.asarray(reference)[seen][0])
            offset = float(np.angle(np.exp(1j * (theta[seen] - relative)).mean()))
            values = relative + offset + np.angle(np.exp(1j * (theta[seen] - relative - offset)))
        unwrapped[seen] = values - values[0]
        phase = np.angle(np.exp(1j * (phase + values[0])))
    return unwrapped, phase


def _sensed(theta: np.ndarray, readings: np.ndarray) -> np.ndarray:
    """The readings (from their first) with the sense of the angles ``theta`` (T,), to unwrap them onto.

    The readings decide whole turns. The angles about a direction follow them, or their negative
    when the direction points against the joint's sense (a PCA normal's sign is arbitrary): the sign
    under which the angles less the readings stay one constant (the longer mean resultant over the
    frames with an angle) is the one to unwrap with. Unwrapped onto the wrong sign, the angles less
    the readings sweep twice the arc and gain a turn where they cross half a turn from their mean.
    """
    relative = np.asarray(readings, dtype=float) - float(readings[0])
    seen = np.isfinite(theta)
    resultant = [abs(np.exp(1j * (theta[seen] - sign * relative[seen])).mean()) for sign in (1.0, -1.0)]
    return relative if resultant[0] >= resultant[1] else -relative


def _additive(y: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares of the two-way model y[t, m] = a[m] + s[t] over the ``mask`` cells (gauge: mean of a = 0).

    The frames are eliminated (each frame's s is the mean of its cells less their a), leaving an
    M x M system for the markers; frames without a cell get s = 0.
    """
    w = mask.astype(float)
    n_t = w.sum(axis=1)
    inv_t = np.where(n_t > 0, 1.0 / np.maximum(n_t, 1.0), 0.0)
    yw = np.where(mask, y, 0.0)
    matrix = np.diag(w.sum(axis=0)) - (w * inv_t[:, None]).T @ w
    rhs = yw.sum(axis=0) - (w * inv_t[:, None]).T @ yw.sum(axis=1)
    M = len(rhs)
    a = np.linalg.lstsq(np.vstack([matrix, np.ones((1, M))]), np.r_[rhs, 0.0], rcond=None)[0]
    s = inv_t * (yw - w * a[None, :]).sum(axis=1)
    return a, s


def _prismatic_fit(joint, paths, labels, start, end, method, *, robust: bool) -> AxisFit:
    """All markers slide along one direction by one travel per frame: p_m(t) = c_m + s(t) v.

    For a given direction the model is linear: each marker's offset across the direction is its
    mean, and along it the travel of every frame and each marker's offset form a two-way additive
    model solved exactly (:func:`_additive`); the direction then follows from the regression of
    the markers on the travel, a few rounds until it stands. Missing samples drop out per marker,
    and with ``robust`` outliers too.
    """
    mask0 = np.isfinite(paths).all(axis=2)
    observed = np.where(mask0[..., None], paths, 0.0)
    frame = pca_frame(paths)
    direction = frame[:, 0]
    mask = mask0.copy()
    rejected = np.zeros_like(mask0)

    def solve(direction, mask):
        counts = np.maximum(mask.sum(axis=0), 1)
        along = observed @ direction
        offset, travel = _additive(along, mask)
        across = observed - along[..., None] * direction
        centre = (across * mask[..., None]).sum(axis=0) / counts[:, None] + offset[:, None] * direction
        return centre, travel

    for _ in range(6):
        for _ in range(20):
            centre, travel = solve(direction, mask)
            weight = travel[:, None] * mask
            new = ((observed - centre) * weight[..., None]).sum(axis=(0, 1))
            if not np.linalg.norm(new) > 0:
                break
            new = new / np.linalg.norm(new)
            new = new if new @ direction >= 0 else -new
            change = np.linalg.norm(new - direction)
            direction = new
            if change < 1e-14:
                break
        centre, travel = solve(direction, mask)
        residual = np.where(mask0[..., None], observed - centre - travel[:, None, None] * direction, 0.0)
        if not robust:
            break
        found = outliers(residual, mask0)
        if np.array_equal(found, rejected):
            break
        rejected, mask = found, mask0 & ~found
    frames_seen = mask.any(axis=1)
    if frames_seen.sum() < 2:
        raise FitError(f"fewer than 2 frames show a moving marker ({int(frames_seen.sum())})")
    first = np.flatnonzero(frames_seen)[0]
    travel = np.where(frames_seen, travel - travel[first], np.nan)
    seen_travel = travel[frames_seen]
    total = float(seen_travel[-1] - seen_travel[0])
    sign = _orient_sign(total, start, end)
    direction = sign * direction
    used = residual[mask]
    _finite(f"the prismatic fit of joint {joint + 1}", direction, total, used)
    return AxisFit(joint=joint, kind=PRISMATIC, direction=direction, point=centre[int(np.argmax(mask.sum(axis=0)))],
                   markers=tuple(labels), samples=int(mask.sum()), arc=abs(total),
                   rms=float(np.sqrt((used ** 2).sum(axis=1).mean())) if used.size else 0.0,
                   method=method, plane=frame, basis=orthonormal_basis(direction), angles=sign * travel,
                   rejected=rejected if robust else None,
                   sigma=math.sqrt(float((used ** 2).sum()) / max(3 * used.shape[0] - 2 - 3 * paths.shape[1]
                                                                    - int(frames_seen.sum()), 1)))


def _finite(where: str, *values) -> None:
    """An internal error, naming where, when a fit produced a non-finite number."""
    for value in values:
        if not np.all(np.isfinite(value)):
            raise FitError(f"internal error: {where} produced a non-finite value; please report this with the capture")


# ---------------------------------------------------------------------------------------------
# the seed thesis' method

def fit_axis_thesis(joint: int, kind: str, paths: np.ndarray, labels, start: float, end: float,
                    circle_method: str = "kasa", *, readings: np.ndarray | None = None) -> AxisFit:
    """The seed's procedure: PCA, a circle per marker, the centre with the lowest residual (eq. 5.13).

    The seed's captures were complete; here a missing sample drops out of its own marker's PCA
    and circle only, never the whole frame (a frame still informs the other markers' circles), and
    only markers seen over at least 90 % of the arc compete for the lowest residual. No outliers
    are rejected: this is the baseline every improvement is measured against. ``readings``
    (n_frames,), rad, decide the whole turns between frames.

    Parameters
    ----------
    joint : int
        0-based joint index.
    kind : str
        ``"revolute"`` or ``"prismatic"``.
    paths : ndarray, shape (n_frames, n_markers, 3)
        Paths of the moving markers, capture frame, m.
    labels : sequence of str
    start, end : float
        Readings at the first and last frame (their difference gives the sense of motion).
    circle_method : str
        Kasa for the seed; another name measures that fit on its own.
    """
    labels = tuple(labels)
    mask = np.isfinite(paths).all(axis=2)
    if mask.any(axis=1).sum() < 3:
        raise FitError(f"fewer than 3 frames show a moving marker ({int(mask.any(axis=1).sum())})")
    method = "thesis" if circle_method == "kasa" else f"thesis-{circle_method}"
    if kind == PRISMATIC:
        return _prismatic_fit(joint, paths, labels, start, end, method, robust=False)
    frame = pca_frame(paths)
    circles, centres3d, usable = {}, {}, []
    psi = np.zeros(mask.shape)
    for m, label in enumerate(labels):
        if mask[:, m].sum() < 3:
            continue
        in_plane = paths[mask[:, m], m] @ frame
        circle = fit_circle(in_plane[:, :2], circle_method)
        circles[label] = circle
        centres3d[m] = frame @ np.append(circle.center, in_plane[:, 2].mean())
        xy = in_plane[:, :2] - circle.center
        psi[mask[:, m], m] = np.arctan2(xy[:, 1], xy[:, 0])
        usable.append(m)
    if not usable:
        raise FitError("no moving marker is seen in 3 frames or more")
    keep = np.zeros(len(labels), dtype=bool)
    keep[usable] = True
    radii = np.array([circles[labels[m]].radius if keep[m] else 0.0 for m in range(len(labels))])
    theta, _ = shared_angles(psi, mask & keep, radii)
    if readings is not None:        # the PCA normal may point against the readings' sense
        theta, _ = shared_angles(psi, mask & keep, radii, reference=_sensed(theta, readings))
    seen = theta[np.isfinite(theta)]
    turn = float(seen[-1] - seen[0]) if seen.size else 0.0
    # eq. 5.13 compares circles fitted to the same frames; with missing samples only the markers seen
    # over (nearly) the whole arc compete, so that an arc cut short by an occlusion is not preferred
    span = np.ptp(seen) if seen.size else 0.0
    whole = [m for m in usable if np.ptp(theta[mask[:, m] & np.isfinite(theta)]) >= 0.9 * span]
    best = min(whole or usable, key=lambda m: circles[labels[m]].mse)
    _finite(f"the thesis fit of joint {joint + 1}", frame, turn, centres3d[best])
    sign = _orient_sign(turn, start, end)
    direction = sign * frame[:, 2]
    rms = math.sqrt(np.mean([circles[labels[m]].mse for m in usable]))
    return AxisFit(joint=joint, kind=REVOLUTE, direction=direction, point=centres3d[best],
                   markers=tuple(labels[m] for m in usable), samples=int(mask[:, usable].sum()), arc=abs(turn), rms=rms,
                   method=method, plane=frame, circles=circles, basis=orthonormal_basis(direction),
                   radii={labels[m]: circles[labels[m]].radius for m in usable})


# ---------------------------------------------------------------------------------------------
# the fused maximum-likelihood fit

def _hyper_centres(x: np.ndarray, y: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every marker's Hyper circle at once: centres (M, 2) and radii (M,) of points (x, y) (T, M) where ``weight`` is 1.

    The moments of :func:`~calibrate.estimation.circle.fit_hyper`, marker by marker as columns,
    each solved by :func:`~calibrate.estimation.circle.algebraic_circle`.
    """
    ones = np.ones(len(weight))
    count = ones @ weight
    for n in count:
        if n < 3:
            raise FitError(f"a circle needs at least 3 valid samples, found {int(n)}")
    mean_x, mean_y = (ones @ (x * weight)) / count, (ones @ (y * weight)) / count
    dx, dy = (x - mean_x) * weight, (y - mean_y) * weight
    z = dx * dx + dy * dy
    scale = np.sqrt((ones @ z) / count)
    if not (scale > 0).all():
        raise FitError("hyper fit failed: all samples coincide")
    dx, dy, z = dx / scale, dy / scale, z / scale ** 2                  # well-conditioned moments
    zz, zx, zy, zs, xx, xy, xs, yy, ys = (ones @ value / count for value in
                                          (z * z, z * dx, z * dy, z, dx * dx, dx * dy, dx, dy * dy, dy))
    centres, radii = np.empty((len(count), 2)), np.empty(len(count))
    for m in range(len(count)):
        moments = np.array([[zz[m], zx[m], zy[m], zs[m]], [zx[m], xx[m], xy[m], xs[m]],
                            [zy[m], xy[m], yy[m], ys[m]], [zs[m], xs[m], ys[m], 1.0]])
        centre, radius = algebraic_circle(moments, zs[m], "hyper")
        centres[m], radii[m] = centre * scale[m] + [mean_x[m], mean_y[m]], radius * scale[m]
    return centres, radii


def _seed(observed: np.ndarray, mask: np.ndarray, direction: np.ndarray, readings=None) -> SweepState:
    """The fused fit's start: Hyper circles of every marker about ``direction``, their weighted
    centre, and the per-frame angles and phases of :func:`shared_angles` (missing samples drop out)."""
    v = direction
    u, w = orthonormal_basis(v)
    local = np.stack([observed @ u, observed @ w, observed @ v])          # (3, T, M)
    weight = mask.astype(float)
    count = weight.sum(axis=0)
    centres, radii = _hyper_centres(local[0], local[1], weight)
    centre2 = np.average(centres, axis=0, weights=count * radii ** 2)
    heights = (local[2] * weight).sum(axis=0) / count
    point = centre2[0] * u + centre2[1] * w + heights.mean() * v
    x, y = local[0] - centre2[0], local[1] - centre2[1]
    distance = np.sqrt(x * x + y * y)
    radius = (distance * weight).sum(axis=0) / count
    # each sample's phasor exp(i psi), psi its angle about the centre (0 at the centre, as arctan2 has it)
    z = np.where(mask & (distance > 0), (x + 1j * y) / np.where(distance > 0, distance, 1.0), mask.astype(float))
    theta, phase = _shared_angles(z, mask, radius)
    if readings is not None:
        theta, _ = _shared_angles(z, mask, radius, reference=_sensed(theta, readings))
    # the model's gauge: marker 0 has phase 0; every frame is seen (frames without a marker were dropped)
    theta = theta + phase[0]
    phase = np.angle(np.exp(1j * (phase - phase[0])))
    return SweepState(u=u, w=w, v=v, point=point, radius=radius, height=heights - heights.mean(), phase=phase,
                      theta=theta)


def fit_axis_fused(joint: int, kind: str, paths: np.ndarray, labels, start: float, end: float,
                   *, max_iterations: int = 100, robust: bool = True, readings: np.ndarray | None = None) -> AxisFit:
    """Maximum-likelihood fit of one rigid rotation shared by all moving markers.

    Parameters are as for :func:`fit_axis_thesis`. Missing samples are dropped per marker; a
    frame that shows no marker carries no angle (NaN in ``angles``). With ``robust``, samples whose
    residual is beyond :data:`calibrate.estimation.robust.THRESHOLD` robust sigmas are left out and
    the fit repeated from where it stood, until the set of outliers no longer changes (at most six
    rounds; a sample may come back); they are listed in ``AxisFit.rejected``. ``readings`` (n_frames,),
    rad, decide the whole turns between frames (stops half a turn apart, continuous joints).
    """
    labels = tuple(labels)
    mask_all = np.isfinite(paths).all(axis=2)
    if kind == PRISMATIC:
        return _prismatic_fit(joint, paths, labels, start, end, "fused", robust=robust)
    seen = mask_all.any(axis=1)
    if seen.sum() < 3:
        raise FitError(f"fewer than 3 frames show a moving marker ({int(seen.sum())})")
    observed = np.where(mask_all[..., None], paths, 0.0)
    observed = observed if seen.all() else observed[seen]
    finite = mask_all[seen]
    state = _seed(observed, finite, pca_frame(paths)[:, 2], None if readings is None else np.asarray(readings)[seen])

    def converged(before, after, dg):
        return before - after <= 1e-14 * max(before, 1e-300) or np.abs(dg).max() < 1e-15

    mask, rejected = finite, np.zeros_like(finite)
    for _ in range(6):
        weight = mask.astype(float)

        def evaluate(state, weight=weight):
            residual = residuals(state, observed, weight)
            flat = residual.ravel()
            return float(flat @ flat), residual

        state, cost, residual, *_ = minimise(state, evaluate, lambda state, residual, weight=weight: local_normal_equations(
            state, weight, residual), moved, converged=converged, damping=1e-6, tries=30, max_iterations=max_iterations)
        if not robust:
            break
        judged = residual if mask is finite else residuals(state, observed, finite.astype(float))   # all finite samples
        found = outliers(np.moveaxis(judged, 0, -1), finite)
        if np.array_equal(found, rejected):
            break
        rejected, mask = found, finite & ~found
    schur = local_normal_equations(state, mask.astype(float), residual).schur
    n_samples = int(mask.sum())
    dof = max(3 * n_samples - (schur.shape[0] + int(mask.any(axis=1).sum())), 1)
    variance = cost / dof
    try:
        covariance = variance * np.linalg.inv(schur)[:4, :4]
    except np.linalg.LinAlgError:
        covariance = None
    informed = mask.any(axis=1)                      # frames with an inlier sample carry an angle
    theta = np.where(informed, state.theta, np.nan)
    known = theta[informed]
    turn = float(known[-1] - known[0])
    _finite(f"the fused fit of joint {joint + 1}", state.v, state.point, turn, known, cost)
    # orientation: the angle must grow in the sense of the readings; flipping v -> -v with the
    # basis (u, w) -> (u, -w) maps the line's parameters (offsets along u, w; tilts towards u, w)
    # to (offset u, -offset w, -tilt u, tilt w)
    sign = _orient_sign(turn, start, end)
    direction, basis = sign * state.v, np.stack([state.u, sign * state.w])
    centroid = mask.ravel().astype(float) @ observed.reshape(-1, 3) / n_samples
    along = float((centroid - state.point) @ state.v)
    point = state.point + along * state.v
    if covariance is not None:
        # the line's offsets are those at the fitted point; the point reported lies ``along`` further on the axis,
        # where a tilt a moves the line by along * a: carry the offsets' covariance there
        carry = np.eye(4)
        carry[0, 2] = carry[1, 3] = along
        covariance = carry @ covariance @ carry.T
    if sign < 0 and covariance is not None:
        flip = np.diag([1.0, -1.0, -1.0, 1.0])
        covariance = flip @ covariance @ flip
    angles = np.full(paths.shape[0], np.nan)
    angles[seen] = sign * (theta - known[0])
    plane = np.column_stack([state.u, sign * state.w, direction])
    circles = {}
    in_plane_centre = (state.point @ plane)[:2]
    per_marker = np.sqrt((residual ** 2).sum(axis=0))
    for m, label in enumerate(labels):
        circles[label] = CircleFit(center=in_plane_centre, radius=float(state.radius[m]),
                                   residuals=per_marker[mask[:, m], m], n_used=int(mask[:, m].sum()), method="fused")
    full_rejected = np.zeros(mask_all.shape, dtype=bool)
    full_rejected[seen] = rejected
    return AxisFit(joint=joint, kind=REVOLUTE, direction=direction, point=point, markers=labels, samples=n_samples,
                   arc=abs(turn), rms=math.sqrt(cost / max(n_samples, 1)), method="fused", plane=plane, circles=circles,
                   covariance=covariance, basis=basis, angles=angles,
                   radii={label: float(r) for label, r in zip(labels, state.radius)},
                   heights={label: float((state.point + h * state.v - point) @ state.v)
                            for label, h in zip(labels, state.height)},
                   rejected=full_rejected if robust else None, sigma=math.sqrt(variance))


def angles_about_line(paths: np.ndarray, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Per-frame angle turned about a line since the first frame, from all markers together.

    Parameters
    ----------
    paths : ndarray, shape (n_frames, n_markers, 3)
    point, direction : ndarray, shape (3,)
        The line; angles are right-handed about ``direction``.

    Returns
    -------
    ndarray, shape (n_frames,)
        Unwrapped angles (rad), 0 at the first frame that shows a marker, NaN in frames that show
        none (:func:`shared_angles`: a marker first seen late carries no offset).
    """
    u, w = orthonormal_basis(direction)
    rel = paths - point
    x, y = rel @ u, rel @ w
    mask = np.isfinite(x) & np.isfinite(y)
    radius = np.array([np.hypot(x[mask[:, m], m], y[mask[:, m], m]).mean() if mask[:, m].any() else 0.0
                       for m in range(paths.shape[1])])
    theta, _ = shared_angles(np.arctan2(np.where(mask, y, 0.0), np.where(mask, x, 1.0)), mask, radius)
    return theta
