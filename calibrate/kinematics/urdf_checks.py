"""What a URDF robot file must satisfy before its chain is used: its nesting depth and its chain joints' limits.

Both readers of :func:`calibrate.kinematics.chain.load_urdf` (the direct one and Pinocchio's) see the same
file through :func:`check_urdf_file` and :func:`checked_limits`, so a URDF is refused for the same reasons
whichever reads it (issue 31).

Depth and origins: a URDF is shallow (``robot > link > visual > geometry > mesh``: 5 levels; the deepest of
example-robot-data's 70 files is 7). Elements nested deeper than :data:`MAX_DEPTH` are refused at load: a file
nested 2,000 deep made the URDF writer recurse past Python's limit (a RecursionError traceback after the
calibration ran). The depth is counted by a streaming parse, without recursion; the same pass refuses a joint
``<origin>`` with a non-finite value or one beyond +-1000 m or rad (a DH table's bound on its lengths and angles).

Limits, as a DH table's are (:func:`calibrate.kinematics.chain.load_dh_toml`: two finite numbers within
+-1000 rad or m, lower < upper): for every revolute or prismatic joint of the chain, a ``lower`` or ``upper``
given in its ``<limit>`` must be a finite number, and ``lower < upper``. Two differences, both readings of the
URDF format rather than looser checks: ``lower`` and ``upper`` both 0 (or absent: urdfdom's default) mean no
limit was given, and the chain keeps +-2 pi (revolute) or +-1 m (prismatic) as before; a value beyond
+-1000 is the URDF convention for an unbounded joint (sdformat writes +-1e16), kept as that same default
range rather than refused. A continuous joint has no limits to check.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ElementTree
from dataclasses import replace
from pathlib import Path

from ..errors import ModelError

#: elements nested deeper than this are not a URDF (example-robot-data's deepest is 7)
MAX_DEPTH = 64
#: a limit beyond this (rad or m) stands for no limit (the DH reader's bound on its values)
UNBOUNDED = 1e3


def _origin_problem(origin, joint: str, where) -> str | None:
    for key, unit in (("xyz", "m"), ("rpy", "rad")):
        parts = (origin.get(key) or "").split()
        try:
            values = [float(part) for part in parts]
        except ValueError:
            continue                                     # not numbers: the readers' messages
        worst = max((abs(v) if math.isfinite(v) else math.inf for v in values), default=0.0)
        if worst > UNBOUNDED:
            return (f"{where}: joint '{joint}' <origin> {key} holds {origin.get(key)[:60]!r}; expected finite values "
                    f"within +-{UNBOUNDED:g} {unit}")
    return None


def check_urdf_file(path: str | os.PathLike) -> None:
    """Refuse a URDF nested deeper than :data:`MAX_DEPTH`, or with a joint ``<origin>`` holding a non-finite value or
    one beyond +-1000 (m or rad: a DH table's bound), before any reader composes a placement with it (an origin of
    1e308 overflowed the kinematics: 32 lines of numpy warnings, then a defect reported), or a joint ``<limit>``
    whose ``lower`` or ``upper`` is not a finite number (Pinocchio's parser refused them without saying where).
    Streaming, no recursion;
    an XML error is left to the readers, whose messages name it."""
    stack = []
    try:
        for event, element in ElementTree.iterparse(path, events=("start", "end")):
            if event == "end":
                stack.pop()
                continue
            if element.tag == "origin" and len(stack) == 2 and stack[1].tag == "joint":
                problem = _origin_problem(element, stack[1].get("name"), path)
                if problem:
                    raise ModelError(problem)
            if element.tag == "limit" and len(stack) == 2 and stack[1].tag == "joint":
                for key in ("lower", "upper"):       # any joint's: urdfdom reads them all
                    _limit_value(element, key, f"{path}: joint '{stack[1].get('name')}' <limit>")
            stack.append(element)
            if len(stack) > MAX_DEPTH:
                raise ModelError(f"{path}: elements nested more than {MAX_DEPTH} deep; expected a URDF (robot > link "
                                 "> visual > geometry > mesh is 5 deep)")
    except ElementTree.ParseError:
        return


def _limit_value(limit, key: str, where: str) -> float | None:
    text = limit.get(key)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        shown = text if len(text) <= 40 else text[:37] + "..."
        raise ModelError(f"{where}: {key} is {shown!r}; expected a finite number (rad, or m for a prismatic joint)")
    return value


def _file_limits(element, where: str, fallback: tuple[float, float]) -> tuple[float, float]:
    limit = element.find("limit")
    if limit is None:
        return fallback
    lower, upper = (_limit_value(limit, key, f"{where} <limit>") for key in ("lower", "upper"))
    lower, upper = lower or 0.0, upper or 0.0
    if lower == upper == 0.0:
        return fallback                                  # none given: urdfdom's defaults
    if not lower < upper:
        raise ModelError(f"{where} <limit>: lower {lower:g} and upper {upper:g} are not increasing; expected "
                         "lower < upper")
    if abs(lower) > UNBOUNDED or abs(upper) > UNBOUNDED:
        return fallback                                  # the format's way of writing an unbounded joint
    return lower, upper


def checked_limits(chain, path: str | os.PathLike):
    """``chain`` (read from the URDF ``path``) with each revolute or prismatic joint's limits as its file gives
    them, refused with :class:`ModelError` naming the file and the joint when they are not a finite increasing
    pair; the chain unchanged when the file is not XML the standard parser reads (Pinocchio read it)."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError):
        return chain
    elements = {element.get("name"): element for element in root.findall("joint")}
    joints = []
    for joint in chain.joints:
        element = elements.get(joint.name)
        if element is None or element.get("type") not in ("revolute", "prismatic"):
            joints.append(joint)
            continue
        fallback = (-1.0, 1.0) if element.get("type") == "prismatic" else (-2 * math.pi, 2 * math.pi)
        limits = _file_limits(element, f"{Path(path)}: joint '{joint.name}'", fallback)
        joints.append(replace(joint, limits=limits))
    return replace(chain, joints=tuple(joints))
