"""A URDF's serial chain read directly from its XML, when the file is plain enough to be sure.

:func:`calibrate.kinematics.chain.load_urdf` builds chains through Pinocchio, whose import alone
takes most of a second (issue 14: the arm command's start). A serial arm's URDF needs little of
it: the tree of links and joints, each joint's origin (xyz, rpy: ``Rz(yaw) Ry(pitch) Rx(roll)``),
axis, type and limits. :func:`direct_chain` reads those with the standard library's XML parser and
composes them as Pinocchio does (fixed joints folded into the next moving joint's placement or
the tool; continuous joints revolute with +-2 pi; limits that are not an interval replaced), and
answers ``None`` whenever the file holds anything it does not handle with certainty (an XML or
URDF error, a floating or planar joint, entity declarations, a mimic joint on the chain, a tip to
guess among several links): the caller then
asks Pinocchio, whose parser and messages stay the reference. Tests hold the two readers equal
on every URDF of example-robot-data.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from .geometry import matrix_from_rpy, transform

_MOVING = {"revolute", "continuous", "prismatic"}


class _Unsure(Exception):
    """Something the direct reader leaves to Pinocchio."""


def _numbers(text: str | None, count: int, default: tuple[float, ...]) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    parts = text.split()
    if len(parts) != count:
        raise _Unsure
    try:
        values = np.array([float(part) for part in parts])
    except ValueError:
        raise _Unsure from None
    if not np.isfinite(values).all():
        raise _Unsure
    return values


def _origin(element) -> np.ndarray:
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    return transform(matrix_from_rpy(_numbers(origin.get("rpy"), 3, (0.0, 0.0, 0.0))),
                     _numbers(origin.get("xyz"), 3, (0.0, 0.0, 0.0)))


def _joints(root) -> dict[str, dict]:
    """Child link -> its joint: name, type, parent, origin, axis, limits (raises _Unsure)."""
    if root.tag != "robot":
        raise _Unsure
    links = [link.get("name") for link in root.findall("link")]
    if not links or None in links or len(set(links)) != len(links):
        raise _Unsure
    by_child, names = {}, set()
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        parent, child = joint.find("parent"), joint.find("child")
        if not name or name in names or parent is None or child is None:
            raise _Unsure
        names.add(name)
        kind_known = kind in _MOVING or kind == "fixed"
        parent_link, child_link = parent.get("link"), child.get("link")
        if not kind_known or parent_link not in links or child_link not in links or child_link in by_child:
            raise _Unsure
        axis_element = joint.find("axis")
        axis = _numbers(None if axis_element is None else axis_element.get("xyz"), 3, (1.0, 0.0, 0.0))
        if kind in _MOVING and not np.linalg.norm(axis) > 0:
            raise _Unsure
        limit = joint.find("limit")
        lower = upper = None
        if kind in ("revolute", "prismatic"):
            if limit is None:
                raise _Unsure                 # urdfdom refuses these: Pinocchio's message then
            lower, upper = (_numbers(limit.get(key, "0"), 1, (0.0,))[0] for key in ("lower", "upper"))
        by_child[child_link] = {"name": name, "kind": kind, "parent": parent_link, "origin": _origin(joint),
                                "axis": axis, "limits": (lower, upper), "mimic": joint.find("mimic") is not None}
    roots = [link for link in links if link not in by_child]
    if len(roots) != 1:
        raise _Unsure
    for link in links:                    # every link reaches the root: no cycle
        seen, current = set(), link
        while current in by_child:
            if current in seen:
                raise _Unsure
            seen.add(current)
            current = by_child[current]["parent"]
    return {"root": roots[0], "links": links, "by_child": by_child}


def _path(tree: dict, root: str, tip: str) -> list[dict] | None:
    """The joints from link ``root`` down to link ``tip``, in order (None when root is not above tip)."""
    out, current = [], tip
    while current != root:
        joint = tree["by_child"].get(current)
        if joint is None:
            return None
        out.append(joint)
        current = joint["parent"]
    return out[::-1]


def _default_tip(tree: dict, root: str) -> str:
    """The deepest link below ``root`` by moving joints, when the deepest ones are one line of fixed joints."""
    by_child = tree["by_child"]

    def depth(link):
        count, current = 0, link
        while current in by_child and current != root:
            count += by_child[current]["kind"] != "fixed"
            current = by_child[current]["parent"]
        return count if current == root else -1

    depths = {link: depth(link) for link in tree["links"]}
    deepest = max(depths.values())
    candidates = [link for link, d in depths.items() if d == deepest]
    children: dict[str, list[str]] = {}
    for child, joint in by_child.items():
        children.setdefault(joint["parent"], []).append(child)
    tops = [link for link in candidates if link == root or by_child[link]["parent"] not in candidates]
    if len(tops) != 1:
        raise _Unsure
    current = tops[0]
    while True:                            # a line: each candidate has at most one candidate child
        below = [c for c in children.get(current, []) if c in candidates]
        if len(below) > 1:
            raise _Unsure
        if not below:
            return current
        current = below[0]


def direct_chain(path: Path, root: str | None, tip: str | None):
    """``(joints, tool, root, tip)`` of the chain from ``root`` to ``tip``, or None (ask Pinocchio).

    ``joints``: (name, kind, origin (4, 4), unit axis (3,), limits) per moving joint, ``kind``
    "revolute" or "prismatic"; ``tool``: the tip link in the last moving joint's frame.
    """
    try:
        text = Path(path).read_bytes()
        if b"<!ENTITY" in text:              # entity declarations: Pinocchio's reading
            return None
        tree = _joints(ElementTree.fromstring(text))
        root = tree["root"] if root is None else root
        if root not in tree["links"] or (tip is not None and tip not in tree["links"]):
            return None
        tip = _default_tip(tree, root) if tip is None else tip
        joints = _path(tree, root, tip)
    except (_Unsure, ElementTree.ParseError, OSError, ValueError):
        return None
    if not joints or all(joint["kind"] == "fixed" for joint in joints) or any(joint["mimic"] for joint in joints):
        return None                          # no moving joint (Pinocchio's message), or a mimic joint on the way
    out, placement = [], np.eye(4)
    for joint in joints:
        placement = placement @ joint["origin"]
        if joint["kind"] == "fixed":
            continue
        prismatic = joint["kind"] == "prismatic"
        lower, upper = joint["limits"]
        if joint["kind"] == "continuous":
            limits = (-2 * math.pi, 2 * math.pi)
        elif math.isfinite(lower) and math.isfinite(upper) and lower < upper:
            limits = (float(lower), float(upper))
        else:
            limits = (-2 * math.pi, 2 * math.pi) if not prismatic else (-1.0, 1.0)
        axis = joint["axis"] / np.linalg.norm(joint["axis"])
        out.append((joint["name"], "prismatic" if prismatic else "revolute", placement, axis, limits))
        placement = np.eye(4)
    return out, placement, root, tip
