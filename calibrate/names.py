"""The nearest name: the hint a refused key, robot name or file name gets (``tcp_markers`` -> ``tcp_marker``),
and what a folder given in place of another is (:func:`folder_kind`).

Rank 0 with :mod:`calibrate.paths`: both ``kinematics`` (robot names, DH table keys) and ``io``
(session files, captures) use it. A name that differs from a candidate only in letter case is
that candidate (file names are case-sensitive on most systems, so such a mismatch gets its own
hint); otherwise the candidate with the highest :class:`difflib.SequenceMatcher` ratio (at least
:data:`CUTOFF`) is. A tie gives no hint: ``joint3.c3d`` is as close to ``joint1.c3d`` as to
``joint6.c3d``, and naming either would be a guess.
"""

from __future__ import annotations

import difflib
import os
from pathlib import Path

#: how alike a name and a candidate must be (difflib's ratio) to suggest it
CUTOFF = 0.6


def _closest(name: str, candidates) -> str | None:
    """The one candidate with the highest ratio to ``name`` (at least CUTOFF); None when none is
    close enough or several are equally close."""
    matcher = difflib.SequenceMatcher()
    matcher.set_seq2(name)
    scores = {}
    for candidate in candidates:
        matcher.set_seq1(candidate)
        scores[candidate] = matcher.ratio()
    best = max(scores.values(), default=0.0)
    found = [c for c, score in scores.items() if score == best]
    return found[0] if best >= CUTOFF and len(found) == 1 else None


def nearest(name: str, candidates) -> str | None:
    """The candidate closest to ``name`` (a case-only difference first), or None when none is
    close or several are equally close."""
    candidates = list(dict.fromkeys(c for c in candidates if isinstance(c, str) and c != name))
    if not isinstance(name, str) or not name or not candidates:
        return None
    same = [c for c in candidates if c.casefold() == name.casefold()]
    if same:
        return same[0] if len(same) == 1 else None
    found = _closest(name, candidates)
    if found is None:   # 'TCP_MARKERS' is as close to 'tcp_marker' as 'tcp_markers' is
        lowered: dict[str, list[str]] = {}
        for c in candidates:
            lowered.setdefault(c.casefold(), []).append(c)
        match = _closest(name.casefold(), list(lowered))
        found = lowered[match][0] if match is not None and len(lowered[match]) == 1 else None
    return found


def did_you_mean(name: str, candidates) -> str:
    """``" (did you mean 'x'?)"`` for the nearest candidate, or ``""``."""
    match = nearest(name, candidates)
    return f" (did you mean '{match}'?)" if match else ""


def key_hint(unknown, allowed) -> str:
    """The hint of a table's unknown keys: ``" (did you mean 'tcp_marker'?)"``, with several keys
    ``" (did you mean 'tcp_marker' for tcp_markers, 'home' for hom?)"``, or ``""`` when none is close."""
    found = [(key, nearest(key, allowed)) for key in sorted(unknown, key=str)]
    found = [(key, match) for key, match in found if match]
    if not found:
        return ""
    if len(found) == 1 and len(unknown) == 1:
        return f" (did you mean '{found[0][1]}'?)"
    return " (did you mean " + ", ".join(f"'{match}' for {key}" for key, match in found) + "?)"


def missing_file_hint(folder: str | os.PathLike, name: str, where: str = "the folder", taken=()) -> str:
    """What the folder holds that ``name`` (a missing file in it) may have meant, or ``""``.

    A name that differs from an existing file only in letter case says so (``joint3.C3D`` where
    ``joint3.c3d`` exists); otherwise the nearest file name of that folder is suggested, unless
    several are equally near. ``taken``: the names (relative to ``folder``) that other entries
    of the same file already give; none of them is suggested (the sweep of joint 3 missing its
    capture does not mean ``joint4.c3d``, which the sweep of joint 4 reads).
    """
    path = Path(folder) / name
    claimed = {os.path.normcase(os.path.normpath(t)) for t in taken if isinstance(t, str) and t}
    try:
        present = [entry.name for entry in os.scandir(path.parent) if not entry.name.startswith(".")
                   and os.path.normcase(os.path.normpath(Path(name).parent / entry.name)) not in claimed]
    except OSError:
        return ""
    match = nearest(path.name, present)
    if match is None:
        return ""
    shown = str(Path(name).parent / match) if Path(name).parent != Path(".") else match
    if match.casefold() == path.name.casefold():
        return f"; {where} holds '{shown}', which differs only in letter case (file names are case-sensitive)"
    return f"; did you mean '{shown}'?"


#: the file that says what a folder is, and what that is: the hint a command given the wrong folder gets
FOLDER_KINDS = (("calibration.json", "the output folder of calibrate arm"),
                ("hand.json", "the output folder of calibrate hand"),
                ("track.json", "the output folder of calibrate track"),
                ("summary.csv", "the output folder of calibrate batch (each session's output is a folder inside it)"),
                ("session.toml", "an arm session (calibrate arm {folder} -o OUT calibrates it)"),
                ("hand.toml", "a hand session (calibrate hand {folder} -o OUT calibrates it)"))


def folder_kind(folder: str | os.PathLike) -> str | None:
    """What ``folder`` is, from the first file of :data:`FOLDER_KINDS` it holds; None for any other folder."""
    folder = Path(folder)
    for name, kind in FOLDER_KINDS:
        if (folder / name).is_file():
            return kind.format(folder=folder)
    return None
