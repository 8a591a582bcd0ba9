"""Closed-loop inverse kinematics (CLIK) in discrete time (seed, sections 4.3 and 4.6).

The iteration, for a constant target ``x_d`` and sampling time ``T``, is one of

- the Jacobian pseudo-inverse (eq. 4.16): ``q_{h+1} = q_h + gamma T J^+(q_h) e_h``;
- the weighted pseudo-inverse (eq. 4.1): ``J^+ = W^-1 J^T (J W^-1 J^T)^-1``, which moves the
  joints so as to minimise ``dq^T W dq``: a joint with a larger weight moves less;
- the Jacobian transpose (eq. 4.18): ``q_{h+1} = q_h + gamma T J^T(q_h) e_h``;

with ``e_h = x_d - k(q_h)`` (:meth:`calibrate.ik.Task.error`) and, optionally, a secondary task in
the null space of the primary one (eq. 4.54): ``+ T (I - J^+ J) dq0`` with ``dq0 = -k0 grad w(q)``,
``w(q) = 1/2 sum_i ((q_i - c_i) / (upper_i - lower_i))^2`` the distance from ``c``: the middle of
the joint ranges (``"mid-range"``, the seed's choice) or the start configuration (``"nearest"``,
which keeps a program's posture on a redundant arm).

Everything is vectorised over rows (many targets at once); a row stops when its error norm is
below the tolerance and, with a secondary task, its null-space step has settled; a row whose
secondary task has not settled within ``max_iterations`` then finishes the primary task alone
(up to ``max_iterations`` more: the secondary task is a preference, the target is not). Joint limits are
respected, never clipped: a revolute joint that ends outside its range is first turned by a whole
number of turns into it (the same pose); a row that still needs a joint beyond a limit is
reported (status ``"limit"``), as is a row that does not converge (``"unreachable"``).

The gain bounds of Theorems 1 and 2 (:mod:`.bounds`) are checked when a :class:`GainBounds` is
given; a gain outside them is a warning in the result, never printed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..kinematics.chain import REVOLUTE
from .task import Task, as_targets

METHODS = ("pinv", "weighted", "transpose")
SECONDARY = ("mid-range", "nearest")
CONVERGED, UNREACHABLE, LIMIT = "converged", "unreachable", "limit"


@dataclass(frozen=True)
class CLIKOptions:
    """How :func:`solve_ik` iterates. Times in s, gains in 1/s.

    Attributes
    ----------
    method : str
        ``"pinv"`` (eq. 4.16), ``"weighted"`` (eq. 4.1) or ``"transpose"`` (eq. 4.18).
    sampling_time : float
        ``T`` of the discrete-time algorithm, s. Only ``gain * sampling_time`` matters offline.
    gain : float or None
        ``gamma``, 1/s. Default ``1 / T`` for the pseudo-inverses (the Newton step, fastest in
        Theorem 1); the transpose needs an explicit gain (Theorem 2 bounds it by ``1 / (T delta^2)``).
    weights : tuple of float or None
        ``W = diag(weights)`` of the weighted pseudo-inverse, one positive weight per joint.
    secondary : str or None
        Null-space task: ``None``, ``"mid-range"`` or ``"nearest"`` (see the module docstring).
    secondary_gain : float or None
        ``k0``, 1/s. Default ``min_i (upper_i - lower_i)^2 / T``: a Newton step of ``w`` on the
        narrowest joint (steepest descent on ``w``, whose Hessian is ``diag(1 / range^2)``, is
        stable below twice that).
    tolerance : float
        Norm of the task error below which a row has converged (m and rad stacked).
    max_iterations : int
    secondary_tolerance : float
        Norm of the null-space step below which the secondary task has settled (rad or m).
    """

    method: str = "pinv"
    sampling_time: float = 1e-3
    gain: float | None = None
    weights: tuple[float, ...] | None = None
    secondary: str | None = None
    secondary_gain: float | None = None
    tolerance: float = 1e-10
    max_iterations: int = 200
    secondary_tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown CLIK method '{self.method}'; expected one of {', '.join(METHODS)}")
        if self.secondary is not None and self.secondary not in SECONDARY:
            raise ValueError(f"unknown secondary task '{self.secondary}'; expected None or one of {', '.join(SECONDARY)}")
        if not (self.sampling_time > 0 and math.isfinite(self.sampling_time)):
            raise ValueError(f"sampling_time must be positive, found {self.sampling_time}")
        for name in ("gain", "secondary_gain"):
            value = getattr(self, name)
            if value is not None and not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive, found {value}")
        if self.method == "transpose" and self.gain is None:
            raise ValueError("the Jacobian transpose needs an explicit gain (Theorem 2: gain < 1 / (T delta^2), "
                             "see calibrate.ik.gain_bounds)")
        if self.method == "weighted" and self.weights is None:
            raise ValueError("the weighted pseudo-inverse needs weights, one per joint")
        if self.weights is not None and not all(w > 0 and math.isfinite(w) for w in self.weights):
            raise ValueError(f"weights must be positive, found {self.weights}")
        if self.max_iterations < 0 or self.tolerance <= 0:
            raise ValueError("max_iterations must be >= 0 and tolerance > 0")

    @property
    def step(self) -> float:
        """``gamma T``, the dimensionless step of the primary task."""
        return (self.gain if self.gain is not None else 1.0 / self.sampling_time) * self.sampling_time


@dataclass(frozen=True, eq=False)
class IKResult:
    """Joint solutions with the evidence: errors, iterations, limits, warnings.

    Attributes
    ----------
    q : ndarray, shape (m, n)
        Solutions (rad or m); where a row did not converge, its iterate closest to the target.
    error : ndarray, shape (m, k)
        Task error ``x_d - k(q)`` at ``q`` (m and rad; the task's rows).
    initial_error : ndarray, shape (m,)
        ``||e_0||`` at the start configurations.
    iterations : ndarray of int, shape (m,)
    converged : ndarray of bool, shape (m,)
        Error norm below the tolerance.
    within_limits : ndarray of bool, shape (m,)
    status : tuple of str
        Per row ``"converged"``, ``"unreachable"`` (not converged) or ``"limit"`` (converged
        with a joint beyond its range).
    violations : tuple of tuple
        Per row, ``(joint index, value)`` of every joint beyond its range.
    history : ndarray, shape (iterations + 1, m) or None
        ``||e_h||`` per iteration (NaN once a row has stopped), when asked for.
    warnings : tuple of str
        Gains outside the bounds of Theorems 1 and 2, starts outside their region of attraction,
        rows not solved.
    """

    q: np.ndarray
    error: np.ndarray
    initial_error: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    within_limits: np.ndarray
    status: tuple[str, ...]
    violations: tuple[tuple[tuple[int, float], ...], ...]
    history: np.ndarray | None
    warnings: tuple[str, ...]
    options: CLIKOptions
    task_rows: tuple[int, ...]

    @property
    def ok(self) -> np.ndarray:
        """Rows solved: converged within the limits, shape (m,)."""
        return self.converged & self.within_limits

    @property
    def error_norm(self) -> np.ndarray:
        """``||e||`` per row, shape (m,)."""
        return np.linalg.norm(self.error, axis=1)


def _pinv(jacobian: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """(Weighted) pseudo-inverse of a stack (a, k, n): ``W^-1/2 (J W^-1/2)^+``, shape (a, n, k)."""
    if weights is None:
        return np.linalg.pinv(jacobian, rcond=1e-12)
    root = 1.0 / np.sqrt(weights)
    return root[None, :, None] * np.linalg.pinv(jacobian * root[None, None, :], rcond=1e-12)


def weighted_pseudo_inverse(jacobian, weights=None) -> np.ndarray:
    """``W^-1 J^T (J W^-1 J^T)^-1`` of eq. 4.1 for a stack of Jacobians (a, k, n) and ``W = diag(weights)`` (n,)
    (None: the plain pseudo-inverse), computed as ``W^-1/2 (J W^-1/2)^+``; shape (a, n, k)."""
    return _pinv(np.asarray(jacobian, dtype=float), None if weights is None else np.asarray(weights, dtype=float))


def into_limits(task: Task, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Turn revolute joints outside their range by whole turns into it (closest to ``reference``).

    Where no whole turn brings a joint inside, it is turned to the equivalent angle nearest its
    range (still outside: the row is reported with the value a person can read).
    """
    q = q.copy()
    limits = task.chain.limits
    for i, joint in enumerate(task.chain.joints):
        if joint.kind != REVOLUTE:
            continue
        lower, upper = limits[i]
        outside = (q[:, i] < lower) | (q[:, i] > upper)
        for r in np.flatnonzero(outside & np.isfinite(q[:, i])):
            turns = np.arange(math.floor((lower - q[r, i]) / (2 * math.pi)), math.ceil((upper - q[r, i]) / (2 * math.pi)) + 1)
            candidates = q[r, i] + 2 * math.pi * turns
            inside = candidates[(candidates >= lower) & (candidates <= upper)]
            if inside.size:
                q[r, i] = inside[np.argmin(np.abs(inside - reference[r, i]))]
            else:
                q[r, i] = candidates[np.argmin(np.maximum(lower - candidates, candidates - upper))]
    return q


def solve_ik(task: Task, targets, start, options: CLIKOptions = CLIKOptions(), *, bounds=None,
             record: bool = False) -> IKResult:
    """Solve ``k(q) = x_d`` for every target by CLIK from the start configurations.

    Parameters
    ----------
    task : Task
        The chain and the rows asked for.
    targets : array-like, shape (m, 4, 4) or (m, 3)
        Tool frames (or tool points) in the chain's root frame, m. Rows the task does not ask
        for are ignored.
    start : array-like, shape (n,) or (m, n)
        Start configurations ``q_0`` (rad or m); also the centre of the ``"nearest"`` secondary task.
    options : CLIKOptions
    bounds : GainBounds, optional
        Constants of Lemma 1 / Theorems 1-2 for this task: the gain and the initial errors are
        checked against them (warnings in the result).
    record : bool
        Keep ``||e_h||`` of every iteration in ``history``.

    Returns
    -------
    IKResult
    """
    targets = as_targets(targets)
    start = np.atleast_2d(np.asarray(start, dtype=float))
    n = task.n_joints
    if start.shape[1] != n:
        raise ValueError(f"start has {start.shape[1]} readings for the {n} joints of {task.chain.name}")
    m = max(len(targets), len(start))
    if len(targets) not in (1, m) or len(start) not in (1, m):
        raise ValueError(f"{len(targets)} targets for {len(start)} start configurations")
    targets = np.broadcast_to(targets, (m, 4, 4)).copy()
    start = np.broadcast_to(start, (m, n)).copy()
    weights = None
    if options.method == "weighted":
        weights = np.asarray(options.weights, dtype=float)
        if weights.shape != (n,):
            raise ValueError(f"{weights.size} weights for {n} joints")
    step = options.step
    T = options.sampling_time
    limits = task.chain.limits
    span = limits[:, 1] - limits[:, 0]
    if options.secondary is not None:
        centre = np.broadcast_to(limits.mean(axis=1), (m, n)) if options.secondary == "mid-range" else start
        k0 = options.secondary_gain if options.secondary_gain is not None else float(np.min(span ** 2)) / T
    q = start.copy()
    k = task.n_rows
    error = np.full((m, k), np.nan)
    initial = np.full(m, np.nan)
    iterations = np.zeros(m, dtype=int)
    converged = np.zeros(m, dtype=bool)
    active = np.ones(m, dtype=bool)
    best_norm, best_q, best_error = np.full(m, np.inf), q.copy(), error.copy()
    history = []
    for h in range(options.max_iterations + 1):
        idx = np.flatnonzero(active)
        if not idx.size:
            break
        jacobian, tool = task.jacobian(q[idx])
        e = task.error(tool, targets[idx])
        norm = np.linalg.norm(e, axis=1)
        error[idx] = e
        if h == 0:
            initial[:] = norm
        if record:
            row = np.full(m, np.nan)
            row[idx] = norm
            history.append(row)
        better = norm < best_norm[idx]
        best_norm[idx[better]], best_q[idx[better]], best_error[idx[better]] = norm[better], q[idx[better]], e[better]
        finite = np.isfinite(norm) & np.isfinite(q[idx]).all(axis=1)
        reached = finite & (norm <= options.tolerance)
        converged[idx] = reached
        iterations[idx] = h
        if h == options.max_iterations:
            break
        if options.method == "transpose":
            dq = step * np.einsum("akn,ak->an", jacobian, e)
            inverse = _pinv(jacobian, None) if options.secondary is not None else None
        else:
            inverse = _pinv(jacobian, weights)
            dq = step * np.einsum("ank,ak->an", inverse, e)
        settled = np.ones(idx.size, dtype=bool)
        if options.secondary is not None:
            qdot0 = -k0 * (q[idx] - centre[idx]) / span ** 2
            projected = qdot0 - np.einsum("ank,akj,aj->an", inverse, jacobian, qdot0)
            null_step = T * projected
            settled = np.linalg.norm(null_step, axis=1) <= options.secondary_tolerance
            dq = dq + null_step
        done = (reached & settled) | ~finite
        moving = ~done
        q[idx[moving]] += np.where(np.isfinite(dq[moving]), dq[moving], np.nan)
        active[idx[done]] = False
    missed = ~converged & np.isfinite(best_norm)  # a row that did not converge returns its closest iterate
    q[missed], error[missed] = best_q[missed], best_error[missed]
    if options.secondary is not None and active.any():
        # the secondary task has not settled: finish the primary task alone from where it stands
        rows = np.flatnonzero(active)
        finish = solve_ik(task, targets[rows], q[rows], replace(options, secondary=None), record=record)
        q[rows], error[rows], converged[rows] = finish.q, finish.error, finish.converged
        iterations[rows] += finish.iterations
        for norms in (finish.history[1:] if record else ()):
            row = np.full(m, np.nan)
            row[rows] = norms
            history.append(row)
    q_final = into_limits(task, q, start)
    if not np.array_equal(q_final, q, equal_nan=True):  # whole turns change nothing, but recompute exactly
        _, tool = task.jacobian(q_final)
        error = task.error(tool, targets)
    lower, upper = limits[:, 0], limits[:, 1]
    beyond = (q_final < lower) | (q_final > upper)
    within = ~beyond.any(axis=1)
    violations = tuple(tuple((int(i), float(q_final[r, i])) for i in np.flatnonzero(beyond[r])) for r in range(m))
    status = tuple(UNREACHABLE if not converged[r] else (LIMIT if not within[r] else CONVERGED) for r in range(m))
    warnings = gain_warnings(options, bounds, initial) + row_warnings(converged, within, options)
    return IKResult(q=q_final, error=error, initial_error=initial, iterations=iterations, converged=converged,
                    within_limits=within, status=status, violations=violations,
                    history=np.array(history) if record else None, warnings=tuple(warnings), options=options,
                    task_rows=task.rows)


def row_warnings(converged: np.ndarray, within_limits: np.ndarray, options: CLIKOptions) -> list[str]:
    """Warnings counting the rows not reached and the rows that need a joint beyond its limit."""
    m, out = len(converged), []
    unreached = int((~converged).sum())
    if unreached:
        out.append(f"{unreached} of {m} targets not reached to {options.tolerance:g} within "
                   f"{options.max_iterations} iterations")
    limited = int((converged & ~within_limits).sum())
    if limited:
        out.append(f"{limited} of {m} targets need a joint beyond its limit")
    return out


def gain_warnings(options: CLIKOptions, bounds, initial: np.ndarray) -> list[str]:
    """Warnings for a gain outside the bound of Theorem 1 (pseudo-inverse) or 2 (transpose)."""
    T = options.sampling_time
    gain = options.step / T
    worst = float(np.nanmax(initial)) if np.isfinite(initial).any() else None
    if bounds is None:
        if options.method != "transpose" and options.step >= 2.0:
            return [f"gain {options.step:g}/T is outside the bound of Theorem 1 (gain < 2/T): the pseudo-inverse "
                    "CLIK is not guaranteed to converge"]
        if options.method == "transpose":
            return ["no GainBounds given: the transpose gain cannot be checked against Theorem 2 (gain < 1/(T delta^2))"]
        return []
    return list(bounds.check(options.method, gain, T, worst))
