"""The constants of Lemma 1 and the gain bounds of Theorems 1 and 2 (seed, section 4.6.2).

Over a joint domain ``Q`` (a box of readings) the task ``x = k(q)`` satisfies

i)   ``||J(q)|| <= delta``                          (largest singular value),
ii)  ``sigma_min(J(q) J(q)^T) >= beta``              (smallest singular value; 0 at a singularity),
iii) ``||k(q + dq) - k(q) - J(q) dq|| <= nu_k ||dq||^2`` with, by Lemma 1,
     ``nu_k = sqrt(m) / 2 max_i nu_i``, ``nu_i`` bounding the norm of the Hessian of row ``i``.

Then (eq. 4.17) ``||J^+|| <= delta' = delta / beta``, and

- Theorem 1 (pseudo-inverse, eq. 4.16): convergence for ``0 < gamma <= 1/T`` if
  ``||e_0|| < 1 / (gamma T nu_k delta'^2)`` (4.24), for ``1/T < gamma < 2/T`` if
  ``||e_0|| < (2 - gamma T) / (gamma^2 T^2 nu_k delta'^2)`` (4.25): the gain bound is ``2/T``;
- Theorem 2 (transpose, eq. 4.18): for ``0 < gamma < 1 / (T delta^2)`` if
  ``||e_0|| < beta / (gamma T nu_k delta^2)`` (4.44).

The bounds on ``||e_0||`` are the regions of attraction these sufficient conditions prove.

The constants are estimated numerically: the extremes over ``samples`` configurations drawn
uniformly from ``Q`` (from the ``numpy.random.Generator`` given), then refined by a bounded local
optimisation (L-BFGS-B) from the best few samples. This is an estimate of a supremum, not a
certified bound. Orientation rows have no task function whose Jacobian is the geometric one; their
"Hessian" is the symmetric part of the derivative of the Jacobian row, which is what the
second-order term of ``log(R(q + dq) R(q)^T)`` is made of. Hessians are central differences of the
analytic Jacobian (step 1e-5, error about 1e-10).

Two readings of the seed's section 4.6.3, found while reproducing it (see docs/compensation.md): its
``beta = 9.58`` is the *largest* singular value of ``J J^T`` over the domain (``delta^2``: 3.0955^2 =
9.582), not the smallest of assumption ii) (0.2929 there; the smallest cannot exceed ``delta^2``);
this module reports both (``beta`` and ``jjt_max``). Its ``nu_k = 3.09`` lies 0.4 % below the
supremum of Lemma 1's constant (3.1031, at q1 = 67 deg, q2 = q3 = -45 deg): a sampled maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .task import Task

HESSIAN_STEP = 1e-5


@dataclass(frozen=True, eq=False)
class GainBounds:
    """The constants of assumptions i)-iii) over a joint domain, and the bounds they give.

    Attributes
    ----------
    delta : float
        ``max ||J||`` over the domain (assumption i).
    beta : float
        ``min sigma_min(J J^T)`` over the domain (assumption ii); 0 when the task has more rows
        than joints or the domain holds a singularity.
    nu : float
        ``nu_k`` of Lemma 1: ``sqrt(m)/2 max_i nu_i``.
    hessian_bounds : ndarray, shape (m,)
        ``nu_i``: the largest Hessian norm of each task row.
    jjt_max : float
        ``max ||J J^T||`` (= ``delta^2``; what the seed's section 4.6.3 prints as beta).
    domain : ndarray, shape (n, 2)
        Lower and upper readings of the box ``Q`` (rad or m).
    samples : int
        Configurations sampled before the local refinement.
    where : dict
        ``"delta"``, ``"beta"``, ``"nu"`` -> the configuration (n,) where each extreme was found.
    warnings : tuple of str
    """

    delta: float
    beta: float
    nu: float
    hessian_bounds: np.ndarray
    jjt_max: float
    domain: np.ndarray
    samples: int
    where: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def delta_prime(self) -> float:
        """``delta' = delta / beta`` (eq. 4.17), inf when ``beta`` is 0."""
        return self.delta / self.beta if self.beta > 0 else math.inf

    @staticmethod
    def pinv_gain_limit(sampling_time: float) -> float:
        """Theorem 1: the pseudo-inverse CLIK converges for gains below ``2/T`` (1/s)."""
        return 2.0 / sampling_time

    def transpose_gain_limit(self, sampling_time: float) -> float:
        """Theorem 2: the transpose CLIK converges for gains below ``1 / (T delta^2)`` (1/s)."""
        return 1.0 / (sampling_time * self.delta ** 2)

    def pinv_region(self, gain: float, sampling_time: float) -> float:
        """Largest ``||e_0||`` of Theorem 1's region of attraction (4.24, 4.25); 0 outside the gain bound."""
        gt = gain * sampling_time
        scale = self.nu * self.delta_prime ** 2
        if not (gt > 0 and math.isfinite(scale)) or gt >= 2.0:
            return 0.0
        return 1.0 / (gt * scale) if gt <= 1.0 else (2.0 - gt) / (gt ** 2 * scale)

    def transpose_region(self, gain: float, sampling_time: float) -> float:
        """Largest ``||e_0||`` of Theorem 2's region of attraction (4.44); 0 outside the gain bound."""
        gt = gain * sampling_time
        if not gt > 0 or gain >= self.transpose_gain_limit(sampling_time) or self.beta <= 0:
            return 0.0
        return self.beta / (gt * self.nu * self.delta ** 2)

    def check(self, method: str, gain: float, sampling_time: float, initial_error: float | None = None) -> tuple[str, ...]:
        """Warnings for a gain outside its theorem's bound, or a start outside the region of attraction.

        Parameters
        ----------
        method : str
            ``"pinv"`` or ``"weighted"`` (Theorem 1; its gain bound holds for any ``J^+`` with
            ``J J^+ = I``, the region is the plain pseudo-inverse's) or ``"transpose"`` (Theorem 2).
        gain : float
            ``gamma``, 1/s.
        initial_error : float, optional
            The largest ``||e_0||`` (m and rad stacked).
        """
        out = list(self.warnings)
        T = sampling_time
        if method == "transpose":
            limit, region, theorem = self.transpose_gain_limit(T), self.transpose_region(gain, T), "Theorem 2"
            bound_text = f"1/(T delta^2) = {limit * T:.4g}/T"
        else:
            limit, region, theorem = self.pinv_gain_limit(T), self.pinv_region(gain, T), "Theorem 1"
            bound_text = "2/T"
        if gain >= limit:
            out.append(f"gain {gain * T:.4g}/T is outside the bound of {theorem} (gain < {bound_text}): "
                       f"the {method} CLIK is not guaranteed to converge")
        elif initial_error is not None and initial_error >= region:
            out.append(f"initial error {initial_error:.4g} is outside the region of attraction {theorem} proves "
                       f"for gain {gain * T:.4g}/T (||e_0|| < {region:.4g}): a sufficient condition, so convergence "
                       "is not guaranteed, not excluded")
        return tuple(out)


def hessians(task: Task, q, step: float = HESSIAN_STEP) -> np.ndarray:
    """Symmetrised Hessians of the task rows at readings ``q`` (s, n), shape (s, m, n, n).

    Central differences of the analytic Jacobian: ``H_r[i, j] = d J[r, i] / d q_j``, then
    ``(H + H^T) / 2`` (exact Hessians for the position rows, see the module docstring).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    s, n = q.shape
    offsets = np.concatenate([np.eye(n), -np.eye(n)]) * step           # (2n, n)
    shifted = (q[:, None, :] + offsets[None]).reshape(-1, n)
    jacobian, _ = task.jacobian(shifted)
    jacobian = jacobian.reshape(s, 2 * n, task.n_rows, n)
    derivative = (jacobian[:, :n] - jacobian[:, n:]) / (2 * step)     # (s, j, r, i)
    h = np.transpose(derivative, (0, 2, 3, 1))                          # (s, r, i, j)
    return 0.5 * (h + np.swapaxes(h, 2, 3))


def _singular(task: Task, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per configuration (s, n): ||J|| and sigma_min(J J^T), shape (s,) each."""
    jacobian, _ = task.jacobian(q)
    singular = np.linalg.svd(jacobian, compute_uv=False)
    smallest = singular[:, -1] ** 2 if task.n_rows <= task.n_joints else np.zeros(len(q))
    return singular[:, 0], smallest


def _hessian_norms(task: Task, q: np.ndarray) -> np.ndarray:
    """Per configuration (s, n): the spectral norm of each row's Hessian, shape (s, m)."""
    return np.linalg.norm(hessians(task, q), 2, axis=(2, 3))


def gain_bounds(task: Task, domain=None, *, rng: np.random.Generator, samples: int = 4000,
                refine: int = 4) -> GainBounds:
    """Estimate ``delta``, ``beta`` and ``nu_k`` over a joint domain (see the module docstring).

    Parameters
    ----------
    task : Task
    domain : array-like, shape (n, 2), optional
        Lower and upper readings of the box ``Q`` (rad or m); default the chain's joint limits.
    rng : numpy.random.Generator
        Draws the sampled configurations.
    samples : int
        Configurations sampled uniformly in the domain.
    refine : int
        Best samples each extreme is refined from by L-BFGS-B (0: the sampled extremes only).
    """
    from scipy.optimize import minimize

    domain = task.chain.limits if domain is None else np.asarray(domain, dtype=float)
    n = task.n_joints
    if domain.shape != (n, 2) or not np.all(domain[:, 0] <= domain[:, 1]) or not np.isfinite(domain).all():
        raise ValueError(f"domain must be (lower, upper) readings for the {n} joints, found {np.asarray(domain).tolist()}")
    if samples < 1:
        raise ValueError(f"samples must be at least 1, found {samples}")
    q = domain[:, 0] + (domain[:, 1] - domain[:, 0]) * rng.random((samples, n))
    largest, smallest = _singular(task, q)
    norms = _hessian_norms(task, q)
    box = [tuple(limit) for limit in domain]

    def best(values: np.ndarray, objective, sign: float) -> tuple[float, np.ndarray]:
        order = np.argsort(sign * values)[:max(refine, 1)]
        value, where = float(values[order[0]]), q[order[0]]
        for start in q[order[:refine]]:
            found = minimize(lambda x: sign * objective(x), start, method="L-BFGS-B", bounds=box)
            candidate = float(objective(found.x))
            if sign * candidate < sign * value:
                value, where = candidate, np.asarray(found.x, dtype=float)
        return value, where

    delta, at_delta = best(largest, lambda x: _singular(task, x[None])[0][0], -1.0)
    beta, at_beta = best(smallest, lambda x: _singular(task, x[None])[1][0], 1.0)
    per_row = np.empty(task.n_rows)
    at_nu, top = None, -1.0
    for r in range(task.n_rows):
        per_row[r], where = best(norms[:, r], lambda x, r=r: _hessian_norms(task, x[None])[0, r], -1.0)
        if per_row[r] > top:
            top, at_nu = per_row[r], where
    warnings = []
    if task.n_rows > n:
        warnings.append(f"the task has {task.n_rows} rows for {n} joints: J J^T is singular (beta = 0), "
                        "Theorems 1 and 2 do not apply")
    elif beta <= 1e-9 * delta ** 2:
        warnings.append("the domain reaches a singularity (beta = 0): Theorems 1 and 2 do not apply; "
                        "narrow the domain")
        beta = 0.0
    return GainBounds(delta=delta, beta=max(beta, 0.0), nu=math.sqrt(task.n_rows) / 2.0 * float(per_row.max()),
                      hessian_bounds=per_row, jjt_max=delta ** 2, domain=domain.copy(), samples=samples,
                      where={"delta": at_delta, "beta": at_beta, "nu": at_nu}, warnings=tuple(warnings))
