"""The session model's residuals: observed minus predicted marker positions, and their cost."""

from __future__ import annotations

import numpy as np

from ..parallel import ordered_map
from .model import Parameters, SessionModel
from .moments import MIN_RUN_FRAMES, frame_pieces, prediction_coefficients, predictions, threaded


def residual_of(model: SessionModel, p: Parameters, block_frames: int = 4096, mask: np.ndarray | None = None,
                min_run: int = MIN_RUN_FRAMES):
    """Observed minus predicted for every frame, (F, M, 3); 0 where a sample is missing.

    Built block by block in one output array (blocks side by side on threads, their costs added
    in order); with ``mask`` (F, M) also the cost, the sum of the squared residuals of the
    ``mask`` samples: then ``(residual, cost)``. A sweep's predictions (a run of at least
    ``min_run`` frames, :func:`~calibrate.arm.moments.sweep_runs`) are affine functions of its
    angles' basis, evaluated from their coefficients (:func:`~calibrate.arm.moments.predictions`);
    every other frame's come from the model's chain.
    """
    obs = model.frames.observations
    out = np.empty(obs.shape)
    parts, runs = frame_pieces(model.frames, block_frames, min_run)
    model.keep_predictions(p, sum(frames.stop - frames.start for frames, run in parts if run is None))
    fitted = prediction_coefficients(model, p, [first for first, _ in runs])

    def block(piece):
        frames, run = piece
        part = out[frames]
        predicted = model.predict(p, frames) if run is None else predictions(p, frames, fitted[run])
        np.subtract(obs[frames], predicted, out=part)
        part[~np.isfinite(obs[frames])] = 0.0
        return 0.0 if mask is None else cost_of(part, mask[frames])

    cost = 0.0
    for share in ordered_map(block, parts, threads=threaded(parts)):
        cost += share
    return out if mask is None else (out, cost)


def cost_of(residual: np.ndarray, mask: np.ndarray, block_frames: int = 4096) -> float:
    """Sum of the squared residuals (F, M, 3) of the ``mask`` (F, M) samples, block by block (no full-size copy)."""
    cost = 0.0
    for s in range(0, len(residual), block_frames):
        frames = slice(s, s + block_frames)
        cost += float(((residual[frames] * mask[frames][..., None]) ** 2).sum())
    return cost
