"""Tabular captures written: the simulator's tracker sessions and the tests' tables, read back by :mod:`.table`.

:func:`table_text` writes captures (one per sweep) as one CSV with a header and returns the
``[tables.<name>]`` declaration that reads it back (docs/sessions.md, "Tabular captures").
"""

from __future__ import annotations

import math

from .table import ANGLE_UNITS, LENGTH_UNITS


def _cell(value: float) -> str:
    return "" if not math.isfinite(value) else repr(float(value))


def table_text(captures: dict, *, kinds, length_unit: str = "m", angle_unit: str = "deg") -> tuple[str, dict]:
    """A CSV with a header holding one or more captures, and the declaration that reads it back.

    Parameters
    ----------
    captures : dict
        Sweep column value (e.g. the 1-based joint) -> :class:`Capture`; every capture has the
        same marker labels. With one entry and key None, no sweep column is written.
    kinds : sequence of str
        Per joint of the robot, "revolute" or "prismatic": the unit of channel ``q<joint>``.
    length_unit, angle_unit : str
        Units written (coordinates and prismatic readings; revolute readings).

    Returns
    -------
    text : str
        The CSV: columns ``sweep`` (when keyed), ``<label>_x``, ``<label>_y``, ``<label>_z`` per
        marker, then ``q<joint>`` for every channel ``q1..qn`` the captures carry (all of them the same).
    declaration : dict
        The keys of its ``[tables.<name>]`` table (for :func:`calibrate.io.session_text.session_toml_text`).
    """
    items = list(captures.items())
    first = items[0][1]
    labels = first.labels
    channels = [k for k in range(len(kinds)) if any(c.name == f"q{k + 1}" for c in first.analogs)]
    keyed = not (len(items) == 1 and items[0][0] is None)
    header = (["sweep"] if keyed else []) + [f"{label}_{axis}" for label in labels for axis in "xyz"]
    header += [f"q{k + 1}" for k in channels]
    lines = [",".join(header)]
    to_length, to_angle = 1.0 / LENGTH_UNITS[length_unit], 1.0 / ANGLE_UNITS[angle_unit]
    for key, capture in items:
        if capture.labels != labels:
            raise ValueError(f"every capture of one table needs the markers {labels}, found {capture.labels}")
        readings = [capture.analog_at_frames(f"q{k + 1}") * (to_angle if kinds[k] == "revolute" else to_length)
                    for k in channels]
        positions = capture.positions * to_length
        for frame in range(capture.n_frames):
            cells = [str(key)] if keyed else []
            cells += [_cell(v) for v in positions[frame].ravel()]
            cells += [_cell(values[frame]) for values in readings]
            lines.append(",".join(cells))
    declaration = {"rows": "stops" if first.stops else "frames", "rate": None if first.stops else float(first.rate),
                   "length_unit": length_unit, "angle_unit": angle_unit, "sweep_column": "sweep" if keyed else None,
                   "markers": {label: [f"{label}_{axis}" for axis in "xyz"] for label in labels},
                   "readings": {str(k + 1): f"q{k + 1}" for k in channels} or None}
    return "\n".join(lines) + "\n", {k: v for k, v in declaration.items() if v is not None}
