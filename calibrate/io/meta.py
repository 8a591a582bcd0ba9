"""The QA record of a session, ``[meta]``: who calibrated which robot where and when (docs/sessions.md).

Every value is text of at most 1 KiB (:data:`META_VALUE_LIMIT`); ``capture_date`` is a day (a TOML date or its ``YYYY-MM-DD`` text, kept as that
text), never a time. Refusals name the session file and the key (:func:`.declaration.fail`).
"""

from __future__ import annotations

from pathlib import Path

from ..names import key_hint
from .declaration import fail, shown

#: the QA record of a session ([meta]): who calibrated which robot where and when, all text
META_KEYS = ("serial", "robot_id", "operator", "cell", "customer", "capture_date")
#: the longest value, bytes of UTF-8: a serial, a name or a customer's is a line; every output copies them
#: (issue 31: a 10 MB serial was copied into calibration.json, report.json and the report)
META_VALUE_LIMIT = 1024


def meta_from_toml(path: Path, table) -> dict[str, str]:
    """The ``[meta]`` table: text values of :data:`META_KEYS` (``capture_date``: :func:`_capture_date`)."""
    if not isinstance(table, dict):
        raise fail(path, "meta", "expected a [meta] table")
    unknown = set(table) - set(META_KEYS)
    if unknown:
        raise fail(path, f"meta: {', '.join(sorted(unknown))}",
                   f"unknown key{key_hint(unknown, META_KEYS)}; expected {', '.join(META_KEYS)}")
    meta = {}
    for key in META_KEYS:
        if key not in table:
            continue
        value = table[key]
        if key == "capture_date":
            value = _capture_date(path, value)
        if not isinstance(value, str):
            raise fail(path, f"meta: {key}", f"expected text, found {shown(value)}")
        size = len(value.encode("utf-8", "surrogatepass"))
        if size > META_VALUE_LIMIT:
            raise fail(path, f"meta: {key}", f"expected text of at most {META_VALUE_LIMIT} bytes (1 KiB), found "
                                             f"{size:,} bytes")
        meta[key] = value
    return meta


def _capture_date(path: Path, value) -> str:
    """``capture_date``: the day of the capture, a TOML date (``2024-05-06``) or its ISO text, kept as that text.
    A time or a date with a time is refused: the QA record names the day, and a time alone names none."""
    import datetime

    if isinstance(value, str):
        try:
            parsed = datetime.date.fromisoformat(value) if len(value) == 10 else None
        except ValueError:
            parsed = None
        if parsed is not None and parsed.isoformat() == value:
            return value
    elif isinstance(value, datetime.date) and not isinstance(value, datetime.datetime):
        return value.isoformat()
    kind = (f"a date and time ({value.isoformat()})" if isinstance(value, datetime.datetime)
            else f"a time ({value.isoformat()})" if isinstance(value, datetime.time)
            else shown(value))
    raise fail(path, "meta: capture_date", f"expected the day of the capture, a date such as 2024-05-06 (YYYY-MM-DD, "
                                           f"no time), found {kind}")
