"""The ``compliance`` entry of ``calibration.json``: what it must hold, checked once for every reader.

``calibrate report``, ``calibrate validate`` and ``calibrate compensate`` read calibration.json through
:func:`calibrate.arm.document.read_calibration_document`, which calls :func:`check_compliance_entry`;
:func:`calibrate.arm.compliance.compliance_from_document` calls it too (a caller may hand it a document it
built). So the three commands refuse the same entries with the same line (issue 31: ``report`` took a
negative or a 1e300 compliance, a joint 9 of 6, a missing ``joints``, a 2-value gravity, a list).

Bounds (SI): a joint compliance ``c`` in (0, 1] rad/(N m) (a 1 N m torque turning a joint by a radian is
no arm; the largest of the thesis' and the simulator's are about 1e-5); a backlash ``b`` non-zero within
+-1 rad; gravity within +-1000 m/s^2; a payload of 0 to 100,000 kg, its centre within +-1000 m.
"""

from __future__ import annotations

from ..io.shape import NUMBER, Length, Nullable, Optional, Within, check_shape

#: the largest compliance (rad/(N m)) and backlash (rad) a document may hold
C_BOUND, B_BOUND = 1.0, 1.0
_STD = Optional(Nullable(NUMBER))
SHAPE = {
    "model": Optional(str),
    "masses": Optional(str),
    "gravity_m_s2": Optional(Length(3, Within(1e3))),
    "payload": Optional(Nullable({"mass_kg": Within(1e5), "centre_m": Length(3, Within(1e3))})),
    "candidates": Optional([int]),
    "rms_rigid_m": Optional(Within(1e3)),
    "rms_m": Optional(Within(1e3)),
    "joints": [{"joint": int, "c_rad_per_Nm": Within(C_BOUND), "std": _STD,
                "max_deflection_rad": Optional(Within(1e3)), "rms_without_m": Optional(Within(1e3))}],
    "backlash": Optional(Nullable([{"joint": int, "b_rad": Within(B_BOUND), "std": _STD,
                                    "rms_without_m": Optional(Within(1e3))}])),
}


def check_compliance_entry(entry, name: str, n: int, *, error) -> None:
    """Refuse with ``error`` a ``compliance`` entry (not None) no calibration of ``n`` joints writes.

    Parameters
    ----------
    entry : object
        ``document["compliance"]`` as parsed.
    name : str
        The document's path, for the messages.
    n : int
        The document's joint count.
    """
    check_shape(entry, SHAPE, name, error=error, at=("compliance",))
    for key, value_key in (("joints", "c_rad_per_Nm"), ("backlash", "b_rad")):
        for k, item in enumerate(entry.get(key) or []):
            where = f"{name}: compliance.{key}[{k}]"
            if not 1 <= item["joint"] <= n:
                raise error(f"{where}.joint is {item['joint']}; expected a joint 1..{n}")
            value = item[value_key]
            if (key == "joints" and not value > 0) or value == 0:
                raise error(f"{where}.{value_key} is {value!r}; expected "
                            f"{'a compliance > 0' if key == 'joints' else 'a backlash other than 0'}")
            if item.get("std") is not None and not item["std"] >= 0:
                raise error(f"{where}.std is {item['std']!r}; expected a standard deviation (>= 0) or null")
    for key in ("joints", "backlash"):
        joints = [item["joint"] for item in entry.get(key) or []]
        twice = sorted({j for j in joints if joints.count(j) > 1})
        if twice:
            raise error(f"{name}: compliance.{key} lists joint {twice[0]} {joints.count(twice[0])} times; expected each "
                        "joint once")
    outside = [j for j in entry.get("candidates") or [] if not 1 <= j <= n]
    if outside:
        raise error(f"{name}: compliance.candidates holds joint {outside[0]}; expected joints 1..{n}")
    if not (entry["joints"] or entry.get("backlash")):
        raise error(f"{name}: compliance.joints and compliance.backlash are empty; expected at least one joint's "
                    "compliance or backlash (or compliance null)")
    payload = entry.get("payload")
    if payload is not None and not payload["mass_kg"] >= 0:
        raise error(f"{name}: compliance.payload.mass_kg is {payload['mass_kg']!r}; expected a mass (>= 0 kg)")
