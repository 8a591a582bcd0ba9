"""The JSON Schemas of calibrate's JSON outputs (``calibrate/schemas/*.schema.json``, shipped with the package).

Every JSON document calibrate writes or prints names its schema in ``"schema"`` (the schema's
``$id``, a URN ending in the format number): ``calibration.json``, ``report.json`` (also
``calibrate arm --json``), ``hand.json``, ``calibrate hand --json``, ``calibrate validate --json``,
``track.json``, ``correct.json``, ``calibrate inspect --json``, ``calibrate robots --json``, each line of a batch's
``calibrate arm S1 S2 ... --json`` (JSON Lines) and the simulators' ``truth.json`` (arm, hand,
trial). Validate one with any JSON Schema (2020-12) validator, e.g.
``jsonschema.validate(document, json_schema("calibration"))``.
"""

from __future__ import annotations

import json
from importlib import resources

#: schema name -> the file in calibrate/schemas/
SCHEMAS = {name: f"{name}.schema.json" for name in (
    "calibration", "report", "hand", "hand-summary", "validation", "track", "inspect", "robots", "batch", "arm-truth",
    "hand-truth", "trial-truth", "correct")}


def schema_id(name: str, format: int = 1) -> str:
    """The ``"schema"`` value (the ``$id``) of schema ``name`` at ``format``: ``urn:calibrate:schema:<name>:<format>``."""
    return f"urn:calibrate:schema:{name}:{format}"


def tagged(name: str, fields: dict, format: int = 1) -> dict:
    """``fields`` as a document of schema ``name``: ``"format"`` and ``"schema"`` first (``calibrate inspect
    --json``, ``robots --json``, a batch's lines)."""
    return {"format": format, "schema": schema_id(name, format), **fields}


def json_schema(name: str) -> dict:
    """The JSON Schema ``name`` (one of :data:`SCHEMAS`, or a document's ``"schema"`` URN)."""
    if name.startswith("urn:calibrate:schema:"):
        name = name.split(":")[3]
    if name not in SCHEMAS:
        raise KeyError(f"no schema '{name}'; calibrate ships {', '.join(SCHEMAS)}")
    return json.loads((resources.files("calibrate") / "schemas" / SCHEMAS[name]).read_text(encoding="utf-8"))
