"""Tolerance specs: ``spec.toml`` and the PASS / FAIL of a calibration against it (a QA sign-off).

A spec names limits in mm and degrees (the file is the edge of the program)::

    name = "Cell 4 acceptance"      # optional, shown in the report
    tcp_rms_mm = 0.5                # TCP error at the held-out poses ([validation] of the session)
    tcp_max_mm = 1.5
    verdict = true                  # the fit's verdict must be "ok" ("suspect" and "failed" fail)

    [deviation]                     # every identified DH/Hayati parameter against the nominal's
    length_mm = 5.0                 # a and d
    angle_deg = 0.5                 # alpha, theta and beta
    a_mm = 3.0                      # optional: a limit for one kind of parameter

Every key is optional; a spec needs at least one limit. :func:`judge` reads a ``calibration.json``
document (SI) and gives one criterion per limit (for the deviation, one per kind of parameter,
naming the worst joint): ``PASS`` when the value is at or below the limit (equal to it within
:data:`AT_LIMIT`, relative: the limit written in the file, read back), ``FAIL`` above it,
``NOT JUDGED`` when the document holds no such figure (no held-out poses; a calibration made
without a verdict of the fit; no identified parameter of that kind). The result is ``PASS`` when
every criterion passes, ``FAIL`` when any fails, else ``NOT JUDGED``. Gauge and convention
parameters are never judged: the data does not determine them.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..documents import TOML_LIMIT, loads_toml
from ..errors import CalibrationError
from ..names import key_hint, missing_file_hint
from ..paths import read_text

PASS, FAIL, NOT_JUDGED = "PASS", "FAIL", "NOT JUDGED"
#: a value this close to its limit (relative) is at the limit, and passes: mm in the file, m inside
AT_LIMIT = 1e-9
#: deviation keys: per kind of parameter, the file key and its scale to SI
_DEVIATION = {"a": ("a_mm", 1e-3), "d": ("d_mm", 1e-3), "alpha": ("alpha_deg", math.pi / 180),
              "theta": ("theta_deg", math.pi / 180), "beta": ("beta_deg", math.pi / 180)}
_TOP_KEYS = {"name", "tcp_rms_mm", "tcp_max_mm", "verdict", "deviation"}
_DEVIATION_KEYS = {"length_mm", "angle_deg"} | {key for key, _ in _DEVIATION.values()}
_ANGLES = ("alpha", "theta", "beta")


class SpecError(CalibrationError, ValueError):
    """A tolerance spec that cannot be read (exit status 1, nothing is calibrated)."""


@dataclass(frozen=True)
class Spec:
    """Limits of a tolerance spec, SI (m, rad); None where the spec sets none."""

    name: str = ""
    tcp_rms: float | None = None
    tcp_max: float | None = None
    deviation: dict = field(default_factory=dict)   #: parameter ("a", "alpha", ...) -> limit
    verdict: bool = False
    file: str = ""
    sha256: str = ""

    def to_dict(self) -> dict:
        """The spec as ``calibration.json`` stores it (SI, explicit units)."""
        return {"name": self.name, "file": self.file, "sha256": self.sha256, "tcp_rms_m": self.tcp_rms,
                "tcp_max_m": self.tcp_max, "verdict_ok": self.verdict,
                "deviation": {f"{key}_{'rad' if key in _ANGLES else 'm'}": value for key, value in self.deviation.items()}}

    @classmethod
    def from_dict(cls, entry: dict) -> "Spec":
        deviation = {key.rsplit("_", 1)[0]: value for key, value in (entry.get("deviation") or {}).items()}
        return cls(name=entry.get("name", ""), tcp_rms=entry.get("tcp_rms_m"), tcp_max=entry.get("tcp_max_m"),
                   deviation=deviation, verdict=bool(entry.get("verdict_ok")), file=entry.get("file", ""),
                   sha256=entry.get("sha256", ""))


@dataclass(frozen=True)
class Criterion:
    """One criterion of a spec, judged (figures in mm or deg, as people read them)."""

    name: str          #: "tcp_rms", "tcp_max", "deviation_a", ..., "verdict"
    label: str
    status: str        #: PASS, FAIL or NOT JUDGED
    value: float | str | None
    limit: float | str | None
    unit: str
    detail: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "label": self.label, "status": self.status, "value": self.value,
                "limit": self.limit, "unit": self.unit, "detail": self.detail}


@dataclass(frozen=True)
class SpecResult:
    spec: Spec
    criteria: tuple[Criterion, ...]

    @property
    def result(self) -> str:
        statuses = {criterion.status for criterion in self.criteria}
        if FAIL in statuses:
            return FAIL
        return PASS if statuses == {PASS} else NOT_JUDGED

    def to_dict(self) -> dict:
        """The judged spec as ``report.json`` holds it."""
        return {"name": self.spec.name, "file": self.spec.file, "sha256": self.spec.sha256, "result": self.result,
                "criteria": [criterion.to_dict() for criterion in self.criteria]}


def _limit(path: Path, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise SpecError(f"{path}: {key}: expected a limit (a number >= 0), found {value!r}")
    return float(value)


def load_spec(path: str | os.PathLike) -> Spec:
    """Read and check a ``spec.toml`` (format in the module docstring).

    Raises
    ------
    SpecError
        Missing or unreadable file, unknown key, a limit that is not a number >= 0, no limit at all.
    """
    from ..io.files import sha256_of

    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise SpecError(f"{path}: no such spec file{missing_file_hint(path.parent, path.name)}")
    what = "a spec file (TOML text)"
    document = loads_toml(read_text(path, error=SpecError, what=what, limit=TOML_LIMIT), path, error=SpecError, what=what)
    unknown = set(document) - _TOP_KEYS
    if unknown:
        raise SpecError(f"{path}: {', '.join(sorted(unknown))}: unknown key{key_hint(unknown, _TOP_KEYS)}; "
                        f"expected {', '.join(sorted(_TOP_KEYS))}")
    name = document.get("name", "")
    if not isinstance(name, str):
        raise SpecError(f"{path}: name: expected text, found {name!r}")
    verdict = document.get("verdict", False)
    if not isinstance(verdict, bool):
        raise SpecError(f"{path}: verdict: expected true or false, found {verdict!r}")
    table = document.get("deviation", {})
    if not isinstance(table, dict):
        raise SpecError(f"{path}: deviation: expected a [deviation] table, found {table!r}")
    unknown = set(table) - _DEVIATION_KEYS
    if unknown:
        raise SpecError(f"{path}: deviation: {', '.join(sorted(unknown))}: unknown key"
                        f"{key_hint(unknown, _DEVIATION_KEYS)}; expected "
                        f"{', '.join(sorted(_DEVIATION_KEYS))}")
    deviation = {}
    for key, (file_key, scale) in _DEVIATION.items():
        common = "angle_deg" if key in _ANGLES else "length_mm"
        chosen = file_key if file_key in table else common if common in table else None
        if chosen is not None:
            deviation[key] = _limit(path, f"deviation: {chosen}", table[chosen]) * scale
    tcp = {key: _limit(path, key, document[key]) * 1e-3 for key in ("tcp_rms_mm", "tcp_max_mm") if key in document}
    spec = Spec(name=name, tcp_rms=tcp.get("tcp_rms_mm"), tcp_max=tcp.get("tcp_max_mm"), deviation=deviation,
                verdict=verdict, file=path.name, sha256=sha256_of(path))
    if spec.tcp_rms is None and spec.tcp_max is None and not deviation and not verdict:
        raise SpecError(f"{path}: no limit; expected at least one of tcp_rms_mm, tcp_max_mm, verdict = true or a "
                        "[deviation] table")
    return spec


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _compare(value: float, limit: float) -> str:
    return PASS if value <= limit * (1.0 + AT_LIMIT) else FAIL


def judge(spec: Spec, document: dict) -> SpecResult:
    """Judge a ``calibration.json`` document (SI) against ``spec`` (see the module docstring)."""
    criteria = []
    validation = document.get("validation")
    for name, limit, key, label in (("tcp_rms", spec.tcp_rms, "rms_m", "TCP RMS error at held-out poses"),
                                    ("tcp_max", spec.tcp_max, "max_m", "TCP max error at held-out poses")):
        if limit is None:
            continue
        if not validation:
            criteria.append(Criterion(name, label, NOT_JUDGED, None, limit * 1e3, "mm",
                                      "the session has no held-out poses ([validation] with a TCP marker)"))
            continue
        value = validation["calibrated"][key]
        criteria.append(Criterion(name, label, _compare(value, limit), value * 1e3, limit * 1e3, "mm",
                                  f"{validation['seen']} of {validation['poses']} poses of {validation['capture']}"
                                  if "seen" in validation else f"{validation['poses']} poses of {validation['capture']}"))
    for key, limit in spec.deviation.items():
        angle = key in _ANGLES
        unit, scale = ("deg", 180 / math.pi) if angle else ("mm", 1e3)
        worst = None
        for k, (joint, nominal) in enumerate(zip(document["joints"], document["nominal_joints"])):
            if joint.get("status", {}).get(key, "identified") != "identified":
                continue
            difference = joint[key] - nominal[key]
            difference = abs(_wrap(difference) if angle else difference)
            if worst is None or difference > worst[0]:
                worst = (difference, k + 1, joint["name"])
        label = f"deviation of {key} from the nominal"
        if worst is None:
            criteria.append(Criterion(f"deviation_{key}", label, NOT_JUDGED, None, limit * scale, unit,
                                      f"no identified {key} (gauge or convention everywhere)"))
            continue
        criteria.append(Criterion(f"deviation_{key}", label, _compare(worst[0], limit), worst[0] * scale, limit * scale,
                                  unit, f"worst: joint {worst[1]} ({worst[2]})"))
    if spec.verdict:
        verdict = document.get("verdict")
        label = "verdict of the fit"
        if not verdict or "status" not in verdict:
            criteria.append(Criterion("verdict", label, NOT_JUDGED, None, "ok", "",
                                      "the calibration carries no verdict of the fit"))
        else:
            status = verdict["status"]
            reasons = "; ".join(verdict.get("reasons") or [])
            criteria.append(Criterion("verdict", label, PASS if status == "ok" else FAIL, status, "ok", "", reasons))
    return SpecResult(spec=spec, criteria=tuple(criteria))
