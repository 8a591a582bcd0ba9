"""Numbers written as text in a table cell: the one plain form every table reader accepts.

Python's ``float`` reads more than a table means: ``9_39.67`` (a digit group separator, 939.67),
fullwidth or other non-ASCII digits (``'１２'`` is 12), ``infinity``. A capture system or a
controller writes none of these, so a cell holding one is damage or a hand edit, and taking it as
a number would put a silently wrong value into a fit. :func:`number_from_text` reads the plain
decimal form only (ASCII digits, an optional sign, point and exponent) and the words ``nan`` and
``inf`` (which each reader then judges: missing, or refused as infinite).
"""

from __future__ import annotations

import re

_PLAIN = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_WORD = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE | re.ASCII)


def number_from_text(text: str) -> float:
    """The number a cell's ``text`` (stripped of surrounding spaces) writes.

    Raises
    ------
    ValueError
        When ``text`` is not a plain decimal number (``-1.5e3``, ``.5``, ``7``) nor ``nan``/``inf``
        with an optional sign: digit group separators, non-ASCII digits, hexadecimal and any other
        text are not numbers here.
    """
    text = text.strip()
    if _PLAIN.fullmatch(text) or _WORD.fullmatch(text):
        return float(text)
    raise ValueError(f"not a plain decimal number: {text[:20]!r}")


def is_number_like(text: str) -> bool:
    """Whether Python's ``float`` reads ``text`` although :func:`number_from_text` does not (``9_39``, ``'１２'``):
    a cell meant as a number but written in a form no table uses."""
    try:
        float(text)
    except ValueError:
        return False
    try:
        number_from_text(text)
    except ValueError:
        return True
    return False


def is_plain_number(text: str) -> bool:
    """Whether ``text`` is a number in the plain decimal form a table writes (not nan or inf)."""
    return _PLAIN.fullmatch(text) is not None
