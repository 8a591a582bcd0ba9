"""Label swaps: two markers whose labels the capture system exchanged for a stretch of frames.

Model-free, from continuity alone: at a swap both markers jump, each to where the other just
was. A marker's jump at a sample is its distance from its previous sample (however many frames
back); a jump is large beyond :data:`JUMP_SIGMAS` noise sigmas, :data:`JUMP_STEPS` typical
frame-to-frame steps and, across a gap of g frames, :data:`JUMP_STEPS` times the marker's motion
in g frames at its typical speed. A swap event of markers a and b is a large jump of each, the
later of the two being the marker's first sample since the earlier (a marker missing at the
event, in a dropout or an occlusion, shows its jump at its next sample), whose crossed
continuations (a now where b was, b now where a was, before the event) are short compared with
the jumps; or a jump of one marker, seen the frame before, to where the other was seen at most
:data:`HANDOVER_FRAMES` frames ago, the other now missing (a hand-over: the exchange back while
one marker is occluded, the common case in real captures). Between an event and the next event
of the same pair the labels are exchanged; :func:`repair_swaps` swaps them back and says where.
An event with no exchange back after it is reported, not repaired: the end may have been hidden
by an occlusion, and exchanging to the end of the capture would mislabel every later frame.
Stepwise captures (stops) have no continuity and are not searched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .median import nanmedian
from .norms import norms

#: a swap's jumps exceed this many noise sigmas (per coordinate) ...
JUMP_SIGMAS = 20.0
#: ... and this many typical steps of the marker between consecutive frames
JUMP_STEPS = 5.0
#: the crossed continuations are shorter than this share of the direct jumps
CROSS_SHARE = 0.25
#: a marker's speed (what a gap of g frames lets it move: g times that) from samples this many frames apart
SPEED_FRAMES = 10
#: a hand-over (one marker jumps to where the other, now missing, was) counts when the other was seen this recently
HANDOVER_FRAMES = 3


@dataclass(frozen=True)
class Swap:
    """Markers ``a`` and ``b`` (indices) exchanged from frame ``first`` to ``last`` (inclusive, 0-based)."""

    a: int
    b: int
    first: int
    last: int
    closed: bool = True   #: False: no exchange back was seen after ``first`` (``last`` is the capture's end)


def _last_valid(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each frame and marker of ``path`` (T, M, 3), the last valid sample strictly before it and its frame
    (NaN and -1 where there is none)."""
    frames = np.arange(len(path))
    valid = np.isfinite(path).all(axis=-1)
    latest = np.maximum.accumulate(np.where(valid, frames[:, None], -1), axis=0)   # last valid at or before t
    before = np.vstack([np.full((1, path.shape[1]), -1), latest[:-1]])           # ... strictly before t
    if valid.all():                 # nothing missing (the common case): the frame before, without a gather
        out = np.empty_like(path)
        out[0], out[1:] = np.nan, path[:-1]
        return out, before
    out = np.take_along_axis(path, np.maximum(before, 0)[..., None], axis=0)
    out[before < 0] = np.nan
    return out, before


def _next_valid(path: np.ndarray) -> np.ndarray:
    """For each frame and marker, the first frame at or after it with a valid sample (len(path) if none)."""
    T = len(path)
    valid = np.isfinite(path).all(axis=-1)
    later = np.where(valid, np.arange(T)[:, None], T)
    return np.minimum.accumulate(later[::-1], axis=0)[::-1]


def _typical_steps(positions: np.ndarray, frames: int = 1, steps: np.ndarray | None = None) -> np.ndarray:
    """Each marker's median distance between samples ``frames`` apart, per frame, (M,) (0 where there is none;
    with ``frames`` > 1 the noise weighs less: the marker's speed, what a gap lets it move). ``steps``: those
    distances (T - frames, M) when the caller has them."""
    if len(positions) <= frames:
        return np.zeros(positions.shape[1])
    steps = norms(positions[frames:] - positions[:-frames]) / frames if steps is None else steps.copy()
    steps[~np.isfinite(steps)] = np.nan
    typical = nanmedian(steps, axis=0)
    return np.where(np.isnan(typical), 0.0, typical)


def _handover_candidates(positions, before, jumped) -> tuple[np.ndarray, np.ndarray]:
    """(T, M) masks for :func:`_handovers`: a marker jumps from the frame before; a marker is missing but was
    seen at most :data:`HANDOVER_FRAMES` frames ago."""
    t = np.arange(len(positions))[:, None]
    jumps = jumped & (before == t - 1)
    recent = ~np.isfinite(positions).all(axis=2) & (before >= t - HANDOVER_FRAMES) & (before >= 0)
    return jumps, recent


def _handovers(positions, previous, before, direct, candidates, steps, noise, a, b) -> np.ndarray:
    """Frames where one of a, b jumps from the frame before to where the other was just seen, the other being
    missing: an exchange (most often the exchange back) while the other is occluded, which shows no jump of it."""
    jumps, recent = candidates
    out = []
    for x, y in ((a, b), (b, a)):
        frames = np.flatnonzero(jumps[:, x] & recent[:, y])
        if not frames.size:
            continue
        cross = np.linalg.norm(positions[frames, x] - previous[frames, y], axis=1)
        allowed = np.maximum(JUMP_SIGMAS * noise, JUMP_STEPS * steps[x] * (frames - before[frames, y]))
        out += list(frames[(cross <= CROSS_SHARE * direct[frames, x]) & (cross <= allowed)])
    return np.array(sorted(out), dtype=int)


def find_swaps(positions: np.ndarray, noise: float) -> list[Swap]:
    """Stretches of frames where two markers' labels are exchanged.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_markers, 3)
        Marker paths, m, NaN where missing.
    noise : float
        Per-coordinate noise, m.
    """
    T, M, _ = positions.shape
    if T < 3 or M < 2:
        return []
    previous, before = _last_valid(positions)                                        # (T, M, 3), (T, M)
    direct = norms(positions - previous)                                             # (T, M), NaN: no jump
    # a step between adjacent frames is the jump of a sample whose last valid one is the frame before
    adjacent = np.where(before[1:] == np.arange(1, T)[:, None] - 1, direct[1:], np.nan)
    steps, speeds = _typical_steps(positions, steps=adjacent), _typical_steps(positions, SPEED_FRAMES)
    gap = np.maximum(np.arange(T)[:, None] - before, 1)
    limit = np.maximum(np.maximum(JUMP_SIGMAS * noise, JUMP_STEPS * steps), JUMP_STEPS * speeds * gap)   # (T, M)
    jumped = direct > limit
    following = _next_valid(positions)                                               # (T, M)
    candidates = _handover_candidates(positions, before, jumped)
    # pairs with a frame where one jumps from the frame before and the other was just seen: a hand-over may be
    # there; with none, and not both jumping, the pair has no event (most pairs: skipped without a look)
    handing = candidates[0].T.astype(float) @ candidates[1].astype(float) > 0   # (M, M): x jumps, y just missing
    handing |= handing.T
    jumps = [np.flatnonzero(jumped[:, m]) for m in range(M)]
    swaps = []
    for a in range(M):
        for b in range(a + 1, M):
            if not handing[a, b] and (not jumps[a].size or not jumps[b].size):
                continue
            ja, jb = jumps[a], jumps[b]
            handovers = (_handovers(positions, previous, before, direct, candidates, steps, noise, a, b)
                         if handing[a, b] else np.array([], dtype=int))
            if not handovers.size and (not ja.size or not jb.size):
                continue
            # pairs (a's jump, b's jump): b's first sample at or after a's jump, or a's first after b's
            nb = following[ja, b]
            nb_ok = nb < T
            na = following[jb, a]
            na_ok = na < T
            pairs = {(int(t), int(u)) for t, u in zip(ja[nb_ok], nb[nb_ok]) if jumped[u, b]}
            pairs |= {(int(t), int(u)) for t, u in zip(na[na_ok], jb[na_ok]) if jumped[t, a]}
            events = handovers
            if pairs:
                ta, tb = np.array(sorted(pairs, key=lambda p: (min(p), p))).T
                start = np.minimum(ta, tb)      # the event: the later jump is that marker's first sample since
                cross = (np.linalg.norm(positions[ta, a] - previous[start, b], axis=1)
                         + np.linalg.norm(positions[tb, b] - previous[start, a], axis=1))
                events = np.union1d(events, start[cross < CROSS_SHARE * (direct[ta, a] + direct[tb, b])])
            if not events.size:
                continue
            swaps += [Swap(a, b, int(start), int(stop) - 1) for start, stop in zip(events[::2], events[1::2])]
            if len(events) % 2:       # no exchange back seen: ended inside an occlusion, or runs to the end
                swaps.append(Swap(a, b, int(events[-1]), T - 1, closed=False))
    return swaps


def repair_swaps(positions: np.ndarray, noise: float) -> tuple[np.ndarray, list[Swap]]:
    """Positions with every closed swap exchanged back (a copy), and the swaps found (open ones too, not repaired:
    a swap whose exchange back was not seen may have ended while a marker was occluded; exchanging to the end
    of the capture would then mislabel every later frame)."""
    swaps = find_swaps(positions, noise)
    repaired = positions.copy()
    for swap in (s for s in swaps if s.closed):
        frames = slice(swap.first, swap.last + 1)
        repaired[frames, [swap.a, swap.b]] = repaired[frames, [swap.b, swap.a]]
    return repaired, swaps
