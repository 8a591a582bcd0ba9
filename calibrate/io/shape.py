"""The shape of a JSON document read back (``calibration.json``, ``hand.json``): checked before use.

``calibrate report`` rebuilds a report from such a file alone, and a file edited by hand or by
another program may miss a key or hold a list where an object belongs. :func:`check_shape`
compares a document with a small description of what the reader uses and refuses the first
difference with its key path, what was expected and what was found, so a damaged file is one
clear error, never a ``KeyError`` deep in a report writer.

A description is built from:

- a Python type or tuple of types (``str``, ``int``, ``NUMBER``): the value's type (``True`` is
  not a number here);
- a ``dict`` of key -> description: an object with those keys (``Optional(...)`` marks a key
  that may be absent);
- a one-item ``list`` ``[description]``: an array whose items all match;
- ``Each(description)``: an object whose values (any keys) all match;
- ``Nullable(description)``: ``null`` or a match; ``Length(n, description)``: an array of n;
- ``Exactly(value)``: that one value (a string such as the unit ``"m"``: a document in other
  units would be read as if it were in these);
- ``Within(limit)``: a finite number of magnitude at most ``limit`` (a length in metres, an angle
  in radians: a value no robot or hand has is damage, and would overflow the products downstream).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import CalibrationError

NUMBER = (int, float)


@dataclass(frozen=True)
class Optional:
    shape: object


@dataclass(frozen=True)
class Nullable:
    shape: object


@dataclass(frozen=True)
class Each:
    shape: object


@dataclass(frozen=True)
class Length:
    count: int
    shape: object


@dataclass(frozen=True)
class Within:
    limit: float


@dataclass(frozen=True)
class Exactly:
    value: object


_NAMES = {str: "a string", int: "an integer", float: "a number", bool: "true or false", dict: "an object",
          list: "an array", type(None): "null"}


def _found(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int) and abs(value) >= 10 ** 15:
        digits = len(str(abs(value)))
        return f"the number {'-' if value < 0 else ''}{str(abs(value))[0]}.{str(abs(value))[1:6]}e+{digits - 1}"
    if isinstance(value, (int, float)):
        return f"the number {value:.12g}" if isinstance(value, float) else f"the number {value}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {shown!r}"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    return _NAMES.get(type(value), type(value).__name__)


def _expected(shape) -> str:
    if isinstance(shape, Nullable):
        return f"{_expected(shape.shape)} or null"
    if isinstance(shape, Length):
        return f"an array of {shape.count}"
    if isinstance(shape, Within):
        return f"a number within +-{shape.limit:g}"
    if isinstance(shape, Exactly):
        return _found(shape.value)
    if isinstance(shape, (dict, Each)):
        return "an object"
    if isinstance(shape, list):
        return "an array"
    if shape == NUMBER or shape is float:
        return "a number"
    if isinstance(shape, tuple):
        return " or ".join(_NAMES.get(t, t.__name__) for t in shape)
    return _NAMES.get(shape, getattr(shape, "__name__", str(shape)))


def _where(parts: list) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text or "the top level"


def _matches_type(value, kinds) -> bool:
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    if isinstance(value, bool):
        return bool in kinds
    if float in kinds and isinstance(value, (int, float)):
        return math.isfinite(value) if isinstance(value, float) else abs(value) < 1e300   # an int beyond floats too
    return isinstance(value, kinds)


def check_shape(document, shape, name: str, *, error=CalibrationError, at: tuple = ()) -> None:
    """Refuse ``document`` with ``error`` at the first place it differs from ``shape`` (see the module).

    ``at`` is the key path of ``document`` inside a larger document, for the messages.
    """
    stack = [(list(at), document, shape, False)]
    while stack:
        parts, value, want, nullable = stack.pop()
        if isinstance(want, Nullable):
            if value is not None:
                stack.append((parts, value, want.shape, True))
            continue
        expected = _expected(want) + (" or null" if nullable else "")
        problem = None
        if isinstance(want, dict):
            if not isinstance(value, dict):
                problem = f"expected {expected}"
            else:
                for key, inner in want.items():
                    if key not in value and not isinstance(inner, Optional):
                        raise error(f"{name}: {_where(parts + [key])} is missing; expected {_expected(inner)}")
                for key, inner in reversed(list(want.items())):
                    if key in value:
                        stack.append((parts + [key], value[key], inner.shape if isinstance(inner, Optional) else inner,
                                      False))
        elif isinstance(want, Each):
            if not isinstance(value, dict):
                problem = f"expected {expected}"
            else:
                stack += [(parts + [str(k)], v, want.shape, False) for k, v in reversed(list(value.items()))]
        elif isinstance(want, (list, Length)):
            inner = want[0] if isinstance(want, list) else want.shape
            if not isinstance(value, list) or (isinstance(want, Length) and len(value) != want.count):
                problem = f"expected {expected}"
            else:
                stack += [(parts + [i], v, inner, False) for i, v in reversed(list(enumerate(value)))]
        elif isinstance(want, Exactly):
            if type(value) is not type(want.value) or value != want.value:
                problem = f"expected {expected}"
        elif isinstance(want, Within):
            if not (_matches_type(value, NUMBER) and abs(value) <= want.limit):
                problem = f"expected {expected}"
        elif not _matches_type(value, want):
            finite = isinstance(value, float) and not math.isfinite(value)
            problem = f"expected {expected}" + (" (finite)" if finite else "")
        if problem:
            raise error(f"{name}: {_where(parts)}: {problem}, found {_found(value)}")
