"""A marker knocked in the middle of a sweep: the frame where it moved, and the sweep split there (issue 27).

The refinement's knocked-marker test frees a marker's shift at a change of sweep. A knock in the
middle of sweep G then shows as two shifts, at G (a compromise position for the whole of G) and at
G + 1 (the rest): half of G is fitted with the marker where it was not, and the model is off by it
(a TCP marker knocked 3 mm mid-sweep: 0.23 mm at the tool, 3.5 times clean). The knock's frame is
the change point that best splits G between the position before (p_G - s_G) and after
(p_G + s_{G+1}): with each frame's rotation of the marker's link, the residual under either is the
refinement's plus a rotated shift, and cumulative sums give every split's cost at once. Where the
best split gains more than the assumption tests' chi-square (1e-6), G becomes two groups at that
frame and the refinement runs again: the test then finds one shift, at the knock.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

#: chi-square gain (one change point) past which the split is taken: the assumption tests' level (1e-6)
SPLIT_CHI2 = 23.93
#: ... and with one shift, the other part's position free (three more parameters): chi-square 6 dof at 1e-6
SPLIT_FREE_CHI2 = 39.0
#: each part of a split sweep keeps at least this many frames with the marker
MIN_PART = 10


def change_point(residual: np.ndarray, rotations: np.ndarray, before: np.ndarray, after: np.ndarray,
                 used: np.ndarray) -> tuple[int, float]:
    """(frame t, cost gain) of the best split of a group's residuals (T, 3) of one marker: positions in its link
    frame shifted by ``before`` (3,) up to frame t and by ``after`` from t on, the link's rotations (T, 3, 3);
    only the ``used`` frames count. (-1, 0) when no split leaves ``MIN_PART`` used frames each side."""
    r = np.where(used[:, None], residual, 0.0)
    a = r + np.einsum("tij,j->ti", rotations, before) * used[:, None]
    b = r + np.einsum("tij,j->ti", rotations, after) * used[:, None]
    cost_a = np.concatenate([[0.0], np.cumsum((a ** 2).sum(axis=1))])            # frames before t
    cost_b = np.concatenate([np.cumsum(((b ** 2).sum(axis=1))[::-1])[::-1], [0.0]])  # frames from t on
    count = np.concatenate([[0], np.cumsum(used)])
    total = float((r ** 2).sum())
    splits = np.flatnonzero((count >= MIN_PART) & (count[-1] - count >= MIN_PART))
    if not splits.size:
        return -1, 0.0
    costs = cost_a[splits] + cost_b[splits]
    best = int(np.argmin(costs))
    return int(splits[best]), total - float(costs[best])


def change_point_free(offsets: np.ndarray, used: np.ndarray, known: np.ndarray, free_first: bool) -> tuple[int, float]:
    """(frame t, cost gain) of the best split of one marker's residual offsets in its link frame (T, 3): the part
    before t at a free position and the rest at ``known`` (``free_first``), or the reverse; against all frames at
    offset 0. (-1, 0) when no split leaves ``MIN_PART`` used frames each side."""
    u = np.where(used[:, None], offsets, 0.0)
    if not free_first:                          # the reverse: the same sums over the frames read backwards
        t, gain = change_point_free(u[::-1], used[::-1], known, True)
        return (-1, 0.0) if t < 0 else (len(u) - t, gain)
    count = np.concatenate([[0], np.cumsum(used)])
    sums = np.concatenate([np.zeros((1, 3)), np.cumsum(u, axis=0)])
    squares = np.concatenate([[0.0], np.cumsum((u ** 2).sum(axis=1))])
    rest = np.where(used[:, None], u - known, 0.0)
    rest_cost = np.concatenate([np.cumsum(((rest ** 2).sum(axis=1))[::-1])[::-1], [0.0]])
    splits = np.flatnonzero((count >= MIN_PART) & (count[-1] - count >= MIN_PART))
    if not splits.size:
        return -1, 0.0
    free_cost = squares[splits] - (sums[splits] ** 2).sum(axis=1) / count[splits]
    costs = free_cost + rest_cost[splits]
    best = int(np.argmin(costs))
    return int(splits[best]), float(squares[-1] - costs[best])


def split_group(frames, group: int, at: int):
    """``frames`` with group ``group`` split at its frame ``at`` (0-based within the group): the later part
    and every later group numbered one up, the parts' names saying which frames they hold."""
    rows = np.flatnonzero(frames.groups == group)
    first = int(rows[at])
    groups = frames.groups + (np.arange(frames.n_frames) >= first)
    name = frames.group_names[group]
    names = (frames.group_names[:group] + (f"{name} up to frame {at - 1}", f"{name} from frame {at}")
             + frames.group_names[group + 1:])
    return replace(frames, groups=groups, group_names=names)


def knocked_within(model, p, residual, mask, variance):
    """The (marker, group, frame) of knocks inside a group the refinement's two consecutive shifts point to,
    with a chi-square gain over ``SPLIT_CHI2``; the largest gain first."""
    frames = model.frames
    shifts = dict(zip(model.extras.shifts, p.shifts))
    found = []
    if not variance > 0:
        return found

    def link_frame(rows, m):                      # the marker's residual in its link's frame, and the rotations
        _, link_poses, _, _ = model.predict(p, rows, with_poses=True)
        rotations = link_poses[:, m, :3, :3]
        return np.einsum("tji,tj->ti", rotations, residual[rows, m]), rotations

    for (m, g), shift in shifts.items():
        following = shifts.get((m, g + 1))
        if following is not None:                 # two consecutive shifts: the knock inside group g
            rows = np.flatnonzero(frames.groups == g)
            _, rotations = link_frame(rows, m)
            at, gain = change_point(residual[rows, m], rotations, shift, -following, mask[rows, m])
            if at > 0 and gain / variance > SPLIT_CHI2:
                found.append((gain, m, g, at))
            continue
        if (m, g - 1) in shifts:
            continue                              # the second of a pair
        # one shift at the start of group g: the knock inside group g - 1 (the part before it at a position of its
        # own, the rest where group g has the marker) or inside group g (the reverse), the first or last sweep's case
        for group, free_first, known in ((g - 1, True, shift), (g, False, -shift)):
            if group < 0 or frames.group_moving(group) < 0:
                continue
            rows = np.flatnonzero(frames.groups == group)
            offsets, _ = link_frame(rows, m)
            at, gain = change_point_free(offsets, mask[rows, m], known, free_first)
            if at > 0 and gain / variance > SPLIT_FREE_CHI2:
                found.append((gain, m, group, at))
    return [(m, g, at) for _, m, g, at in sorted(found, reverse=True)]


def extras_after_split(extras, marker: int, group: int):
    """The refinement's shifts renumbered for :func:`split_group` (``group`` split in two): the marker's shifts at
    ``group`` and ``group + 1`` become one, at the split; every later group one up. The offsets are left for the
    tests to find again: those freed beside the unsplit knock took part of it."""
    from .model import Extras

    shifts = []
    for m, first in extras.shifts:
        if m == marker and first in (group, group + 1):
            if first == group:
                shifts.append((m, group + 1))
            continue
        shifts.append((m, first + 1 if first > group else first))
    return Extras((), tuple(shifts))
