"""The fused axis fit's model of one revolute sweep: every moving marker turns rigidly about one line.

Marker m in frame t sits at ``point + h_m v + r_m (cos psi u + sin psi w)``, ``psi = theta_t +
phase_m``, where (u, w, v) is an orthonormal frame and v the line's direction. The unknowns are
the line (two offsets of the point along u and w, two tilts of v towards them), each marker's
radius r, height h and phase (marker 0's phase is 0: the gauge) and one angle theta per frame.

- :func:`residuals`: observed less modelled samples, in the line's frame (along u, w, v) and
  component-major, ``(3, T, M)``, 0 where a sample is not used.
- :func:`normal_equations`: the Gauss-Newton system with the per-frame angles eliminated
  (a :class:`~calibrate.estimation.schur.ScalarFrames`).
- :func:`moved`: the state after a step (dg, dtheta) of that system.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .schur import ScalarFrames


@dataclass
class SweepState:
    u: np.ndarray
    w: np.ndarray
    v: np.ndarray
    point: np.ndarray
    radius: np.ndarray   # (M,)
    height: np.ndarray   # (M,)
    phase: np.ndarray    # (M,), phase[0] = 0 (gauge)
    theta: np.ndarray    # (T,)
    #: (cos, sin) of every sample's angle theta + phase (T, M), kept once computed (a state is never changed)
    trig: tuple | None = field(default=None, repr=False)

    @property
    def frame(self) -> np.ndarray:
        """Rows u, w, v (3, 3): ``frame @ x`` are the components of x along them."""
        return np.stack([self.u, self.w, self.v])


def _trig(state: SweepState) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of theta_t + phase_m (T, M), from those of the angles and the phases (angle addition)."""
    if state.trig is None:
        ct, st = np.cos(state.theta)[:, None], np.sin(state.theta)[:, None]
        cp, sp = np.cos(state.phase), np.sin(state.phase)
        c, s, part = ct * cp, st * cp, st * sp                     # in place: fewer fresh pages
        c -= part
        s += np.multiply(ct, sp, out=part)
        state.trig = (c, s)
    return state.trig


def residuals(state: SweepState, observed: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Observed less modelled samples along u, w, v (3, T, M), times ``weight`` (T, M) (1 used, 0 not).

    ``observed`` (T, M, 3): the samples in the capture frame, m (finite everywhere: 0 where missing).
    """
    T, M = weight.shape
    local = (state.frame @ observed.reshape(-1, 3).T).reshape(3, T, M)
    c, s = _trig(state)
    offset = state.frame @ state.point
    local -= offset[:, None, None]
    part = np.multiply(c, state.radius)
    local[0] -= part
    local[1] -= np.multiply(s, state.radius, out=part)
    local[2] -= state.height
    local *= weight
    return local


def moved(state: SweepState, dg: np.ndarray, dtheta: np.ndarray) -> SweepState:
    """The state after a step: dg = (offsets along u, w; tilts of v towards u, w; radii; heights; phases 1..)."""
    M = state.radius.size
    a, b = dg[2], dg[3]
    point = state.point + dg[0] * state.u + dg[1] * state.w
    omega = -b * state.u + a * state.w  # rotates v by a u + b w
    angle = np.linalg.norm(omega)
    if angle > 0:
        k = omega / angle
        rot = (np.cos(angle) * np.eye(3) + np.sin(angle) * np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
               + (1 - np.cos(angle)) * np.outer(k, k))
    else:
        rot = np.eye(3)
    u, w, v = rot @ state.u, rot @ state.w, rot @ state.v
    phase = state.phase.copy()
    phase[1:] += dg[4 + 2 * M:]
    return SweepState(u=u, w=w, v=v, point=point, radius=state.radius + dg[4:4 + M],
                      height=state.height + dg[4 + M:4 + 2 * M], phase=phase, theta=state.theta + dtheta)


class Coupling:
    """B of the system, (T, G), by its non-zero columns: the line's four ``line`` (T, 4) and the
    phases', ``weight`` (T, M - 1) times the radii squared (the radius and height columns are
    zero). Called with dg: B dg (T,), the back-substitution; ``np.asarray`` gives the whole B."""

    def __init__(self, line: np.ndarray, weight: np.ndarray, radius_sq: np.ndarray, G: int):
        self.line, self.weight, self.radius_sq, self.phases = line, weight, radius_sq, slice(G - len(radius_sq), G)
        self.shape = (len(line), G)

    def __call__(self, dg: np.ndarray) -> np.ndarray:
        return self.line @ dg[:4] + self.weight @ (self.radius_sq * dg[self.phases])

    def __array__(self, dtype=None, copy=None):
        b = np.zeros(self.shape)
        b[:, :4], b[:, self.phases] = self.line, self.weight * self.radius_sq
        return b if dtype is None else b.astype(dtype)


def normal_equations(state: SweepState, mask: np.ndarray, residual: np.ndarray, block_frames: int = 4096) -> ScalarFrames:
    """The system at ``state`` for the ``mask`` samples (T, M) and residuals (T, M, 3) in the capture frame.

    (:func:`local_normal_equations` with the residuals of :func:`residuals`.)
    """
    weight = mask.astype(float)
    T, M = weight.shape
    local = (state.frame @ np.asarray(residual, dtype=float).reshape(-1, 3).T).reshape(3, T, M)
    return local_normal_equations(state, weight, local * weight, block_frames)


def local_normal_equations(state: SweepState, weight: np.ndarray, residual: np.ndarray,
                           block_frames: int = 4096) -> ScalarFrames:
    """Normal equations of the model, one angle per frame eliminated (a :class:`ScalarFrames`).

    ``weight`` (T, M): 1 for a sample used, 0 not; ``residual`` (3, T, M) along u, w, v, 0 where
    the weight is (:func:`residuals`; ``.schur`` does not depend on it). In the frame (u, w, v) a sample's derivatives are short: offsets of the
    point (1, 0, 0) and (0, 1, 0), tilts of v towards u and w (h, 0, -r cos) and (0, h, -r sin),
    radius (cos, sin, 0), height (0, 0, 1), phase and angle (-r sin, r cos, 0). So J^T J is sums
    over the frames of products of cos, sin and the residual's components, per marker, and no
    Jacobian row is built. Radius and height do not couple with the angles: B has 4 + M - 1
    non-zero columns (:class:`Coupling`), on which the angles are eliminated (``.schur``,
    ``.rhs``). Frames are taken ``block_frames`` at a time.
    """
    cos_all, sin_all = _trig(state)
    T, M = cos_all.shape
    G = 4 + 3 * M - 1
    r, h = state.radius, state.height
    zero = np.zeros(M)
    with_cos, with_sin = np.column_stack([zero, r, zero, h * r]), np.column_stack([-r, zero, -h * r, zero])
    sums = np.zeros((13, M))          # n, C, S, CC, SS, CS, Eu, Ew, Ev, cEv, sEv, radial.e, tangent.e / r
    line, gt = np.empty((T, 4)), np.empty(T)
    for first in range(0, T, block_frames):
        frames = slice(first, min(first + block_frames, T))
        w = weight[frames]
        c, s = cos_all[frames] * w, sin_all[frames] * w
        eu, ew, ev = residual[:, frames]
        tangent_e = c * ew - s * eu
        ones = np.ones(len(w))
        for k, value in enumerate((w, c, s)):
            sums[k] += ones @ value
        for k, (x, y) in enumerate(((c, c), (s, s), (c, s)), start=3):        # products without temporaries
            sums[k] += np.einsum("tm,tm->m", x, y)
        for k, value in enumerate((eu, ew, ev), start=6):
            sums[k] += ones @ value
        sums[9] += np.einsum("tm,tm->m", c, ev)
        sums[10] += np.einsum("tm,tm->m", s, ev)
        sums[11] += np.einsum("tm,tm->m", c, eu) + np.einsum("tm,tm->m", s, ew)
        sums[12] += ones @ tangent_e
        line[frames] = c @ with_cos + s @ with_sin
        gt[frames] = tangent_e @ r
    n, C, S, CC, SS, CS, Eu, Ew, Ev, cEv, sEv, radial_e, tangent_e = sums
    a = np.zeros((G, G))
    a[0, 0] = a[1, 1] = n.sum()
    a[0, 2] = a[2, 0] = a[1, 3] = a[3, 1] = (h * n).sum()
    a[2, 2], a[3, 3] = (h * h * n + r * r * CC).sum(), (h * h * n + r * r * SS).sum()
    a[2, 3] = a[3, 2] = (r * r * CS).sum()
    radius, height, phase = slice(4, 4 + M), slice(4 + M, 4 + 2 * M), slice(4 + 2 * M, G)
    a[:4, radius] = [C, S, h * C, h * S]
    a[:4, height] = [zero, zero, -r * C, -r * S]
    a[:4, phase] = [(-r * S)[1:], (r * C)[1:], (-h * r * S)[1:], (h * r * C)[1:]]
    a[4:, :4] = a[:4, 4:].T
    index = np.arange(M)
    a[4 + index, 4 + index] = n
    a[4 + M + index, 4 + M + index] = n
    a[4 + 2 * M + index[1:] - 1, 4 + 2 * M + index[1:] - 1] = (r * r * n)[1:]
    gg = np.concatenate([[Eu.sum(), Ew.sum(), (h * Eu - r * cEv).sum(), (h * Ew - r * sEv).sum()],
                         radial_e, Ev, (r * tangent_e)[1:]])
    # the angles eliminated: A - sum_t b_t b_t^T / d_t, g - sum_t b_t gt_t / d_t on B's non-zero columns
    d = weight @ (r * r)
    per_frame = np.where(d > 1e-300, d, 1.0)[:, None]
    phase_weight, radius_sq = weight[:, 1:], r[1:] ** 2
    line_d, phase_d = line / per_frame, phase_weight / per_frame
    a[:4, :4] -= line_d.T @ line
    cross = (line_d.T @ phase_weight) * radius_sq
    a[:4, phase] -= cross
    a[phase, :4] -= cross.T
    a[phase, phase] -= (phase_d.T @ phase_weight) * np.outer(radius_sq, radius_sq)
    gt_d = gt / per_frame[:, 0]
    gg[:4] -= line.T @ gt_d
    gg[phase] -= radius_sq * (phase_weight.T @ gt_d)
    return ScalarFrames.reduced(a, gg, Coupling(line, phase_weight, radius_sq, G), d, gt)
