"""The read-back checks (``calibrate.io.shape``) and the shipped JSON Schemas describe one document.

``calibrate report`` checks a ``calibration.json`` / ``hand.json`` with :func:`check_shape` (one-line
key-path errors, physical magnitudes) rather than with jsonschema at run time (a compiled dependency
for one read); so that the two descriptions cannot drift apart, every key the reader requires or uses is
walked here through the shipped schema: it must exist there with a compatible type, and a key the reader
requires must be required by the schema (else the reader would refuse a document the schema accepts).
The other way round, a key the schema requires and ``calibrate report``, ``validate`` or ``compensate``
read must be checked by the reader, and the units must be the schema's: else the reader passes a
document its users then misread (metres taken for furlongs) or fail on with a ``KeyError``.
"""

from __future__ import annotations

import copy
import json
from importlib import resources

import pytest
from click.testing import CliRunner
from support import simulated

from calibrate.arm import document as arm_document
from calibrate.arm.compensate import read_compensation_model
from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.arm.report import report_texts
from calibrate.arm.validate import load_calibration
from calibrate.errors import CalibrationError
from calibrate.hand import outputs as hand_outputs
from calibrate.io.shape import NUMBER, Each, Exactly, Length, Nullable, Optional, Within
from cli import main

#: shape type -> the JSON Schema types that hold it
_TYPES = {int: {"integer"}, float: {"number"}, str: {"string"}, bool: {"boolean"}}


def _schema(name):
    return json.loads(resources.files("calibrate").joinpath(f"schemas/{name}.schema.json").read_text())


def _resolve(node, root):
    while "$ref" in node:
        ref = node["$ref"]
        assert ref.startswith("#/"), ref
        target = root
        for part in ref[2:].split("/"):
            target = target[part]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    return node


def _alternatives(node, root):
    """The schema's branches for one value: anyOf/oneOf expanded, refs resolved."""
    node = _resolve(node, root)
    branches = node.get("anyOf") or node.get("oneOf")
    if branches:
        return [b for branch in branches for b in _alternatives(branch, root)]
    return [node]


def _types(node):
    kind = node.get("type")
    if kind is None:
        return None            # unconstrained
    return set(kind if isinstance(kind, list) else [kind])


def _walk(shape, nodes, root, where, problems):
    """Compare ``shape`` with the schema branches ``nodes`` of one value at key path ``where``."""
    if isinstance(shape, Optional):
        shape = shape.shape
    nullable = isinstance(shape, Nullable)
    if nullable:
        shape = shape.shape
    if isinstance(shape, Exactly):
        fixed = [n for n in nodes if "const" in n or "enum" in n]
        if not fixed or any(shape.value not in n.get("enum", [n.get("const")]) for n in fixed):
            problems.append(f"{where}: the reader wants {shape.value!r}, the schema allows "
                            f"{[n.get('enum', n.get('const')) for n in fixed] or 'any value'}")
        return
    if isinstance(shape, Within):
        wanted = {"number"}
    elif isinstance(shape, dict) or isinstance(shape, Each):
        wanted = {"object"}
    elif isinstance(shape, (list, Length)):
        wanted = {"array"}
    elif shape == NUMBER or shape is float:
        wanted = {"number"}
    else:
        wanted = _TYPES[shape]
    allowed = set()
    for node in nodes:
        types = _types(node)
        allowed |= {"any"} if types is None else types
    if "integer" in wanted and "number" in allowed:
        allowed.add("integer")
    if "any" not in allowed and not wanted & allowed:
        problems.append(f"{where}: the reader wants {sorted(wanted)}, the schema allows {sorted(allowed)}")
        return
    if nullable and "any" not in allowed and "null" not in allowed:
        problems.append(f"{where}: the reader accepts null, the schema does not")
    objects = [n for n in nodes if _types(n) is None or "object" in _types(n)]
    arrays = [n for n in nodes if _types(n) is None or "array" in _types(n)]
    if isinstance(shape, dict):
        for key, inner in shape.items():
            held = [_alternatives(n["properties"][key], root) for n in objects if key in n.get("properties", {})]
            extra = [_alternatives(n["additionalProperties"], root) for n in objects
                     if isinstance(n.get("additionalProperties"), dict) and key not in n.get("properties", {})]
            branches = [b for group in held + extra for b in group]
            if not branches:
                if not any(n.get("additionalProperties", True) is not False and "properties" not in n for n in objects):
                    problems.append(f"{where}.{key}: used by the reader, not in the schema")
                continue
            if not isinstance(inner, Optional) and not any(key in n.get("required", ()) for n in objects):
                problems.append(f"{where}.{key}: required by the reader, optional in the schema")
            _walk(inner, branches, root, f"{where}.{key}", problems)
    elif isinstance(shape, Each):
        branches = [b for n in objects if isinstance(n.get("additionalProperties"), dict)
                    for b in _alternatives(n["additionalProperties"], root)]
        branches += [b for n in objects for value in n.get("patternProperties", {}).values()
                     for b in _alternatives(value, root)]
        if branches:
            _walk(shape.shape, branches, root, f"{where}.*", problems)
    elif isinstance(shape, (list, Length)):
        inner = shape[0] if isinstance(shape, list) else shape.shape
        branches = [b for n in arrays if isinstance(n.get("items"), dict) for b in _alternatives(n["items"], root)]
        if isinstance(shape, Length):
            for n in arrays:
                low, high = n.get("minItems"), n.get("maxItems")
                if (low is not None and low > shape.count) or (high is not None and high < shape.count):
                    problems.append(f"{where}: the reader wants {shape.count} items, the schema {low}..{high}")
        if branches:
            _walk(inner, branches, root, f"{where}[]", problems)


@pytest.mark.parametrize("shape, name", [(arm_document.SHAPE, "calibration"), (hand_outputs.SHAPE, "hand")],
                         ids=["calibration.json", "hand.json"])
def test_every_key_the_reader_checks_is_in_the_shipped_schema(shape, name):
    root = _schema(name)
    problems = []
    _walk(shape, [_resolve(root, root)], root, name, problems)
    assert not problems, "\n".join(problems)


def test_the_walk_finds_a_divergence():
    """The comparison can fail: a reader key the schema lacks, a type it contradicts, a requirement it relaxes."""
    root = {"type": "object", "required": ["a"], "additionalProperties": False,
            "properties": {"a": {"type": "string"}, "b": {"type": "array", "items": {"type": "number"}},
                           "c": {"type": "integer"}}}
    problems = []
    _walk({"a": int, "b": [str], "c": int, "d": Optional(str), "e": NUMBER}, [root], root, "doc", problems)
    assert problems == ["doc.a: the reader wants ['integer'], the schema allows ['string']",
                        "doc.b: required by the reader, optional in the schema",
                        "doc.b[]: the reader wants ['string'], the schema allows ['number']",
                        "doc.c: required by the reader, optional in the schema",
                        "doc.d: used by the reader, not in the schema",
                        "doc.e: used by the reader, not in the schema"]


def _objects(node, root):
    """The object branches of a schema node (refs resolved, allOf merged, each oneOf/anyOf branch
    merged with the keys beside it: an axis requires its point whichever branch it takes)."""
    node = _resolve(node, root)
    own = {k: v for k, v in node.items() if k not in ("anyOf", "oneOf")}
    out = []
    for alternative in node.get("anyOf") or node.get("oneOf") or [{}]:
        alternative = _resolve(alternative, root)
        branch = {**own, **{k: v for k, v in alternative.items() if k not in ("required", "properties")},
                  "required": [*own.get("required", ()), *alternative.get("required", ())],
                  "properties": {**own.get("properties", {}), **alternative.get("properties", {})}}
        if "anyOf" in alternative or "oneOf" in alternative:
            out += _objects(alternative | {k: v for k, v in branch.items() if k in ("required", "properties")}, root)
            continue
        parts = [branch] + [b for part in branch.get("allOf", ()) for b in _objects(part, root)]
        merged = {"required": [k for p in parts for k in p.get("required", ())],
                  "properties": {k: v for p in parts for k, v in p.get("properties", {}).items()},
                  "additionalProperties": next((p["additionalProperties"] for p in parts
                                                if isinstance(p.get("additionalProperties"), dict)), None),
                  "items": next((p["items"] for p in parts if isinstance(p.get("items"), dict)), None)}
        out.append(merged)
    return out


def _required_paths(node, value, root, path=()):
    """Every key path of ``value`` (a written document) that the schema requires there: in each object,
    in the first item of each array and the first value of each map."""
    for branch in _objects(node, root):
        if isinstance(value, dict):
            for key in dict.fromkeys(branch["required"]):
                if key in value:
                    yield path + (key,)
                    if key in branch["properties"]:
                        yield from _required_paths(branch["properties"][key], value[key], root, path + (key,))
            if branch["additionalProperties"] and value:
                key = next(k for k in value if k not in branch["properties"])  if any(
                    k not in branch["properties"] for k in value) else None
                if key is not None:
                    yield from _required_paths(branch["additionalProperties"], value[key], root, path + (key,))
        elif isinstance(value, list) and value and branch["items"]:
            yield from _required_paths(branch["items"], value[0], root, path + (0,))


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A calibration.json of calibrate arm (a small simulated session): its folder and its document."""
    folder = tmp_path_factory.mktemp("arm")
    _, session = simulated(folder / "session", frames=40, markers_per_link=1)
    write_arm_outputs(calibrate_arm(session, ArmOptions(refine=False)), folder / "out")
    return folder / "out", json.loads((folder / "out" / "calibration.json").read_text(encoding="utf-8"))


def _without(document, path):
    damaged = copy.deepcopy(document)
    parent = damaged
    for part in path[:-1]:
        parent = parent[part]
    del parent[path[-1]]
    return damaged


def test_a_key_the_schema_requires_and_the_readers_use_is_checked_by_the_reader(written, tmp_path):
    """Delete each key the schema requires, one at a time: the reader refuses the document, or report,
    validate and compensate all read it (so the key is one they do without)."""
    folder, document = written
    arm_document.check_calibration_document(document, "calibration.json")   # the written document passes
    paths = list(dict.fromkeys(_required_paths(_schema("calibration"), document, _schema("calibration"))))
    assert ("home",) in paths and ("units", "length") in paths and ("joints", 0, "limits") in paths
    problems = []
    for path in paths:
        damaged = _without(document, path)
        try:
            arm_document.check_calibration_document(damaged, "calibration.json")
        except CalibrationError:
            continue
        (tmp_path / "calibration.json").write_text(json.dumps(damaged), encoding="utf-8")
        for user, read in (("report", report_texts), ("validate", lambda _: load_calibration(tmp_path)),
                           ("compensate", lambda _: read_compensation_model(tmp_path))):
            try:
                read(damaged)
            except Exception as exc:   # noqa: BLE001 - any failure of a user is the finding
                problems.append(f"{'.'.join(map(str, path))}: the reader accepts its absence, {user} fails ({exc!r})")
    assert not problems, "\n".join(problems)


def test_the_reader_takes_the_units_the_schema_names_and_no_other(written):
    _, document = written
    units = _resolve(_schema("calibration")["properties"]["units"], _schema("calibration"))
    wanted = {key: node["const"] for key, node in units["properties"].items()}
    assert set(wanted) == set(units["required"]) and document["units"] == wanted
    for damaged, key in [({**document, "units": "furlongs"}, "units"), (_without(document, ("units",)), "units")] + [
            ({**document, "units": {**wanted, key: other}}, f"units.{key}")
            for key in wanted for other in ("furlongs", wanted[key].upper(), None)]:
        with pytest.raises(CalibrationError, match=rf"^calibration.json: {key}[: ]"):
            arm_document.check_calibration_document(damaged, "calibration.json")


@pytest.mark.parametrize("damage, key", [(lambda d: d.pop("home"), "home"),
                                         (lambda d: d.update(units="furlongs"), "units"),
                                         (lambda d: d["units"].update(length="mm"), "units.length")],
                         ids=["no home", "units furlongs", "length in mm"])
@pytest.mark.parametrize("command", [["report"], ["validate", "--against", "melfa_rv2a"],
                                     ["compensate", "--program", "PROGRAM", "-o", "COMPENSATED"]],
                         ids=["report", "validate", "compensate"])
def test_report_validate_and_compensate_refuse_it_alike(written, tmp_path, damage, key, command):
    folder, document = written
    damaged = copy.deepcopy(document)
    damage(damaged)
    out = tmp_path / "out"
    out.mkdir()
    (out / "calibration.json").write_text(json.dumps(damaged), encoding="utf-8")
    (tmp_path / "program.csv").write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n", encoding="utf-8")
    args = [a.replace("PROGRAM", str(tmp_path / "program.csv")).replace("COMPENSATED", str(tmp_path / "c")) for a in command]
    result = CliRunner().invoke(main, [args[0], str(out), *args[1:]])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 1, result.output
    assert len(lines) == 1 and f"calibration.json: {key}" in lines[0], result.output
    assert "KeyError" not in result.output and not (out / "report.html").exists()
