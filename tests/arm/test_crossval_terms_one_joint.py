"""A fold's kept non-geometric terms of one joint add up (issue 26, mutant r6-crossval-terms-one-joint).

A joint may keep both its compliance (regressor tau) and its backlash (regressor side / 2); each fold refits
both, moving the joint by the sum of the two terms. The toy refit here is linear and written by hand: a frame's
residual is its deflected reading less the reading the arm took, so the refit's terms are the true ones
exactly, and both must be applied to the same joint (a fancy ``+=`` with the joint twice applies one of them).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from calibrate.arm.crossval import refit_terms


@dataclass(frozen=True)
class _Frames:
    configurations: np.ndarray


def test_a_joints_compliance_and_backlash_are_both_refitted_and_applied():
    rng = np.random.default_rng(3)
    frames = 40
    q = rng.uniform(-1.0, 1.0, (frames, 2))
    tau = 30.0 * np.sin(q[:, 0] + 0.3)                          # joint 1's gravity torque changes sign
    regressors = np.column_stack([tau, np.sign(tau) / 2.0])
    truth = np.array([2e-5, -1.5e-3])                          # c (rad/(N m)) and b (rad), both on joint 1
    taken = q.copy()
    taken[:, 0] += regressors @ truth

    def refit(moved):
        residual = moved.configurations - taken
        return SimpleNamespace(residual=residual, used=np.ones(residual.shape, dtype=bool), values=None)

    refinement = refit_terms(refit, _Frames(q), regressors, np.array([1e-5, -1e-3]), np.array([0, 0]))
    assert np.abs(refinement.residual).max() < 1e-12
