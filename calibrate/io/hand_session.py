"""Hand sessions: ``hand.toml`` and the C3D file it names (a contract; see docs/hand.md, "hand.toml").

A :class:`HandSession` is validated: every key has its type, the dorsum's three labels and every
finger's labels are distinct, the capture is a regular file inside the session folder (unless
``allow_outside``). Anything else is refused with a :class:`~calibrate.errors.SessionError`
naming the file, the key, what was expected and what was found.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..names import key_hint
from .declaration import capture_file, check_keys, fail, read_toml, shown
from .session_text import toml_value

HAND_FILE = "hand.toml"
_HAND_TOP_KEYS = {"capture", "dorsum", "fingers"}
_FINGER_KEYS = {"markers", "sensors"}
#: top-level keys of hand.json and track.json (a finger's entry sits beside them), which finger names must not take
RESERVED_FINGER_NAMES = {"format", "schema", "kind", "software", "created_utc", "session", "capture", "method", "model",
                         "dorsum", "time", "hand_position", "hand_orientation", "fingers", "fit", "warnings", "plots",
                         "verdict", "swaps", "rejected", "calibration", "trial", "smooth", "options", "noise", "passes"}


@dataclass(frozen=True)
class FingerSpec:
    """One finger of a hand session: markers m1, m2, m3 and the glove channels of joints 2, 3, 4."""

    name: str
    markers: tuple[str, str, str]
    sensors: tuple[str | None, str | None, str | None] = (None, None, None)


@dataclass(frozen=True)
class HandSession:
    """A validated hand calibration session (one capture of repeated flexion of every finger)."""

    path: Path
    capture: Path
    dorsum: tuple[str, str, str]          #: labels of l, r, u
    fingers: tuple[FingerSpec, ...]

    @property
    def directory(self) -> Path:
        return self.path.parent


def _labels(path: Path, key: str, value, count: int, *, empty_ok: bool = False) -> tuple:
    if not isinstance(value, list) or len(value) != count or not all(isinstance(v, str) for v in value):
        raise fail(path, key, f"expected a list of {count} labels, found {shown(value)}")
    if not empty_ok and not all(value):
        raise fail(path, key, f"labels must not be empty, found {shown(value)}")
    return tuple(v if v else None for v in value)


def load_hand_session(path, *, allow_outside: bool = False) -> HandSession:
    """Read and validate a hand session (``hand.toml`` or the directory holding it).

    Parameters
    ----------
    allow_outside : bool
        Accept a capture outside the session folder (docs/sessions.md, "Paths in session files").

    Raises
    ------
    SessionError
        Missing or unreadable file, unknown or missing key, a value of the wrong type, a marker
        list that is not three labels, a label used twice (the dorsum's too), or a capture that
        is missing, not a regular file, or outside the session folder.
    """
    path, doc = read_toml(path, HAND_FILE, "hand session")
    check_keys(path, "top level", doc, _HAND_TOP_KEYS)
    capture = capture_file(path, "capture", doc["capture"], allow_outside=allow_outside)
    dorsum = doc["dorsum"]
    if not isinstance(dorsum, dict):
        raise fail(path, "dorsum", f"expected a table {{ l = ..., r = ..., u = ... }}, found {shown(dorsum)}")
    check_keys(path, "dorsum", dorsum, {"l", "r", "u"})
    dorsum_labels = _labels(path, "dorsum", [dorsum[k] for k in ("l", "r", "u")], 3)
    if len(set(dorsum_labels)) != 3:
        twice = next(label for label in dorsum_labels if dorsum_labels.count(label) > 1)
        raise fail(path, "dorsum", f"label '{twice}' is given for two of l, r, u; expected three different markers "
                                   "(the back of the hand needs three points)")
    fingers_doc = doc["fingers"]
    if not isinstance(fingers_doc, dict) or not fingers_doc:
        raise fail(path, "fingers", "expected at least one [fingers.<name>] table")
    fingers, used = [], {label: "dorsum" for label in dorsum_labels}
    for name, table in fingers_doc.items():
        where = f"fingers.{name}"
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name) or name in RESERVED_FINGER_NAMES:
            raise fail(path, where, "a finger name must be a letter then letters, digits or _, and not one of "
                       f"{', '.join(sorted(RESERVED_FINGER_NAMES))}")
        if not isinstance(table, dict):
            raise fail(path, where, f"expected a table, found {shown(table)}")
        unknown = set(table) - _FINGER_KEYS
        if unknown:
            raise fail(path, f"{where}: {', '.join(sorted(unknown))}",
                       f"unknown key{key_hint(unknown, _FINGER_KEYS)}; expected {', '.join(sorted(_FINGER_KEYS))}")
        if "markers" not in table:
            raise fail(path, f"{where}.markers", "missing (required): the labels of m1, m2, m3")
        markers = _labels(path, f"{where}.markers", table["markers"], 3)
        sensors = (_labels(path, f"{where}.sensors", table["sensors"], 3, empty_ok=True)
                   if "sensors" in table else (None, None, None))
        for label in markers + tuple(s for s in sensors if s):
            if label in used:
                raise fail(path, where, f"label '{label}' is already used by {used[label]}")
            used[label] = where
        fingers.append(FingerSpec(name=name, markers=markers, sensors=sensors))
    return HandSession(path=path, capture=capture, dorsum=dorsum_labels, fingers=tuple(fingers))


def hand_session_toml_text(*, capture: str, dorsum, fingers, comment: str = "") -> str:
    """Render a ``hand.toml``: ``dorsum`` is (l, r, u); ``fingers`` maps a name to (markers, sensors or None)."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append(f"capture = {toml_value(capture)}")
    lines.append("dorsum = {{ l = {}, r = {}, u = {} }}".format(*(toml_value(v) for v in dorsum)))
    for name, (markers, sensors) in fingers.items():
        lines += ["", f"[fingers.{name}]", f"markers = {toml_value(list(markers))}"]
        if sensors is not None:
            lines.append(f"sensors = {toml_value([s or '' for s in sensors])}")
    return "\n".join(lines) + "\n"
