"""Which of a prismatic axis's placement parameters a session determines.

A prismatic joint's motion has a direction but no line: :func:`calibrate.kinematics.dh.parameter_status`
calls every parameter the line's placement touches a convention (the prismatic row, ``a`` and ``d``
of the row before it, ``d`` and ``theta`` of the row after it: eight on the Stanford arm). Only three
of them are undetermined by any data (the line's two placement coordinates and the point on it that
``d`` counts from); the others are directions (the tilt of the next axis from the line, the line's
turn about the previous axis) that the refinement must fit. Held at the closed form's values, they
kept its errors: a joint 0.2 deg off home during the Stanford arm's sweep of joint 4 tilts the
closed form's axis 4 by 0.2 deg, the held ``beta`` of the prismatic row kept that tilt, and the
refinement explained the rest with three offsets no sweep had (0.57 mm at the tool against 0.10 clean).

:func:`determined_placement` frees them one at a time, in the reverse of
:func:`~calibrate.kinematics.dh.placement_parameters`' order (the most natural convention stays
fixed longest), keeping each one that the session's information determines, itself and with the
ones freed before it: none of their variances inflated by the others beyond :data:`MAX_INFLATION`.
The test is on the information with every candidate free, its principal submatrices (the frame
angles eliminated first, which commutes with fixing parameters), scaled to a unit diagonal.
"""

from __future__ import annotations

import numpy as np

from .model import free_parameters

#: a unit-diagonal information whose smallest eigenvalue is below this is singular (the Stanford arm's three
#: undetermined directions read 1e-16)
RANK_TOLERANCE = 1e-12
#: a candidate is freed only where its variance (and every candidate's freed before it) is inflated at most this
#: much by the others: the Stanford arm's ``theta`` of the row after the prismatic one, about an axis 1.5 mm from
#: where the closed form put the line, read 1.5e7 (0.2 rad of std), the five it determines 4-33
MAX_INFLATION = 1e4


def determined_placement(rows, base, fixed, frames, marker_links, local: np.ndarray, theta: np.ndarray,
                         candidates) -> set[tuple[int, str]]:
    """``fixed`` less the ``candidates`` (row, key) pairs the session's information determines.

    ``rows``, ``base``, ``local`` ((M, 3), link frames) and ``theta`` (each frame's angle of its moving joint)
    are where the information is evaluated (the closed form's result; the truth for a bound); ``frames`` the
    :class:`~calibrate.arm.model.FrameSet` the refinement fits. ``candidates`` are in the order they are best
    kept fixed (:func:`calibrate.kinematics.dh.placement_parameters`).
    """
    from .refine import information

    candidates = [pair for pair in candidates if pair in fixed]
    if not candidates:
        return set(fixed)
    widest = set(fixed) - set(candidates)
    info = information(rows, base, widest, frames, marker_links, local, theta)
    order = free_parameters(rows, widest)
    column = {pair: 6 + i for i, pair in enumerate(order)}
    diagonal = np.diag(info)
    scale = np.sqrt(np.where(diagonal > 0, diagonal, 1.0))
    scaled = info / np.outer(scale, scale)
    keep = diagonal > 0              # a marker no sample shows has no information, whatever is fixed
    for pair in candidates:
        keep[column[pair]] = False
    if _inflations(scaled, keep, []) is None:
        return set(fixed)           # the data leave more undetermined than the placement: keep the convention
    freed = []
    for pair in reversed(candidates):
        keep[column[pair]] = True
        inflation = _inflations(scaled, keep, [column[p] for p in freed + [pair]])
        if inflation is not None and inflation.max() <= MAX_INFLATION:
            freed.append(pair)
        else:
            keep[column[pair]] = False
    return set(fixed) - set(freed)


def _inflations(scaled: np.ndarray, keep: np.ndarray, columns) -> np.ndarray | None:
    """The variance inflation of each of ``columns`` (their diagonal of the inverse of the ``keep`` block of the
    unit-diagonal information), or None when that block is singular."""
    block = scaled[np.ix_(keep, keep)]
    if not np.all(np.isfinite(block)) or float(np.linalg.eigvalsh(block)[0]) <= RANK_TOLERANCE:
        return None
    where = np.cumsum(keep) - 1
    return np.diag(np.linalg.inv(block))[where[list(columns)]] if columns else np.zeros(0)
