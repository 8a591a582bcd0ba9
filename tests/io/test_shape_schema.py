"""The read-back checks (``calibrate.io.shape``) and the shipped JSON Schemas describe one document.

``calibrate report`` checks a ``calibration.json`` / ``hand.json`` with :func:`check_shape` (one-line
key-path errors, physical magnitudes) rather than with jsonschema at run time (a compiled dependency
for one read); so that the two descriptions cannot drift apart, every key the reader requires or uses is
walked here through the shipped schema: it must exist there with a compatible type, and a key the reader
requires must be required by the schema (else the reader would refuse a document the schema accepts).
"""

from __future__ import annotations

import json
from importlib import resources

import pytest

from calibrate.arm import document as arm_document
from calibrate.hand import outputs as hand_outputs
from calibrate.io.shape import NUMBER, Each, Length, Nullable, Optional, Within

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
