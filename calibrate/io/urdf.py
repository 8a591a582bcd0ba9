"""URDF text: yourdfpy models to indented XML, and a nominal URDF's XML tree read, edited and written back.

The robots' structures are built by :mod:`calibrate.arm.urdf` and :mod:`calibrate.hand.urdf`;
this module turns a yourdfpy model into indented XML, and reads a nominal URDF as an element tree
(comments kept) so a writer can change joint origins and leave every other element as it was.
The kinematics of a URDF are read by Pinocchio (:mod:`calibrate.kinematics.chain`), not here.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..kinematics.geometry import matrix_from_rpy, rpy_from_matrix, transform
from ..kinematics.urdf_checks import check_urdf_file
from .text import one_line, xml_problem

#: effort and velocity are not identified by a kinematic calibration; URDF requires them on limits
EFFORT, VELOCITY = 100.0, 1.0


def urdf_xml(model) -> str:
    """Indented URDF XML of a ``yourdfpy.URDF``."""
    from xml.dom import minidom

    text = model.write_xml_string()
    text = text.decode("utf-8") if isinstance(text, bytes) else text
    return minidom.parseString(text).toprettyxml(indent="  ")


def check_xml_names(names, what: str) -> None:
    """Refuse names XML (hence URDF) cannot hold, before any computing.

    Parameters
    ----------
    names : iterable of (str, str)
        ``(where, name)`` pairs, e.g. ``("joint 3", "elbow")``.
    what : str
        The source of the names for the message (a model file or name).

    Raises
    ------
    ModelError
        Naming the name, where it is and which character XML cannot hold.
    """
    for where, name in names:
        problem = xml_problem(name)
        if problem:
            raise ModelError(f"{what}: {where} is named '{one_line(name)}': {problem}; a URDF cannot be written "
                             "with it; rename it")
def read_urdf_tree(path: str | os.PathLike) -> ET.ElementTree:
    """The XML tree of a URDF file, comments kept; :class:`ModelError` when it is not readable XML or is nested
    deeper than a URDF (:func:`calibrate.kinematics.urdf_checks.check_urdf_file`)."""
    path = Path(path)
    if path.is_file():
        check_urdf_file(path)
    try:
        parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
        return ET.parse(path, parser=parser)
    except FileNotFoundError as exc:
        raise ModelError(f"{path}: no such URDF file") from exc
    except ET.ParseError as exc:
        raise ModelError(f"{path}: not valid XML ({exc})") from exc


def origin_of(element: ET.Element) -> np.ndarray:
    """The pose (4, 4) of an element's ``<origin xyz rpy>`` (identity when absent)."""
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return transform(matrix_from_rpy(rpy), xyz)


def set_origin(element: ET.Element, pose) -> None:
    """Write ``pose`` (4, 4) as the element's ``<origin>`` at full double precision (``repr``)."""
    pose = np.asarray(pose, dtype=float)
    origin = element.find("origin")
    if origin is None:
        origin = ET.Element("origin")
        element.insert(0, origin)
    origin.set("xyz", " ".join(repr(float(v) + 0.0) for v in pose[:3, 3]))
    origin.set("rpy", " ".join(repr(float(v) + 0.0) for v in rpy_from_matrix(pose[:3, :3])))


def _indent(root: ET.Element, space: str = "  ") -> None:
    """:func:`xml.etree.ElementTree.indent` without recursion: the same whitespace, an explicit stack (issue 31:
    a URDF nested 2,000 deep exhausted Python's recursion limit here). ElementTree's serialiser recurses too; the
    trees it is given come through :func:`read_urdf_tree`, which refuses one nested beyond
    :data:`calibrate.kinematics.urdf_checks.MAX_DEPTH`."""
    stack = [(root, 0)]
    while stack:
        element, level = stack.pop()
        children = list(element)
        if not children:
            continue
        inner = "\n" + space * (level + 1)
        if not element.text or not element.text.strip():
            element.text = inner
        for child in children:
            if not child.tail or not child.tail.strip():
                child.tail = inner
            stack.append((child, level + 1))
        if not children[-1].tail.strip():
            children[-1].tail = "\n" + space * level


def urdf_tree_text(tree: ET.ElementTree) -> str:
    """The XML text of an element tree, indented, with an XML declaration."""
    root = tree.getroot()
    _indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
