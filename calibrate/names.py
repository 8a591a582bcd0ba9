"""The nearest name: the hint a refused key, robot name or file name gets (``tcp_markers`` -> ``tcp_marker``).

Rank 0 with :mod:`calibrate.paths`: both ``kinematics`` (robot names, DH table keys) and ``io``
(session files, captures) use it. A name that differs from a candidate only in letter case is
that candidate (file names are case-sensitive on most systems, so such a mismatch gets its own
hint); otherwise :func:`difflib.get_close_matches` picks the closest one, or none.
"""

from __future__ import annotations

import difflib
import os
from pathlib import Path

#: how alike a name and a candidate must be (difflib's ratio) to suggest it
CUTOFF = 0.6


def nearest(name: str, candidates) -> str | None:
    """The candidate closest to ``name`` (a case-only difference first), or None when none is close."""
    candidates = [c for c in candidates if isinstance(c, str) and c != name]
    if not isinstance(name, str) or not name or not candidates:
        return None
    same = [c for c in candidates if c.casefold() == name.casefold()]
    if same:
        return same[0]
    found = difflib.get_close_matches(name, candidates, n=1, cutoff=CUTOFF)
    if not found:   # 'TCP_MARKERS' is as close to 'tcp_marker' as 'tcp_markers' is
        lowered = {c.casefold(): c for c in candidates}
        found = [lowered[c] for c in difflib.get_close_matches(name.casefold(), list(lowered), n=1, cutoff=CUTOFF)]
    return found[0] if found else None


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


def missing_file_hint(folder: str | os.PathLike, name: str, where: str = "the folder") -> str:
    """What the folder holds that ``name`` (a missing file in it) may have meant, or ``""``.

    A name that differs from an existing file only in letter case says so (``joint3.C3D`` where
    ``joint3.c3d`` exists); otherwise the nearest file name of that folder is suggested.
    """
    path = Path(folder) / name
    try:
        present = [entry.name for entry in os.scandir(path.parent) if not entry.name.startswith(".")]
    except OSError:
        return ""
    match = nearest(path.name, present)
    if match is None:
        return ""
    shown = str(Path(name).parent / match) if Path(name).parent != Path(".") else match
    if match.casefold() == path.name.casefold():
        return f"; {where} holds '{shown}', which differs only in letter case (file names are case-sensitive)"
    return f"; did you mean '{shown}'?"
