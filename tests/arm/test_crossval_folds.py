"""crossval.cross_validate leaves whole configurations out (issue 26, review 3), on a toy refit whose prediction
error is computed by hand.

The toy "model" is one 3D point, the mean of every sample the fit uses; each configuration puts its two markers
at the same place u_f (a configuration-specific error, like a pose the model misses). Leave-one-out then predicts
configuration f by the mean of the others, an error of |u_f - mean of the other u| that the test computes itself.
A fold that left out only the tool marker would keep u_f in the fit through the other marker and report a smaller,
optimistic error.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from calibrate.arm.crossval import cross_validate

F = 8


def _frames(u):
    observations = np.repeat(u[:, None, :], 2, axis=1)                    # (F, 2 markers, 3)
    return SimpleNamespace(pinned=np.ones(F, bool), moving=np.full(F, -1), groups=np.zeros(F, int),
                           observations=observations, n_frames=F)


def test_each_configuration_is_predicted_from_the_others_only():
    u = np.random.default_rng(2).normal(0.0, 1e-3, (F, 3))
    frames = _frames(u)
    calls = []

    def refit(left_out):
        calls.append(left_out.copy())
        used = ~left_out
        mean = frames.observations[used].mean(axis=0)
        return SimpleNamespace(residual=frames.observations - mean)

    in_sample = frames.observations - frames.observations.reshape(-1, 3).mean(axis=0)
    cv = cross_validate(refit, frames, np.zeros((F, 2), bool), 0, "tcp", in_sample)
    assert cv is not None and cv.method == "leave-one-out" and cv.configurations == F and len(calls) == F
    errors = [np.linalg.norm(u[f] - np.delete(u, f, axis=0).mean(axis=0)) for f in range(F)]
    assert cv.rms == pytest.approx(math.sqrt(np.mean(np.square(errors))), rel=1e-9)
    assert cv.maximum == pytest.approx(max(errors), rel=1e-9)
    assert cv.in_sample_rms < cv.rms                  # the in-sample residual flatters the model
    for left_out in calls:                            # a held configuration is out with every marker of it
        assert left_out.sum(axis=1).tolist().count(2) == 1 and left_out.sum() == 2
