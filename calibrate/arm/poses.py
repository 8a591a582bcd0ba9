"""Static poses: a whole-model maximum-likelihood calibration from the nominal model.

With static poses (FIGAROH's protocol, most laser-tracker and motion-capture calibrations) every
frame shows the robot at known readings of every joint; nothing moves one joint at a time, so
there is no closed form. The fit starts from the nominal table:

1. :func:`register`: the base pose and each marker's position on its link, with the nominal
   geometry, by alternating rigid registration (each marker's position is the mean of its samples
   brought into its link frame; the base is the Kabsch fit of the predicted to the observed
   positions), started from the link origins.
2. :func:`identifiable`: which DH parameters these poses determine. The refinement's Fisher
   information, reduced by the base and the markers, is factored by pivoted Cholesky, each
   parameter scaled by its own information before the reduction; a parameter whose remaining
   share falls below 1e-10 is not determined (in the span of the base, the markers or the other
   parameters) and stays at the nominal's value. FIGAROH selects by
   QR of the regressor; this is the same test on the normal equations.
3. :func:`calibrate.arm.refine.refine_arm` over every sample, outliers rejected.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.chain import chain_from_dh
from ..kinematics.geometry import transform_from_points
from .model import FrameSet, free_parameters
from .refine import Refinement, information, refine_arm

#: remaining share of a parameter's own information below which it is not determined
RELATIVE_PIVOT = 1e-10


def _link_poses(rows, frames: FrameSet, theta=None) -> np.ndarray:
    q = np.array(frames.configurations, dtype=float)
    if theta is not None:
        moving = frames.moving >= 0
        q[np.flatnonzero(moving), frames.moving[moving]] = theta[moving]
    return chain_from_dh(rows).link_poses(q)                                     # (F, n+1, 4, 4)


def register(rows, frames: FrameSet, marker_links, *, iterations: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """The base (DH frame 0 in the capture frame) and the markers' positions on their links, nominal geometry.

    Parameters
    ----------
    rows : sequence of DHRow
    frames : FrameSet
        Observations (F, M, 3) and every frame's readings.
    marker_links : sequence of int
        Link (1..n) of each marker.

    Returns
    -------
    base : ndarray, shape (4, 4)
    local : ndarray, shape (M, 3)
        NaN for a marker never seen.
    """
    links = np.asarray(marker_links, dtype=int)
    poses = _link_poses(rows, frames)[:, links]                                  # (F, M, 4, 4)
    observed = frames.observations
    seen = np.isfinite(observed).all(axis=2)
    local = np.zeros((len(links), 3))
    base = transform_from_points(poses[..., :3, 3][seen], observed[seen])
    inverse_rotation = np.swapaxes(poses[..., :3, :3], -1, -2)
    for _ in range(iterations):
        in_base = (observed - base[:3, 3]) @ base[:3, :3]                           # (F, M, 3): B^-1 p
        in_link = np.einsum("fmij,fmj->fmi", inverse_rotation, in_base - poses[..., :3, 3])
        counts = seen.sum(axis=0)
        new_local = np.where(counts[:, None] > 0, np.where(seen[..., None], in_link, 0.0).sum(axis=0)
                             / np.maximum(counts, 1)[:, None], np.nan)
        predicted = np.einsum("fmij,mj->fmi", poses[..., :3, :3], np.nan_to_num(new_local)) + poses[..., :3, 3]
        new_base = transform_from_points(predicted[seen], observed[seen])
        change = max(float(np.nanmax(np.abs(new_local - local))), float(np.abs(new_base - base).max()))
        local, base = new_local, new_base
        if change < 1e-13:
            break
    return base, local


def identifiable(rows, fixed, frames: FrameSet, marker_links, local, base, theta) -> set[tuple[int, str]]:
    """The DH parameters (row, key) beyond ``fixed`` that these frames do not determine.

    See the module docstring; ``local`` (M, 3), ``base`` (4, 4) and ``theta`` (F,) are where the
    information is evaluated (the registered nominal).
    """
    free = free_parameters(rows, fixed)
    if not free:
        return set()
    info = information(rows, base, fixed, frames, marker_links, local, theta)
    k = 6 + len(free)
    rows_index = np.arange(6, k)
    others = np.r_[np.arange(6), np.arange(k, info.shape[0])]
    reduced = info[np.ix_(rows_index, rows_index)] - info[np.ix_(rows_index, others)] @ np.linalg.lstsq(
        info[np.ix_(others, others)], info[np.ix_(others, rows_index)], rcond=None)[0]
    # scaled by the information each parameter has alone (before the base and the markers take their
    # share): a parameter the base or a marker absorbs keeps only round-off of it and is not determined
    scale = np.sqrt(np.maximum(np.diag(info)[rows_index], 1e-300))
    work = reduced / np.outer(scale, scale)
    remaining = list(range(len(free)))
    determined = []
    while remaining:
        diagonal = np.array([work[i, i] for i in remaining])
        best = int(np.argmax(diagonal))
        if diagonal[best] <= RELATIVE_PIVOT:
            break
        pivot = remaining.pop(best)
        determined.append(pivot)
        column = work[:, pivot] / np.sqrt(work[pivot, pivot])
        work = work - np.outer(column, column)
    return {free[i] for i in remaining}


def fit_poses(rows, fixed, frames: FrameSet, marker_links, labels, *, robust: bool = True,
              max_iterations: int = 50) -> tuple[Refinement, set]:
    """The whole-model fit of static poses (and any sweeps among ``frames``) from the nominal ``rows``.

    Returns the refinement and the parameters left at the nominal's value because the frames do
    not determine them.
    """
    base, local = register(rows, frames, marker_links)
    seen = np.isfinite(local).all(axis=1)
    if not seen.all():
        missing = [label for label, ok in zip(labels, seen) if not ok]
        raise ValueError(f"markers never seen: {', '.join(missing)}")
    undetermined = identifiable(rows, fixed, frames, marker_links, local, base, frames.start_angles)
    refinement = refine_arm(rows, base, set(fixed) | undetermined, frames, marker_links, dict(zip(labels, local)),
                            robust=robust, assumptions=False, max_iterations=max_iterations)
    return refinement, undetermined


#: random configurations the structural identifiability is judged at: what any pose design could determine
STRUCTURAL_POSES = 60


def structurally_undetermined(rows, fixed, marker_links, local, base, configurations) -> set[tuple[int, str]]:
    """The DH parameters no set of static poses of these markers determines: :func:`identifiable` at
    ``configurations`` (K, n), random ones within the joint limits; what the session's own poses leave
    beyond this set, more or more varied poses would determine (issue 31)."""
    count = len(configurations)
    frames = FrameSet(observations=np.zeros((count, len(marker_links), 3)), configurations=np.asarray(configurations),
                      moving=np.full(count, -1), pinned=np.ones(count, dtype=bool), groups=np.zeros(count, dtype=int),
                      group_names=("poses",))
    return identifiable(rows, fixed, frames, marker_links, local, base, np.zeros(count))
