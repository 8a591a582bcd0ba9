"""A simulator's ``truth.json`` read as a robot model: the true robot of a ``calibrate simulate arm`` session.

The truth is a DH/Hayati table in the nominal's gauge (``dh``: rows SI, the tool point in the
last DH frame) and the joints' limits, so it is a robot model as a robots/ DH table is: ``calibrate
validate OUT --against DIR/truth.json`` compares a calibration of the session with the robot that
made it (the frame the capture saw it in, ``dh.base``, is removed by the comparison's alignment as
any nominal's is). A hand simulation's or a trial's ``truth.json`` is refused naming what it is.

This module reads the file into plain values (:class:`TruthTable`); :func:`calibrate.kinematics.chain.load_truth`
makes the chain of them (so this module needs nothing of ``chain`` and ``chain`` can dispatch to it).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..documents import JSON_LIMIT, loads_json
from ..errors import ModelError
from ..names import missing_file_hint
from ..paths import file_problem, read_text

#: the ``"schema"`` of an arm simulation's truth.json (files written before it carry none and ``"format": 1``)
ARM_TRUTH_SCHEMA = "urn:calibrate:schema:arm-truth:1"
#: the other truths the simulator writes, by schema and by a key only they have
_OTHER_TRUTHS = {"urn:calibrate:schema:hand-truth:1": "a hand simulation's (calibrate simulate hand)",
                 "urn:calibrate:schema:trial-truth:1": "a trial simulation's (calibrate simulate trial)"}
_OTHER_KEYS = {"hand": _OTHER_TRUTHS["urn:calibrate:schema:hand-truth:1"],
               "person": _OTHER_TRUTHS["urn:calibrate:schema:trial-truth:1"]}


@dataclass(frozen=True)
class TruthTable:
    """The true DH/Hayati table of a truth.json, SI: per row the keyword arguments of a ``DHRow``."""

    robot: str
    rows: tuple[dict, ...]          #: name, kind, a, alpha, d, theta, beta, limits, convention
    tool_point: tuple[float, float, float]
    home: tuple[float, ...] | None
    source: str


def _fail(path, where: str, message: str) -> ModelError:
    return ModelError(f"{path}: {where}: {message}" if where else f"{path}: {message}")


def _number(path, where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(path, where, f"expected a finite number, found {value!r:.60}")
    return float(value)


def _numbers(path, where: str, value, count: int) -> list[float]:
    if not isinstance(value, list) or len(value) != count:
        raise _fail(path, where, f"expected {count} numbers, found {value!r:.60}")
    return [_number(path, f"{where}[{i}]", v) for i, v in enumerate(value)]


def read_truth(path: str | os.PathLike) -> TruthTable:
    """The true robot's table of a simulated arm session from its ``truth.json`` (SI; no coupling: its readings
    are the physical joint values the simulator swept).

    Raises
    ------
    ModelError
        When the file is missing, not JSON, another simulation's truth, or lacks the DH table.
    """
    path = Path(path)
    problem = file_problem(path)
    if problem:
        hint = missing_file_hint(path.parent, path.name) if problem == "does not exist" else ""
        raise ModelError(f"{path}: {problem}{hint}; expected the truth.json of a calibrate simulate arm session")
    what = "the truth.json of calibrate simulate arm"
    document = loads_json(read_text(path, error=ModelError, what=what, limit=JSON_LIMIT), path, error=ModelError,
                          what=what)
    if not isinstance(document, dict):
        raise _fail(path, "", f"expected a JSON object ({what})")
    schema = document.get("schema")
    other = _OTHER_TRUTHS.get(schema) or next((text for key, text in _OTHER_KEYS.items() if key in document), None)
    if other and schema != ARM_TRUTH_SCHEMA:
        raise _fail(path, "", f"this is {other} truth.json, not an arm's; expected {what}")
    if schema not in (None, ARM_TRUTH_SCHEMA) or (schema is None and document.get("format") != 1):
        raise _fail(path, "schema", f"expected {ARM_TRUTH_SCHEMA} ({what}), found {schema!r:.60}")
    table, joints = document.get("dh"), document.get("joints")
    if not isinstance(table, dict) or not isinstance(table.get("joints"), list) or not table["joints"]:
        raise _fail(path, "dh", "expected the true DH table (dh.joints, one row per joint)")
    if not isinstance(joints, list) or len(joints) != len(table["joints"]):
        raise _fail(path, "joints", f"expected {len(table['joints'])} joints (one per row of dh.joints)")
    rows = []
    for k, (row, joint) in enumerate(zip(table["joints"], joints)):
        where = f"dh.joints[{k}]"
        if not isinstance(row, dict) or not isinstance(joint, dict):
            raise _fail(path, where, "expected a row {name, type, convention, a, alpha, d, theta, beta}")
        kind = row.get("type")
        if kind not in ("revolute", "prismatic"):
            raise _fail(path, f"{where}.type", f"expected 'revolute' or 'prismatic', found {kind!r:.60}")
        convention = row.get("convention", "DH")
        if convention not in ("DH", "Hayati"):
            raise _fail(path, f"{where}.convention", f"expected 'DH' or 'Hayati', found {convention!r:.60}")
        lower, upper = _numbers(path, f"joints[{k}].limits", joint.get("limits"), 2)
        if not lower < upper:
            raise _fail(path, f"joints[{k}].limits", f"[{lower:g}, {upper:g}] are not increasing")
        values = {key: _number(path, f"{where}.{key}", row.get(key)) for key in ("a", "alpha", "d", "theta", "beta")}
        name = row.get("name") if isinstance(row.get("name"), str) and row.get("name") else f"joint{k + 1}"
        rows.append(dict(name=name, kind=kind, limits=(lower, upper), convention=convention, **values))
    tool_point = _numbers(path, "dh.tool_point", table.get("tool_point"), 3)
    home = document.get("home")
    home = _numbers(path, "home", home, len(rows)) if home is not None else None
    robot = document.get("robot") if isinstance(document.get("robot"), str) else "simulated robot"
    return TruthTable(robot=Path(robot).stem, rows=tuple(rows), tool_point=tuple(tool_point),
                      home=None if home is None else tuple(home), source=str(path))
