"""The refinement's standard deviations are scaled by the noise its residuals imply (issue 26):
``correlation factor x cost / (3 N - G - free angles)``, N the samples used, G the parameters. Counting 3N
degrees of freedom makes every std too small (1.4 % on the sample, 18.6 % on a single-target session); leaving
the factor out makes them 2-3 times too small under smoothed noise. The coverage tests (tests/arm/test_uncertainty.py,
bench/coverage.py) see the factor; a few per cent need hundreds of sessions, so here the variance the covariance is
scaled by is compared with the one recomputed from the refinement's own residuals."""

from __future__ import annotations

import pytest
from support import simulated

import calibrate.arm.refine as refine
from calibrate.arm.pipeline import ArmOptions, calibrate_arm


@pytest.mark.parametrize("options", [dict(frames=80, noise=0.3e-3, noise_correlation=0.6),
                                     dict(frames=120, noise=0.3e-3, markers_per_link=1, last_link_markers=1)],
                         ids=["AR(1) noise", "few markers"])
def test_the_covariance_is_scaled_by_the_residual_variance_over_its_degrees_of_freedom(tmp_path, monkeypatch, options):
    sim, session = simulated(tmp_path, "melfa_rv2a", seed=4, **options)
    variances = []
    original = refine._covariance
    monkeypatch.setattr(refine, "_covariance", lambda schur, variance: variances.append(variance) or original(schur, variance))
    result = calibrate_arm(session, ArmOptions(), captures=sim.captures).refinement
    used = result.used
    samples = int(used.sum())
    parameters = result.covariance.shape[0]
    free_angles = int((~result.pinned & used.any(axis=1)).sum())
    cost = float((result.residual[used] ** 2).sum())
    expected = result.correlation_factor * cost / (3 * samples - parameters - free_angles)
    assert variances[-1] == pytest.approx(expected, rel=1e-9)
    # the parameters and the free angles are a share of the samples' coordinates that the dof must not forget
    assert (parameters + free_angles) / (3 * samples) > 0.01
    if options.get("noise_correlation"):
        assert result.correlation_factor > 2.0
