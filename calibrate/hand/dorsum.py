"""The dorsum frame w of every frame, from the three markers l, r, u on the back of the hand.

:func:`dorsum_frames_thesis` is the seed's eqs. 3.1-3.4: origin at l, x towards r, z normal to
the plane of the three markers (``(r - l) x (u - l)``), y = z x x. Each frame uses only that
frame's three samples, so the noise of l alone moves the origin.

:func:`dorsum_frames` (the default) defines the same frame w, but estimates its pose in every
frame by a least-squares fit of the dorsum's rigid shape (the markers' mean positions in w over
all frames) to the three samples: the origin and the rotation then average the noise of all
three markers.
"""

from __future__ import annotations

import numpy as np

from ..errors import FitError


def dorsum_frames_thesis(l, r, u) -> np.ndarray:
    """T^b_w (F, 4, 4) per frame from l, r, u (F, 3) in the capture frame; NaN where one is missing."""
    l, r, u = (np.asarray(v, dtype=float) for v in (l, r, u))
    x = r - l
    z = np.cross(x, u - l)  # eqs. 3.2-3.4
    with np.errstate(invalid="ignore", divide="ignore"):
        x = x / np.linalg.norm(x, axis=1, keepdims=True)
        z = z / np.linalg.norm(z, axis=1, keepdims=True)
    poses = np.zeros((len(l), 4, 4))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2] = x, np.cross(z, x), z
    poses[:, :3, 3] = l
    poses[:, 3, 3] = 1.0
    return poses


def dorsum_shape(l, r, u) -> np.ndarray:
    """The dorsum markers l, r, u in w (3, 3): their mean over the frames where all three are seen."""
    poses = dorsum_frames_thesis(l, r, u)
    ok = np.isfinite(poses).all(axis=(1, 2))
    if not ok.any():
        raise FitError("no frame shows all three dorsum markers")
    samples = np.stack([np.asarray(v, dtype=float) for v in (l, r, u)], axis=1)   # (F, 3, 3)
    shape = to_dorsum(poses[ok], samples[ok]).mean(axis=0)
    # re-express the mean shape in its own eq. 3.1 frame, so w keeps the seed's definition
    own = dorsum_frames_thesis(shape[None, 0], shape[None, 1], shape[None, 2])[0]
    inv = np.linalg.inv(own)
    return shape @ inv[:3, :3].T + inv[:3, 3]


def dorsum_frames(l, r, u) -> tuple[np.ndarray, np.ndarray]:
    """T^b_w (F, 4, 4) per frame by a rigid fit of the dorsum shape, and the shape (3, 3) in w."""
    shape = dorsum_shape(l, r, u)
    samples = np.stack([np.asarray(v, dtype=float) for v in (l, r, u)], axis=1)   # (F, 3, 3)
    poses = np.full((len(samples), 4, 4), np.nan)
    seen = np.isfinite(samples).all(axis=(1, 2))
    poses[seen] = _rigid_fits(shape, samples[seen])
    return poses, shape


def _rigid_fits(source: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """:func:`calibrate.kinematics.geometry.transform_from_points` of ``source`` (n, 3) onto each of
    ``targets`` (F, n, 3), all frames at once (the same operations): poses (F, 4, 4)."""
    cs, ct = source.mean(axis=0), targets.mean(axis=1)
    u, _, vt = np.linalg.svd(np.matmul((source - cs).T, targets - ct[:, None]))
    v, ut = vt.transpose(0, 2, 1), u.transpose(0, 2, 1)
    flip = np.ones((len(targets), 3))
    flip[:, 2] = np.sign(np.linalg.det(np.matmul(v, ut)))
    rotation = np.matmul(v * flip[:, None, :], ut)
    out = np.zeros((len(targets), 4, 4))
    out[:, :3, :3] = rotation
    out[:, :3, 3] = ct - np.matmul(rotation, cs)
    out[:, 3, 3] = 1.0
    return out


def to_dorsum(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (F, M, 3) of the capture frame expressed in w (NaN where the frame has no pose)."""
    inverse = np.linalg.inv(np.where(np.isfinite(poses), poses, np.eye(4)))
    out = np.einsum("fij,fmj->fmi", inverse[:, :3, :3], points) + inverse[:, None, :3, 3]
    return np.where(np.isfinite(poses).all(axis=(1, 2))[:, None, None], out, np.nan)


#: a step in a dorsum marker distance beyond this (m) and STEP_SIGMAS standard errors of the two levels is a slip
STEP_LENGTH, STEP_SIGMAS = 2e-3, 10.0
#: ... when it stays: at most this share of the samples on either side lies nearer the other side's level
STAY_SHARE = 0.1
#: the shortest stretch on either side of a step: this many frames and this share of the frames seen
STEP_FRAMES, STEP_SHARE = 30, 0.1
_PAIRS = ((0, 1), (0, 2), (1, 2))


def _step(distance: np.ndarray) -> tuple[int, float, bool]:
    """The split of a distance series (finite samples, time order) that best separates two constant levels:
    (index of the first sample after it, the step between the levels' medians, whether it is a kept step)."""
    n = len(distance)
    shortest = max(STEP_FRAMES, int(STEP_SHARE * n))
    if n < 2 * shortest:
        return 0, 0.0, False
    total = np.cumsum(distance)
    split = np.arange(shortest, n - shortest + 1)
    before = total[split - 1] / split
    after = (total[-1] - total[split - 1]) / (n - split)
    k = int(split[np.argmax(np.abs(after - before) * np.sqrt(split * (n - split)))])
    first, second = distance[:k], distance[k:]
    low, high = np.median(first), np.median(second)
    step = float(high - low)
    spread = max(1.4826 * np.median(np.abs(part - np.median(part))) for part in (first, second))
    error = spread * np.sqrt(1.0 / len(first) + 1.0 / len(second))
    middle = 0.5 * (low + high)
    crossed = max(np.mean((first - middle) * np.sign(step) > 0), np.mean((second - middle) * np.sign(step) < 0))
    kept = abs(step) >= max(STEP_LENGTH, STEP_SIGMAS * error) and crossed <= STAY_SHARE
    return k, step, bool(kept)


def dorsum_slips(samples: np.ndarray, labels) -> list[str]:
    """Reasons (failed) for a dorsum marker that moved on the hand during the capture.

    The three dorsum markers are rigid on the back of the hand (the model's assumption): their
    distances stay constant up to noise and the skin's stretch. A marker that slips or is
    re-attached changes its distances to the other two and keeps them changed; the frame w
    follows it from there on and every finger base with it. A distance that steps by at least
    :data:`STEP_LENGTH` and :data:`STEP_SIGMAS` standard errors of the two levels, and stays
    (on either side at most :data:`STAY_SHARE` of the samples nearer the other level: a distance
    that toggles or drifts, as skin does, is no slip), fails the calibration, naming the pair;
    when both distances of one marker step, that marker. Not seen: a slip along the plane's
    normal (it keeps the distances), under 2 mm along a distance (about 4 mm at 1 mm marker
    noise), in the first or last tenth of the capture, or one that comes back.
    """
    samples = np.asarray(samples, dtype=float)
    seen = np.flatnonzero(np.isfinite(samples).all(axis=(1, 2)))
    steps = [_step(np.linalg.norm(samples[seen, a] - samples[seen, b], axis=1)) for a, b in _PAIRS]
    stepped = [(pair, s) for pair, s in zip(_PAIRS, steps) if s[2]]
    if not stepped:
        return []
    shown = ", ".join(f"'{labels[a]}'-'{labels[b]}' {s[1] * 1e3:+.1f} mm at frame {int(seen[s[0]]) + 1}"
                      for (a, b), s in stepped)
    common = set.intersection(*(set(pair) for pair, _ in stepped)) if len(stepped) == 2 else set()
    if len(common) == 1:
        who = f"dorsum marker '{labels[common.pop()]}' moved on the hand"
    elif len(stepped) == 1:
        a, b = stepped[0][0]
        who = f"dorsum marker '{labels[a]}' or '{labels[b]}' moved on the hand"
    else:
        who = "dorsum markers moved on the hand"
    return [f"{who}: the distances between the dorsum markers stepped and stayed ({shown}); the dorsum frame "
            "moved with it and every finger base would be wrong: fix the marker and capture again"]
