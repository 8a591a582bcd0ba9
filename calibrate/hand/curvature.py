"""The second-order (incidental-parameter) bias of the joint hand fit, and its correction.

The joint fit (:mod:`calibrate.hand.fit`) estimates, besides the hand's global parameters beta
(each finger's 15, the sensor curves), the per-frame unknowns theta_t (the dorsum pose and every
finger's angles) by least squares. The theta_t grow with the frames (incidental parameters), and
the marker model bends in them: the projection of a noisy frame onto the model's manifold of that
frame is displaced, on average, by

    h_t = sum_ij (d^2 f_t / d theta_i d theta_j) C_t,ij,        C_t = (J_t^T J_t)^-1

(J_t = d f_t / d theta_t, unit noise). Expanding the profile score to second order in the noise
gives its expectation per frame, ``(1/2) sigma^2 K_t^T Q_t h_t`` (K_t = d f_t / d beta, Q_t the
projection off J_t's columns): it does not shrink with the frames, so the maximum-likelihood beta
is biased by ``-(1/2) sigma^2 H^-1 sum_t K_t^T Q_t h_t`` (H the Schur complement) whatever the
length of the session (Neyman-Scott). For one circle fitted with known centre this is the known
``+sigma^2 / (2 r)`` of the geometric fit's radius. The correction subtracts it: a Gauss-Newton
step of the global parameters, with the per-frame ones eliminated, towards data displaced by
``(1/2) sigma^2 h_t``. What remains is of order sigma^4 (and the 1/F of any finite sample).

Here the derivatives are analytic: for the dorsum pose (a small rotation omega about the capture
axes, a translation) and a finger's revolute joints (joint i about the axis z_i through o_i),
with v the marker about the pose's origin, J_j the marker's derivative by angle j (in w),

    omega-omega:  C_ww v - tr(C_ww) v
    omega-theta:  2 sum_a e_a x (R J C_theta,w)[:, a]
    theta-theta:  R sum_ij C_ij p_ij,    p_ij = z_i x (z_j x (p - o_j))  (i <= j)

and the translation enters linearly. The glove's rows are linear in the angles and add nothing.
"""

from __future__ import annotations

import numpy as np

from ..estimation.schur import psd_pinv
from .finger import cross
from .model import MARKER_LINKS, finger_frames


def _axial(matrix: np.ndarray) -> np.ndarray:
    """sum_a e_a x M[:, a] for matrices (..., 3, 3): (M[2,1]-M[1,2], M[0,2]-M[2,0], M[1,0]-M[0,1])."""
    return np.stack([matrix[..., 2, 1] - matrix[..., 1, 2], matrix[..., 0, 2] - matrix[..., 2, 0],
                     matrix[..., 1, 0] - matrix[..., 0, 1]], axis=-1)


def pose_curvature(lever: np.ndarray, rotation_covariance: np.ndarray) -> np.ndarray:
    """The rotation part of h for points ``lever`` (F, m, 3) about the pose origin, with the
    rotation block (F, 3, 3) of C: ``C v - tr(C) v``, shape (F, m, 3)."""
    trace = np.trace(rotation_covariance, axis1=1, axis2=2)
    return np.matmul(lever, rotation_covariance.transpose(0, 2, 1)) - trace[:, None, None] * lever


def finger_curvature(base, lengths, markers, angles, rotation, covariance) -> np.ndarray:
    """h (F, 3, 3) of a finger's three markers in the capture frame.

    Parameters
    ----------
    base, lengths, markers : the finger (as :class:`calibrate.hand.model.Finger`), m.
    angles : ndarray, shape (F, 4)
        theta1..theta4, rad.
    rotation : ndarray, shape (F, 3, 3)
        The rotation of the dorsum pose T^b_w per frame (its translation enters linearly).
    covariance : ndarray, shape (F, 10, 10)
        C of the frame's dorsum pose (rotation 3, translation 3) and the finger's four angles, for
        unit noise (m^-2 rad^2 and so on).
    """
    frames = finger_frames(base, lengths, angles)                              # (F, 5, 4, 4)
    linked = frames[:, list(MARKER_LINKS)]
    points = np.matmul(linked[..., :3, :3], markers[..., None])[..., 0] + linked[..., :3, 3]   # (F, 3, 3) in w
    axes, pivots = frames[:, :4, :3, 2], frames[:, :4, :3, 3]                  # joint i+1 about z of frame i
    c_ww, c_tw, c_tt = covariance[:, :3, :3], covariance[:, 6:, :3], covariance[:, 6:, 6:]
    out = np.zeros_like(points)
    for m, link in enumerate(MARKER_LINKS):
        p = points[:, m]
        joints = range(link)     # the joints that move this marker
        derivative = {j: cross(axes[:, j], p - pivots[:, j]) for j in joints}
        within = np.zeros_like(p)
        for i in joints:
            for j in joints:
                if i <= j:
                    weight = c_tt[:, i, j] * (1.0 if i == j else 2.0)
                    within += weight[:, None] * cross(axes[:, i], derivative[j])
        jacobian = np.zeros((len(p), 3, 4))
        for j in joints:
            jacobian[:, :, j] = derivative[j]
        turned = np.matmul(rotation, jacobian)                                 # R J, (F, 3, 4)
        lever = np.matmul(rotation, p[..., None])[..., 0]                      # v = R p
        out[:, m] = (np.matmul(rotation, within[..., None])[..., 0]
                     + pose_curvature(lever[:, None], c_ww)[:, 0]
                     + 2.0 * _axial(np.matmul(turned, c_tw)))
    return out


def debiased(state, d, variance: float, displacement, linearise, apply, evaluate):
    """The fit's state moved by its bias correction, and the residual there.

    ``d`` (F, L, L): the per-frame blocks of the normal equations at the optimum (unit noise);
    ``variance``: the noise variance per (whitened) residual, m^2; ``displacement(state, C)``:
    h (F, R) in the residual's layout for the per-frame covariances C (F, L, L); ``linearise``,
    ``apply``, ``evaluate``: the fit's own (see :func:`calibrate.estimation.schur.levenberg_marquardt`).
    """
    covariance = psd_pinv(d)
    system = linearise(state, displacement(state, covariance))
    dg, dl = system.step(0.0)
    state = apply(state, 0.5 * variance * dg, 0.5 * variance * dl)
    return state, evaluate(state)[1]
