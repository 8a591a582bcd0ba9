"""Checks shared by the session files (``session.toml``, ``hand.toml``): types, keys, file paths.

Every value is checked for its type before it is used, and every refusal is a
:class:`~calibrate.errors.SessionError` naming the file, the key, what was expected and what was
found (the session file's own value, cut to 60 characters; never the content of a file it names).

Paths to captures follow one policy (docs/sessions.md, "Paths in session files"): a capture must be a
regular file inside the session's folder once symbolic links are resolved; ``allow_outside``
(``--allow-outside``) lifts the folder rule, never the regular-file rule.
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

from ..documents import loads_toml
from ..errors import SessionError
from ..names import key_hint, missing_file_hint
from ..paths import MIB, file_problem, is_inside, read_text

TOML_LIMIT = 16 * MIB  #: largest session file read
_LINK = re.compile(r"link([0-9]+)")


def shown(value) -> str:
    """``repr`` of a value from a session file, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def fail(path: Path, key: str, message: str) -> SessionError:
    return SessionError(f"{path}: {key}: {message}")


#: session file -> what a folder holding it is, and the command that reads it
SESSION_KINDS = {"session.toml": ("an arm session", "calibrate arm"), "hand.toml": ("a hand session", "calibrate hand")}
#: output document -> the command that wrote a folder holding it
OUTPUT_KINDS = {"calibration.json": "calibrate arm", "hand.json": "calibrate hand", "track.json": "calibrate track"}


def wrong_kind(path: Path, name: str) -> str | None:
    """Why the folder (or file) ``path`` is not a session with ``name`` but another kind of folder, or None.

    ``calibrate arm`` on a folder holding ``hand.toml`` (no ``session.toml``) is told "this is a
    hand session: calibrate hand FOLDER", and the reverse; an output folder (``calibration.json``,
    ``hand.json``) is named as the output of its command.
    """
    folder, given = (path, None) if path.is_dir() else (path.parent, path.name)
    if given is None and (folder / name).exists():
        return None
    for other, (kind, command) in SESSION_KINDS.items():
        if other != name and (given == other or (given is None and (folder / other).is_file())):
            return f"this is {kind} ({other}, no {name}): {command} {folder}"
    if given is None:
        for document, command in OUTPUT_KINDS.items():
            if (folder / document).is_file():
                return (f"this is an output folder of {command} ({document}), not a session; expected a folder "
                        f"with {name}")
    return None


def read_toml(path, name: str, what: str) -> tuple[Path, dict]:
    """The session file ``name`` in folder ``path`` (or ``path`` itself) parsed as TOML.

    A folder (or file) of the other session kind is refused with the command that reads it
    (:func:`wrong_kind`).
    """
    path = Path(path)
    other = wrong_kind(path, name) if name in SESSION_KINDS else None
    if other:
        raise SessionError(f"{path}: {other}")
    if path.is_dir():
        path = path / name
    problem = file_problem(path)
    if problem:
        hint = missing_file_hint(path.parent, path.name) if problem == "does not exist" else ""
        raise SessionError(f"{path}: {problem}{hint}; expected a {what} file (a {what} is a folder with {name})")
    text = read_text(path, error=SessionError, what=f"a {what} file (TOML text)", limit=TOML_LIMIT)
    return path, loads_toml(text, path, error=SessionError, what=f"a {what} file")


def check_keys(path: Path, where: str, table: dict, allowed: set[str], required=None) -> None:
    """Refuse unknown keys and missing required ones (default: every allowed key is required)."""
    unknown = set(table) - allowed
    if unknown:
        raise fail(path, f"{where}: {', '.join(sorted(unknown))}",
                   f"unknown key{key_hint(unknown, allowed)}; expected {', '.join(sorted(allowed))}")
    for key in sorted(allowed if required is None else required):
        if key not in table:
            raise fail(path, f"{where}: {key}", "missing (required)")


def table(path: Path, key: str, value, what: str) -> dict:
    if not isinstance(value, dict):
        raise fail(path, key, f"expected {what}, found {shown(value)}")
    return value


def text(path: Path, key: str, value, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise fail(path, key, f"expected {what}, found {shown(value)}")
    return value


def number(path: Path, key: str, value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(path, key, f"expected {what} (a finite number), found {shown(value)}")
    return float(value)


#: set by :func:`before_capturing`: a capture that does not exist yet is accepted (its name is still checked)
_NOT_CAPTURED_YET = ContextVar("not_captured_yet", default=False)


@contextmanager
def before_capturing():
    """Read a session whose captures are not recorded yet (``calibrate nominal --session``, planning the sweeps):
    a capture that does not exist is accepted; one that exists is checked as always."""
    token = _NOT_CAPTURED_YET.set(True)
    try:
        yield
    finally:
        _NOT_CAPTURED_YET.reset(token)


def capture_file(path: Path, key: str, value, *, allow_outside: bool, taken=()) -> Path:
    """A capture named by a session file: a regular file inside the session folder (see module).

    ``taken``: the captures the session file's other entries name; a missing capture's hint never
    suggests one of them (:func:`calibrate.names.missing_file_hint`).
    """
    name = text(path, key, value, "a file name")
    if "\x00" in name:
        raise fail(path, key, f"expected a file name, found {shown(value)} (it contains a NUL character)")
    folder = path.parent
    target = folder / name
    problem = file_problem(target)
    if problem == "does not exist" and _NOT_CAPTURED_YET.get():
        problem = None
    if problem:
        missing = problem == "does not exist"
        raise fail(path, key, f"file '{name}' {problem}" + (f" (looked in {folder})" if missing else "")
                   + (missing_file_hint(folder, name, taken=taken) if missing else ""))
    if not allow_outside and not is_inside(target, folder):
        raise fail(path, key, f"file '{name}' lies outside the session folder {folder} (after resolving links); "
                              "expected captures inside it, or run with --allow-outside")
    return target


def marker_links(path: Path, key: str, value, n_joints: int) -> dict[int, tuple[str, ...]]:
    """A ``[markers]`` table: ``link<k> = [labels]`` with k in 0..n (0: the base), labels unique."""
    value = table(path, key, value, f"a table link0..link{n_joints} = [marker labels]")
    out, seen = {}, {}
    for link_key, labels in value.items():
        match = _LINK.fullmatch(link_key)
        if not match or not 0 <= int(match.group(1)) <= n_joints:
            raise fail(path, f"{key}: {link_key}", f"expected link0..link{n_joints} (link0: the base)")
        if not isinstance(labels, list) or not labels or not all(isinstance(v, str) and v for v in labels):
            raise fail(path, f"{key}: {link_key}", f"expected a list of marker labels, found {shown(labels)}")
        for label in labels:
            if label in seen:
                raise fail(path, f"{key}: {link_key}", f"marker '{label}' is already on {seen[label]}; a marker is on "
                                                       "one link")
            seen[label] = link_key
        out[int(match.group(1))] = tuple(labels)
    return out
