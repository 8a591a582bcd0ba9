"""Checks shared by the session files (``session.toml``, ``hand.toml``): types, keys, file paths.

Every value is checked for its type before it is used, and every refusal is a
:class:`~calibrate.errors.SessionError` naming the file, the key, what was expected and what was
found (the session file's own value, cut to 60 characters; never the content of a file it names).

Paths to captures follow one policy (README "Paths in session files"): a capture must be a
regular file inside the session's folder once symbolic links are resolved; ``allow_outside``
(``--allow-outside``) lifts the folder rule, never the regular-file rule.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..documents import loads_toml
from ..errors import SessionError
from ..paths import MIB, file_problem, is_inside, read_text

TOML_LIMIT = 16 * MIB  #: largest session file read
_LINK = re.compile(r"link([0-9]+)")


def shown(value) -> str:
    """``repr`` of a value from a session file, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def fail(path: Path, key: str, message: str) -> SessionError:
    return SessionError(f"{path}: {key}: {message}")


def read_toml(path, name: str, what: str) -> tuple[Path, dict]:
    """The session file ``name`` in folder ``path`` (or ``path`` itself) parsed as TOML."""
    path = Path(path)
    if path.is_dir():
        path = path / name
    problem = file_problem(path)
    if problem:
        raise SessionError(f"{path}: {problem}; expected a {what} file (a {what} is a folder with {name})")
    text = read_text(path, error=SessionError, what=f"a {what} file (TOML text)", limit=TOML_LIMIT)
    return path, loads_toml(text, path, error=SessionError, what=f"a {what} file")


def check_keys(path: Path, where: str, table: dict, allowed: set[str], required=None) -> None:
    """Refuse unknown keys and missing required ones (default: every allowed key is required)."""
    unknown = set(table) - allowed
    if unknown:
        raise fail(path, f"{where}: {', '.join(sorted(unknown))}", f"unknown key; expected {', '.join(sorted(allowed))}")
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


def capture_file(path: Path, key: str, value, *, allow_outside: bool) -> Path:
    """A capture named by a session file: a regular file inside the session folder (see module)."""
    name = text(path, key, value, "a file name")
    if "\x00" in name:
        raise fail(path, key, f"expected a file name, found {shown(value)} (it contains a NUL character)")
    folder = path.parent
    target = folder / name
    problem = file_problem(target)
    if problem:
        raise fail(path, key, f"file '{name}' {problem}" + (f" (looked in {folder})" if problem == "does not exist" else ""))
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
