"""Levenberg-Marquardt steps for problems with per-frame parameters, by Schur complement.

The finger and hand fits have a few global parameters (G) and a few parameters per frame (L)
that enter only their own frame's residuals. Their normal equations are

    [ A    B_1 .. B_F ] [dg]   [g_g]
    [ B_k^T   D_k     ] [dl] = [g_l]      (D_k: L x L per frame, B_k: G x L)

and the per-frame blocks are eliminated: (A - sum B_k D_k^-1 B_k^T) dg = g_g - sum B_k D_k^-1 g_l.
Marquardt's damping scales both diagonals, so a frame whose angles are barely observable (a
finger seen by two markers, an extended finger's abduction) cannot take a wild step.
Directions a frame cannot observe at all (a missing marker's only angle) get no step.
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


def normal_blocks(jg: np.ndarray, jl: np.ndarray, residual: np.ndarray):
    """The blocks A, B, D, g_g, g_l from Jacobians (F, R, G), (F, R, L) and residuals (F, R)."""
    flat = jg.reshape(-1, jg.shape[-1])
    a = flat.T @ flat
    b = np.matmul(jg.transpose(0, 2, 1), jl)
    d = np.matmul(jl.transpose(0, 2, 1), jl)
    gg = flat.T @ residual.ravel()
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
    cost, residual = evaluate(state)
    rounding = residual.size * _ROUNDING ** 2  # an RMS residual this small is exact
    damping, converged, iterations, blocks = 1e-6, False, 0, None
    for iterations in range(1, max_iterations + 1):
        jg, jl, r = linearise(state, residual)
        a, b, d, gg, gl = normal_blocks(jg, jl, r)
        blocks = (a, b, d)
        accepted, improvement = False, 0.0
        for _ in range(12):
            dg, dl = damped_step(a, b, d, gg, gl, damping)
            trial = apply(state, dg, dl)
            new_cost, new_residual = evaluate(trial)
            if new_cost <= cost:
                improvement = cost - new_cost
                state, cost, residual, accepted = trial, new_cost, new_residual, True
                damping = max(damping / 10, 1e-12)
                break
            damping *= 10
        if not accepted or improvement * rough_dof <= chi2_step * cost or cost < rounding:
            converged = True
            break
    return state, cost, residual, blocks, iterations, converged
