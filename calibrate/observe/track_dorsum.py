"""The dorsum pose of every frame of a trial, from the three dorsum markers filtered (and smoothed).

Each dorsum marker l, r, u is tracked in the capture frame by a linear Kalman filter per
coordinate: position and velocity, the velocity an Ornstein-Uhlenbeck process (time constant
``tau``; see :func:`~calibrate.observe.track_filter.iou_transition`), the marker noise as measured.
A missing marker is predicted. The pose T^b_w of each frame is then the weighted rigid fit of the
calibrated dorsum shape (``hand.json``) to the three filtered positions (weights: their inverse
variances), with its covariance from the fit. Everything but the filter's recursion (three
markers, closed-form 2x2 updates) is vectorised over the frames.

The process intensity (m^2/s^3) is chosen by maximum likelihood over a grid: every candidate runs
in the same pass and the one whose innovations are most likely is kept. ``smooth``: the
Rauch-Tung-Striebel smoother on the same filters before the fit.

The filters ignore the rigidity of the three markers (a missing one follows its own motion, not
the other two's); frames with fewer than three markers seen are flagged by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .track_filter import iou_transition

#: the process intensities the likelihood chooses from, m^2/s^3
INTENSITY_GRID = (0.01, 0.04, 0.16, 0.64, 2.56, 10.24, 40.96)
#: the velocity's prior variance at a marker's first sample, (m/s)^2
START_VELOCITY_VARIANCE = 0.5 ** 2


@dataclass(frozen=True, eq=False)
class DorsumTrack:
    """The dorsum pose per frame and its evidence.

    Attributes
    ----------
    poses : ndarray, shape (F, 4, 4)
        T^b_w, m; NaN before every dorsum marker has been seen once.
    covariance : ndarray, shape (F, 6, 6)
        Of the pose's errors (dphi: rotation about the w axes, rad; do: origin in the capture frame, m),
        T = T_hat (Exp(dphi), do).
    seen : ndarray of int, shape (F,)
        Dorsum markers seen in each frame (fewer than 3: the pose is partly or wholly predicted).
    intensity : float
        The process intensity chosen, m^2/s^3.
    nis : float
        Mean squared normalised innovation per measured coordinate (1 for an honest noise model).
    smoothed : bool
    """

    poses: np.ndarray
    covariance: np.ndarray
    seen: np.ndarray
    intensity: float
    nis: float
    smoothed: bool = False


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def _filter(samples: np.ndarray, sigma: float, dt: float, tau: float, grid: np.ndarray) -> dict:
    """Per candidate intensity (K), marker (3) and coordinate: the filtered and predicted position and
    velocity ``x``, ``xp`` (F, K, 3, 2, 3) with their covariance (shared by the coordinates of a
    marker) ``p``, ``pp`` (F, K, 3, 2, 2); NaN before a marker's first sample; each candidate's
    log-likelihood and mean squared normalised innovation.

    The loop keeps ``Z = [P | x]`` (K, 3, 2, 5) per marker: one product pair predicts both, and
    the update ``Z -= g [P_0. | x_0 - y]`` (gain g = P_.0 / (P_00 + sigma^2)) corrects both.
    """
    n_frames = len(samples)
    transition, unit = iou_transition(tau, dt)
    k = len(grid)
    seen = np.isfinite(samples).all(axis=2)                                 # (F, 3)
    firsts = {int(t): seen[t] & ~seen[:t].any(axis=0) for t in np.unique(seen.argmax(axis=0)[seen.any(axis=0)])}
    target = np.zeros((n_frames, 3, 1, 5))
    target[..., 0, 2:] = np.nan_to_num(samples)                           # [0, 0 | y]
    gate = seen[:, None, :, None, None].astype(float)                      # no gain where a marker is missing
    variance = sigma ** 2
    right = np.eye(5)
    right[:2, :2] = transition.T
    q = np.zeros((k, 1, 2, 5))
    q[..., :2] = grid[:, None, None, None] * unit
    prior = np.zeros((3, 2, 5))
    prior[:, :, :2] = [[variance, 0.0], [0.0, START_VELOCITY_VARIANCE]]
    z = np.zeros((k, 3, 2, 5))
    predicted = np.full((n_frames, k, 3, 2, 5), np.nan)
    filtered = np.full((n_frames, k, 3, 2, 5), np.nan)
    for t in range(n_frames):
        z = transition @ (z @ right) + q
        if t in firsts:   # a marker's first sample: its prior is that sample, at rest
            new = firsts[t]
            z[:, new] = prior[new]
            z[:, new, 0, 2:] = samples[t, new]
            predicted[t] = z
            filtered[t] = z
            continue
        predicted[t] = z
        gain = z[..., :, :1] / (z[..., :1, :1] + variance) * gate[t]       # (K, 3, 2, 1)
        z = z - gain * (z[..., :1, :] - target[t])
        filtered[t] = z
    unstarted = np.cumsum(seen, axis=0) == 0                               # (F, 3)
    mask = np.broadcast_to(unstarted[:, None, :, None, None], predicted.shape)
    predicted[mask], filtered[mask] = np.nan, np.nan
    # the likelihood, from the predictions: innovation y - x0 with variance P00 + sigma^2 per coordinate
    fresh = np.zeros_like(seen)
    for t, new in firsts.items():
        fresh[t] = new
    used = seen & ~fresh & ~unstarted                                      # (F, 3)
    s = predicted[..., 0, 0] + variance                                    # (F, K, 3)
    innovation = samples[:, None] - predicted[..., 0, 2:]                  # (F, K, 3, 3)
    normalised = np.where(used[:, None], (innovation ** 2).sum(axis=3) / np.where(used[:, None], s, 1.0), 0.0)
    log_s = np.where(used[:, None], 3 * np.log(np.where(used[:, None], s, 1.0)), 0.0)
    loglik = -0.5 * (log_s + normalised).sum(axis=(0, 2))
    dof = 3 * int(used.sum())
    return {"x": filtered[..., 2:], "p": filtered[..., :2], "xp": predicted[..., 2:], "pp": predicted[..., :2],
            "loglik": loglik, "nis": normalised.sum(axis=(0, 2)) / max(dof, 1), "transition": transition}


def _smooth(run: dict, index: int) -> tuple[np.ndarray, np.ndarray]:
    """RTS smoothing of one candidate's filters: positions (F, 3, 3) and their variances (F, 3)."""
    transition = run["transition"]
    x, p = run["x"][:, index].copy(), run["p"][:, index].copy()           # (F, 3, 2, 3), (F, 3, 2, 2)
    xp, pp = run["xp"][:, index], run["pp"][:, index]
    known = np.isfinite(p[..., 0, 0])                                       # (F, 3)
    # G_t = P_t F' Pp_(t+1)^-1 for every t at once (Pp symmetric)
    safe_pp = np.where(known[1:, :, None, None], pp[1:], np.eye(2))
    gains = np.linalg.solve(safe_pp, transition @ np.nan_to_num(p[:-1])).transpose(0, 1, 3, 2)
    for t in range(len(x) - 2, -1, -1):
        ok = known[t] & known[t + 1]
        if not ok.any():
            continue
        g = gains[t]
        new_x = x[t] + g @ (x[t + 1] - xp[t + 1])
        new_p = p[t] + g @ (p[t + 1] - pp[t + 1]) @ g.transpose(0, 2, 1)
        x[t] = np.where(ok[:, None, None], new_x, x[t])
        p[t] = np.where(ok[:, None, None], new_p, p[t])
    return x[..., 0, :], p[..., 0, 0]


def rigid_fit(shape: np.ndarray, points: np.ndarray, variances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted rigid fits of ``shape`` (3, 3) in w onto ``points`` (F, 3, 3) with per-point
    variances (F, 3): poses T^b_w (F, 4, 4) and covariances (F, 6, 6) of (dphi in w, do); NaN
    where a point is unknown."""
    n_frames = len(points)
    ok = np.isfinite(points).all(axis=(1, 2)) & np.isfinite(variances).all(axis=1)
    w = np.where(ok[:, None], 1.0 / np.where(ok[:, None], variances, 1.0), 0.0)    # (F, 3)
    total = w.sum(axis=1, keepdims=True)
    total = np.where(total > 0, total, 1.0)
    target = np.nan_to_num(points)
    cs = (w[..., None] * shape[None]).sum(axis=1) / total                  # weighted centroids
    ct = (w[..., None] * target).sum(axis=1) / total
    cross = np.einsum("fm,fmi,fmj->fij", w, shape[None] - cs[:, None], target - ct[:, None])
    u, _, vt = np.linalg.svd(cross)
    sign = np.sign(np.linalg.det(vt.transpose(0, 2, 1) @ u.transpose(0, 2, 1)))
    d = np.repeat(np.eye(3)[None], n_frames, axis=0)
    d[:, 2, 2] = sign
    rotation = vt.transpose(0, 2, 1) @ d @ u.transpose(0, 2, 1)
    poses = np.zeros((n_frames, 4, 4))
    poses[:, :3, :3] = rotation
    poses[:, :3, 3] = ct - np.einsum("fij,fj->fi", rotation, cs)
    poses[:, 3, 3] = 1.0
    # information of (dphi, do): sum_j w_j A_j' A_j, A_j = [-R [s_j]x, I]
    lever = -rotation[:, None] @ _skew(shape)[None]                        # (F, 3, 3, 3)
    a = np.concatenate([lever, np.broadcast_to(np.eye(3), lever.shape)], axis=3)   # (F, 3 markers, 3, 6)
    info = np.einsum("fm,fmki,fmkj->fij", w, a, a)
    safe = np.where(ok[:, None, None], info, np.eye(6))
    covariance = np.linalg.inv(safe)
    poses[~ok] = np.nan
    covariance[~ok] = np.nan
    return poses, covariance


def track_dorsum(samples, shape, sigma: float, dt: float, *, tau: float, intensity: float | None = None,
                 smooth: bool = False) -> DorsumTrack:
    """Filter (and with ``smooth`` smooth) the dorsum markers, then fit the dorsum pose of every frame.

    Parameters
    ----------
    samples : ndarray, shape (F, 3, 3)
        Markers l, r, u in the capture frame, m; NaN where missing.
    shape : ndarray, shape (3, 3)
        l, r, u in w, m (``hand.json``'s dorsum).
    sigma : float
        Marker noise per coordinate, m.
    dt, tau : float
        Frame period and velocity time constant, s.
    intensity : float or None
        Process intensity, m^2/s^3; None: chosen by likelihood over :data:`INTENSITY_GRID`.
    """
    samples = np.asarray(samples, dtype=float)
    grid = np.array(INTENSITY_GRID if intensity is None else (intensity,), dtype=float)
    run = _filter(samples, sigma, dt, tau, grid)
    best = int(np.argmax(run["loglik"]))
    if smooth:
        points, variances = _smooth(run, best)
    else:
        points, variances = run["x"][:, best, :, 0], run["p"][:, best, :, 0, 0]
    poses, covariance = rigid_fit(np.asarray(shape, dtype=float), points, variances)
    seen = np.isfinite(samples).all(axis=2).sum(axis=1)
    return DorsumTrack(poses=poses, covariance=covariance, seen=seen, intensity=float(grid[best]),
                       nis=float(run["nis"][best]), smoothed=smooth)
