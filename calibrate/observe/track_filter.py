"""The finger filters of ``calibrate track``: every finger of a hand at once (one batch), frame by frame.

Conventions: SI units (m, rad, s); time is the first axis of every per-frame array; ``B`` is the
batch (one element per finger, or per finger and process-noise candidate). Observations are in
each finger's DH frame 0 (the caller moves the capture there frame by frame); a missing
measurement is NaN in the observation and zero information in the weight.

Two filters (see :mod:`calibrate.observe.track` for the why):

- :func:`thesis_filter`: the seed's switching EKF of section 3.2 as written: state
  (theta1..4, rates, l1, l2, h1, h2) (eq. 3.34), the constant-velocity model of eqs. 3.39-3.41,
  measurement of m1, m2, m3 and of the glove voltages (eq. 3.43) linearised once at the
  prediction; an occluded marker's rows receive the prediction ``h(x_(k-1))`` of the previous
  estimate as a measurement, with its measurement variance times 10 and the process variance of
  its own states (l_i, h_i) times 0.1 (eqs. 3.50-3.51).
- :func:`default_filter`: an iterated EKF (Gauss-Newton on the update, repeated only while the
  step is large enough for the linearisation to matter) of (theta1..4, rates) with integrated
  Ornstein-Uhlenbeck rates; a missing marker drops its rows; the glove enters as angles through
  the calibrated curves; joint limits by projecting the estimate; the log-likelihood of the
  innovations, and everything the RTS smoother (:func:`rts_smoother`) and the innovation
  statistics need.

Speed: a frame is a few dozen numpy calls on the whole batch. :class:`FingerKinematics` uses the
planar structure of Table 3.1: after the abduction joint the three flexion axes are parallel, and
the markers and their derivatives in the plane are linear in the cosines and sines of the summed
flexion angles, so one matrix product per frame gives them all. The update solves a 4x4 system
(the measurements only see the angles: ``K r = P E' (I + L P_aa)^-1 H' W r`` with the
information ``L = H' W H``), with the weights ``W`` of every frame inverted beforehand at once.
"""

from __future__ import annotations

import numpy as np

try:   # the gufunc behind np.linalg.solve, without its Python-side checks (half its cost on 4x4 systems);
    # used only on matrices that cannot be singular: I + L P with L, P positive semi-definite, and H P H' + R with R > 0
    from numpy.linalg._umath_linalg import solve as _solve
except ImportError:  # pragma: no cover - a numpy without the private module
    _solve = np.linalg.solve

#: the seed's process covariance V (the equation after 3.49), per filter step of its Delta t,
#: for (theta1..4, rates 1..4, l1, l2, h1, h2); rad^2, (rad/s)^2, m^2
THESIS_V = np.array([5e-8, 5e-8, 1e-7, 1e-6, 5e-8, 5e-8, 1e-6, 1e-7, 5e-11, 1e-11, 1e-11, 1e-11])
#: the seed's filter step: the 240 Hz of its glove (its Delta t is the shortest sampling time), s
THESIS_STEP = 1.0 / 240.0
#: eq. 3.47: marker noise variance per coordinate, m^2
THESIS_MARKER_VARIANCE = 9e-6
#: eq. 3.48: glove voltage noise variances of joints 2, 3, 4, V^2
THESIS_VOLTAGE_VARIANCE = np.array([3.5e-5, 4.7e-5, 2.3e-5])
#: eqs. 3.50-3.51: an occluded marker's process and measurement variances are scaled by these
THESIS_OCCLUDED_V, THESIS_OCCLUDED_Q = 0.1, 10.0
#: the default filter is run again, linearised at its own filtered estimates (at most PASSES
#: times), while in some frame the linearisation's remainder at the filtered angles exceeds
#: LINEARITY times the marker noise on a seen marker coordinate
PASSES = 4
LINEARITY = 0.25
#: phi = theta @ _SUMS - _SHIFT and one cosine give (1, c1, s1, 1, c2, c3, c4, s2, s3, s4): the
#: constants and the cosines and sines of theta1 and of the summed flexion angles phi2..phi4
_SUMS = np.array([[0, 1, 1, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1, 0, 0, 1, 0, 0],
                  [0, 0, 0, 0, 0, 1, 0, 0, 1, 0], [0, 0, 0, 0, 0, 0, 1, 0, 0, 1]], dtype=float)
_SUMS[1:, 5:7] = np.array([[1, 1], [1, 1], [0, 1]])
_SUMS[1:, 8:10] = np.array([[1, 1], [1, 1], [0, 1]])
_SHIFT = np.array([0, 0, np.pi / 2, 0, 0, 0, 0, np.pi / 2, np.pi / 2, np.pi / 2])


def _bilinear(a: np.ndarray, b: np.ndarray, lengths: np.ndarray, markers: np.ndarray) -> np.ndarray:
    """Markers in frame 0 and their derivatives as a bilinear function of a = (1, c1, s1) and
    b = (1, c2, c3, c4, s2, s3, s4), the cosines and sines treated as independent (B, 81):
    points (9), d/d theta (9 x 4), d/d (l1, l2, h1, h2) (9 x 4); rows m1 x, y, z, m2 x, ...

    In frame 1 the flexion chain is planar: joint origins o_(k+1) = o_k + a_k (c_k, s_k), a
    marker at (x, y) of link k at o_k + (c_k x - s_k y, s_k x + c_k y), its sideways offset z
    along the axes; joint k turns it about o_(k-1) (o_1 = 0). Frame 1 -> frame 0 is Rz(theta1) Rx(pi/2):
    (px, py, z) -> (c1 px + s1 z, s1 px - c1 z, py).
    """
    one, c, s = b[:, :1], b[:, 1:4], b[:, 4:7]
    ox, oy = np.cumsum(lengths * c, axis=1), np.cumsum(lengths * s, axis=1)
    mx, my, z = markers[..., 0], markers[..., 1], markers[..., 2] * one
    px, py = ox + c * mx - s * my, oy + s * mx + c * my
    prev_x = np.concatenate([np.zeros_like(ox[:, :1]), ox[:, :2]], axis=1)
    prev_y = np.concatenate([np.zeros_like(oy[:, :1]), oy[:, :2]], axis=1)
    below = np.array([[m + 2 >= k for k in (2, 3, 4)] for m in range(3)], dtype=float)
    jx = -(py[:, :, None] - prev_y[:, None, :]) * below                   # (B, marker, joint 2..4)
    jy = (px[:, :, None] - prev_x[:, None, :]) * below
    sx, sy = np.zeros((len(b), 3, 4)), np.zeros((len(b), 3, 4))
    sx[:, 0, 0], sy[:, 0, 0], sx[:, 1, 1], sy[:, 1, 1] = c[:, 0], s[:, 0], c[:, 1], s[:, 1]      # l1, l2
    sx[:, 0, 2], sy[:, 0, 2], sx[:, 1, 3], sy[:, 1, 3] = -s[:, 0], c[:, 0], -s[:, 1], c[:, 1]    # h1, h2
    a0, c1, s1 = a[:, :1], a[:, 1:2], a[:, 2:3]
    points = np.stack([c1 * px + s1 * z, s1 * px - c1 * z, a0 * py], axis=2)                # (B, 3, 3)
    jac = np.zeros((len(b), 3, 3, 4))
    jac[:, :, 0, 0], jac[:, :, 1, 0] = -(s1 * px - c1 * z), c1 * px + s1 * z
    jac[:, :, 0, 1:], jac[:, :, 1, 1:], jac[:, :, 2, 1:] = c1[..., None] * jx, s1[..., None] * jx, a0[..., None] * jy
    slip = np.stack([c1[..., None] * sx, s1[..., None] * sx, a0[..., None] * sy], axis=2)   # (B, 3, 3, 4)
    return np.concatenate([points.reshape(-1, 9), jac.reshape(-1, 36), slip.reshape(-1, 36)], axis=1)


class FingerKinematics:
    """m1, m2, m3 of a batch of fingers in their DH frame 0, with derivatives, from a few numpy calls.

    Every output is bilinear in (1, c1, s1) and (1, c2..c4, s2..s4) (see :func:`_bilinear`): one
    outer product and one matrix product per call.

    Parameters
    ----------
    lengths : ndarray, shape (B, 3)
        a2, a3, a4, m.
    markers : ndarray, shape (B, 3, 3)
        m1 in frame 2, m2 in frame 3, m3 in frame 4, m.
    slip : bool
        The in-plane coordinates (l1, h1) of m1 and (l2, h2) of m2 are states (the thesis):
        ``markers`` gives their sideways offsets and m3, and calls take them.
    """

    def __init__(self, lengths, markers, *, slip: bool = False):
        lengths, markers = np.asarray(lengths, dtype=float), np.asarray(markers, dtype=float)
        batch = len(lengths)
        self.slip = slip
        columns = 81 if slip else 45

        def matrix(m):
            pairs = [(i, j) for i in range(3) for j in range(7)]
            a = np.zeros((batch * 21, 3))
            b = np.zeros((batch * 21, 7))
            for n, (i, j) in enumerate(pairs):
                a[n::21, i], b[n::21, j] = 1.0, 1.0
            out = _bilinear(a, b, np.repeat(lengths, 21, axis=0), np.repeat(m, 21, axis=0))
            return out.reshape(batch, 21, 81)[..., :columns]

        if slip:
            base = markers.copy()
            base[:, :2, :2] = 0.0
            self.k0 = matrix(base)
            units = []
            for m, c in ((0, 0), (1, 0), (0, 1), (1, 1)):                  # l1, l2, h1, h2
                one = base.copy()
                one[:, m, c] = 1.0
                units.append(matrix(one) - self.k0)
            self.k_slip = np.stack(units, axis=1).reshape(batch, 4, -1)     # (B, 4, 21 * columns)
        else:
            self.k0 = matrix(markers)

    def __call__(self, theta, slip_state=None):
        """Markers (..., B, 9) in frame 0 (m), d/d theta (..., B, 9, 4) and, with slip, d/d (l1, l2, h1, h2)
        (..., B, 9, 4), for ``theta`` (..., B, 4) (leading axes: frames, for vectorised calls)."""
        shape = theta.shape[:-1]
        trig = np.cos(theta @ _SUMS - _SHIFT)
        outer = (trig[..., 0:3, None] * trig[..., None, 3:10]).reshape(shape + (1, 21))
        k = self.k0
        if self.slip:
            k = k + (slip_state[:, None, :] @ self.k_slip).reshape(k.shape)
        out = (outer @ k)[..., 0, :]
        if not self.slip:
            return out[..., :9], out[..., 9:45].reshape(shape + (9, 4)), None
        return out[..., :9], out[..., 9:45].reshape(shape + (9, 4)), out[..., 45:81].reshape(shape + (9, 4))


def iou_transition(tau: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Transition (2, 2) and unit-intensity process covariance (2, 2) of one angle and its rate over ``dt``.

    The rate is an Ornstein-Uhlenbeck process with time constant ``tau`` (s; ``inf``: a random
    walk, the constant-velocity model): ``d rate = -rate / tau dt + dW`` with unit intensity
    (rad^2/s^3); discretised exactly (Van Loan).
    """
    a = np.array([[0.0, 1.0], [0.0, 0.0 if not np.isfinite(tau) else -1.0 / tau]])
    block = np.zeros((4, 4))                                               # [[-A, G G'], [0, A']] dt
    block[:2, :2], block[2:, 2:] = -a, a.T
    block[1, 3] = 1.0
    import scipy.linalg  # imported when needed (scipy is slow to import)

    e = scipy.linalg.expm(block * dt)
    transition = e[2:, 2:].T
    return transition, transition @ e[:2, 2:]


def joint_blocks(transition2: np.ndarray, noise2: np.ndarray, intensity) -> tuple[np.ndarray, np.ndarray]:
    """State transition (8, 8) and process covariance (B, 8, 8) of four joints, state (theta1..4, rates 1..4).

    ``intensity`` (B, 4): per element and joint, rad^2/s^3.
    """
    eye = np.eye(4)
    transition = np.block([[transition2[0, 0] * eye, transition2[0, 1] * eye],
                           [transition2[1, 0] * eye, transition2[1, 1] * eye]])
    intensity = np.asarray(intensity, dtype=float)
    noise = np.zeros(intensity.shape[:1] + (8, 8))
    for i in range(2):
        for j in range(2):
            noise[:, 4 * i:4 * i + 4, 4 * j:4 * j + 4] = noise2[i, j] * intensity[:, :, None] * eye
    return transition, noise


def information(marker_cov: np.ndarray, angle_var: np.ndarray, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights (..., 12, 12) of the 9 marker coordinates (covariance ``marker_cov`` (..., 9, 9)) and
    the 3 glove angles (variances ``angle_var`` (..., 3)), uncorrelated with each other: the inverse
    of the observed block, zero rows for the rest; and the log-determinant of the observed block (...).
    Vectorised over every leading axis; ``seen`` (..., 12)."""
    both = seen[..., :9, None] & seen[..., None, :9]
    safe = np.where(both, np.nan_to_num(marker_cov), np.eye(9))
    weight = np.zeros(seen.shape + (12,))
    weight[..., :9, :9] = np.where(both, np.linalg.inv(safe), 0.0)
    glove = seen[..., 9:]
    variance = np.where(glove, angle_var, 1.0)
    weight[..., 9 + np.arange(3), 9 + np.arange(3)] = np.where(glove, 1.0 / variance, 0.0)
    return weight, np.linalg.slogdet(safe)[1] + np.log(variance).sum(axis=-1)


def _project_limits(z: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """Project estimates beyond a joint limit onto it (one active limit at a time), conditioning the
    other states on it; the covariance is left as it was (conservative). A state whose variance is
    not positive (a covariance that collapsed, or was given as zero) carries no correlation to
    condition on: it alone is moved onto the limit.

    ``z`` is ``[P | x]`` (B, 8, 9); returns the new ``z`` and the mask (B, 4) of active limits.
    """
    angles = z[:, :4, 8]
    off = (angles < lower) | (angles > upper)
    z = z.copy()
    for b, j in zip(*np.nonzero(off)):
        target = min(max(z[b, j, 8], lower[j]), upper[j])
        if z[b, j, j] > 0.0:
            z[b, :, 8] -= z[b, :, j] / z[b, j, j] * (z[b, j, 8] - target)
        z[b, j, 8] = target
    return z, off


def measurement_jacobian(kinematics: FingerKinematics, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The default's measurement (markers in frame 0, then theta2..4 of the glove) and its Jacobian
    at ``theta`` (..., B, 4): (..., B, 12) and (..., B, 12, 4)."""
    points, jac, _ = kinematics(theta)
    h = np.concatenate([points, theta[..., 1:4]], axis=-1)
    big_h = np.zeros(theta.shape[:-1] + (12, 4))
    big_h[..., :9, :] = jac
    big_h[..., 9 + np.arange(3), 1 + np.arange(3)] = 1.0
    return h, big_h


def fit_frames(kinematics: FingerKinematics, y: np.ndarray, weight: np.ndarray, seed: np.ndarray, *,
               tolerance: float, iterations: int = 12) -> np.ndarray:
    """Each frame's angles (F, B, 4) from that frame's markers and glove alone: damped Gauss-Newton
    from ``seed`` (F, B, 4), every frame at once (typically 4 iterations), until no step exceeds
    ``tolerance`` (rad). Directions a frame does not observe stay at the seed."""
    theta = np.array(seed, dtype=float)
    eye = np.eye(4)
    for _ in range(iterations):
        h, big_h = measurement_jacobian(kinematics, theta)
        hw = np.swapaxes(big_h, -1, -2) @ weight
        normal = hw @ big_h
        scale = np.trace(normal, axis1=-2, axis2=-1)[..., None, None] * 1e-9 + 1e-300
        step = np.clip(np.linalg.solve(normal + scale * eye, hw @ (y - h)[..., None])[..., 0], -0.3, 0.3)
        theta = theta + step
        if np.abs(step).max() < tolerance:
            break
    return theta


def linearisation_remainder(kinematics: FingerKinematics, theta_lin: np.ndarray, theta: np.ndarray,
                            seen: np.ndarray) -> float:
    """The largest remainder (m) on a seen marker coordinate of the markers' linearisation at
    ``theta_lin`` (F, B, 4), evaluated at ``theta`` (F, B, 4; NaN rows ignored)."""
    ok = np.isfinite(theta).all(axis=-1)
    theta = np.where(ok[..., None], theta, theta_lin)
    exact, _, _ = kinematics(theta)
    at, jac, _ = kinematics(theta_lin)
    linear = at + (jac @ (theta - theta_lin)[..., None])[..., 0]
    return float(np.abs(np.where(seen[..., :9] & ok[..., None], exact - linear, 0.0)).max(initial=0.0))


def linearise(kinematics: FingerKinematics, theta: np.ndarray, y: np.ndarray, weight: np.ndarray):
    """The measurements of every frame linearised at ``theta`` (F, B, 4), as information on the angles:
    ``L = H' W H`` (F, B, 4, 4), ``eta = H' W r0`` (F, B, 4) and ``c = r0' W r0`` (F, B), with
    ``r0 = y - h(theta) + H theta``: the misfit is ``c - 2 eta' t + t' L t`` at angles t."""
    h, big_h = measurement_jacobian(kinematics, theta)
    r0 = y - h + (big_h @ theta[..., None])[..., 0]
    hw = np.swapaxes(big_h, -1, -2) @ weight
    wr = (weight @ r0[..., None])[..., 0]
    return hw @ big_h, (hw @ r0[..., None])[..., 0], np.einsum("...i,...i->...", r0, wr)


def linear_filter(info, eta, misfit, logdet_r, start, x0, p0, transition, noise, *, lower, upper,
                  store: bool = True, progress=None) -> dict:
    """The Kalman filter of (theta1..4, rates) over every frame, with each frame's measurements given
    as information on the angles (see :func:`linearise`), for a batch of fingers.

    The loop keeps ``Z = [P | x]`` (B, 8, 9): one product pair predicts both, and the update
    ``Z -= Z[:, :, :4] (I + L P_aa)^-1 [L P_a. | L theta - eta]`` corrects both.

    Parameters
    ----------
    info, eta, misfit : ndarray, shape (F, B, 4, 4), (F, B, 4), (F, B)
    logdet_r : ndarray, shape (F, B)
        Log-determinant of the observed rows' covariance (for the likelihood).
    start : ndarray of int, shape (B,)
        Frame at which each element starts from its prior ``x0`` (B, 8), ``p0`` (B, 8, 8); -1: never.
    transition : ndarray, shape (8, 8)
    noise : ndarray, shape (B, 8, 8)
        Process covariance per step.
    lower, upper : ndarray, shape (4,)
        Joint limits, rad: an estimate beyond one is projected onto it.
    store : bool
        Keep the filtered states and covariances (False: the predictions and the log-likelihood).

    Returns
    -------
    dict
        ``xp``, ``pp`` predicted ((F, B, 8), (F, B, 8, 8)) and with ``store`` ``x``, ``p`` filtered,
        ``limited`` (F, B, 4), NaN before each element's start; without ``store`` ``loglik`` (B,), the
        innovations' log-likelihood.
    """
    n_frames, batch = info.shape[:2]
    z = np.concatenate([np.array(p0, dtype=float), np.array(x0, dtype=float)[..., None]], axis=2)   # (B, 8, 9)
    z0 = z.copy()
    right = np.eye(9)
    right[:8, :8] = transition.T                                            # Z -> [P F' | x]
    q = np.concatenate([noise, np.zeros((batch, 8, 1))], axis=2)
    eye4 = np.eye(4)
    middle, inverse_half = (upper + lower) / 2, 2 / (upper - lower)
    started = start >= 0
    first = int(start[started].min()) if started.any() else n_frames
    begins = {int(k): start == k for k in np.unique(start[started])}
    all_running = int(start[started].max()) if started.all() else n_frames
    predicted = np.full((n_frames, batch, 8, 9), np.nan)
    filtered = np.full((n_frames, batch, 8, 9), np.nan) if store else None
    limited = np.zeros((n_frames, batch, 4), dtype=bool) if store else None
    running = np.zeros(batch, dtype=bool)
    for k in range(first, n_frames):
        if progress is not None and k % 500 == 0:
            progress(k, n_frames)
        z = transition @ (z @ right) + q
        if k in begins:
            begin = begins[k]
            running |= begin
            z = np.where(begin[:, None, None], z0, z)
        predicted[k] = z
        rhs = info[k] @ z[:, :4, :]                                          # [L P_a. | L theta]
        rhs[:, :, 8] -= eta[k]
        solved = _solve(eye4 + rhs[:, :, :4], rhs)
        z = z - z[:, :, :4] @ solved
        if np.abs((z[:, :4, 8] - middle) * inverse_half).max() > 1.0:
            z, off = _project_limits(z, lower, upper)
            if store:
                limited[k] = off
        if k < all_running:   # elements not yet started rest at their prior
            z = np.where(running[:, None, None], z, z0)
        if store:
            filtered[k] = z
    before = np.arange(n_frames)[:, None] < np.where(started, start, n_frames)[None]
    predicted[before] = np.nan
    out = {"xp": predicted[..., 8], "pp": predicted[..., :8]}
    if store:
        filtered[before] = np.nan
        out |= {"x": filtered[..., 8], "p": filtered[..., :8], "limited": limited}
    if not store:
        out["loglik"] = _loglik(info, eta, misfit, logdet_r, np.nan_to_num(predicted), before)
    return out


def _loglik(info, eta, misfit, logdet_r, predicted, before) -> np.ndarray:
    """The innovations' log-likelihood (B,), from the predictions ``[P | x]`` (F, B, 8, 9):
    innovation' S^-1 innovation = r'Wr - d' P_aa (I + L P_aa)^-1 d with d = eta - L theta and
    r'Wr = c - 2 eta' theta + theta' L theta; log det S = log det R + log det (I + L P_aa)."""
    theta = predicted[..., :4, 8]
    p_aa = predicted[..., :4, :4]
    lt = (info @ theta[..., None])[..., 0]
    d = eta - lt
    m = np.eye(4) + info @ p_aa
    u = np.linalg.solve(m, d[..., None])[..., 0]
    quad = misfit - np.einsum("...i,...i->...", theta, 2 * eta - lt) - np.einsum("...i,...ij,...j->...", d, p_aa, u)
    logdet = np.linalg.slogdet(m)[1]
    return -0.5 * np.where(before, 0.0, quad + logdet + logdet_r).sum(axis=0)


def thesis_filter(kinematics: FingerKinematics, observed, voltages, curve_at, start, x0, p0, dt: float, *,
                  progress=None):
    """The seed's switching EKF (section 3.2) over every frame, for a batch of fingers.

    Parameters
    ----------
    kinematics : FingerKinematics
        Built with ``slip=True``: (l1, h1), (l2, h2) are states, their start in ``x0``.
    observed : ndarray, shape (F, B, 9)
        Markers in frame 0 (through the dorsum frame of eq. 3.1), m; NaN where occluded.
    voltages : ndarray, shape (F, B, 3)
        Glove voltages of joints 2-4, V; NaN where there is no sensor.
    curve_at : tuple of ndarray, shape (F, B, 3) each
        The calibrated curve's angle P(v) (rad) and slope P'(v) (rad/V) at the measured voltages:
        ``v(theta)`` is inverted by one Newton step from the measurement.
    start, x0, p0
        As in :func:`default_filter`; the state is (theta1..4, rates, l1, l2, h1, h2) (eq. 3.34).
    dt : float
        Frame period, s. The seed's V is per step of its 1/240 s; it is scaled by ``dt * 240`` so
        the process noise per second is the seed's.

    Returns
    -------
    dict
        ``x`` (F, B, 12), ``p`` (F, B, 12, 12), ``innovation`` (F, B, 12) and its covariance
        ``innovation_cov`` (F, B, 12, 12) over the real measurements only (rows fed with a
        prediction, and missing ones, carry 0 and the identity), ``occluded`` (F, B, 3): the
        switching state S_ijk of each frame.
    """
    n_frames, batch = observed.shape[:2]
    transition = np.eye(12)
    transition[:4, 4:8] = dt * np.eye(4)                                      # eq. 3.41
    ft = transition.T
    v_base = THESIS_V * (dt / THESIS_STEP)
    occluded = ~np.isfinite(observed).reshape(n_frames, batch, 3, 3).all(axis=3)
    has_sensor = np.isfinite(voltages) & np.isfinite(curve_at[0]) & np.isfinite(curve_at[1])
    volts_all = np.where(has_sensor, voltages, 0.0)
    angle_all = np.where(has_sensor, curve_at[0], 0.0)
    slope_all = np.where(has_sensor, curve_at[1], 1.0)
    q_all = np.empty((n_frames, batch, 12))
    # eq. 3.51: an occluded marker's measurement variance times 10
    q_all[..., :9] = np.where(np.repeat(occluded, 3, axis=2), THESIS_OCCLUDED_Q, 1.0) * THESIS_MARKER_VARIANCE
    q_all[..., 9:] = np.where(has_sensor, THESIS_VOLTAGE_VARIANCE, np.inf)
    v_all = np.repeat(v_base[None, None], n_frames, axis=0).repeat(batch, axis=1)
    for i in (0, 1):   # eq. 3.50 on the states of the occluded marker m_(i+1): (l_i, h_i)
        v_all[..., 8 + i] *= np.where(occluded[..., i], THESIS_OCCLUDED_V, 1.0)
        v_all[..., 10 + i] *= np.where(occluded[..., i], THESIS_OCCLUDED_V, 1.0)
    x, p = np.array(x0, dtype=float), np.array(p0, dtype=float)
    out = {"x": np.full((n_frames, batch, 12), np.nan), "p": np.full((n_frames, batch, 12, 12), np.nan),
           "innovation": np.zeros((n_frames, batch, 12)), "innovation_cov": np.zeros((n_frames, batch, 12, 12)),
           "occluded": occluded}
    eye12 = np.eye(12)
    big_h = np.zeros((batch, 12, 12))
    rows3 = np.arange(3)
    hidden_rows_all = np.repeat(occluded, 3, axis=2)                        # (F, B, 9)
    observed_all = np.nan_to_num(observed)
    real_all = np.concatenate([~hidden_rows_all, has_sensor], axis=2)      # the rows of real measurements
    r_all = np.where(np.isfinite(q_all), q_all, 1.0)
    started = start >= 0
    first = int(start[started].min()) if started.any() else n_frames
    begins = {int(k): start == k for k in np.unique(start[started])}
    all_running = int(start[started].max()) if started.all() else n_frames
    previous_h = np.zeros((batch, 9))
    running = np.zeros(batch, dtype=bool)
    for k in range(first, n_frames):
        if progress is not None and k % 500 == 0:
            progress(k, n_frames)
        xp = x @ ft
        pp = transition @ p @ ft + v_all[k][:, :, None] * eye12
        if k in begins:
            begin = begins[k]
            running |= begin
            xp = np.where(begin[:, None], x0, xp)
            pp = np.where(begin[:, None, None], p0, pp)
            previous_h = np.where(begin[:, None], kinematics(x0[:, :4], x0[:, 8:12])[0], previous_h)
        h_markers, jac, slip = kinematics(xp[:, :4], xp[:, 8:12])
        y_markers = np.where(hidden_rows_all[k], previous_h, observed_all[k])   # y = h(x_(k-1)) when occluded
        h_volts = volts_all[k] + (xp[:, 1:4] - angle_all[k]) / slope_all[k]
        big_h[:, :9, :4], big_h[:, :9, 8:] = jac, slip
        big_h[:, 9 + rows3, 1 + rows3] = has_sensor[k] / slope_all[k]
        residual = np.concatenate([y_markers - h_markers, (volts_all[k] - h_volts) * has_sensor[k]], axis=1)
        ph = pp @ big_h.transpose(0, 2, 1)
        s = big_h @ ph + r_all[k][:, :, None] * eye12
        gain = _solve(s, ph.transpose(0, 2, 1)).transpose(0, 2, 1)
        x = xp + (gain @ residual[..., None])[..., 0]
        p = pp - gain @ ph.transpose(0, 2, 1)
        p = 0.5 * (p + p.transpose(0, 2, 1))
        if k < all_running:   # elements not yet started rest at their prior
            x = np.where(running[:, None], x, x0)
            p = np.where(running[:, None, None], p, p0)
        if k + 1 < n_frames and occluded[k + 1].any():   # the next frame feeds h(x_k) to its occluded markers
            previous_h = kinematics(x[:, :4], x[:, 8:12])[0].copy()
        real = real_all[k]
        out["x"][k], out["p"][k] = x, p
        out["innovation"][k] = residual * real
        out["innovation_cov"][k] = np.where(real[:, :, None] & real[:, None, :], s, eye12)
    before = np.arange(n_frames)[:, None] < np.where(start >= 0, start, n_frames)[None]
    out["x"][before], out["p"][before] = np.nan, np.nan
    out["innovation"][before], out["innovation_cov"][before] = 0.0, eye12
    return out


def _limit_states(x: np.ndarray, p: np.ndarray, lower, upper) -> np.ndarray:
    """:func:`_project_limits` for states (B, 8) and covariances (B, 8, 8)."""
    angles = x[:, :4]
    if ((angles >= lower) & (angles <= upper)).all():
        return x
    return _project_limits(np.concatenate([p, x[..., None]], axis=2), lower, upper)[0][..., 8]


def rts_smoother(filtered: dict, transition: np.ndarray, *, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """Rauch-Tung-Striebel smoothing of :func:`default_filter`'s stored run.

    Returns the smoothed states (F, B, 8) and covariances (F, B, 8, 8); NaN before each element's
    start, as in the filter. Estimates beyond a joint limit are projected onto it, as in the filter.
    """
    x, p, xp, pp = filtered["x"], filtered["p"], filtered["xp"], filtered["pp"]
    n_frames = len(x)
    xs, ps = x.copy(), p.copy()
    known = np.isfinite(x).all(axis=2)                                      # (F, B)
    eye = np.eye(x.shape[2])
    safe_pp = np.where(known[1:, :, None, None], pp[1:], eye)
    safe_p = np.where(known[:-1, :, None, None], p[:-1], 0.0)
    # G_k = P_k F' Pp_(k+1)^-1 for every k at once (Pp symmetric)
    gains = np.linalg.solve(safe_pp, transition @ safe_p).transpose(0, 1, 3, 2)
    for k in range(n_frames - 2, -1, -1):
        both = known[k] & known[k + 1]
        if not both.any():
            continue
        if both.all():
            g = gains[k]
            xs[k] = x[k] + (g @ (xs[k + 1] - xp[k + 1])[..., None])[..., 0]
            ps[k] = p[k] + g @ (ps[k + 1] - pp[k + 1]) @ g.transpose(0, 2, 1)
            xs[k] = _limit_states(xs[k], ps[k], lower, upper)
            continue
        g = gains[k][both]
        xs[k, both] = x[k, both] + (g @ (xs[k + 1, both] - xp[k + 1, both])[..., None])[..., 0]
        ps[k, both] = p[k, both] + g @ (ps[k + 1, both] - pp[k + 1, both]) @ g.transpose(0, 2, 1)
        xs[k, both] = _limit_states(xs[k, both], ps[k, both], lower, upper)
    return xs, ps
