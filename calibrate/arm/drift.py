"""Slow common motion of the markers that should stand still during a sweep: the capture frame drifting (issue 27, item 4).

A camera or its stand settling, a tripod on a floor that gives, the robot's mount creeping: every
marker moves by the same slowly changing vector while the sweep lasts. The calibration has no term
for it, and the sweep's own joint absorbs much of it: its axis is located by that sweep, so a drift
bends the axis and its free angles rather than showing in the residual (a 0.5 mm ramp leaves
0.15 mm). The markers the sweep does not move cannot absorb it: those on the links before its joint
(the refinement's residuals there) and on the base (their positions). A joint off its home reading
leaves them a constant, a knocked marker one marker's step; a drift, a trend in time common to all.

Per sweep, with each still marker's own mean removed, one trend common to them, ``c1 P1(t) + c2 P2(t)``
(Legendre polynomials over the sweep's frames, 3D coefficients), is fitted: its chi-square against
the sweep's noise (6 degrees of freedom) must exceed the false-alarm level of the other assumption
tests, and the displacement it describes ``DRIFT_FLOOR``. A sweep of the first joint with no base
marker has nothing still to look at and is not tested.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: chi-square of 6 degrees of freedom at a false-alarm rate of 1e-6 (as the refinement's assumption tests)
DRIFT_CHI2 = 39.0
#: a common trend that moves the markers by less than this (m) is not worth a reason
DRIFT_FLOOR = 1e-4
#: a marker seen in fewer frames of the sweep does not enter the test
MIN_FRAMES = 20


@dataclass(frozen=True)
class Drift:
    """The common trend found in one sweep (m)."""

    joint: int             #: 1-based, the sweep's joint
    file: str
    displacement: float    #: largest distance of the common trend from its value at the first frame, m
    chi2: float
    markers: int

    def reason(self) -> str:
        return (f"sweep of joint {self.joint} ({self.file}): the {self.markers} markers it does not move drifted "
                f"together by {self.displacement * 1e3:.2f} mm during the sweep (a trend common to them, chi-square "
                f"{self.chi2:.0f} of 6 degrees of freedom): the camera or its stand moving, or the robot's mount (or, "
                "where the model lacks a joint compliance, the joints before it giving as the load changes), not one "
                "joint off home or one marker; the calibration took part of it for the joint's motion: capture the "
                "sweep again with the capture system still")


def _basis(frames: int) -> np.ndarray:
    """(frames, 3): 1, P1, P2 over the sweep's frames."""
    t = np.linspace(-1.0, 1.0, frames)
    return np.stack([np.ones(frames), t, 1.5 * t * t - 0.5], axis=1)


def common_trend(residual: np.ndarray, used: np.ndarray, sigma: float):
    """(displacement m, chi-square, markers) of the trend common to still markers' residuals (T, S, 3) over the
    ``used`` samples (T, S), each marker's own mean removed; None with fewer than two markers seen in
    ``MIN_FRAMES`` frames."""
    T = residual.shape[0]
    basis = _basis(T)
    seen = [m for m in range(residual.shape[1]) if used[:, m].sum() >= MIN_FRAMES]
    if len(seen) < 2 or not sigma > 0:
        return None
    rows, values = [], []
    for m in seen:
        frames = np.flatnonzero(used[:, m])
        rows.append(basis[frames, 1:] - basis[frames, 1:].mean(axis=0))
        values.append(residual[frames, m] - residual[frames, m].mean(axis=0))
    design, target = np.concatenate(rows), np.concatenate(values)
    normal = design.T @ design
    coefficients = np.linalg.solve(normal, design.T @ target)               # (2, 3)
    chi2 = float(np.einsum("ij,ik,kj->", coefficients, normal, coefficients)) / sigma ** 2
    path = basis[:, 1:] @ coefficients                                      # (T, 3)
    displacement = float(np.linalg.norm(path - path[0], axis=1).max())
    return displacement, chi2, len(seen)


def sweep_drifts(refinement, spans, sweeps, links, captures) -> list[Drift]:
    """The sweeps of a refinement whose still markers drifted together (see the module docstring).

    ``spans``: 0-based joint -> slice of the refinement's frames; ``sweeps``: the session's sweeps;
    ``links``: label -> link (0: base); ``captures``: 0-based joint -> its sweep's capture.
    """
    if refinement is None or refinement.residual is None:
        return []
    out = []
    for sweep in sorted(sweeps, key=lambda s: s.joint):
        span = spans[sweep.joint]
        residual, used = refinement.residual[span], refinement.used[span]
        samples = int(used.sum())
        if not samples:
            continue
        sigma = math.sqrt(float((residual[used] ** 2).sum()) / (3 * samples))
        still = [m for m, label in enumerate(refinement.labels) if links.get(label, 0) <= sweep.joint]
        parts, seen = [residual[:, still]], [used[:, still]]
        capture = captures[sweep.joint]
        for label in capture.labels:
            if links.get(label) == 0:                          # a base marker: its positions are its residual
                path = capture.marker(label)
                finite = np.isfinite(path).all(axis=1)
                if finite.sum() >= MIN_FRAMES and len(path) == residual.shape[0]:
                    parts.append(np.where(finite[:, None], path - path[finite].mean(axis=0), 0.0)[:, None])
                    seen.append(finite[:, None])
        found = common_trend(np.concatenate(parts, axis=1), np.concatenate(seen, axis=1), sigma)
        if found is None:
            continue
        displacement, chi2, markers = found
        if chi2 > DRIFT_CHI2 and displacement > DRIFT_FLOOR:
            out.append(Drift(joint=sweep.joint + 1, file=sweep.capture.name, displacement=displacement, chi2=chi2,
                             markers=markers))
    return out
