"""Levenberg-Marquardt for problems with per-frame parameters, by Schur complement: the one solver.

Every fit of calibrate that has per-frame unknowns uses it: the fused axis fit and the arm's
session-wide refinement (one angle per frame), the finger and hand fits (a few angles, or a
dorsum pose, per frame). They have a few global parameters (G) and a few parameters per frame
(L) that enter only their own frame's residuals. Their normal equations are

    [ A    B_1 .. B_F ] [dg]   [g_g]
    [ B_k^T   D_k     ] [dl] = [g_l]      (D_k: L x L per frame, B_k: G x L)

and the per-frame blocks are eliminated: (A - sum B_k D_k^-1 B_k^T) dg = g_g - sum B_k D_k^-1 g_l.
Two ways of damping share the loop (:func:`minimise`):

- :class:`FrameBlocks` (finger and hand fits): Marquardt's damping scales both diagonals, so a
  frame whose angles are barely observable (a finger seen by two markers, an extended finger's
  abduction) cannot take a wild step. Directions a frame cannot observe at all (a missing
  marker's only angle) get no step.
- :class:`ScalarFrames` (one angle per frame, assembled by the caller without a dense Jacobian):
  the per-frame angles are eliminated undamped and the damping is added to the reduced system,
  scaled to unit diagonal; a frame whose angle is pinned (curvature 0) gets no step.
"""

from __future__ import annotations

import numpy as np

RCOND = 1e-10
#: residuals (m) at the level of rounding: a fit this close is exact
_ROUNDING = 1e-14


def _damped(matrix: np.ndarray, damping: float) -> np.ndarray:
    out = matrix.copy()
    diagonal = np.diagonal(out, axis1=-2, axis2=-1)
    idx = np.arange(matrix.shape[-1])
    out[..., idx, idx] = diagonal * (1.0 + damping)
    return out


def _row_groups(jg: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Rows of ``jg`` (F, R, G) grouped by the global columns they touch in any frame: (rows, columns) pairs.

    A hand's finger rows touch only that finger's parameters (and its sensors' coefficients), so
    the products by groups skip the zero blocks: the same sums, a fraction of the work.
    """
    support = (jg != 0).any(axis=0)                                   # (R, G)
    groups: dict[bytes, list[int]] = {}
    for row in range(support.shape[0]):
        if support[row].any():
            groups.setdefault(np.packbits(support[row]).tobytes(), []).append(row)
    return [(np.array(rows), np.flatnonzero(support[rows[0]])) for rows in groups.values()]


def normal_blocks(jg: np.ndarray, jl: np.ndarray, residual: np.ndarray):
    """The blocks A, B, D, g_g, g_l from Jacobians (F, R, G), (F, R, L) and residuals (F, R).

    ``jg`` is multiplied by groups of rows that touch the same global columns (:func:`_row_groups`).
    """
    F, _, G = jg.shape
    L = jl.shape[-1]
    a, gg, b = np.zeros((G, G)), np.zeros(G), np.zeros((F, G, L))
    for rows, columns in _row_groups(jg):
        part = jg[:, rows][:, :, columns]                              # (F, r, c)
        flat = part.reshape(-1, len(columns))
        a[np.ix_(columns, columns)] += flat.T @ flat
        gg[columns] += flat.T @ residual[:, rows].ravel()
        b[:, columns] += np.matmul(part.transpose(0, 2, 1), jl[:, rows])
    d = np.matmul(jl.transpose(0, 2, 1), jl)
    gl = np.matmul(residual[:, None, :], jl)[:, 0]
    return a, b, d, gg, gl


def damped_step(a, b, d, gg, gl, damping: float):
    """The step (dg (G,), dl (F, L)) of the damped normal equations."""
    d_inv = np.linalg.pinv(_damped(d, damping), rcond=RCOND, hermitian=True)
    bd = np.matmul(b, d_inv)                                   # (F, G, L)
    local = np.matmul(d_inv, gl[..., None])[..., 0]            # D^-1 g_l
    schur = _damped(a, damping) - np.tensordot(b, bd, axes=([0, 2], [0, 2]))
    rhs = gg - np.tensordot(b, local, axes=([0, 2], [0, 1]))
    scale = np.sqrt(np.maximum(np.diag(schur), 1e-300))
    dg = np.linalg.lstsq(schur / np.outer(scale, scale), rhs / scale, rcond=1e-14)[0] / scale
    return dg, local - np.matmul(dg, bd)


def covariance_blocks(a, b, d):
    """(A - sum B D^-1 B^T)^-1 and the diagonal (F, L) of the per-frame parameters' covariance,
    both for unit noise variance. Raises LinAlgError when the globals are not determined."""
    d_inv = np.linalg.pinv(d, rcond=RCOND, hermitian=True)
    bd = np.matmul(b, d_inv)
    inverse = np.linalg.inv(a - np.tensordot(b, bd, axes=([0, 2], [0, 2])))
    per_frame = np.diagonal(d_inv, axis1=1, axis2=2) + (np.matmul(inverse, bd) * bd).sum(axis=1)
    return inverse, per_frame


def free_local_count(d) -> int:
    """How many per-frame parameters the data determine (the rank of every D_k)."""
    tol = RCOND * max(float(np.abs(d).max()), 1e-300)
    return int(np.linalg.matrix_rank(d, hermitian=True, tol=tol).sum())


class FrameBlocks:
    """Normal equations with L x L blocks per frame, damped on both diagonals (see module docstring)."""

    def __init__(self, a, b, d, gg, gl):
        self.a, self.b, self.d, self.gg, self.gl = a, b, d, gg, gl

    def step(self, damping: float):
        return damped_step(self.a, self.b, self.d, self.gg, self.gl, damping)


def eliminate(b, d, gt):
    """What a block of frames with one parameter each takes off the global system: (sum b b^T / d, sum b gt / d).

    ``b`` (F, G), ``d`` (F,) (0 for a pinned frame, which takes nothing off), ``gt`` (F,); the sums
    of :class:`ScalarFrames`, for a caller that eliminates its frames block by block.
    """
    d = np.where(d > 1e-300, d, 1.0)
    return (b / d[:, None]).T @ b, (b * (gt / d)[:, None]).sum(axis=0)


class ScalarFrames:
    """Normal equations with one parameter per frame, the frames eliminated before damping.

    ``a`` (G, G), ``gg`` (G,): the global block and gradient; ``b`` (F, G): each frame's coupling;
    ``d`` (F,): each frame's own curvature (0 for a pinned frame); ``gt`` (F,): its gradient.
    """

    def __init__(self, a, b, d, gg, gt):
        self.b, self.gt = b, gt
        self.free = d > 1e-300
        self.d = np.where(self.free, d, 1.0)
        self.schur = a - (b / self.d[:, None]).T @ b
        self.rhs = gg - (b * (gt / self.d)[:, None]).sum(axis=0)
        self.scale = np.sqrt(np.maximum(np.diag(self.schur), 1e-300))

    @classmethod
    def reduced(cls, schur, rhs, b, d, gt) -> "ScalarFrames":
        """The system from its reduced form, the frames already eliminated (block by block, :func:`eliminate`).

        ``schur`` = A - sum b_f b_f^T / d_f and ``rhs`` = g_g - sum b_f gt_f / d_f over the free
        frames; ``d``, ``gt`` as for the constructor; ``b`` the (F, G) coupling rows as there or,
        where they would not fit in memory, a function ``dg -> b @ dg`` (F,) that recomputes them
        (for the back-substitution).
        """
        system = cls.__new__(cls)
        system.b, system.gt = b, gt
        system.free = d > 1e-300
        system.d = np.where(system.free, d, 1.0)
        system.schur, system.rhs = schur, rhs
        system.scale = np.sqrt(np.maximum(np.diag(schur), 1e-300))
        return system

    def step(self, damping: float):
        """(dg (G,), dl (F,)); raises LinAlgError when the damped system is singular."""
        scale = self.scale
        dg = np.linalg.solve(self.schur / np.outer(scale, scale) + damping * np.eye(len(scale)), self.rhs / scale) / scale
        coupled = self.b(dg) if callable(self.b) else self.b @ dg
        return dg, np.where(self.free, (self.gt - coupled) / self.d, 0.0)


def minimise(state, evaluate, linearise, apply, *, converged, damping: float = 1e-6, tries: int = 12,
             max_iterations: int = 50):
    """The Levenberg-Marquardt loop shared by every fit with per-frame parameters.

    ``evaluate(state) -> (cost, residual)``; ``linearise(state, residual) -> system`` with
    ``system.step(damping) -> (dg, dl)`` (a :class:`FrameBlocks` or :class:`ScalarFrames`);
    ``apply(state, dg, dl) -> state``; ``converged(cost_before, cost_after, dg) -> bool`` after an
    accepted step. A rejected step multiplies the damping by 10 (``tries`` times at most), an
    accepted one divides it by 10. The loop ends when no step lowers the cost, when
    ``converged`` says so, or after ``max_iterations``.

    Returns (state, cost, residual, system, iterations, converged); ``system`` is the last
    linearisation (for the covariance).
    """
    cost, residual = evaluate(state)
    system, iterations, done = None, 0, False
    for iterations in range(1, max_iterations + 1):
        system = None                      # the last system's memory is free while the next one is assembled
        system = linearise(state, residual)
        accepted, stop = False, False
        for _ in range(tries):
            try:
                dg, dl = system.step(damping)
            except np.linalg.LinAlgError:
                damping *= 10
                continue
            trial = apply(state, dg, dl)
            new_cost, new_residual = evaluate(trial)
            if new_cost <= cost:
                stop = converged(cost, new_cost, dg)
                state, cost, residual, accepted = trial, new_cost, new_residual, True
                damping = max(damping / 10, 1e-12)
                break
            damping *= 10
        if not accepted or stop:
            done = True
            break
    return state, cost, residual, system, iterations, done


def levenberg_marquardt(state, evaluate, linearise, apply, *, rough_dof: float, max_iterations: int = 50,
                        chi2_step: float = 1e-3):
    """Minimise a sum of squares whose parameters are global and per frame.

    ``evaluate(state) -> (cost, residual)``; ``linearise(state, residual) -> (jg, jl, r)`` with
    shapes (F, R, G), (F, R, L), (F, R) (d prediction / d parameter, residual = observed -
    predicted); ``apply(state, dg, dl) -> state``. Stops when a step lowers chi-square
    (cost / (cost / rough_dof)) by less than ``chi2_step``: with noise the convergence is linear
    and the parameters are then within a few hundredths of a standard deviation of the optimum;
    without noise it stops once the RMS residual is below 1e-14.

    Returns (state, cost, residual, blocks, iterations, converged); ``blocks`` (A, B, D) are the
    normal-equation blocks at the last linearisation, for :func:`covariance_blocks`.
    """
    rounding = 0.0

    def blocks(state, residual):
        nonlocal rounding
        rounding = residual.size * _ROUNDING ** 2  # an RMS residual this small is exact
        return FrameBlocks(*normal_blocks(*linearise(state, residual)))

    def converged(before, after, dg):
        return (before - after) * rough_dof <= chi2_step * after or after < rounding

    state, cost, residual, system, iterations, done = minimise(state, evaluate, blocks, apply, converged=converged,
                                                               max_iterations=max_iterations)
    return state, cost, residual, (system.a, system.b, system.d), iterations, done
