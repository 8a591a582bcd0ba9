"""Parsing users' documents (TOML, JSON) so that no content can crash or hang the process (issue 31).

Every document a command takes (session.toml, hand.toml, spec.toml, a DH table, calibration.json,
hand.json, track.json) is read through :func:`calibrate.paths.read_text` (regular files only, a size
cap: a FIFO or a device is refused before it is opened) and parsed here. The parsers' own limits
surface as exceptions other than their decode errors: nesting beyond the interpreter's recursion
limit (``RecursionError`` from :mod:`tomllib` and :mod:`json`), an integer literal beyond Python's
4,300-digit conversion limit (``ValueError``), memory. Each becomes one line naming the file and what
was expected, raised as the caller's error class.

Rank 0 with :mod:`calibrate.paths` and :mod:`calibrate.errors`.
"""

from __future__ import annotations

import json
import tomllib

#: the documents' size caps, bytes
TOML_LIMIT = 1 << 20
JSON_LIMIT = 64 << 20


def _problem(exc: BaseException) -> str:
    if isinstance(exc, RecursionError):
        return "nested too deeply to be a document of this kind"
    if isinstance(exc, MemoryError):
        return "too large to parse"
    text = str(exc)
    if "integer string conversion" in text or "digits" in text and "limit" in text:
        return "an integer literal of more than 4300 digits"
    return text or type(exc).__name__


def _parse(load, decode_error, kind: str, text: str, path, error: type[Exception], what: str):
    try:
        return load(text)
    except decode_error as exc:
        raise error(f"{path}: not valid {kind} ({exc}); expected {what}") from None
    except (RecursionError, ValueError, MemoryError) as exc:
        raise error(f"{path}: not a usable {kind} document ({_problem(exc)}); expected {what}") from None


def loads_toml(text: str, path, *, error: type[Exception], what: str) -> dict:
    """The TOML ``text`` of ``path`` parsed; ``error`` naming the path and ``what`` on any failure."""
    return _parse(tomllib.loads, tomllib.TOMLDecodeError, "TOML", text, path, error, what)


class _DuplicateKey(ValueError):
    """An object of the document names one key twice (JSON lets the last win, silently)."""


def _unique_keys(pairs):
    seen = {}
    for key, value in pairs:
        if key in seen:
            raise _DuplicateKey(f"the key '{key}' appears twice in one object")
        seen[key] = value
    return seen


def loads_json(text: str, path, *, error: type[Exception], what: str):
    """The JSON ``text`` of ``path`` parsed; ``error`` naming the path and ``what`` on any failure (a NaN
    literal parses: the document's own checks name the key that holds it). An object naming a key twice is
    refused: a calibration.json with two "verdict" objects was read with the last one, ok over failed."""
    return _parse(lambda t: json.loads(t, object_pairs_hook=_unique_keys), json.JSONDecodeError, "JSON", text, path,
                  error, what)
