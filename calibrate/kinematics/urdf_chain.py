"""A URDF's serial chain read directly from its XML, when the file is plain enough to be sure.

:func:`calibrate.kinematics.chain.load_urdf` builds chains through Pinocchio, whose import alone
takes most of a second (issue 14: the arm command's start). A serial arm's URDF needs little of
it: the tree of links and joints, each joint's origin (xyz, rpy: ``Rz(yaw) Ry(pitch) Rx(roll)``),
axis, type and limits. :func:`direct_chain` reads those with the standard library's XML parser and
composes them as Pinocchio does (fixed joints folded into the next moving joint's placement or
the tool; continuous joints revolute with +-2 pi; limits that are not an interval replaced), and
answers ``None`` whenever the file holds anything it does not handle with certainty (an XML or
URDF error, a number urdfdom would not read, a floating or planar joint, DTD declarations, another
encoding than UTF-8, a mimic joint on the chain, a tip to guess among several links): the caller then
asks Pinocchio, whose parser and messages stay the reference. Tests hold the two readers equal
on every URDF of example-robot-data.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from .geometry import matrix_from_rpy, transform

_MOVING = {"revolute", "continuous", "prismatic"}


_DECLARATION = re.compile(rb"<!(?!--)")
#: an attribute value with a tab or a line break (XML reads them as spaces; urdfdom does not)
_RAW_WHITESPACE = re.compile(rb"""=\s*(?:"[^"]*[\t\r\n][^"]*"|'[^']*[\t\r\n][^']*')""")
_OTHER_ENCODING = re.compile(rb"""encoding\s*=\s*["'](?![Uu][Tt][Ff]-?8["'])""")


class _Unsure(Exception):
    """Something the direct reader leaves to Pinocchio."""


#: an ASCII decimal number as urdfdom reads it (Python's float() also takes '1_0', Arabic-Indic digits, 'nan')
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
#: attributes urdfdom reads as numbers, in the elements it reads (links, joints, materials)
_NUMERIC = {"xyz", "rpy", "value", "ixx", "ixy", "ixz", "iyy", "iyz", "izz", "size", "radius", "length", "scale",
            "rgba", "lower", "upper", "effort", "velocity", "damping", "friction", "soft_lower_limit",
            "soft_upper_limit", "k_position", "k_velocity", "rising", "falling", "multiplier", "offset"}


def _tokens(text: str) -> list[str]:
    parts = [part for part in text.split(" ") if part]          # urdfdom splits on spaces only
    if not parts or not all(_NUMBER.match(part) for part in parts):
        raise _Unsure
    return parts


def _numbers(text: str | None, count: int, default: tuple[float, ...]) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    parts = _tokens(text)
    if len(parts) != count:
        raise _Unsure
    values = np.array([float(part) for part in parts])
    if not np.isfinite(values).all():
        raise _Unsure
    return values


def _check_numbers(root) -> None:
    """Every number urdfdom would read, anywhere in the links, joints and materials, written as it reads them."""
    for top in root:
        if top.tag in ("link", "joint", "material"):
            for element in top.iter():
                for key, value in element.attrib.items():
                    if key in _NUMERIC:
                        _tokens(value)


def _origin(element) -> np.ndarray:
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    return transform(matrix_from_rpy(_numbers(origin.get("rpy"), 3, (0.0, 0.0, 0.0))),
                     _numbers(origin.get("xyz"), 3, (0.0, 0.0, 0.0)))


def _joints(root) -> dict[str, dict]:
    """Child link -> its joint: name, type, parent, origin, axis, limits (raises _Unsure)."""
    if root.tag != "robot" or not root.get("name"):
        raise _Unsure
    _check_numbers(root)
    links = [link.get("name") for link in root.findall("link")]
    known = set(links)
    if not links or None in known or len(known) != len(links):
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
        if not kind_known or parent_link not in known or child_link not in known or child_link in by_child:
            raise _Unsure
        axis_element = joint.find("axis")
        if axis_element is not None and axis_element.get("xyz") is None:
            raise _Unsure                     # an axis element without its xyz: Pinocchio's reading
        axis = _numbers(None if axis_element is None else axis_element.get("xyz"), 3, (1.0, 0.0, 0.0))
        if kind in _MOVING and not np.linalg.norm(axis) > 0:
            raise _Unsure
        limit = joint.find("limit")
        lower = upper = None
        if kind in ("revolute", "prismatic"):
            if limit is None or limit.get("effort") is None or limit.get("velocity") is None:
                raise _Unsure                 # urdfdom refuses these: Pinocchio's message then
            lower, upper = (_numbers(limit.get(key, "0"), 1, (0.0,))[0] for key in ("lower", "upper"))
        by_child[child_link] = {"name": name, "kind": kind, "parent": parent_link, "origin": _origin(joint),
                                "axis": axis, "limits": (lower, upper), "mimic": joint.find("mimic") is not None}
    roots = [link for link in links if link not in by_child]
    if len(roots) != 1:
        raise _Unsure
    children: dict[str, list[str]] = {}
    for child, joint in by_child.items():
        children.setdefault(joint["parent"], []).append(child)
    reached, stack = {roots[0]}, [roots[0]]
    while stack:                          # every link reached from the root once: a tree (no cycle), linear time
        for child in children.get(stack.pop(), []):
            if child in reached:
                raise _Unsure
            reached.add(child)
            stack.append(child)
    if len(reached) != len(links):
        raise _Unsure
    return {"root": roots[0], "links": links, "by_child": by_child, "children": children}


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


def _default_tip(tree: dict) -> str:
    """Pinocchio's default tip: the deepest link of the whole tree by moving joints, when the deepest
    ones are one line of fixed joints (else which one it takes depends on its frame order: unsure)."""
    by_child, children = tree["by_child"], tree["children"]
    depths, stack = {tree["root"]: 0}, [tree["root"]]
    while stack:
        link = stack.pop()
        for child in children.get(link, []):
            depths[child] = depths[link] + (by_child[child]["kind"] != "fixed")
            stack.append(child)
    deepest = max(depths.values())
    candidates = {link for link, d in depths.items() if d == deepest}
    tops = [link for link in candidates if link == tree["root"] or by_child[link]["parent"] not in candidates]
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


def _plain_document(path: Path):
    """The URDF's parsed root element, or _Unsure for what Pinocchio reads otherwise: DTD declarations (entities,
    attribute defaults), UTF-16 or -32, another declared encoding, raw tabs or line breaks in attribute values."""
    text = Path(path).read_bytes()
    if (_DECLARATION.search(text) or b"\x00" in text or _OTHER_ENCODING.search(text[:200])
            or _RAW_WHITESPACE.search(text)):
        raise _Unsure
    return ElementTree.fromstring(text)


def direct_chain(path: Path, root: str | None, tip: str | None):
    """``(joints, tool, root, tip)`` of the chain from ``root`` to ``tip``, or None (ask Pinocchio).

    ``joints``: (name, kind, origin (4, 4), unit axis (3,), limits) per moving joint, ``kind``
    "revolute" or "prismatic"; ``tool``: the tip link in the last moving joint's frame.
    """
    try:
        tree = _joints(_plain_document(path))
        root = tree["root"] if root is None else root
        if root not in tree["links"] or (tip is not None and tip not in tree["links"]):
            return None
        tip = _default_tip(tree) if tip is None else tip
        joints = _path(tree, root, tip)
        if joints is None:
            return None                      # root is not above tip: Pinocchio's message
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


def direct_masses(path: Path, joint_names, root_link: str):
    """The masses a URDF's chain joints carry, read directly: ``(masses, centres, root rotation)`` or None.

    For chain joint k (``joint_names``, in order): the mass of every link below it and above the next
    chain joint (branches at their zero configuration) and their centre in its frame (the child link's);
    the rotation of ``root_link`` in the URDF's root frame. None whenever :func:`direct_chain` would
    be unsure, or an inertial is not a plain one (the caller then asks Pinocchio).
    """
    try:
        document = _plain_document(path)
        tree = _joints(document)
        by_child = tree["by_child"]
        chain = {joint["name"]: link for link, joint in by_child.items()}
        if any(name not in chain for name in joint_names) or root_link not in tree["links"]:
            return None
        index = {name: k for k, name in enumerate(joint_names)}
        masses, centres = np.zeros(len(joint_names)), np.zeros((len(joint_names), 3))
        for link in document.findall("link"):
            inertial = link.find("inertial")
            if inertial is None:
                continue
            mass_element = inertial.find("mass")
            if mass_element is None or mass_element.get("value") is None:
                raise _Unsure
            mass = _numbers(mass_element.get("value"), 1, (0.0,))[0]
            if not (math.isfinite(mass) and mass >= 0):
                raise _Unsure
            if mass == 0:
                continue
            placement, current = _origin(inertial), link.get("name")
            while current in by_child and by_child[current]["name"] not in index:
                placement = by_child[current]["origin"] @ placement    # up through a branch, its joint at zero
                current = by_child[current]["parent"]
            if current not in by_child:
                continue                                 # above the first chain joint: carried by the base
            k = index[by_child[current]["name"]]
            total = masses[k] + mass
            centres[k] = (masses[k] * centres[k] + mass * placement[:3, 3]) / total
            masses[k] = total
        rotation, current = np.eye(3), root_link
        while current in by_child:
            rotation = by_child[current]["origin"][:3, :3] @ rotation
            current = by_child[current]["parent"]
    except (_Unsure, ElementTree.ParseError, OSError, ValueError):
        return None
    return masses, centres, rotation
