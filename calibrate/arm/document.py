"""``calibration.json``, the document every output of ``calibrate arm`` is made from: its format and its reader.

The writers (:mod:`calibrate.arm.outputs`) make it; ``calibrate report``, ``calibrate validate``
and ``calibrate compensate`` read it back through :func:`read_calibration_document`, so no
consumer needs the pipeline. The reader checks the shape of what it returns (:data:`SHAPE`: every
key the report, the validation and the compensation read, with its type, and the SI ``units``
the schema fixes), so a file edited by hand or damaged is refused with the key, what was expected
and what was found, the same line for all three.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import CalibrationError
from ..io.files import read_json_document
from ..io.shape import NUMBER, Each, Exactly, Length, Nullable, Optional, Within, check_shape
from .compliance_entry import check_compliance_entry

#: the format number of calibration.json (a contract: changed only compatibly)
FORMAT = 1
#: the JSON Schema calibration.json follows (``calibrate/schemas/calibration.schema.json``, its ``$id``)
SCHEMA = f"urn:calibrate:schema:calibration:{FORMAT}"

#: no arm is a kilometre long, no DH angle is beyond a thousand radians: such a value is damage
LENGTH, ANGLE = Within(1e3), Within(1e3)
_ROW = {"a": LENGTH, "alpha": ANGLE, "d": LENGTH, "theta": ANGLE, "beta": ANGLE}
_STATS = {"mean_m": NUMBER, "rms_m": NUMBER, "max_m": NUMBER}
#: what a calibration.json must hold for its readers (see :mod:`calibrate.io.shape`)
SHAPE = {
    "format": int,
    "method": str,
    "units": {"length": Exactly("m"), "angle": Exactly("rad")},   # the readers take every value as SI
    "robot": {"nominal": str},
    "joints": [{"name": str, "type": str, "convention": str, **_ROW, "std": {key: Nullable(NUMBER) for key in _ROW},
                "status": Optional(Each(str)), "limits": Length(2, NUMBER)}],
    "nominal_joints": [{"name": str, "type": str, **_ROW}],
    "base": Length(4, Length(4, Within(1e4))),
    "tool": Length(4, Length(4, Within(1e4))),
    "axes": [{"joint": int, "name": str, "type": str, "method": str, "markers": [str], "samples": int, "rms_m": NUMBER,
              "point": Length(3, Within(1e4)),
              "arc_deg": Optional(Nullable(NUMBER)), "travel_m": Optional(NUMBER)}],
    "plots": Optional([{"joint": int, "markers": Each({"xy": [Length(2, NUMBER)], "center": Optional(Length(2, NUMBER)),
                                                       "radius": Optional(NUMBER), "mse_m2": Optional(Nullable(NUMBER))})}]),
    "markers": Each({"link": int}),
    "forward_check": [{"joint": int, "rms_m": NUMBER}],
    "refinement": Optional(Nullable({"iterations": int, "samples": int, "initial_rms_m": NUMBER, "rms_m": NUMBER,
                                     "correlation_factor": NUMBER})),
    "validation": Optional(Nullable({"capture": str, "poses": int, "marker": str,
                                     "errors_calibrated_m": [Nullable(NUMBER)], "errors_nominal_m": [Nullable(NUMBER)],
                                     "calibrated": _STATS, "nominal": _STATS, "improvement_percent": NUMBER})),
    "base_std": Optional(Nullable({"translation_m": Length(3, NUMBER), "rotation_rad": Length(3, NUMBER)})),
    "tool_std_m": Optional(Nullable([NUMBER])),
    "tool_source": Optional(str),
    "created_utc": Optional(str),
    "verdict": Optional({"status": str, "reasons": Optional([str])}),
    "residuals": Optional([{"joint": int, "file": str, "samples": int, "rejected": int,
                            "model_rms_m": NUMBER,
                            **{key: Optional(Nullable(NUMBER)) for key in ("sweep_fit_rms_m", "expected_rms_m",
                                                                           "consistency", "worst_marker_rms_m")},
                            "worst_marker": Optional(Nullable(str))}]),
    "rejected": Optional([{"joint": int, "file": str, "marker": str, "spikes": int, "outliers": int, "frames": str}]),
    "swaps": Optional([{"joint": int, "markers": Length(2, str), "frames": Length(2, int)}]),
    "warnings": Optional([str]),
    "inputs": Optional([{"file": str, "sha256": str}]),
    "schema": Optional(str),
    "home": [NUMBER],
    "joint_units": Optional(str),
    "coupling": Optional(Nullable({"matrix": [[NUMBER]], "offset": [NUMBER]})),
}
JOINT_TYPES, JOINT_UNITS = ("revolute", "prismatic"), ("deg", "rad")
#: what a parameter's ``status`` may say (the schema's enumeration)
STATUSES = ("identified", "gauge", "convention", "undetermined")


def check_calibration_document(document, name: str, *, error=CalibrationError) -> None:
    """Refuse a ``calibration.json`` document that its readers cannot use, saying where and why."""
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        found = document.get("format") if isinstance(document, dict) else None
        raise error(f"{name}: format {found!r}; this version reads format {FORMAT}")
    check_shape(document, SHAPE, name, error=error)
    joints, nominal = document["joints"], document["nominal_joints"]
    if len(joints) != len(nominal) or not joints:
        raise error(f"{name}: joints has {len(joints)} rows and nominal_joints {len(nominal)}; expected the same "
                    "number, at least one")
    n = len(joints)
    if document.get("schema", SCHEMA) != SCHEMA:
        raise error(f"{name}: schema {document['schema']!r}; this version reads {SCHEMA!r}")
    for j, joint in enumerate(joints):
        if joint["type"] not in JOINT_TYPES:
            raise error(f"{name}: joints[{j}].type is {joint['type']!r}; expected one of {', '.join(JOINT_TYPES)}")
        for key, value in joint["std"].items():
            if value is not None and not value >= 0:
                raise error(f"{name}: joints[{j}].std.{key} is {value!r}; expected a standard deviation (>= 0) or null")
        for key, value in joint.get("status", {}).items():
            if value not in STATUSES:
                raise error(f"{name}: joints[{j}].status.{key} is {value!r}; expected one of {', '.join(STATUSES)}")
        limits = joint.get("limits")
        if limits is not None and not limits[0] <= limits[1]:
            raise error(f"{name}: joints[{j}].limits is {limits}; expected [lower, upper] with lower <= upper")
    if len(document["home"]) != n:
        raise error(f"{name}: home has {len(document['home'])} values; expected one per joint ({n})")
    if document.get("joint_units", "deg") not in JOINT_UNITS:
        raise error(f"{name}: joint_units is {document['joint_units']!r}; expected one of {', '.join(JOINT_UNITS)}")
    coupling = document.get("coupling")
    if coupling is not None and (len(coupling["matrix"]) != n or any(len(row) != n for row in coupling["matrix"])
                                 or len(coupling["offset"]) != n):
        raise error(f"{name}: coupling.matrix is {len(coupling['matrix'])} rows (offset {len(coupling['offset'])}); "
                    f"expected {n} x {n} and {n} values for the {n} joints")
    _check_meaning(document, name, n, error)
    if document.get("compliance") is not None:        # the entry validate and compensate compute with: report too
        check_compliance_entry(document["compliance"], name, n, error=error)


#: a reading beyond a thousand radians (or metres) is damage: the session reader refuses beyond 100 turns
READING = 1e3
VERDICTS = ("ok", "suspect", "failed")


def _check_meaning(document: dict, name: str, n: int, error) -> None:
    """What the shape cannot say: values of the right type that no calibration writes (a home of 1e6 rad, a
    pose that is not rigid, a marker on a link the robot lacks, a singular coupling, an unknown verdict)."""
    from ..kinematics.geometry import is_rigid

    names = [joint["name"] for joint in document["joints"]]
    if len(set(names)) != len(names):
        raise error(f"{name}: joints name {sorted({x for x in names if names.count(x) > 1})} twice; expected one name "
                    "per joint")
    joints = document.get("robot", {}).get("joints")
    if joints is not None and joints != n:
        raise error(f"{name}: robot.joints is {joints!r}; the document holds {n} joints")
    for key, values in (("home", document["home"]),) + tuple((f"joints[{j}].limits", joint["limits"])
                                                          for j, joint in enumerate(document["joints"])):
        worst = max((abs(v) for v in values), default=0.0)
        if worst > READING:
            raise error(f"{name}: {key} holds {worst:g}; expected readings within +-{READING:g} (rad or m, SI)")
    for key in ("base", "tool"):
        if not is_rigid(document[key]):
            raise error(f"{name}: {key} is not a rigid transform (an orthonormal rotation, last row 0 0 0 1)")
    for label, marker in document["markers"].items():
        if not 0 <= marker["link"] <= n:
            raise error(f"{name}: markers.{label}.link is {marker['link']}; expected link0..link{n}")
        local = marker.get("local_m")
        if local is not None and not (isinstance(local, list) and len(local) == 3
                                      and all(isinstance(v, (int, float)) and abs(v) <= READING for v in local)):
            raise error(f"{name}: markers.{label}.local_m is {str(local)[:60]}; expected [x, y, z] within "
                        f"+-{READING:g} m")
    coupling = document.get("coupling")
    if coupling is not None:
        _check_coupling(coupling, "coupling", name, n, error)
        if coupling.get("declared") is not None:     # the controller's, which compensate maps programs through
            _check_coupling(coupling["declared"], "coupling.declared", name, n, error)
    for k, axis in enumerate(document["axes"]):
        direction = axis.get("direction")
        if direction is None:
            continue
        if not (isinstance(direction, list) and len(direction) == 3 and all(_is_number(v) for v in direction)
                and abs(math.fsum(v * v for v in direction) - 1.0) <= UNIT_SLACK):
            raise error(f"{name}: axes[{k}].direction is {str(direction)[:60]}; expected a unit vector [x, y, z] "
                        "(the fitted axis' direction, length 1)")
    status = (document.get("verdict") or {}).get("status")
    if status is not None and status not in VERDICTS:
        raise error(f"{name}: verdict.status is {status!r}; expected one of {', '.join(VERDICTS)}")
    for k, residual in enumerate(document.get("residuals") or []):
        if not residual["model_rms_m"] >= 0:
            raise error(f"{name}: residuals[{k}].model_rms_m is {residual['model_rms_m']!r}; expected an RMS (>= 0)")
    validation = document.get("validation") or {}
    for key in ("errors_calibrated_m", "errors_nominal_m"):
        if any(v is not None and not v >= 0 for v in validation.get(key, [])):
            raise error(f"{name}: validation.{key} holds a negative distance; expected distances (>= 0) or null")


#: an axis direction whose squared length is off 1 by more than this is not a direction the writer made
UNIT_SLACK = 1e-6


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_coupling(entry, key: str, name: str, n: int, error) -> None:
    """A coupling of calibration.json (``coupling`` or ``coupling.declared``): an invertible n x n matrix and n
    offsets, every value within +-:data:`READING` (readings beyond it are refused by the session reader)."""
    import numpy as np

    matrix, offset = (entry.get(k) if isinstance(entry, dict) else None for k in ("matrix", "offset"))
    if not (isinstance(matrix, list) and len(matrix) == n and all(isinstance(r, list) and len(r) == n for r in matrix)
            and all(_is_number(v) for r in matrix for v in r)):
        raise error(f"{name}: {key}.matrix is {str(matrix)[:60]}; expected {n} rows of {n} finite numbers")
    if not (isinstance(offset, list) and len(offset) == n and all(_is_number(v) for v in offset)):
        raise error(f"{name}: {key}.offset is {str(offset)[:60]}; expected {n} finite numbers (rad or m)")
    worst = max(abs(v) for v in offset)
    if worst > READING:
        raise error(f"{name}: {key}.offset holds {worst:g}; expected joint values within +-{READING:g} (rad or m, SI)")
    array = np.array(matrix, dtype=float)
    if np.abs(array).max() > READING or not np.linalg.cond(array) < 1e12:
        raise error(f"{name}: {key}.matrix is singular or beyond +-{READING:g}; expected the invertible matrix "
                    "that turns readings into joint values")


def contradiction(path, source: str, loaded: str, named) -> str:
    """The message for a calibration.json whose ``robot.nominal_source`` (the file or example-robot-data name the
    nominal model was loaded from) holds another model than ``robot.nominal`` (that model's name) says."""
    return (f"{path}: robot.nominal is {named!r} but robot.nominal_source {source!r} holds the model {loaded!r}; "
            "expected the name of the model its source holds (the document was edited, or the file replaced)")


def read_calibration_document(out, *, error=CalibrationError) -> tuple[Path, dict]:
    """Read ``calibration.json`` (or the folder holding it); refuse it with ``error`` when unreadable or malformed."""
    path, document = read_json_document(out, "calibration.json", "calibrate arm", error=error)
    check_calibration_document(document, str(path), error=error)
    return path, document
