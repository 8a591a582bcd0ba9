"""How far to trust a hand calibration: per finger, the residuals against the noise and the lengths against anatomy.

Per finger, ``ratio`` is the per-coordinate noise the fit's marker residuals imply (their sum of
squares over 3 per sample less the four angles of every frame) over the noise of consecutive
samples: about 1 when the finger's chain explains its markers. Markers given in the wrong order,
on the wrong finger or under exchanged labels raise it. The phalanx lengths a2-a4 of an adult hand
lie within :data:`PLAUSIBLE` (m); outside :data:`POSSIBLE` they cannot be a finger.

The dorsum markers sit on the skin of the back of the hand and the finger joints lie inside it,
so every finger's first joint centre lies on the palm's side of the markers' plane: at z > 0 of
the dorsum frame w, whose z is ``(r - l) x (u - l)`` (eqs. 3.1-3.4). With the labels of l and r
exchanged (or a left hand labelled as a right one) the frame turns half a turn about its y axis:
the model fits as well and the angles come out the same, but every finger base lies outside the
hand, mirrored. All of them there fails the calibration; some of them is suspect.

With one marker per phalanx a3 and a4 are told apart by how the finger's joints move relative to
each other: when they flex in step (the ``cycles`` motion) a3 + a4 is determined and a3 - a4 only
weakly, along a ridge. A finger whose a3 or a4 has a 95 % interval wider than
:data:`LENGTH_INTERVAL` either side is suspect, named with its standard deviations and their
correlation (issue 28: the little finger of one ``cycles`` session, +-0.57 / +-0.59 mm, -0.99).
"""

from __future__ import annotations

import math

from ..estimation.verdict import Verdict, verdict_from

#: ratio of implied to consecutive-sample noise above which a finger is suspect, failed
RATIO_SUSPECT, RATIO_FAILED = 1.5, 3.0
#: adult phalanges; outside POSSIBLE (below 5 mm: shorter than a newborn's distal phalanx) no phalanx at all
PLAUSIBLE, POSSIBLE = (0.008, 0.075), (0.005, 0.15)
#: half-width of the 95 % interval of a3 or a4 beyond which a finger is suspect, m
LENGTH_INTERVAL = 1e-3


def possible_length(length: float) -> bool:
    """A phalanx length (m) some finger can have: inside :data:`POSSIBLE`."""
    return POSSIBLE[0] < length < POSSIBLE[1]


def plausible_length(length: float) -> bool:
    """A phalanx length (m) an adult finger has: within :data:`PLAUSIBLE`."""
    return PLAUSIBLE[0] <= length <= PLAUSIBLE[1]


def finger_ratio(rms: float, samples: int, frames: int, noise: float) -> float | None:
    """Implied over consecutive-sample noise of one finger's fit (None without noise or samples).

    ``rms`` is the 3D RMS over ``samples`` marker samples in ``frames`` frames of four angles each:
    the implied per-coordinate noise is ``rms * sqrt(samples / (3 samples - 4 frames))``.
    """
    dof = 3 * samples - 4 * frames
    if not noise > 0 or samples <= 0 or dof <= 0 or not math.isfinite(rms):
        return None
    return rms * math.sqrt(samples / dof) / noise


def ridge_reason(name: str, std3: float, std4: float, correlation: float) -> str | None:
    """The suspect reason of a finger whose a3 or a4 (standard deviations in m, their correlation)
    the session leaves undetermined beyond :data:`LENGTH_INTERVAL`, or None."""
    if not max(std3, std4) * 1.96 > LENGTH_INTERVAL:
        return None
    return (f"finger '{name}': a3 and a4 are told apart only to ± {std3 * 1e3:.2f} and ± {std4 * 1e3:.2f} mm (one "
            f"standard deviation, correlation {correlation:.2f}): the session leaves them loose (joints that flex in "
            "step do); a longer session, or one that flexes them out of step, separates them")


def judge_hand(fingers, noise: float, *, depths=None, extra=(), failed=(), ridges=()) -> Verdict:
    """The verdict of a hand calibration.

    ``fingers`` holds per finger (name, marker residual RMS m, samples used, frames used, lengths
    a2-a4 (3,) m); ``depths`` (optional) per finger the z of its base in the dorsum frame w (m);
    ``extra`` further suspect reasons, ``failed`` further failing ones, already worded; ``ridges``
    per finger (name, std of a3, std of a4 (m), their correlation), see :func:`ridge_reason`.
    """
    failed, suspect = list(failed), []
    suspect += [reason for reason in (ridge_reason(*ridge) for ridge in ridges) if reason is not None]
    if depths is not None:
        outside = [(name, depth) for (name, *_), depth in zip(fingers, depths) if depth < 0]
        if outside:
            shown = ", ".join(f"'{name}' {-depth * 1e3:.0f} mm" for name, depth in outside)
            text = (f"the first joint of {len(outside)} of the {len(fingers)} fingers lies on the back of the hand's "
                    f"side of the dorsum markers' plane ({shown}), outside the hand")
            if len(outside) == len(fingers):
                failed.append(text + ": two of the dorsum labels l, r, u look exchanged, most often l and r "
                              "(z = (r - l) x (u - l) must point into the hand; for a left hand, declare as l the marker "
                              "a right hand has as r)")
            else:
                suspect.append(text + (": are those fingers' bases right?" if len(outside) > 1 else
                                       ": is that finger's base right?"))
    for name, rms, samples, frames, lengths in fingers:
        ratio = finger_ratio(rms, samples, frames, noise)
        if ratio is not None and rms > 1e-6:
            text = (f"finger '{name}': its markers leave {rms * 1e3:.2f} mm RMS, {ratio:.1f} times what the marker "
                    f"noise ({noise * 1e3:.2f} mm) allows")
            if ratio > RATIO_FAILED:
                failed.append(text + ": are m1, m2, m3 in order from the knuckle, on this finger, with their own labels?")
            elif ratio > RATIO_SUSPECT:
                suspect.append(text)
        for k, length in enumerate(lengths, start=2):
            if not possible_length(length):
                failed.append(f"finger '{name}': a{k} = {length * 1e3:.1f} mm cannot be a phalanx (markers in the wrong "
                              "order or on another finger?)")
            elif not plausible_length(length):
                suspect.append(f"finger '{name}': a{k} = {length * 1e3:.1f} mm is outside the range of adult phalanges "
                               f"({PLAUSIBLE[0] * 1e3:.0f}-{PLAUSIBLE[1] * 1e3:.0f} mm)")
    return verdict_from(failed, suspect + list(extra))
