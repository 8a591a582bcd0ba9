"""Rendering ``session.toml`` text: the writing half of the session contract (:mod:`.session` reads it)."""

from __future__ import annotations

import re

import numpy as np


def toml_value(value) -> str:
    """A TOML literal for a string, bool, number or (nested) list."""
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        escaped = "".join(c if c >= " " and c != "\x7f" else f"\\u{ord(c):04x}" for c in escaped)
        return '"' + escaped + '"'
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def _key(key) -> str:
    key = str(key)
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else toml_value(key)


def _table_lines(header: str, mapping: dict, *, array: bool = False) -> list[str]:
    """``[header]`` (or ``[[header]]``) with its keys, then its sub-tables as ``[header.key]``."""
    lines = ["", f"[[{header}]]" if array else f"[{header}]"]
    nested = []
    for key, value in mapping.items():
        if value is None:
            continue
        if isinstance(value, dict):
            nested.append((key, value))
        else:
            lines.append(f"{_key(key)} = {toml_value(value)}")
    for key, value in nested:
        lines += _table_lines(f"{header}.{_key(key)}", value)
    return lines


def session_toml_text(*, robot: str, home, sweeps, joint_units: str = "deg", tcp_marker: str | None = None,
                      validation=None, root: str | None = None, tip: str | None = None,
                      markers: dict[int, list[str]] | None = None, comment: str = "", length_unit: str | None = None,
                      continuous=None, coupling: dict | None = None, tables: dict | None = None,
                      poses=None, meta: dict[str, str] | None = None, bags: dict | None = None) -> str:
    """Render a ``session.toml`` (readings in ``joint_units``; prismatic ones in ``length_unit``, default m).

    Parameters
    ----------
    sweeps : sequence
        ``(joint, capture file name, end reading)`` with 1-based joints, or dicts with the keys
        of a ``[[sweep]]`` table (``joint``, ``capture``, ``end``, ``start``, ``table``, ``select``).
    validation : tuple or dict, optional
        ``(capture file name, poses)``, or a dict with the keys of ``[validation]``.
    continuous : list or bool, optional
        Joints whose readings may wrap.
    coupling : dict, optional
        ``{"matrix": ..., "offset": ..., "identify": ...}`` in the file's units.
    tables : dict, optional
        Table name -> the keys of ``[tables.<name>]`` (``markers`` and ``readings`` as dicts).
    poses : sequence of dict, optional
        One dict per ``[[poses]]`` table (``markers`` as a dict link<k> -> labels).
    meta : dict, optional
        The ``[meta]`` QA record (text values).
    bags : dict, optional
        Bag name -> the keys of ``[bags.<name>]`` (``markers`` as a dict).

    The text of a session without the optional arguments is unchanged from earlier versions.
    """
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append(f"robot = {toml_value(robot)}")
    if root:
        lines.append(f"root = {toml_value(root)}")
    if tip:
        lines.append(f"tip = {toml_value(tip)}")
    lines.append(f"joint_units = {toml_value(joint_units)}")
    if length_unit is not None:
        lines.append(f"length_unit = {toml_value(length_unit)}")
    if home is not None:
        lines.append(f"home = {toml_value(list(home))}")
    if tcp_marker:
        lines.append(f"tcp_marker = {toml_value(tcp_marker)}")
    if continuous is not None:
        lines.append(f"continuous = {toml_value(continuous)}")
    for sweep in sweeps:
        if isinstance(sweep, dict):
            lines += _table_lines("sweep", sweep, array=True)
        else:
            joint, capture, end = sweep
            lines += ["", "[[sweep]]", f"joint = {int(joint)}", f"capture = {toml_value(capture)}", f"end = {toml_value(end)}"]
    if isinstance(validation, dict):
        lines += _table_lines("validation", validation)
    elif validation is not None:
        capture, pose_readings = validation
        lines += ["", "[validation]", f"capture = {toml_value(capture)}", "poses = ["]
        lines += [f"  {toml_value(list(pose))}," for pose in pose_readings]
        lines.append("]")
    if markers:
        lines += ["", "[markers]"] + [f"link{k} = {toml_value(list(v))}" for k, v in sorted(markers.items())]
    if coupling is not None:
        lines += _table_lines("coupling", coupling)
    for name, layout in (tables or {}).items():
        lines += _table_lines(f"tables.{_key(name)}", layout)
    for name, layout in (bags or {}).items():
        lines += _table_lines(f"bags.{_key(name)}", layout)
    for entry in poses or ():
        lines += _table_lines("poses", entry, array=True)
    if meta:
        lines += ["", "[meta]"] + [f"{k} = {toml_value(v)}" for k, v in meta.items()]
    return "\n".join(lines) + "\n"
