"""Label swaps found from rigidity: a one-joint sweep moves one rigid body, the other markers stand still.

Continuity (:mod:`calibrate.estimation.swaps`) cannot tell a swap that begins or ends while one
of the two markers is occluded: a marker reappearing after a gap of g frames may have moved g
steps, so a relabelled reappearance looks like an ordinary one; this is how optical systems swap
labels most often. Rigidity decides it sample by sample, with no continuity and no parity of
events: a sample of label a is *explained as* marker n when, if it were n, its distances to the
other moving markers seen in the same frame would match n's (their medians over the sweep; all
of them, or all but one with five or more), or, for a marker that stands still, when it lies at
n's median position. A sample that its own label does not explain but another label n does,
while n's sample of that frame is missing or is explained as a, is a swap of a and n in that
frame; frames between two swapped ones in which no sample shows the labels right (both missing,
or not judged) are taken as swapped too. :func:`rigid_swaps` lists them and :func:`apply_swaps`
exchanges them back.

It applies to captures of one joint at a time (a sweep, or the stops of a stepwise one), not to
a hand, and decides nothing when over :data:`NOT_RIGID` of the moving markers' samples are off
their own distances (the sweep is not one rigid body: a coupled joint). A run of swapped frames
reaching the pair's first or last frame seen is left to continuity: with a swap over most of a
sweep, the medians are the swapped labels' and the correct frames look swapped. The groups come
from the paths themselves: a marker whose median distance from its median position exceeds the
limit moves. Frames with fewer than :data:`MIN_OTHERS` other moving markers seen decide nothing
for the moving group.
"""

from __future__ import annotations

import numpy as np

from .median import nanmedian
from .norms import norms
from .robust import runs

#: a sample is explained when its residual is within this many noise sigmas ...
RIGID_SIGMAS = 10.0
#: ... and at least this (m): the skin of a marker, a stage's small bow
RIGID_FLOOR = 2e-3
#: other moving markers seen in the frame needed to judge a moving marker's sample by its distances (three
#: distances fix a point up to a mirror image; two leave a circle, on which a spike can match by chance)
MIN_OTHERS = 3
#: above this share of the moving markers' judged samples off their own distances (the median over the others),
#: the sweep is not one rigid body (a coupled joint) and rigidity decides nothing: a swap puts only its own two
#: markers off, over its frames (longer swaps are left to continuity)
NOT_RIGID = 0.1
#: with this many others, one distance may disagree (another marker's own fault); with fewer, none may
ROBUST_OTHERS = 5
#: frames (evenly spread) whose distances give the moving markers' reference distances; frames judged per block
REFERENCE_FRAMES, BLOCK_FRAMES = 5000, 8192
#: samples judged against every label per block
BLOCK_SAMPLES = 4096


def _pair_distances(points: np.ndarray) -> np.ndarray:
    """Distance of every pair of points (B, G, 3) in each frame, (B, P), the pairs of ``np.triu_indices(G, 1)``
    (the distances are symmetric: one triangle is all of them)."""
    first, second = np.triu_indices(points.shape[1], k=1)
    return norms(points[:, first] - points[:, second])


def _pairs_of(G: int) -> np.ndarray:
    """(G, G - 1): for each of G markers, the indices (into :func:`_pair_distances`) of its pairs with the others."""
    first, second = np.triu_indices(G, k=1)
    index = np.zeros((G, G), dtype=int)
    index[first, second] = index[second, first] = np.arange(len(first))
    return index[~np.eye(G, dtype=bool)].reshape(G, G - 1)


def _median_over(errors: np.ndarray, counts: np.ndarray, limit: float) -> np.ndarray:
    """Whether the median of each row's values that are not NaN (B, G, K) exceeds ``limit``, (B, G): what
    ``np.nanmedian(errors, axis=2) > limit`` says (``counts``: the values per row). The count of values above
    the limit decides it (the middle one, or both middle ones, above it or not), except with an even count
    exactly half of which are above: there the median itself is taken."""
    above = np.count_nonzero(errors > limit, axis=2)
    odd = counts % 2 == 1
    out = np.where(odd, 2 * above >= counts + 1, 2 * above >= counts + 2)
    undecided = ~odd & (counts > 0) & (2 * above == counts)
    if undecided.any():
        out[undecided] = nanmedian(errors[undecided], axis=1) > limit
    return out


def _residuals_as(positions: np.ndarray, frames: np.ndarray, samples: np.ndarray, labels: np.ndarray,
                  others: np.ndarray, moving: np.ndarray, median: np.ndarray, distances: np.ndarray,
                  limit: float) -> np.ndarray:
    """:func:`_residual_as` of many samples (K, 3), each as marker ``labels[k]`` in frame ``frames[k]`` with
    ``others[k]`` and ``labels[k]`` excluded, (K,): the same numbers where they are compared with ``limit``.

    A moving label's residual is computed as there (the distances to the other markers, the largest error, or
    the second largest with :data:`ROBUST_OTHERS` others or more; the excluded ones are sorted first). A still
    label's is the distance to its median position, whose length numpy computes a little differently for one
    vector (``np.linalg.norm`` of a 3-vector is a dot product): a residual within a hair of ``limit`` is
    therefore computed again by :func:`_residual_as`, so every comparison with ``limit`` is the same.
    """
    residual = np.full(len(frames), np.inf)
    finite = np.isfinite(samples).all(axis=1)
    still = finite & ~moving[labels]
    residual[still] = norms(samples[still] - median[labels[still]])
    judged = finite & moving[labels]
    if judged.any():
        frame, sample, label, other = positions[frames[judged]], samples[judged], labels[judged], others[judged]
        M = positions.shape[1]
        markers = np.arange(M)
        used = moving & (markers != label[:, None]) & (markers != other[:, None]) & np.isfinite(frame).all(axis=2)
        errors = np.where(used, np.abs(norms(frame - sample[:, None]) - distances[label]), -np.inf)
        ordered = np.sort(errors, axis=1)                                   # the used ones last (NaN the very last)
        count = used.sum(axis=1)
        value = np.where(count >= ROBUST_OTHERS, ordered[:, M - 2], ordered[:, M - 1])
        residual[judged] = np.where(count >= MIN_OTHERS, value, np.inf)
    for k in np.flatnonzero(np.abs(residual - limit) <= 1e-9 * limit):
        residual[k] = _residual_as(samples[k], labels[k], positions[frames[k]], moving, median, distances,
                                   (others[k], labels[k]))
    return residual


def _residual_as(sample: np.ndarray, n: int, frame: np.ndarray, moving: np.ndarray, median: np.ndarray,
                 distances: np.ndarray, exclude: tuple[int, int]) -> float:
    """How far ``sample`` (3,) is from being marker ``n`` in ``frame`` (M, 3): inf when it cannot be judged."""
    if not np.isfinite(sample).all():
        return np.inf
    if not moving[n]:
        return float(np.linalg.norm(sample - median[n]))
    others = [k for k in np.flatnonzero(moving) if k not in exclude and np.isfinite(frame[k]).all()]
    if len(others) < MIN_OTHERS:
        return np.inf
    errors = np.sort(np.abs(np.linalg.norm(frame[others] - sample, axis=1) - distances[n, others]))
    return float(errors[-2] if len(errors) >= ROBUST_OTHERS else errors[-1])


def rigid_swaps(positions: np.ndarray, noise: float) -> list[tuple[int, int, np.ndarray]]:
    """Swapped samples of a one-joint capture: (marker a, marker b, frames) with a < b, frames sorted (0-based).

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_markers, 3)
        Marker paths, m, NaN where missing (spikes already left out).
    noise : float
        Per-coordinate noise, m.
    """
    T, M, _ = positions.shape
    if T < 3 or M < 2:
        return []
    limit = max(RIGID_SIGMAS * noise, RIGID_FLOOR)
    valid = np.isfinite(positions).all(axis=2)
    keep = valid.sum(axis=0) >= 3                                               # markers seen enough to judge
    median = np.full((M, 3), np.nan)
    spread = np.full(M, np.nan)
    median[keep] = nanmedian(positions[:, keep], axis=0)
    deviation = norms(positions - median)                                       # (T, M)
    spread[keep] = nanmedian(deviation[:, keep], axis=0)
    moving = keep & (spread > limit)
    groups = np.flatnonzero(moving)
    distances = np.full((M, M), np.nan)
    judgeable = valid & keep & ~moving
    over = judgeable & (deviation > limit)                      # a still marker's sample: by its position
    if len(groups) >= MIN_OTHERS + 1:                           # a moving one's: by its distances to the others
        # evenly spread frames; all of them (what linspace gives then, exactly) in a capture of at most that many
        sample = np.arange(T) if T <= REFERENCE_FRAMES else np.array(sorted(set(np.linspace(0, T - 1, REFERENCE_FRAMES).astype(int).tolist())))
        whole = len(sample) == T <= BLOCK_FRAMES                # every frame is a reference frame: one block
        measured = _pair_distances(positions[:, groups]) if whole else None
        reference = nanmedian(measured if whole else _pair_distances(positions[sample][:, groups]), axis=0)   # (P,)
        first, second = np.triu_indices(len(groups), k=1)
        distances[groups[first], groups[second]] = distances[groups[second], groups[first]] = reference
        # a marker's distance to itself: 0 where it is seen in the reference frames
        distances[groups, groups] = np.where(valid[sample][:, groups].any(axis=0), 0.0, np.nan)
        pairs = _pairs_of(len(groups))
        for start in range(0, T, BLOCK_FRAMES):                 # bounded memory on long captures
            block = slice(start, min(start + BLOCK_FRAMES, T))
            errors = np.abs((measured if whole else _pair_distances(positions[block][:, groups])) - reference)[:, pairs]
            counts = np.isfinite(errors).sum(axis=2)
            # by the median error: a swap spoils 2 of a bystander's distances, not most
            over[block, groups] = (counts >= MIN_OTHERS) & _median_over(errors, counts, limit)
            judgeable[block, groups] = valid[block][:, groups] & (counts >= MIN_OTHERS)
    bad = valid & keep & over
    if np.count_nonzero(bad[:, moving]) > NOT_RIGID * max(1, np.count_nonzero(judgeable[:, moving])):
        return []           # the moving markers are not one rigid body (a coupled sweep, skin): nothing to judge by
    found: dict[tuple[int, int], set[int]] = {}
    frames, labels = np.nonzero(bad)
    for start in range(0, len(frames), BLOCK_SAMPLES):         # bounded memory on long captures
        t, a = frames[start:start + BLOCK_SAMPLES], labels[start:start + BLOCK_SAMPLES]
        # each bad sample's residual as every other label kept
        t_n, a_n, n = np.repeat(t, M), np.repeat(a, M), np.tile(np.arange(M), len(t))
        asked = (n != a_n) & keep[n]
        scores = np.full(len(n), np.inf)
        scores[asked] = _residuals_as(positions, t_n[asked], positions[t_n[asked], a_n[asked]], n[asked], a_n[asked],
                                      moving, median, distances, limit)
        fitting = (scores <= limit).reshape(len(t), M)
        single = fitting.sum(axis=1) == 1   # no label or several explain it: an outlier, left to the robust fits
        t, a, n = t[single], a[single], fitting[single].argmax(axis=1)
        ghost = valid[t, n]                  # n's own sample is not a's: a ghost of n, not a swap
        ghost[ghost] = _residuals_as(positions, t[ghost], positions[t[ghost], n[ghost]], a[ghost], n[ghost],
                                     moving, median, distances, limit) > limit
        for frame, x, y in zip(t[~ghost].tolist(), a[~ghost].tolist(), n[~ghost].tolist()):
            found.setdefault((min(x, y), max(x, y)), set()).add(frame)
    right = judgeable & ~over                                   # samples their own label explains
    out = []
    for (a, b), frames in sorted(found.items()):
        frames = _inner(_bridged(np.array(sorted(frames)), right[:, a] | right[:, b]), valid[:, a] | valid[:, b])
        if frames.size:
            out.append((a, b, frames))
    return out


def _inner(frames: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """The swapped frames without the runs that reach the pair's first or last frame seen: the references are
    medians, so a swap over most of a capture makes its correct frames look swapped, and those run to the
    capture's ends; such a run is left to continuity (which pairs the swap's own events)."""
    if not frames.size:
        return frames
    first, last = np.flatnonzero(seen)[[0, -1]]
    kept = [np.arange(start, end + 1) for start, end in runs(frames) if start > first and end < last]
    return np.concatenate(kept) if kept else frames[:0]


def _bridged(frames: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Swapped frames with the gaps between them filled where no frame shows the labels right (both markers
    missing or not judged: the labels stay exchanged until a sample says otherwise)."""
    out = [frames[:1]]
    for first, second in zip(frames[:-1], frames[1:]):
        if second > first + 1 and not right[first + 1:second].any():
            out.append(np.arange(first + 1, second))
        out.append(np.array([second]))
    return np.concatenate(out)


def apply_swaps(positions: np.ndarray, swaps) -> np.ndarray:
    """A copy of ``positions`` with each swap's markers exchanged in its frames."""
    out = positions.copy()
    for a, b, frames in swaps:
        out[frames, a], out[frames, b] = positions[frames, b], positions[frames, a]
    return out
