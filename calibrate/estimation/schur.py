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


#: global columns up to which :func:`normal_blocks` multiplies the whole Jacobian at once
_SMALL = 32


def normal_blocks(jg: np.ndarray, jl: np.ndarray, residual: np.ndarray):
    """The blocks A, B, D, g_g, g_l from Jacobians (F, R, G), (F, R, L) and residuals (F, R).

    A few global columns (a finger's 15): one product over all rows. Many (a hand's): ``jg`` is
    multiplied by groups of rows that touch the same global columns (:func:`_row_groups`).
    """
    F, _, G = jg.shape
    L = jl.shape[-1]
    if G <= _SMALL:
        flat = jg.reshape(-1, G)
        return (flat.T @ flat, np.matmul(jg.transpose(0, 2, 1), jl), np.matmul(jl.transpose(0, 2, 1), jl),
                flat.T @ residual.ravel(), np.matmul(residual[:, None, :], jl)[:, 0])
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


def _inverse_on_support(matrices: np.ndarray):
    """LU inverses of a stack (..., n, n) of Gram matrices on their non-empty rows and columns (zero
    elsewhere), with their diagonals (..., n); the inverse is None when one of them is singular."""
    idx = np.arange(matrices.shape[-1])
    diagonal = matrices[..., idx, idx]
    empty = diagonal == 0
    work = matrices.copy()
    work[..., idx, idx] = np.where(empty, 1.0, diagonal)
    try:
        inverse = np.linalg.inv(work)
    except np.linalg.LinAlgError:
        return None, diagonal
    inverse *= ~empty[..., :, None]
    inverse *= ~empty[..., None, :]
    return inverse, diagonal


def _proved(trace: np.ndarray, inverse_trace: np.ndarray, rcond: float) -> np.ndarray:
    """Where trace(M) trace(M^-1) (>= the condition number of a positive definite M) shows that no
    eigenvalue falls below pinv's cut-off ``rcond * max``: the inverse is then the pseudo-inverse."""
    return trace * inverse_trace < 1e-2 / rcond


def psd_pinv(matrices: np.ndarray, rcond: float = RCOND) -> np.ndarray:
    """``np.linalg.pinv(matrices, rcond, hermitian=True)`` of a stack (F, L, L) of positive
    semi-definite matrices (Gram matrices: a zero diagonal entry has a zero row and column).

    The eigendecomposition is the slow part, so each matrix is inverted by LU on its non-empty
    rows and columns instead, wherever that is provably the same pseudo-inverse (:func:`_proved`).
    The others (and every matrix when one is singular) go through ``np.linalg.pinv``.
    """
    inverse, diagonal = _inverse_on_support(matrices)
    if inverse is None:
        return np.linalg.pinv(matrices, rcond=rcond, hermitian=True)
    doubtful = ~_proved(diagonal.sum(axis=-1), np.trace(inverse, axis1=-2, axis2=-1), rcond)
    if doubtful.any():
        inverse[doubtful] = np.linalg.pinv(matrices[doubtful], rcond=rcond, hermitian=True)
    return inverse


def _eliminated(a, bt, d_inv, gg, gl):
    """Reduced system (A - sum B D^-1 B^T, g_g - sum B D^-1 g_l), (D^-1 B^T (F, L, G), D^-1 g_l (F, L))
    for B given transposed, ``bt`` (F, L, G) contiguous (the sums over frames are then one product)."""
    F, L, G = bt.shape
    dbt = np.matmul(d_inv.transpose(0, 2, 1), bt)                       # (B D^-1)^T per frame
    local = np.matmul(d_inv, gl[..., None])[..., 0]                    # D^-1 g_l
    flat = bt.reshape(F * L, G)
    return a - flat.T @ dbt.reshape(F * L, G), gg - flat.T @ local.ravel(), dbt, local


def _step(a, bt, d, gg, gl, damping: float):
    d_inv = psd_pinv(_damped(d, damping))
    schur, rhs, dbt, local = _eliminated(_damped(a, damping), bt, d_inv, gg, gl)
    scale = np.sqrt(np.maximum(np.diag(schur), 1e-300))
    dg = np.linalg.lstsq(schur / np.outer(scale, scale), rhs / scale, rcond=1e-14)[0] / scale
    return dg, local - np.matmul(dbt, dg)


def damped_step(a, b, d, gg, gl, damping: float):
    """The step (dg (G,), dl (F, L)) of the damped normal equations."""
    return _step(a, np.ascontiguousarray(b.transpose(0, 2, 1)), d, gg, gl, damping)


def covariance_blocks(a, b, d):
    """(A - sum B D^-1 B^T)^-1 and the diagonal (F, L) of the per-frame parameters' covariance,
    both for unit noise variance. Raises LinAlgError when the globals are not determined."""
    d_inv = psd_pinv(d)
    schur, _, dbt, _ = _eliminated(a, np.ascontiguousarray(b.transpose(0, 2, 1)), d_inv, np.zeros(len(a)),
                                   np.zeros(d.shape[:2]))
    inverse = np.linalg.inv(schur)
    bd = dbt.transpose(0, 2, 1)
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
        self._bt = None

    def step(self, damping: float):
        if self._bt is None:   # (F, L, G): every try's sums in one product
            self._bt = np.ascontiguousarray(self.b.transpose(0, 2, 1))
        return _step(self.a, self._bt, self.d, self.gg, self.gl, damping)


class ArrowBlocks(FrameBlocks):
    """:class:`FrameBlocks` whose per-frame parameters are a shared block (the first s) and groups
    that couple with nothing but it and their own global parameters. A hand: the dorsum pose,
    then each finger's angles, which only that finger's parameters and sensor curves touch. B is
    given by its parts (the whole B is assembled only when asked for, :attr:`b`).

    Each frame's block D is then an arrow; a step eliminates the groups' small blocks first,
    then the shared one, and the frame sums shrink from G x L x G to G x shared x G per frame. The
    step is the one :class:`FrameBlocks` takes (the same pseudo-inverse, up to rounding) wherever
    :func:`_proved` shows that D's inverse is its pseudo-inverse; if a frame is not shown so (or
    a block is singular), the step is the dense one.
    """

    def __init__(self, a, shared_b, groups, d, gg, gl):
        """``shared_b`` (F, s, G): B's columns of the shared block, transposed; ``groups``: per group
        (slice of per-frame parameters, index array of global parameters, B's block (F, g, l))."""
        self.a, self.d, self.gg, self.gl = a, d, gg, gl
        self.shared, self._shared_b, self._parts = shared_b.shape[1], shared_b, groups
        self._bt, self._b = None, None
        # the step works on the globals reordered group by group, so that a group's are a slice
        grouped = np.concatenate([glob for _, glob, _ in groups])
        self._order = np.concatenate([grouped, np.setdiff1d(np.arange(len(a)), grouped)])
        self._bp = np.ascontiguousarray(shared_b[:, :, self._order])
        self._a, self._gg = a[np.ix_(self._order, self._order)], gg[self._order]
        self._blocks, start = [], 0
        for local, glob, block in groups:   # B^T of each group, (F, l, g)
            self._blocks.append((local, slice(start, start + len(glob)), np.ascontiguousarray(block.transpose(0, 2, 1))))
            start += len(glob)

    @property
    def b(self) -> np.ndarray:
        """The whole B (F, G, L), assembled when asked (the covariance, a dense step)."""
        if self._b is None:
            b = np.zeros((len(self.d), len(self.a), self.d.shape[-1]))
            b[:, :, :self.shared] = self._shared_b.transpose(0, 2, 1)
            for local, glob, block in self._parts:
                b[:, glob, local] = block
            self._b = b
        return self._b

    def step(self, damping: float):
        s, F = self.shared, len(self.d)
        d, a = _damped(self.d, damping), _damped(self._a, damping)
        gl = self.gl
        reduced, bp, gp, gg = d[:, :s, :s].copy(), self._bp.copy(), gl[:, :s].copy(), self._gg.copy()
        solved, inverse_trace = [], 0.0
        for local, span, bt in self._blocks:
            ei, _ = _inverse_on_support(d[:, local, local])
            if ei is None:
                return super().step(damping)
            c, ga = d[:, :s, local], gl[:, local]
            w = np.matmul(c, ei)                                                   # C E^-1
            reduced -= np.matmul(w, c.transpose(0, 2, 1))
            bp[:, :, span] -= np.matmul(w, bt)
            gp -= np.matmul(w, ga[..., None])[..., 0]
            yt = np.matmul(ei.transpose(0, 2, 1), bt)                              # (B_group E^-1)^T
            flat = yt.reshape(-1, yt.shape[-1])
            gg[span] -= ga.ravel() @ flat
            a[span, span] -= flat.T @ bt.reshape(flat.shape)
            inverse_trace = inverse_trace + np.trace(ei, axis1=1, axis2=2)
            solved.append((local, span, bt, ei, w, c, ga))
        si, _ = _inverse_on_support(reduced)
        if si is None:
            return super().step(damping)
        for *_, w, _, _ in solved:   # trace of D^-1 = tr S^-1 + sum tr E^-1 + tr(W^T S^-1 W)
            inverse_trace = inverse_trace + (w * np.matmul(si, w)).sum(axis=(1, 2))
        inverse_trace = inverse_trace + np.trace(si, axis1=1, axis2=2)
        if not _proved(np.trace(d, axis1=1, axis2=2), inverse_trace, RCOND).all():
            return super().step(damping)
        z = np.matmul(si, bp)                                                      # S^-1 B_shared^T
        flat = bp.reshape(F * s, -1)
        schur = a - flat.T @ z.reshape(F * s, -1)
        rhs = gg - flat.T @ np.matmul(si, gp[..., None]).ravel()
        scale = np.sqrt(np.maximum(np.diag(schur), 1e-300))
        ordered = np.linalg.lstsq(schur / np.outer(scale, scale), rhs / scale, rcond=1e-14)[0] / scale
        dl = np.zeros_like(gl)
        dl[:, :s] = np.matmul(si, (gp - np.matmul(bp, ordered))[..., None])[..., 0]
        for local, span, bt, ei, _, c, ga in solved:
            rest = ga - np.matmul(bt, ordered[span]) - np.matmul(dl[:, None, :s], c)[:, 0]
            dl[:, local] = np.matmul(ei, rest[..., None])[..., 0]
        dg = np.empty_like(ordered)
        dg[self._order] = ordered
        return dg, dl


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
    predicted), or the normal-equation blocks directly as a :class:`FrameBlocks` (a caller that knows
    its Jacobians' zero blocks); ``apply(state, dg, dl) -> state``. Stops when a step lowers chi-square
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
        system = linearise(state, residual)
        return system if isinstance(system, FrameBlocks) else FrameBlocks(*normal_blocks(*system))

    def converged(before, after, dg):
        return (before - after) * rough_dof <= chi2_step * after or after < rounding

    state, cost, residual, system, iterations, done = minimise(state, evaluate, blocks, apply, converged=converged,
                                                               max_iterations=max_iterations)
    return state, cost, residual, (system.a, system.b, system.d), iterations, done
